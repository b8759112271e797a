"""Trajectories: analytic derivatives, the SOA-resolved tip ellipse, and refusal of trajectories a robot cannot follow."""

import numpy as np
import pytest

import soarobot as so
from soarobot.trajectories import JointSine, Quintic, TipEllipse, _hermite5, check_trajectory

Q0 = [0.0, 0.3, -0.3, 0.0, 0.6, 0.0]


@pytest.fixture(scope="module")
def irb():
    return so.load_irb6620()


@pytest.fixture(scope="module")
def ellipse(irb):
    return TipEllipse(irb, Q0, [0.3, 0.2], period=4.0, duration=2.0)


def _central(traj, t, h=1e-5):
    qp, qdp, _ = traj.sample(t + h)
    qm, qdm, _ = traj.sample(t - h)
    return (qp - qm) / (2 * h), (qdp - qdm) / (2 * h)


def test_joint_sine_values_and_derivatives():
    traj = JointSine(Q0, [0.5, 0.4, 0.4, 0.8, 0.6, 1.0], 0.25, phase=[0, 0.1, 0.2, 0.3, 0.4, 0.5])
    t = np.linspace(0.1, 7.9, 37)
    q, qd, qdd = traj.sample(t)
    assert np.allclose(q[:, 5], 1.0 * np.sin(2 * np.pi * 0.25 * t + 0.5), atol=1e-15)
    dq, dqd = _central(traj, t)
    assert np.abs(dq - qd).max() < 1e-8
    assert np.abs(dqd - qdd).max() < 1e-8
    q0, qd0, _ = traj.evaluate(0.0)
    assert np.allclose(q0, Q0 + 0.5 * np.sin([0, 0.1, 0.2, 0.3, 0.4, 0.5]) * [1, .8, .8, 1.6, 1.2, 2], atol=1e-15)


def test_quintic_rest_to_rest():
    a, b = np.array([0.0, 0.5, -1.0]), np.array([1.0, -0.5, 2.0])
    traj = Quintic(a, b, duration=2.0, t0=0.5)
    q, qd, qdd = traj.sample(np.array([0.0, 0.5, 1.5, 2.5, 3.0]))
    assert np.allclose(q[[0, 1]], a) and np.allclose(q[[3, 4]], b)
    assert np.allclose(q[2], (a + b) / 2)
    assert np.abs(qd[[0, 1, 3, 4]]).max() < 1e-15 and np.abs(qdd[[0, 1, 3, 4]]).max() < 1e-12
    assert np.allclose(qd[2], 1.875 * (b - a) / 2.0)  # peak speed 15/8 · Δq/T at mid-move
    t = np.linspace(0.6, 2.4, 19)
    dq, dqd = _central(traj, t)
    assert np.abs(dq - traj.sample(t)[1]).max() < 1e-8 and np.abs(dqd - traj.sample(t)[2]).max() < 1e-7


def test_hermite5_matches_end_values_and_reproduces_quintics():
    rng = np.random.default_rng(3)
    c = rng.normal(size=6)  # a quintic is reproduced exactly
    p = np.polynomial.Polynomial(c)
    h, x0 = 0.3, 0.2
    ends = [np.array([[f(x0)], [f(x0 + h)]]) for f in (p, p.deriv(), p.deriv(2))]
    s = np.linspace(0, 1, 11)[:, None]
    q, qd, qdd = _hermite5(h, s, ends[0][0], ends[1][0], ends[2][0], ends[0][1], ends[1][1], ends[2][1])
    x = x0 + h * s[:, 0]
    assert np.allclose(q[:, 0], p(x), atol=1e-12)
    assert np.allclose(qd[:, 0], p.deriv()(x), atol=1e-11)
    assert np.allclose(qdd[:, 0], p.deriv(2)(x), atol=1e-9)


def test_ellipse_is_the_tip_path_in_position_velocity_and_acceleration(irb, ellipse):
    t = np.linspace(0.0, 2.0, 57) + 0.0017  # off the 5 ms grid
    t = t[t <= 2.0]
    q, qd, qdd = ellipse.sample(t)
    T = ellipse.tip_target(t)
    w = 2 * np.pi / 4.0
    u, v = ellipse.u, ellipse.v
    for i, ti in enumerate(t):
        assert np.abs(so.tip_pose(irb, q[i]) - T[i]).max() < 1e-9
        pd = w * (-0.3 * np.sin(w * ti) * u + 0.2 * np.cos(w * ti) * v)
        pdd = -w * w * (0.3 * np.cos(w * ti) * u + 0.2 * np.sin(w * ti) * v)
        assert np.abs(so.jacobian(irb, q[i]) @ qd[i] - np.r_[0, 0, 0, pd]).max() < 1e-8
        assert np.abs(so.tip_acceleration(irb, q[i], qd[i], qdd[i]) - np.r_[0, 0, 0, pdd]).max() < 1e-5
    # it starts at the tip of q_start, keeps the start orientation, and lies in the world y-z plane
    assert np.allclose(ellipse.tip_target([0.0])[0], so.tip_pose(irb, Q0), atol=1e-12)
    assert np.allclose(T[:, 0, 3], T[0, 0, 3])
    with pytest.raises(so.SoarobotError, match="precomputed"):
        ellipse.sample([2.5])


def test_check_accepts_the_reference_sine_and_refuses_range_and_speed(irb):
    ok = JointSine(Q0, [0.5, 0.4, 0.4, 0.8, 0.6, 1.0], 0.25)
    check_trajectory(irb, ok, 10.0)
    wide = JointSine(Q0, [0.5, 0.4, 1.8, 0.8, 0.6, 1.0], 0.25)  # joint_3 reaches +1.5 rad > 70°
    with pytest.raises(so.SoarobotError, match="range of joint 'joint_3'"):
        check_trajectory(irb, wide, 10.0)
    fast = JointSine(Q0, [0.5, 0.4, 0.4, 0.8, 0.6, 1.0], [0.25] * 5 + [0.6])  # joint_6: 2π·0.6·1.0 = 3.77 rad/s > 190°/s
    with pytest.raises(so.SoarobotError, match="maximum speed of joint 'joint_6'"):
        check_trajectory(irb, fast, 10.0)
    with pytest.raises(so.SoarobotError, match="7 joints"):
        check_trajectory(irb, JointSine(np.zeros(7), 0.1, 0.1), 1.0)


def test_ellipse_refuses_singular_and_unreachable_paths(irb):
    # with joint_5 at 0 the wrist is singular (axes 4 and 6 aligned)
    with pytest.raises(so.SoarobotError, match="singularity"):
        TipEllipse(irb, [0.0, 0.3, -0.3, 0.0, 0.0, 0.0], [0.05, 0.05], period=4.0, duration=0.2)
    with pytest.raises(so.SoarobotError, match="not reachable"):
        TipEllipse(irb, Q0, [0.1, 0.1], period=4.0, duration=2.0, centre=[4.0, 0.0, 1.0])
    with pytest.raises(so.SoarobotError, match="semi_axes"):
        TipEllipse(irb, Q0, [0.3, -0.2], period=4.0, duration=2.0)
    with pytest.raises(so.SoarobotError, match="plane"):
        TipEllipse(irb, Q0, [0.3, 0.2], period=4.0, duration=2.0, plane="ab")
