"""A new user's first commands, from an empty numba cache, one sitting: the first `soarobot simulate` (computed
torque), which then compiles the other loops in the background (soarobot.cli.compile), then the first simulate of
every other controller and the first study, each beside a second (warm) run of the same command.

    python benchmarks/first_use.py [--src SRC] [--no-background]

``--no-background`` turns the background compile off (SOAROBOT_BACKGROUND_COMPILE=0): every first run compiles
its own loop, as before it existed. Wall seconds of each command (a fresh process each), the 1-minute load
beside them.
"""

from __future__ import annotations

import argparse
import fcntl
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CONTROLLERS = ("act", "slotine-li", "pdg", "passivity", "slotine-li-full", "act-full")


def _timed(argv, env) -> float:
    t = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "soarobot", *argv], env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"soarobot {' '.join(argv)} failed:\n{done.stderr}")
    return time.perf_counter() - t


def _wait_for_background(env) -> float:
    """Seconds until the background compile (if one runs) has released its lock."""
    code = "from soarobot.cli.compile import _lock_path; print(_lock_path())"
    path = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True).stdout.strip()
    t = time.perf_counter()
    time.sleep(1.0)  # the background process takes its lock as it starts
    with open(path, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--src", default=str(Path(__file__).resolve().parents[1] / "src"))
    ap.add_argument("--no-background", action="store_true")
    args = ap.parse_args()
    background = "0" if args.no_background else "1"
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(
            os.environ,
            PYTHONPATH=args.src,
            NUMBA_CACHE_DIR=str(Path(tmp) / "numba"),
            MPLBACKEND="Agg",
            SOAROBOT_BACKGROUND_COMPILE=background,
        )
        out = ["--out", str(Path(tmp) / "run"), "--force", "--quiet"]
        print(
            f"# python benchmarks/first_use.py{' --no-background' if args.no_background else ''}: wall s, a fresh "
            f"process each, empty NUMBA_CACHE_DIR at the start; load {os.getloadavg()[0]:.2f}"
        )
        first = _timed(["simulate", "--controller", "ctc", *out], env)
        wait = _wait_for_background(env) if background == "1" else 0.0
        warm = _timed(["simulate", "--controller", "ctc", *out], env)
        print(f"simulate ctc         first {first:6.1f}  warm {warm:5.1f}  ({first / warm:4.1f}x)", flush=True)
        if background == "1":
            print(f"  then waited {wait:.1f} s for the background compile to end", flush=True)
        for c in CONTROLLERS:
            a = _timed(["simulate", "--controller", c, *out], env)
            b = _timed(["simulate", "--controller", c, *out], env)
            print(f"simulate {c:15s} first {a:6.1f}  warm {b:5.1f}  ({a / b:4.1f}x)", flush=True)
        study = ["study", "--out", str(Path(tmp) / "study"), "--force", "--quiet"]
        a, b = _timed(study, env), _timed(study, env)
        print(f"study                first {a:6.1f}  warm {b:5.1f}  ({a / b:4.1f}x)", flush=True)
        print(f"# load at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
