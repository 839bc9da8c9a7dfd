"""Tests for gustcli.ident.sets (outlier flagging and nominal choice in model sets).

Reference family: 20 perturbed copies of a 2x2 order-4 modal system (modes at
6 and 23 Hz, zeta = 0.02, dt = 1 ms) with +-1 % scatter of frequencies and
gains; three planted outliers (a gain error of +60 %, a mode shifted by 40 %,
a sign-flipped/halved input path).
"""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from gustcli.errors import InputError
from gustcli.ident.freqresp import freqresp_ss
from gustcli.ident.sets import average_response, deviation_statistic, flag_outliers, nominal_index

DT = 1e-3
F_HZ = np.logspace(-1, 2, 100)
OUT = [4, 11, 17]


def _member(rng, fscale=(1.0, 1.0), gain=1.0, col1=1.0, scatter=0.01):
    A = np.zeros((4, 4))
    B = np.zeros((4, 2))
    C = np.zeros((2, 4))
    base_b = np.array([[1.0, -0.5], [0.7, 0.9]])
    base_c = np.array([[1.0, 0.4], [-0.3, 1.2]])
    for i, f in enumerate((6.0, 23.0)):
        f = f * fscale[i] * (1 + scatter * rng.normal())
        w = 2 * np.pi * f * DT
        r = np.exp(-0.02 * w)
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = r * np.array([[np.cos(w), -np.sin(w)], [np.sin(w), np.cos(w)]])
        B[2 * i] = base_b[i] * (1 - r * np.cos(w)) * (1 + scatter * rng.normal(size=2))
        C[:, 2 * i] = base_c[:, i]
    D = 0.3 * np.eye(2)
    B[:, 1] *= col1
    D[:, 1] *= col1
    return A, B * gain, C, D * gain


def _family():
    rng = np.random.default_rng(42)
    G = []
    for k in range(20):
        kw = {}
        if k == OUT[0]:
            kw = {"gain": 1.6}
        elif k == OUT[1]:
            kw = {"fscale": (1.4, 1.0)}
        elif k == OUT[2]:
            kw = {"col1": -0.5}
        G.append(freqresp_ss(*_member(rng, **kw), DT, F_HZ))
    return np.stack(G)  # (20, F, 2, 2)


def test_flag_planted_outliers():
    G = _family()
    dev = deviation_statistic(G)
    inl = np.setdiff1d(np.arange(20), OUT)
    assert dev[inl].max() < 0.08 and dev[OUT].min() > 0.35  # clear separation (RMS neper)
    assert_array_equal(np.flatnonzero(flag_outliers(G, threshold=0.2)), OUT)


def test_nominal_is_inlier_closest_to_reference():
    G = _family()
    o = flag_outliers(G)
    for method in ("median", "mean"):
        k = nominal_index(G, o, method)
        assert not o[k]
        ref = average_response(G, o, "mean" if method == "mean" else "median")
        d = np.sum(np.abs(G - ref) ** 2, axis=(1, 2, 3))
        d[o] = np.inf
        assert k == int(np.argmin(d))
    assert nominal_index(G, o, 3) == 3
    with pytest.raises(InputError, match="outlier"):
        nominal_index(G, o, OUT[0])
    with pytest.raises(InputError, match="out of range"):
        nominal_index(G, o, 25)


def test_average_response_excludes_outliers():
    G = _family()
    o = np.zeros(20, bool)
    o[OUT] = True
    inl = ~o
    np.testing.assert_allclose(average_response(G, o, "mean"), G[inl].mean(0), rtol=1e-12)


def test_bad_arguments():
    G = _family()
    with pytest.raises(InputError, match=r"shape \(N, F, p, m\)"):
        flag_outliers(G[0])
    with pytest.raises(InputError, match="threshold"):
        flag_outliers(G, threshold=-1)
    with pytest.raises(InputError, match="boolean array"):
        nominal_index(G, np.zeros(19, bool))
    with pytest.raises(InputError, match="every model"):
        nominal_index(G, np.ones(20, bool))
    with pytest.raises(InputError, match="method"):
        average_response(G, None, "mode")
