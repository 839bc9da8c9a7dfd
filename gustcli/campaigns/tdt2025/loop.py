"""Closed-loop simulation of the tdt2025 GLA controllers on the full-order rig.

The rig (``gustcli.campaigns.tdt2025.rig``) is simulated at its sample rate; the
controllers of ``gustcli.synth`` are continuous-time designs discretised here by
exact zero-order hold (dSPACE runs them at the rig rate).  A run starts open
loop; the controller output is multiplied by a ramp from 0 to 1 starting at
``engage_s`` and lasting ``ramp_s`` (paper Sec. V.A: engaged at t ~ 6 s, 2 s
ramp-in).  The rig clips the commands to +-10 deg (Sec. II.B).

* :func:`discretize_controller`, :func:`discretize_lti` -- ZOH discretisation;
* :func:`ramp_profile` -- the engagement ramp;
* :func:`run_feedback` -- step loop for controllers fed by rig sensors
  (LQG / Hamiltonian with the extended-state KF or the sniffer schemes); on a
  ``RigSimulator`` it runs the same loop in the compiled kernel of
  :mod:`gustcli.sim.kernel` (equal to stepping ``measure()``/``step()`` to
  round-off; ``benchmarks/bench_simulation.py`` for its speed);
* :func:`run_feedforward` -- the Boeing controllers, which do not read the
  wing sensors: the command is a linear filter of the vane estimate, computed
  in one pass, and the rig is simulated vectorised;
* :func:`closed_loop_matrix` -- the closed-loop state matrix of a discrete
  plant with a discretised controller (no ramp, no saturation) for stability
  checks across the flight-condition grid.
"""

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "DiscreteController",
    "discretize_lti",
    "discretize_controller",
    "ramp_profile",
    "run_feedback",
    "filter_signal",
    "run_feedforward",
    "closed_loop_matrix",
    "spectral_radius",
    "run_gla_case",
]


@dataclass
class DiscreteController:
    """``xi[k+1] = A xi + B_u u + B_y y + B_s s``;  ``u_raw = C xi + D_s s``.

    Optional command filter (the NASA 10 Hz Butterworth, applied to the ramped
    command before the actuators): ``f[k+1] = Af f + Bf u``, ``cmd = Cf f + Df u``.
    """

    A: np.ndarray
    B_u: np.ndarray
    B_y: np.ndarray
    B_s: np.ndarray
    C: np.ndarray
    D_s: np.ndarray
    dt: float
    meas: list
    filt: tuple = None


def discretize_lti(A, B, dt):
    """Exact ZOH discretisation ``(Phi, Gamma)`` of ``dx = A x + B u``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    dt : float
        Sample time [s].

    Returns
    -------
    Phi : ndarray, shape (n, n)
    Gamma : ndarray, shape (n, m)
    """
    from gustcli.plants.hydraulic_actuator import zoh_parts

    return zoh_parts(A, B, dt)


def discretize_controller(ctrl, dt, cmd_filter=None):
    """ZOH-discretise a :class:`~gustcli.synth.lqg_multiobjective.ContinuousController`.

    Parameters
    ----------
    ctrl : ContinuousController
    dt : float
        Sample time [s].
    cmd_filter : tuple of ndarray, optional
        Continuous ``(A, B, C, D)`` command filter (Butterworth) between the
        ramped command and the actuators.

    Returns
    -------
    DiscreteController
    """
    B = np.hstack([ctrl.B_u, ctrl.B_y, ctrl.B_s])
    Phi, G = discretize_lti(ctrl.A, B, dt)
    m, p = ctrl.B_u.shape[1], ctrl.B_y.shape[1]
    filt = None
    if cmd_filter is not None:
        Af, Bf, Cf, Df = cmd_filter
        Pf, Gf = discretize_lti(np.asarray(Af), np.asarray(Bf), dt)
        filt = (Pf, Gf, np.asarray(Cf), np.asarray(Df))
    return DiscreteController(Phi, G[:, :m], G[:, m : m + p], G[:, m + p :], ctrl.C, ctrl.D_s, dt,
                              list(ctrl.meas), filt)


def ramp_profile(t, engage_s, ramp_s):
    """Engagement ramp: 0 before ``engage_s``, linear to 1 over ``ramp_s`` seconds.

    Parameters
    ----------
    t : ndarray, shape (N,)
    engage_s, ramp_s : float

    Returns
    -------
    r : ndarray, shape (N,)
    """
    if engage_s is None:
        return np.zeros_like(t)
    if ramp_s <= 0:
        return (t >= engage_s).astype(float)
    return np.clip((t - engage_s) / ramp_s, 0.0, 1.0)


def run_feedback(rig, ctrl, n_steps, ramp, ext=None, record=None, outputs=None):
    """Step the rig with a sensor-feedback controller.

    Parameters
    ----------
    rig : RigSimulator-like
        ``measure() -> (p,)``, ``step(cmd)`` (clips), ``output_names``.
    ctrl : DiscreteController
    n_steps : int
    ramp : ndarray, shape (n_steps,)
        Engagement factor per sample.
    ext : ndarray, shape (n_steps, ns), optional
        External signals (sniffer gust estimate) per sample.
    record : ndarray, shape (r, nc), optional
        Controller-state combinations recorded every sample.
    outputs : sequence of str, optional
        Rig outputs returned in ``y``, in this order (default all ``output_names``); on a
        RigSimulator only these and the measured ones are formed in the loop (the same values
        bit for bit as forming all).

    Returns
    -------
    dict
        ``y`` (N, p) noisy rig outputs ((N, len(outputs)) with ``outputs``), ``u`` (N, m) ramped controller output,
        ``cmd`` (N, m) command sent to the rig (before clipping), ``rec`` (N, r).

    Notes
    -----
    A :class:`gustcli.campaigns.tdt2025.rig.RigSimulator` (exact class) is stepped by
    :func:`_run_feedback_rig`: the state-independent terms are precomputed and the
    loop runs in :func:`gustcli.sim.kernel.closed_loop` (the same operations as
    ``measure()``/``step()``, summed in another order: equal to round-off, 1e-9
    relative in ``tests/unit/sim/test_kernel.py``); any other rig goes through
    :func:`_run_feedback_generic`.
    """
    if _fast_rig(rig) and _rig_meas_index(rig, ctrl) is not None:
        return _run_feedback_rig(rig, ctrl, n_steps, ramp, ext, record, outputs)
    return _run_feedback_generic(rig, ctrl, n_steps, ramp, ext, record, outputs)


def _output_index(rig, outputs):
    """Indices of ``outputs`` among the rig's ``output_names`` (None: all)."""
    if outputs is None:
        return None
    names = list(rig.output_names)
    missing = [s for s in outputs if s not in names]
    if missing:
        raise ValueError(f"outputs {missing} are not rig outputs ({names})")
    return np.array([names.index(s) for s in outputs], dtype=int)


def _run_feedback_generic(rig, ctrl, n_steps, ramp, ext=None, record=None, outputs=None):
    """:func:`run_feedback` through the rig's ``measure()`` / ``step()`` (any RigSimulator-like)."""
    oidx = _output_index(rig, outputs)
    names = list(rig.output_names)
    midx = np.array([names.index(s) for s in ctrl.meas], dtype=int)
    ns = ctrl.B_s.shape[1]
    if ext is None:
        ext = np.zeros((n_steps, ns))
    m = ctrl.C.shape[0]
    xi = np.zeros(ctrl.A.shape[0])
    Bcat = np.hstack([ctrl.B_u, ctrl.B_y, ctrl.B_s])
    Ac, Cc, Ds = ctrl.A, ctrl.C, ctrl.D_s
    if ctrl.filt is not None:
        Pf, Gf, Cf, Df = ctrl.filt
        f = np.zeros(Pf.shape[0])
    Y = np.empty((n_steps, len(names)))
    U = np.empty((n_steps, m))
    CMD = np.empty((n_steps, m))
    REC = None if record is None else np.empty((n_steps, record.shape[0]))
    for k in range(n_steps):
        y = rig.measure()
        Y[k] = y
        if REC is not None:
            REC[k] = record @ xi
        s = ext[k]
        u = ramp[k] * (Cc @ xi + Ds @ s)
        U[k] = u
        xi = Ac @ xi + Bcat @ np.concatenate([u, y[midx], s])
        if ctrl.filt is not None:
            cmd = Cf @ f + Df @ u
            f = Pf @ f + Gf @ u
        else:
            cmd = u
        CMD[k] = cmd
        rig.step(cmd)
    return {"y": Y if oidx is None else Y[:, oidx], "u": U, "cmd": CMD, "rec": REC}


# ---------------------------------------------------------------------------------
# RigSimulator fast path.  The state-independent terms of measure()/step() (gust,
# external signals) are evaluated for all samples at once, the noise rows are the rig's
# own stream; the state recursion runs in the compiled kernel gustcli.sim.kernel.  The
# results equal stepping measure()/step() to round-off (the products are summed in
# another order than BLAS gemv, np.sin may differ from math.sin in the last bit).


def _fast_rig(rig):
    from gustcli.campaigns.tdt2025.rig import RigSimulator

    return type(rig) is RigSimulator


def _rig_meas_index(rig, ctrl):
    """Indices of the controller's measurements among the rig's plant outputs (None: not all are)."""
    names = list(rig.output_names)
    p0 = len(rig._m.outputs)
    idx = [names.index(s) for s in ctrl.meas]
    return np.array(idx, dtype=int) if all(i < p0 for i in idx) else None


def _gemv_rows(M, X):
    """``np.array([M @ x for x in X])``, shape (N, r), as one matrix product."""
    return np.asarray(X, dtype=float) @ np.asarray(M, dtype=float).T


def _rig_noise(rig, n):
    """The next ``n`` rows of the rig's noise stream, as ``n`` calls of ``rig._noise()`` return them.

    ``RigSimulator._noise`` serves rows from blocks of 4096 drawn with ``standard_normal`` and passed
    through ``_noise_rows`` (which adds the sniffer turbulence).  Here the rest of the current block
    is copied, the whole blocks are drawn straight into the result (``standard_normal(out=...)`` fills
    in the same C order as ``standard_normal(shape)``: same draws, same order, identical values) and
    the last, partly used block is left in the rig's buffer, as ``_noise()`` would have left it.
    """
    p = len(rig.output_names)
    E = np.empty((n, p))
    i = 0
    if rig._noise_i < rig._noise_buf.shape[0]:  # rest of the current block
        take = min(n, rig._noise_buf.shape[0] - rig._noise_i)
        E[:take] = rig._noise_buf[rig._noise_i:rig._noise_i + take]
        rig._noise_i += take
        i = take
    while n - i >= _NOISE_BLOCK:  # whole blocks, drawn in place
        blk = E[i:i + _NOISE_BLOCK]
        rig._rng.standard_normal(out=blk)
        rig._noise_rows(blk)  # in place (adds the sniffer turbulence)
        i += _NOISE_BLOCK
        rig._noise_buf, rig._noise_i = np.zeros((0, p)), 0  # used up: the next _noise() refills
    if i < n:  # a last block, partly used
        rig._noise_buf = rig._noise_rows(rig._rng.standard_normal((_NOISE_BLOCK, p)))
        rig._noise_i = n - i
        E[i:] = rig._noise_buf[:n - i]
    return E


#: Rows per noise block of ``RigSimulator._noise`` (its refill size).
_NOISE_BLOCK = 4096

#: Noise records of this process (:func:`_record_noise`), keyed by everything that determines them
#: (:func:`_noise_key`); oldest first, at most :data:`_NOISE_MEMO_MAX` (a 30 s record at 1 kHz is 6.5 MB).
_NOISE_MEMO = {}
_NOISE_MEMO_MAX = 8


def _noise_key(rig, n):
    """What fixes the next ``n`` rows of a RigSimulator's noise stream, or None (block buffer not used up).

    With the buffer used up (as after ``reset()``), the rows :func:`_rig_noise` returns are a function of the
    two generators' states (white noise, sniffer turbulence), the turbulence's last value and the rig's noise
    constants (sigmas and turbulence filter: from the spec, the condition and ``dt``).
    """
    if rig._noise_i < rig._noise_buf.shape[0]:
        return None
    return (repr(rig.spec), repr(rig.cond), float(rig.dt), len(rig.output_names), repr(rig._rng.bit_generator.state),
            repr(rig._turb_rng.bit_generator.state), float(rig._turb_x), int(n))


def _noise_state(rig):
    """The rig's noise-stream position: generator states, turbulence value, block buffer and its index."""
    return (rig._rng.bit_generator.state, rig._turb_rng.bit_generator.state, rig._turb_x, rig._noise_buf,
            rig._noise_i)


def _set_noise_state(rig, state):
    """Put the rig's noise stream at ``state`` (:func:`_noise_state`)."""
    rig._rng.bit_generator.state, rig._turb_rng.bit_generator.state, rig._turb_x, rig._noise_buf, \
        rig._noise_i = state


def clear_noise_memo():
    """Forget the memoised noise records (benchmarks that time the draw)."""
    _NOISE_MEMO.clear()


def _record_noise(rig, n):
    """:func:`_rig_noise` drawn once per process for equal streams: the array is shared, read it only.

    Both passes of a GLA run (open-loop reference, closed loop) start from ``reset()`` with the same seed, and
    every row of a frequency flies the same rig, so they all read the same noise record: it is drawn the first
    time and later calls get the same array (the same values bit for bit) with the rig's stream left exactly
    where drawing would leave it (generator states, turbulence, partly used block).  The kernel only reads it
    (``y_out`` is a new array).
    """
    key = _noise_key(rig, n) if _fast_rig(rig) else None
    if key is None:
        return _rig_noise(rig, n)
    hit = _NOISE_MEMO.get(key)
    if hit is not None:
        _set_noise_state(rig, hit[1])
        return hit[0]
    E = _rig_noise(rig, n)
    rig._noise_buf.flags.writeable = False  # shared with the memo's end state (the rig only reads it)
    while len(_NOISE_MEMO) >= _NOISE_MEMO_MAX:
        _NOISE_MEMO.pop(next(iter(_NOISE_MEMO)))
    _NOISE_MEMO[key] = (E, _noise_state(rig))
    return E


def _rig_inputs(rig, n):
    """State-independent terms of ``n`` samples of ``RigSimulator.measure()``/``step()`` from ``rig.k``.

    Returns ``(G, E)``: ``G`` (n, 9) the gust ``g(t_k + dt/2)`` of the state update, ``g(t_k)``
    of the output feedthrough (``RigSimulator._gust``: vane angle, rate, acceleration at the
    model, angle at the sniffer) and the vane angle at ``t_k``; ``E`` (n, p) the unit noise rows
    (zeros when the rig is noise-free) drawn from the rig's own stream, which is advanced by ``n``
    samples (scaled by ``rig._sigma`` in the kernel); ``E`` may be shared (:func:`_record_noise`): read only.

    All columns are sinusoids of one phase ``pm = w (t_k - t_model) + theta_0`` shifted by
    constants, so ``G = [sin pm, cos pm] K`` with a (2, 9) matrix ``K`` of angle-addition
    coefficients (``RigSimulator`` calls ``sin`` on each shifted argument: the same values to
    round-off, about 1e-15 of the amplitude).
    """
    p = len(rig.output_names)
    E = _record_noise(rig, n) if rig.noise else np.zeros((n, p))
    if not rig.freq_hz:
        return np.zeros((n, 9)), E
    w = 2.0 * math.pi * rig.freq_hz
    a = rig.amp_deg
    pm = w * ((rig.k + np.arange(n)) * rig.dt - rig.t_model) + rig.phase_rad
    SC = np.empty((n, 2))
    np.sin(pm, out=SC[:, 0])
    np.cos(pm, out=SC[:, 1])
    K = np.zeros((2, 9))
    for col, d in ((0, 0.5 * w * rig.dt), (4, 0.0)):  # mid-sample (state update), sample (outputs)
        cd, sd = (1.0, 0.0) if d == 0.0 else (math.cos(d), math.sin(d))
        K[:, col] = a * cd, a * sd                                  # a sin(pm + d)
        K[:, col + 1] = -a * w * sd, a * w * cd                     # a w cos(pm + d)
        K[:, col + 2] = -w * w * K[:, col]                           # -w^2 a sin(pm + d)
        ds = d + w * (rig.t_model - rig.t_snf)                       # a sin at the sniffer
        K[:, col + 3] = a * math.cos(ds), a * math.sin(ds)
    dv = w * rig.t_model                                             # vane angle sin(w t_k + theta_0)
    K[:, 8] = a * math.cos(dv), a * math.sin(dv)
    return SC @ K, E


def _rig_plant(rig):
    """The rig in kernel form ``(Ad, Bu, C_y, B_w, D_w)`` for :func:`_rig_inputs`' ``G``: outputs
    all ``measure()`` columns (``C`` and a zero row for the vane), ``B_w = [Bg 0 0]``,
    ``D_w = [[0 Dg 0], [0 0 1]]``."""
    m = rig._m
    nz, p0 = m.Ad.shape[0], m.C.shape[0]
    Cy = np.vstack([m.C, np.zeros((1, nz))])
    Dw = np.zeros((p0 + 1, 9))
    Dw[:p0, 4:8] = m.Dg
    Dw[p0, 8] = 1.0
    return m.Ad, m.Bu, Cy, np.hstack([m.Bg, np.zeros((nz, 5))]), Dw


def _open_loop_rig(rig, n):
    """``n`` samples of measure()/step(zeros) on a RigSimulator through the compiled kernel.

    The kernel with no controller: its command is 0, clipped to the limits as ``step()`` does.
    """
    from gustcli.sim.kernel import closed_loop

    G, E = _rig_inputs(rig, n)
    z0 = np.zeros((0, 0))
    out = closed_loop(n, _rig_plant(rig), (z0, np.zeros((0, 3)), z0, np.zeros((3, 0))),
                      lo=rig._lo, hi=rig._hi, w=G, wy=E, wy_scale=rig._sigma, meas=np.zeros(0, dtype=int),
                      x0=rig.z, states=False)
    rig.z = out["x_end"]
    rig.k += n
    rig._u_last = np.clip(np.zeros(3), rig._lo, rig._hi)
    return out["y"]


def _run_feedback_rig(rig, ctrl, n_steps, ramp, ext=None, record=None, outputs=None):
    """:func:`run_feedback` on a RigSimulator: the same loop in the compiled kernel (:mod:`gustcli.sim.kernel`).

    All ``measure()`` columns are formed in the kernel (``C z + Dg g`` plus the precomputed vane and
    noise terms; with ``outputs``, those and the measured ones only); the controller reads the measured
    rows; the states are not recorded (``record`` rows are formed in the kernel).
    """
    from gustcli.sim.kernel import closed_loop

    midx = _rig_meas_index(rig, ctrl)
    oidx = _output_index(rig, outputs)
    rows = None if oidx is None else np.union1d(oidx, midx)  # formed rows, increasing
    n = n_steps
    ns = ctrl.B_s.shape[1]
    ext = np.zeros((n, ns)) if ext is None else np.ascontiguousarray(ext[:n], dtype=float)
    G, E = _rig_inputs(rig, n)
    # commands clipped by the rig (step 4 of the kernel); the estimator is fed the ramped
    # controller output u (feedback="output"), as measure()/step() did
    # the gust enters the rig through Bg (plant input w), the external signal the controller
    # through B_s and D_s
    out = closed_loop(n, _rig_plant(rig), (ctrl.A, ctrl.B_u, ctrl.B_y, ctrl.C),
                      lo=rig._lo, hi=rig._hi, ramp=np.asarray(ramp, dtype=float)[:n], filt=ctrl.filt,
                      feedback="output", w=G, wy=E, wy_scale=rig._sigma, wc=_gemv_rows(ctrl.B_s, ext) if ns else None,
                      wu=_gemv_rows(ctrl.D_s, ext) if ns else None, x0=rig.z, meas=midx, states=False,
                      record=record, y_rows=rows)  # E may be the memo's noise record: outputs in a new array
    rig.z = out["x_end"]
    rig.k += n
    if n:
        rig._u_last = out["applied"][n - 1].copy()
    y = out["y"] if rows is None else out["y"][:, np.searchsorted(rows, oidx)]
    return {"y": y, "u": out["u"], "cmd": out["cmd"], "rec": out["rec"]}


def filter_signal(ctrl, s):
    """Run a controller that reads only external signals (no feedback) over a record.

    Parameters
    ----------
    ctrl : DiscreteController
        ``B_y`` and ``B_u`` must be empty / zero (Boeing feedforward, eqs. 29-30).
    s : ndarray, shape (N, ns)

    Returns
    -------
    u_raw : ndarray, shape (N, m)
    """
    from gustcli.sim.kernel import lti_states

    N = s.shape[0]
    Bs_s = s @ ctrl.B_s.T  # (N, n)
    X = lti_states(ctrl.A, Bs_s, np.zeros(ctrl.A.shape[0]))[:N]
    return X @ ctrl.C.T + s @ ctrl.D_s.T


def run_feedforward(rig, ctrl, s, ramp):
    """Boeing feedforward run: command from the vane estimate, rig simulated vectorised.

    Parameters
    ----------
    rig : RigSimulator-like with ``simulate(cmd) -> RigRun``
    ctrl : DiscreteController
    s : ndarray, shape (N, 3)
        Estimated vane position/rate/acceleration at the model.
    ramp : ndarray, shape (N,)

    Returns
    -------
    run : RigRun
    u : ndarray, shape (N, m)
        Ramped command (before clipping).
    """
    u = ramp[:, None] * filter_signal(ctrl, s)
    return rig.simulate(u), u


def closed_loop_matrix(Phi, G_u, C, D_u, ctrl, meas_rows):
    """Closed-loop state matrix of a discrete plant with a discrete controller.

    Plant ``x+ = Phi x + G_u cmd``, ``y = C x + D_u cmd`` (measured rows
    ``meas_rows``); controller as in :func:`run_feedback` with ramp = 1, no
    saturation, zero external signal.  A direct feedthrough ``D_u`` from the
    command to a measured output is taken one sample late, as in the loop
    (``measure()`` precedes ``step()``).

    Returns
    -------
    Acl : ndarray, shape (n + nc + nf, n + nc + nf)
    """
    n = Phi.shape[0]
    nc = ctrl.A.shape[0]
    Cm = C[meas_rows]
    if np.any(D_u[meas_rows]):
        raise ValueError("command feedthrough to a measured output is not supported")
    # u = Cc xi ; xi+ = A xi + B_u u + B_y Cm x
    Kc = ctrl.C
    if ctrl.filt is None:
        top = np.hstack([Phi, G_u @ Kc])
        mid = np.hstack([ctrl.B_y @ Cm, ctrl.A + ctrl.B_u @ Kc])
        return np.vstack([top, mid])
    Pf, Gf, Cf, Df = ctrl.filt
    nf = Pf.shape[0]
    # cmd = Cf f + Df u
    top = np.hstack([Phi, G_u @ Df @ Kc, G_u @ Cf])
    mid = np.hstack([ctrl.B_y @ Cm, ctrl.A + ctrl.B_u @ Kc, np.zeros((nc, nf))])
    bot = np.hstack([np.zeros((nf, n)), Gf @ Kc, Pf])
    return np.vstack([top, mid, bot])


def spectral_radius(A):
    """Largest eigenvalue modulus of a square matrix (< 1: discrete-time stable)."""
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0


def _open_loop_record(rig, n_steps, vectorised):
    rig.reset()
    if vectorised:
        run = rig.simulate(np.zeros((n_steps, 3)))
        return np.column_stack([run.signals[nm] for nm in rig.output_names])
    if _fast_rig(rig):
        return _open_loop_rig(rig, n_steps)
    Y = np.empty((n_steps, len(rig.output_names)))
    zero = np.zeros(3)
    for k in range(n_steps):
        Y[k] = rig.measure()
        rig.step(zero)
    return Y


#: Open-loop reference records of this process, keyed by everything that determines them (:func:`_open_loop_key`);
#: oldest first, at most :data:`_OPEN_LOOP_MEMO_MAX` (a 30 s record at 1 kHz is 6.7 MB).
_OPEN_LOOP_MEMO = {}
_OPEN_LOOP_MEMO_MAX = 8


def _open_loop_key(rig, n_steps, vectorised):
    """What fixes the open-loop record of a :class:`RigSimulator` from its reset state, or None (other rigs).

    The record is a function of the rig's construction arguments only (spec, condition, dt, vane frequency,
    phase and amplitude, noise seed and switches): ``reset()`` restarts the state and both noise streams.
    ``repr`` of the spec and condition is exact (floats print round-trip) and works for unhashable fields.
    """
    if not _fast_rig(rig):
        return None
    return (repr(rig.spec), repr(rig.cond), float(rig.dt), float(rig.freq_hz), float(rig.phase_rad),
            float(rig.amp_deg), bool(rig.noise), repr(rig.seed), bool(rig.steady_start), int(n_steps),
            bool(vectorised))


def clear_open_loop_memo():
    """Forget the memoised open-loop records (benchmarks that time the reference pass)."""
    _OPEN_LOOP_MEMO.clear()


def _open_loop_memo(rig, n_steps, vectorised):
    """:func:`_open_loop_record`, computed once per process for equal rigs (a copy is returned).

    The rows of one frequency (three estimation schemes, sensitivity cases) fly the same rig with the same seed,
    so their reference passes are identical; the rig is left reset either way.
    """
    key = _open_loop_key(rig, n_steps, vectorised)
    if key is not None and key in _OPEN_LOOP_MEMO:
        rig.reset()
        return _OPEN_LOOP_MEMO[key].copy()
    Y = _open_loop_record(rig, n_steps, vectorised)
    if key is not None:
        while len(_OPEN_LOOP_MEMO) >= _OPEN_LOOP_MEMO_MAX:
            _OPEN_LOOP_MEMO.pop(next(iter(_OPEN_LOOP_MEMO)))
        _OPEN_LOOP_MEMO[key] = Y.copy()
    return Y


def run_gla_case(rig, ctrl, n_steps, engage_s, ramp_s, external=None, feedforward=False, record=None,
                 outputs=None):
    """One GLA run: open-loop reference pass, then the run with the controller engaged.

    Both passes start from the rig's reset state with the same noise stream, so
    the sniffer record seen by the estimators is identical in both (the sniffer
    does not depend on the wing) and the open-loop pass is the reference of the
    RMS reductions.

    Parameters
    ----------
    rig : RigSimulator-like
        ``reset()``, ``measure()``, ``step()``, ``simulate()``, ``output_names``, ``dt``.
    ctrl : DiscreteController
    n_steps : int
    engage_s, ramp_s : float
        Engagement time and ramp-in duration [s].
    external : callable, optional
        ``external(Y_open_loop) -> (N, ns)`` external signals for the controller
        (vane estimate from the sniffer), computed from the open-loop pass.
    feedforward : bool
        The controller reads no sensor (Boeing): vectorised rig simulation.
    record : ndarray, shape (r, nc), optional
        Rows of controller-state combinations to record (e.g. the gust estimate).
    outputs : sequence of str, optional
        Rig outputs of the closed-loop record ``y_cl``, in this order (default all; :func:`run_feedback`).

    Returns
    -------
    dict
        ``t`` (N,), ``y_ol`` (N, p), ``y_cl`` (N, p or len(outputs)), ``cmd`` (N, m) command before
        clipping, ``ramp`` (N,), ``ext`` (N, ns), ``rec`` (N, r).

    Notes
    -----
    The open-loop pass of a ``RigSimulator`` is memoised per process (:func:`_open_loop_memo`): rows that
    differ only in the controller share it, bit for bit.  The noise record is drawn once for both passes (and
    every row flying the same rig, :func:`_record_noise`): the closed-loop pass reads the rows the open-loop
    pass drew.
    """
    dt = rig.dt
    t = dt * np.arange(n_steps)
    Y_ol = _open_loop_memo(rig, n_steps, vectorised=True if feedforward else False)
    ext = external(Y_ol) if external is not None else np.zeros((n_steps, ctrl.B_s.shape[1]))
    ramp = ramp_profile(t, engage_s, ramp_s)
    rig.reset()
    rec = None
    if feedforward:
        run, cmd = run_feedforward(rig, ctrl, ext, ramp)
        Y_cl = np.column_stack([run.signals[nm] for nm in (rig.output_names if outputs is None else outputs)])
    else:
        out = run_feedback(rig, ctrl, n_steps, ramp, ext, record=record, outputs=outputs)
        Y_cl, cmd, rec = out["y"], out["cmd"], out.get("rec")
    return {"t": t, "y_ol": Y_ol, "y_cl": Y_cl, "cmd": cmd, "ramp": ramp, "ext": ext, "rec": rec}
