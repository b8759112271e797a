"""The soarobot command line: one sub-command per job, each a thin layer over the Python API.

Exit codes: 0 success, 1 a check or run failed (validation above tolerance, divergence), 2 bad input
(usage, files, configuration), 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys

from .errors import SoarobotError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

# Each entry: (name, module, one-line help). The module defines ``add_arguments(parser)`` and
# ``run(args) -> int``; it is imported only when its command runs, so `soarobot --help` stays fast.
COMMANDS: list[tuple[str, str, str]] = [
    ("export", "soarobot.export", "write a robot as URDF and MJCF (robot file + scene) from one chain"),
    ("validate", "soarobot.validate", "compare SOA, Pinocchio (URDF) and MuJoCo (MJCF) dynamics; exit 1 above 1e-8"),
    ("simulate", "soarobot.simulation", "run one closed-loop scenario (controller, trajectory, mass mismatch) on the "
                                        "MuJoCo plant and save its record and metrics"),
    ("study", "soarobot.study.command", "run the thesis's chapter 6 on the IRB 6620: every scenario and controller, "
                                        "figures and a comparison table"),
    ("bench", "soarobot.bench", "time SOA against Pinocchio side by side: per call, batched, scaling with n, "
                                "controller step, closed loop, start-up"),
]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="soarobot",
        description="Spatial Operator Algebra models of serial robots, validated against Pinocchio and MuJoCo, "
                    "with computed-torque and adaptive control on a MuJoCo plant.",
        epilog="Run 'soarobot COMMAND --help' for the options and examples of each command.",
    )
    p.add_argument("--debug", action="store_true", help="show full tracebacks on errors")
    p.add_argument("--quiet", "-q", action="store_true", help="print only results and errors")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    import importlib

    for name, module, help_text in COMMANDS:
        mod = importlib.import_module(module)
        sp = sub.add_parser(name, help=help_text, description=help_text,
                            epilog=getattr(mod, "EXAMPLES", None), formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(sp)
        sp.set_defaults(_module=module)
    return p


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if not args.command:
        parser.print_help()
        return EXIT_BAD_INPUT
    import importlib

    try:
        return int(importlib.import_module(args._module).run(args) or 0)
    except SoarobotError as e:
        if args.debug:
            raise
        print(f"soarobot {args.command}: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"soarobot {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
