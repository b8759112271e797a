"""Identities between our own algorithms (Featherstone/Pinocchio habit): they must hold to round-off."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import soarobot as so
from helpers import random_chain, random_state, rel_err


def chains():
    return st.builds(
        lambda seed, n: (random_chain(np.random.default_rng(seed), n), np.random.default_rng(seed + 1)),
        st.integers(0, 2**31),
        st.integers(1, 8),
    )


@settings(max_examples=60, deadline=None)
@given(chains())
def test_operator_form_equals_recursions(cr):
    chain, rng = cr
    chain = chain.replace(armature=rng.uniform(0, 1, chain.dof), damping=rng.uniform(0, 1, chain.dof))
    q, v, a = random_state(chain, rng)
    ops = so.operators(chain, q, v)
    assert rel_err(ops.mass_matrix, so.mass_matrix(chain, q)) < 1e-12
    assert rel_err(ops.bias, so.bias_forces(chain, q, v)) < 1e-12
    assert rel_err(ops.jacobian, so.jacobian(chain, q)) < 1e-12
    assert rel_err(ops.velocities.reshape(-1, 6), so.link_velocities(chain, q, v)) < 1e-12
    # τ = 𝓜θ̈ + C (eq. 3.42 on a fixed base)
    assert rel_err(ops.mass_matrix @ a + ops.bias, so.inverse_dynamics(chain, q, v, a)) < 1e-12


@settings(max_examples=60, deadline=None)
@given(chains())
def test_mass_matrix_columns_from_inverse_dynamics(cr):
    chain, rng = cr
    q, v, _ = random_state(chain, rng)
    g = so.inverse_dynamics(chain, q, np.zeros(chain.dof), np.zeros(chain.dof))
    cols = [so.inverse_dynamics(chain, q, np.zeros(chain.dof), e) - g for e in np.eye(chain.dof)]
    assert rel_err(np.column_stack(cols), so.mass_matrix(chain, q)) < 1e-12


@settings(max_examples=60, deadline=None)
@given(chains())
def test_forward_inverse_round_trip(cr):
    chain, rng = cr
    chain = chain.replace(armature=rng.uniform(0, 1, chain.dof), damping=rng.uniform(0, 1, chain.dof))
    q, v, a = random_state(chain, rng)
    tau = so.inverse_dynamics(chain, q, v, a)
    assert rel_err(so.forward_dynamics(chain, q, v, tau), a) < 1e-9
    tau2 = rng.normal(size=chain.dof)
    assert rel_err(so.inverse_dynamics(chain, q, v, so.forward_dynamics(chain, q, v, tau2)), tau2) < 1e-9


@settings(max_examples=40, deadline=None)
@given(chains())
def test_mass_matrix_derivative_is_c_plus_c_transpose(cr):
    """𝓜̇ = C + Cᵀ, so 𝓜̇ − 2C is skew-symmetric (the property Slotine–Li's proof needs)."""
    chain, rng = cr
    q, v, _ = random_state(chain, rng)
    eps = 1e-6
    Mdot = (so.mass_matrix(chain, q + eps * v) - so.mass_matrix(chain, q - eps * v)) / (2 * eps)
    C = so.coriolis_matrix(chain, q, v)
    assert rel_err(C + C.T, Mdot) < 1e-7
    nog = np.zeros(3)
    assert rel_err(C @ v, so.bias_forces(chain, q, v, gravity=nog)) < 1e-12


@settings(max_examples=60, deadline=None)
@given(chains())
def test_kinetic_energy(cr):
    """T = ½ θ̇ᵀ𝓜θ̇ with 𝓜 including the armature (pinned against Pinocchio), and the armature's share is
    ½ Σ a_k θ̇_k² over the rigid links' energy."""
    chain, rng = cr
    chain = chain.replace(armature=rng.uniform(0.1, 1.0, chain.dof))
    q, v, _ = random_state(chain, rng)
    T = so.kinetic_energy(chain, q, v)
    assert abs(0.5 * v @ so.mass_matrix(chain, q) @ v - T) < 1e-12 * max(1.0, T)
    rigid = so.kinetic_energy(chain.replace(armature=np.zeros(chain.dof)), q, v)
    assert abs(T - rigid - 0.5 * chain.armature @ v**2) < 1e-12 * max(1.0, T)


@settings(max_examples=60, deadline=None)
@given(chains(), st.floats(0.1, 5.0))
def test_regressor_and_mass_scaling(cr, k):
    """τ is linear in the link masses (eq. 5.1): W·m = τ, and masses ×k scale τ by k."""
    chain, rng = cr
    q, v, a = random_state(chain, rng)
    tau = so.inverse_dynamics(chain, q, v, a)
    W = so.mass_regressor(chain, q, v, a)
    assert rel_err(W @ chain.masses, tau) < 1e-12
    assert rel_err(so.inverse_dynamics(chain.scaled(k), q, v, a), k * tau) < 1e-12
    assert rel_err(so.mass_regressor(chain.scaled(k), q, v, a), W) < 1e-12
    factors = rng.uniform(0.5, 2.0, chain.dof)
    assert rel_err(so.inverse_dynamics(chain.scaled(factors), q, v, a), W @ (factors * chain.masses)) < 1e-12


@settings(max_examples=40, deadline=None)
@given(chains())
def test_slotine_li_regressor(cr):
    """Y(q, q̇, q̇_r, q̈_r)·m = 𝓜q̈_r + C(q, q̇)q̇_r + g."""
    chain, rng = cr
    q, v, _ = random_state(chain, rng)
    vr, ar = rng.normal(size=chain.dof), rng.normal(size=chain.dof)
    Y = so.mass_regressor(chain, q, v, ar, qd_ref=vr)
    expected = so.mass_matrix(chain, q) @ ar + so.coriolis_matrix(chain, q, v) @ vr + so.gravity_torques(chain, q)
    assert rel_err(Y @ chain.masses, expected) < 1e-12


@settings(max_examples=40, deadline=None)
@given(chains())
def test_velocity_ik_inverts_jacobian_and_tip_acceleration(cr):
    chain, rng = cr
    q, v, a = random_state(chain, rng)
    J = so.jacobian(chain, q)
    Vt = J @ v
    # θ̇ = J⁺V reproduces the tip velocity whenever V is in J's range and J is well-conditioned
    if np.linalg.svd(J, compute_uv=False)[-1] > 0.05:
        assert rel_err(J @ so.velocity_ik(chain, q, Vt), Vt) < 1e-10
    # tip acceleration = J q̈ + J̇ q̇ with J̇ by central differences along the motion
    eps = 1e-6
    Jdot = (so.jacobian(chain, q + eps * v) - so.jacobian(chain, q - eps * v)) / (2 * eps)
    assert rel_err(so.tip_acceleration(chain, q, v, a), J @ a + Jdot @ v) < 1e-7
    # and the O(n) pass equals the operator form: φ_t Φ (H θ̈ + a) plus the tip's centripetal term
    ops = so.operators(chain, q, v, gravity=np.zeros(3))
    n = chain.dof
    Vd = (ops.Phi @ (ops.H @ a + ops.a))[6 * (n - 1) :]
    w = ops.velocities[6 * (n - 1) : 6 * (n - 1) + 3]
    dense = ops.phi_t[:, 6 * (n - 1) :] @ Vd
    dense[3:] += np.cross(w, np.cross(w, ops.tip_offset))
    assert rel_err(so.tip_acceleration(chain, q, v, a), dense) < 1e-12
