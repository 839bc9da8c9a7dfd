"""``OUT/index.html`` is re-rendered only when a build record it lists (or the rendering code) changed."""

import json

import pytest

from gustcli.pipeline import publish
from gustcli.report import render


def _build(out, name, reproduced):
    d = out / name
    d.mkdir(parents=True, exist_ok=True)
    (d / "build.json").write_text(json.dumps({
        "campaign": name, "title": f"{name} title", "report_key": "k" * 64, "built_at": "2026-12-15T10:00:00+00:00",
        "headline": [{"quantity": "q", "published": 1.0, "reproduced": reproduced, "unit": "%"}],
        "changed": [], "first_build": True}))


@pytest.fixture
def counted(monkeypatch):
    calls = []
    real = render.render_index

    def wrapper(*a, **k):
        calls.append(1)
        return real(*a, **k)
    monkeypatch.setattr(render, "render_index", wrapper)
    return calls


def test_unchanged_index_is_not_rendered_again(tmp_path, counted):
    out = tmp_path / "reports"
    _build(out, "alpha", 1.5)
    assert publish.write_index(out) == []
    page = out / "index.html"
    first, st = page.read_bytes(), page.stat()
    assert len(counted) == 1 and b"alpha title" in first
    assert publish.write_index(out) == []
    assert len(counted) == 1 and page.read_bytes() == first and page.stat().st_mtime_ns == st.st_mtime_ns
    # a changed record, a new campaign, a removed one: rendered again, and the page shows it
    _build(out, "alpha", 2.5)
    publish.write_index(out)
    assert len(counted) == 2 and b"2.5" in page.read_bytes()
    _build(out, "beta", 3.0)
    publish.write_index(out)
    assert len(counted) == 3 and b"beta title" in page.read_bytes()
    (out / "beta" / "build.json").unlink()
    publish.write_index(out)
    assert len(counted) == 4 and b"beta title" not in page.read_bytes()
    # a page edited by hand (marker gone) is rendered again
    page.write_bytes(page.read_bytes()[:-10])
    publish.write_index(out)
    assert len(counted) == 5 and page.read_bytes().endswith(b" -->\n")


def test_malformed_record_still_warns_when_nothing_changed(tmp_path, counted):
    out = tmp_path / "reports"
    _build(out, "alpha", 1.5)
    (out / "bad").mkdir()
    (out / "bad" / "build.json").write_text("{")
    assert len(publish.write_index(out)) == 1
    assert len(publish.write_index(out)) == 1 and len(counted) == 1


def test_rendering_code_enters_the_marker(tmp_path, monkeypatch):
    builds = [("alpha", b"{}")]
    a = publish._index_marker(builds)
    from gustcli.pipeline import closure

    real = closure.closure_hash
    monkeypatch.setattr(closure, "closure_hash", lambda files, *a: real(files, *a) + "edited")
    assert publish._index_marker(builds) != a
