"""Running a sweep: its runs in batches on Dask distributed (a LocalCluster, or any cluster by its scheduler
address, through the same code), each finished batch written atomically as one Parquet file, so that an
interrupted sweep, or one whose worker died, loses nothing that finished and ``--resume`` runs only the rest.

The workers run :func:`run_batch` and send back plain rows; only this process writes files, so a remote
cluster needs no shared file system, only soarobot (the same version) installed on its workers.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import math
import os
import sys
import time
import warnings

from ..foundation.errors import SoarobotError
from ..foundation.runs import atomic_open, raise_if_interrupted, read_json, write_json
from . import folder, scheduler as dask_link
from .spec import Sweep, scenario_kwargs
from .table import batch_table, read_batches, run_timings, sweep_runs, write_results

BATCHES = "batches"
MANIFEST = "sweep.json"
# Batches are sized so that each takes about this long: the scheduler's few milliseconds per task are then
# well under 1 % of the work, while a killed worker loses at most this much.
TARGET_BATCH_SECONDS = 2.0
MIN_BATCHES = 16  # at least this many batches (when there are enough runs), for balance and progress
# A run's cost (compiled loop, MuJoCo plant, IRB 6620) as scripts/bench_sweep.py measures it: the objects
# built per run, then per simulated second (0.13 s for a 10 s run); only used to size batches.
RUN_FIXED_SECONDS, RUN_SECONDS_PER_SECOND = 0.025, 0.013
OUTPUTS = (MANIFEST, BATCHES, "results.parquet", "summary.md", "summary.json", "figures")


def auto_batch_size(sweep: Sweep) -> int:
    """Runs per batch: about TARGET_BATCH_SECONDS of work each, and at least MIN_BATCHES batches. It depends
    only on the sweep file (not on the workers), so the batches are the same on every machine and --resume."""
    if sweep.batch_size:
        return sweep.batch_size
    per_run = RUN_FIXED_SECONDS + RUN_SECONDS_PER_SECOND * sweep.duration()
    size = max(1, round(TARGET_BATCH_SECONDS / per_run))
    return max(1, min(size, math.ceil(sweep.n_runs / MIN_BATCHES)))


# ---------------------------------------------------------------------------------------------------------
# one run (in a worker)
# ---------------------------------------------------------------------------------------------------------
def simulate_run(sweep: Sweep, controller: str, settings: dict, duration: float | None = None) -> tuple:
    """Run ``controller`` on the draw's ``settings`` (for ``duration`` s instead, in the warm-up): (the result, its
    metrics with the payload estimate's, None or why it diverged); an uncertainty sweep's run by the study's code
    (:mod:`.uncertain`, which returns a diverged run), the others by run_scenario (which raises PlantDiverged)."""
    from ..simulation.scenario import run_scenario

    if duration is not None:  # a pick-up then at the start
        settings = {**settings, "duration": duration, **({"pickup_time": 0.0} if "pickup_time" in settings else {})}
    kw = scenario_kwargs(sweep, controller, settings)
    if sweep.uncertain:
        from .uncertain import run as run_uncertain

        result, diverged, scores = run_uncertain(sweep, controller, settings, kw)
        return result, {**result.metrics, **scores}, diverged
    result = run_scenario(**kw)
    return result, result.metrics, None


def run_one(sweep: Sweep, spec: dict) -> dict:
    """One run of the sweep as a row: its index, draw, controller, the seed, the status (ok, diverged,
    refused, error), its message and the metrics (None unless ok); and, kept beside the table (a batch's
    metadata), its wall time and the loop that ran it (``config["loop"]``: "compiled" or "python (why)")."""
    from ..plant.base import PlantDiverged

    row = {
        "run": spec["run"],
        "draw": spec["draw"],
        "controller": spec["controller"],
        "status": "ok",
        "message": None,
        "metrics": None,
        "loop": None,
    }
    start = time.perf_counter()
    try:
        result, metrics, diverged = simulate_run(sweep, spec["controller"], spec["settings"])
        row["loop"] = result.config.get("loop")
        if diverged:
            row["status"], row["message"] = "diverged", " ".join(diverged.split())
        else:
            row["metrics"] = {k: metrics.get(k) for k in sweep.metrics}
    except PlantDiverged as e:  # a SoarobotError too, so first
        row["status"], row["message"] = "diverged", " ".join(str(e).split())
    except SoarobotError as e:  # an unstable gain, a trajectory the joints cannot follow, …
        row["status"], row["message"] = "refused", " ".join(str(e).split())
    except (ArithmeticError, ValueError, RuntimeError) as e:  # a numerical failure: one row, not a lost sweep
        row["status"], row["message"] = "error", f"{type(e).__name__}: {' '.join(str(e).split())}"
    row["wall_time_s"] = time.perf_counter() - start
    return row


def run_batch(sweep: Sweep, specs: list[dict]) -> dict:
    """Run one batch (in a worker): its rows, the seconds it took and where it ran."""
    import socket

    start = time.perf_counter()
    with warnings.catch_warnings():  # saturation and loop warnings: the metrics and statuses say it
        warnings.simplefilter("ignore")
        rows = [run_one(sweep, s) for s in specs]
    return {"rows": rows, "seconds": time.perf_counter() - start, "worker": f"{socket.gethostname()}:{os.getpid()}"}


def warm(sweep: Sweep) -> dict:
    """Compile (or load from numba's cache) the kernels the sweep's runs use: a 10 ms run of every controller
    on the first draw of each grid point with another trajectory, plant integrator, acceleration or noise.
    Returns this process's versions, to compare with the client's."""
    start = time.perf_counter()
    kinds = set()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for d in range(0, sweep.n_draws, sweep.draws):
            settings = sweep.draw(d)
            kind = tuple(
                str(settings.get(k))
                for k in ("trajectory", "integrator", "acceleration", "noise_q", "noise_qd", "noise_qdd")
            )
            if kind in kinds:
                continue
            kinds.add(kind)
            for c in sweep.controllers:
                try:
                    simulate_run(sweep, c, settings, max(0.01, 10 * settings.get("control_dt", 1e-3)))
                except SoarobotError:  # a refused or diverged first draw: its row will say so
                    pass
    return {**versions(), "seconds": time.perf_counter() - start, "pid": os.getpid()}


def versions() -> dict:
    """The versions of soarobot, numpy and MuJoCo, recorded in the sweep's manifest."""
    import mujoco
    import numpy

    import soarobot

    return {"soarobot": soarobot.__version__, "numpy": numpy.__version__, "mujoco": mujoco.__version__}


# ---------------------------------------------------------------------------------------------------------
# the sweep (in the client)
# ---------------------------------------------------------------------------------------------------------
class Progress:
    """A progress line on stderr: runs done, runs per second, the estimated time left and the statuses so far
    (redrawn in place on a terminal, else at most one line every 2 s)."""

    def __init__(self, total: int, done: int, quiet: bool):
        self.total, self.done, self.start_done = total, done, done
        self.counts = {}
        self.quiet, self.tty = quiet, sys.stderr.isatty()
        self.start = self.last = time.perf_counter()

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def update(self, rows: list[dict]) -> None:
        self.done += len(rows)
        for r in rows:
            self.counts[r["status"]] = self.counts.get(r["status"], 0) + 1
        now = time.perf_counter()
        if self.quiet or (not self.tty and now - self.last < 2.0 and self.done < self.total):
            return
        self.last = now
        print(("\r" if self.tty else "") + self.line(now), end="" if self.tty else "\n", file=sys.stderr, flush=True)

    def line(self, now: float) -> str:
        rate = (self.done - self.start_done) / max(now - self.start, 1e-9)  # this session's runs only
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        width = 24
        filled = int(width * self.done / max(1, self.total))
        failed = ", ".join(f"{n} {s}" for s, n in sorted(self.counts.items()) if s != "ok")
        return (
            f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} runs  {rate:6.1f} runs/s  "
            f"ETA {_duration(left)}" + (f"  ({failed})" if failed else "")
        ).ljust(96)

    def close(self) -> None:
        if self.tty and not self.quiet:
            print(file=sys.stderr)


def _duration(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.1f} min"


def _batch_path(out_dir: str, i: int) -> str:
    return os.path.join(out_dir, BATCHES, f"batch-{i:06d}.parquet")


def _check_out(out_dir: str, manifest: dict, resume: bool, force: bool) -> None:
    """Refuse a non-empty ``out_dir`` unless resuming the same sweep there (or forced); writes nothing."""
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise SoarobotError(f"output {out_dir} exists and is not a folder")
    entries = folder.entries(out_dir)
    if entries and resume:
        path = os.path.join(out_dir, MANIFEST)
        if not os.path.isfile(path):
            raise SoarobotError(f"{out_dir} holds no {MANIFEST}: it is not a sweep folder to resume")
        old = read_json(path)
        if old.get("fingerprint") != manifest["fingerprint"]:
            raise SoarobotError(
                f"{out_dir} holds another sweep (its settings, batch size or the content of its "
                f"sweep, robot or mesh files differ from {manifest['source']}'s); use a new --out, "
                "or --force to start over"
            )
        then, now = old.get("versions", {}), manifest["versions"]
        then = then if isinstance(then, dict) else {}
        changed = [f"{k} {then.get(k)} -> {now[k]}" for k in ("soarobot", "mujoco") if then.get(k) != now[k]]
        if changed:
            raise SoarobotError(
                f"{out_dir} was started with other versions ({', '.join(changed)}): its batches "
                "and new ones would not be one sweep; use a new --out, or --force to start over"
            )
    elif entries and not force:
        raise SoarobotError(
            f"{out_dir} is not empty; pass --resume to finish an interrupted sweep there, or --force to overwrite it"
        )


def _prepare(out_dir: str, manifest: dict, force: bool) -> None:
    """Make ``out_dir`` ready (after :func:`_check_out`): with ``force`` its sweep outputs are deleted."""
    from .report import FIGURES

    if force and os.path.isdir(out_dir):
        folder.remove_outputs(out_dir, OUTPUTS, FIGURES)
    os.makedirs(os.path.join(out_dir, BATCHES), exist_ok=True)
    write_json(os.path.join(out_dir, MANIFEST), manifest)


def _finished(out_dir: str, manifest: dict, batches: list[range]) -> set[int]:
    """The batches of ``out_dir`` that --resume keeps, each checked (:func:`folder.check_batch`)."""
    held = os.path.join(out_dir, BATCHES)
    if os.path.islink(held):
        raise SoarobotError(f"{held} is a symbolic link; a sweep's batches folder is one it made itself")
    done = set()
    for i, runs in enumerate(batches):
        path = _batch_path(out_dir, i)
        if os.path.lexists(path):
            folder.check_batch(path, manifest["fingerprint"], list(runs))
            done.add(i)
    return done


def _write_batch(out_dir: str, sweep: Sweep, i: int, result: dict, fingerprint: str) -> None:
    import pyarrow.parquet as pq

    meta = {
        "seconds": result["seconds"],
        "worker": result["worker"],
        "runs": {r["run"]: [r.get("wall_time_s"), r.get("loop")] for r in result["rows"]},
    }
    table = batch_table(sweep, result["rows"], meta, fingerprint=fingerprint)
    with atomic_open(_batch_path(out_dir, i), "wb") as f:
        pq.write_table(table, f)


@contextlib.contextmanager
def _cluster(scheduler: str | None, workers: int | None, dashboard: str):
    """A dask.distributed Client: connected to ``scheduler`` (checked and probed first), or to a new
    LocalCluster of ``workers`` single-threaded worker processes (default: one per core) on loopback."""
    if scheduler is not None:
        client = dask_link.connect(scheduler)
        try:
            yield client
        finally:
            client.close()
        return
    with dask_link.local_cluster(workers or os.cpu_count() or 1, dashboard) as (client, _):
        yield client


def _dashboard(client) -> str:
    try:
        import bokeh  # noqa: F401 - the dashboard is served only with bokeh installed
    except ImportError:
        return f"{client.dashboard_link} (served only if bokeh >= 3.1 is installed where the scheduler runs)"
    return client.dashboard_link


def _warm_workers(client, sweep: Sweep) -> int:
    """Warm every worker once (numba's compile or cache load) and check it runs the same versions."""
    client.wait_for_workers(1, timeout=120)
    addresses = sorted(client.run(os.getpid))  # every worker's address (scheduler_info lists only some)
    futures = [
        client.submit(warm, sweep, workers=[a], allow_other_workers=False, pure=False, key=f"warm-{a}")
        for a in addresses
    ]
    mine = versions()
    for a, f in zip(addresses, futures):
        try:
            theirs = f.result()
        except (ImportError, AttributeError, TypeError) as e:  # no soarobot there, or another one
            raise SoarobotError(
                f"worker {a} cannot run the sweep ({type(e).__name__}: {e}); install soarobot "
                f"{mine['soarobot']} on every worker"
            ) from None
        for name in ("soarobot", "mujoco"):
            if theirs[name] != mine[name]:
                raise SoarobotError(
                    f"worker {a} has {name} {theirs[name]}, this process {mine[name]}: install the "
                    "same versions on every worker (MuJoCo's numbers differ across versions)"
                )
    return len(addresses)


def run_sweep(
    sweep: Sweep,
    out_dir,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    force: bool = False,
    figures: bool = True,
    quiet: bool = False,
    dashboard: str = f"{dask_link.LOOPBACK}:0",
) -> dict:
    """Run every run of ``sweep`` that ``out_dir`` does not hold yet, then write ``results.parquet``,
    ``summary.md``/``summary.json`` and the figures there; returns the summary.

    ``workers`` = 0 runs the batches in this process, without Dask (the serial reference); otherwise on
    ``scheduler`` (an address, tcp://host:8786) or a new LocalCluster of ``workers`` processes (default: one
    per core) whose listeners and ``dashboard`` are on loopback unless ``dashboard`` says another host. A
    non-empty ``out_dir`` is refused unless ``resume`` (the same sweep: only the missing batches run) or
    ``force`` (its sweep outputs are deleted first); the folder is locked while the sweep writes it."""
    from ..foundation.extras import require

    require("sweep", "soarobot sweep")
    out_dir = os.fspath(out_dir)
    if scheduler is not None:
        dask_link.probe(scheduler)  # a malformed address, or no Dask there, is refused before anything else
    batch_size = auto_batch_size(sweep)
    batches = [range(i, min(i + batch_size, sweep.n_runs)) for i in range(0, sweep.n_runs, batch_size)]
    manifest = _manifest(sweep, batch_size, len(batches))
    _check_out(out_dir, manifest, resume, force)
    with folder.locked(out_dir):
        _check_out(out_dir, manifest, resume, force)  # again, now that no other sweep can write here
        return _run_locked(
            sweep,
            out_dir,
            manifest,
            batches,
            scheduler=scheduler,
            workers=workers,
            resume=resume,
            force=force,
            figures=figures,
            quiet=quiet,
            dashboard=dashboard,
        )


def _manifest(sweep: Sweep, batch_size: int, n_batches: int) -> dict:
    """sweep.json: the sweep, its input files' SHA-256 and the fingerprint --resume compares."""
    inputs = folder.input_files(sweep)
    text = json.dumps({**sweep.describe(), "batch_size": batch_size, "inputs": sorted(inputs.values())}, sort_keys=True)
    return {
        "source": sweep.source,
        "fingerprint": hashlib.sha256(text.encode()).hexdigest(),
        "batch_size": batch_size,
        "runs": sweep.n_runs,
        "draws": sweep.n_draws,
        "batches": n_batches,
        "inputs": inputs,
        "sweep": sweep.describe(),
        "versions": versions(),
    }


def _run_locked(
    sweep, out_dir, manifest, batches, *, scheduler, workers, resume, force, figures, quiet, dashboard
) -> dict:
    from .report import write_report

    done = _finished(out_dir, manifest, batches) if resume else set()
    pending = [i for i in range(len(batches)) if i not in done]
    done_runs = sweep.n_runs - sum(len(batches[i]) for i in pending)
    say = (lambda text: None) if quiet else (lambda text: print(text, file=sys.stderr, flush=True))
    say(
        f"soarobot sweep: {sweep.n_draws} draws × {len(sweep.controllers)} controller(s) = {sweep.n_runs} runs "
        f"in {len(batches)} batches of {manifest['batch_size']}"
        + (f" ({done_runs} runs already done)" if done_runs else "")
        + f", writing to {out_dir}"
    )
    start = time.perf_counter()
    timing = {"workers": 0, "warm_s": 0.0}
    if not pending:
        _prepare(out_dir, manifest, force)
    else:
        _run_pending(
            sweep,
            out_dir,
            manifest,
            batches,
            pending,
            done_runs,
            timing,
            say,
            scheduler=scheduler,
            workers=workers,
            force=force,
            quiet=quiet,
            dashboard=dashboard,
        )
    timing["run_s"] = time.perf_counter() - start
    paths = [_batch_path(out_dir, i) for i in range(len(batches))]
    timing.update(run_timings(sweep, paths))
    table = read_batches(paths)
    write_results(sweep, table, os.path.join(out_dir, "results.parquet"))
    summary = write_report(
        sweep,
        os.path.join(out_dir, "results.parquet"),
        out_dir,
        figures=figures,
        timing={**timing, "batch_size": manifest["batch_size"]},
    )
    say(
        f"done in {time.perf_counter() - start:.1f} s; results in {out_dir}/ (results.parquet, summary.md"
        + (", figures/)" if figures else ")")
    )
    return summary


def _run_pending(
    sweep, out_dir, manifest, batches, pending, done_runs, timing, say, *, scheduler, workers, force, quiet, dashboard
) -> None:
    """Warm up, start (or reach) the cluster, then run the pending batches, each written as it finishes."""
    t = time.perf_counter()
    warm(sweep)  # numba compiles into its cache once, here, rather than in every worker process at once
    timing["warm_s"] = time.perf_counter() - t
    fingerprint = manifest["fingerprint"]
    if workers == 0:
        _prepare(out_dir, manifest, force)
        progress = Progress(sweep.n_runs, done_runs, quiet)
        timing["workers"], timing["where"] = 1, "in this process, without Dask"
        for i in pending:
            raise_if_interrupted()
            result = run_batch(sweep, sweep_runs(sweep, batches[i]))
            _write_batch(out_dir, sweep, i, result, fingerprint)
            progress.update(result["rows"])
    else:
        # the cluster is up and checked before anything is written; Ctrl-C or a failure: nothing further
        # starts, what finished is on disk, and the cluster goes away
        with _cluster(scheduler, workers, dashboard) as client:
            timing["where"] = f"scheduler {scheduler}" if scheduler else "LocalCluster"
            say(f"  Dask scheduler {client.scheduler.address}, dashboard {_dashboard(client)}")
            timing["workers"] = _warm_workers(client, sweep)
            say(f"  {timing['workers']} workers ready in {time.perf_counter() - t:.1f} s")
            _prepare(out_dir, manifest, force)
            progress = Progress(sweep.n_runs, done_runs, quiet)  # runs per second from here, without start-up
            _run_distributed(client, sweep, out_dir, batches, pending, progress, fingerprint)
    timing["runs_s"] = progress.elapsed  # to the last batch on disk
    progress.close()


# Batches handed to the scheduler at a time: a sweep of many batches is submitted as they finish, so the
# client never holds every run's settings at once and the first batches start at once.
IN_FLIGHT = 256


def _run_distributed(client, sweep, out_dir, batches, pending, progress, fingerprint) -> None:
    """The pending batches on the cluster of ``client``, each written as it finishes."""
    from distributed import as_completed

    tag = fingerprint[:10]
    by_key, running = {}, set()
    todo = iter(pending)
    queue = as_completed([])

    def submit(n: int) -> None:
        for i in itertools.islice(todo, n):
            # retries: a batch whose worker died is run again elsewhere (the scheduler reschedules it too)
            f = client.submit(run_batch, sweep, sweep_runs(sweep, batches[i]), key=f"sweep-{tag}-batch-{i}", retries=3)
            by_key[f.key] = i
            running.add(f)
            queue.add(f)

    try:
        submit(IN_FLIGHT)
        for f in queue:
            raise_if_interrupted()
            result = f.result()
            _write_batch(out_dir, sweep, by_key.pop(f.key), result, fingerprint)
            progress.update(result["rows"])
            running.discard(f)
            f.release()
            submit(1)
    finally:
        for f in running:
            f.cancel()
