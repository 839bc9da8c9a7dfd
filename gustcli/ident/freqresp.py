"""Frequency responses of discrete-time state-space models with input delays.

The model convention used throughout gustcli (identify issue):
``x[k+1] = A x[k] + B u[k-d]``, ``y[k] = C x[k] + D u[k-d]`` with one delay
``d_j`` (samples) per input column ``j``.  Its frequency response is
``G(e^{jωT}) = (C (zI - A)^{-1} B + D) · diag(z^{-d_j})``.
"""

import numpy as np

__all__ = ["freqresp_ss", "freqresp_modelset"]


def freqresp_ss(A, B, C, D, dt, freq_hz, delay=None):
    """Frequency response of one discrete model.

    Parameters
    ----------
    A, B, C, D : array_like, shapes (n, n), (n, m), (p, n), (p, m)
    dt : float
        Sampling period [s].
    freq_hz : array_like, shape (F,)
        Frequencies [Hz], below Nyquist.
    delay : array_like of int, shape (m,), optional
        Input delays [samples].

    Returns
    -------
    G : ndarray, complex, shape (F, p, m)
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    D = np.asarray(D, dtype=float)
    freq_hz = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    n = A.shape[0]
    z = np.exp(1j * 2.0 * np.pi * freq_hz * dt)  # (F,)
    if n:
        zI_A = z[:, None, None] * np.eye(n)[None] - A[None]
        X = np.linalg.solve(zI_A, np.broadcast_to(B, (z.size,) + B.shape))
        G = C[None] @ X + D[None]
    else:
        G = np.broadcast_to(D, (z.size,) + D.shape).astype(complex)
    if delay is not None:
        d = np.asarray(delay, dtype=float).reshape(-1)
        G = G * z[:, None, None] ** (-d[None, None, :])
    return G


def freqresp_modelset(A, B, C, D, dt, freq_hz, delay=None):
    """Frequency responses of a model set stored as stacked arrays.

    Parameters
    ----------
    A, B, C, D : array_like, shapes (N, n, n), (N, n, m), (N, p, n), (N, p, m)
    dt : float
        Sampling period [s], shared by the set.
    freq_hz : array_like, shape (F,)
        Frequencies [Hz].
    delay : array_like of int, shape (N, m), optional
        Input delays [samples] per model.

    Returns
    -------
    G : ndarray, complex, shape (N, F, p, m)
    """
    A = np.asarray(A, dtype=float)
    N = A.shape[0]
    out = []
    for i in range(N):
        d = None if delay is None else np.asarray(delay)[i]
        out.append(freqresp_ss(A[i], B[i], C[i], D[i], dt, freq_hz, d))
    # an empty set keeps the documented (0, F, p, m): p and m from D's trailing shape (was (0, F, 0, 0))
    return np.stack(out) if out else np.zeros((0, np.size(freq_hz)) + np.shape(D)[1:], complex)
