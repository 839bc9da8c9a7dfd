"""Surrogate rig of the ICE/SACCON forced-roll experiment (saccon-roll-feedforward-sindy).

The tunnel data are not public; this module generates deterministic stand-in
records from the structure and numbers the paper publishes.  Every number is
passed in by the caller (the campaign TOML), nothing published is hard-coded.

Disturbance (sec. 4.1)
    The roll moment produced by the forced roll motion obeys the SINDy model form
    of eqs. 1-2 with the candidate library of eq. 6 (:data:`LIBRARY`)::

        dC_l/dt = ξ_Cl C_l + ξ_φCl φ C_l + Σ_i ξ_i f_i(φ, φ̇, φ̈)

    with φ in rad (eq. 9 at α = 10° then reproduces the published 1 Hz
    uncontrolled r.m.s. 0.0066, sec. 5.1).  It is integrated exactly for inputs
    that vary linearly between samples (first-order hold).
Roll manoeuvres (secs. 2.1, 5.2)
    φ = A sin(2π f t) with A = 20°, or a superposition of four sines.
Actuator (secs. 2.2, 4.2; Fig. 3)
    Two Coanda slot jets (left: +C_l, right: -C_l) fed by proportional valves.
    Valve voltage -> play (backlash) hysteresis of half-width ``h`` -> steady
    calibration C_ss(V) (zero below the cracking voltage, a quadratic knee, then
    linear with slope ``gain`` [1/V]; the average of the two hysteresis branches
    is exactly C_ss) -> linear dynamics with unit DC gain (the published nominal
    plant of sec. 4.2 divided by its DC gain, including its RHP zero).
Sensors
    White Gaussian noise on the roll angle and on the balance roll moment.
    The controller's φ̇ and φ̈ are formed from the noisy φ by its kinematic
    filter, so their noise is the φ noise differentiated (sec. 5.1: "higher
    frequency noise is being amplified").
Aerodynamic content outside the SINDy library (sec. 4.1, Fig. 6)
    A band-limited random roll moment added to the in-library response; its
    r.m.s. follows from a published validation correlation by
    :func:`out_of_library_sigma` (the correlation of a signal with itself
    plus independent content), and it is realised by
    :func:`out_of_library_content`.
Plant variation across runs (sec. 4.2, Fig. 7b)
    Every run (identification or controlled) draws its own effector gain and
    time scale, :func:`draw_effector`.
"""

from dataclasses import dataclass

import numpy as np
from scipy import signal

from gustcli.sim.signals import prbs

__all__ = [
    "LIBRARY",
    "KINEMATIC_NAMES",
    "ValveModel",
    "periodic_roll",
    "four_sine_roll",
    "library_columns",
    "integrate_roll_model",
    "scale_input_terms",
    "blend_coefficients",
    "periodic_rms",
    "lead_time",
    "interp_gain",
    "valve_calibration",
    "valve_inverse",
    "valve_hysteresis",
    "valve_commands",
    "actuator_dynamics",
    "actuator_response",
    "prbs_experiment",
    "measure",
    "out_of_library_sigma",
    "out_of_library_content",
    "draw_effector",
]

#: Candidate library of eq. 6, in the term grammar of :mod:`gustcli.ident.sindy`.
LIBRARY = ("Cl", "phi*Cl", "phi*phidot", "phi*phiddot", "phidot*phiddot", "phi", "phidot", "phiddot")
#: Names of the kinematic inputs (eq. 3): roll angle [rad], rate [rad/s], acceleration [rad/s²].
KINEMATIC_NAMES = ("phi", "phidot", "phiddot")


@dataclass(frozen=True)
class ValveModel:
    """One proportional valve + slot-jet effector (sec. 2.2, Fig. 3).

    Attributes
    ----------
    gain : float
        Slope of the linear part of the steady calibration [C_l / V].
    v_crack : float
        Voltage below which the valve passes no flow [V].
    knee : float
        Width of the quadratic knee above ``v_crack`` [V].
    hysteresis : float
        Half-width ``h`` of the play operator [V] (loop width 2h, Fig. 3).
    v_max : float
        Saturation of the valve command [V].
    """

    gain: float
    v_crack: float = 1.5
    knee: float = 2.0
    hysteresis: float = 0.25
    v_max: float = 10.0


def _kin(phi, phidot, phiddot):
    return {"phi": phi, "phidot": phidot, "phiddot": phiddot}


def periodic_roll(t, freq_hz, amp_rad):
    """Forced periodic roll φ = A sin(2π f t) and its derivatives (sec. 2.1).

    Parameters
    ----------
    t : array_like, shape (T,)
        Time [s].
    freq_hz : float
        Roll frequency [Hz] (paper: 0.5, 1.0, 1.5, 2.0).
    amp_rad : float
        Amplitude [rad] (paper: 20°).

    Returns
    -------
    kin : dict
        ``phi`` [rad], ``phidot`` [rad/s], ``phiddot`` [rad/s²], each shape (T,).
    """
    t = np.asarray(t, dtype=float)
    w = 2.0 * np.pi * float(freq_hz)
    s, c = np.sin(w * t), np.cos(w * t)
    return _kin(amp_rad * s, amp_rad * w * c, -amp_rad * w * w * s)


def four_sine_roll(t, freqs_hz, amps_rad, phases_rad):
    """Pseudo-random manoeuvre: superposition of four sines (sec. 5.2).

    Parameters
    ----------
    t : array_like, shape (T,)
        Time [s].
    freqs_hz, amps_rad, phases_rad : array_like, shape (K,)
        Frequency [Hz], amplitude [rad] and phase [rad] of each sine.

    Returns
    -------
    kin : dict
        ``phi``, ``phidot``, ``phiddot``, each shape (T,).
    """
    t = np.asarray(t, dtype=float)
    phi = np.zeros_like(t)
    phid = np.zeros_like(t)
    phidd = np.zeros_like(t)
    for f, a, p in zip(freqs_hz, amps_rad, phases_rad):
        w = 2.0 * np.pi * float(f)
        s, c = np.sin(w * t + p), np.cos(w * t + p)
        phi += a * s
        phid += a * w * c
        phidd -= a * w * w * s
    return _kin(phi, phid, phidd)


def library_columns(kin):
    """Input part f(φ, φ̇, φ̈) of the library (eq. 3), keyed by term name.

    Parameters
    ----------
    kin : dict
        ``phi``, ``phidot``, ``phiddot``, each shape (T,).

    Returns
    -------
    cols : dict of str to ndarray, shape (T,)
        The six input terms of eq. 3 (the two C_l terms are state-dependent).
    """
    p, pd, pdd = (np.asarray(kin[k], dtype=float) for k in KINEMATIC_NAMES)
    return {"phi*phidot": p * pd, "phi*phiddot": p * pdd, "phidot*phiddot": pd * pdd,
            "phi": p, "phidot": pd, "phiddot": pdd}


def _check_coef(coef):
    unknown = set(coef) - set(LIBRARY)
    if unknown:
        raise ValueError(f"unknown roll-model terms {sorted(unknown)}; expected a subset of {LIBRARY}")


def integrate_roll_model(t, kin, coef, cl0=0.0):
    """Integrate the roll-moment model of eqs. 1-2 with library eq. 6.

    ``dC_l/dt = (ξ_Cl + ξ_φCl φ) C_l + g(t)``, ``g = Σ ξ_i f_i`` is integrated
    with the exact first-order-hold recursion
    ``C[k+1] = E C[k] + β0 g[k] + β1 g[k+1]``, ``E = exp(a T)``,
    ``β1 = (E - 1 - aT) / (a² T)``, ``β0 = (E - 1)/a - β1`` (a frozen over a step
    when ξ_φCl ≠ 0).

    Parameters
    ----------
    t : array_like, shape (T,)
        Uniform time grid [s].
    kin : dict
        Kinematics ``phi``, ``phidot``, ``phiddot`` on ``t``.
    coef : dict of str to float
        Coefficients by term of :data:`LIBRARY` (missing terms are 0), in
        C_l/s per unit of the term.
    cl0 : float
        C_l at ``t[0]``.

    Returns
    -------
    cl : ndarray, shape (T,)
    """
    _check_coef(coef)
    t = np.asarray(t, dtype=float)
    T = float(t[1] - t[0])
    cols = library_columns(kin)
    g = np.zeros_like(t)
    for k, v in cols.items():
        if coef.get(k, 0.0) != 0.0:
            g += float(coef[k]) * v
    a0 = float(coef.get("Cl", 0.0))
    a1 = float(coef.get("phi*Cl", 0.0))

    def weights(a):
        a = np.asarray(a, dtype=float)
        aT = a * T
        small = np.abs(aT) < 1e-6
        E = np.exp(aT)
        safe = np.where(small, 1.0, a)
        i0 = np.where(small, T * (1 + aT / 2), (E - 1.0) / safe)
        b1 = np.where(small, T * (0.5 + aT / 6), (E - 1.0 - aT) / (safe * safe * T))
        return E, i0 - b1, b1

    if a1 == 0.0:
        E, b0, b1 = (float(x) for x in weights(a0))
        zi = np.array([cl0 - b1 * g[0]])  # lfilter state so that y[0] = cl0
        # y[k] = b1 g[k] + b0 g[k-1] + E y[k-1]; the initial state makes y[0] = cl0
        cl, _ = signal.lfilter([b1, b0], [1.0, -E], g, zi=zi)
        return cl
    E, b0, b1 = weights(a0 + a1 * np.asarray(kin["phi"], dtype=float))
    cl = np.empty_like(t)
    cl[0] = cl0
    for k in range(t.size - 1):  # time-varying pole: sequential recursion
        cl[k + 1] = E[k] * cl[k] + b0[k] * g[k] + b1[k] * g[k + 1]
    return cl


def scale_input_terms(coef, factor):
    """Multiply the input terms (B of eq. 2) by ``factor``; A (C_l terms) unchanged.

    The response is linear in B, so this scales the disturbance amplitude
    without changing its dynamics.
    """
    _check_coef(coef)
    return {k: (float(v) if k in ("Cl", "phi*Cl") else float(v) * factor) for k, v in coef.items()}


def blend_coefficients(c1, c2, w):
    """Coefficient-wise blend ``(1 - w) c1 + w c2`` of two roll models."""
    _check_coef(c1)
    _check_coef(c2)
    keys = [k for k in LIBRARY if k in c1 or k in c2]
    return {k: (1.0 - w) * float(c1.get(k, 0.0)) + w * float(c2.get(k, 0.0)) for k in keys}


def periodic_rms(coef, freq_hz, amp_rad, fs_hz, *, periods=4):
    """Steady-state r.m.s. (mean removed) of C_l for a periodic roll (sec. 5.1).

    Parameters
    ----------
    coef : dict
        Roll model coefficients (see :func:`integrate_roll_model`).
    freq_hz, amp_rad : float
        Roll frequency [Hz] and amplitude [rad].
    fs_hz : float
        Sampling rate [Hz].
    periods : int
        Number of periods averaged after the transient has decayed.

    Returns
    -------
    rms : float
    """
    lead = lead_time(coef, freq_hz)
    n = int(round((lead + periods / freq_hz) * fs_hz))
    t = np.arange(n) / fs_hz - lead
    cl = integrate_roll_model(t, periodic_roll(t, freq_hz, amp_rad), coef)
    x = cl[t >= 0.0]
    x = x[: int(round(periods / freq_hz * fs_hz))]
    return float(np.sqrt(np.mean((x - x.mean()) ** 2)))


def lead_time(coef, freq_hz=None):
    """Lead-in [s] after which the model's start transient has decayed to e^-8.

    Parameters
    ----------
    coef : dict
        Roll model coefficients; the pole is ``coef["Cl"]`` [1/s].
    freq_hz : float, optional
        Round up to whole periods of this frequency, so that a record started
        after the lead-in begins at φ = 0.
    """
    a = abs(float(coef.get("Cl", -1.0))) or 1.0
    lead = 8.0 / a
    if freq_hz:
        lead = np.ceil(lead * freq_hz) / freq_hz  # whole periods: the record starts at φ = 0
    return float(lead)


def interp_gain(alpha_deg, alpha_ref, gain_ref):
    """Actuator gain at ``alpha_deg`` by linear inter/extrapolation in α.

    Parameters
    ----------
    alpha_deg : float
    alpha_ref, gain_ref : array_like, shape (2,)
        Two anchor points (α [deg], gain [C_l/V]).
    """
    (a0, a1), (g0, g1) = alpha_ref, gain_ref
    return float(g0 + (g1 - g0) * (alpha_deg - a0) / (a1 - a0))


def valve_calibration(v, valve):
    """Average-branch steady calibration C_ss(V) of one effector (Fig. 3).

    Parameters
    ----------
    v : array_like
        Effective valve voltage [V].
    valve : ValveModel

    Returns
    -------
    c : ndarray
        |C_l| produced in steady state, same shape as ``v``.
    """
    v = np.asarray(v, dtype=float)
    x = v - valve.v_crack
    k, w = valve.gain, valve.knee
    return np.where(x <= 0.0, 0.0, np.where(x < w, k * x * x / (2.0 * w), k * (x - 0.5 * w)))


def valve_inverse(c, valve):
    """Voltage that yields |C_l| = ``c`` on the average branch (the controller's map, sec. 2.2).

    ``c <= 0`` gives 0 V (valve closed); the result is saturated at ``v_max``.
    """
    c = np.asarray(c, dtype=float)
    k, w = valve.gain, valve.knee
    cw = k * w / 2.0  # C_ss at the end of the knee
    pos = np.maximum(c, 0.0)
    x = np.where(pos < cw, np.sqrt(2.0 * w * pos / k), pos / k + 0.5 * w)
    v = np.where(c > 0.0, valve.v_crack + x, 0.0)
    return np.minimum(v, valve.v_max)


def valve_hysteresis(v, half_width, y0=None):
    """Play (backlash) operator: the valve's hysteresis (sec. 2.2, Fig. 3).

    ``y[k] = min(max(y[k-1], v[k] - h), v[k] + h)``.

    Parameters
    ----------
    v : array_like, shape (T,)
        Commanded voltage [V].
    half_width : float
        h [V].
    y0 : float, optional
        Initial effective voltage (default ``v[0]``).

    Returns
    -------
    y : ndarray, shape (T,)
        Effective voltage [V].
    """
    from gustcli.sim.play import play

    # sequential by nature (rate-independent memory): the compiled loop, bit-identical to the Python one
    return play(v, half_width, y0)


def valve_commands(u_volts, gain_model, valve):
    """Split a signed actuator demand over the two valves (Fig. 4 actuator interface).

    The linear controller works in the units of the plant model (C_l per V,
    sec. 4.2); its demand ``u`` asks for a steady roll moment
    ``gain_model * u``.  Positive demands go to the left effector, negative to
    the right one, each through the inverse of the average calibration
    branch (sec. 2.2: "the average between the two branches ... is used for the
    controller").

    Parameters
    ----------
    u_volts : array_like, shape (T,)
        Demand [V, plant-model units].
    gain_model : float
        DC gain of the controller's plant model [C_l / V].
    valve : ValveModel
        The controller's calibration (average branch).

    Returns
    -------
    v_left, v_right : ndarray, shape (T,)
        Valve voltages [V].
    """
    c = gain_model * np.asarray(u_volts, dtype=float)
    return valve_inverse(c, valve), valve_inverse(-c, valve)


def actuator_dynamics(num, den, dt, time_scale=1.0):
    """Unit-DC-gain discrete actuator dynamics from the nominal plant (sec. 4.2).

    Parameters
    ----------
    num, den : array_like
        Continuous transfer-function coefficients (descending powers of s).
    dt : float
        Sampling period [s].
    time_scale : float
        Perturbation factor τ: the dynamics become ``H(τ s)`` (poles and zeros
        divided by τ) — the experiment-to-experiment spread of Fig. 7b.

    Returns
    -------
    b, a : ndarray
        Discrete (ZOH) transfer-function coefficients in z^-1 with unit DC gain.
    """
    num = np.atleast_1d(np.asarray(num, dtype=float))
    den = np.atleast_1d(np.asarray(den, dtype=float))
    n = den.size - 1
    # H(τ s): coefficient of s^j multiplied by τ^j
    num_s = num * time_scale ** np.arange(num.size - 1, -1, -1)
    den_s = den * time_scale ** np.arange(n, -1, -1)
    b, a, _ = signal.cont2discrete((num_s, den_s), dt, method="zoh")
    b = np.atleast_1d(np.squeeze(b))
    a = np.atleast_1d(np.squeeze(a))
    dc = np.sum(b) / np.sum(a)
    return b / dc, a


def _filter_from_rest(b, a, x):
    """lfilter started in steady state at x[0] (unit DC gain assumed)."""
    zi = signal.lfilter_zi(b, a) * x[0]
    y, _ = signal.lfilter(b, a, x, zi=zi)
    return y


def actuator_response(v_left, v_right, valve, dyn):
    """Roll moment produced by the two effectors (secs. 2.2, 4.2).

    Parameters
    ----------
    v_left, v_right : array_like, shape (T,)
        Valve voltage commands [V].
    valve : ValveModel
        True valve (hysteresis, calibration).
    dyn : tuple (b, a)
        Unit-DC-gain discrete dynamics from :func:`actuator_dynamics`.

    Returns
    -------
    cl : ndarray, shape (T,)
        C_l of the actuators (left positive).
    """
    out = []
    for v in (v_left, v_right):
        v = np.clip(np.asarray(v, dtype=float), 0.0, valve.v_max)
        c = valve_calibration(valve_hysteresis(v, valve.hysteresis), valve)
        out.append(_filter_from_rest(dyn[0], dyn[1], c))
    return out[0] - out[1]


def prbs_experiment(n, v_lo, v_hi, valve, dyn, *, clock, nbits, seed, lead=500):
    """One PRBS identification run of the left effector (sec. 4.2, Fig. 7a).

    Parameters
    ----------
    n : int
        Samples kept.
    v_lo, v_hi : float
        The two PRBS voltage levels [V] (paper: within 2-10 V).
    valve : ValveModel
    dyn : tuple (b, a)
        Unit-DC-gain dynamics of this experiment.
    clock, nbits, seed : int
        PRBS parameters (:func:`gustcli.sim.signals.prbs`).
    lead : int
        Samples simulated at ``v_lo`` before the record (discarded).

    Returns
    -------
    v : ndarray, shape (n,)
        Valve voltage [V].
    cl : ndarray, shape (n,)
        Noise-free roll moment coefficient.
    """
    u = prbs(n, clock=clock, nbits=nbits, seed=seed, amplitude=(v_hi - v_lo) / 2.0,
             offset=(v_hi + v_lo) / 2.0)
    v = np.concatenate([np.full(lead, float(v_lo)), u])
    cl = actuator_response(v, np.zeros_like(v), valve, dyn)
    return u, cl[lead:]


def measure(x, sigma, rng):
    """Add white Gaussian sensor noise of standard deviation ``sigma``."""
    x = np.asarray(x, dtype=float)
    return x + float(sigma) * rng.standard_normal(x.shape)


def out_of_library_sigma(sigma_in, correlation, sigma_noise=0.0):
    """r.m.s. of independent content that lowers a model's correlation to ``correlation``.

    If the measurement is ``y = m + e + n`` with the exact in-library response
    ``m`` (r.m.s. ``sigma_in``), independent out-of-library content ``e`` and
    sensor noise ``n``, the correlation of the model ``m`` with ``y`` is
    ``r = σ_m / sqrt(σ_m² + σ_e² + σ_n²)``; solved for σ_e::

        σ_e = sqrt(σ_m² (1/r² - 1) - σ_n²)

    Parameters
    ----------
    sigma_in : float
        r.m.s. of the in-library response [C_l].
    correlation : float
        Published correlation, 0 < r <= 1.
    sigma_noise : float
        r.m.s. of the C_l sensor noise already in the measurement [C_l].

    Returns
    -------
    sigma_e : float
        [C_l]

    Raises
    ------
    ValueError
        ``correlation`` outside (0, 1], or the sensor noise alone already
        lowers the correlation below ``correlation``.
    """
    r = float(correlation)
    if not 0.0 < r <= 1.0:
        raise ValueError(f"correlation {r} outside (0, 1]")
    var = float(sigma_in) ** 2 * (1.0 / (r * r) - 1.0) - float(sigma_noise) ** 2
    if var < 0.0:
        raise ValueError(f"sensor noise {sigma_noise:g} alone lowers the correlation below {r}")
    return float(np.sqrt(var))


def out_of_library_content(n, dt, sigma, cutoff_hz, rng, order=2):
    """Band-limited random roll moment of r.m.s. ``sigma`` (content outside the library).

    White Gaussian noise through a Butterworth low-pass (zero phase), scaled so
    that the realised record has r.m.s. exactly ``sigma`` (mean removed).

    Parameters
    ----------
    n : int
        Samples.
    dt : float
        Sampling period [s].
    sigma : float
        r.m.s. [C_l].
    cutoff_hz : float
        Low-pass cut-off [Hz].
    rng : numpy.random.Generator
    order : int
        Butterworth order.

    Returns
    -------
    e : ndarray, shape (n,)
    """
    w = rng.standard_normal(int(n))
    if sigma == 0.0:
        return np.zeros(int(n))
    sos = signal.butter(int(order), float(cutoff_hz), fs=1.0 / dt, output="sos")
    x = signal.sosfiltfilt(sos, w)
    x = x - x.mean()
    return float(sigma) * x / np.sqrt(np.mean(x * x))


def draw_effector(rng, gain, spread):
    """One run's effector: gain and time scale with a relative 1-σ ``spread`` (Fig. 7b family).

    Parameters
    ----------
    rng : numpy.random.Generator
    gain : float
        Nominal slope of the calibration at this α [C_l/V].
    spread : float
        Relative 1-σ spread of the gain and of the time scale.

    Returns
    -------
    gain_j : float
    time_scale_j : float
    """
    z = rng.standard_normal(2)
    return float(gain) * (1.0 + float(spread) * z[0]), 1.0 + float(spread) * z[1]
