"""Virtual driver of Risse (1991) with cross-wind feedforward (paper sec. 2.3.2, eqs. 10-14).

Feedback (eq. 10, 12): the driver predicts the deviation ``T_p`` ahead,
``y_l + T_p v_l + T_p²/2 a_l``, and steers ``δ = -V_M/(1+T_I s) e^{-sτ}`` times it.
Feedforward (eq. 11): ``[k_δFy, k_δMz] / (1+T_S s) e^{-sτ}`` on ``[F_y, M_z]``.  The
delay is replaced by the second-order Padé approximation of eq. (13).

Units: Table 1 gives ``V_M = 0.4017 °/m``; the model works in radians, so the
gain is converted with π/180 (see :func:`DriverParams.V_M_rad`).
"""

from dataclasses import dataclass, replace

import numpy as np
import control

from .vehicle import single_track_coefficients, single_track_ss

__all__ = ["DriverParams", "scale_driver", "pade2", "feedforward_gains", "driver_ss",
           "driver_vehicle_open_loop", "crossover", "driver_vehicle_closed_loop",
           "lateral_weights", "design_driver"]


@dataclass(frozen=True)
class DriverParams:
    """Driver parameters (paper Table 1).

    Attributes
    ----------
    tau, T_S, T_I, T_P : float [s]
        Reaction delay, feedforward lag, feedback lag, preview time.
    V_M : float [deg/m]
        Feedback gain, steering-wheel degrees per metre of predicted deviation.
    phi_r : float [deg]
        Design phase reserve (Table 1; used only for comparison).
    f_c : float [Hz]
        Design crossover frequency (Table 1: ω_c = 0.35·2π rad/s; comparison only).
    """

    tau: float = 0.2
    T_S: float = 0.2
    T_I: float = 0.7
    T_P: float = 0.7244
    V_M: float = 0.4017
    phi_r: float = 35.0
    f_c: float = 0.35

    @property
    def V_M_rad(self):
        """``V_M`` in rad/m."""
        return np.deg2rad(self.V_M)


def scale_driver(d, lam):
    """Scale times by λ_T and the gain by 1/λ_L (sec. 2.3.3), ``lam`` from scale_vehicle."""
    T = lam["T"]
    return replace(d, tau=d.tau * T, T_S=d.T_S * T, T_I=d.T_I * T, T_P=d.T_P * T,
                   V_M=d.V_M / lam["L"], f_c=d.f_c / T)


def pade2(tau):
    """Second-order Padé approximation of ``e^{-sτ}``, eq. (13).

    Returns
    -------
    G : control.TransferFunction
        ``(1 - τ/2 s + τ²/12 s²) / (1 + τ/2 s + τ²/12 s²)``.
    """
    return control.tf([tau**2 / 12.0, -tau / 2.0, 1.0], [tau**2 / 12.0, tau / 2.0, 1.0])


def feedforward_gains(vp, paper_sign_a21=False):
    """Steady steering that cancels constant ``F_y``, ``M_z`` (eq. 11 gains).

    Solves eqs. (4)-(5) in steady state with zero yaw rate:
    ``0 = a11 β + b1 δ + e1 F_y``, ``0 = a21 β + b2 δ + e2 M_z`` for δ.

    Returns
    -------
    k_dFy : float [rad/N]
    k_dMz : float [rad/(N m)]
    """
    c = single_track_coefficients(vp, paper_sign_a21)
    M = np.array([[c["a11"], c["b1"]], [c["a21"], c["b2"]]])
    Minv = np.linalg.inv(M)
    # [β, δ] = -Minv @ [e1 Fy, e2 Mz]
    return float(-Minv[1, 0] * c["e1"]), float(-Minv[1, 1] * c["e2"])


def driver_ss(d, k_dFy, k_dMz, use_rad=True):
    """Driver control law, eq. (12), as a continuous state space.

    Parameters
    ----------
    d : DriverParams
    k_dFy, k_dMz : float
        Feedforward gains (:func:`feedforward_gains`).
    use_rad : bool
        Convert V_M from deg/m to rad/m (default; False reproduces a unit slip).

    Returns
    -------
    sys : control.StateSpace
        Inputs [y_l, v_l, a_l, F_y, M_z]; output [δ] (rad); 4 states (2 lags, 2 Padé).
    """
    VM = d.V_M_rad if use_rad else d.V_M
    lag_fb = control.tf([1.0], [d.T_I, 1.0])
    lag_ff = control.tf([1.0], [d.T_S, 1.0])
    P = pade2(d.tau)
    fb = -VM * control.ss(lag_fb * P)
    ff = control.ss(lag_ff * P)
    # the prediction [1, T_P, T_P²/2] and the feedforward gains are static input maps
    Kfb = np.array([[1.0, d.T_P, d.T_P**2 / 2.0, 0.0, 0.0]])
    Kff = np.array([[0.0, 0.0, 0.0, k_dFy, k_dMz]])
    s1 = control.ss(fb.A, fb.B @ Kfb, fb.C, fb.D @ Kfb)
    s2 = control.ss(ff.A, ff.B @ Kff, ff.C, ff.D @ Kff)
    sys = control.parallel(s1, s2)
    return control.ss(sys.A, sys.B, sys.C, sys.D,
                      inputs=["y_l", "v_l", "a_l", "Fy", "Mz"], outputs=["delta"])


def driver_vehicle_open_loop(vp, d, paper_sign_a21=False, use_rad=True, pade=True):
    """Open driver-vehicle loop ``L(s)`` from steering δ back to δ (feedback part).

    ``L = V_M/(1+T_I s) · G_delay · (1 + T_P s + T_P²/2 s²) · G_{y_l δ}(s)``,
    with the loop sign removed (negative feedback).

    Returns
    -------
    L : control.TransferFunction
    """
    veh = single_track_ss(vp, paper_sign_a21)
    Gyd = control.ss2tf(veh[0, 0])  # δ -> y_l
    VM = d.V_M_rad if use_rad else d.V_M
    P = pade2(d.tau) if pade else control.tf([1.0], [1.0])
    pred = control.tf([d.T_P**2 / 2.0, d.T_P, 1.0], [1.0])
    return control.minreal(VM * control.tf([1.0], [d.T_I, 1.0]) * P * pred * Gyd, verbose=False)


def crossover(L, fmin=1e-3, fmax=1e3):
    """Gain crossover [Hz] and phase reserve [deg] of an open loop.

    Returns the first (lowest) crossover of ``|L(jω)| = 1``.

    Returns
    -------
    f_c : float [Hz]
    phi_r : float [deg]
        ``180° + arg L(j ω_c)`` (unwrapped from low frequency).
    """
    f = np.geomspace(fmin, fmax, 20000)
    Lj = np.array([complex(x) for x in np.atleast_1d(L(2j * np.pi * f))]).ravel()
    mag = np.abs(Lj)
    idx = np.nonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0))[0]
    if idx.size == 0:
        return float("nan"), float("nan")
    i = idx[0]
    w = (np.log(mag[i])) / (np.log(mag[i]) - np.log(mag[i + 1]))
    fc = float(np.exp(np.log(f[i]) + w * (np.log(f[i + 1]) - np.log(f[i]))))
    ph = np.unwrap(np.angle(Lj))
    # unwrap anchored at the low-frequency end: the double integrator gives -180°
    ph_c = ph[i] + w * (ph[i + 1] - ph[i])
    phi = np.rad2deg(ph_c) + 180.0
    phi = (phi + 180.0) % 360.0 - 180.0
    return fc, float(phi)


def driver_vehicle_closed_loop(vp, d, paper_sign_a21=False, use_rad=True, feedforward=True):
    """Closed driver-vehicle loop driven by side force and yaw moment.

    Returns
    -------
    sys : control.StateSpace
        Inputs [F_y, M_z]; outputs [y_l, v_l, a_l, r, δ]; 8 states.
    """
    veh = single_track_ss(vp, paper_sign_a21)
    kF, kM = feedforward_gains(vp, paper_sign_a21) if feedforward else (0.0, 0.0)
    drv = driver_ss(d, kF, kM, use_rad)
    # vehicle inputs [δ, Fy, Mz]; driver inputs [y_l, v_l, a_l, Fy, Mz]
    A1, B1, C1, D1 = (np.asarray(M) for M in (veh.A, veh.B, veh.C, veh.D))
    A2, B2, C2, D2 = (np.asarray(M) for M in (drv.A, drv.B, drv.C, drv.D))
    n1 = A1.shape[0]
    # δ = C2 x2 + D2 [C1[:3] x1 + D1[:3] u_v ; d], and D1[:3, 0] (δ feedthrough to a_l)
    # D2 feeds y_l, v_l, a_l: D2 = 0 for the Padé-lagged driver (strictly proper lag*Padé)
    assert np.allclose(D2, 0.0)
    A = np.block([[A1 + B1[:, :1] @ np.zeros((1, n1)), B1[:, :1] @ C2],
                  [B2[:, :3] @ C1[:3], A2 + B2[:, :3] @ D1[:3, :1] @ C2]])
    B = np.block([[B1[:, 1:]], [B2[:, :3] @ D1[:3, 1:] + B2[:, 3:]]])
    C = np.block([[C1, D1[:, :1] @ C2], [np.zeros((1, n1)), C2]])
    D = np.vstack([D1[:, 1:], np.zeros((1, 2))])
    return control.ss(A, B, C, D, inputs=["Fy", "Mz"], outputs=["y_l", "v_l", "a_l", "r", "delta"])


def lateral_weights(G_acS, G_acN, f_hz):
    """Output weights ``w_cS, w_cN`` of eq. (24) from eq. (14).

    The paper takes them from "the relative contribution of G_acS and G_acN to
    a_l" (details in Pfeiffer 2016, not available).  Here: both responses are
    projected on the phase of ``G_acS`` at the frequency where ``|G_acS|`` peaks,
    and normalised so that ``|w_cS| + |w_cN| = 1`` (assumption).

    Parameters
    ----------
    G_acS, G_acN : callable or control.LTI
        Continuous SISO responses c_S -> a_l and c_N -> a_l.
    f_hz : ndarray
        Frequency grid [Hz] over which the peak is searched.

    Returns
    -------
    w_cS, w_cN : float
    f_peak : float [Hz]
    """
    s = 2j * np.pi * np.asarray(f_hz)
    gS = np.array([complex(G_acS(x)) for x in s])
    gN = np.array([complex(G_acN(x)) for x in s])
    i = int(np.argmax(np.abs(gS)))
    ph = gS[i] / abs(gS[i])
    a, b = (gS[i] / ph).real, (gN[i] / ph).real
    n = abs(a) + abs(b)
    return float(a / n), float(b / n), float(f_hz[i])


def design_driver(vp, d, f_c=None, phi_r=None, paper_sign_a21=False):
    """Adapt preview time and gain to a vehicle (Risse's rule, sec. 2.3.2).

    Keeps ``τ``, ``T_I``, ``T_S`` and chooses ``T_P`` so that the open loop of
    :func:`driver_vehicle_open_loop` has phase reserve ``phi_r`` at ``f_c`` and
    ``V_M`` so that ``f_c`` is the crossover.

    Parameters
    ----------
    vp : VehicleParams
    d : DriverParams
        Source of τ, T_I, T_S and (defaults) the design targets f_c, φ_r.
    f_c : float [Hz], optional
    phi_r : float [deg], optional

    Returns
    -------
    d2 : DriverParams
        With the designed ``T_P`` [s] and ``V_M`` [deg/m].
    """
    from scipy.optimize import brentq

    f_c = d.f_c if f_c is None else f_c
    phi_r = d.phi_r if phi_r is None else phi_r
    w = 2.0 * np.pi * f_c
    base = replace(d, T_P=0.0, V_M=np.rad2deg(1.0))  # V_M_rad = 1
    L0 = driver_vehicle_open_loop(vp, base, paper_sign_a21)
    l0 = complex(L0(1j * w))
    need = np.deg2rad(phi_r - 180.0) - np.angle(l0)  # phase the preview must add
    need = (need + np.pi) % (2 * np.pi) - np.pi
    if not 0.0 < need < np.pi:
        raise ValueError(f"preview cannot supply {np.rad2deg(need):.1f}° of phase")

    def ang(T):
        x = w * T
        return np.angle(complex(1.0 - x**2 / 2.0, x)) - need

    T_P = brentq(ang, 1e-9, 50.0 / w)
    x = w * T_P
    gain = abs(complex(1.0 - x**2 / 2.0, x)) * abs(l0)
    return replace(d, T_P=float(T_P), V_M=float(np.rad2deg(1.0 / gain)))
