"""Generic excitation and gust signals (no I/O, deterministic).

``prbs`` is shared by every campaign (identification experiments); the gust
shapes are smooth, dimensionless building blocks that a rig scales to its own
units.
"""

import functools

import numpy as np

__all__ = ["lfsr_sequence", "prbs", "smooth_step", "one_minus_cosine", "delay_signal"]

# Feedback taps (1-based bit positions) of maximum-length Fibonacci LFSRs.
_TAPS = {
    5: (5, 3), 6: (6, 5), 7: (7, 6), 8: (8, 6, 5, 4), 9: (9, 5), 10: (10, 7),
    11: (11, 9), 12: (12, 11, 10, 4), 13: (13, 12, 11, 8), 14: (14, 13, 12, 2),
    15: (15, 14), 16: (16, 15, 13, 4), 17: (17, 14), 18: (18, 11), 19: (19, 18, 17, 14),
    20: (20, 17),
}


def lfsr_sequence(nbits, state=1):
    """One period of a maximum-length binary sequence.

    Parameters
    ----------
    nbits : int
        Register length, 5..20; the period is ``2**nbits - 1``.
    state : int, optional
        Non-zero initial register content (taken modulo ``2**nbits - 1``, 0 -> 1).

    Returns
    -------
    bits : ndarray of int8, shape (2**nbits - 1,)
        Values in {0, 1}.

    Every non-zero register state lies on the one cycle of a maximum-length register, so the
    sequence from ``state`` is the sequence from state 1 rotated to where ``state`` occurs on it;
    that cycle is stepped once per register length and process (:func:`_lfsr_cycle`).
    """
    if nbits not in _TAPS:
        raise ValueError(f"nbits must be in {sorted(_TAPS)}, got {nbits}")
    period = 2**nbits - 1
    reg = int(state) % period or 1
    bits, where = _lfsr_cycle(nbits)
    return np.roll(bits, -int(where[reg]))


@functools.lru_cache(maxsize=None)
def _lfsr_cycle(nbits):
    """The register's cycle from state 1: output bits (int8, period) and the step at which each state
    occurs (int64, indexed by state; both read-only)."""
    period = 2**nbits - 1
    taps = _TAPS[nbits]
    out = np.empty(period, dtype=np.int8)
    where = np.zeros(period + 1, dtype=np.int64)
    reg = 1
    for k in range(period):
        where[reg] = k
        out[k] = reg & 1
        fb = 0
        for t in taps:
            fb ^= (reg >> (nbits - t)) & 1
        reg = (reg >> 1) | (fb << (nbits - 1))
    out.flags.writeable = False
    where.flags.writeable = False
    return out, where


def prbs(n, *, clock=1, nbits=11, seed=1, amplitude=1.0, offset=0.0):
    """Pseudo-random binary signal of ``n`` samples.

    A maximum-length LFSR sequence, held for ``clock`` samples per bit, started
    at a seed-dependent phase (so several channels with different seeds are
    mutually shifted and nearly uncorrelated).

    Parameters
    ----------
    n : int
        Number of samples.
    clock : int, optional
        Samples per bit (the PRBS is flat up to about ``fs / (2.3 clock)``).
    nbits : int, optional
        LFSR length (period ``(2**nbits - 1) * clock`` samples).
    seed : int, optional
        Selects the initial register state and phase, deterministic.
    amplitude, offset : float, optional
        Output is ``offset ± amplitude``.

    Returns
    -------
    u : ndarray, shape (n,)
    """
    rng = np.random.default_rng(seed)
    period = 2**nbits - 1
    bits = lfsr_sequence(nbits, state=int(rng.integers(1, period + 1)))
    bits = np.roll(bits, -int(rng.integers(0, period)))
    nb = -(-int(n) // int(clock))
    reps = -(-nb // period)
    seq = np.tile(bits, reps)[:nb]
    u = np.repeat(seq, int(clock))[: int(n)].astype(float)
    return offset + amplitude * (2.0 * u - 1.0)


def smooth_step(t, t0, rise):
    """Cosine ramp from 0 (``t <= t0``) to 1 (``t >= t0 + rise``).

    Parameters
    ----------
    t : array_like
        Time (any unit).
    t0, rise : float
        Start and duration of the ramp (same unit as ``t``), ``rise > 0``.

    Returns
    -------
    s : ndarray, same shape as ``t``
    """
    x = np.clip((np.asarray(t, dtype=float) - t0) / rise, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * x))


def one_minus_cosine(t, t0, length):
    """Discrete "1-cos" gust bump of unit peak between ``t0`` and ``t0 + length``.

    Returns
    -------
    s : ndarray, same shape as ``t``, zero outside the gust.
    """
    t = np.asarray(t, dtype=float)
    x = (t - t0) / length
    inside = (x >= 0.0) & (x <= 1.0)
    return np.where(inside, 0.5 * (1.0 - np.cos(2.0 * np.pi * x)), 0.0)


def delay_signal(x, n, fill=None):
    """Delay a sampled signal by ``n >= 0`` samples along axis 0.

    Parameters
    ----------
    x : array_like, shape (N, ...)
    n : int
    fill : float, optional
        Value for the first ``n`` samples; default ``x[0]`` (steady start).

    Returns
    -------
    y : ndarray, shape (N, ...)
    """
    x = np.asarray(x, dtype=float)
    n = int(n)
    if n <= 0:
        return x.copy()
    y = np.empty_like(x)
    y[n:] = x[:-n] if n < len(x) else x[:0]
    y[: min(n, len(x))] = x[0] if fill is None else fill
    return y
