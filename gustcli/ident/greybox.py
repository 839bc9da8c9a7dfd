"""Grey-box identification for the tdt2025 campaign.

* :func:`fit_actuator` -- eq. 2 (K, zeta, wn, tau) of one aileron from a command/position
  record (PRBS), by output-error least squares on the exact sampled model
  (:func:`gustcli.plants.hydraulic_actuator.simulate_actuator`, fractional delay exact).
* :func:`sine_fit` / :func:`sniffer_effective` -- the effective sniffer delay ``t_d`` and
  scaling ``K_snfr`` of eq. 6 at one vane frequency from a gust-characterisation record
  (Tables 4/5 definition: ``y_snfr(t) = K_snfr theta_v(t - t_d)``, ``0 <= t_d < 1/f``).
* :func:`fit_sniffer_model` -- a delay-plus-first-order (or second-order) sniffer model
  ``G2(s) e^{-s t_g}`` (eqs. 80-83) fitted to a set of (f, t_d, K_snfr) numbers, with its
  residual.
"""

import numpy as np
from scipy.optimize import least_squares

try:  # small dense problems: multi-threaded BLAS only adds contention (50x slower on a loaded host)
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover
    threadpool_limits = None

from gustcli.plants.hydraulic_actuator import simulate_actuator

__all__ = ["fit_actuator", "sine_fit", "sniffer_effective", "fit_sniffer_model", "sniffer_effective_model",
           "convective_delay"]


def _arx_guess(u, y, dt, max_delay=20):
    """Initial (K, zeta, wn, tau) from a second-order ARX fit with a delay scan."""
    best = None
    for d in range(max_delay + 1):
        k0 = d + 2
        X = np.column_stack([y[k0 - 1:-1], y[k0 - 2:-2], u[k0 - d - 1:u.size - d - 1],
                             u[k0 - d - 2:u.size - d - 2]])
        yy = y[k0:]
        th, *_ = np.linalg.lstsq(X, yy, rcond=None)
        r = float(np.sum((yy - X @ th) ** 2))
        if best is None or r < best[0]:
            best = (r, d, th)
    _, d, (a1, a2, b1, b2) = best
    z = np.roots([1.0, -a1, -a2]).astype(complex)
    s = np.log(z) / dt
    wn = float(np.clip(np.sqrt(np.abs(s[0] * s[1])), 10.0, 1500.0))
    zeta = float(np.clip(-np.sum(s.real) / (2.0 * wn), 0.1, 1.2))
    K = float(np.clip((b1 + b2) / (1.0 - a1 - a2), 0.2, 2.5))
    return K, zeta, wn, (d + 0.5) * dt


def fit_actuator(cmd, pos, dt, *, x0=None, skip=0):
    """Output-error fit of eq. 2 to one surface's command and measured position.

    Parameters
    ----------
    cmd, pos : array_like, shape (N,)
        Command and measured position [deg] sampled every ``dt``; zero initial state.
    dt : float
        Sampling period [s].
    x0 : sequence of 4 floats, optional
        Initial guess (K, zeta, wn [rad/s], tau [s]); default from a second-order ARX fit
        with a delay scan, plus two neighbouring delay starts.
    skip : int
        Samples excluded from the cost at the start.

    Returns
    -------
    fit : dict
        ``K, zeta, wn, tau`` (estimates), ``stderr`` (dict, 1-sigma from the Jacobian),
        ``fit_percent`` (100 (1 - |e| / |y - mean y|)), ``rms_residual`` [deg], ``cost``.
    """
    if threadpool_limits is not None:
        with threadpool_limits(limits=1):
            return _fit_actuator(cmd, pos, dt, x0, skip)
    return _fit_actuator(cmd, pos, dt, x0, skip)


def _fit_actuator(cmd, pos, dt, x0, skip):
    u = np.asarray(cmd, dtype=float)
    y = np.asarray(pos, dtype=float)

    def resid(p):
        K, z, wn, tau = p
        yh = simulate_actuator(u, dt, K, z, wn, tau, position_only=True)
        return (yh - y)[skip:]

    lo = np.array([0.1, 0.05, 5.0, 0.0])
    hi = np.array([3.0, 1.5, 2000.0, 0.05])
    if x0 is not None:
        starts = [x0]
    else:
        g = _arx_guess(u, y, dt)
        starts = [g, (g[0], g[1], g[2], max(g[3] - dt, 0.0)), (g[0], g[1], g[2], g[3] + dt)]
    best = None
    for s0 in starts:
        s0 = np.clip(np.asarray(s0, dtype=float), lo + 1e-9, hi - 1e-9)
        # tau enters piecewise smoothly (fractional ZOH); scale the variables for the solver
        sol = least_squares(resid, s0, bounds=(lo, hi), x_scale=np.array([0.1, 0.1, 20.0, 1e-3]),
                            diff_step=1e-6, xtol=1e-10, ftol=1e-10, gtol=1e-10)
        if best is None or sol.cost < best.cost:
            best = sol
    e = best.fun
    n, k = e.size, best.x.size
    s2 = float(e @ e) / max(n - k, 1)
    try:
        cov = np.linalg.inv(best.jac.T @ best.jac) * s2
        se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        se = np.full(4, np.nan)
    yc = y[skip:] - y[skip:].mean()
    names = ("K", "zeta", "wn", "tau")
    out = {nm: float(v) for nm, v in zip(names, best.x)}
    out["stderr"] = {nm: float(v) for nm, v in zip(names, se)}
    out["fit_percent"] = float(100.0 * (1.0 - np.linalg.norm(e) / np.linalg.norm(yc)))
    out["rms_residual"] = float(np.sqrt(np.mean(e**2)))
    out["cost"] = float(best.cost)
    return out


def sine_fit(t, y, freq_hz):
    """Least-squares sinusoid at a known frequency: ``y ~ c + a sin(w t) + b cos(w t)``.

    Parameters
    ----------
    t, y : array_like, shape (N,)
    freq_hz : float

    Returns
    -------
    amp : float
        Amplitude (units of y).
    phase : float
        Phase [rad] of ``amp sin(w t + phase)``.
    offset : float
    """
    t = np.asarray(t, dtype=float)
    w = 2.0 * np.pi * freq_hz
    X = np.column_stack([np.ones_like(t), np.sin(w * t), np.cos(w * t)])
    c, a, b = np.linalg.lstsq(X, np.asarray(y, dtype=float), rcond=None)[0]
    return float(np.hypot(a, b)), float(np.arctan2(b, a)), float(c)


def sniffer_effective(t, vane, sniffer, freq_hz):
    """Effective delay and scaling of eq. 6 from one gust-characterisation record.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time [s].
    vane, sniffer : array_like, shape (N,)
        Measured vane angle and sniffer reading [deg].
    freq_hz : float
        Vane frequency [Hz].

    Returns
    -------
    t_d : float
        Delay [s] in ``[0, 1/f)`` such that ``sniffer ~ K vane(t - t_d)``.
    K : float
        Scaling ``|sniffer| / |vane|``.
    """
    av, pv, _ = sine_fit(t, vane, freq_hz)
    asn, psn, _ = sine_fit(t, sniffer, freq_hz)
    lag = np.mod(pv - psn, 2.0 * np.pi)
    return float(lag / (2.0 * np.pi * freq_hz)), float(asn / av)


def sniffer_effective_model(freq_hz, K0, delay_s, tau_s=None, wc=None, zeta=None):
    """Effective (t_d, K) of a delay-plus-dynamics sniffer model at given frequencies.

    First order ``K0 / (tau s + 1)`` when ``tau_s`` is given, else second order
    ``K0 wc^2 / (s^2 + 2 zeta wc s + wc^2)``; ``t_d`` is wrapped into ``[0, 1/f)``.

    Returns
    -------
    t_d, K : ndarray, shape (F,)
    """
    w = 2.0 * np.pi * np.atleast_1d(np.asarray(freq_hz, dtype=float))
    s = 1j * w
    if tau_s is not None:
        G = K0 / (tau_s * s + 1.0)
    else:
        G = K0 * wc**2 / (s**2 + 2.0 * zeta * wc * s + wc**2)
    lag = w * delay_s - np.angle(G)
    return np.mod(lag, 2.0 * np.pi) / w, np.abs(G)


def fit_sniffer_model(freq_hz, t_d, K, *, order=1, delay0=None):
    """Fit ``G2(s) e^{-s t_g}`` (eqs. 80-83) to effective delays and scalings.

    The published delays (Table 4) are defined modulo the vane period, so the model's
    phase is wrapped the same way before comparison.  Residuals are relative
    (``(model - data) / data``) for both quantities.

    Parameters
    ----------
    freq_hz, t_d, K : array_like, shape (F,)
        Vane frequencies [Hz], effective delays [s], scalings [-].
    order : {1, 2}
        First-order lag ``K0/(tau s+1)`` or second-order ``K0 wc^2/(s^2+2 zeta wc s+wc^2)``.
    delay0 : float, optional
        Initial delay guess [s]; default from the slope of the unwrapped phase.

    Returns
    -------
    fit : dict
        ``K0, delay_s`` and ``tau_s`` (order 1) or ``wc, zeta`` (order 2); ``t_d_model``,
        ``K_model`` (F,), ``resid_t_d_s``, ``resid_K`` (model - data), ``max_abs_resid_t_d_s``,
        ``max_abs_resid_K``, ``rms_rel_resid``.
    """
    f = np.asarray(freq_hz, dtype=float)
    td = np.asarray(t_d, dtype=float)
    Kd = np.asarray(K, dtype=float)
    if delay0 is None:
        # unwrap the lag so it grows with frequency (smallest non-negative increments)
        lag = 2.0 * np.pi * f * td
        order_idx = np.argsort(f)
        un = lag[order_idx].copy()
        for i in range(1, un.size):
            while un[i] < un[i - 1]:
                un[i] += 2.0 * np.pi
        w = 2.0 * np.pi * f[order_idx]
        delay0 = float(np.polyfit(w, un, 1)[0]) if un.size > 1 else float(td[0])

    def model(p):
        if order == 1:
            return sniffer_effective_model(f, p[0], p[1], tau_s=p[2])
        return sniffer_effective_model(f, p[0], p[1], wc=p[2], zeta=p[3])

    def resid(p):
        tdm, Km = model(p)
        dt = tdm - td
        period = 1.0 / f
        dt = (dt + 0.5 * period) % period - 0.5 * period   # wrap-aware delay error
        return np.r_[dt / td, (Km - Kd) / Kd]

    if order == 1:
        p0, lo, hi = [Kd.mean(), delay0, 0.01], [0.0, 0.0, 0.0], [10.0, 20.0, 1.0]
    elif order == 2:
        p0, lo, hi = [Kd.mean(), delay0, 60.0, 0.8], [0.0, 0.0, 1.0, 0.05], [10.0, 20.0, 1e4, 5.0]
    else:
        raise ValueError("order must be 1 or 2")
    sol = least_squares(resid, p0, bounds=(lo, hi), xtol=1e-14, ftol=1e-14, gtol=1e-14)
    tdm, Km = model(sol.x)
    period = 1.0 / f
    rt = (tdm - td + 0.5 * period) % period - 0.5 * period
    out = {"K0": float(sol.x[0]), "delay_s": float(sol.x[1])}
    if order == 1:
        out["tau_s"] = float(sol.x[2])
    else:
        out["wc"], out["zeta"] = float(sol.x[2]), float(sol.x[3])
    out.update({
        "t_d_model": tdm, "K_model": Km, "resid_t_d_s": rt, "resid_K": Km - Kd,
        "max_abs_resid_t_d_s": float(np.max(np.abs(rt))), "max_abs_resid_K": float(np.max(np.abs(Km - Kd))),
        "rms_rel_resid": float(np.sqrt(np.mean(sol.fun**2))),
    })
    return out


def convective_delay(freq_hz, t, vane, response, H, *, max_delay_s=5.0, step_s=1e-4):
    """Vane-to-model convective delay (eq. 60) from gust runs and a model frequency response.

    The measured phase of a model sensor (e.g. SG01) relative to the vane angle is the model's
    own phase ``angle(H(j w))`` (vane-at-model input -> sensor) minus ``w t_d``.  Each frequency
    gives ``t_d`` modulo its period; the delay consistent with all frequencies is found by a
    grid search on the wrapped phase error, then refined.  It remains ambiguous modulo the
    frequencies' common period (2 s for 0.5/1/1.5/2 Hz); the smallest candidate is returned.

    Parameters
    ----------
    freq_hz : sequence of float, shape (F,)
    t : sequence of arrays
        Time of each run [s].
    vane, response : sequence of arrays
        Measured vane angle and sensor response of each run.
    H : array_like of complex, shape (F,)
        Model response of the sensor to the vane angle at the model at each frequency (include the
        rate/acceleration inputs: ``H_pos + j w H_rate - w^2 H_acc``).
    max_delay_s, step_s : float
        Search range and grid step [s].

    Returns
    -------
    fit : dict
        ``t_d_s`` (delay), ``resid_phase_deg`` (F,), ``gain_ratio`` (F,) measured/model gain.
    """
    f = np.asarray(freq_hz, dtype=float)
    w = 2.0 * np.pi * f
    H = np.asarray(H, dtype=complex)
    phm = np.empty(f.size)
    gr = np.empty(f.size)
    for i in range(f.size):
        av, pv, _ = sine_fit(t[i], vane[i], f[i])
        ar, pr, _ = sine_fit(t[i], response[i], f[i])
        phm[i] = pr - pv
        gr[i] = (ar / av) / abs(H[i])
    target = np.angle(H) - phm            # = w t_d (mod 2 pi)
    grid = np.arange(0.0, max_delay_s, step_s)

    def cost(td):
        e = np.angle(np.exp(1j * (np.outer(np.atleast_1d(td), w) - target)))
        return np.sum(e**2, axis=1)

    c = cost(grid)
    # the delay is only defined modulo the common period of the frequencies (2 s for
    # 0.5/1/1.5/2 Hz): take the smallest delay whose cost ties with the global minimum
    tie = c <= c.min() + max(1e-3 * c.min(), 1e-6)
    td0 = grid[int(np.argmax(tie))]
    fine = np.linspace(td0 - step_s, td0 + step_s, 201)
    td = float(fine[int(np.argmin(cost(fine)))])
    res = np.angle(np.exp(1j * (w * td - target)))
    return {"t_d_s": td, "resid_phase_deg": np.rad2deg(res), "gain_ratio": gr}
