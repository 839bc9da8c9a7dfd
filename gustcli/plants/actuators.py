"""Coanda-actuator dynamics: three SISO third-order discrete models with input delay.

Paper (crosswind-bluff-body-hinf) sec. 4.1, eqs. (18)-(19):
``x_a,i(k+1) = A_a,i x_a,i(k) + b_a,i u_a,i(k - n0)``, ``y_a,i(k) = c_a,i^T x_a,i(k)``,
``x_a,i ∈ R^3``, ``n0 = 7`` samples at ``Ts = 1 ms``, first-order-like low pass with
``f_bw,-3dB ≈ 20 Hz``.  Input: desired normalised blowing velocity
``u_a,i,des / u_inf``; output: jet velocity at the slot exit ``u_a,i,jet / u_inf``.

The paper publishes structure, order, delay and bandwidth only.  Here the three
poles are a dominant real pole plus a well-damped pair at ``f_fast`` (an
assumption standing in for valve/duct dynamics); the dominant pole is placed so
that the *discrete* model's -3 dB frequency equals the requested bandwidth.
"""

import functools

import numpy as np
import control
from scipy.optimize import brentq
from scipy.signal import lfilter

__all__ = [
    "actuator_model",
    "actuator_bank",
    "bandwidth_hz",
    "with_input_delay",
    "ActuatorBank",
]


def _ct_actuator(w1, f_fast, zeta):
    w2 = 2.0 * np.pi * f_fast
    num = [w1 * w2**2]
    den = np.polymul([1.0, w1], [1.0, 2.0 * zeta * w2, w2**2])
    return control.tf(num, den)


def bandwidth_hz(sys, dt=None, fmax=None):
    """-3 dB frequency [Hz] of a SISO low pass (relative to its DC gain).

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction
        Continuous or discrete SISO system.
    dt : float, optional
        Sampling period; default ``sys.dt``.
    fmax : float, optional
        Search limit [Hz]; default Nyquist (discrete) or 1 kHz.

    Returns
    -------
    f : float
        First frequency at which ``|G| = |G(0)| / sqrt(2)``; ``nan`` if none.
    """
    dt = sys.dt if dt is None else dt
    discrete = bool(dt) and dt is not True
    fmax = (0.499 / dt if discrete else 1e3) if fmax is None else fmax
    g0 = abs(complex(control.evalfr(sys, 1.0 if discrete else 0.0)))

    def mag(f):
        x = np.exp(2j * np.pi * f * dt) if discrete else 2j * np.pi * f
        return abs(complex(control.evalfr(sys, x))) - g0 / np.sqrt(2.0)

    grid = np.geomspace(1e-3, fmax, 400)
    # the bracketing grid in one vectorised evaluation (only its signs are used; the root is refined on mag)
    xs = np.exp(2j * np.pi * grid * dt) if discrete else 2j * np.pi * grid
    vals = np.abs(np.asarray(sys(xs), dtype=complex).reshape(-1)) - g0 / np.sqrt(2.0)
    idx = np.nonzero(vals < 0)[0]
    if idx.size == 0:
        return float("nan")
    i = idx[0]
    return float(grid[0]) if i == 0 else float(brentq(mag, grid[i - 1], grid[i]))


@functools.lru_cache(maxsize=64)
def _w1_for(bandwidth, dt, f_fast, zeta):
    """Dominant pole [rad/s] placing the discrete -3 dB point at ``bandwidth`` (cached)."""
    def err(w1):
        sd = control.c2d(control.ss(_ct_actuator(w1, f_fast, zeta)), dt, "zoh")
        return bandwidth_hz(sd, dt, fmax=5.0 * bandwidth) - bandwidth

    return brentq(err, 2 * np.pi * 0.5 * bandwidth, 2 * np.pi * 3.0 * bandwidth, xtol=1e-6)


def actuator_model(bandwidth=20.0, *, dt=1e-3, f_fast=150.0, zeta=0.8):
    """Third-order discrete actuator model without its delay, eqs. (18)-(19).

    Parameters
    ----------
    bandwidth : float, optional
        Target -3 dB frequency [Hz] of the discrete model (paper: ≈ 20 Hz).
    dt : float, optional
        Sampling period [s] (paper: 1 ms).
    f_fast : float, optional
        Natural frequency [Hz] of the fast pole pair (assumed).
    zeta : float, optional
        Damping ratio of the fast pole pair (assumed).

    Returns
    -------
    sys : control.StateSpace, dt = ``dt``, 3 states, unit DC gain, ``D = 0``.
    """
    w1 = _w1_for(float(bandwidth), float(dt), float(f_fast), float(zeta))
    sd = control.c2d(control.ss(_ct_actuator(w1, f_fast, zeta)), dt, "zoh")
    return sd


def with_input_delay(sys, delay):
    """Append an ``delay``-sample shift register in front of every input.

    Parameters
    ----------
    sys : control.StateSpace
        Discrete system with ``m`` inputs, ``n`` states.
    delay : int or array_like of int, shape (m,)
        Input delays [samples].

    Returns
    -------
    sysd : control.StateSpace
        Discrete system with ``n + sum(delay)`` states: the original states first,
        then per input the register ``[u(k-1), ..., u(k-d)]``.
    """
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    n, m = B.shape
    p = C.shape[0]
    d = np.broadcast_to(np.asarray(delay, dtype=int), (m,))
    N = n + int(d.sum())
    Ad = np.zeros((N, N))
    Bd = np.zeros((N, m))
    Cd = np.zeros((p, N))
    Dd = np.zeros((p, m))
    Ad[:n, :n] = A
    Cd[:, :n] = C
    pos = n
    for j in range(m):
        if d[j] == 0:
            Bd[:n, j] = B[:, j]
            Dd[:, j] = D[:, j]
            continue
        Bd[pos, j] = 1.0  # register head holds u(k-1) at k
        for i in range(1, d[j]):
            Ad[pos + i, pos + i - 1] = 1.0
        last = pos + d[j] - 1  # holds u(k-d)
        Ad[:n, last] = B[:, j]
        Cd[:, last] = D[:, j]
        pos += d[j]
    return control.ss(Ad, Bd, Cd, Dd, sys.dt)


class ActuatorBank:
    """Three SISO actuators as one diagonal discrete MIMO model (eqs. 18-19).

    Attributes
    ----------
    models : list of control.StateSpace
        Per actuator, without delay.
    delay : int
        Input delay [samples] common to all actuators.
    dt : float
        Sampling period [s].
    names : tuple of str
        Actuator names (right, left, upper+lower).
    """

    def __init__(self, models, delay, dt, names):
        self.models = list(models)
        self.delay = int(delay)
        self.dt = float(dt)
        self.names = tuple(names)

    def ss(self, include_delay=True):
        """Block-diagonal MIMO state space (3 inputs, 3 outputs).

        Returns
        -------
        sys : control.StateSpace
            ``9`` states without delay, ``9 + 3*delay`` with.
        """
        A = _blkdiag([m.A for m in self.models])
        B = _blkdiag([m.B for m in self.models])
        C = _blkdiag([m.C for m in self.models])
        D = _blkdiag([m.D for m in self.models])
        sys = control.ss(A, B, C, D, self.dt)
        return with_input_delay(sys, self.delay) if include_delay else sys


    def simulate(self, u_des):
        """Jet velocities for desired velocities (vectorised, ``lfilter``).

        Parameters
        ----------
        u_des : ndarray, shape (N, 3)
            Desired normalised blowing velocities; the record starts in steady state
            at ``u_des[0]``.

        Returns
        -------
        u_jet : ndarray, shape (N, 3)
            Normalised jet velocities at the slot exits.
        """
        u_des = np.asarray(u_des, dtype=float)
        u0 = u_des[0]
        out = np.empty_like(u_des)
        for j, mdl in enumerate(self.models):
            tf = control.ss2tf(mdl)
            num = np.atleast_1d(np.squeeze(tf.num[0][0]))
            den = np.atleast_1d(np.squeeze(tf.den[0][0]))
            # python-control strips leading zeros of a strictly proper numerator;
            # lfilter needs it aligned with the denominator (z^-1 powers).
            num = np.concatenate([np.zeros(len(den) - len(num)), num])
            x = u_des[:, j] - u0[j]
            x = np.concatenate([np.zeros(self.delay), x])[: len(x)]
            out[:, j] = u0[j] * float(np.real(control.dcgain(mdl))) + lfilter(num, den, x)
        return out


def _blkdiag(mats):
    from scipy.linalg import block_diag
    return block_diag(*[np.asarray(M, dtype=float) for M in mats])


def actuator_bank(bandwidths=(19.5, 20.0, 20.5), *, delay=7, dt=1e-3,
                  names=("r", "l", "ul"), f_fast=150.0, zeta=0.8):
    """The three Coanda actuators of sec. 4.1.

    Parameters
    ----------
    bandwidths : sequence of 3 float, optional
        -3 dB frequencies [Hz]; paper: "similar bandwidth of about 20 Hz" (the
        ±0.5 Hz spread is an assumption).
    delay : int, optional
        Input delay ``n0`` [samples] (paper: 7).
    dt : float, optional
        Sampling period [s] (paper: 1 ms).

    Returns
    -------
    bank : ActuatorBank
    """
    models = [actuator_model(b, dt=dt, f_fast=f_fast, zeta=zeta) for b in bandwidths]
    return ActuatorBank(models, delay, dt, names)
