"""Net power savings of active flow control including jet power (paper eqs. 15-17).

``P_a,j = ρ/2 A_a,j u_a,j³`` (eq. 15), ``P_0 = ρ/2 c_D0 A_B u_inf³`` (eq. 16) so that
``P_a,j / P_0 = (A_a,j / A_B) u*_j³ / c_D0`` with ``u*_j = u_a,j / u_inf``, and

    ΔP / P_0 = Δc_D / c_D0 - Σ_j P_a,j / P_0                               (eq. 17)

with ``Δc_D = c_D0 - c_D`` the drag reduction achieved by AFC.
"""

import numpy as np

__all__ = ["jet_power_ratio", "net_power_savings", "drag_reduction", "time_averaged_savings"]


def jet_power_ratio(u_star, area_ratio, cD0):
    """Jet power over drag power per slot, eqs. (15)/(16).

    Parameters
    ----------
    u_star : array_like, shape (..., m)
        Jet velocities normalised by the free stream ``u_a,j / u_inf``.
    area_ratio : array_like, shape (m,)
        Slot areas over the body cross section ``A_a,j / A_B``.
    cD0 : float or array_like, broadcastable to (...)
        Unactuated drag coefficient.

    Returns
    -------
    ratio : ndarray, shape (..., m)
        ``P_a,j / P_0``.
    """
    u = np.asarray(u_star, dtype=float)
    return np.asarray(area_ratio) * u**3 / np.asarray(cD0, dtype=float)[..., None]


def drag_reduction(cD, cD0):
    """Relative drag reduction ``Δc_D / c_D0 = (c_D0 - c_D) / c_D0``."""
    cD0 = np.asarray(cD0, dtype=float)
    return (cD0 - np.asarray(cD, dtype=float)) / cD0


def net_power_savings(cD, cD0, u_star, area_ratio):
    """Normalised net power savings ΔP / P_0, eq. (17).

    Parameters
    ----------
    cD : float or array_like, shape (...)
        Drag coefficient with actuation (includes the jet thrust, as measured).
    cD0 : float or array_like, shape (...)
        Drag coefficient of the natural flow.
    u_star : array_like, shape (..., m)
        Normalised jet velocities of the m slots.
    area_ratio : array_like, shape (m,)

    Returns
    -------
    dP : ndarray, shape (...)
        Fraction (multiply by 100 for %).
    """
    return drag_reduction(cD, cD0) - jet_power_ratio(u_star, area_ratio, cD0).sum(axis=-1)


def time_averaged_savings(cD, cD0, u_star, area_ratio):
    """Eq. (17) for time series: averages of drag and jet power over the record.

    ``Δc̄_D / c̄_D0 - Σ_j (A_a,j/A_B) mean(u*_j³) / c̄_D0``.

    Parameters
    ----------
    cD, cD0 : array_like, shape (N,)
        Controlled and natural drag coefficients over the same record.
    u_star : array_like, shape (N, m)
    area_ratio : array_like, shape (m,)

    Returns
    -------
    out : dict
        ``drag_reduction``, ``jet_power`` (per slot, shape (m,)), ``net_savings``
        (fractions).
    """
    cDm = float(np.mean(cD))
    cD0m = float(np.mean(cD0))
    jp = np.asarray(area_ratio) * np.mean(np.asarray(u_star, dtype=float) ** 3, axis=0) / cD0m
    red = (cD0m - cDm) / cD0m
    return {"drag_reduction": red, "jet_power": jp, "net_savings": red - float(jp.sum())}
