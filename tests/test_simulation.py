"""Closed-loop outcomes on the MuJoCo IRB 6620 (issue 4 §5), the run record and the `simulate` command.

The scenario is the issue's: sinusoid about q0 = (0, .3, −.3, 0, .6, 0) rad, amplitudes (.5, .4, .4, .8, .6, 1)
rad, 0.25 Hz, 1 ms control, RK4 at 1 ms; the controller's model is the robot with masses ×K. Every run is
made once per session (module fixtures) and shared between the assertions.
"""

import json

import numpy as np
import pytest

import soarobot as so
from soarobot.cli import main
from soarobot.simulation.simulator import SimulationResult
from soarobot.simulation.scenario import run_scenario

FACTORS = (1.5, 2.0, 0.5)
TUNED_GAMMA = 5e4  # Craig's law, 60 s: see test_craig_with_tuned_gain


def rms2(r):
    return r.metrics["rms_second_half"]


@pytest.fixture(scope="module")
def runs():
    """The 10 s runs, keyed (controller, mass factor[, variant])."""
    out = {}
    for K in (1.0, *FACTORS, 5.0):
        out["ctc", K] = run_scenario("ctc", "joint-sine", K, 10.0)
    out["ctc", 1.0, "0.5ms"] = run_scenario("ctc", "joint-sine", 1.0, 10.0, control_dt=5e-4, physics_dt=5e-4)
    out["ctc", 1.0, "4ms"] = run_scenario("ctc", "joint-sine", 1.0, 10.0, control_dt=4e-3, physics_dt=1e-3)
    for K in FACTORS:
        out["act", K] = run_scenario("act", "joint-sine", K, 10.0)
        out["slotine-li", K] = run_scenario("slotine-li", "joint-sine", K, 10.0)
    out["pdg", 1.0] = run_scenario("pdg", "joint-sine", 1.0, 10.0)
    return out


@pytest.fixture(scope="module")
def long_runs():
    """60 s computed torque and tuned Craig under ×2 and ×0.5; 80 s Slotine–Li under ×2."""
    out = {}
    for K in (2.0, 0.5):
        out["ctc", K] = run_scenario("ctc", "joint-sine", K, 60.0)
        out["act", K] = run_scenario("act", "joint-sine", K, 60.0, controller_params={"gamma": TUNED_GAMMA})
    out["slotine-li", 2.0] = run_scenario("slotine-li", "joint-sine", 2.0, 80.0)
    return out


def test_computed_torque_exact_model_floor_is_the_zero_order_hold(runs):
    e1 = rms2(runs["ctc", 1.0])
    assert e1 < 2e-4  # measured 8.58e-5 rad
    assert 0.4 < rms2(runs["ctc", 1.0, "0.5ms"]) / e1 < 0.6  # measured 0.501: linear in the control period
    assert 3.0 < rms2(runs["ctc", 1.0, "4ms"]) / e1 < 5.0  # measured 3.96 at ABB's 4 ms guidance rate


def error_dynamics(Kp, Kv, h, e0, slope):
    """The documented error dynamics ë + K_v ė + K_p e = 0 sampled as the controller runs them: over each period
    [t_k, t_k + h) the error's acceleration is the feedback −(K_p e_k + K_v ė_k), held, plus ``slope[k]``·(t − t_k);
    from e = e0, ė = 0. Returns e at the N = len(slope) sample times, (N, n)."""
    e, ed, out = np.array(e0, dtype=float), np.zeros(len(e0)), np.empty(slope.shape)
    for k, d in enumerate(slope):
        out[k] = e
        a = -(Kp * e + Kv * ed)
        e, ed = e + h * ed + h**2 / 2 * a + h**3 / 6 * d, ed + h * a + h**2 / 2 * d
    return out


def test_computed_torque_floor_is_the_error_dynamics_driven_by_the_hold(runs, irb):
    """With the exact model the only error is the zero-order hold's: the torque held over a period lags the one
    the continuous law would apply by (t − t_k) τ̇, so the error's acceleration gains (t − t_k) 𝓜⁻¹τ̇ on top
    of the feedback. Driven by that (τ̇ from the recorded torques), the documented error dynamics with K_p = 100,
    K_v = 20 reproduce the measured error to 1 % of its largest value (measured 0.07 %; K_v = 15 or 25 in
    the controller would leave 9 % and 8 %)."""
    r = runs["ctc", 1.0]
    h = r.config["plant"]["control_dt"]
    slope = np.linalg.solve(so.mass_matrix_batch(irb, r.q), np.gradient(r.tau, h, axis=0)[..., None])[..., 0]
    expected = error_dynamics(100.0, 20.0, h, np.zeros(6), slope)
    half = r.time >= r.config["duration"] / 2
    assert np.abs(r.error[half] - expected[half]).max() < 0.01 * np.abs(r.error[half]).max()


def test_computed_torque_error_obeys_the_documented_gains(irb, sine):
    """With the exact model the error obeys ë + K_v ė + K_p e = 0 at the documented K_p = 100, K_v = 20
    (ComputedTorque, eq. 4.21): started 0.05 rad off the sinusoid, the measured error minus that of the same
    run started on it (the zero-order-hold floor) is the critically damped decay to 0.5 % of the offset.
    K_v = 19 or 21 would leave 2.3 %, K_v = 10 33 %."""
    from soarobot.control import make_controller
    from soarobot.plant import MujocoPlant
    from soarobot.simulation.simulator import simulate

    e0 = 0.05 * np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
    plant = MujocoPlant(irb, so.irb6620_mjcf_path())
    off = simulate(make_controller("ctc", irb), sine, plant, 1.0, q0=sine.evaluate(0.0)[0] + e0)
    on = simulate(make_controller("ctc", irb), sine, plant, 1.0)
    expected = error_dynamics(100.0, 20.0, plant.control_dt, -e0, np.zeros((len(off.time), 6)))
    assert np.abs(off.error - on.error - expected).max() < 0.005 * 0.05  # measured 0.19 %
    assert np.abs(expected[-1]).max() < 0.001 * 0.05  # and the offset has decayed within the run


def test_computed_torque_with_wrong_masses(runs):
    e1 = rms2(runs["ctc", 1.0])
    assert rms2(runs["ctc", 2.0]) >= 100 * e1  # measured 2.00e-2 rad, 233×
    for K in FACTORS:
        assert rms2(runs["ctc", K]) > 50 * e1


def test_craig_with_the_thesis_gain_beats_computed_torque_but_slowly(runs):
    ratios = {K: rms2(runs["act", K]) / rms2(runs["ctc", K]) for K in FACTORS}
    # measured 0.777, 0.818, 0.593: better, but M̂⁻¹ in eq. 5.25 makes the heavy links adapt slowly
    assert all(r < 1.0 for r in ratios.values()), ratios
    assert all(r > 0.3 for r in ratios.values()), ratios


def test_craig_with_tuned_gain(long_runs):
    for K in (2.0, 0.5):
        ratio = rms2(long_runs["act", K]) / rms2(long_runs["ctc", K])
        assert ratio <= 0.2, (K, ratio)  # measured 0.076 (×2) and 0.013 (×0.5) with Γ = 5e4


def test_thesis_regressor_cannot_separate_the_links():
    """Eq. 5.27's W = τ̂ φ̂^# only rescales all estimates by one factor: fine for the thesis's uniform ×K
    mismatch, wrong for a mismatch that differs per link, where the SOA regressor (eq. 5.1) still works."""
    factors = [2.0, 1.0, 0.5, 1.5, 1.0, 0.7]
    base = rms2(run_scenario("ctc", "joint-sine", factors, 20.0))
    ratio = {
        reg: rms2(
            run_scenario("act", "joint-sine", factors, 20.0, controller_params={"gamma": TUNED_GAMMA, "regressor": reg})
        )
        / base
        for reg in ("soa", "thesis")
    }
    assert ratio["soa"] < 0.05, ratio  # measured 0.012
    assert ratio["thesis"] > 1.0, ratio  # measured 1.39: worse than not adapting at all


def test_slotine_li_beats_computed_torque(runs):
    for K in FACTORS:
        ratio = rms2(runs["slotine-li", K]) / rms2(runs["ctc", K])
        assert ratio <= 0.25, (K, ratio)  # measured 0.078, 0.155, 0.131


def test_slotine_li_learns_the_excited_masses(long_runs):
    r = long_runs["slotine-li", 2.0]
    rel = np.array(r.metrics["mass_error_relative"])
    assert np.abs(rel[2:]).max() < 0.10, rel  # links 3–6: measured −5.0, +0.6, −5.0, +7.8 %
    # links 1–2 are barely excited by this trajectory: link 1 keeps almost all of its ×2 error
    assert rel[0] > 0.5, rel
    assert np.allclose(r.phi_hat[0], r.initial_masses) and np.allclose(r.initial_masses, 2.0 * r.true_masses)


def test_torque_limits_and_saturation_flags(runs, long_runs):
    for key, r in {**runs, **long_runs}.items():
        lim = np.array(r.config["controller"]["effort_limits"])
        assert (np.abs(r.tau) <= lim).all(), key
        assert np.array_equal(r.tau_applied, r.tau), key  # the actuators apply what was commanded
        assert r.metrics["saturated_fraction"] == float(r.saturated.any(axis=1).mean())
    assert runs["ctc", 1.0].metrics["saturated_fraction"] == 0.0
    heavy = runs["ctc", 5.0]
    assert heavy.metrics["saturated_fraction"] > 0.0  # masses ×5 saturate joint 3
    sat = heavy.saturated.any(axis=1)
    assert (np.abs(heavy.tau_demand[sat]) > np.array(heavy.config["controller"]["effort_limits"])).any(axis=1).all()


def test_pd_gravity_baseline_is_worse_than_computed_torque(runs):
    assert rms2(runs["pdg", 1.0]) > 100 * rms2(runs["ctc", 1.0])  # measured 2.83e-2 rad


def test_metrics_are_consistent_with_the_record(runs):
    r = runs["act", 2.0]
    m = r.metrics
    e = r.q_des - r.q
    duration, dt = r.config["duration"], r.config["plant"]["control_dt"]
    half = r.time >= duration / 2
    assert 0 < half.sum() < len(r.time) and np.isclose(r.time[half][0], duration / 2)
    assert m["samples"] == len(r.time) == round(duration / dt) and np.isclose(m["rms"], np.sqrt(np.mean(e**2)))
    # the second-half RMS every outcome test relies on: over t ≥ duration/2 only, all joints pooled
    assert np.isclose(m["rms_second_half"], np.sqrt(np.mean(e[half] ** 2)), rtol=1e-12)
    assert np.allclose(m["joint_rms_second_half"], np.sqrt(np.mean(e[half] ** 2, axis=0)), rtol=1e-12)
    assert not np.isclose(m["rms_second_half"], m["rms"], rtol=1e-3)  # the two halves differ on this run
    assert np.allclose(m["joint_max_second_half"], np.abs(e[half]).max(axis=0))
    dp = np.linalg.norm(r.tip_des[:, :3, 3] - r.tip[:, :3, 3], axis=1)
    assert np.isclose(m["tip_position_max_mm"], 1e3 * dp.max())
    assert np.allclose(m["mass_error_relative"], (r.phi_hat[-1] - r.true_masses) / r.true_masses)
    assert np.allclose(r.tip[0], so.tip_pose(so.load_irb6620(), r.q[0]))
    from soarobot.model.spatial import log3

    angles = [np.linalg.norm(log3(Rd @ R.T)) for Rd, R in zip(r.tip_des[:, :3, :3], r.tip[:, :3, :3])]
    assert np.isclose(m["tip_orientation_max_rad"], max(angles), rtol=1e-9) and max(angles) > 1e-3


def test_ellipse_tip_tracking():
    exact = run_scenario("ctc", "ellipse", 1.0, 2.0)
    wrong = run_scenario("ctc", "ellipse", 2.0, 2.0)
    assert exact.metrics["tip_position_max_mm"] < 0.1  # measured 0.017 mm
    assert wrong.metrics["tip_position_rms_mm"] > 10.0
    assert exact.config["trajectory"]["type"] == "ellipse"


def test_save_load_and_overwrite(runs, tmp_path):
    r = runs["slotine-li", 2.0]
    out = tmp_path / "run"
    r.save(out)
    back = SimulationResult.load(out)
    assert np.array_equal(back.q, r.q) and np.array_equal(back.phi_hat, r.phi_hat)
    assert json.loads((out / "metrics.json").read_text())["rms_second_half"] == rms2(r)
    cfg = json.loads((out / "config.json").read_text())
    assert (
        cfg["controller"]["type"] == "slotine-li" and cfg["mass_factor"] == 2.0 and cfg["plant"]["integrator"] == "rk4"
    )
    with pytest.raises(so.SoarobotError, match="already holds a run"):
        r.save(out)
    (out / "metrics.json").write_text("{}")  # spoilt, so that only a real rewrite restores it
    r.save(out, force=True)
    assert json.loads((out / "metrics.json").read_text())["rms_second_half"] == rms2(r)
    assert np.array_equal(SimulationResult.load(out).tau, r.tau)


def test_simulate_command(tmp_path, capsys):
    out = tmp_path / "cli"
    argv = ["simulate", "--controller", "act", "--mass-factor", "2", "--duration", "0.5", "--out", str(out)]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "final mass errors" in captured.out and "%" in captured.err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["samples"] == round(0.5 / 1e-3)  # --duration over the default control period
    assert main(argv) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert main(["--quiet", *argv, "--force", "--plant", "soa"]) == 0
    assert capsys.readouterr().err == ""
    from soarobot.foundation.warmup import announce

    announce("a loop compiles")  # what a first compile of a loop prints: silent after a quiet run, loud before it
    assert capsys.readouterr().err == ""
    assert json.loads((out / "config.json").read_text())["plant"]["type"] == "soa"
    assert main(["simulate", "--controller", "ctc", "--lam", "5", "--out", str(tmp_path / "x")]) == 2
    assert "do not apply" in capsys.readouterr().err


def test_run_label_names_a_robot_file_and_per_link_factors():
    """The title of a run's figure and video: a robot file by its name, one mass factor or one per link."""
    from soarobot.foundation.plots import run_label

    assert (
        run_label(
            {
                "robot": "/some/where/panda.urdf",
                "controller_name": "act",
                "trajectory_name": "ellipse",
                "mass_factor": [1.3, 0.7, 1.0],
            }
        )
        == "panda.urdf, act, ellipse, model masses x(1.3, 0.7, 1)"
    )
    assert (
        run_label({"robot": "irb6620", "controller_name": "ctc", "mass_factor": 1.5})
        == "irb6620, ctc, model masses x1.5"
    )


def test_a_trajectory_sampled_before_is_reused_and_each_result_owns_its_arrays(irb, sine):
    """simulate keeps a run's desired samples and tip poses by everything they depend on: the next run of the same
    trajectory gets the same numbers as a fresh sample, in arrays of its own; another robot, duration or check, a
    subclass, or a trajectory the robot refuses is not served from them."""
    from soarobot.simulation import simulator as sim
    from soarobot.control import make_controller
    from soarobot.plant import SoaPlant
    from soarobot.control.trajectories import JointSine

    sim._DESIRED.clear()
    a = sim.simulate(make_controller("ctc", irb), sine, SoaPlant(irb), 0.5)
    assert len(sim._DESIRED) == 1
    a.q_des[:], a.qdd_des[:], a.tip_des[:] = 0.0, 0.0, 0.0  # the first result's arrays are its own
    again = JointSine(sine.offset, sine.amplitude, sine.frequency, sine.phase)
    b = sim.simulate(make_controller("pdg", irb), again, SoaPlant(irb), 0.5)
    assert len(sim._DESIRED) == 1
    q, qd, qdd = sine.sample(b.time)
    assert np.array_equal(b.q_des, q) and np.array_equal(b.qd_des, qd) and np.array_equal(b.qdd_des, qdd)
    assert np.array_equal(b.tip_des, sim._tip_poses(irb, q)) and b.q_des.flags.writeable

    class Slower(JointSine):
        pass

    heavier = irb.scaled(2.0)
    sim.simulate(make_controller("ctc", heavier), sine, SoaPlant(heavier), 0.5)
    sim.simulate(make_controller("ctc", irb), sine, SoaPlant(irb), 0.6)
    sim.simulate(make_controller("ctc", irb), sine, SoaPlant(irb), 0.5, check=False)
    sim.simulate(make_controller("ctc", irb), Slower(sine.offset, sine.amplitude, sine.frequency), SoaPlant(irb), 0.5)
    assert len(sim._DESIRED) == 4  # the subclass has no sample_key
    too_far = JointSine(sine.offset, sine.amplitude * 8.0, sine.frequency)
    for _ in range(2):
        with pytest.raises(so.SoarobotError, match="joint-sine trajectory exceeds the maximum speed"):
            sim.simulate(make_controller("ctc", irb), too_far, SoaPlant(irb), 0.5)
    assert len(sim._DESIRED) == 4
