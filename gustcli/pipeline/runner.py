"""Bring a campaign up to date (``run``) or say what is stale and why (``status``).

Keys are computed from upstream *output* hashes (like DVC): an upstream that
recomputes to identical bytes does not invalidate its consumers.  Neither
function imports numpy unless an instance actually has to run in-process.
"""

import heapq
import time
from dataclasses import dataclass, field

from ..artefacts import sha256_file
from ..errors import GustError
from ..stages.registry import ALWAYS_HASHED, STAGES
from .cache import canonical_json, compute_key
from .closure import closure_hash, stage_closure
from .codememo import CodeMemo
from .campaign import resolve_data_path
from .graph import build_graph

__all__ = ["RunResult", "run_campaign", "campaign_status", "upstream_closure"]

_file_hash_memo = {}


def _data_hash(path):
    st = path.stat()
    k = (str(path), st.st_size, st.st_mtime_ns)
    if k not in _file_hash_memo:
        _file_hash_memo[k] = sha256_file(path)
    return _file_hash_memo[k]


_stage_code_memo = {}
#: The :class:`.codememo.CodeMemo` of the cache being run (set by :func:`_open_code_memo`), or None.
_code_memo = None


def _open_code_memo(cache):
    """Use the cache's code memo (:mod:`.codememo`) for this run's stage code hashes; returns it (``.save()`` it)."""
    global _code_memo
    _code_memo = CodeMemo(cache.root)
    return _code_memo


def _stage_code(uses):
    """Hash of the stage's import closure (:mod:`.closure`) plus the files every stage depends on.

    The cache's code memo (:mod:`.codememo`) reuses a hash computed by an earlier process while the package's
    files keep their ``stat`` signatures.
    """
    if uses not in _stage_code_memo:
        spec = STAGES[uses]
        memo = _code_memo
        if memo is None:
            _stage_code_memo[uses] = closure_hash(stage_closure(spec.module, spec.function) + ALWAYS_HASHED)
        else:
            _stage_code_memo[uses] = memo.stage_code(uses, spec.module, spec.function, ALWAYS_HASHED)
    return _stage_code_memo[uses]


def _context_hash(campaign, uses):
    parts = {}
    for c in STAGES[uses].context:
        parts[c] = {"campaign": campaign.meta, "published": campaign.published, "doc": campaign.doc}[c]
    return canonical_json(parts) if parts else None


def upstream_closure(inst, index):
    """Instance ids ``inst`` depends on, transitively, in a stable order."""
    seen, order, stack = set(), [], list(reversed(inst.upstream))
    while stack:
        i = stack.pop()
        if i in seen:
            continue
        seen.add(i)
        order.append(i)
        stack.extend(reversed(index[i].upstream))
    return order


def _resolve(campaign, inst, manifests):
    """Input hashes (for the key) and input specs (for the task); None if an upstream is unknown."""
    hashes, specs = {}, {}
    for name, ref in inst.inputs.items():
        if ref[0] == "data":
            p = resolve_data_path(campaign.root, ref[1], where=(campaign.path, f"stages.{inst.stage}.inputs.{name}"))
            h = _data_hash(p)
            hashes[name] = h
            specs[name] = {"kind": "data", "path": str(p), "sha256": h, "rel": ref[1]}
        elif ref[0] == "one":
            m = manifests.get(ref[1])
            if m is None:
                return None, None
            o = m["outputs"][ref[2]]
            hashes[name] = o["sha256"]
            specs[name] = {"kind": "one", "sha256": o["sha256"], "ext": o["ext"], "instance_id": ref[1]}
        else:
            items = []
            for i in ref[1]:
                m = manifests.get(i)
                if m is None:
                    return None, None
                o = m["outputs"][ref[2]]
                items.append({"row": m["row"], "instance_id": i, "sha256": o["sha256"], "ext": o["ext"]})
            hashes[name] = [it["sha256"] for it in items]
            specs[name] = {"kind": "all", "items": items}
    return hashes, specs


def _key_parts(campaign, inst, hashes):
    code = _stage_code(inst.uses)
    ctxh = _context_hash(campaign, inst.uses)
    params = inst.params if ctxh is None else {"params": inst.params, "context": ctxh}
    return code, compute_key(inst.uses, params, hashes, code)


def _why(record, inst, hashes, code):
    """Reasons an instance with a computable key differs from its last recorded run."""
    if record is None:
        return ["never run"]
    reasons = []
    if record.get("uses") != inst.uses:
        reasons.append(f"stage changed: {record.get('uses')} -> {inst.uses}")
    if record.get("code") != code:
        reasons.append(f"code of {inst.uses} changed")
    old_p, new_p = record.get("params", {}), inst.params
    changed = sorted(k for k in set(old_p) | set(new_p) if old_p.get(k, "<unset>") != new_p.get(k, "<unset>"))
    if changed:
        reasons.append("parameter changed: " + ", ".join(changed))
    old_i = record.get("inputs", {})
    ins = sorted(k for k in set(old_i) | set(hashes) if old_i.get(k) != hashes.get(k))
    if ins:
        reasons.append("input changed: " + ", ".join(ins))
    if not reasons:
        reasons.append("campaign context changed (title, published values or stage docs)"
                       if STAGES[inst.uses].context else "cache entry missing or corrupt")
    return reasons


def campaign_status(campaign, cache, until=None):
    """Each instance: ``{"instance", "stage", "state": "up to date"|"stale", "reasons", "key"}``.

    Linear in the number of instances (and gathered edges): the graph is built by hashed row
    lookup, the cache's manifests and records are listed once, and only the files that exist are
    opened (a manifest is still verified object by object before it counts as up to date).
    """
    instances = build_graph(campaign, until)
    manifests, out = {}, []
    memo = _open_code_memo(cache)
    present = cache.manifest_keys()
    records = cache.record_names(campaign.name)
    for inst in instances:
        hashes, _ = _resolve(campaign, inst, manifests)
        if hashes is None:
            stale_up = [u for u in inst.upstream if u not in manifests]
            out.append({"instance": inst.id, "stage": inst.stage, "state": "stale", "key": None,
                        "reasons": [f"upstream {stale_up[0]} is stale"]})
            continue
        code, key = _key_parts(campaign, inst, hashes)
        man = cache.load_manifest(key, outputs=STAGES[inst.uses].outputs) if key in present else None
        if man is not None:
            manifests[inst.id] = man
            out.append({"instance": inst.id, "stage": inst.stage, "state": "up to date", "key": key, "reasons": []})
        else:
            rec = cache.last_record(campaign.name, inst.id, records)
            reasons = _why(rec, inst, hashes, code)
            if rec is not None and rec.get("key") == key:
                reasons = ["cache entry missing or corrupt"]
            out.append({"instance": inst.id, "stage": inst.stage, "state": "stale", "key": key, "reasons": reasons})
    cache.save_verified()
    memo.save()
    return out


@dataclass
class RunResult:
    """What a run did."""

    instances: list
    manifests: dict  # instance id -> manifest
    ran: list = field(default_factory=list)
    reused: list = field(default_factory=list)
    wall_s: float = 0.0
    warnings: list = field(default_factory=list)


def run_campaign(campaign, cache, *, until=None, force=False, executor=None, progress=None):
    """Run every stale instance of ``campaign`` (all of them with ``force``).

    Parameters
    ----------
    campaign : Campaign
    cache : Cache
    until : str, optional
        Stop after this stage (and what it needs).
    force : bool
        Recompute even up-to-date instances.
    executor : object, optional
        From :func:`gustcli.pipeline.executors.make_executor`; serial if None.
    progress : callable, optional
        ``progress(done, total, instance_id, state)``.

    Returns
    -------
    RunResult
    """
    from .executors import SerialExecutor

    t0 = time.perf_counter()
    cache.sweep_stale_temporaries()
    executor = executor or SerialExecutor()
    instances = build_graph(campaign, until)
    index = {i.id: i for i in instances}
    result = RunResult(instances, {})
    memo = _open_code_memo(cache)
    running = {}
    total = len(instances)
    # Kahn's algorithm with the declaration order as priority: O(n log n) in the number of instances.
    order = {inst.id: k for k, inst in enumerate(instances)}
    unmet = {inst.id: len(set(inst.upstream)) for inst in instances}
    dependents = {inst.id: [] for inst in instances}
    for inst in instances:
        for u in set(inst.upstream):
            dependents[u].append(inst.id)
    ready = [order[i.id] for i in instances if unmet[i.id] == 0]
    heapq.heapify(ready)

    def finish(inst, man, hashes, code, reused):
        man = dict(man)
        man.pop("reused", None)
        result.manifests[inst.id] = man
        for d in dependents[inst.id]:
            unmet[d] -= 1
            if unmet[d] == 0:
                heapq.heappush(ready, order[d])
        (result.reused if reused else result.ran).append(inst.id)
        cache.write_record(campaign.name, inst.id, {"key": man["key"], "uses": inst.uses, "params": inst.params,
                                                    "inputs": hashes, "code": code})
        if progress:
            progress(len(result.manifests), total, inst.id, "reused" if reused else "ran")

    try:
        while ready or running:
            while ready:
                inst = instances[heapq.heappop(ready)]
                hashes, specs = _resolve(campaign, inst, result.manifests)
                code, key = _key_parts(campaign, inst, hashes)
                if not force:
                    man = cache.load_manifest(key, outputs=STAGES[inst.uses].outputs)
                    if man is not None:
                        finish(inst, man, hashes, code, True)
                        continue
                    rec = cache.last_record(campaign.name, inst.id)
                    if rec is not None and rec.get("key") == key and not cache.manifest_path(key).exists():
                        cache.warnings.append(f"cache manifest of {inst.id} ({key[:12]}) is missing; recomputing")
                task = {
                    "cache_dir": str(cache.root), "key": key, "uses": inst.uses, "stage": inst.stage,
                    "instance_id": inst.id, "params": inst.params, "row": inst.row, "inputs": specs,
                    "code": code, "force": force, "campaign": campaign.meta, "published": campaign.published,
                    "doc": campaign.doc,
                    "registry_docs": {st.uses: STAGES[st.uses].doc for st in campaign.stages.values()},
                }
                if STAGES[inst.uses].context:
                    task["manifests"] = [result.manifests[u] for u in upstream_closure(inst, index)]
                if progress:
                    progress(len(result.manifests), total, inst.id, "running")
                running[executor.submit(task)] = (inst, hashes, code)
            if running:
                for fut in executor.wait_any(list(running)):
                    inst, hashes, code = running.pop(fut)
                    man = fut.result()  # re-raises the stage's error
                    finish(inst, man, hashes, code, bool(man.get("reused")))
    except BaseException:
        for fut in running:
            try:
                fut.cancel()
            except Exception:  # noqa: BLE001
                pass
        raise
    finally:
        executor.close()
        cache.save_verified()
        memo.save()
        result.warnings = list(cache.warnings)
    result.wall_s = time.perf_counter() - t0
    if len(result.manifests) != total:  # never a silently missing instance
        missing = [i.id for i in instances if i.id not in result.manifests]
        raise GustError(f"run ended with {len(missing)} instance(s) not computed: {', '.join(missing[:5])}")
    return result
