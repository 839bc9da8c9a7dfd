"""Benchmark: report figure rendering, the current helpers vs the rendering path of 1d768c6, same run.

Figures of report size: a singular-value plot of 181 models x 3 values x 500 frequencies (the
crosswind model set) with 5 outliers and a nominal, a magnitude plot of 4 responses and 2 weights,
a 3-line time history of 30 000 samples (decimated to 2000 points per line), a grouped bar
chart.  Each is rendered to sanitised SVG by ``gustcli.report.figures``:

* **now**: the layout from one measurement of the text (``gustcli.report.layout.grid_layout``,
  re-measured only when the ticks change), log-axis tick labels in plain text (no mathtext), the
  unlabelled minor ticks of log axes as one marker line and one line collection per axis, the
  kept models of a sigma plot as two NaN-joined lines;
* **before** (the peer, same process, same figures): the path of 1d768c6, restored by swapping
  those helpers back -- matplotlib's constrained layout solved once (two measurement passes),
  ``LogFormatterSciNotation`` mathtext labels, a ``Tick`` per minor tick, a ``Line2D`` per curve.
  (1d768c6 also cleared each figure after saving; that is not restored.)

Times are CPU seconds of this process (best of ``--repeat``, round robin), less disturbed by
other processes than wall time on a shared machine.  Run:
``python benchmarks/bench_figures.py [--repeat 3] [--json]``.  The report stage on a campaign's real
inputs: ``benchmarks/bench_report_stage.py``.
"""

import argparse
import json
import time
from contextlib import contextmanager

import numpy as np

from gustcli.report import figures as F


def cases():
    rng = np.random.default_rng(0)
    f = np.logspace(-1, 2.5, 500)
    sig = np.abs(rng.standard_normal((181, 3, 500))) + 1.0
    out = np.zeros(181, bool)
    out[:5] = True
    t = np.arange(30000) * 1e-3
    ys = {f"y{i}": np.sin(t * (i + 1)) + 0.1 * rng.standard_normal(t.size) for i in range(3)}
    curves = {f"G{i}": 1.0 / (1.0 + 1j * f / (i + 1)) for i in range(4)}
    weights = {f"W{i}": 0.1 + 1j * f / (10.0 * (i + 1)) for i in range(2)}
    vals = {g: rng.uniform(-5, 30, 6) for g in ("published", "reproduced", "sensitivity")}
    return [
        ("sigma plot, 181 models x 3 x 500", lambda: F.sigma_plot(f, sig, number=1, caption="c", nominal=0,
                                                                   outliers=out)),
        ("magnitude plot, 4 curves + 2 weights", lambda: F.bode_magnitude(f, curves, number=2, caption="c",
                                                                          weights=weights)),
        ("time history, 3 x 30000 samples", lambda: F.time_history(t, ys, number=3, caption="c")),
        ("grouped bars, 3 x 6", lambda: F.bar_summary([f"case {i}" for i in range(6)], vals, number=4,
                                                     caption="c")),
    ]


@contextmanager
def before():
    """The rendering path of 1d768c6: constrained layout, mathtext log labels, Tick per minor tick, Line2D per curve."""
    from gustcli.report import style as S

    saved = (F._solve_layout, F._minor_ticks, F._plot_lines, S.plain_log_ticks)
    F._solve_layout = F._constrained_once
    F._minor_ticks = lambda fig: None
    F._plot_lines = F._plot_lines_each
    S.plain_log_ticks = lambda ax, which="x": ax
    try:
        yield
    finally:
        F._solve_layout, F._minor_ticks, F._plot_lines, S.plain_log_ticks = saved


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows = []
    for label, fn in cases():
        fn()  # warm-up (fonts, imports)
        best = {"now": np.inf, "before": np.inf}
        for _ in range(args.repeat):
            for mode in ("now", "before"):
                t0 = time.process_time()
                if mode == "now":
                    fn()
                else:
                    with before():
                        fn()
                best[mode] = min(best[mode], time.process_time() - t0)
        rows.append({"figure": label, "now_s": best["now"], "before_s": best["before"],
                     "speedup": best["before"] / best["now"]})
    tot_now, tot_before = sum(r["now_s"] for r in rows), sum(r["before_s"] for r in rows)
    if args.json:
        print(json.dumps({"rows": rows, "total_now_s": tot_now, "total_before_s": tot_before}, indent=1))
        return
    print(f"{'figure':<40} | {'now [s]':>8} | {'before [s]':>10} | {'before / now':>12}")
    for r in rows:
        print(f"{r['figure']:<40} | {r['now_s']:8.3f} | {r['before_s']:10.3f} | {r['speedup']:12.2f}")
    print(f"{'all':<40} | {tot_now:8.3f} | {tot_before:10.3f} | {tot_before / tot_now:12.2f}")
    print("CPU seconds, best of", args.repeat)


if __name__ == "__main__":
    main()
