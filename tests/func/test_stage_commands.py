"""`gustcli synthesize / simulate / evaluate` on plain files."""

import numpy as np
import pandas as pd

from gustcli.artefacts import Arrays, write_artefact


def test_synthesize_simulate_evaluate(project, cli, tmp_path):
    # plant: first-order low-pass at 5 Hz with a 3-sample input delay, dt = 1 ms
    dt = 1e-3
    a = np.exp(-2 * np.pi * 5 * dt)
    write_artefact(Arrays({"A": np.array([[a]]), "B": np.array([[1 - a]]), "C": np.array([[1.0]]),
                           "D": np.zeros((1, 1)), "dt": np.array(dt), "delay": np.array([3])}, kind="statespace"),
                   tmp_path / "plant.npz")
    t = np.arange(4000) * dt
    pd.DataFrame({"t": t, "r_0": 0 * t, "d_0": np.sin(2 * np.pi * t)}).to_csv(tmp_path / "sig.csv", index=False)
    r = cli(project, "synthesize", str(tmp_path / "plant.npz"), "-o", str(tmp_path / "K.npz"), "--fs", "2")
    assert r.returncode == 0, r.stderr
    assert "proved discrete closed-loop" in r.stdout
    for name, extra in (("ol", []), ("cl", ["--controller", str(tmp_path / "K.npz")])):
        r = cli(project, "simulate", str(tmp_path / "plant.npz"), "--input", str(tmp_path / "sig.csv"),
                "-o", str(tmp_path / f"{name}.parquet"), *extra)
        assert r.returncode == 0, r.stderr
    ol = pd.read_parquet(tmp_path / "ol.parquet")
    cl = pd.read_parquet(tmp_path / "cl.parquet")
    # open loop the output is the 1 Hz disturbance itself; W_S (f_S = 2 Hz, M_S = 2) asks |S(1 Hz)| < ~0.5
    late = t > 2.0
    ratio = cl["y_0"][late].std() / ol["y_0"][late].std()
    assert ratio < 0.5
    r = cli(project, "evaluate", str(tmp_path / "cl.parquet"), "--engage-s", "2", "-o", str(tmp_path / "m.parquet"))
    assert r.returncode == 0, r.stderr
    m = pd.read_parquet(tmp_path / "m.parquet")
    assert set(m.columns) == {"campaign", "case", "metric", "value", "unit", "published"}
    assert {"rms_before", "rms_after", "rms_reduction_pct"} <= set(m.metric)


def test_simulate_wrong_column_count_is_exit_2(project, cli, tmp_path):
    write_artefact(Arrays({"A": np.array([[0.5]]), "B": np.array([[1.0]]), "C": np.array([[1.0]]),
                           "D": np.zeros((1, 1)), "dt": np.array(0.01)}, kind="statespace"), tmp_path / "p.npz")
    pd.DataFrame({"t": [0, 0.01], "u_a": [1, 2], "u_b": [0, 1]}).to_csv(tmp_path / "s.csv", index=False)
    r = cli(project, "simulate", str(tmp_path / "p.npz"), "--input", str(tmp_path / "s.csv"))
    assert r.returncode == 2 and "the plant needs 1" in r.stderr
