"""The generic stages' parameter rules, as published in docs/stage-api.md, are the ones the loader applies.

For every numeric parameter of a generic stage with a documented range: a campaign with the value exactly at a
finite bound loads, one just outside is refused naming ``stages.<id>.params.<key>``.  For every parameter with a
documented default value: a campaign omitting it loads with that value (injected before the cache key).

The loading happens in a fresh ``python`` process (as ``gustcli run`` would load the file): the declarations are
module-level data, read when the registry is imported.
"""

import json
import re
import subprocess
import sys

import pytest

from tests.conftest import REPO

#: one stage id per generic stage, each wired to valid upstream outputs; the required parameters set
BASE = """[campaign]
title = "generic stages at their parameter bounds"

[stages.load]
uses = "generic.load"
inputs = { files = "data:r.csv" }

[stages.identify]
uses = "ident.statespace"
inputs = { data = "load.data" }

[stages.sindy]
uses = "ident.sindy"
params = { library = ["a"], target = "y_b" }
inputs = { data = "load.data" }

[stages.bound]
uses = "uncertainty.bound"
inputs = { models = "identify.models" }

[stages.synthesize]
uses = "generic.hinf"
inputs = { models = "identify.models", bound = "bound.bound" }

[stages.simulate]
uses = "generic.simulate"
inputs = { models = "identify.models", controller = "synthesize.controller" }

[stages.evaluate]
uses = "generic.evaluate"
inputs = { timeseries = "simulate.timeseries", models = "identify.models", controller = "synthesize.controller" }

[stages.report]
uses = "generic.report"
inputs = { metrics = "evaluate.metrics", models = "identify.models", controller = "synthesize.controller", loops = "synthesize.loops", timeseries = "simulate.timeseries", bound = "bound.bound" }
"""
SID = {"generic.load": "load", "ident.statespace": "identify", "ident.sindy": "sindy", "uncertainty.bound": "bound",
       "generic.hinf": "synthesize", "generic.simulate": "simulate", "generic.evaluate": "evaluate",
       "generic.report": "report"}

LOADER = """
import json, sys
from pathlib import Path
from gustcli.errors import CampaignError
from gustcli.pipeline.campaign import load_campaign
out = {}
for name in json.loads(sys.argv[2]):
    try:
        c = load_campaign(Path(sys.argv[1]), name)
        out[name] = {"params": {sid: st.params for sid, st in c.stages.items()}}
    except CampaignError as exc:
        out[name] = {"error": str(exc)}
print(json.dumps(out))
"""


def _documented():
    """``{stage: [(param, expected text, default text)]}`` of the generic stages, from docs/stage-api.md."""
    text = (REPO / "docs" / "stage-api.md").read_text(encoding="utf-8")
    out = {}
    for sec in re.split(r"^#### ", text, flags=re.M)[1:]:
        name = re.match(r"`([^`]+)`", sec)
        if name and name[1] in SID:
            out[name[1]] = re.findall(r"^\| `([^`]+)` \| (.+?) \| `([^`]+)` \|", sec, flags=re.M)
    assert set(out) == set(SID), f"docs/stage-api.md lacks sections for {set(SID) - set(out)}"
    return out


def _range(expected):
    """``(kind, lo, hi)`` from an expected-value text (``an integer in [1, 100]``, ``a number >= 1e-06 [Hz]``)."""
    kind = "int" if re.match(r"(a list of )?(an )?integers?\b", expected) else \
        "float" if re.match(r"(a list of )?(a )?numbers?\b", expected) else None
    listed = expected.startswith("a list of")
    m = re.search(r" in \[([^,\]]+), ([^\]]+)\]", expected)
    lo, hi = (m[1], m[2]) if m else (None, None)
    m = re.search(r" >= (\S+)", expected)
    lo = m[1] if m else lo
    m = re.search(r" <= (\S+)", expected)
    hi = m[1] if m else hi
    conv = int if kind == "int" else float
    return kind, listed, None if lo is None else conv(float(lo)), None if hi is None else conv(float(hi))


def _toml(v):
    if isinstance(v, list):
        return "[" + ", ".join(_toml(e) for e in v) + "]"
    return repr(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else json.dumps(v)


def _with_param(sid, key, value):
    head = f"[stages.{sid}]\n"
    i = BASE.index(head) + len(head)
    if sid == "sindy":
        return BASE.replace('params = { library = ["a"], target = "y_b" }',
                            f'params = {{ library = ["a"], target = "y_b", {key} = {_toml(value)} }}')
    return BASE[:i] + f"params = {{ {key} = {_toml(value)} }}\n" + BASE[i:]


def _cases():
    """``(name, stage id, key, value, accepted)`` at and just beyond every documented finite bound."""
    cases = []
    for stage, rows in _documented().items():
        for key, expected, _ in rows:
            kind, listed, lo, hi = _range(expected)
            if kind is None:
                continue
            for bound, side in ((lo, -1), (hi, +1)):
                if bound is None:
                    continue
                beyond = bound + side if kind == "int" else bound + side * max(abs(bound), 1e-9) * 1e-3
                for value, ok in ((bound, True), (beyond, False)):
                    cases.append((f"c{len(cases)}", SID[stage], key, [value] if listed else value, ok))
    return cases


def _load_all(root, names):
    r = subprocess.run([sys.executable, "-c", LOADER, str(root), json.dumps(names)], capture_output=True, text=True,
                       timeout=300, cwd=root)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout)


@pytest.fixture
def gproject(tmp_path):
    root = tmp_path / "proj"
    (root / "pipelines").mkdir(parents=True)
    (root / "data").mkdir()
    (root / "data" / "r.csv").write_text("t,u_a,y_b\n0,1,0\n0.01,-1,0.5\n0.02,1,0.1\n")
    return root


def test_documented_ranges_are_enforced_at_their_bounds(gproject):
    cases = _cases()
    assert len(cases) >= 40  # every generic numeric parameter with a range: both sides of each finite bound
    assert ("identify", "max_order", 101, False) in [c[1:] for c in cases]  # the docs' [1, 100], read as meant
    for name, sid, key, value, _ in cases:
        (gproject / "pipelines" / f"{name}.toml").write_text(_with_param(sid, key, value))
    got = _load_all(gproject, [c[0] for c in cases])
    wrong = []
    for name, sid, key, value, ok in cases:
        res = got[name]
        if ok and "error" in res:
            wrong.append(f"{sid}.{key} = {value!r} is inside the documented range but refused: {res['error']}")
        elif ok and res["params"][sid][key] != value:
            wrong.append(f"{sid}.{key} = {value!r} loaded as {res['params'][sid][key]!r}")
        elif not ok and ("error" not in res or f"stages.{sid}.params.{key}:" not in res["error"]):
            wrong.append(f"{sid}.{key} = {value!r} is outside the documented range but {res}")
    assert not wrong, "\n".join(wrong)


def test_documented_defaults_are_injected_when_omitted(gproject):
    (gproject / "pipelines" / "base.toml").write_text(BASE)
    params = _load_all(gproject, ["base"])["base"]["params"]
    wrong = []
    n = 0
    for stage, rows in _documented().items():
        for key, _, default in rows:
            if default in ("optional", "required"):
                assert key not in params[SID[stage]] or key in ("library", "target"), (stage, key)
                continue
            n += 1
            want = json.loads(default)
            if params[SID[stage]].get(key, "<missing>") != want:
                wrong.append(f"{stage}.{key}: documented default {want!r}, loaded {params[SID[stage]].get(key)!r}")
    assert n >= 20 and not wrong, "\n".join(wrong)
