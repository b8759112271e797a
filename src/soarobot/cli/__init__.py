"""The soarobot command line: one sub-command per job, each a module of this package that is a thin layer
over a library function (``cli/export.py`` over :mod:`soarobot.recursions.export`, …). This module holds the table of
commands, the argument parser and what every command shares: one-line errors, exit codes, Ctrl-C.

Exit codes: 0 success, 1 a check or run failed (validation above tolerance, divergence, an internal
error), 2 bad input (usage, files, configuration, no GL backend), 130 interrupted. Errors are one line on
stderr, usage errors too (the full usage is in --help); ``--debug`` shows the traceback instead. Warnings
(:class:`soarobot.foundation.errors.SoarobotWarning`: an unstable loop, saturated torques) are one line each, even
with --quiet.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

from ..foundation.errors import SoarobotError, SoarobotWarning, one_line

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

# Each entry: (name, module, one-line help). The module defines ``add_arguments(parser)`` and
# ``run(args) -> int`` and optionally ``EXAMPLES`` (shown in its --help); a module serving several commands
# names them ``add_<name>_arguments``, ``run_<name>`` and ``<NAME>_EXAMPLES``. Only the chosen command's module is
# imported, so `soarobot --help` lists the commands from this table without loading MuJoCo or numba.
COMMANDS: list[tuple[str, str, str]] = [
    ("export", "soarobot.cli.export", "write a robot as URDF and MJCF (robot file + scene) from one chain"),
    (
        "inspect",
        "soarobot.cli.inspect",
        "show a robot file (URDF, xacro, MJCF) as soarobot reads it: joints, merged bodies, tip, warnings",
    ),
    (
        "validate",
        "soarobot.cli.validate",
        "compare SOA, Pinocchio (URDF) and MuJoCo (MJCF) dynamics; exit 1 above 1e-8",
    ),
    (
        "simulate",
        "soarobot.cli.simulate",
        "run one closed-loop scenario (controller, trajectory, mass mismatch) on the "
        "MuJoCo plant and save its record and metrics",
    ),
    (
        "animate",
        "soarobot.cli.animate",
        "render a run folder's motion to an MP4 or GIF, offscreen (no display needed), "
        "or a run's or a study's to one self-contained HTML page (--html)",
    ),
    ("view", "soarobot.cli.animate", "replay a run folder in MuJoCo's interactive viewer (needs a display)"),
    (
        "study",
        "soarobot.cli.study",
        "run the study's scenarios on the IRB 6620 (chapter 6 by default; "
        "--group uncertainty|realistic|disturbance|all, --only NAME): runs, figures and comparison tables",
    ),
    (
        "sweep",
        "soarobot.cli.sweep",
        "robustness sweeps: thousands of closed-loop runs over sampled masses, gains, "
        "trajectories and noise on Dask (a local cluster by default)",
    ),
    (
        "identify",
        "soarobot.cli.identify",
        "identify a robot's base parameters and a physically consistent model on "
        "the MuJoCo plant or from a CSV, or a payload (--payload)",
    ),
    (
        "compile",
        "soarobot.cli.compile",
        "compile the numerical kernels of every controller's loop and the study's once, several at a time, so "
        "that no later command waits for the compiler",
    ),
    (
        "bench",
        "soarobot.cli.bench",
        "time SOA against Pinocchio side by side: per call, batched, scaling with n, "
        "controller step, closed loop, start-up",
    ),
]

EXIT_CODES = """exit status:
  0    success
  1    a check or run failed (validation above tolerance, divergence, internal error)
  2    bad input (usage, files, configuration, no GL backend for rendering)
  130  interrupted (Ctrl-C)"""

EXAMPLES = (
    """examples:
  soarobot validate                                    # check the shipped IRB 6620 three ways
  soarobot simulate --controller act --mass-factor 1.5 --out runs/act
  soarobot animate runs/act --out act.mp4
  soarobot --debug export --robot arm.urdf --mjcf out/arm.xml

"""
    + EXIT_CODES
)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr, exit 2."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {one_line(message)} (see '{self.prog} --help')\n")


def _global_options(p: argparse.ArgumentParser, default) -> None:
    p.add_argument("--debug", action="store_true", default=default, help="show full tracebacks on errors")
    p.add_argument(
        "--quiet", "-q", action="store_true", default=default, help="print only results and errors (no progress)"
    )


def _parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; only ``command``'s module is imported (the others appear by name and help)."""
    import importlib

    p = _Parser(
        prog="soarobot",
        description="Spatial Operator Algebra models of serial robots, validated against Pinocchio and MuJoCo, "
        "with computed-torque and adaptive control on a MuJoCo plant.",
        epilog=EXAMPLES + "\n\nRun 'soarobot COMMAND --help' for the options and examples of each command.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"soarobot {_version()}")
    _global_options(p, False)
    # The same switches after the command name; SUPPRESS keeps them from resetting the top-level ones.
    common = _Parser(add_help=False)
    _global_options(common, argparse.SUPPRESS)
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name, module, help_text in COMMANDS:
        if name != command:
            sub.add_parser(name, help=help_text)
            continue
        mod = importlib.import_module(module)
        key = name.replace("-", "_")
        epilog = getattr(mod, f"{key.upper()}_EXAMPLES", None) or getattr(mod, "EXAMPLES", "")
        epilog = epilog if "exit status" in epilog else (epilog + "\n\n" if epilog else "") + EXIT_CODES
        sp = sub.add_parser(
            name,
            help=help_text,
            description=help_text,
            parents=[common],
            epilog=epilog,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        (getattr(mod, f"add_{key}_arguments", None) or mod.add_arguments)(sp)
        sp.set_defaults(_run=getattr(mod, f"run_{key}", None) or mod.run)
    return p


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("soarobot")
    except metadata.PackageNotFoundError:
        return "unknown"


def _command_name(argv: list[str]) -> str | None:
    """The command in ``argv``: the first word that is not a global switch (the global switches take no value)."""
    names = {c[0] for c in COMMANDS}
    for a in argv:
        if not a.startswith("-"):
            return a if a in names else None
    return None


def main(argv=None) -> int:
    """Run the command in ``argv`` (default: this process's command line) and return its exit status."""
    as_program = argv is None
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = _parser(_command_name(argv))
    args = parser.parse_args(argv)
    if not args.command:
        parser.print_help()
        return EXIT_BAD_INPUT
    from ..foundation.runs import (
        clear_interrupt,
        ignore_interrupts,
        install_interrupt_handlers,
        interrupted,
        restore_interrupt_handlers,
    )

    previous = install_interrupt_handlers()  # Ctrl-C and SIGTERM alike
    restore_mujoco = _route_mujoco_warnings(args.command, args.quiet) if args.command in STEPS_MUJOCO else None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", SoarobotWarning)
            warnings.showwarning = _warning_printer(args.command)
            code = int(args._run(args) or 0)
        if interrupted():  # an interrupt that something swallowed never ends in success
            raise KeyboardInterrupt
        _compile_the_rest(args.command)
        return code
    except (SoarobotError, OSError) as e:
        if interrupted():
            return _interrupted(args.command)
        if args.debug:
            raise
        print(f"soarobot {args.command}: error: {one_line(e)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return _interrupted(args.command)
    except Exception as e:  # a bug, not bad input: one line here, the traceback with --debug
        if interrupted():  # an error raised by code that the interrupt cut short
            return _interrupted(args.command)
        if args.debug:
            raise
        print(
            f"soarobot {args.command}: internal error: {type(e).__name__}: {one_line(e)} "
            "(rerun with --debug for the traceback)",
            file=sys.stderr,
        )
        return EXIT_FAILED
    finally:
        clear_interrupt()
        if restore_mujoco is not None:
            restore_mujoco()
        warmup = sys.modules.get("soarobot.foundation.warmup")
        if warmup is not None:  # the command's compile messages end with it (library calls after it stay silent)
            warmup.listen(None)
        if as_program:  # the exit status is decided: a signal during the interpreter's exit must not change it
            ignore_interrupts()
        else:
            restore_interrupt_handlers(previous)


# Commands after whose first run the kernels of the other laws are compiled in the background (soarobot compile).
COMPILE_AFTER = ("simulate", "study")


def _compile_the_rest(command: str) -> None:
    if command in COMPILE_AFTER and "numba" in sys.modules:
        from ..foundation.warmup import compiled_cold

        if compiled_cold():
            from .compile import start_background

            start_background(command)


def _interrupted(command: str) -> int:
    # Objects left half-built by the interrupt (numba compiling a kernel, say) complain from their
    # destructors at exit; that is noise after a deliberate Ctrl-C, not news for the user.
    sys.unraisablehook = lambda unraisable: None
    print(f"soarobot {command}: interrupted", file=sys.stderr)
    return EXIT_INTERRUPTED


# Commands that step MuJoCo. Its warnings ("Nan, Inf or huge value in QACC …") would otherwise go to stdout
# and to a MUJOCO_LOG.TXT in the current folder; here they are one line on stderr, or nothing with --quiet
# (a run that diverges says so itself). animate and view leave MuJoCo unimported until the OpenGL backend
# is chosen, so they are not in this list.
STEPS_MUJOCO = ("validate", "simulate", "study", "bench")


def _route_mujoco_warnings(command: str, quiet: bool):
    """Install the handler; returns a function that puts the previous one back."""
    import mujoco

    def warn(message: str) -> None:
        if not quiet:
            print(f"soarobot {command}: warning: MuJoCo: {one_line(message)}", file=sys.stderr, flush=True)

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(warn)
    return lambda: mujoco.set_mju_user_warning(previous)


def _warning_printer(command: str):
    """``warnings.showwarning`` for a command: every warning one line on stderr; ours by their message, others
    (numpy's overflow on an absurd input, say) with their category and the file and line that raised them."""

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, SoarobotWarning):
            text = one_line(message)
        else:
            where = os.path.join(*os.path.normpath(filename).split(os.sep)[-2:])
            text = f"{category.__name__}: {one_line(message)} ({where}:{lineno})"
        print(f"soarobot {command}: warning: {text}", file=sys.stderr, flush=True)

    return show


def progress_printer(label: str, quiet: bool = False):
    """A ``progress(fraction)`` callback for long commands: one line per call on stderr with the elapsed
    time, or nothing when ``quiet``."""
    import time

    from ..foundation.runs import raise_if_interrupted

    start = time.perf_counter()

    def progress(fraction: float) -> None:
        raise_if_interrupted()
        if not quiet:
            print(
                f"  {label} {100 * fraction:5.1f} %  ({time.perf_counter() - start:.1f} s)", file=sys.stderr, flush=True
            )

    return progress
