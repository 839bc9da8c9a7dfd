"""The one matplotlib style shared by every report figure.

Nothing here imports :mod:`matplotlib.pyplot`; figures are built on
:class:`matplotlib.figure.Figure` objects with the Agg/SVG canvases, so no
display is ever needed.  :func:`style_context` selects the Agg backend lazily.
"""

from __future__ import annotations

import contextlib

__all__ = [
    "COLORS",
    "NOMINAL_COLOR",
    "OUTLIER_COLOR",
    "MUTED_COLOR",
    "MARKER_COLOR",
    "STYLE",
    "FIGSIZE",
    "style_context",
    "new_figure",
    "log_freq_axis",
    "db_axis",
    "abs_axis",
    "plain_log_ticks",
    "plain_text",
]

#: Colour cycle (colour-blind-safe, Okabe-Ito order without yellow first).
COLORS = (
    "#0072B2",  # blue
    "#D55E00",  # vermillion
    "#009E73",  # green
    "#CC79A7",  # purple
    "#E69F00",  # orange
    "#56B4E9",  # sky blue
    "#000000",  # black
)
NOMINAL_COLOR = "#0072B2"
OUTLIER_COLOR = "#D55E00"
MUTED_COLOR = "#9aa3ad"
MARKER_COLOR = "#444444"

#: Default figure size in inches (~806 px wide: fits the 64 rem content column at natural size).
FIGSIZE = (8.4, 3.8)

#: rcParams applied while a report figure is drawn and saved.
STYLE = {
    "font.family": "sans-serif",
    # short list: with svg.fonttype="none" it is repeated in every <text>
    "font.sans-serif": ["DejaVu Sans", "Arial", "Helvetica"],
    "font.size": 9.0,
    "axes.titlesize": 10.0,
    "axes.labelsize": 9.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "legend.fontsize": 8.0,
    "legend.frameon": False,
    "axes.prop_cycle": None,  # filled lazily (needs matplotlib.cycler)
    "axes.grid": True,
    "axes.axisbelow": True,
    "axes.grid.which": "both",
    "grid.color": "#d9dde2",
    "grid.linewidth": 0.5,
    "grid.linestyle": "-",
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.edgecolor": "#5b6570",
    "axes.linewidth": 0.7,
    "axes.titlelocation": "left",
    "lines.linewidth": 1.2,
    "figure.figsize": FIGSIZE,
    "figure.dpi": 100,
    "figure.facecolor": "white",
    "savefig.facecolor": "white",
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.05,
    "svg.fonttype": "none",  # text stays text: small, selectable, escaped by matplotlib
    "svg.hashsalt": "gustcli",  # deterministic element ids
    "path.simplify": True,
    "path.simplify_threshold": 0.5,
    "text.usetex": False,
    "axes.formatter.use_mathtext": False,
}


@contextlib.contextmanager
def style_context(**overrides):
    """Apply :data:`STYLE` (plus *overrides*) for the duration of the block.

    Parameters
    ----------
    **overrides
        Extra rcParams, e.g. ``style_context(**{"font.size": 10})``.

    Yields
    ------
    None
    """
    import sys

    import matplotlib

    # headless backend, chosen only here and only if nobody imported pyplot yet
    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    from cycler import cycler

    params = dict(STYLE)
    params["axes.prop_cycle"] = cycler(color=list(COLORS))
    params.update(overrides)
    with matplotlib.rc_context(params):
        yield


def new_figure(figsize=None, nrows=1, ncols=1, sharex=False):
    """A styled, display-less matplotlib figure and its axes.

    Call inside :func:`style_context` (rcParams are read at creation).

    Parameters
    ----------
    figsize : tuple of float, optional
        Inches; default :data:`FIGSIZE`.
    nrows, ncols : int
        Subplot grid.
    sharex : bool
        Share the x axis between subplots.

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : Axes or numpy.ndarray of Axes
    """
    from matplotlib.figure import Figure as MplFigure

    fig = MplFigure(figsize=figsize or FIGSIZE, layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=True)
    return fig, axes


def plain_text(s) -> str:
    """Make *s* render literally in matplotlib (no mathtext from ``$``).

    Parameters
    ----------
    s : object
        Label text (converted with ``str``).

    Returns
    -------
    str
    """
    return str(s).replace("$", r"\$")


def _plain_log_formatter():
    """A log-axis tick formatter writing plain text: ``0.1``, ``1``, ``10``, ``2000``, ``1e-05``.

    matplotlib's default (``LogFormatterSciNotation``) writes every label as mathtext
    (``$\\mathdefault{10^{1}}$``), and parsing mathtext (pyparsing) was the largest single cost of
    laying out and saving a frequency plot.  This one keeps the default's rule of *which* ticks get a
    label (decades; minor ticks only on axes spanning about a decade or less) and writes the number
    with ``%g`` between 1e-4 and 1e5 (beyond: ``1e-05``-style text, no superscript).
    """
    from matplotlib.ticker import LogFormatter

    class PlainLogFormatter(LogFormatter):
        def _num_to_string(self, x, vmin, vmax):
            return f"{x:g}" if 1e-4 <= x < 1e5 else f"{x:.0e}"

    return PlainLogFormatter(10.0)  # labelOnlyBase=False, as matplotlib's default major and minor formatters


def plain_log_ticks(ax, which: str = "x"):
    """Label a log axis in plain text instead of mathtext (same labelled ticks; see :func:`_plain_log_formatter`).

    Call after ``set_xscale("log")``/``set_yscale("log")`` (setting the scale resets the formatters).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    which : {"x", "y"}

    Returns
    -------
    matplotlib.axes.Axes
    """
    axis = ax.xaxis if which == "x" else ax.yaxis
    if axis.get_scale() == "log":
        axis.set_major_formatter(_plain_log_formatter())
        axis.set_minor_formatter(_plain_log_formatter())
    return ax


def log_freq_axis(ax, label: str = "Frequency [Hz]", which: str = "x"):
    """Logarithmic frequency axis labelled in hertz.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    label : str
        Axis label (must state the unit).
    which : {"x", "y"}

    Returns
    -------
    matplotlib.axes.Axes
    """
    if which == "x":
        ax.set_xscale("log")
        ax.set_xlabel(plain_text(label))
    else:
        ax.set_yscale("log")
        ax.set_ylabel(plain_text(label))
    return plain_log_ticks(ax, which)


def db_axis(ax, quantity: str = "Magnitude"):
    """Label the y axis as a magnitude in decibels (``20 log10 |.|``).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    quantity : str
        What is plotted; the label becomes ``"<quantity> [dB]"``.

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax.set_ylabel(plain_text(f"{quantity} [dB]"))
    return ax


def abs_axis(ax, quantity: str = "Magnitude", unit: str = "", log: bool = True):
    """Label the y axis as an absolute (linear-unit) magnitude.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    quantity : str
        What is plotted.
    unit : str
        Physical unit; the label is ``"<quantity> [unit] (abs)"`` or
        ``"<quantity> (abs)"`` when dimensionless.
    log : bool
        Logarithmic y scale.

    Returns
    -------
    matplotlib.axes.Axes
    """
    text = f"{quantity} [{unit}] (abs)" if unit else f"{quantity} (abs)"
    ax.set_ylabel(plain_text(text))
    if log:
        ax.set_yscale("log")
        plain_log_ticks(ax, "y")
    return ax
