"""`soarobot animate` and `soarobot view`: a run folder replayed to a video, to an HTML page or in MuJoCo's
viewer, over :func:`soarobot.render.animate`, :func:`soarobot.render.write_html` and :func:`soarobot.render.view`."""

from __future__ import annotations

import sys

ANIMATE_EXAMPLES = """examples:
  soarobot animate runs/act-ellipse --out act-ellipse.mp4
  soarobot animate runs/act-ellipse --out act.gif --fps 15 --width 480 --height 360 --speed 2
  soarobot animate runs/ur5 --mjcf ur5/ur5.xml --out ur5.mp4 --azimuth 120 --elevation -30
  soarobot animate runs/act-ellipse --html act-ellipse.html
  soarobot animate study-out --html study.html

Replays the run's recorded joint angles q(t) on its MJCF (the one its MuJoCo plant used, else the shipped
IRB 6620, or --mjcf). Green: the desired tip path (faint ahead, solid behind); red: the actual tip.
Renders offscreen with MUJOCO_GL=egl, else osmesa (no display needed); needs imageio-ffmpeg
(pip install 'soarobot[video]'). Frames: round(duration x fps / speed).

--html FILE writes one self-contained page instead (opens offline from the file, no server, no OpenGL
here): the robot in 3D (three.js; drag to turn, scroll to zoom), play/pause, speed and a time scrubber,
and the run's joint errors, tip error and torques plotted beside it on the same time cursor (click or drag
a plot to move the replay). RUN_DIR may be a study's folder (any folder of run folders): the page then holds every run
under it, with a run selector. --fps is the page's frames per second of run time (default: 50).

exit status:
  0    the video or the page was written
  2    bad input, or no OpenGL backend works (the message says what each backend reported)
  130  interrupted"""

VIEW_EXAMPLES = """examples:
  soarobot view runs/act-ellipse
  soarobot view runs/act-ellipse --speed 0.5 --once

Opens MuJoCo's interactive viewer (needs a display; on macOS run under mjpython) and plays the run, with
the same green (desired) and red (actual) tip paths as 'soarobot animate'.

exit status:
  0    the viewer was closed
  2    bad input, or no display
  130  interrupted"""


def _common_arguments(p, study: bool = False) -> None:
    p.add_argument(
        "run_dir",
        metavar="RUN_DIR",
        help="a run folder written by 'soarobot simulate'" + (" (with --html also a study's folder)" if study else ""),
    )
    p.add_argument("--mjcf", help="MJCF to show the run on (default: the run's own, or the shipped IRB 6620)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed, 1 = real time (default: 1)")


def add_animate_arguments(p) -> None:
    _common_arguments(p, study=True)
    out = p.add_mutually_exclusive_group(required=True)
    out.add_argument("--out", "-o", metavar="VIDEO", help="video file to write, .mp4 or .gif")
    out.add_argument("--html", metavar="FILE", help="self-contained HTML page to write, .html")
    p.add_argument("--fps", type=float, help="frames per second (default: 25 for a video, 50 for --html)")
    p.add_argument("--width", type=int, help="video pixels, even (default: 640)")
    p.add_argument("--height", type=int, help="video pixels, even (default: 480)")
    p.add_argument("--azimuth", type=float, help="camera azimuth, degrees (default: 150)")
    p.add_argument("--elevation", type=float, help="camera elevation, degrees (default: -20)")
    p.add_argument("--force", action="store_true", help="overwrite an existing video file or page")


def add_view_arguments(p) -> None:
    _common_arguments(p)
    p.add_argument("--once", action="store_true", help="play once and close, instead of looping")


def run_html(args) -> int:
    from ..foundation.errors import SoarobotError
    from ..render import write_html
    from . import progress_printer

    for name in ("width", "height"):
        if getattr(args, name) is not None:
            raise SoarobotError(f"--{name} is for a video; the page fills the browser window")
    if not args.quiet:
        print(f"writing {args.run_dir} -> {args.html}", file=sys.stderr, flush=True)
    page = write_html(
        args.run_dir,
        args.html,
        fps=50 if args.fps is None else args.fps,
        mjcf=args.mjcf,
        speed=args.speed,
        azimuth=args.azimuth,
        elevation=args.elevation,
        force=args.force,
        progress=progress_printer("runs", args.quiet),
    )
    for run in page.model_changed:
        print(
            f"soarobot animate: warning: the MJCF of {run} has changed since the run (its SHA-256 differs from the "
            "one recorded in run.json); the page shows the run's motion on the current model",
            file=sys.stderr,
        )
    print(
        f"wrote {page.path}: {page.runs} run{'s' if page.runs != 1 else ''}, {page.frames} frames, "
        f"{page.size / 1e6:.1f} MB"
    )
    return 0


def run_animate(args) -> int:
    from ..render import animate
    from . import progress_printer

    if args.html is not None:
        return run_html(args)
    quiet = args.quiet
    if not quiet:
        print(f"rendering {args.run_dir} -> {args.out}", file=sys.stderr, flush=True)
    a = animate(
        args.run_dir,
        args.out,
        fps=25 if args.fps is None else args.fps,
        width=640 if args.width is None else args.width,
        height=480 if args.height is None else args.height,
        speed=args.speed,
        mjcf=args.mjcf,
        azimuth=args.azimuth,
        elevation=args.elevation,
        force=args.force,
        progress=progress_printer("frames", quiet),
    )
    if a.model_changed:
        print(
            f"soarobot animate: warning: {a.mjcf} has changed since the run (its SHA-256 differs from the one "
            "recorded in run.json); the video shows the run's motion on the current model",
            file=sys.stderr,
        )
    print(
        f"wrote {a.path}: {a.frames} frames, {a.width}x{a.height} at {a.fps:g} fps "
        f"({a.frames / a.fps:.1f} s; OpenGL {a.backend}; model {a.mjcf})"
    )
    return 0


def run_view(args) -> int:
    from ..render import view

    view(args.run_dir, speed=args.speed, mjcf=args.mjcf, loop=not args.once)
    return 0
