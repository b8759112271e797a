"""SerialChain: URDF import (fixed-joint merging, branches, welded joints), validation, scaling, bad input."""

import re

import numpy as np
import pinocchio as pin
import pytest

import soarobot as so
import soarobot.recursions.export  # noqa: F401 (for so.recursions.export)
from helpers import erd_path, pin_model, random_chain, rel_err

LINK = """<link name="{name}"><inertial><origin xyz="{c}" rpy="{rpy}"/><mass value="{m}"/>
  <inertia ixx="{ixx}" ixy="0.01" ixz="-0.02" iyy="{iyy}" iyz="0.015" izz="{izz}"/></inertial></link>"""


def link(name, m=2.0, c="0.1 0.05 -0.02", rpy="0.3 -0.4 0.9", ixx=0.3, iyy=0.25, izz=0.2):
    return LINK.format(name=name, m=m, c=c, rpy=rpy, ixx=ixx, iyy=iyy, izz=izz)


def joint(name, parent, child, type_="revolute", xyz="0.1 0.2 0.3", rpy="0.2 0.5 -0.7", axis="0 0 1", extra=""):
    lim = '<limit lower="-2" upper="2" effort="50" velocity="3"/>' if type_ in ("revolute", "prismatic") else ""
    ax = f'<axis xyz="{axis}"/>' if type_ != "fixed" else ""
    return (
        f'<joint name="{name}" type="{type_}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}" rpy="{rpy}"/>{ax}{lim}{extra}</joint>'
    )


def write(tmp_path, body, name="robot.urdf"):
    p = tmp_path / name
    p.write_text(f'<?xml version="1.0"?>\n<robot name="test">{body}</robot>')
    return str(p)


def test_fixed_joints_are_merged_with_rotations(tmp_path):
    """A massive link on a rotated fixed joint, and rotated inertial origins, merge into the parent exactly:
    the merged chain's dynamics equal Pinocchio's on the unmerged URDF."""
    body = (
        '<link name="base"/>'
        + link("a")
        + link("a_fixed", m=1.3, rpy="1.0 0.2 -0.5")
        + link("b")
        + link("b_tool", m=0.7, c="0 0 0.2", rpy="0 0 0")
        + '<link name="tcp"/>'
        + joint("j1", "base", "a")
        + joint("fa", "a", "a_fixed", "fixed", rpy="0.7 -1.1 0.4")
        + joint("j2", "a_fixed", "b", axis="0.6 0 0.8")
        + joint("fb", "b", "b_tool", "fixed", rpy="1.2 0.3 0.1")
        + joint("ftcp", "b_tool", "tcp", "fixed", xyz="0 0 0.1", rpy="0 1.5707963 0")
    )
    path = write(tmp_path, body)
    chain = so.SerialChain.from_urdf(path, tip_link="tcp")
    assert chain.joint_names == ("j1", "j2") and chain.tip_name == "tcp"
    assert chain.masses.tolist() == pytest.approx([3.3, 2.7])
    model, fid = pin_model(path, chain)
    data = model.createData()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, v, a = rng.normal(size=(3, 2))
        assert rel_err(so.inverse_dynamics(chain, q, v, a), pin.rnea(model, data, q, v, a)) < 1e-12
        Mp = pin.crba(model, data, q)
        assert rel_err(so.mass_matrix(chain, q), np.triu(Mp) + np.triu(Mp, 1).T) < 1e-12
        pin.framesForwardKinematics(model, data, q)
        assert rel_err(so.tip_pose(chain, q), data.oMf[fid].homogeneous) < 1e-12


def test_default_tip_is_last_moving_link_and_urdf_round_trip(tmp_path):
    chain = random_chain(np.random.default_rng(4), 5)
    path = tmp_path / "r.urdf"
    so.recursions.export.write_urdf(chain, path)
    back = so.SerialChain.from_urdf(path, tip_link="tip")
    for key in ("axes", "placements", "masses", "coms", "inertias", "lower", "upper", "tip"):
        np.testing.assert_allclose(getattr(back, key), getattr(chain, key), atol=1e-14, err_msg=key)
    assert so.SerialChain.from_urdf(path).tip_name == "l5"


def test_branching_tree_needs_tip_and_lists_candidates():
    path = erd_path("panda_description/urdf/panda.urdf")
    with pytest.raises(so.SoarobotError, match=r"branches at link 'panda_hand'.*panda_leftfinger"):
        so.SerialChain.from_urdf(path)
    chain = so.SerialChain.from_urdf(path, tip_link="panda_leftfinger")
    assert chain.dof == 8 and chain.welded == ("panda_finger_joint2",)
    hand = so.SerialChain.from_urdf(path, tip_link="panda_hand_tcp")
    assert hand.dof == 7 and set(hand.welded) == {"panda_finger_joint1", "panda_finger_joint2"}
    assert "welded" in repr(hand)


def test_continuous_joint_has_no_position_limits(tmp_path):
    body = '<link name="base"/>' + link("a") + joint("j1", "base", "a", "continuous")
    chain = so.SerialChain.from_urdf(write(tmp_path, body))
    assert chain.lower[0] == -np.inf and chain.upper[0] == np.inf


@pytest.mark.parametrize("jtype", ["floating", "planar"])
def test_unmodelled_joint_types_are_refused(tmp_path, jtype):
    body = '<link name="base"/>' + link("a") + link("b") + joint("j1", "base", "a") + joint("odd", "a", "b", jtype)
    with pytest.raises(so.SoarobotError, match=f"joint 'odd' is of type '{jtype}'"):
        so.SerialChain.from_urdf(write(tmp_path, body))


def test_missing_inertial_weighs_nothing_and_forward_dynamics_is_refused(tmp_path):
    """A link without <inertial> weighs nothing (as in Pinocchio): the chain loads, inverse dynamics, 𝓜 and
    the Jacobian work, and the structural check names the joint that carries nothing."""
    body = (
        '<link name="base"/>'
        + link("a")
        + '<link name="b"/>'
        + joint("j1", "base", "a")
        + joint("j2", "a", "b", axis="1 0 0")
    )
    chain = so.SerialChain.from_urdf(write(tmp_path, body))
    assert chain.masses[1] == 0 and not chain.inertias[1].any()
    assert np.isfinite(so.inverse_dynamics(chain, [0.1, 0.2], [0, 0], [0, 0])).all()
    assert np.linalg.matrix_rank(so.mass_matrix(chain, [0.1, 0.2])) == 1
    assert chain.singular_joint().startswith("joint 'j2' moves no mass")
    with pytest.raises(
        so.SoarobotError, match="forward dynamics needs a regular mass matrix, but joint 'j2' moves no mass"
    ):
        chain.check_nonsingular()
    assert chain.replace(armature=[0.0, 0.1]).singular_joint() is None


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(m=-1.0), "link 'a': mass must be ≥ 0"),
        (dict(ixx=-0.3), "link 'a': inertia has a negative principal moment"),
        (dict(m="nan"), "link 'a' mass is not finite"),
        (dict(ixx="inf"), "link 'a' inertia ixx is not finite"),
    ],
)
def test_non_physical_inertial_is_refused(tmp_path, kw, match):
    body = '<link name="base"/>' + link("a", rpy="0 0 0", **kw) + joint("j1", "base", "a")
    with pytest.raises(so.SoarobotError, match=match):
        so.SerialChain.from_urdf(write(tmp_path, body))


def test_bad_files_are_refused(tmp_path):
    with pytest.raises(so.SoarobotError, match="not found"):
        so.SerialChain.from_urdf(tmp_path / "nope.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link name='a'></robot>")
    with pytest.raises(so.SoarobotError, match="not well-formed XML"):
        so.SerialChain.from_urdf(bad)
    ent = tmp_path / "ent.urdf"
    ent.write_text(
        '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
        '<robot name="&x;"><link name="a"/></robot>'
    )
    with pytest.raises(so.SoarobotError, match="DOCTYPE or entities"):
        so.SerialChain.from_urdf(ent)
    other = tmp_path / "other.urdf"
    other.write_text("<mujoco/>")
    with pytest.raises(so.SoarobotError, match="expected <robot>"):
        so.SerialChain.from_urdf(other)


def test_build_validation_names_the_item():
    base = random_chain(np.random.default_rng(0), 3)
    with pytest.raises(so.SoarobotError, match="joint 'j1': axis .* is not a unit vector"):
        base.replace(axes=np.array([[0, 0, 1.0], [0, 0, 2.0], [1.0, 0, 0]]))
    with pytest.raises(so.SoarobotError, match="masses has a value that is not finite"):
        base.replace(masses=[1.0, np.nan, 1.0])
    with pytest.raises(so.SoarobotError, match="link 'l2': mass must be ≥ 0"):
        base.replace(masses=[1.0, -1e-3, 1.0])
    I = base.inertias.copy()
    I[2] = np.array([[1.0, 0.2, 0], [0.0, 1.0, 0], [0, 0, 1.0]])
    with pytest.raises(so.SoarobotError, match="link 'l3': inertia is not symmetric"):
        base.replace(inertias=I)
    with pytest.raises(so.SoarobotError, match="joint 'j0': position limits"):
        base.replace(lower=[3.0, -1, -1], upper=[2.0, 1, 1])


def test_scaled_chain():
    chain = random_chain(np.random.default_rng(2), 4)
    s = chain.scaled(1.5)
    np.testing.assert_allclose(s.masses, 1.5 * chain.masses)
    np.testing.assert_allclose(s.inertias, 1.5 * chain.inertias)
    np.testing.assert_array_equal(s.coms, chain.coms)
    np.testing.assert_allclose(s.inertial_parameters(), 1.5 * chain.inertial_parameters())
    per_link = chain.scaled([1, 2, 3, 4])
    np.testing.assert_allclose(per_link.masses, chain.masses * [1, 2, 3, 4])
    np.testing.assert_allclose(chain.with_masses(per_link.masses).inertias, per_link.inertias)
    with pytest.raises(so.SoarobotError, match="factor for link 'l1' must be a finite number > 0, got 0"):
        chain.scaled(0)
    with pytest.raises(so.SoarobotError, match="need a scalar or 4 factors"):
        chain.scaled([1, 2])
    # immutable
    with pytest.raises(ValueError):
        chain.masses[0] = 3.0


@pytest.mark.parametrize(
    "call",
    [
        lambda c: so.inverse_dynamics(c, np.zeros(2), np.zeros(3), np.zeros(3)),
        lambda c: so.mass_matrix(c, [0, np.inf, 0]),
        lambda c: so.forward_dynamics(c, np.zeros(3), np.zeros(3), [np.nan, 0, 0]),
        lambda c: so.jacobian(c, np.zeros((3, 1))),
    ],
)
def test_array_inputs_are_checked(call):
    with pytest.raises(so.SoarobotError, match=r"(shape|finite)"):
        call(random_chain(np.random.default_rng(0), 3))


def test_position_ik_reaches_and_fails_clearly():
    chain = so.SerialChain.from_urdf(erd_path("ur_description/urdf/ur5_robot.urdf"))
    q_goal = np.array([0.3, -1.2, 1.4, -0.5, 1.1, 0.2])
    T = so.tip_pose(chain, q_goal)
    q = so.inverse_kinematics(chain, T, q0=q_goal + 0.2)
    assert rel_err(so.tip_pose(chain, q), T) < 1e-9
    assert np.all(q >= chain.lower) and np.all(q <= chain.upper)
    far = T.copy()
    far[:3, 3] = [3.0, 0.0, 0.5]  # the UR5 reaches 0.85 m
    with pytest.raises(so.SoarobotError, match="unreachable"):
        so.inverse_kinematics(chain, far, q0=q_goal)


@pytest.mark.parametrize(
    "filename,ok",
    [
        ("package://arm/meshes/a.stl", True),
        ("meshes/a.stl", True),
        ("../outside.stl", False),
        ("/etc/passwd", False),
        ("file:///etc/passwd", False),
        ("http://example.com/a.stl", False),
        ("meshes/../../b.stl", False),
        ("file://localhost/etc/passwd", False),
        ("package://../../etc/passwd", False),
        ("package://arm/../../../etc/passwd", False),
        ("package://test-robot/../../x.stl", False),
    ],
)
def test_mesh_paths_outside_the_package_are_not_read(tmp_path, filename, ok):
    """A mesh outside the package root (here the URDF's folder) or with another scheme is not read: one warning,
    capsules, never a refusal (a visual mesh does not change the dynamics)."""
    vis = f'<visual><geometry><mesh filename="{filename}"/></geometry></visual>'
    body = '<link name="base"/>' + link("a").replace("</link>", vis + "</link>") + joint("j1", "base", "a")
    path = write(tmp_path, body)
    with pytest.warns(so.SoarobotWarning) as seen:
        chain = so.SerialChain.from_urdf(path)
    assert chain.dof == 1 and chain.visuals[0].path is None
    messages = [str(w.message) for w in seen]
    assert len(messages) == 1
    if ok:  # inside, but no such file
        assert "1 mesh file(s) not found" in messages[0] and "looked in" in messages[0]
    else:
        assert re.search(
            "(lie outside the package root .* are not read|scheme or host soarobot does not read)", messages[0]
        ), messages[0]


@pytest.mark.parametrize(
    "edit,match",
    [
        (('<limit lower="-2"', '<limit lower="abc"'), "joint 'j1' lower limit is not a number: 'abc'"),
        (('effort="50"', 'effort="lots"'), "joint 'j1' effort limit is not a number: 'lots'"),
        (("</joint>", '<dynamics damping="abc" friction="0"/></joint>'), "joint 'j1' damping is not a number"),
        (('<mass value="2.0"/>', '<mass value="two"/>'), "link 'a' mass is not a number: 'two'"),
        (('xyz="0.1 0.2 0.3"', 'xyz="0.1 0.2"'), "joint 'j1' origin xyz must be 3 numbers"),
        (("</joint>", '<dynamics damping="0" friction="x"/></joint>'), "joint 'j1' friction is not a number"),
    ],
)
def test_attributes_that_are_not_numbers_are_named(tmp_path, edit, match):
    body = '<link name="base"/>' + link("a") + joint("j1", "base", "a")
    body = body.replace(*edit)
    with pytest.raises(so.SoarobotError, match=match):
        so.SerialChain.from_urdf(write(tmp_path, body))


def test_absurd_magnitudes_are_refused():
    base = random_chain(np.random.default_rng(0), 3)
    with pytest.raises(so.SoarobotError, match="link 'l2': mass 1e\\+300 kg is beyond"):
        base.replace(masses=[1.0, 1e300, 1.0])
    P = base.placements.copy()
    P[1, 0, 3] = 1e200
    with pytest.raises(so.SoarobotError, match="placement offset of 'l2' .* beyond the 10000 m"):
        base.replace(placements=P)
