"""The saccon campaign end to end on its [reduced] configuration (issue 7)."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from gustcli.artefacts import read_artefact
from gustcli.pipeline.cache import Cache
from gustcli.pipeline.campaign import load_campaign
from gustcli.pipeline.runner import run_campaign

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def saccon_project(tmp_path, monkeypatch):
    root = tmp_path / "proj"
    (root / "pipelines").mkdir(parents=True)
    (root / "data").mkdir()
    shutil.copy(REPO / "pipelines" / "saccon.toml", root / "pipelines" / "saccon.toml")
    return root


def _read(cache, man, name):
    o = man["outputs"][name]
    return read_artefact(cache.object_path(o["sha256"], o["ext"]))


def test_reduced_campaign_runs_and_reports(saccon_project, tmp_path):
    cache = Cache(tmp_path / "c")
    camp = load_campaign(saccon_project, "saccon", reduced=True)
    res = run_campaign(camp, cache)
    assert len(res.ran) == 10  # acquire, 2 identify (4 fan-out), synthesize, simulate, evaluate, report
    rep = res.manifests["report"]
    metrics = _read(cache, rep, "metrics").frame
    headline = json.loads(_read(cache, rep, "headline").data)
    html = _read(cache, rep, "html").data.decode("utf-8")
    names = set(metrics["metric"])
    for n in ("cl_rms_uncontrolled", "cl_rms_controlled", "cl_rms_predicted", "rms_reduction_factor", "sindy_coef"):
        assert n in names
    assert headline["failed_checks"] == []  # controller proper and stable

    def val(case, metric):
        return float(metrics[(metrics["case"] == case) & (metrics["metric"] == metric)]["value"].iloc[0])

    # on-design case: the method attenuates the roll moment (paper: more than 4 times, sec. 5.1)
    assert val("alpha=10 periodic 1 Hz", "rms_reduction_factor") > 2.0
    # uncontrolled 1 Hz levels are rig inputs (published 0.0047 / 0.0066 / 0.0122, sec. 5.1) plus sensor noise
    for a, ref in ((5, 0.0047), (10, 0.0066), (15, 0.0122)):
        assert abs(val(f"alpha={a} periodic 1 Hz", "cl_rms_uncontrolled") - ref) < 0.05 * ref
    # SINDy eq. 9 at 10 deg recovered (sec. 4.1), 5 %
    assert np.isclose(val("alpha=10 phidot", "sindy_coef"), -0.0208, rtol=0.05)
    # every planted low-voltage PRBS run is flagged (sec. 4.2)
    fam = _read(cache, res.manifests["identify_plant[alpha_deg=10.0]"], "family").frame
    assert set(fam.loc[fam["low_voltage"], "run"]) <= set(fam.loc[fam["outlier"], "run"])
    assert "Fig. 7b" in html and "eq. 9" in html
    # determinism: a forced re-run of the rig on a fresh cache gives bit-identical artefacts
    cache2 = Cache(tmp_path / "c2")
    res2 = run_campaign(load_campaign(saccon_project, "saccon", reduced=True), cache2, until="acquire")
    assert res2.manifests["acquire"]["outputs"] == res.manifests["acquire"]["outputs"]
