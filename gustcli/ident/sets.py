"""Model sets: outlier flagging, nominal member and average response.

A *model set* is a family of ``N`` models of the same plant (one per run),
compared through their frequency responses on a common grid,
``G`` of shape (N, F, p, m) (e.g. from :func:`gustcli.ident.freqresp.freqresp_modelset`).

Statistics used
---------------
* Reference magnitude: the element-wise median over the set,
  ``M[f, i, j] = median_k |G[k, f, i, j]|``.
* Deviation of member ``k`` (:func:`deviation_statistic`): the RMS over the
  grid (all ``f``, ``i``, ``j``) of the log-magnitude deviation
  ``ln(|G_k| + floor) - ln(M + floor)`` [neper; ~ relative deviation when
  small], ``floor = 1e-6 max(M)`` guarding exact zeros.  The log makes a gain
  error count the same at every frequency, and the RMS (rather than a median
  over the grid) keeps a shifted resonance -- a large deviation over a
  narrow band -- visible: a member with resonances 40 % off scores ~0.4,
  while 1 % scatter of modal frequencies at zeta = 0.02 scores ~0.05.
* Nominal (:func:`nominal_index`): following the practice of averaging a
  family of identified models into one nominal (Saccon et al.), the nominal is
  the *inlier member closest to the inliers' mean (or median) complex response*
  in the relative distance ``sum |G_k - G_ref|^2 / sum |G_ref|^2``.  Choosing a
  member (a medoid) rather than refitting the averaged response keeps the
  nominal a genuine, minimal, stable state-space model of the identified order.
"""

import numpy as np

from gustcli.errors import InputError

__all__ = ["deviation_statistic", "flag_outliers", "average_response", "nominal_index"]


def _check_G(G):
    G = np.asarray(G)
    if G.ndim != 4 or G.shape[0] < 1:
        raise InputError(f"G must have shape (N, F, p, m) with N >= 1; got {G.shape}")
    if not np.all(np.isfinite(G)):
        raise InputError("G contains NaN or infinite values; expected finite frequency responses")
    return G.astype(complex)


def _check_outlier(outlier, N):
    if outlier is None:
        return np.zeros(N, dtype=bool)
    o = np.asarray(outlier)
    if o.shape != (N,) or o.dtype != bool:
        raise InputError(f"outlier must be a boolean array of shape ({N},); got {o.dtype} {o.shape}")
    if o.all():
        raise InputError("every model is flagged as an outlier; need at least one inlier")
    return o


def deviation_statistic(G):
    """RMS log-magnitude deviation of each member from the set median.

    Parameters
    ----------
    G : array_like, complex, shape (N, F, p, m)

    Returns
    -------
    dev : ndarray, shape (N,)
        RMS of ``ln|G_k| - ln median_k|G|`` over the grid [neper]
        (0.1 = typically ~10 % off the set's median magnitude).
    """
    G = _check_G(G)
    mag = np.abs(G)
    M = np.median(mag, axis=0)  # (F, p, m)
    floor = 1e-6 * max(float(M.max()), np.finfo(float).tiny)
    dl = np.log(mag + floor) - np.log(M + floor)[None]
    return np.sqrt(np.mean(dl.reshape(G.shape[0], -1) ** 2, axis=1))


def flag_outliers(G, threshold=0.2):
    """Flag members whose response departs from the set median.

    Parameters
    ----------
    G : array_like, complex, shape (N, F, p, m)
        Frequency responses of the set.
    threshold : float
        Maximum admissible :func:`deviation_statistic` [neper]; the default
        0.2 flags members typically ~20 % off the median magnitude.

    Returns
    -------
    outlier : ndarray, bool, shape (N,)
    """
    if not (np.isscalar(threshold) and float(threshold) > 0):
        raise InputError(f"threshold must be a positive number; got {threshold!r}")
    return deviation_statistic(G) > float(threshold)


def average_response(G, outlier=None, method="mean"):
    """Mean or median complex response over the inliers.

    Parameters
    ----------
    G : array_like, complex, shape (N, F, p, m)
    outlier : array_like of bool, shape (N,), optional
    method : {"mean", "median"}
        ``"median"`` takes real and imaginary parts separately.

    Returns
    -------
    Gref : ndarray, complex, shape (F, p, m)
    """
    G = _check_G(G)
    o = _check_outlier(outlier, G.shape[0])
    Gi = G[~o]
    if method == "mean":
        return Gi.mean(axis=0)
    if method == "median":
        return np.median(Gi.real, axis=0) + 1j * np.median(Gi.imag, axis=0)
    raise InputError(f"method must be 'mean' or 'median'; got {method!r}")


def nominal_index(G, outlier=None, method="median"):
    """Index of the nominal member of a model set.

    Parameters
    ----------
    G : array_like, complex, shape (N, F, p, m)
    outlier : array_like of bool, shape (N,), optional
        Members excluded from the reference and from the choice.
    method : {"median", "mean"} or int
        Reference response (:func:`average_response`), or an explicit member
        index (checked to be a valid inlier).

    Returns
    -------
    k : int
        Inlier minimising ``sum |G_k - G_ref|^2 / sum |G_ref|^2``.
    """
    G = _check_G(G)
    N = G.shape[0]
    o = _check_outlier(outlier, N)
    if isinstance(method, (int, np.integer)) and not isinstance(method, bool):
        k = int(method)
        if not 0 <= k < N:
            raise InputError(f"nominal index {k} out of range; expected 0..{N - 1}")
        if o[k]:
            raise InputError(f"nominal index {k} is flagged as an outlier; choose an inlier")
        return k
    if method not in ("median", "mean"):
        raise InputError(f"method must be 'median', 'mean' or an int; got {method!r}")
    Gref = average_response(G, o, method)
    d = np.sum(np.abs(G - Gref[None]) ** 2, axis=(1, 2, 3)) / max(np.sum(np.abs(Gref) ** 2), 1e-300)
    d[o] = np.inf
    return int(np.argmin(d))
