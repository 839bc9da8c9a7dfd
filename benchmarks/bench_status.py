"""Benchmark: ``gustcli status`` over a fan-out of 10^3, 10^4, 10^5 instances (time and peak memory).

The campaign is the demo's toy pipeline fanned out over ``r = (n - 1) // 2`` rows: ``source``
(r instances), ``filter`` (r instances, each bound to its source by the fan-out row) and
``evaluate`` (gathers all r filters): 2 r + 1 <= n instances, so 10^5 stays within the fan-out limit
(``gustcli.limits.MAX_INSTANCES``).  Each size runs in a fresh process (interpreter start-up
included, as a user sees it) on an empty cache, so every instance is stale and every key is
computed; the process reports its wall time, its CPU time (less disturbed by other processes
on a shared machine) and its peak resident memory.

Peers measured in the same run, per size: ``python -c pass`` (interpreter start-up) and
``tomllib`` parsing the same campaign file (a lower bound: status must at least read it).

Run: ``python benchmarks/bench_status.py [--sizes 1000 10000 100000] [--json]``.
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

_CHILD = r"""
import json, resource, sys, time
t0 = time.perf_counter()
from gustcli.cli import main
rc = main(["--quiet", "--project", sys.argv[1], "--cache-dir", sys.argv[2], "status", "--campaign", "fan",
           "--json"])
sys.stdout.flush()
if rc:
    sys.exit(rc)
ru = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"wall_s": time.perf_counter() - t0, "cpu_s": ru.ru_utime + ru.ru_stime,
                  "peak_rss_mib": ru.ru_maxrss / 1024}), file=sys.stderr)
"""

_PARSE = r"""
import sys, time, tomllib
t0 = time.perf_counter()
with open(sys.argv[1], "rb") as fh:
    tomllib.load(fh)
print(time.perf_counter() - t0)
"""


def write_campaign(root, n):
    """``root/pipelines/fan.toml``: the toy pipeline fanned out over ``n`` frequencies."""
    rows = ", ".join(f"{{ freq_hz = {0.001 * (i + 1):.3f} }}" for i in range(n))
    text = f"""[campaign]
name = "fan"
title = "fan-out scaling benchmark ({n} rows)"
paper = "none"
data_origin = "surrogate"

[stages.source]
uses = "toy.source"
params = {{ seed = 7, fs_hz = 200.0, n_samples = 100, noise = 0.05 }}
foreach = [ {rows} ]

[stages.filter]
uses = "toy.filter"
params = {{ cutoff_hz = 2.0 }}
inputs = {{ signal = "source.signal" }}
foreach = [ {rows} ]

[stages.evaluate]
uses = "toy.evaluate"
inputs = {{ runs = "filter.filtered[*]" }}
"""
    (root / "pipelines").mkdir(parents=True, exist_ok=True)
    path = root / "pipelines" / "fan.toml"
    path.write_text(text)
    return path


def measure(n_instances):
    n = (n_instances - 1) // 2  # 2 n + 1 instances: at most the size asked, so 10^5 is within MAX_INSTANCES
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "proj"
        path = write_campaign(root, n)
        r = subprocess.run([sys.executable, "-c", _CHILD, str(root), f"{tmp}/cache"], capture_output=True,
                           text=True, cwd=tmp)
        try:
            stats = json.loads(r.stderr.strip().splitlines()[-1])
            doc = json.loads(r.stdout)
        except (ValueError, IndexError):
            sys.exit(f"status failed at n = {n}:\n{r.stderr[-2000:]}")
        if len(doc["instances"]) != 2 * n + 1:
            sys.exit(f"status listed {len(doc['instances'])} instances, expected {2 * n + 1}")
        parse = float(subprocess.run([sys.executable, "-c", _PARSE, str(path)], capture_output=True, text=True,
                                     check=True).stdout)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        start = time.perf_counter() - t0
    return {"rows": n, "instances": 2 * n + 1, "status_s": stats["wall_s"], "status_cpu_s": stats["cpu_s"],
            "peak_rss_mib": stats["peak_rss_mib"],
            "toml_parse_s": parse, "python_start_s": start}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000], help="instance counts")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows = [measure(n) for n in args.sizes]
    if args.json:
        print(json.dumps({"rows": rows}, indent=1))
        return
    print(f"{'fan-out rows':>12} | {'instances':>9} | {'status [s]':>10} | {'CPU [s]':>7} | {'peak RSS [MiB]':>14} | "
          f"{'tomllib parse [s]':>17} | {'status / parse':>14} | {'us per instance':>15}")
    for r in rows:
        print(f"{r['rows']:>12} | {r['instances']:>9} | {r['status_s']:>10.2f} | {r['status_cpu_s']:>7.2f} | "
              f"{r['peak_rss_mib']:>14.0f} | "
              f"{r['toml_parse_s']:>17.3f} | {r['status_s'] / r['toml_parse_s']:>14.1f} | "
              f"{1e6 * r['status_s'] / r['instances']:>15.1f}")
    print(f"python -c pass: {rows[0]['python_start_s']:.3f} s; status includes start-up and imports; "
          "linear scaling shows as a constant us per instance")


if __name__ == "__main__":
    main()
