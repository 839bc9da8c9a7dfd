"""The Schur-based discrete frequency response of ``gustcli.synth.hinf`` against python-control's evaluation."""

import control
import numpy as np
import pytest

from gustcli.synth.hinf import _freqresp, sigma_discrete


def _random_stable(n, m, p, seed, dt=1e-3):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= 0.95 / np.max(np.abs(np.linalg.eigvals(A)))
    return control.ss(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m)), dt)


def _with_delay_chain(sys, delay):
    """``sys`` behind a ``delay``-sample shift register on every input: a defective (nilpotent) block."""
    if not delay:
        return sys
    d = control.ss(control.tf([1.0], [1.0, 0.0], sys.dt) ** delay)
    return control.series(control.append(*([d] * sys.ninputs)), sys)


def _reference(sys, f):
    """python-control's own evaluation, frequency by frequency (an independent route)."""
    return np.stack([np.asarray(sys(np.exp(2j * np.pi * fk * sys.dt))).reshape(sys.noutputs, sys.ninputs)
                     for fk in f])


@pytest.mark.parametrize("n, m, p, delay", [(6, 2, 3, 0), (20, 3, 2, 7), (1, 1, 1, 0)])
def test_freqresp_matches_python_control(n, m, p, delay):
    sys = _with_delay_chain(_random_stable(n, m, p, seed=n + delay), delay)
    f = np.geomspace(1e-3, 499.0, 57)
    G, R = _freqresp(sys, f), _reference(sys, f)
    assert G.shape == (f.size, p, m)
    assert np.max(np.abs(G - R)) <= 1e-10 * np.max(np.abs(R))


def test_sigma_matches_svd_of_reference_and_static_gain():
    sys = _with_delay_chain(_random_stable(5, 3, 2, seed=3), 4)
    f = np.geomspace(1e-2, 400.0, 31)
    ref = np.linalg.svd(_reference(sys, f), compute_uv=False)
    np.testing.assert_allclose(sigma_discrete(sys, f), ref, rtol=1e-10, atol=0)
    static = control.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), np.array([[3.0, 0], [0, 4.0]]), 1e-3)
    np.testing.assert_allclose(sigma_discrete(static, f), np.tile([4.0, 3.0], (f.size, 1)))
