"""The shipped IRB 6620 model: the parameter file matches its sources, and the robot is physically sane."""

import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import soarobot as so
from soarobot.model.bodies import check_link_inertia

ROOT = Path(__file__).resolve().parents[1]
TABLE_6_2 = {  # thesis Table 6.2 = ABB datasheet: range (deg), max speed (deg/s), torque (N·m)
    "joint_1": ((-170, 170), 100, 4400),
    "joint_2": ((-65, 140), 90, 15230),
    "joint_3": ((-180, 70), 90, 2770),
    "joint_4": ((-300, 300), 150, 736),
    "joint_5": ((-130, 130), 120, 736),
    "joint_6": ((-300, 300), 190, 383),
}


@pytest.fixture(scope="module")
def robot():
    return so.load_irb6620()


def test_names_and_table_6_2(robot):
    assert robot.joint_names == tuple(f"joint_{k}" for k in range(1, 7))
    assert robot.link_names == ("base_link",) + tuple(f"link_{k}" for k in range(1, 7))
    assert robot.tip_name == "tool0"
    for k, name in enumerate(robot.joint_names):
        (lo, hi), speed, torque = TABLE_6_2[name]
        assert np.rad2deg([robot.lower[k], robot.upper[k]]) == pytest.approx([lo, hi], abs=1e-12)
        assert np.rad2deg(robot.velocity_limits[k]) == pytest.approx(speed, abs=1e-12)
        assert robot.effort_limits[k] == torque


def test_zero_pose_axes_and_frames(robot):
    """Axis points of irb6620.md §3 and the ABB tool0 (z out of the flange along +x, x down)."""
    kin = so.forward_kinematics(robot, np.zeros(6))
    points = [(0, 0, 0), (0.32, 0, 0.68), (0.32, 0, 1.655), (0.32, 0, 1.855), (1.207, 0, 1.855), (1.407, 0, 1.855)]
    axes = [(0, 0, 1), (0, 1, 0), (0, 1, 0), (1, 0, 0), (0, 1, 0), (1, 0, 0)]
    for k in range(6):
        assert np.allclose(kin.p[k], points[k], atol=1e-12)
        assert np.allclose(kin.h[k], axes[k], atol=1e-12)
        assert np.allclose(kin.R[k], np.eye(3), atol=1e-12)
    T = so.tip_pose(robot, np.zeros(6))
    assert np.allclose(T[:3, 3], (1.407, 0, 1.855), atol=1e-12)
    assert np.allclose(T[:3, 2], (1, 0, 0), atol=1e-12) and np.allclose(T[:3, 0], (0, 0, -1), atol=1e-12)
    # Catalogue reach 2.2 m: axis 1 to axis 2, axis 2 to axis 3, axis 3 to the wrist centre, stretched out.
    p = kin.p
    reach = p[1][0] + np.linalg.norm(p[2] - p[1]) + np.linalg.norm(p[4] - p[2])
    assert reach == pytest.approx(2.2, abs=0.005)


def test_mass_properties_match_the_derivation_script(robot):
    """The parameter file's links are exactly what scripts/irb6620_mass_properties.py derives from S2."""
    out = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "irb6620_mass_properties.py")],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    derived = tomllib.loads("\n".join(l for l in out.splitlines() if not l.startswith("#")))["link"]
    doc = tomllib.loads(so.irb6620_parameter_path().read_text())
    for name, d in derived.items():
        entry = doc["link"][name]
        assert entry["mass"] == d["mass"] and entry["com"] == d["com"] and entry["inertia"] == d["inertia"], name
    assert sum(d["mass"] for d in derived.values()) == pytest.approx(900.0, rel=1e-12)
    assert doc["robot"]["mass_scale"] * 2464.6618 == pytest.approx(900.0, rel=1e-12)


def test_every_number_has_a_source():
    doc = tomllib.loads(so.irb6620_parameter_path().read_text())
    tags = ("catalogue", "geometry", "CAD-derived", "thesis", "estimate")
    for j in doc["joint"]:
        for key in set(j) - {"name", "parent", "child", "type", "source"}:
            assert j["source"][key].startswith(tags), (j["name"], key)
        assert "unverified" in j["source"]["effort"]
    for key in set(doc["tool"]) - {"name", "parent", "source"}:
        assert doc["tool"]["source"][key].startswith(tags)
    for name, lk in doc["link"].items():
        assert lk["source"].startswith("CAD-derived"), name


def test_moving_mass(robot):
    assert robot.masses.sum() == pytest.approx(617.5, abs=0.05)


@pytest.mark.parametrize("k", [1.0, 0.5, 1.5, 2.0])
def test_links_physically_consistent(robot, k):
    """Positive mass, positive-definite inertia, triangle inequality with margin (not on the boundary)."""
    chain = robot.scaled(k)
    for i in range(6):
        check_link_inertia(chain.link_names[i + 1], chain.masses[i], chain.inertias[i])
        ev = np.linalg.eigvalsh(chain.inertias[i])
        assert ev[0] + ev[1] - ev[2] > 0.01 * ev[2], chain.link_names[i + 1]
    assert chain.masses.sum() == pytest.approx(k * 617.5, abs=0.05 * k)


@pytest.mark.parametrize("k", [1.0, 0.5, 1.5, 2.0])
def test_static_gravity_at_stretched_pose_within_limits(robot, k):
    """Arm stretched horizontally forward (joint_2 at +90°): gravity torques stay inside the torque
    limits for the ×k variants the thesis simulates, and scale linearly with k."""
    q = np.array([0.0, np.pi / 2, -np.pi / 2, 0.0, 0.0, 0.0])
    g1 = so.gravity_torques(robot, q)
    g = so.gravity_torques(robot.scaled(k), q)
    assert np.allclose(g, k * g1, rtol=1e-12, atol=1e-9)
    # The lower arm horizontal carries the whole arm: joint_2 is loaded most, joints 1, 4, 6 hardly.
    assert abs(g1[1]) > 3000.0 and abs(g1[1]) > abs(g1[2]) > abs(g1[4])
    assert np.all(np.abs(g) <= robot.effort_limits), (k, g)


def test_gravity_matches_a_hand_sum(robot):
    """Joint-2 holding torque = −Σ m_i g x_i (x_i: COM distance in front of axis 2; gravity's moment about +y
    is +m g x), at two poses."""
    for q in (np.zeros(6), np.array([0.0, np.pi / 2, -np.pi / 2, 0.0, 0.0, 0.0])):
        kin = so.forward_kinematics(robot, q)
        coms = np.array([kin.p[i] + kin.R[i] @ robot.coms[i] for i in range(6)])
        tau2 = -sum(robot.masses[i] * 9.81 * (coms[i, 0] - kin.p[1][0]) for i in range(1, 6))
        assert so.gravity_torques(robot, q)[1] == pytest.approx(tau2, rel=1e-12)
