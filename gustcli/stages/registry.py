"""The stage registry: every stage a campaign file may name in ``uses``.

Static data only — no imports of numerical code — so ``gustcli status`` can hash
stage code and compare keys without importing numpy.  Campaign files name
stages from this table; they can never name arbitrary Python.
"""

from .base import StageSpec

__all__ = ["STAGES", "ALWAYS_HASHED", "get_stage"]

# Files every stage's code hash includes: the artefact format is part of the output.
ALWAYS_HASHED = ("artefacts.py", "stages/base.py")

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
}


def get_stage(name, *, where=None):
    """Look up a stage by name; unknown names are a campaign error."""
    from ..errors import CampaignError

    try:
        return STAGES[name]
    except KeyError:
        raise CampaignError(f"unknown stage {name!r}; expected one of {', '.join(sorted(STAGES))}",
                            path=where) from None
