"""`soarobot inspect`: a robot file (URDF, xacro, MJCF) as soarobot reads it, over
:func:`soarobot.recursions.model_report.describe`."""

from __future__ import annotations

EXAMPLES = """examples:
  soarobot inspect arm.urdf
  soarobot inspect panda.urdf --tip-link panda_hand_tcp
  soarobot inspect arm.urdf --strict      # refuse what is otherwise a warning
  soarobot inspect arm.xml                # an MJCF, read through MuJoCo's compiled model
  soarobot inspect arm.urdf.xacro --xacro-arg prefix:=left_ --package-path ~/ws/src

exit status: 0 the model loads, 2 it is refused (one line naming the link, joint or value)"""


def add_arguments(parser) -> None:
    from .robot_args import add_robot_arguments

    add_robot_arguments(parser, positional=True, tip_help="tip link of the chain (needed where the chain branches)")
    parser.add_argument(
        "--strict",
        action="store_true",
        help="refuse what is otherwise a warning (principal moments breaking A + B ≥ C, a lower "
        "position limit above the upper one)",
    )


def run(args) -> int:
    from ..recursions.model_report import describe, load_with_warnings
    from .robot_args import robot_options

    chain, seen = load_with_warnings(args.path, args.tip_link, strict=args.strict, **robot_options(args))
    print(describe(chain, seen))
    return 0
