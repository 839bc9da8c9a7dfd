"""Whole-process timing shared by the benchmarks: fresh interpreters, round robin, best of N."""

import ctypes
import os
import resource
import subprocess
import sys
import time

__all__ = ["run_child", "timed", "best_of", "become_subreaper", "wait_orphans"]


_PR_SET_CHILD_SUBREAPER = 36


def become_subreaper():
    """Make this process the child subreaper (Linux): a forkserver and its pool workers, orphaned when the
    command exits, are re-parented here, so their CPU reaches ``RUSAGE_CHILDREN`` once reaped
    (:func:`wait_orphans`).  Returns False where the platform has no such call."""
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def wait_orphans():
    """Reap every remaining descendant re-parented to this process."""
    while True:
        try:
            os.wait()
        except ChildProcessError:
            return


def run_child(args, *, cwd=None, env=None):
    """Run one process; return (wall [s], CPU of it and all its descendants [s] (user + system), exit code, stderr)."""
    if not getattr(run_child, "subreaper", False):
        run_child.subreaper = become_subreaper() or True  # tried once; elsewhere only waited-for children count
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(args, capture_output=True, text=True, cwd=cwd, env=env)
    wait_orphans()
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), r.returncode, r.stderr


def timed(args, *, cwd=None, env=None):
    """(wall, CPU) [s] of one process that must succeed; exits with its stderr's tail if it fails."""
    wall, cpu, rc, err = run_child(args, cwd=cwd, env=env)
    if rc != 0:
        sys.exit(f"command failed ({rc}): {' '.join(map(str, args))}\n{err[-2000:]}")
    return wall, cpu


def best_of(tools, repeat, *, check=False):
    """Round-robin runs of ``{name: argv}``; ``{name: (best wall, best CPU, worst exit code)}``.

    With ``check``, a failing process raises RuntimeError with the tail of its stderr.
    """
    best = {k: (float("inf"), float("inf"), 0) for k in tools}
    for _ in range(repeat):
        for k, args in tools.items():
            w, c, rc, err = run_child(args)
            if check and rc != 0:
                raise RuntimeError(f"{args[:4]} exited {rc}: {err.strip()[-300:]}")
            b = best[k]
            best[k] = (min(b[0], w), min(b[1], c), max(b[2], rc))
    return best
