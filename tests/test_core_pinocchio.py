"""SOA = Pinocchio: kinematics and dynamics on every serial arm of example-robot-data and on random chains.

Pinocchio reads the same URDF (pin.buildModelFromUrdf, no root joint). Tolerance: max relative error 1e-9.
"""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import soarobot as so
import soarobot.model.spatial  # noqa: F401 (for so.model.spatial)
from helpers import ERD_ARMS, chain_and_pin, erd_arm, erd_path, pin_model, pin_q, random_chain, random_state, rel_err

TOL = 1e-9


def compare_with_pinocchio(chain, model, tip_frame, rng, samples=4):
    """Every public algorithm against its Pinocchio counterpart at random states; returns the worst errors."""
    data = model.createData()
    worst = {}

    def record(key, ours, theirs):
        worst[key] = max(worst.get(key, 0.0), rel_err(ours, theirs))

    for _ in range(samples):
        q, v, a = random_state(chain, rng)
        qp = pin_q(model, q)
        tau = rng.normal(scale=5.0, size=chain.dof)
        damp = chain.damping * v  # Pinocchio does not apply URDF damping; we do
        record("inverse_dynamics", so.inverse_dynamics(chain, q, v, a), pin.rnea(model, data, qp, v, a) + damp)
        Mp = pin.crba(model, data, qp)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        record("mass_matrix", so.mass_matrix(chain, q), Mp)
        record("bias_forces", so.bias_forces(chain, q, v), pin.nonLinearEffects(model, data, qp, v) + damp)
        record("gravity_torques", so.gravity_torques(chain, q), pin.computeGeneralizedGravity(model, data, qp))
        record("forward_dynamics", so.forward_dynamics(chain, q, v, tau), pin.aba(model, data, qp, v, tau - damp))
        record(
            "mass_regressor",
            so.mass_regressor(chain, q, v, a) @ chain.masses,
            pin.rnea(model, data, qp, v, a) - chain.armature * a,
        )
        pin.computeJointJacobians(model, data, qp)
        pin.framesForwardKinematics(model, data, qp)
        Jp = pin.getFrameJacobian(model, data, tip_frame, pin.LOCAL_WORLD_ALIGNED).reshape(6, -1)
        record("jacobian", so.jacobian(chain, q), so.model.spatial.from_pinocchio_order(Jp))
        kin = so.forward_kinematics(chain, q)
        record("tip_pose", kin.tip, data.oMf[tip_frame].homogeneous)
        for k in range(chain.dof):
            record("link_poses", kin.link_transform(k), data.oMi[k + 1].homogeneous)
        # spatial velocities: Pinocchio's LOCAL_WORLD_ALIGNED link velocity is [v; ω] of the joint origin
        pin.forwardKinematics(model, data, qp, v)
        V = so.link_velocities(chain, q, v)
        for k in range(chain.dof):
            vp = pin.getVelocity(model, data, k + 1, pin.LOCAL_WORLD_ALIGNED).vector
            record("link_velocities", V[k], so.model.spatial.from_pinocchio_order(vp))
        ops = so.operators(chain, q, v)
        record("operator_mass_matrix", ops.mass_matrix, Mp)
        record("operator_bias", ops.bias, pin.nonLinearEffects(model, data, qp, v) + damp)
        record("operator_jacobian", ops.jacobian, so.model.spatial.from_pinocchio_order(Jp))
        record("operator_velocities", ops.velocities.reshape(-1, 6), V)
    return worst


@pytest.mark.parametrize("name,rel,tip", ERD_ARMS, ids=[a[0] for a in ERD_ARMS])
def test_example_robot_data_arm_matches_pinocchio(name, rel, tip):
    chain, model, fid, rng = erd_arm(name, rel, tip)
    assert model.nv == chain.dof
    worst = compare_with_pinocchio(chain, model, fid, rng)
    bad = {k: v for k, v in worst.items() if v > TOL}
    assert not bad, f"{name}: {bad}"


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 9))
def test_random_chain_matches_pinocchio(seed, n, tmp_path):
    rng = np.random.default_rng(seed)
    chain = random_chain(rng, n)
    model, fid = chain_and_pin(chain, tmp_path)
    worst = compare_with_pinocchio(chain, model, fid, rng, samples=1)
    bad = {k: v for k, v in worst.items() if v > TOL}
    assert not bad, f"joints {''.join('RP'[t] for t in chain.joint_types)}: {bad}"


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 9))
def test_random_chain_about_coordinate_axes_matches_pinocchio(seed, n, tmp_path):
    """Joints about ±x, ±y, ±z of their frames, which the link poses turn by two columns (kinematics._KIND),
    with and without a rotation in their placement."""
    rng = np.random.default_rng(seed)
    chain = random_chain(rng, n, coordinate_axes=True)
    model, fid = chain_and_pin(chain, tmp_path)
    worst = compare_with_pinocchio(chain, model, fid, rng, samples=1)
    bad = {k: v for k, v in worst.items() if v > TOL}
    assert not bad, f"joints {''.join('RP'[t] for t in chain.joint_types)}, axes {chain.axes.tolist()}: {bad}"


def test_link_poses_about_coordinate_axes_equal_the_general_formula():
    """_poses on joints about ±e_a (two columns turned) against the same model marked general (Rodrigues
    folded into the placement): both signs, placements with and without a rotation, prismatic joints between."""
    from soarobot.recursions.kinematics import _KIND, compiled_model
    from soarobot.recursions.kinematics import poses as _poses

    rng = np.random.default_rng(11)
    chain = random_chain(rng, 9, prismatic_share=0.25, coordinate_axes=True)
    L = compiled_model(chain)
    kinds = L[:-1, _KIND]
    assert (
        (kinds % 6 >= 3).any()
        and ((kinds >= 0) & (kinds % 6 < 3)).any()
        and (kinds >= 6).any()
        and ((kinds >= 0) & (kinds < 6)).any()
    )
    general = L.copy()
    general[:, _KIND] = -1.0
    for _ in range(50):
        q = rng.uniform(-4.0, 4.0, chain.dof)
        got = [np.empty((9, 3, 3)), np.empty((9, 3)), np.empty((9, 3))]
        want = [np.empty((9, 3, 3)), np.empty((9, 3)), np.empty((9, 3))]
        _poses(L, q, *got)
        _poses(general, q, *want)
        for a, b in zip(got, want):
            assert np.abs(a - b).max() < 1e-14


def test_armature_matches_pinocchio(tmp_path):
    rng = np.random.default_rng(7)
    chain = random_chain(rng, 6).replace(armature=rng.uniform(0.1, 2.0, 6))
    model, fid = chain_and_pin(chain, tmp_path)
    worst = compare_with_pinocchio(chain, model, fid, rng)
    assert max(worst.values()) < TOL, worst


def test_regressor_against_pinocchio_joint_torque_regressor():
    """Our mass regressor is Pinocchio's 10-parameter regressor with each link's parameters per kilogram."""
    path = erd_path("ur_description/urdf/ur5_robot.urdf")
    chain = so.SerialChain.from_urdf(path)
    model, _ = pin_model(path, chain)
    data = model.createData()
    rng = np.random.default_rng(3)
    pi = np.concatenate([model.inertias[k + 1].toDynamicParameters() for k in range(chain.dof)])
    for _ in range(3):
        q, v, a = random_state(chain, rng)
        Y10 = pin.computeJointTorqueRegressor(model, data, q, v, a)
        np.testing.assert_allclose(Y10 @ pi, pin.rnea(model, data, q, v, a), atol=1e-9)
        reduced = np.column_stack(
            [Y10[:, 10 * k : 10 * k + 10] @ pi[10 * k : 10 * k + 10] / pi[10 * k] for k in range(chain.dof)]
        )
        assert rel_err(so.mass_regressor(chain, q, v, a), reduced) < TOL
    # our parameter order is Pinocchio's
    np.testing.assert_allclose(chain.inertial_parameters().reshape(-1), pi, rtol=1e-12, atol=1e-12)
