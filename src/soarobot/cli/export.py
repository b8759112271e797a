"""`soarobot export`: a robot written as URDF and MJCF (robot file + scene, meshes) from one chain, over
:func:`soarobot.recursions.export.mjcf_files`, :func:`soarobot.recursions.export.urdf_string` and :func:`soarobot.recursions.export.write_files`."""

from __future__ import annotations

import contextlib
import os

from ..foundation.errors import SoarobotError

EXAMPLES = """examples:
  soarobot export --robot irb6620 --urdf irb6620.urdf --mjcf irb6620.xml   # also writes scene.xml
  soarobot export --robot arm.urdf --tip-link tool0 --mjcf out/arm.xml --scene out/arm_scene.xml
  soarobot export --robot arm.urdf --mjcf out/arm.xml --force              # overwrite what is there

The MJCF is written from the chain by soarobot's own writer (not MuJoCo's URDF importer): explicit
inertias, motors with the effort limits as ctrlrange, joint ranges, armature/damping/frictionloss,
the tip as a site, a 'home' keyframe and visual-only geometry: the URDF's meshes (copied, or converted
to STL, into <robot file>_meshes/), capsules where a link has none. Where MuJoCo needs a change to
compile the chain (a minimum mass or inertia, balanced principal moments), it is made and recorded as
a comment naming the link. Output folders are made as needed; existing files are kept unless --force;
all files are written or none."""


def add_arguments(parser) -> None:
    from .robot_args import add_robot_arguments

    add_robot_arguments(parser, default=None)
    parser.add_argument("--urdf", default=None, metavar="OUT", help="write the URDF here")
    parser.add_argument("--mjcf", default=None, metavar="OUT", help="write the MJCF robot file here")
    parser.add_argument(
        "--scene", default=None, metavar="OUT", help="write the MuJoCo scene here (default: scene.xml next to --mjcf)"
    )
    parser.add_argument(
        "--no-visuals", action="store_true", help="leave the visual geometry (meshes or capsules) out of the MJCF"
    )
    parser.add_argument("--force", action="store_true", help="overwrite files that exist")


def run(args) -> int:
    from ..recursions.export import mjcf_files, urdf_string, write_files
    from .robot_args import load_from_args

    if args.urdf is None and args.mjcf is None:
        raise SoarobotError("nothing to write: give --urdf OUT and/or --mjcf OUT")
    if args.scene is not None and args.mjcf is None:
        raise SoarobotError("--scene needs --mjcf (the scene includes the robot file)")
    chain = load_from_args(args)
    files = {}
    if args.mjcf is not None:
        files.update(mjcf_files(chain, args.mjcf, scene_path=args.scene, visuals=not args.no_visuals))
    if args.urdf is not None:
        if os.path.abspath(args.urdf) in {os.path.abspath(p) for p in files}:
            raise SoarobotError(f"--urdf {args.urdf} is also a file of the MJCF export; give them different paths")
        files = {args.urdf: urdf_string(chain), **files}
    if not args.force:
        exists = [p for p in files if os.path.exists(p)]
        if exists:
            raise SoarobotError(
                f"{exists[0]} exists; pass --force to overwrite"
                + (f" ({len(exists) - 1} more files exist)" if len(exists) > 1 else "")
            )
    made = _make_folders(p for p in files if not os.path.dirname(p).endswith("_meshes"))
    try:
        written = write_files(files)
    except BaseException:
        for folder in reversed(made):  # a failed export leaves nothing behind, folders included
            with contextlib.suppress(OSError):
                os.rmdir(folder)
        raise
    if not args.quiet:
        shown = [p for p in written if not os.path.dirname(p).endswith("_meshes")]
        more = len(written) - len(shown)
        print(
            f"{chain!r}: wrote "
            + ", ".join(shown)
            + (f" and {more} mesh file{'s' if more > 1 else ''}" if more else "")
        )
    return 0


def _make_folders(paths) -> list[str]:
    """Make the missing folders of ``paths``, outermost first; returns those made."""
    made = []
    for path in paths:
        missing, folder = [], os.path.dirname(os.path.abspath(path))
        while not os.path.isdir(folder):
            missing.append(folder)
            folder = os.path.dirname(folder)
        for folder in reversed(missing):
            try:
                os.mkdir(folder)
            except OSError as e:
                raise SoarobotError(f"cannot make folder {folder}: {e.strerror}") from None
            made.append(folder)
    return made
