"""Wall and CPU time of a cold vs a no-op ``gustcli report``, per campaign (issues 1 and 16).

Usage::

    python benchmarks/bench_pipeline.py [--campaign demo ...] [--reduced] [--repeat 5] [-j 1]
                                        [--cache-dir DIR] [--keep-bytecode-setting]

Both are measured as a user sees them: a fresh ``gustcli`` process, interpreter start-up included,
beside ``python -c pass`` and ``python -c "import numpy"`` timed in the same run (the peers: a no-op
that imports numpy cannot beat the second).  CPU time (user + system of the child) is printed beside
the wall time because the development machine is shared.  The no-op target is 0.3 s per campaign.

The first no-op after a cold build hashes the new objects once and memoises them
(``index/verified.json``); it is printed separately, the later ones are the median of ``--repeat``.
``PYTHONDONTWRITEBYTECODE`` is removed from the children's environment (a user's install caches
bytecode; with it set every run recompiles gustcli, about 0.1 s) unless ``--keep-bytecode-setting``.
With ``--cache-dir`` an existing (warm) cache is used and the cold build is skipped if nothing is stale.
"""

import argparse
import os
import statistics
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _procs import timed  # noqa: E402


def _time(cmd, cwd, env):
    """(wall, cpu) of one child process [s]."""
    return timed(cmd, cwd=cwd, env=env)


def _median(runs):
    return statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign", action="append", help="campaign(s) to time [default: demo]")
    ap.add_argument("--reduced", action="store_true", help="use the campaigns' [reduced] configuration")
    ap.add_argument("--repeat", type=int, default=5, help="no-op repetitions (median reported)")
    ap.add_argument("-j", "--jobs", type=int, default=1)
    ap.add_argument("--cache-dir", help="use this (warm) cache instead of an empty one")
    ap.add_argument("--keep-bytecode-setting", action="store_true",
                    help="leave PYTHONDONTWRITEBYTECODE in the children's environment")
    args = ap.parse_args()
    env = dict(os.environ)
    if not args.keep_bytecode_setting:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        start = _median([_time([sys.executable, "-c", "pass"], scratch, env) for _ in range(args.repeat)])
        np_imp = _median([_time([sys.executable, "-c", "import numpy"], scratch, env) for _ in range(args.repeat)])
        for name in args.campaign or ["demo"]:
            with tempfile.TemporaryDirectory() as tmp:
                cache = args.cache_dir or f"{tmp}/cache"
                cmd = [sys.executable, "-m", "gustcli.cli", "--quiet", "--project", str(REPO), "--cache-dir",
                       cache, "report", "--campaign", name, "--out", f"{tmp}/reports", "-j", str(args.jobs)]
                if args.reduced:
                    cmd.append("--reduced")
                cold = _time(cmd, tmp, env)
                first = _time(cmd, tmp, env)
                noop = _median([_time(cmd, tmp, env) for _ in range(args.repeat)])
            rows.append((name + (" (reduced)" if args.reduced else ""), cold, first, noop))
    print(f"load average {os.getloadavg()[0]:.2f} (1 min) on {os.cpu_count()} cores; "
          f"PYTHONDONTWRITEBYTECODE {'kept' if args.keep_bytecode_setting else 'removed'} for the children")
    print(f"python -c pass: {start[0]:.3f} s wall, {start[1]:.3f} s CPU; "
          f"python -c 'import numpy': {np_imp[0]:.3f} s wall, {np_imp[1]:.3f} s CPU")
    hdr = ("campaign", "cold wall [s]", "first no-op wall/CPU [s]", "no-op wall [s]", "no-op CPU [s]",
           "no-op / python start (CPU)")
    print(" | ".join(hdr))
    for name, cold, first, noop in rows:
        print(f"{name} | {cold[0]:.2f} | {first[0]:.3f} / {first[1]:.3f} | {noop[0]:.3f} | {noop[1]:.3f} | "
              f"{noop[1] / max(start[1], 1e-9):.1f}x")
    worst = max(r[3][0] for r in rows)
    worst_cpu = max(r[3][1] for r in rows)
    print(f"no-op <= 0.3 s per campaign: wall {'yes' if worst <= 0.3 else 'NO'} (worst {worst:.3f} s), "
          f"CPU {'yes' if worst_cpu <= 0.3 else 'NO'} (worst {worst_cpu:.3f} s)")


if __name__ == "__main__":
    main()
