"""End-to-end reduced crosswind campaign (issue 6): acquire -> ... -> report on the surrogate rig."""

import json

import numpy as np
import pytest

from gustcli.pipeline.cache import Cache
from gustcli.pipeline.campaign import load_campaign
from gustcli.pipeline.runner import run_campaign

REPO_ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def reduced_run(tmp_path_factory):
    cache = Cache(tmp_path_factory.mktemp("cw") / "cache")
    camp = load_campaign(REPO_ROOT, "crosswind", reduced=True)
    res = run_campaign(camp, cache)
    return camp, cache, res


def _load(cache, manifest, name):
    from gustcli.artefacts import read_artefact

    out = manifest["outputs"][name]
    return read_artefact(cache.object_path(out["sha256"], out["ext"]))


def test_reduced_campaign_report_and_metrics(reduced_run):
    camp, cache, res = reduced_run
    assert "report" in res.ran or "report" in res.reused
    man = res.manifests["report"]
    metrics = _load(cache, man, "metrics").frame
    names = set(metrics["metric"])
    for m in ("bandwidth_y1_hz", "bandwidth_y2_hz", "drag_reduction_pct", "net_power_savings_pct",
              "robust_stability_max_wt_t"):
        assert m in names
    val = {(c, k): v for c, k, v in zip(metrics["case"], metrics["metric"], metrics["value"])}
    # robust stability over every identified model (sec. 5.1): all closed loops stable, ||W_T T|| < 1
    assert val[("model set", "robust_stability_ok")] == 1.0
    assert val[("nominal", "robust_stability_max_wt_t")] < 1.0
    # the proved discrete closed-loop norm equals γ (bisection rtol 1e-3, 5x slack)
    assert abs(val[("nominal", "hinf_closed_loop_norm")] / val[("nominal", "hinf_gamma")] - 1) < 5e-3
    # w_o ≥ l_o on the bound's grid (eq. 27); l_o at DC below 1 (Fig. 8c; near 40 Hz the identified
    # models may exceed it, see the report notes)
    assert val[("model set", "w_o_min_ratio_to_l_o")] >= 1.0 - 1e-9
    assert val[("model set", "l_o_dc")] < 1.0
    # AFC reduces drag and saves net power; the gust peaks go down (Fig. 12b,d,f)
    assert val[("gust", "drag_reduction_pct")] > 0 and val[("gust", "net_power_savings_pct")] > 0
    for k in ("lateral_deviation", "lateral_acceleration", "yaw_rate"):
        assert val[("gust", f"peak_{k}_reduction_pct")] > 0
    head = json.loads(_load(cache, man, "headline").data)
    assert head["failed_checks"] == []
    assert {r["quantity"] for r in head["rows"]} >= {"Drag reduction, closed loop through the gust"}
    html = _load(cache, man, "html").data.decode()
    for ref in ("Fig. 8a", "Fig. 8c", "Fig. 10a", "Fig. 11", "Fig. 12"):
        assert ref in html
    assert np.isfinite(metrics["value"]).all()


def test_reduced_campaign_rerun_is_noop(reduced_run):
    camp, cache, res = reduced_run
    again = run_campaign(camp, cache)
    # identify hashes the ident package: only it (and nothing downstream with unchanged outputs) may rerun
    assert "acquire[Re=400000.0]" in again.reused
    assert "report" in again.reused or "report" in again.ran
