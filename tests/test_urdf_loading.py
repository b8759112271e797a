"""Loading reads what Pinocchio reads (issue 13.1, 13.2): hand-made URDFs for point masses, rods, zero-mass links
with inertia, the triangle inequality judged after merging, the always-refused cases, an undeclared world, and
chains whose mass matrix is singular."""

import warnings

import numpy as np
import pinocchio as pin
import pytest
from helpers import pin_model, rel_err
from test_core_chain import joint, write

import soarobot as so
from soarobot.cli import main


def inertial_link(name, m, I, c="0.05 -0.02 0.1", rpy="0.3 -0.2 0.5"):
    ixx, iyy, izz, ixy, ixz, iyz = I
    return (
        f'<link name="{name}"><inertial><origin xyz="{c}" rpy="{rpy}"/><mass value="{m}"/>'
        f'<inertia ixx="{ixx}" ixy="{ixy}" ixz="{ixz}" iyy="{iyy}" iyz="{iyz}" izz="{izz}"/></inertial></link>'
    )


SOUND = (0.3, 0.25, 0.2, 0.01, -0.02, 0.015)


def three_link(tmp_path, second, third=None, extra="", name="robot.urdf"):
    """base -> a (sound) -> b (``second``) [-> c (``third``)], revolute joints on different axes."""
    body = (
        '<link name="base"/>'
        + inertial_link("a", 2.0, SOUND)
        + second
        + joint("j1", "base", "a")
        + joint("j2", "a", "b", axis="0.6 0 0.8")
    )
    if third is not None:
        body += third + joint("j3", "b", "c", axis="1 0 0")
    return write(tmp_path, body + extra, name)


def agrees_with_pinocchio(path, chain, states=4):
    """SOA vs Pinocchio (from the same file): inverse dynamics, mass matrix, tip Jacobian and, where 𝓜 is
    regular, forward dynamics; the largest relative difference."""
    model, fid = pin_model(path, chain)
    data = model.createData()
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(states):
        q, v, a = rng.normal(size=(3, chain.dof))
        Mp = pin.crba(model, data, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        worst = max(
            worst,
            rel_err(so.inverse_dynamics(chain, q, v, a), pin.rnea(model, data, q, v, a)),
            rel_err(so.mass_matrix(chain, q), Mp),
        )
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        worst = max(worst, rel_err(so.jacobian(chain, q), np.r_[J[3:], J[:3]]))
        if chain.singular_joint() is None:
            worst = max(worst, rel_err(so.forward_dynamics(chain, q, v, a), pin.aba(model, data, q, v, a)))
    return worst


def load_quietly(path, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        chain = so.SerialChain.from_urdf(path, **kw)
    return chain, [str(w.message) for w in caught if issubclass(w.category, so.SoarobotWarning)]


@pytest.mark.parametrize(
    "second",
    [
        inertial_link("b", 1.5, (0, 0, 0, 0, 0, 0)),  # a point mass (tiago arm_tool_link)
        inertial_link("b", 0.8, (0, 1.2e-4, 1.2e-4, 0, 0, 0)),  # a thin rod (finger_edu finger_lower_link)
        inertial_link("b", 0.8, (1e-35, -1e-35, 2e-35, 1e-36, 0, 0)),  # CAD zeros (icub head)
    ],
)
def test_point_masses_and_degenerate_inertias_load_as_pinocchio_reads_them(tmp_path, second):
    path = three_link(tmp_path, second)
    chain, seen = load_quietly(path)
    assert seen == [] and chain.dof == 2
    assert agrees_with_pinocchio(path, chain) < 1e-12


def test_zero_mass_link_with_inertia_is_kept_like_pinocchio(tmp_path):
    """The Panda's panda_link8: mass 0, inertia 0.1 kg·m², on a fixed joint. Dropping it (the old behaviour)
    changes 𝓜 by 1e-1; keeping it agrees with Pinocchio."""
    flange = inertial_link("flange", 0.0, (0.1, 0.1, 0.1, 0, 0, 0))
    path = three_link(
        tmp_path, inertial_link("b", 1.0, SOUND), extra=flange + joint("fl", "b", "flange", "fixed", rpy="0.4 0.1 0.2")
    )
    chain, seen = load_quietly(path, tip_link="flange")
    assert seen == [] and chain.merged[2] == ("b", "flange")
    assert agrees_with_pinocchio(path, chain) < 1e-12
    # a zero-mass moving body with inertia also loads
    path2 = three_link(tmp_path, inertial_link("b", 0.0, (0.1, 0.12, 0.15, 0, 0, 0)), name="z.urdf")
    chain2, _ = load_quietly(path2)
    assert chain2.masses[1] == 0 and agrees_with_pinocchio(path2, chain2) < 1e-12


BROKEN = (0.05, 0.05, 0.5, 0, 0, 0)  # A + B < C


def test_triangle_inequality_warns_once_per_merged_body_and_strict_refuses(tmp_path, capsys):
    path = three_link(tmp_path, inertial_link("b", 1.0, BROKEN))
    chain, seen = load_quietly(path)
    assert len(seen) == 1 and "link 'b'" in seen[0] and "[0.05, 0.05, 0.5]" in seen[0] and "A + B ≥ C" in seen[0]
    assert agrees_with_pinocchio(path, chain) < 1e-12
    with pytest.raises(so.SoarobotError, match=r"link 'b'.*break the triangle inequality.*strict"):
        so.SerialChain.from_urdf(path, strict=True)
    assert main(["inspect", path, "--strict"]) == 2
    assert "strict" in capsys.readouterr().err
    assert main(["inspect", path]) == 0
    out, err = capsys.readouterr()
    assert "warning: URDF" in out and "link 'b'" in out


def test_triangle_inequality_is_judged_after_merging_and_not_off_the_path(tmp_path):
    # a broken link fixed to a heavy sound one, and a broken light link off the path (welded), each merge into a
    # sound body: only the merged bodies are judged
    heavy = inertial_link("b", 5.0, (0.5, 0.5, 0.5, 0, 0, 0), c="0 0 0", rpy="0 0 0")
    extra = (
        inertial_link("bad_fixed", 0.01, BROKEN, c="0 0 0")
        + joint("f", "b", "bad_fixed", "fixed", xyz="0 0 0")
        + inertial_link("side", 0.01, (0.005, 0.005, 0.05, 0, 0, 0), c="0 0 0")
        + joint("side_j", "a", "side", axis="0 1 0")
    )
    path = three_link(tmp_path, heavy, extra=extra)
    chain, seen = load_quietly(path, tip_link="b")
    assert seen == [] and chain.welded == ("side_j",)
    so.SerialChain.from_urdf(path, tip_link="b", strict=True)
    assert agrees_with_pinocchio(path, chain) < 1e-12


@pytest.mark.parametrize("where", ["base", "off_path", "on_path"])
@pytest.mark.parametrize(
    "inertial, match",
    [
        ((-1.0, SOUND), "mass must be ≥ 0"),
        ((1.0, (-0.3, 0.25, 0.2, 0, 0, 0)), "negative principal moment"),
        ((1.0, (0.1, 0.1, 0.1, 0.2, 0, 0)), "negative principal moment"),
        (("nan", SOUND), "mass is not finite"),
        ((1.0, (0.3, "inf", 0.2, 0, 0, 0)), "inertia iyy is not finite"),
    ],
)
def test_impossible_inertials_are_refused_where_they_move(tmp_path, where, inertial, match):
    """Refused on a body that moves with the chain (its own link, or a branch welded to it); on the fixed base
    a warning naming the link, since the chain's dynamics do not depend on it (numbers that are not finite
    are refused wherever they stand)."""
    bad = inertial_link("x", *inertial)
    if where == "base":  # the root link itself, which never moves
        body = (
            bad
            + inertial_link("a", 2.0, SOUND)
            + inertial_link("b", 1.0, SOUND)
            + joint("j1", "x", "a")
            + joint("j2", "a", "b", axis="1 0 0")
        )
    else:
        body = (
            '<link name="base"/>'
            + inertial_link("a", 2.0, SOUND)
            + inertial_link("b", 1.0, SOUND)
            + bad
            + joint("j1", "base", "a")
            + joint("j2", "a", "b", axis="1 0 0")
            + (joint("jx", "a", "x", axis="0 1 0") if where == "off_path" else joint("jx", "b", "x", "fixed"))
        )
    path = write(tmp_path, body)
    if where == "base" and "finite" not in match:
        with pytest.warns(so.SoarobotWarning, match=f"link 'x'.*{match}.*fixed to the base"):
            assert so.SerialChain.from_urdf(path, tip_link="b").dof == 2
        return
    with pytest.raises(so.SoarobotError, match=f"link 'x'.*{match}"):
        so.SerialChain.from_urdf(path, tip_link="b")


def test_lenient_accepts_a_negative_moment_on_a_moving_body(tmp_path):
    body = (
        '<link name="base"/>'
        + inertial_link("a", 2.0, SOUND)
        + inertial_link("b", 1.0, (-1e-4, 0.25, 0.2, 0, 0, 0))
        + joint("j1", "base", "a")
        + joint("j2", "a", "b", axis="1 0 0")
    )
    path = write(tmp_path, body)
    with pytest.raises(so.SoarobotError, match="link 'b'.*negative principal moment.*--lenient accepts it"):
        so.SerialChain.from_urdf(path)
    with pytest.warns(
        so.SoarobotWarning, match="link 'b'.*accepted with --lenient, negative principal moments clipped to 0"
    ):
        chain = so.SerialChain.from_urdf(path, lenient=True)
    assert np.allclose(np.linalg.eigvalsh(chain.inertias[1]), [0.0, 0.2, 0.25], atol=1e-12)


def test_undeclared_world_is_the_fixed_root(tmp_path, capsys):
    body = (
        inertial_link("base_link", 3.0, SOUND)
        + inertial_link("a", 2.0, SOUND)
        + inertial_link("b", 1.0, SOUND)
        + joint("world_joint", "world", "base_link", "fixed", xyz="0 0 0.5")
        + joint("j1", "base_link", "a")
        + joint("j2", "a", "b", axis="1 0 0")
    )
    path = write(tmp_path, body)
    chain = so.SerialChain.from_urdf(path)
    assert chain.link_names[0] == "world" and chain.merged[0] == ("world", "base_link")
    assert main(["validate", "--robot", path]) == 0  # Pinocchio reads the chain written as URDF instead
    out = capsys.readouterr().out
    assert "note: Pinocchio does not read" in out and "its root 'world' is not declared" in out and "PASS" in out


def test_world_that_is_not_the_root_is_refused(tmp_path):
    body = (
        '<link name="base"/>'
        + inertial_link("a", 2.0, SOUND)
        + '<link name="world"/>'
        + joint("j1", "base", "a")
        + joint("j2", "a", "world", axis="1 0 0")
    )
    with pytest.raises(so.SoarobotError, match="link 'world' is the child of joint 'j2'"):
        so.SerialChain.from_urdf(write(tmp_path, body))


def test_singular_chain_refuses_forward_dynamics_only(tmp_path):
    """A moving joint whose link carries no mass and nothing below it: 𝓜 is singular, and the check names the
    joint; inverse dynamics, 𝓜 and the Jacobian still agree with Pinocchio. Armature makes it regular."""
    path = three_link(tmp_path, '<link name="b"/>')
    chain, _ = load_quietly(path)
    assert "joint 'j2' moves no mass" in chain.singular_joint()
    with pytest.raises(so.SoarobotError, match="simulation needs a regular mass matrix, but joint 'j2'"):
        chain.check_nonsingular("simulation")
    assert agrees_with_pinocchio(path, chain) < 1e-12
    z = np.zeros(chain.dof)
    for refused in (
        lambda: so.forward_dynamics(chain, z, z, z),
        lambda: so.forward_dynamics(chain, z, z, z, [0, 0, -1]),
        lambda: so.forward_dynamics_batch(chain, z[None], z[None], z[None]),
        lambda: so.SoaPlant(chain),
        lambda: so.MujocoPlant(chain),
    ):
        with pytest.raises(so.SoarobotError, match="needs a regular mass matrix, but joint 'j2' moves no mass") as e:
            refused()
        assert "\n" not in str(e.value)
    assert chain.replace(armature=[0.0, 0.01]).singular_joint() is None
    # a point mass on the axis of the last joint carries no inertia about it
    on_axis = three_link(tmp_path, inertial_link("b", 1.0, (0, 0, 0, 0, 0, 0), c="0 0 0"), name="axis.urdf")
    assert "joint 'j2'" in so.SerialChain.from_urdf(on_axis).singular_joint()
    # two coaxial joints where only the second carries inertia: each moves mass, but not independently
    body = (
        '<link name="base"/><link name="a"/>'
        + inertial_link("b", 1.0, SOUND)
        + joint("j1", "base", "a", xyz="0 0 0", rpy="0 0 0")
        + joint("j2", "a", "b", xyz="0 0 0", rpy="0 0 0")
    )
    coaxial = so.SerialChain.from_urdf(write(tmp_path, body, "coaxial.urdf"))
    assert "mass matrix is singular" in coaxial.singular_joint()
    assert (
        so.SerialChain.from_urdf(three_link(tmp_path, inertial_link("b", 1.0, SOUND), name="ok.urdf")).singular_joint()
        is None
    )


def test_inspect_shows_the_model(tmp_path, capsys):
    flange = inertial_link("flange", 0.2, (0, 0, 0, 0, 0, 0))
    path = three_link(
        tmp_path,
        inertial_link("b", 1.0, BROKEN),
        extra=flange
        + joint("fl", "b", "flange", "fixed")
        + '<link name="tcp"/>'
        + joint("ftcp", "flange", "tcp", "fixed", xyz="0 0 0.1", rpy="0 0 0"),
    )
    assert main(["inspect", path, "--tip-link", "tcp"]) == 0
    out = capsys.readouterr().out
    for text in (
        "j1",
        "revolute",
        "range [-2, 2]",
        "merged: flange, tcp",
        "tip 'tcp'",
        "total moving mass 3.2 kg",
        "mass matrix: regular",
        "warning: URDF",
        "A + B ≥ C",
    ):
        assert text in out, text
