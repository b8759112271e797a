"""`soarobot identify`: identification of a robot's base parameters and a physically consistent model, or of a
payload, written as a run folder (:mod:`soarobot.identification.run`)."""

from __future__ import annotations

EXAMPLES = """examples:
  soarobot identify --out runs/ident                   # excite the IRB 6620 on the MuJoCo plant, identify it
  soarobot identify --payload --out runs/payload       # the arm, then the rated 150 kg payload with 3 arm models
  soarobot identify --from-csv log.csv --out runs/log  # a joint CSV: t [s], <joint> q [rad], <joint> tau [Nm]
  soarobot identify --from-run runs/sim --out runs/id  # the record of a 'soarobot simulate' run folder
  soarobot identify --robot arm.urdf --compare --out runs/arm  # then track on the measured robot, CAD vs identified

Without --from-csv or --from-run the data come from the MuJoCo plant of a made-up "true" robot (the nominal one
with its links scaled by seeded factors and friction added): identify writes it as measured_robot.toml and .urdf,
and 'soarobot simulate --plant-model RUN/measured_robot.toml --model RUN/model.toml' runs the identified model on it.

exit status: 0 done, 2 bad input (a CSV with missing columns, NaN, non-monotonic time, too few samples; a run
too little excited, with its condition number)"""


def add_arguments(p) -> None:
    p.add_argument(
        "--robot",
        default="irb6620",
        help="irb6620 (default), a .urdf or a .toml parameter file: the nominal (CAD) model",
    )
    p.add_argument("--tip-link", metavar="LINK", help="the link that ends the chain")
    p.add_argument(
        "--from-csv",
        metavar="FILE",
        help="identify from recorded data instead of a plant run: a joint "
        "CSV (t [s], <joint> q [rad], <joint> tau [Nm], ...; the "
        "format of 'simulate --csv', docs/command-line.md)",
    )
    p.add_argument(
        "--from-run",
        metavar="DIR",
        help="identify from the record of a 'soarobot simulate' run folder (the plant's q and applied torque)",
    )
    p.add_argument(
        "--payload",
        action="store_true",
        help="identify a payload at the tip, the arm's model known (on a plant run: the arm identified "
        "first, in arm/, and the payload estimated with the exact, identified and CAD arm)",
    )
    p.add_argument("--out", metavar="DIR", default="runs/identify", help="run folder (default runs/identify)")
    p.add_argument("--seed", type=int, default=0, help="seed of the excitation search and the plant's noise")
    p.add_argument("--noise", type=float, default=1e-5, help="σ of the position measurement noise, rad (1e-5)")
    p.add_argument("--torque-noise", type=float, default=0.0, help="σ of the torque measurement noise, N·m (0)")
    p.add_argument("--periods", type=int, default=1, help="excitation periods recorded after a settling one (1)")
    p.add_argument("--cutoff", type=float, default=None, help="the zero-phase filter's cutoff, Hz (default 10)")
    p.add_argument(
        "--compare",
        action="store_true",
        help="then track on the measured robot with the CAD model, the identified model and the identified "
        "model with its friction fed forward, under computed torque and Slotine-Li (comparison.json)",
    )
    p.add_argument(
        "--plant-preset",
        choices=["ideal", "industrial"],
        default=None,
        help="measure as a robot's controller would, on this realistic plant (soarobot.plant.realistic): q from "
        "its sensing chain, τ from the drives' currents; the drives' inertia is identified too",
    )
    p.add_argument(
        "--torque-constant-error",
        type=float,
        default=0.0,
        metavar="E",
        help="with --plant-preset: each drive's torque constant off by a seeded factor in [1-E, 1+E] (0)",
    )
    p.add_argument(
        "--min-speed",
        type=float,
        default=None,
        metavar="V",
        help="leave each joint's samples slower than V rad/s out of the fits, where Coulomb friction is "
        "not F_c sign(q̇) (default 0.2; 0 keeps every sample)",
    )
    p.add_argument("--quick", action="store_true", help="a shorter excitation search (for tests)")


def run(args) -> int:
    import os

    from ..foundation.extras import require

    require("identify", "soarobot identify")  # its physically consistent fit is a convex program
    from ..identification.run import check_options, run_identification
    from ..model.robots import load_robot
    from ..foundation.runs import LOCK, folder_lock

    check_options(
        seed=args.seed,
        noise=args.noise,
        torque_noise=args.torque_noise,
        periods=args.periods,
        cutoff=args.cutoff,
        min_speed=args.min_speed,
    )
    _check_out(args.out)
    chain = load_robot(args.robot, args.tip_link)
    made = not os.path.exists(args.out)
    os.makedirs(args.out, exist_ok=True)
    try:
        with folder_lock(args.out, "soarobot identify"):
            _check_out(args.out)  # again, now that no other identify can write here
            run_identification(
                chain,
                args.out,
                from_csv=args.from_csv,
                from_run=args.from_run,
                payload=args.payload,
                seed=args.seed,
                noise=args.noise,
                torque_noise=args.torque_noise,
                periods=args.periods,
                quick=args.quick,
                cutoff=args.cutoff,
                compare=args.compare,
                plant_preset=args.plant_preset,
                torque_constant_error=args.torque_constant_error,
                min_speed=args.min_speed,
                progress=None if getattr(args, "quiet", False) else print,
            )
    finally:
        if made and set(os.listdir(args.out)) <= {LOCK}:  # refused before any output: leave nothing
            _remove_empty(args.out, LOCK)
    with open(os.path.join(args.out, "summary.txt"), encoding="utf-8") as f:
        print(f.read(), end="")
    print(f"wrote {args.out}")
    return 0


def _check_out(out: str) -> None:
    import os

    from ..foundation.errors import SoarobotError
    from ..foundation.runs import LOCK

    if os.path.exists(out) and not os.path.isdir(out):
        raise SoarobotError(f"output {out} exists and is not a folder")
    if os.path.isdir(out) and set(os.listdir(out)) - {LOCK}:
        raise SoarobotError(f"output folder {out} exists and is not empty; choose another --out")


def _remove_empty(folder: str, lock: str) -> None:
    import contextlib
    import os

    with contextlib.suppress(OSError):
        os.unlink(os.path.join(folder, lock))
        os.rmdir(folder)
