"""Faults: a damaged cache is detected, reported and recomputed; ENOSPC leaves no partial artefact; a worker killed
mid-sweep never leaves a silently missing instance."""

import errno
import os
import shutil
import signal
import threading
import time
from pathlib import Path

import pytest

from gustcli.errors import GustError
from gustcli.pipeline.cache import Cache
from gustcli.pipeline.campaign import load_campaign
from gustcli.pipeline.runner import run_campaign
from tests.conftest import REPO, run_cli


def _objects(cache_dir):
    """sha -> bytes of every object (report pages carry wall-clock provenance, so HTML is left out)."""
    return {p.name: p.read_bytes() for p in Path(cache_dir, "objects").rglob("*.*") if p.suffix != ".html"}


def _make_project(root):
    (root / "pipelines").mkdir(parents=True)
    (root / "data").mkdir()
    shutil.copy(REPO / "pipelines" / "demo.toml", root / "pipelines" / "demo.toml")
    return root


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The demo campaign run once through the CLI: (project, clean cache dir)."""
    base = tmp_path_factory.mktemp("faults")
    project = _make_project(base / "proj")
    cache = base / "clean"
    r = run_cli(project, "run", "--campaign", "demo", cache=cache)
    assert r.returncode == 0 and "ran 8 of 8" in r.stderr, r.stderr
    return project, cache


def _victim_object(cache, ext="parquet"):
    return min(Path(cache, "objects").rglob(f"*.{ext}"))


def _flip(p):
    b = bytearray(p.read_bytes())
    b[len(b) // 2] ^= 0xFF
    p.write_bytes(bytes(b))


def _truncate(p):
    with open(p, "r+b") as fh:
        fh.truncate(p.stat().st_size // 3)


def _garble_manifest(p):
    p.write_text(p.read_text()[:40])


@pytest.mark.parametrize("damage,target,needle", [
    ("flip", "object", "is missing or corrupt"),
    ("truncate", "object", "is missing or corrupt"),
    ("delete", "object", "is missing or corrupt"),
    ("truncate", "manifest", "is corrupt"),
    ("flip", "manifest", "is corrupt"),
], ids=lambda x: x if isinstance(x, str) and " " not in x else None)
def test_damaged_cache_entry_is_reported_and_recomputed(built, tmp_path, damage, target, needle):
    project, clean = built
    cache = tmp_path / "c"
    shutil.copytree(clean, cache)
    if target == "object":
        victim = _victim_object(cache)
    else:
        victim = min(Path(cache, "runs").glob("*.json"))
    {"flip": _flip, "truncate": _truncate, "delete": Path.unlink}[damage](victim) if target == "object" else \
        {"flip": _flip, "truncate": _garble_manifest}[damage](victim)
    r = run_cli(project, "run", "--campaign", "demo", cache=cache)
    assert r.returncode == 0, r.stderr
    warnings = [x for x in r.stderr.splitlines() if x.startswith("warning:")]
    assert len(warnings) >= 1 and needle in warnings[0] and "recomputing" in warnings[0], r.stderr
    assert "ran 1 of 8" in r.stderr, r.stderr  # only the damaged instance; consumers see identical bytes
    assert _objects(cache) == _objects(clean)  # repaired, bit-identical
    assert not list(cache.rglob("*.tmp"))
    r2 = run_cli(project, "run", "--campaign", "demo", cache=cache)
    assert r2.returncode == 0 and "nothing to run" in r2.stderr and "warning" not in r2.stderr, r2.stderr


def test_deleted_manifest_is_recomputed(built, tmp_path):
    project, clean = built
    cache = tmp_path / "c"
    shutil.copytree(clean, cache)
    min(Path(cache, "runs").glob("*.json")).unlink()
    st = run_cli(project, "status", "--campaign", "demo", cache=cache)
    assert "cache entry missing or corrupt" in st.stdout, st.stdout
    r = run_cli(project, "run", "--campaign", "demo", cache=cache)
    assert r.returncode == 0 and "ran 1 of 8" in r.stderr, r.stderr
    assert len(list(Path(cache, "runs").glob("*.json"))) == 8
    assert _objects(cache) == _objects(clean)


def test_deleted_manifest_is_warned_about(built, tmp_path):
    project, clean = built
    cache = tmp_path / "c"
    shutil.copytree(clean, cache)
    min(Path(cache, "runs").glob("*.json")).unlink()
    r = run_cli(project, "run", "--campaign", "demo", cache=cache)
    assert r.returncode == 0 and "warning:" in r.stderr, r.stderr


# --- ENOSPC during a write -------------------------------------------------------------------------------------
def _enospc():
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


class _HalfWriter:
    """A file object that writes half of what it is given, then fails like a full disk."""

    def __init__(self, fh):
        self.fh = fh

    def write(self, data):
        self.fh.write(data[: len(data) // 2])
        self.fh.flush()
        raise _enospc()

    def __getattr__(self, name):
        return getattr(self.fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.fh.close()


@pytest.mark.parametrize("where", ["write", "fsync", "replace"])
def test_enospc_gives_clear_error_and_no_partial_artefact(built, tmp_path, monkeypatch, where):
    from gustcli import artefacts

    project, clean = built
    cache_dir = tmp_path / "c"
    camp = load_campaign(project, "demo")
    calls = {"n": 0}

    def failing_after(n, real):
        def f(*a, **k):
            calls["n"] += 1
            if calls["n"] > n:
                raise _enospc()
            return real(*a, **k)
        return f

    # let the first three writes through (source objects), then the disk is full
    if where == "write":
        real_fdopen = os.fdopen

        def fdopen(fd, *a, **k):
            calls["n"] += 1
            fh = real_fdopen(fd, *a, **k)
            return _HalfWriter(fh) if calls["n"] > 3 else fh
        monkeypatch.setattr(artefacts.os, "fdopen", fdopen)
    elif where == "fsync":
        monkeypatch.setattr(artefacts.os, "fsync", failing_after(3, os.fsync))
    else:
        monkeypatch.setattr(artefacts.os, "replace", failing_after(3, os.replace))
    with pytest.raises(GustError) as ei:
        run_campaign(camp, Cache(cache_dir))
    monkeypatch.undo()
    msg = str(ei.value)
    assert "No space left on device" in msg and "nothing was written" in msg and str(cache_dir) in msg
    assert "\n" not in msg
    assert not list(cache_dir.rglob("*.tmp")) and not list(cache_dir.rglob(".*.tmp"))
    # every object present is complete (hashes to its name) and every manifest lists complete objects
    cache = Cache(cache_dir)
    for p in Path(cache_dir, "objects").rglob("*.*"):
        assert cache.object_ok(p.stem, p.suffix.lstrip(".")), p
    for m in Path(cache_dir, "runs").glob("*.json"):
        assert cache.load_manifest(m.stem) is not None
    assert not cache.warnings
    # with space again, the run completes and matches a clean build
    res = run_campaign(load_campaign(project, "demo"), Cache(cache_dir))
    assert len(res.ran) + len(res.reused) == 8
    assert _objects(cache_dir) == _objects(clean)


def test_enospc_through_the_cli_is_one_line_exit_1(built, tmp_path, monkeypatch, capfd):
    from gustcli import artefacts
    from gustcli.cli import main

    project, _ = built
    monkeypatch.setattr(artefacts.os, "replace", lambda *a: (_ for _ in ()).throw(_enospc()))
    monkeypatch.chdir(project)
    code = main(["--project", str(project), "--cache-dir", str(tmp_path / "c"), "run", "--campaign", "demo"])
    err = capfd.readouterr().err
    lines = [x for x in err.splitlines() if x.strip()]
    assert code == 1 and len(lines) == 1 and "Traceback" not in err, err
    assert "No space left on device" in lines[0] and "nothing was written" in lines[0]
    assert not list(Path(tmp_path, "c").rglob("*.tmp")) and not list(Path(tmp_path, "c", "runs").glob("*.json"))


# --- a Dask worker killed mid-sweep ----------------------------------------------------------------------------
def test_dask_worker_killed_mid_sweep(tmp_path):
    pytest.importorskip("distributed", reason="dask extra not installed")
    from gustcli.pipeline.executors import DaskExecutor

    project = _make_project(tmp_path / "proj")
    toml = project / "pipelines" / "demo.toml"
    toml.write_text(toml.read_text().replace(
        "[stages.evaluate]", '[stages.slow]\nuses = "toy.sleep"\nparams = { sleep_s = 2.0 }\n'
                             'inputs = { signal = "source.signal" }\n'
                             'foreach = [ { freq_hz = 0.5 }, { freq_hz = 1.0 } ]\n\n[stages.evaluate]'))
    camp = load_campaign(project, "demo", reduced=True)
    cache_dir = tmp_path / "c"
    ex = DaskExecutor(2)
    pids = ex.client.run(os.getpid)  # worker address -> pid
    box = {}

    def work():
        try:
            box["result"] = run_campaign(camp, Cache(cache_dir), executor=ex)
        except BaseException as exc:  # noqa: BLE001 — inspected below
            box["error"] = exc

    th = threading.Thread(target=work, daemon=True)
    th.start()
    deadline = time.time() + 60
    killed = None
    while time.time() < deadline and th.is_alive():
        locks = {p.stem for p in cache_dir.glob("locks/*.lock")}
        done = {p.stem for p in cache_dir.glob("runs/*.json")}
        if len(done) >= 3 and locks - done:  # sources done, a slow instance is computing
            time.sleep(0.5)
            killed = next(iter(pids.values()))
            os.kill(killed, signal.SIGKILL)
            break
        time.sleep(0.05)
    th.join(timeout=120)
    assert not th.is_alive(), "the run hung after a worker was killed"
    assert killed is not None, "never saw a slow instance running"
    if "error" in box:  # allowed: a clear GustError, never a silent gap
        assert isinstance(box["error"], GustError), repr(box["error"])
        return
    res = box["result"]
    assert len(res.manifests) == len(res.instances) == 10
    assert {i.id for i in res.instances} == set(res.manifests)
    # the rerun reuses everything: every instance's manifest and objects are intact
    again = run_campaign(camp, Cache(cache_dir))
    assert not again.ran and not again.warnings
    assert not list(cache_dir.rglob("*.tmp"))
