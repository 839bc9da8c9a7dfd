"""Simulation: signals (PRBS, gusts), generic discrete closed loops, the tdt2025 GLA loop.

Import the modules directly (``from gustcli.sim import ...``); nothing heavy is imported here.
"""

__all__ = []
