"""`soarobot simulate`: one closed-loop scenario saved as a run folder, over
:func:`soarobot.simulation.scenario.run_scenario` and :meth:`soarobot.simulation.simulator.SimulationResult.save`."""

from __future__ import annotations

import contextlib
import os
import sys

from ..foundation.errors import SoarobotError
from ..control.base import SATURATION
from ..simulation.simulator import LOOPS
from ..simulation.scenario import CONTROLLERS, PLANTS, TRAJECTORIES
from .simulate_tree import TREE_TRAJECTORY

EXAMPLES = """examples:
  soarobot simulate --controller ctc --trajectory joint-sine --mass-factor 2 --out runs/ctc-x2
  soarobot simulate --controller act --mass-factor 0.5 --duration 60 --gamma 5e4 --out runs/act-half
  soarobot simulate --controller slotine-li --trajectory ellipse --mass-factor 1.5 --out runs/sl-ellipse
  soarobot simulate --controller act --acceleration filtered --noise 0 1e-4 0 --out runs/act-fd
  soarobot simulate --controller act --mass-factor 1.5 --frequency 1.2 --amplitude 0.22 0.2 0.2 0.34 0.27 0.43 --saturation freeze
  soarobot simulate --controller ctc --plant-preset industrial --plant-set delay=2 --out runs/ctc-industrial
  soarobot simulate --controller act --trajectory ellipse --csv     # -> runs/simulate-act-ellipse-<date-time>/
  soarobot simulate --robot panda.urdf --tip-link panda_hand_tcp --controller act --mass-factor 1.5 --out runs/panda
  soarobot simulate --robot arm.urdf --amplitude 0.3 --frequency 0.2 --offset 0 0.5 0 -1 0 1 0
  soarobot simulate --robot arm.urdf --trajectory point-to-point --goal 0.5 0 0 -1 0 1 0 --move-time 2
  soarobot simulate --robot arm.urdf --trajectory csv --csv-path path.csv --duration 5
  soarobot simulate --robot baxter --trajectory dual-ellipse --controller slotine-li --mass-factor 1.5 --out runs/baxter
  soarobot simulate --robot arm.urdf --plant-model runs/id/measured_robot.toml --model runs/id/model.toml \
      --friction-feedforward full      # the identified model on the robot identify measured

A robot other than the shipped irb6620 runs on the MJCF exported from it into RUN_DIR/model/ (--mjcf
overrides it). Trajectory options take one number for every joint or one per joint; those not given are
derived from the robot's joint ranges, speed limits and reach.

The run folder gets config.json (resolved configuration), results.npz (time series; results.csv with
--csv), metrics.json, figures/tracking.png and run.json (model files' SHA-256, versions, machine). Without
--out it is a new timestamped folder under runs/; an existing non-empty folder is refused unless --force.
Replay it with 'soarobot animate RUN_DIR --out run.mp4'.

exit status:
  0    the run completed
  1    the plant diverged (the partial run is saved)
  2    bad input
  130  interrupted"""


def add_arguments(p) -> None:
    p.add_argument(
        "--controller",
        choices=list(CONTROLLERS),
        default="ctc",
        help="computed torque (eq. 4.13), Craig's adaptive computed torque (eqs. 5.24-5.25), "
        "Slotine-Li adaptive, PD + gravity, or Slotine-Li's law not adaptive (default: ctc)",
    )
    p.add_argument(
        "--trajectory",
        choices=[*TRAJECTORIES, TREE_TRAJECTORY],
        default="joint-sine",
        help="joint sinusoid, tip ellipse, quintic point-to-point move, or a path through the points of "
        "a CSV file (--csv-path); dual-ellipse: both hands of a tree (--robot baxter or a URDF) on mirrored "
        "ellipses; parameters below (default: joint-sine)",
    )
    p.add_argument(
        "--mass-factor",
        type=float,
        default=1.0,
        metavar="K",
        help="the controller's model has every link's mass and inertia times K (default: 1, exact)",
    )
    p.add_argument("--duration", type=float, default=10.0, metavar="T", help="seconds (default: 10)")
    p.add_argument(
        "--out", metavar="DIR", help="run folder to write (default: runs/simulate-CONTROLLER-TRAJECTORY-<date>-<time>)"
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing run folder")
    p.add_argument("--csv", action="store_true", help="also write results.csv (one row per control period)")
    p.add_argument("--no-figures", action="store_true", help="skip figures/tracking.png")
    from .robot_args import add_robot_arguments

    add_robot_arguments(
        p, tip_help="the link that ends the chain (default: the robot's own tip; needed where a URDF branches)"
    )
    p.add_argument(
        "--plant",
        choices=list(PLANTS),
        default="mujoco",
        help="mujoco: the MJCF in MuJoCo (default); soa: the SOA model with RK4",
    )
    p.add_argument(
        "--mjcf",
        help="MJCF of the robot for the mujoco plant (default: the shipped one for irb6620; for "
        "another robot one exported from it into RUN_DIR/model/)",
    )
    p.add_argument(
        "--model",
        metavar="FILE",
        help="the controller's model: a parameter TOML or URDF (e.g. from 'soarobot identify') instead of "
        "the robot itself; --mass-factor still scales it (default: the robot)",
    )
    p.add_argument(
        "--plant-model",
        metavar="FILE",
        help="the plant's robot: a parameter TOML or URDF with the robot's joints (e.g. measured_robot.toml "
        "from 'soarobot identify') instead of the robot itself, which stays the controller's model "
        "unless --model is given (default: the robot)",
    )
    p.add_argument(
        "--friction-feedforward",
        choices=["none", "viscous", "full"],
        default="viscous",
        help="the controller's friction compensation from its model: none, viscous (the laws' own "
        "damping term on the measured velocity; default) or full (viscous and Coulomb friction fed "
        "forward from the desired velocity)",
    )
    _plant_arguments(p)
    _trajectory_arguments(p)
    _controller_arguments(p)


def _plant_arguments(p) -> None:
    """The plant's timing, integrator, measurement and realistic parts, and the loop."""
    p.add_argument("--control-dt", type=float, default=1e-3, help="control period, s (default: 0.001)")
    p.add_argument("--physics-dt", type=float, default=1e-3, help="physics timestep, s (default: 0.001)")
    p.add_argument("--integrator", default="rk4", help="rk4 (default), euler; mujoco also implicit, implicitfast")
    p.add_argument(
        "--acceleration",
        choices=["ideal", "filtered"],
        default="ideal",
        help="q̈ given to Craig's law: the plant's true acceleration, or filtered finite differences",
    )
    p.add_argument("--filter-cutoff", type=float, default=100.0, help="finite-difference filter cutoff, Hz")
    p.add_argument(
        "--noise",
        type=float,
        nargs=3,
        metavar=("SQ", "SQD", "SQDD"),
        help="measurement noise standard deviations on q, q̇, q̈ (rad, rad/s, rad/s²)",
    )
    p.add_argument("--seed", type=_seed, default=0, help="noise seed, a whole number ≥ 0 (default: 0)")
    p.add_argument(
        "--allow-unstable",
        action="store_true",
        help="run even if the gains make the sampled loop clearly unstable at --control-dt "
        "(refused otherwise; an unstable loop is always warned about)",
    )
    p.add_argument(
        "--plant-preset",
        choices=["ideal", "industrial"],
        default="ideal",
        help="the measurement and actuation chain: ideal (exact q, q̇, torque at once; default) or "
        "industrial (encoder, filtered differences, delay, torque lag, noise and ripple, elastic "
        "joints, Stribeck friction; runs in the Python loop)",
    )
    p.add_argument(
        "--plant-set",
        action="append",
        default=[],
        metavar="PART=VALUE",
        help="change one part of the preset, e.g. delay=2, elastic=off, velocity_filter=none, "
        "stiffness=2e6,2e6,1e6,2e5,2e5,1e5 (repeatable; the parts: docs/command-line.md)",
    )
    p.add_argument(
        "--loop",
        choices=list(LOOPS),
        default="auto",
        help="run the control periods in compiled code (the built-in controllers and plants) or in "
        "Python; both give the same record (default: auto, compiled when possible)",
    )


def _trajectory_arguments(p) -> None:
    """The trajectory's parameters (a group of their own in --help)."""
    t = p.add_argument_group(
        "trajectory parameters (one number for every joint or one per joint; poses one per joint; defaults: the "
        "IRB 6620's thesis numbers, for another robot derived from its joint ranges, speed limits and reach)"
    )
    vec = {"type": float, "nargs": "+"}
    t.add_argument(
        "--offset",
        metavar="Q",
        **vec,
        help="joint-sine: centre of the motion, rad (default: mid-range, or a pose near it that is not degenerate)",
    )
    t.add_argument(
        "--amplitude",
        metavar="A",
        **vec,
        help="joint-sine: amplitude, rad (default: a quarter of each half-range, at most 0.5)",
    )
    t.add_argument(
        "--frequency",
        metavar="F",
        **vec,
        help="joint-sine: Hz (default: 0.25, lower if a joint would pass half its speed limit)",
    )
    t.add_argument("--phase", metavar="P", **vec, help="joint-sine: phase, rad (default: 0)")
    t.add_argument(
        "--start", metavar="Q", **vec, help="ellipse, point-to-point: start pose, rad (default: as --offset)"
    )
    t.add_argument(
        "--goal",
        metavar="Q",
        **vec,
        help="point-to-point: end pose, rad (default: the start moved by the sinusoid's default amplitude, "
        "alternately up and down)",
    )
    t.add_argument(
        "--move-time",
        type=float,
        metavar="T",
        help="point-to-point: seconds for the move (default: half the speed limits at its peak)",
    )
    t.add_argument(
        "--semi-axes",
        type=float,
        nargs=2,
        metavar=("A", "B"),
        help="ellipse: semi-axes, m (default: a tenth and a fifteenth of the arm's reach)",
    )
    t.add_argument(
        "--centre",
        type=float,
        nargs=3,
        metavar=("X", "Y", "Z"),
        help="ellipse: centre, m, world (default: the ellipse starts at the tip of --start)",
    )
    t.add_argument("--plane", choices=["xy", "yz", "xz"], help="ellipse: world plane (default: yz)")
    t.add_argument("--period", type=float, metavar="T", help="ellipse: seconds per turn (default: 4)")
    t.add_argument(
        "--hands",
        nargs=2,
        metavar=("LEFT", "RIGHT"),
        help="dual-ellipse: the two hand links of the tree, the right's ellipse the left's mirror image "
        "(default: left_gripper right_gripper); --start is then the left arm's pose",
    )
    t.add_argument(
        "--csv-path",
        metavar="FILE",
        help="csv: time (s) and one position per joint on each row, interpolated by a C² cubic spline",
    )
    t.add_argument(
        "--boundary",
        choices=["rest", "natural"],
        help="csv: the spline starts and ends at rest (default) or with zero acceleration",
    )


def _controller_arguments(p) -> None:
    """The controllers' gains and policies (a group of their own in --help)."""
    g = p.add_argument_group("controller parameters (defaults as documented per controller)")
    g.add_argument("--kp", type=float, help="ctc/act: K_p (default 100); pdg: K_p in N·m/rad")
    g.add_argument("--kv", type=float, help="ctc/act: K_v (default 20); pdg: K_d in N·m·s/rad")
    g.add_argument("--gamma", type=float, help="act/slotine-li: adaptation gain Γ per link (default 500)")
    g.add_argument("--lam", type=float, help="slotine-li/passivity: Λ in rad/s (default 10)")
    g.add_argument("--regressor", choices=["soa", "thesis"], help="act: SOA regressor (default) or eq. 5.27")
    g.add_argument(
        "--saturation",
        choices=list(SATURATION),
        help="act/slotine-li: the estimates after a period whose torque was clipped: none (adapt as "
        "always, the thesis's law; default), freeze (no update), project (only along directions "
        "that do not raise a clipped joint's demand; act with --regressor soa)",
    )


def _seed(text: str) -> int:
    """argparse type of --seed: numpy's generators take whole numbers ≥ 0."""
    import argparse

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number ≥ 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number ≥ 0, got {value}")
    return value


def _controller_params(args) -> dict:
    out = {}
    if args.controller in ("ctc", "act"):
        if args.kp is not None:
            out["Kp"] = args.kp
        if args.kv is not None:
            out["Kv"] = args.kv
    if args.controller == "pdg":
        if args.kp is not None:
            out["Kp"] = args.kp
        if args.kv is not None:
            out["Kd"] = args.kv
    if args.controller in ("act", "slotine-li") and args.gamma is not None:
        out["gamma"] = args.gamma
    if args.controller in ("slotine-li", "passivity") and args.lam is not None:
        out["lam"] = args.lam
    if args.controller == "act" and args.regressor is not None:
        out["regressor"] = args.regressor
    if args.controller in ("act", "slotine-li") and args.saturation is not None:
        out["saturation"] = args.saturation
    unused = [
        f
        for f, ok in (
            ("--kp", args.kp is None or args.controller in ("ctc", "act", "pdg")),
            ("--kv", args.kv is None or args.controller in ("ctc", "act", "pdg")),
            ("--gamma", args.gamma is None or args.controller in ("act", "slotine-li")),
            ("--lam", args.lam is None or args.controller in ("slotine-li", "passivity")),
            ("--regressor", args.regressor is None or args.controller == "act"),
            ("--saturation", args.saturation is None or args.controller in ("act", "slotine-li")),
        )
        if not ok
    ]
    if unused:
        raise SoarobotError(f"{', '.join(unused)} do not apply to controller {args.controller!r}")
    return out


# (command-line option, trajectory parameter, the trajectories it applies to)
TRAJECTORY_OPTIONS = (
    ("--offset", "offset", ("joint-sine",)),
    ("--amplitude", "amplitude", ("joint-sine",)),
    ("--frequency", "frequency", ("joint-sine",)),
    ("--phase", "phase", ("joint-sine",)),
    ("--start", "q_start", ("ellipse", "point-to-point")),
    ("--goal", "q_end", ("point-to-point",)),
    ("--move-time", "move_time", ("point-to-point",)),
    ("--semi-axes", "semi_axes", ("ellipse",)),
    ("--centre", "centre", ("ellipse",)),
    ("--plane", "plane", ("ellipse",)),
    ("--period", "period", ("ellipse",)),
    ("--csv-path", "path", ("csv",)),
    ("--boundary", "boundary", ("csv",)),
)


def _named_option(message: str) -> str:
    """``message`` prefixed by the option that sets the trajectory parameter it starts with ("--goal: q_end must
    have shape (6,), got (1,)"), else as it is."""
    for flag, key, _ in TRAJECTORY_OPTIONS:
        if message.startswith(key + " "):
            return f"{flag}: {message}"
    return message


def _trajectory_params(args) -> dict:
    """The trajectory options given, as make_trajectory's parameters; one that does not apply is refused."""
    out, unused = {}, []
    for flag, key, kinds in TRAJECTORY_OPTIONS:
        value = getattr(args, flag[2:].replace("-", "_"))
        if value is None:
            continue
        if args.trajectory not in kinds:
            unused.append(flag)
        elif isinstance(value, list) and len(value) == 1 and key not in ("q_start", "q_end"):
            out[key] = value[0]  # one number: the same for every joint
        else:
            out[key] = value
    if unused:
        raise SoarobotError(f"{', '.join(unused)} do not apply to trajectory {args.trajectory!r}")
    return out


def scenario_from_args(args, model_dir=None):
    """The :class:`soarobot.simulation.scenario.Scenario` that ``soarobot simulate``'s options describe."""
    from ..simulation.scenario import Scenario

    from .robot_args import robot_options

    options = robot_options(args)
    options.pop("xacro_args", None)  # expanded by run() into the run folder, which the scenario then names
    return Scenario(
        args.controller,
        args.trajectory,
        args.mass_factor,
        args.duration,
        robot=args.robot,
        tip_link=args.tip_link,
        plant=args.plant,
        mjcf=args.mjcf,
        model_dir=model_dir,
        control_dt=args.control_dt,
        physics_dt=args.physics_dt,
        integrator=args.integrator,
        acceleration=args.acceleration,
        filter_cutoff=args.filter_cutoff,
        noise=args.noise,
        seed=args.seed,
        controller_params=_controller_params(args),
        trajectory_params=_trajectory_params(args),
        allow_unstable=args.allow_unstable,
        loop=args.loop,
        model=args.model,
        robot_options=options,
        plant_preset=args.plant_preset,
        plant_set=_plant_set(args.plant_set),
        plant_model=args.plant_model,
        friction_feedforward=args.friction_feedforward,
    )


def _plant_set(items) -> dict:
    """--plant-set PART=VALUE options as a dict (the values read by soarobot.plant.realistic.plant_parts)."""
    out = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise SoarobotError(f"--plant-set needs PART=VALUE, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def run(args) -> int:
    from ..foundation.runs import check_run_dir, new_run_dir

    if args.out is not None:
        check_run_dir(args.out, args.force)  # refuse before the work, not after it
        out = args.out
    else:
        out = new_run_dir(f"simulate-{args.controller}-{args.trajectory}")  # made now: no other run can take it
    try:
        if args.trajectory == TREE_TRAJECTORY:  # a tree: its own scenario, its MJCF exported into the run folder
            from .simulate_tree import run_tree

            with _removed_unless_saved(out, os.path.join(out, "model")):
                return run_tree(args, out, _controller_params(args))
        if args.hands is not None:
            raise SoarobotError(f"--hands applies to --trajectory {TREE_TRAJECTORY}")
        if args.robot == "baxter":
            raise SoarobotError(
                f"robot 'baxter' (example-robot-data's) is a tree: it runs with --trajectory {TREE_TRAJECTORY}; "
                "for one arm give its URDF with --tip-link"
            )
        from ..model.robots import expand_xacro, robot_kind

        kind = robot_kind(args.robot)
        if kind == "xacro":  # the expanded URDF is kept in the run folder, and the run names it
            stem = os.path.basename(args.robot)[: -len(".xacro")].removesuffix(".urdf")
            args.robot = expand_xacro(args.robot, dict(args.xacro_arg), os.path.join(out, "model", f"{stem}.urdf"))
        elif args.xacro_arg:
            raise SoarobotError(f"--xacro-arg applies to a .xacro robot, not {args.robot!r}")
        # a robot without an MJCF of its own gets one exported into the run folder, where `animate` finds it again
        exported = (
            args.plant == "mujoco"
            and args.mjcf is None
            and (kind not in ("shipped", "mjcf") or args.plant_model is not None)
        )
        scenario = scenario_from_args(args, model_dir=os.path.join(out, "model") if exported else None)
        if exported or kind == "xacro":
            with _removed_unless_saved(out, os.path.join(out, "model")):
                return _run(args, scenario, out, force=True)  # the folder was checked empty but for that model
        return _run(args, scenario, out, force=args.force)
    except BaseException:
        if args.out is None and os.path.isdir(out) and not os.listdir(out):
            os.rmdir(out)  # refused or interrupted before anything was written
        raise


@contextlib.contextmanager
def _removed_unless_saved(out, model_dir):
    """Remove the exported model folder, and the run folder if that leaves it empty, when the block raises
    before a run was saved there, so that a failed command leaves nothing behind."""
    import shutil
    from pathlib import Path

    try:
        yield
    except BaseException:
        if not (Path(out) / "run.json").is_file():
            shutil.rmtree(model_dir, ignore_errors=True)
            with contextlib.suppress(OSError):
                Path(out).rmdir()  # only if empty
        raise


def _run(args, scenario, out, force: bool) -> int:
    """Run ``scenario`` and save it into ``out``, printing what soarobot simulate prints."""
    from ..plant.base import PlantDiverged
    from ..simulation.scenario import run_scenario
    from ..foundation.warmup import announce_compilation, listen
    from . import progress_printer

    quiet = getattr(args, "quiet", False)
    progress = progress_printer("simulate", quiet)
    if not quiet:
        print(
            f"simulating {args.controller} on {args.plant}, {args.trajectory}, masses ×{args.mass_factor:g}, "
            f"{args.duration:g} s",
            file=sys.stderr,
        )
        announce_compilation("simulate", extra=("control.trajectories",) if args.trajectory == "ellipse" else ())
    # the compiled loop says when it compiles a law's loop for the first time (never with --quiet: a quiet run
    # after a loud one in the same process, as in the tests, must not inherit its listener)
    listen(None if quiet else "soarobot simulate")
    try:
        result = run_scenario(scenario, progress=progress)
    except PlantDiverged as e:
        if e.result is not None:
            e.result.save(out, force=force, csv=args.csv, figures=not args.no_figures)
        print(f"soarobot simulate: run failed: {e} (partial run saved in {out})", file=sys.stderr)
        return 1
    except SoarobotError as e:  # a trajectory parameter the library names, said as the option that set it
        raise SoarobotError(_named_option(str(e))) from e
    result.save(out, force=force, csv=args.csv, figures=not args.no_figures)
    m = result.metrics
    print(
        f"rms error {m['rms']:.3e} rad (second half {m['rms_second_half']:.3e}), tip {m['tip_position_rms_mm']:.3f} mm "
        f"rms, saturated {100 * m['saturated_fraction']:.1f} % -> {out}"
    )
    if "mass_error_relative" in m:
        print("final mass errors: " + ", ".join(f"{100 * x:+.1f} %" for x in m["mass_error_relative"]))
    return 0
