"""Full (not reduced) campaign runs — slow: deselected by default, run with `pytest -m slow`.

CI runs every campaign on its [reduced] configuration instead (tests/func/test_<campaign>.py and the
browser test); these check that the full configuration the README's main command builds completes and
that every published headline number gets a reproduced one.
"""

import json
from pathlib import Path

import pytest

from gustcli.artefacts import read_artefact
from gustcli.pipeline.cache import Cache
from gustcli.pipeline.campaign import load_campaign
from gustcli.pipeline.runner import run_campaign

REPO = Path(__file__).resolve().parents[2]
CAMPAIGNS = sorted(p.stem for p in (REPO / "pipelines").glob("*.toml") if p.stem != "demo")


@pytest.mark.slow
@pytest.mark.parametrize("name", CAMPAIGNS)
def test_full_campaign(name, tmp_path):
    camp = load_campaign(REPO, name)
    cache = Cache(tmp_path / "cache")
    res = run_campaign(camp, cache)
    assert len(res.ran) == len(res.instances)
    rep = next(m for i, m in res.manifests.items() if i == "report")
    o = rep["outputs"]["headline"]
    head = json.loads(read_artefact(cache.object_path(o["sha256"], o["ext"])).data)
    assert head["rows"], "empty headline"
    missing = [r["quantity"] for r in head["rows"] if r["published"] is not None and r["reproduced"] is None]
    assert not missing, f"published values without a reproduced one: {missing}"
    assert head["failed_checks"] == []
    metrics = read_artefact(cache.object_path(rep["outputs"]["metrics"]["sha256"], "parquet")).frame
    assert metrics["value"].notna().all()
