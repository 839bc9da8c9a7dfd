"""Does work cost more CPU when two processes run it at once?  Alone against side by side, per kind of work.

Usage::

    python benchmarks/probe_contention.py [--repeat 3] [--seconds 2]

``-j 2`` builds spend more CPU on the same stages than ``-j 1`` (issue 16: crosswind 15 %).  Either the two
vCPUs share a physical core or a cache/memory path, or the builds do more work.  This probe separates the
first from the second: each kernel below runs a fixed amount of work in one process alone, then in two
processes started together, and prints the CPU time per copy (``time.process_time``) side by side.

- ``l1``: a 48x48 matrix product in a loop (data in L1: only a shared core's execution units can slow it);
- ``l2``: sums over a 512 KiB array (L2-resident on most cores);
- ``dram``: copies of a 256 MiB array (memory bandwidth);
- ``pem``: the crosswind identify stage's work: ``identify_run`` (subspace start, compiled PEM) on one 60 s
  PRBS run of the surrogate rig at 1 kHz (its Jacobian is about 50 MB).

A ratio near 1.00 means the pair runs as fast as one copy; a ratio above 1 is the contention the kernel's
resource sees on this machine.  Run it on a quiet machine (``uptime``).
"""

import argparse
import multiprocessing as mp
import os
import time

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")


def _l1(seconds_hint):
    import numpy as np

    a = np.random.default_rng(0).standard_normal((48, 48))
    b = a.copy()
    for _ in range(int(40000 * seconds_hint)):
        b = a @ b
        b *= 0.01
    return float(b[0, 0])


def _l2(seconds_hint):
    import numpy as np

    a = np.random.default_rng(1).standard_normal(65536)  # 512 KiB
    s = 0.0
    for _ in range(int(40000 * seconds_hint)):
        s += float(a.sum())
    return s


def _dram(seconds_hint):
    import numpy as np

    a = np.ones(32 * 1024 * 1024)  # 256 MiB
    b = np.empty_like(a)
    for _ in range(max(1, int(12 * seconds_hint))):
        np.copyto(b, a)
    return float(b[-1])


def _pem_setup():
    import numpy as np

    from gustcli.campaigns.crosswind.rig import OperatingPoint, prbs_run

    run = prbs_run(OperatingPoint(500025, 5e5, 2.5, 0.02, 0), duration=60.0, amplitude=0.6, clock=1, seed=20160)
    return run["t"], np.asfortranarray(run["u"]), np.asfortranarray(run["y"])


def _pem(seconds_hint, rec):
    from gustcli.ident.api import identify_run

    t, u, y = rec
    for _ in range(max(1, int(4 * seconds_hint))):
        identify_run(t, u, y, order=4, holdout=0.3, delays=[0, 0, 0], pem=True, pem_max_iter=40,
                     pem_compiled=True, blas_threads=None)


KERNELS = {"l1": _l1, "l2": _l2, "dram": _dram, "pem": _pem}
SETUP = {"pem": _pem_setup}  # untimed, before the common start


def _child(name, seconds_hint, q, ready, start):
    args = (SETUP[name](),) if name in SETUP else ()
    if name == "pem":
        KERNELS[name](0.25, *args)  # numba cache load and first-call costs outside the timing
    ready.put(1)
    start.wait()
    t = time.process_time()
    KERNELS[name](seconds_hint, *args)
    q.put(time.process_time() - t)


def _run(name, copies, seconds_hint):
    ctx = mp.get_context("spawn")
    q, ready, start = ctx.Queue(), ctx.Queue(), ctx.Event()
    procs = [ctx.Process(target=_child, args=(name, seconds_hint, q, ready, start)) for _ in range(copies)]
    for p in procs:
        p.start()
    for _ in procs:  # imports and set-up done in every child before the common start
        ready.get()
    start.set()
    cpu = [q.get() for _ in procs]
    for p in procs:
        p.join()
    return max(cpu)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=1.0, help="work scale (about seconds of CPU per copy)")
    ap.add_argument("--kernels", default="l1,l2,dram,pem")
    a = ap.parse_args(argv)
    print(f"{os.cpu_count()} CPUs; load {os.getloadavg()[0]:.2f}; best of {a.repeat}; CPU seconds per copy")
    print(f"{'kernel':8s} {'alone':>8s} {'two at once':>12s} {'ratio':>7s}")
    for name in a.kernels.split(","):
        try:
            alone = min(_run(name, 1, a.seconds) for _ in range(a.repeat))
            pair = min(_run(name, 2, a.seconds) for _ in range(a.repeat))
        except ImportError as exc:
            raise SystemExit(f"{name}: {exc}")
        print(f"{name:8s} {alone:8.3f} {pair:12.3f} {pair / alone:7.2f}")
    print(f"load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
