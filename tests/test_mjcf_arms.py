"""MJCF input: every serial arm of robosuite and robosuite-models read through MuJoCo's compiled model, and
SOA equal to MuJoCo's mj_rne, mj_fullM and forward dynamics on that same MJCF; the other way round, SOA's URDF
export of the chain read from the MJCF, in Pinocchio, equal to MuJoCo too."""

from __future__ import annotations

import os

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from helpers import mjcf_arms

import soarobot as so
from soarobot.recursions.export import urdf_string
from soarobot.recursions.validate import pinocchio_model

ARMS = mjcf_arms()
TOL = 1e-9


def _rel(a, b) -> float:
    return float(np.abs(np.asarray(a) - b).max() / max(np.abs(b).max(), 1.0))


def test_the_arms_are_there():
    names = {n.split("-")[0] for n, _ in ARMS}
    missing = {"robosuite", "robosuite_models"} - names
    if missing and not os.environ.get("CI"):
        pytest.skip(
            f"{sorted(missing)} not found (robosuite: set SOAROBOT_ROBOSUITE_ASSETS to its unpacked "
            "models/assets, as .ci/run does; robosuite-models: pip install '.[test]')"
        )
    assert not missing and len(ARMS) == 11


class _Mujoco:
    """The MJCF in MuJoCo with the chain's joints addressed by name; constraints off (joint limits and
    friction loss are constraints, which SOA's forward dynamics leaves out)."""

    def __init__(self, path, chain):
        self.m = mujoco.MjModel.from_xml_path(path)
        self.m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        self.d = mujoco.MjData(self.m)
        self.dof = [self.m.jnt_dofadr[self.m.joint(j).id] for j in chain.joint_names]
        self.qpos = [self.m.jnt_qposadr[self.m.joint(j).id] for j in chain.joint_names]
        assert self.m.nv == chain.dof

    def set(self, q, qd):
        self.d.qpos[self.qpos], self.d.qvel[self.dof] = q, qd
        mujoco.mj_forward(self.m, self.d)

    def rne(self, q, qd, qdd):
        self.set(q, qd)
        self.d.qacc[self.dof] = qdd
        out = np.zeros(self.m.nv)
        mujoco.mj_rne(self.m, self.d, 1, out)  # M(q) q̈ + c: no armature, no passive force
        return out[self.dof]

    def full_m(self, q):
        self.set(q, np.zeros(len(q)))
        M = np.zeros((self.m.nv, self.m.nv))
        mujoco.mj_fullM(self.m, self.d, M)  # MuJoCo 3.5 and later: (model, data, dst)
        return M[np.ix_(self.dof, self.dof)]

    def qacc(self, q, qd, tau):
        self.d.qfrc_applied[self.dof] = tau
        self.set(q, qd)
        self.d.qfrc_applied[:] = 0
        return self.d.qacc[self.dof].copy()


def _states(chain, rng, count=4):
    lo = np.where(np.isfinite(chain.lower), chain.lower, -np.pi)
    hi = np.where(np.isfinite(chain.upper), chain.upper, np.pi)
    for _ in range(count):
        yield rng.uniform(lo, hi), rng.normal(size=chain.dof), rng.normal(size=chain.dof)


@pytest.mark.parametrize("name,path", ARMS, ids=[n for n, _ in ARMS])
def test_soa_equals_mujoco_on_the_same_mjcf(name, path):
    chain = so.load_robot(path)
    mj = _Mujoco(path, chain)
    worst = 0.0
    for q, qd, qdd in _states(chain, np.random.default_rng(7)):
        tau = so.inverse_dynamics(chain, q, qd, qdd)
        worst = max(worst, _rel(tau, mj.rne(q, qd, qdd) + chain.armature * qdd + chain.damping * qd))
        worst = max(worst, _rel(so.mass_matrix(chain, q), mj.full_m(q)))
        worst = max(worst, _rel(so.forward_dynamics(chain, q, qd, tau), mj.qacc(q, qd, tau)))
    assert worst < TOL, (name, worst)


@pytest.mark.parametrize("name,path", ARMS, ids=[n for n, _ in ARMS])
def test_the_urdf_export_in_pinocchio_equals_mujoco(name, path, tmp_path):
    chain = so.load_robot(path)
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(urdf_string(chain))
    pm, config = pinocchio_model(str(urdf), chain)
    pd = pm.createData()
    mj = _Mujoco(path, chain)
    worst = 0.0
    for q, qd, qdd in _states(chain, np.random.default_rng(8)):
        x = config(q)
        tau = pin.rnea(pm, pd, x, qd, qdd) + chain.damping * qd
        worst = max(worst, _rel(tau, mj.rne(q, qd, qdd) + chain.armature * qdd + chain.damping * qd))
        M = pin.crba(pm, pd, x)
        worst = max(worst, _rel(np.triu(M) + np.triu(M, 1).T, mj.full_m(q)))
        worst = max(worst, _rel(pin.aba(pm, pd, x, qd, tau - chain.damping * qd), mj.qacc(q, qd, tau)))
    assert worst < TOL, (name, worst)
