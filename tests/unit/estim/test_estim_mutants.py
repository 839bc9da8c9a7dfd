"""Defaults and derived outputs of the sniffer estimators, checked against independent time-domain measurements."""

import numpy as np
import pytest

from gustcli.estim.ekf_gust_phase import bandpass_phase_lag, bandpass_sniffer
from gustcli.estim.sniffer import sniffer_gust_estimate


def _fit_sinusoid(t, y, f):
    """Least-squares a cos(ωt) + b sin(ωt) + c: returns the complex phasor a − jb (y ≈ Re(phasor e^{jωt}))."""
    w = 2 * np.pi * f
    M = np.column_stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)])
    a, b, _ = np.linalg.lstsq(M, y, rcond=None)[0]
    return complex(a, -b)


@pytest.mark.parametrize("f", [0.3, 3.0])
def test_bandpass_phase_lag_defaults_describe_the_fig15_filter_as_measured(f):
    """The default band of bandpass_phase_lag is Fig. 15's 0.1-5 Hz, order 2, the band bandpass_sniffer applies.
    Measured independently in the time domain: a unit cosine through bandpass_sniffer(.., 0.1, 5.0, 2) for 80 s,
    the steady-state phasor fitted by least squares on the last 30 s; its modulus and −angle are the gain and the
    lag.  0.3 Hz sits near the low corner and 3 Hz near the high one, so either corner moved is seen."""
    dt = 0.01
    t = np.arange(0.0, 80.0, dt)
    y = bandpass_sniffer(np.cos(2 * np.pi * f * t), dt, 0.1, 5.0, 2)
    late = t >= 50.0
    ph = _fit_sinusoid(t[late], y[late], f)
    gain, lag = bandpass_phase_lag(f, dt)
    assert gain == pytest.approx(abs(ph), rel=1e-6)
    assert lag == pytest.approx(-np.angle(ph), abs=1e-6)


@pytest.mark.parametrize("method", ["kf", "butter"])
def test_sniffer_theta_derivatives_are_the_time_derivatives_of_theta(method):
    """theta_dot and theta_ddot are the first and second time derivatives of theta (eq. 60's gust state
    w = [θ, θ̇, θ̈]).  Measured by central differences of the returned theta over the steady part of a pure 1 Hz
    sniffer sinusoid: for a sampled sinusoid the second difference is −(2 − 2 cos ωΔt)/Δt² θ, within
    (ωΔt)²/12 ≈ 3e-6 of −ω² θ."""
    dt, f = 1e-3, 1.0
    t = np.arange(0.0, 12.0, dt)
    y = 2.0 * np.sin(2 * np.pi * f * t + 0.4)
    est = sniffer_gust_estimate(y, dt, f, method=method, K0=0.8, tau_s=0.05, t_snf_s=0.03, t_model_s=0.12)
    th = est["theta"]
    k = np.arange(8000, t.size - 1)
    d1 = (th[k + 1] - th[k - 1]) / (2 * dt)
    d2 = (th[k + 1] - 2 * th[k] + th[k - 1]) / dt**2
    amp = np.max(np.abs(th[k]))
    w = 2 * np.pi * f
    assert amp > 0.5  # a real sinusoid, not a filter transient
    np.testing.assert_allclose(est["theta_dot"][k], d1, atol=1e-3 * w * amp)
    np.testing.assert_allclose(est["theta_ddot"][k], d2, atol=1e-3 * w * w * amp)
