"""Evaluation: RMS, reductions, peaks (metrics) and net power savings (crosswind eqs. 15-17).

Import the modules directly (``from gustcli.evaluate import ...``); nothing heavy is imported here.
"""

__all__ = []
