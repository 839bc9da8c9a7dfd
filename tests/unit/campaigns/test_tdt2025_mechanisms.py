"""tdt2025 (issue 13): the Table 6 behaviour comes from the mechanisms, not from weights.

* sniffer-path mismatch switched off (uniform, unconvected gust at the wing, no in-band sniffer
  turbulence): the three NASA estimation schemes give the same SG01 reduction;
* switched on (the rig's defaults): extended-state KF > sniffer estimate 1 > estimate 2, the order of
  every Table 6 row;
* the Hamiltonian with the paper's damping target (0.28 on mode 1) is stable on the design model but
  not on the full-order rig at the tested condition, and the measured reason is spill-over of the
  eq. 115 gains into the unmodelled 19.6-20.1 Hz modes (Table 1 modes 6/7): with those two modes kept
  in the design model the same target is stable on the rig;
* the aileron layout sets the conditioning of eq. 115's forcing matrix (issue 13, item 2).
"""

import dataclasses

import numpy as np
import pytest

from gustcli.artefacts import Arrays
from gustcli.campaigns.tdt2025 import rig, stages

LQG = {"n_keep_modes": 5, "fc_hz": 10.0, "q_strain": 1.0, "r": 1000.0, "q_x": 1e-9, "kf_q_states": 1e-9,
       "kf_q_gust": 1e-5}
F = 1.0


def _sniffer(spec):
    """The sniffer stage's model, taken from the rig's sniffer truth (identification is tested elsewhere)."""
    f = np.array([0.5, 1.0, 1.5, 2.0, 3.0])
    w = 2 * np.pi * f
    return Arrays({"K0": np.array(spec.sniffer_K0), "delay_s": np.array(spec.sniffer_delay_s),
                   "tau_s": np.array(spec.sniffer_tau_s), "freq_hz": f,
                   "t_d": spec.sniffer_delay_s + np.arctan(w * spec.sniffer_tau_s) / w,
                   "K_snfr": spec.sniffer_K0 / np.sqrt(1 + (w * spec.sniffer_tau_s) ** 2)})


@pytest.fixture(scope="module")
def controllers():
    out = {}
    for sch in ("eskf", "snf1", "snf2"):
        p = {"design": "LQG", "freq_hz": F, "scheme": sch, "fs_hz": 1000.0, "lqg": LQG}
        out[sch] = stages.synthesize(p, {}, None)["controller"]
    return out


def _reductions(controllers, spec):
    red = {}
    for sch, c in controllers.items():
        run = {"design": "LQG", "freq_hz": F, "scheme": sch, "seed": 25200, "fs_hz": 1000.0, "duration_s": 20.0,
               "engage_s": 6.0, "ramp_s": 2.0, "window_start_s": 10.0, "decimate": 10}
        vals, _, _ = stages._fly(run, c, _sniffer(spec), spec=spec)
        red[sch] = vals["sg01_rms_reduction_pct"][0]
    return red


def test_schemes_coincide_without_the_sniffer_path_mismatch(controllers):
    off = dataclasses.replace(rig.DEFAULT_SPEC, gust_wall_excess=0.0, gust_sweep_convection=0.0,
                              sniffer_noise_var_vane_deg2=0.0)
    red = _reductions(controllers, off)
    assert max(red.values()) - min(red.values()) < 3.0, red


def test_kf_beats_estimate_1_beats_estimate_2_with_the_mismatch(controllers):
    red = _reductions(controllers, rig.DEFAULT_SPEC)
    assert red["eskf"] > red["snf1"] + 3.0 > red["snf2"] + 3.0, red


def test_each_mechanism_alone_separates_the_sniffer_schemes_from_the_kf(controllers):
    base = dict(gust_wall_excess=0.0, gust_sweep_convection=0.0, sniffer_noise_var_vane_deg2=0.0)
    # gain mismatch alone: the sniffer schemes under-cancel, the KF estimates the gust the wing sees
    red = _reductions(controllers, dataclasses.replace(rig.DEFAULT_SPEC, **{**base, "gust_wall_excess": 0.3}))
    assert red["eskf"] > red["snf1"] + 2.0 and red["eskf"] > red["snf2"] + 2.0, red
    # in-band turbulence alone: the Butterworth passes it, the sinusoid KF does not, the onboard KF never sees it
    red = _reductions(controllers, dataclasses.replace(rig.DEFAULT_SPEC, **{**base, "sniffer_noise_var_vane_deg2": 6.0}))
    # measured (1 Hz, seed 25200): KF 47.1, Est. 1 47.3, Est. 2 44.8 %
    assert red["snf1"] > red["snf2"] + 1.0 and red["eskf"] > red["snf2"] + 1.0, red


def test_design_model_underpredicts_sg01_like_fig13():
    """Fig. 13: the ASE model under-predicts SG01, phase aligned; SG03/SG05 closer."""
    w = 2 * np.pi * 0.5
    ratio = {}
    for o in ("SG01", "SG03", "SG05"):
        g = []
        for sys in (rig.ase_model(gust="design"), rig.ase_model(gust="truth", freq_hz=0.5)):
            G = np.asarray(sys(1j * w))
            i, j = list(sys.output_labels).index(o), list(sys.input_labels).index("VANE")
            g.append(G[i, j] + 1j * w * G[i, j + 1] - w * w * G[i, j + 2])
        ratio[o] = g[1] / g[0]
    assert abs(ratio["SG01"]) > 1.05                                   # truth larger: model under-predicts
    assert abs(np.degrees(np.angle(ratio["SG01"]))) < 5.0              # phase aligned at 0.5 Hz
    assert abs(ratio["SG05"]) < abs(ratio["SG03"]) < abs(ratio["SG01"])


def test_hamiltonian_with_paper_damping_target_and_the_measured_reason():
    from gustcli.campaigns.tdt2025.loop import closed_loop_matrix, discretize_controller
    from gustcli.synth.hamiltonian import design_hamiltonian, second_order_form, structural_frequencies

    ase, act = rig.ase_model(), rig.actuator_model()
    # the campaign's design model: multi-point reduction over 0.5-12 Hz (with the single-frequency one the
    # loop also goes unstable, at 14.8 Hz, where that model is > 100 % off the rig)
    hp = {"n_keep_modes": 5, "zeta": [0.28, None, None, None, None], "q_e": 1e4, "r": 1.0,
          "reduction_band_hz": [0.5, 12.0]}
    ctrl, info = design_hamiltonian(ase, act, 0.5, list(rig.SURFACES), rig.noise_sigmas(), 1e-3, hp)
    d = info["design"]
    # on its own design model (5 modes, no delays) the loop is stable
    mr = [d.outputs.index(s) for s in ctrl.meas]
    Acl = np.block([[d.A, d.B @ ctrl.C], [ctrl.B_y @ d.C[mr], ctrl.A + ctrl.B_u @ ctrl.C]])
    assert np.linalg.eigvals(Acl).real.max() < 0
    # on the full-order rig at Mach 0.55 / 110 psf it is not ...
    cd = discretize_controller(ctrl, 1e-3, info["cmd_filter"])
    p = rig.discrete_plant(dt=1e-3)
    outs = list(p.output_labels)
    e = np.linalg.eigvals(closed_loop_matrix(np.asarray(p.A), np.asarray(p.B)[:, :3], np.asarray(p.C),
                                             np.asarray(p.D)[:, :3], cd, [outs.index(s) for s in cd.meas]))
    k = np.argmax(np.abs(e))
    assert np.abs(e[k]) > 1.0
    # ... and the unstable pole sits at the unmodelled Table 1 modes 6/7 (19.60 / 20.07 Hz): spill-over
    f_unst = abs(np.angle(e[k])) / (2 * np.pi * 1e-3)
    assert 19.0 < f_unst < 21.0, f_unst
    # the gains are still large (measured 134): the 5 x 3 forcing matrix of eq. 115 has condition number
    # ~80 with the ailerons spread over the outboard trailing edge (552 with the adjacent layout)
    sof = second_order_form(d.meta["A_b"], d.meta["B_b"], d.meta["E_b"], structural_frequencies(ase, 5))
    Fm = sof.F_d - sof.F_ddd * (2 * np.pi * 0.5) ** 2
    assert 20.0 < np.linalg.cond(Fm) < 200.0
    assert np.abs(info["hamiltonian"].K_x).max() > 100.0
    # the experiment behind the "because": keep Table 1 modes 6/7 in the design model (7 modes) and the same
    # paper target is stable on the full-order rig (measured rho 0.9990 at q_e = 300 / 1e3, vs 1.008 / 1.014
    # with 5 modes)
    for q_e in (300.0, 1e3):
        rho = {}
        for nk in (5, 7):
            hk = {**hp, "n_keep_modes": nk, "zeta": [0.28] + [None] * (nk - 1), "q_e": q_e}
            ck, ik = design_hamiltonian(ase, act, 0.5, list(rig.SURFACES), rig.noise_sigmas(), 1e-3, hk)
            rho[nk] = stages._nominal_rho(ck, ik["cmd_filter"], 1e-3)
        assert rho[5] > 1.0 > rho[7], (q_e, rho)
    # with the open-loop damping kept (the campaign's choice) the same loop is stable (at the campaign's
    # q_e = 1e3; at 1e4 the LQI tracking loop itself goes unstable on the rig, which the weight rule catches)
    ctrl0, info0 = design_hamiltonian(ase, act, 0.5, list(rig.SURFACES), rig.noise_sigmas(), 1e-3,
                                      {**hp, "zeta": [], "q_e": 1e3})
    assert stages._nominal_rho(ctrl0, info0["cmd_filter"], 1e-3) < 1.0


def test_weight_rule_picks_the_most_aggressive_weight_keeping_6db_gain_margin():
    """One rule for every NASA row: the smallest R of the grid whose loop with the full-order rig at
    Mach 0.55 / 110 psf stays stable with the plant input doubled; the next smaller R does not."""
    from gustcli.synth.lqg_multiobjective import design_lqg

    grid = [680.0, 1000.0, 1500.0, 2200.0]
    lqg = {**LQG, "reduction_band_hz": [0.5, 12.0]}      # the campaign's design model
    p = {"design": "LQG", "freq_hz": 0.5, "scheme": "eskf", "fs_hz": 1000.0, "lqg": lqg,
         "weight_rule": {"gain_margin": 2.0, "r_grid": grid}}
    _, _, _, info = stages._design(p, "LQG", 0.5)
    r = info["r"]
    assert r in grid and r < max(grid)
    ase, act, sig = rig.ase_model(), rig.actuator_model(), rig.noise_sigmas()

    def rho(rv, gain):
        ctrl, inf = design_lqg(ase, act, 0.5, list(rig.SURFACES), "eskf", sig, 1e-3, {**lqg, "r": rv})
        return stages._nominal_rho(ctrl, inf["cmd_filter"], 1e-3, gain)
    assert rho(r, 2.0) < 1.0 and rho(r, 1.0) < 1.0
    smaller = max(g for g in grid if g < r)
    assert rho(smaller, 2.0) >= 1.0


def test_aileron_layout_sets_the_conditioning_of_the_forcing_matrix():
    """Item 2: with three adjacent ailerons a smooth 5-mode set cannot tell the middle one from the mean
    of its neighbours (A + B - 2C is nearly in the null space); spread over the outboard trailing edge
    (the rig's layout rule) the 5 x 3 forcing matrix is better conditioned and the inboard AILA loads
    the root more per unit tip displacement than the gust does (the outboard ones less)."""
    cond = rig.get_condition()
    adjacent = dataclasses.replace(rig.DEFAULT_SPEC, aileron_span=(("AILA", (0.55, 0.68)), ("AILB", (0.80, 0.93)),
                                                                    ("AILC", (0.68, 0.80))))
    _, fa_adj = rig._modal_forcing(adjacent, cond, 12)
    _, fa = rig._modal_forcing(rig.DEFAULT_SPEC, cond, 12)
    s_adj = np.linalg.svd(fa_adj[:5], compute_uv=False)
    v = np.linalg.svd(fa_adj[:5])[2][-1]
    assert s_adj[0] / s_adj[-1] > 300.0
    assert abs(abs(v @ np.array([1.0, 1.0, -2.0]) / np.sqrt(6.0)) - 1.0) < 0.02    # AILA, AILB, AILC order
    assert np.linalg.cond(fa[:5]) < 0.25 * s_adj[0] / s_adj[-1]
    # quasi-static (0.5 Hz) tip displacement per microstrain of SG01, per aileron and for the gust
    w = 2 * np.pi * 0.5
    sys = rig.ase_model(gust="truth", freq_hz=0.5)
    G = np.asarray(sys(1j * w))
    outs, ins = list(sys.output_labels), list(sys.input_labels)
    i_sg, i_la = outs.index("SG01"), outs.index("LASER")

    def ratio(name):
        j = ins.index(name)
        g = G[:, j] + 1j * w * G[:, j + 1] - w * w * G[:, j + 2]
        return abs(g[i_la]) / abs(g[i_sg])
    gust = ratio("VANE")
    assert ratio("AILA") < gust < min(ratio("AILB"), ratio("AILC"))


# --- issue 13, third pass --------------------------------------------------------------------------------
def _boeing_design_model_response(variant, r, f_hz=0.5, band=(0.0, 6.0), spec=None):
    """Commands [deg] and SG01 reduction [%] of a Boeing controller on its own design model (uniform gust,
    exact vane signal, actuators without delay) at one vane frequency: frequency responses, no simulation."""
    from gustcli.synth.lqr_feedforward import design_boeing

    ase, act = rig.ase_model(spec=spec), rig.actuator_model(spec=spec)
    t = {"band_hz": list(band), "q_sg01": 1.0, "q_last": 0.0, "r_cmd": [r] * 3, "reduction": "truncate"}
    c = design_boeing(ase, act, variant, {"low": t, "high": t}).controller
    w = 2 * np.pi * f_hz
    H = c.C @ np.linalg.solve(1j * w * np.eye(c.A.shape[0]) - c.A, c.B_s)
    u = 3.0 * (H[:, 0] + 1j * w * H[:, 1] - w * w * H[:, 2])       # 3 deg vane: position, rate, acceleration
    G = np.asarray(ase(1j * w))
    i = list(ase.output_labels).index("SG01")
    g = 3.0 * (G[i, 9] + 1j * w * G[i, 10] - w * w * G[i, 11])
    Ga = np.asarray(act(1j * w))
    ai = list(act.output_labels)
    a = sum((G[i, 3 * k] + 1j * w * G[i, 3 * k + 1] - w * w * G[i, 3 * k + 2]) * (Ga[ai.index(s)] @ u)
            for k, s in enumerate(rig.SURFACES))
    return np.abs(u), 100.0 * (1.0 - abs(g + a) / abs(g))


def test_1a_and_1b_coincide_at_half_hertz_and_the_measured_reason():
    """Figs. 17/18 (45.2 vs 28.1 %) are not reproduced.  Measured on the design model itself (no estimator,
    no rig mismatch), so the cause is the eq. 27-30 design on this surrogate, not the sniffer path:
    * 1A hardly moves AILB (0.16 deg against 3.1/3.2 deg at R = 1; the paper's Fig. 22: "all three aileron
      commands have similar magnitudes"), so 1B (a new design without AILB, as the paper builds it) loses
      nothing: 82.8 vs 83.0 % at R = 1, 38.5 vs 37.9 % at R = 300 (effort-limited);
    * the cause is AILB's Table 3 actuator (omega_n 59 rad/s against 156/196): with AILA's actuator in its
      place 1A uses AILB (1.1-1.3 deg) and, effort-limited (R = 300), gains 3.8 pp over 1B -- still far from
      the published 17 pp;
    * not AILB's position: with AILB and AILC swapped along the span, AILB stays unused."""
    u_a, red_a = _boeing_design_model_response("1A", 1.0)
    u_b, red_b = _boeing_design_model_response("1B", 1.0)
    assert u_a[1] < 0.1 * min(u_a[0], u_a[2]) and u_b[1] == 0.0
    assert abs(red_a - red_b) < 1.0, (red_a, red_b)
    u_a300, red_a300 = _boeing_design_model_response("1A", 300.0)
    _, red_b300 = _boeing_design_model_response("1B", 300.0)
    assert u_a300[1] < 0.15 * max(u_a300) and abs(red_a300 - red_b300) < 1.5, (u_a300, red_a300, red_b300)
    acts = dict(rig.DEFAULT_SPEC.actuators)
    fast_b = dataclasses.replace(rig.DEFAULT_SPEC, actuators=tuple((s, acts["AILA"] if s == "AILB" else acts[s])
                                                                    for s in rig.SURFACES))
    u_f, _ = _boeing_design_model_response("1A", 1.0, spec=fast_b)
    u_f300, red_f300 = _boeing_design_model_response("1A", 300.0, spec=fast_b)
    _, red_fb300 = _boeing_design_model_response("1B", 300.0, spec=fast_b)
    assert u_f[1] > 0.4 * max(u_f) and u_f300[1] > 0.5 * max(u_f300), (u_f, u_f300)
    assert red_f300 > red_fb300 + 2.0, (red_f300, red_fb300)
    sp = dict(rig.DEFAULT_SPEC.aileron_span)
    swapped = dataclasses.replace(rig.DEFAULT_SPEC, aileron_span=(("AILA", sp["AILA"]), ("AILB", sp["AILC"]),
                                                                   ("AILC", sp["AILB"])))
    u_s, _ = _boeing_design_model_response("1A", 1.0, spec=swapped)
    assert u_s[1] < 0.1 * max(u_s), u_s


def test_ekf_advance_is_the_shortest_equivalent_one():
    """The identified t_d is modulo the vane period (Table 4); the EKF applies its advance as omega_hat x
    advance, so t_d - t_model is shifted by whole periods into [-T/2, T/2): at 1 Hz Boeing 1A goes from
    -18.8 % (advance -1.02 s) to the same reduction as with the unwrapped delay."""
    assert stages.shortest_advance(-1.02, 1.0) == pytest.approx(-0.02)
    assert stages.shortest_advance(0.3, 2.0) == pytest.approx(-0.2)
    assert stages.shortest_advance(0.1, 2.0) == pytest.approx(0.1)
    from gustcli.synth.lqr_feedforward import design_boeing

    d = design_boeing(rig.ase_model(), rig.actuator_model(), "1A")
    ctrl = stages._controller_arrays(d.controller, None, d.residuals, {"n_states": d.n_states})
    red = {}
    for wrap in (False, True):
        sn = _sniffer(rig.DEFAULT_SPEC)
        if wrap:    # what the sniffer stage identifies: the effective delay modulo the period
            sn.arrays["t_d"] = np.mod(sn.arrays["t_d"], 1.0 / sn.arrays["freq_hz"])
        run = {"design": "1A", "freq_hz": 1.0, "scheme": "ekf", "seed": 25200, "fs_hz": 1000.0,
               "duration_s": 20.0, "engage_s": 6.0, "ramp_s": 2.0, "window_start_s": 10.0, "decimate": 10}
        red[wrap] = stages._fly(run, ctrl, sn)[0]["sg01_rms_reduction_pct"][0]
    assert red[True] > 30.0 and abs(red[True] - red[False]) < 1.0, red


def test_weight_rule_gives_one_weight_per_controller_kept_by_every_scheme():
    """With common_to_schemes the extended-state-KF and the sniffer rows of one frequency share R, the
    least aggressive of the two loops' picks, and both loops keep the 6 dB margin with it."""
    from gustcli.synth.lqg_multiobjective import design_lqg

    grid = [680.0, 1000.0, 1500.0, 2200.0]
    lqg = {**LQG, "reduction_band_hz": [0.5, 12.0]}
    rule = {"gain_margin": 2.0, "r_grid": grid, "common_to_schemes": True}
    infos = {}
    for sch in ("eskf", "snf1"):
        p = {"design": "LQG", "freq_hz": 0.5, "scheme": sch, "fs_hz": 1000.0, "lqg": lqg, "weight_rule": rule}
        infos[sch] = stages._design(p, "LQG", 0.5)[3]
    assert infos["eskf"]["r"] == infos["snf1"]["r"] == max(r for _, r in infos["eskf"]["r_picks"])
    r = infos["eskf"]["r"]
    ase, act, sig = rig.ase_model(), rig.actuator_model(), rig.noise_sigmas()
    for kind in ("eskf", "sniffer"):
        ctrl, inf = design_lqg(ase, act, 0.5, list(rig.SURFACES), kind, sig, 1e-3, {**lqg, "r": r})
        assert stages._nominal_rho(ctrl, inf["cmd_filter"], 1e-3, 2.0) < 1.0, kind


def test_design_model_gap_weight_bounds_without_hitting_the_search_limits():
    """Item 4: the reduced-model gap l_o rises ~4 decades to the left-out 26 Hz modes; a first-order weight
    cannot follow it (corners on the search limits, WeightFitWarning); the second-order one bounds it and is
    tight at the low end."""
    import warnings

    from gustcli.uncertainty.weights import WeightFitWarning, fit_uncertainty_weight, weight_magnitude

    p = {"fs_hz": 1000.0, "outputs": ["SG01", "LASER"], "order": 1, "reduction_order": 2, "f_min_hz": 0.01,
         "f_max_hz": 60.0, "reduction_freq_hz": 0.5, "reduction_band_hz": [0.5, 12.0], "n_keep_modes": 5}
    with warnings.catch_warnings():
        warnings.simplefilter("error", WeightFitWarning)
        b = stages.bound(p, {}, None)["bound"]
    a = b.arrays
    f, l = a["freq_hz"], a["l_o_reduction"]
    w = a["w_reduction_abs"]
    assert np.all(w >= 0.999 * l) and w[0] < 1.05 * l[0]
    assert l.max() / l[0] > 1e3
    with pytest.warns(WeightFitWarning):
        fit_uncertainty_weight(f, l, order=1, return_info=True)


def test_laser_reduction_is_sg01_reduction_times_the_tip_ratio_of_the_command_mix(controllers):
    """Laser below SG01 (every Table 6 row) is not reproduced.  Measured reason: at the vane frequency the
    laser reduction equals the SG01 reduction times the tip-per-root-strain of the applied aileron mix
    relative to the gust's; that ratio is below 1 only for the inboard AILA, and the LQG's mix is above 1."""
    w = 2 * np.pi * F
    sys_ = rig.ase_model(gust="truth", freq_hz=F)
    G = np.asarray(sys_(1j * w))
    act = rig.actuator_model()
    Ga = np.asarray(act(1j * w))
    outs, ins, ai = list(sys_.output_labels), list(sys_.input_labels), list(act.output_labels)
    i_s, i_l = outs.index("SG01"), outs.index("LASER")

    def col(name, row):
        j = ins.index(name)
        return G[row, j] + 1j * w * G[row, j + 1] - w * w * G[row, j + 2]
    a_s = np.array([col(s, i_s) for s in rig.SURFACES])
    a_l = np.array([col(s, i_l) for s in rig.SURFACES])
    rho_g = abs(col("VANE", i_l)) / abs(col("VANE", i_s))
    per = np.abs(a_l) / np.abs(a_s) / rho_g
    assert per[0] < 1.0 < min(per[1], per[2]), per
    run = {"design": "LQG", "freq_hz": F, "scheme": "eskf", "seed": 25200, "fs_hz": 1000.0, "duration_s": 20.0,
           "engage_s": 6.0, "ramp_s": 2.0, "window_start_s": 10.0, "decimate": 10}
    vals, ts, _ = stages._fly(run, controllers["eskf"], _sniffer(rig.DEFAULT_SPEC))
    t = np.asarray(ts["t"])
    m = t >= 10.0
    Z = np.exp(-1j * w * t[m])
    u = np.array([2.0 * np.mean(np.asarray(ts[f"cmd_{s}"])[m] * Z) for s in rig.SURFACES])
    d = np.array([Ga[ai.index(s)] @ u for s in rig.SURFACES])          # applied deflections
    mix = abs(a_l @ d) / abs(a_s @ d) / rho_g
    sg, las = vals["sg01_rms_reduction_pct"][0], vals["laser_rms_reduction_pct"][0]
    assert mix > 1.1 and las > sg
    assert abs(las - sg * mix) < 0.1 * las, (sg, las, mix)
