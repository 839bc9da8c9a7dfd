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
    """``x = w / a(q^-1)`` from rest: ``x[k] = w[k] - sum_{i>=1} a_i x[k-i]`` (real ``a``, ``w``).

    Short denominators: one banded solve (:func:`_banded`).  Long ones
    (``na > 8``, where ``?tbtrs``'s column sweeps are ~10x slower than a filter
    loop): blocks of ``B = max(4 na, 128)`` samples, each the FIR of the block
    with the first ``B`` impulse-response samples (one matrix product for all
    blocks) plus the free response ``Phi`` (``B x na``) to the last ``na``
    outputs of the previous block -- the same recursion in ``T / B``
    sequential steps.  That propagation through past outputs loses accuracy
    when the coefficients are large (a polynomial of many roots near the unit
    circle), so the result is checked by its residual ``a * x - w`` (a
    convolution) and recomputed by the banded solve if it exceeds
    ``1e-10 max|w|``.

    Parameters
    ----------
    a : array_like, shape (na+1,)
        Real denominator, ``a[0] = 1``.
    w : array_like, shape (T,) or (T, c)
        Real right-hand side(s), filtered along axis 0.

    Returns
    -------
    x : ndarray, shape of ``w``
        Equal to ``scipy.signal.lfilter([1.0], a, w, axis=0)`` (to rounding).
    """
    a = np.asarray(a, float)
    w = np.asarray(w, float)
    if a.ndim != 1 or a.size < 1 or a[0] != 1:
        raise ValueError("a must be 1-D with a[0] == 1")
    T = w.shape[0]
    if T == 0:
        return np.zeros(w.shape)
    W = w.reshape(T, -1)
    na = a.size - 1
    B = max(4 * na, 128)
    if na <= 8 or T <= 2 * B:
        return _banded(a, W).reshape(w.shape)
    X = _blocked(a, W, B)
    res = max(float(np.max(np.abs(np.convolve(X[:, c], a)[:T] - W[:, c]))) for c in range(W.shape[1]))
    if not res <= 1e-10 * max(float(np.max(np.abs(W))), 1e-300):
        X = _banded(a, W)
    return X.reshape(w.shape)


def _blocked(a, W, B):
    """Block recursion of :func:`all_pole` (see there) for ``W`` (T, c)."""
    T = W.shape[0]
    na = a.size - 1
    rhs = np.zeros((B, 1 + na))
    rhs[0, 0] = 1.0  # impulse response h
    for l in range(na):  # Phi[:, l]: a unit output l+1 samples before the block feeds -a_i x[j - i], i = j+1+l
        j = np.arange(na - l)
        rhs[j, 1 + l] = -a[j + 1 + l]
    sol = _banded(a, rhs)
    h, Phi = sol[:, 0], sol[:, 1:]
    lag = np.arange(B)[:, None] - np.arange(B)[None, :]
    H = np.where(lag >= 0, h[np.clip(lag, 0, None)], 0.0)  # lower-triangular Toeplitz (B, B)
    nb = -(-T // B)
    Wp = np.zeros((nb * B, W.shape[1]))
    Wp[:T] = W
    X = np.matmul(H, Wp.reshape(nb, B, -1))  # (nb, B, c): every block's response from rest
    state = np.zeros((na, W.shape[1]))  # x[k0-1], ..., x[k0-na]
    for b in range(nb):
        X[b] += Phi @ state
        state = X[b, B - 1:B - 1 - na:-1]  # B >= 4 na
    return X.reshape(nb * B, -1)[:T]


def _banded(a, W):
    """``?tbtrs`` solve of the unit lower-banded Toeplitz system of ``a`` for the columns of ``W`` (T, c)."""
    T = W.shape[0]
    cplx = np.iscomplexobj(a) or np.iscomplexobj(W)
    dtype = complex if cplx else float
    rhs = np.array(W, dtype=dtype, order="F")
    na = min(a.size - 1, T - 1)
    if na == 0:
        return rhs
    ab = np.empty((na + 1, T), dtype)
    ab[:] = np.asarray(a[:na + 1], dtype)[:, None]  # lower band storage: ab[i, j] = M[j + i, j] = a_i
    solve = lapack.ztbtrs if cplx else lapack.dtbtrs
    x, info = solve(ab, rhs, uplo="L", diag="U", overwrite_b=1)
    if info != 0:  # pragma: no cover - unit diagonal: LAPACK reports only argument errors
        raise ValueError(f"?tbtrs failed (info={info})")
    return x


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
