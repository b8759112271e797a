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

A plant with realistic parts (``plant.realism``, :mod:`soarobot.plant.realistic`) or a disturbance
(:mod:`soarobot.plant.disturbances`) runs in :func:`_run_stepwise` instead: the sensing chain in place of step 1,
and in step 4 the delay line, then physics step by physics step the torque loop, ripple and noise, the Stribeck
excess and the disturbance, through the same kernels the Python loop's ``RealisticChain`` calls
(tests/test_loop_realistic.py). The disturbance's values are functions of time alone (the tip force's joint
torques depend on the pose, which MuJoCo's mj_applyFT or the tip-force kernel takes at each step): they are
evaluated in Python by the disturbance's own functions before each stretch, at the same clock readings.

Controllers and plants of other classes, subclasses included, run in the Python loop, as does a MuJoCo model with
rotor hinges but no realistic parts.
"""

from __future__ import annotations

import contextlib
import math
from typing import NamedTuple

import numpy as np
from ..foundation._numba import njit

from ..control import Controller
from ..control.registry import BUILT_IN, Together, law_outputs, law_step, law_work, state_for
from ..foundation.errors import SoarobotError
from ..foundation.mujoco_compat import mj_call, mj_call_ft, mj_call_int, mj_call_int2
from ..plant.base import Measurement, Plant, PlantState
from ..plant.mujoco import MujocoPlant
from ..plant.payload import PayloadPlant
from ..plant.soa import SoaPlant
from ..plant.base import clip_kernel as _clip
from ..plant.base import measure_kernel as _measure
from ..plant.base import soa_advance as _soa_advance
from ..plant.actuation import ActuationState, delay_kernel as _delay, torque_kernel as _torque
from ..plant.elastic import stribeck_kernel as _stribeck
from ..plant.sensing import SensingState, sense_kernel as _sense
from ..recursions.dynamics import aba_kernel as _aba
from ..recursions.dynamics import tip_torques_kernel as _tip_torques
from ..foundation.warmup import compiled_for, compiling, laws_together

LAW_FAILED, NOT_FINITE, MUJOCO_UNSTABLE = 1, 2, 3
WHOLE_STEPS = (0,) * 7  # the step parts (mujoco_compat.c_step_parts) of a period taken in whole mj_step calls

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
    """:func:`_periods` of the law whose state is ``law`` (a Together: the loop of all laws, the law chosen in each
    period; docs/performance.md says why not once per stretch)."""
    return _periods(law, stretch, desired, meas, plant, rec, soa, mujoco)


@njit
def _periods(law, stretch, desired, meas, plant, rec, soa, mujoco):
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


class Stepwise(NamedTuple):
    """What :func:`_run_stepwise` takes beside :func:`_run`'s arguments: a realistic plant's parts
    (:class:`soarobot.plant.realistic.RealisticChain`'s own state tuples and arrays, when ``chain``) and a
    disturbance's values at every physics step of the stretch (when ``disturbed``), with the stretch's noise
    draws. Without a chain the measurement is the ideal plant's (``meas``) and the held torque the clipped
    command."""

    chain: bool  # the plant has realistic parts
    meas: Measurement  # the ideal measurement model (without a chain)
    sensing: SensingState  # encoder, filtered differences (the chain's own; a placeholder without one)
    actuation: ActuationState  # delay line, torque lag, ripple, torque noise (likewise)
    need_qdd: bool  # the law takes q̈ (else the chain's measured q̈ is 0)
    Z: np.ndarray  # (periods, 3, n): the stretch's measurement draws (standard normals), rows as drawn
    TZ: np.ndarray  # (periods, substeps, n): the torque noise's draws (the chain's own generator)
    noisy_torque: bool  # any σ_τ > 0
    friction: bool  # the Stribeck excess is on (MuJoCo only)
    stribeck: tuple  # (F_c per joint, F_s per joint, v_s)
    motor_q: np.ndarray  # the encoder side's angle (the rotor's when elastic, else the plant's own q)
    motor_qd: np.ndarray  # its velocity
    mqadr: np.ndarray  # the encoder side's qpos address per joint (MuJoCo; empty on the SOA plant)
    mdadr: np.ndarray  # its dof address, where the motor and the friction act
    qfrc_applied: np.ndarray  # mjData.qfrc_applied (MuJoCo; empty on the SOA plant)
    disturbed: bool  # the plant has a disturbance
    tip: bool  # ... with a tip force
    tau_d: np.ndarray  # (periods · substeps, n): τ_d at each physics step's start
    tip_force: np.ndarray  # (periods · substeps, 6) F_t likewise on the SOA plant; (…, 3) −f on MuJoCo
    tip_torque: np.ndarray  # (periods · substeps, 3): −n on MuJoCo (unused on the SOA plant)
    tip_at: tuple  # MuJoCo: (mj_kinematics, mj_comPos, mj_applyFT, site_xpos, tip site, its body)
    kin_model: np.ndarray  # SOA: the chain's compiled model, as tip_force_torques takes it


@njit(cache=True)
def _run_stepwise(stretch, law, desired, real, plant, rec, soa, mujoco):
    """:func:`_stepwise_periods` of the law whose state is ``law``, or of a Together's chosen law."""
    return _stepwise_periods(law, stretch, desired, real, plant, rec, soa, mujoco)


@njit
def _stepwise_periods(law, stretch, desired, real, plant, rec, soa, mujoco):
    """:func:`_run` for a plant whose period is made of single physics steps: one with realistic parts
    (:class:`soarobot.plant.realistic.RealisticChain`) or a disturbance, or both. Each period: 1. measure (the
    sensing chain, :func:`_sense_stepwise`, or the ideal measure_kernel); 2., 3. the law and the record, as in
    :func:`_run`; 4. the command clipped (with a chain queued, and the one of ``delay`` periods ago held), then
    physics step by physics step (:func:`_mujoco_substep`, :func:`_soa_substep`); with a chain the exerted
    torque's mean over the period is the applied torque; the state read back (:func:`_mujoco_read`) and q̈ when
    tracked. Same arguments (``real``, a :class:`Stepwise`, in place of the measurement) and results as
    :func:`_run`."""
    k0, k1, _, noisy, adaptive = stretch
    demand, tau, saturated, m_hat = law_outputs(law)
    work = law_work(law)
    q, qd, qdd, applied, actuator_limits, clock = plant
    chain, act = real.chain, real.actuation
    sigma, mode, alpha, dt, qm, qdm, qddm, qd_prev = real.meas
    q_des, qd_des, qdd_des = desired
    rq, rqd, rdemand, rtau, rsaturated, rm_hat, rapplied = rec
    n = q.shape[0]
    q_noise, u, total = np.zeros(n), np.empty(n), np.empty(n)
    # the physics steps' scratch: the motor-side angle and speed, the Stribeck excess, the step's torque, the load
    scratch = (np.empty(n), np.empty(n), np.zeros(n), np.empty(n), np.zeros(n), np.empty(n))
    tau_step = scratch[3]
    steps = 0
    if mujoco is not None:
        steps = mujoco[0].steps
    if soa is not None:
        steps = soa.steps
    for k in range(k0, k1):
        # 1. measure
        z = _noise_row(real.Z, k - k0, noisy)
        if chain:
            _sense_stepwise(real, qdd, z, q_noise)
        else:
            _measure(q, qd, qdd, z, sigma, mode, alpha, dt, qm, qdm, qddm, qd_prev)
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
        if chain:
            _delay(act, applied, u)
        else:
            u[:] = applied
        total[:] = 0.0
        draws = real.TZ[k - k0 if real.noisy_torque else 0]
        for j in range(steps):
            row = (k - k0) * steps + j
            if mujoco is not None:
                _mujoco_substep(real, mujoco, u, draws[j], row, scratch)
            if soa is not None:
                if not _soa_substep(real, soa, (q, qd, qdd), u, draws[j], row, scratch):
                    return k, NOT_FINITE
            if chain:
                for i in range(n):
                    total[i] += tau_step[i]
        if chain:
            for i in range(n):
                applied[i] = total[i] / steps
        if mujoco is not None:
            if not _mujoco_read(real, mujoco, q, qd, qdd):
                return k, MUJOCO_UNSTABLE
        if soa is not None:
            if soa.track:
                _soa_acceleration(real, soa, (q, qd, qdd), applied, scratch)
        for i in range(n):
            rapplied[k, i] = applied[i]
        clock[0] += dt
    return k1, 0


@njit(cache=True)
def _noise_row(Z, k, noisy):
    """The period's measurement draws: row k of the stretch's, or the one row of zeros when nothing is noisy."""
    return Z[k] if noisy else Z[0]


@njit(cache=True)
def _sense_stepwise(real, qdd, z, q_noise):
    """Step 1 with a realistic chain: the sensing chain at the encoder side, then σ_q̇ noise, into the measurement
    arrays of ``real.meas``."""
    sens, need_qdd = real.sensing, real.need_qdd
    sigma, _, _, _, qm, qdm, qddm, _ = real.meas
    sq, sqd = sigma[0], sigma[1]
    n = qm.shape[0]
    if sq > 0:
        for i in range(n):
            q_noise[i] = sq * z[0, i]
    _sense(sens, real.motor_q, real.motor_qd, qdd, q_noise, sq > 0)
    for i in range(n):
        qm[i] = sens.q[i]
        qdm[i] = sens.qd[i] + sqd * z[1, i] if sqd > 0 else sens.qd[i]
        qddm[i] = sens.qdd[i] if need_qdd else 0.0


@njit(cache=True)
def _mujoco_substep(real, mujoco, u, draws, row, scratch):
    """One MuJoCo physics step of step 4: the torque (with a chain the torque loop, ripple and noise at the
    motor-side angle), the motor's share in ctrl, qfrc_applied made afresh (the Stribeck excess at the
    motor-side velocity, −τ_d at the link joints, the tip force by mj_applyFT at the step's pose), mj_step."""
    mj, mj_step, _, _ = mujoco
    theta, theta_dot, fric, tau_step, _, _ = scratch
    ctrl, actuator, gear, qpos, qvel = mj.ctrl, mj.act, mj.gear, mj.qpos, mj.qvel
    mqadr, mdadr, qfrc = real.mqadr, real.mdadr, real.qfrc_applied
    n = u.shape[0]
    if real.chain:
        for i in range(n):
            theta[i], theta_dot[i] = qpos[mqadr[i]], qvel[mdadr[i]]
        _torque(real.actuation, u, theta, draws, real.noisy_torque, tau_step)
        if real.friction:
            coulomb, static, vs = real.stribeck
            _stribeck(theta_dot, coulomb, static, vs, fric)
    else:
        tau_step[:] = u
    for i in range(n):
        ctrl[actuator[i]] = tau_step[i] / gear[i]
    qfrc[:] = 0.0
    if real.friction:
        for i in range(n):
            qfrc[mdadr[i]] += fric[i]
    if real.disturbed:
        for i in range(n):
            qfrc[mj.dadr[i]] -= real.tau_d[row, i]
        if real.tip:
            kinematics, com_pos, apply_ft, site_xpos, site, body = real.tip_at
            mj_call(kinematics, mj.model, mj.data)
            mj_call(com_pos, mj.model, mj.data)
            mj_call_ft(
                apply_ft,
                mj.model,
                mj.data,
                real.tip_force[row].ctypes.data,
                real.tip_torque[row].ctypes.data,
                site_xpos[site].ctypes.data,
                body,
                qfrc.ctypes.data,
            )
    mj_call(mj_step, mj.model, mj.data)


@njit(cache=True)
def _soa_substep(real, soa, state, u, draws, row, scratch):
    """One SOA physics step of step 4: the torque (with a chain the torque loop at q), then one step of
    τ − τ_d − 𝒥ᵀF_t. False if the state is not finite."""
    q, qd, qdd = state
    _, _, _, tau_step, load, torque = scratch
    n = u.shape[0]
    if real.chain:
        _torque(real.actuation, u, q, draws, real.noisy_torque, tau_step)
    else:
        tau_step[:] = u
    if real.disturbed:
        _tip_torques(real.kin_model, q, real.tip_force[row], load)
        for i in range(n):
            load[i] = real.tau_d[row, i] + load[i]
            torque[i] = tau_step[i] - load[i]
        return _soa_advance(soa.model, q, qd, torque, soa.dt, 1, soa.rk4, qdd, False)
    return _soa_advance(soa.model, q, qd, tau_step, soa.dt, 1, soa.rk4, qdd, False)


@njit(cache=True)
def _mujoco_read(real, mujoco, q, qd, qdd):
    """After a period's MuJoCo steps: False on an instability warning, else the link state and the encoder side's
    read, and q̈ when tracked."""
    mj, _, mj_forward, _ = mujoco
    qpos, qvel, qacc, qadr, dadr = mj.qpos, mj.qvel, mj.qacc, mj.qadr, mj.dadr
    for w in mj.bad:
        if mj.warnings[w] != 0:
            return False
    for i in range(q.shape[0]):
        q[i], qd[i] = qpos[qadr[i]], qvel[dadr[i]]
        real.motor_q[i], real.motor_qd[i] = qpos[real.mqadr[i]], qvel[real.mdadr[i]]
    if mj.track:
        mj_call(mj_forward, mj.model, mj.data)
        for i in range(q.shape[0]):
            qdd[i] = qacc[dadr[i]]
    return True


@njit(cache=True)
def _soa_acceleration(real, soa, state, applied, scratch):
    """q̈ of the SOA plant after a period, under the applied torque less the last step's load."""
    q, qd, qdd = state
    _, _, _, _, load, torque = scratch
    if real.disturbed:
        for i in range(q.shape[0]):
            torque[i] = applied[i] - load[i]
        _aba(soa.model, q, qd, torque, qdd)
    else:
        _aba(soa.model, q, qd, applied, qdd)


# The plants the compiled loop runs (exact classes; PayloadPlant's payload events between stretches, CompiledLoop.run)
PLANTS = (SoaPlant, MujocoPlant, PayloadPlant)


def unavailable(controller: Controller, plant: Plant) -> str | None:
    """Why the compiled loop cannot run ``controller`` on ``plant``, or None if it can."""
    if type(controller) not in BUILT_IN:
        return f"controller class {type(controller).__name__} is not one of the built-in ones"
    if type(plant) not in PLANTS:
        return f"plant class {type(plant).__name__} is not one of the built-in ones"
    if plant.realism is None and getattr(plant, "elastic", False):
        return (
            "the MuJoCo model has elastic joints (rotor hinges) but the plant no realistic parts: its compiled "
            "loop is the realistic plant's"
        )
    if isinstance(plant, MujocoPlant):
        from ..foundation.mujoco_compat import c_force_functions, c_functions, c_functions_unavailable

        if c_functions() is None:
            return f"MuJoCo's C functions are not reachable: {c_functions_unavailable()}"
        if plant.disturbance is not None and plant.disturbance.has_tip_force:
            try:
                c_force_functions()
            except AttributeError as e:
                return f"the tip force needs MuJoCo's mj_applyFT, which its library does not export: {e}"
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
        self.meas = Measurement(
            plant.noise, self.mode, plant._alpha, plant.control_dt, plant._qm, plant._qdm, plant._qddm, plant._qd_prev
        )
        self.clock = np.array([plant.time])
        self.plant_state = PlantState(plant.q, plant.qd, plant.qdd, plant.applied, plant.limits, self.clock)
        self.physics = plant.compiled_physics()
        self.step_parts = None
        if isinstance(plant, MujocoPlant):
            from ..foundation.mujoco_compat import c_step_parts

            # mj_step in parts only where it is exactly mj_step's sequence: with no enable flag set (MuJoCo's
            # optional extras, such as the forward/inverse comparison or sleeping, add to mj_step)
            self.step_parts = c_step_parts(plant.integrator) if plant.m.opt.enableflags == 0 else (0,) * 7
        self.zeros = np.zeros((1, 3, plant.n))
        self.real = None
        if plant.realism is not None or plant.disturbance is not None:
            self.real = self._stepwise(controller, plant)

    def _stepwise(self, controller: Controller, plant: Plant) -> Stepwise:
        """The :class:`Stepwise` of this run, its per-stretch fields (draws, disturbance values) empty."""
        from ..plant.actuation import actuation_state
        from ..plant.sensing import sensing_state

        r, n = plant.realism, plant.n
        if r is not None:
            sq, sqd, _ = plant.noise
            self.rows = np.flatnonzero([sq > 0, sqd > 0])  # RealisticChain.measure's draws: q, then q̇
            sensing, actuation, stribeck = r.sensing, r.actuation, r.stribeck
        else:
            sensing = sensing_state(n, plant.control_dt, None, None, None, False, False)
            actuation = actuation_state(n, 0, plant.physics_dt, None, 0.0, 0.0, 1.0, plant.limits)
            stribeck = None
        self.torque_zeros = np.zeros((1, plant.substeps, n))
        empty_i, empty = np.zeros(0, dtype=np.int64), np.zeros((0, n))
        if isinstance(plant, MujocoPlant):
            mq, md, qfrc = plant._mqadr.astype(np.int64), plant._mdadr.astype(np.int64), plant.d.qfrc_applied
            if plant.disturbance is not None and plant.disturbance.has_tip_force:
                from ..foundation.mujoco_compat import c_force_functions

                site = plant._tip_site
                tip_at = (*c_force_functions(), plant.d.site_xpos, int(site), int(plant.m.site_bodyid[site]))
            else:
                tip_at = (0, 0, 0, np.zeros((1, 3)), 0, 0)
            kin_model = np.zeros((0, 0))
        else:
            mq, md, qfrc, tip_at = empty_i, empty_i, np.zeros(0), ()
            from ..recursions.kinematics import compiled_model

            kin_model = compiled_model(plant.chain)  # as tip_force_torques takes it
        return Stepwise(
            r is not None,
            self.meas,
            sensing,
            actuation,
            bool(controller.needs_acceleration),
            self.zeros,
            self.torque_zeros,
            bool(actuation.sigma.any()) and r is not None,
            stribeck is not None,
            stribeck if stribeck is not None else (np.zeros(n), np.zeros(n), 1.0),
            plant.motor_q,
            plant.motor_qd,
            mq,
            md,
            qfrc,
            plant.disturbance is not None,
            plant.disturbance is not None and plant.disturbance.has_tip_force and isinstance(plant, MujocoPlant),
            empty,
            np.zeros((0, 6)),
            np.zeros((0, 3)),
            tip_at,
            kin_model,
        )

    def _disturbance_values(self, periods: int) -> tuple:
        """(τ_d, tip force, tip torque) at the start of every physics step of the next ``periods`` periods: the
        clock read as ``Plant._disturbance_now`` reads it (the period's start, then + physics_dt per step, each
        a sum of the one before, as the plant's clock and the loop's are), the values by the disturbance's
        ``*_at``, which give the bits of its one-time functions."""
        p, real = self.plant, self.real
        S = p.substeps
        times = np.empty((periods, S))
        if periods:
            steps = np.full(periods, p.control_dt)
            steps[0] = p.time
            times[:, 0] = np.add.accumulate(steps)  # sequential sums, as the clock's
            for j in range(1, S):
                times[:, j] = times[:, j - 1] + p.physics_dt
        times = times.reshape(-1)
        tau_d = p.disturbance.joint_torque_at(times)
        F = p.disturbance.tip_force_at(times)
        if not isinstance(p, MujocoPlant):
            return tau_d, F, real.tip_torque
        if not real.tip:
            return tau_d, np.zeros((0, 3)), np.zeros((0, 3))
        return tau_d, np.ascontiguousarray(-F[:, 3:]), np.ascontiguousarray(-F[:, :3])

    def run(self, k0: int, k1: int) -> None:
        """Periods k0 … k1−1. A plant that diverges raises :class:`soarobot.plant.base.PlantDiverged` carrying the
        period that failed as ``period``; a law that refuses its inputs raises its own error.

        A plant whose true robot changes before a period's physics (``Plant.next_change``: a payload picked up,
        changed or dropped) is changed here by its own ``_before_period``, between stretches, before the period
        the Python loop changes it in (nothing of that period before its physics reads the robot); that period's
        MuJoCo steps are whole ``mj_step`` calls (:func:`_mujoco_steps` would otherwise reuse the position stage,
        the mass matrix included, of the forward pass made before the change)."""
        p = self.plant
        while k0 < k1:
            k = self._next_change(k0, k1)
            if k > k0:
                self._stretch(k0, k, self.step_parts)
            if k < k1:
                p._before_period()
                self._stretch(k, k + 1, None if self.step_parts is None else WHOLE_STEPS)
                k += 1
            k0 = k

    def _next_change(self, k0: int, k1: int) -> int:
        """The first period of k0 … k1−1 before whose physics the plant changes its robot (its start time, read
        as the plant's clock reads it, at or past ``next_change`` less 1e-12 s, as ``_before_period`` decides),
        else k1."""
        p = self.plant
        t = p.next_change()
        if not math.isfinite(t):
            return k1
        steps = np.full(k1 - k0, p.control_dt)
        steps[0] = p.time
        due = np.flatnonzero(t <= np.add.accumulate(steps) + 1e-12)  # sequential sums, as the clock's
        return k0 + int(due[0]) if len(due) else k1

    def _stretch(self, k0: int, k1: int, step_parts) -> None:
        """Periods k0 … k1−1 in one call of the compiled loop, MuJoCo's steps taken as ``step_parts`` say."""
        c, p = self.controller, self.plant
        c.reserve(k1 - k0)
        if len(self.rows):
            Z = np.zeros((k1 - k0, 3, p.n))
            Z[:, self.rows] = p._rng.standard_normal((k1 - k0, len(self.rows), p.n))
        else:
            Z = self.zeros
        state = state_for(c, laws_together())
        together = isinstance(state, Together)
        run, meas = _run, self.meas
        if self.real is not None:
            # the measurement's draws (the plant's generator) and the torque noise's (the chain's own, n per
            # physics step) a stretch at a time, in the order the Python loop draws them
            TZ = self.torque_zeros
            if self.real.noisy_torque:
                TZ = p.realism._rng.standard_normal((k1 - k0, p.substeps, p.n))
            run, meas = _run_stepwise, self.real._replace(Z=Z, TZ=TZ)
            if self.real.disturbed:
                tau_d, force, torque = self._disturbance_values(k1 - k0)
                meas = meas._replace(tau_d=tau_d, tip_force=force, tip_torque=torque)
        noisy = len(self.rows) > 0
        head = ((k0, k1, Z, noisy, self.adaptive), state, self.desired, meas, self.plant_state, self.rec)
        if type(p) is SoaPlant:
            args = (*head, self.physics, None)
        else:
            from ..foundation.mujoco_compat import c_functions

            args = (*head, None, (self.physics, *c_functions(), step_parts))
        key = (type(c), type(p), together, run)
        text = None
        if key not in _CHECKED:  # once a process: say so before numba compiles this law's loop
            _CHECKED.add(key)
            if not compiled_for(run, args):
                laws, seconds = ("all laws", COMPILE_SECONDS_TOGETHER) if together else (c.name, c.compile_seconds)
                text = (
                    f"compiling the closed loop for {laws} on the {p.kind} plant (first run only, up to "
                    f"~{seconds} s); later runs load it from numba's cache (`soarobot compile` compiles every "
                    "controller's at once)"
                )
        with compiling(text) if text is not None else contextlib.nullcontext():
            k, status = run(*args)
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
