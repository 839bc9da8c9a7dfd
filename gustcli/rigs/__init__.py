"""Surrogate rigs behind the acquire stages, built from the numbers each paper publishes (tdt2025, crosswind, saccon).

Import the modules directly (``from gustcli.rigs import ...``); nothing heavy is imported here.
"""

__all__ = []
