"""SIGKILL a run inside each stage instance, rerun, and compare with an undisturbed run (issue 8).

The test picks the moment: it waits until k manifests exist (so instance k+1 is computing or
writing) and kills the whole process group.  The rerun must finish and leave exactly the same
artefact bytes as a clean run.  demo runs in CI; the real saccon campaign is slow-marked.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import REPO, run_cli


def _objects(cache):
    return {p.name for p in Path(cache, "objects").rglob("*.*") if p.suffix != ".html"}


def _kill_after(project, campaign, cache, k, extra=()):
    proc = subprocess.Popen([sys.executable, "-m", "gustcli.cli", "--project", str(project), "--cache-dir",
                             str(cache), "run", "--campaign", campaign, *extra], cwd=project,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if len(list(Path(cache).glob("runs/*.json"))) >= k:
            break
        time.sleep(0.01)
    killed = proc.poll() is None
    if killed:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    return killed


def _check(project, campaign, tmp_path, n_instances, extra=()):
    clean = tmp_path / "clean"
    assert run_cli(project, "run", "--campaign", campaign, *extra, cache=clean).returncode == 0
    want = _objects(clean)
    kills = 0
    for k in range(n_instances):
        cache = tmp_path / f"killed{k}"
        kills += _kill_after(project, campaign, cache, k, extra)
        r = run_cli(project, "run", "--campaign", campaign, *extra, cache=cache)
        assert r.returncode == 0, r.stderr
        assert _objects(cache) == want, f"artefacts differ after a kill at instance {k + 1}"
        assert not list(Path(cache).rglob("*.tmp")), "a temporary file was left behind"
    assert kills >= n_instances // 2  # most kills really landed inside a running instance


def test_kill_inside_each_demo_instance(project, tmp_path):
    _check(project, "demo", tmp_path, 8)


@pytest.mark.slow
def test_kill_inside_each_saccon_instance(tmp_path):
    _check(REPO, "saccon", tmp_path, 10, ("--reduced",))
