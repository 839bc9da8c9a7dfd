"""Stages of the tdt2025 campaign (IAWTM half-span wing GLA in the NASA TDT, issue 5).

acquire (open-loop gust runs) -> sniffer (eq. 6 t_d, K per frequency; Tables 4/5) ;
actuators (eq. 2 grey-box fit; Table 3) ; modes (Table 2) ;
synthesize (Boeing 1A/1B/2A/2B, NASA LQG, Hamiltonian) -> simulate (closed loop on the
full-order rig) -> robustness (closed-loop eigenvalues on every flight condition) ;
bound (multiplicative output uncertainty l_o of the flight-condition grid and of the
design-model reduction, fitted w_o) -> evaluate -> report.

Thin adapters: artefacts in, :mod:`gustcli.synth` / :mod:`gustcli.sim` /
:mod:`gustcli.estim` / :mod:`gustcli.rigs.tdt2025` in the middle, artefacts out.
"""

__all__ = [
    "SCHEME_LABELS",
    "CONTROLLER_LABELS",
    "case_label",
    "acquire",
    "actuators",
    "sniffer",
    "modes",
    "synthesize",
    "simulate",
    "robustness",
    "bound",
    "evaluate",
    "report",
]

#: Estimation-scheme labels of Table 6 (and the Boeing EKF of eqs. 6-18).
SCHEME_LABELS = {"eskf": "Extended-State KF", "snf1": "Gust Sniffer Est. 1", "snf2": "Gust Sniffer Est. 2",
                 "ekf": "Sniffer EKF"}
#: Controller labels of Table 6 / Sec. V.A.
CONTROLLER_LABELS = {"LQG": "LQG", "LQG-noAILB": "LQG (No AILB)", "HAM": "Ham.",
                     "1A": "1A", "1B": "1B", "2A": "2A", "2B": "2B"}


def case_label(design, freq_hz, scheme):
    """``"LQG | 0.5 Hz | Extended-State KF"`` style case label."""
    return f"{CONTROLLER_LABELS[design]} | {float(freq_hz):g} Hz | {SCHEME_LABELS[scheme]}"


def _surfaces(design):
    from ..rigs.tdt2025 import SURFACES

    return [s for s in SURFACES if not (design == "LQG-noAILB" and s == "AILB")]


def _dt(params):
    return 1.0 / float(params.get("fs_hz", 1000.0))


# ---------------------------------------------------------------------------------------------
def acquire(params, inputs, ctx):
    """Open-loop gust characterisation run at ``freq_hz`` (vanes 3 deg, eq. 1)."""
    import pandas as pd

    from ..artefacts import Table
    from ..rigs import tdt2025 as rig

    f = float(params["freq_hz"])
    run = rig.gust_run(f, seed=int(params["seed"]) + int(round(100 * f)), duration_s=float(params["duration_s"]),
                       fs_hz=float(params.get("fs_hz", 1000.0)))
    cols = run.columns()
    keep = {k: v for k, v in cols.items() if k in ("t", "y_SG01", "y_LASER", "y_SNIFFER", "y_VANE", "op_freq_hz")}
    return {"gust": Table(pd.DataFrame(keep), kind="timeseries",
                          units={"t": "s", "y_SG01": "microstrain", "y_LASER": "mm", "y_SNIFFER": "deg",
                                 "y_VANE": "deg"},
                          meta={k: (float(v) if isinstance(v, float) else v) for k, v in run.meta.items()
                                if isinstance(v, (int, float, str))})}


def actuators(params, inputs, ctx):
    """Eq. 2 grey-box fit of each aileron from a PRBS run (compare Table 3)."""
    import pandas as pd

    from ..artefacts import Table
    from ..ident.greybox import fit_actuator
    from ..rigs import tdt2025 as rig

    rows = []
    fs = float(params.get("fs_hz", 1000.0))
    for i, s in enumerate(rig.SURFACES):
        run = rig.prbs_run(s, seed=int(params["seed"]) + i, duration_s=float(params["duration_s"]), fs_hz=fs)
        fit = fit_actuator(run.signals[f"{s}_cmd"], run.signals[f"{s}_pos"], 1.0 / fs)
        rows.append({"surface": s, "K": fit["K"], "zeta": fit["zeta"], "wn": fit["wn"], "tau": fit["tau"],
                     "fit_percent": fit["fit_percent"]})
    return {"fit": Table(pd.DataFrame(rows), units={"wn": "rad/s", "tau": "s", "fit_percent": "%"})}


def sniffer(params, inputs, ctx):
    """Effective sniffer delay t_d and scaling K_snfr per frequency (eq. 6), and the G2 fit (eqs. 80-83)."""
    import numpy as np
    import pandas as pd

    from ..artefacts import Arrays, Table
    from ..ident.greybox import fit_sniffer_model, sniffer_effective

    rows = []
    for g in inputs["gust"]:
        df = g.artefact.frame
        f = float(g.row["freq_hz"])
        t_d, K = sniffer_effective(df["t"].to_numpy(), df["y_VANE"].to_numpy(), df["y_SNIFFER"].to_numpy(), f)
        rows.append({"freq_hz": f, "t_d": t_d, "K_snfr": K})
    eff = pd.DataFrame(rows).sort_values("freq_hz").reset_index(drop=True)
    fit_f = [float(x) for x in params.get("fit_freqs_hz", [0.5, 1.0, 1.5, 2.0])]
    sel = eff[eff["freq_hz"].isin(fit_f)]
    fit = fit_sniffer_model(sel["freq_hz"].to_numpy(), sel["t_d"].to_numpy(), sel["K_snfr"].to_numpy(), order=1)
    model = Arrays({"K0": np.array(fit["K0"]), "delay_s": np.array(fit["delay_s"]), "tau_s": np.array(fit["tau_s"]),
                    "freq_hz": eff["freq_hz"].to_numpy(), "t_d": eff["t_d"].to_numpy(),
                    "K_snfr": eff["K_snfr"].to_numpy()},
                   meta={"rms_rel_resid": fit["rms_rel_resid"]})
    return {"effective": Table(eff, units={"freq_hz": "Hz", "t_d": "s", "K_snfr": "1"}), "model": model}


def modes(params, inputs, ctx):
    """Aeroelastic modal frequencies and damping of the rig on every flight condition (Table 2)."""
    import numpy as np
    import pandas as pd

    from ..artefacts import Table
    from ..rigs import tdt2025 as rig

    rows = []
    for c in rig.flight_conditions():
        ev = np.linalg.eigvals(rig.ase_model(c["name"]).A)
        ev = ev[ev.imag > 1e-6]
        # structural modes: lightly damped pairs, nearest the modal targets
        for i, f_t in enumerate(c["f_hz"]):
            k = np.argmin(np.abs(np.abs(ev) / (2 * np.pi) - f_t) + 10 * (-ev.real / np.abs(ev) > 0.3))
            rows.append({"condition": c["name"], "mach": c["mach"], "qbar_psf": c["qbar_psf"], "mode": i + 1,
                         "f_hz": float(np.abs(ev[k]) / (2 * np.pi)), "zeta": float(-ev[k].real / np.abs(ev[k]))})
    return {"modes": Table(pd.DataFrame(rows), units={"f_hz": "Hz", "qbar_psf": "psf"})}


# ---------------------------------------------------------------------------------------------
def _design(params, design, freq_hz):
    """Run one synthesis; returns (ContinuousController, cmd_filter or None, residuals dict, info dict)."""
    from ..rigs import tdt2025 as rig
    from ..synth.hamiltonian import design_hamiltonian
    from ..synth.lqg_multiobjective import design_lqg
    from ..synth.lqr_feedforward import design_boeing

    ase = rig.ase_model(rig.NOMINAL)
    act = rig.actuator_model()
    sig = rig.noise_sigmas()
    dt = _dt(params)
    if design in ("1A", "1B", "2A", "2B"):
        d = design_boeing(ase, act, design, params.get("boeing"))
        return d.controller, None, d.residuals, {"n_states": d.n_states, **d.info}
    scheme = params.get("scheme", "eskf")
    if design in ("LQG", "LQG-noAILB"):
        kind = "eskf" if scheme == "eskf" else "sniffer"
        ctrl, info = design_lqg(ase, act, freq_hz, _surfaces(design), kind, sig, dt, params.get("lqg"))
        return ctrl, info["cmd_filter"], info["residuals"], {"n_states": ctrl.A.shape[0]}
    if design == "HAM":
        hp = dict(params.get("hamiltonian") or {})
        cands = sorted((float(q) for q in hp.pop("q_e_candidates", [])), reverse=True)
        if not cands:
            ctrl, info = design_hamiltonian(ase, act, freq_hz, _surfaces(design), sig, dt, hp)
        else:
            # largest LQI tracking weight whose loop is stable with the full-order rig on every flight condition
            for q_e in cands:
                ctrl, info = design_hamiltonian(ase, act, freq_hz, _surfaces(design), sig, dt, {**hp, "q_e": q_e})
                if _grid_stable(ctrl, info["cmd_filter"], dt):
                    break
        hg = info["hamiltonian"]
        return ctrl, info["cmd_filter"], info["residuals"], {
            "n_states": ctrl.A.shape[0], "apparent_mass_min_eig": hg.apparent_mass_min_eig,
            "zeta_target": [float(z) for z in hg.zeta], "q_e": float(info["params"]["q_e"])}
    raise ValueError(f"unknown design {design!r}")


def _grid_stable(ctrl, cmd_filter, dt):
    """Closed loop with the full-order rig stable on every Table 2 flight condition."""
    import numpy as np

    from ..rigs import tdt2025 as rig
    from ..sim.tdt2025_loop import closed_loop_matrix, discretize_controller, spectral_radius

    cd = _full_commands(discretize_controller(ctrl, dt, cmd_filter), ctrl.surfaces)
    for c in rig.flight_conditions():
        p = rig.discrete_plant(c["name"], dt=dt)
        outs = list(p.output_labels)
        Acl = closed_loop_matrix(np.asarray(p.A), np.asarray(p.B)[:, :3], np.asarray(p.C), np.asarray(p.D)[:, :3],
                                 cd, [outs.index(s) for s in cd.meas])
        if spectral_radius(Acl) >= 1.0:
            return False
    return True


def _controller_arrays(ctrl, cmd_filter, residuals, info):
    import numpy as np

    from ..artefacts import Arrays

    arr = {"A": ctrl.A, "B_u": ctrl.B_u, "B_y": ctrl.B_y, "B_s": ctrl.B_s, "C": ctrl.C, "D_s": ctrl.D_s,
           "meas": np.array(ctrl.meas if ctrl.meas else [""], dtype="U16"),
           "ext": np.array(ctrl.ext if ctrl.ext else [""], dtype="U16"),
           "surfaces": np.array(ctrl.surfaces, dtype="U8"),
           "residual_names": np.array(sorted(residuals), dtype="U32"),
           "residual_values": np.array([residuals[k] for k in sorted(residuals)], dtype=float)}
    if cmd_filter is not None:
        for k, M in zip(("fA", "fB", "fC", "fD"), cmd_filter):
            arr[k] = np.asarray(M, float)
    meta = {k: v for k, v in info.items() if isinstance(v, (int, float, str, bool, list))}
    meta["scheme"] = ctrl.meta.get("scheme", "")
    return Arrays(arr, kind="controller", meta=meta)


def _controller_from_arrays(a, dt):
    from ..sim.tdt2025_loop import discretize_controller
    from ..synth.lqg_multiobjective import ContinuousController

    x = a.arrays
    strs = lambda v: [s for s in v.tolist() if s]  # noqa: E731
    ctrl = ContinuousController(x["A"], x["B_u"], x["B_y"], x["B_s"], x["C"], x["D_s"], strs(x["meas"]), strs(x["ext"]),
                                strs(x["surfaces"]), dict(a.meta))
    filt = (x["fA"], x["fB"], x["fC"], x["fD"]) if "fA" in x else None
    return ctrl, filt, discretize_controller(ctrl, dt, filt)


def _full_commands(ctrl_d, surfaces):
    """Expand a controller's command rows to the three rig surfaces (unused = 0)."""
    import numpy as np

    from ..rigs.tdt2025 import SURFACES

    if list(surfaces) == list(SURFACES):
        return ctrl_d
    S = np.zeros((3, len(surfaces)))
    for j, s in enumerate(surfaces):
        S[SURFACES.index(s), j] = 1.0
    ctrl_d.C = S @ ctrl_d.C
    ctrl_d.D_s = S @ ctrl_d.D_s
    if ctrl_d.filt is not None:
        Pf, Gf, Cf, Df = ctrl_d.filt
        # filter channels follow the controller's surfaces; expand its outputs
        ctrl_d.filt = (Pf, Gf @ S.T, S @ Cf, S @ Df @ S.T)
    # the estimator is fed the applied command of the used surfaces only
    ctrl_d.B_u = ctrl_d.B_u @ S.T
    return ctrl_d


def synthesize(params, inputs, ctx):
    """Design one controller (row ``design`` [+ ``freq_hz``, ``scheme``]); every solve's residual is stored."""
    ctrl, filt, residuals, info = _design(params, params["design"], float(params.get("freq_hz", 0.0) or 0.0))
    return {"controller": _controller_arrays(ctrl, filt, residuals, info)}


# ---------------------------------------------------------------------------------------------
def _external(design, scheme, freq_hz, sn, rig_mod, dt, names):
    """Callable mapping the open-loop record to the controller's external signals."""
    import numpy as np

    from ..estim.ekf_gust_phase import ekf_gust_phase, sniffer_to_vane
    from ..estim.sniffer import sniffer_gust_estimate

    isn = names.index(rig_mod.SNIFFER)
    t_model = rig_mod.delays()["vane_to_model_s"]   # vane-to-model convection delay (design knowledge, eq. 60)
    if scheme == "ekf":
        eff = sn.arrays
        i = int(np.argmin(np.abs(eff["freq_hz"] - freq_hz)))
        if abs(eff["freq_hz"][i] - freq_hz) > 1e-9:
            raise ValueError(f"no sniffer characterisation at {freq_hz} Hz")
        K, t_d = float(eff["K_snfr"][i]), float(eff["t_d"][i])

        def ext(Y):
            y_v, lead = sniffer_to_vane(Y[:, isn], dt, freq_hz, K, t_d)
            e = ekf_gust_phase(y_v, dt, freq_hz, lead_s=lead - t_model)   # eqs. 7-18, gust at the model
            return np.column_stack([e["theta"], e["theta_dot"], e["theta_ddot"]])
        return ext
    if scheme in ("snf1", "snf2"):
        m = sn.arrays

        def ext(Y):
            e = sniffer_gust_estimate(Y[:, isn], dt, freq_hz, method="kf" if scheme == "snf1" else "butter",
                                      K0=float(m["K0"]), tau_s=float(m["tau_s"]), t_snf_s=float(m["delay_s"]),
                                      t_model_s=t_model)
            return np.column_stack([e["theta"], e["theta_dot"]])
        return ext
    return None


def simulate(params, inputs, ctx):
    """Closed-loop run on the full-order rig: open loop, engagement at ``engage_s`` with a ``ramp_s`` ramp."""
    import numpy as np
    import pandas as pd

    from ..artefacts import Table
    from ..evaluate.metrics import peak, rms, rms_reduction_pct
    from ..rigs import tdt2025 as rig
    from ..sim.tdt2025_loop import run_gla_case

    design, f, scheme = params["design"], float(params["freq_hz"]), params["scheme"]
    dt = _dt(params)
    if design in ("1A", "1B", "2A", "2B") and scheme != "ekf":
        raise ValueError(f"Boeing controller {design} runs with the sniffer EKF (scheme 'ekf'), got {scheme!r}")
    ctrl, _, ctrl_d = _controller_from_arrays(inputs["controller"], dt)
    ctrl_d = _full_commands(ctrl_d, ctrl.surfaces)
    seed = int(params["seed"]) + int(round(100 * f))
    phase = float(np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi))
    R = rig.RigSimulator(rig.NOMINAL, freq_hz=f, dt=dt, seed=seed, phase_rad=phase)
    names = list(R.output_names)
    n = int(round(float(params["duration_s"]) / dt))
    ext = _external(design, scheme, f, inputs["sniffer"], rig, dt, names)
    record = None
    if scheme == "eskf":
        # gust estimate theta_hat = w_hat[0] sits right after the design states
        n_x = ctrl.B_u.shape[0] - (3 if design == "HAM" else 0) - 2
        record = np.zeros((1, ctrl_d.A.shape[0]))
        record[0, n_x] = 1.0
    out = run_gla_case(R, ctrl_d, n, float(params["engage_s"]), float(params["ramp_s"]), external=ext,
                       feedforward=design in ("1A", "1B", "2A", "2B"), record=record)
    t = out["t"]
    w = t >= float(params["window_start_s"])
    eng = t >= float(params["engage_s"])
    i_sg, i_las = names.index("SG01"), names.index("LASER")
    cmd = np.clip(out["cmd"], -10.0, 10.0)
    rate = np.abs(np.diff(cmd[eng], axis=0)) / dt
    label = case_label(design, f, scheme)
    vals = {
        "sg01_rms_reduction_pct": (rms_reduction_pct(rms(out["y_ol"][w, i_sg], remove_mean=True),
                                                     rms(out["y_cl"][w, i_sg], remove_mean=True)), "%"),
        "laser_rms_reduction_pct": (rms_reduction_pct(rms(out["y_ol"][w, i_las], remove_mean=True),
                                                      rms(out["y_cl"][w, i_las], remove_mean=True)), "%"),
        "sg01_rms_open_loop": (rms(out["y_ol"][w, i_sg], remove_mean=True), "microstrain"),
        "sg01_rms_closed_loop": (rms(out["y_cl"][w, i_sg], remove_mean=True), "microstrain"),
        "peak_aileron_deg": (peak(cmd[eng].ravel()), "deg"),
        "peak_aileron_rate_dps": (float(rate.max()) if rate.size else 0.0, "deg/s"),
        "limit_hit": (float(np.any(np.abs(out["cmd"][eng]) >= 10.0)), "1"),
    }
    for j, s in enumerate(rig.SURFACES):
        vals[f"peak_{s}_deg"] = (peak(cmd[eng, j]), "deg")
    metrics = pd.DataFrame([{"campaign": "tdt2025", "case": label, "metric": k, "value": float(v), "unit": u,
                             "published": np.nan} for k, (v, u) in vals.items()])
    # decimated time history for the figures (every `decimate` samples)
    q = int(params.get("decimate", 10))
    th_true = rig.vane_signal(t - R.t_model, f, R.amp_deg, phase)[0]
    ts = {"t": t[::q], "SG01_ol": out["y_ol"][::q, i_sg], "SG01_cl": out["y_cl"][::q, i_sg],
          "LASER_ol": out["y_ol"][::q, i_las], "LASER_cl": out["y_cl"][::q, i_las], "ramp": out["ramp"][::q],
          "gust_true": th_true[::q]}
    for j, s in enumerate(rig.SURFACES):
        ts[f"cmd_{s}"] = cmd[::q, j]
    if out["ext"].shape[1]:
        ts["gust_est"] = out["ext"][::q, 0]
    elif out["rec"] is not None:
        ts["gust_est"] = out["rec"][::q, 0]
    return {"timeseries": Table(pd.DataFrame(ts), kind="timeseries", meta={"case": label}),
            "metrics": Table(metrics, kind="metrics")}


# ---------------------------------------------------------------------------------------------
def robustness(params, inputs, ctx):
    """Closed-loop spectral radius of every controller with the full-order rig on every flight condition."""
    import numpy as np
    import pandas as pd

    from ..artefacts import Table
    from ..rigs import tdt2025 as rig
    from ..sim.tdt2025_loop import closed_loop_matrix, spectral_radius

    dt = _dt(params)
    plants = {}
    for c in rig.flight_conditions():
        p = rig.discrete_plant(c["name"], dt=dt)
        plants[c["name"]] = (np.asarray(p.A), np.asarray(p.B)[:, :3], np.asarray(p.C), np.asarray(p.D)[:, :3],
                             list(p.output_labels))
    rows = []

    def check(label, ctrl, ctrl_d, kind):
        ctrl_d = _full_commands(ctrl_d, ctrl.surfaces)
        for name, (A, B, C, D, outs) in plants.items():
            mr = [outs.index(s) for s in ctrl_d.meas]
            if mr:
                Acl = closed_loop_matrix(A, B, C, D, ctrl_d, mr)
            else:
                # feedforward: no loop; the cascade is stable iff plant and controller are
                Acl = None
            rho = spectral_radius(Acl) if Acl is not None else max(spectral_radius(A), spectral_radius(ctrl_d.A))
            rows.append({"controller": label, "kind": kind, "condition": name, "spectral_radius": rho,
                         "stable": bool(rho < 1.0)})

    for g in _gathered(inputs, "controllers"):
        design = g.row["design"]
        ctrl, _, ctrl_d = _controller_from_arrays(g.artefact, dt)
        if design in ("1A", "1B", "2A", "2B"):
            lab = f"{design} | all frequencies | {SCHEME_LABELS['ekf']}"
        else:
            lab = case_label(design, g.row["freq_hz"], g.row["scheme"])
        check(lab, ctrl, ctrl_d, "campaign design")
    # diagnostic: the Hamiltonian with the paper's prescribed damping ratios (Sec. IV.C)
    for z in params.get("paper_zeta_checks", []):
        hp = {**(params.get("hamiltonian") or {}), "zeta": [float(z)] + [None] * 4}
        for f in params.get("paper_zeta_freqs_hz", [0.5]):
            from ..sim.tdt2025_loop import discretize_controller
            from ..synth.hamiltonian import design_hamiltonian

            ctrl, info = design_hamiltonian(rig.ase_model(), rig.actuator_model(), float(f), list(rig.SURFACES),
                                            rig.noise_sigmas(), dt, hp)
            check(f"Ham. zeta1={z:g} | {float(f):g} Hz | Extended-State KF", ctrl,
                  discretize_controller(ctrl, dt, info["cmd_filter"]), "paper damping target")
    return {"robustness": Table(pd.DataFrame(rows))}


def _reduced_design_plant(freq_hz, n_keep_modes, outputs, dt):
    """Discrete plant (aileron commands -> ``outputs``) of the NASA design model (synthesize stage).

    :func:`gustcli.synth.lqg_multiobjective.nasa_design_model` at Mach 0.55, 110 psf, reduced at
    ``freq_hz`` (lag states and modes above ``n_keep_modes`` in sinusoidal steady state, eqs. 36-50),
    with the actuators of eq. 2 and no actuator delays, exactly as the LQG and Hamiltonian designs see
    it.  The design model's Butterworth command filter belongs to the controller and is removed: its
    input matrix enters only through ``C_f``, so ``B = A[:, fl] C_f^+`` and ``D = C[:, fl] C_f^+``
    are exact.  ZOH-discretised at ``dt``.
    """
    import control
    import numpy as np

    from ..rigs import tdt2025 as rig
    from ..synth.lqg_multiobjective import LQG_DEFAULTS, butterworth_ss, nasa_design_model

    fc, order = float(LQG_DEFAULTS["fc_hz"]), int(LQG_DEFAULTS["filter_order"])
    d = nasa_design_model(rig.ase_model(rig.NOMINAL), rig.actuator_model(), 2 * np.pi * float(freq_hz),
                          int(n_keep_modes), list(rig.SURFACES), fc, order)
    ba, fl = np.r_[d.idx["b"], d.idx["act"]], d.idx["fl"]
    Cf_pinv = np.linalg.pinv(butterworth_ss(order, fc, len(rig.SURFACES))[2])
    rows = [d.outputs.index(o) for o in outputs]
    sys = control.ss(d.A[np.ix_(ba, ba)], d.A[np.ix_(ba, fl)] @ Cf_pinv, d.C[np.ix_(rows, ba)],
                     d.C[np.ix_(rows, fl)] @ Cf_pinv)
    sd = control.c2d(sys, dt, "zoh")
    return tuple(np.asarray(M, float) for M in (sd.A, sd.B, sd.C, sd.D))


def bound(params, inputs, ctx):
    """Multiplicative output uncertainty l_o and weight w_o (crosswind eqs. 25-27) for this campaign.

    Model set: the exact 1 kHz discretisation (``rig.discrete_plant``: full order, lag states, high
    modes, fractional actuator delays as input-buffer states, so ``delay = 0`` samples) of every
    Table 2 flight condition, from the three aileron commands to ``outputs`` (default SG01 and the tip
    laser, the outputs Table 6 scores); nominal = the design point M0.55_q110.  l_o and w_o come from
    the generic :func:`gustcli.stages.bound.bound_arrays`.  Second curve: the gap between the reduced
    design model of the synthesize stage and the full-order rig at the design point (2-model set
    [reduced, full], nominal = reduced).  The grid stops at ``f_max_hz`` (default 60 Hz, above the
    47.55 Hz mode 12): towards Nyquist the actuator roll-off makes G_n numerically singular.
    """
    import numpy as np

    from ..artefacts import Arrays
    from ..ident.freqresp import freqresp_ss
    from ..rigs import tdt2025 as rig
    from ..uncertainty.multiplicative import bands_above, output_uncertainty
    from ..uncertainty.weights import fit_uncertainty_weight, weight_magnitude
    from .bound import bound_arrays

    dt = _dt(params)
    outputs = [str(o) for o in params.get("outputs", ["SG01", "LASER"])]
    conds = rig.flight_conditions()
    names = [c["name"] for c in conds]
    mats = {"A": [], "B": [], "C": [], "D": []}
    for c in conds:
        p = rig.discrete_plant(c["name"], dt=dt)
        rows = [list(p.output_labels).index(o) for o in outputs]
        for k, M in zip("ABCD", (np.asarray(p.A), np.asarray(p.B)[:, :3], np.asarray(p.C)[rows],
                                 np.asarray(p.D)[rows][:, :3])):
            mats[k].append(M)
        inputs_ = list(p.input_labels)[:3]
    N, m, q = len(conds), 3, len(outputs)
    ms = {k: np.stack(v) for k, v in mats.items()}
    ms.update(dt=np.array(dt), delay=np.zeros((N, m), dtype=np.int64), u_mean=np.zeros((N, m)),
              y_mean=np.zeros((N, q)), inputs=np.array(inputs_), outputs=np.array(outputs), runs=np.array(names),
              fit=np.full((N, q), np.nan), nominal=np.array(names.index(rig.NOMINAL), dtype=np.int64),
              outlier=np.zeros(N, dtype=bool))
    models = Arrays(ms, kind="modelset", meta={
        "fit": "NaN: the models are the rig's exact ZOH discretisations per Table 2 condition, not identified",
        "delay": "0 samples: the fractional actuator delays are input-buffer states (rig.discrete_plant)",
        "nominal": rig.NOMINAL})
    order = int(params.get("order", 1))
    f_max = float(params.get("f_max_hz", 60.0))
    arr, info = bound_arrays(models, order=order, f_min=float(params.get("f_min_hz", 0.01)),
                             points=params.get("points"), f_max=f_max)
    f = arr["freq_hz"]
    nom = int(ms["nominal"])
    Gfull = np.stack([freqresp_ss(ms["A"][i], ms["B"][i], ms["C"][i], ms["D"][i], dt, f) for i in range(N)])
    spread = output_uncertainty(Gfull, nom, freq_hz=f)
    # reduced design model vs full-order rig at the design point
    red_f = float(params.get("reduction_freq_hz", 0.5))
    Ar, Br, Cr, Dr = _reduced_design_plant(red_f, int(params.get("n_keep_modes", 5)), outputs, dt)
    G2 = np.stack([freqresp_ss(Ar, Br, Cr, Dr, dt, f), Gfull[nom]])
    gap = output_uncertainty(G2, 0, freq_hz=f)
    rnum, rden, rinfo = fit_uncertainty_weight(f, gap.l_o, order=order, return_info=True)
    # per-output (1 x 3 row) l_o: separates the model difference from the conditioning of the 2-output G_n
    per = np.stack([output_uncertainty(Gfull[:, :, [j], :], nom, freq_hz=f).l_o for j in range(q)])
    per_red = np.stack([output_uncertainty(G2[:, :, [j], :], 0, freq_hz=f).l_o for j in range(q)])
    arr.update(l_o_reduction=gap.l_o, w_reduction_num=np.asarray(rnum, float), w_reduction_den=np.asarray(rden, float),
               w_reduction_abs=weight_magnitude(rnum, rden, f),
               bands_reduction_above_one=np.array(bands_above(f, gap.l_o, 1.0), dtype=float).reshape(-1, 2),
               worst=spread.worst, residual=spread.residual, residual_reduction=gap.residual, cond_nominal=spread.cond,
               l_o_per_output=per, l_o_reduction_per_output=per_red, outputs=np.array(outputs),
               conditions=np.array(names))
    meta = {"max_ratio": float(info.get("max_ratio", 0.0)), "bands_above_one": info["bands_above_one"],
            "reduction_max_ratio": float(rinfo["max_ratio"]), "reduction_freq_hz": red_f,
            "n_keep_modes": int(params.get("n_keep_modes", 5)), "f_max_hz": f_max, "order": order,
            "nominal": rig.NOMINAL, "outputs": outputs}
    return {"bound": Arrays(arr, kind="bound", meta=meta), "models": models}


def evaluate(params, inputs, ctx):
    """Gather every run's metrics and attach the published Table 6 / Figs. 17-18 values."""
    import numpy as np
    import pandas as pd

    from ..artefacts import Table

    frame = pd.concat([g.artefact.frame for g in _gathered(inputs, "runs")], ignore_index=True)
    pub = {}
    for r in ctx.published.get("table6", []):
        design = {v: k for k, v in CONTROLLER_LABELS.items()}[r["controller"]]
        scheme = {v: k for k, v in SCHEME_LABELS.items()}[r["scheme"]]
        lab = case_label(design, r["freq_hz"], scheme)
        pub[(lab, "sg01_rms_reduction_pct")] = r["sg01"]
        pub[(lab, "laser_rms_reduction_pct")] = r["laser"]
    for r in ctx.published.get("boeing_sim", []):
        pub[(case_label(r["controller"], r["freq_hz"], "ekf"), "sg01_rms_reduction_pct")] = r["sg01"]
    frame["published"] = [pub.get((c, m), np.nan) for c, m in zip(frame["case"], frame["metric"])]
    return {"metrics": Table(frame, kind="metrics")}




# ---------------------------------------------------------------------------------------------
# report

def _gathered(inputs, prefix):
    """Every Gathered item of the inputs whose name starts with ``prefix`` (e.g. Boeing and NASA fan-outs)."""
    out = []
    for k in sorted(inputs):
        if k.startswith(prefix) and isinstance(inputs[k], list):
            out += inputs[k]
    return out


def _ts(inputs, case):
    for g in _gathered(inputs, "timeseries"):
        if g.artefact.meta.get("case") == case:
            return g.artefact.frame
    return None


def _history_figure(df, number, case, paper_ref, engage_s, ramp_s):
    from ..report.figures import time_history

    t = df["t"].to_numpy()
    series = {"SG01 open loop": df["SG01_ol"].to_numpy(), "SG01 GLA run": df["SG01_cl"].to_numpy(),
              "Laser open loop": df["LASER_ol"].to_numpy(), "Laser GLA run": df["LASER_cl"].to_numpy(),
              "AILA cmd": df["cmd_AILA"].to_numpy(), "AILB cmd": df["cmd_AILB"].to_numpy(),
              "AILC cmd": df["cmd_AILC"].to_numpy()}
    units = {"SG01 open loop": "microstrain", "SG01 GLA run": "microstrain", "Laser open loop": "mm",
             "Laser GLA run": "mm", "AILA cmd": "deg", "AILB cmd": "deg", "AILC cmd": "deg"}
    return time_history(t, series, [(engage_s, "engaged"), (engage_s + ramp_s, "ramp end")], number=number,
                        caption=f"{case}: root strain SG01, tip laser displacement and aileron commands; "
                                f"the controller is engaged at {engage_s:g} s with a {ramp_s:g} s ramp-in "
                                "(surrogate rig, simulated)",
                        paper_ref=paper_ref, stacked=True, units=units,
                        alt=f"Stacked time histories for {case}: SG01 and laser, open loop and with GLA, and the three "
                            "aileron commands; the oscillation shrinks after the engagement marker.")


def report(params, inputs, ctx):
    """Paper-style report: Table 6 published vs reproduced, Boeing summary, time histories, EKF tracking."""
    import numpy as np
    import pandas as pd

    from ..report.figures import bar_summary, time_history
    from ..report.model import Note, ReportTable, pair
    from .reporting import campaign_model, published_headline, report_outputs

    metrics = inputs["metrics"].frame
    pub = ctx.published
    val = {(c, m): v for c, m, v in zip(metrics["case"], metrics["metric"], metrics["value"])}
    engage_s, ramp_s = float(params["engage_s"]), float(params["ramp_s"])
    tables, figures, notes, failed = [], [], [], []

    # Table 6 as in the paper
    rows = []
    inv_c = {v: k for k, v in CONTROLLER_LABELS.items()}
    inv_s = {v: k for k, v in SCHEME_LABELS.items()}
    for r in pub.get("table6", []):
        lab = case_label(inv_c[r["controller"]], r["freq_hz"], inv_s[r["scheme"]])
        rows.append([r["controller"], float(r["freq_hz"]), r["scheme"],
                     pair(r["sg01"], val.get((lab, "sg01_rms_reduction_pct"))),
                     pair(r["laser"], val.get((lab, "laser_rms_reduction_pct")))])
    tables.append(ReportTable(
        number=1, caption="GLA performance summary: published wind-tunnel RMS reductions beside the reproduced "
                          "values (surrogate rig, closed-loop simulation, RMS over the engaged steady window)",
        columns=["Controller", "Gust Frequency (Hz)", "Estimation Scheme", "%SG01 Reduction",
                 "% Laser Disp. Reduction"],
        rows=rows, paper_ref="Table 6", paired=["%SG01 Reduction", "% Laser Disp. Reduction"],
        formats={"%SG01 Reduction": ".1f", "% Laser Disp. Reduction": ".1f", "Gust Frequency (Hz)": "g"},
        tolerance=float(params.get("table_tolerance_pct", 10.0)), tolerance_kind="abs",
        note="Published: TDT Entry 2 tests (Table 6). Reproduced: this campaign's designs on the surrogate rig; "
             "the rig is not the tunnel model, so agreement is not expected row by row."))

    # Boeing summary (Figs. 26/27) and the simulated 1A/1B 0.5 Hz values (Figs. 17/18)
    bsim = {(r["controller"], float(r["freq_hz"])): r["sg01"] for r in pub.get("boeing_sim", [])}
    brows, cats = [], []
    for v in ("1A", "1B", "2A", "2B"):
        for f in params.get("boeing_freqs_hz", [0.5, 1.0, 2.0, 3.0]):
            lab = case_label(v, f, "ekf")
            if (lab, "sg01_rms_reduction_pct") not in val:
                continue
            p_sim = bsim.get((v, float(f)))
            brows.append([v, float(f), pair(p_sim, val[(lab, "sg01_rms_reduction_pct")]),
                          val[(lab, "laser_rms_reduction_pct")], val[(lab, "peak_aileron_deg")],
                          "yes" if val[(lab, "limit_hit")] > 0 else "no"])
            cats.append(f"{v} {float(f):g} Hz")
    tables.append(ReportTable(
        number=2, caption="Boeing feedforward controllers (EKF on the sniffer): SG01 and laser RMS reduction, peak "
                          "aileron command and whether the 10 deg limit was reached. The published column holds the "
                          "pre-test simulation values of Figs. 17/18 (45.2 % for 1A, 28.1 % for 1B at 0.5 Hz); the "
                          "tunnel results of Figs. 26/27 are published only as bar charts without numbers",
        columns=["Controller", "Gust Frequency (Hz)", "%SG01 Reduction", "% Laser Disp. Reduction",
                 "Peak aileron (deg)", "Limit hit"],
        rows=brows, paper_ref="Figs. 17, 18, 26, 27", paired=["%SG01 Reduction"],
        formats={"%SG01 Reduction": ".1f", "% Laser Disp. Reduction": ".1f", "Peak aileron (deg)": ".2f"},
        tolerance=float(params.get("table_tolerance_pct", 10.0)), tolerance_kind="abs"))
    if cats:
        figures.append(bar_summary(cats, {"SG01": [r[2]["reproduced"] for r in brows],
                                          "Laser": [r[3] for r in brows]},
                                   number=1, caption="Reproduced SG01 and laser RMS reduction of the four Boeing "
                                                     "controllers (the paper shows the tunnel values only graphically)",
                                   paper_ref="Figs. 26, 27", ylabel="RMS reduction [%]",
                                   alt="Grouped bars of SG01 and laser RMS reduction for 1A, 1B, 2A, 2B at each "
                                       "frequency."))

    # all runs: control effort
    erows = []
    for lab in dict.fromkeys(metrics["case"]):
        erows.append([lab, val[(lab, "peak_aileron_deg")], val[(lab, "peak_aileron_rate_dps")],
                      "yes" if val[(lab, "limit_hit")] > 0 else "no",
                      val[(lab, "sg01_rms_open_loop")], val[(lab, "sg01_rms_closed_loop")]])
    tables.append(ReportTable(
        number=3, caption="Control effort of every run (engaged part) and SG01 RMS open loop / with GLA",
        columns=["Case", "Peak aileron (deg)", "Peak rate (deg/s)", "Limit hit", "SG01 RMS OL (microstrain)",
                 "SG01 RMS GLA (microstrain)"], rows=erows, paper_ref="",
        formats={"Peak aileron (deg)": ".2f", "Peak rate (deg/s)": ".0f", "SG01 RMS OL (microstrain)": ".1f",
                 "SG01 RMS GLA (microstrain)": ".1f"}))

    # robustness
    rob = inputs["robustness"].frame
    rrows = []
    for lab, grp in rob.groupby("controller", sort=False):
        nom = grp[grp["condition"] == "M0.55_q110"]["spectral_radius"]
        rrows.append([lab, grp["kind"].iloc[0], float(nom.iloc[0]) if len(nom) else None,
                      float(grp["spectral_radius"].max()), f"{int(grp['stable'].sum())}/{len(grp)}"])
        if grp["kind"].iloc[0] == "campaign design" and not bool(grp["stable"].all()):
            failed.append(f"{lab} is unstable on {int((~grp['stable']).sum())} flight condition(s)")
    tables.append(ReportTable(
        number=4, caption="Closed-loop stability with the full-order surrogate (all modes, lag states, exact actuator "
                          "delays) on every Table 2 flight condition: spectral radius of the sampled closed loop "
                          "(< 1 stable). Designs are made at Mach 0.55, 110 psf",
        columns=["Controller", "Kind", "Spectral radius (nominal)", "Max spectral radius (grid)", "Stable conditions"],
        rows=rrows, paper_ref="", formats={"Spectral radius (nominal)": ".6f", "Max spectral radius (grid)": ".6f"}))

    # sniffer vs Tables 4/5
    sn = inputs["sniffer"].frame
    t4 = {float(f): v for f, v in zip(pub["table4"]["freq_hz"], pub["table4"]["t_d_s"])}
    t5 = {float(f): v for f, v in zip(pub["table5"]["freq_hz"], pub["table5"]["K_snfr"])}
    srows = [[float(f), pair(t4.get(float(f)), td), pair(t5.get(float(f)), K)]
             for f, td, K in zip(sn["freq_hz"], sn["t_d"], sn["K_snfr"])]
    tables.append(ReportTable(
        number=5, caption="Effective sniffer delay t_d and scaling K_snfr (eq. 6) identified from the open-loop gust "
                          "runs, against the published values (3 Hz is not published)",
        columns=["Frequency (Hz)", "t_d (s)", "K_snfr"], rows=srows, paper_ref="Tables 4, 5",
        paired=["t_d (s)", "K_snfr"], formats={"t_d (s)": ".3f", "K_snfr": ".4f"}, tolerance=0.05,
        note=_sniffer_fit_note(inputs.get("sniffer_model"))))

    # actuators vs Table 3
    act = inputs["actuators"].frame
    t3 = {r["surface"]: r for r in pub.get("table3", [])}
    arows = [[r.surface, pair(t3[r.surface]["K"], r.K), pair(t3[r.surface]["zeta"], r.zeta),
              pair(t3[r.surface]["wn"], r.wn), pair(t3[r.surface]["tau"], r.tau), r.fit_percent]
             for r in act.itertuples()]
    tables.append(ReportTable(
        number=6, caption="Aileron model of eq. 2 identified from PRBS runs on the rig, against Table 3",
        columns=["Surface", "K", "zeta", "wn (rad/s)", "tau (s)", "Fit (%)"], rows=arows, paper_ref="Table 3",
        paired=["K", "zeta", "wn (rad/s)", "tau (s)"], formats={"tau (s)": ".4f", "Fit (%)": ".1f"}, tolerance=0.05))

    # modes vs Table 2
    md = inputs["modes"].frame
    t2 = pub["table2"]
    mrows = []
    for row in t2:
        sub = md[(np.isclose(md["mach"], row["mach"])) & (np.isclose(md["qbar_psf"], row["qbar_psf"]))]
        fr = {int(m): float(f) for m, f in zip(sub["mode"], sub["f_hz"])}
        mrows.append([row["mach"], row["qbar_psf"]] + [pair(row["f_hz"][i], fr.get(i + 1)) for i in range(5)])
    mcols = ["Wing 1st VB (Hz)", "Wing 1st FA (Hz)", "Vehicle pitch (Hz)", "Wing 2nd VB (Hz)", "Wing 2nd FA (Hz)"]
    tables.append(ReportTable(
        number=7, caption="Aeroelastic modal frequencies of the surrogate ASE model per flight condition against "
                          "Table 2 (the rig is built to match them; this checks the construction)",
        columns=["Mach", "Dynamic pressure (psf)"] + mcols, rows=mrows, paper_ref="Table 2", paired=mcols,
        formats={c: ".2f" for c in mcols}, tolerance=0.01))

    # time histories (Figs. 20-25, 29-34)
    n = len(figures)
    for case, ref in ((case_label("1A", 0.5, "ekf"), "Figs. 20-22"), (case_label("2B", 3.0, "ekf"), "Figs. 23-25"),
                      (case_label("LQG", 0.5, "eskf"), "Figs. 29-31"), (case_label("HAM", 0.5, "eskf"), "Figs. 32-34")):
        df = _ts(inputs, case)
        if df is not None:
            n += 1
            figures.append(_history_figure(df, n, case, ref, engage_s, ramp_s))
    # EKF tracking (Figs. 16/19) and NASA estimation schemes (Fig. 28)
    df = _ts(inputs, case_label("1A", 0.5, "ekf"))
    if df is not None and "gust_est" in df:
        n += 1
        figures.append(time_history(df["t"].to_numpy(), {"Gust vane truth (at the model)": df["gust_true"].to_numpy(),
                                                         "EKF estimate": df["gust_est"].to_numpy()},
                                    number=n,
                                    caption="Boeing EKF (eqs. 6-18) on the band-passed sniffer, 0.5 Hz vanes: "
                                    "estimated against true vane angle, shifted to the model (surrogate rig)",
                                    paper_ref="Figs. 16, 19", ylabel="Vane angle [deg]",
                                    alt="Two nearly overlapping 0.5 Hz sinusoids; the estimate converges within "
                                        "seconds."))
    series = {}
    for sch in ("eskf", "snf1", "snf2"):
        d = _ts(inputs, case_label("LQG", 0.5, sch))
        if d is not None and "gust_est" in d:
            if not series:
                series["Gust vane truth (at the model)"] = d["gust_true"].to_numpy()
                t_ref = d["t"].to_numpy()
            series[SCHEME_LABELS[sch]] = d["gust_est"].to_numpy()
    if len(series) > 1:
        n += 1
        figures.append(time_history(t_ref, series, [(engage_s, "LQG engaged")], number=n,
                                    caption="NASA gust estimation schemes at 0.5 Hz (LQG runs): extended-state KF, "
                                            "sniffer estimate 1 (sinusoid KF) and 2 (8-pole Butterworth) against the "
                                            "true gust at the model. In the paper (Fig. 28) the controller was off",
                                    paper_ref="Fig. 28", ylabel="Gust angle [deg]",
                                    alt="Truth and three estimates of a 0.5 Hz gust, overlapping after convergence."))
    # Table 6 bars
    cats6 = [f"{r[0]} {r[1]:g} Hz {r[2]}" for r in rows]
    if cats6:
        n += 1
        figures.append(bar_summary(cats6, {"published": [r[3]["published"] for r in rows],
                                           "reproduced": [r[3]["reproduced"] for r in rows]}, number=n,
                                   caption="SG01 RMS reduction, published (tunnel) against reproduced (surrogate)",
                                   paper_ref="Table 6", ylabel="SG01 RMS reduction [%]", annotate=False,
                                   alt="Grouped bars per Table 6 row: published and reproduced SG01 reduction."))

    # uncertainty bound (l_o, w_o): crosswind eqs. 25-27 applied to this campaign
    if inputs.get("bound") is not None:
        btab, bfig, bmetrics = _bound_report(inputs["bound"], table_number=8, figure_number=n + 1)
        tables.append(btab)
        figures.append(bfig)
        metrics = pd.concat([metrics, bmetrics], ignore_index=True)

    notes += [Note(t["title"], t["text"]) for t in params.get("notes", [])]
    notes.append(_trend_note(val, rows))
    if failed:
        notes.append(Note("Failed checks", "; ".join(failed)))
    headline = published_headline(ctx, metrics)
    model = campaign_model(ctx, headline=headline, tables=tables, figures=figures, notes=notes)
    return report_outputs(model, metrics, failed)


def _bound_report(bd, table_number, figure_number, f_band_hz=20.0):
    """Table, figure and metrics rows of the ``bound`` stage (l_o of the grid spread and of the reduction)."""
    import numpy as np
    import pandas as pd

    from ..report.figures import bode_magnitude
    from ..report.model import ReportTable
    from ..uncertainty.weights import first_order_parameters

    a, meta = bd.arrays, bd.meta
    f = a["freq_hz"]
    k = f <= f_band_hz
    outs = [str(o) for o in a["outputs"]]
    red_f = float(meta.get("reduction_freq_hz", 0.5))

    def bands_txt(b):
        b = np.asarray(b, float).reshape(-1, 2)
        return ", ".join(f"{lo:.3g}-{hi:.3g}" for lo, hi in b) if b.size else "none"

    def row(label, l_o, per, num, den, bands):
        i = int(np.argmax(np.where(k, l_o, -np.inf)))
        try:
            kk, w1, w2 = first_order_parameters(num, den)
            wpar = [kk, w1 / (2 * np.pi), w2 / (2 * np.pi)]
        except Exception:  # noqa: BLE001 — higher-order weight: no eq. 26 form
            wpar = [None, None, None]
        ratio = float(np.max(np.abs(np.polyval(num, 2j * np.pi * f) / np.polyval(den, 2j * np.pi * f))
                             / np.maximum(l_o, 1e-12 * l_o.max())))
        return [label, float(l_o[i]), float(f[i]), bands_txt(bands),
                " / ".join(f"{float(np.max(p[k])):.3g}" for p in per)] + wpar + [ratio]

    rows = [row(f"Flight-condition grid: {len(a['conditions'])} Table 2 conditions, nominal {meta.get('nominal', '')}",
                a["l_o"], a["l_o_per_output"], a["w_num"], a["w_den"], a["bands_above_one"]),
            row(f"Reduced design model ({int(meta.get('n_keep_modes', 5))} modes, residualised at {red_f:g} Hz, "
                "no actuator delays) vs full-order rig", a["l_o_reduction"], a["l_o_reduction_per_output"],
                a["w_reduction_num"], a["w_reduction_den"], a["bands_reduction_above_one"])]
    c = a["cond_nominal"]
    i05 = int(np.argmin(np.abs(f - 0.5)))
    tab = ReportTable(
        number=table_number,
        caption=f"Multiplicative output uncertainty l_o (crosswind eq. 25) from the three aileron commands to "
                f"{' and '.join(outs)}, and its first-order weight w_o(s) = k (s/w_o2 + 1)/(s/w_o1 + 1) >= l_o "
                f"(eqs. 26-27, fitted on {f[0]:.2g}-{f[-1]:.3g} Hz). Where l_o >= 1 the plant set admits a zero at "
                "any phase, so a single feedback law must keep |T| < 1 there: feedback cannot reduce the response "
                "in those bands. The paper has no such table",
        columns=["Model set", f"max l_o < {f_band_hz:g} Hz", "at (Hz)", "Bands with l_o >= 1 (Hz)",
                 f"max l_o per output < {f_band_hz:g} Hz ({' / '.join(outs)})", "w_o k", "w_o pole (Hz)",
                 "w_o zero (Hz)", "max |w_o|/l_o"],
        rows=rows, paper_ref="",
        formats={f"max l_o < {f_band_hz:g} Hz": ".3g", "at (Hz)": ".3g", "w_o k": ".3g", "w_o pole (Hz)": ".3g",
                 "w_o zero (Hz)": ".3g", "max |w_o|/l_o": ".3g"},
        note=f"The {len(outs)}-output l_o uses the pseudo-inverse of the 2 x 3 nominal response, whose two rows are "
             f"nearly parallel (both outputs are first-bending dominated: condition number {c[i05]:.0f} at 0.5 Hz, "
             f"up to {float(np.max(c[k])):.0f} below {f_band_hz:g} Hz), so small model differences along the weak "
             "direction are amplified; the per-output column (each output's 1 x 3 row alone, least squares) "
             "separates the model difference from that conditioning. The models are the rig's exact 1 kHz "
             "discretisations, not identified ones (no fit). w_o is first order as in eq. 26 and therefore "
             "covers the resonance peaks with a large excess elsewhere (last column).")
    fig = bode_magnitude(
        f, {"l_o, flight-condition grid": a["l_o"], "l_o, reduced design model vs full-order rig": a["l_o_reduction"]},
        {"|w_o|, grid": a["w_abs"], "|w_o|, reduction": a["w_reduction_abs"], "1 (0 dB)": np.ones_like(f)},
        number=figure_number,
        caption=f"Multiplicative output uncertainty l_o(f) ({' and '.join(outs)} from the aileron commands) of the "
                "eight Table 2 flight conditions around Mach 0.55, 110 psf, and of the reduced design model against "
                "the full-order rig at that point, with the fitted first-order weights |w_o|. The paper has no such "
                "figure: this is the crosswind paper's eq. 25-27 method applied to this campaign (surrogate rig)",
        paper_ref="", quantity="l_o, |w_o|",
        alt=f"Two uncertainty curves over {f[0]:.2g}-{f[-1]:.3g} Hz with their dashed weights and the 0 dB line; "
            f"l_o >= 1 for the grid in {bands_txt(a['bands_above_one'])} Hz and for the reduction in "
            f"{bands_txt(a['bands_reduction_above_one'])} Hz.")

    def mrow(metric, l_o):
        return {"campaign": "tdt2025", "case": f"Uncertainty bound | {', '.join(outs)}", "metric": metric,
                "value": float(np.max(l_o[k])), "unit": "1", "published": np.nan}
    mt = pd.DataFrame([mrow("lo_max_below_20hz", a["l_o"]), mrow("lo_reduction_max_below_20hz", a["l_o_reduction"])])
    return tab, fig, mt


def _sniffer_fit_note(model):
    """One sentence on the fitted sniffer model G2 = K0/(tau s + 1) e^{-s t_g} (eqs. 80-83)."""
    if model is None:
        return ""
    a = model.arrays
    return (f"Sniffer model fitted to the identified 0.5-2 Hz values (used by sniffer estimates 1 and 2): "
            f"K0 = {float(a['K0']):.4f}, t_g = {float(a['delay_s']):.3f} s, tau = {float(a['tau_s']) * 1e3:.1f} ms "
            f"(rms relative residual {float(model.meta.get('rms_rel_resid', float('nan'))):.3f}).")


def _trend_note(val, rows):
    """Which of the paper's Table 6 trends the surrogate reproduces (computed from the table, not asserted)."""
    import numpy as np

    from ..report.model import Note

    def mean_of(ctrl, scheme, freqs=None):
        """Mean published / reproduced SG01 reduction of a Table 6 group."""
        out = {}
        for src in ("published", "reproduced"):
            x = [r[3][src] for r in rows if r[0] == ctrl and r[2] == scheme and r[3][src] is not None
                 and (freqs is None or r[1] in freqs)]
            out[src] = float(np.mean(x)) if x else float("nan")
        return out

    def verdict(gp, gr):
        if not (np.isfinite(gp) and np.isfinite(gr)):
            return "not evaluated (runs missing)"
        if np.sign(gp) != np.sign(gr):
            return "NOT reproduced"
        return "reproduced" if abs(gr) >= 0.5 * abs(gp) else "reproduced in sign only, much weaker"

    freqs = sorted({r[1] for r in rows if r[0] == "Ham." and r[3]["reproduced"] is not None})
    lqg = mean_of("LQG", "Extended-State KF", freqs)
    ham = mean_of("Ham.", "Extended-State KF", freqs)
    lqg_all = mean_of("LQG", "Extended-State KF")
    s1, s2 = mean_of("LQG", "Gust Sniffer Est. 1"), mean_of("LQG", "Gust Sniffer Est. 2")
    g_ham = {k: ham[k] - lqg[k] for k in ham}
    g_snf = {k: lqg_all[k] - 0.5 * (s1[k] + s2[k]) for k in s1}
    below = [f"{r[1]:g} Hz" for r in rows if r[0] == "Ham." and r[3]["reproduced"] is not None
             for q in rows if q[0] == "LQG" and q[2] == "Extended-State KF" and q[1] == r[1]
             and q[3]["reproduced"] is not None and r[3]["reproduced"] < q[3]["reproduced"]]
    text = (f"Hamiltonian minus LQG (extended-state KF), mean SG01 reduction over {', '.join(f'{f:g}' for f in freqs)} "
            f"Hz: published {g_ham['published']:+.1f} pp, reproduced {g_ham['reproduced']:+.1f} pp -> "
            f"{verdict(g_ham['published'], g_ham['reproduced'])}"
            + (f" (Hamiltonian below LQG at {', '.join(below)})" if below else "") + ". "
            f"Onboard KF minus sniffer schemes (LQG, mean of estimates 1 and 2): published "
            f"{g_snf['published']:+.1f} pp, "
            f"reproduced {g_snf['reproduced']:+.1f} pp -> {verdict(g_snf['published'], g_snf['reproduced'])}. "
            "Why: the surrogate's sniffer is an exact delay-plus-first-order lag with white noise and the gust a pure "
            "sinusoid, so the preview estimate reconstructed through that same model loses almost nothing against the "
            "onboard KF; the tunnel sniffer measured a real, non-ideal flow whose model error the paper's lower "
            "sniffer numbers reflect. The Hamiltonian at 3 Hz is limited by the robust-stability choice of its "
            "LQI weight.")
    return Note("Published trends on the surrogate", text)
