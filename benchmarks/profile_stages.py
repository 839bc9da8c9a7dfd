"""cProfile of every stage of one campaign's cold serial build, summed per stage: where each hot stage spends its time.

Usage::

    python benchmarks/profile_stages.py --campaign tdt2025 [--reduced] [--stages 4] [--top 25] [--dump DIR] [--cpu-only]

The build runs in this process on an empty temporary cache with the serial executor, each instance inline in the
main thread (the CLI runs it in a helper thread for Ctrl-C, which a profiler of the main thread does not see).
Prints per stage the summed CPU time of its instances (``time.process_time``) and, for the ``--stages`` largest,
the ``--top`` functions by cumulative time.  ``--dump DIR`` also writes ``DIR/<stage>.prof`` (pstats format).
``--cpu-only``: no profiler, only the CPU time per stage (for before/after comparisons; run it with ``PYTHONPATH``
pointing at another source tree to measure that one).  The first stage to run pays the imports (numpy, scipy,
python-control, numba: about 1-2 s).
"""

import argparse
import collections
import cProfile
import io
import pstats
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign", required=True)
    ap.add_argument("--reduced", action="store_true")
    ap.add_argument("--stages", type=int, default=4, help="profiles printed for this many stages")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--dump", metavar="DIR")
    ap.add_argument("--cpu-only", action="store_true", help="no profiler: CPU time per stage only")
    args = ap.parse_args(argv)

    from gustcli.cli import main as cli_main
    from gustcli.pipeline import executors

    profiles = collections.defaultdict(cProfile.Profile)
    cpu = collections.Counter()
    count = collections.Counter()
    real = executors.execute_instance

    def profiled(task):
        prof = None if args.cpu_only else profiles[task["stage"]]
        t0 = time.process_time()
        if prof:
            prof.enable()
        try:
            return real(task)
        finally:
            if prof:
                prof.disable()
            cpu[task["stage"]] += time.process_time() - t0
            count[task["stage"]] += 1

    def submit_inline(self, task):
        from concurrent.futures import Future

        fut = Future()
        try:
            fut.set_result(profiled(task))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future, as the real executor does
            fut.set_exception(exc)
        return fut

    executors.SerialExecutor.submit = submit_inline
    with tempfile.TemporaryDirectory() as tmp:
        rc = cli_main(["--quiet", "--project", str(REPO), "--cache-dir", f"{tmp}/cache", "report", "--campaign",
                       args.campaign, "--out", f"{tmp}/reports", "--executor", "serial"]
                      + (["--reduced"] if args.reduced else []))
    if rc:
        sys.exit(f"build failed with exit code {rc}")
    total = sum(cpu.values())
    import gustcli

    print(f"{args.campaign}{' --reduced' if args.reduced else ''} ({Path(gustcli.__file__).parent}): summed stage CPU "
          f"{total:.2f} s{'' if args.cpu_only else ' (under cProfile)'}")
    for stage, s in cpu.most_common():
        print(f"  {stage:<24} {count[stage]:>4} instances {s:8.2f} s CPU {s / total:6.1%}")
    for stage, _ in ([] if args.cpu_only else cpu.most_common(args.stages)):
        buf = io.StringIO()
        pstats.Stats(profiles[stage], stream=buf).sort_stats("cumulative").print_stats(args.top)
        print(f"\n===== {stage} =====\n" + buf.getvalue())
        if args.dump:
            Path(args.dump).mkdir(parents=True, exist_ok=True)
            profiles[stage].dump_stats(str(Path(args.dump) / f"{stage}.prof"))


if __name__ == "__main__":
    main()
