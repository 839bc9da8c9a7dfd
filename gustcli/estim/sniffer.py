"""NASA's gust-sniffer estimates 1 and 2 (paper eqs. 80-95).

The sniffer is ``Y_sn(s) = G2(s) X_v(s) e^{-s t_g}`` (eq. 82).  Its noisy reading is filtered by

* estimate 1: a Kalman filter on the sinusoidal model at the gust frequency (eqs. 84-91),
  ``A_snf = [[0, 1], [-omega_g^2, 0]]``, ``C_snf = [1, 0]``, transfer function
  ``G3k(s) = C (sI - A + L C)^{-1} L`` (eq. 91);
* estimate 2: an eight-pole Butterworth low pass at 4.5 Hz (eq. 92).

The vane command is then recovered from the filtered output with eq. 95,
``u_v(t) = y_hat(t - angle(G)/omega_g + t_g) / |G(j omega_g)|``, ``G = G3 G2 G1`` (eq. 93),
and the gust state at the model is ``w(t) = x_v(t - t_d)`` (eq. 60).  Both steps are time
shifts of a single-frequency signal, so a required *advance* is replaced by the equivalent
delay modulo the gust period (exact in steady state, the paper's eq. 94 assumption); the
reconstruction is therefore causal.  G1 (vane command -> vane angle, eq. 54) is taken as
unity: the vane angle itself is the rig's vane input.  The filters are run in discrete time
(ZOH-sampled KF, bilinear Butterworth) and ``G3`` is evaluated from the discrete filter
actually used.
"""

import math

import numpy as np
import control
from scipy.linalg import solve_continuous_are
from scipy.signal import butter, lfilter, sosfilt, sosfreqz, ss2tf, freqz

__all__ = ["sinusoid_kf", "butterworth_lowpass", "filter_sniffer", "sniffer_gust_estimate", "periodic_shift"]


def sinusoid_kf(omega_g, q=None, r=None):
    """Continuous Kalman filter on the sinusoid model of eqs. 84-91.

    Parameters
    ----------
    omega_g : float
        Gust frequency [rad/s].
    q : float, optional
        Intensity of the process noise driving theta_sn_dot [deg^2/s^3]; default
        ``(0.005 omega_g^2)^2`` -- an assumption (the paper does not publish it): with the
        default ``r`` the filter poles sit at about ``-0.076 omega_g`` (settling in a few
        gust periods) and it rejects noise better than the 4.5 Hz Butterworth.
    r : float, optional
        Measurement-noise intensity [deg^2 s]; default ``0.15^2 * 1e-3`` (rig noise at 1 kHz).

    Returns
    -------
    kf : dict
        ``A`` (2, 2), ``C`` (1, 2), ``L`` (2, 1), ``G3k`` (control.StateSpace, eq. 91:
        input raw sniffer, output filtered sniffer).
    """
    A = np.array([[0.0, 1.0], [-omega_g**2, 0.0]])
    C = np.array([[1.0, 0.0]])
    G = np.array([[0.0], [1.0]])
    q = (0.005 * omega_g**2) ** 2 if q is None else float(q)
    r = 0.15**2 * 1e-3 if r is None else float(r)
    P = solve_continuous_are(A.T, C.T, G @ G.T * q, np.array([[r]]))
    res = A @ P + P @ A.T - P @ C.T @ C @ P / r + G @ G.T * q
    if np.linalg.norm(res) > 1e-6 * max(np.linalg.norm(P @ C.T @ C @ P / r), q):
        raise ArithmeticError("sinusoid KF Riccati residual too large")
    L = P @ C.T / r
    G3k = control.ss(A - L @ C, L, C, np.zeros((1, 1)))
    return {"A": A, "C": C, "L": L, "G3k": G3k}


def butterworth_lowpass(order=8, cutoff_hz=4.5):
    """Analog Butterworth low pass of eq. 92 as a cascade of second-order sections.

    Returns
    -------
    sys : control.StateSpace
        SISO, ``order`` states, unit DC gain.
    """
    _, p, _ = butter(order, 2.0 * math.pi * cutoff_hz, analog=True, output="zpk")
    p = p[np.argsort(p.imag)]
    sys = None
    for pk in p[p.imag > 0]:
        w2 = abs(pk) ** 2
        sec = control.tf([w2], [1.0, -2.0 * pk.real, w2])
        sys = sec if sys is None else control.series(sys, sec)
    if order % 2:
        pr = p[np.abs(p.imag) < 1e-9][0].real
        sys = control.series(sys, control.tf([-pr], [1.0, -pr]))
    return control.ss(sys)


def filter_sniffer(y, dt, freq_hz, method="kf", *, kf_q=None, kf_r=None, order=8, cutoff_hz=4.5):
    """Filter the raw sniffer (estimate 1 or 2) and return the filter's response at omega_g.

    Parameters
    ----------
    y : array_like, shape (N,)
        Raw sniffer [deg].
    dt : float
        Sample period [s].
    freq_hz : float
        Gust frequency [Hz].
    method : {"kf", "butter"}
        Estimate 1 (sinusoid KF, ZOH-sampled) or estimate 2 (Butterworth, bilinear).

    Returns
    -------
    y_hat : ndarray, shape (N,)
    G3 : complex
        Frequency response of the discrete filter at ``freq_hz``.
    """
    y = np.asarray(y, dtype=float)
    w = 2.0 * math.pi * freq_hz
    if method == "kf":
        kf = sinusoid_kf(w, kf_q, kf_r)
        d = control.sample_system(kf["G3k"], dt, method="zoh")
        num, den = ss2tf(d.A, d.B, d.C, d.D)
        yh = lfilter(num[0], den, y)
        _, h = freqz(num[0], den, worN=[freq_hz], fs=1.0 / dt)
        return yh, complex(h[0])
    if method == "butter":
        sos = butter(order, cutoff_hz, btype="low", fs=1.0 / dt, output="sos")
        _, h = sosfreqz(sos, worN=[freq_hz], fs=1.0 / dt)
        return sosfilt(sos, y), complex(h[0])
    raise ValueError(f"method must be 'kf' or 'butter', got {method!r}")


def periodic_shift(x, dt, delay_s, period_s):
    """Delay a steady single-frequency signal by ``delay_s`` (any sign) causally.

    A negative delay (an advance) is replaced by ``delay_s + n period_s >= 0``.  Fractional
    samples by linear interpolation; the first samples repeat ``x[0]``.

    Returns
    -------
    y : ndarray, shape (N,)
    applied_s : float
        The non-negative delay actually applied [s].
    """
    x = np.asarray(x, dtype=float)
    d = float(delay_s)
    if d < 0.0:
        d += math.ceil(-d / period_s) * period_s
    n = np.arange(x.size)
    return np.interp(n - d / dt, n, x, left=x[0]), d


def sniffer_gust_estimate(y_snf, dt, freq_hz, *, method="kf", K0, tau_s, t_snf_s, t_model_s,
                          kf_q=None, kf_r=None):
    """Gust state at the model from the sniffer (eqs. 93-95, then eq. 60).

    Parameters
    ----------
    y_snf : array_like, shape (N,)
        Raw sniffer [deg].
    dt : float
        Sample period [s].
    freq_hz : float
        Gust (vane) frequency [Hz].
    method : {"kf", "butter"}
        Estimate 1 or 2.
    K0, tau_s, t_snf_s : float
        Identified sniffer model G2 = K0/(tau s + 1) and vane-to-sniffer delay [s].
    t_model_s : float
        Vane-to-model convective delay t_d of eq. 60 [s].

    Returns
    -------
    est : dict
        ``theta, theta_dot, theta_ddot`` (N,) -- gust state w at the model [deg, deg/s, deg/s^2];
        ``u_v`` (N,) -- vane-angle reconstruction (eq. 95, at the vanes); ``G`` (complex, eq. 93
        at omega_g); ``delay_applied_s`` (the causal shift used for theta).
    """
    w = 2.0 * math.pi * freq_hz
    T = 1.0 / freq_hz
    yh, G3 = filter_sniffer(y_snf, dt, freq_hz, method, kf_q=kf_q, kf_r=kf_r)
    G2 = K0 / (1j * w * tau_s + 1.0)
    G = G3 * G2                     # eq. 93, G1 = 1
    phase = math.atan2(G.imag, G.real)
    gain = abs(G)
    # eq. 95: u_v(t) = y_hat(t - phase/w + t_g) / |G|  ->  delay of (phase/w - t_g)
    u_v, _ = periodic_shift(yh / gain, dt, phase / w - t_snf_s, T)
    # eq. 60: w(t) = x_v(t - t_d) -> total delay (t_d + phase/w - t_g)
    th, d_applied = periodic_shift(yh / gain, dt, t_model_s + phase / w - t_snf_s, T)
    # theta_dot = w theta(t + T/4) for a sinusoid
    thd, _ = periodic_shift(yh / gain, dt, t_model_s + phase / w - t_snf_s - 0.25 * T, T)
    return {"theta": th, "theta_dot": w * thd, "theta_ddot": -w * w * th, "u_v": u_v, "G": G,
            "delay_applied_s": d_applied}
