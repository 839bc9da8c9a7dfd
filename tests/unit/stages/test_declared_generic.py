"""The generic stages' declarations against docs/stage-api.md, and the immutability of stage records.

The declarations are module-level data.  These tests execute ``registry.py`` / ``base.py`` afresh from their
source files (a private module object, as a new ``gustcli`` process would read them) rather than reuse the copy
imported when the test session started, so what they check is the file as it is now, and coverage-based test
selection (benchmarks/mutation.py) sees these lines run by these tests.  The end-to-end versions, through
``load_campaign`` in a real process, are in tests/func/test_generic_param_rules.py.
"""

import dataclasses
import importlib.util
import json
from pathlib import Path

import pytest

from gustcli.stages import base as _base
from gustcli.stages import registry as _registry
from gustcli.stages.params import check_params, with_defaults
from tests.func.test_generic_param_rules import SID, _cases, _documented


def _fresh(module):
    """A new module object executed from ``module``'s source file (sys.modules untouched)."""
    name = module.__name__ + "_fresh"
    spec = importlib.util.spec_from_file_location(name, module.__file__)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _by_param():
    out = {}
    for _, sid, key, value, ok in _cases():
        stage = next(st for st, i in SID.items() if i == sid)
        out.setdefault((stage, key), []).append((value, ok))
    return out


BY_PARAM = _by_param()


@pytest.mark.parametrize("stage,key", sorted(BY_PARAM), ids=[f"{s}.{k}" for s, k in sorted(BY_PARAM)])
def test_declared_range_is_the_documented_one(stage, key):
    """At a documented finite bound the value is valid; one step beyond it is refused (what the loader checks)."""
    spec = _fresh(_registry).GENERIC_STAGES[stage]
    for value, ok in BY_PARAM[(stage, key)]:
        refused = any(k == key for k, _ in check_params(spec.params, {key: value}))
        assert refused != ok, f"{stage}.{key} = {value!r}: {'refused' if refused else 'accepted'}"


@pytest.mark.parametrize("stage", sorted(SID))
def test_declared_defaults_are_the_documented_ones(stage):
    """Every documented default value is the one the loader fills in for an omitted parameter."""
    spec = _fresh(_registry).GENERIC_STAGES[stage]
    want = {k: json.loads(d) for k, _, d in _documented()[stage] if d not in ("optional", "required")}
    assert with_defaults(spec.params, {}) == want


def test_stage_records_are_immutable_values():
    """What a stage receives -- its declaration, data files, gathered inputs -- cannot be altered by the stage:
    reassigning a field raises; declarations and data files are hashable values."""
    b = _fresh(_base)
    spec = b.StageSpec("gustcli.stages.measured", "load", ("data",), doc="d")
    df = b.DataFile(Path("data/r.csv"), "ab" * 32)
    g = b.Gathered({"f": 1.0}, "source[f=1.0]", None)
    for obj, field in ((spec, "params"), (df, "sha256"), (g, "artefact")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, field, None)
    assert {df, b.DataFile(Path("data/r.csv"), "ab" * 32)} == {df}  # equal data files are one set member
    assert hash(spec) == hash(dataclasses.replace(spec))            # a declaration is a value
