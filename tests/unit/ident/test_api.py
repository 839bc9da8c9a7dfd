"""Tests for the delay/feedthrough convention of gustcli.ident.api.identify_run.

Convention (docs/stage-api.md, gustcli.ident.freqresp):
``x[k+1] = A x[k] + B u[k-d]``, ``y[k] = C x[k] + D u[k-d]``.

* ``strictly_proper=True`` (default): ``D = 0`` as in the crosswind paper's
  eqs. 18-19 / 22-23; the reported delay is ``d = nk - 1`` (``nk`` = leading
  zero impulse-response samples found by the ARX scan).
* ``strictly_proper=False``: free ``D``; the reported delay is ``d = nk``.

Reference system: a 2x2 order-2 discrete system, one lightly damped mode at
8 Hz (zeta = 0.05), dt = 1 ms, ``C B`` full rank (relative degree 1); PRBS
inputs (maximum-length sequences), 2 % white output noise.
"""

import numpy as np
import pytest
from numpy.testing import assert_array_equal
from scipy.signal import max_len_seq

from gustcli.errors import IdentificationError, InputError
from gustcli.ident.api import identify_run
from gustcli.ident.delay import shift_inputs
from gustcli.ident.freqresp import freqresp_ss

DT = 1e-3
F_HZ = np.logspace(np.log10(0.5), 2, 80)  # 0.5-100 Hz
D_FT = np.array([[0.05, -0.02], [0.01, 0.04]])  # feedthrough of the non-strictly-proper variant


def _system():
    w, zeta = 2 * np.pi * 8.0, 0.05
    r, th = np.exp(-zeta * w * DT), w * np.sqrt(1 - zeta**2) * DT
    A = r * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    B = np.array([[0.02, 0.01], [0.0, 0.03]])
    C = np.array([[1.0, 0.0], [0.3, 1.0]])
    return A, B, C


def _run(delay, D=None, n=6000, noise=0.02, seed=42):
    """Data of ``x+ = A x + B u[k-d]``, ``y = C x (+ D u[k-d])``; returns t, u, y."""
    A, B, C = _system()
    u = np.column_stack([max_len_seq(12, length=n)[0] * 2.0 - 1 for _ in range(2)])
    u[:, 1] = np.roll(u[:, 1], 1000)
    ud = shift_inputs(u, delay)
    x = np.zeros(2)
    y = np.zeros((n, 2))
    for k in range(n):
        y[k] = C @ x + (0.0 if D is None else D @ ud[k])
        x = A @ x + B @ ud[k]
    y += noise * y.std(axis=0) * np.random.default_rng(seed).standard_normal(y.shape)
    return np.arange(n) * DT, u, y


def _rel_fr_err(mdl, D, delay):
    A, B, C = _system()
    G0 = freqresp_ss(A, B, C, D, DT, F_HZ, delay)
    G = mdl.freqresp(F_HZ)
    return np.max(np.linalg.norm(G - G0, ord=2, axis=(1, 2)) / np.linalg.norm(G0, ord=2, axis=(1, 2)))


def test_strictly_proper_recovery():
    # strictly proper convention (default): delays d exactly, D == 0 exactly, FR within 3 %
    t, u, y = _run([5, 2])
    mdl = identify_run(t, u, y, order=2)
    assert_array_equal(mdl.delay, [5, 2])
    assert_array_equal(mdl.info["nk"], [6, 3])  # first non-zero Markov parameter C B at d + 1
    assert mdl.info["strictly_proper"] and mdl.info["pem_used"]
    assert np.all(mdl.D == 0.0)
    assert _rel_fr_err(mdl, np.zeros((2, 2)), [5, 2]) < 0.03
    assert (mdl.fit > 95).all()


def test_strictly_proper_subspace_only_has_zero_d():
    # strictly proper convention: D is 0 in the least-squares step already, not only after PEM
    t, u, y = _run([5, 2])
    mdl = identify_run(t, u, y, order=2, pem=False)
    assert_array_equal(mdl.delay, [5, 2])
    assert np.all(mdl.D == 0.0)
    assert _rel_fr_err(mdl, np.zeros((2, 2)), [5, 2]) < 0.05


def test_feedthrough_variant_recovers_delays():
    # feedthrough convention (strictly_proper=False): d = nk, free D
    t, u, y = _run([5, 2], D=D_FT)
    mdl = identify_run(t, u, y, order=2, strictly_proper=False)
    assert_array_equal(mdl.delay, [5, 2])
    assert not mdl.info["strictly_proper"]
    assert np.abs(mdl.D - D_FT).max() < 0.1 * np.abs(D_FT).max()
    assert _rel_fr_err(mdl, D_FT, [5, 2]) < 0.03


def test_direct_feedthrough_needs_flag():
    # input 0 acts in the same sample (nk = 0): not representable with D = 0
    t, u, y = _run([0, 3], D=D_FT)
    with pytest.raises(IdentificationError, match=r"input\(s\) 0 .*strictly_proper=False"):
        identify_run(t, u, y, order=2)
    mdl = identify_run(t, u, y, order=2, strictly_proper=False)  # feedthrough convention
    assert_array_equal(mdl.delay, [0, 3])


def test_given_delays_taken_in_chosen_convention():
    # strictly proper data: delays=[5, 2] are d of the strictly proper model (same as estimated)
    t, u, y = _run([5, 2])
    est = identify_run(t, u, y, order=2)
    giv = identify_run(t, u, y, order=2, delays=[5, 2])
    assert not giv.info["delay_estimated"] and giv.info["nk"] is None
    assert_array_equal(giv.delay, [5, 2])
    assert np.all(giv.D == 0.0)
    np.testing.assert_allclose(giv.freqresp(F_HZ), est.freqresp(F_HZ), rtol=0, atol=1e-9)
    # feedthrough convention: the same data are (A, AB, C, CB) with d = nk = [6, 3]
    ft = identify_run(t, u, y, order=2, delays=[6, 3], strictly_proper=False)
    assert _rel_fr_err(ft, np.zeros((2, 2)), [5, 2]) < 0.03
    with pytest.raises(InputError, match="strictly_proper must be"):
        identify_run(t, u, y, order=2, strictly_proper="yes")
