"""Rigid motion (thesis ch. 2): SO(3) and SE(3), hat and vee, Rodrigues exp and log, twists, adjoints.

Conventions, stated here once for the whole package:

* SI units, angles in radians.
* Spatial vectors (twists, spatial velocities and accelerations) are angular-first, ``[ω; v]``, as in
  ch. 3 of the thesis. Eq. 2.31 writes twist coordinates linear-first, ``(v, ω)``; we do not.
  Spatial forces are ``[n; f]`` (moment first), so that power is ``Fᵀ V``.
  Pinocchio orders both linear-first; :func:`from_pinocchio_order` and :func:`to_pinocchio_order`
  are the only place that converts.
* A homogeneous transform ``T = [[R, p], [0, 1]]`` maps coordinates in the child frame to the parent
  frame: ``x_parent = R x_child + p`` (eq. 2.19).
"""

from __future__ import annotations

import math

import numpy as np
from ..foundation._numba import njit

from ..foundation.checks import as_matrix, as_vector
from ..foundation.errors import SoarobotError

# Below this angle the Taylor series replace the closed forms (their relative error is then ~1e-16).
_SMALL = 1e-6


def hat(w) -> np.ndarray:
    """The skew-symmetric matrix ``ŵ`` with ``ŵ x = w × x`` (eq. 3.3)."""
    w = as_vector(w, 3, "w")
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def vee(S) -> np.ndarray:
    """The vector ``w`` of a skew-symmetric ``S = ŵ``; the inverse of :func:`hat`.

    Raises if ``S`` is not skew-symmetric to 1e-9 (relative to its size).
    """
    S = as_matrix(S, (3, 3), "S")
    if np.abs(S + S.T).max() > 1e-9 * max(1.0, np.abs(S).max()):
        raise SoarobotError(f"vee: matrix is not skew-symmetric: {S.tolist()}")
    return np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]]) / 2.0


def hat6(xi) -> np.ndarray:
    """The 4×4 se(3) matrix of a twist ``xi = [ω; v]`` (eq. 2.32, in our angular-first order)."""
    xi = as_vector(xi, 6, "xi")
    X = np.zeros((4, 4))
    X[:3, :3] = hat(xi[:3])
    X[:3, 3] = xi[3:]
    return X


def vee6(X) -> np.ndarray:
    """The twist ``[ω; v]`` of a 4×4 se(3) matrix (eq. 2.31, in our angular-first order)."""
    X = as_matrix(X, (4, 4), "X")
    if np.abs(X[3]).max() > 1e-9:
        raise SoarobotError(f"vee6: the last row of an se(3) matrix must be zero, got {X[3].tolist()}")
    return np.concatenate([vee(X[:3, :3]), X[:3, 3]])


def _rodrigues_coefficients(theta: float) -> tuple[float, float, float]:
    """sin θ/θ, (1−cos θ)/θ², (θ − sin θ)/θ³, by series near θ = 0."""
    if theta < _SMALL:
        t2 = theta * theta
        return 1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
    s, c = math.sin(theta), math.cos(theta)
    return s / theta, (1.0 - c) / theta**2, (theta - s) / theta**3


def exp3(w) -> np.ndarray:
    """Rotation matrix ``exp(ŵ)`` of the rotation vector ``w = ω θ`` (Rodrigues, eq. 2.14)."""
    w = as_vector(w, 3, "w")
    W = hat(w)
    a, b, _ = _rodrigues_coefficients(float(np.linalg.norm(w)))
    return np.eye(3) + a * W + b * (W @ W)


def log3(R) -> np.ndarray:
    """The rotation vector ``ω θ`` with ``exp3(ω θ) = R``, θ ∈ [0, π] (eqs. 2.16–2.17); see :func:`log3_kernel`."""
    R = as_matrix(R, (3, 3), "R")
    check_rotation(R, "R")
    out = np.empty(3)
    log3_kernel(np.ascontiguousarray(R), out)
    return out


@njit(cache=True)
def log3_kernel(R, out):
    """``out`` = log(R) as a rotation vector, for a rotation R (not checked here).

    Eq. 2.17 divides by sin θ, which vanishes at both ends. Near θ = 0 the series of θ/(2 sin θ) is used;
    near θ = π the axis is read from the symmetric part ``R + Rᵀ = 2(cos θ I + (1 − cos θ) ω ωᵀ)``, with its
    sign fixed by the skew part.
    """
    cos_t = min(1.0, max(-1.0, (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0))
    s0, s1, s2 = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]  # = 2 sin θ ω
    # atan2 of sin θ = |skew|/2 and cos θ is accurate over the whole range, where acos of eq. 2.16 is not near 0 and π.
    theta = math.atan2(math.sqrt(s0 * s0 + s1 * s1 + s2 * s2) / 2.0, cos_t)
    if theta < _SMALL or math.pi - theta > 1e-3:
        f = 0.5 + theta * theta / 12.0 if theta < _SMALL else theta / (2.0 * math.sin(theta))
        out[0], out[1], out[2] = f * s0, f * s1, f * s2
        return
    # Near π: ω ωᵀ = B = (R + Rᵀ − 2 cos θ I) / (2 (1 − cos θ)); take its largest column for accuracy.
    d = 2.0 * (1.0 - cos_t)
    k = 0
    for i in range(1, 3):
        if R[i, i] > R[k, k]:
            k = i
    bkk = (2.0 * R[k, k] - 2.0 * cos_t) / d
    dot = 0.0
    for i in range(3):
        out[i] = ((R[i, k] + R[k, i] - (2.0 * cos_t if i == k else 0.0)) / d) / math.sqrt(bkk)
        dot += out[i] * (s0 if i == 0 else s1 if i == 1 else s2)
    sign = -theta if dot < 0.0 else theta
    for i in range(3):
        out[i] *= sign


def left_jacobian3(w) -> np.ndarray:
    """The left Jacobian of SO(3), ``V(w) = I + (1−cos θ)/θ² ŵ + (θ−sin θ)/θ³ ŵ²``, which maps the
    linear part of a twist to the translation of its exponential (the series 2.28 summed in closed form)."""
    w = as_vector(w, 3, "w")
    W = hat(w)
    _, b, c = _rodrigues_coefficients(float(np.linalg.norm(w)))
    return np.eye(3) + b * W + c * (W @ W)


def exp6(xi) -> np.ndarray:
    """Homogeneous transform ``exp(ξ̂)`` of a twist ``ξ = [ω; v]`` (eqs. 2.28, 2.34)."""
    xi = as_vector(xi, 6, "xi")
    T = np.eye(4)
    T[:3, :3] = exp3(xi[:3])
    T[:3, 3] = left_jacobian3(xi[:3]) @ xi[3:]
    return T


def log6(T) -> np.ndarray:
    """The twist ``[ω; v]`` with ``exp6(ξ) = T``, rotation angle in [0, π]."""
    T = as_matrix(T, (4, 4), "T")
    check_transform(T, "T")
    w = log3(T[:3, :3])
    v = np.linalg.solve(left_jacobian3(w), T[:3, 3])
    return np.concatenate([w, v])


def transform(R=None, p=None) -> np.ndarray:
    """The 4×4 homogeneous transform with rotation ``R`` (default I) and translation ``p`` (default 0)."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = as_matrix(R, (3, 3), "R")
    if p is not None:
        T[:3, 3] = as_vector(p, 3, "p")
    return T


def inverse_transform(T) -> np.ndarray:
    """``T⁻¹ = [[Rᵀ, −Rᵀ p], [0, 1]]``."""
    T = as_matrix(T, (4, 4), "T")
    Ti = np.eye(4)
    Ti[:3, :3] = T[:3, :3].T
    Ti[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return Ti


def rpy_to_matrix(rpy) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z): ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = as_vector(rpy, 3, "rpy")
    return exp3([0.0, 0.0, y]) @ exp3([0.0, p, 0.0]) @ exp3([r, 0.0, 0.0])


def matrix_to_rpy(R) -> np.ndarray:
    """URDF roll-pitch-yaw of a rotation matrix, the inverse of :func:`rpy_to_matrix` (pitch in [−π/2, π/2])."""
    R = as_matrix(R, (3, 3), "R")
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) < 1e-12:  # gimbal lock: put everything in yaw
        return np.array([0.0, pitch, math.atan2(-R[0, 1], R[1, 1])])
    return np.array([math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])


def adjoint(T) -> np.ndarray:
    """The 6×6 adjoint of ``T``, mapping twists ``[ω; v]`` in the child frame to the parent frame:
    ``Ad_T = [[R, 0], [p̂ R, R]]``."""
    T = as_matrix(T, (4, 4), "T")
    R, p = T[:3, :3], T[:3, 3]
    A = np.zeros((6, 6))
    A[:3, :3] = R
    A[3:, 3:] = R
    A[3:, :3] = hat(p) @ R
    return A


def check_rotation(R, name: str, tol: float = 1e-9) -> None:
    """Raise unless ``R`` is orthonormal with determinant +1 to ``tol``."""
    err = np.abs(R @ R.T - np.eye(3)).max()
    if err > tol or np.linalg.det(R) < 0:
        raise SoarobotError(f"{name} is not a rotation (|RRᵀ − I| = {err:.2e}, det = {np.linalg.det(R):.6f})")


def check_transform(T, name: str, tol: float = 1e-9) -> None:
    """Raise unless ``T`` is a homogeneous transform: a rotation block and last row [0, 0, 0, 1]."""
    check_rotation(T[:3, :3], f"{name}[:3, :3]", tol)
    if np.abs(T[3] - [0.0, 0.0, 0.0, 1.0]).max() > tol:
        raise SoarobotError(f"{name} has last row {T[3].tolist()}, expected [0, 0, 0, 1]")


def to_pinocchio_order(x) -> np.ndarray:
    """Reorder angular-first spatial vectors ``[ω; v]`` (last axis of length 6, or a 6-row matrix such as
    a Jacobian) to Pinocchio's linear-first ``[v; ω]``. The same swap converts back."""
    x = np.asarray(x, dtype=np.float64)
    if x.shape[0] != 6:
        raise SoarobotError(f"spatial vectors need 6 rows, got shape {x.shape}")
    return np.concatenate([x[3:], x[:3]], axis=0)


from_pinocchio_order = to_pinocchio_order


# ---------------------------------------------------------------------------------------------------------
# compiled helpers of the recursions (soarobot.recursions.kinematics, soarobot.recursions.dynamics)
# ---------------------------------------------------------------------------------------------------------
# 3-vectors travel as tuples of three floats, spatial vectors as (angular, linear) pairs of them: the
# compiler keeps them in registers, and LLVM inlines each helper where it is called, so a recursion written
# with them runs as fast as one written out scalar by scalar. (numba's own inlining, inline="always", gives
# the same speed but made the recursions take twice as long to compile.) Every sum is formed in the order
# its docstring gives, so the results are the same to the last bit wherever they are used.
@njit(cache=True)
def cross(a, b):
    """a × b."""
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def add(a, b):
    """a + b."""
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


@njit(cache=True)
def scale(a, s):
    """a s."""
    return a[0] * s, a[1] * s, a[2] * s


@njit(cache=True)
def dot(a, b):
    """a · b = (a₀b₀ + a₁b₁) + a₂b₂."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def row(X, k):
    """Row k of an (m, 3) array as a 3-vector."""
    return X[k, 0], X[k, 1], X[k, 2]


@njit(cache=True)
def offset(p, k):
    """l_{k−1,k} = O_k − O_{k−1} from the origins p (zero for k = 0, the base at O_0 = O_1)."""
    if k == 0:
        return 0.0, 0.0, 0.0
    return p[k, 0] - p[k - 1, 0], p[k, 1] - p[k - 1, 1], p[k, 2] - p[k - 1, 2]


@njit(cache=True)
def matvec(X, k, x):
    """X_k x for a stack of 3×3 matrices X (m, 3, 3)."""
    return (
        X[k, 0, 0] * x[0] + X[k, 0, 1] * x[1] + X[k, 0, 2] * x[2],
        X[k, 1, 0] * x[0] + X[k, 1, 1] * x[1] + X[k, 1, 2] * x[2],
        X[k, 2, 0] * x[0] + X[k, 2, 1] * x[1] + X[k, 2, 2] * x[2],
    )


@njit(cache=True)
def rotate(R, k, x):
    """R_k x for the rotations R (m, 3, 3)."""
    return matvec(R, k, x)


@njit(cache=True)
def rotate_back(R, k, x):
    """R_kᵀ x."""
    return (
        R[k, 0, 0] * x[0] + R[k, 1, 0] * x[1] + R[k, 2, 0] * x[2],
        R[k, 0, 1] * x[0] + R[k, 1, 1] * x[1] + R[k, 2, 1] * x[2],
        R[k, 0, 2] * x[0] + R[k, 1, 2] * x[1] + R[k, 2, 2] * x[2],
    )


@njit(cache=True)
def motion_from_parent(ang, lin, l):
    """φ_{k,k−1} [ang; lin] = [ang; lin + ang × l] (eq. 3.6) for l = l_{k−1,k}: a spatial velocity or
    acceleration moved from O_{k−1} to O_k."""
    return ang, add(lin, cross(ang, l))


@njit(cache=True)
def force_to_parent(ang, lin, l):
    """φ_{k+1,k}ᵀ [ang; lin] = [ang + l × lin; lin] for l = l_{k,k+1}: a spatial force moved from O_{k+1}
    to O_k."""
    return add(ang, cross(l, lin)), lin


@njit(cache=True)
def load6(X, k):
    """Row k of an (m, 6) array as (angular, linear)."""
    return (X[k, 0], X[k, 1], X[k, 2]), (X[k, 3], X[k, 4], X[k, 5])


@njit(cache=True)
def store6(X, k, ang, lin):
    """Row k of an (m, 6) array = [ang; lin]."""
    X[k, 0], X[k, 1], X[k, 2] = ang
    X[k, 3], X[k, 4], X[k, 5] = lin
