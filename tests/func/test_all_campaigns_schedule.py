"""``report --all`` as one graph: every campaign's instances on one executor (issue 16, item 3).

The cross-campaign schedule must change nothing but the order: the same cache keys, the same artefact bytes
and the same pages (provenance cells masked) as each campaign built alone and serially; a failure in one
campaign is exit 2 naming it, and nothing is published; Ctrl-C stops the pool's workers at once.
"""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gustcli.pipeline.cache import Cache
from gustcli.pipeline.campaign import load_campaign
from gustcli.pipeline.executors import ProcessExecutor, make_executor
from gustcli.pipeline.runner import _Job, _priorities, run_campaign, run_campaigns
from tests.conftest import REPO, run_cli
from tests.func.test_pages_across_executors import _STAGE_CELLS, _SVG, _TIMESTAMP

NAMES = ("demo", "prbs")


def _project(root):
    """demo and prbs side by side (prbs reads data/prbs.csv)."""
    (root / "pipelines").mkdir(parents=True)
    (root / "data").mkdir()
    for n in NAMES:
        shutil.copy(REPO / "pipelines" / f"{n}.toml", root / "pipelines")
    shutil.copy(REPO / "data" / "prbs.csv", root / "data")
    return root


def _objects(cache_dir):
    return {p.name: p.read_bytes() for p in Path(cache_dir, "objects").rglob("*.*") if p.suffix != ".html"}


def _masked_page(cache, res):
    o = res.manifests[res.instances[-1].id]["outputs"]["html"]
    page = cache.object_path(o["sha256"], o["ext"]).read_text(encoding="utf-8")
    return _SVG.findall(page), _TIMESTAMP.sub("(time)", _STAGE_CELLS.sub("<td>(run)</td>", page))


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    return _project(tmp_path_factory.mktemp("all") / "proj")


def test_one_graph_on_a_pool_gives_the_per_campaign_serial_keys_bytes_and_pages(project, tmp_path):
    camps = [load_campaign(project, n, reduced=True) for n in NAMES]
    alone = [run_campaign(c, Cache(tmp_path / "alone")) for c in camps]  # one after another, serial
    events = []
    ex = make_executor("process", 2)
    together = run_campaigns([(c, Cache(tmp_path / "together")) for c in camps], executor=ex,
                             progress=lambda done, total, label, state: events.append((label, state)))
    assert ex.pool_starts == 1  # one pool for both campaigns
    assert _objects(tmp_path / "alone") == _objects(tmp_path / "together")
    for c, a, t in zip(camps, alone, together):
        assert len(t.ran) == len(t.instances) == len(a.instances), c.name
        assert {i: m["key"] for i, m in a.manifests.items()} == {i: m["key"] for i, m in t.manifests.items()}
        def outs(r):  # a page's bytes carry its build's provenance: compared masked below
            return {i: {n: o for n, o in m["outputs"].items() if o["ext"] != "html"} for i, m in r.manifests.items()}

        assert outs(a) == outs(t)
        svg_a, page_a = _masked_page(Cache(tmp_path / "alone"), a)
        svg_t, page_t = _masked_page(Cache(tmp_path / "together"), t)
        assert svg_a == svg_t and page_a == page_t, c.name
    # progress names the campaign, and the campaigns overlapped: a demo instance started before prbs ended
    labels = [lab for lab, _ in events]
    assert all(lab.split(": ", 1)[0] in NAMES for lab in labels)
    last_prbs = max(k for k, (lab, st) in enumerate(events) if lab.startswith("prbs: ") and st == "ran")
    first_demo = min(k for k, (lab, st) in enumerate(events) if lab.startswith("demo: ") and st == "running")
    assert first_demo < last_prbs, events


def test_parallel_priority_is_the_longest_remaining_path_of_recorded_wall_times(project, tmp_path):
    camps = [load_campaign(project, n, reduced=True) for n in NAMES]
    caches = [Cache(tmp_path / "c"), Cache(tmp_path / "c")]
    cold = [_Job(k, c, ch, None) for k, (c, ch) in enumerate(zip(camps, caches))]
    prio = _priorities(cold, parallel=True)
    # cold cache: unit costs, so the remaining path is the chain length (prbs: 7 stages in a row; demo: 4)
    assert prio[(1, "load")][0] == -7.0 and prio[(0, "source[freq_hz=0.5]")][0] == -4.0
    assert prio[(1, "load")] < prio[(0, "source[freq_hz=0.5]")]
    assert _priorities(cold, parallel=False)[(0, "report")] < _priorities(cold, parallel=False)[(1, "load")]
    res = run_campaign(camps[1], caches[1])
    warm = [_Job(1, camps[1], Cache(tmp_path / "c"), None)]
    # prbs is one chain: the first instance's remaining path is the sum of every recorded wall time
    chain = sum(m["wall_s"] for m in res.manifests.values())
    assert _priorities(warm, parallel=True)[(1, "load")][0] == pytest.approx(-chain, rel=1e-12)


def test_a_chain_campaign_runs_in_process_and_never_starts_the_pool(project, tmp_path):
    ex = ProcessExecutor(2)
    res = run_campaign(load_campaign(project, "prbs", reduced=True), Cache(tmp_path / "c"), executor=ex)
    assert len(res.ran) == 7 and ex.pool_starts == 0
    ex = ProcessExecutor(2)  # demo fans out over three sources: the pool starts once
    res = run_campaign(load_campaign(project, "demo", reduced=True), Cache(tmp_path / "c"), executor=ex)
    assert len(res.ran) == 8 and ex.pool_starts == 1


def test_a_bad_data_file_in_one_campaign_is_exit_2_naming_it_and_nothing_is_published(tmp_path):
    proj = _project(tmp_path / "proj")
    (proj / "data" / "prbs.csv").write_text("t,u_a,y_b\n0,1,2\n0.1,x,3\n")
    out = tmp_path / "out"
    r = run_cli(proj, "report", "--all", "-j", "2", "--reduced", "--out", str(out), cache=tmp_path / "c")
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("error")]
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and "campaign prbs: " in lines[0] and "prbs.csv" in lines[0], r.stderr
    assert not out.exists() or not list(out.rglob("*.html")), list(out.rglob("*"))


def _children(pid):
    try:
        return [int(p) for p in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _pool_workers(pid):
    """The process-pool workers of ``pid``: its spawned children, or the children of its forkserver (not
    multiprocessing's resource tracker, which leaves on its own once its parent has gone)."""
    found = []
    for k in _children(pid):
        try:
            cmd = Path(f"/proc/{k}/cmdline").read_bytes()
        except OSError:
            continue
        if b"spawn_main" in cmd:
            found.append(k)
        elif b"forkserver" in cmd:
            found += _children(k)
    return found


def test_ctrl_c_stops_report_all_on_a_pool_within_a_second(tmp_path):
    proj = _project(tmp_path / "proj")
    toml = proj / "pipelines" / "demo.toml"
    toml.write_text(toml.read_text().replace(
        "[stages.evaluate]", '[stages.slow]\nuses = "toy.sleep"\nparams = { sleep_s = 60.0 }\n'
                             'inputs = { signal = "source.signal" }\n'
                             'foreach = [ { freq_hz = 0.5 }, { freq_hz = 1.0 } ]\n\n[stages.evaluate]'))
    cache, out = tmp_path / "c", tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "gustcli.cli", "--project", str(proj), "--cache-dir", str(cache),
                             "report", "--all", "--reduced", "-j", "2", "--out", str(out)], cwd=proj,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 300
    # both slow instances computing in the pool: every other instance of both campaigns is done
    while time.time() < deadline and len(list(cache.glob("runs/*.json"))) < 15 and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(1.0)
    workers = _pool_workers(proc.pid)
    assert proc.poll() is None and workers, "the run ended before the slow instances"
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    took = time.monotonic() - t0
    assert proc.returncode == 130 and "interrupted" in err, err
    assert "Traceback" not in err, err  # no worker printed a KeyboardInterrupt of its own
    assert took < 1.0, f"Ctrl-C took {took:.2f} s"
    for pid in workers:  # the workers are gone (not left computing the slow instances)
        assert not Path(f"/proc/{pid}").exists() or "zombie" in Path(f"/proc/{pid}/status").read_text()
    assert not out.exists() or not list(out.rglob("*.html"))
    c = Cache(cache)
    for m in Path(cache, "runs").glob("*.json"):
        assert c.load_manifest(m.stem) is not None
    assert os.path.isdir(cache)
