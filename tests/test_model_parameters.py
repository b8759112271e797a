"""Parameter files (TOML) and the --robot resolver: degrees only under unit keys, clear errors."""

import numpy as np
import pytest

import soarobot as so
from soarobot import SoarobotError
from soarobot.recursions.export import urdf_string


@pytest.fixture
def text():
    return so.irb6620_parameter_path().read_text()


def load(tmp_path, text):
    p = tmp_path / "robot.toml"
    p.write_text(text)
    return so.chain_from_parameters(p)


def test_degrees_and_radians_keys_agree(tmp_path, text):
    rad = text.replace(
        "range_deg = [-65.0, 140.0]", f"range = [{float(np.deg2rad(-65.0))!r}, {float(np.deg2rad(140.0))!r}]"
    )
    rad = rad.replace("rpy_deg = [0.0, 90.0, 0.0]", f"rpy = [0.0, {np.pi / 2!r}, 0.0]")
    a, b = so.load_irb6620(), load(tmp_path, rad)
    assert np.array_equal(a.lower, b.lower) and np.array_equal(a.upper, b.upper) and np.array_equal(a.tip, b.tip)


@pytest.mark.parametrize(
    "edit, message",
    [
        (("range_deg = [-65.0, 140.0]", "range_deg = [-65.0, 140.0]\nrange = [-1.0, 2.0]"), "not both"),
        (("max_speed_deg_s = 90.0\neffort = 15230.0", "max_speed_deg_s = 90.0\ntorque = 15230.0"), "unknown key"),
        (('parent = "link_2"\nchild = "link_3"', 'parent = "link_1"\nchild = "link_3"'), "previous joint's child"),
        (("[link.link_4]\nmass = 103.00918365351384", "[link.link_4]\nmass = -1.0"), "link_4"),
        (("[link.link_5]", "[link.link_5x]"), "[link.link_5]"),
        (("axis = [1.0, 0.0, 0.0]", "axis = [1.0, 0.0]"), "list of 3 numbers"),
        (('name = "irb6620"', "name = 6620"), "'name' must be a str"),
        (("[robot]", "[robot"), "not valid TOML"),
    ],
)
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


def test_a_file_read_again_is_parsed_again_when_its_bytes_change(tmp_path, text):
    """The parsed chain is kept per file and handed out again only while the file's bytes are unchanged: an
    edit of the same length with the old modification time restored is still seen, and a file that became
    bad or went missing is refused again."""
    import os

    p = tmp_path / "robot.toml"
    old = "[link.link_4]\nmass = 103.00918365351384"
    assert old in text
    p.write_text(text)
    a = so.chain_from_parameters(p)
    stat = os.stat(p)
    p.write_text(text.replace(old, old.replace("103.0", "104.0")))
    os.utime(p, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    assert os.stat(p).st_size == stat.st_size and os.stat(p).st_mtime_ns == stat.st_mtime_ns
    b = so.chain_from_parameters(p)
    assert a.masses[3] == 103.00918365351384 and b.masses[3] == 104.00918365351384
    p.write_text(text.replace(old, "[link.link_4]\nmass = -1.0"))
    with pytest.raises(SoarobotError, match="link 'link_4': mass must be ≥ 0"):
        so.chain_from_parameters(p)
    p.unlink()
    with pytest.raises(SoarobotError, match=f"parameter file {p}: cannot be read"):
        so.chain_from_parameters(p)


def test_a_chain_read_again_is_the_callers_own(tmp_path, text):
    """Each load of an unchanged file is a chain object of its own: the same (read-only) fields, a cache of its
    own, so one caller's kernel tables and scratch arrays are never another's."""
    from soarobot.recursions.kinematics import compiled_model

    p = tmp_path / "robot.toml"
    p.write_text(text)
    a = so.chain_from_parameters(p)
    a.check_nonsingular()
    table = compiled_model(a)
    b = so.chain_from_parameters(p)
    assert b is not a and b._cache is not a._cache and set(b._cache) == {"singular", "link_table"}
    assert compiled_model(b) is not table and np.array_equal(compiled_model(b), table)
    assert (
        so.inverse_dynamics(b, np.full(6, 0.2), np.full(6, 0.1), np.zeros(6)).tolist()
        == so.inverse_dynamics(a, np.full(6, 0.2), np.full(6, 0.1), np.zeros(6)).tolist()
    )
    compiled_model(b)[0, 0] = np.nan  # written by a careless caller: no other load sees it
    assert np.array_equal(compiled_model(so.chain_from_parameters(p)), table)
    assert not b.masses.flags.writeable and b.source == a.source == str(p.resolve())
