"""Campaign parsing, fan-out binding and keys."""


import pytest

from gustcli.errors import CampaignError, InputError
from gustcli.pipeline.cache import canonical_json, compute_key
from gustcli.pipeline.campaign import load_campaign
from gustcli.pipeline.graph import build_graph


def test_demo_graph_binds_rows_and_gathers(project):
    insts = {i.id: i for i in build_graph(load_campaign(project, "demo"))}
    assert insts["filter[freq_hz=1.0]"].inputs["signal"] == ("one", "source[freq_hz=1.0]", "signal")
    kind, ids, out = insts["evaluate"].inputs["runs"]
    assert kind == "all" and ids == ["filter[freq_hz=0.5]", "filter[freq_hz=1.0]", "filter[freq_hz=4.0]"]


def test_reduced_overrides_apply(project):
    full = {i.id: i for i in build_graph(load_campaign(project, "demo"))}
    red = {i.id: i for i in build_graph(load_campaign(project, "demo", reduced=True))}
    assert full["source[freq_hz=1.0]"].params["n_samples"] == 4000
    assert red["source[freq_hz=1.0]"].params["n_samples"] == 1000


def test_unmatched_fanout_needs_gather(project):
    toml = project / "pipelines" / "demo.toml"
    toml.write_text(toml.read_text().replace('inputs = { runs = "filter.filtered[*]" }',
                                             'inputs = { runs = "filter.filtered" }'))
    with pytest.raises(CampaignError, match=r"\[\*\]"):
        build_graph(load_campaign(project, "demo"))


def test_key_depends_on_every_component():
    base = compute_key("s", {"a": 1}, {"x": "h"}, "c")
    assert base == compute_key("s", {"a": 1}, {"x": "h"}, "c")
    assert len({base, compute_key("s2", {"a": 1}, {"x": "h"}, "c"), compute_key("s", {"a": 2}, {"x": "h"}, "c"),
                compute_key("s", {"a": 1}, {"x": "h2"}, "c"), compute_key("s", {"a": 1}, {"x": "h"}, "c2")}) == 5
    assert canonical_json({"b": 1, "a": [1.5, "é"]}) == '{"a":[1.5,"é"],"b":1}'


def test_unknown_campaign_lists_known(project):
    with pytest.raises(InputError, match="known campaigns: demo"):
        load_campaign(project, "missing")
