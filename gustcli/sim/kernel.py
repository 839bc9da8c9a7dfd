"""Compiled closed-loop kernel: a discrete plant and a discrete controller stepped sample by sample.

One loop for every sampled closed loop of the campaigns (saturation, rate limits, engagement
ramps, estimator feedback of the command), compiled with numba (``cache=True``: the machine code
is written beside this module on first use and reloaded by later processes).

Why numba: the loop is sequential (a saturation or rate limit makes the closed loop nonlinear, so
a lifted/block formulation needs an exact sample-by-sample fallback anyway), its arithmetic is a
handful of small matrix-vector products per sample, and in NumPy each of those is a Python-level
call costing more than the arithmetic (``scipy.signal.dlsim`` runs the *linear* loop at ~6 us per
sample for this reason).  A compiled loop removes the per-call cost; a C extension would do the
same but needs a build step, numba is a pure wheel.

Matrices are passed in kernel form (:func:`matrix`): the columns that are mostly nonzero are
stored dense in row bands and multiplied four columns at a time (the controllers; the actuator,
lag and gust columns of the rig's modal rows), diagonals of the rest as diagonal segments (the
tdt2025 rig couples each modal state to three others, 12 states apart), the remainder as
compressed sparse rows (the rig's state matrix is 84 % zeros).  All three loops run over
contiguous index ranges the compiler vectorises.  No ``fastmath``: the summation order is fixed
by the matrix, so a run is bit-reproducible on a given machine (it is *not* bit-identical to BLAS
``gemv``, whose blocking sums in another order; the difference is round-off, see
``tests/unit/sim/test_kernel.py``).

Per sample ``k`` (all exogenous terms precomputed by the caller, one row per sample):

1. outputs ``y = C x + D_w w[k] + s * w_y[k]`` (``s`` a factor per output, e.g. noise sigmas;
   strictly proper plant: ``y`` does not depend on the command of sample ``k``); the controller
   reads the measured rows ``y_m = y[meas]``, the others are outputs only (formed here, so the
   caller needs no state record to form them; ``y_rows`` forms only some of them);
2. controller output ``u = ramp[k] (C_c x_c + w_u[k])`` (engagement ramp);
3. command filter (optional) ``cmd = C_f f + D_f u``, ``f+ = P_f f + G_f u`` (else ``cmd = u``);
4. actuator limits: rate ``a = clip(cmd, a_prev - r, a_prev + r)`` (``r`` per sample; none by default),
   then position ``a = clip(a, lo, hi)``;
5. controller update ``x_c+ = A_c x_c + B_cu v + B_cy y_m + w_c[k]`` with ``v = u`` (the
   controller's own output, ``feedback="output"``) or ``v = a`` (the applied command,
   ``feedback="applied"``);
6. plant update ``x+ = A_p x + B_p a + B_w w[k] + w_x[k]``.

Public functions: :func:`csr`, :func:`matrix`, :func:`closed_loop` (the loop), :func:`lti_states` (the open-loop
special case ``x+ = A x + w[k]``), :func:`compile_seconds` (one-time JIT/cache-load cost).
"""

import hashlib
import time

import numpy as np
from numba import njit, uint64

__all__ = ["csr", "matrix", "closed_loop", "lti_states", "compile_seconds", "FEEDBACK"]

#: What the controller's command input ``B_cu`` is fed with.
FEEDBACK = ("output", "applied")


def csr(M, n_cols=None):
    """Compressed sparse rows of a dense matrix (entries in ascending column order per row).

    Parameters
    ----------
    M : array_like, shape (r, c)
    n_cols : int, optional
        Column count when ``M`` is empty (r = 0 or c = 0).

    Returns
    -------
    tuple of ndarray
        ``(indptr (r + 1,) int64, indices (nnz,) int64, data (nnz,) float64)``.
    """
    M = np.asarray(M, dtype=float)
    if M.ndim != 2:
        M = M.reshape(M.shape[0] if M.ndim else 0, -1 if n_cols is None else n_cols)
    rows, cols = np.nonzero(M)  # row-major order: ascending columns within a row
    indptr = np.zeros(M.shape[0] + 1, dtype=np.int64)
    np.add.at(indptr, rows + 1, 1)
    return np.cumsum(indptr), cols.astype(np.int64), M[rows, cols].astype(np.float64)


#: Columns with at least this fraction of nonzeros (and at least :data:`DENSE_MIN` of them) are
#: stored dense in row bands and multiplied four columns at a time, which the compiler vectorises.
DENSE_FRACTION = 0.3
DENSE_MIN = 4
#: A dense column joins the current band while the band's row span grows by at most this factor
#: and the column covers at least :data:`BAND_COVER` of it (else it starts a new band).  A band's
#: first and last rows are then dropped while less than :data:`BAND_ROW` of their entries are
#: nonzero (those entries stay sparse), and neighbouring bands left on the same rows are merged.
BAND_GROW = 1.25
BAND_COVER = 0.6
BAND_ROW = 0.5
#: Diagonals (offset ``c - r``) of the remaining entries with at least :data:`DIAG_MIN` nonzeros
#: filling at least :data:`DIAG_FILL` of their span are stored as diagonal segments (the tdt2025
#: rig's modal rows couple state ``i`` to ``i +- 12 t``: seven diagonals), vectorised the same way.
DIAG_MIN = 8
DIAG_FILL = 0.5


def _bands(S, J):
    """Group the dense columns ``J`` of ``S`` into row bands (:data:`BAND_GROW`, :data:`BAND_COVER`)."""
    bands = []
    for j in J:
        rows = np.flatnonzero(S[:, j])
        lo, hi = int(rows[0]), int(rows[-1]) + 1
        if bands:
            b = bands[-1]
            ulo, uhi = min(b[1], lo), max(b[2], hi)
            if uhi - ulo <= BAND_GROW * (b[2] - b[1]) and hi - lo >= BAND_COVER * (uhi - ulo):
                b[0].append(j)
                b[1], b[2] = ulo, uhi
                continue
        bands.append([[j], lo, hi])
    for b in bands:
        cols = b[0]
        while b[2] > b[1] and np.count_nonzero(S[b[2] - 1, cols]) < BAND_ROW * len(cols):
            b[2] -= 1
        while b[2] > b[1] and np.count_nonzero(S[b[1], cols]) < BAND_ROW * len(cols):
            b[1] += 1
    merged = []
    for b in bands:
        if b[2] <= b[1]:
            continue
        if merged and merged[-1][1:] == b[1:]:
            merged[-1][0].extend(b[0])
        else:
            merged.append(b)
    return merged


#: Kernel forms of recently converted matrices, keyed by shape and content (a campaign converts the
#: same rig and controller matrices for every run); at most :data:`_CACHE_SIZE` entries.
_FORMS = {}
_CACHE_SIZE = 64


def matrix(M, rows=None):
    """Kernel form of a matrix ``M`` (r, c): a tuple of 13 arrays, three parts summed in a fixed order.

    1. compressed sparse rows ``(P, I, X)`` (:func:`csr`) of the entries not in 2 or 3;
    2. diagonal segments ``(DO, DS, DL, DP, DV)``: entries ``(DS[i] + t, DS[i] + t + DO[i])``,
       ``t < DL[i]``, values ``DV[DP[i] + t]`` -- diagonals of the entries not in 3 with at least
       :data:`DIAG_MIN` nonzeros filling :data:`DIAG_FILL` of their span;
    3. dense row bands ``(BC, BS, BL, BV, J)``: band ``b`` holds the columns ``J[i]``,
       ``BC[b] <= i < BC[b + 1]``, over the rows ``BS[b] + t``, ``t < BL[b]``, values ``BV[i, t]``
       (``BV`` zero-padded) -- the columns with at least :data:`DENSE_FRACTION` x r and
       :data:`DENSE_MIN` nonzeros, grouped by :func:`_bands`.

    A product ``M v`` sums, per output entry, the sparse products of its row (four partial sums
    over the entries ``j mod 4`` in ascending column order, added as ``(s0 + s1) + (s2 + s3)``,
    then the remainder), then the diagonals in ascending offset, then the bands' columns in
    order (left to right, four at a time): a fixed order, so results are reproducible bit for bit.
    The arrays are shared between calls with equal matrices (read-only to the kernel).

    ``rows`` (strictly increasing row indices, optional): the form of ``M[rows]`` that sums every
    row exactly as the form of ``M`` does (:func:`_select_rows`), so ``matrix(M, rows) v`` is
    ``(matrix(M) v)[rows]`` bit for bit (the form of ``M[rows]`` built afresh could group the entries
    otherwise and differ by round-off).
    """
    M = np.array(M, dtype=float, ndmin=2)
    key = (M.shape, hashlib.blake2b(M.tobytes(), digest_size=16).digest())
    form = _FORMS.get(key)
    if form is None:
        if len(_FORMS) >= _CACHE_SIZE:
            _FORMS.pop(next(iter(_FORMS)))
        form = _FORMS[key] = _matrix(M)
    if rows is None:
        return form
    rows = np.asarray(rows, dtype=np.int64).reshape(-1)
    if rows.size and (rows[0] < 0 or rows[-1] >= M.shape[0] or np.any(np.diff(rows) <= 0)):
        raise ValueError(f"rows must be strictly increasing indices of the {M.shape[0]} rows, got {rows.tolist()}")
    rkey = key + (rows.tobytes(),)
    sub = _FORMS.get(rkey)
    if sub is None:
        if len(_FORMS) >= _CACHE_SIZE:
            _FORMS.pop(next(iter(_FORMS)))
        sub = _FORMS[rkey] = _select_rows(form, rows)
    return sub


def _select_rows(form, rows):
    """The kernel form ``form`` restricted to ``rows`` (increasing), every row summed in the same order.

    Sparse rows keep their entries in order; each selected row's diagonal entries become one-entry
    segments in the order of their diagonals (the order they are added in); each band keeps its
    columns and their grouping by four, over its selected rows (contiguous in the new numbering).
    """
    P, I, X, DO, DS, DL, DP, DV, BC, BS, BL, BV, J = form  # noqa: E741
    new = {int(r): i for i, r in enumerate(rows)}
    take = [np.arange(P[r], P[r + 1]) for r in rows]
    take = np.concatenate(take) if take else np.zeros(0, dtype=np.int64)
    P2 = np.zeros(rows.size + 1, dtype=np.int64)
    P2[1:] = np.cumsum(P[rows + 1] - P[rows])
    do, ds, dv = [], [], []
    for d in range(DO.size):
        for t in range(int(DL[d])):
            r = int(DS[d]) + t
            if r in new:  # entry (r, r + DO[d]) -> row new[r], same column
                ds.append(new[r])
                do.append(r + int(DO[d]) - new[r])
                dv.append(DV[DP[d] + t:DP[d] + t + 1])
    bs, bl, sel = [], [], []
    for b in range(BS.size):
        rs = [r for r in range(int(BS[b]), int(BS[b] + BL[b])) if r in new]
        bs.append(new[rs[0]] if rs else 0)
        bl.append(len(rs))
        sel.append([r - int(BS[b]) for r in rs])
    BV2 = np.zeros((J.size, max(bl, default=0)))
    for b in range(BS.size):
        BV2[BC[b]:BC[b + 1], :bl[b]] = BV[BC[b]:BC[b + 1]][:, sel[b]]
    i64 = np.int64
    return (P2, I[take].astype(i64), X[take].astype(np.float64), np.asarray(do, dtype=i64)) + \
        _segments(ds, [1] * len(ds), dv) + (BC, np.asarray(bs, dtype=i64), np.asarray(bl, dtype=i64), BV2, J)


def _matrix(M):
    """:func:`matrix` without the cache."""
    r, c = M.shape
    S = M.copy()
    nnz_col = np.count_nonzero(S, axis=0) if S.size else np.zeros(c, int)
    bands = _bands(S, np.flatnonzero((nnz_col >= max(DENSE_MIN, 1)) & (nnz_col >= DENSE_FRACTION * r)))
    bc, bs, bl, bv, J = [0], [], [], [], []
    for cols, lo, hi in bands:
        J.extend(cols)
        bc.append(bc[-1] + len(cols))
        bs.append(lo)
        bl.append(hi - lo)
        bv.append(S[lo:hi, cols].T)
        S[lo:hi, cols] = 0.0
    J = np.array(J, dtype=np.int64)
    ds, dl, dv, do = [], [], [], []
    if S.size:
        rr, cc = np.nonzero(S)
        off = cc - rr
        for d in np.unique(off):
            rows = rr[off == d]
            span = rows[-1] + 1 - rows[0]
            if rows.size >= DIAG_MIN and rows.size >= DIAG_FILL * span:
                t = np.arange(rows[0], rows[-1] + 1)
                do.append(d)
                ds.append(rows[0])
                dl.append(span)
                dv.append(S[t, t + d].copy())
                S[t, t + d] = 0.0
    P, I, X = csr(S)  # noqa: E741
    i64 = np.int64
    BV = np.zeros((J.size, max(bl, default=0)))  # one row per dense column, zero-padded
    for b, vals in enumerate(bv):
        BV[bc[b]:bc[b + 1], :bl[b]] = vals
    return (P, I, X, np.asarray(do, dtype=i64)) + _segments(ds, dl, dv) + (
        np.asarray(bc, dtype=i64), np.asarray(bs, dtype=i64), np.asarray(bl, dtype=i64), BV, J)


def _segments(starts, lengths, values):
    """Pack segments as ``(start (s,), length (s,), pointer (s,), values)`` (int64 / float64);
    segment ``i``'s values ``values[i]`` (flat) start at ``pointer[i]``."""
    sizes = np.array([v.size for v in values], dtype=np.int64)
    ptr = np.zeros(sizes.size, dtype=np.int64)
    if sizes.size:
        ptr[1:] = np.cumsum(sizes)[:-1]
    vals = np.concatenate(values) if len(values) else np.zeros(0)
    return (np.asarray(starts, dtype=np.int64), np.asarray(lengths, dtype=np.int64), ptr,
            vals.astype(np.float64))


# Inside the loops no array view is created (a view costs an atomic reference-count update in
# numba, which dominated an earlier version): vectors are local work buffers, rows of the output
# arrays are written element by element, matrices are unpacked once before the loop.

@njit(cache=True, inline="always")
def _mv(P, I, X, DO, DS, DL, DP, DV, BC, BS, BL, BV, J, v, out):  # noqa: E741
    """``out = M v`` for ``M`` in kernel form (:func:`matrix`), unpacked."""
    # The "< 0" guards tell the compiler that the indices are non-negative: without them every
    # index gets a negative-index wraparound branch and the loops are not vectorised (four times
    # slower); they are never taken for a matrix built by matrix().
    nr = P.size - 1
    for r in range(nr):
        j, e = P[r], P[r + 1]
        if j < 0:
            continue
        s0 = s1 = s2 = s3 = 0.0
        while j + 4 <= e:
            s0 += X[j] * v[uint64(I[j])]
            s1 += X[j + 1] * v[uint64(I[j + 1])]
            s2 += X[j + 2] * v[uint64(I[j + 2])]
            s3 += X[j + 3] * v[uint64(I[j + 3])]
            j += 4
        s = (s0 + s1) + (s2 + s3)
        while j < e:
            s += X[j] * v[uint64(I[j])]
            j += 1
        out[r] = s
    for d in range(DO.size):
        r0, c0, p = DS[d], DS[d] + DO[d], DP[d]
        if r0 < 0 or c0 < 0 or p < 0:
            continue
        for t in range(DL[d]):
            out[r0 + t] += DV[p + t] * v[c0 + t]
    for b in range(BS.size):
        r0, L, j, e = BS[b], BL[b], BC[b], BC[b + 1]
        if r0 < 0 or L < 0 or j < 0:
            continue
        while j + 4 <= e:  # four columns per pass: out = (((out + c0 v0) + c1 v1) + c2 v2) + c3 v3
            v0, v1, v2, v3 = v[J[j]], v[J[j + 1]], v[J[j + 2]], v[J[j + 3]]
            for t in range(L):
                out[r0 + t] = (out[r0 + t] + BV[j, t] * v0 + BV[j + 1, t] * v1 + BV[j + 2, t] * v2
                               + BV[j + 3, t] * v3)
            j += 4
        if j + 2 <= e:
            v0, v1 = v[J[j]], v[J[j + 1]]
            for t in range(L):
                out[r0 + t] = out[r0 + t] + BV[j, t] * v0 + BV[j + 1, t] * v1
            j += 2
        if j < e:
            vj = v[J[j]]
            for t in range(L):
                out[r0 + t] += BV[j, t] * vj


@njit(cache=True, inline="always")
def _mvt(M, v, out):
    """``out = M v`` for ``M`` a kernel-form tuple (:func:`matrix`)."""
    _mv(M[0], M[1], M[2], M[3], M[4], M[5], M[6], M[7], M[8], M[9], M[10], M[11], M[12], v, out)


@njit(cache=True)
def _loop(n, Pm, Cy, meas, w, wx, has_wx, wy, ycol, wys, Cu, Cc, wc, has_wc, wu, has_wu, F, has_filt,
          ramp, lo, hi, rate, has_rate, a0, fb_applied, x0, xc0, f0, store_x, Rc, X, XC, Y, U, CMD, APP, REC):
    """Steps 1-6 with the products merged: ``Pm = [A_p B_p B_w]``, ``Cy = [C 0 D_w]``,
    ``Cu = [A_c B_cu B_cy]``, ``F = [[P_f G_f], [C_f D_f]]`` (one matrix-vector product per
    update, on ``[x; a; w[k]]`` for the plant).  The outputs ``y = C x + D_w w[k] + w_y[k]`` of the
    rows of ``Cy`` are recorded in ``Y`` (row ``i`` reads column ``ycol[i]`` of ``w_y[k]``, scaled by
    ``wys[ycol[i]]``); the controller reads ``y[meas]`` (indices of ``Cy``'s rows);
    ``rate`` is read only when ``has_rate``.  ``X`` and ``XC`` are written only when
    ``store_x``; ``REC[k] = R_c x_c[k]``.

    The output arrays ``X .. APP`` are allocated by the caller with NumPy, which asks the kernel
    for huge pages; arrays allocated here took one page fault per 4 KiB (about a third of the
    loop's time on the loaded benchmark machine)."""
    nx, nc, m, q, ny, nf, nw = x0.size, xc0.size, lo.size, meas.size, ycol.size, f0.size, w.shape[1]
    nr = REC.shape[1]
    a = a0.copy()
    xa = np.empty(nx + m + nw)     # [x; a; w[k]]
    v = np.empty(nc + m + q)       # [x_c; u or a; y_m]
    fu = np.empty(nf + m)          # [f; u]
    fo = np.empty(nf + m)          # [f+; cmd]
    xp = np.empty(nx)
    xn = np.empty(nc)
    yb = np.empty(ny)
    rc = np.empty(nr)
    uc = np.empty(m)
    cmd = np.empty(m)
    for i in range(nx):
        xa[i] = x0[i]
        if store_x:
            X[0, i] = x0[i]
    for i in range(m):
        xa[nx + i] = a0[i]
    for i in range(nc):
        v[i] = xc0[i]
        if store_x:
            XC[0, i] = xc0[i]
    for i in range(nf):
        fu[i] = f0[i]
    for k in range(n):
        # 1. plant outputs (xa = [x[k]; a[k-1]; w[k]]); the measured ones go to the controller input v
        for i in range(nw):
            xa[nx + m + i] = w[k, i]
        _mvt(Cy, xa, yb)
        for i in range(ny):
            jc = uint64(ycol[i])
            yb[i] += wy[k, jc] * wys[jc]
            Y[k, i] = yb[i]
        for i in range(q):
            v[nc + m + i] = yb[meas[i]]
        if nr:
            _mvt(Rc, v, rc)
            for i in range(nr):
                REC[k, i] = rc[i]
        # 2. ramped controller output (v[:nc] = x_c[k])
        _mvt(Cc, v, uc)
        g = ramp[k]
        for i in range(m):
            ui = g * (uc[i] + wu[k, i]) if has_wu else g * uc[i]
            uc[i] = ui
            fu[nf + i] = ui
            U[k, i] = ui
        # 3. command filter
        if has_filt:
            _mvt(F, fu, fo)
            for i in range(nf):
                fu[i] = fo[i]
            for i in range(m):
                cmd[i] = fo[nf + i]
        else:
            for i in range(m):
                cmd[i] = uc[i]
        # 4. rate then position limits
        for i in range(m):
            c = cmd[i]
            CMD[k, i] = c
            if has_rate:
                r = rate[k, i]
                if c > a[i] + r:
                    c = a[i] + r
                elif c < a[i] - r:
                    c = a[i] - r
            if c > hi[i]:
                c = hi[i]
            elif c < lo[i]:
                c = lo[i]
            a[i] = c
            APP[k, i] = c
        # 5. controller update
        for i in range(m):
            v[nc + i] = a[i] if fb_applied else uc[i]
        _mvt(Cu, v, xn)
        for i in range(nc):
            xi = xn[i] + wc[k, i] if has_wc else xn[i]
            v[i] = xi
            if store_x:
                XC[k + 1, i] = xi
        # 6. plant update
        for i in range(m):
            xa[nx + i] = a[i]
        _mvt(Pm, xa, xp)
        for i in range(nx):
            xi = xp[i] + wx[k, i] if has_wx else xp[i]
            xa[i] = xi
            if store_x:
                X[k + 1, i] = xi
    return X, XC, Y, U, CMD, APP, REC, fu[:nf].copy(), xa[:nx].copy(), v[:nc].copy()


@njit(cache=True)
def _lti(Pm, w, x0, X):
    """``x+ = [A B] [x; w[k]]`` with ``Pm = [A B]`` in kernel form."""
    n, nx, nw = w.shape[0], x0.size, w.shape[1]
    xw = np.empty(nx + nw)
    xp = np.empty(nx)
    for i in range(nx):
        xw[i] = x0[i]
        X[0, i] = x0[i]
    for k in range(n):
        for i in range(nw):
            xw[nx + i] = w[k, i]
        _mvt(Pm, xw, xp)
        for i in range(nx):
            xw[i] = xp[i]
            X[k + 1, i] = xp[i]
    return X


def _rows(w, n, width, name, unused_if_none=False):
    """Exogenous term ``w`` as a C-contiguous (n, width) float array (None: zeros, or an
    empty placeholder when the kernel skips the term)."""
    if w is None:
        return np.zeros((0 if unused_if_none else n, width))
    w = _c(w)
    if w.shape != (n, width):
        raise ValueError(f"{name} must have shape {(n, width)}, got {w.shape}")
    return w


def _y_out(y, n, ny):
    """The array receiving the outputs: a new one, or ``y`` checked (written in place by the loop)."""
    if y is None:
        return np.empty((n, ny))
    if not (isinstance(y, np.ndarray) and y.shape == (n, ny) and y.dtype == np.float64
            and y.flags.c_contiguous and y.flags.writeable):
        raise ValueError(f"y_out must be a writable C-contiguous float64 array of shape {(n, ny)}")
    return y


def _c(a):
    """C-contiguous, writable float64 (numba compiles one more signature per layout/read-only flag)."""
    a = np.ascontiguousarray(a, dtype=float)
    return a if a.flags.writeable else a.copy()


def closed_loop(n, plant, controller, *, lo, hi, ramp=None, rate=None, a0=None, filt=None,
                feedback="output", w=None, wx=None, wy=None, wc=None, wu=None, x0=None, xc0=None, f0=None,
                meas=None, states=True, record=None, wy_scale=None, y_out=None, y_rows=None):
    """Run ``n`` samples of the closed loop of the module docstring (steps 1-6).

    Parameters
    ----------
    n : int
        Number of samples.
    plant : tuple of array_like
        ``(A_p (nx, nx), B_p (nx, m), C (ny, nx))``: state update, command input, output rows
        (all read by the controller, or the rows ``meas``); optionally a fourth entry
        ``B_w (nx, nw)``, the input matrix of ``w``, and a fifth ``D_w (ny, nw)``, its
        feedthrough to the outputs: ``y = C x + D_w w[k] + w_y[k]``.
    controller : tuple of array_like
        ``(A_c (nc, nc), B_cu (nc, m), B_cy (nc, q), C_c (m, nc))``; ``nc`` may be 0.
    lo, hi : array_like, shape (m,)
        Position limits of the applied command (``-inf``/``inf``: none).
    ramp : array_like, shape (n,), optional
        Engagement factor per sample (default 1).
    rate : float or array_like, shape (m,) or (n, m), optional
        Largest change of the applied command per sample [command unit / sample] (default none).
    a0 : array_like, shape (m,), optional
        Applied command before sample 0 (the rate limit's start; default 0).
    filt : tuple of array_like, optional
        Command filter ``(P_f (nf, nf), G_f (nf, m), C_f (m, nf), D_f (m, m))``.
    feedback : {"output", "applied"}
        Feed ``B_cu`` with the ramped controller output or with the applied (limited) command.
    w : array_like, shape (n, nw), optional
        Exogenous plant input (gust), entering through ``B_w`` (cheaper than a full ``w_x``).
    wx : (n, nx), wy : (n, ny), wc : (n, nc), wu : (n, m) array_like, optional
        Exogenous terms of the plant state, outputs, controller state and controller
        output (gust, sensor noise, external signals); default zero.
    x0 : (nx,), xc0 : (nc,), f0 : (nf,) array_like, optional
        Initial states (default zero).
    meas : array_like of int, shape (q,), optional
        Rows of ``C`` read by the controller (default all: ``q = ny``).  The other rows are
        outputs only, computed in the loop (no state record needed to form them).
    states : bool
        Record the state sequences ``x`` and ``xc`` (else only their final values).
    wy_scale : array_like, shape (ny,), optional
        Factor per output of ``w_y`` (e.g. sensor noise sigmas with ``w_y`` unit noise; default 1).
    y_out : ndarray, shape (n, ny), optional
        C-contiguous float64 array receiving ``y`` (it may be ``wy`` itself: row ``k`` of ``w_y``
        is read before row ``k`` of ``y`` is written, and never again); shape (n, len(y_rows))
        with ``y_rows`` (then it must not be ``wy``).
    y_rows : array_like of int, shape (r,), optional
        Strictly increasing rows of ``C`` formed and returned (default all): ``y`` is then (n, r),
        column ``i`` the output of row ``y_rows[i]``, equal bit for bit to that column of the run
        forming all rows (:func:`matrix` with ``rows``); ``meas`` must be among them.  ``w_y`` and
        ``wy_scale`` keep all ``ny`` columns.
    record : array_like, shape (r, nc), optional
        Controller-state combinations recorded every sample: ``rec[k] = record @ xc[k]``.

    Returns
    -------
    dict
        ``x`` (n + 1, nx) and ``xc`` (n + 1, nc) states (row k: before sample k's update; None
        unless ``states``), ``x_end`` (nx,) and ``xc_end`` (nc,) final states, ``y`` (n, ny)
        outputs ((n, r) with ``y_rows``), ``u`` (n, m) ramped controller output, ``cmd`` (n, m) filtered command before
        the limits, ``applied`` (n, m), ``rec`` (n, r) (None without ``record``), ``f`` (nf,)
        final filter state.
    """
    if feedback not in FEEDBACK:
        raise ValueError(f"feedback must be one of {FEEDBACK}, got {feedback!r}")
    n = int(n)
    Ap, Bp, Cm = (np.asarray(M, dtype=float) for M in plant[:3])
    Ac, Bcu, Bcy, Cc = (np.asarray(M, dtype=float) for M in controller)
    nx, m, ny = Ap.shape[0], Bp.shape[1], Cm.shape[0]
    meas = np.arange(ny, dtype=np.int64) if meas is None else np.asarray(meas, dtype=np.int64).reshape(-1)
    if meas.size and (meas.min() < 0 or meas.max() >= ny):
        raise ValueError(f"meas must index the {ny} output rows, got {meas.tolist()}")
    q = meas.size
    nc = Ac.shape[0]
    Ac, Bcu, Bcy, Cc = Ac.reshape(nc, nc), Bcu.reshape(nc, m), Bcy.reshape(nc, q), Cc.reshape(m, nc)
    lo = np.broadcast_to(np.asarray(lo, dtype=float), (m,)).copy()
    hi = np.broadcast_to(np.asarray(hi, dtype=float), (m,)).copy()
    ramp = np.ones(n) if ramp is None else _c(np.asarray(ramp, dtype=float)[:n])
    if ramp.shape != (n,):
        raise ValueError(f"ramp must have shape ({n},), got {ramp.shape}")
    has_rate = rate is not None
    rate = np.array(np.broadcast_to(np.asarray(rate, dtype=float), (n, m)), dtype=float, order="C") \
        if has_rate else np.zeros((0, m))  # a writable copy: one signature
    a0 = np.zeros(m) if a0 is None else np.asarray(a0, dtype=float).reshape(m).copy()
    if filt is None:
        nf = 0
        Pf, Gf, Cf, Df = np.zeros((0, 0)), np.zeros((0, m)), np.zeros((m, 0)), np.zeros((m, m))
    else:
        Pf, Gf, Cf, Df = (np.asarray(M, dtype=float) for M in filt)
        nf = Pf.shape[0]
    x0 = np.zeros(nx) if x0 is None else np.asarray(x0, dtype=float).reshape(nx).copy()
    xc0 = np.zeros(nc) if xc0 is None else np.asarray(xc0, dtype=float).reshape(nc).copy()
    f0 = np.zeros(nf) if f0 is None else np.asarray(f0, dtype=float).reshape(nf).copy()
    if len(plant) > 3:
        Bw = np.asarray(plant[3], dtype=float).reshape(nx, -1)
        w = _rows(w, n, Bw.shape[1], "w")
    else:
        Bw, w = np.zeros((nx, 0)), np.zeros((n, 0))
    nw = Bw.shape[1]
    Dw = np.asarray(plant[4], dtype=float).reshape(ny, nw) if len(plant) > 4 else np.zeros((ny, nw))
    R = np.zeros((0, nc)) if record is None else np.asarray(record, dtype=float).reshape(-1, nc)
    states = bool(states)
    ycol, meas_y = np.arange(ny, dtype=np.int64), meas
    if y_rows is not None:  # form only these rows; the controller reads its rows among them
        ycol = np.asarray(y_rows, dtype=np.int64).reshape(-1)
        pos = {int(r): i for i, r in enumerate(ycol)}
        if not set(meas.tolist()) <= set(pos):
            raise ValueError(f"y_rows must include the measured rows {meas.tolist()}, got {ycol.tolist()}")
        meas_y = np.array([pos[int(r)] for r in meas], dtype=np.int64)
    X, XC, Y, U, CMD, APP, REC, f, x_end, xc_end = _loop(
        n, matrix(np.hstack([Ap, Bp, Bw])), matrix(np.hstack([Cm, np.zeros((ny, m)), Dw]), y_rows), meas_y, w,
        _rows(wx, n, nx, "wx", True), wx is not None,
        _rows(wy, n, ny, "wy"), ycol,
        np.ones(ny) if wy_scale is None else np.broadcast_to(np.asarray(wy_scale, dtype=float), (ny,)).copy(),
        matrix(np.hstack([Ac, Bcu, Bcy])), matrix(Cc), _rows(wc, n, nc, "wc", True), wc is not None,
        _rows(wu, n, m, "wu", True), wu is not None, matrix(np.block([[Pf, Gf], [Cf, Df]])), filt is not None,
        ramp, lo, hi, rate, has_rate, a0, feedback == "applied", x0, xc0, f0, states, matrix(R),
        np.empty((n + 1, nx) if states else (0, nx)), np.empty((n + 1, nc) if states else (0, nc)),
        _y_out(y_out, n, ycol.size), np.empty((n, m)), np.empty((n, m)), np.empty((n, m)), np.empty((n, R.shape[0])))
    return {"x": X if states else None, "xc": XC if states else None, "x_end": x_end, "xc_end": xc_end,
            "y": Y, "u": U, "cmd": CMD, "applied": APP, "rec": None if record is None else REC, "f": f}


def lti_states(A, w, x0, B=None):
    """State sequence of ``x[k+1] = A x[k] + B w[k]`` (open-loop special case of :func:`closed_loop`).

    Parameters
    ----------
    A : array_like, shape (nx, nx)
    w : array_like, shape (n, nw)
        Input per sample (``nw = nx`` when ``B`` is None: the drive ``B u[k]`` precomputed).
    x0 : array_like, shape (nx,)
    B : array_like, shape (nx, nw), optional
        Input matrix (default identity).

    Returns
    -------
    X : ndarray, shape (n + 1, nx)
        ``X[k]`` is the state at sample ``k``; ``X[n]`` the state after the record.
    """
    A = np.asarray(A, dtype=float)
    nx = A.shape[0]
    x0 = np.asarray(x0, dtype=float).reshape(nx).copy()
    w = _c(w)
    B = np.eye(nx) if B is None else np.asarray(B, dtype=float).reshape(nx, -1)
    n = w.shape[0]
    return _lti(matrix(np.hstack([A, B])), _rows(w, n, B.shape[1], "w"), x0, np.empty((n + 1, nx)))


def compile_seconds():
    """Wall time of the first call of each kernel in this process [s].

    The first call JIT-compiles (no cache yet) or loads the cached machine code; later calls cost
    nothing extra.  ``benchmarks/bench_simulation.py`` reports it (run it twice to see both).
    """
    t0 = time.perf_counter()
    z2, z1 = np.zeros((1, 1)), np.zeros(1)
    closed_loop(1, (z2, z2, z2), (z2, z2, z2, z2), lo=-1.0, hi=1.0, filt=(z2, z2, z2, z2))
    lti_states(z2, z2, z1)
    return time.perf_counter() - t0
