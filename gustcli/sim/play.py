"""Compiled play (backlash) operator: ``y[k] = min(max(y[k-1], v[k] - h), v[k] + h)``.

The operator is sequential (rate-independent memory), so NumPy cannot vectorise it; a Python loop costs about
1 us per sample.  Compiled with numba (``cache=True``, like :mod:`gustcli.sim.kernel`, in a module of its own so
that its cache does not depend on the closed-loop kernel's).  The comparisons are those of Python's
``max``/``min`` (the first argument wins a tie), and clamping does no arithmetic, so the result is bit-identical
to the Python loop (test).
"""

import numpy as np
from numba import njit

__all__ = ["play"]


@njit(cache=True)
def _play(lo, hi, prev, y):
    for k in range(lo.size):
        if lo[k] > prev:  # max(prev, lo[k])
            prev = lo[k]
        if hi[k] < prev:  # min(., hi[k])
            prev = hi[k]
        y[k] = prev


def play(v, half_width, y0=None):
    """Play operator of half-width ``h`` on a record.

    Parameters
    ----------
    v : array_like, shape (T,)
        Input (e.g. commanded valve voltage [V]).
    half_width : float
        h, in the units of ``v``.
    y0 : float, optional
        Output before the first sample (default ``v[0]``).

    Returns
    -------
    y : ndarray, shape (T,)
    """
    v = np.ascontiguousarray(v, dtype=float)
    h = float(half_width)
    y = np.empty_like(v)
    if v.size == 0:
        return y
    prev = float(v[0]) if y0 is None else float(y0)
    _play(np.ascontiguousarray(v - h), np.ascontiguousarray(v + h), prev, y)
    return y
