"""A plant as imperfect as a real robot (issue 28, item 1): the parts, their presets, and the chain that runs them.

:class:`PlantParts` names every part and its setting; :data:`PRESETS` holds ``ideal`` (every part off: the
plant of before, bit-identical records, compiled loop) and ``industrial`` (every part on at typical values for
the IRB 6620, each with its source in models/irb6620/README.md, "Realistic plant"). :func:`plant_parts` takes a
preset name and a dict of per-part overrides (a scenario's ``plant_preset`` and ``plant_set``, or
``soarobot simulate --plant-preset … --plant-set KEY=VALUE``). :func:`soarobot.simulation.scenario.plant_from_preset` builds a plant of a
preset for a robot, for callers outside the scenario machinery.

The parts (:mod:`soarobot.plant.sensing`, :mod:`soarobot.plant.actuation`, :mod:`soarobot.plant.elastic`):

====================  ==========================================================================================
``encoder_counts``    counts per motor turn; with ``gear_ratio`` the joint-side step 2π/(counts·N); None: exact q
``velocity_filter``   Hz: q̇ from one-period differences of the reading through a first-order low-pass; None: exact
``acceleration_filter`` Hz: q̈ likewise from the filtered q̇; None: as the run's ``acceleration`` says
``delay``             whole control periods between the measurement and the torque it gives (0: none)
``current_loop``      Hz: bandwidth of the first-order torque lag; None: none
``torque_noise``      σ of the exerted torque, a fraction of the rated torque (the effort limit); 0: none
``torque_ripple``     amplitude of a ripple of ``ripple_harmonic`` periods per motor turn, same fraction; 0: none
``elastic``           two-mass joints with ``stiffness`` (N·m/rad), reflected ``rotor_inertia`` J_m·N² from the
                      motor's ``motor_inertia`` (kg·m²), damping ratio ``gear_damping`` (mujoco plant only)
``friction``          Coulomb/viscous friction (``coulomb_share``, ``viscous_share`` of the effort limit, as
                      :func:`soarobot.plant.uncertainty.assumed_friction`) with a Stribeck term of static/Coulomb
                      ``static_ratio`` and velocity ``stribeck_velocity`` (rad/s) (mujoco plant only)
``physics_dt``        an upper bound on the physics step (s) the parts need (the elastic wrist's resonance)
====================  ==========================================================================================

A realistic plant runs in the compiled closed loop (:func:`soarobot.simulation.loop._run_stepwise`) as in the reference
Python loop, through the same compiled kernels of sensing.py, actuation.py and elastic.py, with the same record to
the last bit (tests/test_loop_realistic.py); its state is the arrays and named tuples those kernels take.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .actuation import actuation_reset, actuation_state, delay_kernel, torque_kernel
from .elastic import stribeck_kernel
from ..foundation.errors import SoarobotError
from .sensing import group_delay, quantisation_step, sense_kernel, sensing_reset, sensing_state


@dataclass(frozen=True)
class PlantParts:
    """Every part of the realistic plant and its setting; the defaults are the ideal plant (all off)."""

    encoder_counts: int | None = None
    gear_ratio: tuple | None = None
    velocity_filter: float | None = None
    acceleration_filter: float | None = None
    delay: int = 0
    current_loop: float | None = None
    torque_noise: float = 0.0
    torque_ripple: float = 0.0
    ripple_harmonic: int = 6
    elastic: bool = False
    stiffness: tuple | None = None
    motor_inertia: tuple | None = None
    gear_damping: float = 0.05
    friction: bool = False
    coulomb_share: float = 0.02
    viscous_share: float = 0.02
    static_ratio: float = 1.5
    stribeck_velocity: float = 0.01
    physics_dt: float | None = None

    @property
    def is_ideal(self) -> bool:
        """No part is on: the plant of before."""
        return (
            self.encoder_counts is None
            and self.velocity_filter is None
            and self.acceleration_filter is None
            and self.delay == 0
            and self.current_loop is None
            and self.torque_noise == 0
            and self.torque_ripple == 0
            and not self.elastic
            and not self.friction
        )

    @property
    def changes_mjcf(self) -> bool:
        """The parts that are the MuJoCo model's own: elastic joints, friction, the motors' inertia."""
        return not self.is_ideal and (
            self.elastic or self.friction or (self.motor_inertia is not None and self.gear_ratio is not None)
        )

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}


# The IRB 6620's realistic values, joints 1-6; each one's source is in models/irb6620/README.md, "Realistic plant".
INDUSTRIAL = PlantParts(
    encoder_counts=2**20,
    gear_ratio=(200.0, 200.0, 200.0, 150.0, 150.0, 100.0),
    velocity_filter=250.0,
    acceleration_filter=50.0,
    delay=1,
    current_loop=1000.0,
    torque_noise=0.005,
    torque_ripple=0.01,
    ripple_harmonic=6,
    elastic=True,
    stiffness=(2.0e6, 2.0e6, 1.0e6, 2.0e5, 2.0e5, 1.0e5),
    motor_inertia=(4e-3, 4e-3, 2e-3, 5e-4, 5e-4, 3e-4),
    gear_damping=0.05,
    friction=True,
    coulomb_share=0.02,
    viscous_share=0.02,
    static_ratio=1.5,
    stribeck_velocity=0.01,
    physics_dt=2.5e-4,
)
PRESETS = {"ideal": PlantParts(), "industrial": INDUSTRIAL}
_PER_JOINT = ("gear_ratio", "stiffness", "motor_inertia")
_OFF = ("none", "off", "false", "no")


def plant_parts(preset: str = "ideal", overrides: dict | None = None) -> PlantParts:
    """The parts of ``preset`` with ``overrides`` ({part: value}; values may be strings as typed on the command
    line: "none"/"off" switch a part off, "a,b,c" is one value per joint), checked."""
    if isinstance(preset, PlantParts):
        base = preset
    elif not isinstance(preset, str) or preset not in PRESETS:  # a list from a TOML file is no name either
        raise SoarobotError(f"unknown plant preset {preset!r}; choose one of {list(PRESETS)}")
    else:
        base = PRESETS[preset]
    fields = {f.name: f for f in dataclasses.fields(PlantParts)}
    changes = {}
    for key, value in (overrides or {}).items():
        if key not in fields:
            raise SoarobotError(f"unknown plant part {key!r}; the parts are {list(fields)}")
        changes[key] = _value(key, value, getattr(PlantParts(), key))
    parts = dataclasses.replace(base, **changes)
    _check(parts)
    return parts


def _value(key: str, value, default):
    """One override as the part's type."""
    if isinstance(value, str):
        text = value.strip().lower()
        if text in _OFF:
            return (
                False
                if isinstance(default, bool)
                else 0
                if key == "delay"
                else 0.0
                if isinstance(default, float) and key in ("torque_noise", "torque_ripple")
                else None
            )
        if text in ("true", "on", "yes"):
            return True
        try:
            nums = [float(x) for x in text.split(",")]
        except ValueError:
            raise SoarobotError(f"plant part {key}: cannot read {value!r} as a number, a list or on/off") from None
        value = nums if (len(nums) > 1 or key in _PER_JOINT) else nums[0]
    if key in _PER_JOINT and value is not None:
        return tuple(float(x) for x in np.ravel(value))
    if key in ("encoder_counts", "delay", "ripple_harmonic") and value is not None and not isinstance(value, bool):
        if float(value) != int(float(value)):
            raise SoarobotError(f"plant part {key} must be a whole number, got {value!r}")
        return int(float(value))
    return value


def _check(p: PlantParts) -> None:
    """Each setting in its range, in one line that names the part."""

    def positive(key, allow_none=True):
        v = getattr(p, key)
        if v is None and allow_none:
            return
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise SoarobotError(f"plant part {key} must be a finite number > 0 or none, got {v!r}")

    for key in ("velocity_filter", "acceleration_filter", "current_loop", "physics_dt"):
        positive(key)
    for key in ("gear_damping", "coulomb_share", "viscous_share", "stribeck_velocity"):
        positive(key, allow_none=False)
    for key in ("torque_noise", "torque_ripple"):
        v = getattr(p, key)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 <= v < 1):
            raise SoarobotError(f"plant part {key} must be a fraction of the rated torque in [0, 1), got {v!r}")
    if not (isinstance(p.static_ratio, (int, float)) and p.static_ratio >= 1):
        raise SoarobotError(
            f"plant part static_ratio must be ≥ 1 (static friction at least Coulomb's), got {p.static_ratio!r}"
        )
    if p.encoder_counts is not None and p.encoder_counts <= 0:
        raise SoarobotError(f"plant part encoder_counts must be > 0 or none, got {p.encoder_counts}")
    if p.delay < 0:
        raise SoarobotError(f"plant part delay must be a whole number of control periods ≥ 0, got {p.delay}")
    needs = [
        ("encoder_counts", "gear_ratio"),
        ("torque_ripple", "gear_ratio"),
        ("elastic", "stiffness"),
        ("elastic", "motor_inertia"),
        ("elastic", "gear_ratio"),
    ]
    for part, need in needs:
        if getattr(p, part) and getattr(p, need) is None:
            raise SoarobotError(f"plant part {part} needs {need} (one value per joint)")


def _per_joint(p: PlantParts, key: str, n: int) -> np.ndarray:
    v = np.asarray(getattr(p, key), dtype=np.float64)
    if v.shape != (n,) or not (np.isfinite(v).all() and (v > 0).all()):
        raise SoarobotError(f"plant part {key} needs {n} values > 0 (one per joint), got {v.tolist()}")
    return v


def elastic_constants(p: PlantParts, n: int, rigid: bool = False) -> tuple:
    """(stiffness k, gear damping c = 2ζ√(k J_r), reflected rotor inertia J_r = J_m N²) per joint; with ``rigid``
    (None, None, J_r)."""
    jr = _per_joint(p, "motor_inertia", n) * _per_joint(p, "gear_ratio", n) ** 2
    if rigid:
        return None, None, jr
    k = _per_joint(p, "stiffness", n)
    return k, 2.0 * p.gear_damping * np.sqrt(k * jr), jr


def with_known_motors(model, parts: PlantParts | None):
    """The controller's model ``model`` (a chain) with the motors' reflected inertia J_m N² of ``parts`` as its
    armature: a drive's motor inertia and gear ratio are datasheet numbers a controller is given. Unchanged when
    the parts have no motor inertia."""
    if parts is None or not parts.changes_mjcf or parts.motor_inertia is None or parts.gear_ratio is None:
        return model
    return model.replace(armature=np.asarray(model.armature) + elastic_constants(parts, model.dof, rigid=True)[2])


def friction_constants(p: PlantParts, chain) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(viscous F_v, Coulomb F_c, static F_s) per joint of ``chain``."""
    from .uncertainty import assumed_friction

    fv, fc = assumed_friction(chain, p.coulomb_share, p.viscous_share)
    return fv, fc, fc * p.static_ratio


class RealisticChain:
    """The realistic parts of one plant at run time: sensing, actuation, the Stribeck excess. The plant calls
    :meth:`reset`, :meth:`measure` and :meth:`advance` in place of its ideal ones."""

    def __init__(self, parts: PlantParts, plant, preset: str):
        n, dt, h = plant.n, plant.control_dt, plant.physics_dt
        self.parts, self.preset, self.n = parts, preset, n
        gear = _per_joint(parts, "gear_ratio", n) if parts.gear_ratio is not None else np.ones(n)
        step = quantisation_step(parts.encoder_counts, gear) if parts.encoder_counts is not None else None
        diff_a = parts.acceleration_filter is not None or plant.acceleration == "filtered"
        cutoff_a = parts.acceleration_filter if parts.acceleration_filter is not None else plant.filter_cutoff
        if diff_a:
            plant.acceleration = "filtered"
        self.sensing = sensing_state(
            n, dt, step, parts.velocity_filter, cutoff_a, parts.velocity_filter is not None, diff_a
        )
        rated = np.asarray(plant.limits, dtype=np.float64)
        if (parts.torque_noise or parts.torque_ripple) and not np.isfinite(rated).all():
            raise SoarobotError(
                "torque_noise and torque_ripple are fractions of the rated torque: every joint needs "
                "a finite effort limit"
            )
        rated = np.where(np.isfinite(rated), rated, 0.0)
        self.actuation = actuation_state(
            n,
            parts.delay,
            h,
            parts.current_loop,
            parts.torque_noise * rated,
            parts.torque_ripple * rated,
            parts.ripple_harmonic * gear,
            plant.limits,
        )
        self.stiffness = elastic_constants(parts, n)[0] if parts.elastic else None
        self.stribeck = None
        if parts.friction:
            _, fc, fs = friction_constants(parts, plant.chain)
            self.stribeck = (
                np.ascontiguousarray(fc, dtype=np.float64),
                np.ascontiguousarray(fs, dtype=np.float64),
                float(parts.stribeck_velocity),
            )
        self.seed = plant.seed
        # the kernels' buffers: σ_q noise, the held command, a step's torque, the Stribeck excess
        self._q_noise, self._u, self._tau, self._friction = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)

    def config(self) -> dict:
        s = self.sensing
        out = {
            "preset": self.preset,
            "parts": self.parts.to_dict(),
            "encoder_step": s.step.tolist(),
            "q_from": "encoder on the rotor (motor side)"
            if self.parts.elastic
            else ("encoder" if self.parts.encoder_counts is not None else "exact"),
            "qd_from": "filtered differences" if s.diff_v else "exact",
            "qdd_from": "filtered differences" if s.diff_a else "exact (ideal)",
        }
        if s.diff_v:
            out["qd_group_delay"] = group_delay(s.alpha_v, s.dt)
        if s.diff_a:
            out["qdd_group_delay"] = group_delay(s.alpha_a, s.dt) + (out.get("qd_group_delay") or 0.0)
        return out

    def reset(self, plant) -> None:
        """The drives hold the robot at its start: the springs wound up by the holding torque, the queued commands
        and the torque loop at it; the filters at rest on the first reading."""
        hold = np.clip(plant.holding_torque(), -plant.limits, plant.limits)
        if self.stiffness is not None:
            plant.preload_rotors(hold / self.stiffness)
        actuation_reset(self.actuation, hold)
        sensing_reset(self.sensing, plant.motor_q, plant.motor_qd)
        self._rng = np.random.default_rng([self.seed, 28])  # the torque noise's own stream

    def measure(self, plant, need_acceleration: bool):
        """The period's reading (:func:`soarobot.plant.sensing.sense_kernel`): the encoder plus σ_q noise, the
        filtered differences, then σ_q̇ noise on q̇; q̈ only when ``need_acceleration``."""
        sq, sqd, _ = plant.noise
        rng = plant._rng
        if sq > 0:
            self._q_noise[:] = sq * rng.standard_normal(self.n)
        s = self.sensing
        sense_kernel(s, plant.motor_q, plant.motor_qd, plant.qdd, self._q_noise, sq > 0)
        plant._qm[:] = s.q
        plant._qdm[:] = s.qd + sqd * rng.standard_normal(self.n) if sqd > 0 else s.qd
        plant._qddm[:] = s.qdd if need_acceleration else 0.0
        return plant._qm, plant._qdm, plant._qddm

    def advance(self, plant) -> bool:
        """One control period: the command of ``delay`` periods ago, through the torque loop with ripple and
        noise (:func:`soarobot.plant.actuation.torque_kernel`), over the physics steps; ``plant.applied`` is then
        the mean torque the motors exerted. The compiled loop's ``_realistic_period`` takes the same steps."""
        a, u, tau = self.actuation, self._u, self._tau
        delay_kernel(a, plant.applied, u)
        total = np.zeros(self.n)
        noisy = bool(a.sigma.any())
        for _ in range(plant.substeps):
            theta, theta_dot = plant.motor_state()
            torque_kernel(a, u, theta, self._rng.standard_normal(self.n) if noisy else self._q_noise, noisy, tau)
            friction = None
            if self.stribeck is not None:
                stribeck_kernel(theta_dot, *self.stribeck, self._friction)
                friction = self._friction
            if not plant._substep(tau, friction):
                return False
            total += tau
        plant.applied[:] = total / plant.substeps
        plant._finish_period()
        return True


def check_scenario_parts(preset: str, overrides, plant: str) -> dict:
    """A scenario's ``plant_preset`` and ``plant_set`` checked (one line naming the part); the overrides as a dict
    of JSON-ready values."""
    if overrides is None:
        overrides = {}
    if not isinstance(overrides, dict):
        raise SoarobotError(f"plant_set must be a dict of plant parts and values, got {overrides!r}")
    parts = plant_parts(preset, overrides)
    if plant == "soa" and parts.changes_mjcf:
        raise SoarobotError(
            f"plant preset {preset!r}: elastic joints, motor inertia and friction need the mujoco "
            "plant (set elastic, friction and motor_inertia to none for the soa plant)"
        )
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in overrides.items()}


def realistic_physics_dt(parts: PlantParts | None, physics_dt: float) -> float:
    """The physics step a run takes: its own, or the parts' bound when that is smaller."""
    if parts is None or parts.is_ideal or parts.physics_dt is None:
        return physics_dt
    return min(physics_dt, parts.physics_dt)
