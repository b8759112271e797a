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
from ..foundation._numba import njit

from ..foundation._numba import F64_1D as _F64_1D
from ..foundation._numba import F64_2D as _F64_2D
from ..foundation._numba import api_kernel as _api_kernel
from ..foundation._numba import apart as _apart
from ..foundation._numba import block as _block
from ..foundation._numba import block3 as _block3
from ..foundation._numba import finite as _finite
from ..foundation._numba import fits as _fits
from ..foundation._numba import lazy_entry as _lazy_entry
from ..foundation._numba import public_call as _public_call
from ..foundation._numba import view as _view
from ..model.chain import SerialChain
from ..foundation.checks import as_vector
from ..model.spatial import add, cross, motion_from_parent, offset, row, scale, store6


# ---------------------------------------------------------------------------------------------------------
# compiled kernels
# ---------------------------------------------------------------------------------------------------------
# The compiled model: the whole chain as one (n + 1, LINK_WIDTH) table, one row per joint and a last row for
# the tip frame and the model-wide fields. One float array is what numba's dispatcher passes cheapest: at
# n = 6 the dispatch is most of a call, and a named tuple of the same arrays, a structref, a jitclass or a
# structured array each cost more per call (measured; docs/architecture.md gives the numbers). Its columns
# are private to this module; the kernels elsewhere read it through the accessors below.
# Columns: joint type, unit axis (joint frame), placement rotation (row-major) and translation (in the parent
# link frame), mass, first moment m·c and rotational inertia about O_k (link frame), armature, damping.
_TYPE, _AXIS, _ROT, _POS, _MASS, _FIRST, _INERTIA, _ARMATURE, _DAMPING = 0, 1, 4, 13, 16, 17, 20, 29, 30
# Then, for the joint rotation (Rodrigues, eq. 2.14, applied to the placement once and for all):
# X ŵ and X ŵ² (row-major), so that X exp(ŵθ) = X + sin θ X ŵ + (1 − cos θ) X ŵ², and X w, the axis in the
# parent link's frame. On the last row only: gravity g (world), which enters as the base acceleration −g.
# Last, the kind of a revolute joint whose axis is ±e_a of its frame exactly (most URDFs): a for +e_a, 3 + a for
# −e_a, and 6 more when its placement's rotation X is the identity exactly; −1 for any other axis and for a
# prismatic joint (poses turns a joint of a kind more cheaply).
_XW, _XWW, _XAXIS, _GRAVITY, _KIND = 31, 40, 49, 52, 55
LINK_WIDTH = 56

GRAVITY = np.array([0.0, 0.0, -9.81])


def kept(chain: SerialChain, key, build):
    """The entry ``key`` of what is kept with ``chain`` (its compiled model, workspaces, tables), made by
    ``build(chain)`` the first time (a module-level function, so that a hit makes no closure). This module owns
    that cache; other modules go through here and :func:`keep`."""
    value = chain._cache.get(key)
    if value is None:
        value = chain._cache[key] = build(chain)
    return value


def keep(chain: SerialChain, key, value):
    """Keep ``value`` with ``chain`` as its entry ``key`` (see :func:`kept`); return it."""
    chain._cache[key] = value
    return value


def compiled_model(chain: SerialChain, gravity=None) -> np.ndarray:
    """The chain as the kernels' model, built once per chain (and gravity) and kept with it; never write to it.
    ``gravity`` (m/s², world axes) defaults to :data:`GRAVITY`."""
    if gravity is None:
        table = chain._cache.get("link_table")
        if table is None:
            table = chain._cache["link_table"] = _build_model(chain, GRAVITY)
        return table
    g = as_vector(gravity, 3, "gravity")
    key = ("link_table", float(g[0]), float(g[1]), float(g[2]))
    table = chain._cache.get(key)
    if table is None:
        table = chain._cache[key] = _build_model(chain, g)
    return table


def _build_model(chain: SerialChain, gravity: np.ndarray) -> np.ndarray:
    types, axes, placements, mass, first, Jo, armature, damping = chain.kernel_data
    n = chain.dof
    frames = np.concatenate([placements, chain.tip[None]])
    table = np.zeros((n + 1, LINK_WIDTH))
    table[:n, _TYPE] = types
    table[n, _TYPE] = -1.0
    table[:n, _AXIS : _AXIS + 3] = axes
    table[:, _ROT : _ROT + 9] = frames[:, :3, :3].reshape(n + 1, 9)
    table[:, _POS : _POS + 3] = frames[:, :3, 3]
    table[:n, _MASS] = mass
    table[:n, _FIRST : _FIRST + 3] = first
    table[:n, _INERTIA : _INERTIA + 9] = Jo.reshape(n, 9)
    table[:n, _ARMATURE] = armature
    table[:n, _DAMPING] = damping
    for k in range(n):
        w = np.array([[0.0, -axes[k, 2], axes[k, 1]], [axes[k, 2], 0.0, -axes[k, 0]], [-axes[k, 1], axes[k, 0], 0.0]])
        X = placements[k, :3, :3]
        table[k, _XW : _XW + 9] = (X @ w).reshape(9)
        table[k, _XWW : _XWW + 9] = (X @ w @ w).reshape(9)
        table[k, _XAXIS : _XAXIS + 3] = X @ axes[k]
        table[k, _KIND] = _joint_kind(types[k], axes[k], X)
    table[n, _GRAVITY : _GRAVITY + 3] = gravity
    return table


def _joint_kind(joint_type, axis: np.ndarray, X: np.ndarray) -> float:
    """The _KIND column of a joint: a (0, 1, 2) for a revolute joint about +e_a, 3 + a about −e_a, each 6 more
    if its placement's rotation X is the identity; else −1."""
    if joint_type == 0:
        for a in range(3):
            for sign, kind in ((1.0, a), (-1.0, 3 + a)):
                if axis[a] == sign and axis[(a + 1) % 3] == 0.0 and axis[(a + 2) % 3] == 0.0:
                    return float(kind + (6 if np.array_equal(X, np.eye(3)) else 0))
    return -1.0


def model_gravity(L: np.ndarray) -> np.ndarray:
    """The gravity vector a compiled model was built with."""
    return np.array(L[-1, _GRAVITY : _GRAVITY + 3])


# Accessors of the model for the kernels in other modules (small compiled functions, which LLVM inlines).
@njit(cache=True)
def revolute(L, k):
    """Whether joint k is revolute (else prismatic)."""
    return L[k, _TYPE] == 0


@njit(cache=True)
def mass(L, k):
    """Link k's mass m_k (kg) from the compiled model ``L``."""
    return L[k, _MASS]


@njit(cache=True)
def first_moment(L, k, i):
    """Component i of link k's first moment m·l_c (link frame)."""
    return L[k, _FIRST + i]


@njit(cache=True)
def inertia(L, k, i, j):
    """Entry (i, j) of link k's rotational inertia about O_k (link frame)."""
    return L[k, _INERTIA + 3 * i + j]


@njit(cache=True)
def first_moments(L, k):
    """Link k's first moment m·l_c (link frame) as a 3-vector."""
    return L[k, _FIRST], L[k, _FIRST + 1], L[k, _FIRST + 2]


@njit(cache=True)
def inertia_times(L, k, x):
    """J_o x for link k's rotational inertia about O_k (link frame)."""
    I = _INERTIA
    return (
        L[k, I] * x[0] + L[k, I + 1] * x[1] + L[k, I + 2] * x[2],
        L[k, I + 3] * x[0] + L[k, I + 4] * x[1] + L[k, I + 5] * x[2],
        L[k, I + 6] * x[0] + L[k, I + 7] * x[1] + L[k, I + 8] * x[2],
    )


@njit(cache=True)
def tip_offsets(L):
    """The tip frame's origin in the last link's frame."""
    n = L.shape[0] - 1
    return L[n, _POS], L[n, _POS + 1], L[n, _POS + 2]


@njit(cache=True)
def armature(L, k):
    """Joint k's armature (reflected rotor inertia, kg·m² or kg) from the compiled model ``L``."""
    return L[k, _ARMATURE]


@njit(cache=True)
def damping(L, k):
    """Joint k's viscous damping (N·m·s/rad or N·s/m) from the compiled model ``L``."""
    return L[k, _DAMPING]


@njit(cache=True)
def base_acceleration(L):
    """The linear part of V̇_0 = [0; −g]: gravity as an upward acceleration of the base."""
    n = L.shape[0] - 1
    return -L[n, _GRAVITY], -L[n, _GRAVITY + 1], -L[n, _GRAVITY + 2]


@njit(cache=True)
def with_masses(L0, m_hat, L):
    """L = the model L0 with link k's mass, first moment and inertia scaled to mass m̂_k (shape per kg fixed)."""
    for k in range(m_hat.shape[0]):
        f = m_hat[k] / L0[k, _MASS]
        L[k, _MASS] = m_hat[k]
        for i in range(3):
            L[k, _FIRST + i] = f * L0[k, _FIRST + i]
        for i in range(9):
            L[k, _INERTIA + i] = f * L0[k, _INERTIA + i]


@njit(cache=True)
def _matrix(L, k, col):
    """The 3×3 matrix in entries col … col + 8 of row k of the model, as a row-major 9-tuple."""
    return (
        L[k, col],
        L[k, col + 1],
        L[k, col + 2],
        L[k, col + 3],
        L[k, col + 4],
        L[k, col + 5],
        L[k, col + 6],
        L[k, col + 7],
        L[k, col + 8],
    )


@njit(cache=True)
def _times(a, m):
    """The product a m of two 3×3 matrices given as row-major 9-tuples."""
    return (
        a[0] * m[0] + a[1] * m[3] + a[2] * m[6],
        a[0] * m[1] + a[1] * m[4] + a[2] * m[7],
        a[0] * m[2] + a[1] * m[5] + a[2] * m[8],
        a[3] * m[0] + a[4] * m[3] + a[5] * m[6],
        a[3] * m[1] + a[4] * m[4] + a[5] * m[7],
        a[3] * m[2] + a[4] * m[5] + a[5] * m[8],
        a[6] * m[0] + a[7] * m[3] + a[8] * m[6],
        a[6] * m[1] + a[7] * m[4] + a[8] * m[7],
        a[6] * m[2] + a[7] * m[5] + a[8] * m[8],
    )


@njit(cache=True)
def _turned(a, c, s, b0, b1, b2):
    """The row (b0, b1, b2) of a rotation B times the turn by θ (c = cos θ, s = sin θ) about e_a, and b_a:
    two of its entries mixed, [c b₁ + s b₂, c b₂ − s b₁] for a = 0 and the same cyclically for a = 1, 2."""
    if a == 0:
        return b0, c * b1 + s * b2, c * b2 - s * b1, b0
    if a == 1:
        return c * b0 - s * b2, b1, c * b2 + s * b0, b1
    return c * b0 + s * b1, c * b1 - s * b0, b2, b2


@njit(cache=True)
def _folded(L, k, s, v):
    """X exp(ŵθ) = X + sin θ X ŵ + (1 − cos θ) X ŵ² for joint k (s = sin θ, v = 1 − cos θ), a 9-tuple."""
    X, XW, XWW = _matrix(L, k, _ROT), _matrix(L, k, _XW), _matrix(L, k, _XWW)
    return (
        X[0] + s * XW[0] + v * XWW[0],
        X[1] + s * XW[1] + v * XWW[1],
        X[2] + s * XW[2] + v * XWW[2],
        X[3] + s * XW[3] + v * XWW[3],
        X[4] + s * XW[4] + v * XWW[4],
        X[5] + s * XW[5] + v * XWW[5],
        X[6] + s * XW[6] + v * XWW[6],
        X[7] + s * XW[7] + v * XWW[7],
        X[8] + s * XW[8] + v * XWW[8],
    )


@njit(cache=True)
def poses(L, q, R, p, h):
    """World rotation R[k], origin p[k] and world joint axis h[k] of every link frame: T_k = T_{k−1} X_k
    exp(ŵ_k θ_k). For a joint about ±e_a of its frame (_KIND), R_k = (R_{k−1} X) exp(ŵθ) turns two columns of
    R_{k−1} X (R_{k−1} itself when X = I), and h_k is ± its column a. For any other axis the joint rotation by
    Rodrigues (eq. 2.14), I + sin θ ŵ + (1 − cos θ) ŵ², is folded into the placement first (see _XW). The
    parent's pose travels in registers (A its rotation, row-major, o its origin; the world frame for the base),
    so that each link waits on no memory."""
    A = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    o0 = o1 = o2 = 0.0
    for k in range(q.shape[0]):
        kind = int(L[k, _KIND])
        revolute = L[k, _TYPE] == 0
        if kind >= 0:
            s, c = math.sin(q[k]), math.cos(q[k])
            negative = kind % 6 >= 3
            if negative:  # about −e_a: the turn by −θ about e_a
                s = -s
            B = A if kind >= 6 else _times(A, _matrix(L, k, _ROT))
            r0, r1, r2, h0 = _turned(kind % 3, c, s, B[0], B[1], B[2])
            r3, r4, r5, h1 = _turned(kind % 3, c, s, B[3], B[4], B[5])
            r6, r7, r8, h2 = _turned(kind % 3, c, s, B[6], B[7], B[8])
            if negative:
                h0, h1, h2 = -h0, -h1, -h2
            Rk = (r0, r1, r2, r3, r4, r5, r6, r7, r8)
        else:
            # the link frame in link k−1's: X exp(ŵθ) (revolute) or X (prismatic; it slides along h below)
            if revolute:
                Rk = _times(A, _folded(L, k, math.sin(q[k]), 1.0 - math.cos(q[k])))
            else:
                Rk = _times(A, _matrix(L, k, _ROT))
            # h_k = R_{k−1} X w
            x0, x1, x2 = L[k, _XAXIS], L[k, _XAXIS + 1], L[k, _XAXIS + 2]
            h0, h1, h2 = (
                A[0] * x0 + A[1] * x1 + A[2] * x2,
                A[3] * x0 + A[4] * x1 + A[5] * x2,
                A[6] * x0 + A[7] * x1 + A[8] * x2,
            )
        # O_k = O_{k−1} + R_{k−1} t (+ h_k θ_k for a prismatic joint)
        t0, t1, t2 = L[k, _POS], L[k, _POS + 1], L[k, _POS + 2]
        o0, o1, o2 = (
            o0 + A[0] * t0 + A[1] * t1 + A[2] * t2,
            o1 + A[3] * t0 + A[4] * t1 + A[5] * t2,
            o2 + A[6] * t0 + A[7] * t1 + A[8] * t2,
        )
        if not revolute:
            o0, o1, o2 = o0 + h0 * q[k], o1 + h1 * q[k], o2 + h2 * q[k]
        R[k, 0, 0], R[k, 0, 1], R[k, 0, 2] = Rk[0], Rk[1], Rk[2]
        R[k, 1, 0], R[k, 1, 1], R[k, 1, 2] = Rk[3], Rk[4], Rk[5]
        R[k, 2, 0], R[k, 2, 1], R[k, 2, 2] = Rk[6], Rk[7], Rk[8]
        h[k, 0], h[k, 1], h[k, 2] = h0, h1, h2
        p[k, 0], p[k, 1], p[k, 2] = o0, o1, o2
        A = Rk


@njit(cache=True, inline="always")
def bias_acceleration(w, l, x, revolute):
    """The bias acceleration a_k (eq. 3.30) from the parent's angular velocity w = ω_{k−1}, l = l_{k−1,k}
    and x = h_k θ̇_k: [ω × x; ω × (ω × l)] for a revolute joint; for a prismatic one [0; ω × (ω × l) + 2 ω × x],
    the Coriolis term of its origin sliding in link k−1."""
    u, c = cross(w, cross(w, l)), cross(w, x)
    if revolute:
        return c, u
    return (0.0, 0.0, 0.0), add(u, scale(c, 2.0))


@njit(cache=True)
def motion(L, h, p, qd, V, a):
    """Spatial velocities V_k = φ_{k,k−1} V_{k−1} + H_k θ̇_k (eq. 3.9) and bias accelerations a_k (eq. 3.30)
    of all links in one base-to-tip pass."""
    w = v = (0.0, 0.0, 0.0)
    for k in range(qd.shape[0]):
        l, x = offset(p, k), scale(row(h, k), qd[k])
        a_ang, a_lin = bias_acceleration(w, l, x, L[k, _TYPE] == 0)
        w, v = motion_from_parent(w, v, l)
        if L[k, _TYPE] == 0:
            w = add(w, x)
        else:
            v = add(v, x)
        store6(a, k, a_ang, a_lin)
        store6(V, k, w, v)


@njit(cache=True)
def jacobian_kernel(L, q, J):
    """Column k of the tip Jacobian: [h_k; h_k × (p_t − O_k)] (revolute) or [0; h_k] (prismatic). Returns
    False when q has an entry that is not finite."""
    n = q.shape[0]
    return jacobian_in(L, q, np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), J)


@njit(cache=True, inline="always")
def jacobian_in(L, q, R, p, h, J):
    """:func:`jacobian_kernel` with the pose arrays R, p, h given (a workspace)."""
    if not _finite(q):
        return False
    n = q.shape[0]
    poses(L, q, R, p, h)
    t = L[n, _POS : _POS + 3]
    pt = (
        p[n - 1, 0] + R[n - 1, 0, 0] * t[0] + R[n - 1, 0, 1] * t[1] + R[n - 1, 0, 2] * t[2],
        p[n - 1, 1] + R[n - 1, 1, 0] * t[0] + R[n - 1, 1, 1] * t[1] + R[n - 1, 1, 2] * t[2],
        p[n - 1, 2] + R[n - 1, 2, 0] * t[0] + R[n - 1, 2, 1] * t[1] + R[n - 1, 2, 2] * t[2],
    )
    for k in range(n):
        if L[k, _TYPE] == 0:
            d0, d1, d2 = pt[0] - p[k, 0], pt[1] - p[k, 1], pt[2] - p[k, 2]
            J[0, k], J[1, k], J[2, k] = h[k, 0], h[k, 1], h[k, 2]
            J[3, k] = h[k, 1] * d2 - h[k, 2] * d1
            J[4, k] = h[k, 2] * d0 - h[k, 0] * d2
            J[5, k] = h[k, 0] * d1 - h[k, 1] * d0
        else:
            J[0, k] = J[1, k] = J[2, k] = 0.0
            J[3, k], J[4, k], J[5, k] = h[k, 0], h[k, 1], h[k, 2]
    return True


@njit(cache=True)
def tip_pose_kernel(L, R, p, Rt, pt):
    """The tip frame's world rotation Rt and origin pt from the link poses of :func:`poses`: the last link's
    pose times the tip frame (the table's last row)."""
    n = L.shape[0] - 1
    for i in range(3):
        for j in range(3):
            Rt[i, j] = (
                R[n - 1, i, 0] * L[n, _ROT + j]
                + R[n - 1, i, 1] * L[n, _ROT + 3 + j]
                + R[n - 1, i, 2] * L[n, _ROT + 6 + j]
            )
        pt[i] = (
            p[n - 1, i]
            + R[n - 1, i, 0] * L[n, _POS]
            + R[n - 1, i, 1] * L[n, _POS + 1]
            + R[n - 1, i, 2] * L[n, _POS + 2]
        )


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


@njit(cache=True)
def api_rows(n):
    """Rows of the api model for n joints: the compiled model's n + 1, then room for the workspace (52n + 90
    entries, the most any _api kernel uses: forward dynamics) and one entry after it, the last, which holds n."""
    return n + 1 + (52 * n + 90 + LINK_WIDTH) // LINK_WIDTH


@njit(cache=True, inline="always")
def api_parts(A):
    """(L, w, n) of the api model A (api_model): its compiled model, its flat workspace and the number of joints;
    n = 0 if A is not the size the n it holds says."""
    n = int(A[A.shape[0] - 1, LINK_WIDTH - 1])
    if n < 1 or A.shape[0] != api_rows(n) or A.shape[1] != LINK_WIDTH:
        n = 0
    return _view(A, 0, (n + 1, LINK_WIDTH)), _view(A, (n + 1) * LINK_WIDTH, (52 * n + 90,)), n


@njit(cache=True, inline="always")
def pose_work(w, n):
    """The link poses' work arrays (R (n, 3, 3), p (n, 3), h (n, 3) of :func:`poses`) at the start of the
    workspace w, where every _api kernel keeps them: its entries 0 … 15n − 1."""
    return _block3(w, 0, n), _block(w, 9 * n, n, 3), _block(w, 12 * n, n, 3)


@_api_kernel(_F64_2D, _F64_1D, _F64_2D)
def jacobian_api(A, q, J):
    """The per-call kernel of :func:`jacobian`: the tip Jacobian (6, n) at ``q`` into ``J``, with the workspace of
    the API model ``A`` (:func:`api_model`); False when an input does not fit or is not finite."""
    L, w, n = api_parts(A)
    if not (n > 0 and _fits(q, n) and J.shape[0] == 6 and J.shape[1] == n and _apart(J, q)):
        return False
    R, p, h = pose_work(w, n)
    return jacobian_in(L, q, R, p, h, J)


_jacobian_entry = _lazy_entry(jacobian_api, globals(), "_jacobian_entry")


def api_model(chain: SerialChain, gravity=None) -> tuple:
    """(api model, n, a zero vector, (n, n), (6, n)) for the chain, kept with it (``gravity`` None: the default).
    The api model is the compiled model's rows, then those of the _api kernels' workspace, its last entry n
    (api_parts). The shapes are for np.empty, which takes a tuple made once 25 ns faster than a new one."""
    key = "api" if gravity is None else ("api", *map(float, as_vector(gravity, 3, "gravity")))
    entry = chain._cache.get(key)
    if entry is None:
        n = chain.dof
        A = np.zeros((api_rows(n), LINK_WIDTH))
        A[: n + 1] = compiled_model(chain, gravity)
        A[-1, -1] = n
        entry = chain._cache[key] = (A, n, np.zeros(n), (n, n), (6, n))
    return entry


def pose_arrays(chain: SerialChain, q: np.ndarray):
    """The world rotations R (n, 3, 3), origins p (n, 3) and joint axes h (n, 3) of every link frame at ``q``
    (the base-to-tip pass of :func:`forward_kinematics`), as new arrays."""
    n = chain.dof
    R, p, h = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    poses(compiled_model(chain), q, R, p, h)
    return R, p, h


def forward_kinematics(chain: SerialChain, q) -> Kinematics:
    """World poses of every link frame and of the tip frame at configuration ``q``."""
    q = as_vector(q, chain.dof, "q")
    R, p, h = pose_arrays(chain, q)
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
    _, p, h = pose_arrays(chain, q)
    V, a = np.empty((chain.dof, 6)), np.empty((chain.dof, 6))
    motion(compiled_model(chain), h, p, qd, V, a)
    return V


def phi(l) -> np.ndarray:
    """The rigid-body propagation operator φ = [[I, 0], [−l̂, I]] over the vector ``l`` (eq. 3.6, 3.17)."""
    l = np.asarray(l, dtype=np.float64)
    P = np.eye(6)
    P[3:, :3] = -np.array([[0.0, -l[2], l[1]], [l[2], 0.0, -l[0]], [-l[1], l[0], 0.0]])
    return P


@_public_call("jacobian_api", model="api_model", shape="jacobian", entry="_jacobian_entry")
def jacobian(chain: SerialChain, q, *, out=None) -> np.ndarray:
    """The 6×n tip Jacobian J = φ_t Φ H (eq. 3.22), rows ``[ω; v]`` (eq. 3.24) of the tip point, world axes.

    Column k is φ_{t,k} H_k, which for a revolute joint is ``[h_k; h_k × (p_t − O_k)]`` and for a prismatic
    joint ``[0; h_k]``. ``out``: a (6, n) float64 array to write J into.
    """
