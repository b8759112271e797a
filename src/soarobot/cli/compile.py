"""`soarobot compile`: compile, once, the numba kernels the other commands use, several at a time, into numba's
cache, so that no later command waits for the compiler.

The kernels are compiled by running each piece of work the commands do for two control periods (the types numba
compiles for depend neither on the robot nor on the duration, so that is the same code a full run takes): the
study's loop of all laws with the pre-flight check of each of its groups (the tree's aside: its runs are Python
loops) and what its identified robot compiles (``soarobot identify``'s batched regressor and recording), and each
controller's own loop, which ``soarobot simulate`` runs. ``--plant soa`` and ``--preset industrial`` add those plants' loops. The jobs run in ``--jobs`` processes
(default: one per core), the longest first; a job whose kernels are cached already takes about a second.

``--background`` is what a command starts after it has compiled for a first run (:func:`start_background`):
the same work, quietly, at low priority, in its own session, at most one at a time (a lock file), with its
output in a log file. It does so when the command's stderr is a terminal (someone is waiting for it: not a
script's, CI's or a benchmark's run), or when ``SOAROBOT_BACKGROUND_COMPILE=1``; ``=0`` turns it off.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings

from ..foundation.errors import SoarobotError, SoarobotWarning

EXAMPLES = """examples:
  soarobot compile                      # every controller's loop and the study's, on the MuJoCo plant
  soarobot compile --preset industrial  # also the industrial plant's loops (--group realistic, --plant-preset)
  soarobot compile --plant soa --jobs 1 # also the SOA plant's, one process
"""

BACKGROUND = "SOAROBOT_BACKGROUND_COMPILE"  # "0" never, "1" always compile the rest after a first run
_STUDY = "study"  # the job of the study's loop of all laws (the others are named by their controller)
# s the study's job spends on the pre-flight checks and identify's kernels besides its loop (ours: rounded up from
# 13.8 s for identify's kernels alone, measured at load 5)
_STUDY_EXTRA = 15


def add_arguments(p) -> None:
    p.add_argument("--plant", nargs="+", choices=["mujoco", "soa"], default=["mujoco"], help="plants (default: mujoco)")
    p.add_argument(
        "--preset",
        nargs="+",
        choices=["ideal", "industrial"],
        default=["ideal"],
        help="plant presets (default: ideal; industrial: the realistic plant's loops)",
    )
    p.add_argument(
        "--only",
        nargs="+",
        metavar="NAME",
        help="only these loops: 'study' (its loop of all laws and its pre-flight check) or controllers of "
        "soarobot simulate (default: all)",
    )
    p.add_argument("--jobs", type=int, metavar="N", help="processes (default: one per core)")
    p.add_argument("--background", action="store_true", help=argparse.SUPPRESS)


def jobs(plants=("mujoco",), presets=("ideal",), only=None) -> list[tuple[str, str, str, int]]:
    """The compile jobs: (controller or "study", plant, preset, the seconds each is expected to take with an
    empty cache), longest first; ``only``: those of these names (all when None)."""
    from ..control.registry import MODULES
    from ..simulation.loop import COMPILE_SECONDS_TOGETHER

    names = [_STUDY, *(m.CONTROLLER.name for m in MODULES)]
    unknown = sorted(set(only or ()) - set(names))
    if unknown:
        raise SoarobotError(f"--only: no loop named {', '.join(map(repr, unknown))}; one of {names}")
    # one controller of each law state (laws that share a state share their compiled loop: the full-vector laws),
    # the first asked for
    chosen = [m for m in MODULES if only is None or m.CONTROLLER.name in only]
    laws = {m.State: m.CONTROLLER for m in reversed(chosen)}.values()
    out = []
    for plant in plants:
        for preset in presets:
            if preset == "industrial" and plant != "mujoco":
                continue  # the realistic parts are the MuJoCo plant's
            if only is None or _STUDY in only:
                extra = _STUDY_EXTRA if _with_checks(plant, preset) else 0
                out.append((_STUDY, plant, preset, COMPILE_SECONDS_TOGETHER + extra))
            out += [(c.name, plant, preset, c.compile_seconds) for c in laws]
    return sorted(out, key=lambda j: -j[3])


def compile_job(what: str, plant: str, preset: str) -> float:
    """Compile one job's kernels (see :func:`jobs`) in this process; the seconds it took."""
    from ..foundation import warmup
    from ..simulation.scenario import run_scenario

    t = time.perf_counter()
    with warnings.catch_warnings():  # two periods' saturation or loop check says nothing of the runs to come
        warnings.simplefilter("ignore", SoarobotWarning)
        if what == _STUDY:
            os.environ[warmup.LAWS_TOGETHER] = "together"
            if _with_checks(plant, preset):  # the pre-flight checks' own kernels (ellipse, regressors)
                from ..study.runner import preflight
                from ..study.scenarios import GROUPS, load_config

                for group in GROUPS:
                    if group != "tree":  # the tree's runs are Python loops, and its robot an optional package
                        preflight(load_config(None, quick=True, group=group))
                _identify_kernels()
        else:
            os.environ.pop(warmup.LAWS_TOGETHER, None)
        law = what if what != _STUDY else "ctc"
        run_scenario(law, "joint-sine", 1.0, 0.002, plant=plant, plant_preset=preset)
    return time.perf_counter() - t


def _with_checks(plant: str, preset: str) -> bool:
    """Whether the study's job on this plant compiles the pre-flight checks and identify's kernels too (once)."""
    return (plant, preset) == ("mujoco", "ideal")


def _identify_kernels() -> None:
    """What `soarobot identify` (and the realistic group's identified robot) compiles beside the loops: the
    batched regressor, and computed torque's step from Python, which records its excitation in the Python loop."""
    import numpy as np

    from ..model.robots import load_robot
    from ..recursions.regressors import regressor_batch
    from ..simulation.scenario import run_scenario

    robot = load_robot("irb6620")
    z = np.zeros((2, robot.dof))
    regressor_batch(robot, z, z, z)
    run_scenario("ctc", "joint-sine", 1.0, 0.002, loop="python")


def _label(what: str, plant: str, preset: str) -> str:
    loop = "the study's loop of all laws" if what == _STUDY else f"{what}'s loop"
    return f"{loop} on the {preset} {plant} plant" if preset != "ideal" else f"{loop} on the {plant} plant"


def _worker_init() -> None:
    """In a compile worker: Ctrl-C is the command's (it stops the workers), SIGTERM ends the process at once
    (numba writes each cache file whole, to a temporary name then renamed), and the loops' own compile lines stay
    unsaid (the command says which loop is done)."""
    import signal

    from ..foundation import warmup

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    warmup.listen(None)


def _compile_in_worker(job):
    """(job, seconds, None), or (job, None, the error) when its compile failed."""
    try:
        return job, compile_job(*job[:3]), None
    except Exception as e:  # noqa: BLE001 -- reported by the command, naming the job
        return job, None, f"{type(e).__name__}: {e}"


def compile_all(todo, processes: int, say=None) -> float:
    """Run the jobs ``todo`` (of :func:`jobs`) in ``processes`` processes, calling ``say(line)`` as each ends;
    the wall seconds. A job that fails is raised as a RuntimeError naming it; an interrupt stops the workers at
    once (the pool is terminated on the way out)."""
    import multiprocessing

    start = time.perf_counter()
    try:
        context = multiprocessing.get_context("fork")
    except ValueError:  # pragma: no cover - Windows
        context = multiprocessing.get_context("spawn")
    with context.Pool(processes, initializer=_worker_init) as pool:
        for done, (job, seconds, error) in enumerate(pool.imap_unordered(_compile_in_worker, todo), 1):
            if error is not None:
                raise RuntimeError(f"compiling {_label(*job[:3])} failed: {error}")
            if say is not None:
                say(f"[{done}/{len(todo)}] {_label(*job[:3])}: {seconds:.1f} s")
    return time.perf_counter() - start


def run(args) -> int:
    if args.jobs is not None and args.jobs < 1:
        raise SoarobotError(f"--jobs must be ≥ 1, got {args.jobs}")
    if args.background:
        return _background(args)
    todo = jobs(args.plant, args.preset, args.only)
    if not todo:
        raise SoarobotError("nothing to compile: the industrial preset's parts are the MuJoCo plant's (--plant mujoco)")
    processes = min(args.jobs or os.cpu_count() or 1, len(todo))
    from ..foundation import warmup

    warmup.listen(None if args.quiet else "soarobot compile")
    try:
        estimate = sum(j[3] for j in todo) / processes
        # says every few seconds how long it has taken, and each loop as it is done
        with warmup.compiling(
            f"{len(todo)} loops in {processes} processes, up to ~{estimate:.0f} s with an empty cache, about a "
            "second each for what is cached already"
        ):
            compile_all(todo, processes, warmup.announce)
    finally:
        warmup.listen(None)
    if not args.quiet:
        print("soarobot compile: later runs load these kernels from numba's cache", file=sys.stderr)
    return 0


def _lock_path() -> str:
    """One lock file per user and numba cache (NUMBA_CACHE_DIR, or the cache next to this installation)."""
    import hashlib

    key = os.environ.get("NUMBA_CACHE_DIR") or os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    uid = os.getuid() if hasattr(os, "getuid") else 0
    return os.path.join(
        tempfile.gettempdir(), f"soarobot-compile-{uid}-{hashlib.sha1(key.encode()).hexdigest()[:10]}.lock"
    )


def _background(args) -> int:
    """The compile started by :func:`start_background`: low priority, and none if another one is running."""
    import fcntl

    with open(_lock_path(), "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return 0  # another background compile holds it
        if hasattr(os, "nice"):
            os.nice(10)
        todo = jobs(args.plant, args.preset)
        wall = compile_all(todo, min(args.jobs or os.cpu_count() or 1, len(todo)), print)
        print(f"done in {wall:.1f} s", flush=True)
    return 0


def start_background(command: str) -> None:
    """After ``command`` compiled kernels for its first run: start ``soarobot compile --background`` in its own
    session (it outlives the command), so that the other controllers' loops are in the cache by the time they
    are first run, and say so on stderr. Only when stderr is a terminal or SOAROBOT_BACKGROUND_COMPILE is "1"
    (not when it is "0"); nothing where processes cannot be locked (Windows), or while another one runs."""
    import subprocess

    wanted = os.environ.get(BACKGROUND)
    watched = getattr(sys.stderr, "isatty", lambda: False)()
    if wanted == "0" or not hasattr(os, "setsid") or (wanted != "1" and not watched):
        return
    import fcntl

    log = os.path.join(tempfile.gettempdir(), os.path.basename(_lock_path())[:-5] + ".log")
    try:
        with open(_lock_path(), "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # free: none is running
        with open(log, "w") as out:
            child = subprocess.Popen(
                [sys.executable, "-m", "soarobot", "compile", "--quiet", "--background"],
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
    except OSError:  # one is running, or the temporary folder is not writable: the command's own run is done
        return
    estimate = sum(j[3] for j in jobs()) / (os.cpu_count() or 1)
    print(
        f"soarobot {command}: compiling the other controllers' loops in the background for later runs (pid "
        f"{child.pid}, up to ~{estimate:.0f} s at low priority; log {log}; {BACKGROUND}=0 turns this off)",
        file=sys.stderr,
        flush=True,
    )
