"""Per-process reuse in the tdt2025 hot paths gives the uncached results bit for bit, and only for equal inputs.

Expected values are the uncached computations (memo cleared or the ``*_uncached`` functions), never the memo.
"""

import numpy as np
import pytest

from gustcli.campaigns.tdt2025 import loop
from gustcli.campaigns.tdt2025 import rig as rig_mod
from gustcli.synth import lqg_multiobjective as lqgm


def _bits(a):
    a = np.ascontiguousarray(a)
    return a.dtype, a.shape, a.tobytes()


def _ctrl(rng, n_c=6, meas=("A111z", "SG01")):
    m = 3
    return loop.DiscreteController(A=0.9 * np.eye(n_c) + 0.01 * rng.standard_normal((n_c, n_c)),
                                   B_u=0.01 * rng.standard_normal((n_c, m)),
                                   B_y=0.001 * rng.standard_normal((n_c, len(meas))), B_s=np.zeros((n_c, 0)),
                                   C=rng.standard_normal((m, n_c)), D_s=np.zeros((m, 0)), dt=1e-3, meas=list(meas),
                                   filt=None)


@pytest.mark.parametrize("feedforward", [False, True])
def test_open_loop_memo_is_bit_identical_and_keyed(feedforward):
    rng = np.random.default_rng(2)
    ctrl = _ctrl(rng)
    if feedforward:
        ctrl = loop.DiscreteController(A=ctrl.A, B_u=np.zeros_like(ctrl.B_u), B_y=np.zeros((6, 0)),
                                       B_s=0.01 * rng.standard_normal((6, 3)), C=ctrl.C,
                                       D_s=np.zeros((3, 3)), dt=1e-3, meas=[], filt=None)
    n = 3000
    ext = (lambda Y: np.column_stack([Y[:, 0], Y[:, 1], Y[:, 2]])) if feedforward else None

    def case(seed, freq):
        r = rig_mod.RigSimulator(freq_hz=freq, seed=seed, phase_rad=0.3)
        return loop.run_gla_case(r, ctrl, n, 0.5, 0.5, external=ext, feedforward=feedforward)
    loop.clear_open_loop_memo()
    cold = case(7, 1.0)
    assert len(loop._OPEN_LOOP_MEMO) == 1
    warm = case(7, 1.0)                         # served from the memo
    assert len(loop._OPEN_LOOP_MEMO) == 1
    for k in ("y_ol", "y_cl", "cmd", "ext"):
        assert _bits(warm[k]) == _bits(cold[k]), k
    warm["y_ol"][:] = 0.0                       # the caller's copy: the memo is unchanged
    again = case(7, 1.0)
    assert _bits(again["y_ol"]) == _bits(cold["y_ol"])
    other = case(8, 1.0)                        # another seed, another frequency: their own records
    assert len(loop._OPEN_LOOP_MEMO) == 2 and not np.array_equal(other["y_ol"], cold["y_ol"])
    assert not np.array_equal(case(7, 2.0)["y_ol"], cold["y_ol"])
    loop.clear_open_loop_memo()


def test_rig_memo_matches_uncached_and_returns_copies():
    spec, cond = rig_mod.DEFAULT_SPEC, rig_mod.get_condition(rig_mod.NOMINAL)
    for got, ref in ((rig_mod._modal_forcing(spec, cond, 12, 3.0, True),
                      rig_mod._modal_forcing_uncached(spec, cond, 12, 3.0, True)),
                     (rig_mod._output_shapes(spec, 12), rig_mod._output_shapes_uncached(spec, 12))):
        assert [_bits(x) for x in got] == [_bits(x) for x in ref]
        got[0][...] = 0.0
    assert _bits(rig_mod._output_shapes(spec, 12)[0]) == _bits(rig_mod._output_shapes_uncached(spec, 12)[0])
    m, ref = rig_mod._build_discrete(spec, cond, 1e-3, 0.5), rig_mod._build_discrete_uncached(spec, cond, 1e-3, 0.5)
    for f in ("Ad", "Bu", "Bg", "C", "Du", "Dg"):
        assert _bits(getattr(m, f)) == _bits(getattr(ref, f)), f
    m.Ad[...] = 0.0
    assert _bits(rig_mod._build_discrete(spec, cond, 1e-3, 0.5).Ad) == _bits(ref.Ad)
    # a changed spec field is another key
    import dataclasses
    other = dataclasses.replace(spec, gust_wall_excess=0.45)
    assert not np.array_equal(rig_mod._modal_forcing(other, cond, 12, 3.0, True)[0],
                              rig_mod._modal_forcing(spec, cond, 12, 3.0, True)[0])


def test_design_model_memo_matches_uncached():
    ase, act = rig_mod.ase_model(rig_mod.NOMINAL), rig_mod.actuator_model()
    args = (ase, act, 2 * np.pi * 0.5, 5, list(rig_mod.SURFACES), 10.0, 2, [0.5, 12.0])
    ref = lqgm._nasa_design_model(*args)
    got = lqgm.nasa_design_model(*args)
    for f in ("A", "B", "E", "C", "F"):
        assert _bits(getattr(got, f)) == _bits(getattr(ref, f)), f
    got.A[...] = 0.0                            # a deep copy: the next caller is not affected
    assert _bits(lqgm.nasa_design_model(*args).A) == _bits(ref.A)
    other = lqgm.nasa_design_model(ase, act, 2 * np.pi * 3.0, 5, list(rig_mod.SURFACES), 10.0, 2, [0.5, 12.0])
    assert not np.array_equal(other.E, ref.E)


def test_sniffer_estimate_memo_is_keyed_by_the_record_and_scheme():
    """The snf1/snf2 external signals: the uncached estimate bit for bit, served again for the same sniffer
    record, recomputed for another record or the other estimator."""
    from gustcli.campaigns.tdt2025 import stages
    from gustcli.estim.sniffer import sniffer_gust_estimate
    from gustcli.artefacts import Arrays

    stages._EXT.clear()
    sn = Arrays({"K0": np.array(0.17), "tau_s": np.array(0.02), "delay_s": np.array(0.3),
                 "freq_hz": np.array([0.5, 1.0]), "t_d": np.array([1.9, 0.8]), "K_snfr": np.array([0.17, 0.17])})
    names = list(rig_mod.RigSimulator(freq_hz=1.0, seed=1).output_names)
    isn = names.index(rig_mod.SNIFFER)
    rng = np.random.default_rng(3)
    Y = rng.standard_normal((4000, len(names)))
    t_model = rig_mod.design_convective_delay(0.3)
    for scheme, method in (("snf1", "kf"), ("snf2", "butter")):
        e = sniffer_gust_estimate(Y[:, isn], 1e-3, 1.0, method=method, K0=0.17, tau_s=0.02, t_snf_s=0.3,
                                  t_model_s=t_model)
        want = np.column_stack([e["theta"], e["theta_dot"]])
        ext = stages._external("LQG", scheme, 1.0, sn, rig_mod, 1e-3, names)
        n0 = len(stages._EXT)
        got = ext(Y)
        assert len(stages._EXT) == n0 + 1 and _bits(got) == _bits(want)
        got[:] = 0.0  # a copy: the memo keeps its rows
        Y2 = Y.copy()
        Y2[:, 0] += 1.0  # another column: the same sniffer record, served
        assert _bits(ext(Y2)) == _bits(want) and len(stages._EXT) == n0 + 1
    Y3 = Y.copy()
    Y3[10, isn] += 1e-12
    ext(Y3)
    assert len(stages._EXT) == 3
    stages._EXT.clear()


def test_redesign_memo_shares_the_sniffer_kf_design_of_estimates_1_and_2():
    """Estimates 1 and 2 re-design the same LQG (eq. 96's sniffer KF): served once, the uncached bytes; the
    extended-state KF and another weight are designed anew."""
    from gustcli.artefacts import Arrays, serialize
    from gustcli.campaigns.tdt2025 import stages

    stages._REDESIGNS.clear()
    params = {"run": {"fs_hz": 1000.0},
              "lqg": {"n_keep_modes": 5, "fc_hz": 10.0, "q_strain": 1.0, "r": 1000.0, "q_x": 1e-9,
                      "kf_q_states": 1e-9, "kf_q_gust": 1e-5, "reduction_band_hz": [0.5, 12.0]}}
    arr = Arrays({"A": np.zeros((1, 1))}, meta={"r": 1000.0})
    one = stages._redesign(params, ("LQG", 0.5, "snf1"), arr, 2.0, None)
    two = stages._redesign(params, ("LQG", 0.5, "snf2"), arr, 2.0, None)
    assert two is one and len(stages._REDESIGNS) == 1
    assert serialize(one)[0] == serialize(stages._redesign_uncached(params, ("LQG", 0.5, "snf2"), arr, 2.0, None))[0]
    eskf = stages._redesign(params, ("LQG", 0.5, "eskf"), arr, 2.0, None)
    half = stages._redesign(params, ("LQG", 0.5, "snf1"), arr, 0.5, None)
    assert len(stages._REDESIGNS) == 3 and serialize(eskf)[0] != serialize(one)[0] != serialize(half)[0]
    stages._REDESIGNS.clear()


@pytest.mark.parametrize("n", [9000, 8192])
def test_noise_record_drawn_once_equals_the_draws_it_replaces(n):
    """The noise record read by both passes of a GLA run (and every row flying the same rig) is the stream each
    pass drew before, bit for bit, and it leaves the rig's stream where that draw left it."""
    loop.clear_noise_memo()
    draws = []
    for _ in range(2):                           # the open-loop and the closed-loop pass drawing each
        r = rig_mod.RigSimulator(freq_hz=1.0, seed=8)
        draws.append((loop._rig_noise(r, n), np.array([r._noise() for _ in range(5000)])))
    assert _bits(draws[0][0]) == _bits(draws[1][0])
    r = rig_mod.RigSimulator(freq_hz=1.0, seed=8)
    first = loop._record_noise(r, n)             # drawn and kept
    assert len(loop._NOISE_MEMO) == 1
    assert _bits(first) == _bits(draws[0][0]) and _bits(np.array([r._noise() for _ in range(5000)])) == \
        _bits(draws[0][1])
    r.reset()
    again = loop._record_noise(r, n)             # the second pass: the same array, the stream moved on as drawn
    assert again is first and len(loop._NOISE_MEMO) == 1
    assert _bits(np.array([r._noise() for _ in range(5000)])) == _bits(draws[0][1])
    r.reset()
    loop._rig_noise(r, 100)                      # mid-block: not served from the memo
    assert loop._noise_key(r, n) is None
    other = rig_mod.RigSimulator(freq_hz=1.0, seed=9)  # another seed: its own stream
    assert not np.array_equal(loop._record_noise(other, n), first) and len(loop._NOISE_MEMO) == 2
    loop.clear_noise_memo()


def test_gla_case_reads_its_noise_record_and_leaves_it_unchanged():
    """A GLA run with the noise drawn once (memo) equals the run drawing it in both passes, bit for bit, and
    neither pass writes into the shared record."""
    rng = np.random.default_rng(2)
    ctrl = _ctrl(rng)
    n = 3000

    def case():
        r = rig_mod.RigSimulator(freq_hz=1.0, seed=7, phase_rad=0.3)
        return loop.run_gla_case(r, ctrl, n, 0.5, 0.5), r
    loop.clear_noise_memo()                      # no reuse: each pass draws its noise (memo cleared before each)
    r = rig_mod.RigSimulator(freq_hz=1.0, seed=7, phase_rad=0.3)
    y_ol = loop._open_loop_record(r, n, vectorised=False)
    loop.clear_noise_memo()
    r.reset()
    drawn = [(y_ol, loop.run_feedback(r, ctrl, n, loop.ramp_profile(1e-3 * np.arange(n), 0.5, 0.5))["y"])]
    loop.clear_open_loop_memo()
    loop.clear_noise_memo()
    out, r = case()
    (E, _), = loop._NOISE_MEMO.values()
    E0 = E.copy()
    again, _ = case()                            # both memos hit
    assert _bits(out["y_ol"]) == _bits(drawn[0][0]) and _bits(out["y_cl"]) == _bits(drawn[0][1])
    assert _bits(again["y_cl"]) == _bits(drawn[0][1])
    assert _bits(E) == _bits(E0) and not np.shares_memory(out["y_cl"], E)
    assert r.measure().shape == (len(r.output_names),)  # the rig's stream goes on after the run
    loop.clear_open_loop_memo()
    loop.clear_noise_memo()
