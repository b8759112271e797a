"""The robot options every command that reads a robot shares: ``--robot`` (or a positional path), ``--tip-link``,
``--xacro-arg NAME:=VALUE``, ``--package-path DIR`` and ``--lenient``, and loading the robot they name
(:func:`soarobot.model.robots.load_robot`)."""

from __future__ import annotations

import argparse

ROBOT_HELP = "'irb6620', a URDF, a .xacro, an MJCF (.xml) or a .toml parameter file"


def _xacro_arg(text: str) -> tuple[str, str]:
    name, sep, value = text.partition(":=")
    if not sep or not name.isidentifier():
        raise argparse.ArgumentTypeError(f"expected NAME:=VALUE, got {text!r}")
    return name, value


def add_robot_arguments(
    p,
    *,
    default: str | None = "irb6620",
    positional: bool = False,
    tip_help: str = "tip link of the chain (default: the robot's own tip)",
) -> None:
    """Add the robot options to parser ``p``; ``positional`` takes the robot as the first argument (inspect)."""
    if positional:
        p.add_argument("path", metavar="ROBOT", help=ROBOT_HELP)
    else:
        p.add_argument(
            "--robot",
            default=default,
            required=default is None,
            help=ROBOT_HELP + (f" (default: {default})" if default else ""),
        )
    p.add_argument("--tip-link", default=None, metavar="LINK", help=tip_help)
    p.add_argument(
        "--xacro-arg",
        action="append",
        type=_xacro_arg,
        default=[],
        metavar="NAME:=VALUE",
        help="an argument of a .xacro robot, as xacro's NAME:=VALUE (repeatable)",
    )
    p.add_argument(
        "--package-path",
        action="append",
        default=[],
        metavar="DIR",
        help="a folder holding ROS packages, searched first for package:// meshes (repeatable; then "
        "ROS_PACKAGE_PATH, then the robot file's own package root)",
    )
    p.add_argument(
        "--lenient",
        action="store_true",
        help="accept an impossible inertia (a negative principal moment) on a moving body, clipped to "
        "0 with a warning; it is refused otherwise",
    )


def robot_spec(args) -> str:
    return args.path if hasattr(args, "path") else args.robot


def robot_options(args) -> dict:
    """The options of :func:`soarobot.model.robots.load_robot` the command line set (none of them by default)."""
    out = {}
    if args.lenient:
        out["lenient"] = True
    if args.package_path:
        out["package_path"] = list(args.package_path)
    if args.xacro_arg:
        out["xacro_args"] = dict(args.xacro_arg)
    return out


def load_from_args(args, xacro_out=None):
    """The chain the robot options name; a .xacro robot is expanded into ``xacro_out`` (default: a private
    temporary folder)."""
    from ..model.robots import load_robot

    return load_robot(robot_spec(args), args.tip_link, xacro_out=xacro_out, **robot_options(args))
