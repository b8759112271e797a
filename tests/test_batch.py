"""Batched dynamics against the single calls, and the input checks of the lean single-call path."""

from __future__ import annotations

import numpy as np
import pytest

import soarobot as so
from soarobot.recursions.dynamics import forward_dynamics_batch, inverse_dynamics_batch, mass_matrix_batch
from helpers import random_chain, random_state


def _chain_with_joint_terms(rng, n):
    c = random_chain(rng, n)
    return c.replace(armature=rng.uniform(0.0, 0.5, n), damping=rng.uniform(0.0, 2.0, n))


def _states(chain, rng, N):
    rows = [random_state(chain, rng) for _ in range(N)]
    return tuple(np.array([r[i] for r in rows]) for i in range(3))


@pytest.mark.parametrize("n", [1, 2, 7, 13])
def test_batches_equal_single_calls(n):
    rng = np.random.default_rng(100 + n)
    chain = _chain_with_joint_terms(rng, n)
    Q, QD, QDD = _states(chain, rng, 25)
    g = rng.normal(size=3)
    tau = inverse_dynamics_batch(chain, Q, QD, QDD, gravity=g)
    M = mass_matrix_batch(chain, Q)
    acc = forward_dynamics_batch(chain, Q, QD, tau, gravity=g)
    assert tau.shape == (25, n) and M.shape == (25, n, n) and acc.shape == (25, n)
    for i in range(25):
        # the same kernel runs per row, so the results are the same to the last bit
        np.testing.assert_array_equal(tau[i], so.inverse_dynamics(chain, Q[i], QD[i], QDD[i], gravity=g))
        np.testing.assert_array_equal(M[i], so.mass_matrix(chain, Q[i]))
        np.testing.assert_array_equal(acc[i], so.forward_dynamics(chain, Q[i], QD[i], tau[i], gravity=g))
    # forward dynamics undoes inverse dynamics row by row
    assert np.abs(acc - QDD).max() < 1e-9 * max(1.0, np.abs(QDD).max())


def test_batch_default_gravity_and_lists():
    rng = np.random.default_rng(7)
    chain = random_chain(rng, 4)
    Q, QD, QDD = _states(chain, rng, 3)
    tau = inverse_dynamics_batch(chain, Q.tolist(), QD.tolist(), QDD.tolist())
    for i in range(3):
        np.testing.assert_array_equal(tau[i], so.inverse_dynamics(chain, Q[i], QD[i], QDD[i]))


def test_batch_of_one_row_and_non_contiguous_input():
    rng = np.random.default_rng(8)
    chain = random_chain(rng, 5)
    Q, QD, QDD = _states(chain, rng, 6)
    wide = np.zeros((6, 10))
    wide[:, ::2] = Q  # a strided view: columns 0, 2, 4, ...
    M = mass_matrix_batch(chain, wide[:, ::2])
    np.testing.assert_array_equal(M, mass_matrix_batch(chain, Q))
    one = forward_dynamics_batch(chain, Q[:1], QD[:1], QDD[:1])
    np.testing.assert_array_equal(one[0], so.forward_dynamics(chain, Q[0], QD[0], QDD[0]))


def test_batch_errors_name_the_input():
    rng = np.random.default_rng(9)
    chain = random_chain(rng, 3)
    Q, QD, QDD = _states(chain, rng, 4)
    with pytest.raises(so.SoarobotError, match=r"QD must have shape \(N, 3\)"):
        inverse_dynamics_batch(chain, Q, QD[:, :2], QDD)
    with pytest.raises(so.SoarobotError, match="same number of rows.*Q 4, QD 4, QDD 3"):
        inverse_dynamics_batch(chain, Q, QD, QDD[:3])
    bad = QD.copy()
    bad[2, 1] = np.nan
    with pytest.raises(so.SoarobotError, match=r"QD\[2, 1\] is nan"):
        forward_dynamics_batch(chain, Q, bad, QDD)
    with pytest.raises(so.SoarobotError, match=r"Q must have shape \(N, 3\)"):
        mass_matrix_batch(chain, Q[0])


@pytest.mark.parametrize(
    "call, names",
    [
        (lambda c, q, qd, qdd: so.inverse_dynamics(c, q, qd, qdd), ("q", "qd", "qdd")),
        (lambda c, q, qd, qdd: so.forward_dynamics(c, q, qd, qdd), ("q", "qd", "tau")),
        (lambda c, q, qd, qdd: so.mass_regressor(c, q, qd, qdd), ("q", "qd", "qdd")),
        (lambda c, q, qd, qdd: so.mass_regressor(c, q, qd, qdd, qd_ref=qd), ("q", "qd", "qdd")),
    ],
)
def test_single_calls_name_the_bad_entry(call, names):
    """The finiteness check runs inside the kernels; the error still names the argument and the entry."""
    rng = np.random.default_rng(10)
    chain = random_chain(rng, 4)
    state = list(random_state(chain, rng))
    for which, name in enumerate(names):
        args = [s.copy() for s in state]
        args[which][3] = np.inf
        with pytest.raises(so.SoarobotError, match=rf"^{name}\[3\] is inf"):
            call(chain, *args)
        args = [s.copy() for s in state]
        args[which] = args[which][:3]
        with pytest.raises(so.SoarobotError, match=rf"^{name} must have shape \(4,\), got \(3,\)"):
            call(chain, *args)


def test_single_calls_check_q_alone_and_reference_velocity():
    rng = np.random.default_rng(11)
    chain = random_chain(rng, 4)
    q, qd, qdd = random_state(chain, rng)
    for f in (so.mass_matrix, so.jacobian):
        with pytest.raises(so.SoarobotError, match=r"^q\[0\] is nan"):
            f(chain, np.r_[np.nan, q[1:]])
        with pytest.raises(so.SoarobotError, match=r"^q must have shape \(4,\), got \(2, 4\)"):
            f(chain, np.stack([q, q]))
    with pytest.raises(so.SoarobotError, match=r"^qd_ref\[1\] is nan"):
        so.mass_regressor(chain, q, qd, qdd, qd_ref=np.r_[0.0, np.nan, 0.0, 0.0])
    with pytest.raises(so.SoarobotError, match=r"^gravity must have shape \(3,\)"):
        so.bias_forces(chain, q, qd, gravity=[0.0, -9.81])


def test_single_calls_accept_lists_integers_and_strided_views():
    rng = np.random.default_rng(12)
    chain = random_chain(rng, 3)
    q, qd, qdd = random_state(chain, rng)
    ref = so.inverse_dynamics(chain, q, qd, qdd)
    wide = np.zeros(6)
    wide[::2] = qd
    np.testing.assert_array_equal(so.inverse_dynamics(chain, q.tolist(), wide[::2], qdd), ref)
    np.testing.assert_array_equal(so.mass_matrix(chain, [0, 0, 0]), so.mass_matrix(chain, np.zeros(3)))
    # the kernels never write into their inputs (bias_forces shares a zero vector between calls)
    before = [a.copy() for a in (q, qd, qdd)]
    so.bias_forces(chain, q, qd)
    so.gravity_torques(chain, q)
    so.forward_dynamics(chain, q, qd, qdd)
    for a, b in zip((q, qd, qdd), before):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(so.bias_forces(chain, q, qd), so.inverse_dynamics(chain, q, qd, np.zeros(3)))
    np.testing.assert_array_equal(so.gravity_torques(chain, q), so.inverse_dynamics(chain, q, np.zeros(3), np.zeros(3)))


def test_single_calls_refuse_a_scalar_for_a_one_joint_chain():
    chain = random_chain(np.random.default_rng(13), 1)
    with pytest.raises(so.SoarobotError, match=r"^q must have shape \(1,\), got \(\)"):
        so.inverse_dynamics(chain, 0.5, [0.0], [0.0])
    with pytest.raises(so.SoarobotError, match=r"^q must have shape \(1,\), got \(\)"):
        so.mass_matrix(chain, 0.5)
