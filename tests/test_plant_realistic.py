"""The realistic plant (soarobot.plant.realistic, actuation, elastic): delay and hold, the torque lag, the elastic joint's
natural frequency, Stribeck friction, the presets, and closed-loop tracking on the IRB 6620."""

import math

import mujoco
import numpy as np
import pytest

from soarobot.plant.actuation import actuation_reset, actuation_state, lag_coefficients, torque_over_step
from soarobot.plant.elastic import realistic_model, stribeck_excess, stribeck_friction
from soarobot.foundation.errors import SoarobotError
from soarobot.plant.realistic import plant_parts
from soarobot.simulation.scenario import plant_from_preset
from soarobot.model.robots import load_robot
from soarobot.simulation.scenario import Scenario, run_scenario

ONE_LINK = """<mujoco><option gravity="0 0 0" timestep="{h}" integrator="RK4"/>
<worldbody><body name="base"><body name="link" pos="0 0 0">
  <joint name="j" type="hinge" axis="0 0 1" damping="{fv}" frictionloss="{fc}"/>
  <inertial pos="0 0 0" mass="1" diaginertia="{jl} {jl} {jl}"/>
</body></body></worldbody>
<actuator><motor name="j" joint="j" gear="1"/></actuator></mujoco>"""


@pytest.fixture(scope="module")
def irb():
    return load_robot("irb6620")


def _one_link(tmp_path, h=1e-5, jl=2.0, fv=0.0, fc=0.0):
    path = tmp_path / "one.xml"
    path.write_text(ONE_LINK.format(h=h, jl=jl, fv=fv, fc=fc))
    return str(path)


def test_elastic_joint_oscillates_at_the_two_mass_frequency(tmp_path):
    k, jr, jl = 4.0e4, 0.5, 2.0
    m, _ = realistic_model(_one_link(tmp_path, jl=jl), ["j"], stiffness=[k], damping=[0.0], rotor_inertia=[jr])
    m.opt.timestep = 1e-5
    d = mujoco.MjData(m)
    rotor = m.joint("j_rotor")
    assert m.nv == 2 and m.actuator_trnid[0, 0] == rotor.id  # the motor drives the rotor
    d.qpos[rotor.qposadr[0]] = 1e-3
    defl = []
    for _ in range(20000):  # 0.2 s
        mujoco.mj_step(m, d)
        defl.append(d.qpos[rotor.qposadr[0]] - d.qpos[m.joint("j").qposadr[0]])
    defl = np.array(defl)
    up = np.flatnonzero((defl[:-1] < 0) & (defl[1:] >= 0))
    measured = 2 * math.pi / (np.diff(up).mean() * 1e-5)
    assert measured == pytest.approx(math.sqrt(k * (1 / jr + 1 / jl)), rel=2e-3)  # 316.2 rad/s


def test_stribeck_formula_at_given_speeds():
    fc, fs, vs, fv = 10.0, 15.0, 0.01, 2.0
    v = np.array([-0.02, -0.01, 0.0, 0.005, 0.01, 1.0])
    expect = [
        -(10 + 5 * math.exp(-4) + 0.04),
        -(10 + 5 * math.exp(-1) + 0.02),
        0.0,
        10 + 5 * math.exp(-0.25) + 0.01,
        10 + 5 * math.exp(-1) + 0.02,
        10 + 5 * math.exp(-1e4) + 2.0,
    ]
    assert stribeck_friction(v, fc, fs, vs, fv) == pytest.approx(expect, rel=1e-12)


@pytest.mark.parametrize("torque", [10.6, 14.0])
def test_mujoco_friction_plus_stribeck_excess_gives_the_curve_at_steady_speed(tmp_path, torque):
    fc, fs, vs, fv = 10.0, 15.0, 0.01, 20.0
    m, _ = realistic_model(_one_link(tmp_path, h=1e-4, jl=0.05), ["j"], viscous=[fv], coulomb=[fc])
    m.opt.timestep = 2.5e-4
    d = mujoco.MjData(m)
    d.qvel[0] = 1.0  # start sliding fast and let friction slow it to its steady speed
    for _ in range(20000):
        d.ctrl[0] = torque
        d.qfrc_applied[0] = stribeck_excess(d.qvel[:1], fc, fs, vs)[0]
        mujoco.mj_step(m, d)
    v = d.qvel[0]
    assert v > 0.0
    # the steady speed is where the torque equals the Stribeck curve
    assert stribeck_friction(v, fc, fs, vs, fv) == pytest.approx(torque, rel=1e-6)
    d = mujoco.MjData(m)  # and below the Coulomb level the joint stays at rest
    for _ in range(4000):
        d.ctrl[0] = 0.9 * fc
        d.qfrc_applied[0] = stribeck_excess(d.qvel[:1], fc, fs, vs)[0]
        mujoco.mj_step(m, d)
    assert abs(d.qvel[0]) < 1e-4


def test_lag_step_response_has_its_time_constant():
    bw, h = 100.0, 1e-5
    tc = 1 / (2 * math.pi * bw)
    a = actuation_state(1, 0, h, bw, 0.0, 0.0, 0.0, np.inf)
    actuation_reset(a, np.zeros(1))
    out = [a.lag[0]]
    for _ in range(int(5 * tc / h)):
        torque_over_step(a, np.ones(1), np.zeros(1), None)
        out.append(a.lag[0])
    t63 = np.interp(1 - math.exp(-1), out, h * np.arange(len(out)))
    assert t63 == pytest.approx(tc, rel=1e-4)  # 1.59 ms
    decay, gain = lag_coefficients(bw, h)
    assert gain == pytest.approx(tc / h * (1 - decay))


def test_delay_and_hold_shift_the_applied_torque_by_the_stated_periods(irb):
    for delay in (1, 3):
        p = plant_from_preset("ideal", irb, {"delay": delay}, plant="soa")
        p.reset(np.zeros(6), np.zeros(6), track_acceleration=False)
        hold = p.holding_torque()  # the drives held the arm at rest before the run
        commands = np.random.default_rng(delay).uniform(-50, 50, (8, 6)) + hold
        applied = []
        for tau in commands:
            p.step(tau)
            applied.append(p.applied.copy())
        applied = np.array(applied)
        assert np.array_equal(applied[delay:], commands[:-delay])
        assert np.allclose(applied[:delay], hold, rtol=0, atol=1e-9)


def test_parts_named_and_checked_in_one_line():
    assert plant_parts("ideal").is_ideal and not plant_parts("industrial").is_ideal
    assert plant_parts("industrial", {"delay": "2", "elastic": "off"}).delay == 2
    assert plant_parts("industrial", {"velocity_filter": "none"}).velocity_filter is None
    for bad in ({"delay": -1}, {"bogus": 1}, {"torque_noise": 2}, {"static_ratio": 0.5}, {"delay": "1.5"}):
        with pytest.raises(SoarobotError):
            plant_parts("industrial", bad)
    with pytest.raises(SoarobotError, match="unknown plant preset"):
        plant_parts("lab")
    with pytest.raises(SoarobotError, match="mujoco"):
        Scenario(plant="soa", plant_preset="industrial")


def test_elastic_plant_reads_links_by_dof_address(irb):
    p = plant_from_preset("industrial", irb)
    assert p.elastic and p.m.nv == 12
    q0 = np.array([0.1, 0.2, -0.3, 0.4, 0.5, 0.6])
    p.reset(q0, np.zeros(6), track_acceleration=False)
    assert np.array_equal(p.q, p.d.qpos[p._qadr]) and np.allclose(p.q, q0)
    # the rotors start wound up by the holding torque over the stiffness
    k = np.array(plant_parts("industrial").stiffness)
    assert np.allclose(p.motor_q - q0, p.realism.actuation.lag / k, rtol=1e-9)


def _tracking(**kw):
    r = run_scenario(Scenario("ctc", "joint-sine", 1.0, 1.0, **kw))
    return r, np.sqrt((r.error**2).mean(axis=0))


def test_ideal_preset_is_the_plant_of_before_in_the_compiled_loop():
    a, _ = _tracking()
    b, _ = _tracking(plant_preset="ideal")
    assert b.config["loop"] == "compiled" and "realism" not in b.config["plant"]
    assert np.array_equal(a.q, b.q) and np.array_equal(a.tau_applied, b.tau_applied)


def test_industrial_plant_under_computed_torque_still_tracks():
    r, rms = _tracking(plant_preset="industrial")
    assert r.config["loop"] == "compiled"  # tests/test_loop_realistic.py: the same record as the Python loop's
    assert r.config["plant"]["realism"]["qdd_from"] == "filtered differences"
    # measured: 0.08 0.24 0.05 0.72 0.82 1.64 deg rms (friction the law does not know dominates)
    assert np.degrees(rms).max() < 2.5
    assert np.degrees(rms).max() > 0.1  # and it is not the ideal plant (0.0006-0.013 deg)


def test_very_stiff_elastic_joints_track_like_rigid_ones():
    common = {"friction": False, "torque_noise": 0, "torque_ripple": 0, "physics_dt": 1e-4}
    _, rigid = _tracking(plant_preset="industrial", plant_set={**common, "elastic": False})
    stiff = [10 * k for k in plant_parts("industrial").stiffness]
    _, elastic = _tracking(plant_preset="industrial", plant_set={**common, "stiffness": stiff})
    assert np.degrees(np.abs(elastic - rigid)).max() < 0.01


def test_craig_gets_the_filtered_acceleration_on_the_industrial_plant():
    r = run_scenario(Scenario("act", "joint-sine", 2.0, 2.0, plant_preset="industrial"))
    realism = r.config["plant"]["realism"]
    assert realism["qdd_from"] == "filtered differences" and r.config["plant"]["acceleration"] == "filtered"
    assert realism["qdd_group_delay"] == pytest.approx(3.96e-3, rel=1e-2)
    # measured over 10 s: rms error of the second half 1.00 deg (ctc 1.01 deg), the run stays bounded
    assert r.diverged is None and np.degrees(np.abs(r.error).max()) < 10


def test_payload_plant_takes_the_realistic_parts(irb, tmp_path):
    from soarobot.plant import PayloadPlant

    p = PayloadPlant(
        irb, tmp_path / "m", payload="rated", realism=plant_parts("industrial"), preset="industrial", physics_dt=2.5e-4
    )
    assert p.elastic and p.realism is not None and p.true_payload is not None
    q0 = np.array([0.0, 0.3, -0.3, 0.0, 0.5, 0.0])
    p.reset(q0, np.zeros(6), track_acceleration=False)
    hold = p.holding_torque()
    assert np.allclose(hold, p.realism.actuation.lag)  # the wound-up springs need the same torque
    for _ in range(200):
        p.step(hold)
    # held at rest with the payload for 0.2 s: only the torque noise and ripple move it
    assert np.abs(p.q - q0).max() < 2e-4


def test_study_scenarios_choose_the_plant_parts(tmp_path):
    from soarobot.study.runner import _job_spec, job_scenario
    from soarobot.study.scenarios import load_config

    path = tmp_path / "s.toml"
    path.write_text("""[run]
controllers = ["ctc"]
plant_preset = "industrial"
plant_set = {delay = 2}

[[scenario]]
name = "a"
trajectory = "joint-sine"
duration = 1.0

[[scenario]]
name = "b"
trajectory = "joint-sine"
duration = 1.0
plant_preset = "ideal"
plant_set = {}
""")
    config = load_config(path, group=None)
    a, b = (job_scenario(_job_spec(config, s, "ctc")) for s in config.scenarios)
    assert (a.plant_preset, a.plant_set) == ("industrial", {"delay": 2})
    assert (b.plant_preset, b.plant_set) == ("ideal", {})
    path.write_text(path.read_text().replace("delay = 2", "delay = -1"))
    with pytest.raises(SoarobotError, match=r"\[run\]: plant part delay"):
        load_config(path, group=None)


def test_simulate_command_takes_the_preset_and_parts(tmp_path, capsys):
    import json

    from soarobot.cli import EXIT_BAD_INPUT, main

    out = tmp_path / "run"
    assert (
        main(
            [
                "simulate",
                "--plant-preset",
                "industrial",
                "--plant-set",
                "delay=2",
                "--plant-set",
                "elastic=off",
                "--plant-set",
                "physics_dt=none",
                "--duration",
                "0.2",
                "--no-figures",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    plant = json.loads((out / "config.json").read_text())["plant"]
    assert plant["realism"]["parts"]["delay"] == 2 and plant["realism"]["parts"]["elastic"] is False
    assert plant["physics_dt"] == 1e-3  # physics_dt=none: the run's own step
    assert (
        main(
            [
                "simulate",
                "--plant-preset",
                "industrial",
                "--loop",
                "compiled",
                "--duration",
                "0.05",
                "--no-figures",
                "--out",
                str(tmp_path / "compiled"),
            ]
        )
        == 0
    )  # the realistic plant's compiled loop
    assert json.loads((tmp_path / "compiled" / "config.json").read_text())["loop"] == "compiled"
    for bad in (["--plant-set", "bogus=1"], ["--plant-set", "delay"]):
        assert (
            main(
                [
                    "simulate",
                    "--plant-preset",
                    "industrial",
                    *bad,
                    "--duration",
                    "0.1",
                    "--no-figures",
                    "--out",
                    str(tmp_path / "bad"),
                    "--force",
                ]
            )
            == EXIT_BAD_INPUT
        )
        assert len([x for x in capsys.readouterr().err.splitlines() if "error" in x]) == 1


def test_an_elastic_model_given_as_it_is_reports_the_rotor_torque(irb):
    from soarobot.control import make_controller
    from soarobot.simulation.loop import unavailable
    from soarobot.plant import MujocoPlant
    from soarobot.model.robots import irb6620_mjcf_path

    model, _ = realistic_model(
        irb6620_mjcf_path(), irb.joint_names, stiffness=[1e6] * 6, damping=[1e3] * 6, rotor_inertia=[10.0] * 6
    )
    p = MujocoPlant(irb, model=model)
    assert p.realism is None and p.elastic
    assert "elastic joints" in unavailable(make_controller("ctc", irb, dt=1e-3), p)
    p.reset(np.zeros(6), np.zeros(6), track_acceleration=False)
    tau = np.array([10.0, -20.0, 30.0, -4.0, 5.0, -6.0])
    p.step(tau)
    assert np.allclose(p.applied, tau)  # the motors' torque at the rotor dofs, not the links' (zero)
