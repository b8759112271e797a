"""The closed loop compiled: many control periods of a built-in controller on a built-in plant in one call.

:func:`soarobot.simulation.simulator.simulate` runs its periods here when it can (``loop="auto"``, the default) and
records which loop ran as ``config["loop"]``. A period here takes the same steps as one pass of the reference
loop ``simulation._python_loop``, in the same order and through the same compiled functions, so both loops give
bit-identical records (``tests/test_loop.py``); what is saved is the Python interpreter between them, about
half of a period's time when the physics is cheap.

One period k:

1. measure: :func:`soarobot.plant.base.measure_kernel`, with the period's noise draws taken beforehand from the
   plant's generator in the order ``Plant.measure`` draws them;
2. the law: its compiled step (``step`` of its module in :mod:`soarobot.control`, found through the
   registry by the type of its state), which saturates at its limits;
3. the record of q, q̇, the demand, the torque, the saturation flags and m̂;
4. the plant: the torque clipped at the actuators' limits, then one control period of physics: the SOA
   model (:func:`soarobot.plant.base.soa_advance`), or MuJoCo's own ``mj_step``, called from here on the
   bindings' mjModel and mjData (:func:`soarobot.foundation.mujoco_compat.c_functions`; when the plant tracks q̈, the
   period's first step in its parts, :func:`_mujoco_steps`); then the applied torque.

Controllers and plants of other classes, subclasses included, run in the Python loop.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ..foundation import warmup
from ..control import Controller
from ..control.registry import BUILT_IN, FILES, law_outputs, law_step, law_work, state_for
from ..foundation.errors import SoarobotError
from ..foundation.mujoco_compat import mj_call, mj_call_int, mj_call_int2
from ..plant.base import Measurement, Plant, PlantState
from ..plant.mujoco import MujocoPlant
from ..plant.soa import SoaPlant
from ..plant.base import clip_kernel as _clip
from ..plant.base import measure_kernel as _measure
from ..plant.base import soa_advance as _soa_advance
from ..foundation.warmup import announce, compiled_for, laws_together

LAW_FAILED, NOT_FINITE, MUJOCO_UNSTABLE = 1, 2, 3

# What the first run of the loop of all laws may spend compiling with an empty cache, rounded up from
# "python benchmarks/closed_loop.py --cold" on a shared 2-core machine (15-35 s); a law's own loop: its
# controller's compile_seconds.
COMPILE_SECONDS_TOGETHER = 30
# The (law, plant class, laws together) whose loop this process has looked for in numba's cache: typing the
# loop's arguments for the look-up costs a few milliseconds, so it is done once, not every run.
_CHECKED = set()


class Desired(NamedTuple):
    """The desired trajectory sampled at every period k: rows of (N, n) arrays."""
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


class Records(NamedTuple):
    """The record arrays of ``simulate`` (N, n), written at period k; ``m_hat`` is (0, n) when not adaptive."""
    q: np.ndarray
    qd: np.ndarray
    tau_demand: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray
    m_hat: np.ndarray
    tau_applied: np.ndarray


@njit(cache=True)
def _mujoco_steps(model, data, steps, skip_first, bad, warnings, mj_step, mj_forward, step_parts):
    """One control period of MuJoCo: ``steps`` mj_step calls on the mjModel/mjData addresses, the first taken in
    its parts (:func:`soarobot.foundation.mujoco_compat.c_step_parts`) with the forward pass's position and velocity
    stages skipped when ``skip_first``: the mj_forward that ended the period before computed them at this very
    state, and only ``ctrl`` has changed since, so mj_forwardSkip gives the same bits. After a bad state
    (MuJoCo resets its data in mj_checkPos/mj_checkVel, counted in ``warnings``) the full mj_forward runs."""
    check_pos, check_vel, check_acc, forward_skip, stage_vel, integrate, rk4_stages = step_parts
    for step in range(steps):
        if step == 0 and skip_first:
            mj_call(check_pos, model, data)
            mj_call(check_vel, model, data)
            reset = False
            for w in bad:
                reset |= warnings[w] != 0
            if reset:
                mj_call(mj_forward, model, data)
            else:
                mj_call_int2(forward_skip, model, data, stage_vel, 0)
            mj_call(check_acc, model, data)
            if rk4_stages:
                mj_call_int(integrate, model, data, rk4_stages)
            else:
                mj_call(integrate, model, data)
        else:
            mj_call(mj_step, model, data)


@njit(cache=True)
def _run(stretch, law, desired, meas, plant, rec, soa, mujoco):
    """Periods k0 … k1−1 (``stretch`` = (k0, k1, the noise draws Z, whether they are noisy, whether the law is
    adaptive)) of the law whose state is ``law`` (:mod:`soarobot.control.registry`: numba compiles one loop per
    state type, with that law's kernels alone, each cached apart; a Together state gives the one loop of all
    laws), on the SOA plant (``soa``, with ``mujoco`` None) or on MuJoCo (``mujoco`` = (its MujocoPhysics,
    mj_step, mj_forward, the step's parts), with ``soa`` None). Returns (k, status): status 0 when all ran,
    else the period k that stopped and why (LAW_FAILED, NOT_FINITE, MUJOCO_UNSTABLE).

    On MuJoCo, a plant that tracks q̈ ends each period with mj_forward at the new state under the torque just
    held; the period after changes only ``ctrl`` before its first step, which therefore skips the position and
    velocity stages of its forward pass (:func:`_mujoco_steps`).

    Every array is taken out of its tuple once, before the periods: reading a tuple's array member costs a
    reference count taken and dropped, a few tenths of a microsecond a period over the fifty arrays a period
    touches. The law's work arrays are made once here rather than in every period."""
    k0, k1, Z, noisy, adaptive = stretch
    demand, tau, saturated, m_hat = law_outputs(law)
    work = law_work(law)
    q, qd, qdd, applied, actuator_limits, clock = plant
    sigma, mode, alpha, dt, qm, qdm, qddm, qd_prev = meas
    q_des, qd_des, qdd_des = desired
    rq, rqd, rdemand, rtau, rsaturated, rm_hat, rapplied = rec
    if mujoco is not None:
        mj, mj_step, mj_forward, step_parts = mujoco
        ctrl, act, gear, qpos, qvel, qacc, qfrc = mj.ctrl, mj.act, mj.gear, mj.qpos, mj.qvel, mj.qacc, mj.qfrc
        qadr, dadr, bad, warnings = mj.qadr, mj.dadr, mj.bad, mj.warnings
        skip_first = mj.track and step_parts[0] != 0
    if soa is not None:
        soa_model = soa.model
    z0 = Z[0]
    n = q.shape[0]
    for k in range(k0, k1):
        # 1. measure
        _measure(q, qd, qdd, Z[k - k0] if noisy else z0, sigma, mode, alpha, dt, qm, qdm, qddm, qd_prev)
        # 2. the law
        if not law_step(law, work, qm, qdm, qddm, q_des[k], qd_des[k], qdd_des[k]):
            return k, LAW_FAILED
        # 3. the record
        for i in range(n):
            rq[k, i], rqd[k, i], rdemand[k, i] = q[i], qd[i], demand[i]
            rtau[k, i], rsaturated[k, i] = tau[i], saturated[i]
            if adaptive:
                rm_hat[k, i] = m_hat[i]
        # 4. the plant
        _clip(tau, actuator_limits, applied)
        if mujoco is not None:
            for i in range(n):
                ctrl[act[i]] = applied[i] / gear[i]
            _mujoco_steps(mj.model, mj.data, mj.steps, skip_first, bad, warnings, mj_step, mj_forward, step_parts)
            for w in bad:
                if warnings[w] != 0:
                    return k, MUJOCO_UNSTABLE
            for i in range(n):
                q[i], qd[i], applied[i] = qpos[qadr[i]], qvel[dadr[i]], qfrc[dadr[i]]
            if mj.track:
                mj_call(mj_forward, mj.model, mj.data)
                for i in range(n):
                    qdd[i] = qacc[dadr[i]]
        if soa is not None:
            if not _soa_advance(soa_model, q, qd, applied, soa.dt, soa.steps, soa.rk4, qdd, soa.track):
                return k, NOT_FINITE
        for i in range(n):
            rapplied[k, i] = applied[i]
        clock[0] += dt
    return k1, 0


# numba's cache of _run is keyed by loop.py's source alone; the laws' steps are compiled into it, so a change in
# a law's file (or the registry) must make the cached loop stale too: its stamp covers those files.
_run._cache._cache_file._source_stamp = (_run._cache._cache_file._source_stamp,
                                         *(warmup.source_stamp(f) for f in FILES))


def unavailable(controller: Controller, plant: Plant) -> str | None:
    """Why the compiled loop cannot run ``controller`` on ``plant``, or None if it can."""
    if type(controller) not in BUILT_IN:
        return f"controller class {type(controller).__name__} is not one of the built-in ones"
    if type(plant) not in (SoaPlant, MujocoPlant):
        return f"plant class {type(plant).__name__} is not one of the built-in ones"
    if plant.realism is not None:
        return plant.realism.why_python()
    if getattr(plant, "elastic", False):
        return "the MuJoCo model has elastic joints (rotor hinges), which the compiled loop does not read"
    if getattr(plant, "disturbance", None) is not None:
        return "the plant has a disturbance (soarobot.plant.disturbances), which the Python loop applies"
    if type(plant) is MujocoPlant:
        from ..foundation.mujoco_compat import c_functions, c_functions_unavailable

        if c_functions() is None:
            return f"MuJoCo's C functions are not reachable: {c_functions_unavailable()}"
    return None


class CompiledLoop:
    """The compiled loop over one run's arrays, set up after ``plant.reset`` and ``controller.reset``; each
    :meth:`run` call takes a stretch of periods, recorded into ``rec`` (``rec.m_hat`` is written when
    ``adaptive``)."""

    def __init__(self, controller: Controller, plant: Plant, desired: Desired, rec: Records, adaptive: bool):
        why = unavailable(controller, plant)
        if why is not None:
            raise SoarobotError(f"the compiled closed loop cannot run this: {why}")
        self.controller, self.plant = controller, plant
        self.desired, self.rec, self.adaptive = desired, rec, adaptive
        self.mode = plant.measure_mode(controller.needs_acceleration)
        self.rows = np.flatnonzero(plant.noise_rows(self.mode))
        self.meas = Measurement(plant.noise, self.mode, plant._alpha, plant.control_dt, plant._qm, plant._qdm,
                                plant._qddm, plant._qd_prev)
        self.clock = np.array([plant.time])
        self.plant_state = PlantState(plant.q, plant.qd, plant.qdd, plant.applied, plant.limits, self.clock)
        self.physics = plant.compiled_physics()
        self.step_parts = None
        if type(plant) is MujocoPlant:
            from ..foundation.mujoco_compat import c_step_parts

            # mj_step in parts only where it is exactly mj_step's sequence: with no enable flag set (MuJoCo's
            # optional extras, such as the forward/inverse comparison or sleeping, add to mj_step)
            self.step_parts = c_step_parts(plant.integrator) if plant.m.opt.enableflags == 0 else (0,) * 7
        self.zeros = np.zeros((1, 3, plant.n))

    def run(self, k0: int, k1: int) -> None:
        """Periods k0 … k1−1. A plant that diverges raises :class:`soarobot.plant.base.PlantDiverged` carrying the
        period that failed as ``period``; a law that refuses its inputs raises its own error."""
        c, p = self.controller, self.plant
        if len(self.rows):
            Z = np.zeros((k1 - k0, 3, p.n))
            Z[:, self.rows] = p._rng.standard_normal((k1 - k0, len(self.rows), p.n))
        else:
            Z = self.zeros
        together = laws_together()
        head = ((k0, k1, Z, len(self.rows) > 0, self.adaptive), state_for(c, together), self.desired, self.meas,
                self.plant_state, self.rec)
        if type(p) is SoaPlant:
            args = (*head, self.physics, None)
        else:
            from ..foundation.mujoco_compat import c_functions

            args = (*head, None, (self.physics, *c_functions(), self.step_parts))
        key = (type(c), type(p), together)
        if key not in _CHECKED:  # once a process: say so before numba compiles this law's loop
            _CHECKED.add(key)
            if not compiled_for(_run, args):
                laws, seconds = ("all laws", COMPILE_SECONDS_TOGETHER) if together else (c.name, c.compile_seconds)
                announce(f"compiling the closed loop for {laws} on the {p.kind} plant (first run only, up to "
                         f"~{seconds} s); later runs load it from numba's cache")
        k, status = _run(*args)
        p.time = float(self.clock[0])
        if status == LAW_FAILED:
            d = self.desired
            # the law's own error message, from the same step on the same (refused) inputs
            c.torque(p._qm, p._qdm, p._qddm, d.q[k], d.qd[k], d.qdd[k])
            raise SoarobotError(f"{c.name} controller refused its inputs at period {k}")
        if status == NOT_FINITE:
            err = p.not_finite()
        elif status == MUJOCO_UNSTABLE:
            err = p.unstable()
        else:
            return
        err.period = k
        raise err
