"""Cheaper figure rendering: one-measurement grid layout, plain log labels, minor log ticks as lines, merged curves."""

import os
import subprocess
import sys

import numpy as np

from gustcli.report import figures as F
from gustcli.report import style as S

__all__: list[str] = []

FREQ = np.logspace(-2, 2.7, 300)


def _stacked(labels, title="a title that is rather long for the panel"):
    with S.style_context():
        fig, axes = S.new_figure((8.4, 1.0 + 1.5 * len(labels)), nrows=len(labels), sharex=True)
        for k, (ax, lab) in enumerate(zip(axes, labels)):
            ax.plot(np.arange(50.0), 10.0 ** k * np.sin(np.arange(50.0)))
            ax.set_ylabel(lab)
        axes[0].set_title(title)
        axes[-1].set_xlabel("time [s]")
    return fig, axes


def _boxes(fig, axes):
    r = F._renderer(fig)
    return [ax.get_tightbbox(r) for ax in axes], fig.bbox


def test_grid_layout_keeps_decorations_inside_and_apart():
    fig, axes = _stacked(["short [1]", "longer y label [m/s^2]", "y [1]"])
    with S.style_context():
        assert F._freeze_layout(fig) and fig.get_layout_engine() is None
    boxes, page = _boxes(fig, axes)
    for b in boxes:  # nothing clipped: every axes' labels inside the figure
        assert b.x0 >= page.x0 - 0.5 and b.x1 <= page.x1 + 0.5 and b.y0 >= page.y0 - 0.5 and b.y1 <= page.y1 + 0.5
    for upper, lower in zip(boxes, boxes[1:]):  # no panel's labels reach into the next one's
        assert lower.y1 <= upper.y0 + 0.5
    assert len({round(ax.get_position().x0, 9) for ax in axes}) == 1  # one column: frames aligned


def test_grid_layout_places_axes_where_constrained_layout_does():
    # a y label longer than its panel too (its overhang depends on the panel height: measured again)
    for labels in (["short [1]", "longer y label [m/s^2]", "y [1]"],
                   ["short [1]", "a much longer y label than the panel [m/s^2]", "y [1]"]):
        fig, axes = _stacked(labels)
        fig2, axes2 = _stacked(labels)
        with S.style_context():
            F._freeze_layout(fig)
            F._constrained_once(fig2)
        for a, b in zip(axes, axes2):
            pa, pb = a.get_window_extent(F._renderer(fig)), b.get_window_extent(F._renderer(fig2))
            assert np.allclose(pa.bounds, pb.bounds, atol=1.0), (pa.bounds, pb.bounds)


def test_grid_layout_remeasures_when_ticks_change(monkeypatch):
    from gustcli.report import layout as L

    calls = []
    real = L._overhangs
    monkeypatch.setattr(L, "_overhangs", lambda *a: calls.append(1) or real(*a))
    ticks = iter([["a"], ["b"], ["b"]])  # ticks at the measured size, after the 1st solve, after the 2nd
    monkeypatch.setattr(L, "_ticks", lambda fig: next(ticks))
    fig, axes = _stacked(["y [1]", "y [1]"])
    fig.set_layout_engine(None)
    assert L.grid_layout(fig, F._renderer(fig))
    assert len(calls) == 2


def test_log_tick_labels_are_plain_text():
    svg = F.bode_magnitude(FREQ, {"G": 1 / (1 + 1j * FREQ)}, number=1, caption="b", db=False).svg
    assert "mathdefault" not in svg and "10^" not in svg
    for lab in (">0.01<", ">0.1<", ">1<", ">10<", ">100<"):
        assert lab in svg, lab
    with S.style_context():
        fig, ax = S.new_figure()
        ax.plot([1.0, 2.0], [1.0, 2.0])
        ax.set_xscale("log")
        S.plain_log_ticks(ax)
        assert ax.xaxis.get_major_formatter()(1e-5) == "1e\u221205"  # matplotlib's unicode minus
        assert ax.xaxis.get_major_formatter()(2000.0) == "2000"


def test_minor_log_ticks_become_lines_only_when_unlabelled():
    with S.style_context():
        fig, ax = S.new_figure()
        ax.plot(FREQ, 0.8 + 0.5 * FREQ / FREQ.max())  # x: 4.7 decades, y: 0.8-1.3 (minor ticks labelled)
        S.log_freq_axis(ax)
        S.abs_axis(ax, "m")
        locs = F._unlabelled_log_minor(ax.xaxis)
        assert locs and F._unlabelled_log_minor(ax.yaxis) is None
        y_locator = ax.yaxis.get_minor_locator()
        F._minor_log_ticks_as_lines(fig)
    from matplotlib.collections import LineCollection
    from matplotlib.ticker import NullLocator

    assert isinstance(ax.xaxis.get_minor_locator(), NullLocator)
    assert ax.yaxis.get_minor_locator() is y_locator
    grid = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(grid) == 1 and len(grid[0].get_segments()) == len(locs)
    marks = [ln for ln in ax.get_lines() if ln.get_linestyle() == "None"]
    assert len(marks) == 1 and len(marks[0].get_xdata()) == len(locs)


def test_sigma_plot_draws_the_model_set_as_few_paths():
    rng = np.random.default_rng(3)
    base = 1 / np.abs(1 + 1j * FREQ)

    def paths(n):
        sig = base[None, :] * (1 + 0.1 * rng.standard_normal((n, 1)))
        return F.sigma_plot(FREQ, sig, nominal=0, number=1, caption="s").svg.count("<path")

    assert paths(60) - paths(6) <= 2  # one line per curve would add 54 paths


def test_same_svg_in_fresh_processes():
    code = (
        "import sys, numpy as np\n"
        "from gustcli.report import figures as F\n"
        "f = np.logspace(-1, 2, 200); rng = np.random.default_rng(0)\n"
        "sig = np.abs(1/(1+1j*f))[None, :] * (1 + 0.1*rng.standard_normal((20, 1)))\n"
        "t = np.arange(0, 30, 1e-3)\n"
        "out = [F.sigma_plot(f, sig, nominal=0, outliers=[0, 1] + [0]*18, number=1, caption='s').svg,\n"
        "       F.time_history(t, {'a': np.sin(t), 'b': np.cos(t)}, [(3.0, 'on')], stacked=True,\n"
        "                      units={'a': 'm', 'b': 'deg'}, number=2, caption='t').svg]\n"
        "sys.stdout.write('\\n====\\n'.join(out))\n"
    )
    runs = []
    for seed in ("1", "2"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        runs.append(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                                   env=env, timeout=300).stdout)
    assert runs[0] and runs[0] == runs[1]
