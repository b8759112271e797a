"""A controller's model from a file (`soarobot simulate --model FILE`, `[run] model`, Scenario.model): the file's
chain replaces the robot as the controller's model, so a URDF of the robot with its masses ×1.5 gives the same
run as `--mass-factor 1.5`, and a model of other joints is refused naming both."""

import json

import numpy as np
import pytest

import soarobot as so
from soarobot.cli import main
from soarobot.recursions.export import urdf_string
from soarobot.simulation.scenario import run_scenario


def test_a_model_file_is_the_controllers_model(tmp_path):
    truth = so.load_irb6620()
    path = tmp_path / "model.urdf"
    path.write_text(urdf_string(truth.scaled(1.5)))
    from_factor = run_scenario("act", "joint-sine", 1.5, 0.5)
    from_file = run_scenario("act", "joint-sine", 1.0, 0.5, model=str(path))
    assert np.allclose(from_file.q, from_factor.q, rtol=0, atol=1e-12)
    assert np.allclose(from_file.tau, from_factor.tau, rtol=1e-12, atol=1e-9)
    assert from_file.config["scenario"]["model"] == str(path)


def test_the_command_line_takes_a_model_file_and_refuses_other_joints(tmp_path):
    truth = so.load_irb6620()
    good, bad = tmp_path / "good.urdf", tmp_path / "bad.urdf"
    good.write_text(urdf_string(truth.scaled(2.0)))
    bad.write_text(urdf_string(truth.replace(joint_names=tuple(f"j{k}" for k in range(truth.dof)))))
    out = tmp_path / "run"
    assert (
        main(
            [
                "--quiet",
                "simulate",
                "--controller",
                "ctc",
                "--duration",
                "0.2",
                "--model",
                str(good),
                "--out",
                str(out),
                "--no-figures",
            ]
        )
        == 0
    )
    config = json.loads((out / "config.json").read_text())
    assert config["scenario"]["model"] == str(good)
    with pytest.raises(so.SoarobotError, match="a controller's model must describe the same joints"):
        run_scenario("ctc", "joint-sine", 1.0, 0.2, model=str(bad))
    assert main(["--quiet", "simulate", "--duration", "0.2", "--model", str(bad), "--out", str(tmp_path / "x")]) == 2
