"""The Dask worker side (:func:`compute_remote`) without a cluster: same bytes as a local run, from shipped bytes
only; refusals of other code and damaged bytes."""

import re
import shutil
from pathlib import Path

import pytest

from gustcli.errors import GustError, InputError
from gustcli.pipeline.cache import Cache
from gustcli.pipeline.campaign import load_campaign
from gustcli.pipeline.executors import SerialExecutor, compute_remote
from gustcli.pipeline.runner import run_campaign
from tests.conftest import REPO


_CLOCK = re.compile(rb"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\+00:00")


class _Recorder(SerialExecutor):
    """The serial executor, keeping every task it ran."""

    def __init__(self):
        super().__init__()
        self.tasks = []

    def submit(self, task):
        self.tasks.append(task)
        return super().submit(task)


def _shipped(cache, task):
    """What the Dask client sends: the bytes of every object and data file the task reads."""
    objects, data = {}, {}
    for name, spec in task["inputs"].items():
        if spec["kind"] == "data":
            data[name] = Path(spec["path"]).read_bytes()
        for it in [spec] if spec["kind"] == "one" else spec.get("items", []):
            objects[f"{it['sha256']}.{it['ext']}"] = cache.object_path(it["sha256"], it["ext"]).read_bytes()
    return {"objects": objects, "data": data}


@pytest.fixture
def recorded(tmp_path):
    root = tmp_path / "proj"
    (root / "pipelines").mkdir(parents=True)
    (root / "data").mkdir()
    shutil.copy(REPO / "pipelines" / "demo.toml", root / "pipelines")
    (root / "data" / "sig.csv").write_text("t,x\n0,1\n0.1,2\n0.2,3\n")
    (root / "pipelines" / "table.toml").write_text(
        '[campaign]\nname = "table"\ntitle = "t"\n\n[stages.load]\nuses = "toy.load"\nparams = { gain = 2.0 }\n'
        'inputs = { table = "data:sig.csv" }\n')
    cache, rec = Cache(tmp_path / "cache"), _Recorder()
    res = run_campaign(load_campaign(root, "demo"), cache, executor=rec)
    res2 = run_campaign(load_campaign(root, "table"), cache, executor=rec)
    return cache, rec.tasks, {**res.manifests, **res2.manifests}


def test_remote_compute_gives_the_local_bytes_from_shipped_bytes_alone(recorded, tmp_path):
    cache, tasks, manifests = recorded
    assert len(tasks) == 9
    for task in tasks:
        remote = {k: v for k, v in task.items() if k != "cache_dir"}
        out = compute_remote(remote, _shipped(cache, task))
        local = manifests[task["instance_id"]]
        assert out["manifest"]["outputs"].keys() == local["outputs"].keys()
        for name, o in local["outputs"].items():
            mine, theirs = out["objects"][name], cache.object_path(o["sha256"], o["ext"]).read_bytes()
            if o["ext"] == "html":  # a report page states when it was built
                mine, theirs = _CLOCK.sub(b"", mine), _CLOCK.sub(b"", theirs)
            else:
                assert out["manifest"]["outputs"][name] == o, (task["instance_id"], name)
            assert mine == theirs, (task["instance_id"], name)
        assert "seal" not in out["manifest"]  # the client seals what it writes


def test_remote_compute_refuses_other_stage_code(recorded):
    _, tasks, _ = recorded
    task = dict(tasks[0], code="0" * 64)
    with pytest.raises(InputError, match=r"runs other code for stage toy\.source .*expected the same gustcli"):
        compute_remote(task, {"objects": {}, "data": {}})


def test_remote_compute_refuses_damaged_bytes(recorded):
    cache, tasks, _ = recorded
    load = next(t for t in tasks if t["uses"] == "toy.load")
    shipped = _shipped(cache, load)
    shipped["data"]["table"] = shipped["data"]["table"] + b"0.3,4\n"
    with pytest.raises(GustError, match=r"data file sig\.csv arrived damaged"):
        compute_remote(load, shipped)
    filt = next(t for t in tasks if t["uses"] == "toy.filter")
    shipped = _shipped(cache, filt)
    name = next(iter(shipped["objects"]))
    shipped["objects"][name] = shipped["objects"][name][:-1]
    with pytest.raises(GustError, match=r"cache object .* arrived damaged"):
        compute_remote(filt, shipped)
