"""Tests aimed at mutations that survived the suite (issue 15, item 13).

Each expected value comes from an independent source: a hand derivation written out here (the ZOH integral
by Van Loan's block exponential, a first-order response evaluated on z = e^{jωΔt}, a window sum over the
samples the docstring names), never from the function under test.  They go through public functions of
modules that stay in place (``gustcli.estim``, ``gustcli.evaluate``, ``gustcli.stages.bound``,
``gustcli.stages.identify``, ``gustcli.stages.generic``, ``gustcli.sim``, ``gustcli.ident.sets``).
"""

import shutil

import numpy as np
import pandas as pd
import pytest
from scipy.linalg import expm
from scipy.signal import lfilter

from tests.conftest import REPO


# --- estimator: ZOH (not Tustin), and the sign of the feedthrough correction ------------------------------
def _estimator_case():
    Ae = np.array([[0.0, 1.0], [-40.0, -1.2]])
    Be = np.array([[0.0], [2.0]])
    Ce = np.array([[1.0, 0.3]])
    De = np.array([[0.7]])
    L = np.array([[3.0], [5.0]])
    return Ae, Be, Ce, De, L, 0.01


def test_estimator_is_the_zoh_discretisation_of_eq_79():
    """x̂' = Ae x̂ + Be u + L (y − Ce x̂ − De u) = (Ae − L Ce) x̂ + (Be − L De) u + L y, sampled with a zero-order
    hold: Ad = e^{Af Δt}, Bd = ∫₀^Δt e^{Af s} ds B, both read off one block exponential (Van Loan 1978)."""
    from gustcli.estim.kalman import discrete_estimator

    Ae, Be, Ce, De, L, dt = _estimator_case()
    Af = Ae - L @ Ce
    Bin = np.hstack([Be - L @ De, L])  # the minus sign: the measurement's feedthrough is subtracted
    n, k = Bin.shape
    M = np.zeros((n + k, n + k))
    M[:n, :n], M[:n, n:] = Af, Bin
    E = expm(M * dt)
    est = discrete_estimator(Ae, Be, Ce, L, dt, De=De)
    np.testing.assert_allclose(np.asarray(est.A), E[:n, :n], rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(np.asarray(est.B), E[:n, n:], rtol=1e-10, atol=1e-13)
    # Tustin's Ad = (I + Af Δt/2)(I − Af Δt/2)⁻¹ differs from e^{Af Δt} by O(Δt³) — visible at this tolerance
    I2 = np.eye(n)
    tustin = (I2 + Af * dt / 2) @ np.linalg.inv(I2 - Af * dt / 2)
    assert np.abs(tustin - E[:n, :n]).max() > 1e-7


def test_estimator_holds_the_true_steady_state():
    """With constant u, the plant's equilibrium x_ss = −Ae⁻¹ Be u gives y = Ce x_ss + De u; an estimator started
    at x_ss must stay there (the innovation is zero) — only if De u is subtracted with the right sign."""
    from gustcli.estim.kalman import discrete_estimator, run_estimator

    Ae, Be, Ce, De, L, dt = _estimator_case()
    u = np.full((200, 1), 0.8)
    x_ss = -np.linalg.solve(Ae, Be @ u[0])
    y = np.tile(Ce @ x_ss + De @ u[0], (200, 1))
    X = run_estimator(discrete_estimator(Ae, Be, Ce, L, dt, De=De), u, y, x0=x_ss)
    np.testing.assert_allclose(X, np.tile(x_ss, (200, 1)), atol=1e-10)


# --- evaluate: the 'before' and 'after' windows ---------------------------------------------------------------
def test_evaluate_windows_are_settle_to_engage_and_engage_onwards(tmp_path):
    """Samples with settle ≤ t < engage form 'before', t ≥ engage form 'after' (docstring); the spikes sit on the
    window edges, so a window that starts or ends one sample off changes the RMS by far more than the tolerance."""
    from gustcli.artefacts import read_artefact
    from gustcli.stages.generic import evaluate_file

    dt, n = 0.01, 1000
    t = np.arange(n) * dt
    rng = np.random.default_rng(3)
    x = rng.standard_normal(n)
    k_settle, k_engage = 100, 600
    x[k_settle - 1] = 50.0  # last sample before settle: excluded from 'before'
    x[k_settle] = -20.0     # first sample of 'before'
    x[k_engage - 1] = 30.0  # last sample of 'before'
    x[k_engage] = -40.0     # first sample of 'after'
    f = tmp_path / "s.csv"
    pd.DataFrame({"t": t, "x": x}).to_csv(f, index=False)
    out = tmp_path / "m.parquet"
    evaluate_file(f, out, engage_s=t[k_engage], settle_s=t[k_settle])
    m = read_artefact(out).frame.set_index("metric")["value"]

    def rms0(v):
        return np.sqrt(np.mean((v - v.mean()) ** 2))

    r0, r1 = rms0(x[k_settle:k_engage]), rms0(x[k_engage:])
    assert m["rms_before"] == pytest.approx(r0, rel=1e-12)
    assert m["rms_after"] == pytest.approx(r1, rel=1e-12)
    assert m["rms_reduction_pct"] == pytest.approx(100 * (1 - r1 / r0), rel=1e-9)


# --- engagement ramp length -----------------------------------------------------------------------------------
def test_engagement_ramp_is_linear_over_exactly_length_samples():
    from gustcli.sim.closed_loop import engagement_ramp

    g = engagement_ramp(100, 10, 20)
    assert g[10] == 0.0 and g[20] == pytest.approx(0.5) and g[29] == pytest.approx(19 / 20)
    assert g[30] == 1.0 and g[:11].max() == 0.0 and (g[30:] == 1.0).all()


# --- model sets: outliers never the nominal, never in the l_o maximum, never in the mean --------------------
def _first_order_set(gains, a=0.9, dt=0.01, outlier=None, nominal=0, delay=None):
    from gustcli.artefacts import Arrays

    N = len(gains)
    arr = {"A": np.full((N, 1, 1), a), "B": np.ones((N, 1, 1)), "C": np.array(gains, float).reshape(N, 1, 1),
           "D": np.zeros((N, 1, 1)), "dt": np.array(dt),
           "delay": np.zeros((N, 1), np.int64) if delay is None else np.array(delay).reshape(N, 1),
           "u_mean": np.zeros((N, 1)), "y_mean": np.zeros((N, 1)), "inputs": np.array(["u"]),
           "outputs": np.array(["y"]), "runs": np.array([f"r{i}" for i in range(N)]), "fit": np.ones((N, 1)),
           "nominal": np.array(nominal), "outlier": np.zeros(N, bool) if outlier is None else np.array(outlier)}
    return Arrays(arr, kind="modelset")


def _hand_response(gain, a, dt, f, d=0):
    z = np.exp(1j * 2 * np.pi * f * dt)
    return gain / (z - a) * z ** (-d)


def test_l_o_is_the_maximum_over_inliers_only():
    """Crosswind eq. 25 for SISO members: l_o(ω) = max over inliers p ≠ n of |G_p/G_n − 1|; the outlier (gain 3)
    would dominate the maximum."""
    from gustcli.stages.bound import bound_arrays

    gains = [1.0, 1.1, 3.0, 0.95]
    arrays, _ = bound_arrays(_first_order_set(gains, outlier=[False, False, True, False], nominal=0), f_min=0.1)
    f = arrays["freq_hz"]
    Gn = _hand_response(gains[0], 0.9, 0.01, f)
    expect = np.max([np.abs(_hand_response(g, 0.9, 0.01, f) / Gn - 1) for g in (gains[1], gains[3])], axis=0)
    np.testing.assert_allclose(arrays["l_o"], expect, rtol=1e-9, atol=1e-12)
    assert np.allclose(expect, 0.1)  # same poles: the relative deviation is the gain ratio, 10 %


def test_l_o_includes_each_members_input_delay():
    from gustcli.stages.bound import bound_arrays

    arrays, _ = bound_arrays(_first_order_set([1.0, 1.0], nominal=0, delay=[0, 2]), f_min=0.1)
    f = arrays["freq_hz"]
    expect = np.abs(_hand_response(1.0, 0.9, 0.01, f, d=2) / _hand_response(1.0, 0.9, 0.01, f) - 1)
    np.testing.assert_allclose(arrays["l_o"], expect, rtol=1e-9, atol=1e-12)  # |e^{-2jωΔt} − 1|


def test_nominal_is_never_an_outlier_and_the_mean_leaves_them_out():
    from gustcli.ident.sets import average_response, nominal_index

    gains = np.array([1.0, 1.1, 1.2, 1.3, 1.4])
    G = gains.reshape(5, 1, 1, 1) * np.ones((5, 4, 1, 1), complex)
    out = np.array([False, False, True, False, False])
    assert nominal_index(G, None) == 2  # the median member ...
    assert nominal_index(G, out) in (1, 3)  # ... is excluded once flagged (inlier median 1.2 is a tie of 1 and 3)
    np.testing.assert_allclose(average_response(G, out, "mean"), np.full((4, 1, 1), (1.0 + 1.1 + 1.3 + 1.4) / 4))


# --- identification: delays exactly, and the outlier threshold honoured ---------------------------------------
def _runs_csv(path, gains, d=3, a=0.8, b=0.5, n=600):
    """y[k] = a y[k−1] + g b u[k−1−d]: a first-order plant x⁺ = a x + b u[k−d], y = g x (scipy lfilter)."""
    rows = []
    for r, g in enumerate(gains):
        rng = np.random.default_rng(10 + r)
        u = np.sign(rng.standard_normal(n))
        ud = np.concatenate([np.zeros(d), u[:-d]]) if d else u
        y = g * lfilter([0.0, b], [1.0, -a], ud)
        rows.append(pd.DataFrame({"t": np.arange(n) * 0.01, "run": f"r{r}", "u_a": u,
                                  "y_b": y + 1e-4 * rng.standard_normal(n)}))
    pd.concat(rows).to_csv(path, index=False)


@pytest.fixture(scope="module")
def runs_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("ident") / "runs.csv"
    _runs_csv(p, [1.0, 1.02, 0.98, 2.5])
    return p


def test_identified_delay_is_the_true_delay(runs_file):
    """The data were made with a 3-sample input delay (x⁺ = a x + b u[k−3]); the set must say 3, not 2 or 4,
    and its response must be z⁻³ g b/(z − a) evaluated by hand."""
    from gustcli.artefacts import read_timeseries
    from gustcli.ident.freqresp import freqresp_modelset
    from gustcli.stages.identify import identify_dataset

    arrays, _ = identify_dataset(read_timeseries(runs_file), order=1, max_delay=8, pem=False,
                                 outlier_threshold=1e9)
    assert arrays["delay"].tolist() == [[3], [3], [3], [3]]
    f = np.array([0.5, 2.0, 10.0])
    G = freqresp_modelset(arrays["A"], arrays["B"], arrays["C"], arrays["D"], float(arrays["dt"]), f,
                          arrays["delay"])
    z = np.exp(1j * 2 * np.pi * f * 0.01)
    np.testing.assert_allclose(G[0, :, 0, 0], z ** -3 * 0.5 / (z - 0.8), rtol=2e-2)


def test_identify_honours_outlier_threshold(runs_file):
    from gustcli.artefacts import read_timeseries
    from gustcli.stages.identify import identify_dataset

    data = read_timeseries(runs_file)
    flagged, _ = identify_dataset(data, order=1, max_delay=8, pem=False)  # default threshold 0.2 neper
    assert flagged["outlier"].tolist() == [False, False, False, True]  # gain 2.5: ln 2.5 = 0.92 neper off
    assert int(flagged["nominal"]) != 3
    kept, _ = identify_dataset(data, order=1, max_delay=8, pem=False, outlier_threshold=5.0)
    assert not kept["outlier"].any()


# --- cache key: the campaign context ----------------------------------------------------------------------------
def test_cache_key_covers_the_campaign_context(tmp_path):
    """A report shows [published] values and the title: editing them must make the report stale (and only it)."""
    from gustcli.pipeline.cache import Cache
    from gustcli.pipeline.campaign import load_campaign
    from gustcli.pipeline.runner import campaign_status, run_campaign

    proj = tmp_path / "proj"
    (proj / "pipelines").mkdir(parents=True)
    (proj / "data").mkdir()
    shutil.copy(REPO / "pipelines" / "demo.toml", proj / "pipelines" / "demo.toml")
    cache = Cache(tmp_path / "c")
    run_campaign(load_campaign(proj, "demo", reduced=True), cache)
    toml = proj / "pipelines" / "demo.toml"
    for old, new in (("value = 10.6", "value = 11.6"), ('title = "Demo:', 'title = "Demo (edited):')):
        toml.write_text(toml.read_text().replace(old, new))
        st = {r["instance"]: r for r in campaign_status(load_campaign(proj, "demo", reduced=True), cache)}
        stale = sorted(i for i, r in st.items() if r["state"] == "stale")
        assert stale == ["report"], (old, stale)
        assert "campaign context changed" in st["report"]["reasons"][0]
        run_campaign(load_campaign(proj, "demo", reduced=True), cache)


# --- evaluate.metrics: survivors of the first mutation run ------------------------------------------------------
def test_peak_is_of_the_raw_signal_unless_asked():
    from gustcli.evaluate.metrics import peak

    x = np.array([3.0, 5.0, 4.0])  # mean 4: raw peak 5, fluctuation peak 1
    assert peak(x) == 5.0 and peak(x, remove_mean=True) == 1.0


def test_rms_remove_mean_along_any_axis():
    """The mean is removed along ``axis``: rows [1, 3] and [10, 30] have fluctuations ±1 and ±10."""
    from gustcli.evaluate.metrics import rms

    x = np.array([[1.0, 3.0], [10.0, 30.0]])
    np.testing.assert_allclose(rms(x, axis=1, remove_mean=True), [1.0, 10.0])
    np.testing.assert_allclose(rms(x, axis=0, remove_mean=True), [4.5, 13.5])


# --- stages.bound: survivors of the mutation run ---------------------------------------------------------------
def test_bands_where_l_o_reaches_one_are_reported():
    """Gains 1 and 2.5 with equal poles: l_o = |2.5 − 1| = 1.5 ≥ 1 everywhere, so the whole grid is one band;
    gains 1 and 1.5 give l_o = 0.5 < 1 and no band."""
    from gustcli.stages.bound import bound_arrays

    a, _ = bound_arrays(_first_order_set([1.0, 2.5], nominal=0), f_min=0.1)
    np.testing.assert_allclose(a["l_o"], 1.5, rtol=1e-9)
    np.testing.assert_allclose(a["bands_above_one"], [[a["freq_hz"][0], a["freq_hz"][-1]]])
    b, _ = bound_arrays(_first_order_set([1.0, 1.5], nominal=0), f_min=0.1)
    assert b["bands_above_one"].size == 0


def test_bound_size_checks_count_the_bytes_by_hand(monkeypatch):
    """Resolvent (F, n, n) complex = 16 F n² bytes; responses (N, F, p, m) complex = 16 N F p m bytes."""
    from gustcli.errors import InputError
    from gustcli.stages.bound import bound_arrays

    n, F = 4, 100
    A = np.tile(np.diag([0.5, 0.4, 0.3, 0.2]), (2, 1, 1))
    ms = _first_order_set([1.0, 1.2])
    ms.arrays.update(A=A, B=np.ones((2, n, 1)), C=np.ones((2, 1, n)) * np.array([1.0, 1.2]).reshape(2, 1, 1))
    need = 16 * F * n * n  # 25 600 B
    monkeypatch.setenv("GUSTCLI_MAX_BYTES", str(need - 1))
    with pytest.raises(InputError, match=r"\(100, 4, 4\) complex .* needs 25 KiB; the limit is 25 KiB"):
        bound_arrays(ms, points=F, f_min=0.1)
    monkeypatch.setenv("GUSTCLI_MAX_BYTES", str(need))
    bound_arrays(ms, points=F, f_min=0.1)  # exactly at the limit: allowed
    one = _first_order_set([1.0, 1.2, 1.1, 0.9])  # n = 1, 2 outputs, 3 inputs: the responses, 16·4·F·2·3 B, dominate
    one.arrays.update(B=np.ones((4, 1, 3)), C=np.ones((4, 2, 1)), D=np.zeros((4, 2, 3)),
                      delay=np.zeros((4, 3), np.int64))
    monkeypatch.setenv("GUSTCLI_MAX_BYTES", str(16 * 4 * F * 2 * 3 - 1))
    with pytest.raises(InputError, match=r"\(4, 100, 2, 3\) complex responses"):
        bound_arrays(one, points=F, f_min=0.1)
    monkeypatch.setenv("GUSTCLI_MAX_BYTES", str(16 * 4 * F * 2 * 3))
    one.arrays.update(C=np.ones((4, 2, 1)) * np.array([1.0, 1.2, 1.1, 0.9]).reshape(4, 1, 1))  # distinct models
    bound_arrays(one, points=F, f_min=0.1)  # exactly at the limit: allowed (16 bytes per complex, not more)


def test_a_set_of_one_model_has_itself_as_nominal():
    from gustcli.ident.sets import nominal_index

    assert nominal_index(np.ones((1, 3, 1, 1), complex)) == 0


# --- estimator stability guard (kalman_gain): an exact ARE solution that is not the stabilising one ----------
def _scalar_are_solver(P):
    def solve(a, b, q, r):
        return np.array([[P]])
    return solve


@pytest.mark.parametrize("a,q,r,root,eig", [
    # scalar filter ARE 2 a P − P²/r + q = 0 → P = r (a ± sqrt(a² + q/r)); a − P/r = ∓ sqrt(a² + q/r)
    (-0.5, 0.1, 1.0, -0.5 - np.sqrt(0.35), np.sqrt(0.35)),   # the anti-stabilising root: a − L = +0.59
    (0.0, 0.0, 1.0, 0.0, 0.0),                               # a = q = 0: P = 0, a − L = 0 (marginal)
])
def test_kalman_gain_refuses_an_estimator_that_is_not_asymptotically_stable(monkeypatch, a, q, r, root, eig):
    """scipy returns the stabilising ARE solution or fails, so the guard after it is checked with a stand-in
    solver returning another exact root of the same equation (derived above): the residual check passes, the
    estimator pole is ``eig`` ≥ 0, and kalman_gain must raise — a pole at exactly 0 included (not asymptotically
    stable), one in (0, 1) included (a guard on Re ≥ 1 would let it through)."""
    import gustcli.estim.kalman as kal
    from gustcli.errors import NumericalError

    assert abs(2 * a * root - root ** 2 / r + q) < 1e-12  # it is a root of the ARE
    assert abs((a - root / r) - eig) < 1e-12
    monkeypatch.setattr(kal, "solve_continuous_are", _scalar_are_solver(root))
    with pytest.raises(NumericalError, match="not stable"):
        kal.kalman_gain([[a]], [[1.0]], [[q]], [[r]], rtol=1.0 if q == 0 else 1e-6)


def test_kalman_gain_accepts_the_stabilising_root_by_hand():
    """The same scalar case through scipy: P = r (a + sqrt(a² + q/r)), L = P/r, pole a − L = −sqrt(a² + q/r)."""
    from gustcli.estim.kalman import kalman_gain

    a, q, r = -0.5, 0.1, 1.0
    L, P, _ = kalman_gain([[a]], [[1.0]], [[q]], [[r]])
    assert P[0, 0] == pytest.approx(r * (a + np.sqrt(a * a + q / r)), rel=1e-10)
    assert L[0, 0] == pytest.approx(P[0, 0] / r, rel=1e-12)


# --- delay estimation: the relative-norm guard advances one lag at a time ----------------------------------
def test_delay_skips_a_tiny_leading_lag_and_stops_at_the_first_real_one():
    """y[t] = 0.002 u[t−2] + u[t−3] + 0.5 u[t−4] with 1e-4 noise.  The likelihood-ratio test finds lag 2 (tiny
    but noise-free enough to be significant), so it stops at nk = 2; the docstring's rule (a lag counts when its
    coefficient norm is ≥ rel_min = 5 % of the largest) then gives 3 by hand: |0.002| < 0.05, |1.0| ≥ 0.05.
    Not 2 (the guard skipped) and not 4 (advanced past lag 3)."""
    from scipy import special

    from gustcli.ident.delay import estimate_delays

    rng = np.random.default_rng(3)
    T = 3000
    u = rng.standard_normal((T, 1))
    y = np.zeros((T, 1))
    y[2:, 0] += 0.002 * u[:-2, 0]
    y[3:, 0] += u[:-3, 0]
    y[4:, 0] += 0.5 * u[:-4, 0]
    y += 1e-4 * rng.standard_normal((T, 1))
    d, stat = estimate_delays(u, y, max_delay=8, na=2, nb=3, return_stat=True)
    # the statistic first exceeds its χ² threshold when lags 0..2 are dropped: the LR test alone says 2
    thr = special.chdtri(np.arange(1, 4), 1e-4)
    assert stat[0, 0] < thr[0] and stat[0, 1] < thr[1] and stat[0, 2] > thr[2]
    assert d.tolist() == [3]


# --- observer anti-windup gain: the predictor-form Kalman gain of the controller's dual ---------------------
def test_observer_antiwindup_gain_is_the_dual_dlqe_gain():
    """L = A P Cᵀ (C P Cᵀ + ρ I)⁻¹ with P the filter DARE solution for Q = I, R = ρ I: python-control's dlqe
    (SLICOT/scipy DARE, predictor form x⁺ = A x + L (y − C x)) gives it independently; A − L C is stable."""
    import control

    from gustcli.sim.closed_loop import observer_antiwindup_gain

    A = np.array([[0.9, 0.2, 0.0], [0.0, 0.7, 0.1], [0.05, 0.0, 0.5]])
    B = np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]])
    C = np.array([[1.0, 0.0, 0.3], [0.0, 1.0, -0.2]])
    K = control.ss(A, B, C, np.zeros((2, 2)), 0.01)
    for rho in (1.0, 0.2):
        L_ref, _, _ = control.dlqe(A, np.eye(3), C, np.eye(3), rho * np.eye(2))
        L = observer_antiwindup_gain(K, rho=rho)
        np.testing.assert_allclose(L, L_ref, rtol=1e-9, atol=1e-12)
        assert np.max(np.abs(np.linalg.eigvals(A - L @ C))) < 1.0
    assert observer_antiwindup_gain(control.ss([], [], [], np.zeros((1, 2)), 0.01)).shape == (0, 1)
    with pytest.raises(ValueError):
        observer_antiwindup_gain(K, rho=0.0)


# --- stage records are immutable ----------------------------------------------------------------------------
def test_registry_entries_and_gathered_inputs_cannot_be_rebound(tmp_path):
    """A StageSpec is shared static data of every campaign (GENERIC_STAGES, each campaign's STAGES), and a
    Gathered/DataFile is handed to stage code: rebinding a field in one stage would change another's inputs or
    cache key behind the runner's back.  So each is a frozen dataclass — assigning a field raises."""
    import dataclasses

    from gustcli.stages.base import DataFile, Gathered, StageSpec
    from gustcli.stages.registry import GENERIC_STAGES

    spec = next(iter(GENERIC_STAGES.values()))
    for obj, field in ((spec, "module"), (spec, "params"), (Gathered({"a": 1}, "x[a=1]", None), "instance_id"),
                       (DataFile(tmp_path, "0" * 64), "sha256")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, field, getattr(obj, field))


# --- boundaries named in error messages ------------------------------------------------------------------------
def test_delay_estimation_needs_exactly_three_samples_per_regressor():
    """The message says "need at least k0 + 3·nreg": with k0 = max(max_delay + nb, na) and nreg = na·p +
    (max_delay + nb + 1)·m (the ARX regressors), T = k0 + 3·nreg is accepted and one sample fewer refused."""
    from gustcli.errors import InputError
    from gustcli.ident.delay import estimate_delays

    max_delay, na, nb, m, p = 2, 2, 2, 1, 1
    k0 = max(max_delay + nb, na)
    nreg = na * p + (max_delay + nb + 1) * m
    T = k0 + 3 * nreg  # 4 + 21 = 25
    rng = np.random.default_rng(0)
    u = rng.standard_normal((T, m))
    y = np.zeros((T, p))
    y[1:, 0] = u[:-1, 0]
    y += 1e-3 * rng.standard_normal((T, p))
    estimate_delays(u, y, max_delay=max_delay, na=na, nb=nb)
    with pytest.raises(InputError, match=f"need at least {T}"):
        estimate_delays(u[:-1], y[:-1], max_delay=max_delay, na=na, nb=nb)


@pytest.mark.parametrize("f_min", [0.0, 0.5 / 0.01])
def test_bound_refuses_f_min_at_zero_or_nyquist_as_bad_input(f_min):
    """f_min must lie strictly inside (0, Nyquist): at 0 the grid size is log10(∞) and at Nyquist the grid is
    one point; both are the user's input, so InputError naming f_min — never a ZeroDivisionError (exit 1)."""
    from gustcli.errors import InputError
    from gustcli.stages.bound import bound_arrays

    with pytest.raises(InputError, match="f_min"):
        bound_arrays(_first_order_set([1.0, 1.2]), f_min=f_min)


def test_bands_above_on_a_single_frequency_point():
    """One grid point is a valid (degenerate) grid: a band [f, f] when l_o ≥ level there, none otherwise; an
    empty grid is refused."""
    from gustcli.errors import InputError
    from gustcli.uncertainty.multiplicative import bands_above

    assert bands_above([2.0], [1.5]) == [(2.0, 2.0)]
    assert bands_above([2.0], [0.5]) == []
    with pytest.raises(InputError):
        bands_above([], [])


def test_splice_doc_replaces_the_generated_section_or_appends_it():
    """The generated stage reference sits between DOC_BEGIN and DOC_END: splicing replaces exactly that span
    (text before and after kept byte for byte), and a document without the markers gets it appended after one
    blank line."""
    from gustcli.stages.catalog import DOC_BEGIN, DOC_END, splice_doc

    new = f"{DOC_BEGIN}\nNEW\n{DOC_END}\n"
    doc = f"# Title\n\nintro\n{DOC_BEGIN}\nOLD\n{DOC_END}\n\n## After\n"
    assert splice_doc(doc, new) == f"# Title\n\nintro\n{DOC_BEGIN}\nNEW\n{DOC_END}\n\n## After\n"
    assert splice_doc("# Title\n\n", new) == "# Title\n\n" + new
    assert splice_doc(f"only {DOC_BEGIN} begin\n", new) == f"only {DOC_BEGIN} begin\n\n" + new


def test_output_uncertainty_reports_the_nominal_condition_number():
    """cond(ω) = σ_max(G_n)/σ_min(G_n): for G_n = diag(3, 0.5) it is 6 at every frequency (σ_min below 1 is
    still a finite condition number; only σ_min = 0 is infinite, and that is refused as singular)."""
    from gustcli.uncertainty.multiplicative import output_uncertainty

    F = 3
    Gn = np.tile(np.diag([3.0, 0.5]).astype(complex), (F, 1, 1))
    G = np.stack([Gn, 1.1 * Gn])
    unc = output_uncertainty(G, 0)
    np.testing.assert_allclose(unc.cond, 6.0, rtol=1e-12)
    np.testing.assert_allclose(unc.l_o, 0.1, rtol=1e-9)  # (1.1 G_n − G_n) G_n⁻¹ = 0.1 I


def test_bound_outputs_by_name_prefix_or_index_and_nothing_past_the_last():
    """Outputs are picked by name, by ``y_<name>``, or by a 0-based index below the output count; index 2 of
    two outputs is refused (InputError naming the choices), not an IndexError later."""
    from gustcli.errors import InputError
    from gustcli.stages.bound import _output_rows

    a = {"outputs": np.array(["SG01", "LASER"])}
    assert _output_rows(a, None) == [0, 1]
    assert _output_rows(a, ["LASER", "y_SG01"]) == [1, 0]
    assert _output_rows(a, ["1"]) == [1]
    with pytest.raises(InputError, match="expected one of SG01, LASER"):
        _output_rows(a, ["2"])


def test_open_loop_simulate_is_the_plants_own_recursion(tmp_path):
    """``simulate`` without a controller on u_* columns: x[k+1] = a x[k] + u[k], y[k] = c x[k] (the nominal of a
    first-order set, x[0] = 0), recursed by hand here — no disturbance columns means nothing is added to y."""
    from gustcli.artefacts import read_artefact, write_artefact
    from gustcli.stages.generic import simulate_file

    a, c, n = 0.9, 1.5, 50
    plant = tmp_path / "m.npz"
    write_artefact(_first_order_set([c, 1.6]), plant)
    u = np.random.default_rng(5).standard_normal(n)
    sig = tmp_path / "u.csv"
    pd.DataFrame({"t": np.arange(n) * 0.01, "u_u": u}).to_csv(sig, index=False)
    out = tmp_path / "y.parquet"
    simulate_file(plant, sig, out)
    x, want = 0.0, np.empty(n)
    for k in range(n):
        want[k] = c * x
        x = a * x + u[k]
    np.testing.assert_allclose(read_artefact(out).frame["y_y"].to_numpy(), want, rtol=1e-12, atol=1e-12)


def test_evaluate_against_open_loop_starts_at_the_settle_sample(tmp_path):
    """Closed vs open loop over t ≥ settle_s (the sample at settle_s included): a spike on that sample and one
    just before it make any other window start visible."""
    from gustcli.artefacts import read_artefact
    from gustcli.stages.generic import evaluate_file

    n, k0 = 400, 100
    t = np.arange(n) * 0.01
    rng = np.random.default_rng(8)
    ol, cl = rng.standard_normal(n), 0.5 * rng.standard_normal(n)
    ol[k0 - 1], ol[k0] = 40.0, -25.0
    f = tmp_path / "s.csv"
    pd.DataFrame({"t": t, "y_a": cl, "y_a_ol": ol}).to_csv(f, index=False)
    out = tmp_path / "m.parquet"
    evaluate_file(f, out, settle_s=t[k0])
    m = read_artefact(out).frame.set_index("metric")["value"]

    def rms0(v):
        return np.sqrt(np.mean((v - v.mean()) ** 2))

    r_ol, r_cl = rms0(ol[k0:]), rms0(cl[k0:])
    assert m["rms_reduction_pct"] == pytest.approx(100 * (1 - r_cl / r_ol), rel=1e-9)


def test_mixsyn_term_norms_are_each_terms_peak_on_a_dense_grid():
    """G(z) = 0.5/(z − 0.5), K = 0.8, constant weights W_S = 2, W_U = 3, W_T = 5 (Δt = 0.1 s): on z = e^{jθ}
    S = 1/(1 + GK), T = GK/(1 + GK), KS = K S, so the three norms are 2 max|S|, 3·0.8 max|S| and 5 max|T|,
    taken here on 200 001 points of [0, π]; each field must hold its own term (a swap fails), and the result is
    a frozen record."""
    import dataclasses
    from types import SimpleNamespace

    import control

    from gustcli.evaluate.loops import mixsyn_term_norms

    dt = 0.1
    G = control.ss(control.tf([0.5], [1.0, -0.5], dt))
    K = control.ss([], [], [], [[0.8]], dt)
    w = {k: control.ss([], [], [], [[v]], dt) for k, v in (("WS", 2.0), ("WU", 3.0), ("WT", 5.0))}
    res = SimpleNamespace(G=G, K=K, **w)
    z = np.exp(1j * np.linspace(0.0, np.pi, 200_001))
    L = 0.5 / (z - 0.5) * 0.8
    S, T = 1 / (1 + L), L / (1 + L)
    tn = mixsyn_term_norms(res)
    assert tn.ws_s == pytest.approx(2.0 * np.abs(S).max(), rel=1e-6)
    assert tn.wu_ks == pytest.approx(3.0 * 0.8 * np.abs(S).max(), rel=1e-6)
    assert tn.wt_t == pytest.approx(5.0 * np.abs(T).max(), rel=1e-6)
    hand = {"W_S": 2.0 * np.abs(S).max(), "W_U": 2.4 * np.abs(S).max(), "W_T": 5.0 * np.abs(T).max()}
    assert tn.binding() == max(hand, key=hand.get) == "W_U"  # 3.27 against 2.73 and 2.22
    with pytest.raises(dataclasses.FrozenInstanceError):
        tn.ws_s = 0.0


def test_git_commit_reads_loose_packed_and_detached_heads(tmp_path):
    """Git's on-disk layout (gitrepository-layout(5)): HEAD is ``ref: refs/heads/<b>`` or a bare sha; the ref is a
    loose file ``refs/heads/<b>`` or a line ``<sha> refs/heads/<b>`` of ``packed-refs``.  A worktree's ``.git``
    file (not a directory) and a missing ref give ''."""
    from gustcli.stages.reporting import git_commit

    sha1, sha2, sha3 = "a" * 40, "b" * 40, "c" * 40
    loose = tmp_path / "loose"
    (loose / ".git" / "refs" / "heads").mkdir(parents=True)
    (loose / ".git" / "HEAD").write_text("ref: refs/heads/main\n")
    (loose / ".git" / "refs" / "heads" / "main").write_text(sha1 + "\n")
    (loose / "sub").mkdir()
    assert git_commit(loose / "sub") == sha1
    packed = tmp_path / "packed"
    (packed / ".git").mkdir(parents=True)
    (packed / ".git" / "HEAD").write_text("ref: refs/heads/dev\n")
    (packed / ".git" / "packed-refs").write_text(f"# pack-refs with: peeled\n{sha3} refs/heads/devx\n"
                                                 f"{sha2} refs/heads/dev\n")
    assert git_commit(packed) == sha2
    (packed / ".git" / "HEAD").write_text("ref: refs/heads/gone\n")
    assert git_commit(packed) == ""
    detached = tmp_path / "detached"
    (detached / ".git").mkdir(parents=True)
    (detached / ".git" / "HEAD").write_text(sha3 + "\n")
    assert git_commit(detached) == sha3
