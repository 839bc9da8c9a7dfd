"""Boundary cases of evaluate.metrics and evaluate.loops: single samples, peak frequencies, the low-frequency rule."""

from types import SimpleNamespace

import control
import numpy as np
import pytest

from gustcli.evaluate.loops import TermNorms, gamma_explanation, mixsyn_term_norms
from gustcli.evaluate.metrics import peak, rms


def test_single_sample_signals_have_a_peak_and_an_rms():
    """One sample is not an empty signal: |x0| is both its peak and its r.m.s.; only zero samples are refused.
    The raw peak is the default (the mean of [3, 5, 4] is 4: raw peak 5), along axis 0 by default."""
    assert peak(np.array([-2.5])) == 2.5
    assert rms(np.array([-2.5])) == 2.5
    assert peak(np.array([-2.5]), remove_mean=True) == 0.0
    np.testing.assert_array_equal(peak(np.array([[1.0, -7.0, 2.0]]), axis=1), [7.0])
    np.testing.assert_array_equal(peak(np.array([[3.0, -1.0], [5.0, 0.5], [4.0, 0.0]])), [5.0, 1.0])
    for f in (peak, rms):
        with pytest.raises(ValueError, match="empty"):
            f(np.zeros((3, 0)), axis=1)


def test_mixsyn_term_norm_frequencies_are_each_terms_own_peak():
    """G(z) = 0.2 (z + 0.5)/(z² − 2·0.9 cos 0.6 z + 0.81), K(z) = 0.5 (z − 0.3)/(z + 0.2), Δt = 0.1 s, constant
    weights 2, 3, 5: on z = e^{jθ} (200 001 points of [0, π]) S = 1/(1 + GK), KS = K S and T = GK/(1 + GK) peak
    at three different frequencies (≈1.25, 5.0 and 1.09 Hz), so each *_hz field must hold its own term's."""
    dt = 0.1
    r, p = 0.9, 0.6
    gn, gd = [0.2, 0.1], [1.0, -2 * r * np.cos(p), r * r]
    kn, kd = [0.5, -0.15], [1.0, 0.2]
    G = control.ss(control.tf(gn, gd, dt))
    K = control.ss(control.tf(kn, kd, dt))
    w = {k: control.ss([], [], [], [[v]], dt) for k, v in (("WS", 2.0), ("WU", 3.0), ("WT", 5.0))}
    res = SimpleNamespace(G=G, K=K, **w)
    assert np.max(np.abs(np.roots(np.polyadd(np.polymul(gd, kd), np.polymul(gn, kn))))) < 0.9  # stable loop
    th = np.linspace(0.0, np.pi, 200_001)
    z = np.exp(1j * th)
    Kz = np.polyval(kn, z) / np.polyval(kd, z)
    L = np.polyval(gn, z) / np.polyval(gd, z) * Kz
    S, T = 1 / (1 + L), L / (1 + L)
    hz = th / (2 * np.pi * dt)
    f_s, f_ks, f_t = (hz[np.argmax(np.abs(X))] for X in (S, Kz * S, T))
    assert min(abs(f_s - f_ks), abs(f_s - f_t), abs(f_ks - f_t)) > 0.1  # the test can tell them apart
    tn = mixsyn_term_norms(res)
    assert tn.ws_s == pytest.approx(2.0 * np.abs(S).max(), rel=1e-6)
    assert tn.wu_ks == pytest.approx(3.0 * np.abs(Kz * S).max(), rel=1e-6)
    assert tn.wt_t == pytest.approx(5.0 * np.abs(T).max(), rel=1e-6)
    assert (tn.ws_s_hz, tn.wu_ks_hz, tn.wt_t_hz) == pytest.approx((f_s, f_ks, f_t), abs=2e-3)


@pytest.mark.parametrize("name, f_pk, low", [("W_S", 49.9, True), ("W_S", 50.0, False), ("W_S", 60.0, False),
                                             ("W_U", 30.0, True), ("W_U", 150.0, False), ("W_T", 1.0, None)])
def test_gamma_explanation_low_frequency_rule_is_a_tenth_of_nyquist(name, f_pk, low):
    """Δt = 1 ms, Nyquist 500 Hz: a W_S or W_U term peaking below a tenth of Nyquist (50 Hz, exclusive) is the
    low-frequency W_S/W_U collision; at or above it, the high-frequency conflict; a binding W_T is the bandwidth
    limit whatever its frequency."""
    G = control.ss([[1.0]], [[0.03]], [[1.0]], [[0.0]], 1e-3)
    norms = {"W_S": 1.0, "W_U": 1.0, "W_T": 1.0}
    norms[name] = 9.0
    freqs = {"W_S": 1.0, "W_U": 1.0, "W_T": 1.0}
    freqs[name] = f_pk
    t = TermNorms(norms["W_S"], norms["W_U"], norms["W_T"], freqs["W_S"], freqs["W_U"], freqs["W_T"])
    msg = gamma_explanation(9.0, t, G)
    assert f"{name} binds" in msg
    said = {"low": "holding |S| at A_S" in msg, "high": "high-frequency demands" in msg,
            "wt": "uncertainty weight forbids" in msg}
    expected = {"low": low is True, "high": low is False, "wt": low is None}
    assert said == expected
