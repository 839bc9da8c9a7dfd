"""gustcli.sim.kernel: the compiled closed loop against independent references.

References: a plain NumPy loop written here from the kernel's documented steps (saturation,
rate limit, ramp, command filter, both feedback modes), ``scipy.signal.dlsim`` on the loop
closed analytically (no limits active), and the tdt2025 campaign loop through the rig's own
``measure()``/``step()`` (the code path before the kernel).  "Equal" means, per channel,
``max |a - b| <= 1e-9 max |b|``: the kernel sums each product in column order, BLAS in blocks.
"""

import numpy as np
import pytest
import scipy.signal

from gustcli.sim import kernel

RTOL = 1e-9


def _close(a, b, rtol=RTOL):
    a, b = np.asarray(a, float), np.asarray(b, float)
    a2, b2 = a.reshape(a.shape[0], -1), b.reshape(b.shape[0], -1)
    return a.shape == b.shape and bool(np.all(np.abs(a2 - b2) <= rtol * np.abs(b2).max(axis=0)))


def _system(rng, nx=9, nc=5, m=2, q=3, nf=2, density=0.5):
    def sparse(r, c, scale):
        M = scale * rng.standard_normal((r, c))
        M[rng.random((r, c)) > density] = 0.0
        return M

    Ap = 0.9 * np.eye(nx) + sparse(nx, nx, 0.03)
    Ac = 0.85 * np.eye(nc) + sparse(nc, nc, 0.03)
    plant = (Ap, sparse(nx, m, 1.0), sparse(q, nx, 1.0))
    ctrl = (Ac, sparse(nc, m, 0.05), sparse(nc, q, 0.05), sparse(m, nc, 2.0))
    filt = (0.7 * np.eye(nf) + 0.05 * rng.standard_normal((nf, nf)), rng.standard_normal((nf, m)),
            rng.standard_normal((m, nf)), rng.standard_normal((m, m)))
    return plant, ctrl, filt


def _reference(n, plant, ctrl, lo, hi, ramp, rate, a0, filt, feedback, wx, wy, wc, wu, x0):
    """The kernel's steps 1-6 (module docstring), one NumPy statement each."""
    Ap, Bp, Cm = plant
    Ac, Bcu, Bcy, Cc = ctrl
    x, xc, a = x0.copy(), np.zeros(Ac.shape[0]), a0.copy()
    f = None if filt is None else np.zeros(filt[0].shape[0])
    out = {k: [] for k in ("x", "y", "u", "cmd", "applied")}
    for k in range(n):
        y = Cm @ x + wy[k]
        u = ramp[k] * (Cc @ xc + wu[k])
        if filt is None:
            cmd = u
        else:
            Pf, Gf, Cf, Df = filt
            cmd = Cf @ f + Df @ u
            f = Pf @ f + Gf @ u
        a = np.clip(np.clip(cmd, a - rate, a + rate), lo, hi)
        for key, v in (("x", x), ("y", y), ("u", u), ("cmd", cmd), ("applied", a)):
            out[key].append(v.copy())
        xc = Ac @ xc + Bcu @ (a if feedback == "applied" else u) + Bcy @ y + wc[k]
        x = Ap @ x + Bp @ a + wx[k]
    return {k: np.array(v) for k, v in out.items()}, x


@pytest.mark.parametrize("feedback", kernel.FEEDBACK)
@pytest.mark.parametrize("with_filter", [True, False])
def test_closed_loop_matches_numpy_reference_with_limits(feedback, with_filter):
    rng = np.random.default_rng(7)
    plant, ctrl, filt = _system(rng)
    filt = filt if with_filter else None
    n, nx, nc, m, q = 3000, 9, 5, 2, 3
    t = np.arange(n)
    wx = 0.5 * np.outer(np.sin(0.01 * t), rng.standard_normal(nx))
    wy = 0.1 * rng.standard_normal((n, q))
    wc = 0.01 * rng.standard_normal((n, nc))
    wu = 3.0 * np.sin(0.01 * t)[:, None] + 0.2 * rng.standard_normal((n, m))
    ramp = np.clip((t - 300) / 500.0, 0.0, 1.0)
    lo, hi, rate = np.array([-1.5, -2.0]), np.array([1.0, 2.5]), np.array([0.05, 0.2])
    a0 = np.array([0.3, -0.1])
    x0 = rng.standard_normal(nx)
    got = kernel.closed_loop(n, plant, ctrl, lo=lo, hi=hi, ramp=ramp, rate=rate, a0=a0, filt=filt,
                             feedback=feedback, wx=wx, wy=wy, wc=wc, wu=wu, x0=x0)
    ref, x_end = _reference(n, plant, ctrl, lo, hi, ramp, rate, a0, filt, feedback, wx, wy, wc, wu, x0)
    app = ref["applied"]
    # every limit is exercised: position at both ends, rate on both channels
    assert np.any(app == hi) and np.any(app == lo)
    assert np.all(np.max(np.abs(np.diff(app, axis=0)), axis=0) >= rate * (1 - 1e-12))
    for key in ("y", "u", "cmd", "applied"):
        assert _close(got[key], ref[key]), key
    assert _close(got["x"][:n], ref["x"]) and np.allclose(got["x"][n], x_end, rtol=RTOL, atol=0)


def test_linear_loop_matches_dlsim():
    """No limit active: the loop is LTI; closing it by hand and running dlsim gives the same outputs."""
    rng = np.random.default_rng(11)
    (Ap, Bp, Cm), (Ac, Bcu, Bcy, Cc), _ = _system(rng, nx=12, nc=6, m=2, q=4)
    Cc = 0.05 * Cc
    Ap = 0.9 * Ap / np.max(np.abs(np.linalg.eigvals(Ap)))  # plant stable with margin
    n = 4000
    nx, nc = 12, 6
    wx = rng.standard_normal((n, nx))
    wy = rng.standard_normal((n, 4))
    got = kernel.closed_loop(n, (Ap, Bp, Cm), (Ac, Bcu, Bcy, Cc), lo=-np.inf, hi=np.inf, wx=wx, wy=wy)
    # u = Cc xc (ramp 1); a = u; xc+ = Ac xc + Bcu u + Bcy (Cm x + wy); x+ = Ap x + Bp u + wx
    A = np.block([[Ap, Bp @ Cc], [Bcy @ Cm, Ac + Bcu @ Cc]])
    B = np.block([[np.eye(nx), np.zeros((nx, 4))], [np.zeros((nc, nx)), Bcy]])
    C = np.block([[Cm, np.zeros((4, nc))], [np.zeros((2, nx)), Cc]])
    D = np.block([[np.zeros((4, nx)), np.eye(4)], [np.zeros((2, nx + 4))]])
    assert np.max(np.abs(np.linalg.eigvals(A))) < 1.0 and np.any(Bp @ Cc) and np.any(Bcy @ Cm)
    _, yy, xx = scipy.signal.dlsim((A, B, C, D, 1.0), np.hstack([wx, wy]))
    assert np.abs(yy).max() > 1.0
    assert _close(got["y"], yy[:, :4]) and _close(got["u"], yy[:, 4:]) and _close(got["x"][:n], xx[:, :nx])


def test_lti_states_matches_dlsim_and_is_reproducible():
    rng = np.random.default_rng(2)
    A = 0.95 * np.eye(20) + 0.02 * rng.standard_normal((20, 20))
    w = rng.standard_normal((2500, 20))
    x0 = rng.standard_normal(20)
    X = kernel.lti_states(A, w, x0)
    _, _, xx = scipy.signal.dlsim((A, np.eye(20), np.eye(20), np.zeros((20, 20)), 1.0), w, x0=x0)
    assert X.shape == (2501, 20) and _close(X[:2500], xx)
    assert np.array_equal(X.view(np.int64), kernel.lti_states(A, w, x0).view(np.int64))


def test_csr_round_trip():
    rng = np.random.default_rng(0)
    M = rng.standard_normal((6, 4))
    M[rng.random((6, 4)) > 0.4] = 0.0
    P, I, X = kernel.csr(M)  # noqa: E741
    D = np.zeros_like(M)
    for r in range(6):
        D[r, I[P[r]:P[r + 1]]] = X[P[r]:P[r + 1]]
        assert np.all(np.diff(I[P[r]:P[r + 1]]) > 0)
    assert np.array_equal(D, M) and X.size == np.count_nonzero(M)
    assert [a.size for a in kernel.csr(np.zeros((0, 3)))] == [1, 0, 0]


def test_bad_arguments_are_refused():
    z = np.zeros((2, 2))
    with pytest.raises(ValueError, match="feedback"):
        kernel.closed_loop(3, (z, z, z), (z, z, z, z), lo=-1, hi=1, feedback="nope")
    with pytest.raises(ValueError, match="wx"):
        kernel.closed_loop(3, (z, z, z), (z, z, z, z), lo=-1, hi=1, wx=np.zeros((2, 2)))


def test_tdt2025_campaign_loop_matches_the_loop_before_the_kernel():
    """The campaign's RigSimulator loop (now the kernel) against ``measure()``/``step()`` on the full rig.

    A 10-state controller reading the NASA design's four sensors, 0.5 Hz vanes with noise,
    engaged with a 1 s ramp and driven hard enough that the rig clips the commands.
    """
    from gustcli.campaigns.tdt2025 import loop, rig as rig_mod

    rng = np.random.default_rng(5)
    nc, m, q = 10, 3, 4
    meas = ["A111z", "A104z", "SG01", "SG03"]
    ctrl = loop.DiscreteController(0.95 * np.eye(nc) + 0.01 * rng.standard_normal((nc, nc)),
                                   0.01 * rng.standard_normal((nc, m)), 0.02 * rng.standard_normal((nc, q)),
                                   np.zeros((nc, 0)), 4.0 * rng.standard_normal((m, nc)), np.zeros((m, 0)),
                                   1e-3, meas, None)
    outs = []
    for fn in (loop._run_feedback_generic, loop.run_feedback):
        r = rig_mod.RigSimulator(freq_hz=0.5, seed=3, phase_rad=1.1)
        n = 4000
        ramp = loop.ramp_profile(1e-3 * np.arange(n), 1.0, 1.0)
        outs.append((fn(r, ctrl, n, ramp), r.z.copy()))
    (a, za), (b, zb) = outs
    assert np.abs(a["cmd"]).max() > 10.0  # clipping active
    for key in ("y", "u", "cmd"):
        assert _close(b[key], a[key]), key
    assert np.allclose(zb, za, rtol=RTOL, atol=RTOL * np.abs(za).max())


def test_one_compiled_signature_serves_every_call():
    """The wrappers normalise layouts (C-contiguous, writable), so the warm-up of compile_seconds()
    is the signature every later call uses (a second one would cost a second JIT compile)."""
    kernel.compile_seconds()
    z = np.zeros((3, 3))
    ro = np.broadcast_to(np.ones(3), (40, 3))  # read-only, non-contiguous input
    kernel.closed_loop(40, (np.eye(3), z, z), (z, z, z, z), lo=-1, hi=1, ramp=np.ones(80)[::2], rate=0.1, wy=ro)
    kernel.lti_states(np.eye(3), ro, np.zeros(3))
    assert len(kernel._loop.signatures) == 1 and len(kernel._lti.signatures) == 1


def test_outputs_formed_in_the_loop_match_the_reference():
    """``meas`` / ``D_w`` / ``wy_scale`` / ``record`` / ``states=False``: the outputs the loop forms itself
    (all rows of C, the w feedthrough, scaled w_y, controller-state records) against NumPy on the
    recorded state sequence of the same loop, and the controller reading only the ``meas`` rows."""
    rng = np.random.default_rng(21)
    (Ap, Bp, Cm), (Ac, Bcu, Bcy, Cc), filt = _system(rng, nx=10, nc=4, m=2, q=3)
    ny, nw, n = 6, 3, 2500
    C = rng.standard_normal((ny, 10))
    C[rng.random((ny, 10)) > 0.6] = 0.0
    meas = np.array([4, 1, 5])
    Bw, Dw = rng.standard_normal((10, nw)), rng.standard_normal((ny, nw))
    w = rng.standard_normal((n, nw))
    e = rng.standard_normal((n, ny))
    sig = rng.uniform(0.1, 2.0, ny)
    R = rng.standard_normal((2, 4))
    ramp = np.clip((np.arange(n) - 200) / 300.0, 0.0, 1.0)
    kw = dict(lo=-0.8, hi=0.8, ramp=ramp, filt=filt, w=w, x0=rng.standard_normal(10))
    got = kernel.closed_loop(n, (Ap, Bp, C, Bw, Dw), (Ac, Bcu, Bcy, Cc), wy=e, wy_scale=sig, meas=meas,
                             states=False, record=R, **kw)
    assert got["x"] is None and got["xc"] is None
    # reference: the measured rows folded into wy of a loop reading exactly those rows, states recorded
    wy_m = (w @ Dw.T + e * sig)[:, meas]
    ref = kernel.closed_loop(n, (Ap, Bp, C[meas], Bw), (Ac, Bcu, Bcy, Cc), wy=wy_m, **kw)
    assert np.any(np.abs(ref["applied"]) == 0.8)  # the limits are active
    for key in ("u", "cmd", "applied"):
        assert _close(got[key], ref[key]), key
    assert _close(got["y"], ref["x"][:n] @ C.T + w @ Dw.T + e * sig)
    assert _close(got["rec"], ref["xc"][:n] @ R.T)
    assert np.allclose(got["x_end"], ref["x"][n], rtol=RTOL, atol=0)
    assert np.allclose(got["xc_end"], ref["xc"][n], rtol=RTOL, atol=0)
    with pytest.raises(ValueError, match="meas"):
        kernel.closed_loop(3, (np.eye(2), np.zeros((2, 1)), np.eye(2)), (np.zeros((0, 0)),) * 4, lo=-1, hi=1,
                           meas=[2])


def _form_mv():
    """A compiled ``kernel._mvt`` call: the kernel form ``M`` times ``v``."""
    from numba import njit

    @njit
    def mv(M, v):
        out = np.empty(M[0].size - 1)
        kernel._mvt(M, v, out)
        return out

    return mv


def _structured_matrix(rng, scattered):
    """A (40, 45) matrix with every part of the kernel form: a band of dense columns, diagonals, scattered entries."""
    M = np.zeros((40, 45))
    M[:30, 30:42] = rng.standard_normal((30, 12))          # a band of dense columns
    i = np.arange(30)
    M[i, i] = rng.standard_normal(30)                       # diagonals
    M[i[:-6], i[:-6] + 6] = rng.standard_normal(24)
    M[rng.integers(0, 40, scattered), rng.integers(0, 45, scattered)] = rng.standard_normal(scattered)  # scattered
    return M


def test_matrix_form_multiplies_exactly_as_stored():
    """Every part of the kernel form (bands, diagonals, sparse rows) together reproduce M v."""
    mv = _form_mv()
    rng = np.random.default_rng(4)
    M = _structured_matrix(rng, 15)
    F = kernel.matrix(M)
    assert F[3].size >= 2 and F[8].size >= 2 and F[2].size > 0  # diagonals, bands and sparse rows used
    for _ in range(3):
        v = rng.standard_normal(45)
        np.testing.assert_allclose(mv(F, v), M @ v, rtol=1e-13, atol=1e-13 * np.abs(M).sum())


def _bits(a):
    a = np.ascontiguousarray(a)
    return a.shape, a.tobytes()


def test_row_selected_form_sums_every_row_as_the_full_form():
    """matrix(M, rows) v is (matrix(M) v)[rows] bit for bit: bands, diagonals and sparse rows all cut; the
    form of M[rows] built afresh groups the entries otherwise (so it is not what the selection returns)."""
    mv = _form_mv()
    rng = np.random.default_rng(9)
    M = _structured_matrix(rng, 25)
    F = kernel.matrix(M)
    assert F[3].size >= 2 and F[8].size >= 2 and F[2].size > 0
    rows = np.array([0, 3, 4, 17, 29, 33, 39])
    S = kernel.matrix(M, rows)
    for _ in range(5):
        v = rng.standard_normal(45) * 10.0 ** rng.uniform(-3, 3, 45)
        assert _bits(mv(S, v)) == _bits(mv(F, v)[rows])
    assert kernel.matrix(M, rows) is S                        # cached
    with pytest.raises(ValueError, match="increasing"):
        kernel.matrix(M, [3, 1])


def test_loop_forming_some_outputs_equals_forming_all_bit_for_bit():
    """closed_loop with y_rows: the formed columns, commands and final states are the full run's, bit for bit."""
    rng = np.random.default_rng(23)
    (Ap, Bp, _), (Ac, Bcu, Bcy, Cc), filt = _system(rng, nx=10, nc=4, m=2, q=3)
    ny, nw, n = 8, 3, 2000
    C = rng.standard_normal((ny, 10))
    C[rng.random((ny, 10)) > 0.7] = 0.0
    meas = np.array([6, 1, 4])
    Bw, Dw = rng.standard_normal((10, nw)), rng.standard_normal((ny, nw))
    kw = dict(lo=-0.8, hi=0.8, ramp=np.clip(np.arange(n) / 300.0, 0.0, 1.0), filt=filt,
              w=rng.standard_normal((n, nw)), wy=rng.standard_normal((n, ny)), wy_scale=rng.uniform(0.1, 2.0, ny),
              x0=rng.standard_normal(10), meas=meas, states=False)
    full = kernel.closed_loop(n, (Ap, Bp, C, Bw, Dw), (Ac, Bcu, Bcy, Cc), **kw)
    rows = np.array([1, 2, 4, 6])
    part = kernel.closed_loop(n, (Ap, Bp, C, Bw, Dw), (Ac, Bcu, Bcy, Cc), y_rows=rows, **kw)
    assert np.any(np.abs(full["applied"]) == 0.8)  # the limits are active
    assert _bits(part["y"]) == _bits(full["y"][:, rows])
    for key in ("u", "cmd", "applied", "x_end", "xc_end"):
        assert _bits(part[key]) == _bits(full[key]), key
    with pytest.raises(ValueError, match="measured rows"):
        kernel.closed_loop(n, (Ap, Bp, C, Bw, Dw), (Ac, Bcu, Bcy, Cc), y_rows=[1, 2, 4], **kw)
