"""Linear recursions (IIR filters) in NumPy alone.

Why not ``scipy.signal.lfilter``: importing ``scipy.signal`` costs ~0.9 s of
CPU (it pulls in ``scipy.stats``) and even ``scipy.linalg`` ~0.15-0.2 s --
more than the identification of a 20 000-sample 3x3 record itself, and the
command-line identification imports no other part of SciPy.

* :func:`first_order` (every modal simulation, sensitivity and regressor):
  blocks of ``B`` samples in which ``x[bB + j] = lam^j sum_{i<=j} lam^-i w[bB+i]``
  is one scaled ``cumsum`` (``B`` bounded so that ``|lam|^-B <= 1e100``: no
  overflow, and the rounding of the partial sums, scaled back by ``lam^j``,
  stays at ``eps`` relative to ``x``), plus the carry ``lam^(j+1) x[bB-1]``
  from the previous block -- itself a first-order recursion over the blocks
  with the pole ``lam^B`` (``|lam^B| <= 1e-100`` for a stable pole: two terms
  reach rounding; a Python loop over the blocks otherwise).
* :func:`all_pole` (the ceiling's ARX simulations): blocks of ``B`` samples,
  each the FIR of the block with the first ``B`` impulse-response samples
  plus the free response to the last ``na`` outputs of the previous block.
"""

import numpy as np

__all__ = ["all_pole", "first_order"]


def all_pole(a, w):
    """``x = w / a(q^-1)`` from rest: ``x[k] = w[k] - sum_{i>=1} a_i x[k-i]`` (real ``a``, ``w``).

    Short records (``T <= 2 B``): the sample recursion (:func:`_banded`).  Otherwise
    blocks of ``B = max(4 na, 128)`` samples, each the FIR of the block
    with the first ``B`` impulse-response samples (one matrix product for all
    blocks) plus the free response ``Phi`` (``B x na``) to the last ``na``
    outputs of the previous block -- the same recursion in ``T / B``
    sequential steps.  That propagation through past outputs loses accuracy
    when the coefficients are large (a polynomial of many roots near the unit
    circle), so the result is checked by its residual ``a * x - w`` (a
    convolution) and recomputed by the sample recursion if it exceeds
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
    if na == 0:
        return W.copy().reshape(w.shape)
    if T <= 2 * B:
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
    """Direct recursion ``x[k] = W[k] - sum_i a_i x[k-i]`` for the columns of ``W`` (T, c) (a sample loop)."""
    T = W.shape[0]
    na = a.size - 1
    dtype = complex if (np.iscomplexobj(a) or np.iscomplexobj(W)) else float
    x = np.zeros((T + na, W.shape[1]), dtype)  # na leading zeros: the record starts from rest
    ar = np.asarray(a[1:], dtype)[::-1]  # a_na .. a_1 against x[k-na] .. x[k-1]
    Wd = np.asarray(W, dtype)
    for k in range(T):
        x[k + na] = Wd[k] - ar @ x[k:k + na]
    return x[na:]


def first_order(lam, v, x0=None):
    """Strictly causal first-order recursion ``x[k+1] = lam x[k] + v[k]``, ``x[0] = x0`` (default 0).

    ``x[k] = lam^k x0 + sum_{l<k} lam^(k-1-l) v[l]`` -- with ``x0 = 0``
    ``scipy.signal.lfilter([0, 1], [1, -lam], v)``.  Blocked scaled cumulative
    sums (module docstring).

    Parameters
    ----------
    lam : complex or float
        Pole.
    v : array_like, shape (..., T)
        Inputs, filtered along the last axis.
    x0 : complex or float or array_like, shape (...), optional
        Initial state(s).

    Returns
    -------
    x : ndarray, shape of ``v`` (complex if ``lam``, ``v`` or ``x0`` is)
    """
    v = np.asarray(v)
    T = v.shape[-1]
    cplx = (np.iscomplexobj(v) or isinstance(lam, complex) or np.iscomplexobj(lam)
            or (x0 is not None and np.iscomplexobj(x0)))
    dtype = complex if cplx else float
    out_shape = v.shape
    if T == 0:
        return np.zeros(out_shape, dtype)
    vv = v.reshape(-1, T)
    c = vv.shape[0]
    w = np.zeros((c, T), dtype)  # x[k] = sum_{l<=k} lam^(k-l) w[l]: w[0] = x0, w[k] = v[k-1]
    if x0 is not None:
        w[:, 0] = np.broadcast_to(np.asarray(x0, dtype).reshape(-1), (c,))
    w[:, 1:] = vv[:, :-1]
    lam = complex(lam) if cplx else float(np.real(lam))
    mag = abs(lam)
    if mag == 0.0:
        return w.reshape(out_shape)
    lm = abs(np.log(mag))
    B = T if lm < 230.0 / T else max(1, int(230.0 / lm))  # |lam|^(+-B) <= 1e100
    nb = -(-T // B)
    if nb * B != T:
        w = np.concatenate([w, np.zeros((c, nb * B - T), dtype)], axis=1)
    j = np.arange(B)
    loglam = np.log(lam + 0j) if (cplx or lam < 0) else np.log(lam)
    up = np.exp(j * loglam)  # lam^j
    if not cplx:
        up = up.real
    X = w.reshape(c, nb, B) / up  # lam^-j w
    np.cumsum(X, axis=2, out=X)
    X *= up  # within-block responses from rest
    if nb > 1:
        e = X[:, :, B - 1]  # block-end values from rest
        Lb = lam ** B if not cplx else np.exp(B * loglam)
        E = e.copy()  # E_b = x at the end of block b = Lb E_{b-1} + e_b
        if abs(Lb) < 1e-17:
            E[:, 1:] += Lb * e[:, :-1]
        else:
            for b in range(1, nb):
                E[:, b] += Lb * E[:, b - 1]
        X[:, 1:, :] += (lam * up)[None, None, :] * E[:, :-1, None]  # lam^(j+1) x[bB - 1]
    return X.reshape(c, nb * B)[:, :T].reshape(out_shape)
