"""Multi-parameter constraints and the expected-value text of declared ranges (gustcli.stages.params)."""

import pytest

from gustcli.errors import CampaignError
from gustcli.pipeline.campaign import load_campaign
from gustcli.stages.params import Constraint, Param
from tests.conftest import REPO

WINDOW = Constraint("start >= engage + ramp", ("start", "engage", "ramp"),
                    lambda p: p["start"] >= p["engage"] + p["ramp"])


def test_constraint_holds_fails_or_is_skipped():
    assert WINDOW.problem({"start": 8.0, "engage": 6.0, "ramp": 2.0}) is None        # equality holds
    assert WINDOW.problem({"start": 7.5, "engage": 6.0, "ramp": 2.0}) == (
        "expected start >= engage + ramp, got start = 7.5, engage = 6.0, ramp = 2.0")
    assert WINDOW.problem({"start": 7.5, "engage": 6.0}) is None                      # a key absent: skipped


@pytest.mark.parametrize("rng,text", [((0, 1), "a number in [0, 1] [s]"), ((0, None), "a number >= 0 [s]"),
                                      ((None, 1), "a number <= 1 [s]"), ((None, None), "a number [s]")])
def test_expected_text_of_a_range(rng, text):
    assert Param("x", "float", 1.0, unit="s", range=rng).expected() == text


def _tdt(tmp_path, window_start):
    root = tmp_path / "proj"
    (root / "pipelines").mkdir(parents=True)
    (root / "data").mkdir()  # the campaign reads no data file (surrogate rig)
    text = (REPO / "pipelines" / "tdt2025.toml").read_text()
    old = "engage_s = 6.0, ramp_s = 2.0, window_start_s = 12.0"
    assert old in text
    (root / "pipelines" / "tdt2025.toml").write_text(
        text.replace(old, f"engage_s = 6.0, ramp_s = 2.0, window_start_s = {window_start}", 1))
    return root


def test_campaign_window_before_the_end_of_the_ramp_is_refused_at_load(tmp_path):
    """tdt2025.simulate: the RMS window must start after engagement + ramp (6 + 2 s); 8 s loads, 7.9 s does not."""
    c = load_campaign(_tdt(tmp_path / "ok", 8.0), "tdt2025")
    assert c.stages["sim_boeing"].params["window_start_s"] == 8.0
    with pytest.raises(CampaignError, match=r"stages\.sim_boeing\.params\.window_start_s: expected window_start_s "
                                            r">= engage_s \+ ramp_s .*got window_start_s = 7\.9, engage_s = 6\.0"):
        load_campaign(_tdt(tmp_path / "bad", 7.9), "tdt2025")
