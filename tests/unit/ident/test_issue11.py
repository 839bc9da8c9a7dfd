"""Identification on practitioners' data (issue 11): feedthrough, delays, order limits, x0, stability.

Every expected value comes from the generating system (known delays, D,
frequency response) or a hand count, never from the function under test.
"""

import numpy as np
import pytest
import scipy.signal
from numpy.testing import assert_array_equal

from gustcli.errors import IdentificationError
from gustcli.ident.api import identify_run, max_supported_order
from gustcli.ident.delay import shift_inputs
from gustcli.ident.freqresp import freqresp_ss
from gustcli.ident.validate import compare_fit, fir_ceiling

from .systems import modal_truth

DT = 1e-3


def _prbs(T, m, seed, hold=3):
    rng = np.random.default_rng(seed)
    return np.repeat(rng.choice([-1.0, 1.0], size=(-(-T // hold), m)), hold, axis=0)[:T]


def _sim(A, B, C, D, u, delay, noise, seed):
    _, yc, _ = scipy.signal.dlsim((A, B, C, D, 1.0), shift_inputs(u, delay))
    yc = yc.reshape(u.shape[0], -1)
    return yc + noise * yc.std(axis=0) * np.random.default_rng(seed).normal(size=yc.shape)


def _mode2x2():
    w, zeta = 2 * np.pi * 8.0, 0.05
    r, th = np.exp(-zeta * w * DT), w * np.sqrt(1 - zeta**2) * DT
    A = r * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    return A, np.array([[0.02, 0.01], [0.0, 0.03]]), np.array([[1.0, 0.0], [0.3, 1.0]])


def test_feedthrough_auto_fits_d_only_where_the_data_need_it():
    # input 0 acts in the same sample (D column), input 1 is strictly proper with d = 2
    A, B, C = _mode2x2()
    D = np.array([[0.05, 0.0], [0.01, 0.0]])
    u = _prbs(6000, 2, 1)
    y = _sim(A, B, C, D, u, [0, 2], 0.02, 2)
    t = np.arange(6000) * DT
    with pytest.raises(IdentificationError, match="same sample"):  # library default: strictly proper
        identify_run(t, u, y, order=2)
    mdl = identify_run(t, u, y, order=2, feedthrough="auto")
    assert_array_equal(mdl.delay, [0, 2])
    assert_array_equal(mdl.info["feedthrough"], [True, False])
    assert np.all(mdl.D[:, 1] == 0.0)
    assert np.abs(mdl.D[:, 0] - D[:, 0]).max() < 0.1 * np.abs(D).max()
    f = np.logspace(np.log10(0.5), 2, 60)
    G0 = freqresp_ss(A, B, C, D, DT, f, [0, 2])
    rel = np.linalg.norm(mdl.freqresp(f) - G0, axis=(1, 2)) / np.linalg.norm(G0, axis=(1, 2))
    assert rel.max() < 0.05


@pytest.mark.parametrize("seed", range(6))
def test_feedthrough_auto_keeps_strictly_proper_data_strictly_proper(seed):
    # several records: an AIC include/exclude-D refinement at fixed delays put a spurious D here in 5 of 6
    A, B, C = _mode2x2()
    u = _prbs(6000, 2, 3 + 10 * seed)
    y = _sim(A, B, C, np.zeros((2, 2)), u, [5, 2], 0.02, 4 + 10 * seed)
    mdl = identify_run(np.arange(6000) * DT, u, y, order=2, feedthrough="auto")
    assert_array_equal(mdl.delay, [5, 2])
    assert not np.any(mdl.info["feedthrough"]) and np.all(mdl.D == 0.0)


def test_delay_scan_sees_only_the_estimation_part():
    A, B, C = _mode2x2()
    u = _prbs(6000, 2, 5)
    y = _sim(A, B, C, np.zeros((2, 2)), u, [5, 2], 0.02, 6)
    t = np.arange(6000) * DT
    a = identify_run(t, u, y, order=2, holdout=0.3)
    yb = y.copy()
    yb[4300:] = np.random.default_rng(9).normal(size=yb[4300:].shape)  # validation part replaced by noise
    b = identify_run(t, u, yb, order=2, holdout=0.3)
    assert_array_equal(a.info["nk"], b.info["nk"])
    assert_array_equal(b.delay, [5, 2])


def test_small_leading_markov_parameter_does_not_shift_the_delay():
    # issue 11: 3x3, d = 7, outputs are modal displacements (ZOH: C B small next to the peak);
    # the scan's nk is 9 for one input (d would be 8) -- the d-1/d/d+1 refinement returns 7
    A, B, C, D = modal_truth(feedthrough=False)
    T = 20000
    rng = np.random.default_rng(7)
    u = np.repeat(rng.choice([-1.0, 1.0], size=(-(-T // 3), 3)), 3, axis=0)[:T]
    _, yc, _ = scipy.signal.dlsim((A, B, C, D, 1.0), shift_inputs(u, [7, 7, 7]))
    y = yc + 0.02 * yc.std(axis=0) * rng.normal(size=yc.shape)
    t = np.arange(T) * DT
    f = np.logspace(-1, 2, 200)
    G0 = freqresp_ss(A, B, C, D, DT, f, [7, 7, 7])

    def err(m):
        G = m.freqresp(f)
        return np.max(np.linalg.norm(G - G0, ord=2, axis=(1, 2)) / np.linalg.norm(G0, ord=2, axis=(1, 2)))

    raw = identify_run(t, u, y, order=4, refine_delays=False)
    assert raw.delay.max() == 8  # the failure quoted in the issue
    ref = identify_run(t, u, y, order=4)
    assert_array_equal(ref.delay, [7, 7, 7])
    assert err(ref) < 0.01 < err(raw)


def test_max_delay_zero_is_not_an_internal_error():
    A, B, C = _mode2x2()
    u = _prbs(4000, 2, 11)
    y = _sim(A, B, C, np.zeros((2, 2)), u, [0, 0], 0.02, 12)
    mdl = identify_run(np.arange(4000) * DT, u, y, order=2, max_delay=0)
    assert_array_equal(mdl.delay, [0, 0])


def test_auto_order_on_a_500_sample_record():
    # a 500-sample SISO record: auto never asks for more than the record supports
    A, B, C = _mode2x2()
    u = _prbs(500, 1, 13)
    y = _sim(A, B[:, :1], C[:1], np.zeros((1, 1)), u, [1], 0.02, 14)
    mdl = identify_run(np.arange(500) * DT, u, y, order="auto", max_delay=10)
    assert 1 <= mdl.order <= mdl.info["order_cap"]


def test_order_5_on_a_short_wide_record():
    # 3 inputs, 6 outputs, 1 247 samples (the glass furnace's size): order 5 with D is fitted
    rng = np.random.default_rng(15)
    n, m, p = 5, 3, 6
    A = np.diag([0.9, 0.8, 0.7, 0.95, 0.5])
    B, C, D = rng.normal(size=(n, m)), rng.normal(size=(p, n)), 0.3 * rng.normal(size=(p, m))
    u = _prbs(1247, m, 16)
    y = _sim(A, B, C, D, u, [0, 0, 0], 0.05, 17)
    mdl = identify_run(np.arange(1247.0), u, y, order=5, feedthrough="yes")
    assert mdl.order == 5 and np.mean(mdl.fit) > 80
    # hand count: n_est = 873, npar(n) = n (m + p) + p m + n + p = 10 n + 24, 6 * 873 >= 5 npar -> n <= 102
    assert max_supported_order(873, m, p, nft=3) == 102


def test_x0_estimate_reproduces_the_fit_and_zero_state_is_lower_for_slow_poles():
    # one slow pole (0.9995, time constant 2 000 samples) and a nonzero initial state
    A = np.array([[0.9995, 0.0], [0.0, 0.6]])
    B = np.array([[0.01], [0.5]])
    C = np.array([[1.0, 1.0]])
    u = _prbs(3000, 1, 19)
    x = np.array([20.0, 0.0])
    y = np.zeros((3000, 1))
    xs = np.zeros((3000, 2))
    for k in range(3000):
        xs[k] = x
        y[k] = C @ x
        x = A @ x + B @ u[k]
    y += 0.01 * y.std() * np.random.default_rng(20).normal(size=y.shape)
    fit, fit0, x0 = compare_fit(A, B, C, np.zeros((1, 1)), [0], [0.0], [0.0], u, y, 2100)
    x_true = xs[2100]
    assert fit[0] > 95 and fit0[0] < fit[0] - 10
    assert np.abs(x0 - x_true).max() < 0.05 * np.abs(x_true).max()


def test_noise_ceiling_matches_the_noise_level():
    # y = G u + e with white e of known size: the best possible fit is 100 (1 - ||e|| / ||y - mean y||)
    A, B, C = np.array([[0.8]]), np.array([[1.0]]), np.array([[1.0]])
    u = _prbs(4000, 1, 23)
    _, yc, _ = scipy.signal.dlsim((A, B, C, np.zeros((1, 1)), 1.0), u)
    e = 0.5 * yc.std() * np.random.default_rng(24).normal(size=yc.shape)
    y = yc + e
    best = 100 * (1 - np.linalg.norm(e[2800:]) / np.linalg.norm(y[2800:] - y[2800:].mean()))
    ceil, _ = fir_ceiling(u, y, 2800)
    assert abs(ceil[0] - best) < 2.0, (ceil, best)




def test_state_regression_fit_recovers_a_noise_free_system():
    # N4SID state regression (Van Overschee & De Moor sec. 4.3) is exact on noise-free data
    from gustcli.ident.pem import simulate_modal
    from gustcli.ident.subspace import state_regression_fit

    A, B, C, D = modal_truth()
    u = _prbs(3000, 3, 31)
    y = _sim(A, B, C, D, u, [0, 0, 0], 0.0, 32)
    mod = state_regression_fit(u, y, 4, 10)
    np.testing.assert_allclose(np.sort(np.abs(mod.lam)), np.sort(np.abs(np.linalg.eigvals(A)))[::2], rtol=1e-6)
    assert np.abs(simulate_modal(mod, u) - y).max() < 1e-6 * np.abs(y).max()
