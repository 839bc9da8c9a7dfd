"""Boeing feedforward gust-load-alleviation design (iawtm-tdt2025-gla Sec. IV.A.2).

The aeroelastic model driven by aileron signals ``u_ail`` and gust-vane signals
``u_gust`` (position, rate, acceleration; eqs. 19-20) is reduced to the band of
interest, combined with the aileron actuators (eqs. 21-26) and an
output-weighted LQR on the strain gauges is solved (eq. 27): ``Q_sg`` rolls off
from SG01 to ~0 at SG10, ``R`` weights each aileron.  The feedforward
controller (eqs. 29-30) runs the LQR closed loop on an internal model driven by
the *estimated* vane signals::

    dx_ctrl = (A_bar - B_ail K) x_ctrl + B_gust u_gust_hat,   u_cmd = -K x_ctrl

Variants (Sec. IV.A.2): 1A/1B low-frequency tuning with/without AILB, 2A/2B
high-frequency tuning with/without AILB.  The paper does not publish the Q/R
values nor how the two tunings differ; :data:`DEFAULT_TUNINGS` documents the
choice made here (the campaign TOML can override every entry).
"""

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from gustcli.errors import SynthesisError
from gustcli.synth.lqg_multiobjective import ContinuousController
from gustcli.synth.model_reduction import band_truncate

__all__ = [
    "DEFAULT_TUNINGS",
    "VARIANTS",
    "strain_weights",
    "augment_actuators",
    "output_weighted_lqr",
    "FeedforwardDesign",
    "design_lqr_feedforward",
    "design_boeing",
]

#: Tunings (ours, not published).  Both use the static strain weighting of eq. 27
#: (SG01 weight 1, linear roll-off to 0 at SG10, R = 1 per aileron in deg^-2, so
#: that the 3 deg vane gust asks a few degrees of aileron).  "low": the
#: aeroelastic model is reduced to the 0-6 Hz band (1st bending), "high": to 0-16 Hz
#: (1st/2nd bending, fore-aft, pitch).  ``reduction = "truncate"``: the modes outside the
#: band are removed and D_ail, D_gust kept as they are -- eqs. 25-26 name only A, B_ail,
#: B_gust and C "reduced" ("remove aeroelastic modes outside the frequency range of
#: interest", Sec. IV.A.2); "residualize" adds their DC part to D instead (not the paper's).  The
#: paper says only that 1x targets lower and 2x higher gust frequencies;
#: ``shape_hz > 0`` optionally adds a first-order high-pass shaping of the strain
#: weight (not used by default).
DEFAULT_TUNINGS = {
    "low": {"band_hz": [0.0, 6.0], "q_sg01": 1.0, "q_last": 0.0, "r_cmd": [1.0, 1.0, 1.0], "shape_hz": 0.0,
            "reduction": "truncate"},
    "high": {"band_hz": [0.0, 16.0], "q_sg01": 1.0, "q_last": 0.0, "r_cmd": [1.0, 1.0, 1.0], "shape_hz": 0.0,
             "reduction": "truncate"},
}

#: Controller variants of Sec. IV.A.2 (tuning, AILB used).
VARIANTS = {"1A": ("low", True), "1B": ("low", False), "2A": ("high", True), "2B": ("high", False)}


def strain_weights(n_sg, q_sg01=1.0, q_last=0.0):
    """Diagonal strain-gauge weight rolling off linearly from SG01 to SG``n_sg`` (eq. 27).

    Parameters
    ----------
    n_sg : int
        Number of strain gauges (10).
    q_sg01 : float
        Weight on SG01 [1/strain-unit^2].
    q_last : float
        Weight on the last gauge (paper: "rolls off towards zero at SG10").

    Returns
    -------
    Q_sg : ndarray, shape (n_sg, n_sg)
    """
    return np.diag(np.linspace(q_sg01, q_last, n_sg))


def augment_actuators(A_f, B_ail, B_gust, C_f, D_ail, D_gust, A_a, B_a, C_a, D_a):
    """Combined aeroelastic + actuator model, paper eqs. (23)-(24).

    Parameters
    ----------
    A_f, B_ail, B_gust : ndarray, shapes (nf, nf), (nf, nv), (nf, ng)
    C_f, D_ail, D_gust : ndarray, shapes (p, nf), (p, nv), (p, ng)
    A_a, B_a, C_a, D_a : ndarray, shapes (na, na), (na, m), (nv, na), (nv, m)
        Actuator model from position command to ``u_ail`` (eqs. 21-22).

    Returns
    -------
    A, B_cmd, B_g, C, D_cmd, D_g : ndarray
        State ``[x_f; x_a]``.
    """
    nf, na = A_f.shape[0], A_a.shape[0]
    A = np.block([[A_f, B_ail @ C_a], [np.zeros((na, nf)), A_a]])
    B_cmd = np.vstack([B_ail @ D_a, B_a])
    B_g = np.vstack([B_gust, np.zeros((na, B_gust.shape[1]))])
    C = np.hstack([C_f, D_ail @ C_a])
    return A, B_cmd, B_g, C, D_ail @ D_a, D_gust.copy()


def output_weighted_lqr(A, B, C, D, Q, R, tol=1e-7):
    """LQR on ``y = C x + D u`` with cost ``int y'Qy + u'Ru`` (eq. 27).

    Equivalent state weights ``Q_x = C'QC``, cross term ``N = C'QD``,
    ``R_t = R + D'QD``; ``K = R_t^-1 (B'S + N')`` (eq. 28).

    Returns
    -------
    K : ndarray, shape (m, n)
    S : ndarray, shape (n, n)
    residual : float
        Relative residual of the Riccati equation with cross term.
    """
    Qx = C.T @ Q @ C
    N = C.T @ Q @ D
    Rt = R + D.T @ Q @ D
    Qx = 0.5 * (Qx + Qx.T)
    try:
        S = sla.solve_continuous_are(A, B, Qx, Rt, s=N)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SynthesisError(f"output-weighted LQR (eq. 27) failed: {exc}") from exc
    G = B.T @ S + N.T
    K = np.linalg.solve(Rt, G)
    res = A.T @ S + S @ A - G.T @ K + Qx
    r = float(np.linalg.norm(res) / max(1.0, np.linalg.norm(Qx), np.linalg.norm(S)))
    if r > tol:
        raise SynthesisError(f"eq. 27 Riccati residual {r:.2e}")
    if np.max(np.linalg.eigvals(A - B @ K).real) >= 0:
        raise SynthesisError("eq. 27 LQR closed loop is not stable")
    return K, S, r


@dataclass
class FeedforwardDesign:
    """A Boeing feedforward controller and its design record.

    Attributes
    ----------
    controller : ContinuousController
        Input ``s`` = estimated vane signals (position, rate, acceleration),
        output = aileron position commands (all surfaces; unused ones zero).
    K : ndarray, shape (m_used, n)
    n_states : int
        Controller order.
    residuals : dict[str, float]
    info : dict
    """

    controller: ContinuousController
    K: np.ndarray
    n_states: int
    residuals: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)


def design_lqr_feedforward(aero, actuator, surfaces, use, tuning,
                           gust_names=("theta_v", "theta_v_dot", "theta_v_ddot")):
    """Design one Boeing feedforward controller (eqs. 19-30).

    Parameters
    ----------
    aero : dict
        ``A, B_ail, B_gust, C_sg, D_ail, D_gust``: aeroelastic model with the
        aileron signal input ``u_ail`` grouped per surface as
        ``[delta_1, delta_dot_1, delta_ddot_1, delta_2, ...]`` and the strain
        gauge outputs SG01..SG10.
    actuator : dict
        ``A, B, C, D`` per-surface actuator models stacked block-diagonally,
        ``C`` rows ordered like ``u_ail``; ``states`` list of state-index arrays
        per surface.
    surfaces : list[str]
        Surface names (AILA, AILB, AILC).
    use : array_like of bool, shape (m,)
        Surfaces used (1B/2B drop AILB: the model and R are truncated).
    tuning : dict
        ``band_hz``, ``q_sg01``, ``q_last``, ``r_cmd`` (per surface), ``shape_hz``, ``reduction``
        ("truncate", eqs. 25-26, or "residualize").

    Returns
    -------
    FeedforwardDesign
    """
    use = np.asarray(use, bool)
    m = len(surfaces)
    A_f, B_ail, B_g = (np.asarray(aero[k], float) for k in ("A", "B_ail", "B_gust"))
    C_f, D_ail, D_g = (np.asarray(aero[k], float) for k in ("C_sg", "D_ail", "D_gust"))
    nv_per = B_ail.shape[1] // m
    vcols = np.concatenate([np.arange(i * nv_per, (i + 1) * nv_per) for i in range(m) if use[i]])
    # band-of-interest reduction of the aeroelastic dynamics (eqs. 25-26)
    Bin = np.hstack([B_ail[:, vcols], B_g])
    Din = np.hstack([D_ail[:, vcols], D_g])
    nfull = A_f.shape[0]
    band = tuning.get("band_hz")
    if band is not None:
        Ar, Br, Cr, Dr, info = band_truncate(A_f, Bin, C_f, Din, band, method=tuning.get("reduction", "truncate"))
    else:
        Ar, Br, Cr, Dr, info = A_f, Bin, C_f, Din, {"n_removed": 0}
    nvu = vcols.size
    B_ail_r, B_g_r, D_ail_r, D_g_r = Br[:, :nvu], Br[:, nvu:], Dr[:, :nvu], Dr[:, nvu:]
    # actuators of the used surfaces only
    st = np.concatenate([np.asarray(actuator["states"][i]) for i in range(m) if use[i]])
    ucols = np.where(use)[0]
    A_a = np.asarray(actuator["A"])[np.ix_(st, st)]
    B_a = np.asarray(actuator["B"])[np.ix_(st, ucols)]
    C_a = np.asarray(actuator["C"])[np.ix_(vcols, st)]
    D_a = np.asarray(actuator["D"])[np.ix_(vcols, ucols)]
    A, B_c, B_gg, C, D_c, D_gg = augment_actuators(Ar, B_ail_r, B_g_r, Cr, D_ail_r, D_g_r, A_a, B_a, C_a, D_a)
    Q_sg = strain_weights(C.shape[0], tuning["q_sg01"], tuning.get("q_last", 0.0))
    R = np.diag(np.asarray(tuning["r_cmd"], float)[use])
    shape_hz = float(tuning.get("shape_hz", 0.0) or 0.0)
    n0 = A.shape[0]
    if shape_hz > 0:
        # frequency-shaped weight: y_w = HP(s) y, HP = s/(s+wc): dz = -wc z + y, y_w = y - wc z
        wc = 2 * np.pi * shape_hz
        p = C.shape[0]
        A = np.block([[A, np.zeros((n0, p))], [C, -wc * np.eye(p)]])
        B_c = np.vstack([B_c, D_c])
        B_gg = np.vstack([B_gg, D_gg])
        Cw = np.hstack([C, -wc * np.eye(p)])
    else:
        Cw = C
    K, S, res = output_weighted_lqr(A, B_c, Cw, D_c, Q_sg, R)
    # eqs. 29-30; command rows for unused surfaces stay zero
    Cc = np.zeros((m, A.shape[0]))
    Cc[use] = -K
    ctrl = ContinuousController(
        A=A - B_c @ K, B_u=np.zeros((A.shape[0], m)), B_y=np.zeros((A.shape[0], 0)), B_s=B_gg, C=Cc,
        D_s=np.zeros((m, B_gg.shape[1])), meas=[], ext=list(gust_names), surfaces=list(surfaces),
        meta={"scheme": "ekf_sniffer"},
    )
    return FeedforwardDesign(
        controller=ctrl, K=K, n_states=A.shape[0], residuals={"riccati_27": res},
        info={"n_full": nfull, "n_reduced_aero": Ar.shape[0], "n_removed": info["n_removed"], "shape_hz": shape_hz},
    )


def design_boeing(ase, actuator, variant, tunings=None):
    """One of the Boeing controllers 1A/1B/2A/2B from the rig models (Sec. IV.A.2).

    Parameters
    ----------
    ase : control.StateSpace
        ASE model (inputs ``<S>, <S>_rate, <S>_acc`` per surface, ``VANE*`` at the model;
        outputs include SG01..SG10).
    actuator : control.StateSpace
        Actuator model (states ``<S>_pos, <S>_vel`` [+ Padé] per surface).
    variant : {"1A", "1B", "2A", "2B"}
    tunings : dict, optional
        Overrides per tuning name of :data:`DEFAULT_TUNINGS`.

    Returns
    -------
    FeedforwardDesign
    """
    if variant not in VARIANTS:
        raise ValueError(f"unknown Boeing variant {variant!r}; expected one of {sorted(VARIANTS)}")
    tname, with_b = VARIANTS[variant]
    tuning = {**DEFAULT_TUNINGS[tname], **((tunings or {}).get(tname, {}))}
    surfaces = [s for s in actuator.input_labels]
    surfaces = [s[: -len("_cmd")] if s.endswith("_cmd") else s for s in surfaces]
    ins, outs = list(ase.input_labels), list(ase.output_labels)
    vi = [ins.index(f"{s}{x}") for s in surfaces for x in ("", "_rate", "_acc")]
    gi = [ins.index(x) for x in ("VANE", "VANE_rate", "VANE_acc")]
    si = [outs.index(f"SG{i:02d}") for i in range(1, 11)]
    A, B, C, D = (np.asarray(M, float) for M in (ase.A, ase.B, ase.C, ase.D))
    aero = {"A": A, "B_ail": B[:, vi], "B_gust": B[:, gi], "C_sg": C[si], "D_ail": D[np.ix_(si, vi)],
            "D_gust": D[np.ix_(si, gi)]}
    st = list(actuator.state_labels)
    aouts = list(actuator.output_labels)
    ao = [aouts.index(f"{s}{x}") for s in surfaces for x in ("", "_rate", "_acc")]
    act = {"A": np.asarray(actuator.A, float), "B": np.asarray(actuator.B, float),
           "C": np.asarray(actuator.C, float)[ao], "D": np.asarray(actuator.D, float)[ao],
           "states": [[i for i, x in enumerate(st) if x.startswith(s + "_")] for s in surfaces]}
    use = [with_b or s != "AILB" for s in surfaces]
    out = design_lqr_feedforward(aero, act, surfaces, use, tuning)
    out.info.update({"variant": variant, "tuning": tname, "uses_ailb": bool(with_b)})
    return out
