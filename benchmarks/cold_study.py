"""The first `soarobot study` after an install: cold against warm, two source trees side by side, and where the
cold study's compile time goes.

    python benchmarks/cold_study.py BEFORE/src AFTER/src [--rounds 2] [-- study options]
    python benchmarks/cold_study.py --profile SRC [-- study options]

Side by side (default): for each tree in turn (before, after, then after, before, …), ``soarobot study`` in a
fresh process with an empty numba cache (a new ``NUMBA_CACHE_DIR``), then again warm from that cache; the wall
time and the CPU time of the command and all its processes (``RUSAGE_CHILDREN``), with the 1-minute load.

Profile (``--profile``): one cold study of SRC with a listener on numba's ``numba:compile`` events in every
process (the pool's workers and any process forked beside inherit it): for each top-level compile, the process,
when it started and ended (s from the command's start), its wall and its process CPU time.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# run as the study's command line, with the compile listener; PROFILE_LOG gets one tab-separated line a compile
_PROFILED = """
import os, sys, threading, time
from numba.core import event

log, stack = os.environ["PROFILE_LOG"], threading.local()


class Compiles(event.Listener):
    def on_start(self, ev):
        f = getattr((ev.data or {}).get("dispatcher"), "py_func", None)
        name = f"{f.__module__}.{f.__qualname__}" if f is not None else "?"
        stack.__dict__.setdefault("s", []).append((name, time.perf_counter(), time.process_time()))

    def on_end(self, ev):
        name, t0, c0 = stack.s.pop()
        with open(log, "a") as f:
            f.write(f"{os.getpid()}\\t{len(stack.s)}\\t{t0}\\t{time.perf_counter()}\\t{time.process_time() - c0}\\t{name}\\n")


event.register("numba:compile", Compiles())
with open(log, "a") as f:
    f.write(f"{os.getpid()}\\tstart\\t{time.perf_counter()}\\n")
from soarobot.cli import main
sys.exit(main())
"""
_COMMAND = [sys.executable, "-c", "import sys; from soarobot.cli import main; sys.exit(main())"]


def _timed(cmd, env) -> tuple:
    """(wall s, CPU s of the command and its processes, the study's printed total) of one run."""
    before, t = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    done = subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall, after = time.perf_counter() - t, resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{done.stderr}")
    printed = [line.split()[2] for line in done.stderr.splitlines() if line.startswith("done in")]
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return wall, cpu, printed[0] if printed else "?"


def side_by_side(trees, rounds: int, options) -> None:
    order = [tree for r in range(rounds) for tree in (trees if r % 2 == 0 else trees[::-1])]
    print(
        f"# python benchmarks/cold_study.py {' '.join(src for _, src in trees)} --rounds {rounds}; each cold run in "
        "a fresh process with an empty NUMBA_CACHE_DIR, then warm from it; wall and CPU (all processes) seconds"
    )
    for label, src in order:
        with tempfile.TemporaryDirectory() as tmp:
            env = dict(os.environ, PYTHONPATH=src, NUMBA_CACHE_DIR=str(Path(tmp) / "numba"), MPLBACKEND="Agg")
            cmd = _COMMAND + ["study", *options, "--out", str(Path(tmp) / "out"), "--force"]
            load = os.getloadavg()[0]
            (cw, cc, cp), (ww, wc, wp) = _timed(cmd, env), _timed(cmd, env)
            print(
                f"{label:7s} cold {cw:6.1f} wall {cc:6.1f} cpu (printed {cp}) | warm {ww:6.1f} wall {wc:6.1f} cpu "
                f"(printed {wp}) | load {load:.2f} -> {os.getloadavg()[0]:.2f}",
                flush=True,
            )


def profile(src: str, options) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "compiles.tsv"
        env = dict(
            os.environ, PYTHONPATH=src, NUMBA_CACHE_DIR=str(Path(tmp) / "numba"), MPLBACKEND="Agg", PROFILE_LOG=str(log)
        )
        load = os.getloadavg()[0]
        wall, cpu, printed = _timed(
            [sys.executable, "-c", _PROFILED, "study", *options, "--out", str(Path(tmp) / "out"), "--force"], env
        )
        rows = [line.rstrip("\n").split("\t") for line in log.open()]
    t0 = min(float(r[2]) for r in rows if r[1] == "start")
    print(
        f"# python benchmarks/cold_study.py --profile {src}: cold study {wall:.1f} s wall, {cpu:.1f} s CPU (printed "
        f"{printed}), load {load:.2f} -> {os.getloadavg()[0]:.2f}; top-level compiles:"
    )
    print(f"{'process':>8s} {'from s':>7s} {'to s':>7s} {'wall s':>7s} {'CPU s':>7s}  kernel")
    for r in sorted((r for r in rows if r[1] == "0"), key=lambda r: float(r[2])):
        print(
            f"{r[0]:>8s} {float(r[2]) - t0:7.2f} {float(r[3]) - t0:7.2f} {float(r[3]) - float(r[2]):7.2f} "
            f"{float(r[4]):7.2f}  {r[5]}"
        )


def main() -> None:
    argv = sys.argv[1:]
    options = argv[argv.index("--") + 1 :] if "--" in argv else []
    argv = argv[: argv.index("--")] if "--" in argv else argv
    ap = argparse.ArgumentParser()
    ap.add_argument("trees", nargs="+", help="BEFORE/src AFTER/src, or with --profile one src")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args(argv)
    if args.profile:
        profile(args.trees[0], options)
    else:
        side_by_side([("before", args.trees[0]), ("after", args.trees[1])], args.rounds, options)


if __name__ == "__main__":
    main()
