"""Profile a cold ``gustcli report --all``: wall time, where the stage time goes, optional pyinstrument.

Usage::

    python benchmarks/profile_report.py [-j 2] [--reduced] [--campaign NAME] [--pyinstrument OUT.txt] [--work DIR]

1. A cold ``gustcli report --all -j J`` in a fresh process on an empty cache (wall time as a user
   sees it), then the no-op rebuild (same command again).
2. The stage time summed per stage from the manifests the run wrote (``wall_s`` of every
   instance), largest first: the hot paths to take next.
3. With ``--pyinstrument OUT``: the same cold build in this process with the serial executor
   under pyinstrument (``pip install pyinstrument``), the text profile written to OUT (and
   ``OUT.html``) -- the call tree inside the hot stages.

The machine is shared: the load average before and after and the CPU time (user + system) of the
``gustcli`` process tree are printed beside the wall time.  ``--work DIR`` keeps the cache and reports
there (an empty DIR is required) for later no-op measurements (``bench_pipeline.py --cache-dir``).
"""

import argparse
import collections
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _which(campaign):
    """``report`` arguments selecting the campaigns: ``--all`` or ``--campaign NAME``."""
    return ["--campaign", campaign] if campaign else ["--all"]


def _report_cmd(tmp, jobs, reduced, campaign=None):
    cmd = [sys.executable, "-m", "gustcli.cli", "--quiet", "--project", str(REPO), "--cache-dir", f"{tmp}/cache",
           "report", *_which(campaign), "--out", f"{tmp}/reports", "-j", str(jobs)]
    return cmd + (["--reduced"] if reduced else [])


def _timed(cmd, cwd):
    """(wall, CPU of the child process tree) [s]."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if r.returncode:
        sys.exit(f"failed ({r.returncode}): {' '.join(cmd)}\n{r.stderr[-3000:]}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.perf_counter() - t0, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def stage_times(cache_dir):
    """Summed ``wall_s`` and instance count per (stage, uses) from the run manifests."""
    tot = collections.defaultdict(lambda: [0.0, 0])
    for p in Path(cache_dir, "runs").glob("*.json"):
        m = json.loads(p.read_text("utf-8"))
        k = (m.get("stage", "?"), m.get("uses", "?"))
        tot[k][0] += float(m.get("wall_s", 0.0))
        tot[k][1] += 1
    return sorted(((v[0], v[1], k) for k, v in tot.items()), reverse=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--reduced", action="store_true")
    ap.add_argument("--campaign", metavar="NAME", help="one campaign instead of --all")
    ap.add_argument("--pyinstrument", metavar="OUT", help="also profile a serial cold build in-process")
    ap.add_argument("--top", type=int, default=15)
    ap.add_argument("--work", metavar="DIR", help="keep the cache and reports in DIR (must be empty or absent)")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as scratch:
        tmp = scratch
        if args.work:
            tmp = str(Path(args.work).resolve())
            Path(tmp).mkdir(parents=True, exist_ok=True)
            if any(Path(tmp).iterdir()):
                sys.exit(f"{tmp}: not empty")
        cmd = _report_cmd(tmp, args.jobs, args.reduced, args.campaign)
        cold, cold_cpu = _timed(cmd, tmp)
        noop, noop_cpu = _timed(cmd, tmp)
        rows = stage_times(f"{tmp}/cache")
    load1 = os.getloadavg()
    total = sum(r[0] for r in rows)
    what = " ".join(_which(args.campaign)) + f" -j {args.jobs}" + (" --reduced" if args.reduced else "")
    print(f"cold `gustcli report {what}`: {cold:.1f} s wall, "
          f"{cold_cpu:.1f} s CPU; no-op rebuild {noop:.2f} s wall, {noop_cpu:.2f} s CPU; summed stage time "
          f"{total:.1f} s; load average (1/5/15 min) {'/'.join(f'{x:.1f}' for x in load0)} before, "
          f"{'/'.join(f'{x:.1f}' for x in load1)} after, {os.cpu_count()} cores")
    print(f"{'stage (uses)':<48} | {'instances':>9} | {'summed wall [s]':>15} | {'share':>6}")
    for wall, n, (stage, uses) in rows[:args.top]:
        print(f"{stage + ' (' + uses + ')':<48} | {n:>9} | {wall:>15.2f} | {wall / total:6.1%}")
    if args.pyinstrument:
        from pyinstrument import Profiler

        from gustcli.cli import main as cli_main

        with tempfile.TemporaryDirectory() as tmp:
            prof = Profiler(interval=0.005)
            prof.start()
            cli_main(["--quiet", "--project", str(REPO), "--cache-dir", f"{tmp}/cache", "report",
                      *_which(args.campaign), "--out", f"{tmp}/reports", "--executor", "serial"] + (["--reduced"] if args.reduced else []))
            prof.stop()
        Path(args.pyinstrument).write_text(prof.output_text(unicode=True, color=False, show_all=False))
        Path(args.pyinstrument + ".html").write_text(prof.output_html())
        print(f"pyinstrument profile of the serial cold build: {args.pyinstrument} (+ .html)")


if __name__ == "__main__":
    main()
