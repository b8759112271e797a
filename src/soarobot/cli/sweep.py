"""The `soarobot sweep` command: options and examples over :func:`soarobot.sweep.run_sweep`."""

from __future__ import annotations

from ..foundation.errors import SoarobotError

MAX_WORKERS_PER_CORE = 4  # more worker processes than this only share the cores and the memory

EXAMPLES = """examples:
  soarobot sweep --out sweep-irb                      # the shipped example: IRB 6620, per-link masses ±30 %
  soarobot sweep my-sweep.toml --out s --quick        # 2 s runs and 10 draws, to see that everything works
  soarobot sweep src/soarobot/sweep/irb6620-payload.toml --out p --quick   # unknown payloads 10-150 kg
  soarobot sweep my-sweep.toml --out s --workers 8    # a LocalCluster of 8 worker processes
  soarobot sweep my-sweep.toml --out s --scheduler tcp://10.0.0.5:8786   # an existing Dask cluster
  soarobot sweep my-sweep.toml --out s --resume       # finish an interrupted sweep: only the missing batches run

The shipped sweep file: python -c "import soarobot.sweep as s; print(s.EXAMPLE.read_text())"
The folder gets results.parquet (one row per run), summary.md/summary.json, figures/*.png, sweep.json and
batches/ (one Parquet file per finished batch, what --resume keeps). The file format is in docs/sweep.md.

exit status:
  0    every run ran (diverged or refused runs are rows of the table, not failures)
  1    a run failed with an internal error (status "error" in the table)
  2    bad input (the sweep file, the options, an unreachable scheduler)
  130  interrupted (finished batches are kept: rerun with --resume)"""


def add_arguments(p) -> None:
    p.add_argument(
        "config",
        nargs="?",
        metavar="CONFIG.toml",
        help="the sweep file (default: the shipped irb6620-uncertainty.toml)",
    )
    p.add_argument("--out", metavar="DIR", help="output folder (default: sweep-<date>-<time>)")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on the Dask cluster of this scheduler (tcp://host:8786) instead of a LocalCluster",
    )
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="worker processes of the LocalCluster (default: one per core); 0 runs in this process without Dask",
    )
    p.add_argument(
        "--dashboard",
        metavar="HOST:PORT",
        default="127.0.0.1:0",
        help="where the LocalCluster's Dask dashboard listens (default 127.0.0.1:0, loopback on a free "
        "port; 0.0.0.0:8787 serves it to the network, without a login)",
    )
    p.add_argument("--resume", action="store_true", help="keep the finished batches in --out, run the rest")
    p.add_argument("--force", action="store_true", help="delete the sweep outputs in a non-empty --out first")
    p.add_argument(
        "--quick",
        action="store_true",
        help="short runs ([sweep] quick_duration, 2 s) and at most quick_draws (10) random draws",
    )
    p.add_argument("--no-figures", action="store_true", help="skip figures/")


def run(args) -> int:
    import sys
    import time

    from ..foundation.extras import require

    require("sweep", "soarobot sweep")  # before the sweep file's pre-flight, which takes a while
    from ..sweep import load_sweep, run_sweep

    import os

    from ..sweep.scheduler import parse_address

    most = MAX_WORKERS_PER_CORE * (os.cpu_count() or 1)
    if args.workers is not None and not 0 <= args.workers <= most:
        raise SoarobotError(f"--workers must be from 0 to {most} ({MAX_WORKERS_PER_CORE} per core), got {args.workers}")
    if args.scheduler is not None:
        parse_address(args.scheduler)
    if args.dashboard != "127.0.0.1:0":
        parse_address(args.dashboard, "--dashboard")
    if args.scheduler is not None and args.workers is not None:
        raise SoarobotError("--workers sizes a LocalCluster; with --scheduler the cluster has its own workers")
    if args.resume and args.force:
        raise SoarobotError("--resume keeps the finished batches and --force deletes them: give one")
    say = None if args.quiet else (lambda text: print(text, file=sys.stderr, flush=True))
    sweep = load_sweep(args.config, quick=args.quick, progress=say)  # refused here, in one line, before anything runs
    out = args.out or time.strftime("sweep-%Y%m%d-%H%M%S")
    summary = run_sweep(
        sweep,
        out,
        scheduler=args.scheduler,
        workers=args.workers,
        resume=args.resume,
        force=args.force,
        figures=not args.no_figures,
        quiet=args.quiet,
        dashboard=args.dashboard,
    )
    print(_headline(summary))
    return 1 if summary["statuses"].get("error") else 0


def _headline(summary: dict) -> str:
    """One line per adaptive controller: how often and by how much it beats computed torque."""
    lines = [f"{summary['runs']} runs: " + ", ".join(f"{n} {s}" for s, n in summary["statuses"].items())]
    for c, row in summary["controllers"].items():
        for m, s in row["metrics"].items():
            if c != "ctc" and s["ratio_n"]:
                lines.append(
                    f"  {c:<11} {m}: ÷ ctc median {s['ratio_median']:.3g} (5-95 % {s['ratio_p5']:.3g}-"
                    f"{s['ratio_p95']:.3g}), beats ctc in {100 * s['beats_reference']:.1f} % of "
                    f"{s['ratio_n']} draws"
                )
    return "\n".join(lines)
