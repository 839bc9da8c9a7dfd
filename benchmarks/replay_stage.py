"""Re-run one stage's instances on the inputs a finished build left in its cache: CPU per instance, same bytes?

Usage::

    python benchmarks/replay_stage.py --cache /path/to/cache --campaign tdt2025 --stage sensitivity [--repeat 3]

For every manifest of ``--stage`` of ``--campaign`` in ``--cache`` (read only: nothing is written), the stage
function is called in this process on the recorded parameters and on the recorded input objects, and each
output is serialised and hashed as the executor does.  Prints the summed CPU time (``time.process_time``,
user + sys of this process) and whether every output has the recorded SHA-256 (``identical``).  For
before/after comparisons of one stage's code without a whole cold build: run it twice with ``PYTHONPATH``
pointing at each source tree, interleaved.  ``--repeat`` replays the whole set that many times and
prints each pass (the first also pays the imports and any per-process memo).
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# one BLAS thread, as the CLI pins it (gustcli.cli._pin_blas_threads) before numpy loads: the thread count
# changes the round-off of the larger BLAS calls, so a replay with more threads need not give the same bytes
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")


def _manifests(cache):
    out = []
    for f in sorted((cache / "runs").glob("*.json")):
        out.append(json.loads(f.read_text()))
    return out


def _inputs(cache, inst, by_id):
    """Load the recorded inputs of graph instance ``inst`` from the manifests ``by_id`` of its producers."""
    from gustcli.artefacts import deserialize
    from gustcli.stages.base import Gathered

    def obj(iid, out):
        o = by_id[iid]["outputs"][out]
        return deserialize(cache / "objects" / o["sha256"][:2] / f"{o['sha256']}.{o['ext']}", o["ext"])

    loaded = {}
    for name, ref in inst.inputs.items():
        if ref[0] == "all":
            loaded[name] = [Gathered(by_id[iid]["row"], iid, obj(iid, ref[2])) for iid in ref[1]]
        elif ref[0] == "one":
            loaded[name] = obj(ref[1], ref[2])
        else:
            raise SystemExit(f"{inst.id}: data inputs are not replayed")
    return loaded


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", required=True, type=Path)
    ap.add_argument("--campaign", required=True)
    ap.add_argument("--stage", required=True)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args(argv)

    import importlib

    import gustcli
    from gustcli.artefacts import serialize, sha256_bytes
    from gustcli.pipeline.campaign import load_campaign
    from gustcli.pipeline.graph import build_graph
    from gustcli.stages.base import StageContext
    from gustcli.stages.registry import get_stage

    camp = load_campaign(REPO, args.campaign)
    graph = build_graph(camp)
    # instance ids repeat across campaigns ("acquire"): a manifest belongs to this graph if its uses match too
    uses = {i.id: i.uses for i in graph}
    by_id = {m["instance"]: m for m in _manifests(args.cache) if uses.get(m["instance"]) == m["uses"]}
    todo = [i for i in graph if i.stage == args.stage]
    missing = [i.id for i in todo if i.id not in by_id]
    if not todo or missing:
        sys.exit(f"{args.cache}: no manifest of {missing or args.stage!r} of campaign {args.campaign!r}")
    loaded = [(by_id[i.id], _inputs(args.cache, i, by_id)) for i in todo]
    print(f"{args.campaign}.{args.stage}: {len(todo)} instances ({Path(gustcli.__file__).parent})")
    for rep in range(args.repeat):
        cpu, same = 0.0, True
        for man, inputs in loaded:
            spec = get_stage(man["uses"])
            fn = getattr(importlib.import_module(spec.module), spec.function)
            ctx = StageContext(campaign=camp.meta, published=camp.published, doc=camp.doc, row=man["row"],
                               instance_id=man["instance"], key=man["key"])
            t0 = time.process_time()
            res = fn(dict(man["params"]), inputs, ctx)
            blobs = {k: serialize(res[k])[0] for k in spec.outputs}
            cpu += time.process_time() - t0
            for k, o in man["outputs"].items():
                if sha256_bytes(blobs[k]) != o["sha256"]:
                    same = False
                    print(f"  {man['instance']}: output {k} differs from the recorded object")
        print(f"  pass {rep + 1}: {cpu:.2f} s CPU, {'identical' if same else 'DIFFERENT'}")


if __name__ == "__main__":
    main()
