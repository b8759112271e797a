"""The realistic plant's cost per control period beside the ideal one (issue 28): ctc tracking the joint sine on
the IRB 6620 for DURATION s, the time of simulate() alone (trajectory sampling and the loop check included)
divided by the periods, best of REPEATS after one warm-up run; beside it the plant's physics alone per period
(soarobot.bench.suite.physics_alone: its substeps of mj_step at the recorded states, in a compiled loop) and the
ratio of the two.

    python benchmarks/realistic_plant.py [DURATION] [REPEATS]
"""

import sys
import time

from soarobot.bench.suite import physics_alone
from soarobot.control import make_controller
from soarobot.plant.realistic import with_known_motors
from soarobot.simulation.scenario import plant_from_preset
from soarobot.model.robots import load_robot
from soarobot.simulation.scenario import make_trajectory
from soarobot.simulation.simulator import simulate


def per_period(preset: str, overrides: dict, duration: float, repeats: int) -> tuple[float, str, float]:
    truth = load_robot("irb6620")
    best, loop, r = float("inf"), "", None
    for k in range(repeats + 1):
        plant = plant_from_preset(preset, truth, overrides)
        parts = plant.realism.parts if plant.realism is not None else None
        ctrl = make_controller("ctc", with_known_motors(truth, parts), dt=1e-3)
        traj = make_trajectory("joint-sine", truth, duration)
        t0 = time.perf_counter()
        r = simulate(ctrl, traj, plant, duration)
        if k:  # the first run warms the caches
            best = min(best, (time.perf_counter() - t0) / round(duration / 1e-3))
        loop = r.config["loop"].split(" (")[0]
    return best, loop, physics_alone(r, plant_from_preset(preset, truth, overrides))


def main() -> None:
    duration = float(sys.argv[1]) if len(sys.argv) > 1 else 2.0
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    cases = [
        ("ideal", {}, "ideal"),
        ("industrial", {}, "industrial (physics step 0.25 ms: 4 per period)"),
        ("industrial", {"elastic": False, "physics_dt": None}, "industrial, rigid joints (1 physics step)"),
    ]
    for preset, overrides, label in cases:
        t, loop, physics = per_period(preset, overrides, duration, repeats)
        print(
            f"{label:50s} {loop:8s} {t * 1e6:8.1f} µs per control period, physics alone {physics * 1e6:7.1f} µs "
            f"(period / physics {t / physics:5.2f})"
        )


if __name__ == "__main__":
    main()
