"""`soarobot study`: the scenarios of the shipped (or a given) TOML file, over :func:`soarobot.study.run_study`:
by default the thesis's chapter 6 (group ``thesis``); ``--group uncertainty`` the uncertainty scenarios (unknown
payload, per-parameter inertias, friction); ``--group tree`` both of Baxter's arms (:mod:`soarobot.study.tree`);
``--group all`` every group; ``--only NAME ...`` any scenarios by name."""

from __future__ import annotations

from ..foundation.errors import SoarobotError

EXAMPLES = """examples:
  soarobot study                              # all of chapter 6 (group thesis), into study-<date-time>/
  soarobot study --out study --quick          # short runs, to see that everything works
  soarobot study --only sine-x2 ellipse-x1.5  # some scenarios
  soarobot study --only payload-unknown       # one uncertainty scenario (any group, by name)
  soarobot study --group uncertainty          # the five uncertainty scenarios × six controllers
  soarobot study --group tree                 # both of Baxter's arms (example-robot-data)
  soarobot study --group all                  # every group
  soarobot study --config my-scenarios.toml   # a copy of the shipped file, edited
  soarobot study --out study --resume         # finish an interrupted study

The shipped scenarios: python -c "import soarobot.study as s; print(s.DEFAULT_CONFIG.read_text())"
"""


def add_arguments(p) -> None:
    p.add_argument(
        "--group",
        choices=["thesis", "uncertainty", "realistic", "disturbance", "tree", "all"],
        help="thesis: chapter 6 (the default without --only); uncertainty: the rated payload unknown or "
        "picked up, CAD inertias ±30 %%, friction, all three, each run with computed torque and the "
        "mass-only and full-vector adaptive laws (about 12 s for its 30 runs on 2 cores); realistic: the "
        "thesis, payload and friction scenarios on the industrial plant (sensing, "
        "delay, current loop, elastic joints, Stribeck friction) and an identified robot with the identified "
        "model's computed torque beside the adaptive laws, over 10 noise seeds, ratios as means with 95 %% intervals; disturbance: tip push, step "
        "and bounded random load torques (eqs. 3.42, 4.1, 4.8); tree: both of Baxter's arms on mirrored ellipses, the "
        "model's masses ×1.5, computed torque, Craig and Slotine–Li on the whole tree (needs example-robot-data); all: "
        "every group",
    )
    p.add_argument("--out", metavar="DIR", help="output folder (default: study-<date>-<time>)")
    p.add_argument(
        "--only", nargs="+", metavar="NAME", help="run only these scenarios, of any group (not together with --group)"
    )
    p.add_argument("--quick", action="store_true", help="every scenario shortened to [run] quick_duration (4 s)")
    p.add_argument("--config", metavar="FILE", help="a scenarios TOML file (default: the shipped one)")
    p.add_argument("--jobs", type=int, metavar="N", help="processes (default: one per core)")
    p.add_argument("--resume", action="store_true", help="keep the finished runs in --out, redo the rest")
    p.add_argument("--force", action="store_true", help="overwrite a non-empty --out")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")


def run(args) -> int:
    if args.jobs is not None and args.jobs < 1:
        raise SoarobotError(f"--jobs must be ≥ 1, got {args.jobs}")
    from ..study import runner
    from ..study.scenarios import load_config

    only = list(dict.fromkeys(args.only)) if args.only else None  # `--only a a` runs a once
    if only and args.group:
        raise SoarobotError("--only selects scenarios by name from every group; leave out --group")
    config = load_config(args.config, quick=args.quick, only=only, group=args.group or "thesis")
    from ..foundation.warmup import announce_compilation, compile_laws_together

    announce_compilation("study", quiet=args.quiet)
    from ..simulation.scenario import loop_compiled_beside  # after the announcement: it loads numba

    compiled = any(not runner.is_tree(s) for s in config.scenarios)  # the tree runs are Python loops
    # the study runs several laws: one compiled loop for all, not one each, compiled beside the pre-flight check
    with compile_laws_together(), loop_compiled_beside(config.run.get("plant", "mujoco") if compiled else None):
        summary = runner.run_study(
            config,
            args.out,
            jobs=args.jobs,
            resume=args.resume,
            force=args.force,
            figures=not args.no_figures,
            quiet=args.quiet,
        )
    return 1 if summary["diverged"] else 0
