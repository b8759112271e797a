"""Record every closed-loop record array of a grid of runs, or check the current tree against a recording.

    python scripts/record_reference.py /tmp/ref.npz            # record
    python scripts/record_reference.py /tmp/ref.npz --compare  # check bit for bit, exit 1 on any difference

The grid, each run short (0.3 s): every built-in law (computed torque, Craig with the SOA and the thesis's
regressor, Slotine–Li, PD + gravity) on the SOA plant (rk4, euler) and MuJoCo (rk4, euler, implicit,
implicitfast), in the compiled and the Python loop; then with physics substeps, measurement noise, filtered
q̈, a joint driven into its stop; the full-vector laws on the payload and friction plants; and the Panda of
example-robot-data if it is installed. A run that raises is recorded by its error message. Used to show a
restructuring changes nothing numerically.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings

import numpy as np

import soarobot as so

try:  # the tree by layer packages
    from soarobot.control.trajectories import JointSine
    from soarobot.simulation.scenario import make_plant, make_trajectory
    from soarobot.simulation.simulator import RESULT_ARRAYS, simulate
except ImportError:  # a flat tree from before (to record the reference from it)
    from soarobot.simulation import RESULT_ARRAYS, simulate  # type: ignore[no-redef]
    from soarobot.trajectories import JointSine  # type: ignore[no-redef]

    try:
        from soarobot.scenario import make_plant, make_trajectory  # type: ignore[no-redef]
    except ImportError:  # before simulation.py was split
        from soarobot.simulation import make_plant, make_trajectory  # type: ignore[no-redef]

DURATION = 0.3
LAWS = {"ctc": {}, "act": {}, "act-thesis": {"regressor": "thesis"}, "slotine-li": {}, "pdg": {}}
INTEGRATORS = {"soa": ("rk4", "euler"), "mujoco": ("rk4", "euler", "implicit", "implicitfast")}
SINE = JointSine([0.0, 0.3, -0.3, 0.0, 0.6, 0.0], [0.5, 0.4, 0.4, 0.8, 0.6, 1.0], 0.25, 0.0)


def _controller(law, model, **extra):
    name = "act" if law.startswith("act") else law
    return so.make_controller(name, model, **{**LAWS[law], **extra})


def _record(out, key, run):
    """Store the record arrays of ``run()`` under ``key/…``, or its error message."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = run()
    except Exception as e:  # noqa: BLE001 - a refusal is part of what must not change
        r = getattr(e, "result", None)
        out[f"{key}/error"] = np.array(f"{type(e).__name__}: {e}")
        if r is None:
            return
    for name in RESULT_ARRAYS:
        a = getattr(r, name)
        if a is not None:
            out[f"{key}/{name}"] = np.asarray(a)
    out[f"{key}/loop"] = np.array(str(r.config.get("loop")))


def _grid(out, chain):
    for plant_name, integrators in INTEGRATORS.items():
        for integrator in integrators:
            for law in LAWS:
                for loop in ("compiled", "python"):

                    def run(law=law, plant_name=plant_name, integrator=integrator, loop=loop):
                        plant = make_plant(plant_name, chain, integrator=integrator)
                        ctrl = _controller(law, chain.scaled(1.3))
                        return simulate(ctrl, SINE, plant, DURATION, loop=loop)

                    _record(out, f"grid/{plant_name}/{integrator}/{law}/{loop}", run)


def _variants(out, chain):
    stop = JointSine([0.0, 0.3, -0.3, 0.0, 0.6, 0.0], [0.5, 2.5, 0.4, 0.8, 0.6, 1.0], 1.0, 0.0)
    cases = {
        "substeps": dict(physics_dt=2.5e-4),
        "noise": dict(noise=(1e-4, 1e-3, 1e-2), seed=3),
        "filtered": dict(acceleration="filtered", filter_cutoff=60.0),
        "filtered-noise": dict(acceleration="filtered", noise=(1e-4, 1e-3, 1e-2), seed=5),
    }
    for plant_name in INTEGRATORS:
        for case, settings in cases.items():
            for law in LAWS:
                for loop in ("compiled", "python"):

                    def run(law=law, plant_name=plant_name, settings=settings, loop=loop):
                        plant = make_plant(plant_name, chain, **settings)
                        return simulate(_controller(law, chain.scaled(0.8)), SINE, plant, DURATION, loop=loop)

                    _record(out, f"{case}/{plant_name}/{law}/{loop}", run)
        for law in ("ctc", "pdg"):
            for loop in ("compiled", "python"):

                def run(law=law, plant_name=plant_name, loop=loop):
                    plant = make_plant(plant_name, chain)
                    return simulate(_controller(law, chain), stop, plant, 1.0, check=False, loop=loop)

                _record(out, f"stop/{plant_name}/{law}/{loop}", run)


def _uncertainty(out, chain, folder):
    from soarobot.study.uncertain import make_law, plant_for, true_robot

    truths = {
        "payload": {"payload": "rated"},
        "pickup": {"payload": "rated", "pickup_time": 0.15},
        "friction": {"friction": True},
        "inertia": {"inertia_spread": 0.3, "inertia_seed": 1},
    }
    laws = {
        "ctc": {},
        "act": {},
        "slotine-li": {},
        "slotine-li-full": {"params": "payload+friction", "gamma": 1e-3},
        "act-full": {"params": "inertial+payload+friction", "gamma": 1e-3},
    }
    for tname, truth in truths.items():
        robot = true_robot(chain, truth)
        for law, params in laws.items():

            def run(robot=robot, truth=truth, law=law, params=params, tname=tname):
                plant = plant_for(robot, truth, f"{folder}/{tname}-{law}", {})
                return simulate(make_law(law, chain, params, 1e-3), SINE, plant, DURATION)

            _record(out, f"uncertain/{tname}/{law}", run)


def _panda(out):
    try:
        sys.path.insert(0, "tests")
        from helpers import erd_path

        path = erd_path("panda_description/urdf/panda.urdf")
    except Exception as e:  # noqa: BLE001
        print(f"no Panda: {e}")
        return
    chain = so.SerialChain.from_urdf(path, tip_link="panda_hand_tcp")
    traj = make_trajectory("joint-sine", chain, DURATION)
    with tempfile.TemporaryDirectory() as folder:
        for plant_name in INTEGRATORS:
            for law in LAWS:
                for loop in ("compiled", "python"):

                    def run(law=law, plant_name=plant_name, loop=loop):
                        plant = make_plant(plant_name, chain, robot=path, model_dir=folder)
                        return simulate(_controller(law, chain.scaled(1.2)), traj, plant, DURATION, loop=loop)

                    _record(out, f"panda/{plant_name}/{law}/{loop}", run)


def record() -> dict:
    chain = so.load_robot("irb6620")
    out: dict = {}
    _grid(out, chain)
    _variants(out, chain)
    with tempfile.TemporaryDirectory() as folder:
        _uncertainty(out, chain, folder)
    _panda(out)
    return out


def compare(out: dict, path: str) -> int:
    ref = np.load(path)
    bad = sorted(set(ref.files) ^ set(out))
    for k in sorted(set(ref.files) & set(out)):
        a, b = ref[k], out[k]
        if a.dtype != b.dtype or a.shape != b.shape or a.tobytes() != b.tobytes():
            bad.append(k)
    runs = {k.rsplit("/", 1)[0] for k in ref.files}
    print(f"{len(ref.files)} arrays of {len(runs)} runs in {path}; {len(out)} now; {len(bad)} differ")
    for k in bad[:40]:
        print("  differs:", k)
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("path")
    ap.add_argument("--compare", action="store_true", help="check the current tree against PATH")
    a = ap.parse_args()
    print("soarobot from", so.__file__)
    out = record()
    if a.compare:
        return compare(out, a.path)
    np.savez(a.path, **out)
    print(f"{len(out)} arrays written to {a.path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
