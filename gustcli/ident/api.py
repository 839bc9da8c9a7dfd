"""Identification of one run: delays, subspace initialisation, PEM refinement.

Pipeline of :func:`identify_run` (model convention of
:mod:`gustcli.ident.freqresp`: ``x[k+1] = A x[k] + B u[k-d]``,
``y[k] = C x[k] + D u[k-d] (+ means)``):

1. validate inputs, remove means (``u_mean``, ``y_mean``), scale to unit std;
2. estimate per-input delays (:func:`gustcli.ident.delay.estimate_delays`)
   unless given, and shift the inputs.  ``estimate_delays`` returns ``nk``,
   the number of leading zero impulse-response samples.  By default the model
   is *strictly proper* (``D = 0``, as the crosswind paper's eqs. 18-19 and
   22-23: ``x(k+1) = A x(k) + b u(k - n0)``, ``y = c^T x``), whose first
   non-zero Markov parameter ``C B`` sits at lag ``d + 1``: the delay is
   ``d = nk - 1``.  With ``strictly_proper=False`` ``D`` is free and ``d = nk``;
3. split: the first ``1 - holdout`` of the run estimates, the rest validates;
4. PO-MOESP subspace model (order given or chosen by SV gap + validation fit),
   ``D`` fixed at 0 in its least-squares step if strictly proper;
5. output-error PEM refinement (:func:`gustcli.ident.pem.pem_refine`; ``D`` not
   a parameter if strictly proper), kept only
   if stable and not worse on the validation data;
6. validation fit per output (MATLAB ``compare`` NRMSE) on the hold-out part,
   simulated from the estimated initial state through the whole run.
"""

import contextlib
from dataclasses import dataclass, field

import numpy as np

from gustcli.errors import IdentificationError, InputError
from gustcli.ident.delay import estimate_delays, shift_inputs
from gustcli.ident.freqresp import freqresp_ss
from gustcli.ident.pem import ModalModel, fit_percent, modal_to_ss, pem_refine, simulate_modal
from gustcli.ident.subspace import default_horizon, moesp_observability, select_order, subspace_fit

__all__ = ["IdentifiedModel", "identify_run", "simulate_model", "fit_percent"]


@dataclass(frozen=True, eq=False)
class IdentifiedModel:
    """A discrete model identified from one run.

    Attributes
    ----------
    A, B, C, D : ndarray, shapes (n, n), (n, m), (p, n), (p, m)
        Real state-space matrices in physical units, acting on deviations
        ``u - u_mean`` and producing ``y - y_mean`` (inputs delayed by ``delay``).
        ``D`` is exactly zero for a strictly proper model (``info["strictly_proper"]``).
    dt : float
        Sampling period [s].
    delay : ndarray of int, shape (m,)
        Input delays ``d`` [samples] of ``x[k+1] = A x[k] + B u[k-d]``,
        ``y[k] = C x[k] + D u[k-d]``.
    u_mean : ndarray, shape (m,)
    y_mean : ndarray, shape (p,)
        Output equilibrium: sample mean plus the offset fitted jointly with the
        model (the sample mean of a finite record of lightly damped dynamics
        is not exactly the equilibrium).
    fit : ndarray, shape (p,)
        Validation fit [%] per output (hold-out part; estimation part if
        ``holdout == 0``).
    order : int
    singular_values : ndarray, shape (s*p,)
        Normalised singular values of the MOESP ``L32`` block.
    x0 : ndarray, shape (n,)
        Estimated state at sample ``info["x0_index"]`` (= ``max(delay)``).
    info : dict
        Diagnostics: ``y_sample_mean``, ``x0_index``, ``n_est``, ``horizon``, ``order_scores``,
        ``fit_subspace``, ``fit_estimation``, ``pem`` (optimiser info or None),
        ``pem_used``, ``delay_estimated``, ``strictly_proper``, ``nk`` (leading
        zero impulse-response samples per input from the delay scan; None if
        ``delays`` were given).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    delay: np.ndarray
    u_mean: np.ndarray
    y_mean: np.ndarray
    fit: np.ndarray
    order: int
    singular_values: np.ndarray
    x0: np.ndarray
    info: dict = field(default_factory=dict)

    def freqresp(self, freq_hz):
        """Frequency response including delays, shape (F, p, m)."""
        return freqresp_ss(self.A, self.B, self.C, self.D, self.dt, freq_hz, self.delay)


def simulate_model(model, u, *, x0=None, start=0):
    """Simulate an :class:`IdentifiedModel` on an input record.

    Vectorised (modal form, one ``lfilter`` per mode).  Delayed inputs that
    fall before the record are taken equal to ``u_mean``.

    Parameters
    ----------
    model : IdentifiedModel
    u : array_like, shape (T, m)
        Inputs in physical units.
    x0 : array_like, shape (n,), optional
        State at sample ``start`` (default zero).
    start : int
        First simulated sample; inputs before it still feed the delays.
        ``simulate_model(model, u, x0=model.x0, start=model.info["x0_index"])``
        reproduces the identification run's model output.

    Returns
    -------
    y : ndarray, shape (T - start, p)
        Model output [physical units] for samples ``start .. T-1``.
    """
    u = np.asarray(u, dtype=float)
    if u.ndim == 1:
        u = u[:, None]
    if u.ndim != 2 or u.shape[1] != model.B.shape[1]:
        raise InputError(f"u must have shape (T, {model.B.shape[1]}); got {u.shape}")
    if not (isinstance(start, (int, np.integer)) and 0 <= start < u.shape[0]):
        raise InputError(f"start must be an int in [0, {u.shape[0]}); got {start!r}")
    if x0 is not None and np.shape(x0) != (model.A.shape[0],):
        raise InputError(f"x0 must have shape ({model.A.shape[0]},); got {np.shape(x0)}")
    ud = shift_inputs(u - model.u_mean, model.delay)[start:]
    return _simulate_ss(model.A, model.B, model.C, model.D, ud, x0) + model.y_mean


def _simulate_ss(A, B, C, D, ud, x0=None):
    """Simulate a real (A, B, C, D) by diagonalisation (vectorised)."""
    n = A.shape[0]
    if n == 0:
        return ud @ D.T
    w, V = np.linalg.eig(A)
    Vi = np.linalg.inv(V)
    mod = ModalModel(lam=w.astype(complex), pair=np.zeros(n, bool), bt=Vi @ B,
                     ct=C @ V, D=D, off=np.zeros(D.shape[0]),
                     xi0=Vi @ (np.zeros(n) if x0 is None else np.asarray(x0, float)))
    xi_y = simulate_modal(mod, ud)  # real part taken inside (fac=1, complex ct/bt)
    return xi_y


def _blas_threads(n):
    """Context limiting BLAS threads to ``n`` (threadpoolctl if available; no-op otherwise).

    The identification does many mid-sized BLAS products (Gram matrices of
    ~40 x 40 000 Jacobians, small Cholesky factorisations) for which OpenBLAS
    threading costs more than it gains, dramatically so on a loaded machine
    (measured 0.1 s -> 0.8 s with 2 threads on 2 busy cores).
    """
    if n is None:
        return contextlib.nullcontext()
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional dependency
        return contextlib.nullcontext()
    return threadpool_limits(limits=int(n), user_api="blas")


def _check_inputs(t, u, y, order, max_delay, holdout, delays, max_order):
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1:
        raise InputError(f"t must be 1-D (T,); got shape {t.shape}")
    if u.ndim == 1:
        u = u[:, None]
    if y.ndim == 1:
        y = y[:, None]
    T = t.size
    if u.ndim != 2 or u.shape[0] != T:
        raise InputError(f"u must have shape (T, m) with T={T}; got {u.shape}")
    if y.ndim != 2 or y.shape[0] != T:
        raise InputError(f"y must have shape (T, p) with T={T}; got {y.shape}")
    for name, a in (("t", t), ("u", u), ("y", y)):
        if not np.all(np.isfinite(a)):
            raise InputError(f"{name} contains NaN or infinite values; expected finite samples")
    if T < 3:
        raise InputError(f"run too short: {T} samples")
    dtv = np.diff(t)
    dt = float(np.median(dtv))
    if not dt > 0 or np.max(np.abs(dtv - dt)) > 1e-6 * dt:
        i = int(np.argmax(np.abs(dtv - dt))) if dt > 0 else 0
        raise InputError(f"t is not uniformly sampled (step {dtv[i]:g} s at sample {i + 1}, "
                         f"median step {dt:g} s); expected a constant sampling period")
    su = u.std(axis=0)
    for j in range(u.shape[1]):
        if su[j] <= 1e-12 * max(1.0, abs(u[:, j].mean())):
            raise InputError(f"input column {j} is constant; every input must be excited")
    sy = y.std(axis=0)
    for i in range(y.shape[1]):
        if sy[i] <= 1e-12 * max(1.0, abs(y[:, i].mean())):
            raise InputError(f"output column {i} is constant; expected a measured response")
    if isinstance(order, str):
        if order != "auto":
            raise InputError(f"order must be a positive int or 'auto'; got {order!r}")
    elif not (isinstance(order, (int, np.integer)) and order >= 1):
        raise InputError(f"order must be a positive int or 'auto'; got {order!r}")
    if not (isinstance(max_order, (int, np.integer)) and max_order >= 1):
        raise InputError(f"max_order must be a positive int; got {max_order!r}")
    if not (isinstance(max_delay, (int, np.integer)) and max_delay >= 0):
        raise InputError(f"max_delay must be a non-negative int; got {max_delay!r}")
    if not (0.0 <= float(holdout) < 0.9):
        raise InputError(f"holdout must be in [0, 0.9); got {holdout!r}")
    if delays is not None:
        d = np.asarray(delays)
        if d.shape != (u.shape[1],) or not np.all(d >= 0) or not np.all(d == np.round(d)):
            raise InputError(f"delays must be {u.shape[1]} non-negative integers; got {delays!r}")
    return t, u, y, dt


def identify_run(t, u, y, *, order="auto", max_delay=30, holdout=0.3, delays=None, pem=True,
                 max_order=10, seed=0, horizon=None, pem_max_iter=20, blas_threads=1,
                 strictly_proper=True):
    """Identify a delayed discrete state-space model from one run.

    Parameters
    ----------
    t : array_like, shape (T,)
        Uniform time stamps [s].
    u : array_like, shape (T, m)
        Inputs.
    y : array_like, shape (T, p)
        Outputs.
    order : int or "auto"
        Model order; "auto" picks from 1..``max_order`` (SV gap + validation fit).
    max_delay : int
        Largest input delay ``d`` scanned [samples].
    holdout : float
        Fraction of the run (its end) held out for validation, in [0, 0.9).
    delays : array_like of int, shape (m,), optional
        Known delays ``d`` [samples] in the chosen convention (see
        ``strictly_proper``); skips estimation.
    pem : bool
        Refine the subspace model by output-error PEM.
    max_order : int
        Largest order for ``order="auto"``.
    seed : int
        Seed for any randomised step (the algorithm is deterministic; kept
        for the stage contract).
    horizon : int, optional
        Hankel block rows (default :func:`gustcli.ident.subspace.default_horizon`).
    pem_max_iter : int
        Iteration budget of the PEM optimiser (Levenberg-Marquardt steps).
    blas_threads : int or None
        BLAS threads used during the call (restored afterwards; needs
        ``threadpoolctl``); ``None`` leaves the BLAS configuration alone.
    strictly_proper : bool
        True (default): fit ``D = 0`` (``y[k] = C x[k]``; papers' eqs. 18-19,
        22-23) and report ``d = nk - 1`` from the delay scan (``nk`` leading
        zero impulse-response samples).  False: free ``D`` and ``d = nk``.

    Returns
    -------
    IdentifiedModel

    Raises
    ------
    InputError
        Bad shapes, non-finite values, non-uniform ``t``, constant input or
        output column, run too short for the order/horizon, bad options.
    IdentificationError
        Named numerical failure (no response from an input, unstable model,
        direct feedthrough (``nk = 0``) with ``strictly_proper=True``...).
    """
    np.random.default_rng(seed)  # no randomness used; determinism by construction
    t, u, y, dt = _check_inputs(t, u, y, order, max_delay, holdout, delays, max_order)
    if blas_threads is not None and not (isinstance(blas_threads, (int, np.integer)) and blas_threads >= 1):
        raise InputError(f"blas_threads must be a positive int or None; got {blas_threads!r}")
    if not isinstance(strictly_proper, (bool, np.bool_)):
        raise InputError(f"strictly_proper must be True or False; got {strictly_proper!r}")
    with _blas_threads(blas_threads):
        return _identify(t, u, y, dt, order, max_delay, holdout, delays, pem, max_order, horizon,
                         pem_max_iter, bool(strictly_proper))


def _delays_from_scan(us, ys, max_delay, strictly_proper):
    """Delays ``d`` (and the scan's ``nk``) in the chosen convention."""
    extra = 1 if strictly_proper else 0  # d <= max_delay  <=>  nk <= max_delay + 1
    try:
        nk = estimate_delays(us, ys, max_delay + extra)
    except InputError as exc:
        raise InputError(f"run too short for delay estimation: {exc}") from None
    except IdentificationError as exc:
        if not strictly_proper:
            raise
        raise IdentificationError(f"{exc} (strictly proper model: delay d = nk - 1 <= max_delay="
                                  f"{max_delay})") from None
    if not strictly_proper:
        return nk.copy(), nk
    direct = np.flatnonzero(nk == 0)
    if direct.size:
        raise IdentificationError(
            f"input(s) {', '.join(str(int(j)) for j in direct)} act on the outputs in the same sample "
            f"(direct feedthrough, no leading zero in the impulse response), which a strictly proper "
            f"model (D = 0) cannot represent; pass strictly_proper=False to fit a free D")
    return nk - 1, nk


def _identify(t, u, y, dt, order, max_delay, holdout, delays, pem, max_order, horizon, pem_max_iter,
              strictly_proper=True):
    """Body of :func:`identify_run` on validated arrays."""
    T, m = u.shape
    p = y.shape[1]
    n_max = int(order) if order != "auto" else int(max_order)
    s = int(horizon) if horizon is not None else default_horizon(n_max, p)
    if s * p <= n_max:
        raise InputError(f"horizon {s} too small for order {n_max} with {p} outputs; need horizon*p > order")

    u_mean = u.mean(axis=0)
    y_mean = y.mean(axis=0)
    su = u.std(axis=0)
    sy = y.std(axis=0)
    us = (u - u_mean) / su
    ys = (y - y_mean) / sy

    ft = not strictly_proper
    if delays is None:
        delay, nk = _delays_from_scan(us, ys, max_delay, strictly_proper)
        estimated = True
    else:
        delay = np.asarray(delays, dtype=int)
        nk = None
        estimated = False
    k0 = int(delay.max()) if delay.size else 0
    ud = shift_inputs(us, delay)[k0:]
    yk = ys[k0:]
    N = yk.shape[0]
    n_est = int(round(N * (1.0 - float(holdout))))
    need = 2 * s * (m + p) + 2 * s + 10 * (n_max * (m + p + 1) + (p * m if ft else 0))
    if n_est < need:
        raise InputError(f"run too short for order {n_max}: {n_est} estimation samples "
                         f"(of {T}), need at least {need}")
    ue, ye = ud[:n_est], yk[:n_est]
    val = slice(n_est, N) if n_est < N else slice(0, N)

    Us, sv = moesp_observability(ue, ye, s)
    if order == "auto":
        n, scores = select_order(ue, ye, Us, sv, n_max,
                                 u_val=ud if n_est < N else None,
                                 y_val=yk if n_est < N else None, val_start=n_est, feedthrough=ft)
    else:
        n, scores = int(order), {}
    mod = subspace_fit(ue, ye, n, Us, sv, feedthrough=ft)
    fit_sub = fit_percent(yk[val], simulate_modal(mod, ud)[val])

    pem_info = None
    used = False
    if pem:
        try:
            cand, pem_info = pem_refine(mod, ue, ye, max_iter=pem_max_iter)
            fit_pem = fit_percent(yk[val], simulate_modal(cand, ud)[val])
            stable = np.all(np.abs(cand.lam) < 1.0)
            if stable and np.mean(fit_pem) >= np.mean(fit_sub) - 1e-9:
                mod, used = cand, True
            pem_info["stable"] = bool(stable)
        except IdentificationError as exc:
            pem_info = {"error": str(exc)}
    if not np.all(np.abs(mod.lam) < 1.0):
        raise IdentificationError(f"identified model is unstable (max |pole| = {np.abs(mod.lam).max():.6f})")

    yhat = simulate_modal(mod, ud)
    fit = fit_percent(yk[val], yhat[val])
    fit_est = fit_percent(ye, yhat[:n_est])
    A, Bs, Cs, Ds, x0 = modal_to_ss(mod)
    # undo the scaling: u_s = (u - u_mean)/su, y_s = (y - y_mean)/sy
    B = Bs / su[None]
    C = Cs * sy[:, None]
    D = Ds * sy[:, None] / su[None]
    y_mean = y_mean + sy * mod.off  # equilibrium output (sample mean + fitted offset)
    info = {"y_sample_mean": y.mean(axis=0), "x0_index": k0, "n_est": n_est + k0, "horizon": s,
            "order_scores": scores,
            "fit_subspace": fit_sub, "fit_estimation": fit_est, "pem": pem_info,
            "pem_used": used, "delay_estimated": estimated, "strictly_proper": strictly_proper,
            "nk": None if nk is None else nk.copy()}
    return IdentifiedModel(A=A, B=B, C=C, D=D, dt=dt, delay=delay.copy(), u_mean=u_mean,
                           y_mean=y_mean, fit=fit, order=int(n), singular_values=sv, x0=x0, info=info)
