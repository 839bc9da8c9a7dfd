"""Surrogate rig of the IAWTM half-span wing in the NASA TDT (campaign tdt2025, issue 5).

The tunnel data are not public.  This module builds a deterministic modal
aeroservoelastic (ASE) surrogate from what the paper (iawtm-tdt2025-gla) publishes:

* modes 1-5: the aeroelastic frequencies of Table 2 at each flight condition,
  modes 6-12: the GVT frequencies of Table 1 (the "higher modes" a design must drop);
* aerodynamic lag states (eq. 31/36 structure): R.T. Jones's two-pole approximation of
  the Theodorsen function, one lag state per mode per pole, poles ``b_j V / b``;
* three hydraulic ailerons AILA/B/C through eq. 2 with the Table 3 parameters,
  position/rate/acceleration entering the structure (eqs. 19, 21-23), +-10 deg limits;
* gust vanes ``theta_v = 3 deg sin(w t + theta_0)`` (eq. 1) entering the model after a
  convective delay (eq. 60);
* gust sniffer ``y = G2(s) theta_v(t - t_g)`` (eq. 82) with G2 a first-order lag, the
  delay-plus-dynamics model fitted to the eight numbers of Tables 4/5
  (:func:`gustcli.ident.greybox.fit_sniffer_model`);
* sensors SG01..SG10 (microstrain), A101z..A111z (g), tip LASER (mm), SNIFFER and VANE
  (deg), each with Gaussian noise.

What the paper does not publish (mode shapes, damping, generalised masses, aero
forcing, sensor positions, noise levels, the vane-to-model delay) is chosen here,
physically motivated and documented in :class:`RigSpec` and docs/tdt2025-rig-api.md.
Nothing is tuned to a published result.  By construction the complete model's
modal frequencies equal Table 2 / Table 1 (the lag coupling is compensated per mode).

The numbers in :class:`RigSpec` are the rig's *hidden truth*; identification stages
must not read them (they use the rig's time series).
"""

import math
from dataclasses import dataclass, field

import numpy as np
import control

from gustcli.plants.hydraulic_actuator import c2d_input_delay, hydraulic_actuator
from gustcli.sim.signals import prbs

__all__ = [
    "SURFACES",
    "STRAIN_GAGES",
    "ACCELEROMETERS",
    "LASER",
    "SNIFFER",
    "VANE",
    "SENSORS",
    "NOMINAL",
    "ASE_INPUTS",
    "DEFAULT_SPEC",
    "RigSpec",
    "RigRun",
    "flight_conditions",
    "get_condition",
    "ase_model",
    "actuator_model",
    "plant_model",
    "sniffer_model",
    "delays",
    "design_convective_delay",
    "deflection_limits",
    "noise_sigmas",
    "sniffer_turbulence",
    "gust_span_profile",
    "vane_signal",
    "discrete_plant",
    "RigSimulator",
    "prbs_run",
    "gust_run",
    "mode_table",
]

SURFACES = ("AILA", "AILB", "AILC")
STRAIN_GAGES = tuple(f"SG{i:02d}" for i in range(1, 11))
ACCELEROMETERS = tuple(f"A1{i:02d}z" for i in range(1, 12))
LASER = "LASER"
SNIFFER = "SNIFFER"
VANE = "VANE"
SENSORS = STRAIN_GAGES + ACCELEROMETERS + (LASER,)
NOMINAL = "M0.55_q110"

_G0 = 9.80665
_PSF = 47.880259  # Pa per psf


def _tup(*x):
    return tuple(float(v) for v in x)


@dataclass(frozen=True)
class RigSpec:
    """Hidden truth of the surrogate rig.  Units: SI unless the name says otherwise.

    Sources: ``table2`` = paper Table 2 (Mach, q [psf], 5 aeroelastic frequencies [Hz]);
    ``high_mode_hz`` = Table 1 GVT frequencies of modes 6-12; ``actuators`` = Table 3;
    ``deflection_limit_deg`` = Sec. II.B; ``vane_amp_deg`` = Sec. III (eq. 1);
    ``sniffer_*`` = delay-plus-first-order fit to Tables 4/5 (see module doc).
    Everything else is a rig assumption (documented in docs/tdt2025-rig-api.md).
    """

    table2: tuple = (
        (0.30, 50.0, _tup(4.23, 8.01, 8.82, 12.05, 14.37)),
        (0.40, 60.0, _tup(4.36, 8.01, 8.82, 12.12, 14.37)),
        (0.45, 65.0, _tup(4.47, 8.01, 8.81, 12.15, 14.37)),
        (0.50, 90.0, _tup(4.75, 8.01, 8.80, 12.24, 14.37)),
        (0.55, 110.0, _tup(5.03, 8.01, 8.88, 12.33, 14.37)),
        (0.60, 126.0, _tup(5.33, 8.01, 8.77, 12.42, 14.37)),
        (0.65, 145.0, _tup(5.51, 8.01, 8.76, 12.47, 14.37)),
        (0.70, 156.0, _tup(5.86, 8.01, 8.75, 12.58, 14.37)),
    )
    high_mode_hz: tuple = _tup(19.60, 20.07, 26.24, 27.44, 27.95, 42.67, 47.55)
    mode_labels: tuple = (
        "Wing 1st vertical bending", "Wing 1st fore-aft bending", "Vehicle pitch",
        "Wing 2nd vertical bending", "Wing 2nd fore-aft bending", "Nacelle side bending",
        "Vehicle pitch + nacelle pitch", "Wing 3rd VB + fuselage pitch", "Wing 3rd VB + fuselage yaw",
        "Wing 3rd VB + fuselage pitch (2)", "Wing 4th vertical bending", "Wing 1st torsion",
    )
    # total (aeroelastic) modal damping ratios of the complete model, and the part of it
    # produced by the aerodynamic (lagged) damping term -- assumptions
    zeta: tuple = _tup(0.050, 0.020, 0.040, 0.030, 0.020, 0.020, 0.025, 0.020, 0.020, 0.020, 0.020, 0.030)
    zeta_aero_fraction: tuple = _tup(0.6, 0.1, 0.5, 0.5, 0.1, 0.05, 0.3, 0.4, 0.3, 0.4, 0.4, 0.3)
    # effective generalised masses of the tip-normalised modes [kg] -- assumption; the higher
    # bending modes are heavy so that uniform-beam shapes (which overstate their root
    # curvature) still give a quasi-static load dominated by first bending
    gen_mass_kg: tuple = _tup(7.0, 6.0, 9.0, 30.0, 6.0, 4.0, 6.0, 30.0, 30.0, 30.0, 30.0, 5.0)
    # mode-shape recipe: (beam-mode coefficients b1..b4, rigid eta term, uniform twist [rad],
    # linear twist [rad], torsion sin(pi eta/2) [rad]) per unit modal coordinate -- assumption
    shapes: tuple = (
        (_tup(1.0, 0, 0, 0), 0.0, 0.0, -0.03, 0.0),
        (_tup(0.06, 0, 0, 0), 0.0, 0.0, 0.0, 0.0),
        (_tup(0.0, 0, 0, 0), -0.5, 0.28, 0.0, 0.0),
        (_tup(0, 1.0, 0, 0), 0.0, 0.0, -0.03, 0.0),
        (_tup(0, 0.06, 0, 0), 0.0, 0.0, 0.0, 0.0),
        (_tup(0.02, 0, 0, 0), 0.0, 0.0, 0.0, 0.05),
        (_tup(0, 0.1, 0, 0), -0.3, 0.15, 0.0, 0.1),
        (_tup(0, 0, 1.0, 0), -0.1, 0.0, 0.0, 0.0),
        (_tup(0, 0, 0.6, 0), 0.0, 0.0, 0.0, 0.0),
        (_tup(0, 0, 0.9, 0), 0.1, 0.0, 0.0, 0.0),
        (_tup(0, 0, 0, 1.0), 0.0, 0.0, 0.0, 0.0),
        (_tup(0.05, 0, 0, 0), 0.0, 0.0, 0.0, 1.0),
    )
    # geometry -- assumption (CRM13 half-span model scale)
    semispan_m: float = 3.0
    root_chord_m: float = 0.55
    taper: float = 0.3
    semichord_ref_m: float = 0.20
    root_half_depth_m: float = 0.025
    half_depth_taper: float = 0.6
    sweep_tan: float = 0.6
    cl_alpha: float = 5.0                     # 3-D lift slope [1/rad]
    gust_cp_offset: float = 0.15              # gust lift ahead of elastic axis [chords]
    flap_effectiveness: float = 0.45          # d(alpha_eff)/d(delta)
    flap_cp_offset: float = -0.10             # flap lift behind elastic axis [chords]
    flap_rate_coeff: float = 0.5              # non-circulatory rate term, x (b/V)
    flap_acc_coeff: float = 0.1               # non-circulatory/inertial acc. term, x (b/V)^2
    gust_rate_coeff: float = 0.25
    gust_acc_coeff: float = 0.02
    flow_angle_per_vane_deg: float = 0.1728   # flow angle at the model per vane degree (= sniffer K0)
    jones_a: tuple = _tup(0.165, 0.335)       # R.T. Jones, Theodorsen approximation
    jones_b: tuple = _tup(0.0455, 0.300)
    speed_of_sound_mps: float = 164.0         # R-134a heavy gas near 300 K, gamma ~1.1
    # Table 3 (K, zeta, wn [rad/s], tau [s])
    actuators: tuple = (
        ("AILA", _tup(0.9792, 0.5482, 156.0, 0.0027)),
        ("AILB", _tup(1.0760, 0.5857, 59.055, 0.0048)),
        ("AILC", _tup(1.0280, 0.3508, 195.75, 0.0040)),
    )
    # Aileron layout (issue 13, item 2).  What the paper says: 10 trailing-edge surfaces, the 3 hydraulic
    # ones AILA/B/C (Sec. II.B, Fig. 6, no numbers in the text); AILB is the "outboard aileron" and, with
    # it off, the controller "commands noticeably more AILC than AILA" (Sec. V.A, Fig. 25), so AILC is
    # the middle one.  Rule (assumption, stated once): the three surfaces keep one span each (0.13 of the
    # semispan) and are spread with equal gaps over the outboard trailing edge of the CRM planform the
    # model scales (ref. [1, 3] of the paper): from the trailing-edge break at eta = 0.37 to the tip
    # fairing at eta = 0.97, i.e. gap (0.60 - 3 x 0.13) / 2 = 0.105.  First layout (three adjacent
    # surfaces 0.55-0.93, issue 5) kept as a sensitivity step: a smooth mode set cannot tell the middle
    # surface from the mean of its neighbours there (forcing matrix condition number 552 vs 51 here).
    aileron_span: tuple = (("AILA", _tup(0.37, 0.50)), ("AILB", _tup(0.84, 0.97)), ("AILC", _tup(0.605, 0.735)))
    deflection_limit_deg: float = 10.0
    vane_amp_deg: float = 3.0
    # sniffer truth: delay-plus-first-order fit to Tables 4/5 (fit_sniffer_model, order 1)
    sniffer_K0: float = 0.17283889
    sniffer_delay_s: float = 1.82561119
    sniffer_tau_s: float = 0.01741444
    sniffer_to_model_m: float = 3.0           # assumption: sniffer 3 m ahead of the wing root quarter chord
    # -- sniffer path: how the gust at the wing differs from what the sniffer sees (issue 13) --
    # Flow-angle amplitude at span station eta relative to the sniffer's centre-line value:
    # 1 + gust_wall_excess (1 - eta).  The vanes are wall-mounted and the half-span model's root is
    # at the wall, the sniffer on the centre line (Sec. II.A, Fig. 4); the ASE model under-predicts
    # SG01 while SG03/SG05 match more closely (Fig. 13).  Size: assumption (the text version of
    # Fig. 13 gives no number); 0 switches the non-uniformity off.
    gust_wall_excess: float = 0.3
    # Convection of the vane wake over the swept planform: the gust reaches the quarter chord of
    # station eta (sweep_tan eta semispan behind the root quarter chord) later by that distance / V.
    # Geometry, not a tuning; 0 switches it off (every station sees the root-quarter-chord gust).
    gust_sweep_convection: float = 1.0
    # In-band sniffer turbulence: first-order Gauss-Markov flow-angle disturbance at the sniffer
    # (uncorrelated with the wing), corner V / (2 pi L).  Variance budget from the paper's EKF
    # measurement noise R = 6 deg^2 in vane degrees (eq. 9, Sec. IV.A.1; "realistic values for
    # noise extracted from prior characterization testing"): total raw sniffer noise variance
    # = R K0^2, of which the white transducer noise (``noise['SNIFFER']``) is one part.  A variance
    # of 0 switches it off.  L (integral scale) sets the share inside 0.1-5 Hz.  L = 0.3 m, the
    # scale of the vane wake the sniffer sits in (assumption), gives band-passed noise ~0.3 of the
    # signal rms: the raw sniffer is "noisy" but the band-passed one "closely mirrors" the model
    # (Fig. 12) and the Boeing EKF tracks the vane (Figs. 16, 19).  First tried: the test-section
    # half-width 2.44 m -- band-passed noise 0.7-0.8 of the signal, the EKF's estimate breaks down
    # at 3 Hz, against Figs. 12/19; kept as a sensitivity step.  Not chosen from Table 6.
    sniffer_noise_var_vane_deg2: float = 6.0
    sniffer_turb_scale_m: float = 0.3
    # sensor layout -- assumption: strain-gage stations, accelerometer (eta, offset ahead of EA [m])
    sg_eta: tuple = _tup(0.04, 0.10, 0.17, 0.25, 0.33, 0.42, 0.52, 0.62, 0.73, 0.85)
    acc_pos: tuple = (
        (0.33, 0.50), (0.33, 0.05), (0.45, 0.08), (0.55, 0.07), (0.55, -0.12), (0.68, 0.06),
        (0.78, 0.05), (0.78, -0.10), (0.88, 0.05), (0.95, -0.08), (1.00, 0.04),
    )
    laser_pos: tuple = (0.98, -0.06)
    # one-sigma Gaussian sensor noise -- assumption
    noise: tuple = (("SG", 1.5), ("ACC", 0.003), ("LASER", 0.15), ("POS", 0.02), ("VANE", 0.02), ("SNIFFER", 0.15))

    @property
    def n_modes(self):
        return 5 + len(self.high_mode_hz)


DEFAULT_SPEC = RigSpec()


def _spec(spec):
    return DEFAULT_SPEC if spec is None else spec


# ---------------------------------------------------------------------------------
# flight conditions


def flight_conditions(spec=None):
    """Table 2 flight-condition grid.

    Returns
    -------
    rows : list of dict
        ``name``, ``mach``, ``qbar_psf``, ``velocity_mps``, ``rho_kgm3``, ``f_hz`` (5 Table 2
        frequencies [Hz]).
    """
    spec = _spec(spec)
    rows = []
    for mach, qbar, f in spec.table2:
        v = mach * spec.speed_of_sound_mps
        rows.append({
            "name": f"M{mach:.2f}_q{qbar:.0f}",
            "mach": mach,
            "qbar_psf": qbar,
            "velocity_mps": v,
            "rho_kgm3": 2.0 * qbar * _PSF / v**2,
            "f_hz": tuple(f),
        })
    return rows


def get_condition(condition=NOMINAL, spec=None):
    """Look up one :func:`flight_conditions` row by name (or pass a row through)."""
    if isinstance(condition, dict):
        return condition
    for row in flight_conditions(spec):
        if row["name"] == condition:
            return row
    names = [r["name"] for r in flight_conditions(spec)]
    raise ValueError(f"unknown flight condition {condition!r}; expected one of {names}")


# ---------------------------------------------------------------------------------
# mode shapes and modal input/output matrices

#: Per-process memo of the spec-derived matrices (pure functions of their arguments), oldest first.
_MEMO = {}
_MEMO_MAX = 64


def _memo(key, compute):
    """``compute()`` once per ``key`` in this process (the sensitivity steps and the 19 NASA rows rebuild the
    same models many times); ``key`` holds ``repr`` of the spec and condition, exact for floats."""
    if key not in _MEMO:
        while len(_MEMO) >= _MEMO_MAX:
            _MEMO.pop(next(iter(_MEMO)))
        _MEMO[key] = compute()
    return _MEMO[key]

_BETA = (1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349)


def _beam(n, eta):
    """Cantilever Euler-Bernoulli mode n (0-based), tip value +1, and its eta-curvature."""
    b = _BETA[n]
    s = (np.cosh(b) + np.cos(b)) / (np.sinh(b) + np.sin(b))

    def phi(x):
        return np.cosh(b * x) - np.cos(b * x) - s * (np.sinh(b * x) - np.sin(b * x))

    tip = phi(1.0)
    w = phi(eta) / tip
    w2 = b**2 * (np.cosh(b * eta) + np.cos(b * eta) - s * (np.sinh(b * eta) + np.sin(b * eta))) / tip
    return w, w2


def _shape(spec, i, eta):
    """Vertical displacement w, eta-curvature w'' and twist theta of mode i at eta."""
    coef, rigid, tw0, tw1, tor = spec.shapes[i]
    eta = np.asarray(eta, dtype=float)
    w = rigid * eta
    w2 = np.zeros_like(eta)
    for n, c in enumerate(coef):
        if c:
            a, a2 = _beam(n, eta)
            w = w + c * a
            w2 = w2 + c * a2
    theta = tw0 + tw1 * eta + tor * np.sin(0.5 * np.pi * eta)
    return w, w2, theta


def _chord(spec, eta):
    return spec.root_chord_m * (1.0 - (1.0 - spec.taper) * np.asarray(eta))


def gust_span_profile(spec, cond, eta, omega=0.0, truth=True):
    """Complex flow-angle factor of the vane gust at span station ``eta`` (rig truth or design).

    ``a(eta) exp(-j omega tau(eta))`` relative to the gust at the root quarter chord (eq. 60's
    single delay): ``a = 1 + gust_wall_excess (1 - eta)`` (wall-side excess, Fig. 13), ``tau =
    gust_sweep_convection sweep_tan eta semispan / V`` (convection over the swept quarter chord).
    The design model (``truth=False``) assumes a uniform gust, factor 1 (the paper's eq. 60).

    Parameters
    ----------
    eta : ndarray, shape (k,)
        Span stations [0-1].
    omega : float
        Vane frequency [rad/s] (0: vanes off, factor real).

    Returns
    -------
    factor : ndarray of complex, shape (k,)
    """
    eta = np.asarray(eta, dtype=float)
    if not truth:
        return np.ones(eta.shape, complex)
    a = 1.0 + spec.gust_wall_excess * (1.0 - eta)
    tau = spec.gust_sweep_convection * spec.sweep_tan * eta * spec.semispan_m / cond["velocity_mps"]
    return a * np.exp(-1j * omega * tau)


def _modal_forcing(spec, cond, n, omega=0.0, truth=False):
    """Quasi-steady modal accelerations per degree [m/s^2/deg]: gust (n,) complex, ailerons (n, 3).

    The gust column integrates the flow angle of :func:`gust_span_profile` over the span; its
    imaginary part (truth, vanes on) is the phase of the distributed convection delay.  Memoised per
    process (copies are returned).
    """
    key = ("forcing", repr(spec), float(cond["qbar_psf"]), float(cond["velocity_mps"]), int(n), float(omega),
           bool(truth))
    return tuple(x.copy() for x in _memo(key, lambda: _modal_forcing_uncached(spec, cond, n, omega, truth)))


def _modal_forcing_uncached(spec, cond, n, omega=0.0, truth=False):
    q = cond["qbar_psf"] * _PSF
    eta = np.linspace(0.0, 1.0, 2001)
    c = _chord(spec, eta)
    lift_per_deg = q * c * spec.cl_alpha * np.pi / 180.0 * spec.semispan_m  # N per unit eta per deg
    prof = gust_span_profile(spec, cond, eta, omega, truth)
    fg = np.zeros(n, complex)
    fa = np.zeros((n, 3))
    spans = dict(spec.aileron_span)
    for i in range(n):
        w, _, th = _shape(spec, i, eta)
        arm_g = w + spec.gust_cp_offset * c * th
        arm_f = w + spec.flap_cp_offset * c * th
        m = spec.gen_mass_kg[i]
        fg[i] = np.trapezoid(lift_per_deg * spec.flow_angle_per_vane_deg * prof * arm_g, eta) / m
        for k, s in enumerate(SURFACES):
            e0, e1 = spans[s]
            mask = (eta >= e0) & (eta <= e1)
            fa[i, k] = np.trapezoid(np.where(mask, lift_per_deg * spec.flap_effectiveness * arm_f, 0.0), eta) / m
    return fg, fa


def _output_shapes(spec, n):
    """Rows mapping modal displacement to SG [microstrain], accelerometer/laser [m] (memoised; copies)."""
    return tuple(x.copy() for x in _memo(("shapes", repr(spec), int(n)), lambda: _output_shapes_uncached(spec, n)))


def _output_shapes_uncached(spec, n):
    L = spec.semispan_m
    sg = np.zeros((10, n))
    acc = np.zeros((11, n))
    las = np.zeros((1, n))
    eta_sg = np.asarray(spec.sg_eta)
    half_depth = spec.root_half_depth_m * (1.0 - spec.half_depth_taper * eta_sg)
    for i in range(n):
        _, w2, _ = _shape(spec, i, eta_sg)
        sg[:, i] = 1e6 * half_depth * w2 / L**2
        for j, (e, d) in enumerate(spec.acc_pos):
            w, _, th = _shape(spec, i, np.array([e]))
            acc[j, i] = w[0] + d * th[0]
        w, _, th = _shape(spec, i, np.array([spec.laser_pos[0]]))
        las[0, i] = w[0] + spec.laser_pos[1] * th[0]
    return sg, acc, las


def _theodorsen_jones(spec, V):
    a = np.asarray(spec.jones_a)
    p = np.asarray(spec.jones_b) * V / spec.semichord_ref_m
    return a, p


def _mode_targets(spec, cond):
    f = np.r_[np.asarray(cond["f_hz"], dtype=float), np.asarray(spec.high_mode_hz)]
    return 2.0 * np.pi * f, np.asarray(spec.zeta)


def _modal_coefficients(spec, cond):
    """Per-mode structural stiffness c0, damping c1 and aero damping d such that the
    complete (lagged) model has the target root; exact per mode (decoupled modes).

    Characteristic equation of mode i: ``s^2 + c1 s + c0 + d s C(s) = 0`` with
    ``C(s) = 1 - sum a_j + sum a_j p_j / (s + p_j)`` (R.T. Jones).
    """
    w, z = _mode_targets(spec, cond)
    a, p = _theodorsen_jones(spec, cond["velocity_mps"])
    lam = w * (-z + 1j * np.sqrt(1.0 - z**2))
    d = 2.0 * z * w * np.asarray(spec.zeta_aero_fraction)
    C = (1.0 - a.sum()) + (a[None, :] * p[None, :] / (lam[:, None] + p[None, :])).sum(axis=1)
    rhs = -(lam**2 + d * lam * C)           # = c1 lam + c0
    c1 = rhs.imag / lam.imag
    c0 = rhs.real - c1 * lam.real
    if np.any(c1 <= 0) or np.any(c0 <= 0):
        raise ValueError("rig spec gives non-positive structural damping/stiffness")
    return c0, c1, d


def mode_table(condition=NOMINAL, spec=None):
    """Per-mode truth: label, target frequency [Hz], damping, c0, c1, aero damping d.

    Returns
    -------
    rows : list of dict
    """
    spec = _spec(spec)
    cond = get_condition(condition, spec)
    w, z = _mode_targets(spec, cond)
    c0, c1, d = _modal_coefficients(spec, cond)
    return [{"mode": i + 1, "label": spec.mode_labels[i], "f_hz": w[i] / (2 * np.pi), "zeta": z[i],
             "c0": c0[i], "c1": c1[i], "d_aero": d[i]} for i in range(spec.n_modes)]


# ---------------------------------------------------------------------------------
# continuous models


def _ase_matrices(spec, cond, n_modes, include_lags, omega=0.0, truth=False):
    """A, B, C, D of the ASE model (see :func:`ase_model`) for the first n_modes modes."""
    n = n_modes
    c0, c1, d = (x[:n] for x in _modal_coefficients(spec, cond))
    a, p = _theodorsen_jones(spec, cond["velocity_mps"])
    V = cond["velocity_mps"]
    bV = spec.semichord_ref_m / V
    fgc, fa = (x[:n] for x in _modal_forcing(spec, cond, spec.n_modes, omega, truth))
    # theta(t - tau) = cos(w tau) theta(t) - sin(w tau) theta_dot(t) / w for the sinusoidal vane
    # (eq. 1): the phase of the distributed delay enters through the VANE_rate column
    fg = fgc.real
    fg_rate = fgc.imag / omega if omega > 0.0 else np.zeros(n)
    # alpha_i = -d_i qd_i + sum_k fa_ik delta_k + fg_i theta   (circulatory "angle" in m/s^2)
    # non-circulatory: fa * rate_coeff * (b/V) * delta_dot + fa * acc_coeff * (b/V)^2 * delta_ddot
    nl = 2 * n if include_lags else 0
    nx = 2 * n + nl
    A = np.zeros((nx, nx))
    B = np.zeros((nx, 12))
    I = np.eye(n)
    A[:n, n:2 * n] = I
    # alpha as a function of states/inputs
    alpha_x = np.zeros((n, nx))
    alpha_x[:, n:2 * n] = -np.diag(d)
    alpha_u = np.zeros((n, 12))
    for k in range(3):
        alpha_u[:, 3 * k] = fa[:, k]
    alpha_u[:, 9] = fg
    alpha_u[:, 10] = fg_rate
    nc_u = np.zeros((n, 12))
    for k in range(3):
        nc_u[:, 3 * k + 1] = fa[:, k] * spec.flap_rate_coeff * bV
        nc_u[:, 3 * k + 2] = fa[:, k] * spec.flap_acc_coeff * bV**2
    nc_u[:, 10] = fg * spec.gust_rate_coeff * bV
    nc_u[:, 11] = fg * spec.gust_acc_coeff * bV**2
    # modal acceleration row: qdd = -c0 q - c1 qd + C(s) alpha + nc
    qdd_x = np.zeros((n, nx))
    qdd_x[:, :n] = -np.diag(c0)
    qdd_x[:, n:2 * n] = -np.diag(c1)
    if include_lags:
        qdd_x += (1.0 - a.sum()) * alpha_x
        qdd_u = (1.0 - a.sum()) * alpha_u + nc_u
        for j in range(2):
            sl = slice(2 * n + j * n, 2 * n + (j + 1) * n)
            qdd_x[:, sl] += a[j] * p[j] * I
            A[sl, :] += alpha_x
            A[sl, sl] += -p[j] * I
            B[sl, :] += alpha_u
    else:  # lags residualised at DC: C(s) -> 1 (quasi-steady)
        qdd_x += alpha_x
        qdd_u = alpha_u + nc_u
    A[n:2 * n, :] = qdd_x
    B[n:2 * n, :] = qdd_u
    sg, acc, las = (x[:, :n] for x in _output_shapes(spec, spec.n_modes))
    C = np.zeros((22, nx))
    D = np.zeros((22, 12))
    C[:10, :n] = sg
    C[10:21] = acc @ qdd_x / _G0
    D[10:21] = acc @ qdd_u / _G0
    C[21, :n] = 1e3 * las[0]
    return A, B, C, D


def _state_names(n, include_lags):
    names = [f"q{i + 1:02d}" for i in range(n)] + [f"qd{i + 1:02d}" for i in range(n)]
    if include_lags:
        names += [f"l{j + 1}_{i + 1:02d}" for j in range(2) for i in range(n)]
    return names


ASE_INPUTS = tuple(f"{s}{sfx}" for s in SURFACES for sfx in ("", "_rate", "_acc")) + ("VANE", "VANE_rate", "VANE_acc")


def ase_model(condition=NOMINAL, include_high_modes=True, include_lags=True, spec=None, gust="design",
              freq_hz=0.0):
    """Continuous modal ASE model (paper eqs. 19/31, no actuators).

    Parameters
    ----------
    condition : str or dict
        Flight-condition name from :func:`flight_conditions` (default Mach 0.55, 110 psf).
    include_high_modes : bool
        Keep modes 6-12 (Table 1, 19.6-47.55 Hz); False truncates them.
    include_lags : bool
        Keep the aerodynamic lag states; False residualises them at DC (quasi-steady).
    spec : RigSpec, optional
    gust : {"design", "truth"}
        Gust forcing: "design" = uniform flow angle delayed once to the root quarter chord (the
        paper's eq. 60; what the controllers are designed on); "truth" = the rig's spanwise
        non-uniform, convected gust of :func:`gust_span_profile` (what the rig flies).  The
        aileron and structural parts are identical.
    freq_hz : float
        Vane frequency [Hz] the truth's convection phase is evaluated at (sinusoidal vanes).

    Returns
    -------
    sys : control.StateSpace
        Inputs (12) ``AILA, AILA_rate, AILA_acc, AILB.., AILC.., VANE, VANE_rate, VANE_acc``
        [deg, deg/s, deg/s^2] (VANE* = vane angle delayed to the model, eq. 60); outputs (22)
        :data:`SENSORS` [microstrain, g, mm]; states ``q01..qNN, qd01..qdNN`` (+ ``l1_*, l2_*``).
    """
    spec = _spec(spec)
    cond = get_condition(condition, spec)
    n = spec.n_modes if include_high_modes else 5
    if gust not in ("design", "truth"):
        raise ValueError(f"gust must be 'design' or 'truth', got {gust!r}")
    A, B, C, D = _ase_matrices(spec, cond, n, include_lags, 2.0 * np.pi * float(freq_hz), gust == "truth")
    return control.ss(A, B, C, D, inputs=list(ASE_INPUTS), outputs=list(SENSORS),
                      states=_state_names(n, include_lags), name="tdt2025_ase_" + cond["name"].replace(".", "p"))


def _actuator_params(spec):
    return dict(spec.actuators)


def actuator_model(surfaces=SURFACES, pade_order=0, spec=None):
    """Eq. 2 / Table 3 actuators, block diagonal (eqs. 21-22).

    Returns
    -------
    sys : control.StateSpace
        Inputs ``<S>_cmd`` [deg]; outputs ``<S>, <S>_rate, <S>_acc`` per surface; states
        ``<S>_pos, <S>_vel`` (+ Padé states).  Delays are left out when ``pade_order == 0``
        (see :func:`delays`).
    """
    spec = _spec(spec)
    par = _actuator_params(spec)
    blocks = [hydraulic_actuator(*par[s], pade_order=pade_order, name=s) for s in surfaces]
    sys = blocks[0]
    for b in blocks[1:]:
        sys = control.append(sys, b)
    inputs = [x for b in blocks for x in b.input_labels]
    outputs = [x for b in blocks for x in b.output_labels]
    states = [x for b in blocks for x in b.state_labels]
    return control.ss(sys.A, sys.B, sys.C, sys.D, inputs=inputs, outputs=outputs, states=states,
                      name="tdt2025_actuators")


def _plant_matrices(ase, act):
    """Series connection actuators -> ASE (eqs. 23-24), states [ase; act]."""
    na, nact = ase.nstates, act.nstates
    Bs = ase.B[:, :9]
    Bg = ase.B[:, 9:]
    Ds = ase.D[:, :9]
    Dg = ase.D[:, 9:]
    A = np.block([[ase.A, Bs @ act.C], [np.zeros((nact, na)), act.A]])
    B = np.block([[Bs @ act.D, Bg], [act.B, np.zeros((nact, 3))]])
    # surface positions are actuator outputs 0, 3, 6
    Cpos = act.C[[0, 3, 6]]
    Dpos = act.D[[0, 3, 6]]
    C = np.block([[ase.C, Ds @ act.C], [np.zeros((3, na)), Cpos]])
    D = np.block([[Ds @ act.D, Dg], [Dpos, np.zeros((3, 3))]])
    return A, B, C, D


def plant_model(condition=NOMINAL, include_high_modes=True, include_lags=True, pade_order=0, spec=None):
    """Actuators in series with the ASE model (eqs. 23-24).

    Returns
    -------
    sys : control.StateSpace
        Inputs ``AILA_cmd, AILB_cmd, AILC_cmd, VANE, VANE_rate, VANE_acc``; outputs
        ``SENSORS + (AILA_pos, AILB_pos, AILC_pos)``; states: ase states then actuator states.
        Actuator delays excluded when ``pade_order == 0`` (see :func:`delays`).
    """
    spec = _spec(spec)
    ase = ase_model(condition, include_high_modes, include_lags, spec)
    act = actuator_model(SURFACES, pade_order, spec)
    A, B, C, D = _plant_matrices(ase, act)
    return control.ss(A, B, C, D,
                      inputs=[f"{s}_cmd" for s in SURFACES] + ["VANE", "VANE_rate", "VANE_acc"],
                      outputs=list(SENSORS) + [f"{s}_pos" for s in SURFACES],
                      states=list(ase.state_labels) + list(act.state_labels), name="tdt2025_plant")


def sniffer_model(spec=None):
    """Sniffer dynamics G2 (eq. 82 without the delay): ``K0 / (tau s + 1)``.

    Returns
    -------
    sys : control.StateSpace
        Input ``VANE`` [deg] (delayed by ``delays()["vane_to_sniffer_s"]``), output ``SNIFFER`` [deg],
        state ``snf``.
    """
    spec = _spec(spec)
    t = spec.sniffer_tau_s
    return control.ss([[-1.0 / t]], [[1.0 / t]], [[spec.sniffer_K0]], [[0.0]],
                      inputs=["VANE"], outputs=["SNIFFER"], states=["snf"], name="tdt2025_sniffer")


def delays(condition=NOMINAL, spec=None):
    """Pure delays of the rig [s].

    The vane-to-sniffer delay is the Tables 4/5 fit (nominal condition), scaled with
    1/V at other conditions; vane-to-model adds ``sniffer_to_model_m / V``.

    Returns
    -------
    d : dict
        ``vane_to_model_s``, ``vane_to_sniffer_s``, ``actuator_tau_s`` (dict per surface).
    """
    spec = _spec(spec)
    cond = get_condition(condition, spec)
    nom = get_condition(NOMINAL, spec)
    scale = nom["velocity_mps"] / cond["velocity_mps"]
    t_snf = spec.sniffer_delay_s * scale
    return {
        "vane_to_sniffer_s": t_snf,
        "vane_to_model_s": t_snf + spec.sniffer_to_model_m / cond["velocity_mps"],
        "actuator_tau_s": {s: p[3] for s, p in spec.actuators},
    }


def design_convective_delay(t_snf_s, condition=NOMINAL, spec=None):
    """Vane-to-model delay t_d of eq. 60 as a design estimates it: data plus geometry.

    ``t_snf_s`` is the vane-to-sniffer delay identified from the open-loop records (sniffer
    stage, eqs. 80-83); the sniffer-to-root-quarter-chord distance (tunnel layout, Fig. 4) is
    convected at the free-stream speed ``V = M a``.  The rig's gust is not a single delay (it
    is convected over the swept span, :func:`gust_span_profile`), so this estimate differs from
    the effective delay each sensor sees -- by mechanism, not by an added error.

    Returns
    -------
    t_d : float
        [s].
    """
    spec = _spec(spec)
    cond = get_condition(condition, spec)
    return float(t_snf_s) + spec.sniffer_to_model_m / cond["velocity_mps"]


def deflection_limits(spec=None):
    """Aileron deflection limits [deg] per surface (Sec. II.B: +-10 deg)."""
    spec = _spec(spec)
    lim = spec.deflection_limit_deg
    return {s: (-lim, lim) for s in SURFACES}


def noise_sigmas(spec=None):
    """One-sigma sensor noise per measured channel (channel units).

    Returns
    -------
    sig : dict
        SG01..SG10 [microstrain], A101z..A111z [g], LASER [mm], AIL*_pos [deg], VANE [deg], SNIFFER [deg].
    """
    spec = _spec(spec)
    n = dict(spec.noise)
    sig = {s: n["SG"] for s in STRAIN_GAGES}
    sig.update({a: n["ACC"] for a in ACCELEROMETERS})
    sig[LASER] = n["LASER"]
    sig.update({f"{s}_pos": n["POS"] for s in SURFACES})
    sig[SNIFFER] = n["SNIFFER"]
    sig[VANE] = n["VANE"]
    return sig


def sniffer_turbulence(condition=NOMINAL, dt=1e-3, spec=None):
    """In-band flow-angle turbulence at the sniffer (rig truth), first-order Gauss-Markov.

    Variance ``R K0^2 - sigma_white^2`` with R = :attr:`RigSpec.sniffer_noise_var_vane_deg2`
    (the paper's EKF measurement noise, eq. 9) so that the raw sniffer noise has the paper's
    variance; corner ``f_c = V / (2 pi L)``.

    Returns
    -------
    d : dict
        ``sigma_deg`` (stationary std [deg], 0 = off), ``corner_hz``, ``phi``, ``b`` (AR(1)
        coefficients at ``dt``), ``inband_sigma_deg`` (std inside 0.1-5 Hz of the continuous
        spectrum).
    """
    spec = _spec(spec)
    cond = get_condition(condition, spec)
    var = spec.sniffer_noise_var_vane_deg2 * spec.sniffer_K0**2 - dict(spec.noise)["SNIFFER"] ** 2
    sig = math.sqrt(var) if var > 0.0 else 0.0
    fc = cond["velocity_mps"] / (2.0 * math.pi * spec.sniffer_turb_scale_m)
    phi = math.exp(-2.0 * math.pi * fc * dt)
    frac = (2.0 / math.pi) * (math.atan(5.0 / fc) - math.atan(0.1 / fc))
    return {"sigma_deg": sig, "corner_hz": fc, "phi": phi, "b": sig * math.sqrt(1.0 - phi * phi),
            "inband_sigma_deg": sig * math.sqrt(frac)}


def vane_signal(t, freq_hz, amp_deg=3.0, phase_rad=0.0):
    """Gust-vane angle of eq. 1 and its derivatives.

    Parameters
    ----------
    t : array_like
        Time [s].
    freq_hz : float
        Vane frequency [Hz] (0 = vanes off).
    amp_deg, phase_rad : float
        Amplitude [deg] and initial phase theta_0 [rad].

    Returns
    -------
    theta, theta_dot, theta_ddot : ndarray
        [deg], [deg/s], [deg/s^2].
    """
    t = np.asarray(t, dtype=float)
    w = 2.0 * np.pi * freq_hz
    ph = w * t + phase_rad
    s = amp_deg * np.sin(ph)
    if freq_hz == 0.0:
        z = np.zeros_like(t)
        return z, z.copy(), z.copy()
    return s, amp_deg * w * np.cos(ph), -w * w * s


# ---------------------------------------------------------------------------------
# discrete truth simulation


@dataclass
class _Discrete:
    Ad: np.ndarray
    Bu: np.ndarray     # (nz, 3) current command column (only nonzero when a delay < 1 sample)
    Bg: np.ndarray     # (nz, 4) gust inputs VANE, VANE_rate, VANE_acc, VANE_snf (ZOH)
    C: np.ndarray
    Du: np.ndarray
    Dg: np.ndarray
    nx: int
    outputs: tuple
    lens: tuple


def _build_discrete(spec, cond, dt, freq_hz=0.0):
    """:class:`_Discrete` of the rig truth (memoised per process; the arrays are copies)."""
    m = _memo(("discrete", repr(spec), repr(cond), float(dt), float(freq_hz)),
              lambda: _build_discrete_uncached(spec, cond, dt, freq_hz))
    return _Discrete(*(x.copy() if isinstance(x, np.ndarray) else x
                       for x in (m.Ad, m.Bu, m.Bg, m.C, m.Du, m.Dg, m.nx, m.outputs, m.lens)))


def _build_discrete_uncached(spec, cond, dt, freq_hz=0.0):
    ase = ase_model(cond, True, True, spec, gust="truth", freq_hz=freq_hz)
    act = actuator_model(SURFACES, 0, spec)
    A, B, C, D = _plant_matrices(ase, act)
    snf = sniffer_model(spec)
    nx0 = A.shape[0]
    nx = nx0 + 1
    Ac = np.zeros((nx, nx))
    Ac[:nx0, :nx0] = A
    Ac[nx0:, nx0:] = snf.A
    Bc = np.zeros((nx, 7))
    Bc[:nx0, :6] = B
    Bc[nx0:, 6] = snf.B[:, 0]
    Cc = np.zeros((C.shape[0] + 1, nx))
    Cc[:-1, :nx0] = C
    Cc[-1, nx0:] = snf.C[0]
    Dc = np.zeros((C.shape[0] + 1, 7))
    Dc[:-1, :6] = D
    taus = np.array([dict(spec.actuators)[s][3] for s in SURFACES] + [0.0] * 4)
    Phi, G0, G1, d, frac = c2d_input_delay(Ac, Bc, dt, taus)
    # buffers: for surface k, buf_k[i] = u_k[k-1-i], i = 0..d_k
    lens = [int(d[k]) + 1 for k in range(3)]
    nz = nx + sum(lens)
    Ad = np.zeros((nz, nz))
    Ad[:nx, :nx] = Phi
    Bu = np.zeros((nz, 3))
    Cd = np.zeros((Cc.shape[0], nz))
    Cd[:, :nx] = Cc
    Du = np.zeros((Cc.shape[0], 3))
    off = nx
    for k in range(3):
        dk = int(d[k])
        # state update terms
        if dk == 0:
            Bu[:nx, k] += G0[:, k]
        else:
            Ad[:nx, off + dk - 1] += G0[:, k]
        Ad[:nx, off + dk] += G1[:, k]
        # shift register
        Bu[off, k] = 1.0
        for i in range(1, lens[k]):
            Ad[off + i, off + i - 1] = 1.0
        # output feedthrough of u(t_k - tau)
        if frac[k] > 0.0:
            Cd[:, off + dk] += Dc[:, k]
        elif dk == 0:
            Du[:, k] += Dc[:, k]
        else:
            Cd[:, off + dk - 1] += Dc[:, k]
        off += lens[k]
    Bg = np.zeros((nz, 4))
    Bg[:nx] = G0[:, 3:]
    outputs = tuple(SENSORS) + tuple(f"{s}_pos" for s in SURFACES) + (SNIFFER,)
    return _Discrete(Ad, Bu, Bg, Cd, Du, Dc[:, 3:], nx, outputs, tuple(lens))


def discrete_plant(condition=NOMINAL, dt=1e-3, spec=None, freq_hz=0.0):
    """Exact ZOH discretisation of the full rig (actuator delays exact, sniffer included).

    Returns
    -------
    sys : control.StateSpace (discrete, ``dt``)
        Inputs ``AILA_cmd, AILB_cmd, AILC_cmd, VANE, VANE_rate, VANE_acc, VANE_snf``; outputs
        ``SENSORS + (AILA_pos, AILB_pos, AILC_pos, SNIFFER)`` noise-free.  The first states are the
        continuous plant states (ase, actuators, sniffer), then the command buffers ``buf_<S>_<i>``.
    """
    spec = _spec(spec)
    cond = get_condition(condition, spec)
    m = _build_discrete(spec, cond, dt, freq_hz)
    B = np.hstack([m.Bu, m.Bg])
    D = np.hstack([m.Du, m.Dg])
    ct_states = list(plant_model(cond, spec=spec).state_labels) + ["snf"]
    buf = []
    for s, n in zip(SURFACES, m.lens):
        buf += [f"buf_{s}_{i + 1}" for i in range(n)]
    return control.ss(m.Ad, B, m.C, D, dt,
                      inputs=[f"{s}_cmd" for s in SURFACES] + ["VANE", "VANE_rate", "VANE_acc", "VANE_snf"],
                      outputs=list(m.outputs), states=ct_states + buf, name="tdt2025_discrete")


@dataclass
class RigRun:
    """One rig record.  ``signals[name]`` are 1-D arrays sampled at ``t``."""

    t: np.ndarray
    signals: dict
    units: dict
    meta: dict = field(default_factory=dict)

    def columns(self):
        """Identify-contract columns (``t, u_*, y_*, op_*``) as an ordered dict of arrays."""
        out = {"t": self.t}
        for s in SURFACES:
            out[f"u_{s}"] = self.signals[f"{s}_cmd"]
        for name in SENSORS + tuple(f"{s}_pos" for s in SURFACES) + (SNIFFER, VANE):
            out[f"y_{name}"] = self.signals[name]
        n = self.t.size
        out["op_mach"] = np.full(n, float(self.meta.get("mach", np.nan)))
        out["op_qbar_psf"] = np.full(n, float(self.meta.get("qbar_psf", np.nan)))
        out["op_freq_hz"] = np.full(n, float(self.meta.get("freq_hz", 0.0)))
        return out


def _units():
    u = {s: "microstrain" for s in STRAIN_GAGES}
    u.update({a: "g" for a in ACCELEROMETERS})
    u[LASER] = "mm"
    for s in SURFACES:
        u[f"{s}_cmd"] = "deg"
        u[f"{s}_pos"] = "deg"
    u[SNIFFER] = "deg"
    u[VANE] = "deg"
    return u


class RigSimulator:
    """Sample-by-sample truth simulation of the rig (for closed-loop runs).

    Parameters
    ----------
    condition : str or dict
        Flight condition.
    freq_hz : float
        Vane frequency [Hz] (0: vanes off).
    dt : float
        Sample period [s] (default 1 kHz).
    seed : int
        Seed of the sensor noise (``np.random.default_rng``).
    phase_rad : float
        Vane initial phase theta_0 [rad].
    amp_deg : float, optional
        Vane amplitude [deg]; default the spec's 3 deg.
    noise : bool
        Add Gaussian sensor noise.
    steady_start : bool
        Start from the periodic steady state of the open-loop gust response.
    spec : RigSpec, optional

    Notes
    -----
    Command delays are exact (fractional ZOH); the vane inputs, analytic, are held at their
    mid-sample value (second-order accurate) for the state update and taken at ``t_k`` for
    the output feedthrough.  Commands are clipped to :func:`deflection_limits`.
    """

    def __init__(self, condition=NOMINAL, freq_hz=0.0, dt=1e-3, seed=0, phase_rad=0.0, amp_deg=None,
                 noise=True, steady_start=True, spec=None):
        self.spec = _spec(spec)
        self.cond = get_condition(condition, self.spec)
        self.dt = float(dt)
        self.freq_hz = float(freq_hz)
        self.phase_rad = float(phase_rad)
        self.amp_deg = self.spec.vane_amp_deg if amp_deg is None else float(amp_deg)
        self.noise = bool(noise)
        self.seed = seed
        self._m = _build_discrete(self.spec, self.cond, self.dt, self.freq_hz)
        dl = delays(self.cond, self.spec)
        self.t_model = dl["vane_to_model_s"]
        self.t_snf = dl["vane_to_sniffer_s"]
        self.output_names = self._m.outputs + (VANE,)
        sig = noise_sigmas(self.spec)
        self._sigma = np.array([sig[n] for n in self.output_names])
        lim = deflection_limits(self.spec)
        self._lo = np.array([lim[s][0] for s in SURFACES])
        self._hi = np.array([lim[s][1] for s in SURFACES])
        self.steady_start = steady_start
        self.reset()

    # -- gust inputs -------------------------------------------------------------
    def _gust(self, t):
        """[VANE, VANE_rate, VANE_acc at the model, VANE at the sniffer] at times t."""
        th, thd, thdd = vane_signal(t - self.t_model, self.freq_hz, self.amp_deg, self.phase_rad)
        ts, _, _ = vane_signal(t - self.t_snf, self.freq_hz, self.amp_deg, self.phase_rad)
        return np.stack([th, thd, thdd, ts], axis=-1)

    def _gust1(self, t):
        """Scalar fast path of :meth:`_gust`."""
        if self.freq_hz == 0.0:
            return np.zeros(4)
        w = 2.0 * math.pi * self.freq_hz
        a = self.amp_deg
        pm = w * (t - self.t_model) + self.phase_rad
        sm = a * math.sin(pm)
        return np.array([sm, a * w * math.cos(pm), -w * w * sm,
                         a * math.sin(w * (t - self.t_snf) + self.phase_rad)])

    def reset(self):
        """Return to k = 0 (state at steady state or rest, noise streams restarted)."""
        self.k = 0
        self._rng = np.random.default_rng(self.seed)
        self._noise_buf = np.zeros((0, len(self.output_names)))
        self._noise_i = 0
        self._turb = sniffer_turbulence(self.cond, self.dt, self.spec)
        # separate stream: the white sensor noise is the same with the turbulence on or off
        self._turb_rng = np.random.default_rng([int(self.seed), 13])
        self._turb_x = self._turb["sigma_deg"] * self._turb_rng.standard_normal() if self._turb["sigma_deg"] else 0.0
        m = self._m
        nz = m.Ad.shape[0]
        self.z = np.zeros(nz)
        if self.steady_start and self.freq_hz > 0.0:
            # periodic steady state of z[k+1] = Ad z[k] + Bg g[k], g[k] = Im(G e^{j W k})
            w = 2.0 * np.pi * self.freq_hz
            W = w * self.dt
            a = self.amp_deg
            base = np.exp(1j * (w * 0.5 * self.dt + self.phase_rad))
            G = np.array([a * np.exp(-1j * w * self.t_model), 1j * w * a * np.exp(-1j * w * self.t_model),
                          -w * w * a * np.exp(-1j * w * self.t_model), a * np.exp(-1j * w * self.t_snf)]) * base
            X = np.linalg.solve(np.exp(1j * W) * np.eye(nz) - m.Ad, m.Bg @ G)
            self.z = X.imag.copy()
        self._u_last = np.zeros(3)

    @property
    def t(self):
        """Current sample time t_k [s]."""
        return self.k * self.dt

    def _turbulence(self, n):
        """Next ``n`` samples of the sniffer's Gauss-Markov turbulence [deg] (zeros when off)."""
        tb = self._turb
        if not tb["sigma_deg"]:
            return np.zeros(n)
        from scipy.signal import lfilter

        e = self._turb_rng.standard_normal(n)
        # x[k+1] = phi x[k] + b e[k], stationary variance sigma^2 (exact sampling of the first-order process)
        x, zf = lfilter([tb["b"]], [1.0, -tb["phi"]], e, zi=[tb["phi"] * self._turb_x])
        out = np.r_[self._turb_x, x[:-1]]
        self._turb_x = float(x[-1])
        return out

    def _noise_rows(self, E):
        """Add the sniffer turbulence, in units of the sniffer's white sigma, to standard-normal rows."""
        if self._turb["sigma_deg"]:
            i = self.output_names.index(SNIFFER)
            E[:, i] += self._turbulence(E.shape[0]) / self._sigma[i]
        return E

    def _noise(self):
        if self._noise_i >= self._noise_buf.shape[0]:
            self._noise_buf = self._noise_rows(self._rng.standard_normal((4096, len(self.output_names))))
            self._noise_i = 0
        e = self._noise_buf[self._noise_i]
        self._noise_i += 1
        return e

    def truth(self):
        """Noise-free outputs and vane states at t_k.

        Returns
        -------
        d : dict
            ``y`` (noise-free outputs, same order as ``output_names``), ``vane`` (theta, theta_dot,
            theta_ddot at the vanes), ``vane_at_model`` (same, delayed to the model).
        """
        m = self._m
        g = self._gust(np.array([self.t]))[0]
        y = m.C @ self.z + m.Dg @ g
        vane = np.array(vane_signal(self.t, self.freq_hz, self.amp_deg, self.phase_rad))
        return {"y": np.r_[y, vane[0]], "vane": vane, "vane_at_model": g[:3]}

    def measure(self):
        """Noisy measurement vector at t_k, ordered as ``output_names``.

        Note: the actuator delays are >= 1 sample, so the measurement does not depend on the
        command applied at t_k (no algebraic loop).
        """
        m = self._m
        t = self.k * self.dt
        vane = self.amp_deg * math.sin(2.0 * math.pi * self.freq_hz * t + self.phase_rad) if self.freq_hz else 0.0
        y = np.r_[m.C @ self.z + m.Dg @ self._gust1(t), vane]
        if self.noise:
            y = y + self._sigma * self._noise()
        return y

    def step(self, u_cmd):
        """Apply the commands (deg, clipped to the limits) over [t_k, t_k+1) and advance."""
        u = np.clip(np.asarray(u_cmd, dtype=float).reshape(3), self._lo, self._hi)
        m = self._m
        g = self._gust1((self.k + 0.5) * self.dt)
        self.z = m.Ad @ self.z + m.Bu @ u + m.Bg @ g
        self._u_last = u
        self.k += 1

    def simulate(self, cmd):
        """Open-loop run from the current state with a command array.

        Parameters
        ----------
        cmd : array_like, shape (N, 3)
            AILA, AILB, AILC commands [deg] at t_k (clipped to the limits).

        Returns
        -------
        run : RigRun
            Noisy measurements, commands and metadata (``truth_vane`` signal included as
            ``VANE_true`` and ``VANE_model`` for scoring).
        """
        cmd = np.clip(np.asarray(cmd, dtype=float).reshape(-1, 3), self._lo, self._hi)
        N = cmd.shape[0]
        m = self._m
        t = self.t + self.dt * np.arange(N)
        g_mid = self._gust(t + 0.5 * self.dt)
        g_out = self._gust(t)
        from gustcli.sim.kernel import lti_states  # compiled z[k+1] = Ad z[k] + drive[k]

        drive = cmd @ m.Bu.T + g_mid @ m.Bg.T
        Zn = lti_states(m.Ad, drive, self.z)
        Z, z = Zn[:N], Zn[N].copy()
        self.z = z
        self.k += N
        Y = Z @ m.C.T + g_out @ m.Dg.T
        vane = np.stack(vane_signal(t, self.freq_hz, self.amp_deg, self.phase_rad), axis=1)
        Y = np.hstack([Y, vane[:, :1]])
        if self.noise:
            E = self._noise_rows(self._rng.standard_normal(Y.shape))
            Y = Y + E * self._sigma
        signals = {name: Y[:, i] for i, name in enumerate(self.output_names)}
        for i, s in enumerate(SURFACES):
            signals[f"{s}_cmd"] = cmd[:, i]
        signals["VANE_true"] = vane[:, 0]
        signals["VANE_model"] = g_out[:, 0]
        units = _units()
        units["VANE_true"] = units["VANE_model"] = "deg"
        meta = {"condition": self.cond["name"], "mach": self.cond["mach"], "qbar_psf": self.cond["qbar_psf"],
                "freq_hz": self.freq_hz, "amp_deg": self.amp_deg, "phase_rad": self.phase_rad,
                "dt": self.dt, "seed": self.seed, "vane_to_model_s": self.t_model,
                "vane_to_sniffer_s": self.t_snf}
        return RigRun(t=t, signals=signals, units=units, meta=meta)


def prbs_run(surface, seed, duration_s=20.0, fs_hz=1000.0, amp_deg=1.0, clock_hz=100.0,
             condition=NOMINAL, spec=None):
    """Aileron identification run: PRBS command on one surface, others at zero, vanes off.

    Parameters
    ----------
    surface : {"AILA", "AILB", "AILC"}
    seed : int
        Seeds both the PRBS phase and the noise.
    duration_s, fs_hz : float
        Record length [s] and sample rate [Hz].
    amp_deg : float
        PRBS amplitude (+-) [deg].
    clock_hz : float
        PRBS bit rate [Hz] (flat excitation to about clock/2.3).

    Returns
    -------
    run : RigRun
        Commands ``<S>_cmd``, measured positions ``<S>_pos`` and every sensor.
    """
    if surface not in SURFACES:
        raise ValueError(f"surface must be one of {SURFACES}, got {surface!r}")
    n = int(round(duration_s * fs_hz))
    clock = max(int(round(fs_hz / clock_hz)), 1)
    cmd = np.zeros((n, 3))
    cmd[:, SURFACES.index(surface)] = prbs(n, clock=clock, nbits=11, seed=seed, amplitude=amp_deg)
    rig = RigSimulator(condition, freq_hz=0.0, dt=1.0 / fs_hz, seed=seed + 7919, spec=spec)
    run = rig.simulate(cmd)
    run.meta.update({"kind": "prbs", "surface": surface, "amp_deg": amp_deg, "clock_hz": clock_hz})
    return run


def gust_run(freq_hz, seed, duration_s=30.0, fs_hz=1000.0, condition=NOMINAL, phase_rad=None, spec=None):
    """Open-loop gust characterisation run (vanes at ``freq_hz``, ailerons at zero).

    Parameters
    ----------
    freq_hz : float
        Vane frequency [Hz] (0.5/1/1.5/2 in Tables 4/5; the vanes run 0-4 Hz).
    seed : int
        Noise seed; also draws theta_0 when ``phase_rad`` is None.
    duration_s, fs_hz : float

    Returns
    -------
    run : RigRun
        ``VANE`` (measured vane angle), ``SNIFFER`` and every sensor, in periodic steady state.
    """
    if phase_rad is None:
        phase_rad = float(np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi))
    n = int(round(duration_s * fs_hz))
    rig = RigSimulator(condition, freq_hz=freq_hz, dt=1.0 / fs_hz, seed=seed, phase_rad=phase_rad, spec=spec)
    run = rig.simulate(np.zeros((n, 3)))
    run.meta.update({"kind": "gust"})
    return run
