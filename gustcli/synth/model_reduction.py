"""Model reduction for the tdt2025 gust-load-alleviation designs.

Two reductions are used by the IAWTM control laws (iawtm-tdt2025-gla):

* :func:`harmonic_residualize` -- the NASA single-frequency steady-state
  reduction (paper eqs. 36-50): removed states ``r`` (aero lags, anti-aliasing
  filters, high structural modes) are replaced by their sinusoidal steady state
  at the gust frequency, ``r = K_z z + K_v v + K_w w``, with the gains solved
  from the Sylvester equations (46)-(48).  Exact at ``omega_g`` for the forced
  response, approximate elsewhere.
* :func:`multipoint_residualize` -- the same map with the feedback-path gains
  ``K_z, K_v`` fitted in least squares to the exact steady states at several
  frequencies (a band the loop acts in), ``K_w`` still exact at the gust
  frequency (issue 13: a design model valid over 0.5-12 Hz, not at one point).
* :func:`band_truncate` -- the Boeing "band of interest" reduction
  (Sec. IV.A.2, eqs. 25-26): modal decomposition, keep the modes whose natural
  frequency lies in the band, DC-matched residualisation of the others.

Both functions are pure numpy/scipy and return residuals of every solve.
"""

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from gustcli.errors import NumericalError

__all__ = [
    "harmonic_generator_pairs",
    "harmonic_generator_chain",
    "gust_generator",
    "sylvester_steady_state",
    "ReducedModel",
    "harmonic_residualize",
    "multipoint_residualize",
    "pair_phasors",
    "chain_phasors",
    "band_truncate",
]


def harmonic_generator_pairs(n, omega):
    """Generator ``G`` with ``dz/dt = G z`` for ``z = [q; qdot]`` at one frequency.

    Parameters
    ----------
    n : int
        Number of generalised coordinates (``z`` has ``2 n`` entries).
    omega : float
        Frequency [rad/s].

    Returns
    -------
    G : ndarray, shape (2n, 2n)
        ``[[0, I], [-omega^2 I, 0]]`` (paper eqs. 38-42: ``qddot = -omega^2 q``).
    """
    I = np.eye(n)
    Z = np.zeros((n, n))
    return np.block([[Z, I], [-omega**2 * I, Z]])


def harmonic_generator_chain(m, omega):
    """Generator for the actuator signal vector ``[delta; delta_dot; delta_ddot]``.

    Parameters
    ----------
    m : int
        Number of surfaces.
    omega : float
        Frequency [rad/s].

    Returns
    -------
    G : ndarray, shape (3m, 3m)
        ``d/dt [d, d', d''] = [d', d'', -omega^2 d']`` (paper eq. 42, actuator terms).
    """
    I = np.eye(m)
    Z = np.zeros((m, m))
    return np.block([[Z, I, Z], [Z, Z, I], [Z, -omega**2 * I, Z]])


def gust_generator(omega):
    """Gust disturbance generator ``A_w`` of paper eq. (63), shape (2, 2)."""
    return np.array([[0.0, 1.0], [-omega**2, 0.0]])


def sylvester_steady_state(A_rr, G, rhs):
    """Solve ``K G - A_rr K = rhs`` (paper eqs. 46-48) and return its residual.

    Parameters
    ----------
    A_rr : ndarray, shape (nr, nr)
        Dynamics of the removed states (must have no eigenvalue shared with ``G``).
    G : ndarray, shape (nz, nz)
        Generator of the signal the removed states are driven by.
    rhs : ndarray, shape (nr, nz)
        Coupling into the removed states.

    Returns
    -------
    K : ndarray, shape (nr, nz)
    residual : float
        ``||K G - A_rr K - rhs||_F / max(1, ||rhs||_F)``.
    """
    # scipy solves a X + X b = q; here a = -A_rr, b = G.
    K = sla.solve_sylvester(-A_rr, G, rhs)
    res = np.linalg.norm(K @ G - A_rr @ K - rhs) / max(1.0, np.linalg.norm(rhs))
    if not np.isfinite(res) or res > 1e-6:
        raise NumericalError(f"steady-state Sylvester solve failed (relative residual {res:.2e})")
    return K, float(res)


@dataclass
class ReducedModel:
    """Result of a reduction: ``dz = A z + B v + E w``, ``y = C z + D v + F w``.

    Attributes
    ----------
    A, B, E, C, D, F : ndarray
        Reduced matrices, shapes (nz,nz), (nz,nv), (nz,nw), (p,nz), (p,nv), (p,nw).
    keep : ndarray of int
        Indices (in the input model) of the kept states, in order.
    gains : dict[str, ndarray]
        Steady-state maps of the removed states (``K_z``, ``K_v``, ``K_w``).
    residuals : dict[str, float]
        Relative residual of every Sylvester solve.
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C: np.ndarray
    D: np.ndarray
    F: np.ndarray
    keep: np.ndarray
    gains: dict = field(default_factory=dict)
    residuals: dict = field(default_factory=dict)


def harmonic_residualize(A, B, E, C, D, F, remove, G_keep, G_v, G_w):
    """Single-frequency steady-state removal of states (paper eqs. 36-50).

    The model ``dx = A x + B v + E w``, ``y = C x + D v + F w`` is split into kept
    states ``z`` and removed states ``r``.  Assuming a sinusoidal steady state at
    one frequency (``dz = G_keep z``, ``dv = G_v v``, ``dw = G_w w``), the removed
    states follow ``r = K_z z + K_v v + K_w w`` with (eqs. 46-48)::

        K_z G_keep - A_rr K_z = A_rz
        K_v G_v    - A_rr K_v = B_r
        K_w G_w    - A_rr K_w = E_r

    and the reduced model is eqs. (49)-(50).

    Parameters
    ----------
    A, B, E : ndarray, shapes (n, n), (n, nv), (n, nw)
    C, D, F : ndarray, shapes (p, n), (p, nv), (p, nw)
    remove : array_like of int
        Indices of the states to remove.
    G_keep : ndarray, shape (n - nr, n - nr)
        Harmonic generator of the kept states (in kept order).
    G_v : ndarray, shape (nv, nv)
        Harmonic generator of the input signal ``v`` (e.g. actuator position,
        rate, acceleration, :func:`harmonic_generator_chain`).
    G_w : ndarray, shape (nw, nw)
        Disturbance generator (eq. 63).

    Returns
    -------
    ReducedModel
    """
    r, z, A_rr, A_rz, A_zr, A_zz = _partition(A, remove)
    Kz, rz = sylvester_steady_state(A_rr, G_keep, A_rz)  # eq. 46
    Kv, rv = sylvester_steady_state(A_rr, G_v, B[r])  # eq. 47
    Kw, rw = sylvester_steady_state(A_rr, G_w, E[r])  # eq. 48
    return _reduced(A_zz, A_zr, B, E, C, D, F, r, z, Kz, Kv, Kw,
                    {"sylvester_Kz": rz, "sylvester_Kv": rv, "sylvester_Kw": rw})


def _partition(A, remove):
    """Removed states ``r`` (sorted, unique), kept states ``z`` and the four blocks of ``A``."""
    A = np.asarray(A, float)
    r = np.asarray(sorted(set(int(i) for i in remove)), dtype=int)
    z = np.setdiff1d(np.arange(A.shape[0]), r)
    return r, z, A[np.ix_(r, r)], A[np.ix_(r, z)], A[np.ix_(z, r)], A[np.ix_(z, z)]


def _reduced(A_zz, A_zr, B, E, C, D, F, r, z, Kz, Kv, Kw, residuals):
    """The reduced model from the removed states' steady-state maps x_r = K_z x_z + K_v v + K_w w (eqs. 49-50)."""
    return ReducedModel(
        A=A_zz + A_zr @ Kz,  # eq. 49
        B=B[z] + A_zr @ Kv,
        E=E[z] + A_zr @ Kw,
        C=C[:, z] + C[:, r] @ Kz,  # eq. 50
        D=D + C[:, r] @ Kv,
        F=F + C[:, r] @ Kw,
        keep=z,
        gains={"K_z": Kz, "K_v": Kv, "K_w": Kw},
        residuals=residuals,
    )


def _phasor_fit(K_of, P_of, omegas):
    """Real ``K`` minimising ``sum_k ||K P(w_k) - K_k P(w_k)||_F^2`` (multi-point fit).

    ``K_of(w)`` is the exact single-frequency gain (eqs. 46-47) and ``P_of(w)`` the complex
    phasor basis of the generator's signal at ``w`` (columns: one unit-amplitude sinusoid or DC
    per signal), so ``K_k P(w_k)`` is the exact steady-state response of the removed states.
    Returns ``K`` and the relative fit error ``||K X - Y|| / ||Y||``.
    """
    X, Y = [], []
    for w in omegas:
        P = P_of(w)
        R = K_of(w) @ P
        X += [P.real, P.imag]
        Y += [R.real, R.imag]
    X, Y = np.hstack(X), np.hstack(Y)
    K = np.linalg.lstsq(X.T, Y.T, rcond=None)[0].T
    err = float(np.linalg.norm(K @ X - Y) / max(1e-300, np.linalg.norm(Y)))
    return K, err


def multipoint_residualize(A, B, E, C, D, F, remove, G_keep, G_v, G_w, P_keep, P_v, omegas):
    """Multi-point steady-state removal of states (eqs. 36-50 fitted over a band).

    As :func:`harmonic_residualize`, ``r = K_z z + K_v v + K_w w``, but ``K_z`` and ``K_v`` (the
    feedback path: kept states and surface signals) are the real least-squares fit of the exact
    single-frequency maps at every ``omegas[k]``::

        min  sum_k || K P(omega_k) - K(omega_k) P(omega_k) ||_F^2

    with ``P(omega)`` the phasors of the signal (e.g. ``[I; j omega I]`` for ``z = [q; qdot]``) and
    ``K(omega)`` the solution of eq. 46 / 47 with the generators at ``omega``.  With one frequency
    it reduces to the single-point method.  ``K_w`` (gust) is exact at the gust generator ``G_w``.

    Parameters
    ----------
    A, B, E, C, D, F, remove :
        As :func:`harmonic_residualize`.
    G_keep, G_v : callable
        ``omega -> generator`` of the kept states / surface signals at ``omega`` [rad/s].
    G_w : ndarray
        Gust generator (eq. 63) at the gust frequency.
    P_keep, P_v : callable
        ``omega -> complex phasor basis``, shapes (nz, k) / (nv, k').
    omegas : array_like
        Fit frequencies [rad/s].

    Returns
    -------
    ReducedModel
        ``residuals`` also holds ``fit_Kz`` / ``fit_Kv``: relative error of the fitted steady
        states over the grid (0 = exact at every point).
    """
    r, z, A_rr, A_rz, A_zr, A_zz = _partition(A, remove)
    res = {}

    def Kz_of(w):
        K, rr = sylvester_steady_state(A_rr, G_keep(w), A_rz)  # eq. 46 at w
        res["sylvester_Kz"] = max(res.get("sylvester_Kz", 0.0), rr)
        return K

    def Kv_of(w):
        K, rr = sylvester_steady_state(A_rr, G_v(w), B[r])  # eq. 47 at w
        res["sylvester_Kv"] = max(res.get("sylvester_Kv", 0.0), rr)
        return K

    om = np.asarray(omegas, float)
    Kz, res["fit_Kz"] = _phasor_fit(Kz_of, P_keep, om)
    Kv, res["fit_Kv"] = _phasor_fit(Kv_of, P_v, om)
    Kw, res["sylvester_Kw"] = sylvester_steady_state(A_rr, G_w, E[r])  # eq. 48
    return _reduced(A_zz, A_zr, B, E, C, D, F, r, z, Kz, Kv, Kw, res)


def pair_phasors(n, omega):
    """Phasors ``[I; j omega I]`` of ``z = [q; qdot]`` (unit modal amplitude), shape (2n, n)."""
    I = np.eye(n)
    return np.vstack([I, 1j * omega * I])


def chain_phasors(m, omega):
    """Phasors of ``v = [d; d'; d'']``: a sinusoid ``[I; j omega I; -omega^2 I]`` and DC ``[I; 0; 0]``."""
    I, Z = np.eye(m), np.zeros((m, m))
    return np.hstack([np.vstack([I, 1j * omega * I, -omega**2 * I]), np.vstack([I, Z, Z]).astype(complex)])


def band_truncate(A, B, C, D, band_hz, keep_states=None, method="residualize"):
    """Modal reduction to a frequency band with DC-matched residualisation.

    The state matrix is brought to block-diagonal real modal form (eigenvalues
    grouped by conjugate pairs).  Modes whose natural frequency ``|lambda|/2pi``
    lies inside ``band_hz`` are kept; the others are residualised so that the
    DC gain is preserved (the "band of interest" reduction of Sec. IV.A.2).

    Parameters
    ----------
    A, B, C, D : ndarray, shapes (n, n), (n, m), (p, n), (p, m)
    band_hz : (float, float)
        Kept band [Hz] of modal natural frequencies.
    keep_states : array_like of bool, shape (n,), optional
        States whose dominant modes are always kept (e.g. gust convection
        states); a mode is kept if its eigenvector has most of its weight on
        these states.
    method : {"residualize", "truncate"}
        "residualize": the removed modes' DC contribution is added to ``D``;
        "truncate": they are dropped and ``D`` is returned unchanged (the
        paper's eqs. 25-26 reduce A, B and C only).

    Returns
    -------
    Ar, Br, Cr, Dr : ndarray
        Reduced model (modal coordinates).
    info : dict
        ``kept_hz`` (natural frequencies kept), ``n_removed``.
    """
    A = np.asarray(A, float)
    n = A.shape[0]
    lam, V = np.linalg.eig(A)
    order = np.lexsort((lam.imag, np.abs(lam)))
    lam, V = lam[order], V[:, order]
    # real modal basis: for each conjugate pair use (Re v, Im v)
    cols, freqs, used = [], [], np.zeros(n, bool)
    for i in range(n):
        if used[i]:
            continue
        used[i] = True
        if abs(lam[i].imag) > 1e-9 * max(1.0, abs(lam[i])):
            tol = 1e-6 * max(1.0, abs(lam[i]))
            j = next(k for k in range(i + 1, n) if not used[k] and abs(lam[k] - lam[i].conj()) < tol)
            used[j] = True
            cols.append(np.column_stack([V[:, i].real, V[:, i].imag]))
            freqs += [abs(lam[i]) / (2 * np.pi)] * 2
        else:
            cols.append(V[:, i].real[:, None])
            freqs.append(abs(lam[i]) / (2 * np.pi))
    T = np.hstack(cols)
    freqs = np.asarray(freqs)
    Ti = np.linalg.inv(T)
    Am, Bm, Cm = Ti @ A @ T, Ti @ B, C @ T
    keep = (freqs >= band_hz[0]) & (freqs <= band_hz[1])
    if keep_states is not None:
        ks = np.asarray(keep_states, bool)
        w = np.abs(T) ** 2
        keep |= w[ks].sum(0) / np.maximum(w.sum(0), 1e-300) > 0.5
    # keep conjugate partners together
    k, e = np.where(keep)[0], np.where(~keep)[0]
    if e.size == 0:
        return Am, Bm, Cm, np.asarray(D, float).copy(), {"kept_hz": freqs, "n_removed": 0}
    if method == "truncate":
        # real modal form: Am is block diagonal, so dropping the removed blocks is exact truncation
        return Am[np.ix_(k, k)], Bm[k], Cm[:, k], np.asarray(D, float).copy(), {"kept_hz": freqs[k],
                                                                                 "n_removed": int(e.size)}
    if method != "residualize":
        raise ValueError(f"method must be 'residualize' or 'truncate', got {method!r}")
    A11, A12, A21, A22 = Am[np.ix_(k, k)], Am[np.ix_(k, e)], Am[np.ix_(e, k)], Am[np.ix_(e, e)]
    # DC-matched residualisation: 0 = A21 x1 + A22 x2 + B2 u
    X = np.linalg.solve(A22, np.hstack([A21, Bm[e]]))
    Ar = A11 - A12 @ X[:, : k.size]
    Br = Bm[k] - A12 @ X[:, k.size :]
    Cr = Cm[:, k] - Cm[:, e] @ X[:, : k.size]
    Dr = np.asarray(D, float) - Cm[:, e] @ X[:, k.size :]
    return Ar, Br, Cr, Dr, {"kept_hz": freqs[k], "n_removed": int(e.size)}
