"""Stage ``identify``: model sets from PRBS experiments, and SINDy fits.

Thin adapter: validated time series in (a data file or an upstream table with
the ``t, u_*, y_*, run, op_*`` contract) → :func:`gustcli.ident.api.identify_run`
per run → outlier flags and nominal (:mod:`gustcli.ident.sets`) → a
``modelset`` NPZ and a per-run fit table.
"""

from pathlib import Path

from ..errors import InputError

__all__ = ["identify_dataset", "identify", "identify_file", "sindy", "identify_sindy_file", "fit_lines"]


def _load(value, name):
    """A data file or an upstream table → TimeSeriesData."""
    from ..artefacts import Table, read_timeseries, timeseries_from_frame
    from .base import DataFile

    if isinstance(value, DataFile):
        return read_timeseries(value.path)
    if isinstance(value, Table):
        return timeseries_from_frame(value.frame, source=f"<input {name}>", header_rows=1)
    if isinstance(value, (str, Path)):
        return read_timeseries(value)
    raise InputError(f"input {name!r} must be a data file or a time-series table")


def _identify_all(data, order, max_delay, holdout, pem, max_order=10, delays=None, progress=None):
    from ..ident.api import identify_run

    models = []
    for k, (lab, sl) in enumerate(zip(data.runs, data.run_slices)):
        try:
            models.append(identify_run(data.t[sl], data.u[sl], data.y[sl], order=order, max_delay=max_delay,
                                       holdout=holdout, pem=pem, max_order=max_order, delays=delays))
        except InputError as exc:
            raise InputError(f"run {lab!r}: {exc}", path=data.path) from None
        if progress:
            progress((k + 1) / len(data.runs))
    return models


def identify_dataset(data, *, order="auto", max_delay=30, holdout=0.3, nominal="median", pem=True,
                     max_order=10, outlier_threshold=None, delays=None, progress=None):
    """Identify one model per run and assemble the model set.

    With ``order="auto"`` each run picks its order; runs that disagree with
    the most common order are re-identified at that order, so the set shares
    one state dimension (needed for stacking and for the uncertainty bound).

    Returns
    -------
    arrays : dict
        The ``modelset`` members (see docs/stage-api.md).
    fits : pandas.DataFrame
        One row per run: run, order, delay_<input>, fit_<output>, outlier, nominal.
    """
    import numpy as np
    import pandas as pd

    from ..ident import sets

    models = _identify_all(data, order, max_delay, holdout, pem, max_order, delays, progress)
    orders = [m.order for m in models]
    common = max(set(orders), key=lambda o: (orders.count(o), -o))
    if any(o != common for o in orders):
        redo = [k for k, o in enumerate(orders) if o != common]
        for k in redo:
            from ..ident.api import identify_run

            sl = data.run_slices[k]
            models[k] = identify_run(data.t[sl], data.u[sl], data.y[sl], order=common, max_delay=max_delay,
                                     holdout=holdout, pem=pem, max_order=max_order, delays=delays)
    N = len(models)
    A = np.stack([m.A for m in models])
    B = np.stack([m.B for m in models])
    C = np.stack([m.C for m in models])
    D = np.stack([m.D for m in models])
    delay = np.stack([np.asarray(m.delay, dtype=np.int64) for m in models])
    dt = float(data.dt)
    from ..ident.freqresp import freqresp_modelset

    f_grid = np.logspace(np.log10(min(0.1, 0.01 / dt)), np.log10(0.45 / dt), 200)
    G = freqresp_modelset(A, B, C, D, dt, f_grid, delay)
    if N >= 3:
        kw = {} if outlier_threshold is None else {"threshold": outlier_threshold}
        outlier = np.asarray(sets.flag_outliers(G, **kw), dtype=bool)
    else:
        outlier = np.zeros(N, dtype=bool)
    if nominal not in ("median", "mean"):
        if nominal not in data.runs:
            raise InputError(f"--nominal {nominal!r} is not a run label; expected median, mean or one of "
                             f"{', '.join(data.runs[:8])}", path=data.path)
        nominal_idx = data.runs.index(nominal)
    else:
        nominal_idx = int(sets.nominal_index(G, outlier, method=nominal))
    arrays = {
        "A": A, "B": B, "C": C, "D": D, "dt": np.array(dt), "delay": delay,
        "u_mean": np.stack([m.u_mean for m in models]), "y_mean": np.stack([m.y_mean for m in models]),
        "inputs": np.array(data.inputs, dtype=str), "outputs": np.array(data.outputs, dtype=str),
        "runs": np.array(data.runs, dtype=str), "fit": np.stack([m.fit for m in models]),
        "nominal": np.array(nominal_idx, dtype=np.int64), "outlier": outlier,
    }
    if data.op_names:
        arrays["op_names"] = np.array(data.op_names, dtype=str)
        arrays["op_values"] = np.asarray(data.op_values, dtype=float)
    rows = []
    for k, m in enumerate(models):
        r = {"run": data.runs[k], "order": int(m.order)}
        r.update({f"delay_{n}": int(d) for n, d in zip(data.inputs, m.delay)})
        r.update({f"fit_{n}": float(f) for n, f in zip(data.outputs, m.fit)})
        r.update({f"op_{n}": float(v) for n, v in zip(data.op_names, data.op_values[k])})
        r["outlier"] = bool(outlier[k])
        r["nominal"] = k == nominal_idx
        rows.append(r)
    return arrays, pd.DataFrame(rows)


def fit_lines(arrays, fits, limit=20):
    """A short fit table for the terminal."""
    outs = list(arrays["outputs"])
    head = f"{'run':<10} {'order':>5} {'delay':>12} " + " ".join(f"{'fit ' + o:>12}" for o in outs) + "  flag"
    lines = [head]
    for _, r in fits.head(limit).iterrows():
        delays = ",".join(str(r[c]) for c in fits.columns if c.startswith("delay_"))
        flag = ("nominal " if r["nominal"] else "") + ("outlier" if r["outlier"] else "")
        lines.append(f"{str(r['run'])[:10]:<10} {r['order']:>5} {delays:>12} "
                     + " ".join(f"{r['fit_' + o]:>11.1f}%" for o in outs) + f"  {flag}")
    if len(fits) > limit:
        lines.append(f"... {len(fits) - limit} more run(s)")
    return lines


def identify(params, inputs, ctx):
    """Pipeline stage ``ident.statespace``: input ``data`` → outputs ``models``, ``fits``."""
    from ..artefacts import Arrays, Table

    data = _load(inputs["data"], "data")
    order = params.get("order", "auto")
    arrays, fits = identify_dataset(
        data, order=order, max_delay=int(params.get("max_delay", 30)), holdout=float(params.get("holdout", 0.3)),
        nominal=str(params.get("nominal", "median")), pem=bool(params.get("pem", True)),
        max_order=int(params.get("max_order", 10)), outlier_threshold=params.get("outlier_threshold"),
        delays=params.get("delays"), progress=ctx.progress)
    return {"models": Arrays(arrays, kind="modelset"), "fits": Table(fits, kind="table", units={})}


def identify_file(path, out, *, order, max_delay, holdout, nominal, pem):
    """``gustcli identify FILE``: identify, then write ``out`` (NPZ) and ``out`` with ``.fits.parquet``."""
    from ..artefacts import Arrays, Table, read_timeseries, serialize, atomic_write_bytes

    data = read_timeseries(path)
    arrays, fits = identify_dataset(data, order=order, max_delay=max_delay, holdout=holdout, nominal=nominal,
                                    pem=pem)
    # serialise both before writing either: an error leaves nothing behind
    npz, _ = serialize(Arrays(arrays, kind="modelset"))
    pq, _ = serialize(Table(fits))
    out = Path(out)
    atomic_write_bytes(out, npz)
    atomic_write_bytes(out.with_name(out.name.removesuffix(".npz") + ".fits.parquet"), pq)
    return fit_lines(arrays, fits)


def _sindy_arrays(res, library):
    import numpy as np

    return {"terms": np.array(list(res.terms), dtype=str), "coef": np.asarray(res.coef, dtype=float),
            "library": np.array(list(library), dtype=str), "threshold": np.array(float(res.threshold))}


def _sindy_features(frame, target, where):

    if target not in frame.columns:
        raise InputError(f"no target column {target!r}; expected one of {', '.join(map(str, frame.columns))}",
                         path=where)
    feats = {}
    for c in frame.columns:
        if c in ("t", "run", target):
            continue
        name = c[2:] if c[:2] in ("u_", "y_") else c
        feats[name] = frame[c].to_numpy(dtype=float)
    return frame["t"].to_numpy(dtype=float), feats, frame[target].to_numpy(dtype=float)


def _fit_frame(frame, target, library, threshold, where):
    """SINDy fit of ``target`` (or its derivative, saccon eq. 5) on a table; runs are separate segments."""
    from ..ident.sindy import fit_sindy

    t, feats, y = _sindy_features(frame, target, where)
    name = target[2:] if target[:2] in ("u_", "y_") else target
    seg = frame["run"].astype(str).to_numpy() if "run" in frame.columns else None
    try:
        return fit_sindy(t, feats, y, library, threshold=threshold, target_name=name, segment=seg)
    except InputError as exc:
        raise InputError(str(exc), path=where) from None


def sindy(params, inputs, ctx):
    """Pipeline stage ``ident.sindy``: input ``data`` (time-series table) → output ``sindy`` (terms, coef)."""
    from ..artefacts import Arrays, read_artefact
    from .base import DataFile

    value = inputs["data"]
    frame = read_artefact(value.path).frame if isinstance(value, DataFile) else value.frame
    res = _fit_frame(frame, params["target"], list(params["library"]), params.get("threshold"), "<input data>")
    return {"sindy": Arrays(_sindy_arrays(res, params["library"]), kind="sindy")}


def identify_sindy_file(path, out, *, library, target, threshold=None):
    """``gustcli identify --sindy FILE``: sparse fit of ``target`` on the library; writes an NPZ."""
    from ..artefacts import Arrays, write_artefact
    from .generic import _read_signal_table

    path = Path(path)
    # validated like every other file read: one-line errors with row/column, finite numbers only
    frame = _read_signal_table(path, "CSV/Parquet of time t [s] and numeric feature columns", text_columns=("run",))
    res = _fit_frame(frame, target, library, threshold, path)
    write_artefact(Arrays(_sindy_arrays(res, library), kind="sindy"), out)
    lines = [f"{'term':<20} {'coefficient':>14}"]
    lines += [f"{term:<20} {c:>14.6g}" for term, c in zip(res.terms, res.coef)]
    lines.append(f"threshold {res.threshold:g}")
    return lines
