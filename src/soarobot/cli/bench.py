"""`soarobot bench`: SOA timed against Pinocchio, over :func:`soarobot.bench.suite.run_all`."""

from __future__ import annotations

import json
import sys

from ..foundation.errors import SoarobotError

EXAMPLES = """examples:
  soarobot bench --quick                       # about 10 s
  soarobot bench --output benchmarks/results.json --plot benchmarks/scaling.png
  soarobot bench --json                        # the results as JSON on stdout
"""


def add_arguments(p) -> None:
    p.add_argument(
        "--robot",
        default="irb6620",
        help="robot for the per-call and batched sections: 'irb6620', a URDF or a .toml parameter file",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="fewer repeats, fewer chain lengths, a smaller batch, a 2 s closed loop, no start-up section (about 10 s)",
    )
    p.add_argument("--json", action="store_true", help="print the results as JSON instead of tables")
    p.add_argument("--output", metavar="JSON", help="also write the results to this JSON file")
    p.add_argument("--plot", metavar="PNG", help="write a plot of cost against n (SOA and Pinocchio) to this file")
    p.add_argument(
        "--batch",
        type=int,
        default=None,
        metavar="N",
        help="number of states in the batched section (default 10000, 2000 with --quick)",
    )


def run(args) -> int:
    from ..bench.suite import print_report, plot, run_all

    if args.batch is not None and args.batch < 1:
        raise SoarobotError(f"--batch must be ≥ 1, got {args.batch}")
    progress = None if args.quiet else (lambda msg: print(f"bench: {msg} …", file=sys.stderr, flush=True))
    from ..foundation.warmup import announce_compilation, compile_laws_together

    if not args.quiet:
        announce_compilation("bench")
    with compile_laws_together():  # bench runs three laws on both plants: one compiled loop for all
        r = run_all(args.robot, args.quick, args.batch, progress)
    if args.output:
        from ..foundation.runs import write_atomic

        write_atomic(args.output, json.dumps(r, indent=1) + "\n")
    if args.plot:
        plot(r, args.plot)
    if args.json:
        print(json.dumps(r, indent=1))
    else:
        print_report(r)
    return 0
