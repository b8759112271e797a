"""SOA kinematics (thesis §3.1–3.2): link poses, spatial velocities, the tip Jacobian, velocity and position IK.

Every SOA quantity is in world-frame components. A link's spatial velocity is ``V_k = [ω_k; v_k]`` with
``v_k`` the velocity of the link frame's origin O_k. Then the propagation operator from link k−1 to
link k is exactly eq. 3.6, ``φ_{k,k−1} = [[I, 0], [−l̂_{k−1,k}, I]]`` with ``l_{k−1,k} = O_k − O_{k−1}``,
and a joint's spatial axis is ``H_k = [h_k; 0]`` (revolute, eq. 3.7) or ``[0; h_k]`` (prismatic, eq. 3.8).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .chain import SerialChain
from .errors import SoarobotError, as_vector
from .spatial import log3


# ---------------------------------------------------------------------------------------------------------
# compiled kernels
# ---------------------------------------------------------------------------------------------------------
@njit(cache=True, fastmath=False)
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def _joint_rotation(axis, angle, out):
    """Rodrigues (eq. 2.14) for a unit axis: I + sin θ ŵ + (1 − cos θ) ŵ²."""
    s, c = math.sin(angle), math.cos(angle)
    v = 1.0 - c
    x, y, z = axis[0], axis[1], axis[2]
    out[0, 0] = c + x * x * v
    out[0, 1] = x * y * v - z * s
    out[0, 2] = x * z * v + y * s
    out[1, 0] = y * x * v + z * s
    out[1, 1] = c + y * y * v
    out[1, 2] = y * z * v - x * s
    out[2, 0] = z * x * v - y * s
    out[2, 1] = z * y * v + x * s
    out[2, 2] = c + z * z * v


@njit(cache=True)
def _poses(types, axes, placements, q, R, p, h):
    """World rotation R[k], origin p[k] and world joint axis h[k] of every link frame."""
    n = q.shape[0]
    Rj = np.empty((3, 3))
    Rprev = np.eye(3)
    pprev = np.zeros(3)
    for k in range(n):
        X = placements[k]
        # joint frame in world: T_{k-1} · X_k
        for i in range(3):
            for j in range(3):
                R[k, i, j] = Rprev[i, 0] * X[0, j] + Rprev[i, 1] * X[1, j] + Rprev[i, 2] * X[2, j]
            p[k, i] = pprev[i] + Rprev[i, 0] * X[0, 3] + Rprev[i, 1] * X[1, 3] + Rprev[i, 2] * X[2, 3]
        a = axes[k]
        for i in range(3):
            h[k, i] = R[k, i, 0] * a[0] + R[k, i, 1] * a[1] + R[k, i, 2] * a[2]
        if types[k] == 0:
            _joint_rotation(a, q[k], Rj)
            Rk = R[k].copy()
            for i in range(3):
                for j in range(3):
                    R[k, i, j] = Rk[i, 0] * Rj[0, j] + Rk[i, 1] * Rj[1, j] + Rk[i, 2] * Rj[2, j]
        else:
            for i in range(3):
                p[k, i] += h[k, i] * q[k]
        Rprev = R[k]
        pprev = p[k]


@njit(cache=True)
def _velocities(types, h, p, qd, V):
    """Spatial velocities of all links by the recursion V_k = φ_{k,k−1} V_{k−1} + H_k θ̇_k (eq. 3.9)."""
    n = qd.shape[0]
    w = np.zeros(3)
    v = np.zeros(3)
    pprev = np.zeros(3)
    t = np.empty(3)
    for k in range(n):
        l = p[k] - pprev
        _cross(w, l, t)  # v_k = v_{k-1} + ω_{k-1} × l  (= v_{k-1} − l̂ ω_{k-1}, eq. 3.2)
        for i in range(3):
            v[i] += t[i]
        if types[k] == 0:
            for i in range(3):
                w[i] += h[k, i] * qd[k]
        else:
            for i in range(3):
                v[i] += h[k, i] * qd[k]
        V[k, :3] = w
        V[k, 3:] = v
        pprev = p[k]


# ---------------------------------------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Kinematics:
    """Poses of all link frames for one configuration: ``R[k]`` (world rotation), ``p[k]`` (origin O_k),
    ``h[k]`` (joint axis in world axes), and the tip frame ``tip`` (4×4) in world."""
    R: np.ndarray
    p: np.ndarray
    h: np.ndarray
    tip: np.ndarray

    def link_transform(self, k: int) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.R[k]
        T[:3, 3] = self.p[k]
        return T


def _pose_arrays(chain: SerialChain, q: np.ndarray):
    n = chain.dof
    R, p, h = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    types, axes, placements = chain.kernel_data[:3]
    _poses(types, axes, placements, q, R, p, h)
    return R, p, h


def forward_kinematics(chain: SerialChain, q) -> Kinematics:
    """World poses of every link frame and of the tip frame at configuration ``q``."""
    q = as_vector(q, chain.dof, "q")
    R, p, h = _pose_arrays(chain, q)
    Tn = np.eye(4)
    Tn[:3, :3], Tn[:3, 3] = R[-1], p[-1]
    return Kinematics(R, p, h, Tn @ chain.tip)


def tip_pose(chain: SerialChain, q) -> np.ndarray:
    """The 4×4 world pose of the tip frame."""
    return forward_kinematics(chain, q).tip


def spatial_axes(chain: SerialChain, h: np.ndarray) -> np.ndarray:
    """(n, 6) spatial joint axes H_k: [h; 0] for revolute (eq. 3.7), [0; h] for prismatic (eq. 3.8)."""
    H = np.zeros((chain.dof, 6))
    rev = chain.joint_types == 0
    H[rev, :3] = h[rev]
    H[~rev, 3:] = h[~rev]
    return H


def link_velocities(chain: SerialChain, q, qd) -> np.ndarray:
    """(n, 6) spatial velocities ``[ω_k; v_k]`` of all links, by the base-to-tip recursion (eqs. 3.9–3.10)."""
    q = as_vector(q, chain.dof, "q")
    qd = as_vector(qd, chain.dof, "qd")
    _, p, h = _pose_arrays(chain, q)
    V = np.empty((chain.dof, 6))
    _velocities(chain.joint_types, h, p, qd, V)
    return V


def phi(l) -> np.ndarray:
    """The rigid-body propagation operator φ = [[I, 0], [−l̂, I]] over the vector ``l`` (eq. 3.6, 3.17)."""
    l = np.asarray(l, dtype=np.float64)
    P = np.eye(6)
    P[3:, :3] = -np.array([[0.0, -l[2], l[1]], [l[2], 0.0, -l[0]], [-l[1], l[0], 0.0]])
    return P


def jacobian(chain: SerialChain, q) -> np.ndarray:
    """The 6×n tip Jacobian J = φ_t Φ H (eq. 3.22), rows ``[ω; v]`` (eq. 3.24) of the tip point, world axes.

    Column k is φ_{t,k} H_k, which for a revolute joint is ``[h_k; h_k × (p_t − O_k)]`` and for a prismatic
    joint ``[0; h_k]``.
    """
    q = as_vector(q, chain.dof, "q")
    R, p, h = _pose_arrays(chain, q)
    pt = R[-1] @ chain.tip[:3, 3] + p[-1]
    J = np.zeros((6, chain.dof))
    rev = chain.joint_types == 0
    J[:3, rev] = h[rev].T
    J[3:, rev] = np.cross(h[rev], pt - p[rev]).T
    J[3:, ~rev] = h[~rev].T
    return J


def jacobian_derivative_times_qd(chain: SerialChain, q, qd) -> np.ndarray:
    """``J̇(q, q̇) q̇``, the tip's spatial bias acceleration ``[ω̇; p̈_t]`` at zero joint acceleration."""
    from .dynamics import tip_acceleration

    return tip_acceleration(chain, q, qd, np.zeros(chain.dof))


# Damped least squares: no damping while the smallest singular value is above SIGMA_MIN; below it the
# damping rises smoothly to DAMPING_MAX (Nakamura & Hanafusa 1986 style).
SIGMA_MIN = 1e-2
DAMPING_MAX = 1e-1


def damped_pinv(J: np.ndarray, sigma_min: float = SIGMA_MIN, damping_max: float = DAMPING_MAX) -> np.ndarray:
    """Pseudo-inverse of J with damping near singularities: ``J⁺ = Σ σᵢ/(σᵢ² + λ²) vᵢ uᵢᵀ`` with
    λ = 0 while the smallest singular value σ ≥ ``sigma_min`` and λ² = (1 − (σ/σ_min)²) λ_max² below it."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    smallest = s[-1] if s.size else 0.0
    lam2 = 0.0 if smallest >= sigma_min else (1.0 - (smallest / sigma_min) ** 2) * damping_max**2
    return (Vt.T * (s / (s * s + lam2))) @ U.T


def velocity_ik(chain: SerialChain, q, V_tip) -> np.ndarray:
    """Joint velocities θ̇ = J⁺ V_t for a desired tip spatial velocity ``[ω; v]`` (eq. 3.26).

    J⁺ is the damped pseudo-inverse of :func:`damped_pinv` (exact pseudo-inverse away from singularities,
    σ_min = 1e-2, λ_max = 0.1).
    """
    V_tip = as_vector(V_tip, 6, "V_tip")
    return damped_pinv(jacobian(chain, q)) @ V_tip


def pose_error(T_current: np.ndarray, T_target: np.ndarray) -> np.ndarray:
    """World-frame pose error ``[log(R_d Rᵀ); p_d − p]`` from the current to the target pose."""
    return np.concatenate([log3(T_target[:3, :3] @ T_current[:3, :3].T), T_target[:3, 3] - T_current[:3, 3]])


def inverse_kinematics(chain: SerialChain, T_target, q0=None, *, position_only: bool = False,
                       tol: float = 1e-10, max_iter: int = 200) -> np.ndarray:
    """Joint positions that put the tip at ``T_target`` (4×4, world), within the joint limits.

    Damped Newton steps ``Δq = J⁺ e`` on the pose error e (:func:`pose_error`), each clipped to the joint
    limits, from ``q0`` (default: the middle of the limits, 0 where unlimited). With ``position_only`` only
    the tip position is matched. Raises :class:`SoarobotError` with the residual when no solution within
    the limits is found: the target is then unreachable from ``q0``.
    """
    T_target = np.asarray(T_target, dtype=np.float64)
    if T_target.shape != (4, 4) or not np.isfinite(T_target).all():
        raise SoarobotError(f"T_target must be a finite 4×4 transform, got shape {T_target.shape}")
    lo, hi = chain.lower, chain.upper
    if q0 is None:
        q = np.where(np.isfinite(lo) & np.isfinite(hi), (lo + hi) / 2, 0.0)
    else:
        q = np.clip(as_vector(q0, chain.dof, "q0"), lo, hi)
    rows = slice(3, 6) if position_only else slice(0, 6)
    err = np.inf
    for _ in range(max_iter):
        e = pose_error(tip_pose(chain, q), T_target)[rows]
        err = float(np.abs(e).max())
        if err < tol:
            return q
        J = jacobian(chain, q)[rows]
        # Limit the step so that the linearisation stays good far from the target.
        dq = damped_pinv(J) @ e
        scale = max(1.0, np.abs(dq).max() / 0.5)
        q = np.clip(q + dq / scale, lo, hi)
    raise SoarobotError(f"inverse kinematics: no solution within the joint limits of {chain.name!r} "
                        f"(residual {err:.3e} after {max_iter} iterations): the target is unreachable from this start")
