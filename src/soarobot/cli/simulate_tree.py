"""`soarobot simulate --trajectory dual-ellipse`: the dual-arm scenario of a kinematic tree
(:mod:`soarobot.simulation.dual_arm`) saved as a run folder, which ``soarobot animate`` replays with both arms.

The robot is a URDF whose tree has two hands (``--hands``, default Baxter's left_gripper and right_gripper), or
``baxter``, example-robot-data's Baxter. The tree runs in the Python loop on the MuJoCo plant exported from the
URDF into RUN_DIR/model/ (or, with --plant soa, on the tree's SOA model); the chain-only options (another plant, a realistic preset, a model file, --mjcf,
--tip-link, the compiled loop) are refused, naming them."""

from __future__ import annotations

import os
import sys

from ..foundation.errors import SoarobotError

TREE_TRAJECTORY = "dual-ellipse"


def baxter_urdf() -> str:
    """example-robot-data's Baxter URDF (:func:`soarobot.simulation.dual_arm.baxter_urdf`)."""
    from ..simulation.dual_arm import baxter_urdf as erd_baxter

    return erd_baxter()


def tree_urdf(spec: str) -> str:
    """The URDF a tree scenario reads: ``baxter`` or a .urdf file."""
    if spec == "baxter":
        return baxter_urdf()
    if not spec.lower().endswith(".urdf"):
        raise SoarobotError(f"--trajectory {TREE_TRAJECTORY} needs a tree's URDF (or 'baxter'), got robot {spec!r}")
    if not os.path.isfile(spec):
        raise SoarobotError(f"robot {spec!r}: no such file")
    return spec


def _refuse_chain_options(args) -> None:
    """The options a tree run does not take, when set to anything but their defaults."""
    checks = (
        ("--plant-preset", args.plant_preset != "ideal"),
        ("--plant-set", bool(args.plant_set)),
        ("--plant-model", args.plant_model is not None),
        ("--model", args.model is not None),
        ("--mjcf", args.mjcf is not None),
        ("--tip-link", args.tip_link is not None),
        ("--loop", args.loop == "compiled"),
        ("--friction-feedforward", args.friction_feedforward != "viscous"),
        ("--xacro-arg", bool(args.xacro_arg)),
    )
    bad = [flag for flag, given in checks if given]
    if args.controller not in ("ctc", "act", "slotine-li"):
        bad.append(f"--controller {args.controller}")
    if args.regressor is not None:
        bad.append("--regressor")
    for flag in ("offset", "amplitude", "frequency", "phase", "goal", "move_time", "centre", "csv_path", "boundary"):
        if getattr(args, flag) is not None:
            bad.append("--" + flag.replace("_", "-"))
    if bad:
        raise SoarobotError(
            f"{', '.join(bad)} do not apply to --trajectory {TREE_TRAJECTORY} (a tree: ctc, act or slotine-li on the "
            "MuJoCo plant exported from its URDF or on its SOA model, in the Python loop)"
        )


def _scenario_options(args) -> dict:
    """dual_arm_ellipses's keyword arguments from the trajectory options."""
    out: dict = {}
    if args.hands is not None:
        out["hands"] = tuple(args.hands)
    if args.start is not None:
        out["left_start"] = args.start
    if args.semi_axes is not None:
        out["semi_axes"] = args.semi_axes
    if args.period is not None:
        out["period"] = args.period
    if args.plane is not None:
        from ..simulation.dual_arm import PLANES

        out["plane"] = PLANES[args.plane]
    return out


def run_tree(args, out: str, params: dict) -> int:
    """Run the dual-arm scenario the options describe, the controller's gains ``params``, and save it into
    ``out`` (checked before); the exit status of ``soarobot simulate``."""
    from ..plant.base import PlantDiverged
    from ..simulation.dual_arm import dual_arm_ellipses, run_dual_arm
    from ..simulation.simulator import compute_metrics
    from . import progress_printer

    _refuse_chain_options(args)
    urdf = tree_urdf(args.robot)
    quiet = getattr(args, "quiet", False)
    if not quiet:
        print(
            f"simulating {args.controller} on a tree ({args.robot}), {TREE_TRAJECTORY}, masses ×{args.mass_factor:g}, "
            f"{args.duration:g} s (Python loop)",
            file=sys.stderr,
        )
    scenario = dual_arm_ellipses(urdf, args.duration, **_scenario_options(args))
    plant_options = dict(
        control_dt=args.control_dt,
        physics_dt=args.physics_dt,
        integrator=args.integrator,
        seed=args.seed,
        acceleration=args.acceleration,
        filter_cutoff=args.filter_cutoff,
    )
    if args.noise is not None:
        plant_options["noise"] = args.noise
    try:
        run = run_dual_arm(
            scenario,
            args.controller,
            args.mass_factor,
            folder=os.path.join(out, "model") if args.plant == "mujoco" else None,
            plant=args.plant,
            params=params,
            progress=progress_printer("simulate", quiet),
            allow_unstable=args.allow_unstable,
            plant_options=plant_options,
        )
    except PlantDiverged as e:
        if e.result is not None:
            _save(e.result, out, args, compute_metrics)
        print(f"soarobot simulate: run failed: {e} (partial run saved in {out})", file=sys.stderr)
        return 1
    _save(run, out, args, compute_metrics)
    m = run.task_metrics()
    hands = ", ".join(
        f"{h} {1e3 * m[h]['rms']:.3f} mm rms ({1e3 * m[h]['rms_second_half']:.3f} second half)" for h in run.frames
    )
    print(f"rms error {run.result.metrics['rms']:.3e} rad; {hands} -> {out}")
    return 0


def _save(run, out: str, args, compute_metrics) -> None:
    """The run folder of a tree run: the record (its tip the first hand's) with every hand's errors in
    metrics.json under ``frames``."""
    result = run.result
    result._metrics = {**compute_metrics(result), "frames": run.task_metrics()}
    result.save(out, force=True, csv=args.csv, figures=not args.no_figures)
