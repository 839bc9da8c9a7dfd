"""Wall time of a cold vs a no-op ``gustcli report`` (foundation issue), per campaign.

Usage::

    python benchmarks/bench_pipeline.py [--campaign demo] [--reduced] [--repeat 5]

Both are measured as a user sees them: a fresh ``gustcli`` process, interpreter
start-up included.  The no-op must stay under 1 s.
"""

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _time(cmd, cwd):
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        sys.exit(f"command failed ({r.returncode}): {' '.join(cmd)}\n{r.stderr}")
    return dt


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign", action="append", help="campaign(s) to time [default: demo]")
    ap.add_argument("--reduced", action="store_true", help="use the campaigns' [reduced] configuration")
    ap.add_argument("--repeat", type=int, default=5, help="no-op repetitions (median reported)")
    ap.add_argument("-j", "--jobs", type=int, default=1)
    args = ap.parse_args()
    rows = []
    for name in args.campaign or ["demo"]:
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "gustcli.cli", "--quiet", "--project", str(REPO), "--cache-dir",
                   f"{tmp}/cache", "report", "--campaign", name, "--out", f"{tmp}/reports", "-j", str(args.jobs)]
            if args.reduced:
                cmd.append("--reduced")
            cold = _time(cmd, tmp)
            noop = statistics.median(_time(cmd, tmp) for _ in range(args.repeat))
            start = statistics.median(_time([sys.executable, "-c", "pass"], tmp) for _ in range(args.repeat))
        rows.append((name + (" (reduced)" if args.reduced else ""), cold, noop, start))
    print(f"{'campaign':<22} {'cold [s]':>9} {'no-op [s]':>10} {'python -c pass [s]':>19} {'cold/no-op':>11}")
    for name, cold, noop, start in rows:
        print(f"{name:<22} {cold:>9.2f} {noop:>10.3f} {start:>19.3f} {cold / noop:>10.1f}x")
    worst = max(r[2] for r in rows)
    print(f"no-op under 1 s: {'yes' if worst < 1.0 else 'NO'} (worst {worst:.3f} s)")


if __name__ == "__main__":
    main()
