"""NASA's extended-state Kalman filter (paper eqs. 73-79) and constant-gain LTI filtering.

The reduced ASE model (eqs. 51-52) ``x' = A x + B u + E w``, ``y = C x + F w`` is extended
with the gust generator ``w' = A_w w`` (eqs. 62-63), ``A_w = [[0, 1], [-omega_g^2, 0]]``::

    x_e = [x; w],  A_e = [[A, E], [0, A_w]],  B_e = [B; 0],  C_e = [C, F]     (eqs. 75-78)
    x_e_hat' = A_e x_e_hat + B_e u + L (y - C_e x_e_hat)                          (eq. 79)

``L`` is the steady-state Kalman gain from the continuous filter Riccati equation
(``scipy.linalg.solve_continuous_are`` on the dual problem, residual checked).  Because the
gain is constant the filter is an LTI system with inputs ``[u; y]``; it is discretised
exactly (ZOH, :func:`discrete_estimator`) and run as a vectorised recursion.
The paper's sensor set is A111z, A104z, SG01, SG03 (Sec. IV.B.4).

The sniffer schemes' non-extended filter of eq. 96 (gust estimate ``w_hat`` as a known input) is
the same LTI filter with inputs ``[u; w_hat]``: ``discrete_estimator(A, [B, E], C, L, dt,
De=[0, F])`` with ``L`` from ``kalman_gain(A, C, ...)``.
"""

import numpy as np
import control
from scipy.linalg import solve_continuous_are

from gustcli.errors import NumericalError

__all__ = ["PAPER_SENSORS", "gust_generator", "extended_state_model", "kalman_gain",
           "discrete_estimator", "run_estimator"]

PAPER_SENSORS = ("A111z", "A104z", "SG01", "SG03")


def gust_generator(omega_g):
    """``A_w`` of eq. 63 for the gust state ``w = [theta_g, theta_g_dot]``."""
    return np.array([[0.0, 1.0], [-omega_g**2, 0.0]])


def extended_state_model(A, B, C, E, F, omega_g):
    """Extended-state model of eqs. 73-78.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)
    E : array_like, shape (n, 2)
        Gust input matrix (w = vane angle and rate at the model).
    F : array_like, shape (p, 2)
        Gust feedthrough.
    omega_g : float
        Gust frequency [rad/s].

    Returns
    -------
    Ae : ndarray, shape (n+2, n+2)
    Be : ndarray, shape (n+2, m)
    Ce : ndarray, shape (p, n+2)
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, -1)
    C = np.asarray(C, dtype=float).reshape(-1, n)
    E = np.asarray(E, dtype=float).reshape(n, 2)
    F = np.asarray(F, dtype=float).reshape(C.shape[0], 2)
    Ae = np.block([[A, E], [np.zeros((2, n)), gust_generator(omega_g)]])
    Be = np.vstack([B, np.zeros((2, B.shape[1]))])
    Ce = np.hstack([C, F])
    return Ae, Be, Ce


def kalman_gain(Ae, Ce, Qw, Rv, G=None, *, rtol=1e-6):
    """Steady-state continuous Kalman gain ``L = P Ce^T Rv^{-1}``.

    Solves ``Ae P + P Ae^T - P Ce^T Rv^{-1} Ce P + G Qw G^T = 0``.

    Parameters
    ----------
    Ae : array_like, shape (n, n)
    Ce : array_like, shape (p, n)
    Qw : array_like, shape (q, q)
        Process-noise intensity.
    Rv : array_like, shape (p, p)
        Measurement-noise intensity (continuous: variance x sample period for white samples).
    G : array_like, shape (n, q), optional
        Process-noise input; default identity.
    rtol : float
        Relative Riccati residual above which :class:`NumericalError` is raised.

    Returns
    -------
    L : ndarray, shape (n, p)
    P : ndarray, shape (n, n)
    residual : float
        ``||ARE(P)||_F / ||G Qw G^T||_F``.
    """
    Ae = np.asarray(Ae, dtype=float)
    Ce = np.asarray(Ce, dtype=float)
    n = Ae.shape[0]
    G = np.eye(n) if G is None else np.asarray(G, dtype=float)
    Qn = G @ np.atleast_2d(Qw) @ G.T
    Rv = np.atleast_2d(np.asarray(Rv, dtype=float))
    P = solve_continuous_are(Ae.T, Ce.T, Qn, Rv)
    Rinv_C = np.linalg.solve(Rv, Ce)
    res = Ae @ P + P @ Ae.T - P @ Ce.T @ Rinv_C @ P + Qn
    rel = float(np.linalg.norm(res) / max(np.linalg.norm(Qn), 1e-300))
    if not np.isfinite(rel) or rel > rtol:
        raise NumericalError(f"Kalman filter Riccati residual {rel:.2e} exceeds {rtol:.0e}")
    L = P @ Rinv_C.T
    ev = np.linalg.eigvals(Ae - L @ Ce)
    if np.max(ev.real) >= 0.0:
        raise NumericalError(f"Kalman filter is not stable (max Re = {np.max(ev.real):.3e})")
    return L, P, rel


def discrete_estimator(Ae, Be, Ce, L, dt, De=None):
    """ZOH discretisation of eq. 79 as an LTI system ``[u; y] -> x_e_hat``.

    Parameters
    ----------
    Ae, Be, Ce, L : array_like
        Shapes (n, n), (n, m), (p, n), (n, p).
    dt : float
        Sample period [s].
    De : array_like, shape (p, m), optional
        Direct feedthrough of u in the measurement (``y = Ce x + De u``).

    Returns
    -------
    est : control.StateSpace (discrete)
        Inputs ``m + p`` ([u; y]), outputs ``n`` (the state estimate), states ``n``.
    """
    Ae = np.asarray(Ae, dtype=float)
    Be = np.asarray(Be, dtype=float).reshape(Ae.shape[0], -1)
    Ce = np.asarray(Ce, dtype=float)
    L = np.asarray(L, dtype=float)
    n, m = Be.shape
    Bu = Be if De is None else Be - L @ np.asarray(De, dtype=float)
    Af = Ae - L @ Ce
    ct = control.ss(Af, np.hstack([Bu, L]), np.eye(n), np.zeros((n, m + L.shape[1])))
    return control.sample_system(ct, dt, method="zoh")


def run_estimator(est, u, y, x0=None):
    """Run a discrete LTI estimator over records (vectorised input projection).

    Parameters
    ----------
    est : control.StateSpace (discrete)
        From :func:`discrete_estimator`.
    u : array_like, shape (N, m)
        Known inputs (may have m = 0 columns).
    y : array_like, shape (N, p)
        Measurements.
    x0 : array_like, shape (n,), optional

    Returns
    -------
    x_hat : ndarray, shape (N, n)
        Estimate at each sample (before the update with that sample's input).
    """
    y = np.asarray(y, dtype=float)
    N = y.shape[0]
    u = np.asarray(u, dtype=float).reshape(N, -1)
    Ad, Bd = np.asarray(est.A), np.asarray(est.B)
    drive = np.hstack([u, y]) @ Bd.T
    X = np.empty((N, Ad.shape[0]))
    x = np.zeros(Ad.shape[0]) if x0 is None else np.asarray(x0, dtype=float)
    for k in range(N):
        X[k] = x
        x = Ad @ x + drive[k]
    return X
