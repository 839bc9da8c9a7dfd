"""Surrogate rig: 3D square-back bluff body with Coanda blowing in a cross-wind tunnel.

Built from what Pfeiffer & King (crosswind-bluff-body-hinf) publish; every
number *not* in the paper is marked "assumed" below and in the campaign report.

Structure (paper sections in brackets)
--------------------------------------
* Geometry, slot width, tunnel speed and Reynolds number [2.2, 2.3.3].
* Actuators: three third-order SISO low passes (≈ 20 Hz) with a 7-sample input
  delay at Ts = 1 ms [4.1, eqs. 18-19] -> :mod:`gustcli.plants.actuators`.
* Actuated flow: inputs ``u* = u_a,jet / u_inf`` of the right (r), left (l) and
  upper+lower (ul) slots [eq. 20]; outputs ``ĉ_D, ĉ_S, ĉ_N`` [eq. 21].  Each output
  channel is a static nonlinear steady-state map (Figs. 6-7) of the jet
  velocities filtered by that channel's linear dynamics.  Linearised at an
  operating point this is exactly a 4-state 3x3 discrete model with the
  structure of eqs. (22)-(23): drag 2 states, side force 1, yaw moment 1.
* Steady maps [3.1, 3.2]: unactuated ``c̄_D ≈ 0.43``, ``c̄_p,b ≈ -0.12``; symmetric
  blowing reduces drag by 15 % at ``c_μ ≈ 0.02``, with the net-power optimum
  (eq. 17) at that ``c_μ``; the effect saturates with ``c_μ``.  Side force and
  yaw moment are near-linear in asymmetric blowing, leeward blowing lowers the
  yaw moment and raises the side force slightly [Fig. 7]; drag and its
  actuation effectiveness depend on ``β_w``.
* Gust [3.1, Fig. 5]: total-pressure rise from ``t* = 0``, ``β_w`` rising from
  ``t* ≈ 3`` to a peak of ≈ 10-11°, drag responding with a clear delay, side
  force fast with a small delay, yaw moment overshooting (rear-side pressures
  ≈ 1 convective time later).
* Operating points [4.2]: 181 = 4 Re_L (3e5..6e5) x 5 β_w (0..10°) x 9 symmetric
  amplitudes c_μ (0.012..0.028) + one repeat at the nominal point
  (Re_L = 4e5, β_w = 0°, c_μ = 0.02, independent noise).

Time constants are given in convective units ``t* = t u_inf / L`` and scale
with ``(Re_nom / Re)^p`` (assumed ``p = 0.3``: partly convective, partly jet and
pressure-tubing dynamics).  The spread of the model family over the operating
range is what the bound stage turns into ``l_o(ω)`` (eq. 25); the paper states
``l_o < 1`` for all ``f`` (Fig. 8c) and bounds it by eq. (26), so the ranges above
(assumed: the paper does not list the 181 points) were chosen so that the
family stays inside that published property.
"""

import functools
from dataclasses import dataclass

import numpy as np
import control
from scipy.optimize import brentq
from scipy.signal import lfilter

from gustcli.plants.actuators import actuator_bank
from gustcli.sim.signals import prbs, smooth_step, delay_signal

__all__ = [
    "RigParams",
    "INPUTS",
    "OUTPUTS",
    "slot_area_ratios",
    "momentum_coefficient",
    "symmetric_velocity",
    "drag_map_constants",
    "steady_coefficients",
    "base_pressure",
    "OperatingPoint",
    "operating_points",
    "flow_dynamics",
    "linear_flow_model",
    "gust_profile",
    "FlowRig",
    "prbs_run",
    "prbs_runs",
    "natural_gust_run",
    "CrosswindPlant",
    "tunnel_driver_vehicle",
    "lateral_response",
    "output_matrix",
    "steady_outputs",
    "gust_experiment",
    "overall_plant",
    "actuator_freqresp",
]

INPUTS = ("r", "l", "ul")  # right (windward), left (leeward), upper+lower slots
OUTPUTS = ("cD", "cS", "cN")


@dataclass(frozen=True)
class RigParams:
    """Every constant of the surrogate rig, with its source.

    Attributes (units)
    ------------------
    L, H, W, L_wb, w_s : float [m]
        Body length, height, width, wheelbase, slot width (paper sec. 2.2).
    v_nom : float [m/s]
        Free-stream velocity at ``Re_nom`` (sec. 2.3.3: 15.2 m/s at Re_L = 4e5).
    Re_nom : float
        Nominal Reynolds number (sec. 2.3.3, 4.3).
    dt : float [s]
        Sampling period (sec. 2.2: 1 kHz).
    delay : int [samples]
        Actuator input delay (sec. 4.1: n0 = 7).
    act_bw : tuple [Hz]
        Actuator -3 dB frequencies (sec. 4.1 "≈ 20 Hz"; ±0.5 Hz spread assumed).
    cD0, cpb0 : float
        Unactuated drag and base-pressure coefficients at β_w = 0 (sec. 3.1).
    cmu_opt, drag_red_opt : float
        Symmetric momentum coefficient of the net-power optimum and the drag
        reduction there (sec. 3.2, Fig. 6: c_μ ≈ 0.02, 15 %).
    re_exp_cd : float
        Re exponent of the unactuated drag (assumed; Fig. 6 curves lie close).
    re_slope_eff : float
        Relative change of actuation effectiveness per unit ``Re/Re_nom - 1`` (assumed).
    k_beta_cd : float [1/deg²]
        Quadratic drag rise with β_w (assumed; drag rises during the gust, Fig. 5).
    eff_beta : tuple [1/deg]
        Change of the drag effectiveness of the r, l, ul slots per degree of β_w
        (assumed: windward slot loses, leeward gains; Fig. 7d "depends on β_w").
    cS_beta, cN_beta : float [1/deg]
        Side-force and yaw-moment slopes (assumed; Fig. 5 values not in the text).
    kS, kN : float [1 / unit u*]
        Side-force and yaw-moment sensitivity to ``u*_l - u*_r`` (assumed signs from
        Fig. 7e-f: leeward blowing lowers c_N, raises c_S slightly).
    kN_beta, kN_re : float
        Relative change of kN, kS per degree β_w and per unit ``Re_nom/Re - 1`` (assumed).
    tau_D, tau_S, tau_N : float [t*]
        Actuation-path time constants in convective units (assumed).
    tau_re_exp : float
        Exponent p of the Re scaling of the time constants (assumed).
    tau_gD, delay_gD, tau_gS, rear_frac_S, rear_frac_N, rear_delay : float [t*]
        Gust-path dynamics (Fig. 5 description; values assumed).
    pt_peak : float
        Peak total-pressure rise p'_t / p̄_t of the gust front (assumed).
    noise_y : tuple
        Sensor-noise std of ĉ_D, ĉ_S, ĉ_N (assumed).
    noise_u : float
        Noise std of the measured jet velocities (assumed).
    u_max : float
        Largest normalised blowing velocity (assumed, from c_μ ≤ 0.063 at 20 m/s).
    """

    L: float = 0.4065
    H: float = 0.160
    W: float = 0.115
    L_wb: float = 0.230
    w_s: float = 0.3e-3
    v_nom: float = 15.2
    Re_nom: float = 4e5
    dt: float = 1e-3
    delay: int = 7
    act_bw: tuple = (19.5, 20.0, 20.5)
    cD0: float = 0.43
    cpb0: float = -0.12
    cmu_opt: float = 0.02
    drag_red_opt: float = 0.15
    re_exp_cd: float = -0.05
    re_slope_eff: float = 0.25
    k_beta_cd: float = 1.5e-3
    eff_beta: tuple = (-0.05, 0.02, -0.01)
    cS_beta: float = 0.035
    cN_beta: float = 0.012
    kS: float = 0.012
    kN: float = 0.05
    kN_beta: float = 0.05
    kN_re: float = 0.15
    tau_D: tuple = (1.5, 0.4)
    tau_S: float = 0.5
    tau_N: float = 0.7
    tau_re_exp: float = 0.3
    tau_gD: float = 3.0
    delay_gD: float = 2.0
    tau_gS: float = 0.3
    rear_frac_S: float = 0.3
    rear_frac_N: float = 0.3
    rear_delay: float = 1.0
    pt_peak: float = 0.04
    noise_y: tuple = (5.0e-4, 3.0e-4, 3.0e-4)
    noise_u: float = 2.0e-3
    u_max: float = 3.0

    @property
    def A_B(self):
        """Cross-sectional area H*W [m²]."""
        return self.H * self.W

    @property
    def nu(self):
        """Kinematic viscosity [m²/s] implied by v_nom at Re_nom."""
        return self.v_nom * self.L / self.Re_nom

    def u_inf(self, Re):
        """Free-stream velocity [m/s] at Reynolds number ``Re``."""
        return Re * self.nu / self.L

    def t_conv(self, Re):
        """Convective time L / u_inf [s]."""
        return self.L / self.u_inf(Re)


def slot_area_ratios(p=RigParams()):
    """Slot-area ratios ``A_a,j / A_B`` of the r, l, ul slots, shape (3,).

    Side slots span the height H, the upper+lower pair spans 2 W (assumed from
    the geometry of Fig. 2 with the published slot width w_s = 0.3 mm).
    """
    return np.array([p.w_s * p.H, p.w_s * p.H, 2.0 * p.w_s * p.W]) / p.A_B


def momentum_coefficient(u, p=RigParams()):
    """Per-slot momentum coefficients, eq. (3): ``c_μ,j = A_a,j u*_j² / A_B``.

    Parameters
    ----------
    u : array_like, shape (..., 3)
        Normalised jet velocities ``u_a,j / u_inf``.

    Returns
    -------
    cmu : ndarray, shape (..., 3)
    """
    return slot_area_ratios(p) * np.asarray(u, dtype=float) ** 2


def symmetric_velocity(cmu, p=RigParams()):
    """Equal jet velocity ``u*`` on all slots giving a total ``c_μ`` (eq. 3 inverted)."""
    return np.sqrt(np.asarray(cmu, dtype=float) / slot_area_ratios(p).sum())


def drag_map_constants(p=RigParams()):
    """Saturation constants ``(Δ_max, c_0)`` of the symmetric drag map.

    The symmetric map is ``c_D / c_D0 = 1 - Δ_max (1 - exp(-c_μ / c_0))`` (saturating,
    sec. 3.2).  Its two constants follow from two published facts of Fig. 6: a
    15 % reduction at ``c_μ = 0.02`` and the maximum of the eq.-(17) net power
    savings at that ``c_μ``.  The *value* of the net savings there is then a
    prediction of eq. (17), not an input.

    Returns
    -------
    dmax, c0 : float
    """
    a_tot = slot_area_ratios(p).sum()
    c = p.cmu_opt
    # jet power / P0 for symmetric blowing: a_tot u*^3 / cD0 = a_tot^-1/2 c^3/2 / cD0
    dP = 1.5 * np.sqrt(c / a_tot) / p.cD0  # d(P_jet/P0)/dc_μ at c
    ratio = dP * c / p.drag_red_opt  # = x / (e^x - 1) with x = c / c0

    x = brentq(lambda x: x / np.expm1(x) - ratio, 1e-6, 50.0)
    c0 = c / x
    dmax = p.drag_red_opt / (-np.expm1(-x))
    return float(dmax), float(c0)


def _eff(Re, p):
    return 1.0 + p.re_slope_eff * (np.asarray(Re) / p.Re_nom - 1.0)


def steady_coefficients(Re, beta, u, p=RigParams()):
    """Steady-state force/moment coefficients (maps of Figs. 6-7).

    Parameters
    ----------
    Re : float or array_like
        Reynolds number ``Re_L``.
    beta : float or array_like
        Cross-wind angle β_w [deg].
    u : array_like, shape (..., 3)
        Normalised jet velocities of the r, l, ul slots.

    Returns
    -------
    c : ndarray, shape (..., 3)
        ``[c_D, c_S, c_N]`` (eq. 1; c_N referred to L_wb).
    """
    args = _map_args(Re, beta, u)
    return np.stack(np.broadcast_arrays(*(f(*args, p) for f in _CHANNEL_MAPS)), axis=-1)


def _map_args(Re, beta, u):
    """``(Re, Re_s, beta, u)`` of the channel maps: ``Re`` with a trailing axis against ``u``'s slots, ``Re_s``
    without."""
    u = np.asarray(u, dtype=float)
    Re = np.asarray(Re, dtype=float)[..., None] if np.ndim(Re) else float(Re)
    Re_s = Re[..., 0] if np.ndim(Re) else Re
    return Re, Re_s, np.asarray(beta, dtype=float), u


def _drag_map(Re, Re_s, beta, u, p):
    """``c_D`` of :func:`steady_coefficients` (saturating per-edge effectiveness, Fig. 6)."""
    b = beta[..., None] if beta.ndim else float(beta)
    dmax, c0 = drag_map_constants(p)
    a = slot_area_ratios(p)
    share = a / a.sum()
    e_beta = 1.0 + np.asarray(p.eff_beta) * b
    eff = _eff(Re, p)
    # per-edge saturating effectiveness; symmetric blowing gives 1 - exp(-c_μ/c0)
    sat = -np.expm1(-a.sum() * u**2 / (c0 * eff))
    red = dmax * eff * np.sum(share * e_beta * sat, axis=-1)
    cD_nat = p.cD0 * (Re_s / p.Re_nom) ** p.re_exp_cd * (1.0 + p.k_beta_cd * beta**2)
    return cD_nat * (1.0 - red)


def _kfac(Re_s, beta, p):
    return (1.0 + p.kN_beta * beta) * (1.0 + p.kN_re * (p.Re_nom / Re_s - 1.0))


def _side_map(Re, Re_s, beta, u, p):
    """``c_S`` of :func:`steady_coefficients` (near-linear in ``u*_l - u*_r``, Fig. 7)."""
    asym = u[..., 1] - u[..., 0]
    return p.cS_beta * beta + p.kS * _kfac(Re_s, beta, p) * asym


def _yaw_map(Re, Re_s, beta, u, p):
    """``c_N`` of :func:`steady_coefficients` (leeward blowing lowers it, Fig. 7)."""
    asym = u[..., 1] - u[..., 0]
    return p.cN_beta * beta - p.kN * _kfac(Re_s, beta, p) * asym * (1.0 - 0.03 * asym)


_CHANNEL_MAPS = (_drag_map, _side_map, _yaw_map)


def base_pressure(cD, cD_nat, p=RigParams()):
    """Base-pressure coefficient tied to drag (Fig. 6: ``c_p,b`` mirrors ``c_D``).

    ``c_p,b = c_p,b0 + (c_D,nat - c_D)`` (base area ≈ A_B; assumed).
    """
    return p.cpb0 + (np.asarray(cD_nat) - np.asarray(cD))


@dataclass(frozen=True)
class OperatingPoint:
    """One identification operating point."""

    index: int
    Re: float
    beta: float  # deg
    cmu: float  # total symmetric momentum coefficient
    repeat: int = 0

    def as_row(self):
        """Fan-out row dict (TOML scalars only)."""
        return {"op": self.index, "Re": self.Re, "beta": self.beta, "cmu": self.cmu,
                "repeat": self.repeat}


def operating_points(Re=(3e5, 4e5, 5e5, 6e5), beta=(0.0, 2.5, 5.0, 7.5, 10.0),
                     cmu=tuple(np.round(np.arange(0.012, 0.0281, 0.002), 4)),
                     nominal=(4e5, 0.0, 0.02), repeats=1):
    """The 181 operating points of sec. 4.2 (grid assumed, count published).

    Returns
    -------
    ops : list of OperatingPoint
        Grid points in (Re, beta, cmu) order, then ``repeats`` repeats of the nominal.
    nominal_index : int
        Index of the nominal grid point (Re_L = 4e5, β_w = 0, c_μ = 0.02).
    """
    ops = []
    nom = None
    for R in Re:
        for b in beta:
            for c in cmu:
                if (R, b, round(c, 4)) == (nominal[0], nominal[1], round(nominal[2], 4)):
                    nom = len(ops)
                ops.append(OperatingPoint(len(ops), float(R), float(b), float(c)))
    for k in range(repeats):
        ops.append(OperatingPoint(len(ops), float(nominal[0]), float(nominal[1]),
                                  float(nominal[2]), repeat=k + 1))
    return ops, nom


def _channel_tf(Re, p):
    """Continuous unit-DC transfer functions of the D, S, N actuation paths."""
    tc = p.t_conv(p.Re_nom) * (p.Re_nom / Re) ** p.tau_re_exp
    t1, t2 = (tc * t for t in p.tau_D)
    gD = control.tf([1.0], np.polymul([t1, 1.0], [t2, 1.0]))
    gS = control.tf([1.0], [p.tau_S * tc, 1.0])
    gN = control.tf([1.0], [p.tau_N * tc, 1.0])
    return gD, gS, gN


def flow_dynamics(Re, p=RigParams()):
    """Discrete (ZOH) unit-DC actuation-path dynamics of the three output channels.

    Returns
    -------
    filters : list of 3 tuples (num, den)
        z-domain coefficients (numerator aligned with denominator) for D, S, N.
    """
    out = []
    for g in _channel_tf(Re, p):
        gd = control.c2d(g, p.dt, "zoh")
        num = np.atleast_1d(np.squeeze(gd.num[0][0]))
        den = np.atleast_1d(np.squeeze(gd.den[0][0]))
        num = np.concatenate([np.zeros(len(den) - len(num)), num])
        out.append((num / den[0], den / den[0]))
    return out


@functools.lru_cache(maxsize=64)
def _flow_filters(Re, p):
    """:func:`flow_dynamics` as read-only arrays, computed once per (Re, p) and process (every run of an
    acquisition stage shares its Re_L)."""
    out = []
    for num, den in flow_dynamics(Re, p):
        num.flags.writeable = False
        den.flags.writeable = False
        out.append((num, den))
    return tuple(out)


def _jacobian(Re, beta, u0, p, h=1e-5):
    J = np.empty((3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        J[:, j] = (steady_coefficients(Re, beta, u0 + e, p)
                   - steady_coefficients(Re, beta, u0 - e, p)) / (2 * h)
    return J


def linear_flow_model(op, p=RigParams()):
    """Exact local linearisation of the rig flow at an operating point (eqs. 22-23).

    Parameters
    ----------
    op : OperatingPoint

    Returns
    -------
    sys : control.StateSpace
        Discrete, dt = p.dt, 4 states, 3 inputs (u* r, l, ul), 3 outputs
        (ĉ_D, ĉ_S, ĉ_N), D = 0; deviation variables around the operating point.
    """
    u0 = np.full(3, symmetric_velocity(op.cmu, p))
    J = _jacobian(op.Re, op.beta, u0, p)
    blocks = []
    for k, g in enumerate(_channel_tf(op.Re, p)):
        gd = control.c2d(control.ss(g), p.dt, "zoh")
        blocks.append(control.ss(gd.A, gd.B @ J[k:k + 1, :], gd.C, np.zeros((1, 3)), p.dt))
    sys = control.append(*blocks)  # 3 blocks -> 9 inputs; recombine into 3
    Bsum = np.asarray(sys.B).reshape(sys.nstates, 3, 3).sum(axis=1)
    return control.ss(sys.A, Bsum, sys.C, np.zeros((3, 3)), p.dt)


def gust_profile(t, Re=4e5, beta_peak=10.0, p=RigParams(), t_start=0.0):
    """Cross-wind gust time course of Fig. 5 (sec. 3.1).

    The total pressure rises from ``t* = 0`` to its maximum at ``t* ≈ 3`` and relaxes
    to the steady cross-wind value ``1/cos²β - 1``; ``β_w`` starts at ``t* ≈ 3``,
    rises over 6 convective times to ``beta_peak`` at ``t* ≈ 9`` and settles 5 %
    lower (shape assumed, timing from the text).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Time [s]; the gust front arrives at ``t_start``.
    Re : float
        Reynolds number (sets u_inf and hence t*).
    beta_peak : float
        Peak cross-wind angle [deg].

    Returns
    -------
    beta : ndarray, shape (N,)
        Cross-wind angle [deg].
    pt : ndarray, shape (N,)
        Normalised total-pressure fluctuation p'_t / p̄_t.
    """
    ts = (np.asarray(t, dtype=float) - t_start) / p.t_conv(Re)
    beta = beta_peak * smooth_step(ts, 3.0, 6.0) * (1.0 - 0.05 * smooth_step(ts, 9.0, 10.0))
    plateau = 1.0 / np.cos(np.deg2rad(beta)) ** 2 - 1.0
    bump = p.pt_peak * smooth_step(ts, 0.0, 3.0) * (1.0 - smooth_step(ts, 3.0, 6.0))
    return beta, bump + plateau


def _lag(x, tau_s, dt):
    """First-order lag (ZOH) of a sampled signal starting in steady state."""
    a = np.exp(-dt / tau_s)
    y, _ = lfilter([0.0, 1.0 - a], [1.0, -a], x, zi=[a * x[0]])
    return y


class FlowRig:
    """Time-stepping actuated-flow rig at one Reynolds number for a given gust.

    The gust path (β_w and p'_t histories) is exogenous and filtered once,
    vectorised; the actuation path is stepped sample by sample so that the rig
    can sit in a feedback loop (see :func:`gustcli.sim.closed_loop.simulate_loop`).

    Parameters
    ----------
    Re : float
        Reynolds number.
    beta : ndarray, shape (N,)
        Cross-wind angle history [deg].
    pt : ndarray, shape (N,)
        Total-pressure fluctuation p'_t / p̄_t.
    u_init : array_like, shape (3,)
        Jet velocities before the record (steady state).
    p : RigParams
    """

    def __init__(self, Re, beta, pt, u_init, p=RigParams()):
        self.p = p
        self.Re = float(Re)
        dt = p.dt
        tc = p.t_conv(Re)
        beta = np.asarray(beta, dtype=float)
        n_rear = int(round(p.rear_delay * tc / dt))
        bf = _lag(beta, p.tau_gS * tc, dt)
        br = delay_signal(bf, n_rear)
        bD = _lag(delay_signal(beta, int(round(p.delay_gD * tc / dt))), p.tau_gD * tc, dt)
        bS = (1.0 - p.rear_frac_S) * bf + p.rear_frac_S * br
        bN = (1.0 + p.rear_frac_N) * bf - p.rear_frac_N * br
        self.beta_ch = np.stack([bD, bS, bN], axis=1)  # (N, 3) per output channel
        self.qfac = 1.0 + np.asarray(pt, dtype=float)
        self.filters = _flow_filters(float(Re), p)
        self.u_init = np.asarray(u_init, dtype=float)
        self.reset()

    def reset(self):
        """Return to the steady state at ``u_init`` (filter states in deviation form)."""
        self.k = 0
        # direct-form II transposed states: per channel, per input
        self.z = [np.zeros((len(den) - 1, 3)) for (_, den) in self.filters]

    def _current_filtered(self):
        """Inputs seen by each output channel at the current sample, (3 ch, 3 inputs).

        The ZOH filters are strictly proper (num[0] = 0), so this depends on past
        inputs only.
        """
        out = np.empty((3, 3))
        for c, (num, den) in enumerate(self.filters):
            z = self.z[c]
            out[c] = self.u_init + (z[0] if len(z) else 0.0)
        return out

    def output(self):
        """Noise-free ``[c_D, c_S, c_N]`` at the current sample, shape (3,)."""
        uf = self._current_filtered()
        k = min(self.k, len(self.qfac) - 1)
        c = np.array([steady_coefficients(self.Re, self.beta_ch[k, i], uf[i], self.p)[i]
                      for i in range(3)])
        return c * self.qfac[k]

    def update(self, u):
        """Advance one sample with jet velocities ``u`` (shape (3,)) at the current sample."""
        du = np.asarray(u, dtype=float) - self.u_init
        for c, (num, den) in enumerate(self.filters):
            z = self.z[c]
            y = num[0] * du + (z[0] if len(z) else 0.0)
            for i in range(len(z) - 1):
                z[i] = z[i + 1] + num[i + 1] * du - den[i + 1] * y
            if len(z):
                z[-1] = num[-1] * du - den[-1] * y
        self.k += 1

    def step(self, u):
        """``output()`` then ``update(u)``; returns the coefficients at the current sample."""
        c = self.output()
        self.update(u)
        return c

    def run(self, u):
        """Open-loop response to a whole jet-velocity record (vectorised).

        Parameters
        ----------
        u : ndarray, shape (N, 3)
            Jet velocities; the record starts in steady state at ``u_init``.

        Returns
        -------
        c : ndarray, shape (N, 3)
        """
        u = np.asarray(u, dtype=float)
        du = u - self.u_init
        c = np.empty((len(u), 3))
        for i, (num, den) in enumerate(self.filters):
            uf = self.u_init + lfilter(num, den, du, axis=0)
            # channel i of steady_coefficients only (the same expressions; the other two maps were discarded)
            c[:, i] = _CHANNEL_MAPS[i](*_map_args(self.Re, self.beta_ch[:, i], uf), self.p)
        return c * self.qfac[:, None]


@functools.lru_cache(maxsize=8)
def _actuator_bank(act_bw, delay, dt):
    """The rig's actuator bank (stateless), built once per process: its three brentq-placed models cost
    more than a whole 60 s PRBS run of the flow."""
    return actuator_bank(tuple(act_bw), delay=delay, dt=dt)


@functools.lru_cache(maxsize=8)
def _actuator_ss(act_bw, delay, dt):
    """``_actuator_bank(...).ss()``, the bank with its delay as one state space (built once per process)."""
    return _actuator_bank(act_bw, delay, dt).ss()


def _bank_args(p):
    return tuple(p.act_bw), int(p.delay), float(p.dt)


def prbs_run(op, *, duration=20.0, amplitude=0.15, clock=2, seed=0, p=RigParams()):
    """PRBS identification experiment at one operating point (sec. 4.1-4.2).

    Three mutually shifted PRBS of ``± amplitude`` (normalised velocity) around the
    symmetric operating velocity are sent to the actuators; the measured jet
    velocities (actuator outputs) and surrogate coefficients, both with sensor
    noise, are recorded at 1 kHz.

    Parameters
    ----------
    op : OperatingPoint
    duration : float
        Record length [s].
    amplitude : float
        PRBS amplitude in u* (assumed 0.15 ≈ 10 % of the nominal u*).
    clock : int
        PRBS samples per bit (2 -> flat to ≈ 200 Hz; slower clocks leave the
        identified models unreliable above ≈ 60 Hz, where l_o then exceeds 1).
    seed : int
        Base seed; the run seed is derived from it and ``op.index``.

    Returns
    -------
    run : dict
        ``t`` (N,) [s]; ``u`` (N, 3) measured jet velocities; ``u_des`` (N, 3);
        ``y`` (N, 3) measured ``ĉ_D, ĉ_S, ĉ_N``; ``inputs``, ``outputs`` names;
        ``op`` the operating point row.
    """
    n = int(round(duration / p.dt))
    t = np.arange(n) * p.dt
    rs = np.random.SeedSequence([int(seed), int(op.index), 181])
    s_prbs, s_noise = rs.spawn(2)
    seeds = s_prbs.generate_state(3)
    u0 = float(symmetric_velocity(op.cmu, p))
    u_des = np.stack([prbs(n, clock=clock, nbits=12, seed=int(s), amplitude=amplitude, offset=u0)
                      for s in seeds], axis=1)
    u_des[0] = u0  # start from steady state
    u_jet = _actuator_bank(*_bank_args(p)).simulate(u_des)
    rig = FlowRig(op.Re, np.full(n, op.beta), np.zeros(n), np.full(3, u0), p)
    c = rig.run(u_jet)
    rng = np.random.default_rng(s_noise)
    y = c + rng.standard_normal((n, 3)) * np.asarray(p.noise_y)
    um = u_jet + rng.standard_normal((n, 3)) * p.noise_u
    return {"t": t, "u": um, "u_des": u_des, "y": y, "inputs": INPUTS, "outputs": OUTPUTS,
            "op": op.as_row()}


def prbs_runs(ops=None, **kw):
    """PRBS runs at every operating point (181 by default), in ``ops`` order.

    Parameters
    ----------
    ops : list of OperatingPoint, optional
        Default :func:`operating_points`.
    **kw
        Passed to :func:`prbs_run`.

    Returns
    -------
    runs : list of dict
    """
    if ops is None:
        ops, _ = operating_points()
    return [prbs_run(op, **kw) for op in ops]


def natural_gust_run(t, Re=4e5, beta_peak=10.0, p=RigParams(), seed=None):
    """Unactuated (natural) response to the gust of :func:`gust_profile`.

    Returns
    -------
    run : dict
        ``t``, ``beta`` [deg], ``pt``, ``c`` (N, 3) noise-free coefficients,
        ``y`` (N, 3) with sensor noise if ``seed`` is given (else equal to ``c``).
    """
    beta, pt = gust_profile(t, Re, beta_peak, p)
    rig = FlowRig(Re, beta, pt, np.zeros(3), p)
    c = rig.run(np.zeros((len(t), 3)))
    y = c.copy()
    if seed is not None:
        y += np.random.default_rng(seed).standard_normal(c.shape) * np.asarray(p.noise_y)
    return {"t": np.asarray(t), "beta": beta, "pt": pt, "c": c, "y": y}


class CrosswindPlant:
    """Actuators + actuated flow + measurement, with ``output()/update(u)`` for
    :func:`gustcli.sim.closed_loop.simulate_loop`.

    Input: desired normalised blowing velocities (3,), clipped at the actuator to
    ``[0, u_max]`` upstream by the loop.  Output: measured ``y = C_y ĉ + noise``
    (eq. 24 with ``C_y = [[1,0,0],[0,w_cS,w_cN]]``); the noise-free coefficients
    and jet velocities of every sample are kept in ``history``.

    Parameters
    ----------
    Re : float
    beta, pt : ndarray, shape (N,)
        Gust histories (:func:`gust_profile`).
    u_init : array_like, shape (3,)
        Steady desired = jet velocity before the record.
    Cy : ndarray, shape (q, 3)
        Output combination.
    seed : int or None
        Sensor-noise seed (None: noise-free).
    """

    def __init__(self, Re, beta, pt, u_init, Cy, p=RigParams(), seed=None):
        from gustcli.sim.closed_loop import DiscreteSS

        self.p = p
        u_init = np.asarray(u_init, dtype=float)
        self.flow = FlowRig(Re, beta, pt, u_init, p)
        bank = _actuator_ss(*_bank_args(p))
        # steady actuator state for constant input u_init: x = (I - A)^-1 B u
        A, B = np.asarray(bank.A), np.asarray(bank.B)
        x0 = np.linalg.solve(np.eye(A.shape[0]) - A, B @ u_init)
        self.act = DiscreteSS(bank, x0)
        self.Cy = np.asarray(Cy, dtype=float)
        n = len(beta)
        self.noise = (np.zeros((n, 3)) if seed is None else
                      np.random.default_rng(seed).standard_normal((n, 3)) * np.asarray(p.noise_y))
        self.k = 0
        self.hist_c = np.empty((n, 3))
        self.hist_u = np.empty((n, 3))

    def output(self):
        """Measured ``y[k]`` (q,)."""
        k = self.k
        self.u_jet = self.act.C @ self.act.x  # D = 0
        self.c = self.flow.output()
        self.hist_c[k] = self.c
        self.hist_u[k] = self.u_jet
        return self.Cy @ (self.c + self.noise[k])

    def update(self, u):
        """Advance with desired blowing velocities ``u[k]`` (3,)."""
        self.flow.update(self.u_jet)
        self.act.x = self.act.A @ self.act.x + self.act.B @ np.asarray(u, dtype=float)
        self.k += 1


# ---- model support system: driver-vehicle real-time simulation (sec. 2.3) -------------------

def tunnel_driver_vehicle(p=RigParams(), *, driver="designed", paper_sign_a21=False, rho=1.2,
                          f_grid=None):
    """Driver-vehicle loop of Table 1 scaled to the tunnel (sec. 2.3.3) and eq. (14).

    Parameters
    ----------
    driver : {"designed", "table1"}
        ``"table1"`` uses Table 1's T_P and V_M (converted °/m -> rad/m);
        ``"designed"`` keeps τ, T_I, T_S and re-derives T_P, V_M for this vehicle
        model so that f_c = 0.35 Hz, φ_r = 35° (Table 1's design targets, Risse's
        rule), see the report notes for why.
    paper_sign_a21 : bool
        Use eq. (6)'s printed sign of a21 (default: the physical sign).
    rho : float [kg/m³]
        Air density (assumed 1.2).

    Returns
    -------
    dv : dict
        ``vehicle``/``driver`` (tunnel scale), ``vehicle_real``/``driver_real``,
        ``lam`` scale factors, ``crossover_real`` and ``crossover_tunnel``
        (f_c [Hz], φ_r [deg]), ``table1_crossover_real`` (literal Table 1),
        ``sys`` continuous closed loop, inputs [c_S, c_N], outputs
        [y_l, v_l, a_l, r, δ] (tunnel units), ``w_cS``, ``w_cN``, ``f_weight``,
        ``q_bar``.
    """
    from gustcli.plants.vehicle import VehicleParams, scale_vehicle, aero_disturbance
    from gustcli.plants.driver import (DriverParams, design_driver, scale_driver, crossover,
                                 driver_vehicle_open_loop, driver_vehicle_closed_loop,
                                 lateral_weights)

    vr, dr = VehicleParams(), DriverParams()
    table1 = crossover(driver_vehicle_open_loop(vr, dr, paper_sign_a21))
    if driver == "designed":
        dr = design_driver(vr, dr, paper_sign_a21=paper_sign_a21)
    elif driver != "table1":
        raise ValueError("driver must be 'designed' or 'table1'")
    vm, lam = scale_vehicle(vr, p.L, p.v_nom)
    dm = scale_driver(dr, lam)
    cl = driver_vehicle_closed_loop(vm, dm, paper_sign_a21)
    q_bar = 0.5 * rho * p.v_nom**2
    M = aero_disturbance(vm, q_bar, p.A_B, p.L_wb)  # [c_S, c_N] -> [F_y, M_z] (eqs. 1, 9)
    sys = cl * control.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), M)
    f = np.geomspace(0.05, 50.0, 600) if f_grid is None else f_grid
    wS, wN, fw = lateral_weights(sys[2, 0], sys[2, 1], f)
    return {"vehicle": vm, "driver": dm, "vehicle_real": vr, "driver_real": dr, "lam": lam,
            "crossover_real": crossover(driver_vehicle_open_loop(vr, dr, paper_sign_a21)),
            "crossover_tunnel": crossover(driver_vehicle_open_loop(vm, dm, paper_sign_a21)),
            "table1_crossover_real": table1, "sys": sys, "w_cS": wS, "w_cN": wN,
            "f_weight": fw, "q_bar": q_bar}


def lateral_response(sys, dt, cS, cN):
    """Lateral motion of the driver-vehicle model for coefficient histories.

    Parameters
    ----------
    sys : control.StateSpace
        Continuous, inputs [c_S, c_N] (from :func:`tunnel_driver_vehicle`).
    dt : float [s]
    cS, cN : ndarray, shape (N,)

    Returns
    -------
    out : dict
        ``y_l`` [m], ``v_l`` [m/s], ``a_l`` [m/s²], ``r`` yaw rate [rad/s], ``delta`` [rad].
    """
    from scipy.signal import dlsim

    sd = control.c2d(sys, dt, "zoh")
    A, B, C, D = (np.asarray(M) for M in (sd.A, sd.B, sd.C, sd.D))
    _, y, _ = dlsim((A, B, C, D, dt), np.column_stack([cS, cN]))
    return dict(zip(("y_l", "v_l", "a_l", "r", "delta"), y.T))


def output_matrix(w_cS, w_cN):
    """``C_y`` of eq. (24): ``y = [ĉ_D, w_cS ĉ_S + w_cN ĉ_N]``, shape (2, 3)."""
    return np.array([[1.0, 0.0, 0.0], [0.0, w_cS, w_cN]])


def steady_outputs(beta, u, Cy, Re=4e5, p=RigParams()):
    """Steady ``[y_1, y_2]`` of the rig (maps of Figs. 6-7 through eq. 24)."""
    c = steady_coefficients(Re, beta, u, p)
    qf = 1.0 / np.cos(np.deg2rad(beta)) ** 2  # steady total-pressure factor of the gust plateau
    return Cy @ (c * qf)


def gust_experiment(K, Cy, r1_table, k_ref, *, t, Re=4e5, beta_peak=10.0, u_op=None,
                    f_F=1.2, seed=1, p=RigParams(), anti_windup="none", aw_rho=1.0):
    """Cross-wind gust with closed-loop AFC (sec. 6, Fig. 12) on the rig.

    Parameters
    ----------
    K : control.StateSpace
        Discrete controller (3 outputs, 2 inputs), ``u = u_op + K (r - y)``.
    Cy : ndarray, shape (2, 3)
    r1_table : tuple (beta, r1)
        Drag set-point look-up (Fig. 11, version 2).
    k_ref : float
        Reference-filter gain (eq. 36).
    t : ndarray, shape (N,)
        Time [s], gust front at t = 0; the loop runs in steady state before.
    u_op : array_like, shape (3,), optional
        Operating blowing velocities (default symmetric c_μ = 0.02).
    anti_windup : {"none", "observer"}
        ``"observer"``: the controller runs in the observer (back-calculation) form of
        :func:`gustcli.sim.closed_loop.simulate_loop` with the gain of
        :func:`gustcli.sim.closed_loop.observer_antiwindup_gain` (``aw_rho``) while the
        blowing limits ``[0, u_max]`` are active; ``"none"``: unprotected loop.

    Returns
    -------
    run : dict
        ``t``, ``beta``, ``pt``, ``r`` (N, 2), ``y`` (N, 2) measured, ``c`` (N, 3)
        true coefficients, ``u`` (N, 3) desired, ``u_jet`` (N, 3), ``saturated``.
    """
    from gustcli.sim.closed_loop import observer_antiwindup_gain, simulate_loop
    from gustcli.synth.reference import reference_filter, lookup

    if anti_windup not in ("none", "observer"):
        raise ValueError(f"anti_windup={anti_windup!r}; expected 'none' or 'observer'")

    u_op = np.full(3, symmetric_velocity(0.02, p)) if u_op is None else np.asarray(u_op, float)
    beta, pt = gust_profile(t, Re, beta_peak, p)
    F = reference_filter(k_ref, f_F, p.dt)
    num = np.atleast_1d(np.squeeze(F.num[0][0]))
    den = np.atleast_1d(np.squeeze(F.den[0][0]))
    num = np.concatenate([np.zeros(len(den) - len(num)), num])
    r2 = lfilter(num, den, beta)
    r1 = lookup(r1_table[0], r1_table[1], beta)
    r = np.column_stack([r1, r2])
    plant = CrosswindPlant(Re, beta, pt, u_op, Cy, p, seed=seed)
    L = observer_antiwindup_gain(K, aw_rho) if anti_windup == "observer" else None
    out = simulate_loop(plant, K, r, u0=u_op, u_min=0.0, u_max=p.u_max, aw_gain=L)
    return {"t": np.asarray(t), "beta": beta, "pt": pt, "r": r, "y": out["y"], "c": plant.hist_c,
            "u": out["u"], "u_jet": plant.hist_u, "saturated": out["saturated"]}


def overall_plant(A, B, C, D, Cy, p=RigParams(), delay=None):
    """Plant for control design (sec. 4.3): actuators (with delay) in series with a
    flow model, outputs combined by eq. (24).

    Parameters
    ----------
    A, B, C, D : ndarray
        Discrete flow model (jet velocities -> ĉ_D, ĉ_S, ĉ_N), dt = p.dt.
    Cy : ndarray, shape (2, 3)
    delay : array_like of int, shape (3,), optional
        Extra input delays of the flow model [samples].

    Returns
    -------
    G : control.StateSpace
        Discrete, 3 inputs (desired blowing velocities), 2 outputs (y_1, y_2).
    """
    from gustcli.plants.actuators import with_input_delay

    flow = control.ss(A, B, np.asarray(Cy) @ np.asarray(C), np.asarray(Cy) @ np.asarray(D), p.dt)
    if delay is not None and np.any(np.asarray(delay)):
        flow = with_input_delay(flow, delay)
    return control.series(_actuator_ss(*_bank_args(p)), flow)


def actuator_freqresp(freq_hz, p=RigParams()):
    """Frequency response of the actuator bank incl. delay, shape (F, 3, 3) (diagonal)."""
    from gustcli.ident.freqresp import freqresp_ss

    s = _actuator_ss(*_bank_args(p))
    return freqresp_ss(s.A, s.B, s.C, s.D, p.dt, freq_hz)
