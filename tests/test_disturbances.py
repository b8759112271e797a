"""Disturbances (soarobot.plant.disturbances): their profiles and bounds, their config round trip, and their
application in the MuJoCo and SOA plants (eqs. 3.42 and 4.1)."""

import json

import numpy as np
import pytest

import soarobot as so
from soarobot.plant.disturbances import Disturbance, Term, from_config
from soarobot.plant import MujocoPlant, SoaPlant

Q0 = np.array([0.3, -0.4, 0.5, 0.2, -0.6, 0.1])


def test_step_pulse_and_push_profiles():
    step = Term("step", "joint", [2.0], start=1.0)
    assert step(0.999)[0] == 0.0 and step(1.0)[0] == 2.0 and step(50.0)[0] == 2.0
    pulse = Term("pulse", "joint", [3.0], start=1.0, duration=0.5)
    assert [pulse(t)[0] for t in (0.9, 1.0, 1.49, 1.5)] == [0.0, 3.0, 3.0, 0.0]
    push = Term("push", "tip", [0, 0, 0, 0, 0, -100.0], start=1.0, duration=1.0, rise=0.2)
    f = np.array([push(t)[5] for t in np.linspace(0.5, 2.5, 2001)])
    assert f.min() == -100.0 and f[0] == 0.0 and f[-1] == 0.0
    assert np.abs(np.diff(f)).max() < 100 * np.pi / 2 * (0.001 / 0.2) * 1.01  # continuous: raised-cosine slope
    assert push(1.1)[5] == pytest.approx(-50.0)  # half-way up the rise


def test_random_disturbance_is_bounded_band_limited_and_seeded():
    term = Term("random", "joint", [10.0, 1.0], bandwidth=2.0, components=8, seed=4)
    t = np.arange(0.0, 60.0, 0.01)
    w = np.array([term(x) for x in t])
    assert (np.abs(w) <= [10.0, 1.0]).all()
    assert np.abs(w[:, 0]).max() > 4.0  # the bound is not loose by more than a small factor
    spectrum = np.abs(np.fft.rfft(w[:, 0]))
    freq = np.fft.rfftfreq(len(t), 0.01)
    assert spectrum[freq > 2.1].max() < 0.02 * spectrum.max()
    again = Term("random", "joint", [10.0, 1.0], bandwidth=2.0, components=8, seed=4)
    other = Term("random", "joint", [10.0, 1.0], bandwidth=2.0, components=8, seed=5)
    assert np.array_equal(again(3.3), term(3.3)) and not np.array_equal(other(3.3), term(3.3))


def test_config_round_trips_through_json():
    items = [
        {"kind": "random", "target": "joint", "value": [5.0] * 6, "seed": 3, "bandwidth": 1.5},
        {"kind": "push", "target": "tip", "value": [0, 0, 0, 10.0, 0, 0], "start": 2, "duration": 1},
    ]
    d = from_config(items, 6)
    back = from_config(json.loads(json.dumps(d.config())), 6)
    for t in (0.0, 2.1, 2.9, 7.0):
        assert np.array_equal(back.joint_torque(t), d.joint_torque(t))
        assert np.array_equal(back.tip_force(t), d.tip_force(t))


@pytest.mark.parametrize(
    "bad,match",
    [
        ({"kind": "kick", "target": "tip", "value": [0] * 6}, "kind"),
        ({"kind": "step", "target": "tip", "value": [1, 2]}, "6-vector"),
        ({"kind": "step", "target": "joint", "value": [1, 2]}, "one per joint"),
        ({"kind": "step", "target": "joint", "value": [1], "stat": 1}, "unknown key"),
        ({"kind": "push", "target": "joint", "value": [1]}, "finite duration"),
        ({"kind": "step", "target": "joint"}, "value"),
    ],
)
def test_bad_disturbance_is_named(bad, match):
    with pytest.raises(so.SoarobotError, match=match):
        from_config([bad], 6)


def hold(plant, tau, periods):
    plant.reset(Q0, np.zeros(6), track_acceleration=True)
    for _ in range(periods):
        plant.step(tau)
    return plant.q.copy()


@pytest.mark.parametrize("kind", ["mujoco", "soa"])
def test_constant_tip_force_at_rest_is_held_by_gravity_plus_jacobian_transpose(kind):
    chain = so.load_irb6620()
    F = np.array([20.0, -10.0, 15.0, 300.0, -200.0, -600.0])
    dist = Disturbance([Term("step", "tip", F.tolist()), Term("step", "joint", [5.0, -4, 3, 2, -1, 0.5])], 6)
    make = (
        (lambda **kw: MujocoPlant(chain, so.irb6620_mjcf_path(), **kw))
        if kind == "mujoco"
        else (lambda **kw: SoaPlant(chain, **kw))
    )
    tau = so.gravity_torques(chain, Q0) + so.tip_force_torques(chain, Q0, F) + dist.joint_torque(0.0)
    held = hold(make(disturbance=dist), tau, 200)
    assert np.abs(held - Q0).max() < 1e-9
    # the same torque without the disturbance moves the robot: the plant applies it
    free = hold(make(), tau, 200)
    assert np.abs(free - Q0).max() > 1e-3


def test_mujoco_and_soa_plants_agree_under_the_same_disturbance():
    chain = so.load_irb6620()
    items = [
        {"kind": "random", "target": "joint", "value": [200.0, 300, 150, 10, 10, 2], "seed": 7},
        {
            "kind": "push",
            "target": "tip",
            "value": [2, -3, 1, 100.0, -80.0, 200.0],
            "start": 0.05,
            "duration": 0.2,
            "rise": 0.05,
        },
    ]
    M0 = so.mass_matrix(chain, Q0)
    out = []
    for plant in (
        MujocoPlant(chain, so.irb6620_mjcf_path(), disturbance=from_config(items, 6)),
        SoaPlant(chain, disturbance=from_config(items, 6)),
    ):
        plant.reset(Q0, np.zeros(6))
        path = []
        for _ in range(400):  # a PD about Q0 on gravity compensation keeps the disturbed robot in its ranges
            plant.step(so.gravity_torques(chain, plant.q) + M0 @ (100.0 * (Q0 - plant.q) - 20.0 * plant.qd))
            path.append(plant.q - Q0)
        out.append(np.array(path))
    mj, soa = out
    assert np.abs(soa).max() > 1e-3  # the disturbance moved the robot
    assert np.abs(mj - soa).max() < 1e-10, np.abs(mj - soa).max()  # measured 2.7e-15 rad


def test_scenario_carries_the_disturbance_into_the_run_config():
    items = [{"kind": "step", "target": "joint", "value": [50.0] * 6, "start": 0.1}]
    res = so.run_scenario("ctc", "joint-sine", 1.0, 0.3, disturbance=items, plant="soa")
    assert res.config["plant"]["disturbance"] == [{**items[0], "start": 0.1}]
    assert res.config["loop"] == "compiled"  # tests/test_loop_realistic.py: the same record as the Python loop's
    calm = so.run_scenario("ctc", "joint-sine", 1.0, 0.3, plant="soa")
    assert np.abs(res.q - calm.q).max() > 1e-4


def test_disturbance_applies_on_the_industrial_plant_too():
    items = [
        {"kind": "step", "target": "joint", "value": [300.0, 450, 70, 1.5, 0.25, 0.01], "start": 0.05},
        {"kind": "step", "target": "tip", "value": [0, 0, 0, 20.0, 0, 0], "start": 0.05},
    ]
    hit = so.run_scenario("ctc", "joint-sine", 1.0, 0.3, plant_preset="industrial", disturbance=items)
    calm = so.run_scenario("ctc", "joint-sine", 1.0, 0.3, plant_preset="industrial")
    assert hit.config["plant"]["disturbance"] == [{**items[0]}, {**items[1]}]
    assert "realism" in hit.config["plant"]
    early = hit.time < 0.05
    assert np.array_equal(hit.q[early], calm.q[early])  # nothing before the step starts
    assert np.abs(hit.q - calm.q).max() > 1e-4


def test_many_times_at_once_give_the_bits_of_one_time_at_a_time():
    """The compiled loop evaluates a stretch's disturbance at once (joint_torque_at, tip_force_at); the Python
    loop one physics step at a time: the same bits, signed zeros included, through each kind of term."""
    items = [
        {
            "kind": "random",
            "target": "joint",
            "value": [300.0, 450.0, 70.0, 1.5, 0.25, 0.01],
            "bandwidth": 20.0,
            "seed": 1,
            "start": 0.1,
            "duration": 1.0,
        },
        {
            "kind": "push",
            "target": "tip",
            "value": [0.0, 1.0, 0.0, 50.0, 0.0, -80.0],
            "start": 0.05,
            "duration": 0.2,
            "rise": 0.05,
        },
        {"kind": "pulse", "target": "joint", "value": [-3.0], "start": 0.2, "duration": 0.3},
        {"kind": "step", "target": "tip", "value": [1, 2, 3, -4, 5, 6], "start": 0.5},
    ]
    d = from_config(items, 6)
    t = np.cumsum(np.full(6000, 2.5e-4)) - 0.1
    many, one = d.joint_torque_at(t), np.array([d.joint_torque(x) for x in t])
    assert np.array_equal(many, one) and np.array_equal(np.signbit(many), np.signbit(one))
    many, one = d.tip_force_at(t), np.array([d.tip_force(x) for x in t])
    assert np.array_equal(many, one) and np.array_equal(np.signbit(many), np.signbit(one))
    assert np.abs(d.joint_torque_at(t)).max() > 100 and np.abs(d.tip_force_at(t)).max() == 80.0
