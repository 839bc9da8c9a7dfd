"""Benchmark: gustcli identify vs sippy-unipi (N4SID, MOESP, CVA) and nfoursid on public real records.

Records (DaISy; converted by ``benchmarks/data/convert.py``, sources and splits
in ``benchmarks/data/README.md``): hair dryer (1x1), flexible robot arm (1x1),
CD-player arm (2x2), evaporator (3x3), glass furnace (3x6).  Split: the first
half estimates, the second half validates (``holdout = 0.5``), for every tool.

Every tool gets the same order, the same estimation samples and the same
delays (those gustcli's scan returns on the estimation half, with the same
feedthrough choice: peers fit ``D`` exactly where gustcli does, since sippy's
``SS_D_required`` and nfoursid (always ``D``) cannot fit a per-input ``D``:
sippy gets ``D`` if gustcli fitted any column, nfoursid always has it).  The
validation fit is MATLAB ``compare``'s: initial state estimated by least
squares on the validation half (:func:`gustcli.ident.validate.compare_fit`),
mean over outputs.  Peers are set up as their documentation recommends:
sippy ``system_identification(y, u, method, SS_fixed_order=n, SS_f=f,
SS_p=f, centering="MeanVal")`` with ``f = 20`` (its default) lowered to fit the
record; nfoursid ``NFourSID(df, num_block_rows=f)`` then
``system_identification(rank=n)`` on mean-removed data.

Times are whole processes (``python -c`` of one identification, imports
included), as a user would run them; gustcli through ``gustcli identify``,
sippy N4SID reading the CSV with pandas as its examples do.  The two run
round-robin ``--proc-repeat`` times; the best wall and the best CPU time
(user + system of the child) are printed -- on a shared machine the CPU time
is the steadier figure.

Where gustcli's ``--feedthrough auto`` gives a mixed mask (``D`` on some
inputs), the peers fit ``D`` on every input; the row "gustcli
--feedthrough yes" is gustcli with that structure (delays rescanned in its
convention, ``d = nk``), for the comparison at the peers' structure.

Run: ``python benchmarks/bench_identify_real.py [--records dryer,evaporator] [--no-times]``.
"""

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _procs import best_of  # noqa: E402  (benchmarks/ is sys.path[0] for a script)

__all__ = ["RECORDS", "main"]

DATA = Path(__file__).resolve().parent / "data"
# record: order used by every tool (DaISy-literature orders: dryer 4 as in MATLAB's iddemo,
# robot arm 8 (four flexible modes), CD arm 8, evaporator 5, glass furnace 5)
RECORDS = {"dryer": 4, "robot_arm": 8, "cd_player_arm": 8, "evaporator": 5, "glassfurnace": 5}
HOLDOUT = 0.5


def _load(name):
    from gustcli.artefacts import read_timeseries

    return read_timeseries(DATA / f"{name}.csv")


def _fit(A, B, C, D, delay, u, y, start, u_mean, y_mean):
    from gustcli.ident.validate import compare_fit, pole_report

    with np.errstate(all="ignore"):
        f, f0, _ = compare_fit(A, B, C, D, delay, u_mean, y_mean, u, y, start)
    return float(np.mean(f)), float(np.mean(f0)), pole_report(A, 1.0, u.shape[0])["stable"]


def _peer_sippy(method, ue, ye, n, f, D_required):
    from sippy_unipi import system_identification

    mod = system_identification(ye.T, ue.T, method, SS_fixed_order=n, SS_f=f, SS_p=f,
                                SS_D_required=D_required, centering="MeanVal")
    return mod.A, mod.B, mod.C, mod.D


def _peer_nfoursid(ue, ye, n, f):
    import pandas as pd
    from nfoursid.nfoursid import NFourSID

    m, p = ue.shape[1], ye.shape[1]
    cols_u = [f"u{j}" for j in range(m)]
    cols_y = [f"y{i}" for i in range(p)]
    df = pd.DataFrame(np.hstack([ue - ue.mean(0), ye - ye.mean(0)]), columns=cols_u + cols_y)
    nf = NFourSID(df, output_columns=cols_y, input_columns=cols_u, num_block_rows=f)
    nf.subspace_identification()
    ss = nf.system_identification(rank=n)[0]
    return ss.a, ss.b, ss.c, ss.d


def run_record(name, n, times=True, proc_repeat=3):
    from gustcli.ident.api import identify_run
    from gustcli.ident.delay import shift_inputs

    data = _load(name)
    t, u, y = data.t, data.u, data.y
    T, m = u.shape
    p = y.shape[1]
    t0 = time.perf_counter()
    mdl = identify_run(t, u, y, order=n, holdout=HOLDOUT, feedthrough="auto", init="best",
                       allow_unstable=True, diagnostics=True)
    wall_lib = time.perf_counter() - t0
    delay = np.asarray(mdl.delay)
    ft = bool(np.any(mdl.info["feedthrough"]))
    start = int(mdl.info["val_start"])
    rows = []
    fx, f0, st = _fit(mdl.A, mdl.B, mdl.C, mdl.D, delay, u, y, start, mdl.u_mean, mdl.y_mean)
    ceil = float(np.mean(mdl.info["fit_ceiling"]))
    rows.append(["gustcli", fx, f0, st, wall_lib])
    ftm = np.asarray(mdl.info["feedthrough"], bool)
    if 0 < int(ftm.sum()) < m:  # mixed mask: also gustcli at the peers' structure (D on every input)
        my = identify_run(t, u, y, order=n, holdout=HOLDOUT, feedthrough="yes", init="best",
                          allow_unstable=True, diagnostics=True)
        rows.append(["gustcli --feedthrough yes", *_fit(my.A, my.B, my.C, my.D, np.asarray(my.delay), u, y,
                                                          int(my.info["val_start"]), my.u_mean, my.y_mean),
                     np.nan])
    k0 = int(delay.max())
    ud = shift_inputs(u, delay)
    ue, ye = ud[k0:start], y[k0:start]
    f = int(min(20, max(n // p + 2, (ue.shape[0] + 1) // (2 * (m + p) + 2))))
    for meth in ("N4SID", "MOESP", "CVA"):
        try:
            t1 = time.perf_counter()
            A, B, C, D = _peer_sippy(meth, ue, ye, n, f, ft)
            w = time.perf_counter() - t1
            um, ym = ue.mean(0), ye.mean(0)
            rows.append([f"sippy {meth}", *_fit(A, B, C, D, delay, u, y, start, um, ym), w])
        except Exception as exc:  # a peer failing is a result, not a crash of the benchmark
            rows.append([f"sippy {meth} ({type(exc).__name__})", np.nan, np.nan, False, np.nan])
    try:
        t1 = time.perf_counter()
        A, B, C, D = _peer_nfoursid(ue, ye, n, f)
        w = time.perf_counter() - t1
        rows.append(["nfoursid", *_fit(A, B, C, D, delay, u, y, start, ue.mean(0), ye.mean(0)), w])
    except Exception as exc:
        rows.append([f"nfoursid ({type(exc).__name__})", np.nan, np.nan, False, np.nan])
    proc = {}
    if times:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "m.npz"
            code = ("import numpy as np, pandas as pd; from sippy_unipi import system_identification as si; "
                    f"d = pd.read_csv({str(DATA / (name + '.csv'))!r}).to_numpy()[:, 1:]; "
                    f"u, y = d[:{start}, :{m}], d[:{start}, {m}:]; "
                    f"si(y.T, u.T, 'N4SID', SS_fixed_order={n}, SS_f={f}, SS_p={f}, centering='MeanVal')")
            proc = best_of({"gustcli": [sys.executable, "-m", "gustcli.cli", "-q", "identify",
                                         str(DATA / f"{name}.csv"), "--order", str(n), "--holdout", str(HOLDOUT),
                                         "-o", str(out)],
                             "sippy N4SID": [sys.executable, "-c", code]}, proc_repeat)
    return {"name": name, "T": T, "m": m, "p": p, "n": n, "delay": delay.tolist(),
            "feedthrough": np.asarray(mdl.info["feedthrough"]).astype(int).tolist(), "ceiling": ceil,
            "rows": rows, "proc": proc, "horizon_peers": f}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", default=",".join(RECORDS))
    ap.add_argument("--no-times", action="store_true", help="skip the whole-process timings")
    ap.add_argument("--proc-repeat", type=int, default=3, help="round-robin whole-process runs per tool")
    ap.add_argument("--orders", default="", help="extra record:order pairs, e.g. evaporator:6,evaporator:8")
    a = ap.parse_args(argv)
    names = [s for s in a.records.split(",") if s]
    jobs = [(s, RECORDS[s]) for s in names] + [(p.split(":")[0], int(p.split(":")[1]))
                                               for p in a.orders.split(",") if p]
    missing = sorted({s for s, _ in jobs if not (DATA / f"{s}.csv").is_file()})
    if missing:
        print(f"missing {', '.join(missing)}: run python benchmarks/data/convert.py first (see benchmarks/data/README.md)")
        return 2
    print("| record | m×p, T | order | tool | val. fit, x0 est. [%] | from x0=0 [%] | stable | "
          "ceiling [%] | whole process, wall / CPU [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for s, n in jobs:
        r = run_record(s, n, times=not a.no_times, proc_repeat=a.proc_repeat)
        for tool, fx, f0, st, _w in r["rows"]:
            pt = r["proc"].get(tool)
            ptxt = f"{pt[0]:.2f} / {pt[1]:.2f}" + ("" if pt[2] == 0 else f" (exit {pt[2]})") if pt else ""
            print(f"| {s} | {r['m']}×{r['p']}, {r['T']} | {r['n']} | {tool} | {fx:.1f} | {f0:.1f} | "
                  f"{'yes' if st else 'NO'} | {r['ceiling']:.1f} | {ptxt} |", flush=True)
        print(f"<!-- {s}: delays {r['delay']}, feedthrough {r['feedthrough']}, peer block rows {r['horizon_peers']} -->")
    print(f"<!-- load average at the end: {os.getloadavg()[0]:.1f} -->")
    return 0


if __name__ == "__main__":
    sys.exit(main())
