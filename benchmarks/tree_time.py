"""``/usr/bin/time`` for a whole process tree: wall, user and system CPU of a command and of every descendant.

``/usr/bin/time`` counts only the children its command waited for; a forkserver (and the pool workers forked
from it) outlives the command's wait by a moment and is reaped by init, so its CPU would be missed.  This tool
makes itself the child subreaper (Linux ``prctl(PR_SET_CHILD_SUBREAPER)``): orphaned descendants are re-parented
to it, and it waits for all of them before reading its children's resource usage.

    python benchmarks/tree_time.py gustcli --cache-dir C report --campaign tdt2025 -j 2 --out O

Prints ``WALL s wall USER user SYS sys`` (as ``/usr/bin/time -f '%e s wall %U user %S sys'``) on stderr and exits
with the command's code.
"""

import resource
import subprocess
import sys
import time

from _procs import become_subreaper, wait_orphans  # noqa: E402  (benchmarks/ is sys.path[0] for a script)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        sys.exit(__doc__)
    if not become_subreaper():
        sys.exit("prctl(PR_SET_CHILD_SUBREAPER) failed: Linux only")
    t0 = time.perf_counter()
    rc = subprocess.call(argv)
    wait_orphans()  # a forkserver and its workers, if any
    wall = time.perf_counter() - t0
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(f"{wall:.2f} s wall {ru.ru_utime:.2f} user {ru.ru_stime:.2f} sys", file=sys.stderr)
    return rc


if __name__ == "__main__":
    sys.exit(main())
