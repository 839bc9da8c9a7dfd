"""Controller synthesis: discrete H-infinity, feedforward LQR, multi-objective LQG, Hamiltonian/LQI, plant inversion, reference filters.

Import the modules directly (``from gustcli.synth import ...``); nothing heavy is imported here.
"""

__all__ = []
