"""Boeing's extended Kalman filter of the gust-vane phase and frequency (paper eqs. 6-18).

The sniffer reading is band-passed (0.1-5 Hz), inverse-scaled by ``K_snfr`` (eq. 7) and fed
to a two-state EKF, ``x = [omega, phi]`` (rad/s, rad)::

    x[k+1] = [[1, 0], [dt, 1]] x[k] + w[k]                       (eq. 8, forward Euler)
    y[k]   = theta_amp sin(phi[k]) + v[k]                         (eq. 9)

with ``w ~ N(0, Q)``, ``v ~ N(0, R)``.  Time update eqs. 10-11, measurement update
eqs. 12-15, outputs eqs. 16-18.  The advance ``t_d`` of eq. 7 is applied to the phase
(``phi + omega t_d``), which is exact for the sinusoid of eq. 3 and keeps the filter causal.

Units of the published tuning (Sec. IV.A.1): ``Q = diag(1.6e-4 Hz, 0.0573 deg)``, ``R = 6 deg``.
The entries are read as the covariance entries expressed in the filter's own state units:
``Q = diag(2 pi 1.6e-4, 0.0573 pi/180) = diag(1.005e-3, 1.000e-3)`` (rad/s, rad) and
``R = 6`` (deg^2, the measurement being in degrees of vane angle).  The paper gives only
the magnitudes, so this reading is an interpretation (noted in the report).

The filter is inherently sequential; it is written as a scalar Python loop (no per-step
numpy allocation), ~1 us per sample.
"""

import math

import numpy as np
from scipy.signal import butter, sosfilt, sosfreqz

__all__ = ["PAPER_Q", "PAPER_R", "ekf_gust_phase", "bandpass_sniffer", "bandpass_phase_lag", "sniffer_to_vane"]

PAPER_Q = (2.0 * math.pi * 1.6e-4, 0.0573 * math.pi / 180.0)   # eq. 8 noise, see module doc
PAPER_R = 6.0                                                  # eq. 9 noise [deg^2]


def bandpass_sniffer(y, dt, f_lo=0.1, f_hi=5.0, order=2):
    """Causal Butterworth band-pass of the sniffer (Fig. 15: 0.1-5 Hz).

    Parameters
    ----------
    y : array_like, shape (N,)
        Raw sniffer [deg].
    dt : float
        Sample period [s].
    f_lo, f_hi : float
        Corner frequencies [Hz].
    order : int
        Butterworth order of each edge.

    Returns
    -------
    yf : ndarray, shape (N,)
    """
    sos = butter(order, [f_lo, f_hi], btype="bandpass", fs=1.0 / dt, output="sos")
    return sosfilt(sos, np.asarray(y, dtype=float))


def bandpass_phase_lag(freq_hz, dt, f_lo=0.1, f_hi=5.0, order=2):
    """Gain and phase lag [rad] (positive = lag) of :func:`bandpass_sniffer` at ``freq_hz``."""
    sos = butter(order, [f_lo, f_hi], btype="bandpass", fs=1.0 / dt, output="sos")
    _, h = sosfreqz(sos, worN=[freq_hz], fs=1.0 / dt)
    return float(np.abs(h[0])), float(-np.angle(h[0]))


def sniffer_to_vane(y_snf, dt, freq_hz, K_snfr, t_d, *, f_lo=0.1, f_hi=5.0, compensate_filter=True):
    """Band-pass and inverse-scale the sniffer (eq. 7 without the advance).

    Returns
    -------
    y_v : ndarray, shape (N,)
        ``bandpass(y_snf) / (K_snfr |BP|)`` [deg of vane angle], still delayed.
    lead_s : float
        Advance to apply to the EKF phase so that its output is the vane angle at time t:
        ``t_d`` (+ the band-pass phase lag / omega when ``compensate_filter``).
    """
    yf = bandpass_sniffer(y_snf, dt, f_lo, f_hi)
    gain, lag = bandpass_phase_lag(freq_hz, dt, f_lo, f_hi) if compensate_filter else (1.0, 0.0)
    return yf / (K_snfr * gain), t_d + lag / (2.0 * math.pi * freq_hz)


def ekf_gust_phase(y, dt, freq_hz, amp_deg=3.0, Q=PAPER_Q, R=PAPER_R, lead_s=0.0, P0=None, x0=None):
    """Run the EKF of eqs. 8-18 over a measurement record.

    Parameters
    ----------
    y : array_like, shape (N,)
        Vane-equivalent measurement [deg] (e.g. from :func:`sniffer_to_vane`).
    dt : float
        Sample period [s] (the Delta t of eq. 8).
    freq_hz : float
        Commanded vane frequency [Hz]; initial omega (eq. 10: ``x_0|0 = [omega_cmd, 0]``).
    amp_deg : float
        Known vane amplitude theta_amp [deg].
    Q : sequence of 2 floats
        Diagonal of the process-noise covariance (rad/s, rad units).
    R : float
        Measurement-noise variance [deg^2].
    lead_s : float
        Time advance applied to the output phase (``phi + omega lead_s``); use the sniffer
        ``t_d`` for the vane angle, ``t_d - t_model`` for the gust at the model.
    P0 : sequence of 2 floats, optional
        Initial covariance diagonal; default ``((2 pi 0.05)^2, pi^2)`` (not published).
    x0 : sequence of 2 floats, optional
        Initial state; default ``[2 pi freq_hz, 0]`` (eq. 10).

    Returns
    -------
    est : dict of ndarray, shape (N,)
        ``theta`` [deg], ``theta_dot`` [deg/s], ``theta_ddot`` [deg/s^2] (eqs. 16-18, advanced
        by ``lead_s``), ``omega`` [rad/s], ``phase`` [rad] (a posteriori, not advanced),
        ``innovation`` [deg].
    """
    y = np.asarray(y, dtype=float)
    n = y.size
    q0, q1 = float(Q[0]), float(Q[1])
    R = float(R)
    A = float(amp_deg)
    w, ph = (2.0 * math.pi * freq_hz, 0.0) if x0 is None else (float(x0[0]), float(x0[1]))
    p00, p11 = ((2.0 * math.pi * 0.05) ** 2, math.pi**2) if P0 is None else (float(P0[0]), float(P0[1]))
    p01 = 0.0
    om = np.empty(n)
    phs = np.empty(n)
    inn = np.empty(n)
    sin, cos = math.sin, math.cos
    for k in range(n):
        # time update, eqs. 10-11 with F = [[1, 0], [dt, 1]]
        ph = ph + dt * w
        n00 = p00 + q0
        n01 = p01 + dt * p00
        n11 = p11 + 2.0 * dt * p01 + dt * dt * p00 + q1
        # measurement update, eqs. 12-15, H = [0, A cos(phi)]
        h = A * cos(ph)
        s = h * h * n11 + R
        k0 = n01 * h / s
        k1 = n11 * h / s
        e = y[k] - A * sin(ph)
        w = w + k0 * e
        ph = ph + k1 * e
        p00 = n00 - k0 * h * n01
        p01 = n01 - k0 * h * n11
        p11 = n11 - k1 * h * n11
        om[k] = w
        phs[k] = ph
        inn[k] = e
    phs = np.mod(phs, 2.0 * math.pi)
    pa = phs + om * lead_s
    st = A * np.sin(pa)
    return {"theta": st, "theta_dot": A * om * np.cos(pa), "theta_ddot": -om * om * st,
            "omega": om, "phase": phs, "innovation": inn}
