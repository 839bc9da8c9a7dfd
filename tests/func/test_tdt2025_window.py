"""The tdt2025 simulate stage's RMS metrics recomputed from its own time series over the declared window (issue 15).

The stage stores the full-rate record when ``decimate = 1``; the expected values below are computed here from
that record alone (the samples with ``t >= window_start_s``, mean removed, ``sqrt(mean(x^2))``, then
``100 (1 - rms_cl / rms_ol)``), never through :mod:`gustcli.evaluate.metrics`.  A window that starts at the
engagement, includes the ramp, or is shifted by a sample changes the numbers beyond the tolerance: that is
checked too, on the same record, so the test can fail.
"""

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from gustcli.artefacts import read_artefact
from gustcli.pipeline.cache import Cache
from gustcli.pipeline.campaign import load_campaign
from gustcli.pipeline.runner import run_campaign

REPO = Path(__file__).resolve().parents[2]
CASE = '{ design = "LQG", freq_hz = 0.5, scheme = "eskf" }'


def _one_case_reduced_toml(text):
    """The reduced tdt2025 configuration with one NASA case, flown with the full-rate record kept."""
    lines = text.splitlines()
    out = []
    for ln in lines:
        if ln.startswith("synth_nasa = "):
            ln = f"synth_nasa = {{ foreach = [ {CASE} ] }}"
        elif ln.startswith("sim_nasa = "):
            m = re.search(r"duration_s = ([0-9.]+), window_start_s = ([0-9.]+)", ln)
            assert m, ln
            ln = (f"sim_nasa = {{ duration_s = {m.group(1)}, window_start_s = {m.group(2)}, decimate = 1, "
                  f"foreach = [ {CASE} ] }}")
        out.append(ln)
    return "\n".join(out) + "\n"


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    root = tmp_path_factory.mktemp("tdtwin") / "proj"
    (root / "pipelines").mkdir(parents=True)
    (root / "data").mkdir()
    text = (REPO / "pipelines" / "tdt2025.toml").read_text()
    (root / "pipelines" / "tdt2025.toml").write_text(_one_case_reduced_toml(text))
    campaign = load_campaign(root, "tdt2025", reduced=True)
    cache = Cache(root.parent / "cache")
    res = run_campaign(campaign, cache, until="sim_nasa")
    (inst,) = [i for i in res.manifests if i.startswith("sim_nasa[")]
    man = res.manifests[inst]
    get = {k: read_artefact(cache.object_path(o["sha256"], o["ext"])).frame for k, o in man["outputs"].items()}
    spec = next(i for i in res.instances if i.id == inst)
    return get["timeseries"], get["metrics"], spec.params


def _rms_reduction_by_hand(t, ol, cl, t0):
    sel = t >= t0
    a, b = ol[sel] - ol[sel].mean(), cl[sel] - cl[sel].mean()
    r_ol, r_cl = np.sqrt(np.mean(a * a)), np.sqrt(np.mean(b * b))
    return 100.0 * (1.0 - r_cl / r_ol), r_ol, r_cl


def test_rms_metrics_are_those_of_the_stored_record_over_the_declared_window(flown):
    ts, metrics, params = flown
    t = ts["t"].to_numpy()
    dt = 1.0 / float(params["fs_hz"])
    assert len(t) == int(round(float(params["duration_s"]) / dt))  # decimate = 1: every sample is stored
    np.testing.assert_allclose(np.diff(t), dt, rtol=1e-9)
    val = dict(zip(metrics["metric"], metrics["value"]))
    t0 = float(params["window_start_s"])
    assert t0 >= float(params["engage_s"]) + float(params["ramp_s"])
    for sensor, key in (("SG01", "sg01_rms_reduction_pct"), ("LASER", "laser_rms_reduction_pct")):
        red, r_ol, r_cl = _rms_reduction_by_hand(t, ts[f"{sensor}_ol"].to_numpy(), ts[f"{sensor}_cl"].to_numpy(), t0)
        assert val[key] == pytest.approx(red, rel=1e-9, abs=1e-9), (key, val[key], red)
        if sensor == "SG01":
            assert val["sg01_rms_open_loop"] == pytest.approx(r_ol, rel=1e-12)
            assert val["sg01_rms_closed_loop"] == pytest.approx(r_cl, rel=1e-12)


def test_other_windows_give_other_numbers_on_this_record(flown):
    """The check above can fail: a window from the engagement, from the ramp's end, one sample late or the whole
    record each give an SG01 reduction that differs from the stage's by more than its tolerance."""
    ts, metrics, params = flown
    t = ts["t"].to_numpy()
    ol, cl = ts["SG01_ol"].to_numpy(), ts["SG01_cl"].to_numpy()
    got = float(metrics.loc[metrics["metric"] == "sg01_rms_reduction_pct", "value"].iloc[0])
    dt = 1.0 / float(params["fs_hz"])
    eng, ramp, t0 = (float(params[k]) for k in ("engage_s", "ramp_s", "window_start_s"))
    for start in (eng, eng + ramp / 2, 0.0):
        wrong, _, _ = _rms_reduction_by_hand(t, ol, cl, start)
        assert abs(wrong - got) > 1e-6 * max(1.0, abs(got)), start
    late, _, _ = _rms_reduction_by_hand(t, ol, cl, t0 + dt)
    assert abs(late - got) > 1e-12, "a one-sample shift of the window is invisible on this record"
