"""Models the papers publish: hydraulic aileron actuators (eq. 2), Coanda actuators, single-track vehicle, virtual driver.

Import the modules directly (``from gustcli.plants import ...``); nothing heavy is imported here.
"""

__all__ = []
