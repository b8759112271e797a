"""Control of a kinematic tree (issue 30, item 3) on Baxter from example-robot-data: the MuJoCo plant exported
from the tree (its mass matrix, bias and passive forces, hand sites = the tree's recursions and frames)."""

import warnings

import mujoco
import numpy as np
import pytest

import soarobot as so
from helpers import erd_path
from soarobot.foundation.mujoco_compat import dense_mass_matrix
from soarobot.model.tree import KinematicTree
from soarobot.plant.mujoco import MujocoPlant
from soarobot.recursions import tree_dynamics as td
from soarobot.recursions.frames import frame_pose

BAXTER = "baxter_description/urdf/baxter.urdf"
TOL = 1e-10  # relative to the largest entry


@pytest.fixture(scope="module")
def baxter() -> KinematicTree:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", so.SoarobotWarning)
        return KinematicTree.from_urdf(erd_path(BAXTER), mimic_independent=True)


def random_state(tree, rng):
    lo = np.where(np.isfinite(tree.lower), tree.lower, -np.pi)
    hi = np.where(np.isfinite(tree.upper), tree.upper, np.pi)
    return rng.uniform(lo, hi), rng.uniform(-1.0, 1.0, tree.dof)


def test_mujoco_plant_of_a_tree_is_the_tree(baxter):
    plant = MujocoPlant.from_chain(baxter)
    m, d = plant.m, plant.d
    assert (m.nq, m.nv, m.nu) == (19, 19, 19)
    assert [m.joint(i).name for i in range(m.njnt)] == list(baxter.joint_names)
    assert np.isinf(plant.limits).all()  # a tree carries no effort limits
    rng = np.random.default_rng(30)
    worst = {"M": 0.0, "bias": 0.0, "passive": 0.0, "site": 0.0}
    for _ in range(5):
        q, qd = random_state(baxter, rng)
        plant.reset(q, qd)  # mj_forward at (q, q̇)
        M, Ms = dense_mass_matrix(m, d), td.mass_matrix(baxter, q)
        # the tree's bias includes the URDF damping ⊙ q̇, which MuJoCo keeps in qfrc_passive
        bias = td.bias_forces(baxter, q, qd) - baxter.damping * qd
        worst["M"] = max(worst["M"], np.abs(M - Ms).max() / np.abs(Ms).max())
        worst["bias"] = max(worst["bias"], np.abs(d.qfrc_bias - bias).max() / np.abs(bias).max())
        worst["passive"] = max(worst["passive"], np.abs(d.qfrc_passive + baxter.damping * qd).max())
        for hand in ("left_gripper", "right_gripper"):
            site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, hand)
            T = frame_pose(baxter, q, hand)
            err = max(np.abs(d.site_xpos[site] - T[:3, 3]).max(), np.abs(d.site_xmat[site] - T[:3, :3].ravel()).max())
            worst["site"] = max(worst["site"], err)
    assert max(worst.values()) < TOL, worst
