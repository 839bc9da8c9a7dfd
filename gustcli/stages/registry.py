"""The stage registry: every stage a campaign file may name in ``uses``.

Static data only — no imports of numerical code — so ``gustcli status`` can hash
stage code and compare keys without importing numpy.  Campaign files name
stages from this table; they can never name arbitrary Python.
"""

from .base import StageSpec

__all__ = ["STAGES", "ALWAYS_HASHED", "get_stage"]

# Files every stage's code hash includes: the artefact format is part of the output.
ALWAYS_HASHED = ("artefacts.py", "stages/base.py")
_SACCON = ("rigs/saccon.py", "stages/saccon.py", "report/campaigns/saccon.py")
_TDT_M = "gustcli.stages.tdt2025"
_TDT_RIG = ("stages/tdt2025.py", "report/campaigns/tdt2025.py", "rigs/tdt2025.py", "plants/hydraulic_actuator.py",
            "sim/signals.py")
_TDT_SYN = ("synth/lqr_feedforward.py", "synth/lqg_multiobjective.py", "synth/hamiltonian.py", "synth/model_reduction.py",
        "estim/kalman.py")
# Registry entries proposed for gustcli/stages/registry.py (used here if the registry lacks them).

STAGES = {
    # --- toy stages for the demo campaign (pipeline smoke tests) ---------------------
    "toy.source": StageSpec("gustcli.stages.toy", "source", ("signal",), ("stages/toy.py",),
                            "Toy source: a seeded noisy sinusoid (no paper equation)."),
    "toy.filter": StageSpec("gustcli.stages.toy", "lowpass", ("filtered",), ("stages/toy.py",),
                            "Toy first-order low-pass filter (scipy.signal.lfilter)."),
    "toy.evaluate": StageSpec("gustcli.stages.toy", "evaluate", ("metrics",), ("stages/toy.py",),
                              "Toy evaluation: RMS of each filtered signal and its reduction."),
    "toy.report": StageSpec("gustcli.stages.toy", "report", ("html", "metrics", "headline"),
                            ("stages/toy.py", "stages/reporting.py", "report"), "Toy report page.",
                            context=("campaign", "published", "doc")),
    "toy.load": StageSpec("gustcli.stages.toy", "load_table", ("signal",), ("stages/toy.py",),
                          "Toy loader: a project CSV scaled by a gain."),
    "toy.sleep": StageSpec("gustcli.stages.toy", "sleep_then_copy", ("filtered",), ("stages/toy.py",),
                           "Toy stage that sleeps (fault-injection tests)."),
    # --- generic stages usable on plain files (identify / bound issue) ------------------
    "ident.statespace": StageSpec("gustcli.stages.identify", "identify", ("models", "fits"),
                                  ("stages/identify.py", "ident"),
                                  "Delay scan, subspace (N4SID/MOESP) initialisation and PEM refinement."),
    "ident.sindy": StageSpec("gustcli.stages.identify", "sindy", ("sindy",),
                             ("stages/identify.py", "ident/sindy.py"),
                             "Sparse regression (SINDy, sequentially thresholded least squares)."),
    "uncertainty.bound": StageSpec("gustcli.stages.bound", "bound", ("bound",),
                                   ("stages/bound.py", "uncertainty", "ident/freqresp.py"),
                                   "Multiplicative output uncertainty l_o and weight w_o (crosswind eqs. 25-27)."),
    # --- campaign saccon (saccon-roll-feedforward-sindy) ----------------------------------------
    "saccon.acquire": StageSpec("gustcli.stages.saccon", "acquire", ("roll", "prbs"),
                                _SACCON + ("sim/signals.py",),
                                "Surrogate SACCON rig: forced roll ±20° (0.5-2 Hz, four-sine), SINDy disturbance "
                                "(eqs. 9-10), valve + slot-jet effectors (Fig. 3, sec. 4.2), PRBS runs 2-10 V.",
                                context=("published",)),
    "saccon.identify_disturbance": StageSpec(
        "gustcli.stages.saccon", "identify_disturbance", ("sindy", "validation", "estimates"),
        _SACCON + ("ident/sindy.py",), "SINDy (eqs. 1-7, library eq. 6, threshold loop Fig. 5) per α on the "
                                  "concatenated periodic runs; validation correlation (Fig. 6).", context=("published",)),
    "saccon.identify_plant": StageSpec(
        "gustcli.stages.saccon", "identify_plant", ("models", "family"),
        _SACCON + ("ident", "synth/inversion.py"), "PEM family of third-order actuator plants per α, outliers flagged, "
                                              "inliers averaged into the nominal (sec. 4.2, Fig. 7)."),
    "saccon.synthesize": StageSpec(
        "gustcli.stages.saccon", "synthesize", ("controller",), _SACCON + ("synth/inversion.py",),
        "Feedforward K = -G_mp^-1 PD G_f: all-pass/minimum-phase factorisation of the nominal plant, low-pass, PD "
        "lead tuned at α = 10° (sec. 3, Fig. 4)."),
    "saccon.simulate": StageSpec(
        "gustcli.stages.saccon", "simulate", ("timeseries",), _SACCON + ("synth/inversion.py",),
        "Controlled runs through the surrogate rig and the linear-model prediction (sec. 5, Figs. 8-9).",
        context=("published",)),
    "saccon.evaluate": StageSpec(
        "gustcli.stages.saccon", "evaluate", ("metrics",), _SACCON + ("evaluate/metrics.py",),
        "r.m.s. of ΔC_l uncontrolled / controlled / predicted and reduction factors (sec. 5).",
        context=("campaign", "published")),
    "saccon.report": StageSpec(
        "gustcli.stages.saccon", "report", ("html", "metrics", "headline"), _SACCON + ("report", "stages/reporting.py"),
        "Report: sec. 5 tables, SINDy coefficients vs eqs. 9-10, plant family (Fig. 7b), Figs. 6, 8, 9.",
        context=("campaign", "published", "doc")),
    # --- campaign tdt2025 (iawtm-tdt2025-gla) ------------------------------------------------------
    "tdt2025.acquire": StageSpec(_TDT_M, "acquire", ("gust",), _TDT_RIG,
                                 "Surrogate rig: open-loop gust characterisation run (vanes eq. 1, 3 deg)."),
    "tdt2025.actuators": StageSpec(_TDT_M, "actuators", ("fit",), _TDT_RIG + ("ident/greybox.py",),
                                   "Eq. 2 grey-box aileron fit from PRBS runs (compare Table 3)."),
    "tdt2025.sniffer": StageSpec(_TDT_M, "sniffer", ("effective", "model"), ("stages/tdt2025.py", "ident/greybox.py"),
                                 "Effective sniffer delay and scaling (eq. 6, Tables 4/5) and the G2 delay + lag fit "
                                 "(eqs. 80-83)."),
    "tdt2025.modes": StageSpec(_TDT_M, "modes", ("modes",), ("stages/tdt2025.py", "rigs/tdt2025.py"),
                               "Aeroelastic modal frequencies per flight condition (Table 2)."),
    "tdt2025.synthesize": StageSpec(_TDT_M, "synthesize", ("controller",), _TDT_RIG + _TDT_SYN,
                                    "Boeing output-weighted LQR feedforward (eqs. 19-30), NASA multi-objective LQG "
                                    "(eqs. 36-79, 96), Hamiltonian + LQI (eqs. 100-139)."),
    "tdt2025.simulate": StageSpec(_TDT_M, "simulate", ("timeseries", "metrics"),
                                  _TDT_RIG + ("sim/tdt2025_loop.py", "estim", "evaluate/metrics.py",
                                          "synth/lqg_multiobjective.py"),
                                  "Closed-loop run on the full-order rig, engaged at 6 s with a ramp-in; RMS over "
                                  "the engaged steady window."),
    "tdt2025.robustness": StageSpec(_TDT_M, "robustness", ("robustness",), _TDT_RIG + _TDT_SYN + ("sim/tdt2025_loop.py",),
                                    "Closed-loop spectral radius of every controller with the full-order rig on "
                                    "every flight condition of Table 2."),
    "tdt2025.bound": StageSpec(_TDT_M, "bound", ("bound", "models"),
                               _TDT_RIG + ("uncertainty", "ident/freqresp.py", "stages/bound.py",
                                           "synth/lqg_multiobjective.py", "synth/model_reduction.py"),
                               "Multiplicative output uncertainty l_o and weight w_o (crosswind eqs. 25-27) of the "
                               "Table 2 flight-condition grid and of the reduced design model vs the full-order rig."),
    "tdt2025.evaluate": StageSpec(_TDT_M, "evaluate", ("metrics",),
                                  ("stages/tdt2025.py", "report/campaigns/tdt2025.py"),
                                  "Gather the run metrics; attach the Table 6 and Figs. 17-18 published values.",
                                  context=("published",)),
    "tdt2025.report": StageSpec(_TDT_M, "report", ("html", "metrics", "headline"),
                                ("stages/tdt2025.py", "stages/reporting.py", "report", "uncertainty/weights.py"),
                                "Report: Table 6 published vs reproduced, Boeing summary, time histories, "
                                "robustness, sniffer/actuator/modal checks.", context=("campaign", "published", "doc")),
    # --- campaign crosswind (crosswind-bluff-body-hinf) --------------------------------------------
    'crosswind.acquire': StageSpec('gustcli.stages.crosswind', 'acquire', ('prbs',),
                  ('stages/crosswind.py', 'rigs/crosswind.py', 'plants/actuators.py', 'sim/signals.py'),
                  'Surrogate rig: PRBS runs at the operating points of one Re_L (secs. 4.1-4.2, eqs. 18-23, Figs. 5-7).'),
    'crosswind.identify': StageSpec('gustcli.stages.crosswind', 'identify', ('models',),
                  ('stages/crosswind.py', 'ident'),
                  '4-state 3x3 discrete flow models per run with identify_run (eqs. 22-23).'),
    'crosswind.lateral': StageSpec('gustcli.stages.crosswind', 'lateral', ('lateral',),
                  ('stages/crosswind.py', 'rigs/crosswind.py', 'plants/vehicle.py', 'plants/driver.py'),
                  'Single-track vehicle and virtual driver at tunnel scale, eq. 24 weights (eqs. 4-14, Table 1).'),
    'crosswind.bound': StageSpec('gustcli.stages.crosswind', 'bound', ('bound', 'models'),
                  ('stages/crosswind.py', 'uncertainty', 'ident/freqresp.py', 'rigs/crosswind.py', 'plants/actuators.py'),
                  'Multiplicative output uncertainty of the overall plant set and its bound w_o (eqs. 24-27).'),
    'crosswind.synthesize': StageSpec('gustcli.stages.crosswind', 'synthesize', ('controller', 'loops'),
                  ('stages/crosswind.py', 'synth/hinf.py', 'rigs/crosswind.py', 'plants/actuators.py'),
                  'Discrete mixed-sensitivity H-infinity (SB10DD), proved in discrete time; robust stability (eqs. 29-35).'),
    'crosswind.simulate': StageSpec('gustcli.stages.crosswind', 'simulate', ('timeseries', 'setpoints', 'maps'),
                  ('stages/crosswind.py', 'rigs/crosswind.py', 'synth/reference.py', 'sim', 'plants', 'evaluate/power.py'),
                  'Set-point look-up and reference filter (eq. 36, Fig. 11); gust with closed-loop AFC (Fig. 12).'),
    'crosswind.evaluate': StageSpec('gustcli.stages.crosswind', 'evaluate', ('metrics',),
                  ('stages/crosswind.py', 'evaluate/power.py', 'rigs/crosswind.py', 'uncertainty/weights.py'),
                  'Drag reduction and net power savings (eqs. 15-17), peak reductions, bandwidths, robustness.'),
    'crosswind.report': StageSpec('gustcli.stages.crosswind', 'report', ('html', 'metrics', 'headline'),
                  ('stages/crosswind.py', 'stages/reporting.py', 'report', 'synth/hinf.py'),
                  'Report page: Figs. 8, 10, 11, 12 counterparts and headline table.', context=('campaign', 'published', 'doc')),
}


def get_stage(name, *, where=None):
    """Look up a stage by name; unknown names are a campaign error."""
    from ..errors import CampaignError

    try:
        return STAGES[name]
    except KeyError:
        raise CampaignError(f"unknown stage {name!r}; expected one of {', '.join(sorted(STAGES))}",
                            path=where) from None
