"""Linear recursions (IIR filters) by banded triangular solves, without ``scipy.signal``.

A recursion ``a(q^-1) x = w`` with ``a = [1, a_1, ..., a_na]`` -- the direct form of
``scipy.signal.lfilter([1], a, w)`` from rest -- is the lower-triangular banded
Toeplitz system ``sum_i a_i x[k-i] = w[k]``; LAPACK ``?tbtrs`` (forward
substitution, one pass per right-hand side) solves it in ``O(T na)``, the same
operations in the same order as the filter recursion.  Why not
``scipy.signal.lfilter``: importing ``scipy.signal`` costs ~0.9 s of CPU
(it pulls in ``scipy.stats``), more than a whole identification of a
20 000-sample 3x3 record; ``scipy.linalg`` is imported anyway.
"""

import numpy as np
from scipy.linalg import lapack

__all__ = ["all_pole", "first_order"]


def all_pole(a, w):
    """``x = w / a(q^-1)`` from rest: ``x[k] = w[k] - sum_{i>=1} a_i x[k-i]``.

    Parameters
    ----------
    a : array_like, shape (na+1,)
        Denominator, ``a[0] = 1`` (real or complex).
    w : array_like, shape (T,) or (T, c)
        Right-hand side(s), filtered along axis 0.

    Returns
    -------
    x : ndarray, shape of ``w``
        Equal to ``scipy.signal.lfilter([1.0], a, w, axis=0)`` (to rounding).
    """
    a = np.asarray(a)
    w = np.asarray(w)
    if a.ndim != 1 or a.size < 1 or a[0] != 1:
        raise ValueError("a must be 1-D with a[0] == 1")
    cplx = np.iscomplexobj(a) or np.iscomplexobj(w)
    dtype = complex if cplx else float
    T = w.shape[0]
    if T == 0:
        return np.zeros(w.shape, dtype)
    rhs = np.array(w.reshape(T, -1), dtype=dtype, order="F")
    na = min(a.size - 1, T - 1)
    if na == 0:
        return rhs.reshape(w.shape)
    ab = np.empty((na + 1, T), dtype)
    ab[:] = a[:na + 1, None]  # lower band storage: ab[i, j] = M[j + i, j] = a_i
    solve = lapack.ztbtrs if cplx else lapack.dtbtrs
    x, info = solve(ab, rhs, uplo="L", diag="U", overwrite_b=1)
    if info != 0:  # pragma: no cover - unit diagonal: LAPACK reports only argument errors
        raise ValueError(f"?tbtrs failed (info={info})")
    return x.reshape(w.shape)


def first_order(lam, v):
    """Strictly causal first-order recursion ``x[k+1] = lam x[k] + v[k]``, ``x[0] = 0``.

    ``x[k] = sum_{l<k} lam^(k-1-l) v[l]`` -- ``scipy.signal.lfilter([0, 1], [1, -lam], v)``.

    Parameters
    ----------
    lam : complex or float
        Pole.
    v : array_like, shape (..., T)
        Inputs, filtered along the last axis.

    Returns
    -------
    x : ndarray, shape of ``v`` (complex if ``lam`` or ``v`` is)
    """
    v = np.asarray(v)
    T = v.shape[-1]
    cplx = np.iscomplexobj(v) or isinstance(lam, complex) or np.iscomplexobj(lam)
    dtype = complex if cplx else float
    out_shape = v.shape
    if T <= 1:
        return np.zeros(out_shape, dtype)
    vv = v.reshape(-1, T)
    rhs = np.zeros((T, vv.shape[0]), dtype, order="F")
    rhs[1:] = vv[:, :-1].T  # the one-sample delay: x[k] depends on v[:k]
    ab = np.empty((2, T), dtype)
    ab[0] = 1.0
    ab[1] = -lam
    solve = lapack.ztbtrs if cplx else lapack.dtbtrs
    x, info = solve(ab, rhs, uplo="L", diag="U", overwrite_b=1)
    if info != 0:  # pragma: no cover
        raise ValueError(f"?tbtrs failed (info={info})")
    return x.T.reshape(out_shape)
