"""Cold and no-op builds of each campaign with each executor, and peak memory.

Usage::

    python benchmarks/bench_campaigns.py [--campaign NAME ...] [--reduced] [--executors serial,process,dask]

Each row is a fresh ``gustcli report`` process on an empty cache (interpreter
start-up included), so the executors are compared on identical work:
``-j 1`` (in-process), ``-j 2`` (process pool), ``--executor dask -j 2`` (a
2-worker LocalCluster).  Peak memory is the largest resident set of the
process and its workers (``ru_maxrss`` of the children, Linux).  The table
ends with the no-op rebuild of every campaign.
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CONFIGS = {
    "serial": ["-j", "1"],
    "process": ["-j", "2"],
    "dask": ["--executor", "dask", "-j", "2"],
}


# A launcher process per measurement: its RUSAGE_CHILDREN peak covers gustcli and every
# worker it reaped, and nothing from earlier measurements.
_LAUNCH = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:]); "
           "print('RSS', resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, file=sys.stderr); "
           "sys.exit(r.returncode)")


def _run(args, cwd):
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", _LAUNCH, sys.executable, "-m", "gustcli.cli", "--quiet",
                        "--project", str(REPO), *args], cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        sys.exit(f"failed ({r.returncode}): gustcli {' '.join(args)}\n{r.stderr[-3000:]}")
    rss = [int(line.split()[1]) for line in r.stderr.splitlines() if line.startswith("RSS ")][-1]
    return wall, rss / 1024.0  # MiB (ru_maxrss is KiB on Linux)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign", action="append", help="campaign(s) [default: all but demo]")
    ap.add_argument("--reduced", action="store_true", help="the campaigns' [reduced] configuration")
    ap.add_argument("--executors", default="serial,process,dask")
    args = ap.parse_args()
    names = args.campaign or sorted(p.stem for p in (REPO / "pipelines").glob("*.toml") if p.stem != "demo")
    execs = [e for e in args.executors.split(",") if e]
    extra = ["--reduced"] if args.reduced else []
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            base = None
            for ex in execs:
                cache = Path(tmp) / f"{name}-{ex}"
                wall, mem = _run(["--cache-dir", str(cache), "report", "--campaign", name, "--out",
                                  str(Path(tmp) / f"r-{ex}"), *CONFIGS[ex], *extra], tmp)
                base = base or wall
                rows.append((name, ex, wall, base / wall, mem))
                print(f"  measured {name:<10} {ex:<8} {wall:7.1f} s", file=sys.stderr)
        # no-op rebuild of everything on the serial caches
        noop = []
        for name in names:
            cache = Path(tmp) / f"{name}-{execs[0]}"
            wall, _ = _run(["--cache-dir", str(cache), "report", "--campaign", name, "--out",
                            str(Path(tmp) / f"r-{execs[0]}"), *extra], tmp)
            noop.append((name, wall))
    print(f"\n{'campaign':<11} {'executor':<22} {'cold [s]':>9} {'speed-up vs -j 1':>17} {'peak RSS [MiB]':>15}")
    for name, ex, wall, ratio, mem in rows:
        label = {"serial": "-j 1 (in-process)", "process": "-j 2 (process pool)",
                 "dask": "dask LocalCluster x2"}[ex]
        print(f"{name:<11} {label:<22} {wall:>9.1f} {ratio:>16.2f}x {mem:>15.0f}")
    print(f"\n{'campaign':<11} {'no-op report [s]':>17}")
    for name, wall in noop:
        print(f"{name:<11} {wall:>17.3f}")
    print(f"{'all':<11} {sum(w for _, w in noop):>17.3f}")
    print(f"\nmachine: {os.cpu_count()} cores; {'reduced' if args.reduced else 'full'} configurations")


if __name__ == "__main__":
    main()
