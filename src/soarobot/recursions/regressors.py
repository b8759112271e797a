"""Regressors of the full model: τ = Y π, linear in every link's 10 inertial parameters, a payload body and joint
friction (Atkeson, An & Hollerbach 1986; Slotine & Li 1987).

The parameter vector, in the one order this module defines (:func:`parameter_layout`):

1. per link k = 1..n, its 10 inertial parameters in Pinocchio's order ``[m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy,
   Ixz, Iyz, Izz]``, the rotational inertia about the link frame's origin, in its axes
   (:meth:`SerialChain.inertial_parameters`);
2. optionally a payload: the 10 parameters of a body rigidly fixed at the tip frame, about the tip frame's origin
   and in its axes;
3. optionally joint friction, per joint (viscous F_v, Coulomb F_c): τ_f = F_v q̇ + F_c sign(q̇);
4. optionally the armature per joint (reflected rotor inertia, τ_a = I_a q̈): a joint term, not an inertial
   parameter of a link, so it has its own columns.

The chain's ``damping`` is the viscous friction coefficient and its ``friction`` the Coulomb one
(:func:`parameter_vector`), so ``Y π`` with friction and armature columns equals
``inverse_dynamics(chain) + friction · sign(q̇)`` (inverse dynamics has damping and armature but no Coulomb term).

The inertial columns are one O(n²) recursion in SOA form, in world-frame Plücker coordinates at each link origin
as :mod:`soarobot.recursions.dynamics` uses (eqs. 3.29, 3.32, 3.35): base to tip, the reference acceleration
``A_k = φ A_{k−1} + H_k q̈_r + V_k × H_k q̇_r`` with ``A_0 = [0; −g]``; per body, the spatial force
``f_k = M_k A_k + V_k ×* (M_k V_r,k)`` written as a 6×10 matrix times the body's parameters (in the body's axes,
then rotated to world); tip to base, each joint's torque ``H_jᵀ φ_{k,j}ᵀ f_k`` for every body k at or beyond it.
With q̇_r = q̇ and q̈_r = q̈ this is the inverse dynamics; in general it is Slotine and Li's
``Y(q, q̇, q̇_r, q̈_r) π = 𝓜 q̈_r + C(q, q̇) q̇_r + g`` with the C of :func:`soarobot.coriolis_matrix`, for which
𝓜̇ − 2C is skew-symmetric (world-frame İ_k = V_k×* M_k − M_k V_k×).

The friction columns are evaluated at the actual velocity q̇ in both forms (they are the plant's friction, not
part of 𝓜 or C). The Coulomb sign is exact by default; ``smooth=ε`` replaces it by tanh(q̇/ε), which a
controller uses so that its torque stays continuous (ε in rad/s, e.g. 0.01). Armature columns take q̈_r.

This module builds its own compact table of the chain's joints (:func:`_joint_table`), independent of the
kernels of :mod:`soarobot.recursions.kinematics`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import prange
from ..foundation._numba import njit

from ..model.chain import SerialChain
from ..foundation.checks import as_batch, as_vector
from .dynamics import GRAVITY, tip_force_torques
from .kinematics import kept
from ..foundation.errors import SoarobotError
from ..foundation._numba import F64_1D as _F64_1D
from ..foundation._numba import F64_2D as _F64_2D
from ..foundation._numba import api_kernel as _api_kernel
from ..foundation._numba import fits as _fits
from ..foundation._numba import prime as _prime
from ..foundation._numba import view as _view

# The names of one body's 10 inertial parameters, in Pinocchio's order (the rotational inertia about the frame
# origin).
INERTIAL_NAMES = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
# Columns of the joint table: type (0 revolute, 1 prismatic, −1 for the tip row), axis (joint frame), placement
# rotation (row-major) and translation in the parent link's frame.
_T_TYPE, _T_AXIS, _T_ROT, _T_POS, _T_WIDTH = 0, 1, 4, 13, 16
_nd = np.ndarray


# ---------------------------------------------------------------------------------------------------------
# the parameter vector's order (stated once)
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ParameterLayout:
    """Where each group of the full parameter vector lies: ``links`` (10n), then ``payload`` (10, when present),
    then ``friction`` (2 per joint: viscous, Coulomb), then ``armature`` (1 per joint). Slices are None for groups
    that are absent. ``names`` are human names, e.g. ``m3``, ``Izz6``, ``m_payload``, ``Fv2``, ``Fc2``, ``Ia1``."""

    dof: int
    payload: bool
    friction: bool
    armature: bool

    @property
    def links(self) -> slice:
        return slice(0, 10 * self.dof)

    @property
    def payload_slice(self) -> slice | None:
        return slice(10 * self.dof, 10 * self.dof + 10) if self.payload else None

    @property
    def friction_slice(self) -> slice | None:
        start = 10 * self.dof + 10 * self.payload
        return slice(start, start + 2 * self.dof) if self.friction else None

    @property
    def armature_slice(self) -> slice | None:
        start = 10 * self.dof + 10 * self.payload + 2 * self.dof * self.friction
        return slice(start, start + self.dof) if self.armature else None

    @property
    def size(self) -> int:
        return 10 * self.dof + 10 * self.payload + 2 * self.dof * self.friction + self.dof * self.armature

    @property
    def bodies(self) -> int:
        """Bodies with 10 inertial parameters each: the links, and the payload."""
        return self.dof + self.payload

    def body_slice(self, b: int) -> slice:
        """The 10 parameters of body b (0..n−1 the links, n the payload)."""
        return slice(10 * b, 10 * b + 10)

    @property
    def names(self) -> list[str]:
        out = [f"{p}{k + 1}" for k in range(self.dof) for p in INERTIAL_NAMES]
        if self.payload:
            out += [f"{p}_payload" for p in INERTIAL_NAMES]
        if self.friction:
            out += [f"{p}{k + 1}" for k in range(self.dof) for p in ("Fv", "Fc")]
        if self.armature:
            out += [f"Ia{k + 1}" for k in range(self.dof)]
        return out


def parameter_layout(
    dof: int, *, payload: bool = False, friction: bool = False, armature: bool = False
) -> ParameterLayout:
    """The order of the full parameter vector (see the module docstring): links, payload, friction per joint
    (viscous, Coulomb), armature per joint."""
    return ParameterLayout(int(dof), bool(payload), bool(friction), bool(armature))


def body_parameters(mass: float, com, inertia_com) -> np.ndarray:
    """A rigid body's 10 parameters from its mass, centre of mass and rotational inertia about the centre of mass
    (all in the body frame): the inertia moved to the frame origin by the parallel-axis theorem."""
    c = np.asarray(com, dtype=np.float64)
    J = np.asarray(inertia_com, dtype=np.float64) + mass * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([mass, *(mass * c), J[0, 0], J[0, 1], J[1, 1], J[0, 2], J[1, 2], J[2, 2]])


def body_from_parameters(pi) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, centre of mass, rotational inertia about the centre of mass) of 10 parameters; the centre of mass
    is 0 when the mass is 0."""
    pi = np.asarray(pi, dtype=np.float64)
    m = float(pi[0])
    c = pi[1:4] / m if m != 0 else np.zeros(3)
    Jo = inertia_matrix(pi)
    return m, c, Jo - m * (c @ c * np.eye(3) - np.outer(c, c))


def inertia_matrix(pi) -> np.ndarray:
    """The 3×3 rotational inertia about the frame origin of 10 parameters."""
    _, _, _, _, xx, xy, yy, xz, yz, zz = np.asarray(pi, dtype=np.float64)
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def pseudo_inertia(pi) -> np.ndarray:
    """The 4×4 pseudo-inertia J = [[Σ, h], [hᵀ, m]] of 10 parameters, Σ = ½ tr(Ī) I₃ − Ī (Wensing, Kim & Slotine
    2018): J ⪰ 0 exactly when the parameters are those of a physical mass distribution."""
    pi = np.asarray(pi, dtype=np.float64)
    I = inertia_matrix(pi)
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(I) * np.eye(3) - I
    J[:3, 3] = J[3, :3] = pi[1:4]
    J[3, 3] = pi[0]
    return J


def parameter_vector(
    chain: SerialChain, *, payload=None, friction: bool = False, armature: bool = False, viscous=None, coulomb=None
) -> np.ndarray:
    """The full parameter vector of a chain in :func:`parameter_layout`'s order.

    ``payload``: None (no payload columns), or the payload's 10 parameters, or (mass, com, inertia about the
    com) in the tip frame. ``friction``: include the friction group, with ``viscous`` (default the chain's
    ``damping``) and ``coulomb`` (default the chain's ``friction``). ``armature``: include the chain's armature.
    """
    parts = [chain.inertial_parameters().reshape(-1)]
    if payload is not None:
        parts.append(_payload_parameters(payload))
    if friction:
        fv = chain.damping if viscous is None else np.asarray(viscous, dtype=np.float64)
        fc = chain.friction if coulomb is None else np.asarray(coulomb, dtype=np.float64)
        parts.append(np.column_stack([fv, fc]).reshape(-1))
    if armature:
        parts.append(np.asarray(chain.armature, dtype=np.float64))
    return np.concatenate(parts)


def _payload_parameters(payload) -> np.ndarray:
    if isinstance(payload, (tuple, list)) and len(payload) == 3:
        m, c, inertia = payload
        if isinstance(m, bool) or not isinstance(m, (int, float, np.floating)) or not (math.isfinite(m) and m >= 0):
            raise SoarobotError(f"payload: mass must be a finite number ≥ 0 kg, got {m!r}")
        for what, v, shape in (("centre of mass", c, (3,)), ("inertia", inertia, (3, 3))):
            try:
                a = np.asarray(v, dtype=np.float64)
            except (TypeError, ValueError):
                a = np.array(np.nan)
            if a.shape != shape or not np.isfinite(a).all():
                raise SoarobotError(
                    f"payload: {what} must be {shape[0]}{'×3' if len(shape) > 1 else ''} finite numbers, got {v!r}"
                )
        return body_parameters(float(m), c, inertia)
    p = np.asarray(payload, dtype=np.float64)
    if p.shape != (10,) or not np.isfinite(p).all():
        raise SoarobotError(f"payload: need 10 finite inertial parameters or (mass, com, inertia), got {payload!r}")
    return p


def with_payload(chain: SerialChain, payload) -> SerialChain:
    """The chain with a payload body rigidly merged into its last link. ``payload`` is 10 parameters about the tip
    frame (in its axes) or (mass, com, inertia about the com) in the tip frame. The tip frame stays."""
    p_tip = _payload_parameters(payload)
    # move the payload's parameters from the tip frame to link n's frame: first moment R h + m t, and the
    # rotational inertia about link n's origin R Ī Rᵀ shifted by the parallel-axis theorem for the point mass
    # distribution, Ī_n = R Ī Rᵀ + m(|t|² I − t tᵀ) − (t (R h)ᵀ + (R h) tᵀ − 2 tᵀ(R h) I)
    R, t = chain.tip[:3, :3], chain.tip[:3, 3]
    m, h = p_tip[0], R @ p_tip[1:4]
    I_t = R @ inertia_matrix(p_tip) @ R.T
    I_n = I_t + m * (t @ t * np.eye(3) - np.outer(t, t)) + 2 * (t @ h) * np.eye(3) - np.outer(t, h) - np.outer(h, t)
    h_n = h + m * t
    last = chain.inertial_parameters()[-1]
    total = last + np.array([m, *h_n, I_n[0, 0], I_n[0, 1], I_n[1, 1], I_n[0, 2], I_n[1, 2], I_n[2, 2]])
    M, c, Ic = body_from_parameters(total)
    masses, coms, inertias = chain.masses.copy(), chain.coms.copy(), chain.inertias.copy()
    masses[-1], coms[-1], inertias[-1] = M, c, (Ic + Ic.T) / 2
    return chain.replace(masses=masses, coms=coms, inertias=inertias)


# ---------------------------------------------------------------------------------------------------------
# compiled kernels
# ---------------------------------------------------------------------------------------------------------
def _joint_table(chain: SerialChain) -> np.ndarray:
    """The chain's joints as one (n + 1, 16) table (the last row the tip frame), built once per chain."""
    return kept(chain, "regressor_table", _build_joint_table)


def _build_joint_table(chain: SerialChain) -> np.ndarray:
    n = chain.dof
    frames = np.concatenate([chain.placements, chain.tip[None]])
    table = np.zeros((n + 1, _T_WIDTH))
    table[:n, _T_TYPE] = chain.joint_types
    table[n, _T_TYPE] = -1.0
    table[:n, _T_AXIS : _T_AXIS + 3] = chain.axes
    table[:, _T_ROT : _T_ROT + 9] = frames[:, :3, :3].reshape(n + 1, 9)
    table[:, _T_POS : _T_POS + 3] = frames[:, :3, 3]
    return table


def _regressor_workspace(chain: SerialChain) -> tuple:
    """(joint table, workspace, n) of the per-call regressor, made on its first call (which compiles it)."""
    T = _joint_table(chain)
    n = len(T) - 1
    _prime(_regressor_api)
    return T, np.empty(_work_entries(n)), n


@njit(cache=True, inline="always")
def _cross_add(a0, a1, a2, b0, b1, b2, out, i):
    """out[i:i+3] += a × b."""
    out[i] += a1 * b2 - a2 * b1
    out[i + 1] += a2 * b0 - a0 * b2
    out[i + 2] += a0 * b1 - a1 * b0


@njit(cache=True, inline="always")
def _cross_col(a0, a1, a2, b0, b1, b2, K, i, c):
    """K[i:i+3, c] += a × b."""
    K[i, c] += a1 * b2 - a2 * b1
    K[i + 1, c] += a2 * b0 - a0 * b2
    K[i + 2, c] += a0 * b1 - a1 * b0


@njit(cache=True, inline="always")
def _to_body(B, x, y, yo):
    """y[yo:yo+6] = [Rᵀ x_top; Rᵀ x_bottom] for the world-axis Plücker vector at B[x:x+6] and the rotation R in
    B's first 9 entries (row-major): the vector in the body's axes."""
    for j in range(2):
        for i in range(3):
            y[yo + 3 * j + i] = B[i] * B[x + 3 * j] + B[3 + i] * B[x + 3 * j + 1] + B[6 + i] * B[x + 3 * j + 2]


@njit(cache=True, inline="always")
def _body_block(B, A, K):
    """K (6, 10), the body's spatial force ``f = M A + V ×* (M V_r)`` per inertial parameter, all in the body's
    axes at its origin, with ``M x = [Ī ω + h × v; m v + ω × h]`` (eq. 3.38) and ``V ×* [n; f] = [ω × n + v × f;
    ω × f]``. Column by column: m: [v × v_r; a + ω × v_r]; h_i: [e_i × a + ω × (e_i × v_r) + v × (ω_r × e_i);
    α × e_i + ω × (ω_r × e_i)]; each Ī entry E: [E α + ω × (E ω_r); 0]."""
    w0, w1, w2, v0, v1, v2 = B[_W_M], B[_W_M + 1], B[_W_M + 2], B[_W_M + 3], B[_W_M + 4], B[_W_M + 5]
    r0, r1, r2, u0, u1, u2 = B[_W_M + 6], B[_W_M + 7], B[_W_M + 8], B[_W_M + 9], B[_W_M + 10], B[_W_M + 11]
    b0, b1, b2, a0, a1, a2 = A[0], A[1], A[2], A[3], A[4], A[5]
    K[:, :] = 0.0
    # m
    _cross_col(v0, v1, v2, u0, u1, u2, K, 0, 0)
    K[3, 0], K[4, 0], K[5, 0] = a0, a1, a2
    _cross_col(w0, w1, w2, u0, u1, u2, K, 3, 0)
    # h_x, h_y, h_z: e_i × y is (0, −y2, y1), (y2, 0, −y0), (−y1, y0, 0)
    for i in range(3):
        c = 1 + i
        if i == 0:
            ea0, ea1, ea2 = 0.0, -a2, a1
            eu0, eu1, eu2 = 0.0, -u2, u1
            re0, re1, re2 = 0.0, r2, -r1  # ω_r × e_x
            be0, be1, be2 = 0.0, b2, -b1
        elif i == 1:
            ea0, ea1, ea2 = a2, 0.0, -a0
            eu0, eu1, eu2 = u2, 0.0, -u0
            re0, re1, re2 = -r2, 0.0, r0
            be0, be1, be2 = -b2, 0.0, b0
        else:
            ea0, ea1, ea2 = -a1, a0, 0.0
            eu0, eu1, eu2 = -u1, u0, 0.0
            re0, re1, re2 = r1, -r0, 0.0
            be0, be1, be2 = b1, -b0, 0.0
        K[0, c], K[1, c], K[2, c] = ea0, ea1, ea2
        _cross_col(w0, w1, w2, eu0, eu1, eu2, K, 0, c)
        _cross_col(v0, v1, v2, re0, re1, re2, K, 0, c)
        K[3, c], K[4, c], K[5, c] = be0, be1, be2
        _cross_col(w0, w1, w2, re0, re1, re2, K, 3, c)
    # Ī entries (Ixx, Ixy, Iyy, Ixz, Iyz, Izz): E x for the elementary symmetric E
    K[0, 4] = b0
    K[0, 5], K[1, 5] = b1, b0
    K[1, 6] = b1
    K[0, 7], K[2, 7] = b2, b0
    K[1, 8], K[2, 8] = b2, b1
    K[2, 9] = b2
    _cross_col(w0, w1, w2, r0, 0.0, 0.0, K, 0, 4)
    _cross_col(w0, w1, w2, r1, r0, 0.0, K, 0, 5)
    _cross_col(w0, w1, w2, 0.0, r1, 0.0, K, 0, 6)
    _cross_col(w0, w1, w2, r2, 0.0, r0, K, 0, 7)
    _cross_col(w0, w1, w2, 0.0, r2, r1, K, 0, 8)
    _cross_col(w0, w1, w2, 0.0, 0.0, r2, K, 0, 9)


# Workspace layout, one row per frame (row 0 the base, row k + 1 link k, row n + 1 the tip frame): world
# rotation R (row-major), origin p, joint axis h, then V, V_r and A (world-axis Plücker vectors at the origin),
# then scratch for this row's rotation and axis in the parent's frame.
_W_R, _W_P, _W_H, _W_V, _W_VR, _W_A, _W_M, _W_X, _W_WIDTH = 0, 9, 12, 15, 21, 27, 33, 42, 45


@njit(cache=True, inline="always")
def _regressor(T, q, qd, qdr, qddr, g, payload, Y, W, K, hb):
    """Y (n, 10(n + payload)): the inertial regressor columns (module docstring). W is the (n + 2, _W_WIDTH)
    workspace, K a (6, 10) and hb a (6,) scratch. Returns False when an input is not finite."""
    n = q.shape[0]
    for k in range(n):
        if not (math.isfinite(q[k]) and math.isfinite(qd[k]) and math.isfinite(qdr[k]) and math.isfinite(qddr[k])):
            return False
    _base_to_tip(T, q, qd, qdr, qddr, g, W)
    _columns(T, payload, Y, W, K, hb)
    return True


@njit(cache=True, inline="always")
def _base_to_tip(T, q, qd, qdr, qddr, g, W):
    """The base-to-tip pass of :func:`_regressor`: each body's pose, V, V_r and A (eqs. 3.9, 3.29) into W."""
    n = q.shape[0]
    W[0, :] = 0.0
    W[0, _W_R] = W[0, _W_R + 4] = W[0, _W_R + 8] = 1.0
    W[0, _W_A + 3], W[0, _W_A + 4], W[0, _W_A + 5] = -g[0], -g[1], -g[2]  # A_0 = [0; −g]
    for k in range(n + 1):
        P, C = W[k], W[k + 1]  # the parent's row, this row
        # M = X exp(ŵθ): the placement rotation times the joint's rotation (Rodrigues, eq. 2.14)
        typ = T[k, _T_TYPE]
        e00 = e11 = e22 = 1.0
        e01 = e10 = e02 = e20 = e12 = e21 = 0.0
        if typ == 0.0:
            x, y, z = T[k, _T_AXIS], T[k, _T_AXIS + 1], T[k, _T_AXIS + 2]
            s, c1 = math.sin(q[k]), 1.0 - math.cos(q[k])
            e00 -= c1 * (y * y + z * z)
            e11 -= c1 * (x * x + z * z)
            e22 -= c1 * (x * x + y * y)
            e01, e10 = -s * z + c1 * x * y, s * z + c1 * x * y
            e02, e20 = s * y + c1 * x * z, -s * y + c1 * x * z
            e12, e21 = -s * x + c1 * y * z, s * x + c1 * y * z
        for i in range(3):
            x0, x1, x2 = T[k, _T_ROT + 3 * i], T[k, _T_ROT + 3 * i + 1], T[k, _T_ROT + 3 * i + 2]
            C[_W_M + 3 * i] = x0 * e00 + x1 * e10 + x2 * e20
            C[_W_M + 3 * i + 1] = x0 * e01 + x1 * e11 + x2 * e21
            C[_W_M + 3 * i + 2] = x0 * e02 + x1 * e12 + x2 * e22
            if k < n:  # X w, the joint axis in the parent's frame
                C[_W_X + i] = x0 * T[k, _T_AXIS] + x1 * T[k, _T_AXIS + 1] + x2 * T[k, _T_AXIS + 2]
        # R_k = R_{k−1} M, p_k = p_{k−1} + R_{k−1} t (+ h θ for a prismatic joint), h_k = R_{k−1} X w
        for i in range(3):
            p0, p1, p2 = P[_W_R + 3 * i], P[_W_R + 3 * i + 1], P[_W_R + 3 * i + 2]
            for j in range(3):
                C[_W_R + 3 * i + j] = p0 * C[_W_M + j] + p1 * C[_W_M + 3 + j] + p2 * C[_W_M + 6 + j]
            C[_W_P + i] = P[_W_P + i] + p0 * T[k, _T_POS] + p1 * T[k, _T_POS + 1] + p2 * T[k, _T_POS + 2]
            if k < n:
                C[_W_H + i] = p0 * C[_W_X] + p1 * C[_W_X + 1] + p2 * C[_W_X + 2]
                if typ != 0.0:
                    C[_W_P + i] += C[_W_H + i] * q[k]
        # V_k = φ V_{k−1} + H_k q̇ (eq. 3.9)
        for s in (_W_V, _W_VR):
            _moved(P, C, s)
        if k < n:
            off = 0 if typ == 0.0 else 3
            for i in range(3):
                C[_W_V + off + i] += C[_W_H + i] * qd[k]
                C[_W_VR + off + i] += C[_W_H + i] * qdr[k]
        _acceleration(T, k, qdr, qddr, P, C)


@njit(cache=True, inline="always")
def _moved(P, C, s):
    """C[s:s+6] = φ P[s:s+6]: the parent row's Plücker vector at s moved to this row's origin, l = p_C − p_P."""
    l0, l1, l2 = C[_W_P] - P[_W_P], C[_W_P + 1] - P[_W_P + 1], C[_W_P + 2] - P[_W_P + 2]
    for i in range(6):
        C[s + i] = P[s + i]
    C[s + 3] += P[s + 1] * l2 - P[s + 2] * l1
    C[s + 4] += P[s + 2] * l0 - P[s] * l2
    C[s + 5] += P[s] * l1 - P[s + 1] * l0


@njit(cache=True, inline="always")
def _accelerations(T, q, qdr, qddr, g, W):
    """The accelerations A of :func:`_base_to_tip` alone at a new q̈_r, into the W of a base-to-tip pass at the same
    q, q̇, q̇_r: the rest of W (poses, V, V_r) is that pass's."""
    W[0, _W_A : _W_A + 3] = 0.0
    W[0, _W_A + 3], W[0, _W_A + 4], W[0, _W_A + 5] = -g[0], -g[1], -g[2]  # A_0 = [0; −g]
    for k in range(q.shape[0] + 1):
        _acceleration(T, k, qdr, qddr, W[k], W[k + 1])


@njit(cache=True, inline="always")
def _acceleration(T, k, qdr, qddr, P, C):
    """Row C's A_k = φ A_{k−1} + H_k q̈_r + V_k × H_k q̇_r (eq. 3.29), from the parent row P (its pose and V_k in
    C already)."""
    _moved(P, C, _W_A)
    if k < qdr.shape[0]:
        typ = T[k, _T_TYPE]
        off = 0 if typ == 0.0 else 3
        for i in range(3):
            C[_W_A + off + i] += C[_W_H + i] * qddr[k]
        x0, x1, x2 = C[_W_H] * qdr[k], C[_W_H + 1] * qdr[k], C[_W_H + 2] * qdr[k]
        w0, w1, w2 = C[_W_V], C[_W_V + 1], C[_W_V + 2]
        if typ == 0.0:  # V × [x; 0] = [ω × x; v × x]
            _cross_add(w0, w1, w2, x0, x1, x2, C, _W_A)
            _cross_add(C[_W_V + 3], C[_W_V + 4], C[_W_V + 5], x0, x1, x2, C, _W_A + 3)
        else:  # V × [0; x] = [0; ω × x]
            _cross_add(w0, w1, w2, x0, x1, x2, C, _W_A + 3)


@njit(cache=True, inline="always")
def _columns(T, payload, Y, W, K, hb, again=False):
    """The columns of Y from the poses and motions of :func:`_base_to_tip` (module docstring); ``again``: W's
    V and V_r in the body's axes are those of an earlier call on the same pass (only A has changed since)."""
    n = Y.shape[0]
    bodies = n + 1 if payload else n
    for b in range(bodies):
        B = W[b + 1]
        # V, V_r, A in the body's axes (into the scratch columns), then the body's 6×10 block there
        # (the scratch columns _W_M.. are free once the base-to-tip pass is done)
        if not again:
            _to_body(B, _W_V, B, _W_M)
            _to_body(B, _W_VR, B, _W_M + 6)
        _to_body(B, _W_A, hb, 0)
        _body_block(B, hb, K)
        last = b if b < n else n - 1
        for j in range(n):
            if j > last:
                for c in range(10):
                    Y[j, 10 * b + c] = 0.0
                continue
            J = W[j + 1]
            h0, h1, h2 = J[_W_H], J[_W_H + 1], J[_W_H + 2]
            if T[j, _T_TYPE] == 0.0:
                # τ_j = h·(n + l × f) = h·n + (h × l)·f, l = p_b − p_j (the force moved to O_j)
                l0, l1, l2 = B[_W_P] - J[_W_P], B[_W_P + 1] - J[_W_P + 1], B[_W_P + 2] - J[_W_P + 2]
                u0, u1, u2 = h1 * l2 - h2 * l1, h2 * l0 - h0 * l2, h0 * l1 - h1 * l0
            else:
                u0, u1, u2 = h0, h1, h2
                h0 = h1 = h2 = 0.0
            # the projection in the body's axes: Rᵀ h and Rᵀ u
            x0 = B[0] * h0 + B[3] * h1 + B[6] * h2
            x1 = B[1] * h0 + B[4] * h1 + B[7] * h2
            x2 = B[2] * h0 + B[5] * h1 + B[8] * h2
            y0 = B[0] * u0 + B[3] * u1 + B[6] * u2
            y1 = B[1] * u0 + B[4] * u1 + B[7] * u2
            y2 = B[2] * u0 + B[5] * u1 + B[8] * u2
            col = 10 * b
            for c in range(4):  # m and h have both a moment and a force
                Y[j, col + c] = x0 * K[0, c] + x1 * K[1, c] + x2 * K[2, c] + y0 * K[3, c] + y1 * K[4, c] + y2 * K[5, c]
            for c in range(4, 10):  # the rotational inertia only a moment
                Y[j, col + c] = x0 * K[0, c] + x1 * K[1, c] + x2 * K[2, c]


@njit(cache=True, inline="always")
def _joint_columns(qd, qddr, smooth, friction, armature, start, Y):
    """Friction (viscous q̇, Coulomb sign(q̇) or tanh(q̇/ε)) and armature (q̈_r) columns from column ``start``."""
    n = qd.shape[0]
    col = start
    if friction:
        for j in range(n):
            for i in range(n):
                Y[i, col + 2 * j] = 0.0
                Y[i, col + 2 * j + 1] = 0.0
            Y[j, col + 2 * j] = qd[j]
            if smooth > 0.0:
                Y[j, col + 2 * j + 1] = math.tanh(qd[j] / smooth)
            else:
                Y[j, col + 2 * j + 1] = (qd[j] > 0.0) - (qd[j] < 0.0)
        col += 2 * n
    if armature:
        for j in range(n):
            for i in range(n):
                Y[i, col + j] = 0.0
            Y[j, col + j] = qddr[j]


# Column groups beyond the links' as bit flags (one argument, since the dispatcher's cost grows with each).
_PAYLOAD, _FRICTION, _ARMATURE = 1, 2, 4


@njit(cache=True)
def _full(T, q, qd, qdr, qddr, g, flags, smooth, Y):
    """Y: the inertial, payload, friction and armature columns (``flags``); False when an input is not finite."""
    return _full_in(T, q, qd, qdr, qddr, g, flags, smooth, Y, regressor_work(q.shape[0]))


@njit(cache=True, inline="always")
def regressor_work(n):
    """The work arrays of :func:`_full_in` for n joints: W (n + 2, _W_WIDTH), K (6, 10) and hb (6,)."""
    return np.empty((n + 2, _W_WIDTH)), np.empty((6, 10)), np.empty(6)


@njit(cache=True)
def _full_in(T, q, qd, qdr, qddr, g, flags, smooth, Y, work):
    """:func:`_full` with its work arrays given (:func:`regressor_work`, made once by a caller that calls it every
    period): nothing allocated."""
    payload = (flags & _PAYLOAD) != 0
    W, K, hb = work
    if not _regressor(T, q, qd, qdr, qddr, g, payload, Y, W, K, hb):
        return False
    _joint_columns(qd, qddr, smooth, (flags & _FRICTION) != 0, (flags & _ARMATURE) != 0, 10 * (q.shape[0] + payload), Y)
    return True


@njit(cache=True)
def _full_again(T, q, qd, qdr, qddr, g, flags, smooth, Y, work):
    """:func:`_full_in` at a new q̈_r (``qddr``), Y and ``work`` as the last :func:`_full_in` call with the same
    q, q̇ and q̇_r (and ``flags``, ``smooth``) left them: only the accelerations, the blocks that hold them and the
    armature columns are computed again (the poses, V, V_r and the friction columns are that call's, which the
    same arithmetic would give to the bit). False when q̈_r is not finite."""
    for k in range(q.shape[0]):
        if not math.isfinite(qddr[k]):
            return False
    W, K, hb = work
    payload, friction = (flags & _PAYLOAD) != 0, (flags & _FRICTION) != 0
    _accelerations(T, q, qdr, qddr, g, W)
    _columns(T, payload, Y, W, K, hb, True)
    n = q.shape[0]
    _joint_columns(qd, qddr, smooth, False, (flags & _ARMATURE) != 0, 10 * (n + payload) + 2 * n * friction, Y)
    return True


@njit(cache=True, inline="always")
def _work_entries(n):
    """Entries of the workspace of :func:`_regressor_api`: W (n + 2, _W_WIDTH), K (6, 10) and hb (6,)."""
    return (n + 2) * _W_WIDTH + 66


@_api_kernel(_F64_2D, _F64_1D, _F64_1D, _F64_1D, _F64_1D, _F64_1D, _F64_1D, "int64", "float64", _F64_2D)
def _regressor_api(T, w, q, qd, qdr, qddr, g, flags, smooth, Y):
    """:func:`_full` for :func:`regressor`, with the work arrays in w; False (and nothing written) unless every
    input has its length and no entry beyond checks.MAX_ABS, Y its shape and w its size."""
    n = T.shape[0] - 1
    payload = (flags & _PAYLOAD) != 0
    width = 10 * (n + payload) + 2 * n * ((flags & _FRICTION) != 0) + n * ((flags & _ARMATURE) != 0)
    if not (
        _fits(q, n)
        and _fits(qd, n)
        and _fits(qdr, n)
        and _fits(qddr, n)
        and _fits(g, 3)
        and Y.shape[0] == n
        and Y.shape[1] == width
        and w.shape[0] >= _work_entries(n)
    ):
        return False
    o = (n + 2) * _W_WIDTH
    _regressor(
        T, q, qd, qdr, qddr, g, payload, Y, _view(w, 0, (n + 2, _W_WIDTH)), _view(w, o, (6, 10)), _view(w, o + 60, (6,))
    )
    _joint_columns(qd, qddr, smooth, (flags & _FRICTION) != 0, (flags & _ARMATURE) != 0, 10 * (n + payload), Y)
    return True


@njit(cache=True, parallel=True)
def _full_batch(T, Q, QD, QDR, QDDR, g, flags, smooth, Y, ok):
    for i in prange(Q.shape[0]):
        ok[i] = _full(T, Q[i], QD[i], QDR[i], QDDR[i], g, flags, smooth, Y[i])


# ---------------------------------------------------------------------------------------------------------
# Python entry points
# ---------------------------------------------------------------------------------------------------------
def _smooth(smooth) -> float:
    if smooth is None:
        return 0.0
    s = float(smooth)
    if not (np.isfinite(s) and s > 0):
        raise SoarobotError(f"smooth (the Coulomb tanh width ε) must be a number > 0 rad/s, got {smooth!r}")
    return s


def regressor(
    chain: SerialChain,
    q,
    qd,
    qdd,
    *,
    qd_ref=None,
    payload: bool = False,
    friction: bool = False,
    armature: bool = False,
    smooth=None,
    gravity=None,
    f_tip=None,
):
    """The full regressor Y (n × :func:`parameter_layout`.size) with τ = Y π.

    Without ``qd_ref``: Y(q, q̇, q̈), the inverse dynamics (equal to Pinocchio's ``computeJointTorqueRegressor``
    in its first 10n columns). With ``qd_ref``: Slotine and Li's Y(q, q̇, q̇_r, q̈_r) with ``qdd`` read as q̈_r:
    Y π = 𝓜 q̈_r + C(q, q̇) q̇_r + g (+ friction at q̇, armature · q̈_r). ``payload``, ``friction``, ``armature``
    add those column groups; ``smooth`` = ε replaces the Coulomb sign by tanh(q̇/ε). With ``f_tip`` (eq. 3.42's
    F_t, as :func:`soarobot.inverse_dynamics` takes it) returns ``(Y, τ_t)``, τ_t = 𝒥ᵀF_t the torques of the tip
    force, which multiply no parameter: Y π + τ_t is the inverse dynamics with that tip force."""
    if f_tip is not None:
        Y = regressor(
            chain,
            q,
            qd,
            qdd,
            qd_ref=qd_ref,
            payload=payload,
            friction=friction,
            armature=armature,
            smooth=smooth,
            gravity=gravity,
        )
        return Y, tip_force_torques(chain, q, f_tip)
    T, w, n = kept(chain, "regressor_api", _regressor_workspace)  # table and workspace
    if payload or friction or armature:
        Y = np.empty((n, 10 * n + 10 * payload + 2 * n * friction + n * armature))
        flags = payload * _PAYLOAD | friction * _FRICTION | armature * _ARMATURE
    else:
        Y, flags = np.empty((n, 10 * n)), 0
    # Exact ndarrays as they are, for the dispatcher and the kernel to judge (kinematics._api_kernel). Whatever
    # they refuse, and any error on the way, goes to the checked path below, which decides as it always did;
    # a kernel that refuses writes nothing, so Y is the checked path's too.
    try:
        if not (
            type(q) is _nd
            and type(qd) is _nd
            and type(qdd) is _nd
            and (qd_ref is None or type(qd_ref) is _nd)
            and (gravity is None or type(gravity) is _nd)
        ):
            raise TypeError
        if _regressor_api(
            T,
            w,
            q,
            qd,
            qd if qd_ref is None else qd_ref,
            qdd,
            GRAVITY if gravity is None else gravity,
            flags,
            0.0 if smooth is None else _smooth(smooth),
            Y,
        ):
            return Y
    except (TypeError, ValueError, OverflowError, MemoryError):
        pass
    # the checked path: every input converted and checked as every other call's (soarobot.foundation.checks), so that what
    # the fast path refused is named: a value not finite or beyond checks.MAX_ABS, a wrong shape or type
    q, qd, qdd = as_vector(q, n, "q"), as_vector(qd, n, "qd"), as_vector(qdd, n, "qdd")
    qdr = qd if qd_ref is None else as_vector(qd_ref, n, "qd_ref")
    g = GRAVITY if gravity is None else as_vector(gravity, 3, "gravity")
    if not _full(T, q, qd, qdr, qdd, g, flags, 0.0 if smooth is None else _smooth(smooth), Y):
        raise AssertionError("the regressor's kernel refused inputs that soarobot.foundation.checks accepts")
    return Y


def regressor_batch(
    chain: SerialChain,
    Q,
    QD,
    QDD,
    *,
    QD_ref=None,
    payload: bool = False,
    friction: bool = False,
    armature: bool = False,
    smooth=None,
    gravity=None,
) -> np.ndarray:
    """:func:`regressor` for N states at once: (N, n) arrays in, (N, n, P) out, in parallel on all cores."""
    n = chain.dof
    Q, QD, QDD = as_batch(Q, n, "Q"), as_batch(QD, n, "QD"), as_batch(QDD, n, "QDD")
    QDR = QD if QD_ref is None else as_batch(QD_ref, n, "QD_ref")
    if not (len(Q) == len(QD) == len(QDD) == len(QDR)):
        raise SoarobotError(
            f"the batches must have the same number of rows, got Q {len(Q)}, QD {len(QD)}, "
            f"QDD {len(QDD)}, QD_ref {len(QDR)}"
        )
    g = GRAVITY if gravity is None else as_vector(gravity, 3, "gravity")
    width = 10 * n + 10 * payload + 2 * n * friction + n * armature
    Y = np.empty((len(Q), n, width))
    ok = np.empty(len(Q), dtype=np.bool_)
    flags = payload * _PAYLOAD | friction * _FRICTION | armature * _ARMATURE
    _full_batch(_joint_table(chain), Q, QD, QDR, QDD, g, flags, _smooth(smooth), Y, ok)
    if not ok.all():
        raise AssertionError("the regressor's kernel refused inputs that soarobot.foundation.checks accepts")
    return Y
