"""The realistic plant and the disturbances in the compiled closed loop (soarobot.simulation.loop._run_stepwise)
against the reference Python loop: the industrial preset, each realistic part alone, disturbances on the ideal
and the realistic plant, for computed torque, Craig's law and Slotine–Li: the same record to the last bit."""

import numpy as np
import pytest

from soarobot.control import make_controller
from soarobot.control.trajectories import JointSine
from soarobot.plant.disturbances import from_config
from soarobot.plant.realistic import plant_parts, with_known_motors
from soarobot.simulation.scenario import plant_from_preset
from soarobot.simulation.simulator import RESULT_ARRAYS, simulate

LAWS = ["ctc", "act", "slotine-li"]
# each part of the industrial preset alone (the others off): the overrides that leave just it on
_ALL_OFF = {
    "encoder_counts": "none",
    "velocity_filter": "none",
    "acceleration_filter": "none",
    "delay": 0,
    "current_loop": "none",
    "torque_noise": 0,
    "torque_ripple": 0,
    "elastic": False,
    "friction": False,
    "physics_dt": "none",
}
PARTS = {
    "encoder": {"encoder_counts": 2**12},  # coarse, so that the quantisation shows in the record
    "velocity_filter": {"velocity_filter": 250.0},
    "acceleration_filter": {"acceleration_filter": 50.0},
    "delay": {"delay": 2},
    "current_loop": {"current_loop": 300.0},
    "torque_noise": {"torque_noise": 0.005},
    "torque_ripple": {"torque_ripple": 0.01},
    "elastic": {"elastic": True, "physics_dt": 2.5e-4},
    "friction": {"friction": True},
}
SINE = JointSine([0.0, 0.3, -0.3, 0.0, 0.6, 0.0], [0.2, 0.15, 0.15, 0.3, 0.25, 0.4], 0.4)
DURATION = 0.3


def _pair(irb, law, preset, overrides, plant="mujoco", disturbance=None, **settings):
    """Both loops on fresh plants and controllers; the two (result, plant) pairs."""
    out = []
    for loop in ("python", "compiled"):
        p = plant_from_preset(preset, irb, overrides, plant=plant, **settings)
        if disturbance is not None:
            p.disturbance = from_config(disturbance, irb.dof)
        parts = p.realism.parts if p.realism is not None else None
        c = make_controller(law, with_known_motors(irb.scaled(1.3), parts), dt=1e-3)
        out.append((simulate(c, SINE, p, DURATION, loop=loop), p))
    return out


def _assert_same(pair):
    (a, pa), (b, pb) = pair
    assert a.config["loop"] == "python" and b.config["loop"] == "compiled", b.config["loop"]
    for k in RESULT_ARRAYS:
        x, y = getattr(a, k), getattr(b, k)
        assert (x is None and y is None) or np.array_equal(x, y, equal_nan=True), k
    # the plant is left in the same state: clock, link and encoder side, the generators
    assert pa.time == pb.time and np.array_equal(pa.q, pb.q) and np.array_equal(pa.qdd, pb.qdd)
    assert np.array_equal(pa.motor_q, pb.motor_q) and np.array_equal(pa._qddm, pb._qddm)
    assert pa._rng.standard_normal() == pb._rng.standard_normal()
    if pa.realism is not None:
        assert pa.realism._rng.standard_normal() == pb.realism._rng.standard_normal()
        assert np.array_equal(pa.realism.sensing.qdd, pb.realism.sensing.qdd)
        assert np.array_equal(pa.realism.actuation.lag, pb.realism.actuation.lag)
    return a


@pytest.mark.parametrize("law", LAWS)
def test_industrial_preset_compiled_equals_python(irb, law):
    a = _assert_same(_pair(irb, law, "industrial", {}, noise=(1e-6, 1e-5, 0.0), seed=3))
    assert a.config["plant"]["substeps"] == 4 and a.metrics["rms"] > 1e-4


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("part", list(PARTS))
def test_each_realistic_part_alone_compiled_equals_python(irb, law, part):
    a = _assert_same(_pair(irb, law, "industrial", {**_ALL_OFF, **PARTS[part]}))
    parts = plant_parts("industrial", {**_ALL_OFF, **PARTS[part]})
    assert not parts.is_ideal
    ideal, _ = _pair(irb, law, "ideal", {})[1]
    assert ideal.config["loop"] == "compiled"
    # the part changes the run: the record is not the ideal plant's
    assert not np.array_equal(a.tau_applied, ideal.tau_applied)


@pytest.mark.parametrize("law", LAWS)
def test_realistic_soa_plant_compiled_equals_python(irb, law):
    """The parts the SOA plant takes (no elastic joints, friction or motor inertia), with measurement noise."""
    over = {"elastic": False, "friction": False, "motor_inertia": "none", "physics_dt": 5e-4}
    _assert_same(_pair(irb, law, "industrial", over, plant="soa", noise=(2e-6, 3e-5, 0.0), seed=2))


DISTURBANCES = {
    "joint-step": [{"kind": "step", "target": "joint", "value": [300.0, 450.0, 70.0, 1.5, 0.25, 0.01], "start": 0.1}],
    "joint-random": [
        {
            "kind": "random",
            "target": "joint",
            "value": [300.0, 450.0, 70.0, 1.5, 0.25, 0.01],
            "bandwidth": 20.0,
            "seed": 1,
        }
    ],
    "tip-push": [
        {
            "kind": "push",
            "target": "tip",
            "value": [0.0, 0.0, 0.0, 50.0, 0.0, -80.0],
            "start": 0.05,
            "duration": 0.2,
            "rise": 0.05,
        }
    ],
}


@pytest.mark.parametrize("plant", ["mujoco", "soa"])
@pytest.mark.parametrize("dist", list(DISTURBANCES))
@pytest.mark.parametrize("law", LAWS)
def test_disturbed_ideal_plant_compiled_equals_python(irb, plant, dist, law):
    settings = {"noise": (1e-6, 1e-5, 1e-3), "seed": 5, "physics_dt": 5e-4}
    _assert_same(_pair(irb, law, "ideal", {}, plant=plant, disturbance=DISTURBANCES[dist], **settings))


@pytest.mark.parametrize("dist", list(DISTURBANCES))
def test_disturbed_industrial_plant_compiled_equals_python(irb, dist):
    _assert_same(_pair(irb, "act", "industrial", {}, disturbance=DISTURBANCES[dist]))
