"""Where the CPU of a cold ``-j N`` build goes: per process, its start-up and imports, each instance, and the
per-process memos that every worker recomputes.

Runs one campaign cold (a fresh cache under ``--cache-dir``) through :func:`gustcli.pipeline.runner.run_campaigns`
on the local process pool (``-j N``, or the serial executor with ``-j 1``), with every instance wrapped so that the
process that runs it writes one JSON line: pid, CPU [s] of the process before its first instance (interpreter,
unpickling), the CPU of importing the numerical stack (numpy, scipy, control, numba, matplotlib: done once, ahead
of the first instance, so the instance times exclude it), the instance's CPU, and the misses (count, CPU) of the
memos of :mod:`gustcli.campaigns.tdt2025` and :mod:`gustcli.synth.lqg_multiobjective` during the instance.

    python benchmarks/probe_workers.py --cache-dir /tmp/X --campaign tdt2025 -j 2 [--context forkserver]

Prints a table per process and the totals; ``--json`` the raw lines.  Numbers are CPU seconds (load-independent
to first order); the memo CPU is inclusive (the rig's memo nests: a discrete plant builds its modal forcing).
"""

import argparse
import json
import os
import resource
import shutil
import sys
import time
from collections import defaultdict
from pathlib import Path

from gustcli.pipeline.executors import execute_instance  # the original: the probe replaces the module's name

HEAVY = ("numpy", "scipy.linalg", "scipy.signal", "control", "numba", "matplotlib", "matplotlib.pyplot")
_STATE = {}


def _pt():
    return time.process_time()


def _wrap_memos(stats):
    """Count (and time) every miss of the tdt2025 per-process memos; ``stats[name] = [misses, cpu_s]``."""
    from gustcli.campaigns.tdt2025 import loop, rig, stages
    from gustcli.synth import lqg_multiobjective as lqg

    def timed(name, compute):
        def run():
            t = _pt()
            try:
                return compute()
            finally:
                s = stats[name]
                s[0] += 1
                s[1] += _pt() - t
        return run

    orig_memo = rig._memo

    def memo(key, compute):
        return orig_memo(key, timed(f"rig.{key[0]}", compute))

    rig._memo = memo
    for mod, fname, label in ((stages, "_scan_memo", "scan"), (stages, "_ext_memo", "ext")):
        orig = getattr(mod, fname)
        if fname == "_ext_memo":
            def wrapped(params, record, compute, orig=orig, label=label):
                return orig(params, record, timed(label, compute))
        else:
            def wrapped(key, compute, orig=orig, label=label):
                return orig(key, timed(label, compute))
        setattr(mod, fname, wrapped)
    for mod, fname, label in ((loop, "_open_loop_record", "open_loop"), (lqg, "_nasa_design_model", "design")):
        orig = getattr(mod, fname)

        def wrapped(*a, orig=orig, label=label, **k):
            return timed(label, lambda: orig(*a, **k))()
        setattr(mod, fname, wrapped)


def _first_call(out_dir):
    _STATE["boot_cpu"] = _pt()
    _STATE["out"] = Path(out_dir)
    t = _pt()
    imports = {}
    for m in HEAVY:
        t1 = _pt()
        __import__(m)
        imports[m] = round(_pt() - t1, 3)
    _STATE["import_cpu"] = _pt() - t
    _STATE["imports"] = imports
    _STATE["stats"] = defaultdict(lambda: [0, 0.0])
    _wrap_memos(_STATE["stats"])


def probe_execute(task, out_dir):
    """:func:`gustcli.pipeline.executors.execute_instance` of ``task``, with one JSON line of where its CPU went."""
    first = "out" not in _STATE
    if first:
        _first_call(out_dir)
    before = {k: tuple(v) for k, v in _STATE["stats"].items()}
    t, w = _pt(), time.perf_counter()
    man = execute_instance(task)
    cpu, wall = _pt() - t, time.perf_counter() - w
    memos = {k: [v[0] - before.get(k, (0, 0.0))[0], round(v[1] - before.get(k, (0, 0.0))[1], 4)]
             for k, v in _STATE["stats"].items() if v[0] != before.get(k, (0, 0.0))[0]}
    line = {"pid": os.getpid(), "instance": task["instance_id"], "uses": task["uses"], "cpu": round(cpu, 4),
            "wall": round(wall, 4), "memos": memos, "t_end": time.time()}
    if first:
        line.update(boot_cpu=round(_STATE["boot_cpu"], 3), import_cpu=round(_STATE["import_cpu"], 3),
                    imports=_STATE["imports"])
    with open(_STATE["out"] / f"{os.getpid()}.jsonl", "a") as f:
        f.write(json.dumps(line) + "\n")
    return man


def _executor(jobs, context, out_dir):
    import functools

    from gustcli.pipeline import executors as ex

    probe = functools.partial(probe_execute, out_dir=str(out_dir))
    ex.execute_instance = probe  # the in-process paths (serial, lone inline instance) look it up here
    if jobs == 1:
        return ex.SerialExecutor()
    e = ex.ProcessExecutor(jobs, context=context) if context else ex.ProcessExecutor(jobs)
    return e  # its submit sends the module's execute_instance, i.e. the probe


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache-dir", required=True, type=Path)
    ap.add_argument("--campaign", default="tdt2025")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--context", default=None, help="multiprocessing start method of the pool (default: gustcli's)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)

    from gustcli.cli import _pin_blas_threads, _reuse_freed_memory

    _pin_blas_threads()  # as the CLI does, before numpy loads: one BLAS thread per process, inherited
    _reuse_freed_memory()
    from gustcli.pipeline.cache import Cache
    from gustcli.pipeline.campaign import find_project_root, load_campaign
    from gustcli.pipeline.runner import run_campaigns

    shutil.rmtree(a.cache_dir, ignore_errors=True)
    out_dir = a.cache_dir.with_name(a.cache_dir.name + "-probe")
    shutil.rmtree(out_dir, ignore_errors=True)
    out_dir.mkdir(parents=True)
    t0, c0 = time.perf_counter(), _pt()
    campaign = load_campaign(find_project_root(), a.campaign)
    run_campaigns([(campaign, Cache(a.cache_dir))], executor=_executor(a.jobs, a.context, out_dir))
    wall, main_cpu = time.perf_counter() - t0, _pt() - c0
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    lines = [json.loads(s) for p in sorted(out_dir.glob("*.jsonl")) for s in p.read_text().splitlines()]
    if a.json:
        print(json.dumps(lines))
        return
    by_pid = defaultdict(list)
    for ln in lines:
        by_pid[ln["pid"]].append(ln)
    memo_tot = defaultdict(lambda: [0, 0.0])
    print(f"{a.campaign} -j {a.jobs} ({a.context or 'default'}): wall {wall:.1f} s, main process CPU {main_cpu:.2f} s "
          f"(whole run), children CPU {ch.ru_utime + ch.ru_stime:.2f} s; load {os.getloadavg()[0]:.1f}")
    for pid, ls in by_pid.items():
        first = next(ln for ln in ls if "boot_cpu" in ln)
        inst_cpu = sum(ln["cpu"] for ln in ls)
        mem = defaultdict(lambda: [0, 0.0])
        for ln in ls:
            for k, (n, c) in ln["memos"].items():
                mem[k][0] += n
                mem[k][1] += c
                memo_tot[k][0] += n
                memo_tot[k][1] += c
        who = "main" if pid == os.getpid() else "worker"
        print(f"  pid {pid} ({who}): {len(ls)} instances, boot CPU {first['boot_cpu']:.2f} s, heavy imports "
              f"{first['import_cpu']:.2f} s {first['imports']}, instances CPU {inst_cpu:.2f} s")
        print("    memo misses: " + ", ".join(f"{k} {n}x {c:.2f}s" for k, (n, c) in sorted(mem.items())))
    print("  all memo misses: " + ", ".join(f"{k} {n}x {c:.2f}s" for k, (n, c) in sorted(memo_tot.items())))
    per_stage = defaultdict(lambda: [0, 0.0])
    for ln in lines:
        per_stage[ln["uses"]][0] += 1
        per_stage[ln["uses"]][1] += ln["cpu"]
    print("  per stage CPU: " + ", ".join(f"{k} {n}x {c:.2f}s" for k, (n, c) in sorted(per_stage.items())))


if __name__ == "__main__":
    sys.exit(main())
