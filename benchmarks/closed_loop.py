"""The closed loop on the MuJoCo RK4 plant (the study's default), per controller, and the first run's compile.

    python benchmarks/closed_loop.py [--repeat 5] > benchmarks/closed-loop.txt
    python benchmarks/closed_loop.py --against OTHER/src [--repeat 7]
    python benchmarks/closed_loop.py --cold [--against OTHER/src] [--study]
    python benchmarks/closed_loop.py --saturation [--repeat 5]
    python benchmarks/closed_loop.py --full [--against OTHER/src] [--terms] [--repeat 5]

Profile (default). ``run_scenario(law, "joint-sine", 1.5, 10.0)``, thread CPU time: in each of ``--repeat``
rounds every law runs once and each part below is replayed once on that run's record, the laws and parts
taking turns; the minimum over the rounds is kept. Per control period, side by side:

- run: the whole run_scenario (set-up, trajectory, loop, tip poses of the record);
- loop: the compiled loop alone (``CompiledLoop.run`` over all periods);
- MuJoCo: MuJoCo's own work, replayed in compiled code at the run's recorded states and torques on the run's
  mjModel/mjData: ``mj_step`` (for Craig's law, which reads the plant's q̈, the ``mj_forward`` after it, and
  the step after that without the position and velocity stages it computed, as the loop takes it);
- ours: loop − MuJoCo (the measurement, the law, saturation, the record and the glue around ``mj_step``);
- law: the law's compiled step alone, replayed at the recorded states.

For Craig's law, the terms its period needs besides the ones computed torque has, each replayed alone: the
mass regressor W, 𝓜̂ (composite rigid bodies), its Cholesky factorisation and solve, and m̂ into the model;
its floor is MuJoCo + those + one Newton–Euler pass.

Against (``--against`` alone): the whole run's thread CPU time and its x real time, for this source tree and
another (e.g. main's ``src``), each in a worker process of its own that stays warm; the trees and the laws
take turns, one run at a time, and the minimum over ``--repeat`` rounds is kept.

Saturation (``--saturation``): Craig's law (both regressors) and Slotine–Li under each saturation policy
("none", "freeze", "project"), on the default joint-sine (never clipped) and on the study's fast sinusoid
(clipped in about a fifth of the periods): the compiled loop and the law's step alone, per period.

Full vector (``--full``, with ``--against OTHER/src`` side by side): the full-vector laws on the study's
``payload-unknown`` (its job as the study builds it: the rated payload on the plant, the rated-load gains, Γ by
the study's rule), and computed torque on the same plant beside them. Per law, in a warm worker process per tree
(trees and laws taking turns, thread CPU time, min over ``--repeat`` rounds): the period without the run's fixed
costs (a 10 s run less a 2 s one, per period, as ``soarobot bench``), divided by the plant's own free-motion
``mj_step`` (``bench.suite.free_step``, the same process), the law's step replayed alone at the 10 s run's
states, and the 10 s run's x real time. With ``--terms`` (this tree only): the terms of the full-vector
laws' period replayed alone at the recorded states.

Cold (``--cold``): ``soarobot simulate --controller LAW`` (default scenario, with its figures) per law, each
in a fresh process with an empty numba cache (a new ``NUMBA_CACHE_DIR``), then again warm from that cache; and
with ``--study`` a fresh-install ``soarobot study`` likewise. Wall time. ``--against`` a second source tree
(e.g. an older commit's ``src``) measures it in the same turns, alternating.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from numba import njit

from soarobot.simulation import loop as loop_mod
from soarobot.control import consistent as _consistent
from soarobot.control.base import cholesky_solve as _cholesky_solve
from soarobot.control.registry import law_step, law_work
from soarobot.recursions.dynamics import crba_data as _crba_data
from soarobot.recursions.dynamics import crba_in as _crba_in
from soarobot.recursions.dynamics import mass_regressor_kernel as _mass_regressor
from soarobot.recursions.dynamics import rnea_data as _rnea_data
from soarobot.recursions.dynamics import rnea_in as _rnea_in
from soarobot.recursions.kinematics import with_masses as _with_masses
from soarobot.foundation.mujoco_compat import c_functions, mj_call
from soarobot import run_scenario

LAWS = ("ctc", "slotine-li", "pdg", "act")
DURATION = 10.0


def _capture():
    """Wrap CompiledLoop.run to sum the thread CPU time spent in it and keep the last loop object."""
    spent, last = [0.0], {}
    run = loop_mod.CompiledLoop.run

    def timed(self, k0, k1):
        last["loop"] = self
        t = time.thread_time()
        try:
            return run(self, k0, k1)
        finally:
            spent[0] += time.thread_time() - t

    loop_mod.CompiledLoop.run = timed
    return spent, last


@njit(cache=False)
def _mujoco_replay(mj, mj_step, mj_forward, step_parts, Q, QD, U, call):
    """Set joint state and motor controls from the record, then (if ``call``) MuJoCo's period as the compiled
    loop takes it: ``loop._mujoco_steps`` (the first step in its parts when the plant tracks q̈), and
    mj_forward when the plant tracks q̈."""
    n = Q.shape[1]
    skip_first = mj.track and step_parts[0] != 0
    for k in range(Q.shape[0]):
        for i in range(n):
            mj.qpos[mj.qadr[i]], mj.qvel[mj.dadr[i]] = Q[k, i], QD[k, i]
            mj.ctrl[mj.act[i]] = U[k, i] / mj.gear[i]
        if call:
            loop_mod._mujoco_steps(
                mj.model, mj.data, mj.steps, skip_first, mj.bad, mj.warnings, mj_step, mj_forward, step_parts
            )
            if mj.track:
                mj_call(mj_forward, mj.model, mj.data)


@njit(cache=False)
def _law_replay(s, Q, QD, QDD, D, DD, DDD):
    """The law's compiled step alone at each recorded state (the law found by its state's type, as the loop
    finds it: soarobot.control.registry)."""
    w = law_work(s)
    ok = True
    for k in range(Q.shape[0]):
        ok &= law_step(s, w, Q[k], QD[k], QDD[k], D[k], DD[k], DDD[k])
    return ok


@njit(cache=False)
def _craig_terms(part, model0, model, m_hat, Q, QD, QDD):
    """One of Craig's per-period terms alone at each recorded state: 0 the mass regressor, 1 𝓜̂, 2 𝓜̂ and its
    Cholesky solve, 3 m̂ into the model, 4 one Newton–Euler pass."""
    n = Q.shape[1]
    W, M, v, tau = np.empty((n, n)), np.empty((n, n)), np.empty(n), np.empty(n)
    rd, cd = _rnea_data(n), _crba_data(n)
    x = 0.0
    for k in range(Q.shape[0]):
        if part == 0:
            _mass_regressor(model, Q[k], QD[k], QD[k], QDD[k], W)
            x += W[0, 0]
        elif part == 1:
            _crba_in(model, cd, Q[k], M)
            x += M[0, 0]
        elif part == 2:
            _crba_in(model, cd, Q[k], M)
            for i in range(n):
                v[i] = QD[k, i]
            _cholesky_solve(M, v)
            x += v[0]
        elif part == 3:
            _with_masses(model0, m_hat, model)
            x += model[0, 0]
        else:
            _rnea_in(model, rd, Q[k], QD[k], QDD[k], tau)
            x += tau[0]
    return x


def _once(f, *args) -> float:
    """Thread CPU time (s) of one call f(*args)."""
    t = time.thread_time()
    f(*args)
    return time.thread_time() - t


def _replays(law, r, cl, mj_step, mj_forward):
    """The replays of one run: {part: (function, args)}, MuJoCo with and without its calls, the law, and for
    Craig's law each of its terms."""
    mj = cl.physics
    Q, QD = np.ascontiguousarray(r.q), np.ascontiguousarray(r.qd)
    U = np.clip(r.tau, -cl.plant.limits, cl.plant.limits)
    QDD = np.ascontiguousarray(np.gradient(r.qd, r.time, axis=0))
    D, DD, DDD = (np.ascontiguousarray(a) for a in (r.q_des, r.qd_des, r.qdd_des))
    s = cl.controller.state
    parts = {
        "mujoco": (_mujoco_replay, (mj, mj_step, mj_forward, cl.step_parts, Q, QD, U, True)),
        "mujoco glue": (_mujoco_replay, (mj, mj_step, mj_forward, cl.step_parts, Q, QD, U, False)),
        "law": (_law_replay, (s, Q, QD, QDD, D, DD, DDD)),
    }
    if law == "act":
        for part in range(5):
            parts[part] = (_craig_terms, (part, s.model0, s.model.copy(), s.m_hat.copy(), Q, QD, QDD))
    return parts


def profile(repeat: int) -> None:
    """Every part measured once per round, the laws and parts taking turns, the minimum over the rounds kept:
    this machine's speed drifts by tens of per cent within a minute, which a part measured apart would catch."""
    spent, last = _capture()
    mj_step, mj_forward = c_functions()
    best = {}

    def keep(key, sec):
        best[key] = min(best.get(key, np.inf), sec)

    for law in LAWS:  # warm-up: the cached kernels loaded, the replays compiled
        run_scenario(law, "joint-sine", 1.5, 1.0)
        for f, args in _replays(
            law, run_scenario(law, "joint-sine", 1.5, 0.1), last["loop"], mj_step, mj_forward
        ).values():
            f(*args)
    load0 = os.getloadavg()
    for _ in range(repeat):
        for law in LAWS:
            spent[0] = 0.0
            t = time.thread_time()
            r = run_scenario(law, "joint-sine", 1.5, DURATION)
            keep((law, "run"), time.thread_time() - t)
            keep((law, "loop"), spent[0])
            assert r.config["loop"] == "compiled", r.config["loop"]
            for part, (f, args) in _replays(law, r, last["loop"], mj_step, mj_forward).items():
                keep((law, part), _once(f, *args))
    load1 = os.getloadavg()
    N = int(round(DURATION / 1e-3))
    us = lambda key: best[key] / N * 1e6  # noqa: E731
    print(
        f"# python benchmarks/closed_loop.py --repeat {repeat}; load average (1 min) before {load0[0]:.2f}, "
        f"after {load1[0]:.2f}"
    )
    print(
        f"# MuJoCo RK4 plant, joint-sine, masses x1.5, {DURATION:g} s ({N} periods); thread CPU time, min over "
        f"{repeat} rounds (each part once a round, laws and parts taking turns); us per control period"
    )
    print(
        f"{'law':12s} {'x real time':>11s} {'run':>7s} {'loop':>7s} {'MuJoCo':>7s} {'ours':>7s} {'law':>7s} "
        f"{'ours - law':>10s}"
    )
    for law in LAWS:
        mujoco = us((law, "mujoco")) - us((law, "mujoco glue"))
        ours = us((law, "loop")) - mujoco
        print(
            f"{law:12s} {DURATION / best[(law, 'run')]:11.1f} {us((law, 'run')):7.2f} {us((law, 'loop')):7.2f} "
            f"{mujoco:7.2f} {ours:7.2f} {us((law, 'law')):7.2f} {ours - us((law, 'law')):10.2f}"
        )
    names = ("mass regressor W", "M^ (CRBA)", "M^ + Cholesky solve", "m^ into the model", "Newton-Euler pass")
    print("# Craig's law (act): its terms alone, us per period")
    for part, name in enumerate(names):
        print(f"#   {name:22s} {us(('act', part)):6.2f}")
    mujoco = us(("act", "mujoco")) - us(("act", "mujoco glue"))
    floor = mujoco + sum(us(("act", part)) for part in (0, 2, 3, 4))
    print(
        f"#   floor: MuJoCo (mj_forward + the next mj_step without the stages it computed) + W + M^ and its solve + "
        f"m^ into the model + Newton-Euler = "
        f"{floor:.2f} us a period, {1e3 / floor:.1f}x real time at most (measured: "
        f"{DURATION / best[('act', 'run')]:.1f}x)"
    )


# the study's joint-sine-fast (scenarios.toml), on which every law saturates in about a fifth of the periods
FAST = {"offset": [0.0, 0.3, -0.3, 0.0, 0.6, 0.0], "amplitude": [0.22, 0.2, 0.2, 0.34, 0.27, 0.43], "frequency": 1.2}
POLICY_LAWS = (("act", ()), ("act", (("regressor", "thesis"),)), ("slotine-li", ()))


def saturation(repeat: int) -> None:
    """The adaptive laws' saturation policies (soarobot.control.base.SATURATION) on and off: per law, policy and
    trajectory (the default joint-sine, never clipped, and the study's fast one, clipped in about a fifth of the
    periods), the compiled loop alone and the law's step replayed alone at the run's recorded states, us per
    period; min over the rounds, laws, policies and trajectories taking turns."""
    spent, last = _capture()
    mj_step, mj_forward = c_functions()
    cases = [
        (law, params, policy, traj)
        for law, params in POLICY_LAWS
        for policy in ("none", "freeze", "project")
        if not (policy == "project" and params)
        for traj in ("joint-sine", "fast")
    ]

    def run(law, params, policy, traj, duration):
        return run_scenario(
            law,
            "joint-sine",
            1.5,
            duration,
            controller_params={**dict(params), "saturation": policy},
            trajectory_params=FAST if traj == "fast" else {},
        )

    for case in cases:  # warm-up
        run(*case, 0.1)
        f, args = _replays(case[0], run(*case, 0.1), last["loop"], mj_step, mj_forward)["law"]
        f(*args)
    best, share = {}, {}
    load0 = os.getloadavg()
    for _ in range(repeat):
        for case in cases:
            spent[0] = 0.0
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = run(*case, DURATION)
            assert r.config["loop"] == "compiled", r.config["loop"]
            share[case] = 100 * r.saturated.any(axis=1).mean()
            f, args = _replays(case[0], r, last["loop"], mj_step, mj_forward)["law"]
            for part, sec in (("loop", spent[0]), ("law", _once(f, *args))):
                best[case, part] = min(best.get((case, part), np.inf), sec)
    load1 = os.getloadavg()
    N = int(round(DURATION / 1e-3))
    print(
        f"# python benchmarks/closed_loop.py --saturation --repeat {repeat}; load average (1 min) before "
        f"{load0[0]:.2f}, after {load1[0]:.2f}"
    )
    print(
        f"# MuJoCo RK4 plant, masses x1.5, {DURATION:g} s ({N} periods); thread CPU time, min over {repeat} rounds; "
        "us per control period"
    )
    print(f"{'law':20s} {'trajectory':11s} {'saturation':10s} {'clipped %':>9s} {'loop':>7s} {'law':>7s}")
    for case in cases:
        law, params, policy, traj = case
        name = law + ("-thesis" if params else "")
        print(
            f"{name:20s} {traj:11s} {policy:10s} {share[case]:9.1f} {best[case, 'loop'] / N * 1e6:7.2f} "
            f"{best[case, 'law'] / N * 1e6:7.2f}"
        )


_WORKER = """
import sys, time, warnings
warnings.simplefilter("ignore")
from soarobot import run_scenario
for line in sys.stdin:
    law, duration = line.split()
    t = time.thread_time()
    r = run_scenario(law, "joint-sine", 1.5, float(duration))
    t = time.thread_time() - t
    assert r.config["loop"] == "compiled", r.config["loop"]
    print(t, flush=True)
"""


def _in_workers(trees, script: str, laws, warm: float, repeat: int, measure) -> tuple:
    """A warm worker process per tree (label, src) running ``script`` (a request "law duration" a line on stdin,
    the numbers of its answer a line on stdout): each tree runs ``warm`` s once per law, then ``repeat`` rounds
    of ``measure(ask, label, law)`` (``ask(duration)``: that worker's answer), trees and laws taking turns.
    Returns the load averages before and after the rounds."""
    workers = []
    for label, src in trees:
        env = dict(os.environ, PYTHONPATH=str(src), MPLBACKEND="Agg")
        cmd = [sys.executable, "-c", script]
        workers.append(
            (label, subprocess.Popen(cmd, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True))
        )

    def ask(worker, law, duration) -> list:
        worker.stdin.write(f"{law} {duration}\n")
        worker.stdin.flush()
        return [float(x) for x in worker.stdout.readline().split()]

    try:
        for _, w in workers:  # warm-up: cached kernels loaded, caches filled
            for law in laws:
                ask(w, law, warm)
        load0 = os.getloadavg()
        for _ in range(repeat):
            for law in laws:
                for label, w in workers:
                    measure(lambda d, w=w, law=law: ask(w, law, d), label, law)
        load1 = os.getloadavg()
    finally:
        for _, w in workers:
            w.stdin.close()
            w.wait()
    return load0, load1


def against(trees, repeat: int) -> None:
    """Whole runs side by side: each tree's warm worker process runs one run at a time, trees and laws taking
    turns; the minimum thread CPU time over the rounds."""
    best = {}

    def measure(ask, label, law):
        best[(label, law)] = min(best.get((label, law), np.inf), ask(DURATION)[0])

    load0, load1 = _in_workers(trees, _WORKER, LAWS, 1.0, repeat, measure)
    print(
        f"# python benchmarks/closed_loop.py --against {trees[1][1]} --repeat {repeat}; load average (1 min) "
        f"before {load0[0]:.2f}, after {load1[0]:.2f}"
    )
    print(
        f"# run_scenario(law, 'joint-sine', 1.5, {DURATION:g}) on the MuJoCo RK4 plant, whole run, thread CPU time, "
        f"min over {repeat} rounds (trees and laws taking turns, each tree in its own warm process)"
    )
    print(
        f"{'law':12s} "
        + " ".join(f"{label + ' x real time':>20s} {label + ' ms':>10s}" for label, _ in trees)
        + f" {'ratio':>7s}"
    )
    for law in LAWS:
        cells = [best[(label, law)] for label, _ in trees]
        print(
            f"{law:12s} "
            + " ".join(f"{DURATION / c:20.1f} {c * 1e3:10.1f}" for c in cells)
            + f" {cells[1] / cells[0]:7.3f}"
        )


FULL_LAWS = ("ctc", "slotine-li-full", "craig-full", "slotine-li-payload-friction")
_FULL_SETUP = """
import sys, tempfile, time, warnings
import numpy as np
from numba import njit
warnings.simplefilter("ignore")
from soarobot.bench.suite import free_step
from soarobot.control.registry import law_step, law_work
from soarobot.model.robots import load_robot
from soarobot.simulation.scenario import controller_model, make_trajectory
from soarobot.simulation.simulator import simulate
from soarobot.study import uncertain as un
from soarobot.study.runner import _job_spec, preflight
from soarobot.study.scenarios import load_config

CONFIG = preflight(load_config(only=["payload-unknown"], group=None))
NOMINAL, FOLDER = load_robot("irb6620"), tempfile.mkdtemp()


@njit(cache=False)
def replay(s, Q, QD, QDD, D, DD, DDD):
    w = law_work(s)
    ok = 0
    for k in range(Q.shape[0]):
        ok += law_step(s, w, Q[k], QD[k], QDD[k], D[k], DD[k], DDD[k])
    return ok


def setup(controller):
    spec = _job_spec(CONFIG, CONFIG.scenarios[0], controller)
    run, truth = spec["run"], spec["truth"]
    plant = un.plant_for(un.true_robot(NOMINAL, truth), truth, FOLDER, run)
    model = controller_model(NOMINAL, spec["mass_factor"], run.get("model"), run.get("tip_link"), None)
    c = un.make_law(spec["law"], model, spec["controller_params"], plant.control_dt)
    return c, make_trajectory(spec["trajectory"], NOMINAL, spec["duration"], **spec["trajectory_params"]), plant


def recorded(controller, duration):
    c, traj, plant = setup(controller)
    t = time.thread_time()
    r = simulate(c, traj, plant, duration, allow_unstable=True)
    t = time.thread_time() - t
    assert r.config["loop"] == "compiled", r.config["loop"]
    A = [np.ascontiguousarray(a) for a in (r.q, r.qd, np.gradient(r.qd, r.time, axis=0), r.q_des, r.qd_des, r.qdd_des)]
    return t, c, plant, A


def job(controller, duration):
    t, c, plant, A = recorded(controller, duration)
    if duration < 5.0:
        return t, 0.0, 0.0
    c.reset(A[0][0], A[1][0])
    replay(c.state, *A)
    c.reset(A[0][0], A[1][0])
    t1 = time.thread_time()
    replay(c.state, *A)
    return t, time.thread_time() - t1, free_step(plant)
"""
_FULL_WORKER = (
    _FULL_SETUP
    + """
for line in sys.stdin:
    law, duration = line.split()
    print(*job(law, float(duration)), flush=True)
"""
)


def full(trees, repeat: int, terms: bool) -> None:
    """The full-vector laws' period, side by side for each tree (label, src): module docstring."""
    best = {}
    keep = lambda key, x: best.__setitem__(key, min(best.get(key, np.inf), x))  # noqa: E731

    def measure(ask, label, law):
        t10, step, free = ask(10.0)
        keep((label, law, 10), t10)
        keep((label, law, "law"), step)
        keep((label, "free"), free)
        keep((label, law, 2), ask(2.0)[0])

    load0, load1 = _in_workers(trees, _FULL_WORKER, FULL_LAWS, 5.0, repeat, measure)
    against = f" --against {trees[1][1]}" if len(trees) > 1 else ""
    print(
        f"# python benchmarks/closed_loop.py --full{against} --repeat {repeat}; load average (1 min) before "
        f"{load0[0]:.2f}, after {load1[0]:.2f}"
    )
    print(
        "# study scenario payload-unknown (MuJoCo RK4 plant with the rated payload, rated-load gains, rule's gamma); "
        f"thread CPU time, min over {repeat} rounds (trees and laws taking turns, each tree in its own warm process)"
    )
    print("# period: (10 s run - 2 s run) / 8000; free: the plant's free-motion mj_step; law: its step replayed alone")
    print(
        f"{'law':28s} {'tree':8s} {'period us':>9s} {'/ free':>7s} {'law us':>7s} {'x real time':>11s} {'free us':>7s}"
    )
    for law in FULL_LAWS:
        for label, _ in trees:
            period = (best[(label, law, 10)] - best[(label, law, 2)]) / 8000
            free = best[(label, "free")]
            print(
                f"{law:28s} {label:8s} {period * 1e6:9.2f} {period / free:7.2f} {best[(label, law, 'law')] / 1e4 * 1e6:7.2f} "
                f"{10.0 / best[(label, law, 10)]:11.1f} {free * 1e6:7.2f}"
            )
    if terms:
        full_terms(repeat)


@njit(cache=False)
def _full_term(part, s, w, A, V, DIR, HIST, pi):
    """One term of a full-vector law's period alone at each recorded state: 0 the regressor at the law's first
    arguments, 1 the regressor again at a new q̈ (_full_again), 2 w = Yᵀ v, 3 the bodies' steps at the recorded
    π̂ and directions, 4 𝓜̂, 5 𝓜̂ and its Cholesky solve, 6 Y π̂."""
    Q, QD, QDD, D, DD, DDD = A
    R1, R2 = (QD, QDD) if s.craig else (DD, DDD)  # Slotine–Li's q̇_r, q̈_r are near q̇_des, q̈_des: the cost is alike
    x = 0.0
    for k in range(1, Q.shape[0]):
        if part == 0:
            _consistent._full_in(s.table, Q[k], QD[k], R1[k], R2[k], s.g, _consistent._COLUMNS, s.eps, w.Y, w.regressor)
        elif part == 1:
            _consistent._full_again(
                s.table, Q[k], QD[k], R1[k], DDD[k], s.g, _consistent._COLUMNS, s.eps, w.Y, w.regressor
            )
        elif part == 2:
            _consistent._transposed_times(w.Y, V[k], w.w)
        elif part == 3:
            for i in range(pi.shape[0]):
                pi[i] = HIST[k - 1, i]
            _consistent._bodies_step(
                pi, DIR[k], s.bodies, w.ref, s.rate, _consistent.KAPPA, w.lanes, w.barrier, s.failed
            )
        elif part == 4:
            _consistent._mass_matrix(s, w.mass, Q[k], w.mass.M)
        elif part == 5:
            _consistent._mass_matrix(s, w.mass, Q[k], w.mass.M)
            v = w.rows[1]
            v[:] = V[k]
            _cholesky_solve(w.mass.M, v)
            x += v[0]
        else:
            for i in range(Q.shape[1]):
                y = 0.0
                for c in range(s.pi_hat.shape[0]):
                    y += w.Y[i, c] * s.pi_hat[c]
                x += y
        x += w.Y[0, 0]
    return x


@njit(cache=False)
def _directions(s, w, A, V, DIR):
    """Yᵀ v at each recorded state (the update's direction, not timed)."""
    Q, QD, QDD, D, DD, DDD = A
    R1, R2 = (QD, QDD) if s.craig else (DD, DDD)
    for k in range(Q.shape[0]):
        _consistent._full_in(s.table, Q[k], QD[k], R1[k], R2[k], s.g, _consistent._COLUMNS, s.eps, w.Y, w.regressor)
        _consistent._transposed_times(w.Y, V[k], DIR[k])


def full_terms(repeat: int) -> None:
    """The terms of the full-vector laws' period (this tree), each replayed alone at a 10 s run's recorded states
    and estimates: thread CPU time, min over ``repeat``, µs per period."""
    ns: dict = {}
    exec(_FULL_SETUP, ns)  # noqa: S102 - the worker's set-up, run here on this tree
    names = ("regressor", "regressor again", "Y^T v", "bodies' steps", "M^", "M^ + Cholesky solve", "Y pi")
    print("# the terms alone at the 10 s run's states, us per period (min over the rounds)")
    for law in ("slotine-li-full", "craig-full"):
        _, c, _, A = ns["recorded"](law, 10.0)
        s, w, (Q, QD, _, D, DD, _) = c.state, _consistent.views(c.state, _consistent.work(c.state)), A
        V = 0.25 * (D - Q) + 0.5 * (DD - QD) if s.craig else (DD - QD) + s.lam * (D - Q)
        DIR, HIST = np.zeros((len(Q), s.pi_hat.shape[0])), np.ascontiguousarray(np.array(c.history))
        _directions(s, w, tuple(A), V, DIR)
        cells = []
        for part in range(len(names)):
            args = (part, s, w, tuple(A), V, DIR, HIST, s.pi_hat.copy())
            _full_term(*args)
            cells.append(min(_once(_full_term, *args) for _ in range(repeat)) / (len(Q) - 1) * 1e6)
        print(f"#   {law} ({len(s.bodies)} bodies): " + ", ".join(f"{n} {t:.2f}" for n, t in zip(names, cells)))


def _timed(cmd, env) -> float:
    t = time.perf_counter()
    done = subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{done.stderr}")
    return time.perf_counter() - t


def cold(trees, study: bool) -> None:
    """Cold and warm wall times of the first runs, for each source tree (label, path) in turn."""
    soarobot = [sys.executable, "-c", "import sys; from soarobot.cli import main; sys.exit(main())"]
    commands = [(f"simulate --controller {law}", ["simulate", "--controller", law]) for law in LAWS]
    if study:
        commands.append(("study", ["study"]))
    against = f" --against {trees[1][1]}" if len(trees) > 1 else ""
    print(
        f"# python benchmarks/closed_loop.py --cold{against}{' --study' if study else ''}; wall time (s), each cold "
        "run in a fresh process with an empty numba cache (NUMBA_CACHE_DIR), then warm from it"
    )
    print(f"# load average (1 min) at start {os.getloadavg()[0]:.2f}")
    print(f"{'command':34s} " + " ".join(f"{label + ' cold':>14s} {label + ' warm':>14s}" for label, _ in trees))
    for name, args in commands:
        cells = []
        for label, src in trees:
            with tempfile.TemporaryDirectory() as tmp:
                env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(Path(tmp) / "numba"), MPLBACKEND="Agg")
                cmd = soarobot + args + ["--out", str(Path(tmp) / "out"), "--force"]
                cells.append((_timed(cmd, env), _timed(cmd, env)))
        print(
            f"{name:34s} " + " ".join(f"{c:14.1f} {w:14.1f}" for c, w in cells) + f"   load {os.getloadavg()[0]:.2f}",
            flush=True,
        )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cold", action="store_true", help="the first runs' compile: cold and warm wall times")
    ap.add_argument(
        "--against",
        help="a second source tree to measure in the same turns (whole runs, or with --cold the first runs)",
    )
    ap.add_argument("--study", action="store_true", help="with --cold: also a fresh-install soarobot study")
    ap.add_argument("--saturation", action="store_true", help="the adaptive laws' saturation policies on and off")
    ap.add_argument("--full", action="store_true", help="the full-vector laws on payload-unknown (with --against)")
    ap.add_argument("--terms", action="store_true", help="with --full: the terms of their period replayed alone")
    args = ap.parse_args()
    here = Path(loop_mod.__file__).resolve().parents[2]
    if args.full:
        full(
            [("this", here)] + ([("against", Path(args.against).resolve())] if args.against else []),
            args.repeat,
            args.terms,
        )
    elif args.saturation:
        saturation(args.repeat)
    elif args.cold:
        trees = [("this", here)] + ([("against", Path(args.against).resolve())] if args.against else [])
        cold(trees, args.study)
    elif args.against:
        against(
            [("this", Path(loop_mod.__file__).resolve().parents[2]), ("against", Path(args.against).resolve())],
            args.repeat,
        )
    else:
        profile(args.repeat)


if __name__ == "__main__":
    main()
