"""Closing the loop (issue 29 item 1): `identify` writes the robot it measured and says so; `simulate
--plant-model` runs it as the plant; the identified model with its friction fed forward beats the CAD model
there, by the margin `identify --compare` reports, and the documented pair of commands gives the same numbers;
the friction feed-forward is a pure feed-forward. And the honest figures of item 2 in the report."""

from __future__ import annotations

import json

import numpy as np
import pytest

import soarobot as so
from soarobot.cli import main
from soarobot.control import ComputedTorque
from soarobot.foundation.errors import SoarobotError
from soarobot.control.feedforward import FrictionFeedForward, controller_with_friction
from soarobot.identification.run import true_robot
from soarobot.recursions.regressors import parameter_vector
from soarobot.simulation.scenario import run_scenario


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    out = tmp_path_factory.mktemp("ident") / "id"
    assert main(["--quiet", "identify", "--compare", "--out", str(out)]) == 0  # as in docs/identification.md
    return out


def test_identify_writes_the_robot_it_measured_and_says_so(identified):
    cad = so.load_irb6620()
    measured = so.chain_from_parameters(identified / "measured_robot.toml")
    truth = true_robot(cad, 0)
    assert np.allclose(
        parameter_vector(measured, friction=True), parameter_vector(truth, friction=True), rtol=1e-12, atol=1e-15
    )
    assert not np.allclose(measured.masses, cad.masses, rtol=0.01)  # not the nominal robot
    assert (identified / "measured_robot.urdf").is_file()
    summary = (identified / "summary.txt").read_text()
    assert 'not the nominal irb6620 but a made-up "true" robot' in summary
    assert "--plant-model measured_robot.toml" in summary


def test_the_identified_model_beats_cad_on_the_measured_robot(identified):
    """With its friction fed forward, under both laws; the margin reported is the CAD RMS over the model's
    (measured at seed 0 with the full search: 7.3 under computed torque, 4.6 under Slotine–Li)."""
    comparison = json.loads((identified / "comparison.json").read_text())
    for c in ("ctc", "slotine-li"):
        rows = comparison["controllers"][c]
        assert rows["identified + friction"]["margin_over_CAD"] > 3.0, (c, rows)
        assert rows["identified + friction"]["rms"] < rows["CAD"]["rms"] / 3
        assert min(rows["identified + friction"]["joint_margin_over_CAD"]) > 3.0, (c, rows)
        assert rows["measured robot"]["rms"] < rows["identified + friction"]["rms"]  # the floor
    # without its friction the identified model changes little: friction, not the links, limits the tracking
    # (computed torque: joints 1-3 better than CAD, the pooled RMS within 1 %; Slotine-Li 7 % worse than CAD)
    ctc = comparison["controllers"]["ctc"]
    assert all(a < b for a, b in zip(ctc["identified"]["joint_rms"][:3], ctc["CAD"]["joint_rms"][:3])), ctc
    assert abs(ctc["identified"]["margin_over_CAD"] - 1) < 0.01
    summary = (identified / "summary.txt").read_text()
    margin = comparison["controllers"]["ctc"]["identified + friction"]["margin_over_CAD"]
    assert "ctc        identified + friction  " in summary and f"(×{margin:.3g})" in summary


def test_the_documented_pair_of_commands_gives_the_reported_numbers(identified, tmp_path):
    comparison = json.loads((identified / "comparison.json").read_text())
    for name, extra in (
        ("CAD", []),
        ("identified + friction", ["--model", str(identified / "model.toml"), "--friction-feedforward", "full"]),
    ):
        out = tmp_path / name.replace(" ", "")
        assert (
            main(
                [
                    "--quiet",
                    "simulate",
                    "--plant-model",
                    str(identified / "measured_robot.toml"),
                    *extra,
                    "--no-figures",
                    "--out",
                    str(out),
                ]
            )
            == 0
        )
        rms = json.loads((out / "metrics.json").read_text())["rms"]
        assert rms == pytest.approx(comparison["controllers"]["ctc"][name]["rms"], rel=1e-9), name
        config = json.loads((out / "config.json").read_text())
        assert config["scenario"]["plant_model"] == str(identified / "measured_robot.toml")
        assert np.allclose(
            np.load(out / "results.npz")["true_masses"],
            so.chain_from_parameters(identified / "measured_robot.toml").masses,
            rtol=1e-12,
        )


def test_the_honest_figures_are_in_the_report(identified):
    report = json.loads((identified / "validation.json").read_text())
    assert set(report["fits"]) >= {"CAD", "identified", "identified + friction"}
    errors = report["base_parameter_error"]
    beta_true = np.array(report["true_base"])
    for row, b in zip(errors["parameters"], beta_true):
        for model in ("CAD", "identified + friction"):
            r = row[model]["relative_error"]
            if b != 0:  # the plain relative error, whatever the size of β
                assert r == pytest.approx(abs(row[model]["estimate"] - b) / abs(b), rel=1e-9)
    # the CAD model has no friction: every friction parameter 100 % off; the identified one less
    s = errors["summary"]
    assert s["CAD"]["friction"]["relative_error"]["median"] == pytest.approx(1.0)
    assert s["identified + friction"]["friction"]["relative_error"]["median"] < 0.5
    assert (
        s["identified + friction"]["inertial"]["relative_error"]["median"]
        < s["CAD"]["inertial"]["relative_error"]["median"]
    )
    assert "negligible" in (identified / "base_parameter_errors.txt").read_text()


def test_a_plant_model_must_have_the_robots_joints(tmp_path):
    from helpers import erd_path

    ur5 = erd_path("ur_description/urdf/ur5_robot.urdf")
    with pytest.raises(SoarobotError, match="a plant model must describe the same joints"):
        run_scenario("ctc", "joint-sine", 1.0, 0.1, plant_model=ur5)
    with pytest.raises(SoarobotError, match="plant_model .* and mjcf .* both name the plant"):
        so.Scenario(plant_model=ur5, mjcf=ur5)
    with pytest.raises(SoarobotError, match="friction_feedforward must be one of"):
        so.Scenario(friction_feedforward="coulomb")


def test_friction_feedforward_is_the_law_plus_the_desired_velocitys_friction():
    arm = so.load_irb6620().replace(damping=np.full(6, 3.0), friction=np.full(6, 5.0))
    rng = np.random.default_rng(1)
    q, qd, qd_des, qdd_des = (rng.normal(size=6) * 0.3 for _ in range(4))
    q_des = q + 0.01
    law = ComputedTorque(arm.replace(damping=np.zeros(6)))
    ff = controller_with_friction("ctc", arm, "full")
    assert isinstance(ff, FrictionFeedForward)
    want = law.torque(q, qd, None, q_des, qd_des, qdd_des) + 3.0 * qd_des + 5.0 * np.tanh(qd_des / 0.01)
    assert np.allclose(ff.torque(q, qd, None, q_des, qd_des, qdd_des), want, rtol=1e-12, atol=1e-9)
    # the measured velocity does not enter the friction terms: only the law's feedback changes with it
    d = ff.torque(q, qd + 0.01, None, q_des, qd_des, qdd_des) - want
    moved = law.torque(q, qd + 0.01, None, q_des, qd_des, qdd_des).copy()
    assert np.allclose(d, moved - law.torque(q, qd, None, q_des, qd_des, qdd_des), atol=1e-9) and np.abs(d).max() > 0
    viscous = controller_with_friction("ctc", arm, "viscous")  # the built-in law's own damping ⊙ q̇
    none = controller_with_friction("ctc", arm, "none")
    assert np.allclose(
        viscous.torque(q, qd, None, q_des, qd_des, qdd_des).copy() - none.torque(q, qd, None, q_des, qd_des, qdd_des),
        3.0 * qd,
        atol=1e-9,
    )
    big = controller_with_friction("ctc", arm.replace(friction=np.full(6, 1e6)), "full")
    tau = big.torque(q, qd, None, q_des, qd_des, qdd_des)
    assert np.all(np.abs(tau) <= arm.effort_limits + 1e-9) and big.saturated.all()


@pytest.fixture(scope="module")
def measured_file(tmp_path_factory):
    from soarobot.identification.output import parameter_toml

    path = tmp_path_factory.mktemp("measured") / "measured_robot.toml"
    path.write_text(parameter_toml(true_robot(so.load_irb6620(), 0)))
    return path


def test_a_study_runs_a_plant_model_and_friction_feedforward(tmp_path, measured_file):
    from soarobot.study import DEFAULT_CONFIG, load_config, run_study

    text = DEFAULT_CONFIG.read_text().replace(
        "[run]\n", f'[run]\nplant_model = "{measured_file}"\nfriction_feedforward = "full"\n', 1
    )
    text = text.replace(
        "[provenance]\n",
        '[provenance]\n"run.plant_model" = "chosen: the measured robot"\n'
        '"run.friction_feedforward" = "chosen: identified friction fed forward"\n',
        1,
    )
    path = tmp_path / "study.toml"
    path.write_text(text)
    config = load_config(path, quick=True, only=["sine-x2"])
    config = type(config)(
        **{
            **config.__dict__,
            "scenarios": tuple(type(s)(**{**s.__dict__, "controllers": ("ctc",)}) for s in config.scenarios),
        }
    )
    run_study(config, tmp_path / "out", jobs=1, figures=False, quiet=True)
    (run,) = (tmp_path / "out" / "sine-x2").iterdir()
    scenario = json.loads((run / "config.json").read_text())["scenario"]
    assert scenario["plant_model"] == str(measured_file) and scenario["friction_feedforward"] == "full"
    assert np.allclose(np.load(run / "results.npz")["true_masses"], true_robot(so.load_irb6620(), 0).masses)
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('friction_feedforward = "full"', 'friction_feedforward = "coulomb"'))
    with pytest.raises(SoarobotError, match="friction_feedforward must be one of"):
        run_study(load_config(bad, quick=True, only=["sine-x2"]), tmp_path / "b", jobs=1, figures=False, quiet=True)
    assert not (tmp_path / "b").exists()


def test_a_sweep_runs_a_plant_model_and_friction_feedforward(tmp_path, measured_file):
    from soarobot.sweep import load_sweep
    from soarobot.sweep.execute import run_one, scenario_kwargs

    path = tmp_path / "sweep.toml"
    path.write_text(
        f'[sweep]\ncontrollers = ["ctc"]\nplant_model = "{measured_file.name}"\n'
        'friction_feedforward = "full"\n[fixed]\nduration = 0.3\n'
    )
    (tmp_path / measured_file.name).write_text(measured_file.read_text())
    sweep = load_sweep(str(path))
    kw = scenario_kwargs(sweep, "ctc", sweep.draw(0))
    assert kw["plant_model"] == str(tmp_path / measured_file.name) and kw["friction_feedforward"] == "full"
    row = run_one(sweep, sweep.runs()[0])
    assert row["status"] == "ok", row
    direct = run_scenario(**kw)
    assert row["metrics"]["rms_second_half"] == direct.metrics["rms_second_half"]
    assert direct.metrics["rms"] != run_scenario(**{**kw, "plant_model": None}).metrics["rms"]
    assert direct.config["scenario"]["plant_model"] == kw["plant_model"]
    assert "plant_model" in sweep.describe()
    plain = tmp_path / "plain.toml"
    plain.write_text('[sweep]\ncontrollers = ["ctc"]\n[fixed]\nduration = 0.3\n')
    assert "plant_model" not in load_sweep(str(plain)).describe()  # old sweeps keep their fingerprint


def test_a_record_like_a_robots_from_the_realistic_sensing_chain():
    """On the industrial plant (its Stribeck friction off): q is what the sensing chain measured (on the encoder's
    grid), τ the drives' currents; a torque-constant error scales each joint's τ by its seeded factor and changes
    nothing else (the motion is the same run)."""
    from soarobot.identification import pipeline as pl
    from soarobot.identification.excitation import FourierExcitation
    from soarobot.plant.realistic import plant_parts
    from soarobot.plant.sensing import quantisation_step

    cad = so.load_irb6620()
    truth = true_robot(cad, 0)
    rng = np.random.default_rng(3)
    traj = FourierExcitation(
        np.array([0.0, 0.3, -0.3, 0.0, 0.6, 0.0]), 0.02 * rng.normal(size=(6, 5)), 0.02 * rng.normal(size=(6, 5)), 1.0
    )
    kw = dict(seed=0, preset="industrial", plant_set={"friction": False})
    exact = pl.record_on_plant(truth, cad, traj, 1, **kw)
    off = pl.record_on_plant(truth, cad, traj, 1, torque_constant_error=0.1, **kw)
    assert np.array_equal(exact.q, off.q)
    big = np.abs(exact.tau) > 0.1  # N·m: where the ratio is well defined (joint 6 stays below 0.4 N·m)
    ratio = np.where(big, off.tau / np.where(big, exact.tau, 1.0), np.nan)
    factors = np.nanmedian(ratio, axis=0)
    assert big.any(axis=0).all() and np.allclose(ratio[big], np.broadcast_to(factors, ratio.shape)[big], rtol=1e-12)
    assert np.all(np.abs(factors - 1) <= 0.1) and np.abs(factors - 1).max() > 0.01
    parts = plant_parts("industrial", {"friction": False})
    step = quantisation_step(parts.encoder_counts, np.asarray(parts.gear_ratio))
    assert np.allclose(exact.q / step, np.round(exact.q / step), atol=1e-6)  # on the encoder's grid
    ideal = pl.record_on_plant(truth, cad, traj, 1, seed=0)
    assert not np.allclose(ideal.tau, exact.tau, rtol=1e-3)  # the currents are not the ideal plant's torques


@pytest.mark.parametrize(
    "argv, said",
    [
        (["--torque-constant-error", "0.1"], "--plant-preset must be one of"),
        (["--plant-preset", "industrial", "--torque-constant-error", "2"], "--torque-constant-error must be a number"),
        (["--plant-preset", "industrial", "--payload"], "take no --from-csv, --from-run or --payload"),
        (["--compare", "--payload"], "--compare tracks on the robot a plant run measured"),
    ],
)
def test_identify_refuses_measurement_options_that_do_not_apply(tmp_path, capsys, argv, said):
    assert main(["identify", *argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert said in err and err.count("\n") == 1 and not (tmp_path / "o").exists()
