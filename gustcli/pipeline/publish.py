"""Publish a campaign's report outputs into the reports directory.

``OUT/NAME/index.html``, ``metrics.parquet``, ``metrics.csv``, ``headline.json``
and ``build.json`` (when it was built, from which cache key, what changed since
the previous build), then ``OUT/index.html`` over every built campaign.  Files
are copied only when their bytes change, so a no-op ``gustcli report`` writes
nothing but the index and never imports the numerical stack.
"""

import json
from datetime import datetime, timezone
from pathlib import Path

from ..artefacts import atomic_write_bytes, sha256_file
from ..errors import GustError, InputError

__all__ = ["publish_report", "write_index", "load_metrics", "diff_against"]


def _report_instance(campaign, result):
    from ..stages.registry import STAGES

    ids = [i.id for i in result.instances if set(STAGES[i.uses].outputs) >= {"html", "metrics", "headline"}]
    if not ids:
        raise InputError("campaign has no report stage (one whose outputs are html, metrics, headline)",
                         path=campaign.path, where="stages")
    return ids[-1]


def _copy(cache, out, man, name, dest):
    o = man["outputs"][name]
    src = cache.object_path(o["sha256"], o["ext"])
    if dest.is_file() and dest.stat().st_size == o["bytes"] and sha256_file(dest) == o["sha256"]:
        return False
    atomic_write_bytes(dest, src.read_bytes())
    return True


def publish_report(campaign, cache, result, out):
    """Copy the report outputs of a finished run to ``out/NAME``.

    Returns
    -------
    path : Path
        The report page.
    headline : list of dict
    failed_checks : list of str
        Checks the report stage marked as failed (e.g. a model of the set destabilised), for ``--strict``.
    """
    man = result.manifests[_report_instance(campaign, result)]
    d = Path(out) / campaign.name
    d.mkdir(parents=True, exist_ok=True)
    page = d / "index.html"
    _copy(cache, out, man, "html", page)
    if _copy(cache, out, man, "metrics", d / "metrics.parquet") or not (d / "metrics.csv").is_file():
        df = load_metrics(d / "metrics.parquet")
        atomic_write_bytes(d / "metrics.csv", df.to_csv(index=False).encode("utf-8"))
    hsrc = cache.object_path(man["outputs"]["headline"]["sha256"], "json")
    hdoc = json.loads(hsrc.read_text("utf-8"))
    headline, failed = (hdoc, []) if isinstance(hdoc, list) else (hdoc["rows"], hdoc.get("failed_checks", []))
    build_p = d / "build.json"
    prev = json.loads(build_p.read_text("utf-8")) if build_p.is_file() else None
    if prev is None or prev.get("report_key") != man["key"]:
        changed = []
        first = prev is None
        if prev is not None:
            old = {r["quantity"]: r.get("reproduced") for r in prev.get("headline", [])}
            for r in headline:
                if r["quantity"] not in old:
                    changed.append(f"{r['quantity']}: new")
                elif old[r["quantity"]] != r.get("reproduced"):
                    changed.append(f"{r['quantity']}: {old[r['quantity']]} -> {r.get('reproduced')}")
        build = {"campaign": campaign.name, "title": campaign.title,
                 "data_origin": campaign.meta.get("data_origin", "surrogate"), "report_key": man["key"],
                 "built_at": datetime.now(timezone.utc).isoformat(timespec="seconds"), "headline": headline,
                 "changed": changed, "first_build": first, "reduced": campaign.reduced}
        atomic_write_bytes(build_p, json.dumps(build, indent=1).encode("utf-8"))
        atomic_write_bytes(d / "headline.json", json.dumps(headline, indent=1).encode("utf-8"))
    return page, headline, failed


def write_index(out):
    """Render ``out/index.html`` from every ``out/*/build.json``."""
    from ..report.model import HeadlineRow, IndexEntry
    from ..report.render import render_index

    entries = []
    for b in sorted(Path(out).glob("*/build.json")):
        try:
            build = json.loads(b.read_text("utf-8"))
        except (OSError, ValueError):
            continue
        rows = []
        for r in build.get("headline", []):
            rows.append(HeadlineRow(quantity=r["quantity"], published=r.get("published"),
                                    reproduced=r.get("reproduced"), unit=r.get("unit", ""),
                                    tolerance=r.get("tolerance"), tolerance_kind=r.get("tolerance_kind") or "rel",
                                    source=r.get("source", "")))
        entries.append(IndexEntry(campaign=build["campaign"], title=build.get("title", ""),
                                  href=f"{b.parent.name}/index.html", data_origin=build.get("data_origin", "surrogate"),
                                  headline=rows, built_at=build.get("built_at", ""),
                                  changed=build.get("changed", []), first_build=bool(build.get("first_build"))))
    html = render_index(entries, generated_at=datetime.now(timezone.utc).isoformat(timespec="seconds"))
    atomic_write_bytes(Path(out) / "index.html", html)


def load_metrics(path):
    """Read a metrics table (Parquet or CSV) in the long format."""
    import pandas as pd

    path = Path(path)
    if path.is_dir():
        path = path / "metrics.parquet"
    if not path.is_file():
        raise InputError("no metrics file; build the report first (gustcli report --campaign NAME)", path=path)
    try:
        df = (pd.read_csv(path, dtype={"campaign": str, "case": str, "metric": str, "unit": str},
                          keep_default_na=False, na_values={"value": [""], "published": [""]})
              if path.suffix == ".csv" else pd.read_parquet(path))
    except Exception as exc:  # noqa: BLE001 — any reader failure is a bad file
        raise InputError(f"cannot read metrics ({exc})", path=path) from exc
    from ..report.metrics import validate_metrics

    try:
        return validate_metrics(df)
    except (ValueError, GustError) as exc:
        raise InputError(f"not a metrics table ({exc})", path=path) from exc


def diff_against(current, against, name, rtol):
    """Diff the current metrics with an older build (directory or file)."""
    from ..report.metrics import diff_metrics

    against = Path(against)
    if against.is_dir():
        cand = [against / name / "metrics.parquet", against / "metrics.parquet", against / "metrics.csv"]
        against = next((c for c in cand if c.is_file()), cand[0])
    old, new = load_metrics(against), load_metrics(current)
    d = diff_metrics(old, new, rtol=rtol)
    return d[d["changed"]] if "changed" in d.columns else d
