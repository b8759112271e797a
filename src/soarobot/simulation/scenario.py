"""The run description: a :class:`Scenario` names a closed-loop run by names and numbers, and the factories
here build its robot's controller model, plant, controller and trajectory; :func:`run_scenario` builds them and
runs :func:`soarobot.simulation.simulator.simulate`, recording the resolved configuration. The configuration the
``soarobot simulate`` command, the study and the sweep share. A robot without a shipped MJCF gets its MuJoCo
plant exported from its chain (:func:`export_plant_model`).
"""

from __future__ import annotations

import contextlib
import json
import os
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..foundation import warmup
from ..model.chain import SerialChain
from ..foundation.checks import as_flat_vector, as_per_joint, as_vector, positive_number
from ..control import BUILT_IN
from ..foundation.errors import SoarobotError, SoarobotWarning
from ..plant.mujoco import MujocoPlant
from ..plant.base import Plant
from ..plant.soa import SoaPlant
from .simulator import LOOPS, SimulationResult, simulate
from ..control.trajectories import JointSine, TipEllipse, Trajectory

# The shipped IRB 6620's own trajectory defaults, those of the thesis's ch. 6 (its study TOML gives the
# same numbers): the joint sinusoid's q0, amplitudes (rad) and 0.25 Hz, and a vertical ellipse (world y–z
# plane) started at the tip of that q0, tool orientation held. Any other robot gets defaults derived from
# its own joint ranges, speed limits and reach (soarobot.control.trajectories.home_pose and the functions after it).
SINE_DEFAULTS = {
    "offset": [0.0, 0.3, -0.3, 0.0, 0.6, 0.0],
    "amplitude": [0.5, 0.4, 0.4, 0.8, 0.6, 1.0],
    "frequency": 0.25,
}
ELLIPSE_DEFAULTS = {"q_start": [0.0, 0.3, -0.3, 0.0, 0.6, 0.0], "semi_axes": [0.3, 0.2], "period": 4.0, "plane": "yz"}
SHIPPED_DEFAULTS = {
    "irb6620": {
        "joint-sine": SINE_DEFAULTS,
        "ellipse": ELLIPSE_DEFAULTS,
        "point-to-point": {"q_start": SINE_DEFAULTS["offset"]},
    }
}
TRAJECTORIES = ("joint-sine", "ellipse", "point-to-point", "csv")
# The parameters each trajectory takes (in the study TOML's [trajectory.NAME] and in trajectory_params).
TRAJECTORY_PARAMETERS = {
    "joint-sine": ("offset", "amplitude", "frequency", "phase"),
    "ellipse": ("q_start", "semi_axes", "period", "centre", "plane", "orientation", "grid_dt", "min_singular_value"),
    "point-to-point": ("q_start", "q_end", "move_time", "t0"),
    "csv": ("path", "boundary"),
}
CONTROLLERS = tuple(c.name for c in BUILT_IN)  # the laws of soarobot.control.registry
PLANTS = ("mujoco", "soa")
# What the controller makes of its model's joint friction: "none" zeroes it (no friction compensation at all);
# "viscous" (default) is the laws' own damping ⊙ q̇ term, the Coulomb friction left out; "full" feeds forward
# both from the desired velocity instead (soarobot.control.feedforward.FrictionFeedForward)
FRICTION_FEEDFORWARD = ("none", "viscous", "full")


def make_trajectory(name: str, chain: SerialChain, duration: float, **params) -> Trajectory:
    """The trajectory ``name`` for ``chain``, ``duration`` seconds long:

    - "joint-sine": :class:`JointSine` with ``offset``, ``amplitude``, ``frequency`` (Hz), ``phase`` (rad),
      each one number or one per joint;
    - "ellipse": :class:`TipEllipse` with ``q_start`` (one per joint), ``semi_axes`` (2, m), ``period`` (s),
      ``centre`` (3, m), ``plane`` ("xy", "yz", "xz" or two unit vectors), ``orientation``, ``grid_dt``,
      ``min_singular_value``;
    - "point-to-point": :class:`Quintic` from ``q_start`` to ``q_end`` (one per joint) in ``move_time`` s
      from ``t0``;
    - "csv": :class:`TableTrajectory` read from the CSV file ``path``, with ``boundary``.

    Parameters not given take the robot's defaults: the shipped IRB 6620's are those of the thesis
    (SINE_DEFAULTS, ELLIPSE_DEFAULTS); any other robot's are derived from its joint ranges, speed limits and
    reach (:func:`soarobot.control.trajectories.home_pose`, :func:`~soarobot.control.trajectories.default_amplitude`, …).
    A parameter of the wrong length is refused naming it and the robot's number of joints."""
    from ..control.trajectories import (
        ELLIPSE_FRACTION,
        ELLIPSE_PERIOD,
        Quintic,
        TableTrajectory,
        default_amplitude,
        default_frequency,
        default_move_time,
        home_pose,
        reach,
    )

    if name not in TRAJECTORIES:
        raise SoarobotError(f"unknown trajectory {name!r}; choose one of {list(TRAJECTORIES)}")
    unknown = sorted(set(params) - set(TRAJECTORY_PARAMETERS[name]))
    if unknown:
        raise SoarobotError(
            f"trajectory {name!r} has no parameter(s) {unknown}; it takes {list(TRAJECTORY_PARAMETERS[name])}"
        )
    n = chain.dof
    p = {**SHIPPED_DEFAULTS.get(chain.name, {}).get(name, {}), **params} if chain.dof == 6 else dict(params)

    def per_joint(key, default):  # one number for every joint, or one per joint
        return as_per_joint(p[key] if key in p else default(), n, key)

    def pose(key, default):  # one number per joint
        return as_vector(p[key] if key in p else default(), n, key)

    if name == "joint-sine":
        offset = per_joint("offset", lambda: home_pose(chain))
        amplitude = per_joint("amplitude", lambda: default_amplitude(chain, offset))
        frequency = per_joint("frequency", lambda: default_frequency(chain, amplitude))
        return JointSine(offset, amplitude, frequency, per_joint("phase", lambda: 0.0))
    if name == "point-to-point":
        q_start = pose("q_start", lambda: home_pose(chain))
        sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
        q_end = pose("q_end", lambda: q_start + sign * default_amplitude(chain, q_start))
        if "move_time" not in p:
            return Quintic(q_start, q_end, default_move_time(chain, q_start, q_end), p.get("t0", 0.0))
        return Quintic(q_start, q_end, positive_number(p["move_time"], "move_time", unit="s"), p.get("t0", 0.0))
    if name == "csv":
        if "path" not in p:
            raise SoarobotError("trajectory 'csv' needs the path of its CSV file (path=..., --csv-path)")
        return TableTrajectory.from_csv(p.pop("path"), chain, **p)
    q_start = pose("q_start", lambda: home_pose(chain))
    a = ELLIPSE_FRACTION * reach(chain)
    rest = {k: v for k, v in p.items() if k != "q_start"}
    rest.setdefault("semi_axes", [a, 2.0 * a / 3.0])
    rest.setdefault("period", ELLIPSE_PERIOD)
    return TipEllipse(chain, q_start, duration=duration, **rest)


def model_with_mass_factor(truth: SerialChain, mass_factor) -> SerialChain:
    """The controller's model: ``truth`` with every link's mass and inertia ×``mass_factor`` (a scalar or one
    factor per link), each factor a finite number > 0."""
    factor = as_flat_vector(mass_factor, "mass_factor")
    if not (factor > 0).all():
        raise SoarobotError(
            f"mass_factor must be > 0 (the model's masses are the true ones times it), got "
            f"{np.asarray(mass_factor).tolist()}"
        )
    return truth.scaled(factor if np.ndim(mass_factor) else float(factor[0]))


def controller_model(truth: SerialChain, mass_factor=1.0, model=None, tip_link=None, parts=None) -> SerialChain:
    """The controller's model: the chain of the file ``model`` (a parameter TOML or URDF, e.g. one written by
    ``soarobot identify``) if given, else ``truth``, with every link's mass and inertia ×``mass_factor``. A model
    file must describe the same joints as the true robot, in the same order.

    With a realistic plant's ``parts`` (:mod:`soarobot.plant.realistic`) whose motors have inertia, the robot's
    own model is given the motors' reflected inertia as armature (a datasheet number a controller is told,
    ``with_known_motors``). A model file is taken as it is: the model ``soarobot identify`` writes from a
    realistic plant has the rotors in its identified armature already, and adding them again would count them
    twice; a warning says so when such a file has no armature at all."""
    from ..plant.realistic import with_known_motors

    if model is None:
        return with_known_motors(model_with_mass_factor(truth, mass_factor), parts)
    from ..model.robots import load_robot

    base = load_robot(model, tip_link=tip_link)
    if base.joint_names != truth.joint_names:
        raise SoarobotError(
            f"the model {model} has joints {list(base.joint_names)}, the robot "
            f"{list(truth.joint_names)}: a controller's model must describe the same joints"
        )
    if with_known_motors(base, parts) is not base and not np.any(base.armature):
        warnings.warn(
            f"the model {model} has no armature, but the plant's motors have inertia: the controller does not "
            "know them (a model file is taken as it is; give it the motors' reflected inertia J_m N² as "
            "armature to tell it)",
            SoarobotWarning,
            stacklevel=2,
        )
    return model_with_mass_factor(base, mass_factor)


def plant_model(robot: SerialChain, path, tip_link=None) -> SerialChain:
    """The chain of the file ``path`` (a parameter TOML or URDF, e.g. the measured_robot.toml that
    ``soarobot identify`` writes) for the plant to run instead of ``robot``; it must have the same joints."""
    from ..model.robots import load_robot

    chain = load_robot(path, tip_link=tip_link)
    if chain.joint_names != robot.joint_names:
        raise SoarobotError(
            f"the plant model {path} has joints {list(chain.joint_names)}, the robot "
            f"{list(robot.joint_names)}: a plant model must describe the same joints"
        )
    return chain


def export_plant_model(chain: SerialChain, folder) -> str:
    """Write the MJCF of ``chain`` (robot file named after the chain, and scene) into ``folder``, created if
    needed, and return the robot file's path: the MuJoCo plant of a robot given only as a URDF or parameter
    file (:func:`soarobot.recursions.export.mjcf_for_chain` with ``named=True``)."""
    from ..recursions.export import mjcf_for_chain

    return mjcf_for_chain(chain, folder, named=True)


def _private_model_dir() -> str:
    """A temporary folder for exported plant models, removed when the interpreter exits."""
    import atexit
    import shutil
    import tempfile

    folder = tempfile.mkdtemp(prefix="soarobot-model-")
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return folder


def make_plant(
    plant: str, truth: SerialChain, robot: str = "irb6620", mjcf=None, *, model_dir=None, **settings
) -> Plant:
    """The plant ``plant`` for the true robot ``truth``, with the plant ``settings`` (control_dt, physics_dt,
    integrator, …). "mujoco": ``mjcf`` if given, else the shipped MJCF for irb6620, else the MJCF exported
    from ``truth`` into ``model_dir`` (default: a private temporary folder removed at exit); "soa": the SOA
    model."""
    from ..model.robots import MJCF_SUFFIXES, irb6620_mjcf_path

    if plant == "mujoco":
        if mjcf is None:
            if robot == "irb6620":
                mjcf = irb6620_mjcf_path()
            elif truth.source.lower().endswith(MJCF_SUFFIXES):
                mjcf = truth.source  # a robot read from an MJCF runs on that same file
        # else the MJCF exported from truth (MujocoPlant.from_chain, export_plant_model's file)
        return MujocoPlant.from_chain(
            truth, mjcf=mjcf, folder=_private_model_dir() if model_dir is None else model_dir, **settings
        )
    if plant == "soa":
        return SoaPlant(truth, **settings)
    raise SoarobotError(f"unknown plant {plant!r}; choose one of {list(PLANTS)}")


def plant_from_preset(
    preset: str,
    truth,
    overrides: dict | None = None,
    plant: str = "mujoco",
    mjcf=None,
    robot: str = "irb6620",
    **settings,
):
    """A plant (``plant``: "mujoco" or "soa", as :func:`make_plant`) of the robot ``truth`` with the parts of
    ``preset`` and ``overrides`` (:func:`soarobot.plant.realistic.plant_parts`); ``robot`` and ``mjcf`` pick its MJCF
    as for make_plant; ``settings`` as the plant takes them. The physics step is bounded by the parts'
    ``physics_dt``."""
    from ..plant.realistic import plant_parts, realistic_physics_dt

    parts = plant_parts(preset, overrides)
    settings["physics_dt"] = realistic_physics_dt(parts, settings.get("physics_dt", 1e-3))
    return make_plant(plant, truth, robot, mjcf, realism=parts, preset=preset, **settings)


def _choice(value, choices, what: str) -> str:
    if value not in choices:
        raise SoarobotError(f"{what} must be one of {list(choices)}, got {value!r}")
    return value


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run, by names and numbers: the configuration that :func:`run_scenario`, the study
    (one per scenario and controller) and ``soarobot simulate`` share. Checked on construction; the
    controller's and trajectory's own parameters are checked when they are built.

    The true robot ``robot`` (a shipped name, a URDF or a parameter file; ``tip_link`` another tip) runs on
    ``plant`` ("mujoco": ``mjcf``, the shipped MJCF or one exported from the robot into ``model_dir``;
    "soa": the SOA model) at ``control_dt``/``physics_dt`` with ``integrator``, ``acceleration``,
    ``filter_cutoff``, measurement ``noise`` (σ of q, q̇, q̈) and ``seed``. ``controller`` (one of
    :data:`CONTROLLERS`: ctc, act, slotine-li, pdg, passivity; with ``controller_params``) has the robot as its
    model with every link's mass, first moment and inertia ×``mass_factor`` (a scalar or one factor per link) and tracks ``trajectory``
    (joint-sine, ellipse, point-to-point, csv; with ``trajectory_params``, see :func:`make_trajectory`) for
    ``duration`` seconds. ``model``: a parameter TOML or URDF to use as the controller's model instead of the
    robot (:func:`controller_model`). ``allow_unstable`` and ``loop`` as for :func:`simulate`. ``plant_preset``
    ("ideal", "industrial") and ``plant_set`` ({part: value}) choose the realistic plant's parts
    (:mod:`soarobot.plant.realistic`; the controller's model then knows the motors' inertia). ``plant_model``: a
    parameter TOML or URDF with the robot's joints that the plant runs instead of the robot (e.g. the
    measured_robot.toml of ``soarobot identify``; its MJCF is exported from it), while the robot stays the
    controller's model unless ``model`` is given. ``friction_feedforward`` (FRICTION_FEEDFORWARD): what the
    controller makes of its model's joint friction."""

    controller: str = "ctc"
    trajectory: str = "joint-sine"
    mass_factor: float | tuple = 1.0
    duration: float = 10.0
    robot: str = "irb6620"
    tip_link: str | None = None
    plant: str = "mujoco"
    mjcf: str | None = None
    model_dir: str | None = None
    control_dt: float = 1e-3
    physics_dt: float = 1e-3
    integrator: str = "rk4"
    acceleration: str = "ideal"
    filter_cutoff: float = 100.0
    noise: tuple | None = None
    seed: int = 0
    controller_params: dict = field(default_factory=dict)
    trajectory_params: dict = field(default_factory=dict)
    allow_unstable: bool = False
    loop: str = "auto"
    model: str | None = None
    plant_preset: str = "ideal"
    plant_set: dict = field(default_factory=dict)
    disturbance: tuple | None = None  # term dicts of soarobot.plant.disturbances.from_config
    robot_options: dict = field(default_factory=dict)  # load_robot's lenient and package_path
    plant_model: str | None = None  # a parameter TOML or URDF the plant runs instead of the robot
    friction_feedforward: str = "viscous"  # FRICTION_FEEDFORWARD: none, viscous (the laws' own term), full

    def __post_init__(self):
        from ..plant.realistic import check_scenario_parts

        object.__setattr__(self, "plant_set", check_scenario_parts(self.plant_preset, self.plant_set, self.plant))

        _choice(self.controller, CONTROLLERS, "controller")
        _choice(self.trajectory, TRAJECTORIES, "trajectory")
        _choice(self.plant, PLANTS, "plant")
        _choice(self.loop, LOOPS, "loop")
        _choice(self.acceleration, ("ideal", "filtered"), "acceleration")
        for key, unit in (("duration", "s"), ("control_dt", "s"), ("physics_dt", "s"), ("filter_cutoff", "Hz")):
            object.__setattr__(self, key, positive_number(getattr(self, key), key, unit=unit))
        factor = as_flat_vector(self.mass_factor, "mass_factor")
        if not (factor > 0).all():
            raise SoarobotError(
                f"mass_factor must be > 0 (the model's masses are the true ones times it), got "
                f"{np.asarray(self.mass_factor).tolist()}"
            )
        object.__setattr__(
            self, "mass_factor", tuple(factor.tolist()) if np.ndim(self.mass_factor) else float(factor[0])
        )
        for key in ("robot", "mjcf", "model_dir", "model", "plant_model"):
            v = getattr(self, key)
            if v is not None:
                object.__setattr__(self, key, os.fspath(v))
        if isinstance(self.noise, (list, np.ndarray)):  # checked by the plant
            object.__setattr__(self, "noise", tuple(np.asarray(self.noise).tolist()))
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise SoarobotError(
                f"seed must be a whole number ≥ 0 (numpy's generators take no other), got {self.seed!r}"
            )
        if not isinstance(self.robot_options, dict) or set(self.robot_options) - {"lenient", "package_path"}:
            raise SoarobotError(f"robot_options must be a dict of lenient and package_path, got {self.robot_options!r}")
        for key in ("controller_params", "trajectory_params"):
            v = getattr(self, key)
            if v is None:
                object.__setattr__(self, key, {})
            elif not isinstance(v, dict):
                raise SoarobotError(f"{key} must be a dict of parameters, got {v!r}")
            else:
                object.__setattr__(self, key, dict(v))
        unknown = sorted(set(self.trajectory_params) - set(TRAJECTORY_PARAMETERS[self.trajectory]))
        if unknown:
            raise SoarobotError(
                f"trajectory {self.trajectory!r} has no parameter(s) {unknown}; it takes "
                f"{list(TRAJECTORY_PARAMETERS[self.trajectory])}"
            )
        if self.disturbance is not None:  # the joint count is checked when the plant is built
            from ..plant.disturbances import terms_from_config

            terms = terms_from_config(self.disturbance)
            object.__setattr__(self, "disturbance", tuple(t.config() for t in terms) or None)
        _choice(self.friction_feedforward, FRICTION_FEEDFORWARD, "friction_feedforward")
        if self.plant_model is not None and self.mjcf is not None:
            raise SoarobotError(
                f"plant_model ({self.plant_model}) and mjcf ({self.mjcf}) both name the plant; "
                "give one (the plant model's MJCF is exported from it)"
            )
        if self.mjcf is not None and self.plant != "mujoco":
            raise SoarobotError(f"an MJCF ({self.mjcf}) is for the mujoco plant, not {self.plant!r}")

    def replace(self, **changes) -> "Scenario":
        """A copy with ``changes``, checked again."""
        import dataclasses

        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The fields as JSON-ready values (``Scenario(**d)`` rebuilds it)."""
        import dataclasses

        d = dataclasses.asdict(self)
        d["mass_factor"] = list(self.mass_factor) if isinstance(self.mass_factor, tuple) else self.mass_factor
        d["noise"] = None if self.noise is None else list(self.noise)
        return json.loads(json.dumps(d, default=lambda x: np.asarray(x).tolist()))


def simulate_scenario(scenario: Scenario, progress=None) -> SimulationResult:
    """Build the robot, plant, controller and trajectory that ``scenario`` names and run them
    (:func:`simulate`); the record's config holds ``scenario.to_dict()`` under "scenario"."""
    from ..plant.disturbances import from_config
    from ..model.robots import load_robot

    from ..plant.realistic import plant_parts, realistic_physics_dt

    s = scenario
    truth = load_robot(s.robot, tip_link=s.tip_link, **s.robot_options)
    parts = plant_parts(s.plant_preset, s.plant_set)
    from ..control.feedforward import controller_with_friction

    model = controller_model(truth, s.mass_factor, s.model, s.tip_link, parts)
    ctrl = controller_with_friction(s.controller, model, s.friction_feedforward, dt=s.control_dt, **s.controller_params)
    traj = make_trajectory(s.trajectory, truth, s.duration, **s.trajectory_params)
    plant_robot = truth if s.plant_model is None else plant_model(truth, s.plant_model, s.tip_link)
    # the plant last: it may export an MJCF, which bad input above should not leave behind
    the_plant = make_plant(
        s.plant,
        plant_robot,
        s.robot if s.plant_model is None else s.plant_model,
        s.mjcf,
        model_dir=s.model_dir,
        control_dt=s.control_dt,
        physics_dt=realistic_physics_dt(parts, s.physics_dt),
        integrator=s.integrator,
        acceleration=s.acceleration,
        filter_cutoff=s.filter_cutoff,
        noise=s.noise,
        seed=s.seed,
        realism=parts,
        preset=s.plant_preset,
        disturbance=from_config(s.disturbance, truth.dof),
    )
    mass_factor = list(s.mass_factor) if isinstance(s.mass_factor, tuple) else s.mass_factor
    config = {
        "robot": s.robot,
        "mass_factor": mass_factor,
        "duration": s.duration,
        "controller_name": s.controller,
        "trajectory_name": s.trajectory,
        "plant_name": s.plant,
        "scenario": s.to_dict(),
    }
    return simulate(
        ctrl,
        traj,
        the_plant,
        s.duration,
        allow_unstable=s.allow_unstable,
        progress=progress,
        config=config,
        loop=s.loop,
    )


def run_scenario(*args, progress=None, **kwargs) -> SimulationResult:
    """One closed-loop run: ``run_scenario(scenario)`` with a :class:`Scenario`, or
    ``run_scenario(controller, trajectory, mass_factor, duration, **fields)`` with Scenario's fields as
    arguments (e.g. ``run_scenario("act", "joint-sine", 1.5, 4.0, robot="arm.urdf")``). ``progress(fraction)``
    as for :func:`simulate`."""
    if args and isinstance(args[0], Scenario):
        if len(args) > 1 or kwargs:
            raise SoarobotError("run_scenario takes a Scenario alone, or Scenario's fields as arguments")
        return simulate_scenario(args[0], progress)
    return simulate_scenario(Scenario(*args, **kwargs), progress)


def _compile_loop(plant: str) -> None:
    """Compile the one loop of all laws on ``plant``, with the argument types every run gives it: by
    running two periods of computed torque on the shipped IRB 6620 (the types do not depend on the robot)."""
    os.environ[warmup.LAWS_TOGETHER] = "together"
    run_scenario("ctc", "joint-sine", 1.0, 0.002, plant=plant)


@contextlib.contextmanager
def loop_compiled_beside(plant):
    """Within a :func:`compile_laws_together` block: if the loop of all laws on ``plant`` ("mujoco",
    "soa"; None: none) is not in numba's cache, compile it in a second process (:func:`soarobot.foundation.warmup.compiled_beside`)
    while the block's own work begins. Yields that process, or None."""
    from . import loop

    if plant is None or not warmup.laws_together() or warmup.together_cached(loop._run, plant):
        yield None
        return
    with warmup.compiled_beside(_compile_loop, plant) as child:
        yield child
