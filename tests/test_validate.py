"""Three-way validation SOA = Pinocchio = MuJoCo: the shipped IRB 6620, MJCFs exported from
example-robot-data arms, with armature and damping on, and a rotated URDF inertial."""

import json

import mujoco
import numpy as np
import pytest
from helpers import ERD_ARMS, erd_path

import soarobot as so
import soarobot.model.spatial  # noqa: F401 (for so.model.spatial)
from soarobot.cli import main
from soarobot.recursions.export import write_mjcf
from soarobot.recursions.validate import ENGINES, QUANTITIES, TOLERANCE, validate

ARMS = [a for a in ERD_ARMS if a[0] in ("ur5", "panda", "kinova", "z1")]


def check(report):
    assert set(report.errors) == set(QUANTITIES)
    for q, per in report.errors.items():
        assert set(per) == ({"mujoco"} if q == "compiled inertia" else set(ENGINES)), q
    assert report.passed, report.table()
    assert report.worst <= TOLERANCE


def test_shipped_irb6620_files():
    report = validate(
        so.load_irb6620(), urdf_path=so.irb6620_urdf_path(), mjcf_path=so.irb6620_mjcf_path(), samples=4, seed=1
    )
    check(report)


@pytest.mark.parametrize("name, rel, tip", ARMS, ids=[a[0] for a in ARMS])
def test_mjcf_exported_from_erd_arm(name, rel, tip, tmp_path):
    """Pinocchio reads the arm's own URDF; MuJoCo reads the MJCF we write from the chain."""
    chain = so.SerialChain.from_urdf(erd_path(rel), tip_link=tip)
    check(validate(chain, urdf_path=erd_path(rel), samples=3, seed=2))


@pytest.mark.parametrize("robot", ["irb6620", "ur5", "panda"])
def test_with_armature_damping_and_friction(robot, tmp_path):
    if robot == "irb6620":
        chain, urdf = so.load_irb6620(), None
    else:
        _, rel, tip = next(a for a in ERD_ARMS if a[0] == robot)
        urdf = erd_path(rel)
        chain = so.SerialChain.from_urdf(urdf, tip_link=tip)
    rng = np.random.default_rng(5)
    n = chain.dof
    chain = chain.replace(
        armature=rng.uniform(0.1, 2.0, n), damping=rng.uniform(0.5, 5.0, n), friction=rng.uniform(0.1, 1.0, n)
    )
    mjcf, _ = write_mjcf(chain, tmp_path / "robot.xml")
    m = mujoco.MjModel.from_xml_path(mjcf)
    assert np.array_equal(m.dof_armature, chain.armature) and np.array_equal(m.dof_damping, chain.damping)
    assert np.array_equal(m.dof_frictionloss, chain.friction)
    report = validate(chain, urdf_path=urdf, mjcf_path=mjcf, samples=3, seed=3)
    check(report)
    # Armature and damping really enter: without them on the chain side the engines disagree.
    plain = chain.replace(armature=np.zeros(n), damping=np.zeros(n))
    bad = validate(plain, urdf_path=urdf, mjcf_path=mjcf, samples=2, seed=3)
    assert bad.errors["mass matrix"]["mujoco"] > 1e-3 and bad.errors["inverse dynamics"]["mujoco"] > 1e-3


ROTATED_URDF = """<?xml version="1.0"?>
<robot name="rotated">
  <link name="base"/>
  <link name="arm">
    <inertial>
      <origin xyz="0.1 0.2 0.3" rpy="0.3 -0.4 1.5707963267948966"/>
      <mass value="2.0"/>
      <inertia ixx="1.0" ixy="0" ixz="0" iyy="2.0" iyz="0" izz="2.5"/>
    </inertial>
  </link>
  <link name="hand">
    <inertial>
      <origin xyz="0.05 0 0.1" rpy="0 1.5707963267948966 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.01" ixy="0.001" ixz="0" iyy="0.02" iyz="0" izz="0.025"/>
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="50" velocity="2"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="arm"/><child link="hand"/>
    <origin xyz="0.4 0 0" rpy="0.5 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="20" velocity="2"/>
  </joint>
</robot>
"""


def test_rotated_inertial_survives_urdf_to_mjcf(tmp_path):
    """A URDF inertial with origin rpy ≠ 0 (the case MuJoCo's own importer once got wrong): MuJoCo's
    compiled inertia of our MJCF is the rotated tensor, and the dynamics match Pinocchio on the URDF."""
    urdf = tmp_path / "rotated.urdf"
    urdf.write_text(ROTATED_URDF)
    chain = so.SerialChain.from_urdf(urdf)
    Rz = so.model.spatial.rpy_to_matrix([0.3, -0.4, np.pi / 2])
    expected = Rz @ np.diag([1.0, 2.0, 2.5]) @ Rz.T
    assert np.allclose(chain.inertias[0], expected, atol=1e-15)
    assert np.abs(expected - np.diag([1.0, 2.0, 2.5])).max() > 0.5  # the rotation matters (the #3559 case)
    mjcf, _ = write_mjcf(chain, tmp_path / "rotated.xml")
    m = mujoco.MjModel.from_xml_path(mjcf)
    b = m.body("arm").id
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, m.body_iquat[b])
    R = R.reshape(3, 3)
    assert np.allclose(R @ np.diag(m.body_inertia[b]) @ R.T, expected, atol=1e-13)
    check(validate(chain, urdf_path=urdf, mjcf_path=mjcf, samples=3))


def test_a_wrong_mjcf_fails(tmp_path):
    chain = so.load_irb6620()
    mjcf, _ = write_mjcf(chain.scaled([1, 1, 1, 1, 1, 1.001]), tmp_path / "heavy.xml")
    report = validate(chain, urdf_path=so.irb6620_urdf_path(), mjcf_path=mjcf, samples=2)
    assert not report.passed
    assert report.errors["compiled inertia"]["mujoco"] == pytest.approx(1e-3, rel=1e-6)
    assert report.errors["link poses"]["mujoco"] < 1e-12  # kinematics untouched
    assert "FAIL" in report.table()


def test_cli_table_and_json(capsys):
    assert main(["validate", "--samples", "2", "--seed", "4"]) == 0
    out = capsys.readouterr().out
    assert "mass matrix" in out and "PASS" in out
    assert main(["validate", "--robot", erd_path(ARMS[0][1]), "--samples", "2", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["passed"] and report["samples"] == 2 and report["worst"] <= 1e-8
    assert set(report["errors"]) == set(QUANTITIES)


def test_cli_bad_input(capsys, tmp_path):
    assert main(["validate", "--robot", str(tmp_path / "missing.urdf")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["validate", "--samples", "0"]) == 2


def test_validate_parses_a_users_urdf_with_pinocchio_once(capsys, monkeypatch, tmp_path):
    """`soarobot validate --robot arm.urdf`: a file Pinocchio reads is parsed by it once and compared as it is;
    a file it refuses (a revolute joint without <limit>) gives way to the chain written as URDF, with a note,
    and the report says why."""
    import pinocchio as pin

    calls = []
    build = pin.buildModelFromUrdf
    monkeypatch.setattr(pin, "buildModelFromUrdf", lambda path, *a: calls.append(str(path)) or build(path, *a))
    path = erd_path(ARMS[0][1])
    assert main(["validate", "--robot", path, "--samples", "1"]) == 0
    assert calls == [path] and "note: Pinocchio does not read" not in capsys.readouterr().out
    text = open(path).read()
    unlimited = text.replace("<limit", "<nolimit", 1)
    assert unlimited != text
    bad = tmp_path / "arm.urdf"
    bad.write_text(unlimited)
    calls.clear()
    report = validate(so.SerialChain.from_urdf(bad), urdf_path=bad, samples=1, urdf_fallback=True)
    assert report.passed and report.urdf != str(bad) and report.urdf_fallback
    assert calls == [str(bad), report.urdf]  # the refused file once, then the chain written as URDF
