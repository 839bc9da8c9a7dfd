"""Benchmark: CPU time of the ``report`` stage alone, on a campaign's real inputs, for before/after comparisons.

Usage::

    python benchmarks/bench_report_stage.py --cache-dir DIR [--campaign crosswind ...] [--reduced] [--repeat 3]
        [--json] [--save-html OUTDIR]

The first call on an empty ``DIR`` builds every instance upstream of each campaign's report (serial, stored in
``DIR`` like any build; later calls reuse them).  Then the report stage of each campaign is computed ``--repeat``
times in this process on the same loaded inputs -- nothing is stored -- and the CPU time (``time.process_time``,
user + system of this process) of each computation is printed, with the best and the median.  The first
computation of the process also pays the imports (matplotlib, fonts); it is reported separately ("first") and left
out of best/median.

To compare two source trees run it alternately with ``PYTHONPATH`` pointing at each (same ``DIR``: the upstream
instances do not depend on the report code, so both reuse them), e.g.::

    for i in 1 2 3; do for t in /tmp/base /work/wt/me; do
        PYTHONPATH=$t python benchmarks/bench_report_stage.py --cache-dir /tmp/c --repeat 2; done; done

``--save-html OUTDIR`` writes each campaign's page (``OUTDIR/<campaign>.html``) of the last computation, to
look at the figures or to compare the bytes of two trees.
"""

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


class _Captured(Exception):
    """Raised in place of running the report instance: its task is kept, nothing is stored."""


def report_task(name, cache_dir, reduced):
    """Build what the campaign's report needs (reused when cached) and return the report instance's task."""
    from gustcli.pipeline import executors
    from gustcli.pipeline.cache import Cache
    from gustcli.pipeline.campaign import load_campaign
    from gustcli.pipeline.runner import run_campaign

    got = {}
    real = executors.execute_instance

    def capture(task):
        if task["stage"] == "report":
            got["task"] = task
            raise _Captured
        return real(task)

    executors.execute_instance = capture
    try:
        run_campaign(load_campaign(REPO, name, reduced=reduced), Cache(Path(cache_dir)))
    except Exception:  # noqa: BLE001 - the captured report instance fails the run on purpose
        if "task" not in got:
            raise
    finally:
        executors.execute_instance = real
    if "task" not in got:
        sys.exit(f"{name}: the report instance was not run (is the campaign's report stage named 'report'?)")
    return got["task"]


def _profile(names, tasks, args):
    """cProfile one report computation per campaign (after an unprofiled one that pays the imports)."""
    import cProfile
    import pstats

    from gustcli.pipeline.cache import Cache
    from gustcli.pipeline.executors import _compute, _load_inputs

    for n in names:
        inputs = _load_inputs(Cache(Path(args.cache_dir)), tasks[n])
        _compute(tasks[n], inputs)
        prof = cProfile.Profile()
        prof.enable()
        _compute(tasks[n], inputs)
        prof.disable()
        print(f"== {n}")
        st = pstats.Stats(prof)
        st.sort_stats("cumulative").print_stats(args.profile)
        st.sort_stats("tottime").print_stats(args.profile)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache-dir", required=True, help="cache of the upstream instances (built when missing)")
    ap.add_argument("--campaign", action="append", help="repeatable; default crosswind, tdt2025, saccon")
    ap.add_argument("--reduced", action="store_true")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--save-html", metavar="OUTDIR")
    ap.add_argument("--profile", type=int, metavar="N", help="instead: cProfile one computation, top N functions")
    args = ap.parse_args(argv)
    from gustcli.pipeline.cache import Cache
    from gustcli.pipeline.executors import _compute, _load_inputs

    import gustcli

    names = args.campaign or ["crosswind", "tdt2025", "saccon"]
    tasks = {n: report_task(n, args.cache_dir, args.reduced) for n in names}
    if args.profile:
        return _profile(names, tasks, args)
    load0 = os.getloadavg()
    rows = []
    for n in names:
        inputs = _load_inputs(Cache(Path(args.cache_dir)), tasks[n])
        times = []
        for _ in range(args.repeat + (0 if rows else 1)):
            t0 = time.process_time()
            man, blobs = _compute(tasks[n], inputs)
            times.append(time.process_time() - t0)
        first = times.pop(0) if not rows else None
        rows.append({"campaign": n, "times_s": times, "best_s": min(times), "median_s": statistics.median(times),
                     "first_s": first})
        if args.save_html:
            Path(args.save_html).mkdir(parents=True, exist_ok=True)
            Path(args.save_html, f"{n}.html").write_bytes(blobs["html"])
    load1 = os.getloadavg()
    tree = str(Path(gustcli.__file__).parent)
    if args.json:
        print(json.dumps({"tree": tree, "load": [load0, load1], "rows": rows}, indent=1))
        return
    print(f"report stage CPU ({tree}{', reduced' if args.reduced else ''}); load {load0[0]:.1f} -> {load1[0]:.1f}")
    for r in rows:
        first = f"  (first, with imports: {r['first_s']:.2f})" if r["first_s"] is not None else ""
        print(f"  {r['campaign']:<10} best {r['best_s']:6.2f} s  median {r['median_s']:6.2f} s  "
              f"runs {' '.join(f'{x:.2f}' for x in r['times_s'])}{first}")


if __name__ == "__main__":
    main()
