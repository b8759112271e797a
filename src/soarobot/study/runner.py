"""`soarobot study`: every scenario of thesis ch. 6 with every controller, in parallel, then figures and a summary."""

from __future__ import annotations

import json
import os
import signal
import sys
import time
import warnings
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from ..foundation.checks import positive_number, unique_file_names, whole_periods
from ..foundation.errors import SoarobotError
from ..foundation.runs import (
    LOCK,
    folder_lock,
    interrupts_deferred,
    new_run_dir,
    raise_if_interrupted,
    read_json,
    read_run,
    remove_temporary_files,
    seal,
)
from .identified import identify_for_study
from .scenarios import ADAPTATION_TIME, DONE, Scenario, StudyConfig, load_config
from .summary import saturation_metrics
from .summary import scenario_line as _scenario_line
from .tree import is_tree

# What the study writes into its output folder besides the scenario folders: no scenario may be named so.
RESERVED_NAMES = ("summary.json", "summary.md", "model")  # model/: plant MJCFs exported for the runs
# After an interrupt the workers get SIGTERM and this long to clean up (remove their temporary files);
# then SIGKILL. So any number of Ctrl-C (or a SIGTERM) ends the study within about this time.
STOP_SECONDS = 5.0
MAX_SCENARIOS = 1000  # a study's stated limit, checked before anything runs (each has up to four runs)
PLANT_KEYS = (
    "robot",
    "tip_link",
    "plant",
    "mjcf",
    "control_dt",
    "physics_dt",
    "integrator",
    "acceleration",
    "filter_cutoff",
    "noise",
    "seed",
    "plant_preset",
    "plant_set",
)
# The pre-flight check builds the ellipse on this coarser grid: enough to find a target out of reach, a
# singularity or a joint range left, at a tenth of the cost of the runs' grid.
PREFLIGHT_GRID_DT = 0.05


def _job_spec(config: StudyConfig, s: Scenario, controller: str) -> dict:
    """Everything that determines one run's result (used to resume safely)."""
    if is_tree(s):  # a tree's scenario (soarobot.study.tree)
        from .tree import job_spec

        return job_spec(config, s, controller)
    run = {**{k: v for k, v in config.run.items() if k not in ("controllers", "quick_duration")}, **s.plant_settings}
    if s.plant_model is not None:  # the scenario's own plant model, and the controller's own model (study.identified)
        run["plant_model"] = s.plant_model
    run.update(s.controller_runs.get(controller, {}))
    if s.identified:
        run["identified_sha256"] = s.identified
    spec = {**s.job(controller), "run": run}
    if _uncertain(s):  # the true robot and gains of an uncertainty scenario (soarobot.study.uncertain)
        spec.update(truth=s.truth, gains=s.gains)
    return spec


def _uncertain(s: Scenario) -> bool:
    """Whether ``s`` runs through :mod:`soarobot.study.uncertain` (a true robot beyond the mass factor, the
    rated-load gains or a full-vector law) rather than :func:`soarobot.simulation.scenario.run_scenario`."""
    from .scenarios import FULL_VECTOR_LAWS

    return bool(s.truth) or s.gains != "as-given" or any(s.law(c) in FULL_VECTOR_LAWS for c in s.controllers)


class _Stopped(BaseException):
    """Raised in a worker by SIGTERM, so that the job's temporary files are removed on the way out."""


_in_job = [False]


def _worker_init() -> None:
    """In a worker: leave Ctrl-C to the main process, which stops the workers with SIGTERM."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_stop)


def _worker_stop(signum, frame) -> None:
    """SIGTERM in a worker: unwind the job it is running (atomic writes delete their temporary files), or end
    at once between jobs. A worker stops once: later SIGTERMs are ignored while it unwinds, since a second
    _Stopped raised inside a clean-up would cut it short and leave its temporary file. They come: once one
    worker has ended, the pool's management thread SIGTERMs all the others (Python's terminate_broken), and
    the main process SIGKILLs whatever is still alive after STOP_SECONDS."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if _in_job[0]:
        raise _Stopped
    os._exit(128 + signum)


def _in_worker(fn, *args):
    """``fn(*args)`` in a worker process; on SIGTERM the process ends once the job has unwound."""
    _in_job[0] = True
    try:
        return fn(*args)
    except _Stopped:
        os._exit(128 + signal.SIGTERM)
    finally:
        _in_job[0] = False


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Stop a pool now, whatever further interrupts arrive: SIGTERM the workers, wait at most STOP_SECONDS
    for them, SIGKILL any still alive. The pool then fails its unfinished futures as broken (cancelling
    them here first would make its management thread fail on them: Python 3.11's terminate_broken)."""
    with interrupts_deferred():
        # the executor has no public way to stop running calls; its worker processes are in _processes
        procs = [p for p in (getattr(pool, "_processes", None) or {}).values() if p.is_alive()]
        manager = getattr(pool, "_executor_manager_thread", None)
        for p in procs:
            p.terminate()
        deadline = time.monotonic() + STOP_SECONDS
        for p in procs:
            p.join(max(0.0, deadline - time.monotonic()))
        for p in procs:
            if p.is_alive():
                p.kill()
                p.join(1.0)
        pool.shutdown(wait=False)
        # The pool's management thread reaps the same workers once it sees them die (terminate_broken). Until
        # it has stored their exit codes a worker it has reaped but not recorded looks alive to
        # multiprocessing (a second waitpid gets ECHILD, which Popen.poll takes for "not started yet"), so
        # wait for it: when this returns, every worker is gone and known to be.
        if manager is not None and manager.is_alive():
            manager.join(STOP_SECONDS)


def _start_pool(workers: int, figures: bool) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes, started now, before the pre-flight check, so that the workers get ready
    on the other cores while this process checks the scenarios: numba's own registries are loaded here first
    (the first kernel any process loads from the cache loads them: over half a second, SciPy's BLAS
    included), so that the workers, forked from this process, do not each load them again; then, with
    ``figures``, each worker imports matplotlib and loads its fonts (:func:`soarobot.study.figures.warm_up`)."""
    from numba.core.registry import cpu_target

    cpu_target.target_context.refresh()
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_init)
    if figures:
        from .figures import warm_up

        for _ in range(workers):  # one each, as a rule: an idle worker takes the next task
            pool.submit(_in_worker, warm_up)
    return pool


def _kernels_cached() -> bool:
    """Whether numba's cache holds the kernels of the study's modules (:func:`soarobot.foundation.warmup.cold_modules`)."""
    from ..foundation.warmup import COMMAND_MODULES, cold_modules

    return not cold_modules(COMMAND_MODULES["study"])


def _runs_and_figures(
    config,
    out_dir: str,
    todo: list,
    jobs: int,
    finish,
    metrics: dict,
    figures: bool,
    times: dict,
    pool: ProcessPoolExecutor | None = None,
) -> None:
    """The runs of ``todo`` and, with ``figures``, each scenario's figures, in one pool of ``jobs`` workers (no
    second pool starts its workers and imports matplotlib anew). The pool is handed two tasks a worker at a
    time, so that a scenario's figures, due as soon as its last run is in, start after at most one more run
    ahead of the runs still waiting: they are drawn beside the remaining runs. A scenario whose last run is in
    when no run is left to start is drawn one figure a task, over all the workers. ``times["runs_done"]`` is
    when the last run finished and ``times["figures"]`` the wall time from then to the last figure. ``pool``: one
    of ``jobs`` workers already started (:func:`_start_pool`), else one is started here."""
    from collections import deque

    pool = pool or ProcessPoolExecutor(max_workers=jobs, initializer=_worker_init)
    futures = {}
    runs, drawings = deque(todo), deque()  # the tasks still to hand out; figures first

    def draw(s):
        if not figure_names(s):
            return
        if runs:  # one task: the run folders are read once
            drawings.append((s, None))
        else:  # the tail: nothing else left to run beside them
            drawings.extend((s, (name,)) for name in figure_names(s))

    def hand_out():  # two tasks a worker: one running, one queued behind it, so no worker waits for this process
        while len(futures) < 2 * jobs and (drawings or runs):
            if drawings:
                s, only = drawings.popleft()
                fut = pool.submit(_in_worker, scenario_figures, s, os.path.join(out_dir, s.name), only)
                futures[fut] = ("figures", s)
            else:
                s, c, spec, folder = runs.popleft()
                futures[pool.submit(_in_worker, run_job, spec, folder)] = ("run", (s, c))

    try:
        runs_left = len(todo)
        if figures:  # scenarios resumed whole: nothing to wait for
            for s in config.scenarios:
                if len(metrics[s.name]) == len(s.controllers):
                    draw(s)
        if not runs_left:
            times["runs_done"] = time.perf_counter()
        hand_out()
        while futures:
            done, _ = wait(futures, return_when=FIRST_COMPLETED)
            for fut in done:
                kind, what = futures.pop(fut)
                result = fut.result()
                if kind == "figures":
                    raise_if_interrupted()
                    continue
                s, c = what
                finish(s.name, c, result)
                runs_left -= 1
                if not runs_left:
                    times["runs_done"] = time.perf_counter()
                if figures and len(metrics[s.name]) == len(s.controllers):
                    draw(s)
            hand_out()
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown()
    if figures:
        times["figures"] = max(0.0, time.perf_counter() - times["runs_done"])


def figure_names(s: Scenario) -> tuple:
    """The names of scenario ``s``'s figures: those of :data:`soarobot.study.figures.FIGURES` it has
    (:func:`soarobot.study.figures.has_figure`), and "payload" with a payload."""
    from .figures import FIGURES, has_figure

    if s.base and s.plant_settings.get("seed") != 0:  # a scenario over seeds is drawn for its first seed only
        return ()
    return tuple(name for name in FIGURES if has_figure(s, name)) + (("payload",) if s.payload is not None else ())


def scenario_figures(s: Scenario, folder: str, only=None) -> list[str]:
    """A scenario's figures (:func:`soarobot.study.figures.scenario_figures`), and with a payload the payload
    estimates' (:func:`soarobot.study.uncertain_figures.payload_figure`); or ``only`` those named there (of
    :func:`figure_names`)."""
    from .figures import FIGURES, scenario_figures as figures
    from .uncertain_figures import payload_figure

    paths = figures(s, folder, only) if only is None or set(only) & set(FIGURES) else []
    payload = payload_figure(s, folder) if only is None or "payload" in only else None
    return paths + ([payload] if payload else [])


def job_scenario(spec: dict):
    """The :class:`soarobot.simulation.scenario.Scenario` of one job."""
    from ..simulation.scenario import Scenario

    run = spec["run"]
    return Scenario(
        spec.get("law", spec["controller"]),
        spec["trajectory"],
        spec["mass_factor"],
        spec["duration"],
        controller_params=spec["controller_params"],
        trajectory_params=spec["trajectory_params"],
        allow_unstable=run.get("allow_unstable", False),
        model=run.get("model"),
        disturbance=run.get("disturbance"),
        plant_model=run.get("plant_model"),
        friction_feedforward=run.get("friction_feedforward", "viscous"),
        **{k: run[k] for k in PLANT_KEYS if k in run},
    )


def run_job(spec: dict, out_dir: str) -> dict:
    """Run one (scenario, controller) pair and save its run folder; returns its metrics (in a worker process)."""
    from ..plant.base import PlantDiverged
    from ..simulation.scenario import run_scenario

    start = time.perf_counter()
    if os.path.isfile(os.path.join(out_dir, DONE)):  # a run being redone is not finished until it is
        os.unlink(os.path.join(out_dir, DONE))
    # the warnings go into the run's config.json and metrics, not into interleaved worker output
    estimates, history = None, None
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        if "truth" in spec:
            from .uncertain import simulate_job

            study = os.path.dirname(os.path.dirname(os.path.abspath(out_dir)))
            result, diverged, estimates, history = simulate_job(spec, os.path.join(study, "model", spec["scenario"]))
        elif "tree" in spec:  # soarobot.study.tree: the dual-arm run of soarobot simulate
            from .tree import run as run_tree

            result, diverged = run_tree(spec, out_dir)
        else:
            try:
                result = run_scenario(job_scenario(spec))
                diverged = None
            except PlantDiverged as e:
                result, diverged = e.result, str(e)
    result.save(out_dir, force=True)
    metrics = dict(result.metrics)
    metrics.update(saturation_metrics(result))
    if estimates is not None:
        from .uncertain import save_estimates

        metrics["estimates"] = estimates
        save_estimates(out_dir, history, float(spec["run"].get("control_dt", 1e-3)))
    metrics["wall_time_s"] = time.perf_counter() - start
    metrics["warnings"] = result.config.get("warnings", [])
    if diverged:
        metrics["diverged"] = diverged
    seal(out_dir, DONE, {"spec": spec, "metrics": metrics})  # run.json's checksums cover done.json too
    return metrics


def preflight(config: StudyConfig) -> StudyConfig:
    """Check every scenario before anything is written: the plant settings, each trajectory against the
    robot's joint ranges and speeds (the ellipse also for reach and singularities, on a coarse grid), each
    controller's parameters and the stability of its sampled loop. The first problem is raised as a
    SoarobotError naming the scenario and controller; a parameter of the wrong type (a string where a number
    belongs: the TOML loader checks only that numbers are finite) too. Returns the configuration with every
    ``gamma = "rule"`` replaced by the gains of the study's rule (:mod:`soarobot.control.gains`)."""
    from dataclasses import replace

    from ..control.trajectories import check_trajectory, sample_count
    from ..simulation.scenario import controller_model, make_trajectory

    # the gains of the rule go into copies of the controllers' parameters
    config = replace(
        config,
        scenarios=tuple(
            replace(s, controller_params={c: dict(p) for c, p in s.controller_params.items()}) for s in config.scenarios
        ),
    )
    run = config.run
    truth, plant = _preflight_run(config)
    dt = plant.control_dt
    for s in config.scenarios:
        if is_tree(s):  # its own robot, trajectory and laws (soarobot.study.tree)
            from .tree import preflight as check_tree

            check_tree(config, s)
            continue
        where = f"{config.source}: scenario {s.name!r}"
        params = dict(s.trajectory_params)
        try:
            if (s.trajectory_type or s.trajectory) == "ellipse":
                params["grid_dt"] = max(
                    positive_number(params.get("grid_dt", PREFLIGHT_GRID_DT), "[trajectory.ellipse] grid_dt"),
                    PREFLIGHT_GRID_DT,
                )
            whole_periods(s.duration, dt)
            sample_count(s.duration, dt)
            model = controller_model(truth, s.mass_factor, run.get("model"), run.get("tip_link"))
            trajectory = make_trajectory(s.trajectory_type or s.trajectory, truth, s.duration, **params)
            check_trajectory(truth, trajectory, s.duration, dt)
        except (TypeError, ValueError) as e:
            raise SoarobotError(f"{where}: {_problem(e)}") from None
        q0 = trajectory.evaluate(0.0)[0]
        uncertain = _uncertain(s)
        if uncertain and (run.get("plant_model") or run.get("friction_feedforward", "viscous") != "viscous"):
            raise SoarobotError(
                f"{where}: an uncertainty scenario makes its own true robot and laws; [run] "
                "plant_model and friction_feedforward are for the others"
            )
        if uncertain and run.get("plant", "mujoco") != "mujoco":
            raise SoarobotError(
                f"{where}: an uncertainty scenario runs on the MuJoCo plant, not [run] plant = {run['plant']!r}"
            )
        T = run.get("adaptation_time", ADAPTATION_TIME)
        for c in s.controllers:
            _preflight_controller(config, s, c, model, trajectory, q0, T, dt)
    return config


def _preflight_run(config: StudyConfig) -> tuple:
    """(the true robot, the ideal plant) of the study's [run], the plant model and paths checked."""
    from ..model.robots import load_robot
    from ..simulation.scenario import make_plant

    run = config.run
    robot = run.get("robot", "irb6620")
    try:
        truth = load_robot(robot, tip_link=run.get("tip_link"))
        if run.get("plant_model"):
            from ..simulation.scenario import plant_model

            plant_model(truth, run["plant_model"], run.get("tip_link"))  # the same joints, or refused
        plant = make_plant(
            run.get("plant", "mujoco"),
            truth,
            robot,
            run.get("mjcf"),
            **{k: run[k] for k in PLANT_KEYS[4:8] if k in run},
        )  # the ideal plant: checks the paths
    except SoarobotError as e:
        raise SoarobotError(f"{config.source}: [run]: {e}") from None
    return truth, plant


def _preflight_controller(config: StudyConfig, s, c: str, model, trajectory, q0, T: float, dt: float) -> None:
    """Check controller ``c`` of scenario ``s``: its parameters, ``gamma = "rule"`` replaced by the rule's gains
    (in ``s.controller_params``), and the stability of its sampled loop at ``q0``."""
    from ..control import check_loop, make_controller
    from . import uncertain as un

    run, where, uncertain = config.run, f"{config.source}: scenario {s.name!r}", _uncertain(s)
    cparams = s.controller_params.setdefault(c, {})
    law = s.law(c)
    try:
        cparams.update(un.resolved_params(law, cparams, s.gains, model, trajectory, q0, s.duration, T, dt))
        if uncertain:
            controller = un.make_law(law, model, cparams, dt)
        else:
            job_scenario(_job_spec(config, s, c))  # the run's configuration, as run_job will build it
            controller = make_controller(law, model, dt=dt, **cparams)
        loop = check_loop(controller, q0)
    except (TypeError, ValueError) as e:
        raise SoarobotError(f"{where}, controller {c!r}: {_problem(e)}") from None
    # the rated-load gains are checked against the payload-free model, which calls them unstable; with
    # the payload carried they are not (soarobot.control.adaptive.rated_load_gains)
    if loop["status"] == "clearly unstable" and not run.get("allow_unstable", False) and s.gains != "rated-load":
        raise SoarobotError(
            f"{where}: {loop['message']}; lower the gains or the control period, or set [run] allow_unstable = true"
        )


def _with_plant_model(config: StudyConfig, out_dir: str) -> StudyConfig:
    """``config`` with [run] mjcf set to the MJCF exported from the robot into ``out_dir``/model/, when the
    MuJoCo plant of a robot without a shipped MJCF was not given one: every run uses that one file."""
    from dataclasses import replace

    run = config.run
    if (
        run.get("plant", "mujoco") != "mujoco"
        or run.get("mjcf")
        or run.get("robot", "irb6620") == "irb6620"
        or run.get("plant_model")
    ):  # a plant model: each run exports its MJCF (Scenario.plant_model)
        return config
    from ..model.robots import load_robot
    from ..simulation.scenario import export_plant_model

    mjcf = export_plant_model(load_robot(run["robot"], tip_link=run.get("tip_link")), os.path.join(out_dir, "model"))
    return replace(config, run={**run, "mjcf": os.path.abspath(mjcf)})


def _finished(out_dir: str, spec: dict) -> tuple[dict | None, str | None]:
    """(metrics, None) for a verified finished run of exactly this job; (None, why) for a run folder that
    cannot be trusted (see :meth:`soarobot.foundation.runs.RunFolder.problem`) or holds another job; (None, None) when
    there is nothing there."""
    path = os.path.join(out_dir, DONE)
    if not os.path.isdir(out_dir) or not os.listdir(out_dir):
        return None, None
    if not os.path.isfile(path):
        return None, "it did not finish (no done.json)"
    try:
        done = read_json(path)
        if done.get("spec") != json.loads(json.dumps(spec)):
            return None, "it ran another configuration"
        run = read_run(out_dir)
        why = run.problem() or _bad_metrics(done.get("metrics"))
        if why is None and DONE not in run.manifest["sha256"]:
            why = "run.json's checksums do not cover done.json"
    except SoarobotError as e:
        return None, str(e)
    return (done["metrics"], None) if why is None else (None, why)


# What the study's summary reads from every run's metrics: each a finite number ≥ 0
SUMMARY_METRICS = ("rms", "rms_second_half", "max_second_half", "saturated_fraction")


def _bad_metrics(metrics) -> str | None:
    """Why a done.json's metrics cannot be summarised, or None."""
    if not isinstance(metrics, dict) or not metrics:
        return "done.json holds no metrics"
    if metrics.get("diverged"):  # a diverged run's scores cover the part it ran, and may be anything
        return None
    for key in SUMMARY_METRICS:
        v = metrics.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (v >= 0 and v < float("inf")):
            return f"done.json's metric {key} is {v!r}, not a finite number ≥ 0"
    return None


def _problem(e: Exception) -> str:
    return str(e) if isinstance(e, SoarobotError) else f"a value of the wrong type ({e})"


class _Progress:
    """One line per finished scenario and a progress bar (redrawn in place on a terminal)."""

    def __init__(self, total: int, quiet: bool):
        self.total, self.done, self.quiet = total, 0, quiet
        self.tty = sys.stderr.isatty()
        self.start = time.perf_counter()

    def bar(self, label: str) -> None:
        if self.quiet:
            return
        width = 30
        filled = int(width * self.done / max(1, self.total))
        line = (
            f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} runs  "
            f"{time.perf_counter() - self.start:5.1f} s  {label}"
        )
        if self.tty:
            print(f"\r{line:<100}", end="", file=sys.stderr, flush=True)
        else:
            print(line, file=sys.stderr, flush=True)

    def line(self, text: str) -> None:
        if self.quiet:
            return
        if self.tty:
            print(f"\r{' ' * 100}\r", end="", file=sys.stderr)
        print(text, file=sys.stderr, flush=True)


def _count_text(scenarios) -> str:
    """The banner's product: "2 scenarios × 4 controllers", or "7 scenarios × 4–6 controllers" when the
    scenarios run different numbers of controllers."""
    counts = sorted({len(s.controllers) for s in scenarios}) or [0]
    per = f"{counts[0]}" if len(counts) == 1 else f"{counts[0]}–{counts[-1]}"
    n = len(scenarios)
    return f"{n} scenario{'' if n == 1 else 's'} × {per} controller{'' if len(counts) == 1 and counts[0] == 1 else 's'}"


def run_study(
    config: StudyConfig | None = None,
    out_dir=None,
    *,
    jobs: int | None = None,
    resume: bool = False,
    force: bool = False,
    figures: bool = True,
    quiet: bool = False,
) -> dict:
    """Run every scenario of ``config`` (default: the shipped one) with each of its controllers.

    Each run gets a folder ``out_dir/<scenario>/<controller>/`` (results.npz, metrics.json, config.json, done.json);
    figures go to ``out_dir/<scenario>/``; ``summary.md`` and ``summary.json`` to ``out_dir``. Runs are spread over
    ``jobs`` processes (default: one per core). An existing non-empty ``out_dir`` is refused unless ``resume``
    (finished runs of the same configuration are kept, the rest redone) or ``force``. Returns the summary.

    Scenario names become folder names, so they must pass :func:`soarobot.foundation.checks.check_file_name` and differ
    ignoring case; the folder is locked (:func:`soarobot.foundation.runs.folder_lock`) while the study writes it. With
    ``resume`` each finished run is verified (its manifest, the SHA-256 of its files, its model files)
    before it is kept; one that fails is redone, and the reason printed. Leftover temporary files are removed.
    """
    config = config or load_config()
    named = out_dir is not None
    out_dir = os.fspath(out_dir) if named else None
    if len(config.scenarios) > MAX_SCENARIOS:
        raise SoarobotError(
            f"{config.source} defines {len(config.scenarios)} scenarios, more than the {MAX_SCENARIOS} a study runs"
        )
    unique_file_names([s.name for s in config.scenarios], f"{config.source}: scenario name", RESERVED_NAMES)
    if named and os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise SoarobotError(f"output {out_dir} exists and is not a folder")
    if named and os.path.isdir(out_dir) and set(os.listdir(out_dir)) - {LOCK} and not (resume or force):
        raise SoarobotError(
            f"{out_dir} is not empty; pass --resume to finish an interrupted study there, or --force to overwrite it"
        )
    rules = {
        (s.name, c)
        for s in config.scenarios
        for c in s.controllers
        if s.controller_params.get(c, {}).get("gamma") == "rule"
    }
    # Without resume every run is to do, so the pool's size is known now: its workers get ready while the
    # scenarios are checked. With resume it is started once the runs left are known; and when numba has kernels
    # to compile, after the check, so that the workers inherit those it compiles rather than compile them again.
    runs = sum(len(s.controllers) for s in config.scenarios)
    workers = 0 if resume else min(jobs or os.cpu_count() or 1, runs)
    pool = _start_pool(workers, figures) if workers > 1 and _kernels_cached() else None
    try:
        config = preflight(config)  # bad input is refused before the output folder is touched
        if not named:  # study-<date>-<time>, made now, so studies started in the same second do not share it
            out_dir = os.fspath(new_run_dir("study", parent="."))
        try:
            os.makedirs(out_dir, exist_ok=True)
        except OSError as e:
            raise SoarobotError(f"cannot create {out_dir}: {e.strerror}") from None
        with folder_lock(out_dir, "soarobot study"):
            config = identify_for_study(config, out_dir, config.quick, (lambda m: None) if quiet else print)
            return _study(config, out_dir, rules, jobs=jobs, resume=resume, figures=figures, quiet=quiet, pool=pool)
    except BaseException:
        if pool is not None:  # stopped, if _study has not already (stopping twice is harmless)
            _stop_pool(pool)
        raise


def _excitation(config: StudyConfig) -> dict:
    """What each uncertainty scenario's trajectory excites (:func:`soarobot.study.uncertain.excitation`)."""
    from ..model.robots import load_robot
    from ..simulation.scenario import make_trajectory
    from .uncertain import excitation

    out, robot = {}, None
    for s in config.scenarios:
        if s.group == "uncertainty":
            if robot is None:  # the study's one robot, loaded once
                robot = load_robot(config.run.get("robot", "irb6620"), tip_link=config.run.get("tip_link"))
            traj = make_trajectory(s.trajectory_type or s.trajectory, robot, s.duration, **s.trajectory_params)
            gains = next(
                (
                    {k: v for k, v in s.controller_params[c].items() if k in ("KD", "lam")}
                    for c in s.controllers
                    if s.law(c) == "slotine-li-full"
                ),
                {},
            )
            out[s.name] = excitation(robot, traj, s.duration, config.run.get("control_dt", 1e-3), **gains)
    return out


def _to_do(config: StudyConfig, out_dir: str, pairs, resume: bool, progress, metrics: dict) -> list:
    """The (scenario, controller, job spec, folder) still to run; with ``resume`` the finished runs' metrics go
    into ``metrics`` (an interrupted run's temporary files removed, a changed one redone, each said)."""
    todo = []
    if resume:
        for p in remove_temporary_files(out_dir):
            progress.line(f"  removed {p}, a temporary file an interrupted run left")
    for s, c in pairs:
        spec = _job_spec(config, s, c)
        folder = os.path.join(out_dir, s.name, c)
        done, why = _finished(folder, spec) if resume else (None, None)
        if done is not None:
            metrics[s.name][c] = done
            progress.done += 1
        else:
            if why is not None:
                progress.line(f"  redoing {s.name}/{c}: {why}")
            todo.append((s, c, spec, folder))
    return todo


def _study(
    config: StudyConfig,
    out_dir: str,
    rules: set,
    *,
    jobs,
    resume: bool,
    figures: bool,
    quiet: bool,
    pool: ProcessPoolExecutor | None = None,
) -> dict:
    """:func:`run_study` once its output folder is checked and locked; ``rules`` names the (scenario, controller) pairs
    whose Γ comes from the study's rule; ``pool`` is the pool :func:`run_study` started (of as many workers as
    ``jobs`` comes to here), or None.
    """
    from .summary import build_summary, print_table, write_summary

    config = _with_plant_model(config, out_dir)
    pairs = [(s, c) for s in config.scenarios for c in s.controllers]
    progress = _Progress(len(pairs), quiet)
    metrics: dict[str, dict] = {s.name: {} for s in config.scenarios}
    todo = _to_do(config, out_dir, pairs, resume, progress, metrics)
    if not quiet:
        kept = len(pairs) - len(todo)
        print(
            f"soarobot study: {_count_text(config.scenarios)} = {len(pairs)} runs"
            + (f" ({kept} already done)" if kept else "")
            + f", writing to {out_dir}",
            file=sys.stderr,
        )
    jobs = max(1, min(jobs or os.cpu_count() or 1, max(1, len(todo))))
    by_name = {s.name: s for s in config.scenarios}

    def finish(name: str, c: str, m: dict):
        raise_if_interrupted()
        metrics[name][c] = m
        progress.done += 1
        s = by_name[name]
        if len(metrics[name]) == len(s.controllers):
            progress.line(_scenario_line(s, metrics[name]))
        progress.bar(f"{name} {c}")

    for s in config.scenarios:  # scenarios resumed whole
        if len(metrics[s.name]) == len(s.controllers):
            progress.line(_scenario_line(s, metrics[s.name]) + "  (resumed)")
    times = {"runs_done": time.perf_counter(), "figures": 0.0}
    if jobs == 1:
        for s, c, spec, folder in todo:
            finish(s.name, c, run_job(spec, folder))
        times["runs_done"] = time.perf_counter()
        if figures:
            for s in config.scenarios:
                t0 = time.perf_counter()
                scenario_figures(s, os.path.join(out_dir, s.name))
                times["figures"] += time.perf_counter() - t0
    elif todo or figures:
        _runs_and_figures(config, out_dir, todo, jobs, finish, metrics, figures, times, pool)
    sim_time = times["runs_done"] - progress.start
    fig_time = times["figures"]
    raise_if_interrupted()  # an interrupt swallowed during the figures still stops the study here
    summary = build_summary(config, metrics, rules, _excitation(config))
    summary["timing"] = {
        "simulation_s": sim_time,
        "figures_s": fig_time,
        "total_s": time.perf_counter() - progress.start,
        "jobs": jobs,
    }
    write_summary(summary, out_dir)
    if not quiet:
        progress.line("")
    print_table(summary)  # the results, printed under --quiet too
    if not quiet:
        t = summary["timing"]
        print(
            f"\ndone in {t['total_s']:.1f} s (simulation {t['simulation_s']:.1f} s, figures {t['figures_s']:.1f} s, "
            f"{jobs} processes); results in {out_dir}/",
            file=sys.stderr,
        )
    return summary
