"""The sweep's table (Parquet, through pyarrow): one row per run with every swept setting, the seed, the
status and message, every kept metric, and each run's error ratios to computed torque on the same draw.

Columns: ``run``, ``draw``, ``controller``; the swept settings under their names (``mass_factor_link3``,
``act.gamma`` …); ``seed``; ``status`` (ok, diverged, refused, error) and ``message``; the metrics (a per-joint
metric ``joint_rms`` as ``joint_rms_1`` … ``joint_rms_N``); then ``ratio_METRIC`` = the run's METRIC divided by
computed torque's on the same draw (null when either run is not ok). The schema is fixed by the sweep file,
so the table of a sweep is the same, to the bit, whichever workers ran it and in what order.
"""

from __future__ import annotations

import json

from ..foundation.runs import atomic_open
from .spec import REFERENCE, VECTOR_METRICS, Sweep


def _value_type(sweep: Sweep, key: str):
    import pyarrow as pa

    if key in sweep.grid:
        sample = sweep.grid[key][0]
    elif key in sweep.random:
        d = sweep.random[key]
        sample = d.args[0] if d.kind == "choice" else (0 if d.kind == "integers" else 0.0)
    else:
        sample = sweep.fixed.get(key, 0)
    if key == "seed":
        return pa.int64()
    if isinstance(sample, list):
        return pa.list_(pa.float64() if key in sweep.float_keys else pa.string())
    if isinstance(sample, bool):
        return pa.bool_()
    if key in sweep.float_keys:
        return pa.float64()
    return pa.int64() if isinstance(sample, int) else pa.string()


def metric_columns(sweep: Sweep) -> list[tuple[str, str, int | None]]:
    """(column, metric, index or None) for every kept metric."""
    out = []
    for m in sweep.metrics:
        if m in VECTOR_METRICS:
            out += [(f"{m}_{k + 1}", m, k) for k in range(sweep.n_links)]
        else:
            out.append((m, m, None))
    return out


def schema(sweep: Sweep):
    """The Parquet schema of a sweep's table: run, draw, controller, the swept keys, seed, status, message and
    the metric columns."""
    import pyarrow as pa

    fields = [pa.field("run", pa.int64()), pa.field("draw", pa.int64()), pa.field("controller", pa.string())]
    fields += [pa.field(k, _value_type(sweep, k)) for k in sweep.swept if k != "seed"]
    fields += [pa.field("seed", pa.int64()), pa.field("status", pa.string()), pa.field("message", pa.string())]
    fields += [pa.field(c, pa.float64()) for c, _, _ in metric_columns(sweep)]
    return pa.schema(fields)


def batch_table(sweep: Sweep, rows: list[dict], meta: dict | None = None, fingerprint: str | None = None):
    """A batch's rows (from :func:`soarobot.sweep.execute.run_batch`) as a table of :func:`schema`; ``meta``
    (timing, worker) and the ``fingerprint`` of the sweep go into the schema's metadata, not the columns."""
    import pyarrow as pa

    s = schema(sweep)
    runs = {r["run"]: r for r in rows}
    specs = {sp["run"]: sp for sp in sweep_runs(sweep, sorted(runs))}
    cols = {name: [] for name in s.names}
    mcols = metric_columns(sweep)
    for i in sorted(runs):
        r, settings = runs[i], specs[i]["settings"]
        for k in ("run", "draw", "controller", "status", "message"):
            cols[k].append(r[k])
        for k in sweep.swept:
            if k != "seed":
                cols[k].append(settings[k])
        cols["seed"].append(int(settings["seed"]))
        m = r["metrics"]
        for c, name, k in mcols:
            v = None if m is None else m.get(name)
            v = v if k is None or v is None else v[k]
            cols[c].append(None if v is None else float(v))
    table = pa.Table.from_pydict(cols, schema=s)
    extra = {**({"batch": json.dumps(meta)} if meta else {}), **({"sweep": fingerprint} if fingerprint else {})}
    return table.replace_schema_metadata(extra) if extra else table


def sweep_runs(sweep: Sweep, indices) -> list[dict]:
    """The run specs of the given run indices (without building every run of the sweep)."""
    n = len(sweep.controllers)
    out, settings = [], {}
    for i in indices:
        d = i // n
        if d not in settings:
            settings[d] = sweep.draw(d)
        out.append({"run": i, "draw": d, "controller": sweep.controllers[i % n], "settings": settings[d]})
    return out


def read_batches(paths):
    """The batch files concatenated, sorted by run, without the batches' metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    tables = [pq.read_table(p) for p in paths]
    table = pa.concat_tables([t.replace_schema_metadata(None) for t in tables])
    return table.sort_by("run")


def batch_timings(paths) -> list[dict]:
    """The timing of each batch (its Parquet schema's ``batch`` metadata) of the files ``paths``."""
    import pyarrow.parquet as pq

    out = []
    for p in paths:
        meta = pq.read_schema(p).metadata or {}
        if b"batch" in meta:
            out.append(json.loads(meta[b"batch"]))
    return out


def run_timings(sweep: Sweep, paths) -> dict:
    """From the batches' metadata (:func:`batch_timings`): each controller's median wall time per run (s) and
    how many runs each loop ran ("compiled", or "python (why)"); {} for batches written before they were kept."""
    import numpy as np

    walls: dict = {c: [] for c in sweep.controllers}
    loops: dict = {}
    for meta in batch_timings(paths):
        for run, (wall, loop) in meta.get("runs", {}).items():
            if wall is not None:
                walls[sweep.controllers[int(run) % len(sweep.controllers)]].append(wall)
            loops[str(loop)] = loops.get(str(loop), 0) + 1
    if not loops:
        return {}
    median = {c: float(np.median(w)) for c, w in walls.items() if w}
    return {"run_wall_time_s_median": median, "loops": loops}


def with_ratios(sweep: Sweep, table):
    """Add ``ratio_METRIC`` for each ratio metric: the run's value over computed torque's on the same draw."""
    import numpy as np
    import pyarrow as pa

    draw = table.column("draw").to_numpy()
    ok = np.array([s == "ok" for s in table.column("status").to_pylist()])
    is_ref = np.array([c == REFERENCE for c in table.column("controller").to_pylist()])
    for m in sweep.ratios:
        v = np.array([np.nan if x is None else x for x in table.column(m).to_pylist()], dtype=float)
        ref = np.full(sweep.n_draws, np.nan)
        ref[draw[is_ref & ok]] = v[is_ref & ok]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = v / ref[draw]
        valid = ok & np.isfinite(ratio)
        table = table.append_column(f"ratio_{m}", pa.array(np.where(valid, ratio, 0.0), pa.float64(), mask=~valid))
    return table


def write_results(sweep: Sweep, table, path: str) -> None:
    """results.parquet: the combined table with its ratio columns, written atomically."""
    import pyarrow.parquet as pq

    table = with_ratios(sweep, table)
    table = table.replace_schema_metadata({"sweep": json.dumps(sweep.describe())})
    with atomic_open(path, "wb") as f:
        pq.write_table(table, f)
