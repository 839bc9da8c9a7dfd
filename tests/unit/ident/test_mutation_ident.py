"""Tests written against surviving mutants of gustcli/ident (issue 15, mutation sample seed 15).

Each test asserts a documented behaviour with an expected value from an independent source (a hand
derivation, numpy least squares on explicitly built regressors, scipy.signal); the comment above each
test names the mutation it was written against.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.signal import dlsim

from gustcli.errors import InputError
from gustcli.ident.validate import compare_fit, fir_ceiling, modal_compare_fit, pole_report


def _fit(y, yh):
    """NRMSE fit [%] per output, 100 (1 - ||y - yh|| / ||y - mean y||), written out."""
    y, yh = np.atleast_2d(np.asarray(y, float).T).T, np.atleast_2d(np.asarray(yh, float).T).T
    return 100.0 * (1.0 - np.linalg.norm(y - yh, axis=0) / np.linalg.norm(y - y.mean(axis=0), axis=0))


# validate.py compare_fit: ``0 <= start < T - 1`` (mutants ``<=`` and ``T - 2``)
def test_compare_fit_accepts_two_validation_samples_and_refuses_one():
    T = 7
    u = np.array([[0.3], [-1.0], [2.0], [0.5], [1.5], [-0.7], [0.9]])
    y = 2.0 * u + np.array([[0.1], [0.0], [-0.2], [0.3], [0.05], [-0.1], [0.4]])
    A, B, C, D = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[2.0]])
    fit, fit0, x0 = compare_fit(A, B, C, D, [0], [0.0], [0.0], u, y, T - 2)  # samples 5 and 6
    assert x0.shape == (0,)
    assert_allclose(fit, _fit(y[5:], 2.0 * u[5:]), rtol=1e-12)
    assert_allclose(fit0, fit, rtol=1e-12)
    with pytest.raises(InputError, match="start"):
        compare_fit(A, B, C, D, [0], [0.0], [0.0], u, y, T - 1)


# validate.py pole_report: ``stable = all(|lam| < 1)`` (mutant ``< 2``)
def test_pole_report_of_a_pole_between_one_and_two_is_unstable():
    dt = 0.01
    r = pole_report(np.diag([0.5, 1.5]), dt, 100)
    assert r["stable"] is False
    assert r["max_pole"] == pytest.approx(1.5)
    assert r["slow_poles"] == 0  # tau(0.5) = -dt / ln 0.5 = 0.0144 s < half the record, 0.5 s
    assert r["tau_max_s"] == np.inf  # the docstring: inf if unstable
    r = pole_report(np.diag([0.5, 0.999]), dt, 100)
    assert r["stable"] is True and r["slow_poles"] == 1
    assert r["tau_max_s"] == pytest.approx(-dt / np.log(0.999), rel=1e-12)


# validate.py _lagged: ``X[idx < 0] = 0.0`` -- zeros before the record (mutant 1.0); the FIR ceiling's
# short-estimation branch (start < FIR length), checked against explicit regressors and numpy lstsq
def test_fir_ceiling_with_lags_before_the_record_is_explicit_least_squares():
    rng = np.random.default_rng(3)
    T, L, start = 80, 12, 4
    u = 1.5 + rng.standard_normal((T, 1))  # a non-zero mean: padding with the mean and with 0 differ
    h = 0.8 ** np.arange(6)
    y = np.convolve(u[:, 0] - 1.5, h)[:T, None] + 0.3 * rng.standard_normal((T, 1))
    ceil, length = fir_ceiling(u, y, start, length=L, arx_orders=())
    assert length == L
    uc = u[:, 0] - u[:, 0].mean()
    rows = np.arange(start, T)
    X = np.array([[uc[k - l] if k - l >= 0 else 0.0 for l in range(L)] + [1.0] for k in rows])
    th = np.linalg.lstsq(X, y[start:, 0], rcond=None)[0]
    assert_allclose(ceil, _fit(y[start:], X @ th), rtol=1e-7)


# validate.py modal_compare_fit: outputs weighted by 1/std in the x0 least squares (mutant: by std); the
# reference is the weighted least squares written out on the real realisation, free response C A^k x0
def test_modal_compare_fit_weights_each_output_by_its_inverse_std():
    from gustcli.ident.pem import modal_from_ss, modal_to_ss

    rng = np.random.default_rng(5)
    A = np.array([[0.9, 0.2], [-0.2, 0.9]])
    B = np.array([[1.0], [0.5]])
    C = np.array([[1.0, 0.0], [0.0, 100.0]])  # output 2 is ~100x larger
    D = np.zeros((2, 1))
    T, start = 300, 200
    u = rng.standard_normal((T, 1))
    x0 = np.array([3.0, -2.0])
    _, y, _ = dlsim((A, B, C, D, 1.0), u, x0=x0)
    y = y + np.array([0.5, 20.0]) * rng.standard_normal((T, 2))  # noise: the weighting now matters
    mod = modal_from_ss(A, B, C, D, u, y, feedthrough=False, stabilise=False)
    Am, Bm, Cm, Dm, _ = modal_to_ss(mod)
    yv = y[start:] - mod.off
    _, y0, _ = dlsim((Am, Bm, Cm, Dm, 1.0), u[start:], x0=np.zeros(2))
    O = np.stack([Cm @ np.linalg.matrix_power(Am, k) for k in range(T - start)])  # (Nv, p, n)
    w = 1.0 / yv.std(axis=0)
    xh = np.linalg.lstsq((O * w[None, :, None]).reshape(-1, 2), ((yv - y0) * w).reshape(-1), rcond=None)[0]
    ref = _fit(yv, y0 + O @ xh)
    assert_allclose(modal_compare_fit(mod, u, y, start), ref, rtol=1e-9)
    # and the unweighted / std-weighted estimates give a measurably different first-output fit
    xs = np.linalg.lstsq((O / w[None, :, None]).reshape(-1, 2), ((yv - y0) / w).reshape(-1), rcond=None)[0]
    assert abs(_fit(yv, y0 + O @ xs)[0] - ref[0]) > 0.1


# sindy.py fit_sindy: thresholds must be non-empty, finite and >= 0 (mutant: ``and`` -- only all three at once)
@pytest.mark.parametrize("thresholds", [[], [0.1, np.nan], [0.1, -0.01]])
def test_sindy_threshold_sweep_refuses_empty_nonfinite_or_negative(thresholds):
    from gustcli.ident.sindy import fit_sindy

    t = np.arange(200) * 1e-3
    a = np.sin(2 * np.pi * 3 * t)
    with pytest.raises(InputError, match="thresholds"):
        fit_sindy(t, {"a": a}, 2.0 * a, ["a", "1"], derivative=False, thresholds=thresholds)


def _noise_free(A, B, C, D, T=400, seed=2):
    u = np.random.default_rng(seed).standard_normal((T, B.shape[1]))
    _, y, _ = dlsim((A, B, C, D, 1.0), u)
    return u, np.atleast_2d(y.T).T


# subspace.py state_regression_fit defaults ``feedthrough=True`` (mutant False): a direct term is fitted
# unless asked otherwise; noise-free data of a known D give it back
def test_state_regression_fits_the_feedthrough_by_default():
    from gustcli.ident.subspace import state_regression_fit

    A, B, C, D = np.array([[0.8, 0.3], [-0.3, 0.8]]), np.array([[1.0], [0.4]]), np.array([[1.0, -0.5]]), \
        np.array([[0.7]])
    u, y = _noise_free(A, B, C, D)
    mod = state_regression_fit(u, y, 2, 6)
    assert_allclose(mod.D, D, atol=1e-8)
    assert_allclose(np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(np.r_[mod.lam, mod.lam.conj()]),
                    atol=1e-8)


# subspace.py state_regression_fit default ``stabilise=True`` (mutant False): an unstable pole is reflected,
# lam -> lam / |lam|^2 (pem.modal_from_ac, times 1 - 1e-6)
def test_state_regression_reflects_an_unstable_pole_by_default():
    from gustcli.ident.subspace import state_regression_fit

    A, B, C, D = np.diag([1.02, 0.6]), np.array([[1.0], [1.0]]), np.array([[1.0, 1.0]]), np.zeros((1, 1))
    u, y = _noise_free(A, B, C, D, T=300)
    lam = np.sort(state_regression_fit(u, y, 2, 6, feedthrough=False).lam.real)
    assert_allclose(lam, [0.6, (1 - 1e-6) / 1.02], rtol=1e-7)
    lam_raw = np.sort(state_regression_fit(u, y, 2, 6, feedthrough=False, stabilise=False).lam.real)
    assert_allclose(lam_raw, [0.6, 1.02], rtol=1e-7)


# delay.py estimate_delays defaults ``na = nb = 10`` (mutants 11): the likelihood-ratio statistics of the
# documented test, N sum_i ln(RSS_i(k) / RSS_i(0)) for dropping lags 0..k-1, recomputed with explicit ARX
# regressors (y lags 1..na, u lags 0..max_delay+nb, rows from max(max_delay+nb, na)) and numpy lstsq
def test_delay_statistics_are_the_documented_arx_likelihood_ratios():
    from gustcli.ident.delay import estimate_delays

    rng = np.random.default_rng(11)
    T, max_delay, na, nb = 600, 3, 10, 10
    u = rng.standard_normal(T)
    y = np.zeros(T)
    for k in range(T):  # y[k] = 0.7 y[k-1] + u[k-2] + noise: nk = 2
        y[k] = (0.7 * y[k - 1] if k >= 1 else 0.0) + (u[k - 2] if k >= 2 else 0.0)
    y = y + 0.2 * rng.standard_normal(T)
    nk, stat = estimate_delays(u, y, max_delay, return_stat=True)
    assert nk.tolist() == [2]
    us, ys = (u - u.mean()) / u.std(), (y - y.mean()) / y.std()
    L = max_delay + nb
    k0 = max(L, na)
    rows = np.arange(k0, T)
    Y = np.array([ys[rows - i] for i in range(1, na + 1)]).T
    U = np.array([us[rows - l] for l in range(L + 1)]).T

    def rss(Phi):
        r = ys[rows] - Phi @ np.linalg.lstsq(Phi, ys[rows], rcond=None)[0]
        return float(r @ r)

    full = rss(np.hstack([Y, U]))
    ref = [rows.size * np.log(rss(np.hstack([Y, U[:, k:]])) / full) for k in (1, 2, 3)]
    assert_allclose(stat[0, :3], ref, rtol=1e-6)
    assert np.all(stat[0, 3:] == 0.0)  # zero past the first significant k


# delay.py: ``max_delay`` must be a non-negative int (mutant ``and``: only a negative non-integer refused)
@pytest.mark.parametrize("max_delay", [-1, 2.5])
def test_delay_scan_refuses_negative_or_fractional_max_delay(max_delay):
    from gustcli.ident.delay import estimate_delays

    rng = np.random.default_rng(0)
    with pytest.raises(InputError, match="max_delay"):
        estimate_delays(rng.standard_normal(500), rng.standard_normal(500), max_delay)


# delay.py chi2_isf: Newton's method on log Q (``dlq`` used while Q > 0; mutant ``Q > 1``: never, which
# leaves bisection).  Quadratic convergence from the Wilson-Hilferty start needs few evaluations of Q;
# the value itself is scipy's (also tested in test_fast_paths)
def test_chi2_isf_converges_by_newton_in_a_few_evaluations(monkeypatch):
    import scipy.special

    import gustcli.ident.delay as delay

    calls = []
    gq = delay._gammaq
    monkeypatch.setattr(delay, "_gammaq", lambda a, x: calls.append(x) or gq(a, x))
    for dof in (1, 3, 30, 150):
        for alpha in (1e-10, 1e-4, 0.5):
            calls.clear()
            assert delay.chi2_isf(alpha, dof) == pytest.approx(scipy.special.chdtri(dof, alpha), rel=1e-11)
            assert len(calls) <= 8, (dof, alpha, len(calls))


# freqresp.py freqresp_modelset: an empty set has no responses, shape (0, F, p, m) as documented (mutants:
# one all-empty response; and, before the fix, (0, F, 0, 0) whatever p and m)
def test_freqresp_of_an_empty_model_set_has_no_models():
    from gustcli.ident.freqresp import freqresp_modelset

    f = np.array([1.0, 2.0, 5.0])
    G = freqresp_modelset(np.zeros((0, 2, 2)), np.zeros((0, 2, 1)), np.zeros((0, 1, 2)), np.zeros((0, 1, 1)),
                          0.01, f)
    assert G.shape == (0, f.size, 1, 1)
    G = freqresp_modelset(np.zeros((0, 2, 2)), np.zeros((0, 2, 3)), np.zeros((0, 4, 2)), np.zeros((0, 4, 3)), 0.01, f)
    assert G.shape == (0, f.size, 4, 3) and G.dtype == complex


def _unstable_plant():
    # open-loop unstable pole 1.005 (as tests/func/test_identify_cli.py), 1 000 samples, 1 % noise
    A, B, C = np.diag([1.005, 0.7]), np.array([[0.1], [1.0]]), np.array([[1.0, 1.0]])
    rng = np.random.default_rng(21)
    u = np.repeat(rng.choice([-1.0, 1.0], size=(334, 1)), 3, axis=0)[:1000]
    _, y, _ = dlsim((A, B, C, np.zeros((1, 1)), 1.0), np.r_[[[0.0]], u[:-1]])
    return np.arange(1000) * 1e-3, u, y + 0.01 * y.std() * rng.standard_normal(y.shape)


# api.py: with allow_unstable the best-fitting unstable candidate is compared with the stable one (mutant:
# the first unstable candidate, ``max`` keyed on the stability flag) and the unstable candidate comes from
# the subspace fit with its poles kept (``stabilise=False``).  The truth: pole 1.005 (|pole| of the plant)
def test_allow_unstable_keeps_the_plants_unstable_pole_from_the_best_candidate():
    from gustcli.ident.api import identify_run

    t, u, y = _unstable_plant()
    r = identify_run(t, u, y, order=2, init="best", allow_unstable=True)
    assert r.info["stable"] is False
    assert abs(r.info["max_pole"] - 1.005) < 1e-3
    assert r.fit[0] > 90.0


# api.py simulate_model: ``start`` may be any sample of the record, ``0 <= start < T`` (mutant: ``< m``);
# the reference is scipy's dlsim of the delay-shifted deviations from ``x0``
def test_simulate_model_from_a_later_start_is_dlsim_from_x0():
    from gustcli.ident.api import IdentifiedModel, simulate_model

    A = np.array([[0.5, 0.1], [0.0, 0.3]])
    B = np.array([[1.0, 0.0], [0.5, 1.0]])
    C = np.array([[1.0, 2.0]])
    D = np.zeros((1, 2))
    mod = IdentifiedModel(A=A, B=B, C=C, D=D, dt=0.1, delay=np.array([1, 2]), u_mean=np.array([0.5, -1.0]),
                          y_mean=np.array([3.0]), fit=np.array([100.0]), order=2, singular_values=np.ones(2),
                          x0=np.zeros(2))
    rng = np.random.default_rng(8)
    u = rng.standard_normal((20, 2))
    x0 = np.array([1.0, -2.0])
    start = 5
    ud = np.zeros_like(u)
    ud[1:, 0] = u[:-1, 0] - 0.5
    ud[2:, 1] = u[:-2, 1] + 1.0
    _, ref, _ = dlsim((A, B, C, D, 0.1), ud[start:], x0=x0)
    assert_allclose(simulate_model(mod, u, x0=x0, start=start), ref + 3.0, rtol=1e-10, atol=1e-12)
    with pytest.raises(InputError, match="start"):
        simulate_model(mod, u, start=20)


# api.py _identify: means and scales from the estimation part with init="best" (mutant: a scale <= 1
# replaced by the whole record's).  A change of the input's unit by a power of two is exact in binary
# floating point, so the normalised data, and everything fitted from them, are the same bits
def test_identification_is_exactly_invariant_to_a_power_of_two_input_unit():
    from gustcli.ident.api import identify_run

    A, B, C = np.array([[0.9, 0.2], [-0.2, 0.9]]), np.array([[1.0], [0.5]]), np.array([[1.0, 0.0]])
    rng = np.random.default_rng(4)
    T = 600
    u = 0.5 * np.repeat(rng.choice([-1.0, 1.0], size=(T // 3, 1)), 3, axis=0)
    u[int(0.7 * T):] *= 3.0  # the held-out part differs: whole-record and estimation-part std differ
    _, y, _ = dlsim((A, B, C, np.zeros((1, 1)), 1.0), np.r_[[[0.0]], u[:-1]])
    y = y + 0.05 * rng.standard_normal(y.shape)
    t = np.arange(T) * 1e-2
    r1 = identify_run(t, u, y, order=2, init="best")
    r4 = identify_run(t, 4.0 * u, y, order=2, init="best")
    assert np.array_equal(r1.B, 4.0 * r4.B) and np.array_equal(r1.A, r4.A) and np.array_equal(r1.fit, r4.fit)
    assert_allclose(r1.u_mean, r4.u_mean / 4.0, rtol=0, atol=0)


# api.py _refine_delays: a one-sample move is made only if it lowers the criterion by more than a relative
# 1e-9 (mutant: also when it is equal).  An input with no effect: every shift gives the same criterion
def test_delay_refinement_does_not_move_an_input_whose_shift_changes_nothing():
    from gustcli.ident.api import _refine_delays
    from gustcli.ident.pem import modal_from_ss

    A, B, C = np.array([[0.8]]), np.array([[1.0, 0.0]]), np.array([[1.0]])
    rng = np.random.default_rng(2)
    T = 400
    us = np.c_[rng.standard_normal(T), np.zeros(T)]  # input 1 is identically zero
    ud = np.zeros_like(us)
    ud[2:, 0] = us[:-2, 0]  # d = 2
    _, ys, _ = dlsim((A, B, C, np.zeros((1, 2)), 1.0), ud)
    ys = ys + 0.05 * rng.standard_normal((T, 1))
    mod = modal_from_ss(A, B, C, np.zeros((1, 2)), ud, ys, feedthrough=False)
    nk, changed = _refine_delays(mod, us, ys, 4, T, np.array([3, 3]), "no", 6)  # nk = d + 1 (strictly proper)
    assert nk.tolist() == [3, 3] and changed is False


# recursion.py all_pole: the block recursion is kept only if its residual ``a * x - w`` is at most
# 1e-10 max|w| (the docstring), with a floor of 1e-300 on max|w| for w = 0 (mutant: floor 2e-300, which
# doubles the accepted residual for max|w| = 1e-300).  80 roots up to 0.58: the block recursion's residual
# here is ~1.7e-10 max|w| (measured), inside the factor-2 band, so only the sample recursion meets the bound
def test_all_pole_meets_the_residual_bound_for_an_input_at_1e_300():
    from scipy.signal import lfilter

    from gustcli.ident.recursion import all_pole

    g = np.random.default_rng(1)
    na, T = 80, 1000
    roots = g.uniform(0.3, 0.58, na // 2) * np.exp(1j * g.uniform(0.05, 3, na // 2))
    a = np.poly(np.r_[roots, roots.conj()]).real
    w = g.normal(size=3000)[:T]
    i = int(np.argmax(np.abs(w)))
    w = w / abs(w[i]) * 1e-300
    w[i] = np.sign(w[i]) * 1e-300  # max|w| = 1e-300 exactly: the floor and the documented bound coincide
    x = all_pole(a, w)
    assert np.max(np.abs(np.convolve(x, a)[:T] - w)) <= 1e-10 * 1e-300
    ref = lfilter([1.0], a, w)
    assert_allclose(x, ref, rtol=0, atol=1e-7 * np.max(np.abs(ref)))


# api.py: the auto-order tolerance is 1 point unless ``diagnostics`` (then a tenth of the gap to the noise
# ceiling, clipped to [0.05, 1]); mutant ``diagnostics or n_est < N``: the ceiling rule always.  The
# documented selection rule is applied by hand to the reported scores and ceiling
def test_auto_order_tolerance_is_one_point_without_diagnostics():
    from gustcli.ident.api import identify_run

    rng = np.random.default_rng(7)
    T = 1500
    A = np.zeros((4, 4))
    A[:2, :2] = [[0.95, 0.1], [-0.1, 0.95]]
    A[2:, 2:] = [[0.3, 0.6], [-0.6, 0.3]]  # a weak fast mode: order 2 is within a point of order 4
    B, C = np.array([[1.0], [0.5], [1.0], [0.0]]), np.array([[1.0, 0.0, 0.05, 0.0]])
    u = rng.standard_normal((T, 1))
    _, y, _ = dlsim((A, B, C, np.zeros((1, 1)), 1.0), np.r_[[[0.0]], u[:-1]])
    y = y + 0.02 * y.std() * rng.standard_normal(y.shape)
    t = np.arange(T) * 1e-3

    def rule(scores, tol):
        sc = {k: v for k, v in scores.items() if k != "gap_order"}
        return min(k for k, v in sc.items() if v >= max(sc.values()) - tol), max(sc.values())

    r = identify_run(t, u, y, order="auto", max_order=6, pem=False)
    assert r.order == rule(r.info["order_scores"], 1.0)[0] == 2
    r = identify_run(t, u, y, order="auto", max_order=6, pem=False, diagnostics=True)
    best = rule(r.info["order_scores"], 1.0)[1]
    tol = float(np.clip(0.1 * (np.mean(r.info["fit_ceiling"]) - best), 0.05, 1.0))
    assert r.order == rule(r.info["order_scores"], tol)[0] == 4


# api.py _refine_delays: Akaike's criterion N sum ln RSS + 2 k with N = hi - lo the refit samples (mutant
# hi + lo).  feedthrough="auto": nk = 0 adds a D column (k + 1) at the same delay as nk = 1.  The RSS of
# each candidate is recomputed by hand (regressors: the mode's response to u, lam^k for x0, a constant,
# u itself for D) and the criterion applied by hand; a small true D that N = 199 does not pay for
def test_delay_refinement_weighs_a_feedthrough_column_by_aic_over_the_refit_samples():
    from scipy.signal import lfilter

    from gustcli.ident.api import _refine_delays
    from gustcli.ident.pem import modal_from_ss

    T, lo, hi, lam = 500, 300, 500, 0.8
    rng = np.random.default_rng(3)
    u = rng.standard_normal((T, 1))
    y = (lfilter([0, 1], [1, -lam], u[:, 0]) + 0.016 * u[:, 0] + 0.1 * rng.standard_normal(T))[:, None]
    mod = modal_from_ss(np.array([[lam]]), np.array([[1.0]]), np.array([[1.0]]), np.zeros((1, 1)), u, y,
                        feedthrough=False)
    first = lo + 1  # the function keeps one sample for a candidate one sample later

    def rss(d, ft):
        ud = np.r_[np.zeros(d), u[:T - d, 0]][first:hi]
        P = np.array([lfilter([0, 1], [1, -lam], ud), lam ** np.arange(hi - first), np.ones(hi - first)]
                     + ([ud] if ft else [])).T
        r = y[first:hi, 0] - P @ np.linalg.lstsq(P, y[first:hi, 0], rcond=None)[0]
        return float(r @ r)

    cands = {0: (rss(0, True), 1), 1: (rss(0, False), 0), 2: (rss(1, False), 0)}  # nk: (RSS, k)

    def aic(N):
        return {nk: N * np.log(r) + 2 * k for nk, (r, k) in cands.items()}

    assert min(aic(hi - first), key=aic(hi - first).get) == 1
    assert min(aic(hi + first), key=aic(hi + first).get) == 0  # the case is one N decides
    nk, changed = _refine_delays(mod, u, y, lo, hi, np.array([1]), "auto", 5)
    assert nk.tolist() == [1] and changed is False


# sets.py nominal_index: the member closest to the reference in relative squared distance; the choice
# cannot depend on the unit of G.  A power-of-two unit (2^+-400) is exact in floating point, and the
# relative distance neither overflows nor underflows there (mutant: distance times ||Gref||^2, which
# overflows to inf / underflows to 0 for every member and returns the first index).  Expected: the
# unit-scale argmin written out with numpy's median over the inliers
def test_nominal_index_is_the_same_in_any_power_of_two_unit():
    from gustcli.ident.sets import flag_outliers, nominal_index

    rng = np.random.default_rng(9)
    N, F = 12, 30
    base = (1.0 + 0.5j) / (1.0 + 1j * np.linspace(0.1, 3.0, F))
    G = base[None, :, None, None] * (1.0 + 0.02 * rng.standard_normal((N, 1, 1, 1)))
    G = G + 0.01 * (rng.standard_normal(G.shape) + 1j * rng.standard_normal(G.shape))
    o = flag_outliers(G)
    ref = np.median(G[~o].real, axis=0) + 1j * np.median(G[~o].imag, axis=0)
    d = np.sum(np.abs(G - ref) ** 2, axis=(1, 2, 3))
    d[o] = np.inf
    k = int(np.argmin(d))
    assert k != int(np.flatnonzero(~o)[0])  # not the first inlier: a degenerate distance would pick that
    for e in (0, -400, 400):
        assert nominal_index(G * 2.0 ** e, o, "median") == k


# api.py _refine_delays, mode "no" (strictly proper): nk = d + 1, so the smallest admissible nk is 1 (mutant
# ``v <= 1``: nk = 1 never tried).  Truth: the plant's own one-sample delay (d = 0, nk = 1); start at nk = 2
def test_delay_refinement_reaches_nk_1_for_a_strictly_proper_model():
    from gustcli.ident.api import _refine_delays
    from gustcli.ident.pem import modal_from_ss

    A, B, C = np.array([[0.8]]), np.array([[1.0]]), np.array([[1.0]])
    rng = np.random.default_rng(4)
    T = 400
    us = rng.standard_normal((T, 1))
    _, ys, _ = dlsim((A, B, C, np.zeros((1, 1)), 1.0), us)  # y[k] depends on u[k-1]: nk = 1
    ys = ys + 0.05 * rng.standard_normal((T, 1))
    mod = modal_from_ss(A, B, C, np.zeros((1, 1)), us, ys, feedthrough=False)
    nk, changed = _refine_delays(mod, us, ys, 4, T, np.array([2]), "no", 6)
    assert nk.tolist() == [1] and changed is True


# api.py max_supported_order: the documented rule p n_est >= 5 npar(n), npar = n (m + p) + p nft + n + p,
# at equality (mutant ``>``).  m = p = 1, nft = 0: npar(2) = 7, so n_est = 35 supports exactly order 2
# (order 3 needs 50 samples); horizon_for(2, 1, 1, 35) = min(default, 36 // 6) with s p > 2 exists
def test_max_supported_order_admits_the_order_at_exactly_five_samples_per_parameter():
    from gustcli.ident.api import horizon_for, max_supported_order

    assert horizon_for(2, 1, 1, 35) is not None
    assert max_supported_order(35, 1, 1) == 2
    assert max_supported_order(34, 1, 1) == 1  # 34 < 35: order 2 has fewer than five samples per parameter


# api.py max_supported_order: capped at order 200 (docstring).  m = p = 1, n_est = 4000: order 201 has a
# horizon (s_min = 202 <= 4001 // 6) and 4000 >= 5 npar(201) = 3020 samples, so only the cap stops it
def test_max_supported_order_is_capped_at_200():
    from gustcli.ident.api import _npar, horizon_for, max_supported_order

    assert horizon_for(201, 1, 1, 4000) is not None and 4000 >= 5 * _npar(201, 1, 1, 0)
    assert max_supported_order(4000, 1, 1) == 200
