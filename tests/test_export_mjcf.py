"""The export tool: URDF and MJCF writers for any SerialChain, the MuJoCo compatibility helper, the CLI."""

import tomllib
from importlib import metadata
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from helpers import ERD_ARMS, erd_path, random_chain
from packaging.specifiers import SpecifierSet
from packaging.version import Version

import soarobot as so
import soarobot.model.spatial  # noqa: F401 (for so.model.spatial)
from soarobot.cli import main
from soarobot.recursions.export import mjcf_string, rotation_to_quat, write_mjcf
from soarobot.foundation.mujoco_compat import dense_mass_matrix

ROOT = Path(__file__).resolve().parents[1]


def test_declared_mujoco_range_contains_installed_version():
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    spec = next(d for d in deps if d.startswith("mujoco"))
    assert Version(metadata.version("mujoco")) in SpecifierSet(spec[len("mujoco") :])


def test_dense_mass_matrix_against_mj_mulM():
    """The helper's M equals M·e_i column by column (mj_mulM, an API that did not change)."""
    chain = so.load_irb6620().replace(armature=np.arange(1.0, 7.0))
    m = mujoco.MjModel.from_xml_string(mjcf_string(chain))
    d = mujoco.MjData(m)
    d.qpos[:] = [0.3, 0.5, -0.7, 1.0, 0.4, -2.0]
    mujoco.mj_forward(m, d)
    M = dense_mass_matrix(m, d)
    cols = np.zeros((6, 6))
    for i in range(6):
        e, out = np.eye(6)[i], np.zeros(6)
        mujoco.mj_mulM(m, d, out, e)
        cols[:, i] = out
    assert np.allclose(M, cols, rtol=0, atol=1e-12) and np.array_equal(M, M.T)
    assert np.allclose(M, so.mass_matrix(chain, d.qpos), rtol=1e-13, atol=1e-12)


def test_rotation_to_quat_round_trip():
    rng = np.random.default_rng(0)
    Rs = [so.model.spatial.exp3(rng.normal(size=3) * 2) for _ in range(50)]
    Rs += [so.model.spatial.exp3(np.pi * np.eye(3)[i]) for i in range(3)] + [np.eye(3), np.diag([1.0, -1, -1])]
    for R in Rs:
        q = rotation_to_quat(R)
        back = np.zeros(9)
        mujoco.mju_quat2Mat(back, q)
        assert np.allclose(back.reshape(3, 3), R, atol=1e-14) and q[0] >= 0 and abs(q @ q - 1) < 1e-14


def test_mjcf_content_for_a_random_chain():
    """Every chain field has its MJCF counterpart; visual geoms neither collide nor carry mass."""
    rng = np.random.default_rng(7)
    chain = random_chain(rng, 5).replace(
        armature=rng.uniform(0, 1, 5),
        damping=rng.uniform(0, 1, 5),
        friction=rng.uniform(0, 1, 5),
        effort_limits=[10, 20, np.inf, 5, 1],
        lower=[-1, 0.5, -np.inf, -2, -2],
        upper=[1, 1.5, np.inf, 2, 2],
    )
    m = mujoco.MjModel.from_xml_string(mjcf_string(chain))
    assert (m.nv, m.nu, m.nsite, m.nkey) == (5, 5, 1, 1)
    assert list(m.jnt_type) == [
        mujoco.mjtJoint.mjJNT_SLIDE if t else mujoco.mjtJoint.mjJNT_HINGE for t in chain.joint_types
    ]
    assert np.array_equal(m.body_mass[2:], chain.masses) and not m.body_mass[:2].any()  # world, base
    assert np.array_equal(m.dof_armature, chain.armature) and np.array_equal(m.dof_damping, chain.damping)
    assert np.array_equal(m.dof_frictionloss, chain.friction)
    assert list(m.jnt_limited) == [1, 1, 0, 1, 1]
    assert np.array_equal(m.jnt_range[[0, 1, 3, 4]], np.c_[chain.lower, chain.upper][[0, 1, 3, 4]])
    assert list(m.actuator_ctrllimited) == [1, 1, 0, 1, 1]
    assert np.array_equal(m.actuator_ctrlrange[[0, 1, 3, 4]], [[-10, 10], [-20, 20], [-5, 5], [-1, 1]])
    assert np.all(m.actuator_gear[:, 0] == 1) and np.all(m.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT)
    assert m.ngeom > 5 and not m.geom_contype.any() and not m.geom_conaffinity.any()
    # home: q = 0 clipped into range (joint 2's range excludes 0)
    assert np.array_equal(m.key_qpos[0], [0, 0.5, 0, 0, 0])
    assert m.opt.gravity.tolist() == list(so.GRAVITY)
    # a rendering sees the visual geoms: they are in a drawn group
    assert set(m.geom_group) == {2}


def test_urdf_loads_in_yourdfpy_and_pinocchio_with_limits():
    urdf = so.irb6620_urdf_path()
    robot = yourdfpy.URDF.load(str(urdf), load_meshes=False, build_scene_graph=False).robot
    joints = {j.name: j for j in robot.joints}
    chain = so.load_irb6620()
    for k, name in enumerate(chain.joint_names):
        lim = joints[name].limit
        assert (lim.lower, lim.upper, lim.effort, lim.velocity) == (
            chain.lower[k],
            chain.upper[k],
            chain.effort_limits[k],
            chain.velocity_limits[k],
        )
    model = pin.buildModelFromUrdf(str(urdf))
    assert np.array_equal(model.effortLimit, chain.effort_limits)
    assert np.array_equal(model.velocityLimit, chain.velocity_limits)
    assert np.array_equal(model.lowerPositionLimit, chain.lower)
    assert model.existFrame("tool0")


@pytest.mark.parametrize("name, rel, tip", [a for a in ERD_ARMS if a[0] in ("ur5", "panda")])
def test_cli_export_erd_arm(name, rel, tip, tmp_path, capsys):
    args = ["export", "--robot", erd_path(rel), "--urdf", str(tmp_path / "a.urdf"), "--mjcf", str(tmp_path / "a.xml")]
    assert main(args + (["--tip-link", tip] if tip else [])) == 0
    assert "wrote" in capsys.readouterr().out
    chain = so.SerialChain.from_urdf(erd_path(rel), tip_link=tip)
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "scene.xml"))
    assert m.nu == chain.dof and m.site(chain.tip_name).id >= 0
    back = so.SerialChain.from_urdf(tmp_path / "a.urdf", tip_link=chain.tip_name)
    assert np.allclose(back.masses, chain.masses, rtol=1e-15) and np.allclose(back.inertias, chain.inertias, atol=1e-15)
    assert not list(tmp_path.glob("*.tmp"))


def test_cli_export_irb6620_matches_shipped(tmp_path):
    assert main(["export", "--robot", "irb6620", "--mjcf", str(tmp_path / "irb6620.xml")]) == 0
    assert (tmp_path / "irb6620.xml").read_text() == so.irb6620_mjcf_path().read_text()
    assert (tmp_path / "scene.xml").read_text() == so.irb6620_scene_path().read_text()


def test_cli_export_bad_input(tmp_path, capsys):
    assert main(["export", "--robot", "irb6620"]) == 2
    assert "nothing to write" in capsys.readouterr().err
    blocker = tmp_path / "file"  # a missing folder is made (test_export_files.py); a file in the way is not
    blocker.write_text("")
    assert main(["export", "--robot", "irb6620", "--mjcf", str(blocker / "no" / "a.xml")]) == 2
    assert "cannot make folder" in capsys.readouterr().err
    blocker.unlink()
    assert main(["export", "--robot", "nosuchrobot", "--urdf", str(tmp_path / "a.urdf")]) == 2
    assert (
        main(["export", "--robot", "irb6620", "--mjcf", str(tmp_path / "s.xml"), "--scene", str(tmp_path / "s.xml")])
        == 2
    )
    assert not list(tmp_path.iterdir())


def test_write_mjcf_failure_keeps_old_file(tmp_path, monkeypatch):
    path = tmp_path / "robot.xml"
    path.write_text("old")
    import soarobot.recursions.export as ex

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(ex.os, "replace", boom)
    with pytest.raises(RuntimeError):
        write_mjcf(so.load_irb6620(), path)
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["robot.xml"]
