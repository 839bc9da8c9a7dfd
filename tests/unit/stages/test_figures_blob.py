"""Figures rendered by one stage and placed by another (gustcli.stages.reporting.figures_blob / load_figures)."""

import json

import pytest

from gustcli.artefacts import Blob
from gustcli.errors import ArtefactError, InputError
from gustcli.report.model import Figure
from gustcli.stages.reporting import figures_blob, load_figures, numbered

__all__: list[str] = []

FIGS = [Figure(number=0, caption="Caption <b> é", paper_ref="Fig. 7", alt="alt text",
               svg='<svg xmlns="http://www.w3.org/2000/svg"><path d="M0 0"/></svg>'),
        Figure(number=4, caption="second", paper_ref="", alt="", svg="<svg/>")]


def test_round_trip_keeps_every_field_and_the_order():
    blob = figures_blob(FIGS)
    assert blob.ext == "json"
    assert load_figures(blob) == FIGS
    assert load_figures(figures_blob([])) == []


def test_null_number_loads_as_zero_and_numbered_renumbers_in_order():
    rows = json.loads(figures_blob(FIGS).data)
    rows[1]["number"] = None
    figs = load_figures(Blob(json.dumps(rows).encode(), "json"))
    assert [f.number for f in figs] == [0, 0]
    out = numbered(figs, start=3)
    assert [f.number for f in out] == [3, 4]
    assert [f.svg for f in out] == [f.svg for f in FIGS]
    assert [f.number for f in figs] == [0, 0]  # the inputs are not changed


def _blob(obj):
    return Blob(obj if isinstance(obj, bytes) else json.dumps(obj).encode(), "json")


GOOD = {"number": 1, "caption": "c", "paper_ref": "", "alt": "", "svg": "<svg/>"}


@pytest.mark.parametrize("data, words", [
    (b"\xff\xfe", "not UTF-8 JSON"),
    (b"[{", "not UTF-8 JSON"),
    ({"figures": []}, "holds a dict"),
    ([GOOD, "svg"], "figure 1 is not an object"),
    ([{k: v for k, v in GOOD.items() if k != "alt"}], "exactly the keys"),
    ([dict(GOOD, extra=1)], "exactly the keys"),
    ([dict(GOOD, number="1")], "number is '1'"),
    ([dict(GOOD, number=True)], "number is True"),
    ([dict(GOOD, number=-1)], "number is -1"),
    ([dict(GOOD, svg=None)], "svg not a string"),
    ([dict(GOOD, caption=["x"])], "caption not a string"),
], ids=["bytes", "truncated", "object", "item", "missing-key", "extra-key", "number-str", "number-bool",
        "number-negative", "svg-null", "caption-list"])
def test_bad_blob_is_an_artefact_error_with_exit_code_2(data, words):
    with pytest.raises(ArtefactError) as exc:
        load_figures(_blob(data), where="inputs.figures[2]")
    msg = str(exc.value)
    assert words in msg and msg.startswith("inputs.figures[2]: ") and "\n" not in msg
    assert isinstance(exc.value, InputError) and exc.value.exit_code == 2


def test_not_a_blob_is_an_artefact_error():
    with pytest.raises(ArtefactError, match="expected a JSON blob of figures, got dict"):
        load_figures({"data": "[]"})


def test_report_adapters_load_the_gathered_figures_and_refuse_a_bad_blob():
    from gustcli.campaigns.tdt2025.stages import _rendered_figures
    from gustcli.stages.base import Gathered

    good = Gathered({"group": "nasa"}, "figures[group=nasa]", figures_blob(FIGS))
    assert _rendered_figures({"figures": [good]}) == {"nasa": FIGS}
    bad = Gathered({"group": "boeing"}, "figures[group=boeing]", Blob(b'{"svg": "<svg/>"}', "json"))
    with pytest.raises(ArtefactError, match=r"^inputs\.figures\[1\]: figures blob holds a dict"):
        _rendered_figures({"figures": [good, bad]})
