"""Fixtures of the browser tests: a representative report model and Chromium."""

from __future__ import annotations

import numpy as np
import pytest

__all__ = ["build_representative_model", "representative_model"]


def build_representative_model():
    """A ReportModel shaped like a real campaign (tables, 4 figure kinds, notes...)."""
    from gustcli.report import figures as F
    from gustcli.report.model import (
        HeadlineRow, InputFile, MethodStage, Note, Provenance, ReportModel, ReportTable,
        StageRecord, pair,
    )

    rng = np.random.default_rng(7)
    f = np.logspace(-1, 2, 200)
    s = 2 * np.pi * 1j * f
    nominal = np.abs(1.0 / (1 + s / 8.0 + (s / 30.0) ** 2))
    sig = np.array([nominal * (1 + 0.15 * rng.standard_normal()) for _ in range(12)])
    sig[3] *= 3.0
    outl = np.zeros(12, bool)
    outl[3] = True
    t = np.arange(0, 60, 1e-3)  # 60 000 samples -> decimated
    gust = np.sin(2 * np.pi * 0.5 * t) * (1 + 0.1 * rng.standard_normal(t.size))
    sg01 = np.where(t > 20, 0.3, 1.0) * gust
    figs = [
        F.sigma_plot(f, sig, nominal=0, outliers=outl, number=1, paper_ref="Fig. 7",
                     caption="Maximum singular value of the 12 identified models; model 4 is flagged as an outlier."),
        F.bode_magnitude(f, {"open loop": 1 / (1 + s / 8.0), "LQG closed loop": 0.3 / (1 + s / 8.0)},
                         {"1/W_p": 0.5 * np.ones_like(f)}, number=2, paper_ref="Fig. 9",
                         caption="Gust-to-SG01 magnitude, open and closed loop, with performance bound."),
        F.time_history(t, {"SG01": sg01, "gust vane": gust}, [(20.0, "LQG engaged"), (40.0, "ramp")],
                       number=3, paper_ref="Fig. 11", stacked=True, units={"SG01": "µε", "gust vane": "deg"},
                       caption="Gust response at 0.5 Hz before and after engagement."),
        F.bar_summary(["LQG", "H∞", "MPC"], {"published": [71.0, 65.0, 68.0], "reproduced": [69.2, 66.1, float("nan")]},
                      number=4, paper_ref="Table 6", ylabel="SG01 RMS reduction [%]",
                      caption="SG01 RMS reduction per controller at 0.5 Hz."),
    ]
    tbl = ReportTable(
        number=1, caption="RMS reduction of the gust response.", paper_ref="Table 6",
        columns=["controller", "freq_hz", "scheme", "sg01", "laser"],
        paired=["sg01", "laser"],
        column_groups=[{"label": "RMS reduction [%]", "columns": ["sg01", "laser"]}],
        units={"freq_hz": "Hz"}, formats={"sg01": ".1f", "laser": ".1f"},
        tolerance=0.05, tolerance_kind="rel",
        rows=[
            ["LQG", 0.5, "Extended-State KF", pair(71.0, 69.2), pair(60.0, 61.4)],
            ["LQG", 1.0, "Extended-State KF", pair(55.0, 47.0), pair(48.0, 47.5)],
            ["H∞", 0.5, "—", pair(65.0, 66.1), pair(None, 58.0)],
        ],
    )
    tbl2 = ReportTable(number=2, caption="Rig parameters.", paper_ref="Table 1",
                       columns=["parameter", "value", "unit"],
                       rows=[["sample rate", 1000, "Hz"], ["flutter speed", 412.3, "KEAS"]])
    return ReportModel(
        campaign="demo", title="Gust load alleviation on a half-span wing (demo)",
        paper="Doe et al., J. Aircraft 2025", data_origin="surrogate",
        summary="A representative report used by the browser test. It exercises every section.",
        headline=[
            HeadlineRow("SG01 RMS reduction, LQG, 0.5 Hz", 71.0, 69.2, "%", 0.05, "rel", "Table 6"),
            HeadlineRow("SG01 RMS reduction, LQG, 1.0 Hz", 55.0, 47.0, "%", 0.05, "rel", "Table 6"),
            HeadlineRow("First bending frequency", 4.10, 4.13, "Hz", 0.1, "abs", "Table 2"),
            HeadlineRow("MPC turnaround", 12.0, None, "ms", 0.1, "rel", "Sec. 5"),
        ],
        tables=[tbl, tbl2], figures=figs,
        notes=[Note("1 Hz LQG reduction is lower", "The surrogate lacks the actuator rate limit.\n\nSee eq. (14).",
                    ["Table 1", "Figure 3"])],
        methods=[MethodStage("acquire", "demo.acquire", "Surrogate rig (paper eqs. 1-2, Tables 1-3).",
                             {"seed": 1, "fs_hz": 1000.0}, {}, [{"freq_hz": 0.5}, {"freq_hz": 1.0}]),
                 MethodStage("report", "demo.report", "Report (Tables 6, Figs. 7-11).", {},
                             {"metrics": "evaluate.metrics"})],
        provenance=Provenance("0.1.0", "0123abcd", "2026-12-14T19:00:00Z",
                              [InputFile("data/demo/runs.csv", "ab" * 32)],
                              [StageRecord("acquire[freq_hz=0.5]", "demo.acquire", "f" * 64,
                                           {"seed": 1, "freq_hz": 0.5}, 1.23, "2026-12-14T18:59:00Z", "ci-1", "0.1.0")]),
        metrics_links={"metrics (Parquet)": "metrics.parquet", "headline (JSON)": "headline.json"},
    )


@pytest.fixture(scope="session")
def representative_model():
    """Factory returning a fresh representative ReportModel (figures drawn once)."""
    import copy

    model = build_representative_model()
    return lambda: copy.deepcopy(model)
