"""SOA dynamics (thesis §3.3): the operator form M = HᵀΦᵀMΦH, C = HᵀΦᵀ(MΦa + b), and the O(n) recursions.

World-frame components throughout (see :mod:`soarobot.kinematics`). Link k's spatial inertia about its
frame origin O_k is eq. 3.38, ``M_k = [[J_k, m_k l̂_c], [−m_k l̂_c, m_k I]]`` with J_k the rotational inertia
about O_k and ``l_c`` the vector from O_k to the centre of mass. Spatial forces are ``[n; f]`` about O_k.

Gravity enters as an upward acceleration of the base, ``V̇_0 = [0; −g]`` (so every link feels it through
φ, which leaves a pure linear acceleration unchanged). The default ``GRAVITY`` is (0, 0, −9.81) m/s².

Joint terms: the chain's ``armature`` adds to M's diagonal and its viscous ``damping`` adds ``d ⊙ q̇`` to
the torque; both are zero unless set. Coulomb ``friction`` is not part of these functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .chain import SerialChain
from .errors import SoarobotError, as_vector
from .kinematics import _cross, _pose_arrays, _poses, _velocities, phi, spatial_axes

GRAVITY = np.array([0.0, 0.0, -9.81])


# ---------------------------------------------------------------------------------------------------------
# compiled kernels
# ---------------------------------------------------------------------------------------------------------
@njit(cache=True)
def _bias_accelerations(types, h, p, qd, V, a):
    """Spatial bias accelerations a_k (eq. 3.30): ``[ω_{k−1} × ω_k; ω_{k−1} × (ω_{k−1} × l_{k−1,k})]``.

    A prismatic joint adds the Coriolis term ``2 ω_{k−1} × h_k θ̇_k`` to the linear part (its origin moves
    in link k−1), and has no angular part.
    """
    n = qd.shape[0]
    wprev = np.zeros(3)
    pprev = np.zeros(3)
    t = np.empty(3)
    u = np.empty(3)
    for k in range(n):
        l = p[k] - pprev
        _cross(wprev, l, t)
        _cross(wprev, t, u)
        hq = h[k] * qd[k]
        _cross(wprev, hq, t)
        if types[k] == 0:
            a[k, :3] = t
            a[k, 3:] = u
        else:
            a[k, :3] = 0.0
            a[k, 3:] = u + 2.0 * t
        wprev = V[k, :3]
        pprev = p[k]


@njit(cache=True)
def _world_inertias(R, first, Jo, c, J):
    """First moments m·l_c and rotational inertias about O_k of every link, rotated to world axes."""
    n = R.shape[0]
    for k in range(n):
        Rk = R[k]
        for i in range(3):
            c[k, i] = Rk[i, 0] * first[k, 0] + Rk[i, 1] * first[k, 1] + Rk[i, 2] * first[k, 2]
        T = Rk @ Jo[k]
        for i in range(3):
            for j in range(3):
                J[k, i, j] = T[i, 0] * Rk[j, 0] + T[i, 1] * Rk[j, 1] + T[i, 2] * Rk[j, 2]


@njit(cache=True)
def _link_force(m, c, J, w, wd, vd, out):
    """``M_k V̇_k + b_k`` (eqs. 3.32, 3.38, 3.40) for one link: world first moment c = m·l_c, inertia J about O_k."""
    Jw = J @ w
    Jwd = J @ wd
    t = np.empty(3)
    s = np.empty(3)
    _cross(c, vd, t)
    _cross(w, Jw, s)
    for i in range(3):
        out[i] = Jwd[i] + t[i] + s[i]
    _cross(wd, c, t)
    _cross(w, c, s)
    _cross(w, s.copy(), s)
    for i in range(3):
        out[3 + i] = m * vd[i] + t[i] + s[i]


@njit(cache=True)
def _to_parent(F, l):
    """φ_{k+1,k}ᵀ F: move a spatial force [n; f] from O_{k+1} to O_k, l = O_{k+1} − O_k (n += l × f)."""
    t = np.empty(3)
    _cross(l, F[3:], t)
    for i in range(3):
        F[i] += t[i]


@njit(cache=True)
def _project(types, h, k, F):
    """H_kᵀ F."""
    if types[k] == 0:
        return h[k, 0] * F[0] + h[k, 1] * F[1] + h[k, 2] * F[2]
    return h[k, 0] * F[3] + h[k, 1] * F[4] + h[k, 2] * F[5]


@njit(cache=True)
def _rnea(types, axes, placements, mass, first, Jo, armature, damping, q, qd, qdd, g, tau):
    """Newton–Euler inverse dynamics in SOA form: V̇ = Φ(Hθ̈ + a) base to tip (eq. 3.29), F = Φᵀ(MV̇ + b)
    tip to base (eq. 3.32), τ = HᵀF (eq. 3.35). O(n)."""
    n = q.shape[0]
    R, p, h = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    _poses(types, axes, placements, q, R, p, h)
    V = np.empty((n, 6))
    _velocities(types, h, p, qd, V)
    a = np.empty((n, 6))
    _bias_accelerations(types, h, p, qd, V, a)
    c, J = np.empty((n, 3)), np.empty((n, 3, 3))
    _world_inertias(R, first, Jo, c, J)
    Vd = np.empty((n, 6))
    wd = np.zeros(3)
    vd = -g
    pprev = np.zeros(3)
    t = np.empty(3)
    for k in range(n):
        _cross(wd, p[k] - pprev, t)
        vd = vd + t
        if types[k] == 0:
            wd = wd + h[k] * qdd[k]
        else:
            vd = vd + h[k] * qdd[k]
        wd = wd + a[k, :3]
        vd = vd + a[k, 3:]
        Vd[k, :3] = wd
        Vd[k, 3:] = vd
        pprev = p[k]
    F = np.zeros(6)
    f = np.empty(6)
    for k in range(n - 1, -1, -1):
        if k < n - 1:
            _to_parent(F, p[k + 1] - p[k])
        _link_force(mass[k], c[k], J[k], V[k, :3], Vd[k, :3], Vd[k, 3:], f)
        F += f
        tau[k] = _project(types, h, k, F) + armature[k] * qdd[k] + damping[k] * qd[k]


@njit(cache=True)
def _crba(types, axes, placements, mass, first, Jo, armature, q, Mq):
    """Mass matrix by composite rigid bodies: R_k = M_k + φ_{k+1,k}ᵀ R_{k+1} φ_{k+1,k}, then
    𝓜_{jk} = H_jᵀ φ_{k,j}ᵀ R_k H_k (eq. 3.43 evaluated tip to base). O(n²) for the n² entries."""
    n = q.shape[0]
    R, p, h = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    _poses(types, axes, placements, q, R, p, h)
    c, J = np.empty((n, 3)), np.empty((n, 3, 3))
    _world_inertias(R, first, Jo, c, J)
    # composite body about O_k: mass mc, first moment cc, rotational inertia Jc
    mc = 0.0
    cc = np.zeros(3)
    Jc = np.zeros((3, 3))
    F = np.empty(6)
    t = np.empty(3)
    for k in range(n - 1, -1, -1):
        if k < n - 1:
            l = p[k + 1] - p[k]
            # shift to O_k: J' = J − (ĉ l̂ + l̂ ĉ) − m l̂ l̂, c' = c + m l
            cl = cc[0] * l[0] + cc[1] * l[1] + cc[2] * l[2]
            ll = l[0] * l[0] + l[1] * l[1] + l[2] * l[2]
            for i in range(3):
                for j in range(3):
                    d = 1.0 if i == j else 0.0
                    Jc[i, j] += (2.0 * cl * d - cc[i] * l[j] - l[i] * cc[j]) + mc * (ll * d - l[i] * l[j])
            cc += mc * l
        mc += mass[k]
        cc += c[k]
        Jc += J[k]
        # F = R_k H_k
        if types[k] == 0:
            hk = h[k]
            for i in range(3):
                F[i] = Jc[i, 0] * hk[0] + Jc[i, 1] * hk[1] + Jc[i, 2] * hk[2]
            _cross(hk, cc, t)
            F[3:] = t
        else:
            hk = h[k]
            _cross(cc, hk, t)
            F[:3] = t
            F[3:] = mc * hk
        Mq[k, k] = _project(types, h, k, F) + armature[k]
        for j in range(k - 1, -1, -1):
            _to_parent(F, p[j + 1] - p[j])
            Mq[j, k] = Mq[k, j] = _project(types, h, j, F)


@njit(cache=True)
def _shift_articulated(P, l, out):
    """φᵀ P φ for a symmetric 6×6 P and φ = [[I, 0], [−l̂, I]] (eq. 3.6): out = [[A + L C − (B + L D) L,
    B + L D], [C − D L, D]] with P = [[A, B], [C, D]] and L = l̂."""
    L = np.zeros((3, 3))
    L[0, 1], L[0, 2], L[1, 2] = -l[2], l[1], -l[0]
    L[1, 0], L[2, 0], L[2, 1] = l[2], -l[1], l[0]
    BLD = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            s = P[i, 3 + j]
            for m in range(3):
                s += L[i, m] * P[3 + m, 3 + j]
            BLD[i, j] = s
    for i in range(3):
        for j in range(3):
            s = P[i, j]
            t = P[3 + i, j]
            for m in range(3):
                s += L[i, m] * P[3 + m, j] - BLD[i, m] * L[m, j]
                t -= P[3 + i, 3 + m] * L[m, j]
            out[i, j] = s
            out[i, 3 + j] = BLD[i, j]
            out[3 + i, j] = t
            out[3 + i, 3 + j] = P[3 + i, 3 + j]


@njit(cache=True)
def _aba(types, axes, placements, mass, first, Jo, armature, damping, q, qd, tau, g, qdd):
    """Forward dynamics by the innovations factorization of the mass matrix (Jain 2011, the SOA form of the
    articulated-body algorithm). Tip to base: P_k = φᵀ P⁺_{k+1} φ + M_k, D_k = H_kᵀP_kH_k, G_k = P_kH_k/D_k,
    P⁺_k = P_k − G_k D_k G_kᵀ, z_k = φᵀ z⁺_{k+1} + P_k a_k + b_k, ε_k = τ_k − H_kᵀ z_k, z⁺_k = z_k + G_k ε_k.
    Base to tip: α⁺_k = φ α_{k−1}, θ̈_k = ε_k/D_k − G_kᵀ α⁺_k, α_k = α⁺_k + H_k θ̈_k + a_k. O(n)."""
    n = q.shape[0]
    R, p, h = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    _poses(types, axes, placements, q, R, p, h)
    V = np.empty((n, 6))
    _velocities(types, h, p, qd, V)
    a = np.empty((n, 6))
    _bias_accelerations(types, h, p, qd, V, a)
    c, J = np.empty((n, 3)), np.empty((n, 3, 3))
    _world_inertias(R, first, Jo, c, J)
    Hs = np.zeros((n, 6))
    for k in range(n):
        if types[k] == 0:
            Hs[k, :3] = h[k]
        else:
            Hs[k, 3:] = h[k]
    G = np.empty((n, 6))
    D = np.empty(n)
    nu = np.empty(n)
    Pplus = np.zeros((6, 6))
    zplus = np.zeros(6)
    P = np.empty((6, 6))
    z = np.empty(6)
    b = np.empty(6)
    zero3 = np.zeros(3)
    for k in range(n - 1, -1, -1):
        if k < n - 1:
            l = p[k + 1] - p[k]
            _shift_articulated(Pplus, l, P)
            z[:] = zplus
            _to_parent(z, l)
        else:
            P[:, :] = 0.0
            z[:] = 0.0
        # add M_k (eq. 3.38) and b_k (eq. 3.40) = link force at zero acceleration
        m = mass[k]
        ck = c[k]
        P[:3, :3] += J[k]
        P[3, 3] += m
        P[4, 4] += m
        P[5, 5] += m
        # m l̂_c blocks
        P[0, 4] -= ck[2]; P[0, 5] += ck[1]; P[1, 3] += ck[2]; P[1, 5] -= ck[0]; P[2, 3] -= ck[1]; P[2, 4] += ck[0]
        P[4, 0] -= ck[2]; P[5, 0] += ck[1]; P[3, 1] += ck[2]; P[5, 1] -= ck[0]; P[3, 2] -= ck[1]; P[4, 2] += ck[0]
        _link_force(m, ck, J[k], V[k, :3], zero3, zero3, b)
        z += P @ a[k] + b
        PH = P @ Hs[k]
        D[k] = Hs[k] @ PH + armature[k]
        G[k] = PH / D[k]
        eps = tau[k] - damping[k] * qd[k] - Hs[k] @ z
        nu[k] = eps / D[k]
        for i in range(6):
            for j in range(6):
                Pplus[i, j] = P[i, j] - PH[i] * G[k, j]
        zplus[:] = z + G[k] * eps
    alpha = np.zeros(6)
    alpha[3:] = -g
    pprev = np.zeros(3)
    t = np.empty(3)
    for k in range(n):
        _cross(alpha[:3], p[k] - pprev, t)
        alpha[3:] += t
        qdd[k] = nu[k] - G[k] @ alpha
        alpha += Hs[k] * qdd[k] + a[k]
        pprev = p[k]


@njit(cache=True)
def _mass_regressor(types, axes, placements, mass, first, Jo, q, qd, qdr, qddr, g, Y):
    """Columns k of Y: the joint torques caused by link k's inertia per kilogram, for the reference motion
    (q̇_r, q̈_r) seen at the actual velocity q̇ (Slotine & Li 1987). Per link, in Plücker coordinates at O_k:
    A_k = φ A_{k−1} + H_k q̈_r + V_k × H_k q̇_r, f_k = M̄_k A_k + V_k ×* (M̄_k V_r,k), with M̄_k = M_k/m_k.
    With q̇_r = q̇ and q̈_r = q̈, Y·m is the inverse dynamics (eq. 5.1); in general Y·m = 𝓜q̈_r + C(q, q̇)q̇_r + g
    with a C for which 𝓜̇ − 2C is skew-symmetric. O(n²)."""
    n = q.shape[0]
    R, p, h = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    _poses(types, axes, placements, q, R, p, h)
    V = np.empty((n, 6))
    _velocities(types, h, p, qd, V)
    Vr = np.empty((n, 6))
    _velocities(types, h, p, qdr, Vr)
    c, J = np.empty((n, 3)), np.empty((n, 3, 3))
    _world_inertias(R, first, Jo, c, J)
    A = np.zeros(6)
    A[3:] = -g
    pprev = np.zeros(3)
    t = np.empty(3)
    s = np.empty(3)
    F = np.empty(6)
    for k in range(n):
        _cross(A[:3], p[k] - pprev, t)
        A[3:] += t
        w, v = V[k, :3], V[k, 3:]
        hk = h[k] * qdr[k]
        if types[k] == 0:
            A[:3] += h[k] * qddr[k]
            _cross(w, hk, t)
            A[:3] += t
            _cross(v, hk, t)
            A[3:] += t
        else:
            A[3:] += h[k] * qddr[k]
            _cross(w, hk, t)
            A[3:] += t
        pprev = p[k]
        # unit-mass link: first moment cu, rotational inertia Ju about O_k
        m = mass[k]
        cu = c[k] / m
        Ju = J[k] / m
        wr, vr = Vr[k, :3], Vr[k, 3:]
        # M̄ A
        Jw = Ju @ A[:3]
        _cross(cu, A[3:], t)
        F[:3] = Jw + t
        _cross(A[:3], cu, t)
        F[3:] = A[3:] + t
        # h_r = M̄ V_r = [Ju ωr + cu × vr; vr + ωr × cu]; then V ×* h_r = [ω × n + v × f; ω × f]
        hn = Ju @ wr
        _cross(cu, vr, t)
        hn = hn + t
        _cross(wr, cu, t)
        hf = vr + t
        _cross(w, hn, t)
        _cross(v, hf, s)
        F[:3] += t + s
        _cross(w, hf, t)
        F[3:] += t
        Y[k, k] = _project(types, h, k, F)
        for j in range(k - 1, -1, -1):
            _to_parent(F, p[j + 1] - p[j])
            Y[j, k] = _project(types, h, j, F)
        for j in range(k + 1, n):
            Y[j, k] = 0.0


# ---------------------------------------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------------------------------------
def _gravity(gravity) -> np.ndarray:
    return GRAVITY if gravity is None else as_vector(gravity, 3, "gravity")


def inverse_dynamics(chain: SerialChain, q, qd, qdd, gravity=None) -> np.ndarray:
    """Joint torques τ = 𝓜(q)θ̈ + C(q, θ̇) (eq. 3.42 on a fixed base, no tip force), by the O(n) SOA
    Newton–Euler recursion (eqs. 3.29, 3.32, 3.35), plus armature and damping."""
    n = chain.dof
    q, qd, qdd = as_vector(q, n, "q"), as_vector(qd, n, "qd"), as_vector(qdd, n, "qdd")
    tau = np.empty(n)
    _rnea(*chain.kernel_data, q, qd, qdd, _gravity(gravity), tau)
    return tau


def mass_matrix(chain: SerialChain, q) -> np.ndarray:
    """The generalized mass matrix 𝓜 = HᵀΦᵀMΦH (eq. 3.43), by composite bodies, plus diag(armature)."""
    n = chain.dof
    q = as_vector(q, n, "q")
    Mq = np.empty((n, n))
    types, axes, placements, mass, first, Jo, armature, _ = chain.kernel_data
    _crba(types, axes, placements, mass, first, Jo, armature, q, Mq)
    return Mq


def bias_forces(chain: SerialChain, q, qd, gravity=None) -> np.ndarray:
    """C = HᵀΦᵀ(MΦa + b) (eq. 3.44): Coriolis, centrifugal and gravity torques (plus damping ⊙ θ̇)."""
    return inverse_dynamics(chain, q, qd, np.zeros(chain.dof), gravity)


def gravity_torques(chain: SerialChain, q, gravity=None) -> np.ndarray:
    """The torques that hold the chain still at q against gravity."""
    z = np.zeros(chain.dof)
    return inverse_dynamics(chain, q, z, z, gravity)


def forward_dynamics(chain: SerialChain, q, qd, tau, gravity=None) -> np.ndarray:
    """Joint accelerations θ̈ = 𝓜⁻¹(τ − C) by the O(n) innovations factorization (Jain 2011)."""
    n = chain.dof
    q, qd, tau = as_vector(q, n, "q"), as_vector(qd, n, "qd"), as_vector(tau, n, "tau")
    qdd = np.empty(n)
    _aba(*chain.kernel_data, q, qd, tau, _gravity(gravity), qdd)
    return qdd


def mass_regressor(chain: SerialChain, q, qd, qdd, qd_ref=None, gravity=None) -> np.ndarray:
    """The n×n regressor W with W·m = τ for the link masses m (eq. 5.1).

    Column k holds the torques due to link k's inertia per kilogram of it (its shape, centre of mass and
    inertia per kilogram held fixed). With ``qd_ref`` given, returns Slotine and Li's Y(q, q̇, q̇_r, q̈_r)
    with ``qdd`` taken as q̈_r: Y·m = 𝓜q̈_r + C(q, q̇)q̇_r + g, where 𝓜̇ − 2C is skew-symmetric.
    Armature and damping are joint terms, not link masses, and are not included.
    """
    n = chain.dof
    q, qd, qdd = as_vector(q, n, "q"), as_vector(qd, n, "qd"), as_vector(qdd, n, "qdd")
    qdr = qd if qd_ref is None else as_vector(qd_ref, n, "qd_ref")
    Y = np.empty((n, n))
    types, axes, placements, mass, first, Jo, _, _ = chain.kernel_data
    _mass_regressor(types, axes, placements, mass, first, Jo, q, qd, qdr, qdd, _gravity(gravity), Y)
    return Y


def coriolis_matrix(chain: SerialChain, q, qd) -> np.ndarray:
    """C(q, θ̇) with C θ̇ = the Coriolis and centrifugal torques and 𝓜̇ = C + Cᵀ (from :func:`mass_regressor`)."""
    n = chain.dof
    zero, eye = np.zeros(n), np.eye(n)
    nog = np.zeros(3)
    return np.column_stack([mass_regressor(chain, q, qd, zero, eye[j], gravity=nog) @ chain.masses
                            for j in range(n)])


def kinetic_energy(chain: SerialChain, q, qd) -> float:
    """½ Σ_k V_kᵀ M_k V_k over the links (plus ½ Σ armature θ̇²)."""
    ops = operators(chain, q, qd)
    V = ops.Phi @ ops.H @ np.asarray(qd, dtype=np.float64)
    return 0.5 * float(V @ ops.M @ V) + 0.5 * float(chain.armature @ (np.asarray(qd) ** 2))


def tip_acceleration(chain: SerialChain, q, qd, qdd) -> np.ndarray:
    """The tip's spatial acceleration ``[ω̇; p̈_t] = J θ̈ + J̇ θ̇`` in world axes, without gravity."""
    ops = operators(chain, q, qd, gravity=np.zeros(3))
    Vd = ops.Phi @ (ops.H @ as_vector(qdd, chain.dof, "qdd") + ops.a)
    n = chain.dof
    Vn = (ops.Phi @ ops.H @ ops.qd)[6 * (n - 1):]
    w = Vn[:3]
    l = ops.tip_offset
    out = ops.phi_t[:, 6 * (n - 1):] @ Vd[6 * (n - 1):]
    out[3:] += np.cross(w, np.cross(w, l))
    return out


@dataclass(frozen=True)
class Operators:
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
    def mass_matrix(self) -> np.ndarray:
        """𝓜 = HᵀΦᵀMΦH (eq. 3.43), plus diag(armature)."""
        PH = self.Phi @ self.H
        return PH.T @ self.M @ PH + np.diag(self.armature)

    @property
    def bias(self) -> np.ndarray:
        """C = HᵀΦᵀ(MΦa + b) (eq. 3.44), plus damping ⊙ θ̇."""
        return self.H.T @ self.Phi.T @ (self.M @ self.Phi @ self.a + self.b) + self.damping * self.qd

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
    V = np.empty((n, 6))
    _velocities(chain.joint_types, h, p, qd, V)
    a = np.empty((n, 6))
    _bias_accelerations(chain.joint_types, h, p, qd, V, a)
    a[0, 3:] -= _gravity(gravity)
    Phi = np.zeros((6 * n, 6 * n))
    for i in range(n):
        for j in range(i + 1):
            Phi[6 * i:6 * i + 6, 6 * j:6 * j + 6] = phi(p[i] - p[j])
    Hs = spatial_axes(chain, h)
    H = np.zeros((6 * n, n))
    M = np.zeros((6 * n, 6 * n))
    b = np.zeros(6 * n)
    c, J = np.empty((n, 3)), np.empty((n, 3, 3))
    _, _, _, mass, first, Jo, _, _ = chain.kernel_data
    _world_inertias(R, first, Jo, c, J)
    for k in range(n):
        H[6 * k:6 * k + 6, k] = Hs[k]
        Ck = np.array([[0.0, -c[k, 2], c[k, 1]], [c[k, 2], 0.0, -c[k, 0]], [-c[k, 1], c[k, 0], 0.0]])
        Mk = np.zeros((6, 6))
        Mk[:3, :3], Mk[:3, 3:], Mk[3:, :3], Mk[3:, 3:] = J[k], Ck, -Ck, mass[k] * np.eye(3)
        M[6 * k:6 * k + 6, 6 * k:6 * k + 6] = Mk
        w = V[k, :3]
        b[6 * k:6 * k + 3] = np.cross(w, J[k] @ w)
        b[6 * k + 3:6 * k + 6] = np.cross(w, np.cross(w, c[k]))
    tip_offset = R[-1] @ chain.tip[:3, 3]
    phi_t = np.zeros((6, 6 * n))
    phi_t[:, 6 * (n - 1):] = phi(tip_offset)
    return Operators(Phi, H, M, a.reshape(-1), b, phi_t, qd, chain.armature.copy(), chain.damping.copy(), tip_offset)
