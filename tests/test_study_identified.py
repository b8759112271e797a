"""The study's own identification (soarobot.study.identified, issue 28 item 3): made once before the runs, kept
on resume only when made with the same settings, and its files handed to the scenarios and controllers that
name it; a controller's model file is taken as it is on a realistic plant (its armature not doubled)."""

import json
import os
import warnings

import numpy as np
import pytest

from soarobot import SoarobotError, SoarobotWarning
from soarobot.model.robots import load_robot
from soarobot.plant.realistic import plant_parts, with_known_motors
from soarobot.identification.output import parameter_toml
from soarobot.simulation.scenario import controller_model
from soarobot.study import load_config, run_study

STUDY = """
[run]
quick_duration = 0.3

[controller.ctc-identified]
law = "ctc"
model = "identified"
friction_feedforward = "full"

[[scenario]]
name = "identified"
trajectory = "joint-sine"
plant_preset = "industrial"
plant_set = {friction = false}
plant_model = "identified"
controllers = ["ctc", "ctc-identified"]
"""


def test_the_identification_is_made_once_and_redone_when_its_settings_change(tmp_path):
    (tmp_path / "study.toml").write_text(STUDY)
    config = load_config(tmp_path / "study.toml", quick=True, group=None)
    out = tmp_path / "out"
    run_study(config, out, jobs=1, figures=False, quiet=True)
    folder = out / "identified"
    model, plant = folder / "model.toml", folder / "plant_robot.toml"
    done = json.loads((folder / "done.json").read_text())
    assert done["settings"] == {"robot": "irb6620", "tip_link": None, "preset": "industrial", "quick": True, "seed": 0}
    for c, expect in (("ctc", None), ("ctc-identified", str(model))):
        scenario = json.loads((out / "identified" / c / "config.json").read_text())["scenario"]
        assert scenario["plant_model"] == str(plant) and scenario["model"] == expect
    # the plant runs identify's true robot (seed 0), not the nominal one
    truth, nominal = load_robot(str(plant)), load_robot("irb6620")
    assert not np.allclose(truth.masses, nominal.masses) and np.all(truth.damping > 0)
    stamp = model.stat().st_mtime_ns
    os.remove(out / "identified" / "ctc" / "done.json")  # as if interrupted
    run_study(config, out, jobs=1, figures=False, quiet=True, resume=True)
    assert model.stat().st_mtime_ns == stamp  # the same settings: the identification is kept
    marked = {**done, "settings": {**done["settings"], "quick": False}}
    (folder / "done.json").write_text(json.dumps(marked))  # as if made by a full (not quick) study
    run_study(config, out, jobs=1, figures=False, quiet=True, resume=True)
    assert model.stat().st_mtime_ns != stamp  # made again, for these settings


def test_study_refuses_bad_identified_settings(tmp_path):
    cases = [
        (STUDY.replace('friction_feedforward = "full"', 'friction_feedforward = "most"'), "friction_feedforward must"),
        (STUDY.replace('plant_model = "identified"', "plant_model = 3"), "plant_model must be a file name"),
        (STUDY.replace('model = "identified"', "model = 3"), "model must be a file name"),
        (STUDY + 'payload = "rated"\n', "takes no plant_model"),
    ]
    for i, (text, match) in enumerate(cases):
        (tmp_path / f"bad{i}.toml").write_text(text)
        with pytest.raises(SoarobotError, match=match):
            load_config(tmp_path / f"bad{i}.toml", group=None)
    other = STUDY.split("[[scenario]]")[1].replace('name = "identified"', 'name = "other"')
    two = STUDY + "[[scenario]]" + other.replace('plant_preset = "industrial"', 'plant_preset = "ideal"')
    (tmp_path / "two.toml").write_text(two)
    with pytest.raises(SoarobotError, match="different plant presets"):
        run_study(load_config(tmp_path / "two.toml", quick=True, group=None), tmp_path / "o2", jobs=1, quiet=True)


def test_a_model_file_is_taken_as_it_is_on_a_realistic_plant(tmp_path):
    """The robot's own model gets the motors' reflected inertia; a model file keeps its armature (an identified
    model's holds the rotors already), and one with none is warned about."""
    robot, parts = load_robot("irb6620"), plant_parts("industrial", {})
    own = controller_model(robot, 1.0, None, None, parts)
    motors = with_known_motors(robot, parts).armature
    assert np.all(motors > 0) and np.array_equal(own.armature, motors)
    identified = robot.replace(armature=0.9 * motors)
    (tmp_path / "id.toml").write_text(parameter_toml(identified))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = controller_model(robot, 1.0, str(tmp_path / "id.toml"), None, parts)
    np.testing.assert_allclose(model.armature, 0.9 * motors, rtol=1e-12)  # not 1.9 ×
    (tmp_path / "cad.toml").write_text(parameter_toml(robot))
    with pytest.warns(SoarobotWarning, match=r"cad.toml has no armature, but the plant's motors have inertia"):
        controller_model(robot, 1.0, str(tmp_path / "cad.toml"), None, parts)
