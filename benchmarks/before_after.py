"""`soarobot bench --quick --json` of two source trees, alternated in one sitting, figure by figure.

    python benchmarks/before_after.py OLD_SRC NEW_SRC [--runs 3] [--output FILE]

Each run is a fresh process with PYTHONPATH set to the tree's src folder, after one warm-up run per tree (which
fills its numba cache); the runs alternate old, new, old, new ... so that a load that comes and goes weighs on
both trees alike, and each figure is the minimum over the runs (per-call and closed-loop times; ratios to
Pinocchio or to the plant's physics are taken from the same run as their time). Prints one row per figure: old,
new, new ÷ old.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys


# the command line of either tree (python -m soarobot is newer than some trees compared)
_MAIN = "import sys; from soarobot.cli import main; sys.argv[0] = 'soarobot'; sys.exit(main())"


def run(src: str) -> dict:
    env = {**os.environ, "PYTHONPATH": src, "MPLBACKEND": "Agg"}
    out = subprocess.run(
        [sys.executable, "-c", _MAIN, "-q", "bench", "--quick", "--json"],
        env=env,
        check=True,
        capture_output=True,
        text=True,
        cwd=os.path.dirname(os.path.abspath(src)),
    ).stdout
    return json.loads(out[out.index("{") :])


def figures(r: dict) -> dict:
    """The bench's timed figures by label: µs and ratios of the per-call, batched, controller and loop rows."""
    f = {}
    for row in r["per_call"]:
        f[f"per call: {row['quantity']} (µs)"] = row["soa_us"]
        f[f"per call: {row['quantity']} ÷ Pinocchio"] = row["ratio"]
    for row in r["batched"]:
        f[f"batched: {row['quantity']} (ms per {row['N']})"] = row["soa_batch_ms"]
    for row in r["controller_step"]:
        f[f"controller step: {row['controller']} (µs)"] = row["soa_us"]
    for row in r["closed_loop"]:
        name = "/".join(str(row[k]) for k in ("controller", "plant", "integrator", "loop"))
        name += "" if row.get("preset", "ideal") == "ideal" else f"/{row['preset']}"
        f[f"closed loop: {name} (µs a period)"] = row["us_per_step"]
        f[f"closed loop: {name} ÷ its physics"] = row["us_per_step"] / row["physics_us_per_step"]
    return f


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("old")
    p.add_argument("new")
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--output")
    a = p.parse_args()
    trees = {"old": os.path.abspath(a.old), "new": os.path.abspath(a.new)}
    for src in trees.values():  # warm-up: compile into each tree's cache
        run(src)
    best: dict = {"old": {}, "new": {}}
    loads = []
    for i in range(a.runs):
        for side, src in trees.items():
            print(f"run {i + 1}/{a.runs}: {side}", file=sys.stderr, flush=True)
            r = run(src)
            loads.append(r["load_average_start"][0])
            for k, v in figures(r).items():
                if v is not None:
                    best[side][k] = min(best[side].get(k, float("inf")), v)
    lines = [f"{'figure':58s} {'old':>9s} {'new':>9s} {'ratio':>7s}   (min of {a.runs} runs each, alternated)"]
    for k, old in best["old"].items():
        new = best["new"].get(k)
        if new is not None:
            lines.append(f"{k:58s} {old:9.3f} {new:9.3f} {new / old:7.3f}")
    lines.append(f"old: {a.old}  new: {a.new}  load average (1 min) at the runs' starts: {min(loads)}–{max(loads)}")
    text = "\n".join(lines)
    print(text)
    if a.output:
        with open(a.output, "w") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    main()
