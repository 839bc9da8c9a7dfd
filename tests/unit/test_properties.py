"""Property-based tests of the two parsers of user files: ``read_timeseries`` and ``load_campaign``.

Valid random frames round-trip (shapes, names, runs, operating points, dt); random corruptions give
``InputError`` and never another exception; random TOML-ish campaign documents either load or raise
``CampaignError``/``InputError``.
"""

import datetime
import json
import math
import shutil
import string
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from gustcli.artefacts import read_timeseries
from gustcli.errors import CampaignError, InputError
from gustcli.pipeline.campaign import load_campaign
from gustcli.pipeline.graph import build_graph

REPO = Path(__file__).resolve().parents[2]
FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                        HealthCheck.too_slow])

_names = st.text(alphabet=string.ascii_letters + string.digits + "_", min_size=1, max_size=6)


@st.composite
def valid_frames(draw):
    """A frame satisfying the identification contract, with what read_timeseries must give back."""
    m = draw(st.integers(1, 3))
    p = draw(st.integers(1, 3))
    names = draw(st.lists(_names, min_size=m + p, max_size=m + p, unique=True))
    inputs, outputs = names[:m], names[m:]
    n_runs = draw(st.integers(1, 3))
    n = draw(st.integers(2, 40))
    dt = draw(st.sampled_from([1e-4, 1e-3, 0.002, 0.01, 0.05, 0.1, 1.0]))
    t0 = draw(st.sampled_from([0.0, 1.0, 12.5]))
    ops = draw(st.lists(_names, max_size=2, unique=True))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    parts = []
    op_values = np.round(rng.uniform(-1e3, 1e3, (n_runs, len(ops))), 3)
    for k in range(n_runs):
        part = {"t": t0 + np.arange(n) * dt}
        for name in inputs:
            part[f"u_{name}"] = rng.standard_normal(n) + np.arange(n)  # never constant
        for name in outputs:
            part[f"y_{name}"] = rng.standard_normal(n) * draw(st.sampled_from([1e-9, 1.0, 1e6]))
        if n_runs > 1:
            part["run"] = [f"run{k}"] * n
        for j, name in enumerate(ops):
            part[f"op_{name}"] = np.full(n, op_values[k, j])
        parts.append(pd.DataFrame(part))
    frame = pd.concat(parts, ignore_index=True)
    order = draw(st.permutations(list(frame.columns)))
    return frame[list(order)], {"inputs": inputs, "outputs": outputs, "n_runs": n_runs, "n": n, "dt": dt, "ops": ops,
                                    "op_values": op_values}


def _write(frame, path):
    if path.suffix == ".csv":
        frame.to_csv(path, index=False)
    else:
        frame.to_parquet(path, index=False)


@FAST
@given(case=valid_frames(), fmt=st.sampled_from([".csv", ".parquet"]))
def test_valid_frames_round_trip(tmp_path, case, fmt):
    frame, want = case
    f = tmp_path / f"d{fmt}"
    _write(frame, f)
    d = read_timeseries(f)
    total = want["n_runs"] * want["n"]
    assert d.t.shape == (total,)
    assert d.u.shape == (total, len(want["inputs"])) and d.y.shape == (total, len(want["outputs"]))
    assert sorted(d.inputs) == sorted(want["inputs"]) and sorted(d.outputs) == sorted(want["outputs"])
    assert len(d.runs) == want["n_runs"] and [s.stop - s.start for s in d.run_slices] == [want["n"]] * want["n_runs"]
    assert d.dt == pytest.approx(want["dt"], rel=1e-9)
    for j, name in enumerate(d.inputs):
        np.testing.assert_array_equal(d.u[:, j], frame[f"u_{name}"].to_numpy())
    for j, name in enumerate(d.outputs):
        np.testing.assert_array_equal(d.y[:, j], frame[f"y_{name}"].to_numpy())
    assert sorted(d.op_names) == sorted(want["ops"])
    for j, name in enumerate(d.op_names):
        np.testing.assert_array_equal(d.op_values[:, j], want["op_values"][:, want["ops"].index(name)])


_bad_tokens = st.one_of(
    st.text(alphabet=string.ascii_letters + " -+#", min_size=0, max_size=5),
    st.sampled_from(["", "nan", "NaN", "inf", "-inf", "1e999", "0x1F", "1.2.3", "--", "True", "\"\"", "1,5"]),
)


@st.composite
def corrupted_csv(draw):
    """A valid CSV with one corruption that always breaks the contract."""
    frame, _want = draw(valid_frames())
    numeric = [c for c in frame.columns if c != "run"]
    kind = draw(st.sampled_from(["cell", "dup_row", "swap_rows", "drop_header", "dup_column", "drop_t",
                                 "semicolon", "truncate_mid_row"]))
    lines = frame.to_csv(index=False).splitlines()
    header, rows = lines[0], lines[1:]
    if kind == "cell":
        col = draw(st.sampled_from(numeric))
        r = draw(st.integers(0, len(rows) - 1))
        tok = draw(_bad_tokens)
        try:
            v = float(tok)
            assume(not math.isfinite(v))  # a finite number would be a valid cell
        except ValueError:
            pass
        assume(tok.strip().lower() not in ("true", "false"))  # a whole-column bool would be numeric
        df = frame.astype({col: object})
        df.iloc[r, list(frame.columns).index(col)] = tok
        return df.to_csv(index=False)
    if kind == "dup_row":
        r = draw(st.integers(0, len(rows) - 1))
        rows.insert(r, rows[r])
    elif kind == "swap_rows":
        r = draw(st.integers(0, len(rows) - 2))
        assume(frame["t"].iloc[r] != frame["t"].iloc[r + 1])
        rows[r], rows[r + 1] = rows[r + 1], rows[r]
    elif kind == "drop_header":
        header = rows.pop(0)
        assume(rows)
    elif kind == "dup_column":
        c = draw(st.sampled_from(list(frame.columns)))
        header = header + "," + c
        rows = [x + "," + x.split(",")[list(frame.columns).index(c)] for x in rows]
    elif kind == "drop_t":
        i = list(frame.columns).index("t")
        header = ",".join(h for k, h in enumerate(header.split(",")) if k != i)
        rows = [",".join(v for k, v in enumerate(x.split(",")) if k != i) for x in rows]
    elif kind == "semicolon":
        header, rows = header.replace(",", ";"), [x.replace(",", ";") for x in rows]
    elif kind == "truncate_mid_row":  # last row loses its trailing fields
        last = rows[-1].split(",")
        assume(len(last) > 1)
        rows[-1] = ",".join(last[: draw(st.integers(1, len(last) - 1))])
    return "\n".join([header, *rows]) + "\n"


@FAST
@given(text=corrupted_csv())
def test_corruptions_always_give_input_error(tmp_path, text):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(InputError) as ei:
        read_timeseries(f)
    assert str(f) in str(ei.value) and "\n" not in str(ei.value)


@FAST
@given(case=valid_frames(), fmt=st.sampled_from([".csv", ".parquet"]), data=st.data())
def test_byte_mutations_never_crash(tmp_path, case, fmt, data):
    """Arbitrary byte damage: either still a valid file, or InputError — never another exception."""
    frame, _ = case
    f = tmp_path / f"d{fmt}"
    _write(frame, f)
    raw = bytearray(f.read_bytes())
    for _ in range(data.draw(st.integers(1, 4))):
        op = data.draw(st.sampled_from(["flip", "truncate", "insert", "delete"]))
        pos = data.draw(st.integers(0, max(len(raw) - 1, 0)))
        if op == "flip" and raw:
            raw[pos] ^= data.draw(st.integers(1, 255))
        elif op == "truncate":
            del raw[pos:]
        elif op == "insert":
            raw[pos:pos] = data.draw(st.binary(min_size=1, max_size=8))
        elif raw:
            del raw[pos:pos + data.draw(st.integers(1, 16))]
    f.write_bytes(bytes(raw))
    try:
        d = read_timeseries(f)
    except InputError as exc:
        assert "\n" not in str(exc)
    else:
        assert d.t.size >= 2 and np.all(np.isfinite(d.u)) and np.all(np.isfinite(d.y)) and d.dt > 0


@FAST
@given(case=valid_frames(), cut=st.floats(0.0, 0.999))
def test_truncated_parquet_is_input_error(tmp_path, case, cut):
    frame, _ = case
    f = tmp_path / "d.parquet"
    _write(frame, f)
    raw = f.read_bytes()
    f.write_bytes(raw[: int(len(raw) * cut)])
    with pytest.raises(InputError):
        read_timeseries(f)


# --- load_campaign on random documents ----------------------------------------------------------------------
_KEYS = ["campaign", "published", "stages", "reduced", "name", "title", "paper", "data_origin", "summary", "uses",
         "params", "inputs", "foreach", "doc", "source", "filter", "evaluate", "report", "signal", "runs",
         "freq_hz", "seed", "cutoff_hz", "n_samples", "x", "Bad-Key", ""]
_STRINGS = ["demo", "toy.source", "toy.filter", "toy.evaluate", "toy.report", "toy.sleep", "os.system",
            "source.signal", "filter.filtered[*]", "filter.filtered", "evaluate.metrics", "ghost.x",
            "data:sig.csv", "data:../../etc/passwd", "data:/etc/passwd", "data:", "surrogate", "measured",
            "<script>", ""]
_scalars = st.one_of(st.sampled_from(_STRINGS), st.text(max_size=8), st.integers(-2**70, 2**70), st.booleans(),
                     st.floats(allow_nan=True, allow_infinity=True), st.dates(), st.datetimes(), st.times())
_values = st.recursive(_scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(_KEYS), inner, max_size=4)), max_leaves=20)


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, (datetime.date, datetime.time)):
        return v.isoformat()
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"


def _stage_doc():
    return st.fixed_dictionaries({"uses": st.sampled_from(_STRINGS[1:6] * 3 + _STRINGS)}, optional={
        "params": st.one_of(st.dictionaries(st.sampled_from(_KEYS), _scalars, max_size=3), _scalars),
        "inputs": st.one_of(st.dictionaries(st.sampled_from(_KEYS), st.sampled_from(_STRINGS), max_size=3),
                            _values),
        "foreach": st.one_of(st.lists(st.dictionaries(st.sampled_from(["freq_hz", "seed"]), _scalars, max_size=2),
                                      max_size=3), _values),
        "doc": _scalars})


_documents = st.one_of(
    # structurally close to a campaign, so the deeper checks are reached
    st.fixed_dictionaries({"campaign": st.one_of(
                               st.fixed_dictionaries({"title": st.text(max_size=5)}),
                               st.dictionaries(st.sampled_from(_KEYS[4:9]), _scalars, max_size=3)),
                           "stages": st.dictionaries(st.sampled_from(["source", "filter", "evaluate", "report",
                                                                      "Bad"]), _stage_doc(), max_size=4)},
                          optional={"published": _values,
                                    "reduced": st.dictionaries(st.sampled_from(_KEYS[14:18]), _values, max_size=2)}),
    st.dictionaries(st.sampled_from(_KEYS), _values, max_size=5),  # anything
)


def _fresh_project(tmp_path):
    root = tmp_path / "proj"
    if not root.exists():
        (root / "pipelines").mkdir(parents=True)
        (root / "data").mkdir()
        (root / "data" / "sig.csv").write_text("t,x\n0,1\n0.1,2\n")
    return root


def _check_load(root, reduced):
    try:
        camp = load_campaign(root, "fuzz", reduced=reduced)
    except (CampaignError, InputError) as exc:
        assert "\n" not in str(exc).strip() or "TOML" in str(exc)
        return
    try:
        build_graph(camp)
    except CampaignError:
        pass


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                   HealthCheck.too_slow])
@given(doc=_documents, reduced=st.booleans())
def test_random_campaign_documents(tmp_path, doc, reduced):
    root = _fresh_project(tmp_path)
    (root / "pipelines" / "fuzz.toml").write_text(
        "\n".join(f"{json.dumps(k)} = {_toml_value(v)}" for k, v in doc.items()) + "\n", encoding="utf-8")
    _check_load(root, reduced)


@FAST
@given(data=st.data(), reduced=st.booleans())
def test_mutated_demo_campaign(tmp_path, data, reduced):
    """Line- and token-level edits of the real demo campaign."""
    root = _fresh_project(tmp_path)
    lines = (REPO / "pipelines" / "demo.toml").read_text().splitlines()
    for _ in range(data.draw(st.integers(1, 3))):
        i = data.draw(st.integers(0, len(lines) - 1))
        op = data.draw(st.sampled_from(["delete", "duplicate", "replace_token", "insert"]))
        if op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "insert":
            lines.insert(i, data.draw(st.sampled_from(['uses = "os.system"', "[stages.x]", "params = 3",
                                                        'inputs = { a = "data:../x" }', "foreach = [ {} ]",
                                                        "[reduced]", 'x = "\\u0000"', "title = 1979-05-27"])))
        else:
            toks = lines[i].split(" ")
            j = data.draw(st.integers(0, len(toks) - 1))
            toks[j] = data.draw(st.sampled_from(_STRINGS + ["=", "[", "}", "{", '"', "1.0", "nan", "[*]"]))
            lines[i] = " ".join(toks)
    (root / "pipelines" / "fuzz.toml").write_text("\n".join(lines) + "\n")
    text = (root / "pipelines" / "fuzz.toml").read_text()
    (root / "pipelines" / "fuzz.toml").write_text(text.replace('name = "demo"', 'name = "fuzz"'))
    _check_load(root, reduced)


@FAST
@given(raw=st.binary(max_size=200))
def test_random_bytes_campaign(tmp_path, raw):
    root = _fresh_project(tmp_path)
    (root / "pipelines" / "fuzz.toml").write_bytes(raw)
    _check_load(root, False)


def test_demo_copy_loads(tmp_path):
    """Control: the unmutated demo campaign loads under the fuzz name."""
    root = _fresh_project(tmp_path)
    shutil.copy(REPO / "pipelines" / "demo.toml", root / "pipelines" / "fuzz.toml")
    p = root / "pipelines" / "fuzz.toml"
    p.write_text(p.read_text().replace('name = "demo"', 'name = "fuzz"'))
    assert len(build_graph(load_campaign(root, "fuzz"))) == 8
