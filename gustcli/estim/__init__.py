"""Estimators: Boeing gust-phase EKF (tdt2025 eqs. 6-18), NASA extended-state Kalman filter (eqs. 73-79), sniffer estimates (eqs. 84-95).

Import the modules directly (``from gustcli.estim import ...``); nothing heavy is imported here.
"""

__all__ = []
