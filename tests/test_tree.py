"""KinematicTree and its SOA recursions over the parent array = Pinocchio (rnea, crba, aba, nonLinearEffects,
computeGeneralizedGravity, frames) on the fixed-base trees of example-robot-data and on random trees of up to 100
bodies; the operator form 𝓜 = Hᵀ Φᵀ M Φ H over the tree = the recursions; a serial URDF read as a tree = the
SerialChain functions.

Pinocchio reads the same URDF with no root joint (a fixed base). Its joint order may differ from ours (both are
depth-first, over children in different orders), so every vector is mapped by joint name. Pinocchio leaves URDF
damping out; we add damping ⊙ θ̇. Tolerance: 1e-12, relative to max(1, the quantity's size).
"""

import os
import warnings
import zlib

import numpy as np
import pinocchio as pin
import pytest

import soarobot as so
from helpers import erd_path, random_chain, rel_err
from soarobot.model.spatial import exp3, matrix_to_rpy, to_pinocchio_order
from soarobot.model.tree import KinematicTree
from soarobot.recursions import tree_dynamics as td
from soarobot.recursions.export import write_urdf
from soarobot.recursions.frames import frame_names

TOL = 1e-12

# (id, URDF under robots/, whether it has mimic joints) -- the fixed-base trees: a robot loaded without a root
# joint is one, legged robots and humanoids included (their trunk then hangs fixed).
ERD_TREES = [
    ("baxter", "baxter_description/urdf/baxter.urdf", True),
    ("allegro_right_hand", "allegro_hand_description/urdf/allegro_right_hand.urdf", False),
    ("tiago_no_hand", "tiago_description/robots/tiago_no_hand.urdf", False),
    ("tiago_dual", "tiago_description/robots/tiago_dual.urdf", False),
    ("pr2", "pr2_description/urdf/pr2.urdf", True),
    ("talos_reduced", "talos_data/robots/talos_reduced.urdf", True),
    ("romeo_small", "romeo_description/urdf/romeo_small.urdf", False),
    ("icub_reduced", "icub_description/robots/icub_reduced.urdf", False),
    ("solo12", "solo_description/robots/solo12.urdf", False),
]
REFERENCES = {"world": pin.WORLD, "local": pin.LOCAL, "local_world_aligned": pin.LOCAL_WORLD_ALIGNED}


def load_tree(path, mimic=False) -> KinematicTree:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", so.SoarobotWarning)  # triangle-inequality notes on some CAD inertias
        return KinematicTree.from_urdf(path, mimic_independent=mimic)


class PinTree:
    """Pinocchio's model of the URDF and the maps between our joint order and its."""

    def __init__(self, path, tree: KinematicTree):
        self.model = pin.buildModelFromUrdf(os.fspath(path))
        self.data = self.model.createData()
        assert self.model.nv == tree.dof, (self.model.nv, tree.dof)
        self.joints = [self.model.joints[self.model.getJointId(n)] for n in tree.joint_names]
        self.iv = np.array([j.idx_v for j in self.joints])

    def q(self, q):
        qp = np.zeros(self.model.nq)
        for x, j in zip(q, self.joints):
            if j.nq == 2:
                qp[j.idx_q : j.idx_q + 2] = np.cos(x), np.sin(x)
            else:
                qp[j.idx_q] = x
        return qp

    def v(self, x):
        out = np.zeros(self.model.nv)
        out[self.iv] = x
        return out


def random_tree_state(tree, rng):
    lo = np.where(np.isfinite(tree.lower), tree.lower, -np.pi)
    hi = np.where(np.isfinite(tree.upper), tree.upper, np.pi)
    n = tree.dof
    return rng.uniform(lo, hi), rng.normal(size=n), rng.normal(size=n), rng.normal(scale=5.0, size=n)


def compare_with_pinocchio(tree, pt: PinTree, rng, samples=2, frames=True, operators=True):
    """The worst relative error of each algorithm over ``samples`` random states."""
    model, data, iv = pt.model, pt.data, pt.iv
    worst = {}

    def record(key, ours, theirs):
        worst[key] = max(worst.get(key, 0.0), rel_err(ours, theirs))

    for _ in range(samples):
        q, v, a, tau = random_tree_state(tree, rng)
        qp, vp, damp = pt.q(q), pt.v(v), tree.damping * v
        record("rnea", td.inverse_dynamics(tree, q, v, a), pin.rnea(model, data, qp, vp, pt.v(a))[iv] + damp)
        Mp = pin.crba(model, data, qp)
        Mp = (np.triu(Mp) + np.triu(Mp, 1).T)[np.ix_(iv, iv)]
        record("crba", td.mass_matrix(tree, q), Mp)
        nle = pin.nonLinearEffects(model, data, qp, vp)[iv] + damp
        record("nonLinearEffects", td.bias_forces(tree, q, v), nle)
        record("gravity", td.gravity_torques(tree, q), pin.computeGeneralizedGravity(model, data, qp)[iv])
        record("aba", td.forward_dynamics(tree, q, v, tau), pin.aba(model, data, qp, vp, pt.v(tau - damp))[iv])
        if operators:
            ops = td.operators(tree, q, v)
            record("operator_mass_matrix", ops.mass_matrix, Mp)
            record("operator_bias", ops.bias, nle)
            record("operator_velocities", ops.velocities.reshape(-1, 6), td.link_velocities(tree, q, v))
        pin.forwardKinematics(model, data, qp, vp)
        V = td.link_velocities(tree, q, v)
        for k, j in enumerate(pt.joints):
            vel = pin.getVelocity(model, data, j.id, pin.LOCAL_WORLD_ALIGNED).vector
            record("link_velocities", V[k], to_pinocchio_order(vel))
        if frames:
            pin.computeJointJacobians(model, data, qp)
            pin.updateFramePlacements(model, data)
            for f in frame_names(tree):
                fid = model.getFrameId(f, pin.BODY)
                record("frame_pose", so.frame_pose(tree, q, f), data.oMf[fid].homogeneous)
                for ref, pin_ref in REFERENCES.items():
                    record(
                        f"frame_jacobian_{ref}",
                        to_pinocchio_order(so.frame_jacobian(tree, q, f, ref)),
                        pin.getFrameJacobian(model, data, fid, pin_ref).reshape(6, -1)[:, iv],
                    )
    return worst


@pytest.mark.parametrize("name,rel,mimic", ERD_TREES, ids=[t[0] for t in ERD_TREES])
def test_example_robot_data_trees_match_pinocchio(name, rel, mimic):
    path = erd_path(rel)
    tree = load_tree(path, mimic)
    assert not tree.is_chain() and len(tree.leaves()) >= 2
    assert all(tree.parent[k] < k for k in range(tree.dof))
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    worst = compare_with_pinocchio(tree, PinTree(path, tree), rng, operators=tree.dof <= 40)
    bad = {k: v for k, v in worst.items() if v > TOL}
    assert not bad, f"{name}: {bad}"


def test_baxter_is_two_arms_on_a_torso():
    tree = load_tree(erd_path("baxter_description/urdf/baxter.urdf"), mimic=True)
    for arm in ("left", "right"):
        joints = [f"{arm}_{s}" for s in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
        ks = [tree.joint_names.index(j) for j in joints]
        # each arm is a serial branch: every joint's parent is the one before it, the first on the torso
        assert [int(tree.parent[k]) for k in ks[1:]] == ks[:-1]
        # and its support runs down through the torso to the base
        assert tree.ancestors(ks[-1])[: len(ks)] == ks[::-1]
    left_hand = so.frame_jacobian(tree, np.zeros(tree.dof), "left_gripper", "world")
    right = [tree.joint_names.index(f"right_{s}") for s in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
    assert not left_hand[:, right].any()  # the right arm does not move the left hand
    assert set(tree.mimic) and all(j in tree.joint_names for j in tree.mimic)


def test_mimic_joints_are_refused_unless_asked():
    with pytest.raises(so.SoarobotError, match="mimic another joint; pass mimic_independent=True"):
        KinematicTree.from_urdf(erd_path("baxter_description/urdf/baxter.urdf"))


# ---------------------------------------------------------------------------------------------------------
# random trees
# ---------------------------------------------------------------------------------------------------------
def _f(x):
    return " ".join(repr(float(v)) for v in np.atleast_1d(x))


def random_tree_urdf(rng, bodies: int) -> str:
    """A URDF of ``bodies`` links below a root: each hangs from a random earlier link (a branchy tree), by a
    revolute, continuous, prismatic or fixed joint at a random placement, with random axes and full inertias
    (centre of mass and principal axes off the link frame)."""
    out = ['<robot name="random_tree">', '<link name="l0"/>']
    for i in range(1, bodies + 1):
        d = rng.uniform(0.01, 0.5, size=3)
        lo, hi = abs(d[0] - d[1]), d[0] + d[1]
        d[2] = lo + (hi - lo) * rng.uniform(0.05, 0.95)
        out.append(
            f'<link name="l{i}"><inertial><origin xyz="{_f(rng.normal(scale=0.2, size=3))}" '
            f'rpy="{_f(matrix_to_rpy(exp3(rng.normal(size=3))))}"/><mass value="{_f(rng.uniform(0.2, 5.0))}"/>'
            f'<inertia ixx="{_f(d[0])}" ixy="0" ixz="0" iyy="{_f(d[1])}" iyz="0" izz="{_f(d[2])}"/></inertial></link>'
        )
        parent = int(rng.integers(max(0, i - 4), i)) if rng.random() < 0.5 else int(rng.integers(0, i))
        kind = rng.choice(["revolute", "continuous", "prismatic", "fixed"], p=[0.45, 0.15, 0.25, 0.15])
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        limit = '<limit lower="-2" upper="2" effort="100" velocity="10"/>' if kind in ("revolute", "prismatic") else ""
        out.append(
            f'<joint name="j{i}" type="{kind}"><parent link="l{parent}"/><child link="l{i}"/>'
            f'<origin xyz="{_f(rng.normal(scale=0.3, size=3))}" rpy="{_f(rng.uniform(-3, 3, size=3))}"/>'
            f'<axis xyz="{_f(axis)}"/>{limit}</joint>'
        )
    out.append("</robot>")
    return "\n".join(out)


@pytest.mark.parametrize("seed,bodies", [(1, 1), (2, 3), (3, 8), (4, 15), (5, 30), (6, 60), (7, 100), (8, 100)])
def test_random_trees_match_pinocchio(seed, bodies, tmp_path):
    rng = np.random.default_rng(seed)
    for attempt in range(20):  # a tree whose joints are all fixed has nothing to compare: draw again
        text = random_tree_urdf(rng, bodies)
        if any(f'type="{t}"' in text for t in ("revolute", "continuous", "prismatic")):
            break
    path = tmp_path / "random_tree.urdf"
    path.write_text(text)
    tree = load_tree(path)
    worst = compare_with_pinocchio(tree, PinTree(path, tree), rng, samples=2, operators=tree.dof <= 40)
    bad = {k: v for k, v in worst.items() if v > TOL}
    assert not bad, f"seed {seed}, {bodies} bodies ({tree.dof} joints): {bad}"


# ---------------------------------------------------------------------------------------------------------
# the serial chain as a special case
# ---------------------------------------------------------------------------------------------------------
def compare_with_chain(tree: KinematicTree, chain, rng, samples=3):
    assert tree.is_chain() and tree.joint_names == chain.joint_names
    worst = {}

    def record(key, ours, theirs):
        worst[key] = max(worst.get(key, 0.0), rel_err(ours, theirs))

    for _ in range(samples):
        q, v, a, tau = random_tree_state(tree, rng)
        record("rnea", td.inverse_dynamics(tree, q, v, a), so.inverse_dynamics(chain, q, v, a))
        record("crba", td.mass_matrix(tree, q), so.mass_matrix(chain, q))
        record("bias", td.bias_forces(tree, q, v), so.bias_forces(chain, q, v))
        record("gravity", td.gravity_torques(tree, q), so.gravity_torques(chain, q))
        record("aba", td.forward_dynamics(tree, q, v, tau), so.forward_dynamics(chain, q, v, tau))
        record("velocities", td.link_velocities(tree, q, v), so.link_velocities(chain, q, v))
        record("tip_pose", so.frame_pose(tree, q, chain.tip_name), so.tip_pose(chain, q))
        record("tip_jacobian", so.frame_jacobian(tree, q, chain.tip_name), so.jacobian(chain, q))
    return worst


def test_a_serial_urdf_as_a_tree_is_the_chain(rng):
    path = str(so.irb6620_urdf_path())
    worst = compare_with_chain(load_tree(path), so.SerialChain.from_urdf(path), rng)
    assert max(worst.values()) < TOL, worst


@pytest.mark.parametrize("seed", range(6))
def test_random_chains_as_trees_are_the_chain(seed, tmp_path):
    rng = np.random.default_rng(seed)
    chain = random_chain(rng, int(rng.integers(1, 10)))
    path = write_urdf(chain, str(tmp_path / "random.urdf"))
    worst = compare_with_chain(load_tree(path), so.SerialChain.from_urdf(path), rng)
    assert max(worst.values()) < TOL, worst


def test_operator_form_equals_the_recursions_on_a_tree(rng):
    tree = load_tree(erd_path("baxter_description/urdf/baxter.urdf"), mimic=True)
    q, v, _, _ = random_tree_state(tree, rng)
    ops = td.operators(tree, q, v)
    assert rel_err(ops.mass_matrix, td.mass_matrix(tree, q)) < TOL
    assert rel_err(ops.bias, td.bias_forces(tree, q, v)) < TOL
    # Φ is zero between bodies on different branches
    left, right = tree.joint_names.index("left_w2"), tree.joint_names.index("right_w2")
    assert not ops.Phi[6 * left : 6 * left + 6, 6 * right : 6 * right + 6].any()


def test_bad_trees_and_inputs_are_named(tmp_path):
    floating = tmp_path / "floating.urdf"
    floating.write_text(
        '<robot name="f"><link name="a"/><link name="b"/><joint name="free" type="floating">'
        '<parent link="a"/><child link="b"/></joint></robot>'
    )
    with pytest.raises(so.SoarobotError, match="joint 'free' is of type 'floating'"):
        KinematicTree.from_urdf(floating)
    tree = load_tree(erd_path("allegro_hand_description/urdf/allegro_right_hand.urdf"))
    q = np.zeros(tree.dof)
    q[3] = np.nan
    with pytest.raises(so.SoarobotError, match=r"q\[3\] is nan"):
        td.mass_matrix(tree, q)
    with pytest.raises(so.SoarobotError, match="parent"):
        KinematicTree.build(
            name="x",
            joint_names=["a"],
            link_names=["b", "c"],
            parent=[0],
            joint_types=[0],
            axes=[[0, 0, 1]],
            placements=[np.eye(4)],
            masses=[1.0],
            coms=[[0, 0, 0]],
            inertias=[np.eye(3)],
        )


def test_mass_regressor_gives_the_torque_on_a_tree(tmp_path):
    rng = np.random.default_rng(11)
    path = tmp_path / "random_tree.urdf"
    path.write_text(random_tree_urdf(rng, 25))
    tree = load_tree(path)
    pt = PinTree(path, tree)
    for _ in range(2):
        q, v, a, _ = random_tree_state(tree, rng)
        W = td.mass_regressor(tree, q, v, a)
        tau = pin.rnea(pt.model, pt.data, pt.q(q), pt.v(v), pt.v(a))[pt.iv]
        assert rel_err(W @ tree.masses, tau) < TOL
        # Slotine–Li's Y(q, q̇, q̇_r, q̈_r) at q̇_r = q̇ is W (the chain's comparison below checks q̇_r ≠ q̇)
        assert rel_err(td.mass_regressor(tree, q, v, a, qd_ref=v), W) < TOL


def test_mass_regressor_on_a_chain_as_a_tree_is_the_chains(rng):
    path = str(so.irb6620_urdf_path())
    tree, chain = load_tree(path), so.SerialChain.from_urdf(path)
    q, v, a, _ = random_tree_state(tree, rng)
    vr = rng.normal(size=tree.dof)
    assert rel_err(td.mass_regressor(tree, q, v, a, qd_ref=vr), so.mass_regressor(chain, q, v, a, qd_ref=vr)) < TOL


def test_mass_regressor_refuses_a_massless_body():
    tree = KinematicTree.build(
        name="x",
        joint_names=["a", "b"],
        link_names=["base", "one", "two"],
        parent=[-1, 0],
        joint_types=[0, 0],
        axes=[[0, 0, 1], [0, 1, 0]],
        placements=[np.eye(4)] * 2,
        masses=[1.0, 0.0],
        coms=[[0, 0, 0.1]] * 2,
        inertias=[np.eye(3) * 0.01] * 2,
    )
    with pytest.raises(so.SoarobotError, match="body 'two' has no mass"):
        td.mass_regressor(tree, np.zeros(2), np.zeros(2), np.zeros(2))


def test_forward_dynamics_names_a_joint_that_moves_nothing():
    tree = KinematicTree.build(
        name="x",
        joint_names=["a", "b"],
        link_names=["base", "one", "two"],
        parent=[-1, -1],
        joint_types=[0, 0],
        axes=[[0, 0, 1], [0, 1, 0]],
        placements=[np.eye(4)] * 2,
        masses=[1.0, 0.0],
        coms=[[0.1, 0, 0], [0, 0, 0]],
        inertias=[np.eye(3) * 0.01, np.zeros((3, 3))],
    )
    with pytest.raises(so.SoarobotError, match="joint 'b' moves no inertia"):
        td.forward_dynamics(tree, np.zeros(2), np.zeros(2), np.ones(2))
    assert np.isfinite(td.inverse_dynamics(tree, np.zeros(2), np.zeros(2), np.ones(2))).all()


def test_inputs_of_any_kind_are_converted_or_named(rng):
    tree = load_tree(erd_path("allegro_hand_description/urdf/allegro_right_hand.urdf"))
    q, v, a, tau = random_tree_state(tree, rng)
    v32 = v.astype(np.float32)
    assert np.array_equal(
        td.inverse_dynamics(tree, list(q), v32, a[::-1][::-1]), td.inverse_dynamics(tree, q, v32.astype(np.float64), a)
    )
    assert np.array_equal(td.forward_dynamics(tree, q.tolist(), v, tau), td.forward_dynamics(tree, q, v, tau))
    assert np.array_equal(td.mass_matrix(tree, np.asfortranarray(q)), td.mass_matrix(tree, q))
    with pytest.raises(so.SoarobotError, match="qd"):
        td.inverse_dynamics(tree, q, v[:-1], a)
    bad = a.copy()
    bad[2] = np.inf
    with pytest.raises(so.SoarobotError, match=r"qdd\[2\]"):
        td.inverse_dynamics(tree, q, v, bad)
    with pytest.raises(so.SoarobotError, match=r"tau\[0\]"):
        td.forward_dynamics(tree, q, v, np.r_[np.nan, tau[1:]])
