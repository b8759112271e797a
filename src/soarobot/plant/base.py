"""The simulated robot a controller drives: the MJCF in MuJoCo (the true robot), or the SOA model itself.

Both plants hold the commanded torque constant over a control period (zero-order hold) while the physics
takes ``control_dt / physics_dt`` steps (an integer), clip it at the actuators' effort limits, and report
what the controller measures:

- q and q̇, plus seeded Gaussian noise of standard deviations ``noise = (σ_q, σ_q̇, σ_q̈)`` if given;
- q̈ (only for controllers that need it), ``acceleration="ideal"``: the plant's true acceleration at the
  present state under the torque held over the last period (MuJoCo's ``qacc``, or SOA forward dynamics);
  ``"filtered"``: finite differences of the measured q̇ over one control period through a first-order
  low-pass filter of cutoff ``filter_cutoff`` Hz, which is what a real drive can provide.

A divergence (a state that is not finite, or a MuJoCo instability warning) raises :class:`PlantDiverged`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np
from ..foundation._numba import njit

from ..model.chain import SerialChain
from ..model.tree import KinematicTree
from ..foundation.checks import MAX_SUBSTEPS, as_vector
from ..recursions.dynamics import aba_kernel as _aba
from ..foundation.errors import SoarobotError
from ..foundation._numba import finite as _finite

INTEGRATORS_SOA = ("rk4", "euler")
INTEGRATORS_MUJOCO = ("rk4", "euler", "implicit", "implicitfast")
ACCELERATION_MODES = ("ideal", "filtered")


class PlantDiverged(SoarobotError):
    """The simulation became unstable; ``time`` says when. :func:`soarobot.simulation.simulator.simulate` attaches the
    part of the run computed so far as ``result``."""

    def __init__(self, message: str, time: float):
        super().__init__(message)
        self.time = time
        self.result = None


@njit(cache=True)
def _soa_advance(L, q, qd, tau, dt, steps, rk4, qdd, want_qdd):
    """``steps`` physics steps of length dt with constant τ: classical RK4 on (q, q̇), or semi-implicit Euler
    (q̇ += dt q̈, then q += dt q̇, as MuJoCo's Euler). With ``want_qdd``, q̈ at the final state. False when the
    state stops being finite."""
    n = q.shape[0]
    k1, k2, k3, k4 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    qa, v2, v3, v4 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for _ in range(steps):
        if rk4:
            if not _aba(L, q, qd, tau, k1):
                return False
            for i in range(n):
                qa[i] = q[i] + 0.5 * dt * qd[i]
                v2[i] = qd[i] + 0.5 * dt * k1[i]
            if not _aba(L, qa, v2, tau, k2):
                return False
            for i in range(n):
                qa[i] = q[i] + 0.5 * dt * v2[i]
                v3[i] = qd[i] + 0.5 * dt * k2[i]
            if not _aba(L, qa, v3, tau, k3):
                return False
            for i in range(n):
                qa[i] = q[i] + dt * v3[i]
                v4[i] = qd[i] + dt * k3[i]
            if not _aba(L, qa, v4, tau, k4):
                return False
            for i in range(n):
                q[i] += dt / 6.0 * (qd[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i])
                qd[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        else:
            if not _aba(L, q, qd, tau, k1):
                return False
            for i in range(n):
                qd[i] += dt * k1[i]
                q[i] += dt * qd[i]
    if want_qdd:
        return _aba(L, q, qd, tau, qdd)
    return _finite(q) and _finite(qd)


MEASURE_NO_QDD, MEASURE_IDEAL, MEASURE_FILTERED = 0, 1, 2


@njit(cache=True)
def _measure(q, qd, qdd, z, sigma, mode, alpha, dt, qm, qdm, qddm, qd_prev):
    """The measurement model: qm = q + σ_q z₀ and qdm = q̇ + σ_q̇ z₁ (a term only where σ > 0); q̈ by ``mode``:
    MEASURE_IDEAL, the plant's q̈ + σ_q̈ z₂; MEASURE_FILTERED, q̈_m += α((qdm − qdm_prev)/dt − q̈_m), a
    first-order low-pass (α = 1 − exp(−2π f_c dt)) of one-period finite differences; MEASURE_NO_QDD, none.
    z holds the period's standard normal draws, one row per quantity."""
    for i in range(q.shape[0]):
        qm[i] = q[i] + sigma[0] * z[0, i] if sigma[0] > 0 else q[i]
        qdm[i] = qd[i] + sigma[1] * z[1, i] if sigma[1] > 0 else qd[i]
        if mode == MEASURE_IDEAL:
            qddm[i] = qdd[i] + sigma[2] * z[2, i] if sigma[2] > 0 else qdd[i]
        elif mode == MEASURE_FILTERED:
            qddm[i] += alpha * ((qdm[i] - qd_prev[i]) / dt - qddm[i])
            qd_prev[i] = qdm[i]


@njit(cache=True)
def _clip(tau, limit, out):
    """out = tau clipped at ±limit, per joint (the actuators' saturation); public as ``clip_kernel``."""
    for i in range(tau.shape[0]):
        out[i] = min(max(tau[i], -limit[i]), limit[i])


def _steps(control_dt: float, physics_dt: float) -> int:
    for name, v in (("control_dt", control_dt), ("physics_dt", physics_dt)):
        if not (math.isfinite(v) and v > 0):
            raise SoarobotError(f"{name} must be a finite number > 0 s, got {v}")
    r = control_dt / physics_dt
    if not r <= MAX_SUBSTEPS:
        raise SoarobotError(
            f"physics_dt {physics_dt} s gives {r:.3g} physics steps per control period of "
            f"{control_dt} s, more than {MAX_SUBSTEPS}"
        )
    steps = int(round(r))
    if steps < 1 or abs(r - steps) > 1e-9 * max(1.0, r):
        raise SoarobotError(
            f"control_dt {control_dt} s must be an integer multiple of physics_dt {physics_dt} s (ratio {r:.6g})"
        )
    return steps


# ---------------------------------------------------------------------------------------------------------
# the plants' state as the compiled closed loop (soarobot.simulation.loop) takes it: the plant's own arrays, not copies
# ---------------------------------------------------------------------------------------------------------
class PlantState(NamedTuple):
    """The true state and the torque: what every plant shares with the loop."""

    q: np.ndarray  # joint positions (n,)
    qd: np.ndarray  # joint velocities (n,)
    qdd: np.ndarray  # joint accelerations (n,), kept up to date when the plant tracks them
    applied: np.ndarray  # the torque the actuators exerted over the last period (n,)
    limits: np.ndarray  # the actuators' effort limits (n,)
    clock: np.ndarray  # the plant's time (1,)


class Measurement(NamedTuple):
    """The measurement model of :func:`_measure` and its buffers."""

    sigma: np.ndarray  # noise standard deviations (σ_q, σ_q̇, σ_q̈)
    mode: int  # MEASURE_NO_QDD, MEASURE_IDEAL or MEASURE_FILTERED
    alpha: float  # the low-pass filter's coefficient 1 − exp(−2π f_c dt)
    dt: float  # the control period (s)
    q: np.ndarray  # measured q (n,)
    qd: np.ndarray  # measured q̇ (n,)
    qdd: np.ndarray  # measured q̈ (n,)
    qd_prev: np.ndarray  # the measured q̇ of the period before, for the filter (n,)


class SoaPhysics(NamedTuple):
    """What the loop needs to take :meth:`SoaPlant._advance` itself."""

    model: np.ndarray  # the true chain as kinematics.compiled_model, gravity included
    dt: float  # the physics step (s)
    steps: int  # physics steps per control period
    rk4: bool  # RK4, else semi-implicit Euler
    track: bool  # compute q̈ at the end of each period


class MujocoPhysics(NamedTuple):
    """What the loop needs to take :meth:`MujocoPlant._advance` itself: the mjModel/mjData addresses, views of
    the mjData arrays it reads and writes, and where the chain's joints and motors sit in them."""

    model: int  # mjModel*
    data: int  # mjData*
    qpos: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray
    ctrl: np.ndarray
    qfrc: np.ndarray  # qfrc_actuator
    warnings: np.ndarray  # warning counters (mjData.warning.number)
    bad: np.ndarray  # the mjtWarning numbers that mean an unstable simulation
    qadr: np.ndarray  # joint k's qpos address
    dadr: np.ndarray  # joint k's dof address
    act: np.ndarray  # joint k's motor
    gear: np.ndarray  # joint k's motor gear
    steps: int  # MuJoCo steps per control period
    track: bool  # compute q̈ (mj_forward) at the end of each period


class Plant(ABC):
    """Common parts: the true chain, the time steps, the measurement model and the applied-torque record."""

    kind = "plant"

    def __init__(
        self,
        chain: SerialChain,
        *,
        control_dt: float = 1e-3,
        physics_dt: float = 1e-3,
        integrator: str = "rk4",
        acceleration: str = "ideal",
        filter_cutoff: float = 100.0,
        noise=None,
        seed: int = 0,
        integrators=INTEGRATORS_SOA,
        disturbance=None,
    ):
        if not isinstance(chain, (SerialChain, KinematicTree)):
            raise SoarobotError(f"plant chain must be a SerialChain or a KinematicTree, got {type(chain).__name__}")
        if isinstance(chain, SerialChain):
            chain.check_nonsingular("a simulation")  # the plant integrates 𝓜⁻¹(τ − C); cached on the chain
        self.chain = chain
        n = self.n = chain.dof
        self.substeps = _steps(control_dt, physics_dt)
        self.control_dt, self.physics_dt = float(control_dt), float(physics_dt)
        if integrator not in integrators:
            raise SoarobotError(f"integrator {integrator!r} is not one of {list(integrators)} for a {self.kind} plant")
        self.integrator = integrator
        if acceleration not in ACCELERATION_MODES:
            raise SoarobotError(f"acceleration must be one of {list(ACCELERATION_MODES)}, got {acceleration!r}")
        self.acceleration = acceleration
        if not (math.isfinite(filter_cutoff) and filter_cutoff > 0):
            raise SoarobotError(f"filter_cutoff must be a finite number > 0 Hz, got {filter_cutoff}")
        self.filter_cutoff = float(filter_cutoff)
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * self.filter_cutoff * self.control_dt)
        sig = np.zeros(3) if noise is None else np.asarray(noise, dtype=np.float64)
        if sig.shape != (3,) or not np.isfinite(sig).all() or (sig < 0).any():
            raise SoarobotError(f"noise must be three standard deviations (σ_q, σ_qd, σ_qdd) ≥ 0, got {noise!r}")
        self.noise = sig
        self.seed = int(seed)
        self.limits = np.array(chain.effort_limits, dtype=np.float64)
        self.q, self.qd, self.qdd = np.zeros(n), np.zeros(n), np.zeros(n)
        self.applied = np.zeros(n)
        self._qm, self._qdm, self._qddm, self._qd_prev = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        self._z = np.zeros((3, n))
        self.time = 0.0
        # the encoder side of each joint: the link itself on a rigid plant (the same arrays), the rotor when the
        # MuJoCo model has elastic joints (MujocoPlant fills its own)
        self.motor_q, self.motor_qd = self.q, self.qd
        # the measurement and actuation chain of soarobot.plant.realistic; None is the ideal plant, whose periods
        # run exactly as they always have (and in the compiled loop)
        self.realism = None
        # the tip force and joint torque of soarobot.plant.disturbances (None: none), applied every physics step
        self.disturbance = disturbance
        self._t_sub = 0.0
        if disturbance is not None and getattr(disturbance, "n", n) != n:
            raise SoarobotError(f"the disturbance is for {disturbance.n} joints, the robot has {n}")

    def _attach(self, realism, preset) -> None:
        """Take the realistic parts ``realism`` (a :class:`soarobot.plant.realistic.PlantParts`, or None) of ``preset``;
        all parts off leaves the ideal plant as it is."""
        if realism is None or realism.is_ideal:
            return
        from .realistic import RealisticChain

        self.realism = RealisticChain(realism, self, "custom" if preset is None else str(preset))

    def config(self) -> dict:
        out = {
            "type": self.kind,
            "robot": self.chain.name,
            "control_dt": self.control_dt,
            "physics_dt": self.physics_dt,
            "substeps": self.substeps,
            "integrator": self.integrator,
            "acceleration": self.acceleration,
            "filter_cutoff": self.filter_cutoff,
            "noise": self.noise.tolist(),
            "seed": self.seed,
            "effort_limits": self.limits.tolist(),
        }
        if self.realism is not None:
            out["realism"] = self.realism.config()
        if self.disturbance is not None:
            out["disturbance"] = self.disturbance.config()
        return out

    @property
    def true_masses(self) -> np.ndarray:
        """The link masses of the true robot, to score mass estimates against."""
        return np.array(self.chain.masses)

    def reset(self, q0, qd0, track_acceleration: bool = True) -> None:
        """Put the robot at (q0, q̇0) with zero torque. ``track_acceleration=False`` skips computing the true q̈
        after every period, for controllers that do not use it."""
        n = self.n
        self.track_acceleration = bool(track_acceleration)
        self.q[:] = as_vector(q0, n, "q0")
        self.qd[:] = as_vector(qd0, n, "qd0")
        self.applied[:] = 0.0
        self.time = 0.0
        self._rng = np.random.default_rng(self.seed)
        self._qd_prev[:] = self.qd
        self._qddm[:] = 0.0
        self._reset_physics()
        if self.realism is not None:
            self.realism.reset(self)

    def measure(self, need_acceleration: bool):
        """What the controller sees now: (q, q̇, q̈) buffers, q̈ only filled if ``need_acceleration``."""
        if self.realism is not None:
            return self.realism.measure(self, need_acceleration)
        mode = self.measure_mode(need_acceleration)
        z = self._z
        for row, active in enumerate(self.noise_rows(mode)):
            if active:
                z[row] = self._rng.standard_normal(self.n)
        _measure(
            self.q,
            self.qd,
            self.qdd,
            z,
            self.noise,
            mode,
            self._alpha,
            self.control_dt,
            self._qm,
            self._qdm,
            self._qddm,
            self._qd_prev,
        )
        return self._qm, self._qdm, self._qddm

    def measure_mode(self, need_acceleration: bool) -> int:
        """How :func:`_measure` fills q̈: ``MEASURE_NO_QDD``, ``MEASURE_IDEAL`` or ``MEASURE_FILTERED``."""
        if not need_acceleration:
            return MEASURE_NO_QDD
        return MEASURE_IDEAL if self.acceleration == "ideal" else MEASURE_FILTERED

    def noise_rows(self, mode: int) -> tuple[bool, bool, bool]:
        """Which of q, q̇, q̈ get a noise draw of n standard normals each period, in the order they are drawn."""
        sq, sqd, sqdd = self.noise
        return sq > 0, sqd > 0, mode == MEASURE_IDEAL and sqdd > 0

    def step(self, tau) -> None:
        """Hold ``tau`` (clipped at the actuator limits) for one control period; ``applied`` is then the torque
        the actuators exerted."""
        tau = np.asarray(tau, dtype=np.float64)
        if tau.shape != self.applied.shape or not np.isfinite(tau).all():  # the compiled clip reads n entries
            as_vector(tau, self.n, "tau")
        _clip(tau, self.limits, self.applied)
        self._before_period()
        self._t_sub = self.time
        ok = self._advance() if self.realism is None else self.realism.advance(self)
        if not ok:
            raise self.not_finite()
        self.time += self.control_dt

    def _before_period(self) -> None:
        """What changes in the true robot before a period's physics (a payload picked up); nothing here."""

    def next_change(self) -> float:
        """The time (s) of the next change :meth:`_before_period` will make, made before the physics of the first
        period that starts at or after it (within 1e-12 s); inf when none is due. The compiled loop stops its
        stretch there and calls :meth:`_before_period` itself (:mod:`soarobot.simulation.loop`)."""
        return math.inf

    def holding_torque(self) -> np.ndarray:
        """The joint torques that hold the robot at its present state with zero acceleration (gravity and
        velocity terms): what the drives exert before a run that starts from rest."""
        raise SoarobotError(f"the {self.kind} plant cannot say its holding torque")

    def not_finite(self) -> PlantDiverged:
        """The error for a state that stopped being finite during the period that ends at time + control_dt."""
        t = self.time + self.control_dt
        return PlantDiverged(
            f"{self.kind} plant diverged at t = {t:.4f} s: the state is not finite (physics_dt "
            f"{self.physics_dt} s, integrator {self.integrator})",
            t,
        )

    def _disturbance_now(self):
        """(F_t, τ_d) of the disturbance (soarobot.plant.disturbances) at the start of the physics step about to be
        taken, which each plant's :meth:`_substep` holds over that step (both plants alike, so they agree); the
        clock then moves on by one step."""
        t = self._t_sub
        self._t_sub += self.physics_dt
        return self.disturbance.tip_force(t), self.disturbance.joint_torque(t)

    def _advance_disturbed(self) -> bool:
        """:meth:`_advance` of an ideal plant with a disturbance: the period one physics step at a time."""
        for _ in range(self.substeps):
            if not self._substep(self.applied, None):
                return False
        self._finish_period()
        return True

    @abstractmethod
    def _reset_physics(self) -> None:
        """Bring the physics to the plant's (q, q̇) and compute q̈ there."""

    @abstractmethod
    def _advance(self) -> bool:
        """One control period; False if the state stopped being finite."""

    @abstractmethod
    def _substep(self, torque: np.ndarray, friction) -> bool:
        """One physics step under the motor ``torque`` (n,) and, if not None, the extra joint ``friction``
        torque (n,) on the motor side; the realistic chain's period is made of these. False if not finite."""

    @abstractmethod
    def _finish_period(self) -> None:
        """After a realistic period's substeps: read the state (and q̈ when tracked)."""


# The plants' compiled parts that the closed loop (soarobot.simulation.loop) calls, under the names it imports them by.
clip_kernel, measure_kernel, soa_advance = _clip, _measure, _soa_advance
