"""SOA dynamics (thesis §3.3): the operator form M = HᵀΦᵀMΦH, C = HᵀΦᵀ(MΦa + b), and the O(n) recursions.

World-frame components throughout (see :mod:`soarobot.recursions.kinematics`). Link k's spatial inertia about its
frame origin O_k is eq. 3.38, ``M_k = [[J_k, m_k l̂_c], [−m_k l̂_c, m_k I]]`` with J_k the rotational inertia
about O_k and ``l_c`` the vector from O_k to the centre of mass. Spatial forces are ``[n; f]`` about O_k.

Gravity enters as an upward acceleration of the base, ``V̇_0 = [0; −g]`` (so every link feels it through
φ, which leaves a pure linear acceleration unchanged). The default ``GRAVITY`` is (0, 0, −9.81) m/s².

Joint terms: the chain's ``armature`` adds to M's diagonal and its viscous ``damping`` adds ``d ⊙ q̇`` to
the torque; both are zero unless set. Coulomb ``friction`` is not part of these functions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import get_num_threads, prange
from ..foundation._numba import njit

from ..model.chain import SerialChain
from ..foundation.checks import as_batch, as_vector
from ..foundation.errors import SoarobotError
from ..foundation._numba import F64 as _F64
from ..foundation._numba import F64_1D as _F64_1D
from ..foundation._numba import F64_2D as _F64_2D
from ..foundation._numba import api_kernel as _api_kernel
from ..foundation._numba import apart as _apart
from ..foundation._numba import asarray as _asarray
from ..foundation._numba import block as _block
from ..foundation._numba import block3 as _block3
from ..foundation._numba import finite as _finite
from ..foundation._numba import fits as _fits
from ..foundation._numba import lazy_entry as _lazy_entry
from ..foundation._numba import public_call as _public_call
from ..foundation._numba import reject as _reject
from .kinematics import GRAVITY, compiled_model, phi, spatial_axes
from .kinematics import api_model as _api_model
from .kinematics import keep
from .kinematics import api_parts as _api_parts
from .kinematics import armature as _armature
from .kinematics import base_acceleration as _base_acceleration
from .kinematics import bias_acceleration as _bias_acceleration
from .kinematics import damping as _damping
from .kinematics import first_moment as _first_moment
from .kinematics import first_moments as _first_moments
from .kinematics import inertia as _inertia
from .kinematics import inertia_times as _inertia_times
from .kinematics import mass as _mass
from .kinematics import motion as _motion
from .kinematics import pose_arrays as _pose_arrays
from .kinematics import pose_work as _pose_work
from .kinematics import poses as _poses
from .kinematics import revolute as _revolute
from .kinematics import tip_offsets as _tip_offsets
from ..model.spatial import (
    add,
    cross,
    dot,
    force_to_parent,
    load6,
    matvec,
    motion_from_parent,
    offset,
    rotate,
    rotate_back,
    row,
    scale,
    store6,
)


# ---------------------------------------------------------------------------------------------------------
# compiled kernels: the model comes in as kinematics.compiled_model (gravity included); each entry point
# checks its inputs are finite and returns False when one is not, so that the Python side can name it.
# Spatial vectors are (angular, linear) pairs of 3-vectors, moved and combined by the helpers of
# soarobot.model.spatial; each recursion below reads beside the thesis's equations and spatial_v2's ID.m,
# HandC.m and FDab.m.
# ---------------------------------------------------------------------------------------------------------
class RneaData(NamedTuple):
    """The work arrays of the Newton–Euler recursion :func:`_rnea_in`."""

    R: np.ndarray  # (n, 3, 3) world rotation of each link frame
    p: np.ndarray  # (n, 3) world origin O_k
    h: np.ndarray  # (n, 3) joint axis, world axes
    f: np.ndarray  # (n, 6) link force f_k = M_k V̇_k + b_k about O_k


class CrbaData(NamedTuple):
    """The work arrays of the composite-body recursion :func:`_crba_in`."""

    R: np.ndarray  # (n, 3, 3), p, h: the link poses, as in RneaData
    p: np.ndarray
    h: np.ndarray
    F: np.ndarray  # (n, 6) φ_{k,1}ᵀ R_k H_k: the composite body's force for a unit θ̈_k, about O_1


class AbaData(NamedTuple):
    """The work arrays of the articulated-body recursion :func:`_aba_in`."""

    R: np.ndarray  # (n, 3, 3), p, h: the link poses; c, J: the inertias, as in CrbaData
    p: np.ndarray
    h: np.ndarray
    c: np.ndarray
    J: np.ndarray
    V: np.ndarray  # (n, 6) spatial velocities V_k
    a: np.ndarray  # (n, 6) bias accelerations a_k (eq. 3.30)
    b: np.ndarray  # (n, 6) bias forces b_k (eq. 3.40)
    G: np.ndarray  # (n, 6) gains G_k = P_k H_k / D_k
    nu: np.ndarray  # (n,) ε_k / D_k
    P: np.ndarray  # (6, 6) articulated inertia P_k of the link at hand
    P_plus: np.ndarray  # (6, 6) P⁺_k = P_k − G_k D_k G_kᵀ, passed to the parent
    z: np.ndarray  # (6,) residual force z_k, then z⁺_k
    PH: np.ndarray  # (6,) P_k H_k
    alpha: np.ndarray  # (6,) acceleration α_k of the base-to-tip pass


@njit(cache=True, inline="always")
def _rnea_data(n):
    """A new :class:`RneaData` workspace for n joints (uninitialised arrays), public as ``rnea_data``."""
    return RneaData(np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 6)))


# The workspaces are allocated in a few blocks of arrays of one shape each, then named: each allocation costs
# about 30 ns, and fifteen separate arrays made forward dynamics at n = 6 about 12 % slower than five blocks.
@njit(cache=True, inline="always")
def _crba_data(n):
    """A new :class:`CrbaData` workspace for n joints (uninitialised arrays), public as ``crba_data``."""
    ph = np.empty((2, n, 3))
    return CrbaData(np.empty((n, 3, 3)), ph[0], ph[1], np.empty((n, 6)))


@njit(cache=True, inline="always")
def _aba_data(n):
    RJ, phc, VabG, PP, vec = (
        np.empty((2, n, 3, 3)),
        np.empty((3, n, 3)),
        np.empty((4, n, 6)),
        np.empty((2, 6, 6)),
        np.empty((3, 6)),
    )
    return AbaData(
        RJ[0],
        phc[0],
        phc[1],
        phc[2],
        RJ[1],
        VabG[0],
        VabG[1],
        VabG[2],
        VabG[3],
        np.empty(n),
        PP[0],
        PP[1],
        vec[0],
        vec[1],
        vec[2],
    )


# The same workspaces as views of the flat workspace w of the _api kernels (kinematics._api_parts), which
# allocate nothing.
@njit(cache=True, inline="always")
def _rnea_work(w, n):
    R, p, h = _pose_work(w, n)
    return RneaData(R, p, h, _block(w, 15 * n, n, 6))


@njit(cache=True, inline="always")
def _crba_work(w, n):
    R, p, h = _pose_work(w, n)
    return CrbaData(R, p, h, _block(w, 15 * n, n, 6))


@njit(cache=True, inline="always")
def _aba_work(w, n):
    o = 52 * n
    R, p, h = _pose_work(w, n)
    return AbaData(
        R,
        p,
        h,
        _block(w, 15 * n, n, 3),
        _block3(w, 18 * n, n),
        _block(w, 27 * n, n, 6),
        _block(w, 33 * n, n, 6),
        _block(w, 39 * n, n, 6),
        _block(w, 45 * n, n, 6),
        w[51 * n : 52 * n],
        _block(w, o, 6, 6),
        _block(w, o + 36, 6, 6),
        w[o + 72 : o + 78],
        w[o + 78 : o + 84],
        w[o + 84 : o + 90],
    )


@njit(cache=True)
def _world_inertias(L, R, c, J):
    """First moments m·l_c and rotational inertias about O_k of every link, rotated to world axes."""
    n = R.shape[0]
    for k in range(n):
        for i in range(3):
            c[k, i] = (
                R[k, i, 0] * _first_moment(L, k, 0)
                + R[k, i, 1] * _first_moment(L, k, 1)
                + R[k, i, 2] * _first_moment(L, k, 2)
            )
            # row i of R J_o, then its products with the rows of R
            t0 = (
                R[k, i, 0] * _inertia(L, k, 0, 0)
                + R[k, i, 1] * _inertia(L, k, 1, 0)
                + R[k, i, 2] * _inertia(L, k, 2, 0)
            )
            t1 = (
                R[k, i, 0] * _inertia(L, k, 0, 1)
                + R[k, i, 1] * _inertia(L, k, 1, 1)
                + R[k, i, 2] * _inertia(L, k, 2, 1)
            )
            t2 = (
                R[k, i, 0] * _inertia(L, k, 0, 2)
                + R[k, i, 1] * _inertia(L, k, 1, 2)
                + R[k, i, 2] * _inertia(L, k, 2, 2)
            )
            for j in range(3):
                J[k, i, j] = t0 * R[k, j, 0] + t1 * R[k, j, 1] + t2 * R[k, j, 2]


@njit(cache=True, inline="always")
def _link_force(L, R, k, w, A_ang, A_lin):
    """M_k A + b_k (eqs. 3.32, 3.38, 3.40) for link k turning at ω = w with spatial acceleration
    A = [ω̇; v̇]: [J ω̇ + c × v̇ + ω × Jω; m v̇ + ω̇ × c + ω × (ω × c)], with the world first moment
    c = R m·l_c and J = R J_o Rᵀ applied as R (J_o (Rᵀ x)), which is cheaper than forming J. (spatial_v2:
    ``I*a + crf(v)*I*v``.)"""
    c = rotate(R, k, _first_moments(L, k))
    Jw = rotate(R, k, _inertia_times(L, k, rotate_back(R, k, w)))
    Ja = rotate(R, k, _inertia_times(L, k, rotate_back(R, k, A_ang)))
    f_ang = add(Ja, add(cross(c, A_lin), cross(w, Jw)))
    f_lin = add(add(scale(A_lin, _mass(L, k)), cross(A_ang, c)), cross(w, cross(w, c)))
    return f_ang, f_lin


@njit(cache=True)
def _project(L, h, k, ang, lin):
    """H_kᵀ F for F = [ang; lin]: h_k · n (revolute, eq. 3.7) or h_k · f (prismatic, eq. 3.8)."""
    if _revolute(L, k):
        return dot(row(h, k), ang)
    return dot(row(h, k), lin)


@njit(cache=True)
def _project6(L, h, k, F):
    """H_kᵀ F for a spatial force in an array."""
    return _project(L, h, k, (F[0], F[1], F[2]), (F[3], F[4], F[5]))


@njit(cache=True)
def _to_parent(F, p, k):
    """F ← φ_{k+1,k}ᵀ F for a spatial force in an array: moved from O_{k+1} to O_k."""
    ang, _ = force_to_parent((F[0], F[1], F[2]), (F[3], F[4], F[5]), offset(p, k + 1))
    F[0], F[1], F[2] = ang


@njit(cache=True)
def _from_parent(A, p, k):
    """A ← φ_{k,k−1} A for a spatial acceleration in an array: moved from O_{k−1} to O_k (none at k = 0)."""
    if k > 0:
        _, lin = motion_from_parent((A[0], A[1], A[2]), (A[3], A[4], A[5]), offset(p, k))
        A[3], A[4], A[5] = lin


@njit(cache=True)
def _add_axis(L, h, k, x, A):
    """A += H_k x."""
    off = 0 if _revolute(L, k) else 3
    for i in range(3):
        A[off + i] += h[k, i] * x


@njit(cache=True)
def _rnea(L, q, qd, qdd, tau):
    """Newton–Euler inverse dynamics in SOA form (:func:`_rnea_in`) in a workspace of its own."""
    return _rnea_in(L, _rnea_data(q.shape[0]), q, qd, qdd, tau)


@njit(cache=True, inline="always")
def _rnea_in(L, d, q, qd, qdd, tau):
    """Newton–Euler inverse dynamics in SOA form, in the workspace d (:class:`RneaData`). O(n).

    Base to tip: V_k = φ_{k,k−1} V_{k−1} + H_k θ̇_k (eq. 3.9), V̇_k = φ_{k,k−1} V̇_{k−1} + H_k θ̈_k + a_k
    (eq. 3.29) from V̇_0 = [0; −g], f_k = M_k V̇_k + b_k. Tip to base: F_k = φ_{k+1,k}ᵀ F_{k+1} + f_k (eq. 3.32),
    τ_k = H_kᵀ F_k (eq. 3.35), plus armature and damping. V and V̇ travel in registers, not arrays."""
    if not (_finite(q) and _finite(qd) and _finite(qdd)):
        return False
    n = q.shape[0]
    R, p, h, f = d
    _poses(L, q, R, p, h)
    w = v = A_ang = (0.0, 0.0, 0.0)
    A_lin = _base_acceleration(L)
    for k in range(n):
        l, h_k = offset(p, k), row(h, k)
        x, y = scale(h_k, qd[k]), scale(h_k, qdd[k])  # H_k θ̇_k, H_k θ̈_k (their non-zero half)
        a_ang, a_lin = _bias_acceleration(w, l, x, _revolute(L, k))
        w, v = motion_from_parent(w, v, l)
        A_ang, A_lin = motion_from_parent(A_ang, A_lin, l)
        if _revolute(L, k):
            w = add(w, x)
            A_ang, A_lin = add(add(A_ang, y), a_ang), add(A_lin, a_lin)
        else:
            v = add(v, x)
            A_lin = add(add(A_lin, y), a_lin)
        f_ang, f_lin = _link_force(L, R, k, w, A_ang, A_lin)
        store6(f, k, f_ang, f_lin)
    F_ang = F_lin = (0.0, 0.0, 0.0)
    for k in range(n - 1, -1, -1):
        if k < n - 1:
            F_ang, F_lin = force_to_parent(F_ang, F_lin, offset(p, k + 1))
        f_ang, f_lin = load6(f, k)
        F_ang, F_lin = add(F_ang, f_ang), add(F_lin, f_lin)
        tau[k] = _project(L, h, k, F_ang, F_lin) + _armature(L, k) * qdd[k] + _damping(L, k) * qd[k]
    return True


@njit(cache=True, inline="always")
def _shift_composite(m, c, J, l):
    """The first moment c and rotational inertia J (entries J00 J01 J02 J11 J12 J22) of a body of mass m,
    moved from its point to one at −l from it: J' = J − (ĉ l̂ + l̂ ĉ) − m l̂ l̂
    = J + 2(c·l)I − c lᵀ − l cᵀ + m(l·l I − l lᵀ), c' = c + m l. With u = c + m l / 2 this is
    J' = J + 2(u·l)I − u lᵀ − l uᵀ, c' = u + m l / 2: 37 flops where the first form takes 61."""
    half = 0.5 * m
    u0, u1, u2 = c[0] + half * l[0], c[1] + half * l[1], c[2] + half * l[2]
    l0, l1, l2 = l
    p0, p1, p2 = u0 * l0, u1 * l1, u2 * l2  # J'_ii = J_ii + 2(u·l − u_i l_i)
    J = (
        J[0] + 2.0 * (p1 + p2),
        J[1] - (u0 * l1 + l0 * u1),
        J[2] - (u0 * l2 + l0 * u2),
        J[3] + 2.0 * (p0 + p2),
        J[4] - (u1 * l2 + l1 * u2),
        J[5] + 2.0 * (p0 + p1),
    )
    return (u0 + half * l0, u1 + half * l1, u2 + half * l2), J


@njit(cache=True, inline="always")
def _world_inertia(L, R, k):
    """Link k's first moment c = R m·l_c and rotational inertia about O_k, J = R J_o Rᵀ (entries J00 J01 J02
    J11 J12 J22: J is symmetric), in world axes. Since R I Rᵀ = I, J = R S Rᵀ + J_zz I with S = J_o − J_zz I,
    whose zz entry is zero; with r_i the rows of R and u_i = S r_i, J_ij = u_i · r_j (+ J_zz on the diagonal),
    and J22 follows from the trace, which turning keeps: tr S − (J00 − J_zz) − (J11 − J_zz). 31
    multiplications, where forming R J_o Rᵀ takes 45."""
    zz = _inertia(L, k, 2, 2)
    sxx, sxy, sxz = _inertia(L, k, 0, 0) - zz, _inertia(L, k, 0, 1), _inertia(L, k, 0, 2)
    syy, syz = _inertia(L, k, 1, 1) - zz, _inertia(L, k, 1, 2)
    r0, r1, r2 = row(R[k], 0), row(R[k], 1), row(R[k], 2)
    u0 = (r0[0] * sxx + r0[1] * sxy + r0[2] * sxz, r0[0] * sxy + r0[1] * syy + r0[2] * syz, r0[0] * sxz + r0[1] * syz)
    u1 = (r1[0] * sxx + r1[1] * sxy + r1[2] * sxz, r1[0] * sxy + r1[1] * syy + r1[2] * syz, r1[0] * sxz + r1[1] * syz)
    s00, s11 = dot(u0, r0), dot(u1, r1)
    return (
        rotate(R, k, _first_moments(L, k)),
        (s00 + zz, dot(u0, r1), dot(u0, r2), s11 + zz, dot(u1, r2), ((sxx + syy) - s00 - s11) + zz),
    )


@njit(cache=True)
def _crba(L, q, Mq):
    """The mass matrix by composite rigid bodies (:func:`_crba_in`) in a workspace of its own."""
    return _crba_in(L, _crba_data(q.shape[0]), q, Mq)


@njit(cache=True, inline="always")
def _crba_in(L, d, q, Mq):
    """Mass matrix by composite rigid bodies, in the workspace d (:class:`CrbaData`): R_k = M_k +
    φ_{k+1,k}ᵀ R_{k+1} φ_{k+1,k}, then 𝓜_jk = H_jᵀ φ_{k,j}ᵀ R_k H_k (eq. 3.43 evaluated tip to base). O(n²)
    for the n² entries. The composite body travels in registers (mass m, first moment c, inertia J about O_k),
    and each link's inertia is turned to world axes where it joins it.

    φ_{k,j} = φ_{k,1} φ_{1,j} (eq. 3.6 composed), so 𝓜_jk = S_jᵀ F_k with F_k = φ_{k,1}ᵀ R_k H_k, the force
    moved once to O_1 (the first joint's origin), and S_j = φ_{1,j} H_j, the joint axis seen from O_1:
    [h_j; (O_j − O_1) × h_j] (revolute) or [0; h_j] (prismatic). Row j of 𝓜 right of the diagonal is then
    S_j against the F_k already found beyond it: one dot product per entry, independent of each other."""
    if not _finite(q):
        return False
    n = q.shape[0]
    R, p, h, F = d
    _poses(L, q, R, p, h)
    o1 = row(p, 0)
    m, c, J = 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for k in range(n - 1, -1, -1):
        if k < n - 1:
            c, J = _shift_composite(m, c, J, offset(p, k + 1))
        c_k, J_k = _world_inertia(L, R, k)
        m += _mass(L, k)
        c = add(c, c_k)
        J = (J[0] + J_k[0], J[1] + J_k[1], J[2] + J_k[2], J[3] + J_k[3], J[4] + J_k[4], J[5] + J_k[5])
        # R_k H_k about O_k, 𝓜_kk = H_kᵀ R_k H_k, and S_k
        h_k, o = row(h, k), (p[k, 0] - o1[0], p[k, 1] - o1[1], p[k, 2] - o1[2])
        if _revolute(L, k):
            f_ang = (
                J[0] * h_k[0] + J[1] * h_k[1] + J[2] * h_k[2],
                J[1] * h_k[0] + J[3] * h_k[1] + J[4] * h_k[2],
                J[2] * h_k[0] + J[4] * h_k[1] + J[5] * h_k[2],
            )
            f_lin = cross(h_k, c)
            Mq[k, k] = dot(h_k, f_ang) + _armature(L, k)
            s_ang, s_lin = h_k, cross(o, h_k)
        else:
            f_ang, f_lin = cross(c, h_k), scale(h_k, m)
            Mq[k, k] = dot(h_k, f_lin) + _armature(L, k)
            s_ang, s_lin = (0.0, 0.0, 0.0), h_k
        store6(F, k, add(f_ang, cross(o, f_lin)), f_lin)  # F_k: [n + (O_k − O_1) × f; f]
        for j in range(k + 1, n):
            Mq[k, j] = Mq[j, k] = (
                s_ang[0] * F[j, 0]
                + s_ang[1] * F[j, 1]
                + s_ang[2] * F[j, 2]
                + s_lin[0] * F[j, 3]
                + s_lin[1] * F[j, 4]
                + s_lin[2] * F[j, 5]
            )
    return True


@njit(cache=True)
def _shift_articulated(P, p, k, out):
    """φᵀ P φ for a symmetric 6×6 P and φ = φ_{k+1,k} = [[I, 0], [−l̂, I]] (eq. 3.6), l = O_{k+1} − O_k:
    with P = [[A, B], [C, D]] and L = l̂, out = [[A + L C − (B + L D) L, B + L D], [C − D L, D]]. Here L X is
    l × (each column of X) and X L is (each row of X) × l."""
    l0, l1, l2 = offset(p, k + 1)
    for j in range(3):
        # columns: B + L D and A + L C
        d0, d1, d2 = P[3, 3 + j], P[4, 3 + j], P[5, 3 + j]
        out[0, 3 + j] = P[0, 3 + j] + (l1 * d2 - l2 * d1)
        out[1, 3 + j] = P[1, 3 + j] + (l2 * d0 - l0 * d2)
        out[2, 3 + j] = P[2, 3 + j] + (l0 * d1 - l1 * d0)
        e0, e1, e2 = P[3, j], P[4, j], P[5, j]
        out[0, j] = P[0, j] + (l1 * e2 - l2 * e1)
        out[1, j] = P[1, j] + (l2 * e0 - l0 * e2)
        out[2, j] = P[2, j] + (l0 * e1 - l1 * e0)
    for i in range(3):
        # rows: − (B + L D) L and C − D L
        b0, b1, b2 = out[i, 3], out[i, 4], out[i, 5]
        out[i, 0] -= b1 * l2 - b2 * l1
        out[i, 1] -= b2 * l0 - b0 * l2
        out[i, 2] -= b0 * l1 - b1 * l0
        d0, d1, d2 = P[3 + i, 3], P[3 + i, 4], P[3 + i, 5]
        out[3 + i, 0] = P[3 + i, 0] - (d1 * l2 - d2 * l1)
        out[3 + i, 1] = P[3 + i, 1] - (d2 * l0 - d0 * l2)
        out[3 + i, 2] = P[3 + i, 2] - (d0 * l1 - d1 * l0)
        for j in range(3):
            out[3 + i, 3 + j] = P[3 + i, 3 + j]


@njit(cache=True)
def _add_link_inertia(L, k, c, J, P):
    """P += M_k, link k's spatial inertia about O_k in world axes (eq. 3.38): [[J, m l̂_c], [−m l̂_c, m I]]."""
    m = _mass(L, k)
    c0, c1, c2 = c[k, 0], c[k, 1], c[k, 2]
    for i in range(3):
        P[3 + i, 3 + i] += m
        for j in range(3):
            P[i, j] += J[k, i, j]
    # fmt: off
    P[0, 4] -= c2; P[0, 5] += c1; P[1, 3] += c2; P[1, 5] -= c0; P[2, 3] -= c1; P[2, 4] += c0
    P[4, 0] -= c2; P[5, 0] += c1; P[3, 1] += c2; P[5, 1] -= c0; P[3, 2] -= c1; P[4, 2] += c0
    # fmt: on


@njit(cache=True)
def _aba(L, q, qd, tau, qdd):
    """Forward dynamics by the articulated-body recursion (:func:`_aba_in`) in a workspace of its own."""
    return _aba_in(L, _aba_data(q.shape[0]), q, qd, tau, qdd)


@njit(cache=True, inline="always")
def _aba_in(L, d, q, qd, tau, qdd):
    """Forward dynamics by the innovations factorization of the mass matrix (Jain 2011, the SOA form of the
    articulated-body algorithm), in the workspace d (:class:`AbaData`). O(n).

    Tip to base: P_k = φᵀ P⁺_{k+1} φ + M_k, D_k = H_kᵀP_kH_k, G_k = P_kH_k/D_k, P⁺_k = P_k − G_k D_k G_kᵀ,
    z_k = φᵀ z⁺_{k+1} + P_k a_k + b_k, ε_k = τ_k − H_kᵀ z_k, z⁺_k = z_k + G_k ε_k.
    Base to tip: α⁺_k = φ α_{k−1}, θ̈_k = ε_k/D_k − G_kᵀ α⁺_k, α_k = α⁺_k + H_k θ̈_k + a_k."""
    if not (_finite(q) and _finite(qd) and _finite(tau)):
        return False
    n = q.shape[0]
    R, p, h, c, J, V, a, b, G, nu, P, P_plus, z, PH, alpha = d
    P_plus[:, :] = 0.0
    z[:] = 0.0
    _poses(L, q, R, p, h)
    _motion(L, h, p, qd, V, a)
    _world_inertias(L, R, c, J)
    for k in range(n - 1, -1, -1):
        if k < n - 1:
            _shift_articulated(P_plus, p, k, P)
            _to_parent(z, p, k)
        else:
            P[:, :] = 0.0
        _add_link_inertia(L, k, c, J, P)
        # b_k (eq. 3.40) is the link force at zero acceleration
        w, _ = load6(V, k)
        b_ang, b_lin = _link_force(L, R, k, w, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        store6(b, k, b_ang, b_lin)
        off = 0 if _revolute(L, k) else 3
        for i in range(6):
            s = b[k, i]
            for j in range(6):
                s += P[i, j] * a[k, j]
            z[i] += s
            PH[i] = P[i, off] * h[k, 0] + P[i, off + 1] * h[k, 1] + P[i, off + 2] * h[k, 2]
        D = _project6(L, h, k, PH) + _armature(L, k)
        eps = tau[k] - _damping(L, k) * qd[k] - _project6(L, h, k, z)
        nu[k] = eps / D
        for i in range(6):
            G[k, i] = PH[i] / D
        for i in range(6):
            for j in range(6):
                P_plus[i, j] = P[i, j] - PH[i] * G[k, j]
            z[i] += G[k, i] * eps
    alpha[0] = alpha[1] = alpha[2] = 0.0
    alpha[3], alpha[4], alpha[5] = _base_acceleration(L)
    for k in range(n):
        _from_parent(alpha, p, k)
        s = nu[k]
        for i in range(6):
            s -= G[k, i] * alpha[i]
        qdd[k] = s
        _add_axis(L, h, k, s, alpha)
        for i in range(6):
            alpha[i] += a[k, i]
    return True


@njit(cache=True)
def _per_kg(x, m):
    return x[0] / m, x[1] / m, x[2] / m


@njit(cache=True)
def _mass_regressor(L, q, qd, qd_r, qdd_r, Y):
    """:func:`_mass_regressor_in` in work arrays of its own."""
    n = q.shape[0]
    return _mass_regressor_in(
        L,
        q,
        qd,
        qd_r,
        qdd_r,
        Y,
        np.empty((n, 3, 3)),
        np.empty((n, 3)),
        np.empty((n, 3)),
        np.empty((n, 6)),
        np.empty((n, 6)),
        np.empty((n, 6)),
        np.empty((n, 3)),
        np.empty((n, 3, 3)),
    )


@njit(cache=True, inline="always")
def _mass_regressor_in(L, q, qd, qd_r, qdd_r, Y, R, p, h, V, Vr, a, c, J):
    """Columns k of Y: the joint torques caused by link k's inertia per kilogram, for the reference motion
    (q̇_r, q̈_r) seen at the actual velocity q̇ (Slotine & Li 1987). Per link, in Plücker coordinates at O_k:
    A_k = φ A_{k−1} + H_k q̈_r + V_k × H_k q̇_r, f_k = M̄_k A_k + V_k ×* (M̄_k V_r,k), with M̄_k = M_k/m_k;
    then column k is H_jᵀ φ_{k,j}ᵀ f_k for j ≤ k. With q̇_r = q̇ and q̈_r = q̈, Y·m is the inverse dynamics
    (eq. 5.1); in general Y·m = 𝓜q̈_r + C(q, q̇)q̇_r + g with a C for which 𝓜̇ − 2C is skew-symmetric. O(n²).
    R, p, h (poses), V, Vr, a (motion) and c, J (world inertias) are work arrays."""
    if not (_finite(q) and _finite(qd) and _finite(qd_r) and _finite(qdd_r)):
        return False
    n = q.shape[0]
    _poses(L, q, R, p, h)
    _motion(L, h, p, qd, V, a)
    _motion(L, h, p, qd_r, Vr, a)
    _world_inertias(L, R, c, J)
    A_ang, A_lin = (0.0, 0.0, 0.0), _base_acceleration(L)
    for k in range(n):
        if k > 0:
            A_ang, A_lin = motion_from_parent(A_ang, A_lin, offset(p, k))
        w, v = load6(V, k)
        h_k = row(h, k)
        x, y = scale(h_k, qd_r[k]), scale(h_k, qdd_r[k])
        # + H_k q̈_r, then + V_k × H_k q̇_r: [ω × x; v × x] (revolute) or [0; ω × x] (prismatic)
        if _revolute(L, k):
            A_ang, A_lin = add(add(A_ang, y), cross(w, x)), add(A_lin, cross(v, x))
        else:
            A_lin = add(add(A_lin, y), cross(w, x))
        # the link at unit mass: first moment cu, rotational inertia J/m about O_k
        m = _mass(L, k)
        cu = _per_kg(row(c, k), m)
        wr, vr = load6(Vr, k)
        # M̄ A = [J/m ω̇ + cu × v̇; v̇ + ω̇ × cu], and h_r = M̄ V_r = [J/m ω_r + cu × v_r; v_r + ω_r × cu]
        F_ang = add(_per_kg(matvec(J, k, A_ang), m), cross(cu, A_lin))
        F_lin = add(A_lin, cross(A_ang, cu))
        hn = add(_per_kg(matvec(J, k, wr), m), cross(cu, vr))
        hf = add(vr, cross(wr, cu))
        # + V ×* h_r = [ω × n + v × f; ω × f]
        F_ang, F_lin = add(F_ang, add(cross(w, hn), cross(v, hf))), add(F_lin, cross(w, hf))
        Y[k, k] = _project(L, h, k, F_ang, F_lin)
        for j in range(k - 1, -1, -1):
            F_ang, F_lin = force_to_parent(F_ang, F_lin, offset(p, j + 1))
            Y[j, k] = _project(L, h, j, F_ang, F_lin)
        for j in range(k + 1, n):
            Y[j, k] = 0.0
    return True


@njit(cache=True)
def _tip_torques(L, q, F, tau):
    """τ = 𝒥ᵀ F_t, the last term of eq. 3.42, for a spatial force F_t = [n; f] (world axes, about the tip frame's
    origin): moved to O_n by φ_{t,n}ᵀ (l_{n,t} the world vector from O_n to the tip), then tip to base by
    φ_{k+1,k}ᵀ, each joint taking H_kᵀ F_k (eq. 3.35): the same pass as the rnea's with the link forces zero.
    O(n). Returns False when q or F has an entry that is not finite."""
    if not (_finite(q) and _finite(F)):
        return False
    n = q.shape[0]
    R, p, h = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    _poses(L, q, R, p, h)
    F_ang, F_lin = force_to_parent((F[0], F[1], F[2]), (F[3], F[4], F[5]), rotate(R, n - 1, _tip_offsets(L)))
    for k in range(n - 1, -1, -1):
        if k < n - 1:
            F_ang, F_lin = force_to_parent(F_ang, F_lin, offset(p, k + 1))
        tau[k] = _project(L, h, k, F_ang, F_lin)
    return True


# The batch kernels split the rows into ``runs`` contiguous runs (a few per thread, to even out the load),
# each with one workspace that every row is copied into: allocating per row and taking row views cost a
# sixth of the work at n = 6. The *_in kernels are inlined into the single kernels and into the *_row
# functions the batch kernels call: numba's parallel array analysis cannot follow their tuples.
@njit(cache=True)
def _rnea_row(L, d, q, qd, qdd, tau):
    return _rnea_in(L, d, q, qd, qdd, tau)


@njit(cache=True)
def _crba_row(L, d, q, Mq):
    return _crba_in(L, d, q, Mq)


@njit(cache=True)
def _aba_row(L, d, q, qd, tau, qdd):
    return _aba_in(L, d, q, qd, tau, qdd)


@njit(cache=True)
def _copy_row(X, i, x):
    for k in range(x.shape[0]):
        x[k] = X[i, k]


@njit(cache=True, parallel=True)
def _rnea_batch(L, Q, QD, QDD, TAU, runs):
    """:func:`_rnea` for every row."""
    N, n = Q.shape
    for r in prange(runs):
        d = _rnea_data(n)
        q, qd, qdd, tau = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        for i in range(r * N // runs, (r + 1) * N // runs):
            _copy_row(Q, i, q)
            _copy_row(QD, i, qd)
            _copy_row(QDD, i, qdd)
            _rnea_row(L, d, q, qd, qdd, tau)
            for k in range(n):
                TAU[i, k] = tau[k]


@njit(cache=True, parallel=True)
def _crba_batch(L, Q, M, runs):
    """:func:`_crba` for every row."""
    N, n = Q.shape
    for r in prange(runs):
        d, q = _crba_data(n), np.empty(n)
        for i in range(r * N // runs, (r + 1) * N // runs):
            _copy_row(Q, i, q)
            _crba_row(L, d, q, M[i])


@njit(cache=True, parallel=True)
def _aba_batch(L, Q, QD, TAU, QDD, runs):
    """:func:`_aba` for every row."""
    N, n = Q.shape
    for r in prange(runs):
        d = _aba_data(n)
        q, qd, tau, qdd = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        for i in range(r * N // runs, (r + 1) * N // runs):
            _copy_row(Q, i, q)
            _copy_row(QD, i, qd)
            _copy_row(TAU, i, tau)
            _aba_row(L, d, q, qd, tau, qdd)
            for k in range(n):
                QDD[i, k] = qdd[k]


# ---------------------------------------------------------------------------------------------------------
# the kernels of the public API (kinematics.py says how they are called)
# ---------------------------------------------------------------------------------------------------------
@_api_kernel(_F64_2D, _F64_1D, _F64_1D, _F64_1D, _F64_1D)
def _rnea_api(A, q, qd, qdd, tau):
    L, w, n = _api_parts(A)
    if not (
        n > 0
        and _fits(q, n)
        and _fits(qd, n)
        and _fits(qdd, n)
        and tau.shape[0] == n
        and _apart(tau, q)
        and _apart(tau, qd)
        and _apart(tau, qdd)
    ):
        return False
    return _rnea_in(L, _rnea_work(w, n), q, qd, qdd, tau)


@_api_kernel(_F64_2D, _F64_1D, _F64_2D)
def _crba_api(A, q, Mq):
    L, w, n = _api_parts(A)
    if not (n > 0 and _fits(q, n) and Mq.shape[0] == n and Mq.shape[1] == n and _apart(Mq, q)):
        return False
    return _crba_in(L, _crba_work(w, n), q, Mq)


_crba_entry = _lazy_entry(_crba_api, globals(), "_crba_entry")


@_api_kernel(_F64_2D, _F64_1D, _F64_1D, _F64_1D, _F64_1D)
def _aba_api(A, q, qd, tau, qdd):
    L, w, n = _api_parts(A)
    if not (
        n > 0
        and _fits(q, n)
        and _fits(qd, n)
        and _fits(tau, n)
        and qdd.shape[0] == n
        and _apart(qdd, q)
        and _apart(qdd, qd)
        and _apart(qdd, tau)
    ):
        return False
    return _aba_in(L, _aba_work(w, n), q, qd, tau, qdd)


@_api_kernel(_F64_2D, _F64_1D, _F64_1D, _F64_1D, _F64_1D, _F64_2D)
def _mass_regressor_api(A, q, qd, qd_r, qdd_r, Y):
    L, w, n = _api_parts(A)
    if not (
        n > 0
        and _fits(q, n)
        and _fits(qd, n)
        and _fits(qd_r, n)
        and _fits(qdd_r, n)
        and Y.shape[0] == n
        and Y.shape[1] == n
        and _apart(Y, q)
        and _apart(Y, qd)
        and _apart(Y, qd_r)
        and _apart(Y, qdd_r)
    ):
        return False
    R, p, h = _pose_work(w, n)
    return _mass_regressor_in(
        L,
        q,
        qd,
        qd_r,
        qdd_r,
        Y,
        R,
        p,
        h,
        _block(w, 15 * n, n, 6),
        _block(w, 21 * n, n, 6),
        _block(w, 27 * n, n, 6),
        _block(w, 33 * n, n, 3),
        _block3(w, 36 * n, n),
    )


@_api_kernel(_F64_2D, _F64_1D, _F64_1D)
def _gravity_api(A, q, tau):
    L, w, n = _api_parts(A)
    if not (n > 0 and _fits(q, n) and tau.shape[0] == n and _apart(tau, q)):
        return False
    R, p, h = _pose_work(w, n)
    _gravity_in(L, q, tau, R, p, h)
    return True


@njit(cache=True, inline="always")
def _gravity_in(L, q, tau, R, p, h):
    """The torques τ = Gᵀ-part of eq. 3.44 at rest: with the base accelerating at −g, link k's force about
    O_k is [m_k l_c × (−g); −m_k g]; summed tip to base about O_k, F_k = [(s_k − m_k⁺ O_k) × (−g); −m_k⁺ g] with
    m_k⁺ the mass beyond joint k and s_k its first moment about the world origin; τ_k = H_kᵀ F_k. O(n), and
    no velocities, link forces or inertias (at rest armature and damping give nothing). R, p, h: the pose
    work arrays."""
    n = q.shape[0]
    _poses(L, q, R, p, h)
    a = _base_acceleration(L)
    m_tot, s = 0.0, (0.0, 0.0, 0.0)
    for k in range(n - 1, -1, -1):
        m = _mass(L, k)
        c = rotate(R, k, _first_moments(L, k))
        s = add(s, add(scale(row(p, k), m), c))
        m_tot += m
        if _revolute(L, k):
            tau[k] = dot(row(h, k), cross(add(s, scale(row(p, k), -m_tot)), a))
        else:
            tau[k] = m_tot * dot(row(h, k), a)


# ---------------------------------------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------------------------------------
def _fd_model(chain: SerialChain, gravity=None) -> tuple:
    """:func:`_api_model` for forward dynamics: first refuses a chain whose mass matrix is singular, naming
    the joint (checked once per chain; the default-gravity entry is kept only once it passed)."""
    chain.check_nonsingular("forward dynamics")
    entry = _api_model(chain, gravity)
    if gravity is None:
        keep(chain, "api_fd", entry)
    return entry


def tip_force_torques(chain: SerialChain, q, f_tip) -> np.ndarray:
    """The joint torques 𝒥ᵀ F_t that a spatial tip force takes up (the last term of eq. 3.42), by one O(n)
    tip-to-base pass. ``f_tip`` = F_t = [n; f], world axes, about the tip frame's origin, and in the thesis's
    sign (eq. 3.42 adds 𝒥ᵀ F_t to the torque the joints supply): the force the tip *exerts on its
    environment*. The environment's force on the tip is −F_t (Pinocchio's ``fext`` on the last joint, moved to
    that joint's origin and axes, is −F_t)."""
    n = chain.dof
    q, F = as_vector(q, n, "q"), as_vector(f_tip, 6, "f_tip")
    tau = np.empty(n)
    if not _tip_torques(compiled_model(chain), np.ascontiguousarray(q), np.ascontiguousarray(F), tau):
        raise AssertionError("the tip-force kernel refused inputs that as_vector accepts")
    return tau


def _with_tip_force(chain: SerialChain, q, qd, qdd, gravity, out, f_tip) -> np.ndarray:
    """inverse_dynamics with a tip force: the torques without it plus 𝒥ᵀ F_t (eq. 3.42)."""
    tau = inverse_dynamics(chain, q, qd, qdd, gravity, out=out)
    tau += tip_force_torques(chain, q, f_tip)
    return tau


@_public_call(
    "_rnea_api",
    "q qd qdd",
    before="if f_tip is not None:\n        return _with_tip_force(chain, q, qd, qdd, gravity, out, f_tip)",
)
def inverse_dynamics(chain: SerialChain, q, qd, qdd, gravity=None, *, out=None, f_tip=None) -> np.ndarray:
    """Joint torques τ = 𝓜(q)θ̈ + C(q, θ̇) + 𝒥ᵀ F_t (eq. 3.42 on a fixed base), by the O(n) SOA Newton–Euler
    recursion (eqs. 3.29, 3.32, 3.35), plus armature and damping. ``f_tip``: the spatial tip force F_t of
    eq. 3.42, [n; f] in world axes about the tip frame's origin, the force the tip exerts on its environment
    (:func:`tip_force_torques` states the sign); none by default. ``out``: an (n,) float64 array to write τ
    into (and return) instead of a new one."""


@_public_call("_crba_api", shape="matrix", entry="_crba_entry")
def mass_matrix(chain: SerialChain, q, *, out=None) -> np.ndarray:
    """The generalized mass matrix 𝓜 = HᵀΦᵀMΦH (eq. 3.43), by composite bodies, plus diag(armature).
    ``out``: an (n, n) float64 array to write 𝓜 into."""


@_public_call("_rnea_api", "q qd", call="q, qd, z", named='((q, "q"), (qd, "qd"), (z, "qdd"))')
def bias_forces(chain: SerialChain, q, qd, gravity=None, *, out=None) -> np.ndarray:
    """C = HᵀΦᵀ(MΦa + b) (eq. 3.44): Coriolis, centrifugal and gravity torques (plus damping ⊙ θ̇)."""


@_public_call("_gravity_api", "q")
def gravity_torques(chain: SerialChain, q, gravity=None, *, out=None) -> np.ndarray:
    """The torques that hold the chain still at q against gravity (eq. 3.44 at θ̇ = 0), by one tip-to-base
    sum of the link masses and first moments."""


@_public_call(
    "_aba_api",
    "q qd tau",
    model="_fd_model",
    key="api_fd",
    before="if f_tip is not None:\n        tau = as_vector(tau, n, 'tau') - tip_force_torques(chain, q, f_tip)",
)
def forward_dynamics(chain: SerialChain, q, qd, tau, gravity=None, *, out=None, f_tip=None) -> np.ndarray:
    """Joint accelerations θ̈ = 𝓜⁻¹(τ − C − 𝒥ᵀ F_t) by the O(n) innovations factorization (Jain 2011), the
    inverse of :func:`inverse_dynamics` with the same ``f_tip`` (eq. 3.42). ``out``: an (n,) float64 array to
    write θ̈ into. Refused, naming the joint, for a chain whose mass matrix is singular (a moving joint that
    carries no mass)."""


@_public_call(
    "_mass_regressor_api",
    "q qd qdd qdr",
    shape="matrix",
    call="q, qd, qdr, qdd",
    before="if f_tip is not None:\n        return (mass_regressor(chain, q, qd, qdd, qd_ref, gravity, out=out), "
    "tip_force_torques(chain, q, f_tip))\n    qdr = qd if qd_ref is None else qd_ref",
    named='((q, "q"), (qd, "qd"), (qdr, "qd" if qd_ref is None else "qd_ref"), (qdd, "qdd"))',
)
def mass_regressor(chain: SerialChain, q, qd, qdd, qd_ref=None, gravity=None, *, out=None, f_tip=None):
    """The n×n regressor W with W·m = τ for the link masses m (eq. 5.1).

    Column k holds the torques due to link k's inertia per kilogram of it (its shape, centre of mass and
    inertia per kilogram held fixed). With ``qd_ref`` given, returns Slotine and Li's Y(q, q̇, q̇_r, q̈_r)
    with ``qdd`` taken as q̈_r: Y·m = 𝓜q̈_r + C(q, q̇)q̇_r + g, where 𝓜̇ − 2C is skew-symmetric.
    Armature and damping are joint terms, not link masses, and are not included. ``out``: an (n, n) float64
    array to write it into. With ``f_tip`` (eq. 3.42's F_t, as :func:`inverse_dynamics` takes it), returns
    ``(W, τ_t)``: the tip force's torques τ_t = 𝒥ᵀF_t multiply no parameter, so W·m + τ_t is the inverse
    dynamics with that tip force.
    """


def _batches(chain: SerialChain, named) -> list[np.ndarray]:
    """Validate (N, n) batches of states that belong together: same N, finite (checks.as_batch)."""
    out = [as_batch(x, chain.dof, name) for x, name in named]
    rows = {a.shape[0] for a in out}
    if len(rows) > 1:
        sizes = ", ".join(f"{name} {a.shape[0]}" for a, (_, name) in zip(out, named))
        raise SoarobotError(f"the batches must have the same number of rows, got {sizes}")
    return out


def _runs(Q: np.ndarray) -> int:
    return max(1, min(len(Q), 4 * get_num_threads()))


def inverse_dynamics_batch(chain: SerialChain, Q, QD, QDD, gravity=None) -> np.ndarray:
    """:func:`inverse_dynamics` for N states at once: (N, n) arrays in, (N, n) torques out, computed in
    parallel on all cores."""
    Q, QD, QDD = _batches(chain, [(Q, "Q"), (QD, "QD"), (QDD, "QDD")])
    TAU = np.empty_like(Q)
    _rnea_batch(compiled_model(chain, gravity), Q, QD, QDD, TAU, _runs(Q))
    return TAU


def mass_matrix_batch(chain: SerialChain, Q) -> np.ndarray:
    """:func:`mass_matrix` for N configurations at once: (N, n) in, (N, n, n) out, in parallel."""
    (Q,) = _batches(chain, [(Q, "Q")])
    M = np.empty((Q.shape[0], chain.dof, chain.dof))
    _crba_batch(compiled_model(chain), Q, M, _runs(Q))
    return M


def forward_dynamics_batch(chain: SerialChain, Q, QD, TAU, gravity=None) -> np.ndarray:
    """:func:`forward_dynamics` for N states at once: (N, n) arrays in, (N, n) accelerations out, in
    parallel."""
    chain.check_nonsingular("forward dynamics")
    Q, QD, TAU = _batches(chain, [(Q, "Q"), (QD, "QD"), (TAU, "TAU")])
    QDD = np.empty_like(Q)
    _aba_batch(compiled_model(chain, gravity), Q, QD, TAU, QDD, _runs(Q))
    return QDD


def coriolis_matrix(chain: SerialChain, q, qd) -> np.ndarray:
    """C(q, θ̇) with C θ̇ = the Coriolis and centrifugal torques and 𝓜̇ = C + Cᵀ (from :func:`mass_regressor`)."""
    n = chain.dof
    zero, eye = np.zeros(n), np.eye(n)
    nog = np.zeros(3)
    return np.column_stack([mass_regressor(chain, q, qd, zero, eye[j], gravity=nog) @ chain.masses for j in range(n)])


def kinetic_energy(chain: SerialChain, q, qd) -> float:
    """½ Σ_k V_kᵀ M_k V_k over the links (plus ½ Σ armature θ̇²)."""
    ops = operators(chain, q, qd)
    V = ops.Phi @ ops.H @ np.asarray(qd, dtype=np.float64)
    return 0.5 * float(V @ ops.M @ V) + 0.5 * float(chain.armature @ (np.asarray(qd) ** 2))


@njit(cache=True)
def _tip_acceleration(L, q, qd, qdd, out):
    """The tip's ``[ω̇_t; p̈_t]`` without gravity: V̇_k = φ_{k,k−1} V̇_{k−1} + H_k θ̈_k + a_k base to tip (eq. 3.29),
    then ω̇_t = ω̇_n and p̈_t = v̇_n + ω̇_n × l_{n,t} + ω_n × (ω_n × l_{n,t}) (the derivative of eq. 3.15).
    Returns False when an input has an entry that is not finite."""
    if not (_finite(q) and _finite(qd) and _finite(qdd)):
        return False
    n = q.shape[0]
    R, p, h = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    _poses(L, q, R, p, h)
    V, a = np.empty((n, 6)), np.empty((n, 6))
    _motion(L, h, p, qd, V, a)
    wd = vd = (0.0, 0.0, 0.0)
    for k in range(n):
        if k > 0:
            _, vd = motion_from_parent(wd, vd, offset(p, k))
        x = scale(row(h, k), qdd[k])
        if _revolute(L, k):
            wd = add(wd, x)
        else:
            vd = add(vd, x)
        a_ang, a_lin = load6(a, k)
        wd, vd = add(wd, a_ang), add(vd, a_lin)
    l = rotate(R, n - 1, _tip_offsets(L))  # l_{n,t}, world axes
    w = row(V, n - 1)
    c = cross(w, l)
    out[0], out[1], out[2] = wd
    # p̈_t = v̇_n + ω̇_n × l + ω_n × (ω_n × l), summed left to right
    out[3] = vd[0] + wd[1] * l[2] - wd[2] * l[1] + w[1] * c[2] - w[2] * c[1]
    out[4] = vd[1] + wd[2] * l[0] - wd[0] * l[2] + w[2] * c[0] - w[0] * c[2]
    out[5] = vd[2] + wd[0] * l[1] - wd[1] * l[0] + w[0] * c[1] - w[1] * c[0]
    return True


def tip_acceleration(chain: SerialChain, q, qd, qdd) -> np.ndarray:
    """The tip's spatial acceleration ``[ω̇; p̈_t] = J θ̈ + J̇ θ̇`` in world axes, without gravity, by one O(n)
    base-to-tip pass (eq. 3.29 and the derivative of eq. 3.15)."""
    L = compiled_model(chain)
    n = len(L) - 1
    q, qd, qdd = _asarray(q, _F64, "C"), _asarray(qd, _F64, "C"), _asarray(qdd, _F64, "C")
    vec = (n,)
    out = np.empty(6)
    if q.shape != vec or qd.shape != vec or qdd.shape != vec or not _tip_acceleration(L, q, qd, qdd, out):
        _reject(n, (q, "q"), (qd, "qd"), (qdd, "qdd"))
    return out


class OperatorAlgebra:
    """𝓜 and C from the dense operators ``Phi``, ``H``, ``M``, ``a``, ``b`` (and ``armature``, ``damping``,
    ``qd``) of a class that holds them: the serial chain's :class:`Operators` and the tree's."""

    @property
    def mass_matrix(self) -> np.ndarray:
        """𝓜 = HᵀΦᵀMΦH (eq. 3.43), plus diag(armature)."""
        PH = self.Phi @ self.H
        return PH.T @ self.M @ PH + np.diag(self.armature)

    @property
    def bias(self) -> np.ndarray:
        """C = HᵀΦᵀ(MΦa + b) (eq. 3.44), plus damping ⊙ θ̇."""
        return self.H.T @ self.Phi.T @ (self.M @ self.Phi @ self.a + self.b) + self.damping * self.qd


@dataclass(frozen=True)
class Operators(OperatorAlgebra):
    """The spatial operators of eqs. 3.12–3.44 for one state, as dense matrices.

    ``Phi`` (6n×6n, block (i, j) = φ_{i,j} for i ≥ j), ``H`` (6n×n), ``M`` (6n×6n block-diagonal of eq. 3.38),
    ``a`` (6n, eq. 3.30/3.31, with the base's gravity acceleration added to a_1), ``b`` (6n, eq. 3.40/3.41),
    ``phi_t`` (6×6n, eq. 3.20). These exist to show and test the algebra; the recursions are the fast path.
    """

    Phi: np.ndarray
    H: np.ndarray
    M: np.ndarray
    a: np.ndarray
    b: np.ndarray
    phi_t: np.ndarray
    qd: np.ndarray
    armature: np.ndarray
    damping: np.ndarray
    tip_offset: np.ndarray

    @property
    def jacobian(self) -> np.ndarray:
        """J = φ_t Φ H (eq. 3.22)."""
        return self.phi_t @ self.Phi @ self.H

    @property
    def velocities(self) -> np.ndarray:
        """V = Φ H θ̇ (eq. 3.14), stacked."""
        return self.Phi @ self.H @ self.qd


def operators(chain: SerialChain, q, qd, gravity=None) -> Operators:
    """The explicit Φ, H, M, a, b and φ_t of the thesis at state (q, θ̇), world-frame components."""
    n = chain.dof
    q, qd = as_vector(q, n, "q"), as_vector(qd, n, "qd")
    R, p, h = _pose_arrays(chain, q)
    L = compiled_model(chain)
    V, a = np.empty((n, 6)), np.empty((n, 6))
    _motion(L, h, p, qd, V, a)
    a[0, 3:] -= GRAVITY if gravity is None else as_vector(gravity, 3, "gravity")
    Phi = np.zeros((6 * n, 6 * n))
    for i in range(n):
        for j in range(i + 1):
            Phi[6 * i : 6 * i + 6, 6 * j : 6 * j + 6] = phi(p[i] - p[j])
    Hs = spatial_axes(chain, h)
    H = np.zeros((6 * n, n))
    M = np.zeros((6 * n, 6 * n))
    b = np.zeros(6 * n)
    c, J = np.empty((n, 3)), np.empty((n, 3, 3))
    _world_inertias(L, R, c, J)
    mass = chain.masses
    for k in range(n):
        H[6 * k : 6 * k + 6, k] = Hs[k]
        Ck = np.array([[0.0, -c[k, 2], c[k, 1]], [c[k, 2], 0.0, -c[k, 0]], [-c[k, 1], c[k, 0], 0.0]])
        Mk = np.zeros((6, 6))
        Mk[:3, :3], Mk[:3, 3:], Mk[3:, :3], Mk[3:, 3:] = J[k], Ck, -Ck, mass[k] * np.eye(3)
        M[6 * k : 6 * k + 6, 6 * k : 6 * k + 6] = Mk
        w = V[k, :3]
        b[6 * k : 6 * k + 3] = np.cross(w, J[k] @ w)
        b[6 * k + 3 : 6 * k + 6] = np.cross(w, np.cross(w, c[k]))
    tip_offset = R[-1] @ chain.tip[:3, 3]
    phi_t = np.zeros((6, 6 * n))
    phi_t[:, 6 * (n - 1) :] = phi(tip_offset)
    return Operators(Phi, H, M, a.reshape(-1), b, phi_t, qd, chain.armature.copy(), chain.damping.copy(), tip_offset)


# The kernels that compiled code elsewhere calls (the control laws, the plants, the closed loop, the
# trajectories), under the names they are imported by.
rnea_data, rnea_in, crba_data, crba_in = _rnea_data, _rnea_in, _crba_data, _crba_in
mass_regressor_kernel, aba_kernel, tip_acceleration_kernel = _mass_regressor, _aba, _tip_acceleration
tip_torques_kernel = _tip_torques
