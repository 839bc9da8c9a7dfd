"""Benchmark: Parquet artefact serialisation and loading, the current writer/reader against the former one.

The former (before issue 16's change): ``pq.write_table(..., compression="zstd")`` with pyarrow's defaults
(dictionary encoding on every column, column statistics) and ``pq.read_table(path).to_pandas()``.  The current:
:func:`gustcli.artefacts.parquet_write_options` and :func:`gustcli.artefacts.deserialize`.  Both are measured in
the same run, interleaved, as process CPU time (all pyarrow threads), best of ``--repeat``; the script prints
the size, the serialise time (schema check + ``from_pandas`` + write + SHA-256, as a stage result is stored) and
the load time (read + ``to_pandas`` + schema check, as a stage input is read) of each, and the ratio new/old.
No timed assertion: the numbers are for reading.

Tables: the crosswind ``acquire`` shape (2.7 M rows: ``t``, 3 ``u_*`` and 3 ``y_*`` float64 signals, a ``run``
label constant over 0.3 M-row blocks, 4 ``op_*`` float64 constant per run) synthesised from a seeded
random-phase signal, or the real objects with ``--objects DIR`` (every ``.parquet`` file of a cache's
``objects/`` directory: the acquire tables and the small metrics and result tables); plus two small synthetic
tables (a 187-row ``metrics`` table and a 200-row fit table).

Run: ``python benchmarks/bench_artefact_io.py [--objects CACHE/objects] [--repeat 3]``.
"""

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

from gustcli import artefacts  # noqa: E402
from gustcli.artefacts import Table, deserialize, serialize, sha256_bytes  # noqa: E402


def acquire_like(rows=2_700_000, runs=9, seed=0):
    """A table with the crosswind ``acquire`` columns: smooth signals plus noise, labels constant per run."""
    rng = np.random.default_rng(seed)
    t = np.arange(rows) * 1e-4
    cols = {"t": t}
    for name in ("u_r", "u_l", "u_ul", "y_cD", "y_cS", "y_cN"):
        f = rng.uniform(0.5, 20.0, 8)
        cols[name] = np.sin(np.outer(t, 2 * np.pi * f) + rng.uniform(0, 6.3, 8)).sum(1) + 0.05 * rng.normal(size=rows)
    block = np.arange(rows) * runs // rows
    cols["run"] = pd.array([f"Re{r // 3}_b{r % 3}" for r in range(runs)], dtype="str").take(block)
    for name in ("op_Re", "op_beta", "op_cmu", "op_repeat"):
        cols[name] = rng.uniform(0, 1e5, runs)[block]
    return Table(pd.DataFrame(cols), kind="timeseries", units={"t": "s"})


def metrics_like(rows=187, seed=1):
    """A ``metrics`` table: string labels and two float columns."""
    rng = np.random.default_rng(seed)
    return Table(pd.DataFrame({"campaign": ["crosswind"] * rows, "case": [f"case{i % 12}" for i in range(rows)],
                               "metric": [f"metric_{i % 40}" for i in range(rows)], "value": rng.normal(size=rows),
                               "unit": [("Hz", "dB", "1")[i % 3] for i in range(rows)],
                               "published": np.where(np.arange(rows) % 4 == 0, np.nan, rng.normal(size=rows))}),
                 kind="metrics")


def fits_like(rows=200, seed=2):
    """A per-run fit table: a run label, an int order, float fits, a bool flag."""
    rng = np.random.default_rng(seed)
    return Table(pd.DataFrame({"run": [f"r{i}" for i in range(rows)], "order": np.full(rows, 4),
                               "fit_y1": rng.uniform(50, 100, rows), "fit_y2": rng.uniform(50, 100, rows),
                               "stable": np.ones(rows, bool)}))


def _old_options(schema):
    return {"compression": "zstd"}


def _old_read(path):
    pat = pq.read_table(path)
    md = pat.schema.metadata or {}
    frame = pat.to_pandas()
    artefacts._check_table(md.get(b"gustcli.kind", b"table").decode(), frame, path)
    return frame


def _new_read(path):
    return deserialize(path).frame


def _cpu(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return best, out


def _serialise(table, options):
    artefacts.parquet_write_options = options  # _parquet_bytes looks the rule up at call time
    data, _ = serialize(table)
    sha256_bytes(data)
    return data


def bench(name, table, repeat, tmp):
    """Print one line: size, serialise and load CPU of the old and new paths, and their ratios."""
    new_options = artefacts.parquet_write_options
    res = {}
    try:
        for _ in range(repeat):  # interleaved old/new, best of repeat for each
            for tag, opts, reader in (("old", _old_options, _old_read), ("new", new_options, _new_read)):
                ts, data = _cpu(lambda: _serialise(table, opts), 1)
                path = Path(tmp) / f"{tag}.parquet"
                path.write_bytes(data)
                tl, frame = _cpu(lambda: reader(path), 1)
                prev = res.get(tag, (len(data), ts, tl, frame))
                res[tag] = (len(data), min(ts, prev[1]), min(tl, prev[2]), frame)
    finally:
        artefacts.parquet_write_options = new_options
    pd.testing.assert_frame_equal(res["old"][3], res["new"][3], check_exact=True)  # same frame back
    (so, wo, lo, _), (sn, wn, ln, _) = res["old"], res["new"]
    print(f"{name:28s} size {so / 1e6:9.4f} -> {sn / 1e6:9.4f} MB ({sn / so:5.3f})  "
          f"serialise {wo:7.4f} -> {wn:7.4f} s ({wn / wo:5.3f})  load {lo:7.4f} -> {ln:7.4f} s ({ln / lo:5.3f})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", help="a cache's objects/ directory: benchmark its .parquet objects too")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"load: {os.getloadavg()[0]:.2f} (1-min); CPU s best of {args.repeat}, old -> new (new/old)")
    tables = [("acquire-like (synthetic)", acquire_like()), ("metrics-like 187 rows", metrics_like()),
              ("fits-like 200 rows", fits_like())]
    if args.objects:
        for p in sorted(Path(args.objects).rglob("*.parquet")):
            art = deserialize(p)
            tables.append((f"{p.name[:10]} {art.kind} {len(art.frame)}r", art))
    with tempfile.TemporaryDirectory(prefix="bench-artefact-io-") as tmp:
        for name, table in tables:
            bench(name, table, args.repeat, tmp)


if __name__ == "__main__":
    main()
