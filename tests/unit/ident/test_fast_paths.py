"""The identification's fast paths (issue 11, speed) against independent references.

Each replacement of a library call is checked against that library (scipy.signal,
scipy.special, an explicit regressor matrix, lstsq on explicit Hankel matrices,
pandas) -- the speed work must not change a result beyond rounding.
"""

import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
import scipy.special
from numpy.testing import assert_allclose

from gustcli.ident import pem, subspace
from gustcli.ident.delay import chi2_isf
from gustcli.ident.recursion import all_pole, first_order
from gustcli.ident.validate import compare_fit, free_response, modal_compare_fit, simulate_ss

from .systems import modal_truth


@pytest.mark.parametrize("lam", [0.9, -0.5, 0.0, 0.97 * np.exp(0.2j), 1.001])
def test_first_order_equals_lfilter(lam):
    v = np.random.default_rng(0).normal(size=(2, 3, 400))
    ref = scipy.signal.lfilter([0.0, 1.0], [1.0, -lam], v, axis=-1)
    assert_allclose(first_order(lam, v), ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))


@pytest.mark.parametrize("na, r", [(3, 0.9), (12, 0.95), (80, 0.999)])
def test_all_pole_equals_lfilter(na, r):
    rng = np.random.default_rng(na)
    # denominators like the ceiling's ARX fits: moderate coefficients (roots spread inside the disc)
    roots = r * rng.uniform(0.1, 1.0, na // 2) * np.exp(1j * rng.uniform(0.05, 3.0, na // 2))
    roots[0] = r * np.exp(0.02j)
    a = np.poly(np.r_[roots, roots.conj()][:na] if na % 2 == 0 else np.r_[roots, roots.conj(), 0.5]).real
    w = rng.normal(size=(5000, 2))
    ref = scipy.signal.lfilter([1.0], a, w, axis=0)
    assert_allclose(all_pole(a, w), ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))
    assert_allclose(all_pole(a, w[:, 0]), ref[:, 0], rtol=0, atol=1e-9 * np.max(np.abs(ref)))


def test_all_pole_falls_back_when_the_block_recursion_is_inaccurate():
    # 80 random roots up to 0.95: huge direct-form coefficients; the residual check must catch the
    # block recursion's cancellation and the banded solve must reproduce the direct form
    rng = np.random.default_rng(0)
    roots = rng.uniform(0.3, 0.95, 40) * np.exp(1j * rng.uniform(0.05, 3, 40))
    a = np.poly(np.r_[roots, roots.conj()]).real
    w = rng.normal(size=20000)
    ref = scipy.signal.lfilter([1.0], a, w)
    assert_allclose(all_pole(a, w), ref, rtol=0, atol=1e-7 * np.max(np.abs(ref)))


def test_chi2_isf_equals_scipy():
    for dof in (1, 2, 3, 7, 30, 96, 150):
        for alpha in (1e-10, 3e-6, 1e-4, 0.05, 0.5, 0.9):
            assert chi2_isf(alpha, dof) == pytest.approx(scipy.special.chdtri(dof, alpha), rel=1e-11)


def _data(T=3000, seed=0, ft=False):
    A, B, C, D = modal_truth(feedthrough=ft)
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.choice([-1.0, 1.0], size=(T // 3, B.shape[1])), 3, axis=0)
    _, y, _ = scipy.signal.dlsim((A, B, C, D, 1.0), u)
    return (A, B, C, D), u, y + 0.05 * y.std(axis=0) * rng.normal(size=y.shape)


def test_simulate_ss_and_free_response_equal_dlsim():
    (A, B, C, D), u, _ = _data(ft=True)
    x0 = np.arange(A.shape[0], dtype=float)
    _, ref, _ = scipy.signal.dlsim((A, B, C, D, 1.0), u, x0=x0)
    assert_allclose(simulate_ss(A, B, C, D, u, x0), ref, rtol=0, atol=1e-10 * np.max(np.abs(ref)))
    O = free_response(A, C, 300)
    ref_o = np.stack([C @ np.linalg.matrix_power(A, k) for k in range(300)])
    assert_allclose(O, ref_o, rtol=0, atol=1e-12 * np.max(np.abs(ref_o)))


def test_normal_equations_equal_explicit_regressors():
    rng = np.random.default_rng(1)
    lam = np.array([0.9 * np.exp(0.3j), 0.7 + 0j, 0.95 * np.exp(1.1j)])
    pair = np.array([True, False, True])
    ct = rng.normal(size=(2, 3)) + 1j * rng.normal(size=(2, 3))
    ct[:, 1] = ct[:, 1].real
    u, y = rng.normal(size=(600, 3)), rng.normal(size=(600, 2))
    for ft in (True, False, np.array([True, False, True])):
        Pt = pem._design_linear_t(lam, pair, ct, u, ft)  # explicit (nb, p T) regressors
        G, g = pem._linear_normal_equations(lam, pair, ct, u, y, ft)
        assert_allclose(G, Pt @ Pt.T, rtol=1e-12, atol=1e-12 * np.abs(G).max())
        assert_allclose(g, Pt @ y.T.reshape(-1), rtol=1e-12, atol=1e-12 * np.abs(g).max())
        mod = pem.fit_linear_part(lam, pair, ct, u, y, feedthrough=ft)
        Jt = pem._jacobian_t(mod, u)
        r = rng.normal(size=Jt.shape[1])
        H, gj = pem._jacobian_gram(mod, u, r)
        assert_allclose(H, Jt @ Jt.T, rtol=1e-12, atol=1e-12 * np.abs(H).max())
        assert_allclose(gj, Jt @ r, rtol=1e-12, atol=1e-12 * np.abs(gj).max())


def _state_regression_explicit(u, y, n, s, weighting):
    """The textbook N4SID state sequence from explicit Hankel matrices and lstsq projections."""
    T = u.shape[0]
    ncol = T - 2 * s + 1
    hk = subspace.block_hankel
    Uf, Yf = hk(u, s, s, ncol), hk(y, s, s, ncol)
    Zp = np.vstack([hk(u, 0, s, ncol), hk(y, 0, s, ncol)])

    def perp(M):
        return M - np.linalg.lstsq(Uf.T, M.T, rcond=None)[0].T @ Uf

    Yq, Zq = perp(Yf), perp(Zp)
    O = np.linalg.lstsq(Zq.T, Yq.T, rcond=None)[0].T @ Zp
    if weighting == "cva":
        ev, EV = np.linalg.eigh(Yq @ Yq.T)
        O = ((EV / np.sqrt(ev)) @ EV.T) @ O
    _, so, Vt = np.linalg.svd(O, full_matrices=False)
    return so[:n]


@pytest.mark.parametrize("weighting", ["n4sid", "cva"])
def test_state_regression_from_the_lq_equals_explicit_projections(weighting):
    (A, B, C, D), u, y = _data()
    ud = u - u.mean(0)
    yc = y - y.mean(0)
    for method in ("qr", "gram"):
        lq = subspace.hankel_lq(ud, yc, 10, method=method)
        mod = subspace.state_regression_fit(ud, yc, 4, 10, feedthrough=False, weighting=weighting, lq=lq)
        # the identified poles are the truth's (the regressions are consistent) ...
        assert_allclose(np.sort(np.abs(mod.lam)), np.sort(np.abs(np.linalg.eigvals(A)))[::2], atol=2e-3)
    # ... and the singular values of the oblique projection equal the explicit ones
    L, i1, i2 = subspace._lq_blocks(subspace.hankel_lq(ud, yc, 10, method="qr"))
    K = subspace._oblique_gain(subspace.hankel_lq(ud, yc, 10, method="qr"))
    if weighting == "cva":
        K = subspace._cva_weights(L[i2:, i1:i2], L[i2:, i2:])[0] @ K
    so = np.linalg.svd(K @ L[i1:i2, :i2], compute_uv=False)[:4]
    assert_allclose(so, _state_regression_explicit(ud, yc, 4, 10, weighting), rtol=1e-8)


def test_modal_compare_fit_equals_compare_fit_in_state_space():
    (A, B, C, D), u, y = _data()
    ue, ye = u - u.mean(0), y - y.mean(0)
    Us, sv = subspace.moesp_observability(ue[:2000], ye[:2000], 10)
    mod = subspace.subspace_fit(ue[:2000], ye[:2000], 4, Us, sv, feedthrough=False)
    Am, Bm, Cm, Dm, _ = pem.modal_to_ss(mod)
    ref = compare_fit(Am, Bm, Cm, Dm, np.zeros(3, int), np.zeros(3), mod.off, ue, ye, 2000)[0]
    assert_allclose(modal_compare_fit(mod, ue, ye, 2000), ref, atol=1e-9)


def test_csv_fast_path_equals_the_pandas_reader(tmp_path):
    from gustcli.artefacts import read_plain_csv, read_timeseries
    from gustcli.stages.identify import read_data

    rng = np.random.default_rng(3)
    t = np.arange(500) * 1e-3
    cols = zip(t, rng.normal(size=500), rng.normal(size=500))
    rows = "\n".join(f"{float(ti)!r},{float(a)!r},{float(b)!r}" for ti, a, b in cols)
    p = tmp_path / "plain.csv"
    p.write_text("t,u_a,y_b\n" + rows + "\n")
    fast, ref = read_plain_csv(p, 1e-6), read_timeseries(p)
    assert fast is not None
    for k in ("t", "u", "y"):
        assert np.array_equal(getattr(fast, k), getattr(ref, k))
    assert (fast.dt, fast.inputs, fast.outputs, fast.runs) == (ref.dt, ref.inputs, ref.outputs, ref.runs)
    # anything unusual goes to the pandas reader, which gives its one-line error or accepts it
    for name, text in {"nan": "t,u_a,y_b\n0,nan,1\n1,2,3\n", "quoted": 't,u_a,y_b\n0,"1",1\n1,2,3\n',
                       "run": "t,u_a,y_b,run\n0,1,1,A\n1,2,3,A\n", "gap": "t,u_a,y_b\n0,1,1\n1,2,3\n3,1,1\n",
                       "bool": "t,u_a,y_b\n0,True,1\n1,2,3\n"}.items():
        q = tmp_path / f"{name}.csv"
        q.write_text(text)
        assert read_plain_csv(q, 1e-6) is None, name
    assert read_data(tmp_path / "run.csv").runs == ["A"]


def test_identify_command_path_imports_neither_pandas_nor_scipy(tmp_path):
    rng = np.random.default_rng(4)
    (A, B, C, D), u, y = _data(T=3000)
    t = np.arange(u.shape[0]) * 1e-3
    lines = ["t,u_a,u_b,u_c,y_a,y_b,y_c"] + [",".join(repr(float(v)) for v in row)
                                      for row in np.column_stack([t, u, y + 0.0 * rng.normal(size=y.shape)])]
    csv = tmp_path / "rec.csv"
    csv.write_text("\n".join(lines) + "\n")
    code = ("import sys; from gustcli.cli import main\n"
            f"sys.argv = ['gustcli', '-q', 'identify', {str(csv)!r}, '--order', '4', '-o', {str(tmp_path / 'm.npz')!r}]\n"
            "try:\n    main()\nexcept SystemExit as e:\n    assert not e.code, e.code\n"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('pandas', 'scipy', 'matplotlib')]\n"
            "print('LOADED', bad)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "LOADED []" in r.stdout, r.stdout
    import pandas as pd

    fits = pd.read_parquet(tmp_path / "m.fits.parquet")
    assert list(fits["order"]) == [4] and fits["stable"].dtype == bool and fits["run"].tolist() == ["0"]


@pytest.mark.parametrize("weighting", ["moesp", "cva"])
def test_observability_states_are_sippy_olsims_states(weighting):
    # sippy-unipi's OLSims: SVD of (W1) O Pi_Uf^perp, Gamma = W1^-1 U S^1/2, X = pinv(Gamma) O, O from
    # explicit Hankel matrices; the states from the LQ factor must span the same sequence
    (A, B, C, D), u, y = _data()
    ud, yc = u - u.mean(0), y - y.mean(0)
    s, n = 10, 4
    T = ud.shape[0]
    ncol = T - 2 * s + 1
    hk = subspace.block_hankel
    Uf, Yf = hk(ud, s, s, ncol), hk(yc, s, s, ncol)
    Zp = np.vstack([hk(ud, 0, s, ncol), hk(yc, 0, s, ncol)])
    P = np.eye(ncol) - Uf.T @ np.linalg.solve(Uf @ Uf.T, Uf)
    O = (Yf @ P) @ np.linalg.pinv(Zp @ P) @ Zp
    W1 = np.eye(O.shape[0])
    if weighting == "cva":
        ev, EV = np.linalg.eigh((Yf @ P) @ (Yf @ P).T)
        W1 = (EV / np.sqrt(ev)) @ EV.T
    U, S, _ = np.linalg.svd(W1 @ O @ P)
    X_ref = np.linalg.pinv(np.linalg.solve(W1, U[:, :n] * np.sqrt(S[:n]))) @ O
    lq = subspace.hankel_lq(ud, yc, s, method="qr")
    Ug, sv = subspace.observability_from_lq(lq, weighting)
    K = subspace._oblique_gain(lq)
    X = np.linalg.pinv(Ug[:, :n] * np.sqrt(sv[:n])) @ K @ Zp
    # same row space (states up to a basis change): X_ref = M X
    M = np.linalg.lstsq(X.T, X_ref.T, rcond=None)[0].T
    assert np.linalg.norm(M @ X - X_ref) <= 1e-8 * np.linalg.norm(X_ref)
    mod = subspace.state_regression_fit(ud, yc, n, s, feedthrough=False, weighting=f"{weighting}-obs", lq=lq)
    assert_allclose(np.sort(np.abs(mod.lam)), np.sort(np.abs(np.linalg.eigvals(A)))[::2], atol=2e-3)
