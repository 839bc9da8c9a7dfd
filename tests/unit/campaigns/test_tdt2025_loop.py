"""The RigSimulator fast path of gustcli.campaigns.tdt2025.loop (compiled kernel) equals stepping measure()/step()."""

from pathlib import Path

import numpy as np
import pytest

from gustcli.campaigns.tdt2025 import rig as rig_mod
from gustcli.campaigns.tdt2025 import loop


def _controller(rng, n_c=7, ns=2, meas=("A111z", "SG01", "SG03"), filt=True):
    m, p = 3, len(meas)
    A = 0.9 * np.eye(n_c) + 0.01 * rng.standard_normal((n_c, n_c))
    f = None
    if filt:
        f = (0.8 * np.eye(2) + 0.05 * rng.standard_normal((2, 2)), rng.standard_normal((2, m)),
             rng.standard_normal((m, 2)), rng.standard_normal((m, m)))
    return loop.DiscreteController(A, 0.01 * rng.standard_normal((n_c, m)), 0.01 * rng.standard_normal((n_c, p)),
                                   rng.standard_normal((n_c, ns)), 3.0 * rng.standard_normal((m, n_c)),
                                   rng.standard_normal((m, ns)), 1e-3, list(meas), f)


def _close(a, b, rtol=1e-9):
    """Per channel (column): max |a - b| <= rtol * max |b| (the kernel sums in another order than BLAS)."""
    a, b = np.atleast_2d(np.asarray(a, float).T).T, np.atleast_2d(np.asarray(b, float).T).T
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= rtol * np.abs(b).max(axis=0)))


@pytest.mark.parametrize("freq_hz,noise,filt,ns", [(1.0, True, True, 2), (0.0, True, False, 0), (2.0, False, True, 0)])
def test_fast_path_matches_measure_step(freq_hz, noise, filt, ns):
    rng = np.random.default_rng(3)
    ctrl = _controller(rng, ns=ns, filt=filt)
    n = 1500
    ramp = loop.ramp_profile(1e-3 * np.arange(n), 0.2, 0.3)
    ext = 5.0 * rng.standard_normal((n, ns))
    record = rng.standard_normal((2, ctrl.A.shape[0]))
    outs, states = [], []
    for fn in (loop._run_feedback_generic, loop.run_feedback):
        r = rig_mod.RigSimulator(freq_hz=freq_hz, seed=11, phase_rad=0.4, noise=noise)
        for _ in range(37):          # start mid-stream: k > 0 and a partly used noise block
            r.measure()
            r.step(np.ones(3))
        outs.append(fn(r, ctrl, n, ramp, ext, record=record))
        states.append((r.z.copy(), r.k, r._u_last.copy(), r.measure()))
    a, b = outs
    assert np.abs(a["cmd"]).max() > 10.0            # the clipping is exercised
    for key in ("y", "u", "cmd", "rec"):
        assert _close(b[key], a[key]), key
    (za, ka, ua, ya), (zb, kb, ub, yb) = states
    assert ka == kb and _close(zb, za) and _close(ub, ua) and _close(yb, ya)


def test_open_loop_record_matches_measure_step():
    r = rig_mod.RigSimulator(freq_hz=1.5, seed=4, phase_rad=1.0)
    fast = loop._open_loop_record(r, 5000, vectorised=False)
    ref = np.empty_like(fast)
    r.reset()
    for k in range(ref.shape[0]):
        ref[k] = r.measure()
        r.step(np.zeros(3))
    assert _close(fast, ref)


def test_other_rigs_use_the_generic_loop():
    class Rig(rig_mod.RigSimulator):
        pass

    rng = np.random.default_rng(5)
    ctrl = _controller(rng, ns=0)
    r = Rig(freq_hz=1.0, seed=2)
    assert not loop._fast_rig(r)
    out = loop.run_feedback(r, ctrl, 200, np.ones(200))
    assert out["y"].shape == (200, len(r.output_names))


def test_ramp_profile_against_its_definition():
    """0 before engagement, linear to 1 over ramp_s, 1 after (hand values; a doubled ramp or a shifted start fails)."""
    t = np.array([0.0, 5.999, 6.0, 6.5, 7.0, 7.5, 8.0, 9.0])
    r = loop.ramp_profile(t, 6.0, 2.0)
    np.testing.assert_allclose(r, [0.0, 0.0, 0.0, 0.25, 0.5, 0.75, 1.0, 1.0], atol=1e-12)
    np.testing.assert_array_equal(loop.ramp_profile(t, 6.0, 0.0), [0, 0, 1, 1, 1, 1, 1, 1])
    np.testing.assert_array_equal(loop.ramp_profile(t, None, 2.0), np.zeros_like(t))


def test_rms_window_never_includes_the_ramp(tmp_path):
    """The campaign's RMS window starts after the ramp; a campaign asking otherwise is refused at load."""
    import shutil
    import tomllib

    from gustcli.errors import CampaignError
    from gustcli.pipeline.campaign import load_campaign

    repo = Path(__file__).resolve().parents[3]
    for reduced in (False, True):
        camp = load_campaign(repo, "tdt2025", reduced=reduced)
        for st in camp.stages.values():
            if st.uses != "tdt2025.simulate":
                continue
            for row in st.foreach or [{}]:
                p = {**st.params, **row}
                assert p["window_start_s"] >= p["engage_s"] + p["ramp_s"], (st.id, row)
    proj = tmp_path / "proj"
    (proj / "pipelines").mkdir(parents=True)
    shutil.copytree(repo / "data", proj / "data")
    text = (repo / "pipelines" / "tdt2025.toml").read_text()
    doc = tomllib.loads(text)
    sid = next(k for k, v in doc["stages"].items() if v["uses"] == "tdt2025.simulate")
    assert "window_start_s" in doc["stages"][sid]["params"]
    old = f"window_start_s = {doc['stages'][sid]['params']['window_start_s']}"
    assert old in text
    (proj / "pipelines" / "tdt2025.toml").write_text(text.replace(old, "window_start_s = 7.0", 1))
    with pytest.raises(CampaignError, match="window_start_s"):
        load_campaign(proj, "tdt2025")


@pytest.mark.parametrize("pre", [0, 37, 4096, 5000])
def test_noise_blocks_are_the_rig_stream_bit_for_bit(pre):
    """_rig_noise takes the rig's noise rows exactly as n calls of RigSimulator._noise() would (same draws in
    the same order, sniffer turbulence included), and leaves the stream where those calls leave it."""
    ref, fast = (rig_mod.RigSimulator(freq_hz=1.0, seed=8) for _ in range(2))
    assert ref._turb["sigma_deg"] > 0  # the turbulence is part of the stream
    for r in (ref, fast):
        for _ in range(pre):
            r._noise()
    n = 9000
    want = np.array([ref._noise() for _ in range(n)])
    got = loop._rig_noise(fast, n)
    assert np.array_equal(got.view(np.int64), want.view(np.int64))
    after_ref = np.array([ref._noise() for _ in range(5000)])
    after_fast = np.array([fast._noise() for _ in range(5000)])
    assert np.array_equal(after_ref.view(np.int64), after_fast.view(np.int64))


def test_gust_columns_match_the_rig_gust():
    """G = [sin pm, cos pm] K against RigSimulator._gust at mid-sample / sample and the vane angle (np.sin each)."""
    r = rig_mod.RigSimulator(freq_hz=2.5, seed=1, phase_rad=2.2)
    r.k = 123
    n = 7000
    G, _ = loop._rig_inputs(r, n)
    t = (123 + np.arange(n)) * r.dt
    vane = r.amp_deg * np.sin(2.0 * np.pi * r.freq_hz * t + r.phase_rad)
    assert _close(G[:, :4], r._gust(t + 0.5 * r.dt), rtol=1e-12)
    assert _close(G[:, 4:8], r._gust(t), rtol=1e-12)
    assert _close(G[:, 8], vane, rtol=1e-12)


def test_outputs_formed_in_the_loop_are_the_full_run_bit_for_bit():
    """run_feedback / run_gla_case with ``outputs`` (what the campaign's runs ask for) give those columns of the
    run forming all outputs, bit for bit, in the order asked; the generic loop selects the same columns."""
    rng = np.random.default_rng(6)
    ctrl = _controller(rng, ns=2)
    n = 1500
    ramp = loop.ramp_profile(1e-3 * np.arange(n), 0.2, 0.3)
    ext = 5.0 * rng.standard_normal((n, 2))
    outs = ("LASER", "SG01", "SNIFFER")
    runs = []
    for o in (None, outs):
        r = rig_mod.RigSimulator(freq_hz=1.0, seed=11, phase_rad=0.4)
        runs.append((loop.run_feedback(r, ctrl, n, ramp, ext, outputs=o), r.z.copy()))
    (a, za), (b, zb) = runs
    cols = [list(r.output_names).index(s) for s in outs]
    assert b["y"].shape == (n, 3) and np.array_equal(b["y"].view(np.int64), a["y"][:, cols].view(np.int64))
    for key in ("u", "cmd"):
        assert np.array_equal(b[key].view(np.int64), a[key].view(np.int64)), key
    assert np.array_equal(zb, za)
    g = loop._run_feedback_generic(rig_mod.RigSimulator(freq_hz=1.0, seed=11, phase_rad=0.4), ctrl, 50, ramp, ext,
                                   outputs=outs)
    assert g["y"].shape == (50, 3) and _close(g["y"], a["y"][:50, cols])
    loop.clear_open_loop_memo()
    r = rig_mod.RigSimulator(freq_hz=1.0, seed=11, phase_rad=0.4)
    full = loop.run_gla_case(r, ctrl, n, 0.2, 0.3)
    part = loop.run_gla_case(r, ctrl, n, 0.2, 0.3, outputs=outs)
    assert np.array_equal(part["y_cl"], full["y_cl"][:, cols]) and np.array_equal(part["y_ol"], full["y_ol"])
    with pytest.raises(ValueError, match="not rig outputs"):
        loop.run_feedback(r, ctrl, 10, ramp, ext, outputs=("SG99",))
    loop.clear_open_loop_memo()
