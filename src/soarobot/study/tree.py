"""The study's scenarios of a kinematic tree (issue 30, item 3): a [[scenario]] with a robot of its own (``robot =
"baxter"``, example-robot-data's Baxter, or a tree's URDF; ``hands``, its two hand links) and the trajectory type
``dual-ellipse`` runs the dual-arm scenario of :mod:`soarobot.simulation.dual_arm`: both hands on ellipses
mirrored about the sagittal plane, every other joint held, the controllers' model the tree with every body's mass
and inertia × ``mass_factor``, on the MuJoCo plant exported from the same URDF (or, with [run] plant = "soa", the
tree's SOA model). Each job is :func:`~soarobot.simulation.dual_arm.run_dual_arm`, the run behind
``soarobot simulate --trajectory dual-ellipse``, and its run folder is the one ``simulate`` writes (the MJCF in
``model/``, every hand's errors in ``metrics.json`` under ``frames``), so ``soarobot animate`` replays it.

The controllers are the tree laws of :mod:`soarobot.control.tree` (ctc, act: Craig's with the SOA regressor,
slotine-li), with the parameters their [controller] tables give; ``gamma = "rule"`` (the study's gain rule,
written for a chain) is refused. Of [run], a tree scenario takes ``plant``, ``control_dt``, ``physics_dt``,
``integrator``, ``acceleration`` and ``allow_unstable``; [run]'s robot, tip_link, model, mjcf and plant_model
are the chain scenarios'. A true robot beyond the masses (payload, inertia spread, friction), the rated-load gains,
a plant model, a realistic preset and disturbances are not modelled for a tree, and refused by name.
"""

from __future__ import annotations

import os

import numpy as np

from ..foundation.errors import SoarobotError

TREE_LAWS = ("ctc", "act", "slotine-li")  # the study's laws that have a tree form (control.tree.TREE_CONTROLLERS)
RUN_KEYS = ("plant", "control_dt", "physics_dt", "integrator", "acceleration", "allow_unstable")
PLANT_SETTINGS = ("noise", "acceleration", "filter_cutoff", "seed")  # a scenario's own, as the tree's plants take
PLANT_OPTIONS = ("control_dt", "physics_dt", "integrator", "acceleration", "noise", "filter_cutoff", "seed")
# a [trajectory] table of type dual-ellipse: soarobot.simulation.dual_arm.dual_arm_ellipses's arguments
TRAJECTORY_KEYS = ("left_start", "semi_axes", "period", "plane", "normal", "hold")


def is_tree(s) -> bool:
    """Whether scenario ``s`` (a :class:`~soarobot.study.scenarios.Scenario`) is a tree's."""
    return getattr(s, "robot", None) is not None


def job_spec(config, s, controller: str) -> dict:
    """Everything that determines one tree run's result (the study resumes a run only with the same spec): the
    tree scenario's robot and hands, its trajectory, masses, duration and controller, and the [run] settings
    and plant settings a tree run takes."""
    run = {k: config.run[k] for k in RUN_KEYS if k in config.run}
    run.update(s.plant_settings)
    return {**s.job(controller), "run": run, "tree": {"robot": s.robot, "hands": list(s.hands)}}


def robot_urdf(robot: str) -> str:
    """The URDF of a tree scenario's ``robot``: "baxter" (example-robot-data's; refused, naming the package, when
    it is not installed) or a .urdf file, as ``soarobot simulate --robot`` reads it."""
    from ..simulation.dual_arm import baxter_urdf

    if robot == "baxter":
        return baxter_urdf()
    if not robot.lower().endswith(".urdf"):
        raise SoarobotError(f"a tree scenario's robot is 'baxter' or a tree's URDF, got {robot!r}")
    if not os.path.isfile(robot):
        raise SoarobotError(f"robot {robot!r}: no such file")
    return robot


def trajectory_options(params: dict) -> dict:
    """dual_arm_ellipses's keyword arguments from a dual-ellipse [trajectory] table (a plane by name: "xy", "yz",
    "xz", or two unit vectors)."""
    from ..simulation.dual_arm import PLANES

    unknown = sorted(set(params) - set(TRAJECTORY_KEYS))
    if unknown:
        raise SoarobotError(f"trajectory dual-ellipse takes {list(TRAJECTORY_KEYS)}, not {unknown}")
    out = dict(params)
    if isinstance(out.get("plane"), str):
        if out["plane"] not in PLANES:
            raise SoarobotError(f"trajectory dual-ellipse: plane must be one of {sorted(PLANES)}, got {out['plane']!r}")
        out["plane"] = PLANES[out["plane"]]
    return out


def dual_arm(spec: dict):
    """The :class:`~soarobot.simulation.dual_arm.DualArm` of a tree job's spec."""
    from ..simulation.dual_arm import dual_arm_ellipses

    hands = spec["tree"]["hands"]
    return dual_arm_ellipses(
        robot_urdf(spec["tree"]["robot"]),
        spec["duration"],
        **({"hands": tuple(hands)} if hands else {}),
        **trajectory_options(spec["trajectory_params"]),
    )


def _refused(config, s) -> list:
    """What tree scenario ``s`` asks for that a tree run does not do."""
    run = config.run
    bad = [f"a true robot of its own ({', '.join(s.truth)})"] if s.truth else []
    bad += [f"gains = {s.gains!r}"] if s.gains != "as-given" else []
    bad += ["plant_model"] if s.plant_model is not None else []
    bad += [f"{k} ({c})" for c, given in s.controller_runs.items() for k in given]
    bad += [k for k in s.plant_settings if k not in PLANT_SETTINGS]
    bad += [f"[run] plant_preset = {run['plant_preset']!r}"] if run.get("plant_preset", "ideal") != "ideal" else []
    bad += [f"[run] plant = {run['plant']!r}"] if run.get("plant", "mujoco") not in ("mujoco", "soa") else []
    for c in s.controllers:
        if s.law(c) not in TREE_LAWS:
            bad.append(f"controller {c!r} (law {s.law(c)}; a tree runs {', '.join(TREE_LAWS)})")
        elif s.controller_params.get(c, {}).get("gamma") == "rule":
            bad.append(f'controller {c!r} gamma = "rule" (the gain rule is a chain\'s; give Γ)')
    return bad


def preflight(config, s) -> None:
    """Check tree scenario ``s`` before anything runs: nothing asked that a tree run does not do; the robot
    found (example-robot-data installed for "baxter"), its hands, the masses' factors; the desired motion on
    the runs' own grid against the joint ranges and the URDF's speed limits, as
    :func:`~soarobot.simulation.tree.simulate_tree` checks it; each controller's parameters and the stability of
    its sampled loop at the start (a clearly unstable one refused unless [run] allow_unstable). The first
    problem is raised as a SoarobotError naming the scenario (and the controller)."""
    from ..control import check_loop
    from ..control.trajectories import _check_samples, sample_count
    from ..control.tree import TREE_CONTROLLERS
    from ..foundation.checks import whole_periods

    where = f"{config.source}: scenario {s.name!r}"
    bad = _refused(config, s)
    if bad:
        raise SoarobotError(f"{where}: a tree scenario does not take {'; '.join(bad)}")
    spec = job_spec(config, s, s.controllers[0])
    dt = float(config.run.get("control_dt", 1e-3))
    try:
        whole_periods(s.duration, dt)
        scenario = dual_arm(spec)
        model = scenario.tree.scaled(s.mass_factor)
        t = np.arange(sample_count(s.duration, dt)) * dt
        _check_samples(scenario.tree, scenario.trajectory, t, *scenario.trajectory.sample(t))
    except (SoarobotError, TypeError, ValueError) as e:
        raise SoarobotError(f"{where}: {_problem(e)}") from None
    q0 = scenario.trajectory.sample(np.zeros(1))[0][0]
    for c in s.controllers:
        try:
            law = TREE_CONTROLLERS[s.law(c)](model, dt=dt, **s.controller_params.get(c, {}))
            loop = check_loop(law, q0)
        except (SoarobotError, TypeError, ValueError) as e:
            raise SoarobotError(f"{where}, controller {c!r}: {_problem(e)}") from None
        if loop["status"] == "clearly unstable" and not config.run.get("allow_unstable", False):
            raise SoarobotError(
                f"{where}, controller {c!r}: {loop['message']}; lower the gains or the control period, or set "
                "[run] allow_unstable = true"
            )


def _problem(e: Exception) -> str:
    return str(e) if isinstance(e, SoarobotError) else f"a value of the wrong type ({e})"


def run(spec: dict, out_dir: str) -> tuple:
    """Run one tree job on its plant (the MuJoCo plant's MJCF exported into ``out_dir``/model/, as ``soarobot
    simulate`` does): (the record, its metrics those of ``simulate`` with every hand's errors under
    ``frames``; the divergence message or None). The caller saves the record into ``out_dir``."""
    from ..plant.base import PlantDiverged
    from ..simulation.dual_arm import run_dual_arm
    from ..simulation.simulator import compute_metrics

    run_settings = spec["run"]
    plant = run_settings.get("plant", "mujoco")
    try:
        tree_run = run_dual_arm(
            dual_arm(spec),
            spec["law"],
            spec["mass_factor"],
            folder=os.path.join(out_dir, "model") if plant == "mujoco" else None,
            plant=plant,
            params=spec["controller_params"],
            plant_options={k: run_settings[k] for k in PLANT_OPTIONS if k in run_settings},
            allow_unstable=run_settings.get("allow_unstable", False),
        )
        diverged = None
    except PlantDiverged as e:
        if e.result is None:
            raise
        tree_run, diverged = e.result, str(e)
    result = tree_run.result
    half = result.time >= 0.5 * float(result.config["duration"])
    frames = tree_run.task_metrics() if half.any() else {}  # a run diverged in its first half has no scores there
    result._metrics = {**compute_metrics(result), "frames": frames}
    return result, diverged


def hand_errors(result, points: int = 2000) -> tuple:
    """(hand names, times, ‖p_des − p‖ in mm (hands, samples)) of a tree run's record, on at most about
    ``points`` samples: each hand posed along q_des and q by the tree of the run's URDF
    (:func:`~soarobot.recursions.frames.frame_pose`)."""
    from ..simulation.dual_arm import read_tree
    from ..simulation.tree import frame_poses

    tree = read_tree(result.config["robot"])
    every = slice(None, None, max(1, len(result.time) // points))
    q_des, q = result.q_des[every], result.q[every]
    hands = tuple(result.config.get("frames", ()))
    err = [
        1e3 * np.linalg.norm(frame_poses(tree, q_des, h)[:, :3, 3] - frame_poses(tree, q, h)[:, :3, 3], axis=1)
        for h in hands
    ]
    return hands, result.time[every], np.array(err).reshape(len(hands), -1)


def joint_units(result) -> tuple:
    """A tree run's joints as its figures name and scale them: (names, each a slider's with "(mm)"; the factor
    per joint to degrees or mm), from the tree of the run's URDF."""
    from ..model.bodies import PRISMATIC
    from ..simulation.dual_arm import read_tree

    tree = read_tree(result.config["robot"])
    slider = np.asarray(tree.joint_types) == PRISMATIC
    names = [f"{j} (mm)" if p else j for j, p in zip(tree.joint_names, slider)]
    return names, np.where(slider, 1e3, 180.0 / np.pi)
