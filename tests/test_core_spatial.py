"""Chapter 2: hat/vee, Rodrigues exp and log, SE(3) exp/log, adjoints, against identities and Pinocchio.

Random samples come from the ``rng`` fixture (conftest.py), seeded from each test's name."""

import math

import numpy as np
import pinocchio as pin
import pytest

from soarobot import SoarobotError
from soarobot.model import spatial as sp


def random_axis(rng):
    a = rng.normal(size=3)
    return a / np.linalg.norm(a)


# angles across the range, including the delicate ends near 0 and π
ANGLES = [0.0, 1e-12, 1e-8, 1e-6, 1e-4, 0.3, 1.0, 2.0, 3.0, math.pi - 1e-3, math.pi - 1e-6, math.pi - 1e-9, math.pi]


def test_hat_vee_inverse_and_cross_product(rng):
    for _ in range(20):
        w, x = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(sp.hat(w) @ x, np.cross(w, x), atol=1e-15)
        np.testing.assert_array_equal(sp.vee(sp.hat(w)), w)
        xi = rng.normal(size=6)
        np.testing.assert_array_equal(sp.vee6(sp.hat6(xi)), xi)


def test_vee_refuses_non_skew():
    with pytest.raises(SoarobotError, match="skew"):
        sp.vee(np.eye(3))


@pytest.mark.parametrize("theta", ANGLES)
def test_exp3_log3_round_trip_and_pinocchio(theta, rng):
    for _ in range(10):
        w = random_axis(rng) * theta
        R = sp.exp3(w)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(R, pin.exp3(w), atol=1e-14)
        np.testing.assert_allclose(sp.exp3(sp.log3(R)), R, atol=1e-13)
        w_back = sp.log3(R)
        if theta < math.pi - 1e-6:  # at π, ω and −ω are the same rotation
            np.testing.assert_allclose(w_back, w, atol=1e-9 if theta > math.pi - 1e-2 else 1e-12)
            np.testing.assert_allclose(w_back, pin.log3(R), atol=1e-9 if theta > math.pi - 1e-2 else 1e-12)
        assert abs(np.linalg.norm(w_back) - theta) < 1e-9


def test_rodrigues_matches_series(rng):
    """Eq. 2.14 against the truncated series of eq. 2.10."""
    w = random_axis(rng) * 0.7
    W = sp.hat(w)
    series, term = np.eye(3), np.eye(3)
    for k in range(1, 30):
        term = term @ W / k
        series = series + term
    np.testing.assert_allclose(sp.exp3(w), series, atol=1e-15)


@pytest.mark.parametrize("theta", [0.0, 1e-9, 0.5, 2.5, math.pi - 1e-7])
def test_exp6_log6_round_trip_and_pinocchio(theta, rng):
    for _ in range(10):
        xi = np.concatenate([random_axis(rng) * theta, rng.normal(size=3)])
        T = sp.exp6(xi)
        M = pin.exp6(pin.Motion(sp.to_pinocchio_order(xi)))
        np.testing.assert_allclose(T, M.homogeneous, atol=1e-12)
        np.testing.assert_allclose(sp.exp6(sp.log6(T)), T, atol=1e-10)
        back = sp.log6(T)
        np.testing.assert_allclose(sp.to_pinocchio_order(back), pin.log6(pin.SE3(T)).vector, atol=1e-6)
        if theta < 3.0:
            np.testing.assert_allclose(back, xi, atol=1e-10)


def test_adjoint_maps_twists_like_conjugation(rng):
    T = sp.exp6(rng.normal(size=6))
    xi = rng.normal(size=6)
    lhs = sp.hat6(sp.adjoint(T) @ xi)
    rhs = T @ sp.hat6(xi) @ sp.inverse_transform(T)
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)
    # Pinocchio's action matrix is the same operator in linear-first order.
    P = np.array(pin.SE3(T).action)
    Pa = np.block([[P[3:, 3:], P[3:, :3]], [P[:3, 3:], P[:3, :3]]])
    np.testing.assert_allclose(sp.adjoint(T), Pa, atol=1e-12)


def test_rpy_round_trip_and_pinocchio(rng):
    for _ in range(20):
        rpy = rng.uniform([-3, -1.5, -3], [3, 1.5, 3])
        R = sp.rpy_to_matrix(rpy)
        np.testing.assert_allclose(R, pin.rpy.rpyToMatrix(*rpy), atol=1e-14)
        np.testing.assert_allclose(sp.rpy_to_matrix(sp.matrix_to_rpy(R)), R, atol=1e-14)


def test_bad_input_is_named():
    with pytest.raises(SoarobotError, match=r"w must have shape \(3,\)"):
        sp.exp3([1.0, 2.0])
    with pytest.raises(SoarobotError, match="finite"):
        sp.exp3([np.nan, 0, 0])
    with pytest.raises(SoarobotError, match="not a rotation"):
        sp.log3(np.diag([1.0, 1.0, -1.0]))
