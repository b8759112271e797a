"""Inverse kinematics: damped least squares on the Jacobian (eq. 3.26), the pose error, and the compiled Newton
iteration that the ellipse trajectory runs per sample.
"""

from __future__ import annotations

import math

import numpy as np
from ..foundation._numba import njit

from ..model.chain import SerialChain
from ..foundation.checks import as_matrix, as_vector, positive_number
from ..foundation.errors import SoarobotError
from .kinematics import compiled_model, jacobian
from .kinematics import jacobian_kernel as _jacobian
from .kinematics import poses as _poses
from .kinematics import tip_pose_kernel as _tip_pose
from ..model.spatial import check_rotation, log3
from ..model.spatial import log3_kernel as _log3


@njit(cache=True)
def _symmetric_eigen(A, m, U, lam):
    """Eigen-decomposition of the symmetric m×m block of A (overwritten) by cyclic Jacobi rotations:
    A = U diag(lam) Uᵀ. Each rotation zeroes one off-diagonal pair; the sweeps stop when the off-diagonal
    part is below 1e-15 of the whole (Frobenius norms), which for the small Gram matrices of the damped
    least squares (m ≤ 6) takes four to six sweeps."""
    for i in range(m):
        for j in range(m):
            U[i, j] = 1.0 if i == j else 0.0
    for _ in range(30):
        off, total = 0.0, 0.0
        for i in range(m):
            for j in range(m):
                total += A[i, j] * A[i, j]
                if i != j:
                    off += A[i, j] * A[i, j]
        if off <= 1e-30 * total:
            break
        for a in range(m - 1):
            for b in range(a + 1, m):
                if A[a, b] == 0.0:
                    continue
                theta = (A[b, b] - A[a, a]) / (2.0 * A[a, b])
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(m):
                    x, y = A[k, a], A[k, b]
                    A[k, a], A[k, b] = c * x - s * y, s * x + c * y
                for k in range(m):
                    x, y = A[a, k], A[b, k]
                    A[a, k], A[b, k] = c * x - s * y, s * x + c * y
                A[a, b] = A[b, a] = 0.0
                for k in range(m):
                    x, y = U[k, a], U[k, b]
                    U[k, a], U[k, b] = c * x - s * y, s * x + c * y
    for i in range(m):
        lam[i] = A[i, i]


@njit(cache=True)
def _gram_eigen(J, r0, U, lam):
    """U diag(lam) Uᵀ, the eigen-decomposition of the smaller Gram matrix of the rows r0… of J: J Jᵀ when they
    are no more than the columns, else JᵀJ. Its eigenvalues are the squared singular values of those rows.
    Returns whether it is J Jᵀ."""
    m, n = J.shape[0] - r0, J.shape[1]
    k = min(m, n)
    rows = m <= n
    A = np.empty((k, k))
    for i in range(k):
        for j in range(k):
            x = 0.0
            if rows:
                for l in range(n):
                    x += J[r0 + i, l] * J[r0 + j, l]
            else:
                for l in range(m):
                    x += J[r0 + l, i] * J[r0 + l, j]
            A[i, j] = x
    _symmetric_eigen(A, k, U, lam)
    return rows


@njit(cache=True)
def smallest_singular_value(J):
    """σ_min of J, from the eigenvalues of its smaller Gram matrix."""
    k = min(J.shape[0], J.shape[1])
    U, lam = np.empty((k, k)), np.empty(k)
    _gram_eigen(J, 0, U, lam)
    return math.sqrt(max(lam.min(), 0.0))


@njit(cache=True)
def damped_solve(J, r0, e, sigma_min, damping_max, dq):
    """dq = J⁺ e for the rows r0… of J and e, with J⁺ the damped pseudo-inverse of :func:`damped_pinv`,
    from the eigen-decomposition of the smaller Gram matrix (:func:`_gram_eigen`): its eigenvalues are the
    squared singular values σᵢ², and J⁺ = Jᵀ U diag(1/(σᵢ² + λ²)) Uᵀ = V diag(1/(σᵢ² + λ²)) Vᵀ Jᵀ."""
    m, n = J.shape[0] - r0, J.shape[1]
    k = min(m, n)
    U, lam, b, c = np.empty((k, k)), np.empty(k), np.empty(k), np.empty(k)
    rows = _gram_eigen(J, r0, U, lam)
    smallest = max(lam.min(), 0.0)
    s2min = sigma_min * sigma_min
    lam2 = 0.0 if smallest >= s2min else (1.0 - smallest / s2min) * damping_max * damping_max
    # b = e (rows) or Jᵀ e (columns); c = diag(1/(σ² + λ²)) Uᵀ b
    for l in range(k):
        if rows:
            b[l] = e[r0 + l]
        else:
            x = 0.0
            for r in range(m):
                x += J[r0 + r, l] * e[r0 + r]
            b[l] = x
    for i in range(k):
        x = 0.0
        for l in range(k):
            x += U[l, i] * b[l]
        d = max(lam[i], 0.0) + lam2
        c[i] = x / d if d > 0.0 else 0.0
    for j in range(n):
        dq[j] = 0.0
    if rows:
        for i in range(m):
            y = 0.0
            for l in range(k):
                y += U[i, l] * c[l]
            for j in range(n):
                dq[j] += J[r0 + i, j] * y
    else:
        for j in range(n):
            y = 0.0
            for l in range(k):
                y += U[j, l] * c[l]
            dq[j] = y


@njit(cache=True)
def ik_kernel(L, Rd, pd, q, lo, hi, position_only, tol, max_iter, sigma_min, damping_max, err):
    """The Newton iteration of :func:`inverse_kinematics` on q (in place); True when the largest entry of
    the pose error fell below tol, which is left in err[0] (the last one computed either way)."""
    n = q.shape[0]
    R, p, h = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    Rt, pt, E, w = np.empty((3, 3)), np.empty(3), np.empty((3, 3)), np.empty(3)
    J, e, dq = np.empty((6, n)), np.zeros(6), np.empty(n)
    r0 = 3 if position_only else 0
    err[0] = np.inf
    for _ in range(max_iter):
        _poses(L, q, R, p, h)
        _tip_pose(L, R, p, Rt, pt)
        if not position_only:  # e = [log(R_d Rᵀ); p_d − p] (:func:`pose_error`)
            for i in range(3):
                for j in range(3):
                    E[i, j] = Rd[i, 0] * Rt[j, 0] + Rd[i, 1] * Rt[j, 1] + Rd[i, 2] * Rt[j, 2]
            _log3(E, w)
            e[0], e[1], e[2] = w[0], w[1], w[2]
        big = 0.0
        for i in range(3):
            e[3 + i] = pd[i] - pt[i]
        for i in range(r0, 6):
            big = max(big, abs(e[i]))
        err[0] = big
        if big < tol:
            return True
        _jacobian(L, q, J)
        damped_solve(J, r0, e, sigma_min, damping_max, dq)
        # limit the step so that the linearisation stays good far from the target
        scale = 1.0
        for j in range(n):
            scale = max(scale, abs(dq[j]) / 0.5)
        for j in range(n):
            q[j] = min(max(q[j] + dq[j] / scale, lo[j]), hi[j])
    return False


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


IK_TOL, IK_MAX_ITER = 1e-10, 200


def ik_failure(chain: SerialChain, residual: float, max_iter: int) -> SoarobotError:
    """The error of an inverse kinematics that did not converge."""
    return SoarobotError(
        f"inverse kinematics: no solution within the joint limits of {chain.name!r} (residual "
        f"{residual:.3e} after {max_iter} iterations): the target is unreachable from this start"
    )


def inverse_kinematics(
    chain: SerialChain,
    T_target,
    q0=None,
    *,
    position_only: bool = False,
    tol: float = IK_TOL,
    max_iter: int = IK_MAX_ITER,
) -> np.ndarray:
    """Joint positions that put the tip at ``T_target`` (4×4, world), within the joint limits.

    Damped Newton steps ``Δq = J⁺ e`` on the pose error e (:func:`pose_error`), each clipped to the joint
    limits, from ``q0`` (default: the middle of the limits, 0 where unlimited). With ``position_only`` only
    the tip position is matched. Raises :class:`SoarobotError` with the residual when no solution within
    the limits is found: the target is then unreachable from ``q0``.
    """
    T_target = as_matrix(T_target, (4, 4), "T_target")
    if not np.array_equal(T_target[3], [0.0, 0.0, 0.0, 1.0]):
        raise SoarobotError(f"T_target must have the bottom row [0, 0, 0, 1], got {T_target[3].tolist()}")
    if not position_only:
        check_rotation(T_target[:3, :3], "T_target[:3, :3]")
    tol = positive_number(tol, "tol")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise SoarobotError(f"max_iter must be a whole number ≥ 1, got {max_iter!r}")
    lo, hi = chain.lower, chain.upper
    if q0 is None:
        q = np.where(np.isfinite(lo) & np.isfinite(hi), (lo + hi) / 2, 0.0)
    else:
        q = np.clip(as_vector(q0, chain.dof, "q0"), lo, hi)
    q = np.ascontiguousarray(q, dtype=np.float64)
    err = np.empty(1)
    if ik_kernel(
        compiled_model(chain),
        np.ascontiguousarray(T_target[:3, :3]),
        np.ascontiguousarray(T_target[:3, 3]),
        q,
        np.ascontiguousarray(lo, dtype=np.float64),
        np.ascontiguousarray(hi, dtype=np.float64),
        bool(position_only),
        float(tol),
        int(max_iter),
        SIGMA_MIN,
        DAMPING_MAX,
        err,
    ):
        return q
    raise ik_failure(chain, float(err[0]), max_iter)
