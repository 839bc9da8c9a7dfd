"""Sparse identification (SINDy) of disturbance roll-moment models.

Implements the disturbance-model identification of the SACCON roll paper
(saccon-roll-feedforward-sindy, sec. 4.1): the roll-moment coefficient obeys

    dC_l/dt = Θ(C_l, φ, φ̇, φ̈) ξ                                    (eqs. 1-5)

with a candidate library Θ (eq. 6: C_l, φC_l, φφ̇, φφ̈, φ̇φ̈, φ, φ̇, φ̈) and a
sparse ξ found by sequentially thresholded least squares (STLSQ, Fig. 5:
least squares, drop |ξ_i| < λ, refit on the survivors, repeat).  The regression
target is the *derivative* dC_l/dt (eq. 5), not C_l itself; ``derivative=False``
gives the algebraic variant Y = C_l for other uses.

The STLSQ iteration and the smoothed finite-difference derivative are
pysindy's (``pysindy.STLSQ``, ``pysindy.SmoothedFiniteDifference``); this module
only builds Θ from named feature columns, runs the threshold sweep and scores
the result.  The sweep runs pysindy's STLSQ iteration step for step with its
regressions (sklearn's) computed once per support and shared between thresholds
(:func:`_stlsq_sweep`; bit-identical to one ``pysindy.STLSQ`` fit per threshold,
:func:`_stlsq`, which the tests compare it with).

Units: time in s; the published coefficients (eqs. 9-10) are consistent with
φ in rad, φ̇ in rad/s, φ̈ in rad/s² (with degrees C_l would be O(10)).

Note on the paper: eq. 8 lists 7 coefficients for the 8 terms of eq. 6; read
together with eq. 9 it is [C_l, φC_l, φφ̇, φφ̈, φ̇φ̈, φ̇, φ̈] with the φ entry
missing, i.e. eq. 9 is -0.9114 C_l - 0.0208 φ̇ - 0.0028 φ̈.
"""

import re
import warnings
from dataclasses import dataclass, field

import numpy as np

from gustcli.errors import InputError, NumericalError

__all__ = [
    "SindyResult",
    "parse_term",
    "build_library",
    "fit_sindy",
    "simulate_sindy",
    "correlation",
]

_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_FACTOR_RE = re.compile(rf"^\s*(?:(?P<name>{_NAME})|(?P<one>1))\s*(?:\^\s*(?P<pow>\d+))?\s*$")


@dataclass(frozen=True)
class SindyResult:
    """Sparse model ``Y = Θ ξ`` identified by :func:`fit_sindy`.

    Attributes
    ----------
    terms : list of str
        Library terms, in the order given (the columns of Θ).
    coef : ndarray, shape (K,)
        Coefficient of each term (0 for eliminated terms), in units of
        Y per unit of the term.
    threshold : float
        STLSQ threshold λ of the selected model.
    r2 : float
        Coefficient of determination of ``Θ ξ`` vs Y on the training data.
    correlation : float
        Pearson correlation of ``Θ ξ`` vs Y on the training data.
    info : dict
        ``target`` ("d/dt" or "value"), ``target_name``, ``n_samples``,
        ``sweep`` (list of dicts threshold, r2, rss, n_active, when a sweep ran),
        ``criterion``, ``smooth_window`` (samples, derivative only).
    """

    terms: list
    coef: np.ndarray
    threshold: float
    r2: float
    correlation: float
    info: dict = field(default_factory=dict)

    def active(self):
        """Return ``{term: coefficient}`` for the non-zero coefficients."""
        return {t: float(c) for t, c in zip(self.terms, self.coef) if c != 0.0}

    def predict(self, features, target=None):
        """Evaluate ``Θ ξ`` for new data.

        Parameters
        ----------
        features : dict of str to ndarray, shape (T,)
        target : ndarray, shape (T,), optional
            Values of the target quantity, needed when the library contains
            the target (``info["target_name"]``).

        Returns
        -------
        yhat : ndarray, shape (T,)
        """
        cols = dict(features)
        if target is not None:
            cols[self.info.get("target_name", "Cl")] = np.asarray(target, float)
        theta = build_library(cols, self.terms)
        return theta @ self.coef


def parse_term(term, available):
    """Parse one library term into ``[(name, power), ...]`` without eval.

    Grammar: ``factor ('*' factor)*`` with ``factor = NAME ['^' INT] | '1'``.

    Parameters
    ----------
    term : str
        E.g. ``"phi*phidot"``, ``"phi^2"``, ``"1"``.
    available : iterable of str
        Feature names that may appear.

    Returns
    -------
    factors : list of (str, int)
        Empty for the constant term ``"1"``.

    Raises
    ------
    InputError
        Malformed term or unknown feature name.
    """
    available = list(available)
    if not isinstance(term, str) or not term.strip():
        raise InputError(f"library term {term!r} is empty or not a string; expected e.g. 'phi*phidot'")
    factors = []
    for part in term.split("*"):
        m = _FACTOR_RE.match(part)
        if m is None:
            raise InputError(
                f"library term {term!r}: cannot parse factor {part!r}; expected "
                "names joined by '*', each optionally raised to '^<int>', or '1'"
            )
        power = int(m.group("pow")) if m.group("pow") is not None else 1
        if power < 1:
            raise InputError(f"library term {term!r}: power must be an integer >= 1, got {power}")
        if m.group("one") is not None:
            continue
        name = m.group("name")
        if name not in available:
            raise InputError(
                f"library term {term!r}: unknown feature {name!r}; available features: "
                + ", ".join(sorted(available))
            )
        factors.append((name, power))
    return factors


def build_library(features, library):
    """Candidate matrix Θ (eq. 6) from named feature columns.

    Parameters
    ----------
    features : dict of str to array_like, shape (T,)
    library : list of str
        Terms, see :func:`parse_term`.

    Returns
    -------
    theta : ndarray, shape (T, K)
    """
    if not features:
        raise InputError("features is empty; expected a dict of name -> array (T,)")
    cols = {k: np.asarray(v, dtype=float).reshape(-1) for k, v in features.items()}
    T = {v.size for v in cols.values()}
    if len(T) != 1:
        raise InputError(
            "features have different lengths "
            + ", ".join(f"{k}={v.size}" for k, v in cols.items())
            + "; expected all (T,)"
        )
    T = T.pop()
    out = np.empty((T, len(library)))
    for j, term in enumerate(library):
        col = np.ones(T)
        for name, power in parse_term(term, cols):
            col = col * cols[name] ** power
        out[:, j] = col
    return out


def _segments(t, segment):
    """Index arrays of the contiguous segments (runs) of the data."""
    if segment is None:
        return [np.arange(t.size)]
    seg = np.asarray(segment).reshape(-1)
    if seg.size != t.size:
        raise InputError(f"segment has {seg.size} samples; expected {t.size} like t")
    cut = np.flatnonzero(seg[1:] != seg[:-1]) + 1
    return np.split(np.arange(t.size), cut)


def _r2(y, yhat):
    ss_tot = np.sum((y - y.mean()) ** 2)
    if ss_tot == 0.0:
        raise NumericalError("target has zero variance; R² is undefined")
    return 1.0 - np.sum((y - yhat) ** 2) / ss_tot


def _stlsq(theta, y, threshold, scale):
    """pysindy's ``STLSQ(threshold, alpha=0, max_iter=50, unbias=True).fit`` on Θ and Y (scaled), one threshold."""
    import pysindy as ps  # heavy import kept local

    cs, ys = _stlsq_scales(theta, y, scale)
    # Fig. 5: plain least squares + hard threshold + refit (alpha=0: no ridge,
    # unbias=True: final refit is ordinary least squares on the support).
    opt = ps.STLSQ(threshold=float(threshold), alpha=0.0, max_iter=50, unbias=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pysindy warns on convergence / all-zero
        opt.fit(theta / cs, (y / ys)[:, None])
    return np.asarray(opt.coef_, dtype=float).reshape(-1) * ys / cs


def _stlsq_scales(theta, y, scale):
    """Column scales of Θ and the scale of Y for the threshold rule ``scale`` (see :func:`fit_sindy`)."""
    if scale == "rms":
        # threshold on the relative contribution ξ_i·rms(Θ_i)/rms(Y) (unit-free);
        # pysindy's own normalize_columns uses the L2 norm, which grows with T.
        cs = np.sqrt(np.mean(theta**2, axis=0))
        cs[cs == 0.0] = 1.0
        ys = np.sqrt(np.mean(y**2)) or 1.0
    else:  # "raw": the paper's literal rule |ξ_i| < λ (Fig. 5)
        cs, ys = np.ones(theta.shape[1]), 1.0
    return cs, ys


def _stlsq_sweep(theta, y, thresholds, scale):
    """:func:`_stlsq` for every threshold of a sweep, each regression computed once per support.

    The iteration is pysindy's ``STLSQ`` (optimizers/stlsq.py, base.py) with ``alpha=0``, ``max_iter=50``,
    ``unbias=True`` and no column normalisation, step for step: a least-squares start (only its non-zero
    pattern is read, by the first convergence test), then per iteration sklearn's ``ridge_regression(Θ_S, Y, 0)``
    on the current support ``S``, the hard threshold ``|ξ_i| >= λ`` and the stop tests (nothing removed, or the
    support unchanged); then ``ind = |ξ| > 1e-14`` and the unbiasing refit ``LinearRegression(fit_intercept=False)``
    on ``Θ_ind``.  Every regression is a function of the (scaled) Θ, Y and the support only, so a sweep, whose
    thresholds mostly share supports, fits each support once (the same calls on the same arrays: the same
    bits as one pysindy fit per threshold; ``tests/unit/ident/test_sindy.py`` compares the two).

    Returns
    -------
    coefs : list of ndarray, shape (K,)
        Coefficients per threshold, in the order of ``thresholds``, in units of Y per unit term.
    """
    from sklearn.linear_model import LinearRegression, ridge_regression

    cs, ys = _stlsq_scales(theta, y, scale)
    x = np.copy(theta / cs)  # what pysindy's fit regresses on (x_normed, C order)
    yy = (y / ys)[:, None]
    K = x.shape[1]
    ridge, refit = {}, {}

    def regress(memo, mask, fit):
        key = mask.tobytes()
        if key not in memo:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                memo[key] = fit(x[:, mask], yy[:, 0])
        return memo[key]

    start = np.linalg.lstsq(x, yy, rcond=None)[0].T.reshape(-1)  # base.fit's initial guess (history_[0])
    out = []
    for lam in np.asarray(thresholds, dtype=float).reshape(-1):
        ind = np.ones(K, dtype=bool)
        prev, opt = start, np.zeros(K)
        for _ in range(50):
            if not ind.any():  # every term eliminated
                opt = np.zeros(K)
                break
            c = np.zeros(K)
            c[ind] = regress(ridge, ind, lambda a, b: ridge_regression(a, b, 0.0))
            ind = np.abs(c) >= float(lam)
            c[~ind] = 0
            opt = c
            if ind.sum() == K or all(bool(i) == bool(j) for i, j in zip(opt, prev)):
                break
            prev = opt
        keep = np.abs(opt) > 1e-14
        coef = np.zeros(K)
        if keep.any():
            coef[keep] = regress(refit, keep, lambda a, b: LinearRegression(fit_intercept=False).fit(a, b).coef_)
        out.append(coef * ys / cs)
    return out


def fit_sindy(
    t,
    features,
    target,
    library,
    *,
    threshold=None,
    thresholds=None,
    derivative=True,
    target_name="Cl",
    segment=None,
    smooth_s=0.025,
    scale="rms",
    rss_tol=0.05,
):
    """Identify a sparse model of a target (or its derivative) with STLSQ.

    Parameters
    ----------
    t : array_like, shape (T,)
        Time [s], uniformly sampled and increasing within each segment.
    features : dict of str to array_like, shape (T,)
        Named input columns, e.g. ``{"phi": ..., "phidot": ..., "phiddot": ...}``
        (rad, rad/s, rad/s²).
    target : array_like, shape (T,)
        Measured target, e.g. C_l [-].  With ``derivative=True`` it is also
        available to the library under ``target_name`` (eq. 6: C_l, φC_l).
    library : list of str
        Candidate terms, e.g. ``["Cl", "phi*Cl", "phi*phidot", "phi", "1"]``.
    threshold : float, optional
        STLSQ threshold λ (meaning set by ``scale``).
    thresholds : array_like, optional
        Threshold sweep (the λ loop of Fig. 5), used when ``threshold`` is
        None.  Selection criterion: the sparsest model (largest λ) whose
        training residual sum of squares is at most ``(1 + rss_tol)`` times
        the smallest RSS of the sweep.  If both are None the sweep is
        ``geomspace(1e-5, 1, 26)`` (scale "rms") or that times max|ξ_LS|
        (scale "raw").
    derivative : bool, default True
        True: Y = d(target)/dt (eq. 5, the paper); False: Y = target.
    target_name : str, default "Cl"
        Name under which the target enters the library (derivative only).
    segment : array_like, shape (T,), optional
        Run labels for concatenated records (the paper concatenates the
        0.5-2 Hz runs); derivatives are computed per run.
    smooth_s : float, default 0.025
        Savitzky-Golay window [s] (cubic) of the smoothed finite-difference
        derivative; the smoothed target also forms the library columns, and a
        half window at each run end is left out of the regression.
    scale : {"rms", "raw"}, default "rms"
        "raw": eliminate terms with |ξ_i| < λ, the paper's literal rule
        (unit-dependent: a tiny column such as φC_l keeps a large ξ_i).
        "rms": eliminate terms whose relative contribution
        |ξ_i|·rms(Θ_i)/rms(Y) < λ.
    rss_tol : float, default 0.05
        Relative RSS tolerance of the sweep criterion.

    Returns
    -------
    SindyResult

    Raises
    ------
    InputError
        Bad shapes, unknown library terms, non-uniform time, bad thresholds.
    NumericalError
        Zero-variance target.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    y_raw = np.asarray(target, dtype=float).reshape(-1)
    if t.size < 10:
        raise InputError(f"t has {t.size} samples; expected at least 10")
    if y_raw.size != t.size:
        raise InputError(f"target has {y_raw.size} samples; expected {t.size} like t")
    if not isinstance(library, (list, tuple)) or not library:
        raise InputError("library must be a non-empty list of term strings, e.g. ['phi', 'phi*phidot']")
    if len(set(library)) != len(library):
        raise InputError(f"library has duplicate terms: {list(library)}")
    feats = {}
    for k, v in dict(features).items():
        a = np.asarray(v, dtype=float).reshape(-1)
        if a.size != t.size:
            raise InputError(f"feature {k!r} has {a.size} samples; expected {t.size} like t")
        if not np.all(np.isfinite(a)):
            raise InputError(f"feature {k!r} contains NaN/inf; expected finite values")
        feats[k] = a
    if not np.all(np.isfinite(y_raw)) or not np.all(np.isfinite(t)):
        raise InputError("t/target contain NaN/inf; expected finite values")
    if scale not in ("rms", "raw"):
        raise InputError(f"scale={scale!r}; expected 'rms' or 'raw'")
    if derivative and target_name in feats:
        raise InputError(f"feature name {target_name!r} clashes with target_name; rename one")

    segs = _segments(t, segment)
    keep = np.ones(t.size, dtype=bool)
    if derivative:
        import pysindy as ps

        y = np.empty_like(y_raw)
        y_s = np.empty_like(y_raw)
        windows = []
        for idx in segs:
            ts = t[idx]
            dts = np.diff(ts)
            if idx.size < 10 or np.any(dts <= 0) or np.ptp(dts) > 1e-3 * dts.mean():
                raise InputError(
                    "t must be uniformly sampled and increasing within each segment "
                    "(pass segment= for concatenated runs)"
                )
            w = max(5, int(round(smooth_s / dts.mean())) | 1)  # odd window [samples]
            if 2 * w >= idx.size:
                raise InputError(
                    f"segment of {idx.size} samples is too short for smooth_s={smooth_s} s "
                    f"({w} samples); expected at least {2 * w} samples per segment"
                )
            windows.append(w)
            d = ps.SmoothedFiniteDifference(
                smoother_kws={"window_length": w, "polyorder": 3}, save_smooth=True
            )
            y[idx] = np.asarray(d(y_raw[idx][:, None], ts)).reshape(-1)
            y_s[idx] = np.asarray(d.smoothed_x_).reshape(-1)
            keep[idx[: w // 2]] = False
            keep[idx[idx.size - w // 2 :]] = False
        feats[target_name] = y_s
        info = {"target": "d/dt", "smooth_window": int(max(windows))}
    else:
        y = y_raw
        info = {"target": "value"}
    info.update(target_name=target_name, n_samples=int(keep.sum()))

    theta_all = build_library(feats, list(library))
    theta, yk = theta_all[keep], y[keep]

    if threshold is not None:
        if not np.isfinite(threshold) or threshold < 0:
            raise InputError(f"threshold={threshold!r}; expected a finite float >= 0")
        coef = _stlsq_sweep(theta, yk, [threshold], scale)[0]
        lam = float(threshold)
        info["criterion"] = "fixed threshold"
    else:
        if thresholds is None:
            thresholds = np.geomspace(1e-5, 1.0, 26)
            if scale == "raw":
                xi_ls = np.linalg.lstsq(theta, yk, rcond=None)[0]
                thresholds = thresholds * np.max(np.abs(xi_ls))
        thr = np.sort(np.asarray(thresholds, dtype=float).reshape(-1))
        if thr.size == 0 or not np.all(np.isfinite(thr)) or np.any(thr < 0):
            raise InputError("thresholds must be a non-empty list of finite floats >= 0")
        sweep, scores = [], {}
        for lam_i, c in zip(thr, _stlsq_sweep(theta, yk, thr, scale)):
            key = c.tobytes()
            if key not in scores:  # thresholds with the same support give the same coefficients
                yhat = theta @ c
                scores[key] = (float(_r2(yk, yhat)), float(np.sum((yk - yhat) ** 2)))
            sweep.append({"threshold": float(lam_i), "r2": scores[key][0], "rss": scores[key][1],
                          "n_active": int(np.count_nonzero(c)), "coef": c})
        rss_min = min(s["rss"] for s in sweep)
        limit = (1.0 + rss_tol) * rss_min + 1e-12 * np.sum((yk - yk.mean()) ** 2)
        ok = [s for s in sweep if s["rss"] <= limit and s["n_active"] > 0]
        pick = ok[-1]  # largest threshold = sparsest within tolerance
        coef, lam = pick["coef"], pick["threshold"]
        info["sweep"] = [{k: v for k, v in s.items() if k != "coef"} for s in sweep]
        info["criterion"] = f"largest threshold with RSS <= (1 + {rss_tol:g}) min RSS"

    yhat = theta @ coef
    return SindyResult(
        terms=list(library),
        coef=coef,
        threshold=lam,
        r2=float(_r2(yk, yhat)),
        correlation=correlation(yk, yhat),
        info=info,
    )


def simulate_sindy(result, t, features, y0=0.0):
    """Integrate a derivative model ``dY/dt = Θ(Y, features) ξ`` (Fig. 6 estimate).

    Parameters
    ----------
    result : SindyResult
        A model fitted with ``derivative=True``.
    t : array_like, shape (T,)
        Output times [s], increasing.
    features : dict of str to array_like, shape (T,)
        Inputs, linearly interpolated between samples.
    y0 : float
        Initial value of the target.

    Returns
    -------
    y : ndarray, shape (T,)
    """
    from scipy.integrate import solve_ivp

    if result.info.get("target") != "d/dt":
        raise InputError("simulate_sindy needs a model fitted with derivative=True")
    t = np.asarray(t, dtype=float).reshape(-1)
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise InputError("t must be strictly increasing with at least 2 samples [s]")
    name = result.info.get("target_name", "Cl")
    feats = {k: np.asarray(v, float).reshape(-1) for k, v in features.items()}
    # dY/dt = Σ_q a_q(t) Y^q with a_q(t) = Σ_{terms with Y^q} ξ_j · (feature product)_j
    a_q = {}
    for c, term in zip(result.coef, result.terms):
        if c == 0.0:
            continue
        fac = parse_term(term, list(feats) + [name])
        q = sum(pw for nm, pw in fac if nm == name)
        col = build_library(feats, ["*".join(f"{nm}^{pw}" for nm, pw in fac if nm != name) or "1"])[:, 0]
        a_q[q] = a_q.get(q, 0.0) + c * col
    powers = sorted(a_q)
    coefs = np.stack([a_q[q] for q in powers]) if powers else np.zeros((0, t.size))

    def rhs(tt, yy):
        k = min(max(np.searchsorted(t, tt) - 1, 0), t.size - 2)  # linear interpolation
        w = (tt - t[k]) / (t[k + 1] - t[k])
        a = (1 - w) * coefs[:, k] + w * coefs[:, k + 1]
        return [float(sum(ai * yy[0] ** q for ai, q in zip(a, powers)))]

    sol = solve_ivp(rhs, (t[0], t[-1]), [float(y0)], t_eval=t, rtol=1e-8, atol=1e-12,
                    max_step=10 * float(np.min(np.diff(t))))
    if not sol.success:
        raise NumericalError(f"simulate_sindy: integration failed ({sol.message})")
    return sol.y[0]


def correlation(y, yhat):
    """Pearson correlation coefficient (the paper's validation measure, sec. 4.1).

    Parameters
    ----------
    y, yhat : array_like, shape (T,)

    Returns
    -------
    r : float
        In [-1, 1]; the paper reports 0.9926 (1.5 Hz periodic) and 0.9253
        (pseudo-random) for eq. 9.
    """
    y = np.asarray(y, dtype=float).reshape(-1)
    yhat = np.asarray(yhat, dtype=float).reshape(-1)
    if y.size != yhat.size or y.size < 2:
        raise InputError(f"y and yhat have {y.size} and {yhat.size} samples; expected equal lengths >= 2")
    sy, sh = np.std(y), np.std(yhat)
    if sy == 0.0 or sh == 0.0:
        raise NumericalError("correlation: zero-variance signal; Pearson r is undefined")
    return float(np.mean((y - y.mean()) * (yhat - yhat.mean())) / (sy * sh))
