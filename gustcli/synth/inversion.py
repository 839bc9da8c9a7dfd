"""Feedforward by minimum-phase inversion (saccon-roll-feedforward-sindy, sec. 3, Fig. 4).

The nominal plant ``G_p`` (actuator voltage -> C_l, sec. 4.2) is factored as
``G_p = G_mp · G_ap`` with ``G_ap`` all-pass (|G_ap| = 1 on the jω axis or the
unit circle, G_ap = 1 at DC) holding the non-minimum-phase zeros, and
``G_mp`` minimum phase.  The feedforward controller acting on the disturbance
estimate ΔĈ_l-d is

    K(s) = - G_mp(s)^-1 · PD(s) · G_f(s),     PD(s) = K_p + K_d s,

with a low-pass ``G_f`` of high enough order that K is proper (sec. 3: "the
minimum phase component of the nominal plant model is inverted and combined
with a low-pass filter G_f ... A PD controller is included with the low-pass
filter to act as a lead compensator").  With the true plant equal to the model
the residual roll moment is ``ΔC_l-d (1 - G_ap PD G_f G_kin)`` (G_kin: the
kinematic filter feeding the disturbance model), which :func:`tune_pd`
minimises by linear least squares over the design frequencies.

Also here: the kinematic state-variable filter giving φ̇, φ̈ from the measured
roll angle, ZOH-exact conversion of identified discrete models to continuous
time, and second-order-section discretisation used to run the controller.
"""

import numpy as np
import scipy.linalg
from scipy import signal

import control

from gustcli.errors import NumericalError, SynthesisError

__all__ = [
    "d2c_zoh",
    "ss_to_tf",
    "rhp_zeros",
    "relative_degree",
    "is_proper",
    "allpass_factor",
    "butterworth_lowpass",
    "pd_lead",
    "tune_pd",
    "feedforward_controller",
    "kinematic_filter",
    "discretise_sos",
    "run_sos",
    "run_kinematic_filter",
]


def d2c_zoh(A, B, C, D, dt):
    """Continuous model whose zero-order-hold sampling is the given discrete model.

    ``expm([[Ac, Bc], [0, 0]] dt) = [[Ad, Bd], [0, I]]`` solved with the matrix
    logarithm (scipy.linalg.logm); the residual of the round trip is checked.

    Parameters
    ----------
    A, B, C, D : array_like, shapes (n, n), (n, m), (p, n), (p, m)
    dt : float
        Sampling period [s].

    Returns
    -------
    sys : control.StateSpace
        Continuous-time model (same C, D).

    Raises
    ------
    NumericalError
        A has eigenvalues on the closed negative real axis (no real logarithm)
        or the round-trip residual is large.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    C = np.asarray(C, dtype=float).reshape(-1, A.shape[0])
    D = np.asarray(D, dtype=float).reshape(C.shape[0], B.shape[1])
    n, m = B.shape
    ev = np.linalg.eigvals(A)
    if np.any((np.abs(ev.imag) < 1e-9) & (ev.real <= 0)):
        raise NumericalError("d2c_zoh: discrete A has an eigenvalue on the negative real axis; "
                             "no continuous ZOH equivalent")
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:], M[n:, n:] = A, B, np.eye(m)
    L = scipy.linalg.logm(M)
    if np.max(np.abs(np.imag(L))) > 1e-8 * max(1.0, np.max(np.abs(L))):
        raise NumericalError("d2c_zoh: matrix logarithm is complex")
    L = np.real(L) / dt
    res = np.max(np.abs(scipy.linalg.expm(L * dt) - M))
    if res > 1e-8:
        raise NumericalError(f"d2c_zoh: round-trip residual {res:.2e} > 1e-8")
    return control.ss(L[:n, :n], L[:n, n:], C, D)


def ss_to_tf(sys, tol=1e-10):
    """SISO transfer function with numerically negligible leading numerator terms removed."""
    g = control.tf(sys)
    num = np.atleast_1d(np.squeeze(g.num[0][0])).astype(float)
    den = np.atleast_1d(np.squeeze(g.den[0][0])).astype(float)
    scale = np.max(np.abs(num)) if num.size else 1.0
    k = 0
    while k < num.size - 1 and abs(num[k]) <= tol * scale:
        k += 1
    return control.tf(num[k:] / den[0], den / den[0], g.dt)


def _tf_parts(g):
    num = np.atleast_1d(np.squeeze(g.num[0][0])).astype(float)
    den = np.atleast_1d(np.squeeze(g.den[0][0])).astype(float)
    return num, den


def _unstable(z, dt):
    z = np.asarray(z, dtype=complex)
    return np.abs(z) > 1.0 if dt else z.real > 0.0


def rhp_zeros(g):
    """Non-minimum-phase zeros: Re z > 0 (continuous) or |z| > 1 (discrete).

    Parameters
    ----------
    g : control.TransferFunction (SISO)

    Returns
    -------
    z : ndarray, complex
        In rad/s (continuous) or the z-plane (discrete).
    """
    z = np.roots(_tf_parts(g)[0])
    return z[_unstable(z, g.dt)]


def relative_degree(g):
    """deg(den) - deg(num) of a SISO transfer function (>= 0: proper)."""
    num, den = _tf_parts(g)
    return (den.size - 1) - (np.trim_zeros(num, "f").size - 1)


def is_proper(g):
    """True if the SISO transfer function is proper (realisable)."""
    return relative_degree(g) >= 0


def allpass_factor(g, *, boundary_tol=1e-9):
    """Factor a SISO plant into minimum-phase and all-pass parts, ``g = g_mp · g_ap``.

    Continuous time: every zero with Re z > 0 is reflected to -z̄ in ``g_mp``
    and ``g_ap = c Π (s - z_i)/(s + z̄_i)``.  Discrete time: every zero with
    |z| > 1 is reflected to 1/z̄ and ``g_ap = c Π (z - z_i)/(z - 1/z̄_i)``; the
    pure delay ``z^-r`` (r = relative degree) also goes into ``g_ap`` so that
    ``g_mp`` is biproper and invertible.  ``c`` makes ``g_ap = 1`` at DC
    (s = 0, z = 1), hence ``g_mp(DC) = g(DC)``.

    Parameters
    ----------
    g : control.TransferFunction (SISO)

    Returns
    -------
    g_mp, g_ap : control.TransferFunction

    Raises
    ------
    SynthesisError
        A zero on the stability boundary (cannot be inverted) or at DC.
    """
    num, den = _tf_parts(g)
    num = np.trim_zeros(num, "f")
    dt = g.dt
    z = np.roots(num)
    k = num[0]
    on_boundary = (np.abs(np.abs(z) - 1.0) < boundary_tol) if dt else (np.abs(z.real) < boundary_tol)
    if np.any(on_boundary):
        raise SynthesisError(f"allpass_factor: zero(s) {z[on_boundary]} on the stability boundary; "
                             "not invertible")
    bad = _unstable(z, dt)
    good = z[~bad]
    refl = (1.0 / np.conj(z[bad])) if dt else -np.conj(z[bad])
    ap_num = np.real(np.poly(z[bad]))
    ap_den = np.real(np.poly(refl))
    if dt:
        r = relative_degree(g)
        ap_den = np.concatenate([ap_den, np.zeros(max(r, 0))])  # z^-r
        dc = np.polyval(ap_num, 1.0) / np.polyval(ap_den, 1.0)
    else:
        dc = np.polyval(ap_num, 0.0) / np.polyval(ap_den, 0.0)
    if not np.isfinite(dc) or dc == 0.0:
        raise SynthesisError("allpass_factor: zero at DC; cannot normalise the all-pass part")
    ap_num = ap_num / dc
    g_ap = control.tf(ap_num, ap_den, dt)
    # g_mp = g / g_ap: numerator k Π(good) Π(refl) · dc-correction
    mp_num = np.real(k * np.poly(np.concatenate([good, refl]))) * dc
    if dt:
        r = relative_degree(g)
        # g_mp = k Π(z - good) Π(z - refl) z^r / den: biproper
        mp_num = np.concatenate([mp_num, np.zeros(max(r, 0))])
    g_mp = control.tf(mp_num, den, dt)
    return g_mp, g_ap


def butterworth_lowpass(order, cutoff_hz):
    """Continuous Butterworth low-pass ``G_f`` of unit DC gain (Fig. 4).

    Parameters
    ----------
    order : int
    cutoff_hz : float
        -3 dB frequency [Hz].

    Returns
    -------
    control.TransferFunction
    """
    b, a = signal.butter(int(order), 2.0 * np.pi * float(cutoff_hz), analog=True)
    return control.tf(b, a)


def pd_lead(kp, kd):
    """PD lead compensator ``K_p + K_d s`` (Fig. 4)."""
    return control.tf([float(kd), float(kp)], [1.0])


def _fresp(g, freq_hz):
    w = 2.0 * np.pi * np.asarray(freq_hz, dtype=float)
    if g.dt:
        return np.array([complex(g(np.exp(1j * wi * g.dt))) for wi in w])
    return np.array([complex(g(1j * wi)) for wi in w])


def tune_pd(chain, freq_hz, weights=None):
    """Least-squares PD tuning: minimise Σ w_i |1 - chain(jω_i) (K_p + K_d jω_i)|².

    ``chain`` is everything between the disturbance and its cancellation apart
    from the PD, e.g. ``G_ap G_f G_kin`` (see the module docstring).

    Parameters
    ----------
    chain : control.TransferFunction
    freq_hz : array_like, shape (F,)
        Design frequencies [Hz] (here the roll frequencies, sec. 2.1).
    weights : array_like, shape (F,), optional
        Non-negative weights, e.g. |G_d(jω)|² (disturbance spectrum).

    Returns
    -------
    kp : float
    kd : float
        [s]
    residual : ndarray, complex, shape (F,)
        ``1 - chain · PD`` at the design frequencies.
    """
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    w = np.ones_like(f) if weights is None else np.asarray(weights, dtype=float)
    h = _fresp(chain, f)
    jw = 1j * 2.0 * np.pi * f
    sw = np.sqrt(w)
    # real LS in (kp, kd):  h kp + h jw kd ≈ 1
    M = np.column_stack([h, h * jw]) * sw[:, None]
    rhs = sw.astype(complex)
    Mr = np.vstack([M.real, M.imag])
    rr = np.concatenate([rhs.real, rhs.imag])
    sol, *_ = np.linalg.lstsq(Mr, rr, rcond=None)
    kp, kd = float(sol[0]), float(sol[1])
    return kp, kd, 1.0 - h * (kp + kd * jw)


def feedforward_controller(g_mp, g_f, kp, kd):
    """Feedforward ``K = -G_mp^-1 · PD · G_f`` (sec. 3, Fig. 4); input ΔĈ_l-d, output volts.

    Parameters
    ----------
    g_mp : control.TransferFunction
        Minimum-phase part of the nominal plant (continuous).
    g_f : control.TransferFunction
        Low-pass filter.
    kp, kd : float
        PD gains.

    Returns
    -------
    control.TransferFunction

    Raises
    ------
    SynthesisError
        K improper (G_f order too low) or unstable (G_mp not minimum phase).
    """
    num, den = _tf_parts(g_mp)
    inv = control.tf(den, np.trim_zeros(num, "f"), g_mp.dt)
    K = -1.0 * inv * pd_lead(kp, kd) * g_f
    K = control.minreal(K, tol=1e-9, verbose=False)
    if not is_proper(K):
        raise SynthesisError(f"feedforward controller is improper (relative degree "
                             f"{relative_degree(K)}); raise the order of G_f")
    p = np.roots(_tf_parts(K)[1])
    if np.any(p.real >= 0.0):
        raise SynthesisError(f"feedforward controller is unstable (poles {p[p.real >= 0]})")
    return K


def kinematic_filter(cutoff_hz, zeta=1.0 / np.sqrt(2.0)):
    """Second-order state-variable filter giving φ_f, φ̇_f, φ̈_f from measured φ.

    ``ẍ_f = ω²(φ - x_f) - 2ζω ẋ_f``; the three outputs equal G_kin φ, s G_kin φ,
    s² G_kin φ with ``G_kin = ω²/(s² + 2ζωs + ω²)`` (all proper).

    Parameters
    ----------
    cutoff_hz : float
        ω/2π [Hz].
    zeta : float
        Damping (Butterworth default).

    Returns
    -------
    control.StateSpace
        1 input, 3 outputs.
    """
    w = 2.0 * np.pi * float(cutoff_hz)
    A = [[0.0, 1.0], [-w * w, -2.0 * zeta * w]]
    B = [[0.0], [w * w]]
    C = [[1.0, 0.0], [0.0, 1.0], [-w * w, -2.0 * zeta * w]]
    D = [[0.0], [0.0], [w * w]]
    return control.ss(A, B, C, D)


def discretise_sos(g, dt):
    """Tustin discretisation of a continuous SISO transfer function as second-order sections.

    Parameters
    ----------
    g : control.TransferFunction (continuous, proper)
    dt : float
        Sampling period [s].

    Returns
    -------
    sos : ndarray, shape (S, 6)
    """
    if not is_proper(g):
        raise SynthesisError("discretise_sos: improper transfer function")
    num, den = _tf_parts(g)
    z, p, k = signal.tf2zpk(num, den)
    zd, pd, kd = signal.bilinear_zpk(z, p, k, 1.0 / dt)
    return signal.zpk2sos(zd, pd, kd)


def run_sos(sos, x):
    """Filter a record with second-order sections, starting at rest."""
    return signal.sosfilt(sos, np.asarray(x, dtype=float))


def run_kinematic_filter(svf, phi, dt):
    """Run :func:`kinematic_filter` (Tustin) on a measured roll angle.

    Parameters
    ----------
    svf : control.StateSpace
    phi : array_like, shape (T,)
        Measured roll angle [rad].
    dt : float

    Returns
    -------
    kin : dict
        ``phi``, ``phidot``, ``phiddot``, each shape (T,), started in steady
        state at ``phi[0]``.
    """
    d = control.sample_system(svf, dt, method="tustin")
    A, B, C, D = (np.asarray(m, dtype=float) for m in (d.A, d.B, d.C, d.D))
    phi = np.asarray(phi, dtype=float)
    x0 = np.linalg.solve(np.eye(A.shape[0]) - A, B[:, 0] * phi[0])
    _, y, _ = signal.dlsim((A, B, C, D, dt), phi, x0=x0)
    return {"phi": y[:, 0], "phidot": y[:, 1], "phiddot": y[:, 2]}
