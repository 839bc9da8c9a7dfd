"""Tests for gustcli.ident.subspace (PO-MOESP, Verhaegen & Verdult 2007 sec. 9.6).

Reference: the 3x3 order-4 modal system (modes 6 and 23 Hz, zeta = 0.02,
full feedthrough; ZOH at dt = 1 ms) generated below.  Because of the
feedthrough ``D`` the ``identify_run`` test uses the feedthrough convention
(``strictly_proper=False``: free ``D``, delay ``d = nk``); the direct
``subspace_fit`` calls estimate ``D`` (``feedthrough=True``, the default).
"""

import numpy as np
import scipy.linalg
import scipy.signal
from numpy.testing import assert_allclose

from tests.unit.ident.systems import modal_truth
from gustcli.ident.api import identify_run
from gustcli.ident.delay import shift_inputs
from gustcli.ident.freqresp import freqresp_ss
from gustcli.ident.pem import modal_to_ss
from gustcli.ident.subspace import (block_hankel, hankel_gram, moesp_observability, select_order,
                                    subspace_fit)

DT = 1e-3
F_HZ = np.logspace(-1, 2, 120)  # 0.1-100 Hz


_truth = modal_truth  # feedthrough system, dt = 1 ms


def _clean(T=6000, seed=0):
    A, B, C, D = _truth()
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.choice([-1.0, 1.0], size=(-(-T // 3), 3)), 3, axis=0)[:T]
    _, y, _ = scipy.signal.dlsim((A, B, C, D, 1.0), u)
    return (A, B, C, D), u, y


def _rel_fr_err(ss_est, ss_true, delay=None):
    G = freqresp_ss(*ss_est, DT, F_HZ, delay)
    G0 = freqresp_ss(*ss_true, DT, F_HZ, delay)
    return np.max(np.linalg.norm(G - G0, ord=2, axis=(1, 2)) / np.linalg.norm(G0, ord=2, axis=(1, 2)))


def test_hankel_gram_matches_dense():
    w = np.random.default_rng(0).normal(size=(300, 4))
    H = block_hankel(w, 5, 7, 200)
    assert_allclose(hankel_gram(w, 7, 200, start=5), H @ H.T, rtol=1e-12, atol=1e-10)


def test_gram_and_qr_lq_agree():
    # the Cholesky-of-Gram LQ equals the QR-based LQ (up to column signs)
    truth, u, y = _clean(3000)
    y = y + 0.05 * y.std(0) * np.random.default_rng(1).normal(size=y.shape)
    U1, s1 = moesp_observability(u, y, 10, method="gram")
    U2, s2 = moesp_observability(u, y, 10, method="qr")
    assert_allclose(s1, s2, rtol=1e-7, atol=1e-9 * s1[0])
    assert_allclose(np.abs(np.sum(U1[:, :4] * U2[:, :4], axis=0)), 1.0, atol=1e-8)


def test_clean_data_exact_recovery():
    # noise-free data: the subspace model reproduces the true response (rel. err < 1e-5)
    truth, u, y = _clean()
    U, sv = moesp_observability(u, y, 10)
    mod = subspace_fit(u, y, 4, U, sv)
    A, B, C, D, _ = modal_to_ss(mod)
    assert _rel_fr_err((A, B, C, D), truth) < 1e-5
    assert sv[4] / sv[3] < 1e-5  # clear singular-value gap after the true order


def test_select_order_clean():
    truth, u, y = _clean()
    ne = 4200
    U, sv = moesp_observability(u[:ne], y[:ne], 20)
    n, scores = select_order(u[:ne], y[:ne], U, sv, 10, u_val=u, y_val=y, val_start=ne)
    assert n == 4 and scores["gap_order"] == 4
    assert scores[4] > 99.9 and scores[3] < 90.0


def test_identify_run_auto_order_clean():
    # end-to-end: order "auto" picks the true order 4 on clean data with 7-sample delays
    # (feedthrough convention: y = C x + D u[k-7], strictly_proper=False)
    (A, B, C, D), u, _ = _clean(6000)
    _, y, _ = scipy.signal.dlsim((A, B, C, D, 1.0), shift_inputs(u, [7, 7, 7]))
    t = np.arange(u.shape[0]) * DT
    sub = identify_run(t, u + 2.0, y - 1.0, order="auto", pem=False, strictly_proper=False)
    assert sub.order == 4
    assert list(sub.delay) == [7, 7, 7]
    assert_allclose(sub.fit, 100.0, atol=0.5)  # subspace alone: finite-record mean effects
    mdl = identify_run(t, u + 2.0, y - 1.0, order="auto", pem=True, strictly_proper=False)
    assert mdl.order == 4
    assert_allclose(mdl.u_mean, u.mean(0) + 2.0, rtol=0, atol=1e-12)
    assert_allclose(mdl.fit, 100.0, atol=1e-6)  # PEM (with output offset) is exact on clean data
    assert _rel_fr_err((mdl.A, mdl.B, mdl.C, mdl.D), (A, B, C, D), [7, 7, 7]) < 1e-8
    # y_mean is the equilibrium output at u = u_mean: -1 + G(1) (u_mean - 2)
    G1 = C @ np.linalg.solve(np.eye(4) - A, B) + D
    assert_allclose(mdl.y_mean, -1.0 + G1 @ (mdl.u_mean - 2.0), rtol=0, atol=1e-8)
