"""The tip force F_t of eq. 3.42 in inverse and forward dynamics and the regressors, against Pinocchio's fext.

F_t is the force the tip exerts on its environment (eq. 3.42 adds 𝒥ᵀF_t to the joint torques); Pinocchio's
``fext`` is the force the environment exerts on a joint's body, in that joint's frame at its origin,
linear-first: −F_t moved from the tip's origin to the last joint's and turned into its axes.
"""

import numpy as np
import pinocchio as pin
import pytest

import soarobot as so
import soarobot.model.spatial  # noqa: F401 (for so.model.spatial)
from helpers import ERD_ARMS, erd_arm, pin_model, pin_q, random_state, rel_err

TOL = 1e-12


def pinocchio_fext(model, data, qp, fid, f_tip):
    """Pinocchio's fext for the tip force F_t = [n; f] (world axes, tip origin) of eq. 3.42."""
    pin.framesForwardKinematics(model, data, qp)
    j = model.frames[fid].parentJoint
    p_t, oMj = data.oMf[fid].translation, data.oMi[j]
    n_env, f_env = -f_tip[:3], -f_tip[3:]
    n_j = n_env + np.cross(p_t - oMj.translation, f_env)  # the moment moved from the tip to the joint origin
    local = np.concatenate([oMj.rotation.T @ n_j, oMj.rotation.T @ f_env])
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    fext[j] = pin.Force(so.model.spatial.to_pinocchio_order(local))
    return fext


def arms():
    yield "irb6620", so.load_irb6620(), so.irb6620_urdf_path()
    for name, rel, tip in ERD_ARMS:
        chain, _, _, _ = erd_arm(name, rel, tip)
        from helpers import erd_path

        yield name, chain, erd_path(rel)


@pytest.mark.parametrize("name", ["irb6620"] + [a[0] for a in ERD_ARMS])
def test_inverse_dynamics_with_tip_force_equals_pinocchio_rnea_with_fext(name):
    chain, path = next((c, p) for n, c, p in arms() if n == name)
    model, fid = pin_model(path, chain)
    data = model.createData()
    rng = np.random.default_rng(28)
    worst = 0.0
    for _ in range(4):
        q, v, a = random_state(chain, rng)
        F = rng.normal(scale=[20, 20, 20, 200, 200, 200])
        qp = pin_q(model, q)
        theirs = pin.rnea(model, data, qp, v, a, pinocchio_fext(model, data, qp, fid, F)) + chain.damping * v
        ours = so.inverse_dynamics(chain, q, v, a, f_tip=F)
        # the tip force's share must be well above rounding, so the test sees a wrong sign or point
        assert np.abs(ours - so.inverse_dynamics(chain, q, v, a)).max() > 1e-3 * np.abs(ours).max()
        worst = max(worst, np.abs(ours - theirs).max() / max(1.0, np.abs(theirs).max()))
    assert worst < TOL, f"{name}: {worst:.2e}"


def test_tip_force_torques_are_the_jacobian_transpose():
    chain = so.load_irb6620()
    rng = np.random.default_rng(1)
    q = rng.uniform(-1, 1, chain.dof)
    F = rng.normal(size=6) * 100
    assert rel_err(so.tip_force_torques(chain, q, F), so.jacobian(chain, q).T @ F) < 1e-13


def test_forward_dynamics_inverts_inverse_dynamics_with_the_same_tip_force():
    chain = so.load_irb6620()
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, v, a = random_state(chain, rng)
        F = rng.normal(size=6) * 300
        tau = so.inverse_dynamics(chain, q, v, a, f_tip=F)
        assert np.abs(so.forward_dynamics(chain, q, v, tau, f_tip=F) - a).max() < 1e-9
        # without the force the same torque gives another acceleration: the argument is read
        assert np.abs(so.forward_dynamics(chain, q, v, tau) - a).max() > 1e-3


def test_regressors_with_tip_force_add_up_to_inverse_dynamics():
    from soarobot.recursions.regressors import parameter_vector, regressor

    chain = so.load_irb6620()
    rng = np.random.default_rng(3)
    q, v, a = random_state(chain, rng)
    F = rng.normal(size=6) * 300
    tau = so.inverse_dynamics(chain, q, v, a, f_tip=F)
    W, tau_t = so.mass_regressor(chain, q, v, a, f_tip=F)
    assert rel_err(W @ chain.masses + tau_t, tau - chain.armature * a - chain.damping * v) < 1e-12
    Y, tau_t = regressor(chain, q, v, a, friction=True, armature=True, f_tip=F)
    pi = parameter_vector(chain, friction=True, armature=True)
    coulomb = chain.friction * np.sign(v)
    assert rel_err(Y @ pi + tau_t, tau + coulomb) < 1e-12


def test_constant_tip_force_at_rest_is_gravity_plus_jacobian_transpose():
    chain = so.load_irb6620()
    q = np.array([0.3, -0.4, 0.5, 0.2, -0.6, 0.1])
    F = np.array([5.0, -3.0, 2.0, 100.0, -50.0, 400.0])
    z = np.zeros(6)
    assert (
        rel_err(
            so.inverse_dynamics(chain, q, z, z, f_tip=F), so.gravity_torques(chain, q) + so.jacobian(chain, q).T @ F
        )
        < 1e-13
    )


def test_bad_tip_force_is_named():
    chain = so.load_irb6620()
    with pytest.raises(so.SoarobotError, match="f_tip"):
        so.inverse_dynamics(chain, np.zeros(6), np.zeros(6), np.zeros(6), f_tip=[1.0, 2.0])
    with pytest.raises(so.SoarobotError, match="f_tip"):
        so.forward_dynamics(chain, np.zeros(6), np.zeros(6), np.zeros(6), f_tip=[np.nan] * 6)
