"""Uncertainty bounds: multiplicative output uncertainty l_o (crosswind eq. 25) and fitted weights w_o (eqs. 26-27).

Import the modules directly (``from gustcli.uncertainty import ...``); nothing heavy is imported here.
"""

__all__ = []
