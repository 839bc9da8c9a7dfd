"""No-op ``gustcli report`` of two source trees, interleaved on the same warm caches: before/after a change.

Usage::

    python benchmarks/bench_noop_ab.py --before DIR [--after DIR] --cache-dir C [--campaign X ...] [--repeat 5]

``--before`` / ``--after`` are folders holding a ``gustcli`` package (e.g. ``git archive BASE | tar -x -C DIR``;
``--after`` defaults to this checkout), each run as ``python -m gustcli.cli`` with ``PYTHONPATH`` set to it.  Each
repetition runs every campaign once with each tree, alternating, so both see the same machine load.  Each tree gets
its own hard-linked copy of ``--cache-dir`` (``cp -al``, beside it, removed afterwards): a shared cache would have
each tree rewrite the other's index records on every run.  Stage keys hold the code hash, so a tree whose stage code
differs needs its own entries: the first run of each tree brings them up to date and is not counted (it is a build
where the cache lacks them, not a no-op).  Every tree publishes to its own ``--out`` folder.  Printed per campaign and tree: the best wall time of ``--repeat`` runs with that run's CPU
time (user + system) and the median CPU, beside ``python -c pass`` timed in the same loop.  ``PYTHONDONTWRITEBYTECODE``
is removed from the children's environment (a user's install caches bytecode).
"""

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _procs import timed  # noqa: E402


def _time(cmd, env, cwd):
    return timed(cmd, cwd=cwd, env=env)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True, help="folder holding the 'before' gustcli package")
    ap.add_argument("--after", default=str(REPO), help="folder holding the 'after' gustcli package [this checkout]")
    ap.add_argument("--cache-dir", required=True)
    ap.add_argument("--campaign", action="append", help="[default: every pipelines/*.toml]")
    ap.add_argument("--project", default=str(REPO))
    ap.add_argument("--out", help="folder for the two trees' report folders [a temporary one]")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    camps = args.campaign or sorted(p.stem for p in Path(args.project, "pipelines").glob("*.toml"))
    trees = {"before": str(Path(args.before).resolve()), "after": str(Path(args.after).resolve())}
    env0 = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out or tmp)

        src = Path(args.cache_dir).resolve()
        caches = {t: src.parent / f".{src.name}.ab-{t}-{os.getpid()}" for t in trees}
        for d in caches.values():
            subprocess.run(["cp", "-al", str(src), str(d)], check=True)

        def cmd(tree, c):
            return [sys.executable, "-m", "gustcli.cli", "--quiet", "--project", args.project, "--cache-dir",
                    str(caches[tree]), "report", "--campaign", c, "--out", str(out / tree)]
        try:
            envs = {t: {**env0, "PYTHONPATH": p} for t, p in trees.items()}
            for c in camps:  # bring each tree's entries up to date and write its pages once (not timed)
                for t in trees:
                    _time(cmd(t, c), envs[t], tmp)
            rows = {(c, t): [] for c in camps for t in trees}
            peer = []
            load0 = os.getloadavg()
            for _ in range(args.repeat):
                peer.append(_time([sys.executable, "-c", "pass"], env0, tmp))
                for c in camps:
                    for t in trees:
                        rows[(c, t)].append(_time(cmd(t, c), envs[t], tmp))
            load1 = os.getloadavg()
        finally:
            for d in caches.values():
                shutil.rmtree(d, ignore_errors=True)
    print(f"no-op `gustcli report --campaign X`, best of {args.repeat} (wall) with that run's CPU; load average "
          f"{load0[0]:.1f} before, {load1[0]:.1f} after; `python -c pass` best {min(peer)[0]:.3f} s wall")
    print(f"{'campaign':<10} | {'before wall [s]':>15} | {'before CPU [s]':>14} | {'after wall [s]':>14} | "
          f"{'after CPU [s]':>13} | {'median CPU before → after':>26}")
    for c in camps:
        b, a = min(rows[(c, 'before')]), min(rows[(c, 'after')])
        mb = statistics.median(x[1] for x in rows[(c, 'before')])
        ma = statistics.median(x[1] for x in rows[(c, 'after')])
        print(f"{c:<10} | {b[0]:>15.3f} | {b[1]:>14.3f} | {a[0]:>14.3f} | {a[1]:>13.3f} | {mb:>11.3f} → {ma:.3f}")


if __name__ == "__main__":
    main()
