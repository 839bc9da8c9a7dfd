"""Grid layout of a report figure from one measurement of its text: the constrained layout's result, cheaper.

matplotlib's constrained layout measures every axes' tight bounding box (tick labels, axis labels,
title, legend) twice -- once at the default positions, once more after the first solve -- and the SVG
draw measures it a third time.  Laying out and saving a report figure spent more than half its time
there.  :func:`grid_layout` measures once, places the grid, and measures again only when that
could have changed the text: when a tick locator, given the new axes size, chooses other ticks
(then their labels, and their widths, may differ), or when an axis label or title is longer than
its side of the frame (its overhang then changes with the axes size).  The result is the same kind of layout -- equal
cells, every axes' decorations inside the figure and clear of its neighbours', ``pad`` of white
space around each -- and a pure function of the figure, so every executor writes the same SVG.

Only figures whose axes all sit on one :class:`~matplotlib.gridspec.GridSpec` (as
:func:`gustcli.report.style.new_figure` makes them) are handled; :func:`grid_layout` returns False
for anything else and the caller falls back to the constrained layout.
"""

from __future__ import annotations

__all__ = ["PAD_IN", "grid_layout"]

#: White space around every axes' decorations [in] (the constrained layout's default ``w_pad``/``h_pad``).
PAD_IN = 3.0 / 72.0

#: Measurement passes at most (the first, plus re-measurements when the ticks changed).
MAX_PASSES = 3


def _grid(fig):
    """``[(ax, rows, cols)]`` of every axes on one common GridSpec, and (nrows, ncols); None if not a plain grid."""
    axes = [ax for ax in fig.axes if ax.get_visible()]
    if not axes or len(axes) != len(fig.axes):
        return None
    cells, gs = [], None
    for ax in axes:
        ss = ax.get_subplotspec()
        if ss is None:
            return None
        g = ss.get_gridspec()
        if gs is None:
            gs = g
        if g is not gs or g.get_width_ratios() is not None and len(set(g.get_width_ratios())) > 1 \
                or g.get_height_ratios() is not None and len(set(g.get_height_ratios())) > 1:
            return None
        cells.append((ax, ss.rowspan, ss.colspan))
    return cells, gs.get_geometry()


def _ticks(fig):
    """Every axis' major and minor tick locations and labels at the current axes sizes.

    What the measured tick labels depend on: the locators choose the ticks from the axis length.
    """
    out = []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            for which in (axis.major, axis.minor):
                locs = tuple(float(x) for x in which.locator())
                out.append((locs, tuple(which.formatter.format_ticks(list(locs)))))
    return out


def _labels_outgrow_frames(fig, renderer):
    """True if an axis label or title is longer than its side of the frame.

    Such a label (centred on its side) overhangs by half the difference, which changes with the axes
    size: then the layout is measured again at the new size, like the constrained layout does.
    """
    for ax in fig.axes:
        frame = ax.get_window_extent(renderer)
        for text, along in ((ax.xaxis.label, "w"), (ax.yaxis.label, "h"), (ax.title, "w"), (ax._left_title, "w")):
            if not text.get_visible() or not text.get_text():
                continue
            ext = text.get_window_extent(renderer)
            if (ext.width > frame.width) if along == "w" else (ext.height > frame.height):
                return True
    return False


def _overhangs(fig, cells, renderer):
    """Per axes: how far [figure fraction] its decorations reach left, right, below and above its frame."""
    out = []
    for ax, rows, cols in cells:
        frame = ax.get_position(original=False)
        tb = ax.get_tightbbox(renderer, for_layout_only=True)
        if tb is None:
            out.append((ax, rows, cols, 0.0, 0.0, 0.0, 0.0))
            continue
        tb = tb.transformed(fig.transFigure.inverted())
        out.append((ax, rows, cols, max(frame.x0 - tb.x0, 0.0), max(tb.x1 - frame.x1, 0.0),
                    max(frame.y0 - tb.y0, 0.0), max(tb.y1 - frame.y1, 0.0)))
    return out


def _solve(hangs, shape, pad_x, pad_y):
    """``subplots_adjust`` arguments placing equal cells so that no overhang leaves the figure or meets another."""
    nrows, ncols = shape
    left = pad_x + max((lft for _, _, c, lft, _, _, _ in hangs if c.start == 0), default=0.0)
    right = 1.0 - pad_x - max((r for _, _, c, _, r, _, _ in hangs if c.stop == ncols), default=0.0)
    bottom = pad_y + max((b for _, r, _, _, _, b, _ in hangs if r.stop == nrows), default=0.0)
    top = 1.0 - pad_y - max((t for _, r, _, _, _, _, t in hangs if r.start == 0), default=0.0)
    # gap between neighbouring cells: the lower one's top overhang plus the upper one's bottom overhang
    gap_y = max([b + t2 + 2 * pad_y for _, r, _, _, _, b, _ in hangs for _, r2, _, _, _, _, t2 in hangs
                 if r2.start == r.stop] or [0.0])
    gap_x = max([rt + l2 + 2 * pad_x for _, _, c, _, rt, _, _ in hangs for _, _, c2, l2, _, _, _ in hangs
                 if c2.start == c.stop] or [0.0])
    cell_h = (top - bottom - (nrows - 1) * gap_y) / nrows
    cell_w = (right - left - (ncols - 1) * gap_x) / ncols
    if cell_h <= 0.05 * (top - bottom) or cell_w <= 0.05 * (right - left):
        return None  # decorations would leave no room for the axes: let the constrained layout decide
    return {"left": left, "right": right, "bottom": bottom, "top": top,
            "hspace": gap_y / cell_h, "wspace": gap_x / cell_w}


def grid_layout(fig, renderer, pad_in: float = PAD_IN) -> bool:
    """Place the figure's grid of axes so their decorations fit (see the module docstring); True if done.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        Without a layout engine (remove it first); axes on one GridSpec with equal ratios.
    renderer
        A renderer of the figure (text extents are measured with it).
    pad_in : float
        White space [in] around each axes' decorations.

    Returns
    -------
    bool
        False (the figure untouched) when the figure is not a plain grid or the decorations leave no
        room for the axes.
    """
    grid = _grid(fig)
    if grid is None:
        return False
    cells, shape = grid
    w_in, h_in = fig.get_size_inches()
    pad_x, pad_y = pad_in / w_in, pad_in / h_in
    measured_at = _ticks(fig)
    for _ in range(MAX_PASSES):
        params = _solve(_overhangs(fig, cells, renderer), shape, pad_x, pad_y)
        if params is None:
            return False
        fig.subplots_adjust(**params)
        now = _ticks(fig)
        if now == measured_at and not _labels_outgrow_frames(fig, renderer):
            break  # same ticks and labels, no size-dependent overhang: the measured extents hold at the new size
        measured_at = now
    return True
