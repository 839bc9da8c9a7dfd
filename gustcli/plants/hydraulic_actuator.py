"""Hydraulic aileron dynamics of the IAWTM model: second order with gain and delay.

Paper (iawtm-tdt2025-gla) eq. 2::

    delta(s) / delta_cmd(s) = K wn^2 / (s^2 + 2 zeta wn s + wn^2) * exp(-tau s)

with one parameter set (K, zeta, wn, tau) per surface (Table 3).  The state-space
form is eqs. 21-22: states ``[delta, delta_dot]``, outputs position, rate and
acceleration (the ASE model needs all three).

The pure delay is kept exact wherever possible: :func:`c2d_input_delay` is the exact
zero-order-hold discretisation of an LTI system whose input is delayed by a
non-integer number of samples (modified z-transform), and :func:`simulate_actuator`
uses it, so a 1 kHz simulation of a 2.7 ms delay has no rounding error.  The
continuous model can carry a Padé approximation instead (``pade_order > 0``).
"""

import numpy as np
import control
from scipy.linalg import expm
from scipy.signal import lfilter, ss2tf

__all__ = [
    "hydraulic_actuator",
    "zoh_parts",
    "c2d_input_delay",
    "simulate_actuator",
    "actuator_step",
    "step_metrics",
]


def hydraulic_actuator(K, zeta, wn, tau, *, pade_order=0, name="AIL"):
    """Continuous state-space model of eq. 2 (eqs. 21-22).

    Parameters
    ----------
    K : float
        Static gain [deg/deg].
    zeta : float
        Damping ratio [-].
    wn : float
        Natural frequency [rad/s].
    tau : float
        Pure delay [s]; only included when ``pade_order > 0``.
    pade_order : int, optional
        Order of the Padé approximation of ``exp(-tau s)``; 0 leaves the delay out.
    name : str, optional
        Signal prefix: input ``{name}_cmd``, outputs ``{name}``, ``{name}_rate``,
        ``{name}_acc``, states ``{name}_pos``, ``{name}_vel`` (+ ``{name}_pade<i>``).

    Returns
    -------
    sys : control.StateSpace
        1 input [deg], 3 outputs [deg, deg/s, deg/s^2], 2 (+ pade_order) states.
    """
    A = np.array([[0.0, 1.0], [-wn**2, -2.0 * zeta * wn]])
    B = np.array([[0.0], [K * wn**2]])
    C = np.vstack([np.eye(2), A[1:2]])
    D = np.array([[0.0], [0.0], [K * wn**2]])
    act = control.ss(A, B, C, D)
    if pade_order and tau > 0.0:
        num, den = control.pade(tau, int(pade_order))
        pd = control.tf2ss(control.tf(num, den))
        act = control.series(pd, act)
        # python-control 0.10 orders series() states as [pade..., pos, vel]; permute to [pos, vel, pade...]
        npd = act.nstates - 2
        perm = np.r_[npd:npd + 2, 0:npd]
        T = np.eye(act.nstates)[perm]
        act = control.ss(T @ act.A @ T.T, T @ act.B, act.C @ T.T, act.D)
        states = [f"{name}_pos", f"{name}_vel"] + [f"{name}_pade{i + 1}" for i in range(npd)]
    else:
        states = [f"{name}_pos", f"{name}_vel"]
    return control.ss(act.A, act.B, act.C, act.D, inputs=[f"{name}_cmd"],
                      outputs=[name, f"{name}_rate", f"{name}_acc"], states=states)


def zoh_parts(A, B, h):
    """``(expm(A h), int_0^h expm(A s) ds B)`` via one augmented exponential."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * h)
    return E[:n, :n], E[:n, n:]


def c2d_input_delay(A, B, dt, tau):
    """Exact ZOH discretisation with a fractional delay per input column.

    For ``x' = A x + B u(t - tau)`` with ``u`` held constant over each sample,
    ``tau_j = d_j dt + eps_j`` (``0 <= eps_j < dt``)::

        x[k+1] = Phi x[k] + sum_j G0[:, j] u_j[k - d_j] + G1[:, j] u_j[k - d_j - 1]

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    dt : float
        Sampling period [s].
    tau : array_like, shape (m,) or float
        Input delays [s], >= 0.

    Returns
    -------
    Phi : ndarray, shape (n, n)
    G0, G1 : ndarray, shape (n, m)
    d : ndarray of int, shape (m,)
        Whole-sample part of each delay.
    frac : ndarray, shape (m,)
        ``eps_j / dt`` in [0, 1).
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    m = B.shape[1]
    tau = np.broadcast_to(np.asarray(tau, dtype=float), (m,))
    if np.any(tau < 0):
        raise ValueError("delays must be >= 0")
    steps = tau / dt
    d = np.floor(steps + 1e-12).astype(int)
    frac = np.clip(steps - d, 0.0, None)
    frac[frac < 1e-9] = 0.0
    Phi, _ = zoh_parts(A, B[:, :1], dt)
    G0 = np.zeros_like(B)
    G1 = np.zeros_like(B)
    for j in range(m):
        eps = frac[j] * dt
        b = B[:, j:j + 1]
        _, g_late = zoh_parts(A, b, dt - eps)            # int_0^{T-eps} e^{As} ds b
        G0[:, j] = g_late[:, 0]
        if eps > 0.0:
            E_rem, _ = zoh_parts(A, b, dt - eps)
            _, g_early = zoh_parts(A, b, eps)
            G1[:, j] = (E_rem @ g_early)[:, 0]
    return Phi, G0, G1, d, frac


def simulate_actuator(cmd, dt, K, zeta, wn, tau, *, position_only=False):
    """Exact sampled response of eq. 2 to a ZOH command (zero initial state).

    Vectorised (``scipy.signal.lfilter`` on the exact discrete transfer function).

    Parameters
    ----------
    cmd : array_like, shape (N,)
        Command samples [deg], held over each sample period.
    dt : float
        Sampling period [s].
    K, zeta, wn, tau : float
        Eq. 2 parameters (wn in rad/s, tau in s).

    Returns
    -------
    pos, rate, acc : ndarray, shape (N,)
        Surface position [deg], rate [deg/s], acceleration [deg/s^2] at ``t_k = k dt``.
    """
    u = np.asarray(cmd, dtype=float)
    A = np.array([[0.0, 1.0], [-wn**2, -2.0 * zeta * wn]])
    B = np.array([[0.0], [K * wn**2]])
    Phi, G0, G1, d, frac = c2d_input_delay(A, B, dt, tau)
    d = int(d[0])
    # augmented state [x; u[k-1]] driven by u[k]; outputs are then delayed by d
    Aa = np.zeros((3, 3))
    Aa[:2, :2] = Phi
    Aa[:2, 2] = G1[:, 0]
    Ba = np.array([[G0[0, 0]], [G0[1, 0]], [1.0]])
    # acceleration at t_k sees u(t_k - tau) = u[k-d-1] (frac > 0) or u[k-d] (frac == 0)
    Ca = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-wn**2, -2.0 * zeta * wn, 0.0]])
    Da = np.zeros((3, 1))
    if frac[0] > 0.0:
        Ca[2, 2] = K * wn**2
    else:
        Da[2, 0] = K * wn**2
    out = []
    for i in range(1 if position_only else 3):
        num, den = ss2tf(Aa, Ba, Ca[i:i + 1], Da[i:i + 1])
        y = lfilter(num[0], den, u)
        if d:
            y = np.concatenate([np.zeros(min(d, y.size)), y[: max(y.size - d, 0)]])
        out.append(y)
    return out[0] if position_only else tuple(out)


def actuator_step(t, K, zeta, wn, tau, amplitude=1.0):
    """Analytic unit-step response of eq. 2 (underdamped, ``zeta < 1``).

    Parameters
    ----------
    t : array_like, shape (N,)
        Time after the step [s].
    K, zeta, wn, tau : float
        Eq. 2 parameters.
    amplitude : float, optional
        Step size [deg].

    Returns
    -------
    pos : ndarray, shape (N,)
        Surface position [deg].
    """
    t = np.asarray(t, dtype=float) - tau
    wd = wn * np.sqrt(1.0 - zeta**2)
    tp = np.clip(t, 0.0, None)
    y = 1.0 - np.exp(-zeta * wn * tp) * (np.cos(wd * tp) + zeta / np.sqrt(1.0 - zeta**2) * np.sin(wd * tp))
    return amplitude * K * np.where(t > 0.0, y, 0.0)


def step_metrics(t, y, amplitude=1.0, settle_band=0.02):
    """Step-response figures of merit.

    Parameters
    ----------
    t, y : array_like, shape (N,)
        Time [s] after the step and response (settled by the end of the record).
    amplitude : float
        Step size, to normalise the final value to a gain.
    settle_band : float
        Relative band for the settling time.

    Returns
    -------
    metrics : dict
        ``gain`` (final value / amplitude), ``overshoot`` (fraction), ``peak_time_s``,
        ``dead_time_s`` (first sample above 1 % of the final value), ``settling_time_s``.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    yf = float(np.mean(y[-max(len(y) // 20, 1):]))
    ipk = int(np.argmax(y if yf >= 0 else -y))
    above = np.nonzero(np.abs(y) > 0.01 * abs(yf))[0]
    outside = np.nonzero(np.abs(y - yf) > settle_band * abs(yf))[0]
    return {
        "gain": yf / amplitude,
        "overshoot": (y[ipk] - yf) / yf,
        "peak_time_s": float(t[ipk]),
        "dead_time_s": float(t[above[0]]) if above.size else float("nan"),
        "settling_time_s": float(t[outside[-1] + 1]) if outside.size and outside[-1] + 1 < t.size else 0.0,
    }
