"""Parameter files (TOML) and the --robot resolver: degrees only under unit keys, clear errors."""

import numpy as np
import pytest

import soarobot as so
from soarobot import SoarobotError
from soarobot.export import urdf_string


@pytest.fixture
def text():
    return so.irb6620_parameter_path().read_text()


def load(tmp_path, text):
    p = tmp_path / "robot.toml"
    p.write_text(text)
    return so.chain_from_parameters(p)


def test_degrees_and_radians_keys_agree(tmp_path, text):
    rad = text.replace("range_deg = [-65.0, 140.0]", f"range = [{float(np.deg2rad(-65.0))!r}, {float(np.deg2rad(140.0))!r}]")
    rad = rad.replace("rpy_deg = [0.0, 90.0, 0.0]", f"rpy = [0.0, {np.pi / 2!r}, 0.0]")
    a, b = so.load_irb6620(), load(tmp_path, rad)
    assert np.array_equal(a.lower, b.lower) and np.array_equal(a.upper, b.upper) and np.array_equal(a.tip, b.tip)


@pytest.mark.parametrize("edit, message", [
    (("range_deg = [-65.0, 140.0]", "range_deg = [-65.0, 140.0]\nrange = [-1.0, 2.0]"), "not both"),
    (("max_speed_deg_s = 90.0\neffort = 15230.0", "max_speed_deg_s = 90.0\ntorque = 15230.0"), "unknown key"),
    (('parent = "link_2"\nchild = "link_3"', 'parent = "link_1"\nchild = "link_3"'), "previous joint's child"),
    (("[link.link_4]\nmass = 103.00918365351384", "[link.link_4]\nmass = -1.0"), "link_4"),
    (("[link.link_5]", "[link.link_5x]"), "[link.link_5]"),
    (("axis = [1.0, 0.0, 0.0]", "axis = [1.0, 0.0]"), "list of 3 numbers"),
    (('name = "irb6620"', "name = 6620"), "'name' must be a str"),
    (("[robot]", "[robot"), "not valid TOML"),
])
def test_bad_parameter_files_name_the_problem(tmp_path, text, edit, message):
    assert edit[0] in text
    with pytest.raises(SoarobotError) as e:
        load(tmp_path, text.replace(edit[0], edit[1], 1))
    assert message in str(e.value)


def test_load_robot_specs(tmp_path):
    assert so.load_robot("irb6620").tip_name == "tool0"
    c = so.load_robot("irb6620", tip_link="link_6")
    assert c.tip_name == "link_6" and np.array_equal(c.tip, np.eye(4))
    urdf = tmp_path / "irb.urdf"
    urdf.write_text(urdf_string(so.load_irb6620()))
    u = so.load_robot(str(urdf), tip_link="tool0")
    assert np.allclose(so.tip_pose(u, np.full(6, 0.3)), so.tip_pose(so.load_irb6620(), np.full(6, 0.3)), atol=1e-15)
    assert so.load_robot(so.irb6620_parameter_path()).masses.sum() == pytest.approx(617.5, abs=0.05)
    with pytest.raises(SoarobotError, match="expected one of"):
        so.load_robot("irb6640")
    with pytest.raises(SoarobotError, match="no such file"):
        so.load_robot(str(tmp_path / "nope.urdf"))
    with pytest.raises(SoarobotError, match="one tip"):
        so.load_robot(so.irb6620_parameter_path(), tip_link="link_3")
