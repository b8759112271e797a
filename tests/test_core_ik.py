"""The compiled inverse kinematics: its damped least-squares step against the SVD pseudo-inverse, convergence
on real arms, and the joint-space ellipse built with it against the same quantities computed with numpy."""

import numpy as np
import pytest

import soarobot as so
import soarobot.recursions.ik  # noqa: F401 (for so.recursions.ik)
import soarobot.simulation.scenario  # noqa: F401 (for so.simulation.scenario)
from soarobot.recursions.dynamics import tip_acceleration
from soarobot.recursions.ik import DAMPING_MAX, SIGMA_MIN, damped_pinv
from soarobot.recursions.ik import damped_solve as _damped_solve
from soarobot.recursions.ik import smallest_singular_value as _smallest_singular_value

from helpers import ERD_ARMS, erd_path


def _matrix(rng, m, n, smallest):
    """An m×n matrix with singular values in [0.05, 3] and the smallest one set to ``smallest``."""
    U, _ = np.linalg.qr(rng.standard_normal((m, m)))
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    k = min(m, n)
    s = np.sort(rng.uniform(0.05, 3.0, k))[::-1]
    s[-1] = smallest
    S = np.zeros((m, n))
    S[:k, :k] = np.diag(s)
    return U @ S @ V.T


@pytest.mark.parametrize("m, n", [(6, 6), (6, 7), (3, 6), (6, 5), (6, 2), (3, 2)])
@pytest.mark.parametrize("smallest", [1.0, 0.0101, 5e-3, 1e-4, 1e-9, 0.0])
def test_damped_step_is_the_damped_pseudo_inverse(m, n, smallest):
    """Undamped (σ_min ≥ 0.01), in the damped band and at an exact singularity, for the rows of a 6-row J
    from r0 on (position-only IK uses the last three)."""
    rng = np.random.default_rng(100 * m + n)
    for _ in range(20):
        Jr = _matrix(rng, m, n, smallest)
        r0 = 6 - m
        J = np.vstack([rng.standard_normal((r0, n)), Jr])
        e = np.concatenate([rng.standard_normal(r0), rng.standard_normal(m)])
        dq = np.empty(n)
        _damped_solve(J, r0, e, SIGMA_MIN, DAMPING_MAX, dq)
        ref = damped_pinv(Jr) @ e[r0:]
        assert np.abs(dq - ref).max() < 1e-9 * max(1.0, np.abs(ref).max())
        assert abs(_smallest_singular_value(np.ascontiguousarray(Jr)) - np.linalg.svd(Jr)[1].min()) < 1e-7


@pytest.mark.parametrize("name, rel, tip", [a for a in ERD_ARMS if a[0] in ("ur5", "panda", "kinova", "z1")])
def test_ik_reaches_poses_of_real_arms(name, rel, tip):
    chain = so.SerialChain.from_urdf(erd_path(rel), tip_link=tip)
    rng = np.random.default_rng(7)
    lo, hi = np.maximum(chain.lower, -np.pi), np.minimum(chain.upper, np.pi)
    reached = 0
    while reached < 10:
        q_goal = lo + (hi - lo) * rng.uniform(0.2, 0.8, chain.dof)
        if np.linalg.svd(so.jacobian(chain, q_goal))[1].min() < 0.05:
            continue  # near a singularity the damped steps converge only linearly (and may not reach 1e-10)
        reached += 1
        T = so.tip_pose(chain, q_goal)
        q = so.inverse_kinematics(chain, T, q0=np.clip(q_goal + rng.uniform(-0.15, 0.15, chain.dof), lo, hi))
        assert np.abs(so.recursions.ik.pose_error(so.tip_pose(chain, q), T)).max() < 1e-10
        assert np.all(q >= chain.lower) and np.all(q <= chain.upper)
        p_only = so.inverse_kinematics(chain, T, q0=np.clip(q_goal + 0.1, lo, hi), position_only=True)
        assert np.abs(so.tip_pose(chain, p_only)[:3, 3] - T[:3, 3]).max() < 1e-10


def test_ik_refuses_a_target_that_is_not_a_transform(irb):
    T = so.tip_pose(irb, np.full(6, 0.2))
    T[:3, :3] *= 1.01
    with pytest.raises(so.SoarobotError, match=r"T_target\[:3, :3\] is not a rotation"):
        so.inverse_kinematics(irb, T)
    q = so.inverse_kinematics(irb, T, position_only=True)  # the rotation is not used then
    assert np.abs(so.tip_pose(irb, q)[:3, 3] - T[:3, 3]).max() < 1e-10


def test_ellipse_grid_matches_numpy(irb):
    """Every grid point: the IK solution's tip on the path, q̇ = J⁺[0; ṗ] and q̈ = J⁺([0; p̈] − J̇q̇) with numpy's
    SVD pseudo-inverse and the public tip acceleration."""
    e = so.simulation.scenario.make_trajectory("ellipse", irb, 4.0)
    P, Pd, Pdd = e._cartesian(e._t)
    for k in range(0, len(e._t), 7):
        q, qd, qdd = e._Q[k], e._Qd[k], e._Qdd[k]
        T = so.tip_pose(irb, q)
        assert np.abs(T[:3, 3] - P[k]).max() < 1e-10 and np.abs(T[:3, :3] - e.orientation).max() < 1e-10
        Jp = np.linalg.pinv(so.jacobian(irb, q))
        assert np.allclose(qd, Jp @ np.concatenate([np.zeros(3), Pd[k]]), rtol=0, atol=1e-10)
        ref = Jp @ (np.concatenate([np.zeros(3), Pdd[k]]) - tip_acceleration(irb, q, qd, np.zeros(6)))
        assert np.allclose(qdd, ref, rtol=0, atol=1e-9)
