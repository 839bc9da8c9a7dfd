"""Set-points of the cross-wind controller (paper sec. 5.2, eq. 36, Fig. 11).

* ``r_2 = F(s) β_w = k / (T_1 s + 1) β_w`` with ``T_1 = 1/ω_F``, ``ω_F = 1.2·2π`` rad/s and
  ``k = d y_2 / d β_w`` of the natural flow in steady state (eq. 36).
* ``r_1(β_w)``: the drag coefficient giving the largest steady net power savings
  (eq. 17) at each cross-wind angle, subject to a steady ``y_2``: version 1 holds
  ``y_2 = 0``, version 2 holds ``y_2 = k β_w`` (the natural-flow value), Fig. 11.

The maps are passed in as callables so the module stays independent of the rig.
"""

import numpy as np
import control
from scipy.optimize import minimize

__all__ = ["reference_filter", "steady_gain", "setpoint_table", "lookup"]


def reference_filter(k, f_F=1.2, dt=1e-3, method="zoh"):
    """Discrete first-order reference filter of eq. (36).

    Parameters
    ----------
    k : float
        Steady gain (y_2 per degree of β_w).
    f_F : float [Hz]
        Roll-off ``ω_F / 2π`` (paper: 1.2 Hz).
    dt : float [s]
    method : str
        Discretisation (ZOH samples the step response exactly).

    Returns
    -------
    F : control.TransferFunction, discrete
    """
    T1 = 1.0 / (2.0 * np.pi * f_F)
    return control.c2d(control.tf([k], [T1, 1.0]), dt, method)


def steady_gain(y2_of_beta, beta0=0.0, h=1e-3):
    """``k = d y_2 / d β_w`` at ``beta0`` by central differences (eq. 36 gain).

    Parameters
    ----------
    y2_of_beta : callable
        Natural-flow steady ``y_2`` as a function of β_w [deg].

    Returns
    -------
    k : float [1/deg]
    """
    return float((y2_of_beta(beta0 + h) - y2_of_beta(beta0 - h)) / (2 * h))


def setpoint_table(betas, steady_y, savings, y2_target, u_start, bounds):
    """Most efficient drag set-point per cross-wind angle (Fig. 11).

    For each β_w: maximise ``savings(β, u)`` (eq. 17) over the actuation ``u``
    subject to ``steady_y(β, u)[1] = y2_target(β)`` (SLSQP, warm-started from the
    previous angle).

    Parameters
    ----------
    betas : array_like, shape (B,)
        Cross-wind angles [deg], increasing.
    steady_y : callable (beta, u) -> ndarray (2,)
        Steady outputs ``[y_1 = c_D, y_2]``.
    savings : callable (beta, u) -> float
        Net power savings fraction, eq. (17).
    y2_target : callable beta -> float
    u_start : array_like, shape (m,)
    bounds : sequence of (lo, hi)

    Returns
    -------
    table : dict
        ``beta`` (B,), ``r1`` (B,), ``y2`` (B,), ``u`` (B, m), ``savings`` (B,),
        ``success`` (B,) bool.
    """
    betas = np.asarray(betas, dtype=float)
    u = np.asarray(u_start, dtype=float)
    out = {k: [] for k in ("r1", "y2", "u", "savings", "success")}
    for b in betas:
        tgt = float(y2_target(b))
        res = minimize(lambda x: -savings(b, x), u, method="SLSQP", bounds=bounds,
                       constraints=[{"type": "eq", "fun": lambda x: steady_y(b, x)[1] - tgt}],
                       options={"ftol": 1e-12, "maxiter": 300})
        u = res.x
        yy = steady_y(b, u)
        out["r1"].append(float(yy[0]))
        out["y2"].append(float(yy[1]))
        out["u"].append(u.copy())
        out["savings"].append(float(savings(b, u)))
        out["success"].append(bool(res.success and abs(yy[1] - tgt) < 1e-6))
    return {"beta": betas, "r1": np.array(out["r1"]), "y2": np.array(out["y2"]),
            "u": np.array(out["u"]), "savings": np.array(out["savings"]),
            "success": np.array(out["success"])}


def lookup(table_beta, table_r1, beta):
    """Drag set-point for the current cross-wind angle (linear interpolation, clamped).

    Parameters
    ----------
    table_beta, table_r1 : array_like, shape (B,)
    beta : array_like
        Cross-wind angle(s) [deg]; |β| is used (symmetric body).

    Returns
    -------
    r1 : ndarray, same shape as ``beta``
    """
    return np.interp(np.abs(np.asarray(beta, dtype=float)), table_beta, table_r1)
