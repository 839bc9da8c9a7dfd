"""HTML rendering: sections, escaping, self-containment, table layout, index page."""

from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

import gustcli.report.render as R
from gustcli.report import figures as F
from gustcli.report.model import (
    HeadlineRow, IndexEntry, InputFile, MethodStage, Note, Provenance, ReportModel, ReportTable,
    StageRecord, pair,
)

__all__: list[str] = []

EVIL = "<script>alert(1)</script>"
ESC = "&lt;script&gt;alert(1)&lt;/script&gt;"


class Collect(HTMLParser):
    """All start tags with their attributes, plus ids."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.tags = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    handle_startendtag = handle_starttag


def parse(html: bytes):
    p = Collect()
    p.feed(html.decode("utf-8"))
    return p.tags


@pytest.fixture(scope="module")
def figs():
    f = np.logspace(0, 1, 20)
    a = F.bode_magnitude(f, {"G": 1 / (1 + 1j * f)}, number=1, caption="Bode.", paper_ref="Fig. 9")
    b = F.bode_magnitude(f, {"G": 1 / (1 + 1j * f)}, number=2, caption="Same plot again.")
    return [a, b]


def model(figs, title="Demo campaign", origin="surrogate", **kw):
    tbl = ReportTable(
        number=1, caption="RMS reduction.", paper_ref="Table 6",
        columns=["controller", "freq_hz", "sg01", "laser"], paired=["sg01", "laser"],
        column_groups=[{"label": "RMS reduction [%]", "columns": ["sg01", "laser"]}],
        units={"freq_hz": "Hz"}, tolerance=0.05,
        rows=[["LQG", 0.5, pair(71.0, 69.2), pair(60.0, 50.0)], ["H∞", 1.0, pair(65, 66.1), None]],
    )
    args = dict(
        campaign="demo", title=title, paper="Doe 2025", data_origin=origin, summary="One.\n\nTwo.",
        headline=[HeadlineRow("SG01", 71.0, 69.2, "%", 0.05, "rel", "Table 6"),
                  HeadlineRow("f1", 4.1, 4.5, "Hz", 0.1, "abs", "Table 2")],
        tables=[tbl], figures=figs,
        notes=[Note("Why", "Because.", ["Table 1"])],
        methods=[MethodStage("acquire", "demo.acquire", "Rig (eqs. 1-2)", {"seed": 1}, {}, [{"f": 0.5}])],
        provenance=Provenance("0.1.0", "abc123", "2026-12-14T00:00:00Z", [InputFile("data/a.csv", "0" * 64)],
                              [StageRecord("acquire[f=0.5]", "demo.acquire", "1234567890abcdef" * 4,
                                           {"f": 0.5}, 0.5, "2026-12-14T00:00:00Z", "host1")]),
        metrics_links={"metrics": "metrics.parquet"},
    )
    args.update(kw)
    return ReportModel(**args)


def test_sections_in_order_and_banner(figs):
    html = R.render_report(model(figs))
    text = html.decode("utf-8")
    assert text.startswith("<!DOCTYPE html>") and '<meta charset="utf-8">' in text
    pos = [text.index(f'id="{s}"') for s in
           ("data-origin", "headline", "tables", "figures", "notes", "methods", "provenance")]
    assert pos == sorted(pos)
    assert "Surrogate rig" in text and "not from tunnel measurements" in text
    assert "banner-surrogate" in text
    m = R.render_report(model(figs, origin="measured")).decode()
    assert "Measured data" in m and "Surrogate rig" not in m
    # headline: difference, tolerance and verdicts
    assert "−1.8 pp" in text and "±5 % (rel)" in text and "±0.1 Hz (abs)" in text
    assert ">matches<" in text and ">differs<" in text
    # figures numbered, with paper ref and accessible name
    assert "Figure 1.</span> Bode." in text and "cf. paper Fig. 9" in text
    assert f'aria-label="{figs[0].alt}"' in text and f"<title>{figs[0].alt}</title>" in text
    # provenance: short key, hashes, params
    assert "1234567890ab<" in text and "0" * 64 in text and "host1" in text and "abc123" in text
    assert R.render_report(model(figs)) == html  # deterministic


def test_table_layout(figs):
    tags = parse(R.render_report(model(figs)))
    ths = [(a.get("class"), a.get("colspan"), a.get("rowspan")) for t, a in tags if t == "th"]
    # group spans the 2 paired columns = 4 cells; ungrouped columns span all 3 header rows
    assert ("group", "4", None) in ths
    assert ("col", None, "3") in ths
    assert ths.count(("col", "2", None)) == 2
    text = R.render_report(model(figs)).decode()
    assert text.count(">published<") == 2 and text.count(">reproduced<") == 2
    assert "num rep differs" in text  # 50 vs 60 outside 5 %
    assert 'colspan="2">—<' in text  # a missing pair cell spans both sub-columns
    assert ">71.0<" in text and ">69.2<" in text and ">65.0<" in text  # shared decimals


def test_user_strings_are_escaped(figs):
    f = np.logspace(0, 1, 10)
    evil_fig = F.bode_magnitude(f, {EVIL: np.ones(10)}, number=3, caption=EVIL, alt=EVIL, title=EVIL)
    tbl = ReportTable(number=2, caption=EVIL, columns=[EVIL, "v"], rows=[[EVIL, 1.0]],
                      column_groups=[{"label": EVIL, "columns": ["v"]}], units={"v": EVIL}, note=EVIL)
    m = model(figs + [evil_fig], title=EVIL, paper=EVIL, summary=EVIL,
              headline=[HeadlineRow(EVIL, 1.0, 1.0, EVIL, 0.1, "abs", EVIL)], tables=[tbl],
              notes=[Note(EVIL, EVIL, [EVIL])],
              methods=[MethodStage(EVIL, EVIL, EVIL, {EVIL: EVIL}, {EVIL: EVIL}, [{EVIL: EVIL}])],
              metrics_links={EVIL: "javascript:alert(1)", "ok": "metrics.csv"})
    html = R.render_report(m)
    text = html.decode()
    assert "<script" not in text.lower()
    assert "javascript:" not in text.lower().replace("javascript:alert(1)</code>", "")
    assert text.count(ESC) >= 10
    tags = parse(html)
    assert not [t for t, _ in tags if t in ("script", "iframe", "object", "embed", "link")]
    for t, attrs in tags:
        assert not [k for k in attrs if k.lower().startswith("on")], (t, attrs)
        href = attrs.get("href") or ""
        assert not href.lower().startswith("javascript"), href
    idx = R.render_index([IndexEntry(EVIL, EVIL, "javascript:alert(1)", "surrogate",
                                     [HeadlineRow(EVIL, 1.0, 2.0)], EVIL, [EVIL])])
    assert "<script" not in idx.decode().lower() and ESC in idx.decode()
    assert not [a for t, a in parse(idx) if t == "a"]  # unsafe href is not made a link


def test_self_contained_no_network(figs):
    html = R.render_report(model(figs))
    text = html.decode()
    assert "Content-Security-Policy" in text and "default-src 'none'" in text
    assert "@import" not in text and "<link" not in text
    for t, attrs in parse(html):
        assert "src" not in attrs, (t, attrs)
        for k in ("href", "xlink:href"):
            v = attrs.get(k, "")
            assert not v.startswith(("http:", "https:", "//")), (t, attrs)
    # ids are unique although both figures are the same plot
    ids = [a["id"] for t, a in parse(html) if "id" in a]
    assert len(ids) == len(set(ids))
    assert len(html) < 5 * 1024 * 1024


def test_figure_svg_is_sanitised_at_render(figs):
    bad = figs[0].__class__(number=9, caption="x", paper_ref="", alt="x",
                            svg='<svg xmlns="http://www.w3.org/2000/svg" onload="alert(1)"><script>x</script></svg>')
    text = R.render_report(model([bad])).decode()
    assert "onload" not in text and "<script" not in text


def test_index_page():
    rows = [HeadlineRow(f"q{i}", 1.0, 1.0 + i, "", 0.5, "abs") for i in range(6)]
    entries = [
        IndexEntry("a", "Campaign A", "a/index.html", "surrogate", rows, "2026-12-14T10:00:00Z",
                   ["headline/q1: 1 → 2"]),
        IndexEntry("b", "Campaign B", "b/index.html", "measured", [], "2026-12-13T10:00:00Z", []),
        IndexEntry("c", "Campaign C", "c/index.html", "surrogate", [], "", [], first_build=True),
    ]
    text = R.render_index(entries, generated_at="2026-12-14T11:00:00Z").decode()
    assert 'href="a/index.html"' in text and "Campaign B" in text
    assert "headline/q1: 1 → 2" in text and "unchanged" in text and "first build" in text
    assert "and 2 more" in text and "1 / 6 match" in text and "5 differ" in text and "1 change<" in text
    assert "Measured data" in text and "2026-12-14T10:00:00Z" in text
    assert "No campaign" in R.render_index([]).decode()


def test_format_number_and_href():
    fn = R.format_number
    assert fn(None) == "—" and fn(float("nan")) == "—" and fn(3) == "3" and fn("x") == "x"
    assert fn(-1.5) == "−1.5" and fn(2.0, signed=True) == "+2" and fn(1.23456e-6) == "1.235e−06"
    assert R.auto_spec([71.0, 69.2]) == ".1f" and R.auto_spec(["a", 1]) is None
    assert R.safe_href("metrics.csv") == "metrics.csv" and R.safe_href("https://x/y")
    assert R.safe_href("javascript:alert(1)") is None and R.safe_href("data:text/html,x") is None


def test_templates_are_packaged():
    tdir = Path(R.__file__).parent / "templates"
    names = sorted(p.name for p in tdir.iterdir() if not p.name.startswith("."))
    assert {"base.html", "report.html", "index.html", "report.css"} <= set(names)
    # the pyproject package-data globs are report/templates/*.html and *.css
    assert all(n.endswith((".html", ".css")) for n in names), names
