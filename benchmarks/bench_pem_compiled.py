"""Crosswind identification per run: the NumPy PEM against the compiled recursions, same process, same records.

Usage::

    python benchmarks/bench_pem_compiled.py [--runs 8] [--Re 500000] [--profile OUT.txt]

Generates ``--runs`` 60 s PRBS records at one Re_L with the crosswind rig exactly as the campaign's
acquire stage does (``pipelines/crosswind.toml``: ±0.6, 1 sample/bit, seed 20160; the operating points
in the acquire stage's order), identifies each with ``identify_run`` as the identify stage does
(order 4, hold-out 0.3, known delays, PEM ≤ 40 iterations) -- once with ``pem_compiled=False`` (the
peer: ``gustcli.ident.recursion.first_order``) and once with ``pem_compiled=True``
(``gustcli.ident.kernels``) -- and prints CPU seconds per run, the ratio, the iteration counts and
the largest relative difference of ``A, B, C, D, fit`` between the two (round-off expected).  The
numba import and cache load are timed separately (paid once per process).  ``--profile OUT``
also writes a cProfile (CPU time) of the compiled pass.
"""

import argparse
import cProfile
import io
import os
import pstats
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _records(Re, n):
    from gustcli.campaigns.crosswind.rig import OperatingPoint, RigParams, prbs_run

    p = RigParams()
    pts = [(b, c) for b in (0.0, 2.5, 5.0, 7.5, 10.0) for c in (0.012, 0.014, 0.016, 0.018, 0.02, 0.022, 0.024,
                                                               0.026, 0.028)][:n]
    out = []
    for b, c in pts:  # the seed index rule of crosswind.stages.acquire
        idx = int(round(Re / 1e3)) * 100000 + int(round(b * 10)) * 1000 + int(round(c * 1e4)) * 10
        run = prbs_run(OperatingPoint(idx, Re, b, c, 0), duration=60.0, amplitude=0.6, clock=1, seed=20160, p=p)
        out.append((run["t"], run["u"], run["y"]))
    return out


def _identify(recs, compiled):
    import numpy as np

    from gustcli.ident.api import identify_run

    models, cpu = [], []
    for t, u, y in recs:
        c0 = time.process_time()
        models.append(identify_run(t, np.asfortranarray(u), np.asfortranarray(y), order=4, holdout=0.3,
                                   delays=[0, 0, 0], pem=True, pem_max_iter=40, pem_compiled=compiled))
        cpu.append(time.process_time() - c0)
    return models, cpu


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--Re", type=float, default=5e5)
    ap.add_argument("--profile", metavar="OUT")
    args = ap.parse_args(argv)
    import numpy as np

    load0 = os.getloadavg()
    recs = _records(args.Re, args.runs)
    c0 = time.process_time()
    from gustcli.ident import kernels  # noqa: F401  (numba import)
    c1 = time.process_time()
    _identify(recs[:1], True)  # first calls: load (or compile) the cached machine code
    c2 = time.process_time()
    ref, cpu_np = _identify(recs, False)
    prof = cProfile.Profile(time.process_time) if args.profile else None
    if prof:
        prof.enable()
    new, cpu_c = _identify(recs, True)
    if prof:
        prof.disable()
        s = io.StringIO()
        pstats.Stats(prof, stream=s).sort_stats("tottime").print_stats(30)
        Path(args.profile).write_text(s.getvalue())
    load1 = os.getloadavg()
    print(f"crosswind identify, Re_L {args.Re:g}, {len(recs)} runs of 60 s (load {load0[0]:.1f} -> {load1[0]:.1f}, "
          f"{os.cpu_count()} cores); numba import {c1 - c0:.2f} s CPU, first compiled fit incl. cache load "
          f"{c2 - c1:.2f} s CPU")
    print(f"{'run':>3} | {'NumPy PEM [s CPU]':>17} | {'compiled [s CPU]':>16} | {'ratio':>5} | {'LM iter/fev':>11} | "
          f"max rel diff A,B,C,D,fit")
    for k, (a, b) in enumerate(zip(ref, new)):
        d = max(float(np.max(np.abs(getattr(a, f) - getattr(b, f))) / max(float(np.max(np.abs(getattr(a, f)))), 1e-300))
                for f in ("A", "B", "C", "D", "fit"))
        pi = a.info["pem"] or {}
        pj = b.info["pem"] or {}
        it = f"{pi.get('n_iter', '-')}/{pi.get('nfev', '-')}" if pi.get("n_iter") == pj.get("n_iter") else "DIFFER"
        print(f"{k:>3} | {cpu_np[k]:>17.3f} | {cpu_c[k]:>16.3f} | {cpu_np[k] / cpu_c[k]:>5.2f} | {it:>11} | {d:.1e}")
    print(f"all | {sum(cpu_np):>17.3f} | {sum(cpu_c):>16.3f} | {sum(cpu_np) / sum(cpu_c):>5.2f} |")


if __name__ == "__main__":
    main()
