"""Linear single-track vehicle model with cross-wind inputs (paper sec. 2.3.1, eqs. 4-9).

States ``x = [β, ψ, r, y_l]`` (side-slip angle [rad], yaw angle [rad], yaw rate
``r = dψ/dt`` [rad/s], lateral deviation [m]); inputs ``[δ, F_y, M_z]`` (steering-wheel
angle [rad], side force [N], yaw moment about the CG [N m]); outputs
``[y_l, v_l, a_l, r]`` with ``v_l = v (β + ψ)`` and ``a_l = v (dβ/dt + r)`` (eq. 7).

Sign of ``a21``: eq. (6) prints ``a21 = (C_ar L_r + C_af L_f) / J_z``.  The
moment balance ``J_z dr/dt = L_f F_f - L_r F_r + M_z`` with ``F_f = C_af (δ_f - β -
L_f r / v)`` and ``F_r = C_ar (-β + L_r r / v)`` gives ``a21 = (C_ar L_r - C_af L_f) / J_z``
(Mitschke & Wallentowitz 2004).  The physical sign is the default; the printed
one is available via ``paper_sign_a21=True`` for comparison (see the report).
Eq. (5) also prints ``a22 dψ̈`` for ``a22 dψ/dt``; the yaw-rate form is used.
Units: Table 1 prints the cornering stiffnesses in N/m; the balance equations
need N/rad (a11 would otherwise not have units 1/s).
"""

from dataclasses import dataclass, replace

import numpy as np
import control

__all__ = ["VehicleParams", "scale_vehicle", "single_track_coefficients", "single_track_ss",
           "aero_disturbance", "lateral_outputs"]


@dataclass(frozen=True)
class VehicleParams:
    """Single-track parameters (paper Table 1: 3.5 t delivery van, medium load).

    Attributes
    ----------
    L, L_wb, L_f, L_r, d_CG : float [m]
        Length, wheelbase, CG to front/rear axle, CG offset from wheelbase centre.
    m : float [kg]
    J_z : float [kg m²]
    C_af, C_ar : float [N/rad]
        Front/rear cornering stiffness (Table 1 prints N/m, see module note).
    i_s : float
        Steering gear ratio δ = i_s δ_f.
    v : float [m/s]
        Driving speed (sec. 2.3.3: 120 km/h ≈ 33.3 m/s for the real van).
    """

    L: float = 5.6
    L_wb: float = 3.2
    L_f: float = 1.71
    L_r: float = 1.49
    d_CG: float = -0.107
    m: float = 3000.0
    J_z: float = 7300.0
    C_af: float = 157500.0
    C_ar: float = 302500.0
    i_s: float = 17.5
    v: float = 33.3


def scale_vehicle(p, L_model, v_model):
    """Scale to wind-tunnel conditions keeping ``t* = t v / L`` and ``x* = x / L`` (sec. 2.3.3).

    Length scales by ``λ_L = L_model / L``, time by ``λ_T = (L_model / v_model) / (L / v)``,
    mass by ``λ_M = λ_L³`` (same air density, so the aerodynamic-to-inertial force
    ratio ρ L³ / m is preserved; the paper does not state its mass scale).

    Returns
    -------
    q : VehicleParams
    lam : dict
        ``{"L": λ_L, "T": λ_T, "M": λ_M}``.
    """
    lL = L_model / p.L
    lT = (L_model / v_model) / (p.L / p.v)
    lM = lL**3
    lF = lM * lL / lT**2
    q = replace(p, L=p.L * lL, L_wb=p.L_wb * lL, L_f=p.L_f * lL, L_r=p.L_r * lL,
                d_CG=p.d_CG * lL, m=p.m * lM, J_z=p.J_z * lM * lL**2,
                C_af=p.C_af * lF, C_ar=p.C_ar * lF, v=v_model)
    return q, {"L": lL, "T": lT, "M": lM}


def single_track_coefficients(p, paper_sign_a21=False):
    """Coefficients of eqs. (4)-(6).

    Returns
    -------
    c : dict
        a11 [1/s], a12 [-], a21 [1/s²], a22 [1/s], b1 [1/s], b2 [1/s²],
        e1 [1/(N s)], e2 [1/(kg m²)].
    """
    v = p.v
    s = 1.0 if paper_sign_a21 else -1.0
    return {
        "a11": -(p.C_ar + p.C_af) / (p.m * v),
        "a12": (p.C_ar * p.L_r - p.C_af * p.L_f) / (p.m * v**2) - 1.0,
        "a21": (p.C_ar * p.L_r + s * p.C_af * p.L_f) / p.J_z,
        "a22": -(p.C_ar * p.L_r**2 + p.C_af * p.L_f**2) / (p.J_z * v),
        "b1": p.C_af / (p.i_s * p.m * v),
        "b2": p.C_af * p.L_f / (p.i_s * p.J_z),
        "e1": 1.0 / (p.m * v),
        "e2": 1.0 / p.J_z,
    }


def single_track_ss(p, paper_sign_a21=False):
    """Continuous state space of eqs. (4)-(7) augmented with yaw angle and deviation.

    Returns
    -------
    sys : control.StateSpace
        States [β, ψ, r, y_l]; inputs [δ, F_y, M_z]; outputs [y_l, v_l, a_l, r].
    """
    c = single_track_coefficients(p, paper_sign_a21)
    v = p.v
    A = np.array([[c["a11"], 0.0, c["a12"], 0.0],
                  [0.0, 0.0, 1.0, 0.0],
                  [c["a21"], 0.0, c["a22"], 0.0],
                  [v, v, 0.0, 0.0]])
    B = np.array([[c["b1"], c["e1"], 0.0],
                  [0.0, 0.0, 0.0],
                  [c["b2"], 0.0, c["e2"]],
                  [0.0, 0.0, 0.0]])
    # a_l = v (dβ/dt + r)  (eq. 7)
    Cal = v * (A[0] + np.array([0.0, 0.0, 1.0, 0.0]))
    C = np.vstack([[0, 0, 0, 1.0], [v, v, 0, 0], Cal, [0, 0, 1.0, 0]])
    D = np.vstack([np.zeros(3), np.zeros(3), v * B[0], np.zeros(3)])
    return control.ss(A, B, C, D, inputs=["delta", "Fy", "Mz"],
                      outputs=["y_l", "v_l", "a_l", "r"], states=["beta", "psi", "r", "y_l"])


def aero_disturbance(p, q_bar, A_B, L_wb_model=None):
    """Matrix mapping ``[c_S, c_N]`` to ``[F_y, M_z]`` (eqs. 1 and 9).

    ``F_y = q̄ A_B c_S``, ``M_z = q̄ A_B L_wb c_N - d_CG q̄ A_B c_S``.

    Parameters
    ----------
    p : VehicleParams
        Vehicle at tunnel scale (d_CG, L_wb in model metres).
    q_bar : float [Pa]
    A_B : float [m²]
    L_wb_model : float, optional
        Reference length of c_N (default ``p.L_wb``).

    Returns
    -------
    M : ndarray, shape (2, 2)
    """
    Lwb = p.L_wb if L_wb_model is None else L_wb_model
    return q_bar * A_B * np.array([[1.0, 0.0], [-p.d_CG, Lwb]])


def lateral_outputs():
    """Names of the single-track outputs, in order."""
    return ("y_l", "v_l", "a_l", "r")
