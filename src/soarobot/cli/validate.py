"""`soarobot validate`: SOA against Pinocchio and MuJoCo, over :func:`soarobot.recursions.validate.validate`."""

from __future__ import annotations

EXAMPLES = """examples:
  soarobot validate                                  # the shipped IRB 6620 URDF and MJCF
  soarobot validate --robot arm.urdf --tip-link tool0 --samples 20 --seed 3
  soarobot validate --json > report.json

exit status: 0 all differences ≤ 1e-8, 1 above, 2 bad input"""


def add_arguments(parser) -> None:
    from .robot_args import add_robot_arguments

    add_robot_arguments(parser)
    parser.add_argument("--samples", type=int, default=5, help="random states to compare (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON instead of a table")


def run(args) -> int:
    import json

    from ..recursions.validate import validate
    from ..model.robots import irb6620_mjcf_path, irb6620_urdf_path
    from .robot_args import load_from_args

    chain = load_from_args(args)
    urdf = mjcf = None
    if args.robot == "irb6620" and chain.tip_name == "tool0":
        urdf, mjcf = irb6620_urdf_path(), irb6620_mjcf_path()  # check the shipped files themselves
    elif chain.source.endswith(".urdf"):
        urdf = chain.source  # or, if Pinocchio cannot read it, the chain written as URDF
    if not args.quiet:
        from ..foundation.warmup import announce_compilation

        announce_compilation("validate")
    report = validate(chain, urdf_path=urdf, mjcf_path=mjcf, samples=args.samples, seed=args.seed, urdf_fallback=True)
    if report.urdf_fallback and not args.quiet:
        print(
            f"note: Pinocchio does not read {chain.source} ({report.urdf_fallback}); it reads the chain written "
            "as URDF instead"
        )
    if report.adjustments and not args.quiet and not args.json:
        print(
            f"note: MuJoCo needs {len(report.adjustments)} change(s) to compile this chain; the MJCF records "
            "each as a comment"
        )
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        if not args.quiet:
            print(f"{chain!r}: SOA vs Pinocchio ({report.urdf}) and MuJoCo ({report.mjcf}); max relative difference")
        print(report.table())
    return 0 if report.passed else 1
