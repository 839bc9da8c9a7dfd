"""Generic signal metrics shared by the campaigns' evaluate stages.

Pure numpy; no I/O.  All functions reduce along ``axis`` (default 0, time).
"""

import numpy as np

__all__ = ["rms", "rms_reduction_pct", "reduction_factor", "peak"]


def rms(x, *, axis=0, remove_mean=False):
    """Root mean square.

    Parameters
    ----------
    x : array_like, shape (T, ...)
        Signal samples (time along ``axis``).
    axis : int
    remove_mean : bool
        Subtract the mean first (r.m.s. of the fluctuation, e.g. ΔC_l).

    Returns
    -------
    float or ndarray
        Same unit as ``x``; NaN samples propagate.
    """
    x = np.asarray(x, dtype=float)
    if x.shape[axis] == 0:
        raise ValueError("rms of an empty signal")
    if remove_mean:
        x = x - np.mean(x, axis=axis, keepdims=True)
    r = np.sqrt(np.mean(x * x, axis=axis))
    return float(r) if np.ndim(r) == 0 else r


def rms_reduction_pct(uncontrolled, controlled):
    """Percentage reduction ``100 (1 - controlled / uncontrolled)`` of two r.m.s. values.

    Positive = alleviation; negative = the controller made it worse.
    """
    u = np.asarray(uncontrolled, dtype=float)
    c = np.asarray(controlled, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = 100.0 * (1.0 - c / u)
    return float(r) if np.ndim(r) == 0 else r


def reduction_factor(uncontrolled, controlled):
    """Reduction factor ``uncontrolled / controlled`` (> 1 = alleviation), e.g. "4 times" (saccon sec. 5.1)."""
    u = np.asarray(uncontrolled, dtype=float)
    c = np.asarray(controlled, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = u / c
    return float(r) if np.ndim(r) == 0 else r


def peak(x, *, axis=0, remove_mean=False):
    """Largest absolute value along ``axis`` (optionally of the fluctuation)."""
    x = np.asarray(x, dtype=float)
    if x.shape[axis] == 0:
        raise ValueError("peak of an empty signal")
    if remove_mean:
        x = x - np.mean(x, axis=axis, keepdims=True)
    r = np.max(np.abs(x), axis=axis)
    return float(r) if np.ndim(r) == 0 else r
