"""SOA recursions over a kinematic tree (thesis ch. 3 generalised by the parent array; Jain's tree form).

The operators of ch. 3 stay block-triangular when the chain branches, once "k − 1" reads "the parent of k",
``℘(k)`` (the tree's parent array, :class:`~soarobot.model.tree.KinematicTree`):

* φ_{k,℘(k)} = [[I, 0], [−l̂, I]] with l = O_k − O_℘(k) (eq. 3.6), and Φ's block (i, j) is φ_{i,j} when body j
  is on the path from body i to the base (j ⪯ i), zero otherwise (eq. 3.13 over a tree);
* V_k = φ_{k,℘(k)} V_℘(k) + H_k θ̇_k (eq. 3.9), V̇_k = φ_{k,℘(k)} V̇_℘(k) + H_k θ̈_k + a_k (eq. 3.29);
* F_k = Σ_{c: ℘(c) = k} φ_{c,k}ᵀ F_c + M_k V̇_k + b_k (eq. 3.32 summed over the children), τ_k = H_kᵀ F_k (eq. 3.35);
* 𝓜 = Hᵀ Φᵀ M Φ H (eq. 3.43) and C = Hᵀ Φᵀ (M Φ a + b) (eq. 3.44) with that Φ: 𝓜_jk = 0 unless one of j, k
  supports the other.

Every quantity is in world-frame components about the body origin O_k, as in
:mod:`soarobot.recursions.dynamics` (the serial chain's kernels, which this module does not change): spatial
vectors are ``[ω; v]``, forces ``[n; f]``, H_k = [h_k; 0] (revolute, eq. 3.7) or [0; h_k] (prismatic, eq. 3.8),
link k's spatial inertia about O_k is eq. 3.38, gravity enters as the base acceleration V̇_0 = [0; −g].

The compiled tree is one float table, a row per joint and a last row for gravity; its columns are private to
this module. Joints are numbered parents first (``parent[k] < k``), so every base-to-tip pass is a loop up
over k and every tip-to-base pass a loop down, each body's children being done before it is reached.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ..foundation._numba import njit

from ..foundation.checks import as_vector
from ..foundation.errors import SoarobotError
from ..foundation._numba import finite as _finite
from ..foundation._numba import fits as _fits
from ..model.spatial import add, cross, dot, row, scale, store6, load6
from ..model.tree import KinematicTree
from .kinematics import GRAVITY, bias_acceleration, phi
from .dynamics import OperatorAlgebra

# Columns of the compiled tree: joint type, parent joint (−1 the base), unit axis (joint frame), placement
# rotation (row-major) and translation (parent body frame), mass, first moment m·c and rotational inertia about
# O_k (body frame, row-major), armature, damping. Last row: gravity (world) in its first three entries.
_TYPE, _PARENT, _AXIS, _ROT, _POS, _MASS, _FIRST, _INERTIA, _ARMATURE, _DAMPING = 0, 1, 2, 5, 14, 17, 18, 21, 30, 31
TREE_WIDTH = 32


def compiled_tree(tree: KinematicTree, gravity=None) -> np.ndarray:
    """The kernels' table of ``tree`` for ``gravity`` (default :data:`GRAVITY`), built once and kept with it."""
    if gravity is None:
        table = tree._cache.get("table")
        if table is not None:
            return table
    g = GRAVITY if gravity is None else as_vector(gravity, 3, "gravity")
    key = ("table", *map(float, g))
    table = tree._cache.get(key)
    if table is None:
        n = tree.dof
        table = np.zeros((n + 1, TREE_WIDTH))
        for k in range(n):
            m, c, Ic = tree.masses[k], tree.coms[k], tree.inertias[k]
            Jo = Ic + m * (c @ c * np.eye(3) - np.outer(c, c))
            table[k, _TYPE] = tree.joint_types[k]
            table[k, _PARENT] = tree.parent[k]
            table[k, _AXIS : _AXIS + 3] = tree.axes[k]
            table[k, _ROT : _ROT + 9] = tree.placements[k][:3, :3].reshape(-1)
            table[k, _POS : _POS + 3] = tree.placements[k][:3, 3]
            table[k, _MASS] = m
            table[k, _FIRST : _FIRST + 3] = m * c
            table[k, _INERTIA : _INERTIA + 9] = Jo.reshape(-1)
            table[k, _ARMATURE] = tree.armature[k]
            table[k, _DAMPING] = tree.damping[k]
        table[n, :3] = g
        tree._cache[key] = table
        if gravity is None:
            tree._cache["table"] = table
    return table


# ---------------------------------------------------------------------------------------------------------
# compiled kernels
# ---------------------------------------------------------------------------------------------------------
@njit(cache=True)
def tree_poses(T, q, R, p, h):
    """World rotation R[k], origin p[k] = O_k and joint axis h[k] of every body: T_k = T_℘(k) X_k exp(ŵ_k θ_k)
    (revolute; Rodrigues, eq. 2.14) or T_℘(k) X_k with O_k slid by h_k θ_k (prismatic); the base is the world
    frame."""
    A, E = np.empty((3, 3)), np.empty((3, 3))
    for k in range(q.shape[0]):
        par = int(T[k, _PARENT])
        # A = R_℘(k) X_k, O_k = O_℘(k) + R_℘(k) t_k
        for i in range(3):
            for j in range(3):
                if par < 0:
                    A[i, j] = T[k, _ROT + 3 * i + j]
                else:
                    A[i, j] = (
                        R[par, i, 0] * T[k, _ROT + j]
                        + R[par, i, 1] * T[k, _ROT + 3 + j]
                        + R[par, i, 2] * T[k, _ROT + 6 + j]
                    )
        for i in range(3):
            if par < 0:
                p[k, i] = T[k, _POS + i]
            else:
                p[k, i] = (
                    p[par, i]
                    + R[par, i, 0] * T[k, _POS]
                    + R[par, i, 1] * T[k, _POS + 1]
                    + R[par, i, 2] * T[k, _POS + 2]
                )
        w0, w1, w2 = T[k, _AXIS], T[k, _AXIS + 1], T[k, _AXIS + 2]
        for i in range(3):
            h[k, i] = A[i, 0] * w0 + A[i, 1] * w1 + A[i, 2] * w2
        if T[k, _TYPE] == 0:
            s, v = math.sin(q[k]), 1.0 - math.cos(q[k])
            # E = I + s ŵ + v ŵ² (ŵ² = w wᵀ − I for a unit w), R_k = A E
            E[0, 0], E[0, 1], E[0, 2] = 1.0 + v * (w0 * w0 - 1.0), -s * w2 + v * w0 * w1, s * w1 + v * w0 * w2
            E[1, 0], E[1, 1], E[1, 2] = s * w2 + v * w1 * w0, 1.0 + v * (w1 * w1 - 1.0), -s * w0 + v * w1 * w2
            E[2, 0], E[2, 1], E[2, 2] = -s * w1 + v * w2 * w0, s * w0 + v * w2 * w1, 1.0 + v * (w2 * w2 - 1.0)
            for i in range(3):
                for j in range(3):
                    R[k, i, j] = A[i, 0] * E[0, j] + A[i, 1] * E[1, j] + A[i, 2] * E[2, j]
        else:
            for i in range(3):
                for j in range(3):
                    R[k, i, j] = A[i, j]
                p[k, i] += h[k, i] * q[k]


@njit(cache=True)
def _l(p, k, par):
    """l_{℘(k),k} = O_k − O_℘(k) (the base's origin is the world's)."""
    if par < 0:
        return p[k, 0], p[k, 1], p[k, 2]
    return p[k, 0] - p[par, 0], p[k, 1] - p[par, 1], p[k, 2] - p[par, 2]


@njit(cache=True)
def tree_motion(T, p, h, qd, V, a):
    """V_k = φ_{k,℘(k)} V_℘(k) + H_k θ̇_k (eq. 3.9) and the bias accelerations a_k (eq. 3.30) of every body."""
    for k in range(qd.shape[0]):
        par = int(T[k, _PARENT])
        if par < 0:
            w = v = (0.0, 0.0, 0.0)
        else:
            w, v = load6(V, par)
        l, x = _l(p, k, par), scale(row(h, k), qd[k])
        a_ang, a_lin = bias_acceleration(w, l, x, T[k, _TYPE] == 0)
        v = add(v, cross(w, l))
        if T[k, _TYPE] == 0:
            w = add(w, x)
        else:
            v = add(v, x)
        store6(a, k, a_ang, a_lin)
        store6(V, k, w, v)


@njit(cache=True)
def _world_body(T, R, k):
    """Body k's first moment c = R m·l_c (a 3-tuple) and rotational inertia about O_k, J = R J_o Rᵀ (a
    row-major 9-tuple), in world axes."""
    I = _INERTIA
    c = (
        R[k, 0, 0] * T[k, _FIRST] + R[k, 0, 1] * T[k, _FIRST + 1] + R[k, 0, 2] * T[k, _FIRST + 2],
        R[k, 1, 0] * T[k, _FIRST] + R[k, 1, 1] * T[k, _FIRST + 1] + R[k, 1, 2] * T[k, _FIRST + 2],
        R[k, 2, 0] * T[k, _FIRST] + R[k, 2, 1] * T[k, _FIRST + 1] + R[k, 2, 2] * T[k, _FIRST + 2],
    )
    # rows of R J_o
    a0 = (
        R[k, 0, 0] * T[k, I] + R[k, 0, 1] * T[k, I + 3] + R[k, 0, 2] * T[k, I + 6],
        R[k, 0, 0] * T[k, I + 1] + R[k, 0, 1] * T[k, I + 4] + R[k, 0, 2] * T[k, I + 7],
        R[k, 0, 0] * T[k, I + 2] + R[k, 0, 1] * T[k, I + 5] + R[k, 0, 2] * T[k, I + 8],
    )
    a1 = (
        R[k, 1, 0] * T[k, I] + R[k, 1, 1] * T[k, I + 3] + R[k, 1, 2] * T[k, I + 6],
        R[k, 1, 0] * T[k, I + 1] + R[k, 1, 1] * T[k, I + 4] + R[k, 1, 2] * T[k, I + 7],
        R[k, 1, 0] * T[k, I + 2] + R[k, 1, 1] * T[k, I + 5] + R[k, 1, 2] * T[k, I + 8],
    )
    a2 = (
        R[k, 2, 0] * T[k, I] + R[k, 2, 1] * T[k, I + 3] + R[k, 2, 2] * T[k, I + 6],
        R[k, 2, 0] * T[k, I + 1] + R[k, 2, 1] * T[k, I + 4] + R[k, 2, 2] * T[k, I + 7],
        R[k, 2, 0] * T[k, I + 2] + R[k, 2, 1] * T[k, I + 5] + R[k, 2, 2] * T[k, I + 8],
    )
    r0, r1, r2 = row(R[k], 0), row(R[k], 1), row(R[k], 2)
    J = (
        dot(a0, r0),
        dot(a0, r1),
        dot(a0, r2),
        dot(a1, r0),
        dot(a1, r1),
        dot(a1, r2),
        dot(a2, r0),
        dot(a2, r1),
        dot(a2, r2),
    )
    return c, J


@njit(cache=True)
def _spatial_inertia(T, R, k, M):
    """M_k about O_k in world axes (eq. 3.38): [[J, ĉ], [−ĉ, m I]] with c = R m·l_c."""
    c, J = _world_body(T, R, k)
    m = T[k, _MASS]
    for i in range(3):
        for j in range(3):
            M[i, j] = J[3 * i + j]
            M[3 + i, 3 + j] = m if i == j else 0.0
    M[0, 3], M[1, 4], M[2, 5] = 0.0, 0.0, 0.0
    M[0, 4], M[0, 5], M[1, 3], M[1, 5], M[2, 3], M[2, 4] = -c[2], c[1], c[2], -c[0], -c[1], c[0]
    for i in range(3):
        for j in range(3):
            M[3 + i, j] = -M[i, 3 + j]


@njit(cache=True)
def _times3(J, x):
    """J x for a row-major 9-tuple J."""
    return (
        J[0] * x[0] + J[1] * x[1] + J[2] * x[2],
        J[3] * x[0] + J[4] * x[1] + J[5] * x[2],
        J[6] * x[0] + J[7] * x[1] + J[8] * x[2],
    )


@njit(cache=True)
def _link_force(T, R, k, w, A_ang, A_lin):
    """M_k A + b_k (eqs. 3.32, 3.38, 3.40) for body k turning at ω = w with A = [ω̇; v̇]:
    [J ω̇ + c × v̇ + ω × Jω; m v̇ + ω̇ × c + ω × (ω × c)], world axes."""
    c, J = _world_body(T, R, k)
    f_ang = add(_times3(J, A_ang), add(cross(c, A_lin), cross(w, _times3(J, w))))
    f_lin = add(add(scale(A_lin, T[k, _MASS]), cross(A_ang, c)), cross(w, cross(w, c)))
    return f_ang, f_lin


@njit(cache=True)
def _project(T, h, k, F):
    """H_kᵀ F: h_k · n (revolute) or h_k · f (prismatic)."""
    off = 0 if T[k, _TYPE] == 0 else 3
    return h[k, 0] * F[off] + h[k, 1] * F[off + 1] + h[k, 2] * F[off + 2]


@njit(cache=True)
def _force_up(F, l, out):
    """out += φ_{k,℘(k)}ᵀ F = [n + l × f; f] for l = O_k − O_℘(k): a force moved from O_k to its parent's origin."""
    out[0] += F[0] + (l[1] * F[5] - l[2] * F[4])
    out[1] += F[1] + (l[2] * F[3] - l[0] * F[5])
    out[2] += F[2] + (l[0] * F[4] - l[1] * F[3])
    out[3] += F[3]
    out[4] += F[4]
    out[5] += F[5]


@njit(cache=True)
def _inertia_up(P, l, out, X):
    """out += φᵀ P φ for a 6×6 P at O_k and φ = φ_{k,℘(k)} = [[I, 0], [−l̂, I]]: the inertia moved to O_℘(k).
    X is a 6×6 scratch array. With L = l̂: X = P φ changes P's first three columns by −P[:, 3:] L, and φᵀ X its
    first three rows by L X[3:, :] (since (−L)ᵀ = L)."""
    l0, l1, l2 = l
    for i in range(6):
        p3, p4, p5 = P[i, 3], P[i, 4], P[i, 5]
        # (P[:, 3:] L)[i, :] with L = [[0, −l2, l1], [l2, 0, −l0], [−l1, l0, 0]]
        X[i, 0] = P[i, 0] - (p4 * l2 - p5 * l1)
        X[i, 1] = P[i, 1] - (-p3 * l2 + p5 * l0)
        X[i, 2] = P[i, 2] - (p3 * l1 - p4 * l0)
        X[i, 3], X[i, 4], X[i, 5] = p3, p4, p5
    for j in range(6):
        x3, x4, x5 = X[3, j], X[4, j], X[5, j]
        out[0, j] += X[0, j] + (-l2 * x4 + l1 * x5)
        out[1, j] += X[1, j] + (l2 * x3 - l0 * x5)
        out[2, j] += X[2, j] + (-l1 * x3 + l0 * x4)
        out[3, j] += x3
        out[4, j] += x4
        out[5, j] += x5


@njit("boolean(float64[:, ::1], float64[::1], float64[::1], float64[::1], float64[::1])", cache=True)
def tree_rnea(T, q, qd, qdd, tau):
    """Newton–Euler inverse dynamics over the tree. O(n).

    Base to tip (k up): V_k = φ_{k,℘(k)} V_℘(k) + H_k θ̇_k (eq. 3.9), V̇_k = φ_{k,℘(k)} V̇_℘(k) + H_k θ̈_k + a_k
    (eq. 3.29) from V̇_0 = [0; −g], f_k = M_k V̇_k + b_k. Tip to base (k down): F_k = f_k + Σ_children
    φ_{c,k}ᵀ F_c (eq. 3.32), τ_k = H_kᵀ F_k (eq. 3.35) plus armature θ̈ and damping θ̇. Returns False when an
    input is not finite."""
    n = T.shape[0] - 1
    if not (_fits(q, n) and _fits(qd, n) and _fits(qdd, n) and tau.shape[0] == n):
        return False
    if not (_finite(q) and _finite(qd) and _finite(qdd)):
        return False
    n = q.shape[0]
    R, p, h = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    V, A, F = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6))
    tree_poses(T, q, R, p, h)
    g = (T[n, 0], T[n, 1], T[n, 2])
    for k in range(n):
        par = int(T[k, _PARENT])
        if par < 0:
            w = v = A_ang = (0.0, 0.0, 0.0)
            A_lin = (-g[0], -g[1], -g[2])
        else:
            w, v = load6(V, par)
            A_ang, A_lin = load6(A, par)
        l, h_k = _l(p, k, par), row(h, k)
        x, y = scale(h_k, qd[k]), scale(h_k, qdd[k])
        a_ang, a_lin = bias_acceleration(w, l, x, T[k, _TYPE] == 0)
        v = add(v, cross(w, l))
        A_lin = add(A_lin, cross(A_ang, l))
        if T[k, _TYPE] == 0:
            w = add(w, x)
            A_ang, A_lin = add(add(A_ang, y), a_ang), add(A_lin, a_lin)
        else:
            v = add(v, x)
            A_lin = add(add(A_lin, y), a_lin)
        store6(V, k, w, v)
        store6(A, k, A_ang, A_lin)
        f_ang, f_lin = _link_force(T, R, k, w, A_ang, A_lin)
        store6(F, k, f_ang, f_lin)
    for k in range(n - 1, -1, -1):
        tau[k] = _project(T, h, k, F[k]) + T[k, _ARMATURE] * qdd[k] + T[k, _DAMPING] * qd[k]
        par = int(T[k, _PARENT])
        if par >= 0:
            _force_up(F[k], _l(p, k, par), F[par])
    return True


@njit("boolean(float64[:, ::1], float64[::1], float64[:, ::1])", cache=True)
def tree_crba(T, q, Mq):
    """Mass matrix by composite bodies over the tree. Tip to base: R_k = M_k + Σ_children φ_{c,k}ᵀ R_c φ_{c,k}
    (the composite body of k's subtree about O_k, kept as its mass, first moment and rotational inertia, which
    φᵀ R φ moves by the parallel-axis theorem); column k: F = R_k H_k, 𝓜_kk = H_kᵀ F + armature, then up the
    support, F ← φ_{j,℘(j)}ᵀ F and 𝓜_{℘(j),k} = H_℘(j)ᵀ F (eq. 3.43, 𝓜_jk = H_jᵀ φ_{k,j}ᵀ R_k H_k for j ⪯ k;
    zero off the support). O(n · depth). Returns False when q is not finite."""
    n = T.shape[0] - 1
    if not (_fits(q, n) and Mq.shape[0] == n and Mq.shape[1] == n):
        return False
    if not _finite(q):
        return False
    n = q.shape[0]
    R, p, h = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    tree_poses(T, q, R, p, h)
    # the composite body of each subtree about O_k: mass, first moment c and rotational inertia J (world axes)
    Cm, Cc, CJ = np.empty(n), np.empty((n, 3)), np.empty((n, 9))
    for k in range(n):
        c, J = _world_body(T, R, k)
        Cm[k] = T[k, _MASS]
        for i in range(3):
            Cc[k, i] = c[i]
        for i in range(9):
            CJ[k, i] = J[i]
    F, G = np.empty(6), np.empty(6)
    for i in range(n):
        for j in range(n):
            Mq[i, j] = 0.0
    for k in range(n - 1, -1, -1):
        m, c, h_k = Cm[k], row(Cc, k), row(h, k)
        # F = R_k H_k: [J h; h × c] (revolute) or [c × h; m h] (prismatic)
        if T[k, _TYPE] == 0:
            f_ang = (
                CJ[k, 0] * h_k[0] + CJ[k, 1] * h_k[1] + CJ[k, 2] * h_k[2],
                CJ[k, 3] * h_k[0] + CJ[k, 4] * h_k[1] + CJ[k, 5] * h_k[2],
                CJ[k, 6] * h_k[0] + CJ[k, 7] * h_k[1] + CJ[k, 8] * h_k[2],
            )
            f_lin = cross(h_k, c)
        else:
            f_ang, f_lin = cross(c, h_k), scale(h_k, m)
        F[0], F[1], F[2] = f_ang
        F[3], F[4], F[5] = f_lin
        Mq[k, k] = _project(T, h, k, F) + T[k, _ARMATURE]
        j = k
        while int(T[j, _PARENT]) >= 0:
            par = int(T[j, _PARENT])
            G[:] = 0.0
            _force_up(F, _l(p, j, par), G)
            F[:] = G
            j = par
            Mq[j, k] = Mq[k, j] = _project(T, h, j, F)
        par = int(T[k, _PARENT])
        if par >= 0:
            # moved to O_℘(k) = O_k − l: J' = J + 2(c·l)I − c lᵀ − l cᵀ + m(l·l I − l lᵀ), c' = c + m l
            l = _l(p, k, par)
            cl, ll = dot(c, l), dot(l, l)
            for i in range(3):
                for j2 in range(3):
                    CJ[par, 3 * i + j2] += (
                        CJ[k, 3 * i + j2]
                        - c[i] * l[j2]
                        - l[i] * c[j2]
                        - m * l[i] * l[j2]
                        + ((2.0 * cl + m * ll) if i == j2 else 0.0)
                    )
                Cc[par, i] += c[i] + m * l[i]
            Cm[par] += m
    return True


@njit("boolean(float64[:, ::1], float64[::1], float64[::1], float64[::1], float64[::1])", cache=True)
def tree_aba(T, q, qd, tau, qdd):
    """Forward dynamics by the articulated-body recursion over the tree (Jain's innovations factorization of
    𝓜 with the parent array), O(n).

    Tip to base (k down): P_k = M_k + Σ_children φᵀ P⁺_c φ, D_k = H_kᵀ P_k H_k + armature, G_k = P_k H_k / D_k,
    P⁺_k = P_k − G_k D_k G_kᵀ, z_k = Σ_children φᵀ z⁺_c + P_k a_k + b_k, ε_k = τ_k − damping θ̇_k − H_kᵀ z_k,
    z⁺_k = z_k + G_k ε_k. Base to tip (k up): α⁺_k = φ_{k,℘(k)} α_℘(k) (α_0 = [0; −g]),
    θ̈_k = ε_k / D_k − G_kᵀ α⁺_k, α_k = α⁺_k + H_k θ̈_k + a_k. Returns False when an input is not finite or a
    D_k is not positive (a joint that moves no inertia)."""
    n = T.shape[0] - 1
    if not (_fits(q, n) and _fits(qd, n) and _fits(tau, n) and qdd.shape[0] == n):
        return False
    if not (_finite(q) and _finite(qd) and _finite(tau)):
        return False
    n = q.shape[0]
    R, p, h = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    V, a = np.empty((n, 6)), np.empty((n, 6))
    tree_poses(T, q, R, p, h)
    tree_motion(T, p, h, qd, V, a)
    P = np.zeros((n, 6, 6))
    z = np.zeros((n, 6))
    G = np.empty((n, 6))
    nu = np.empty(n)
    Mk, X, Pp = np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6))
    PH, zp = np.empty(6), np.empty(6)
    for k in range(n - 1, -1, -1):
        _spatial_inertia(T, R, k, Mk)
        P[k] += Mk
        w, _ = load6(V, k)
        b_ang, b_lin = _link_force(T, R, k, w, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        b = (b_ang[0], b_ang[1], b_ang[2], b_lin[0], b_lin[1], b_lin[2])
        off = 0 if T[k, _TYPE] == 0 else 3
        for i in range(6):
            s = b[i]
            for j in range(6):
                s += P[k, i, j] * a[k, j]
            z[k, i] += s
            PH[i] = P[k, i, off] * h[k, 0] + P[k, i, off + 1] * h[k, 1] + P[k, i, off + 2] * h[k, 2]
        D = _project(T, h, k, PH) + T[k, _ARMATURE]
        if not D > 0.0:  # the joint moves no inertia: 𝓜 is singular (the Python side says so)
            return False
        eps = tau[k] - T[k, _DAMPING] * qd[k] - _project(T, h, k, z[k])
        nu[k] = eps / D
        for i in range(6):
            G[k, i] = PH[i] / D
        par = int(T[k, _PARENT])
        if par >= 0:
            for i in range(6):
                for j in range(6):
                    Pp[i, j] = P[k, i, j] - PH[i] * G[k, j]
                zp[i] = z[k, i] + G[k, i] * eps
            l = _l(p, k, par)
            _inertia_up(Pp, l, P[par], X)
            _force_up(zp, l, z[par])
    alpha = np.empty((n, 6))
    g = (T[n, 0], T[n, 1], T[n, 2])
    for k in range(n):
        par = int(T[k, _PARENT])
        if par < 0:
            A_ang, A_lin = (0.0, 0.0, 0.0), (-g[0], -g[1], -g[2])
        else:
            A_ang, A_lin = load6(alpha, par)
        A_lin = add(A_lin, cross(A_ang, _l(p, k, par)))
        s = nu[k] - (
            G[k, 0] * A_ang[0]
            + G[k, 1] * A_ang[1]
            + G[k, 2] * A_ang[2]
            + G[k, 3] * A_lin[0]
            + G[k, 4] * A_lin[1]
            + G[k, 5] * A_lin[2]
        )
        qdd[k] = s
        x = scale(row(h, k), s)
        if T[k, _TYPE] == 0:
            A_ang = add(A_ang, x)
        else:
            A_lin = add(A_lin, x)
        store6(alpha, k, add(A_ang, (a[k, 0], a[k, 1], a[k, 2])), add(A_lin, (a[k, 3], a[k, 4], a[k, 5])))
    return True


@njit("boolean(float64[:, ::1], float64[::1], float64[::1], float64[::1], float64[::1], float64[:, ::1])", cache=True)
def tree_mass_regressor(T, q, qd, qd_r, qdd_r, Y):
    """Column k of Y: the joint torques caused by body k's inertia per kilogram (eq. 5.1 over the tree), for the
    reference motion (q̇_r, q̈_r) seen at the actual velocity q̇ (Slotine & Li 1987), as the chain's
    ``dynamics._mass_regressor_in`` with the parent array: A_k = φ_{k,℘(k)} A_℘(k) + H_k q̈_r + V_k × H_k q̇_r
    (Plücker form at O_k), f_k = M̄_k A_k + V_k ×* (M̄_k V_r,k) with M̄_k = M_k / m_k, and column k is
    H_jᵀ φ_{k,j}ᵀ f_k for the joints j supporting body k, zero elsewhere. With q̇_r = q̇ and q̈_r = q̈, Y·m is the
    inverse dynamics without armature and damping. O(n · depth). Returns False when an input is not finite."""
    n = T.shape[0] - 1
    if not (
        _fits(q, n) and _fits(qd, n) and _fits(qd_r, n) and _fits(qdd_r, n) and Y.shape[0] == n and Y.shape[1] == n
    ):
        return False
    if not (_finite(q) and _finite(qd) and _finite(qd_r) and _finite(qdd_r)):
        return False
    n = q.shape[0]
    R, p, h = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    V, Vr, a, A = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6))
    tree_poses(T, q, R, p, h)
    tree_motion(T, p, h, qd, V, a)
    tree_motion(T, p, h, qd_r, Vr, a)
    g = (T[n, 0], T[n, 1], T[n, 2])
    F = np.empty(6)
    G = np.empty(6)
    for k in range(n):
        for j in range(n):
            Y[j, k] = 0.0
    for k in range(n):
        par = int(T[k, _PARENT])
        if par < 0:
            A_ang, A_lin = (0.0, 0.0, 0.0), (-g[0], -g[1], -g[2])
        else:
            A_ang, A_lin = load6(A, par)
        A_lin = add(A_lin, cross(A_ang, _l(p, k, par)))
        w, v = load6(V, k)
        h_k = row(h, k)
        x, y = scale(h_k, qd_r[k]), scale(h_k, qdd_r[k])
        if T[k, _TYPE] == 0:
            A_ang, A_lin = add(add(A_ang, y), cross(w, x)), add(A_lin, cross(v, x))
        else:
            A_lin = add(add(A_lin, y), cross(w, x))
        store6(A, k, A_ang, A_lin)
        m = T[k, _MASS]
        c, J = _world_body(T, R, k)
        cu = scale(c, 1.0 / m)
        wr, vr = load6(Vr, k)
        F_ang = add(scale(_times3(J, A_ang), 1.0 / m), cross(cu, A_lin))
        F_lin = add(A_lin, cross(A_ang, cu))
        hn = add(scale(_times3(J, wr), 1.0 / m), cross(cu, vr))
        hf = add(vr, cross(wr, cu))
        F_ang, F_lin = add(F_ang, add(cross(w, hn), cross(v, hf))), add(F_lin, cross(w, hf))
        F[0], F[1], F[2] = F_ang
        F[3], F[4], F[5] = F_lin
        Y[k, k] = _project(T, h, k, F)
        j = k
        while int(T[j, _PARENT]) >= 0:
            up = int(T[j, _PARENT])
            G[:] = 0.0
            _force_up(F, _l(p, j, up), G)
            F[:] = G
            j = up
            Y[j, k] = _project(T, h, j, F)
    return True


@njit(cache=True)
def tree_with_masses(T0, m_hat, T):
    """T = the compiled tree T0 with body k's mass, first moment and rotational inertia about O_k scaled to the
    mass m̂_k, its shape per kilogram fixed (eq. 5.1's parametrisation; the chain's ``kinematics.with_masses``):
    the model an adaptive law evaluates at its estimates. T's other entries are left as they are."""
    for k in range(m_hat.shape[0]):
        f = m_hat[k] / T0[k, _MASS]
        T[k, _MASS] = m_hat[k]
        for i in range(3):
            T[k, _FIRST + i] = f * T0[k, _FIRST + i]
        for i in range(9):
            T[k, _INERTIA + i] = f * T0[k, _INERTIA + i]


# ---------------------------------------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------------------------------------
def _vec(tree, x, name):
    """x checked and converted by as_vector (one SoarobotError naming it), contiguous float64."""
    return np.ascontiguousarray(as_vector(x, tree.dof, name), dtype=np.float64)


def _name_bad(tree, **named):
    """Raise naming the first input a kernel refused (one with an entry that is not finite)."""
    for name, x in named.items():
        as_vector(x, tree.dof, name)
    raise SoarobotError("a kernel refused its input")  # pragma: no cover - the kernels check only finiteness


def _fast(kernel, *args):
    """The kernel on the caller's arrays as they are: True when they are float64 vectors of the right length,
    finite and within bounds (the kernel checks; its signature refuses any other type with a TypeError). Else
    False, and the caller takes the checked path, which names the bad input."""
    try:
        return kernel(*args)
    except TypeError:
        return False


def _zeros(tree):
    """A zero vector of n entries, kept with the tree (the kernels only read it)."""
    z = tree._cache.get("zeros")
    if z is None:
        z = tree._cache["zeros"] = np.zeros(tree.dof)
    return z


def link_poses(tree: KinematicTree, q):
    """(R, p, h): the world rotation, origin and joint axis of every moving body (body k + 1 at index k)."""
    q = _vec(tree, q, "q")
    n = tree.dof
    R, p, h = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    if not _finite(q):
        _name_bad(tree, q=q)
    tree_poses(compiled_tree(tree), q, R, p, h)
    return R, p, h


def link_velocities(tree: KinematicTree, q, qd) -> np.ndarray:
    """(n, 6) spatial velocities [ω_k; v_k] of every moving body (v_k of its origin O_k), world axes (eq. 3.9)."""
    q, qd = _vec(tree, q, "q"), _vec(tree, qd, "qd")
    R, p, h = link_poses(tree, q)
    V, a = np.empty((tree.dof, 6)), np.empty((tree.dof, 6))
    tree_motion(compiled_tree(tree), p, h, qd, V, a)
    return V


def inverse_dynamics(tree: KinematicTree, q, qd, qdd, gravity=None) -> np.ndarray:
    """τ = 𝓜(q) θ̈ + C(q, θ̇) (+ damping θ̇), by :func:`tree_rnea`."""
    T, tau = compiled_tree(tree, gravity), np.empty(tree.dof)
    if _fast(tree_rnea, T, q, qd, qdd, tau):
        return tau
    q, qd, qdd = _vec(tree, q, "q"), _vec(tree, qd, "qd"), _vec(tree, qdd, "qdd")
    if not tree_rnea(T, q, qd, qdd, tau):
        _name_bad(tree, q=q, qd=qd, qdd=qdd)
    return tau


def bias_forces(tree: KinematicTree, q, qd, gravity=None) -> np.ndarray:
    """C(q, θ̇): Coriolis, centrifugal and gravity torques (+ damping θ̇), Pinocchio's nonLinearEffects."""
    return inverse_dynamics(tree, q, qd, _zeros(tree), gravity)


def gravity_torques(tree: KinematicTree, q, gravity=None) -> np.ndarray:
    """The gravity torques g(q), Pinocchio's computeGeneralizedGravity."""
    z = _zeros(tree)
    return inverse_dynamics(tree, q, z, z, gravity)


def mass_matrix(tree: KinematicTree, q) -> np.ndarray:
    """𝓜(q), symmetric, by :func:`tree_crba` (eq. 3.43 over the tree), armature on the diagonal."""
    T, Mq = compiled_tree(tree), np.empty((tree.dof, tree.dof))
    if _fast(tree_crba, T, q, Mq):
        return Mq
    q = _vec(tree, q, "q")
    if not tree_crba(T, q, Mq):
        _name_bad(tree, q=q)
    return Mq


def forward_dynamics(tree: KinematicTree, q, qd, tau, gravity=None) -> np.ndarray:
    """θ̈ = 𝓜⁻¹ (τ − C), by :func:`tree_aba`."""
    T, qdd = compiled_tree(tree, gravity), np.empty(tree.dof)
    if _fast(tree_aba, T, q, qd, tau, qdd):
        return qdd
    q, qd, tau = _vec(tree, q, "q"), _vec(tree, qd, "qd"), _vec(tree, tau, "tau")
    if not tree_aba(T, q, qd, tau, qdd):
        for name, x in (("q", q), ("qd", qd), ("tau", tau)):
            as_vector(x, tree.dof, name)  # raises naming an entry that is not finite
        d = np.diag(mass_matrix(tree, q))
        k = int(np.argmin(d))
        if d[k] <= 1e-12 * max(float(d.max()), 1e-300):
            raise SoarobotError(
                f"tree {tree.name!r}: forward dynamics needs a regular mass matrix, but joint "
                f"{tree.joint_names[k]!r} moves no inertia (𝓜_kk = {d[k]:.3g}: its body and every "
                "body below carry no mass or inertia about its axis, and its armature is 0)"
            )
        raise SoarobotError(
            f"tree {tree.name!r}: forward dynamics needs a regular mass matrix, but it is singular "
            "(a joint's motion duplicates others')"
        )
    return qdd


def mass_regressor(tree: KinematicTree, q, qd, qdd, qd_ref=None, gravity=None) -> np.ndarray:
    """The n×n regressor W with W·m = τ for the body masses m (eq. 5.1), by :func:`tree_mass_regressor`: column k
    holds the torques due to body k's inertia per kilogram (its shape held fixed). With ``qd_ref``, Slotine and
    Li's Y(q, q̇, q̇_r, q̈_r) with ``qdd`` as q̈_r. Armature and damping are joint terms and are not included. A
    moving body without mass has no inertia per kilogram and is refused, naming it."""
    massless = np.flatnonzero(tree.masses == 0)
    if massless.size:
        raise SoarobotError(
            f"mass_regressor: body {tree.link_names[massless[0] + 1]!r} has no mass, so it has no "
            "inertia per kilogram to regress on"
        )
    q, qd, qdd = _vec(tree, q, "q"), _vec(tree, qd, "qd"), _vec(tree, qdd, "qdd")
    qdr = qd if qd_ref is None else _vec(tree, qd_ref, "qd_ref")
    Y = np.empty((tree.dof, tree.dof))
    if not tree_mass_regressor(compiled_tree(tree, gravity), q, qd, qdr, qdd, Y):
        _name_bad(tree, q=q, qd=qd, qd_ref=qdr, qdd=qdd)
    return Y


@dataclass(frozen=True)
class TreeOperators(OperatorAlgebra):
    """The spatial operators of ch. 3 over the tree for one state, as dense matrices: ``Phi`` (6n×6n, block
    (i, j) = φ_{i,j} when j ⪯ i, else 0), ``H`` (6n×n), ``M`` (block-diagonal, eq. 3.38), ``a`` (eq. 3.30, with
    the base's gravity acceleration added to every a_k of a joint on the base), ``b`` (eq. 3.40). They exist to
    show and test the algebra; the recursions above are the fast path."""

    Phi: np.ndarray
    H: np.ndarray
    M: np.ndarray
    a: np.ndarray
    b: np.ndarray
    qd: np.ndarray
    armature: np.ndarray
    damping: np.ndarray

    @property
    def velocities(self) -> np.ndarray:
        """V = Φ H θ̇ (eq. 3.14), stacked."""
        return self.Phi @ self.H @ self.qd


def operators(tree: KinematicTree, q, qd, gravity=None) -> TreeOperators:
    """The explicit Φ, H, M, a, b of the tree at (q, θ̇), world-frame components about each O_k."""
    n = tree.dof
    q, qd = _vec(tree, q, "q"), _vec(tree, qd, "qd")
    T = compiled_tree(tree)
    R, p, h = link_poses(tree, q)
    V, a = np.empty((n, 6)), np.empty((n, 6))
    tree_motion(T, p, h, qd, V, a)
    g = GRAVITY if gravity is None else as_vector(gravity, 3, "gravity")
    for k in range(n):
        if tree.parent[k] < 0:
            a[k, 3:] -= g  # V̇_0 = [0; −g] enters through φ_{k,0} = I (the base at the world origin, at rest)
    Phi = np.zeros((6 * n, 6 * n))
    for i in range(n):
        for j in tree.ancestors(i):
            Phi[6 * i : 6 * i + 6, 6 * j : 6 * j + 6] = phi(p[i] - p[j])
    H = np.zeros((6 * n, n))
    M = np.zeros((6 * n, 6 * n))
    b = np.zeros(6 * n)
    Mk = np.empty((6, 6))
    for k in range(n):
        H[6 * k + (0 if tree.joint_types[k] == 0 else 3) : 6 * k + (3 if tree.joint_types[k] == 0 else 6), k] = h[k]
        _spatial_inertia(T, R, k, Mk)
        M[6 * k : 6 * k + 6, 6 * k : 6 * k + 6] = Mk
        w = V[k, :3]
        J, c = Mk[:3, :3], np.array([Mk[2, 4], Mk[0, 5], Mk[1, 3]])
        b[6 * k : 6 * k + 3] = np.cross(w, J @ w)
        b[6 * k + 3 : 6 * k + 6] = np.cross(w, np.cross(w, c))
    return TreeOperators(Phi, H, M, a.reshape(-1), b, qd, tree.armature.copy(), tree.damping.copy())
