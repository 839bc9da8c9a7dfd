"""Makespan of ``report --all -j N`` under two schedules, replayed from the wall times a built cache recorded.

Reads every instance's wall time from the manifests of a cache that holds a full build (``--cache-dir``), then
replays list scheduling on ``-j`` ideal workers (no start-up, no contention):

* ``per campaign``: the schedule before issue 16's cross-campaign graph — campaigns one after another, each
  handing every ready instance to a first-come-first-served pool in declaration order;
* ``one graph``: :func:`gustcli.pipeline.runner.run_campaigns` — every campaign's instances together, at most
  ``-j`` in flight, longest remaining path first (:func:`gustcli.pipeline.runner._priorities`).

It prints the serial sum, both makespans, the critical path (a lower bound) and sum/j (the other bound), so
the scheduling gain is seen apart from the machine's load.

    python benchmarks/sim_all_schedule.py --cache-dir C [--jobs 2] [--reduced] [--campaign NAME ...]

``--campaign NAME`` (repeatable) replays only those campaigns, e.g. a cache holding one crosswind build; the
line ``ideal speed-up`` is the serial sum over the one-graph makespan (T1/T2 on ideal workers).
"""

import argparse
import heapq
import json
from pathlib import Path

from gustcli.pipeline.cache import Cache
from gustcli.pipeline.campaign import find_project_root, list_campaigns, load_campaign
from gustcli.pipeline.runner import _Job, _previous_cost, _priorities


def _jobs(root, cache_dir, reduced, only=None):
    names = [n for n, _, _ in list_campaigns(root)]
    if only:
        unknown = sorted(set(only) - set(names))
        if unknown:
            raise SystemExit(f"unknown campaign(s) {', '.join(unknown)}; expected one of {', '.join(names)}")
        names = [n for n in names if n in only]
    names = [n for n in names if n != "demo"] + (["demo"] if "demo" in names else [])  # as report --all
    jobs = [_Job(k, load_campaign(root, n, reduced=reduced), Cache(cache_dir), None) for k, n in enumerate(names)]
    cost = {}
    for j in jobs:
        names_ = j.cache.record_names(j.campaign.name)
        for inst in j.instances:
            c = _previous_cost(j, inst, names_)
            if c is None:
                raise SystemExit(f"{j.campaign.name}: {inst.id} has no recorded wall time in {cache_dir}")
            cost[(j.k, inst.id)] = c
    return jobs, cost


def _replay(jobs, cost, workers, prio, limit):
    """List scheduling: ``prio`` orders the ready queue; ``limit`` caps instances handed out (None: all ready
    ones go to a FIFO queue at once, as a process pool takes them).  Returns the makespan [s]."""
    unmet = {(j.k, i.id): len(set(i.upstream)) for j in jobs for i in j.instances}
    deps = {(j.k, i.id): [(j.k, d) for d in j.dependents[i.id]] for j in jobs for i in j.instances}
    ready = [(prio[n], n) for n in unmet if unmet[n] == 0]
    heapq.heapify(ready)
    fifo, running, t, free = [], [], 0.0, workers
    while ready or fifo or running:
        while ready and (limit is None or len(running) + len(fifo) < limit):
            fifo.append(heapq.heappop(ready)[1])
        while fifo and free:
            n = fifo.pop(0)
            heapq.heappush(running, (t + cost[n], n))
            free -= 1
        t, n = heapq.heappop(running)
        free += 1
        for d in deps[n]:
            unmet[d] -= 1
            if unmet[d] == 0:
                heapq.heappush(ready, (prio[d], d))
    return t


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache-dir", required=True, type=Path)
    ap.add_argument("--jobs", "-j", type=int, default=2)
    ap.add_argument("--reduced", action="store_true")
    ap.add_argument("--campaign", action="append", metavar="NAME", help="replay only this campaign (repeatable)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    jobs, cost = _jobs(find_project_root(), a.cache_dir, a.reduced, a.campaign)
    serial_prio = _priorities(jobs, parallel=False)
    per_campaign = sum(_replay([j], cost, a.jobs, serial_prio, None) for j in jobs)
    # the one-graph priority from the same recorded costs (a warm cache's records), and from unit costs (cold)
    recorded = _priorities_with(jobs, cost)
    one_graph = _replay(jobs, cost, a.jobs, recorded, a.jobs)
    one_graph_cold = _replay(jobs, cost, a.jobs, _unit_priorities(jobs), a.jobs)
    critical = max(-p[0] for p in recorded.values())
    total = sum(cost.values())
    rows = {"serial_sum_s": total, "per_campaign_s": per_campaign, "one_graph_recorded_costs_s": one_graph,
            "one_graph_unit_costs_s": one_graph_cold, "critical_path_s": critical,
            "sum_over_jobs_s": total / a.jobs, "jobs": a.jobs}
    if a.json:
        print(json.dumps(rows))
        return
    for k, v in rows.items():
        print(f"{k:<28} {v:10.1f}" if isinstance(v, float) else f"{k:<28} {v}")
    print(f"one graph (recorded costs) vs per campaign: {per_campaign / one_graph:.3f}x; "
          f"unit costs: {per_campaign / one_graph_cold:.3f}x")
    print(f"ideal speed-up serial sum / one graph: {total / one_graph:.3f}x (bound by the critical path: "
          f"{total / max(critical, total / a.jobs):.3f}x)")


def _priorities_with(jobs, cost):
    """:func:`_priorities` with the given costs (what a warm cache's records give the runner)."""
    prio = {}
    for j in jobs:
        rem = {}
        for inst in reversed(j.instances):
            rem[inst.id] = cost[(j.k, inst.id)] + max((rem[d] for d in j.dependents[inst.id]), default=0.0)
        prio.update({(j.k, inst.id): (-rem[inst.id], j.k, n) for n, inst in enumerate(j.instances)})
    return prio


def _unit_priorities(jobs):
    """:func:`_priorities` on a cold cache: unit costs, i.e. the longest remaining chain of instances."""
    return _priorities_with(jobs, {(j.k, i.id): 1.0 for j in jobs for i in j.instances})


if __name__ == "__main__":
    main()
