"""`soarobot bench`: the SOA recursions against Pinocchio, timed side by side in one run.

Sections (each prints both sides and the ratio SOA/Pinocchio; below 1 SOA is faster):

- per call from Python on one robot (default the IRB 6620) at the same q, q̇, q̈: inverse dynamics
  (``pin.rnea``), mass matrix (``pin.crba``), bias forces (``pin.nonLinearEffects``), forward dynamics
  (``pin.aba``), tip Jacobian (``pin.computeFrameJacobian``), mass regressor (``pin.computeJointTorqueRegressor``
  times the fixed 10n×n matrix that maps link masses to inertial parameters, which is the same quantity), the
  full 10n-column regressor (:mod:`soarobot.recursions.regressors`, ``pin.computeJointTorqueRegressor`` itself);
- batched: N states in one call against a Python loop over Pinocchio (and over our single calls);
- scaling: revolute chains of n = 6 … 200 joints, cost against n and the fitted exponent of t ∝ nᵖ, with
  the dense operator form of the thesis (:func:`soarobot.recursions.dynamics.operators`) beside the recursions;
- controller step: one control period of computed torque and Craig's adaptive computed torque
  (:mod:`soarobot.control`) against the same laws written with Pinocchio calls, and Slotine–Li;
- closed loop: the wall time of a whole scenario at 1 kHz (:func:`soarobot.simulation.scenario.run_scenario`), the
  loop compiled or in Python, on the MuJoCo plant (RK4, Euler, implicitfast) and the SOA plant, beside the
  plant's physics alone;
- start-up: a fresh process with an empty numba cache (compilation), one with the cache filled, and the
  steady-state cost of the same calls.

Every time is the best of several repeats of a loop long enough to be measured, SOA and Pinocchio
alternating, so that another process taking the CPU for a while slows both sides alike and the minimum
finds the undisturbed run. The machine (CPU, cores, versions, load average) is reported with the results.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import textwrap
import time
import warnings
import timeit
from importlib import metadata

import numpy as np
from ..foundation._numba import njit

from ..foundation.errors import SoarobotWarning
from ..foundation.mujoco_compat import mj_call
from ..plant.base import soa_advance as _soa_advance

SCALING_N = (6, 12, 25, 50, 100, 200)
SCALING_N_QUICK = (6, 25, 100)
DENSE_MAX_N = 100  # the dense operators are 6n×6n; beyond this one call takes seconds
DENSE_MAX_N_QUICK = 50
# The fit that judges O(n) leaves out the smallest chains, where the fixed cost of a call from Python
# (argument checks, the dispatcher) is most of the time: it would pull the exponent down.
FIT_FROM_N = 25


# ---------------------------------------------------------------------------------------------------------
# timing
# ---------------------------------------------------------------------------------------------------------
def _loops(fn, target: float) -> int:
    """How many calls make one timed loop of about ``target`` seconds (after two calls that compile or
    load the kernels and warm the caches)."""
    fn()
    fn()
    number = 1
    while True:
        t = timeit.timeit(fn, number=number)
        if t >= target / 4 or number >= 1 << 22:
            return max(1, int(number * target / max(t, 1e-9)))
        number *= 4


def paired(fns: dict, repeat: int, target: float = 0.02) -> dict:
    """Seconds per call of each function: best of ``repeat`` loops, the functions taking turns."""
    loops = {k: _loops(f, target) for k, f in fns.items()}
    best = {k: float("inf") for k in fns}
    for _ in range(repeat):
        for k, f in fns.items():
            best[k] = min(best[k], timeit.timeit(f, number=loops[k]) / loops[k])
    return best


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


# ---------------------------------------------------------------------------------------------------------
# the machine
# ---------------------------------------------------------------------------------------------------------
def machine() -> dict:
    """The run's machine for the benchmark record: the run-folder description plus threads, versions, load."""
    import numba

    from ..foundation.runs import machine as runs_machine

    def version(dist):
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return None

    def commit():
        """The git commit of the soarobot sources, when they are a git checkout (None otherwise)."""
        try:
            out = subprocess.run(
                ["git", "rev-parse", "--short", "HEAD"],
                cwd=os.path.dirname(__file__),
                capture_output=True,
                text=True,
                timeout=10,
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout.strip() or None if out.returncode == 0 else None

    affinity = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {
        "cpu": runs_machine()["cpu"] or platform.machine(),
        "logical_cpus": os.cpu_count(),
        "cpus_available": affinity,
        "numba_threads": numba.config.NUMBA_NUM_THREADS,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "versions": {d: version(d) for d in ("soarobot", "numpy", "numba", "pin", "mujoco")},
        "soarobot_commit": commit(),
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "date": time.strftime("%Y-%m-%d %H:%M:%S %z"),
    }


# ---------------------------------------------------------------------------------------------------------
# models
# ---------------------------------------------------------------------------------------------------------
def pinocchio_model(chain, tmp_dir: str):
    """Pinocchio's model of the chain, read from the URDF we write for it (the same numbers on both sides)."""
    from ..foundation.errors import SoarobotError
    from ..recursions.export import write_urdf
    from ..recursions.validate import pinocchio_model as from_urdf

    # a fixed name in the caller's private temporary folder: no name from the model becomes a path
    model, _ = from_urdf(write_urdf(chain, os.path.join(tmp_dir, "robot.urdf")), chain)
    if model.nq != chain.dof:
        raise SoarobotError(
            f"Pinocchio reads {chain.name!r} with nq = {model.nq}; the benchmark needs one coordinate "
            "per joint (give continuous joints position limits)"
        )
    return model


SCALING_CHAIN = "axes cycling z, y, x; links 1/n m long and 1/n kg, solid boxes; limits ±π"


def scaling_chain(n: int):
    """A revolute chain of n joints for the scaling section (SCALING_CHAIN): the whole arm 1 m long and
    1 kg, each link a solid box with its centre of mass mid-link."""
    from ..model.chain import SerialChain

    axes = [np.eye(3)[[2, 1, 0][k % 3]] for k in range(n)]
    length = 1.0 / n
    placements = np.tile(np.eye(4), (n, 1, 1))
    placements[1:, 0, 3] = length
    m = 1.0 / n
    a, b = length, 0.2 * length  # box length along x, square section
    box = m / 12.0 * np.diag([2 * b * b, a * a + b * b, a * a + b * b])
    tip = np.eye(4)
    tip[0, 3] = length
    return SerialChain.build(
        name=f"snake{n}",
        joint_names=[f"j{k + 1}" for k in range(n)],
        link_names=[f"l{k}" for k in range(n + 1)],
        joint_types=np.zeros(n, dtype=int),
        axes=axes,
        placements=placements,
        masses=np.full(n, m),
        coms=np.tile([length / 2, 0.0, 0.0], (n, 1)),
        inertias=np.tile(box, (n, 1, 1)),
        lower=np.full(n, -np.pi),
        upper=np.full(n, np.pi),
        tip=tip,
        tip_name="tip",
    )


def _state(chain, seed: int = 0):
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(chain.lower), chain.lower, -np.pi)
    hi = np.where(np.isfinite(chain.upper), chain.upper, np.pi)
    return rng.uniform(lo, hi), rng.normal(size=chain.dof), rng.normal(size=chain.dof)


# ---------------------------------------------------------------------------------------------------------
# sections
# ---------------------------------------------------------------------------------------------------------
def _timed(cases, repeat: int) -> list[dict]:
    """Each (label, Pinocchio's name, ours, Pinocchio's, conversion of ours) timed side by side (:func:`paired`),
    with the largest relative difference of the two results."""
    rows = []
    for label, pin_name, f_soa, f_pin, convert in cases:
        t = paired({"soa": f_soa, "pin": f_pin}, repeat)
        ours = f_soa()
        ours = convert(ours) if convert is not None else ours
        rows.append(
            {
                "quantity": label,
                "pinocchio": pin_name,
                "soa_us": t["soa"] * 1e6,
                "pin_us": t["pin"] * 1e6,
                "ratio": t["soa"] / t["pin"],
                "max_rel_diff": _rel(ours, f_pin()),
            }
        )
    return rows


def _out_calls(chain, q, qd, qdd) -> dict:
    """:func:`per_call`'s calls with ``out=``, by label; Pinocchio always returns its own data's arrays."""
    from ..recursions import dynamics as dyn
    from ..recursions import kinematics as kin

    n = chain.dof
    v, M, J = np.empty(n), np.empty((n, n)), np.empty((6, n))
    return {
        "inverse dynamics": lambda: dyn.inverse_dynamics(chain, q, qd, qdd, out=v),
        "mass matrix": lambda: dyn.mass_matrix(chain, q, out=M),
        "bias forces": lambda: dyn.bias_forces(chain, q, qd, out=v),
        "forward dynamics": lambda: dyn.forward_dynamics(chain, q, qd, qdd, out=v),
        "tip Jacobian": lambda: kin.jacobian(chain, q, out=J),
        "mass regressor": lambda: dyn.mass_regressor(chain, q, qd, qdd, out=M),
        "gravity torques": lambda: dyn.gravity_torques(chain, q, out=v),
    }


def per_call(chain, model, repeat: int) -> list[dict]:
    """SOA and Pinocchio on the same state, one call at a time from Python."""
    import pinocchio as pin

    from ..recursions import dynamics as dyn
    from ..recursions import kinematics as kin
    from ..recursions import regressors
    from ..model.spatial import to_pinocchio_order

    data = model.createData()
    q, qd, qdd = _state(chain)
    fid = model.getFrameId(chain.tip_name)
    D = _mass_parameters(chain)
    world = pin.LOCAL_WORLD_ALIGNED
    cases = [
        (
            "inverse dynamics",
            "rnea",
            lambda: dyn.inverse_dynamics(chain, q, qd, qdd),
            lambda: pin.rnea(model, data, q, qd, qdd),
            None,
        ),
        ("mass matrix", "crba", lambda: dyn.mass_matrix(chain, q), lambda: pin.crba(model, data, q), None),
        (
            "bias forces",
            "nonLinearEffects",
            lambda: dyn.bias_forces(chain, q, qd),
            lambda: pin.nonLinearEffects(model, data, q, qd),
            None,
        ),
        (
            "forward dynamics",
            "aba",
            lambda: dyn.forward_dynamics(chain, q, qd, qdd),
            lambda: pin.aba(model, data, q, qd, qdd),
            None,
        ),
        (
            "tip Jacobian",
            "computeFrameJacobian",
            lambda: kin.jacobian(chain, q),
            lambda: pin.computeFrameJacobian(model, data, q, fid, world),
            to_pinocchio_order,
        ),
        (
            "mass regressor",
            "computeJointTorqueRegressor @ D",
            lambda: dyn.mass_regressor(chain, q, qd, qdd),
            lambda: pin.computeJointTorqueRegressor(model, data, q, qd, qdd) @ D,
            None,
        ),
        (
            "full regressor",
            "computeJointTorqueRegressor",
            lambda: regressors.regressor(chain, q, qd, qdd),
            lambda: pin.computeJointTorqueRegressor(model, data, q, qd, qdd),
            None,
        ),
        (
            "gravity torques",
            "computeGeneralizedGravity",
            lambda: dyn.gravity_torques(chain, q),
            lambda: pin.computeGeneralizedGravity(model, data, q),
            None,
        ),
    ]
    outs = _out_calls(chain, q, qd, qdd)  # the same calls writing into the caller's arrays (out=)
    cases += [
        (label + " out=", pin_name, outs[label], f_pin, convert)
        for label, pin_name, _, f_pin, convert in cases
        if label in outs
    ]
    return _timed(cases, repeat)


def batched(chain, model, N: int, repeat: int) -> list[dict]:
    """One batched SOA call for N states against Python loops (Pinocchio, and our single calls)."""
    import pinocchio as pin

    from ..recursions import dynamics as dyn
    from ..recursions import regressors

    data = model.createData()
    rng = np.random.default_rng(1)
    lo = np.where(np.isfinite(chain.lower), chain.lower, -np.pi)
    hi = np.where(np.isfinite(chain.upper), chain.upper, np.pi)
    Q = rng.uniform(lo, hi, size=(N, chain.dof))
    QD, QDD = rng.normal(size=(N, chain.dof)), rng.normal(size=(N, chain.dof))
    cases = [
        (
            "inverse dynamics",
            lambda: dyn.inverse_dynamics_batch(chain, Q, QD, QDD),
            lambda: [pin.rnea(model, data, Q[i], QD[i], QDD[i]) for i in range(N)],
            lambda: [dyn.inverse_dynamics(chain, Q[i], QD[i], QDD[i]) for i in range(N)],
        ),
        (
            "mass matrix",
            lambda: dyn.mass_matrix_batch(chain, Q),
            lambda: [pin.crba(model, data, Q[i]).copy() for i in range(N)],
            lambda: [dyn.mass_matrix(chain, Q[i]) for i in range(N)],
        ),
        (
            "forward dynamics",
            lambda: dyn.forward_dynamics_batch(chain, Q, QD, QDD),
            lambda: [pin.aba(model, data, Q[i], QD[i], QDD[i]) for i in range(N)],
            lambda: [dyn.forward_dynamics(chain, Q[i], QD[i], QDD[i]) for i in range(N)],
        ),
        (
            "full regressor",
            lambda: regressors.regressor_batch(chain, Q, QD, QDD),
            lambda: [pin.computeJointTorqueRegressor(model, data, Q[i], QD[i], QDD[i]).copy() for i in range(N)],
            lambda: [regressors.regressor(chain, Q[i], QD[i], QDD[i]) for i in range(N)],
        ),
    ]
    rows = []
    for label, f_batch, f_pin, f_loop in cases:
        f_batch()  # the thread pool starts on the first parallel call
        t = paired({"batch": f_batch, "pin": f_pin, "loop": f_loop}, repeat, target=0.05)
        err = _rel(f_batch(), np.array(f_pin()))
        rows.append(
            {
                "quantity": label,
                "N": N,
                "soa_batch_ms": t["batch"] * 1e3,
                "pin_loop_ms": t["pin"] * 1e3,
                "soa_loop_ms": t["loop"] * 1e3,
                "speedup_vs_pin": t["pin"] / t["batch"],
                "max_rel_diff": err,
            }
        )
    return rows


def _mass_parameters(chain) -> np.ndarray:
    """The 10n×n matrix D with θ = D m: link masses to Pinocchio's inertial parameters (shape per kg fixed)."""
    D = np.zeros((10 * chain.dof, chain.dof))
    for k, th in enumerate(chain.inertial_parameters()):
        D[10 * k : 10 * k + 10, k] = th / th[0]
    return D


def controller_step(chain, model, repeat: int) -> list[dict]:
    """One control period of computed torque (eq. 4.13) and of Craig's adaptive computed torque (eqs.
    5.24–5.25, SOA mass regressor), against the same laws written with Pinocchio calls; Slotine–Li is SOA
    only (Pinocchio's regressor takes one velocity, the law needs q̇ and q̇_r)."""
    import pinocchio as pin

    from ..control import AdaptiveComputedTorque, ComputedTorque, SlotineLi

    data = model.createData()
    q, qd, qdd = _state(chain)
    q_d, qd_d, qdd_d = q + 0.01, qd - 0.02, qdd + 0.03
    ctc, act, sl = ComputedTorque(chain), AdaptiveComputedTorque(chain), SlotineLi(chain)
    for c in (ctc, act, sl):
        c.reset(q, qd)
    Kp, Kv, lim = 100.0, 20.0, chain.effort_limits
    base = [model.inertias[k + 1].copy() for k in range(chain.dof)]
    D = _mass_parameters(chain)
    phi = chain.masses.copy()
    gamma, dt, lo, hi = 500.0, act.dt, 0.1 * chain.masses, 10.0 * chain.masses

    def pin_ctc():
        v = qdd_d + Kv * (qd_d - qd) + Kp * (q_d - q)
        return np.clip(pin.rnea(model, data, q, qd, v), -lim, lim)

    def pin_act():
        W = pin.computeJointTorqueRegressor(model, data, q, qd, qdd) @ D
        x = np.linalg.solve(pin.crba(model, data, q), act.P2 * (q_d - q) + act.P3 * (qd_d - qd))
        phi[:] = np.clip(phi + dt * gamma * (W.T @ x), lo, hi)
        for k in range(chain.dof):  # the model at the new masses: inertia scaled with its mass
            f = phi[k] / chain.masses[k]
            model.inertias[k + 1] = pin.Inertia(f * base[k].mass, base[k].lever, f * base[k].inertia)
        v = qdd_d + Kv * (qd_d - qd) + Kp * (q_d - q)
        return np.clip(pin.rnea(model, data, q, qd, v), -lim, lim)

    rows = []
    for label, f_soa, f_pin in (
        ("computed torque", lambda: ctc.torque(q, qd, qdd, q_d, qd_d, qdd_d), pin_ctc),
        ("adaptive computed torque", lambda: act.torque(q, qd, qdd, q_d, qd_d, qdd_d), pin_act),
        ("Slotine-Li", lambda: sl.torque(q, qd, qdd, q_d, qd_d, qdd_d), None),
    ):
        fns = {"soa": f_soa} if f_pin is None else {"soa": f_soa, "pin": f_pin}
        t = paired(fns, repeat)
        rows.append(
            {
                "controller": label,
                "soa_us": t["soa"] * 1e6,
                "pin_us": t["pin"] * 1e6 if "pin" in t else None,
                "ratio": t["soa"] / t["pin"] if "pin" in t else None,
            }
        )
    for k in range(chain.dof):
        model.inertias[k + 1] = base[k]
    return rows


# (controller, plant, integrator, loop): "compiled" the one loop of all laws (the study's: bench runs within
# compile_laws_together), "own" each law's own compiled loop (simulate's), "python" the reference loop
CLOSED_LOOP_CASES = (
    ("ctc", "mujoco", "rk4", "compiled"),
    ("pdg", "mujoco", "rk4", "compiled"),
    ("ctc", "mujoco", "rk4", "python"),
    ("act", "mujoco", "rk4", "compiled"),
    ("slotine-li", "mujoco", "rk4", "compiled"),
    ("ctc", "mujoco", "rk4", "own"),
    ("pdg", "mujoco", "rk4", "own"),
    ("act", "mujoco", "rk4", "own"),
    ("slotine-li", "mujoco", "rk4", "own"),
    ("ctc", "mujoco", "euler", "compiled"),
    ("ctc", "mujoco", "implicitfast", "compiled"),
    ("act", "mujoco", "implicitfast", "compiled"),
    ("ctc", "soa", "rk4", "compiled"),
    ("ctc", "soa", "rk4", "python"),
    ("act", "soa", "rk4", "compiled"),
    ("slotine-li", "soa", "rk4", "compiled"),
    # the realistic plant (issue 28 item 5) beside the ideal one: a fifth entry is the plant preset
    ("ctc", "mujoco", "rk4", "compiled", "industrial"),
    ("act", "mujoco", "rk4", "compiled", "industrial"),
    ("slotine-li", "mujoco", "rk4", "compiled", "industrial"),
    ("ctc", "mujoco", "rk4", "python", "industrial"),
    # the elastic plant's 0.25 ms step with MuJoCo's semi-implicit Euler: a quarter of RK4's cost per step
    ("ctc", "mujoco", "euler", "compiled", "industrial"),
    ("slotine-li", "mujoco", "euler", "compiled", "industrial"),
)


@njit(cache=True)
def _mujoco_physics_loop(mj_step, model, data, Q, QD, TAU, qpos, qvel, ctrl):
    for k in range(Q.shape[0]):
        for i in range(Q.shape[1]):
            qpos[i], qvel[i], ctrl[i] = Q[k, i], QD[k, i], TAU[k, i]
        mj_call(mj_step, model, data)


@njit(cache=True)
def _soa_physics_loop(L, Q, QD, TAU, dt, rk4, q, qd, qdd):
    for k in range(Q.shape[0]):
        for i in range(Q.shape[1]):
            q[i], qd[i] = Q[k, i], QD[k, i]
        _soa_advance(L, q, qd, TAU[k], dt, 1, rk4, qdd, False)


@njit(cache=True)
def _mujoco_stepwise_physics_loop(call, record, views, index, steps):
    """The realistic MuJoCo plant's physics alone: per recorded period, the link (and rotor) state and the motor
    torque set, then ``steps`` mj_step calls."""
    mj_step, model, data = call
    Q, QD, TAU = record
    qpos, qvel, ctrl = views
    qadr, dadr, mqadr, mdadr, act, gear = index
    for k in range(Q.shape[0]):
        for i in range(Q.shape[1]):
            qpos[qadr[i]], qvel[dadr[i]] = Q[k, i], QD[k, i]
            qpos[mqadr[i]], qvel[mdadr[i]] = Q[k, i], QD[k, i]
            ctrl[act[i]] = TAU[k, i] / gear[i]
        for _ in range(steps):
            mj_call(mj_step, model, data)


def physics_alone(result, plant) -> float:
    """Seconds per period of the plant's physics alone (MuJoCo's mj_step, or the SOA plant's integration),
    replayed at the states and torques the run recorded, in a compiled loop: the floor under a period."""
    Q, QD, TAU = (np.ascontiguousarray(a) for a in (result.q, result.qd, result.tau_applied))

    def replay():
        if plant.kind == "mujoco" and plant.realism is not None:
            # a realistic plant's period is ``substeps`` mj_step calls of its own model (rotor hinges, friction
            # constraints); the rotors are set at the links' recorded state (the record holds no rotor state)
            from ..foundation.mujoco_compat import c_functions

            d = plant.d
            index = tuple(
                np.ascontiguousarray(a, dtype=np.int64)
                for a in (plant._qadr, plant._dadr, plant._mqadr, plant._mdadr, plant._act)
            )
            _mujoco_stepwise_physics_loop(
                (c_functions()[0], plant.m._address, d._address),
                (Q, QD, TAU),
                (d.qpos, d.qvel, d.ctrl),
                (*index, np.ascontiguousarray(plant.gear)),
                plant.substeps,
            )
        elif plant.kind == "mujoco":
            from ..foundation.mujoco_compat import c_functions

            d = plant.d
            _mujoco_physics_loop(c_functions()[0], plant.m._address, d._address, Q, QD, TAU, d.qpos, d.qvel, d.ctrl)
        else:
            n = plant.n
            _soa_physics_loop(
                plant.model,
                Q,
                QD,
                TAU,
                plant.physics_dt,
                plant.integrator == "rk4",
                np.empty(n),
                np.empty(n),
                np.empty(n),
            )

    replay()
    return min(timeit.repeat(replay, number=1, repeat=3)) / len(Q)


def free_step(plant) -> float | None:
    """Seconds of one ``mj_step`` of a MuJoCo plant's own compiled model in free motion (no torque, from its
    initial state; a realistic plant: its ``substeps`` per period), MuJoCo's C loop (``nstep``): the reference
    issue 32 states the period against. None for the SOA plant, which has no MuJoCo model."""
    if plant.kind != "mujoco":
        return None
    import mujoco

    m, d = plant.m, plant.d
    steps, best = 2000, float("inf")
    for _ in range(5):
        mujoco.mj_resetData(m, d)
        t = time.perf_counter()
        mujoco.mj_step(m, d, nstep=steps)
        best = min(best, time.perf_counter() - t)
    return best / steps * getattr(plant, "substeps", 1)


def _best_run(run, duration: float, repeat: int):
    best, result = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        result = run(duration)
        best = min(best, time.perf_counter() - t)
    return best, result


def closed_loop(duration: float, repeat: int, cases=CLOSED_LOOP_CASES) -> list[dict]:
    """Closed-loop scenarios at 1 kHz on the IRB 6620 (joint sine, model masses ×1.5), whatever the robot of the
    other sections: the scenarios are defined for it. Each case is a
    :func:`soarobot.simulation.scenario.run_scenario` call from the robot's files to the record, the loop compiled
    or in Python, timed whole (``wall_s``, best of ``repeat``) and at a fifth of ``duration``: the difference per
    period is the period's own cost (``period_us``), without the run's fixed costs (loading the robot, building
    the plant, sampling the trajectory, checking the record). Beside it the plant's physics alone, replayed at
    the run's states and torques (:func:`physics_alone`), and its free-motion ``mj_step`` (:func:`free_step`)."""
    from ..foundation.warmup import compile_laws_together, laws_together
    from ..model.robots import load_robot
    from ..simulation.scenario import plant_from_preset, run_scenario

    truth = load_robot("irb6620")
    rows = []
    for controller, plant, integrator, loop, *rest in cases:
        preset = rest[0] if rest else "ideal"  # a fifth entry: the plant preset (soarobot.plant.realistic)
        kw = {
            "plant": plant,
            "integrator": integrator,
            "loop": "compiled" if loop == "own" else loop,
            "plant_preset": preset,
        }
        together = laws_together() and loop == "compiled"

        def run(d, controller=controller, kw=kw):
            return run_scenario(controller, "joint-sine", 1.5, d, **kw)

        # what the runs are timed for, not how they track (the realistic plant's masses ×1.5 saturates joint 1
        # now and then)
        with warnings.catch_warnings(), compile_laws_together(together):
            warnings.simplefilter("ignore", SoarobotWarning)
            run(0.05)  # loads (or compiles) the compiled code, which the timed runs should not pay
            best, result = _best_run(run, duration, repeat)
            short, short_result = _best_run(run, duration / 5, repeat)
        built = plant_from_preset(preset, truth, plant=plant, integrator=integrator)
        physics, free = physics_alone(result, built), free_step(built)
        steps = len(result.time)
        period = (best - short) / (steps - len(short_result.time))
        rows.append(
            {
                "controller": controller,
                "plant": plant,
                "preset": preset,
                "integrator": integrator,
                "loop": loop,
                "together": together,  # the one loop of all laws ran (a compiled case inside compile_laws_together)
                "substeps": result.config["plant"]["substeps"],
                "duration_s": duration,
                "steps": steps,
                "wall_s": best,
                "real_time_factor": duration / best,
                "us_per_step": best / steps * 1e6,
                "period_us": period * 1e6,
                "physics_us_per_step": physics * 1e6,
                "free_step_us": None if free is None else free * 1e6,
                "period_over_physics": period / physics,
                "period_over_free_step": None if free is None else period / free,
            }
        )
    return rows


def _exponent(ns, ts, from_n: int) -> float:
    ns, ts = np.asarray(ns, dtype=float), np.asarray(ts, dtype=float)
    keep = ns >= from_n
    return float(np.polyfit(np.log(ns[keep]), np.log(ts[keep]), 1)[0])


def scaling(ns, dense_max_n: int, repeat: int, say=lambda msg: None) -> dict:
    """Cost against n for SOA and Pinocchio, and the dense operator form, with fitted exponents."""
    import pinocchio as pin

    from ..recursions import dynamics as dyn

    times: dict[str, list] = {k: [] for k in ("soa_rnea", "pin_rnea", "soa_aba", "pin_aba", "soa_crba", "pin_crba")}
    dense_n, dense_t = [], []
    with tempfile.TemporaryDirectory(prefix="soarobot-bench-") as tmp:
        for n in ns:
            chain = scaling_chain(n)
            model = pinocchio_model(chain, tmp)
            data = model.createData()
            q, qd, qdd = _state(chain, seed=n)
            t = paired(
                {
                    "soa_rnea": lambda: dyn.inverse_dynamics(chain, q, qd, qdd),
                    "pin_rnea": lambda: pin.rnea(model, data, q, qd, qdd),
                    "soa_aba": lambda: dyn.forward_dynamics(chain, q, qd, qdd),
                    "pin_aba": lambda: pin.aba(model, data, q, qd, qdd),
                    "soa_crba": lambda: dyn.mass_matrix(chain, q),
                    "pin_crba": lambda: pin.crba(model, data, q),
                },
                repeat,
                target=0.01,
            )
            for k, v in t.items():
                times[k].append(v * 1e6)
            if n <= dense_max_n:

                def dense():
                    ops = dyn.operators(chain, q, qd)
                    return ops.mass_matrix @ qdd + ops.bias

                dense_n.append(n)
                dense_t.append(paired({"dense": dense}, max(3, repeat // 3), target=0.05)["dense"] * 1e6)
                if _rel(dense(), dyn.inverse_dynamics(chain, q, qd, qdd)) > 1e-8:
                    raise AssertionError(f"dense operators and recursion disagree at n = {n}")
            say(f"scaling: n = {n} done")
    fits = {k: {"all": _exponent(ns, v, 0), f"n>={FIT_FROM_N}": _exponent(ns, v, FIT_FROM_N)} for k, v in times.items()}
    if len(dense_n) >= 2:
        fits["dense_inverse_dynamics"] = {
            "all": _exponent(dense_n, dense_t, 0),
            f"n>={FIT_FROM_N}": _exponent(dense_n, dense_t, FIT_FROM_N)
            if sum(n >= FIT_FROM_N for n in dense_n) >= 2
            else None,
        }
    return {
        "n": list(ns),
        "us": times,
        "dense_n": dense_n,
        "dense_inverse_dynamics_us": dense_t,
        "exponents": fits,
        "chain": SCALING_CHAIN,
    }


_STARTUP_SCRIPT = textwrap.dedent("""
    import json, sys, time, timeit
    t0 = time.perf_counter()
    import numpy as np
    import soarobot as so
    from soarobot.recursions import dynamics as dyn, kinematics as kin
    from soarobot.model.robots import load_robot
    t_import = time.perf_counter() - t0
    chain = load_robot(sys.argv[1])
    n = chain.dof
    q, qd, qdd = np.full(n, 0.1), np.full(n, 0.2), np.full(n, 0.3)
    Q = np.tile(q, (4, 1))
    calls = {
        "inverse_dynamics": lambda: dyn.inverse_dynamics(chain, q, qd, qdd),
        "mass_matrix": lambda: dyn.mass_matrix(chain, q),
        "forward_dynamics": lambda: dyn.forward_dynamics(chain, q, qd, qdd),
        "mass_regressor": lambda: dyn.mass_regressor(chain, q, qd, qdd),
        "jacobian": lambda: kin.jacobian(chain, q),
        "inverse_dynamics_batch": lambda: dyn.inverse_dynamics_batch(chain, Q, Q, Q),
    }
    first, later = {}, {}
    for name, f in calls.items():
        t = time.perf_counter(); f(); first[name] = time.perf_counter() - t
    for name, f in calls.items():
        later[name] = min(timeit.repeat(f, number=200, repeat=5)) / 200
    from soarobot.simulation.scenario import run_scenario
    runs = {}
    for plant in ("soa", "mujoco"):  # the compiled closed loop, on the IRB 6620 as in the closed-loop section
        t = time.perf_counter(); run_scenario("ctc", duration=0.1, plant=plant); t1 = time.perf_counter() - t
        t = time.perf_counter(); run_scenario("ctc", duration=0.1, plant=plant); runs[plant] = [t1, time.perf_counter() - t]
    print(json.dumps({"import_s": t_import, "first_call_s": first, "later_call_s": later, "closed_loop_s": runs}))
""")


def startup(robot: str) -> dict:
    """A fresh interpreter with an empty numba cache (what the first use after install pays), then one
    with the cache it left behind (every later start), each timing the first call of each function and
    then its steady-state cost (best of 5 × 200 calls)."""

    def run(cache_dir):
        env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
        out = subprocess.run(
            [sys.executable, "-c", _STARTUP_SCRIPT, robot], env=env, capture_output=True, text=True, check=True
        )
        return json.loads(out.stdout)

    with tempfile.TemporaryDirectory() as cache:
        cold = run(cache)
        warm = run(cache)
    return {"cold_cache": cold, "warm_cache": warm}


# ---------------------------------------------------------------------------------------------------------
# report
# ---------------------------------------------------------------------------------------------------------
def print_report(r: dict) -> None:
    """Print the benchmark result ``r`` (:func:`run_all`) as the tables ``soarobot bench`` shows: the machine, the per-
    call, batched and closed-loop timings and the scaling exponents.
    """
    m = r["machine"]
    print(
        f"machine: {m['cpu']}, {m['cpus_available']} CPUs available ({m['logical_cpus']} logical), "
        f"{m['platform']}; soarobot {m['versions']['soarobot']} at commit {m['soarobot_commit']}"
    )
    v = m["versions"]
    print(
        f"         Python {m['python']}, numpy {v['numpy']}, numba {v['numba']} ({m['numba_threads']} threads), "
        f"pinocchio {v['pin']}, mujoco {v['mujoco']}; load average {r['load_average_start']} at start, "
        f"{r['load_average_end']} at end"
    )
    print(f"\nper call from Python, {r['robot']} ({r['dof']} joints), best of {r['repeat']} (µs):")
    print(f"  {'quantity':22s} {'SOA':>8s} {'Pinocchio':>10s} {'ratio':>6s}  {'max rel diff':>12s}  Pinocchio call")
    for row in r["per_call"]:
        print(
            f"  {row['quantity']:22s} {row['soa_us']:8.2f} {row['pin_us']:10.2f} {row['ratio']:6.2f}  "
            f"{row['max_rel_diff']:12.1e}  {row['pinocchio']}"
        )
    if r.get("batched"):
        print(f"\nbatched, N = {r['batched'][0]['N']} states (ms):")
        print(f"  {'quantity':18s} {'SOA batch':>10s} {'Pinocchio loop':>15s} {'SOA loop':>9s} {'speed-up':>9s}")
        for row in r["batched"]:
            print(
                f"  {row['quantity']:18s} {row['soa_batch_ms']:10.2f} {row['pin_loop_ms']:15.2f} "
                f"{row['soa_loop_ms']:9.2f} {row['speedup_vs_pin']:8.1f}×"
            )
    s = r["scaling"]
    print(f"\nscaling on revolute chains ({s['chain']}) (µs per call):")
    keys = list(s["us"])
    print("  " + f"{'n':>5s}" + "".join(f"{k:>10s}" for k in keys) + f"{'dense ID':>12s}")
    for i, n in enumerate(s["n"]):
        dense = s["dense_inverse_dynamics_us"][s["dense_n"].index(n)] if n in s["dense_n"] else None
        print(
            "  "
            + f"{n:5d}"
            + "".join(f"{s['us'][k][i]:10.1f}" for k in keys)
            + (f"{dense:12.0f}" if dense is not None else f"{'—':>12s}")
        )
    print(f"  fitted exponent p of t ∝ nᵖ (all n / n ≥ {FIT_FROM_N}):")
    for k, e in s["exponents"].items():
        upper = e[f"n>={FIT_FROM_N}"]
        print(f"    {k:24s} {e['all']:5.2f} / " + (f"{upper:5.2f}" if upper is not None else "—"))
    if r.get("controller_step"):
        print(f"\none control period from Python, {r['robot']} (µs):")
        print(f"  {'controller':26s} {'SOA':>8s} {'Pinocchio':>10s} {'ratio':>6s}")
        for row in r["controller_step"]:
            pin_us = f"{row['pin_us']:10.2f}" if row["pin_us"] is not None else f"{'—':>10s}"
            ratio = f"{row['ratio']:6.2f}" if row["ratio"] is not None else f"{'—':>6s}"
            print(f"  {row['controller']:26s} {row['soa_us']:8.2f} {pin_us} {ratio}")
    if r.get("closed_loop"):
        _print_closed_loop(r["closed_loop"])
    if r.get("startup"):
        _print_startup(r["startup"])


def _print_closed_loop(rows: list) -> None:
    print(
        "\nclosed loop on the IRB 6620, joint-sine trajectory at 1 kHz, model masses ×1.5. wall: the whole run, "
        "best of runs; period: its cost per period without the run's fixed costs (the whole run less one of a "
        "fifth the length); physics: the plant's own steps alone at the run's states and torques (a realistic "
        "plant: its substeps of mj_step per period); free: mj_step in free motion (MuJoCo's nstep loop); loop: "
        "compiled, the one loop of all laws (the study's), own, each law's own compiled loop (simulate's), python, "
        "the reference loop:"
    )
    print(
        f"  {'controller':11s} {'plant':7s} {'preset':10s} {'integrator':12s} {'loop':9s} {'wall s':>7s} "
        f"{'× real time':>11s} {'period µs':>9s} {'physics µs':>10s} {'÷ physics':>9s} {'free µs':>7s} "
        f"{'÷ free':>6s}"
    )
    for row in rows:
        free = row.get("free_step_us")
        free_s = f"{free:7.1f} {row['period_over_free_step']:6.2f}" if free is not None else f"{'—':>7s} {'—':>6s}"
        print(
            f"  {row['controller']:11s} {row['plant']:7s} {row.get('preset', 'ideal'):10s} "
            f"{row['integrator']:12s} {row['loop']:9s} {row['wall_s']:7.3f} {row['real_time_factor']:10.0f}× "
            f"{row['period_us']:9.1f} {row['physics_us_per_step']:10.1f} {row['period_over_physics']:9.2f} "
            f"{free_s}"
        )


def _print_startup(st: dict) -> None:
    """The start-up section of :func:`print_report`: import, first calls and a first closed loop, cold and warm."""
    print("\nstart-up (fresh process; seconds):")
    print(
        f"  import soarobot: {st['cold_cache']['import_s']:.2f} (empty cache), "
        f"{st['warm_cache']['import_s']:.2f} (filled cache)"
    )
    print(f"  {'call':24s} {'1st, empty cache':>17s} {'1st, filled cache':>18s} {'later calls':>12s}")
    for name, t in st["cold_cache"]["first_call_s"].items():
        print(
            f"  {name:24s} {t:17.2f} {st['warm_cache']['first_call_s'][name]:18.4f} "
            f"{st['warm_cache']['later_call_s'][name] * 1e6:10.1f}µs"
        )
    total = sum(st["cold_cache"]["first_call_s"].values())
    print(
        f"  all six first calls: {total:.1f} s with an empty cache, "
        f"{sum(st['warm_cache']['first_call_s'].values()):.2f} s with the cache filled"
    )
    for plant, label in (("soa", "SOA"), ("mujoco", "MuJoCo")):
        cold, warm = st["cold_cache"]["closed_loop_s"][plant], st["warm_cache"]["closed_loop_s"][plant]
        print(
            f"  first 0.1 s closed-loop run (ctc, {label} plant): {cold[0]:.2f} s with an empty cache, "
            f"{warm[0]:.2f} s with the cache filled; the second run {warm[1] * 1e3:.1f} ms"
        )


def plot(r: dict, path: str) -> None:
    """Write the scaling figure of ``r`` (:func:`run_all`) to ``path``: time per call against n for SOA and
    Pinocchio, log-log, with the fitted exponents."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = r["scaling"]
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    styles = {"rnea": ("inverse dynamics", "C0"), "aba": ("forward dynamics", "C1"), "crba": ("mass matrix", "C2")}
    for key, (label, color) in styles.items():
        e_soa = s["exponents"][f"soa_{key}"][f"n>={FIT_FROM_N}"]
        e_pin = s["exponents"][f"pin_{key}"][f"n>={FIT_FROM_N}"]
        ax.loglog(s["n"], s["us"][f"soa_{key}"], "o-", color=color, label=f"SOA {label} (p = {e_soa:.2f})")
        ax.loglog(
            s["n"], s["us"][f"pin_{key}"], "s--", color=color, mfc="none", label=f"Pinocchio {label} (p = {e_pin:.2f})"
        )
    if s["dense_n"]:
        e = s["exponents"].get("dense_inverse_dynamics", {}).get(f"n>={FIT_FROM_N}")
        ax.loglog(
            s["dense_n"],
            s["dense_inverse_dynamics_us"],
            "^:",
            color="C3",
            label="dense operators HᵀΦᵀMΦH q̈ + C" + (f" (p = {e:.2f})" if e else ""),
        )
    ax.set_xlabel("joints n")
    ax.set_ylabel("time per call from Python (µs)")
    m = r["machine"]
    ax.set_title(f"Cost against chain length — {m['cpu']}, {m['cpus_available']} CPUs", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7.5)
    fig.text(0.01, 0.005, f"exponents fitted for n ≥ {FIT_FROM_N}; {s['chain']}", fontsize=6.5)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    fig.savefig(path, dpi=130)
    plt.close(fig)


def run_all(robot: str = "irb6620", quick: bool = False, batch: int | None = None, progress=None) -> dict:
    """Time soarobot against Pinocchio and MuJoCo on ``robot`` (``quick``: fewer repeats and sizes; ``batch``
    rows per batched call) and return the JSON-ready result; ``progress(message)`` hears each stage."""
    from ..model.robots import load_robot

    say = progress or (lambda msg: None)
    repeat = 5 if quick else 15
    chain = load_robot(robot)
    r = {
        "robot": chain.name,
        "dof": chain.dof,
        "repeat": repeat,
        "quick": quick,
        "load_average_start": [round(x, 2) for x in os.getloadavg()],
        "machine": machine(),
    }
    with tempfile.TemporaryDirectory(prefix="soarobot-bench-") as tmp:
        model = pinocchio_model(chain, tmp)
        say("per call")
        r["per_call"] = per_call(chain, model, repeat)
        say("batched")
        r["batched"] = batched(chain, model, batch or (2000 if quick else 10000), max(3, repeat // 3))
        say("controller step")
        r["controller_step"] = controller_step(chain, model, repeat)
    say("closed loop")
    r["closed_loop"] = closed_loop(2.0 if quick else 10.0, 3 if quick else 5)
    say("scaling")
    r["scaling"] = scaling(
        SCALING_N_QUICK if quick else SCALING_N, DENSE_MAX_N_QUICK if quick else DENSE_MAX_N, repeat, say
    )
    if not quick:
        say("start-up (compiles everything in a fresh process)")
        r["startup"] = startup(robot)
    r["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    return r
