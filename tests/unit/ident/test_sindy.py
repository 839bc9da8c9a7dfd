"""Tests for gustcli.ident.sindy (saccon-roll-feedforward-sindy sec. 4.1, eqs. 3-10)."""

import numpy as np
import pytest
from scipy.signal import lsim

from gustcli.errors import InputError, NumericalError
from gustcli.ident.sindy import correlation, fit_sindy, parse_term, simulate_sindy

# eq. 6 library (C_l, φC_l, φφ̇, φφ̈, φ̇φ̈, φ, φ̇, φ̈)
LIB = ["Cl", "phi*Cl", "phi*phidot", "phi*phiddot", "phidot*phiddot", "phi", "phidot", "phiddot"]
EQ9 = {"Cl": -0.9114, "phidot": -0.0208, "phiddot": -0.0028}  # alpha = 10 deg
EQ10 = {"Cl": -6.1038, "phi*phidot": 0.0496, "phi": 0.1762, "phidot": -0.976, "phiddot": -0.0018}  # 20 deg


def _forced_roll(model, freqs=(0.5, 1.0, 1.5, 2.0), dur=4.0, noise=1e-4, seed=0):
    """Concatenated forced-roll runs φ = 20° sin(2πft) at 1 kHz (paper sec. 4.1).

    C_l is integrated exactly (lsim of dC_l/dt = a C_l + u(t)); all model
    nonlinearities are in the known inputs.  Gaussian noise (std ``noise``)
    is added to C_l only.
    """
    rng = np.random.default_rng(seed)
    ts, feats, ys, seg = [], {"phi": [], "phidot": [], "phiddot": []}, [], []
    for i, f in enumerate(freqs):
        t = np.arange(0.0, dur, 1e-3)
        w, amp = 2 * np.pi * f, np.deg2rad(20.0)
        phi, phid, phidd = amp * np.sin(w * t), amp * w * np.cos(w * t), -amp * w**2 * np.sin(w * t)
        cols = {"phi": phi, "phidot": phid, "phiddot": phidd, "phi*phidot": phi * phid}
        u = sum(c * cols[k] for k, c in model.items() if k != "Cl")
        _, y, _ = lsim(([1.0], [1.0, -model["Cl"]]), u, t)
        ts.append(t)
        ys.append(y + noise * rng.standard_normal(t.size))
        seg.append(np.full(t.size, i))
        for k in feats:
            feats[k].append(cols[k])
    return (np.concatenate(ts), {k: np.concatenate(v) for k, v in feats.items()},
            np.concatenate(ys), np.concatenate(seg))


@pytest.fixture(scope="module")
def eq9_data():
    return _forced_roll(EQ9)


@pytest.fixture(scope="module")
def eq9_fit(eq9_data):
    t, feats, cl, seg = eq9_data
    return fit_sindy(t, feats, cl, LIB, segment=seg)  # Fig. 5 threshold loop


@pytest.mark.parametrize("model", ["eq9", "eq10"])
def test_threshold_sweep_recovers_published_model(model, request):
    if model == "eq9":
        res, model = request.getfixturevalue("eq9_fit"), EQ9
    else:
        t, feats, cl, seg = _forced_roll(EQ10)
        res, model = fit_sindy(t, feats, cl, LIB, segment=seg), EQ10
    assert res.info["target"] == "d/dt"
    assert set(res.active()) == set(model)  # exact support: zeros elsewhere
    for term, c in model.items():
        assert res.active()[term] == pytest.approx(c, rel=2e-3), term
    assert res.r2 > 0.98 and res.correlation > 0.99


def test_raw_threshold_is_the_papers_rule_and_unit_dependent(eq9_data):
    # |ξ_i| < λ: the tiny φC_l column keeps a spurious ~3e-3 coefficient, so
    # the literal rule cannot separate it from φ̈ (0.0028); "rms" scale can.
    t, feats, cl, seg = eq9_data
    res = fit_sindy(t, feats, cl, LIB, segment=seg, threshold=1e-3, scale="raw")
    assert res.threshold == 1e-3 and "phi*Cl" in res.active()
    for term, c in EQ9.items():
        assert res.active()[term] == pytest.approx(c, rel=2e-3)
    fixed = fit_sindy(t, feats, cl, LIB, segment=seg, threshold=1e-3)
    assert set(fixed.active()) == set(EQ9)


def test_simulated_model_correlates_like_fig6(eq9_data, eq9_fit):
    t, feats, cl, seg = eq9_data
    res = eq9_fit
    m = seg == 2  # the 1.5 Hz run (paper: r = 0.9926 on measured data)
    est = simulate_sindy(res, t[m], {k: v[m] for k, v in feats.items()}, y0=cl[m][0])
    assert correlation(cl[m], est) > 0.999


def test_algebraic_regression_and_constant_term():
    rng = np.random.default_rng(1)
    t = np.arange(2000) * 1e-3
    x = {"a": rng.standard_normal(t.size), "b": rng.standard_normal(t.size)}
    y = 0.5 + 2.0 * x["a"] * x["b"] - 0.3 * x["b"] ** 2
    res = fit_sindy(t, x, y, ["1", "a", "b", "a*b", "b^2", "a^2"], derivative=False, threshold=0.01)
    assert res.active() == pytest.approx({"1": 0.5, "a*b": 2.0, "b^2": -0.3})


def test_bad_library_term_raises_input_error():
    t, feats, cl, seg = _forced_roll(EQ9, freqs=(1.0,), dur=1.0)
    with pytest.raises(InputError, match=r"'theta'.*available features: Cl, phi, phiddot, phidot"):
        fit_sindy(t, feats, cl, ["phi", "theta*phi"], segment=seg)
    for bad in ["phi**2", "__import__('os')", "phi^-1", "phi+phidot", ""]:
        with pytest.raises(InputError):
            parse_term(bad, ["phi", "phidot"])
    assert parse_term("phi ^ 2 * phidot", ["phi", "phidot"]) == [("phi", 2), ("phidot", 1)]


def test_correlation_guards():
    assert correlation([1, 2, 3], [2, 4, 6]) == pytest.approx(1.0)
    with pytest.raises(InputError):
        correlation([1, 2, 3], [1, 2])
    with pytest.raises(NumericalError):
        correlation([1, 1, 1], [1, 2, 3])


@pytest.mark.parametrize("scale", ["rms", "raw"])
@pytest.mark.parametrize("model", ["eq9", "eq10"])
def test_shared_support_sweep_is_pysindy_stlsq_bit_for_bit(model, scale):
    """The sweep that fits each support once gives, per threshold, the bits of one pysindy STLSQ fit
    (sindy._stlsq): thresholds that keep every term, that drop some over several iterations, and that drop all."""
    from gustcli.ident import sindy

    t, feats, cl, seg = _forced_roll(EQ9 if model == "eq9" else EQ10, dur=2.0, noise=3e-3, seed=4)
    theta = sindy.build_library({**feats, "Cl": cl}, LIB)
    y = np.gradient(cl, t[1] - t[0])
    lams = np.r_[0.0, np.geomspace(1e-5, 1.0, 26), 1e6]
    if scale == "raw":
        lams = lams * np.max(np.abs(np.linalg.lstsq(theta, y, rcond=None)[0]))
    swept = sindy._stlsq_sweep(theta, y, lams, scale)
    supports = set()
    for lam, got in zip(lams, swept):
        want = sindy._stlsq(theta, y, lam, scale)
        assert got.tobytes() == want.tobytes(), lam
        supports.add(tuple(want != 0))
    assert len(supports) >= 3 and tuple([False] * len(LIB)) in supports and tuple([True] * len(LIB)) in supports
