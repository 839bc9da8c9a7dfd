"""Thin stage adapters (artefacts -> numerical core -> artefacts) and the static stage registry.

Import the modules directly (``from gustcli.stages import ...``); nothing heavy is imported here.
"""

__all__ = []
