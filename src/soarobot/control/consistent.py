"""The full-vector laws' compiled step (issue 16, item 3; issue 32, item 2): Slotine–Li and Craig on the full
parameter vector with physically consistent estimates, one kernel for both (``State.craig`` chooses), which the
compiled closed loop runs as a plug-in law (:mod:`soarobot.control.registry`) and the Python loop through
:meth:`ConsistentSlotineLi.torque`: the same compiled function, so both loops give the same record to the last
bit. The laws, their sets of parameters, updates and gains are documented in :mod:`soarobot.control.adaptive`,
which re-exports the classes; this module holds their state and their step.

One period of Slotine–Li (Slotine & Li 1987): s = ė + Λe, q̇_r = q̇_des + Λe, q̈_r = q̈_des + Λė; Y = Y(q, q̇,
q̇_r, q̈_r) the full regressor (:mod:`soarobot.recursions.regressors`, its friction columns at q̇ with the Coulomb
sign smoothed to tanh(q̇/ε)); w = Yᵀ s; the update of the adapted groups; τ = Y π̂ + K_D s + armature ⊙ q̈_r.

One period of Craig's law (Craig 1985; thesis eqs. 5.24, 5.25, 5.29 with the full regressor): Y = Y(q, q̇, q̈);
w = Yᵀ 𝓜̂⁻¹ (P₂ e + P₃ ė), 𝓜̂ = 𝓜(q; π̂) + diag(armature) by the composite-body algorithm (:func:`_mass_matrix`);
the update; τ = Y(q, q̇, a) π̂ + armature ⊙ a, a = q̈_des + K_v ė + K_p e.

The update (:mod:`soarobot.control.adaptive`'s docstring): per adapted body (links, payload) the log-det
barrier's natural-gradient step (:func:`barrier_step`), per friction coefficient the projected gradient
F̂ ← max(0, F̂ + dt γ γ_f/γ f₀² w_f); none after a clipped period when the policy is "freeze", none at γ = 0.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from ..foundation._numba import finite as _finite
from ..foundation._numba import view as _view
from ..foundation.checks import as_vector
from ..foundation.errors import SoarobotError
from ..model.chain import SerialChain
from ..recursions import kinematics as _kinematics
from ..recursions import regressors as _regressors
from ..recursions.dynamics import mass_matrix
from ..recursions.kinematics import poses as _poses
from ..recursions.kinematics import revolute as _revolute
from ..recursions.kinematics import tip_pose_kernel as _tip_pose
from ..recursions.regressors import _FRICTION, _PAYLOAD, _joint_table, parameter_layout, pseudo_inertia
from ..recursions.regressors import _W_WIDTH, _full_again, _full_in
from .base import Controller, cholesky_solve, clipped, law_entries, outer_loop, saturate, saturation_policy, sliding
from .base import gain as _gain

GROUPS = ("inertial", "payload", "friction")
EPS = 0.02  # rad/s, the Coulomb sign's tanh width
MIN_SHARE = 0.5  # a step may shrink a body's smallest pseudo-inertia eigenvalue to no less than this share
KAPPA = 1e-3  # the log-det barrier's weight against the quadratic part: small, so the metric is H_ref away from the boundary
# The initial payload estimate of a payload-adaptive controller: 10 % of the rated 150 kg at the flange centre, a
# 0.1 m solid sphere (its pseudo-inertia must be positive definite to start the log-det update).
PAYLOAD0 = (15.0, (0.0, 0.0, 0.0), np.eye(3) * 0.4 * 15.0 * 0.1**2)
TOGETHER = False  # not in the one loop of all laws (registry.Together): its kernel would lengthen that compile
SOURCES = (_kinematics.__file__, _regressors.__file__)  # compiled into the step beside this file (registry.FILES)

# A(e_i): the pseudo-inertia of the i-th unit parameter vector (the linear map π ↦ J is A)
_E = np.array([pseudo_inertia(np.eye(10)[i]) for i in range(10)])
_COLUMNS = _PAYLOAD | _FRICTION  # the regressor's groups: links, payload, friction (parameter_layout's order)
_nd, _F8 = np.ndarray, np.dtype(np.float64)


def parameter_set(name: str) -> tuple[bool, bool, bool]:
    """(inertial, payload, friction) of a set's name: groups joined by "+", or "full" for all three."""
    if not isinstance(name, str) or not name:
        raise SoarobotError(f"parameter set must be a name like 'payload+friction', got {name!r}")
    parts = GROUPS if name == "full" else tuple(name.split("+"))
    bad = [p for p in parts if p not in GROUPS]
    if bad:
        raise SoarobotError(
            f"parameter set {name!r}: unknown group {bad[0]!r}; choose from {list(GROUPS)} or "
            "'full' ('masses' is the link-mass law, control.SlotineLi)"
        )
    return tuple(g in parts for g in GROUPS)


def logdet_metric(pi) -> np.ndarray:
    """∇²ψ(π) of ψ = −log det J(π): the 10×10 matrix tr(J⁻¹ E_i J⁻¹ E_j)."""
    Ji = np.linalg.inv(pseudo_inertia(pi))
    X = np.einsum("ab,ibc->iac", Ji, _E)
    return np.einsum("iac,jca->ij", X, X)


# ---------------------------------------------------------------------------------------------------------
# the body update: the log-det barrier's natural-gradient step
# ---------------------------------------------------------------------------------------------------------
# The adapted bodies' steps are taken side by side, LANES bodies at a time: each stage below is one loop over the
# lanes (a lane a body) whose body is the scalar arithmetic of one body, which LLVM compiles to vector
# instructions (8 lanes: the IRB 6620's 6 links and payload, the Panda's 7 and payload, in one pass; 7 bodies
# 0.36 µs a period, against 2.8 µs one body after the other). Each lane does the very operations, in the very
# order, of the one-body step it replaces (the same bits: vector and scalar IEEE arithmetic round alike, and
# nothing is fused or reassociated); a lane beyond the last body repeats it, and its result is not used.
LANES = 8


class Barrier(NamedTuple):
    """The scratch of one body's halving (:func:`_halving`)."""

    J: np.ndarray  # (4, 4) a pseudo-inertia
    A: np.ndarray  # (4, 4) a copy the eigen-solver destroys, then a Cholesky factor
    d: np.ndarray  # (10,) the step
    trial: np.ndarray  # (10,) π̂ + the step


# The scratch of LANES bodies' steps is one array: from entry (o + r) LANES, LANES entries hold the r-th scalar of
# every lane's step in the block at o below (one array, the offsets constants: the compiler then sees that no store
# of a stage meets another entry it reads, and vectorises each stage without a run-time check: with one, a loop
# of fewer than 16 iterations stays scalar).
_LP = 0  # (10,) π̂ of each lane's body
_LK = 10  # (12,) J⁻¹ (its upper triangle, row by row), then J(π̂) ≻ 0 and the sufficient test's verdict
_LH = 22  # (55,) H_ref + κ ∇²(−log det J), its lower triangle row by row, then its factors L, D
_LF = 77  # (10,) the reciprocal pivots 1/D
_LD = 87  # (10,) w, then the step Δ
_LT = 97  # (10,) π̂ + Δ
_LANES_ROWS = 107


@njit(cache=True)
def barrier_scratch():
    """A :class:`Barrier` of fresh arrays."""
    return Barrier(np.empty((4, 4)), np.empty((4, 4)), np.empty(10), np.empty(10))


@njit(cache=True)
def lanes_scratch():
    """The lanes' scratch (_LANES_ROWS LANES,), fresh."""
    return np.empty(_LANES_ROWS * LANES)


@njit(cache=True)
def lane_references(H_ref):
    """(chunks, 55 LANES): the lower triangles of the bodies' H_ref (B, 10, 10) as the lanes take them,
    LANES bodies a chunk, a lane beyond the last body repeating it."""
    out = np.empty(((H_ref.shape[0] + LANES - 1) // LANES, 55 * LANES))
    _fill_references(H_ref, out)
    return out


@njit(cache=True)
def _fill_references(H_ref, out):
    """out = :func:`lane_references` of H_ref."""
    B = H_ref.shape[0]
    for c in range(out.shape[0]):
        for l in range(LANES):
            j = min(c * LANES + l, B - 1)
            e = 0
            for r in range(10):
                for k in range(r + 1):
                    out[c, e * LANES + l] = H_ref[j, r, k]
                    e += 1


@njit(cache=True, inline="always")
def _pseudo_of(m, h0, h1, h2, xx, xy, yy, xz, yz, zz):
    """The pseudo-inertia [[½ tr(Ī) I − Ī, h], [hᵀ, m]] of 10 parameters (Wensing, Kim & Slotine 2018), its lower
    triangle row by row: J00, J10, J11, J20, J21, J22, J30, J31, J32, J33."""
    half = 0.5 * (xx + yy + zz)
    return half - xx, -xy, half - yy, -xz, -yz, half - zz, h0, h1, h2, m


@njit(cache=True)
def _pseudo(pi, J):
    """J = the 4×4 pseudo-inertia of 10 parameters (:func:`_pseudo_of`)."""
    j00, j10, j11, j20, j21, j22, j30, j31, j32, j33 = _pseudo_of(
        pi[0], pi[1], pi[2], pi[3], pi[4], pi[5], pi[6], pi[7], pi[8], pi[9]
    )
    J[0, 0], J[1, 1], J[2, 2], J[3, 3] = j00, j11, j22, j33
    J[0, 1] = J[1, 0] = j10
    J[0, 2] = J[2, 0] = j20
    J[1, 2] = J[2, 1] = j21
    J[0, 3] = J[3, 0] = j30
    J[1, 3] = J[3, 1] = j31
    J[2, 3] = J[3, 2] = j32


@njit(cache=True, inline="always")
def _cholesky4(a00, a10, a11, a20, a21, a22, a30, a31, a32, a33):
    """(whether the symmetric 4×4 of lower triangle a is positive definite, its lower Cholesky factor row by row):
    :func:`_above` at floor 0 without its early return (a pivot that is not > 0 makes the verdict False, and the
    entries after it are not used)."""
    d0 = a00
    l00 = math.sqrt(d0)
    l10, l20, l30 = a10 / l00, a20 / l00, a30 / l00
    d1 = a11 - l10 * l10
    l11 = math.sqrt(d1)
    l21, l31 = (a21 - l20 * l10) / l11, (a31 - l30 * l10) / l11
    d2 = a22 - l20 * l20 - l21 * l21
    l22 = math.sqrt(d2)
    l32 = (a32 - l30 * l20 - l31 * l21) / l22
    d3 = a33 - l30 * l30 - l31 * l31 - l32 * l32
    ok = (d0 > 0.0) & (d1 > 0.0) & (d2 > 0.0) & (d3 > 0.0)
    return ok, l00, l10, l11, l20, l21, l22, l30, l31, l32, math.sqrt(d3)


@njit(cache=True, inline="always")
def _lanes_inverse(X):
    """K[0:10] = J⁻¹ = L⁻ᵀ L⁻¹ of each lane's J = J(π̂) = L Lᵀ (its upper triangle row by row; L⁻¹ column by column
    in place, as a loop over the columns computes it), K[10] = 1 where J ≻ 0, else 0."""
    for l in range(LANES):
        j00, j10, j11, j20, j21, j22, j30, j31, j32, j33 = _pseudo_of(
            X[(_LP + 0) * LANES + l],
            X[(_LP + 1) * LANES + l],
            X[(_LP + 2) * LANES + l],
            X[(_LP + 3) * LANES + l],
            X[(_LP + 4) * LANES + l],
            X[(_LP + 5) * LANES + l],
            X[(_LP + 6) * LANES + l],
            X[(_LP + 7) * LANES + l],
            X[(_LP + 8) * LANES + l],
            X[(_LP + 9) * LANES + l],
        )
        ok, l00, l10, l11, l20, l21, l22, l30, l31, l32, l33 = _cholesky4(
            j00, j10, j11, j20, j21, j22, j30, j31, j32, j33
        )
        i00 = 1.0 / l00
        i10 = (0.0 - l10 * i00) / l11
        i20 = (0.0 - l20 * i00 - l21 * i10) / l22
        i30 = (0.0 - l30 * i00 - l31 * i10 - l32 * i20) / l33
        i11 = 1.0 / l11
        i21 = (0.0 - l21 * i11) / l22
        i31 = (0.0 - l31 * i11 - l32 * i21) / l33
        i22 = 1.0 / l22
        i32 = (0.0 - l32 * i22) / l33
        i33 = 1.0 / l33
        X[(_LK + 0) * LANES + l] = 0.0 + i00 * i00 + i10 * i10 + i20 * i20 + i30 * i30
        X[(_LK + 1) * LANES + l] = 0.0 + i10 * i11 + i20 * i21 + i30 * i31
        X[(_LK + 2) * LANES + l] = 0.0 + i20 * i22 + i30 * i32
        X[(_LK + 3) * LANES + l] = 0.0 + i30 * i33
        X[(_LK + 4) * LANES + l] = 0.0 + i11 * i11 + i21 * i21 + i31 * i31
        X[(_LK + 5) * LANES + l] = 0.0 + i21 * i22 + i31 * i32
        X[(_LK + 6) * LANES + l] = 0.0 + i31 * i33
        X[(_LK + 7) * LANES + l] = 0.0 + i22 * i22 + i32 * i32
        X[(_LK + 8) * LANES + l] = 0.0 + i32 * i33
        X[(_LK + 9) * LANES + l] = 0.0 + i33 * i33
        X[(_LK + 10) * LANES + l] = 1.0 if ok else 0.0


@njit(cache=True)
def _rotate(a, p, q):
    """One Jacobi rotation of the symmetric 4×4 ``a`` zeroing a[p, q] (Numerical Recipes' jacobi, its stable
    form); only the upper triangle is read and written."""
    apq = a[p, q]
    theta = (a[q, q] - a[p, p]) / (2.0 * apq)
    t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0)) if abs(theta) < 1e150 else 0.5 / abs(theta)
    if theta < 0.0:
        t = -t
    c = 1.0 / math.sqrt(t * t + 1.0)
    s = t * c
    tau = s / (1.0 + c)
    a[p, p] -= t * apq
    a[q, q] += t * apq
    a[p, q] = 0.0
    for r in range(4):
        if r != p and r != q:
            arp = a[r, p] if r < p else a[p, r]
            arq = a[r, q] if r < q else a[q, r]
            x, y = arp - s * (arq + tau * arp), arq + s * (arp - tau * arq)
            if r < p:
                a[r, p] = x
            else:
                a[p, r] = x
            if r < q:
                a[r, q] = y
            else:
                a[q, r] = y


@njit(cache=True)
def _smallest_eigenvalue(a):
    """The smallest eigenvalue of the symmetric 4×4 ``a`` (destroyed), by cyclic Jacobi rotations until every
    off-diagonal entry is negligible beside both diagonal entries it couples (Numerical Recipes' threshold),
    which keeps each eigenvalue to rounding relative to the diagonal."""
    for _sweep in range(50):
        rotated = False
        for p in range(3):
            for q in range(p + 1, 4):
                g = 100.0 * abs(a[p, q])
                if g == 0.0:
                    continue
                if abs(a[p, p]) + g == abs(a[p, p]) and abs(a[q, q]) + g == abs(a[q, q]):
                    a[p, q] = 0.0
                    continue
                _rotate(a, p, q)
                rotated = True
        if not rotated:
            break
    return min(min(a[0, 0], a[1, 1]), min(a[2, 2], a[3, 3]))


@njit(cache=True)
def _above(J, floor, L):
    """Whether J − floor·I is positive definite (its Cholesky factorisation meets only positive pivots): J's
    smallest eigenvalue exceeds ``floor``. J is left as it was; L (the same shape) receives the factor."""
    n = J.shape[0]
    for j in range(n):
        d = J[j, j] - floor
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        L[j, j] = d
        for i in range(j + 1, n):
            x = J[i, j]
            for k in range(j):
                x -= L[i, k] * L[j, k]
            L[i, j] = x / d
    return True


@njit(cache=True, inline="always")
def _lanes_metric_0_to_3(X, kappa):
    """H_ref + κ ∇²(−log det J) per lane, rows 0-3 (m, h) of the metric: ∇²(−log det J)(π) = tr(K E_i K E_j), K =
    J⁻¹ (Lee, Kwon & Park 2018; E_i the pseudo-inertia of the i-th unit parameter vector): with E_i's entries
    (b, c, α) and E_j's (d, a, β), Σ α β K[a, b] K[c, d], written out entry by entry (the E_i are sparse: at most
    three entries each, of ±1 or ±½). Entry (i, j ≥ i) of the metric is stored at (j, i) of H's lower triangle;
    ``ref`` holds H_ref's (:func:`lane_references`)."""
    for l in range(LANES):
        k00, k01, k02, k03, k11, k12 = (
            X[(_LK + 0) * LANES + l],
            X[(_LK + 1) * LANES + l],
            X[(_LK + 2) * LANES + l],
            X[(_LK + 3) * LANES + l],
            X[(_LK + 4) * LANES + l],
            X[(_LK + 5) * LANES + l],
        )
        k13, k22, k23, k33 = (
            X[(_LK + 6) * LANES + l],
            X[(_LK + 7) * LANES + l],
            X[(_LK + 8) * LANES + l],
            X[(_LK + 9) * LANES + l],
        )
        X[(_LH + 0) * LANES + l] = X[(_LH + 0) * LANES + l] + kappa * (k33 * k33)
        X[(_LH + 1) * LANES + l] = X[(_LH + 1) * LANES + l] + kappa * (2.0 * k03 * k33)
        X[(_LH + 3) * LANES + l] = X[(_LH + 3) * LANES + l] + kappa * (2.0 * k13 * k33)
        X[(_LH + 6) * LANES + l] = X[(_LH + 6) * LANES + l] + kappa * (2.0 * k23 * k33)
        X[(_LH + 10) * LANES + l] = X[(_LH + 10) * LANES + l] + kappa * (
            -0.5 * k03 * k03 + 0.5 * k13 * k13 + 0.5 * k23 * k23
        )
        X[(_LH + 15) * LANES + l] = X[(_LH + 15) * LANES + l] + kappa * (-2.0 * k03 * k13)
        X[(_LH + 21) * LANES + l] = X[(_LH + 21) * LANES + l] + kappa * (
            0.5 * k03 * k03 - 0.5 * k13 * k13 + 0.5 * k23 * k23
        )
        X[(_LH + 28) * LANES + l] = X[(_LH + 28) * LANES + l] + kappa * (-2.0 * k03 * k23)
        X[(_LH + 36) * LANES + l] = X[(_LH + 36) * LANES + l] + kappa * (-2.0 * k13 * k23)
        X[(_LH + 45) * LANES + l] = X[(_LH + 45) * LANES + l] + kappa * (
            0.5 * k03 * k03 + 0.5 * k13 * k13 - 0.5 * k23 * k23
        )
        X[(_LH + 2) * LANES + l] = X[(_LH + 2) * LANES + l] + kappa * (2.0 * k00 * k33 + 2.0 * k03 * k03)
        X[(_LH + 4) * LANES + l] = X[(_LH + 4) * LANES + l] + kappa * (2.0 * k01 * k33 + 2.0 * k03 * k13)
        X[(_LH + 7) * LANES + l] = X[(_LH + 7) * LANES + l] + kappa * (2.0 * k02 * k33 + 2.0 * k03 * k23)
        X[(_LH + 11) * LANES + l] = X[(_LH + 11) * LANES + l] + kappa * (-k00 * k03 + k01 * k13 + k02 * k23)
        X[(_LH + 16) * LANES + l] = X[(_LH + 16) * LANES + l] + kappa * (-2.0 * k00 * k13 - 2.0 * k01 * k03)
        X[(_LH + 22) * LANES + l] = X[(_LH + 22) * LANES + l] + kappa * (k00 * k03 - k01 * k13 + k02 * k23)
        X[(_LH + 29) * LANES + l] = X[(_LH + 29) * LANES + l] + kappa * (-2.0 * k00 * k23 - 2.0 * k02 * k03)
        X[(_LH + 37) * LANES + l] = X[(_LH + 37) * LANES + l] + kappa * (-2.0 * k01 * k23 - 2.0 * k02 * k13)
        X[(_LH + 46) * LANES + l] = X[(_LH + 46) * LANES + l] + kappa * (k00 * k03 + k01 * k13 - k02 * k23)
        X[(_LH + 5) * LANES + l] = X[(_LH + 5) * LANES + l] + kappa * (2.0 * k11 * k33 + 2.0 * k13 * k13)
        X[(_LH + 8) * LANES + l] = X[(_LH + 8) * LANES + l] + kappa * (2.0 * k12 * k33 + 2.0 * k13 * k23)
        X[(_LH + 12) * LANES + l] = X[(_LH + 12) * LANES + l] + kappa * (-k01 * k03 + k11 * k13 + k12 * k23)
        X[(_LH + 17) * LANES + l] = X[(_LH + 17) * LANES + l] + kappa * (-2.0 * k01 * k13 - 2.0 * k03 * k11)
        X[(_LH + 23) * LANES + l] = X[(_LH + 23) * LANES + l] + kappa * (k01 * k03 - k11 * k13 + k12 * k23)
        X[(_LH + 30) * LANES + l] = X[(_LH + 30) * LANES + l] + kappa * (-2.0 * k01 * k23 - 2.0 * k03 * k12)
        X[(_LH + 38) * LANES + l] = X[(_LH + 38) * LANES + l] + kappa * (-2.0 * k11 * k23 - 2.0 * k12 * k13)
        X[(_LH + 47) * LANES + l] = X[(_LH + 47) * LANES + l] + kappa * (k01 * k03 + k11 * k13 - k12 * k23)
        X[(_LH + 9) * LANES + l] = X[(_LH + 9) * LANES + l] + kappa * (2.0 * k22 * k33 + 2.0 * k23 * k23)
        X[(_LH + 13) * LANES + l] = X[(_LH + 13) * LANES + l] + kappa * (-k02 * k03 + k12 * k13 + k22 * k23)
        X[(_LH + 18) * LANES + l] = X[(_LH + 18) * LANES + l] + kappa * (-2.0 * k02 * k13 - 2.0 * k03 * k12)
        X[(_LH + 24) * LANES + l] = X[(_LH + 24) * LANES + l] + kappa * (k02 * k03 - k12 * k13 + k22 * k23)
        X[(_LH + 31) * LANES + l] = X[(_LH + 31) * LANES + l] + kappa * (-2.0 * k02 * k23 - 2.0 * k03 * k22)
        X[(_LH + 39) * LANES + l] = X[(_LH + 39) * LANES + l] + kappa * (-2.0 * k12 * k23 - 2.0 * k13 * k22)
        X[(_LH + 48) * LANES + l] = X[(_LH + 48) * LANES + l] + kappa * (k02 * k03 + k12 * k13 - k22 * k23)


@njit(cache=True, inline="always")
def _lanes_metric_4_to_9(X, kappa):
    """Rows 4-9 (Ī) of :func:`_lanes_metric_0_to_3`."""
    for l in range(LANES):
        k00, k01, k02, k11, k12, k22 = (
            X[(_LK + 0) * LANES + l],
            X[(_LK + 1) * LANES + l],
            X[(_LK + 2) * LANES + l],
            X[(_LK + 4) * LANES + l],
            X[(_LK + 5) * LANES + l],
            X[(_LK + 7) * LANES + l],
        )
        X[(_LH + 14) * LANES + l] = X[(_LH + 14) * LANES + l] + kappa * (
            0.25 * k00 * k00 - 0.5 * k01 * k01 - 0.5 * k02 * k02 + 0.25 * k11 * k11 + 0.5 * k12 * k12 + 0.25 * k22 * k22
        )
        X[(_LH + 19) * LANES + l] = X[(_LH + 19) * LANES + l] + kappa * (k00 * k01 - k01 * k11 - k02 * k12)
        X[(_LH + 25) * LANES + l] = X[(_LH + 25) * LANES + l] + kappa * (
            -0.25 * k00 * k00 + 0.5 * k01 * k01 - 0.25 * k11 * k11 + 0.25 * k22 * k22
        )
        X[(_LH + 32) * LANES + l] = X[(_LH + 32) * LANES + l] + kappa * (k00 * k02 - k01 * k12 - k02 * k22)
        X[(_LH + 40) * LANES + l] = X[(_LH + 40) * LANES + l] + kappa * (k01 * k02 - k11 * k12 - k12 * k22)
        X[(_LH + 49) * LANES + l] = X[(_LH + 49) * LANES + l] + kappa * (
            -0.25 * k00 * k00 + 0.5 * k02 * k02 + 0.25 * k11 * k11 - 0.25 * k22 * k22
        )
        X[(_LH + 20) * LANES + l] = X[(_LH + 20) * LANES + l] + kappa * (2.0 * k00 * k11 + 2.0 * k01 * k01)
        X[(_LH + 26) * LANES + l] = X[(_LH + 26) * LANES + l] + kappa * (-k00 * k01 + k01 * k11 - k02 * k12)
        X[(_LH + 33) * LANES + l] = X[(_LH + 33) * LANES + l] + kappa * (2.0 * k00 * k12 + 2.0 * k01 * k02)
        X[(_LH + 41) * LANES + l] = X[(_LH + 41) * LANES + l] + kappa * (2.0 * k01 * k12 + 2.0 * k02 * k11)
        X[(_LH + 50) * LANES + l] = X[(_LH + 50) * LANES + l] + kappa * (-k00 * k01 - k01 * k11 + k02 * k12)
        X[(_LH + 27) * LANES + l] = X[(_LH + 27) * LANES + l] + kappa * (
            0.25 * k00 * k00 - 0.5 * k01 * k01 + 0.5 * k02 * k02 + 0.25 * k11 * k11 - 0.5 * k12 * k12 + 0.25 * k22 * k22
        )
        X[(_LH + 34) * LANES + l] = X[(_LH + 34) * LANES + l] + kappa * (-k00 * k02 + k01 * k12 - k02 * k22)
        X[(_LH + 42) * LANES + l] = X[(_LH + 42) * LANES + l] + kappa * (-k01 * k02 + k11 * k12 - k12 * k22)
        X[(_LH + 51) * LANES + l] = X[(_LH + 51) * LANES + l] + kappa * (
            0.25 * k00 * k00 - 0.25 * k11 * k11 + 0.5 * k12 * k12 - 0.25 * k22 * k22
        )
        X[(_LH + 35) * LANES + l] = X[(_LH + 35) * LANES + l] + kappa * (2.0 * k00 * k22 + 2.0 * k02 * k02)
        X[(_LH + 43) * LANES + l] = X[(_LH + 43) * LANES + l] + kappa * (2.0 * k01 * k22 + 2.0 * k02 * k12)
        X[(_LH + 52) * LANES + l] = X[(_LH + 52) * LANES + l] + kappa * (-k00 * k02 - k01 * k12 + k02 * k22)
        X[(_LH + 44) * LANES + l] = X[(_LH + 44) * LANES + l] + kappa * (2.0 * k11 * k22 + 2.0 * k12 * k12)
        X[(_LH + 53) * LANES + l] = X[(_LH + 53) * LANES + l] + kappa * (-k01 * k02 - k11 * k12 + k12 * k22)
        X[(_LH + 54) * LANES + l] = X[(_LH + 54) * LANES + l] + kappa * (
            0.25 * k00 * k00 + 0.5 * k01 * k01 - 0.5 * k02 * k02 + 0.25 * k11 * k11 - 0.5 * k12 * k12 + 0.25 * k22 * k22
        )


@njit(cache=True, inline="always")
def _lanes_factor_02(X):
    """Columns 0-2 of the L D Lᵀ factorisation of each lane's H (symmetric positive definite, its lower
    triangle): L (unit lower triangular) below the diagonal, D on it, 1/D in F; no square roots, one division per
    pivot, the size written out for the compiler, in the order of a loop over the columns."""
    for l in range(LANES):
        x = X[(_LH + 0) * LANES + l]
        X[(_LH + 0) * LANES + l], X[(_LF + 0) * LANES + l] = x, 1.0 / x
        X[(_LH + 1) * LANES + l] = X[(_LH + 1) * LANES + l] * X[(_LF + 0) * LANES + l]
        X[(_LH + 3) * LANES + l] = X[(_LH + 3) * LANES + l] * X[(_LF + 0) * LANES + l]
        X[(_LH + 6) * LANES + l] = X[(_LH + 6) * LANES + l] * X[(_LF + 0) * LANES + l]
        X[(_LH + 10) * LANES + l] = X[(_LH + 10) * LANES + l] * X[(_LF + 0) * LANES + l]
        X[(_LH + 15) * LANES + l] = X[(_LH + 15) * LANES + l] * X[(_LF + 0) * LANES + l]
        X[(_LH + 21) * LANES + l] = X[(_LH + 21) * LANES + l] * X[(_LF + 0) * LANES + l]
        X[(_LH + 28) * LANES + l] = X[(_LH + 28) * LANES + l] * X[(_LF + 0) * LANES + l]
        X[(_LH + 36) * LANES + l] = X[(_LH + 36) * LANES + l] * X[(_LF + 0) * LANES + l]
        X[(_LH + 45) * LANES + l] = X[(_LH + 45) * LANES + l] * X[(_LF + 0) * LANES + l]
        v0 = X[(_LH + 1) * LANES + l] * X[(_LH + 0) * LANES + l]
        x = X[(_LH + 2) * LANES + l] - X[(_LH + 1) * LANES + l] * v0
        X[(_LH + 2) * LANES + l], X[(_LF + 1) * LANES + l] = x, 1.0 / x
        X[(_LH + 4) * LANES + l] = (X[(_LH + 4) * LANES + l] - X[(_LH + 3) * LANES + l] * v0) * X[(_LF + 1) * LANES + l]
        X[(_LH + 7) * LANES + l] = (X[(_LH + 7) * LANES + l] - X[(_LH + 6) * LANES + l] * v0) * X[(_LF + 1) * LANES + l]
        X[(_LH + 11) * LANES + l] = (X[(_LH + 11) * LANES + l] - X[(_LH + 10) * LANES + l] * v0) * X[
            (_LF + 1) * LANES + l
        ]
        X[(_LH + 16) * LANES + l] = (X[(_LH + 16) * LANES + l] - X[(_LH + 15) * LANES + l] * v0) * X[
            (_LF + 1) * LANES + l
        ]
        X[(_LH + 22) * LANES + l] = (X[(_LH + 22) * LANES + l] - X[(_LH + 21) * LANES + l] * v0) * X[
            (_LF + 1) * LANES + l
        ]
        X[(_LH + 29) * LANES + l] = (X[(_LH + 29) * LANES + l] - X[(_LH + 28) * LANES + l] * v0) * X[
            (_LF + 1) * LANES + l
        ]
        X[(_LH + 37) * LANES + l] = (X[(_LH + 37) * LANES + l] - X[(_LH + 36) * LANES + l] * v0) * X[
            (_LF + 1) * LANES + l
        ]
        X[(_LH + 46) * LANES + l] = (X[(_LH + 46) * LANES + l] - X[(_LH + 45) * LANES + l] * v0) * X[
            (_LF + 1) * LANES + l
        ]
        v0 = X[(_LH + 3) * LANES + l] * X[(_LH + 0) * LANES + l]
        v1 = X[(_LH + 4) * LANES + l] * X[(_LH + 2) * LANES + l]
        x = X[(_LH + 5) * LANES + l] - X[(_LH + 3) * LANES + l] * v0 - X[(_LH + 4) * LANES + l] * v1
        X[(_LH + 5) * LANES + l], X[(_LF + 2) * LANES + l] = x, 1.0 / x
        X[(_LH + 8) * LANES + l] = (
            X[(_LH + 8) * LANES + l] - X[(_LH + 6) * LANES + l] * v0 - X[(_LH + 7) * LANES + l] * v1
        ) * X[(_LF + 2) * LANES + l]
        X[(_LH + 12) * LANES + l] = (
            X[(_LH + 12) * LANES + l] - X[(_LH + 10) * LANES + l] * v0 - X[(_LH + 11) * LANES + l] * v1
        ) * X[(_LF + 2) * LANES + l]
        X[(_LH + 17) * LANES + l] = (
            X[(_LH + 17) * LANES + l] - X[(_LH + 15) * LANES + l] * v0 - X[(_LH + 16) * LANES + l] * v1
        ) * X[(_LF + 2) * LANES + l]
        X[(_LH + 23) * LANES + l] = (
            X[(_LH + 23) * LANES + l] - X[(_LH + 21) * LANES + l] * v0 - X[(_LH + 22) * LANES + l] * v1
        ) * X[(_LF + 2) * LANES + l]
        X[(_LH + 30) * LANES + l] = (
            X[(_LH + 30) * LANES + l] - X[(_LH + 28) * LANES + l] * v0 - X[(_LH + 29) * LANES + l] * v1
        ) * X[(_LF + 2) * LANES + l]
        X[(_LH + 38) * LANES + l] = (
            X[(_LH + 38) * LANES + l] - X[(_LH + 36) * LANES + l] * v0 - X[(_LH + 37) * LANES + l] * v1
        ) * X[(_LF + 2) * LANES + l]
        X[(_LH + 47) * LANES + l] = (
            X[(_LH + 47) * LANES + l] - X[(_LH + 45) * LANES + l] * v0 - X[(_LH + 46) * LANES + l] * v1
        ) * X[(_LF + 2) * LANES + l]


@njit(cache=True, inline="always")
def _lanes_factor_3(X):
    """Column 3 of :func:`_lanes_factor_02`'s factorisation."""
    for l in range(LANES):
        v0 = X[(_LH + 6) * LANES + l] * X[(_LH + 0) * LANES + l]
        v1 = X[(_LH + 7) * LANES + l] * X[(_LH + 2) * LANES + l]
        v2 = X[(_LH + 8) * LANES + l] * X[(_LH + 5) * LANES + l]
        x = (
            X[(_LH + 9) * LANES + l]
            - X[(_LH + 6) * LANES + l] * v0
            - X[(_LH + 7) * LANES + l] * v1
            - X[(_LH + 8) * LANES + l] * v2
        )
        X[(_LH + 9) * LANES + l], X[(_LF + 3) * LANES + l] = x, 1.0 / x
        X[(_LH + 13) * LANES + l] = (
            X[(_LH + 13) * LANES + l]
            - X[(_LH + 10) * LANES + l] * v0
            - X[(_LH + 11) * LANES + l] * v1
            - X[(_LH + 12) * LANES + l] * v2
        ) * X[(_LF + 3) * LANES + l]
        X[(_LH + 18) * LANES + l] = (
            X[(_LH + 18) * LANES + l]
            - X[(_LH + 15) * LANES + l] * v0
            - X[(_LH + 16) * LANES + l] * v1
            - X[(_LH + 17) * LANES + l] * v2
        ) * X[(_LF + 3) * LANES + l]
        X[(_LH + 24) * LANES + l] = (
            X[(_LH + 24) * LANES + l]
            - X[(_LH + 21) * LANES + l] * v0
            - X[(_LH + 22) * LANES + l] * v1
            - X[(_LH + 23) * LANES + l] * v2
        ) * X[(_LF + 3) * LANES + l]
        X[(_LH + 31) * LANES + l] = (
            X[(_LH + 31) * LANES + l]
            - X[(_LH + 28) * LANES + l] * v0
            - X[(_LH + 29) * LANES + l] * v1
            - X[(_LH + 30) * LANES + l] * v2
        ) * X[(_LF + 3) * LANES + l]
        X[(_LH + 39) * LANES + l] = (
            X[(_LH + 39) * LANES + l]
            - X[(_LH + 36) * LANES + l] * v0
            - X[(_LH + 37) * LANES + l] * v1
            - X[(_LH + 38) * LANES + l] * v2
        ) * X[(_LF + 3) * LANES + l]
        X[(_LH + 48) * LANES + l] = (
            X[(_LH + 48) * LANES + l]
            - X[(_LH + 45) * LANES + l] * v0
            - X[(_LH + 46) * LANES + l] * v1
            - X[(_LH + 47) * LANES + l] * v2
        ) * X[(_LF + 3) * LANES + l]


@njit(cache=True, inline="always")
def _lanes_factor_4(X):
    """Column 4 of :func:`_lanes_factor_02`'s factorisation."""
    for l in range(LANES):
        v0 = X[(_LH + 10) * LANES + l] * X[(_LH + 0) * LANES + l]
        v1 = X[(_LH + 11) * LANES + l] * X[(_LH + 2) * LANES + l]
        v2 = X[(_LH + 12) * LANES + l] * X[(_LH + 5) * LANES + l]
        v3 = X[(_LH + 13) * LANES + l] * X[(_LH + 9) * LANES + l]
        x = (
            X[(_LH + 14) * LANES + l]
            - X[(_LH + 10) * LANES + l] * v0
            - X[(_LH + 11) * LANES + l] * v1
            - X[(_LH + 12) * LANES + l] * v2
            - X[(_LH + 13) * LANES + l] * v3
        )
        X[(_LH + 14) * LANES + l], X[(_LF + 4) * LANES + l] = x, 1.0 / x
        X[(_LH + 19) * LANES + l] = (
            X[(_LH + 19) * LANES + l]
            - X[(_LH + 15) * LANES + l] * v0
            - X[(_LH + 16) * LANES + l] * v1
            - X[(_LH + 17) * LANES + l] * v2
            - X[(_LH + 18) * LANES + l] * v3
        ) * X[(_LF + 4) * LANES + l]
        X[(_LH + 25) * LANES + l] = (
            X[(_LH + 25) * LANES + l]
            - X[(_LH + 21) * LANES + l] * v0
            - X[(_LH + 22) * LANES + l] * v1
            - X[(_LH + 23) * LANES + l] * v2
            - X[(_LH + 24) * LANES + l] * v3
        ) * X[(_LF + 4) * LANES + l]
        X[(_LH + 32) * LANES + l] = (
            X[(_LH + 32) * LANES + l]
            - X[(_LH + 28) * LANES + l] * v0
            - X[(_LH + 29) * LANES + l] * v1
            - X[(_LH + 30) * LANES + l] * v2
            - X[(_LH + 31) * LANES + l] * v3
        ) * X[(_LF + 4) * LANES + l]
        X[(_LH + 40) * LANES + l] = (
            X[(_LH + 40) * LANES + l]
            - X[(_LH + 36) * LANES + l] * v0
            - X[(_LH + 37) * LANES + l] * v1
            - X[(_LH + 38) * LANES + l] * v2
            - X[(_LH + 39) * LANES + l] * v3
        ) * X[(_LF + 4) * LANES + l]
        X[(_LH + 49) * LANES + l] = (
            X[(_LH + 49) * LANES + l]
            - X[(_LH + 45) * LANES + l] * v0
            - X[(_LH + 46) * LANES + l] * v1
            - X[(_LH + 47) * LANES + l] * v2
            - X[(_LH + 48) * LANES + l] * v3
        ) * X[(_LF + 4) * LANES + l]


@njit(cache=True, inline="always")
def _lanes_factor_5(X):
    """Column 5 of :func:`_lanes_factor_02`'s factorisation."""
    for l in range(LANES):
        v0 = X[(_LH + 15) * LANES + l] * X[(_LH + 0) * LANES + l]
        v1 = X[(_LH + 16) * LANES + l] * X[(_LH + 2) * LANES + l]
        v2 = X[(_LH + 17) * LANES + l] * X[(_LH + 5) * LANES + l]
        v3 = X[(_LH + 18) * LANES + l] * X[(_LH + 9) * LANES + l]
        v4 = X[(_LH + 19) * LANES + l] * X[(_LH + 14) * LANES + l]
        x = (
            X[(_LH + 20) * LANES + l]
            - X[(_LH + 15) * LANES + l] * v0
            - X[(_LH + 16) * LANES + l] * v1
            - X[(_LH + 17) * LANES + l] * v2
            - X[(_LH + 18) * LANES + l] * v3
            - X[(_LH + 19) * LANES + l] * v4
        )
        X[(_LH + 20) * LANES + l], X[(_LF + 5) * LANES + l] = x, 1.0 / x
        X[(_LH + 26) * LANES + l] = (
            X[(_LH + 26) * LANES + l]
            - X[(_LH + 21) * LANES + l] * v0
            - X[(_LH + 22) * LANES + l] * v1
            - X[(_LH + 23) * LANES + l] * v2
            - X[(_LH + 24) * LANES + l] * v3
            - X[(_LH + 25) * LANES + l] * v4
        ) * X[(_LF + 5) * LANES + l]
        X[(_LH + 33) * LANES + l] = (
            X[(_LH + 33) * LANES + l]
            - X[(_LH + 28) * LANES + l] * v0
            - X[(_LH + 29) * LANES + l] * v1
            - X[(_LH + 30) * LANES + l] * v2
            - X[(_LH + 31) * LANES + l] * v3
            - X[(_LH + 32) * LANES + l] * v4
        ) * X[(_LF + 5) * LANES + l]
        X[(_LH + 41) * LANES + l] = (
            X[(_LH + 41) * LANES + l]
            - X[(_LH + 36) * LANES + l] * v0
            - X[(_LH + 37) * LANES + l] * v1
            - X[(_LH + 38) * LANES + l] * v2
            - X[(_LH + 39) * LANES + l] * v3
            - X[(_LH + 40) * LANES + l] * v4
        ) * X[(_LF + 5) * LANES + l]
        X[(_LH + 50) * LANES + l] = (
            X[(_LH + 50) * LANES + l]
            - X[(_LH + 45) * LANES + l] * v0
            - X[(_LH + 46) * LANES + l] * v1
            - X[(_LH + 47) * LANES + l] * v2
            - X[(_LH + 48) * LANES + l] * v3
            - X[(_LH + 49) * LANES + l] * v4
        ) * X[(_LF + 5) * LANES + l]


@njit(cache=True, inline="always")
def _lanes_factor_6(X):
    """Column 6 of :func:`_lanes_factor_02`'s factorisation."""
    for l in range(LANES):
        v0 = X[(_LH + 21) * LANES + l] * X[(_LH + 0) * LANES + l]
        v1 = X[(_LH + 22) * LANES + l] * X[(_LH + 2) * LANES + l]
        v2 = X[(_LH + 23) * LANES + l] * X[(_LH + 5) * LANES + l]
        v3 = X[(_LH + 24) * LANES + l] * X[(_LH + 9) * LANES + l]
        v4 = X[(_LH + 25) * LANES + l] * X[(_LH + 14) * LANES + l]
        v5 = X[(_LH + 26) * LANES + l] * X[(_LH + 20) * LANES + l]
        x = (
            X[(_LH + 27) * LANES + l]
            - X[(_LH + 21) * LANES + l] * v0
            - X[(_LH + 22) * LANES + l] * v1
            - X[(_LH + 23) * LANES + l] * v2
            - X[(_LH + 24) * LANES + l] * v3
            - X[(_LH + 25) * LANES + l] * v4
            - X[(_LH + 26) * LANES + l] * v5
        )
        X[(_LH + 27) * LANES + l], X[(_LF + 6) * LANES + l] = x, 1.0 / x
        X[(_LH + 34) * LANES + l] = (
            X[(_LH + 34) * LANES + l]
            - X[(_LH + 28) * LANES + l] * v0
            - X[(_LH + 29) * LANES + l] * v1
            - X[(_LH + 30) * LANES + l] * v2
            - X[(_LH + 31) * LANES + l] * v3
            - X[(_LH + 32) * LANES + l] * v4
            - X[(_LH + 33) * LANES + l] * v5
        ) * X[(_LF + 6) * LANES + l]
        X[(_LH + 42) * LANES + l] = (
            X[(_LH + 42) * LANES + l]
            - X[(_LH + 36) * LANES + l] * v0
            - X[(_LH + 37) * LANES + l] * v1
            - X[(_LH + 38) * LANES + l] * v2
            - X[(_LH + 39) * LANES + l] * v3
            - X[(_LH + 40) * LANES + l] * v4
            - X[(_LH + 41) * LANES + l] * v5
        ) * X[(_LF + 6) * LANES + l]
        X[(_LH + 51) * LANES + l] = (
            X[(_LH + 51) * LANES + l]
            - X[(_LH + 45) * LANES + l] * v0
            - X[(_LH + 46) * LANES + l] * v1
            - X[(_LH + 47) * LANES + l] * v2
            - X[(_LH + 48) * LANES + l] * v3
            - X[(_LH + 49) * LANES + l] * v4
            - X[(_LH + 50) * LANES + l] * v5
        ) * X[(_LF + 6) * LANES + l]


@njit(cache=True, inline="always")
def _lanes_factor_78(X):
    """Columns 7-8 of :func:`_lanes_factor_02`'s factorisation."""
    for l in range(LANES):
        v0 = X[(_LH + 28) * LANES + l] * X[(_LH + 0) * LANES + l]
        v1 = X[(_LH + 29) * LANES + l] * X[(_LH + 2) * LANES + l]
        v2 = X[(_LH + 30) * LANES + l] * X[(_LH + 5) * LANES + l]
        v3 = X[(_LH + 31) * LANES + l] * X[(_LH + 9) * LANES + l]
        v4 = X[(_LH + 32) * LANES + l] * X[(_LH + 14) * LANES + l]
        v5 = X[(_LH + 33) * LANES + l] * X[(_LH + 20) * LANES + l]
        v6 = X[(_LH + 34) * LANES + l] * X[(_LH + 27) * LANES + l]
        x = (
            X[(_LH + 35) * LANES + l]
            - X[(_LH + 28) * LANES + l] * v0
            - X[(_LH + 29) * LANES + l] * v1
            - X[(_LH + 30) * LANES + l] * v2
            - X[(_LH + 31) * LANES + l] * v3
            - X[(_LH + 32) * LANES + l] * v4
            - X[(_LH + 33) * LANES + l] * v5
            - X[(_LH + 34) * LANES + l] * v6
        )
        X[(_LH + 35) * LANES + l], X[(_LF + 7) * LANES + l] = x, 1.0 / x
        X[(_LH + 43) * LANES + l] = (
            X[(_LH + 43) * LANES + l]
            - X[(_LH + 36) * LANES + l] * v0
            - X[(_LH + 37) * LANES + l] * v1
            - X[(_LH + 38) * LANES + l] * v2
            - X[(_LH + 39) * LANES + l] * v3
            - X[(_LH + 40) * LANES + l] * v4
            - X[(_LH + 41) * LANES + l] * v5
            - X[(_LH + 42) * LANES + l] * v6
        ) * X[(_LF + 7) * LANES + l]
        X[(_LH + 52) * LANES + l] = (
            X[(_LH + 52) * LANES + l]
            - X[(_LH + 45) * LANES + l] * v0
            - X[(_LH + 46) * LANES + l] * v1
            - X[(_LH + 47) * LANES + l] * v2
            - X[(_LH + 48) * LANES + l] * v3
            - X[(_LH + 49) * LANES + l] * v4
            - X[(_LH + 50) * LANES + l] * v5
            - X[(_LH + 51) * LANES + l] * v6
        ) * X[(_LF + 7) * LANES + l]
        v0 = X[(_LH + 36) * LANES + l] * X[(_LH + 0) * LANES + l]
        v1 = X[(_LH + 37) * LANES + l] * X[(_LH + 2) * LANES + l]
        v2 = X[(_LH + 38) * LANES + l] * X[(_LH + 5) * LANES + l]
        v3 = X[(_LH + 39) * LANES + l] * X[(_LH + 9) * LANES + l]
        v4 = X[(_LH + 40) * LANES + l] * X[(_LH + 14) * LANES + l]
        v5 = X[(_LH + 41) * LANES + l] * X[(_LH + 20) * LANES + l]
        v6 = X[(_LH + 42) * LANES + l] * X[(_LH + 27) * LANES + l]
        v7 = X[(_LH + 43) * LANES + l] * X[(_LH + 35) * LANES + l]
        x = (
            X[(_LH + 44) * LANES + l]
            - X[(_LH + 36) * LANES + l] * v0
            - X[(_LH + 37) * LANES + l] * v1
            - X[(_LH + 38) * LANES + l] * v2
            - X[(_LH + 39) * LANES + l] * v3
            - X[(_LH + 40) * LANES + l] * v4
            - X[(_LH + 41) * LANES + l] * v5
            - X[(_LH + 42) * LANES + l] * v6
            - X[(_LH + 43) * LANES + l] * v7
        )
        X[(_LH + 44) * LANES + l], X[(_LF + 8) * LANES + l] = x, 1.0 / x
        X[(_LH + 53) * LANES + l] = (
            X[(_LH + 53) * LANES + l]
            - X[(_LH + 45) * LANES + l] * v0
            - X[(_LH + 46) * LANES + l] * v1
            - X[(_LH + 47) * LANES + l] * v2
            - X[(_LH + 48) * LANES + l] * v3
            - X[(_LH + 49) * LANES + l] * v4
            - X[(_LH + 50) * LANES + l] * v5
            - X[(_LH + 51) * LANES + l] * v6
            - X[(_LH + 52) * LANES + l] * v7
        ) * X[(_LF + 8) * LANES + l]


@njit(cache=True, inline="always")
def _lanes_factor_9(X):
    """Column 9 of :func:`_lanes_factor_02`'s factorisation."""
    for l in range(LANES):
        v0 = X[(_LH + 45) * LANES + l] * X[(_LH + 0) * LANES + l]
        v1 = X[(_LH + 46) * LANES + l] * X[(_LH + 2) * LANES + l]
        v2 = X[(_LH + 47) * LANES + l] * X[(_LH + 5) * LANES + l]
        v3 = X[(_LH + 48) * LANES + l] * X[(_LH + 9) * LANES + l]
        v4 = X[(_LH + 49) * LANES + l] * X[(_LH + 14) * LANES + l]
        v5 = X[(_LH + 50) * LANES + l] * X[(_LH + 20) * LANES + l]
        v6 = X[(_LH + 51) * LANES + l] * X[(_LH + 27) * LANES + l]
        v7 = X[(_LH + 52) * LANES + l] * X[(_LH + 35) * LANES + l]
        v8 = X[(_LH + 53) * LANES + l] * X[(_LH + 44) * LANES + l]
        x = (
            X[(_LH + 54) * LANES + l]
            - X[(_LH + 45) * LANES + l] * v0
            - X[(_LH + 46) * LANES + l] * v1
            - X[(_LH + 47) * LANES + l] * v2
            - X[(_LH + 48) * LANES + l] * v3
            - X[(_LH + 49) * LANES + l] * v4
            - X[(_LH + 50) * LANES + l] * v5
            - X[(_LH + 51) * LANES + l] * v6
            - X[(_LH + 52) * LANES + l] * v7
            - X[(_LH + 53) * LANES + l] * v8
        )
        X[(_LH + 54) * LANES + l], X[(_LF + 9) * LANES + l] = x, 1.0 / x


@njit(cache=True, inline="always")
def _lanes_forward(X):
    """D ← D⁻¹ L⁻¹ D per lane, L and D the factors of :func:`_lanes_factor_02`: the forward solve and the pivots,
    in the order of a loop over the rows."""
    for l in range(LANES):
        b0 = X[(_LD + 0) * LANES + l]
        b1 = X[(_LD + 1) * LANES + l] - X[(_LH + 1) * LANES + l] * b0
        b2 = X[(_LD + 2) * LANES + l] - X[(_LH + 3) * LANES + l] * b0 - X[(_LH + 4) * LANES + l] * b1
        b3 = (
            X[(_LD + 3) * LANES + l]
            - X[(_LH + 6) * LANES + l] * b0
            - X[(_LH + 7) * LANES + l] * b1
            - X[(_LH + 8) * LANES + l] * b2
        )
        b4 = (
            X[(_LD + 4) * LANES + l]
            - X[(_LH + 10) * LANES + l] * b0
            - X[(_LH + 11) * LANES + l] * b1
            - X[(_LH + 12) * LANES + l] * b2
            - X[(_LH + 13) * LANES + l] * b3
        )
        b5 = (
            X[(_LD + 5) * LANES + l]
            - X[(_LH + 15) * LANES + l] * b0
            - X[(_LH + 16) * LANES + l] * b1
            - X[(_LH + 17) * LANES + l] * b2
            - X[(_LH + 18) * LANES + l] * b3
            - X[(_LH + 19) * LANES + l] * b4
        )
        b6 = (
            X[(_LD + 6) * LANES + l]
            - X[(_LH + 21) * LANES + l] * b0
            - X[(_LH + 22) * LANES + l] * b1
            - X[(_LH + 23) * LANES + l] * b2
            - X[(_LH + 24) * LANES + l] * b3
            - X[(_LH + 25) * LANES + l] * b4
            - X[(_LH + 26) * LANES + l] * b5
        )
        b7 = (
            X[(_LD + 7) * LANES + l]
            - X[(_LH + 28) * LANES + l] * b0
            - X[(_LH + 29) * LANES + l] * b1
            - X[(_LH + 30) * LANES + l] * b2
            - X[(_LH + 31) * LANES + l] * b3
            - X[(_LH + 32) * LANES + l] * b4
            - X[(_LH + 33) * LANES + l] * b5
            - X[(_LH + 34) * LANES + l] * b6
        )
        b8 = (
            X[(_LD + 8) * LANES + l]
            - X[(_LH + 36) * LANES + l] * b0
            - X[(_LH + 37) * LANES + l] * b1
            - X[(_LH + 38) * LANES + l] * b2
            - X[(_LH + 39) * LANES + l] * b3
            - X[(_LH + 40) * LANES + l] * b4
            - X[(_LH + 41) * LANES + l] * b5
            - X[(_LH + 42) * LANES + l] * b6
            - X[(_LH + 43) * LANES + l] * b7
        )
        b9 = (
            X[(_LD + 9) * LANES + l]
            - X[(_LH + 45) * LANES + l] * b0
            - X[(_LH + 46) * LANES + l] * b1
            - X[(_LH + 47) * LANES + l] * b2
            - X[(_LH + 48) * LANES + l] * b3
            - X[(_LH + 49) * LANES + l] * b4
            - X[(_LH + 50) * LANES + l] * b5
            - X[(_LH + 51) * LANES + l] * b6
            - X[(_LH + 52) * LANES + l] * b7
            - X[(_LH + 53) * LANES + l] * b8
        )
        X[(_LD + 0) * LANES + l] = b0 * X[(_LF + 0) * LANES + l]
        X[(_LD + 1) * LANES + l] = b1 * X[(_LF + 1) * LANES + l]
        X[(_LD + 2) * LANES + l] = b2 * X[(_LF + 2) * LANES + l]
        X[(_LD + 3) * LANES + l] = b3 * X[(_LF + 3) * LANES + l]
        X[(_LD + 4) * LANES + l] = b4 * X[(_LF + 4) * LANES + l]
        X[(_LD + 5) * LANES + l] = b5 * X[(_LF + 5) * LANES + l]
        X[(_LD + 6) * LANES + l] = b6 * X[(_LF + 6) * LANES + l]
        X[(_LD + 7) * LANES + l] = b7 * X[(_LF + 7) * LANES + l]
        X[(_LD + 8) * LANES + l] = b8 * X[(_LF + 8) * LANES + l]
        X[(_LD + 9) * LANES + l] = b9 * X[(_LF + 9) * LANES + l]


@njit(cache=True, inline="always")
def _lanes_backward(X):
    """D ← L⁻ᵀ D per lane (:func:`_lanes_forward`), in the order of a loop over the rows from the last."""
    for l in range(LANES):
        b9 = X[(_LD + 9) * LANES + l]
        X[(_LD + 9) * LANES + l] = b9
        b8 = X[(_LD + 8) * LANES + l] - X[(_LH + 53) * LANES + l] * b9
        X[(_LD + 8) * LANES + l] = b8
        b7 = X[(_LD + 7) * LANES + l] - X[(_LH + 43) * LANES + l] * b8 - X[(_LH + 52) * LANES + l] * b9
        X[(_LD + 7) * LANES + l] = b7
        b6 = (
            X[(_LD + 6) * LANES + l]
            - X[(_LH + 34) * LANES + l] * b7
            - X[(_LH + 42) * LANES + l] * b8
            - X[(_LH + 51) * LANES + l] * b9
        )
        X[(_LD + 6) * LANES + l] = b6
        b5 = (
            X[(_LD + 5) * LANES + l]
            - X[(_LH + 26) * LANES + l] * b6
            - X[(_LH + 33) * LANES + l] * b7
            - X[(_LH + 41) * LANES + l] * b8
            - X[(_LH + 50) * LANES + l] * b9
        )
        X[(_LD + 5) * LANES + l] = b5
        b4 = (
            X[(_LD + 4) * LANES + l]
            - X[(_LH + 19) * LANES + l] * b5
            - X[(_LH + 25) * LANES + l] * b6
            - X[(_LH + 32) * LANES + l] * b7
            - X[(_LH + 40) * LANES + l] * b8
            - X[(_LH + 49) * LANES + l] * b9
        )
        X[(_LD + 4) * LANES + l] = b4
        b3 = (
            X[(_LD + 3) * LANES + l]
            - X[(_LH + 13) * LANES + l] * b4
            - X[(_LH + 18) * LANES + l] * b5
            - X[(_LH + 24) * LANES + l] * b6
            - X[(_LH + 31) * LANES + l] * b7
            - X[(_LH + 39) * LANES + l] * b8
            - X[(_LH + 48) * LANES + l] * b9
        )
        X[(_LD + 3) * LANES + l] = b3
        b2 = (
            X[(_LD + 2) * LANES + l]
            - X[(_LH + 8) * LANES + l] * b3
            - X[(_LH + 12) * LANES + l] * b4
            - X[(_LH + 17) * LANES + l] * b5
            - X[(_LH + 23) * LANES + l] * b6
            - X[(_LH + 30) * LANES + l] * b7
            - X[(_LH + 38) * LANES + l] * b8
            - X[(_LH + 47) * LANES + l] * b9
        )
        X[(_LD + 2) * LANES + l] = b2
        b1 = (
            X[(_LD + 1) * LANES + l]
            - X[(_LH + 4) * LANES + l] * b2
            - X[(_LH + 7) * LANES + l] * b3
            - X[(_LH + 11) * LANES + l] * b4
            - X[(_LH + 16) * LANES + l] * b5
            - X[(_LH + 22) * LANES + l] * b6
            - X[(_LH + 29) * LANES + l] * b7
            - X[(_LH + 37) * LANES + l] * b8
            - X[(_LH + 46) * LANES + l] * b9
        )
        X[(_LD + 1) * LANES + l] = b1
        b0 = (
            X[(_LD + 0) * LANES + l]
            - X[(_LH + 1) * LANES + l] * b1
            - X[(_LH + 3) * LANES + l] * b2
            - X[(_LH + 6) * LANES + l] * b3
            - X[(_LH + 10) * LANES + l] * b4
            - X[(_LH + 15) * LANES + l] * b5
            - X[(_LH + 21) * LANES + l] * b6
            - X[(_LH + 28) * LANES + l] * b7
            - X[(_LH + 36) * LANES + l] * b8
            - X[(_LH + 45) * LANES + l] * b9
        )
        X[(_LD + 0) * LANES + l] = b0


@njit(cache=True, inline="always")
def _scaled(X, r, l, rate):
    """Δ_r ← rate Δ_r and T_r = π̂_r + Δ_r of lane l; returns T_r − MIN_SHARE π̂_r."""
    d = X[(_LD + r) * LANES + l] * rate
    t = X[(_LP + r) * LANES + l] + d
    X[(_LD + r) * LANES + l], X[(_LT + r) * LANES + l] = d, t
    return t - MIN_SHARE * X[(_LP + r) * LANES + l]


@njit(cache=True, inline="always")
def _lanes_trial(X, rate):
    """Δ ← rate Δ, T = π̂ + Δ, and K[11] = 1 where J(π̂ + Δ) − MIN_SHARE J(π̂) = J(π̂ + Δ − MIN_SHARE π̂) ≻ 0 (J
    being linear in π: :func:`_bodies_step`'s sufficient test), else 0."""
    for l in range(LANES):
        u0, u1, u2 = _scaled(X, 0, l, rate), _scaled(X, 1, l, rate), _scaled(X, 2, l, rate)
        u3, u4, u5 = _scaled(X, 3, l, rate), _scaled(X, 4, l, rate), _scaled(X, 5, l, rate)
        u6, u7, u8 = _scaled(X, 6, l, rate), _scaled(X, 7, l, rate), _scaled(X, 8, l, rate)
        u9 = _scaled(X, 9, l, rate)
        j00, j10, j11, j20, j21, j22, j30, j31, j32, j33 = _pseudo_of(u0, u1, u2, u3, u4, u5, u6, u7, u8, u9)
        ok = _cholesky4(j00, j10, j11, j20, j21, j22, j30, j31, j32, j33)[0]
        X[(_LK + 11) * LANES + l] = 1.0 if ok else 0.0


@njit(cache=True)
def _halving(pi, sc):
    """The step sc.d of a body that fails the sufficient test, halved until λ_min(J(π̂ + Δ)) ≥ MIN_SHARE λ_min(J(π̂))
    (at most 60 times; then no step: the estimate stays where it is, still consistent); ``pi`` in place."""
    J, A, d, trial = sc.J, sc.A, sc.d, sc.trial
    _pseudo(pi, J)
    floor = MIN_SHARE * _smallest_eigenvalue(J)
    for _ in range(60):
        for i in range(10):
            trial[i] = pi[i] + d[i]
        _pseudo(trial, J)
        if _above(J, floor, A):
            for i in range(10):
                pi[i] = trial[i]
            return
        for i in range(10):
            d[i] *= 0.5


@njit(cache=True, error_model="numpy")
def _bodies_step(pi, direction, bodies, ref, rate, kappa, lanes, sc, failed):
    """One natural-gradient step of each adapted body's 10 parameters in ``pi`` (in place, body b's at 10 b) on
    ψ = ½ (π − π_ref)ᵀ H_ref (π − π_ref) − κ log det J(π): Δ = rate · (H_ref + κ ∇²(−log det J(π̂)))⁻¹ w (w the
    body's entries of ``direction``), halved until the new pseudo-inertia's smallest eigenvalue is at least
    MIN_SHARE of the current one (a fraction-to-the-boundary rule; :mod:`soarobot.control.adaptive`). ``ref``:
    the bodies' H_ref (:func:`lane_references`); ``lanes``, ``sc``: scratch (:func:`lanes_scratch`, :class:`Barrier`).
    False, with ``failed[0]`` the body + 1, if a body's current J is not positive definite: the bodies before it
    have taken their step, the others not.

    The whole step is taken without J's eigenvalues when J(π̂ + Δ) − MIN_SHARE J is positive definite (one
    Cholesky factorisation): then λ_min(J(π̂ + Δ)) ≥ MIN_SHARE λ_min(J), since J − λ_min(J) I ⪰ 0; only a
    step that fails this test has J's smallest eigenvalue computed (:func:`_smallest_eigenvalue`) and the rule
    applied as it is written (:func:`_halving`). ∇²(−log det J) = tr(J⁻¹ E_i J⁻¹ E_j) (Lee, Kwon & Park 2018)."""
    X = lanes
    B = bodies.shape[0]
    for c in range(ref.shape[0]):
        count = min(LANES, B - c * LANES)
        for l in range(LANES):
            b = bodies[c * LANES + min(l, count - 1)]
            for r in range(10):
                X[(_LP + r) * LANES + l], X[(_LD + r) * LANES + l] = pi[10 * b + r], direction[10 * b + r]
        for i in range(55 * LANES):  # H = H_ref, then + κ ∇²(−log det J) in place
            X[_LH * LANES + i] = ref[c, i]
        _lanes_inverse(X)
        _lanes_metric_0_to_3(X, kappa)
        _lanes_metric_4_to_9(X, kappa)
        _lanes_factor_02(X)
        _lanes_factor_3(X)
        _lanes_factor_4(X)
        _lanes_factor_5(X)
        _lanes_factor_6(X)
        _lanes_factor_78(X)
        _lanes_factor_9(X)
        _lanes_forward(X)
        _lanes_backward(X)
        _lanes_trial(X, rate)
        for l in range(count):
            b = bodies[c * LANES + l]
            if X[(_LK + 10) * LANES + l] == 0.0:
                failed[0] = b + 1
                return False
            if X[(_LK + 11) * LANES + l] != 0.0:
                for r in range(10):
                    pi[10 * b + r] = X[(_LT + r) * LANES + l]
            else:
                for r in range(10):
                    sc.d[r] = X[(_LD + r) * LANES + l]
                _halving(pi[10 * b : 10 * b + 10], sc)
    return True


@njit(cache=True)
def barrier_step(pi, w, rate, H_ref, kappa, E):
    """:func:`_bodies_step` of one body with its own scratch: one natural-gradient step of a body's 10 parameters
    ``pi`` in place (``w`` its 10 entries of the update's direction, ``rate`` = dt γ); False if J(π̂) is not
    positive definite. ``E`` (the pseudo-inertias of the unit parameter vectors, ``_E``) is the one the kernel
    holds."""
    ref = lane_references(H_ref.reshape((1, 10, 10)))
    failed = np.zeros(1, dtype=np.int64)
    bodies = np.zeros(1, dtype=np.int64)
    return _bodies_step(pi, w, bodies, ref, rate, kappa, lanes_scratch(), barrier_scratch(), failed)


# ---------------------------------------------------------------------------------------------------------
# the state and the step
# ---------------------------------------------------------------------------------------------------------
class State(NamedTuple):
    """The full-vector laws' arrays and settings, the controller's own (not copies)."""

    table: np.ndarray  # the regressor's joint table of the model believed in (regressors._joint_table)
    model: np.ndarray  # its compiled model (kinematics.compiled_model): the poses of Craig's 𝓜̂
    g: np.ndarray  # gravity (3,)
    craig: bool  # Craig's law (else Slotine–Li)
    lam: np.ndarray  # Slotine–Li's Λ, 1/s
    KD: np.ndarray  # Slotine–Li's K_D, N·m·s/rad (set at reset)
    Kp: np.ndarray  # Craig's K_p, 1/s² (Slotine–Li: unused)
    Kv: np.ndarray  # Craig's K_v, 1/s
    P2: float  # Craig's Bᵀ P = [P₂ I, P₃ I] (eq. 5.29)
    P3: float
    armature: np.ndarray  # the model's armature per joint
    eps: float  # the Coulomb sign's tanh width, rad/s
    adapt: bool  # γ ≠ 0
    freeze: bool  # policy "freeze": no update after a clipped period
    rate: float  # dt γ, the bodies' step length
    friction_rates: np.ndarray  # (2n,) dt γ γ_f/γ f₀² per friction coefficient
    friction: bool  # the friction group is adapted
    bodies: np.ndarray  # (B,) int64: the adapted bodies (0 … n−1 the links, n the payload)
    H_ref: np.ndarray  # (B, 10, 10): their reference metrics
    pi_hat: np.ndarray  # (P,) the estimates, updated in place (parameter_layout with payload and friction)
    m_hat: np.ndarray  # (n,) out: the link masses of pi_hat, which the record holds
    history: np.ndarray  # (room, P): pi_hat after every period, rows 0 … count − 1
    count: np.ndarray  # (1,) int64: the rows of history written
    failed: np.ndarray  # (1,) int64 out: after a refused period, the body (from 1) whose estimate lost J ≻ 0, or 0
    limits: np.ndarray  # effort limits the demand is saturated at
    demand: np.ndarray  # out: the unsaturated torque
    tau: np.ndarray  # out: the saturated torque
    saturated: np.ndarray  # out: per-joint saturation flags


class Work(NamedTuple):
    """The work arrays of :func:`step`: one buffer, which :func:`views` cuts into :class:`Views` at the start of
    each period. The loop passes its work through two calls every period, and each array of a tuple passed costs
    a reference count taken and dropped at each (measured: 28 ns a period per array; 20 arrays more, 0.56 µs)."""

    buffer: np.ndarray  # (size,): the arrays of Views, one after the other (_layout)


class Mass(NamedTuple):
    """Craig's 𝓜̂ and its composite-body pass's arrays (:func:`_mass_matrix`)."""

    M: np.ndarray  # (n, n) 𝓜̂, then its Cholesky factor
    R: np.ndarray  # (n, 3, 3) link poses (kinematics.poses) ...
    p: np.ndarray  # (n, 3)
    h: np.ndarray  # (n, 3) joint axes
    tip: tuple  # ((3, 3), (3,)) the tip frame's pose, the payload's
    F: np.ndarray  # (n, 12): each joint's motion subspace S_j (ω; v at the world origin) and C_j S_j
    C: np.ndarray  # (10,) the composite body C_j
    B: np.ndarray  # (4, 3) a body's R Ī and R h


class Views(NamedTuple):
    """The work arrays of :func:`step`, views of :class:`Work`'s buffer (a period makes those it uses:
    :func:`_core`, :func:`_mass`, :func:`_scratch`)."""

    Y: np.ndarray  # (n, P) the regressor
    rows: np.ndarray  # (3, n): Slotine–Li's q̇_r, q̈_r, s; Craig's a and P₂ e + P₃ ė (then 𝓜̂⁻¹ of it)
    w: np.ndarray  # (P,) the update's direction Yᵀ s or Yᵀ 𝓜̂⁻¹ (P₂ e + P₃ ė)
    regressor: tuple  # the regressor's work arrays (regressors.regressor_work's shapes)
    mass: Mass
    barrier: Barrier  # a body's halving's scratch
    lanes: np.ndarray  # (_LANES_ROWS LANES,) the bodies' steps' scratch
    ref: np.ndarray  # (chunks, 55 LANES): the adapted bodies' H_ref as the lanes take them (lane_references)


@njit(cache=True, inline="always")
def _layout(s):
    """Where each array of :class:`Views` starts in the buffer, in its order, and the buffer's size."""
    n, P, L = s.lam.shape[0], s.pi_hat.shape[0], LANES
    chunks = (s.bodies.shape[0] + L - 1) // L
    o0 = 0
    o1 = o0 + n * P
    o2 = o1 + 3 * n
    o3 = o2 + P
    o4 = o3 + n * n
    o5 = o4 + 9 * n
    o6 = o5 + 3 * n
    o7 = o6 + 3 * n
    o8 = o7 + 9
    o9 = o8 + 3
    o10 = o9 + 12 * n
    o11 = o10 + 10
    o12 = o11 + 12
    o13 = o12 + 16
    o14 = o13 + 16
    o15 = o14 + 10
    o16 = o15 + 10
    o17 = o16 + 10 * L
    o18 = o17 + 12 * L
    o19 = o18 + 55 * L
    o20 = o19 + 10 * L
    o21 = o20 + 10 * L
    o22 = o21 + 10 * L  # o16 … o22: the lanes' blocks (_LP … _LT), one array
    o23 = o22 + chunks * 55 * L
    o24 = o23 + (n + 2) * _W_WIDTH
    o25 = o24 + 60
    o26 = o25 + 6
    return (
        o0,
        o1,
        o2,
        o3,
        o4,
        o5,
        o6,
        o7,
        o8,
        o9,
        o10,
        o11,
        o12,
        o13,
        o14,
        o15,
        o16,
        o17,
        o18,
        o19,
        o20,
        o21,
        o22,
        o23,
        o24,
        o25,
        o26,
    )


@njit(cache=True)
def work(s):
    """The work of :func:`step` for the state ``s`` (made once per stretch of the compiled loop), the bodies'
    H_ref laid out for the lanes in it."""
    w = Work(np.zeros(_layout(s)[-1]))
    _fill_references(s.H_ref, _scratch(s, w)[2])
    return w


@njit(cache=True, inline="always")
def views(s, work):
    """The :class:`Views` of ``work``'s buffer for the state ``s``."""
    Y, rows, w, regressor = _core(s, work)
    barrier, lanes, ref = _scratch(s, work)
    return Views(Y, rows, w, regressor, _mass(s, work), barrier, lanes, ref)


@njit(cache=True, inline="always")
def _core(s, work):
    """(Y, rows, w, regressor) of :class:`Views`: what every period uses."""
    n, P, b, o = s.lam.shape[0], s.pi_hat.shape[0], work.buffer, _layout(s)
    return (
        _view(b, o[0], (n, P)),
        _view(b, o[1], (3, n)),
        _view(b, o[2], (P,)),
        (_view(b, o[23], (n + 2, _W_WIDTH)), _view(b, o[24], (6, 10)), _view(b, o[25], (6,))),
    )


@njit(cache=True, inline="always")
def _mass(s, work):
    """The :class:`Mass` of :class:`Views`."""
    n, b, o = s.lam.shape[0], work.buffer, _layout(s)
    return Mass(
        _view(b, o[3], (n, n)),
        _view(b, o[4], (n, 3, 3)),
        _view(b, o[5], (n, 3)),
        _view(b, o[6], (n, 3)),
        (_view(b, o[7], (3, 3)), _view(b, o[8], (3,))),
        _view(b, o[9], (n, 12)),
        _view(b, o[10], (10,)),
        _view(b, o[11], (4, 3)),
    )


@njit(cache=True, inline="always")
def _scratch(s, work):
    """(barrier, lanes, ref) of :class:`Views`: the update's."""
    L, b, o = LANES, work.buffer, _layout(s)
    chunks = (s.bodies.shape[0] + L - 1) // L
    return (
        Barrier(_view(b, o[12], (4, 4)), _view(b, o[13], (4, 4)), _view(b, o[14], (10,)), _view(b, o[15], (10,))),
        _view(b, o[16], (_LANES_ROWS * L,)),
        _view(b, o[22], (chunks, 55 * L)),
    )


@njit(cache=True)
def step(s, work, q, qd, qdd, q_des, qd_des, qdd_des):
    """One period of the law of ``s`` (module docstring), the saturation included. False when an input or the
    torque is not finite, or (``s.failed`` then names it) when a body's estimate has lost J ≻ 0.

    Not inlined: the loop and :meth:`ConsistentSlotineLi.torque` call this one compiled function. Its parts that
    take the state and work tuples are inlined into it (a call passes each of their arrays' fields)."""
    s.failed[0] = 0
    update = s.adapt and not (s.freeze and clipped(s.saturated))
    if s.craig:
        ok = _craig(s, work, q, qd, qdd, q_des, qd_des, qdd_des, update)
    else:
        ok = _slotine_li(s, work, q, qd, q_des, qd_des, qdd_des, update)
    return ok and saturate(s.demand, s.limits, s.tau, s.saturated)


@njit(cache=True, inline="always")
def _slotine_li(s, work, q, qd, q_des, qd_des, qdd_des, update):
    """Slotine–Li's period before the saturation: Y(q, q̇, q̇_r, q̈_r), the update from w = Yᵀ s, then
    τ = Y π̂ + K_D s + armature ⊙ q̈_r."""
    Y, rows, direction, regressor = _core(s, work)
    sliding(s.lam, q, qd, q_des, qd_des, qdd_des, rows)
    qd_r, qdd_r, sv = rows[0], rows[1], rows[2]
    if not _full_in(s.table, q, qd, qd_r, qdd_r, s.g, _COLUMNS, s.eps, Y, regressor):
        return False
    if update:
        _transposed_times(Y, sv, direction)
        if not _update(s, work, direction):
            return False
    _record(s)
    pi, demand, KD, armature = s.pi_hat, s.demand, s.KD, s.armature
    for i in range(q.shape[0]):
        x = 0.0
        for k in range(pi.shape[0]):
            x += Y[i, k] * pi[k]
        demand[i] = x + KD[i] * sv[i] + armature[i] * qdd_r[i]
    return True


@njit(cache=True, inline="always")
def _craig(s, work, q, qd, qdd, q_des, qd_des, qdd_des, update):
    """Craig's period before the saturation: the update from w = Y(q, q̇, q̈)ᵀ 𝓜̂⁻¹ (P₂ e + P₃ ė), 𝓜̂ at the
    estimate before it, then τ = Y(q, q̇, a) π̂ + armature ⊙ a, a = q̈_des + K_v ė + K_p e."""
    Y, rows, direction, regressor = _core(s, work)
    if not _finite(qdd):
        return False
    a, v = rows[0], rows[1]
    n = q.shape[0]
    if update:
        if not _full_in(s.table, q, qd, qd, qdd, s.g, _COLUMNS, s.eps, Y, regressor):
            return False
        m = _mass(s, work)
        _mass_matrix(s, m, q, m.M)
        P2, P3 = s.P2, s.P3
        for i in range(n):
            v[i] = P2 * (q_des[i] - q[i]) + P3 * (qd_des[i] - qd[i])
        cholesky_solve(m.M, v)
        if not _finite(v):
            return False
        _transposed_times(Y, v, direction)
        if not _update(s, work, direction):
            return False
    _record(s)
    outer_loop(s.Kp, s.Kv, q, qd, q_des, qd_des, qdd_des, a)
    # after the update's regressor at (q, q̇, q̇, q̈) only its accelerations change (regressors._full_again)
    if update:
        ok = _full_again(s.table, q, qd, qd, a, s.g, _COLUMNS, s.eps, Y, regressor)
    else:
        ok = _full_in(s.table, q, qd, qd, a, s.g, _COLUMNS, s.eps, Y, regressor)
    if not ok:
        return False
    pi, demand, armature = s.pi_hat, s.demand, s.armature
    for i in range(n):
        x = 0.0
        for k in range(pi.shape[0]):
            x += Y[i, k] * pi[k]
        demand[i] = x + armature[i] * a[i]
    return True


@njit(cache=True)
def _transposed_times(Y, v, out):
    """out = Yᵀ v."""
    for k in range(Y.shape[1]):
        x = 0.0
        for i in range(Y.shape[0]):
            x += Y[i, k] * v[i]
        out[k] = x


@njit(cache=True, inline="always")
def _update(s, work, direction):
    """The adapted estimates' step from w (module docstring); False (``s.failed`` the body) when a body's
    pseudo-inertia is not positive definite."""
    pi = s.pi_hat
    barrier, lanes, ref = _scratch(s, work)
    if not _bodies_step(pi, direction, s.bodies, ref, s.rate, KAPPA, lanes, barrier, s.failed):
        return False
    if s.friction:
        rates = s.friction_rates
        start = pi.shape[0] - rates.shape[0]
        for i in range(rates.shape[0]):
            pi[start + i] = max(pi[start + i] + rates[i] * direction[start + i], 0.0)
    return True


@njit(cache=True, inline="always")
def _record(s):
    """The link masses of π̂ into m_hat, and π̂ into the next row of the history while it has room."""
    m_hat, pi, history, count = s.m_hat, s.pi_hat, s.history, s.count
    for i in range(m_hat.shape[0]):
        m_hat[i] = pi[10 * i]
    k = count[0]
    if k < history.shape[0]:
        for i in range(pi.shape[0]):
            history[k, i] = pi[i]
        count[0] = k + 1


@njit(cache=True, inline="always")
def _mass_matrix(s, m, q, M):
    """M = 𝓜(q; π̂) + diag(armature), the joint-space inertia of the estimated bodies (the links, and the payload
    at the tip frame), by the composite-body algorithm (Featherstone's CRBA) at the world origin: from the tip
    to the base C_j = Σ_{b ≥ j} (m_b, h_b, Ī_b) moved to the origin, M_ij = S_iᵀ C_j S_j for i ≤ j, S_j the
    joint's motion (ω; v) at the origin (revolute: (h_j; p_j × h_j), prismatic: (0; h_j))."""
    n = q.shape[0]
    Rt, pt = m.tip
    model, R, p, h, pi, armature = s.model, m.R, m.p, m.h, s.pi_hat, s.armature
    _poses(model, q, R, p, h)
    _tip_pose(model, R, p, Rt, pt)
    C, B, F = m.C, m.B, m.F
    C[:] = 0.0
    _add_body(C, pi[10 * n : 10 * n + 10], Rt, pt, B)
    for j in range(n - 1, -1, -1):
        _add_body(C, pi[10 * j : 10 * j + 10], R[j], p[j], B)
        h0, h1, h2 = h[j, 0], h[j, 1], h[j, 2]
        if _revolute(model, j):
            p0, p1, p2 = p[j, 0], p[j, 1], p[j, 2]
            F[j, 0], F[j, 1], F[j, 2] = h0, h1, h2
            F[j, 3], F[j, 4], F[j, 5] = p1 * h2 - p2 * h1, p2 * h0 - p0 * h2, p0 * h1 - p1 * h0
        else:
            F[j, 0] = F[j, 1] = F[j, 2] = 0.0
            F[j, 3], F[j, 4], F[j, 5] = h0, h1, h2
        _momentum(C, F[j])
    for j in range(n):
        for i in range(j + 1):
            x = 0.0
            for c in range(6):
                x += F[i, c] * F[j, 6 + c]
            M[i, j] = M[j, i] = x
        M[j, j] += armature[j]


@njit(cache=True, inline="always")
def _add_body(C, pi, R, p, B):
    """C += the body of parameters ``pi`` (about its frame's origin, in its axes) at world pose (R, p), moved to
    the world origin: h_O = R h + m p, Ī_O = R Ī Rᵀ + m(|p|² I − p pᵀ) + 2(p · R h) I − p (R h)ᵀ − (R h) pᵀ
    (the parallel-axis theorem for a body whose first moment about p is R h); C in the order m, h, then Ī's
    xx, xy, yy, xz, yz, zz. B (4, 3) is scratch: R Ī, then R h."""
    m = pi[0]
    xx, xy, yy, xz, yz, zz = pi[4], pi[5], pi[6], pi[7], pi[8], pi[9]
    for i in range(3):
        r0, r1, r2 = R[i, 0], R[i, 1], R[i, 2]
        B[i, 0] = r0 * xx + r1 * xy + r2 * xz
        B[i, 1] = r0 * xy + r1 * yy + r2 * yz
        B[i, 2] = r0 * xz + r1 * yz + r2 * zz
        B[3, i] = r0 * pi[1] + r1 * pi[2] + r2 * pi[3]
    pp = p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
    ph = p[0] * B[3, 0] + p[1] * B[3, 1] + p[2] * B[3, 2]
    C[0] += m
    for i in range(3):
        C[1 + i] += B[3, i] + m * p[i]
    k = 4
    for j in range(3):
        for i in range(j + 1):  # (0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2): C's order
            x = B[i, 0] * R[j, 0] + B[i, 1] * R[j, 1] + B[i, 2] * R[j, 2]
            x += -m * p[i] * p[j] - p[i] * B[3, j] - B[3, i] * p[j]
            if i == j:
                x += m * pp + 2.0 * ph
            C[k] += x
            k += 1


@njit(cache=True, inline="always")
def _momentum(C, F):
    """F[6:12] = C S for the motion S = F[0:6] = (ω; v) at the world origin: the momentum (Ī ω + h × v;
    m v + ω × h) of the composite body C."""
    m, h0, h1, h2 = C[0], C[1], C[2], C[3]
    xx, xy, yy, xz, yz, zz = C[4], C[5], C[6], C[7], C[8], C[9]
    w0, w1, w2, v0, v1, v2 = F[0], F[1], F[2], F[3], F[4], F[5]
    F[6] = xx * w0 + xy * w1 + xz * w2 + h1 * v2 - h2 * v1
    F[7] = xy * w0 + yy * w1 + yz * w2 + h2 * v0 - h0 * v2
    F[8] = xz * w0 + yz * w1 + zz * w2 + h0 * v1 - h1 * v0
    F[9] = m * v0 + w1 * h2 - w2 * h1
    F[10] = m * v1 + w2 * h0 - w0 * h2
    F[11] = m * v2 + w0 * h1 - w1 * h0


Held, HeldType, hold, python_step = law_entries(__name__)


# ---------------------------------------------------------------------------------------------------------
# the controllers
# ---------------------------------------------------------------------------------------------------------
class ConsistentSlotineLi(Controller):
    """Slotine–Li on the full regressor with physically consistent estimates (:mod:`soarobot.control.adaptive`).

    ``params``: the adapted groups ("inertial", "payload", "friction", joined by "+", or "full"). ``payload0``:
    the initial payload estimate (preset name, (mass, com, inertia) or 10 parameters in the tip frame; default
    :data:`PAYLOAD0`); used only when the payload is adapted. The link estimates start at the model's, the
    friction estimates at the model's damping and friction (a friction group that is not adapted stays there).
    ``gamma``: γ (a number; the study's rule gives it, :func:`soarobot.control.adaptive.rule_gamma`). Λ, K_D as
    :class:`control.SlotineLi`. ``saturation``: what the estimates do after a period whose torque was clipped, as
    for the link-mass laws (:data:`soarobot.control.base.SATURATION`): "freeze" (the default here, these laws'
    behaviour since they were written) skips the update, since the applied torque was not Y π̂ + K_D s and the
    update would wind up; "none" adapts as always. ``history``: record π̂ after every period (``self.history``,
    a list of arrays). ``gamma``, ``friction_factor`` and ``saturation`` may be set after construction.

    Its step is :func:`step` of this module, compiled, which both closed loops run (:mod:`soarobot.simulation.loop`)."""

    name = "slotine-li-full"
    compile_seconds = 20  # the first run's compile of its loop with an empty cache (soarobot.simulation.loop)

    def __init__(
        self,
        model: SerialChain,
        params: str = "payload+friction",
        lam=10.0,
        KD=None,
        gamma=1.0,
        *,
        payload0=None,
        payload_ref="rated",
        eps: float = EPS,
        saturation: str = "freeze",
        history: bool = True,
        dt: float = 1e-3,
        gravity=None,
    ):
        super().__init__(model, dt, gravity)
        self.params = params
        self.adapt_inertial, self.adapt_payload, self.adapt_friction = parameter_set(params)
        if not (np.isfinite(gamma) and gamma >= 0):
            raise SoarobotError(f"gamma must be a finite number ≥ 0, got {gamma!r}")
        if not (np.isfinite(eps) and eps > 0):
            raise SoarobotError(f"eps (the Coulomb tanh width) must be a number > 0 rad/s, got {eps!r}")
        self.eps, self.keep_history = float(eps), bool(history)
        saturation_policy(saturation, ("none", "freeze"))  # "project": the link-mass laws only
        self._KD_given = None if KD is None else _gain(KD, self.n, "KD")
        self.layout = parameter_layout(self.n, payload=True, friction=True)
        self._pi0, self.friction_scale, self._H_ref = self._references(model, payload0, payload_ref)
        self._gamma, self._friction_factor, self._saturation = float(gamma), 1.0, saturation
        self.state = self._state(_gain(lam, self.n, "lam"))
        self._work = None  # work arrays for mass_matrix_hat, made on its first call

    def _references(self, model: SerialChain, payload0, payload_ref) -> tuple:
        """(π̂ at the start, the friction's class-typical magnitudes f₀, {body: H_ref}); sets ``bodies``."""
        from ..plant.uncertainty import assumed_friction, payload_parameters

        n = self.n
        p0 = payload_parameters(PAYLOAD0 if payload0 is None else payload0)
        pi0 = np.concatenate(
            [
                model.inertial_parameters().reshape(-1),
                p0 if self.adapt_payload else np.zeros(10),
                np.column_stack([model.damping, model.friction]).reshape(-1),
            ]
        )
        fv, fc = assumed_friction(model)
        self.bodies = ([*range(n)] if self.adapt_inertial else []) + ([n] if self.adapt_payload else [])
        refs = [*model.inertial_parameters(), payload_parameters(payload_ref)]
        return pi0, np.column_stack([fv, fc]).reshape(-1), {b: logdet_metric(refs[b]) for b in self.bodies}

    def _state(self, lam: np.ndarray) -> State:
        n, P = self.n, self.layout.size
        H_ref = np.array([self._H_ref[b] for b in self.bodies]) if self.bodies else np.zeros((0, 10, 10))
        return State(
            _joint_table(self.model),
            self.compiled,
            np.ascontiguousarray(self.gravity, dtype=np.float64),
            False,
            lam,
            np.zeros(n),
            np.ones(n),
            np.ones(n),
            0.25,
            0.5,
            np.array(self.model.armature, dtype=np.float64),
            self.eps,
            self._gamma != 0,
            self._saturation == "freeze",
            self.dt * self._gamma,
            self._friction_rates(),
            bool(self.adapt_friction),
            np.array(self.bodies, dtype=np.int64),
            np.ascontiguousarray(H_ref),
            self._pi0.copy(),
            self._pi0[0 : 10 * n : 10].copy(),
            np.empty((0, P)),
            np.zeros(1, dtype=np.int64),
            np.zeros(1, dtype=np.int64),
            self.limits,
            self.demand,
            self.tau,
            self.saturated,
        )

    def _set_state(self, state: State) -> None:
        """A new state tuple (a setting or the history's room changed); the held one for Python is made again."""
        self.state, self._held = state, None

    def _friction_rates(self) -> np.ndarray:
        """dt γ γ_f/γ f₀² per friction coefficient."""
        return self.dt * self._gamma * self._friction_factor * self.friction_scale**2

    @property
    def gamma(self) -> float:
        return self._gamma

    @gamma.setter
    def gamma(self, value) -> None:
        self._gamma = float(value)
        self.state.friction_rates[:] = self._friction_rates()
        self._set_state(self.state._replace(adapt=self._gamma != 0, rate=self.dt * self._gamma))

    @property
    def friction_factor(self) -> float:
        """γ_friction / γ (:func:`soarobot.control.adaptive.rule_gamma` with ``per_group`` sets it)."""
        return self._friction_factor

    @friction_factor.setter
    def friction_factor(self, value) -> None:
        self._friction_factor = float(value)
        self.state.friction_rates[:] = self._friction_rates()

    @property
    def saturation(self) -> str:
        return self._saturation

    @saturation.setter
    def saturation(self, policy) -> None:
        saturation_policy(policy, ("none", "freeze"))
        self._saturation = policy
        self._set_state(self.state._replace(freeze=policy == "freeze"))

    @property
    def pi_hat(self) -> np.ndarray:
        """The full estimate vector (:func:`soarobot.recursions.regressors.parameter_layout` with payload and friction)."""
        return self.state.pi_hat

    @property
    def phi_hat(self) -> np.ndarray:
        """The link-mass estimates (what the shared record holds); the full vector is ``pi_hat``."""
        return self.state.m_hat

    @property
    def history(self) -> list:
        """π̂ after every period since the reset (with ``history``), oldest first."""
        s = self.state
        return list(s.history[: s.count[0]].copy())

    @property
    def _lam(self) -> np.ndarray:
        return self.state.lam

    @property
    def _KD(self) -> np.ndarray:
        return self.state.KD

    def _kd(self, d):
        return self._KD_given if self._KD_given is not None else self._lam * d

    def reset(self, q0, qd0) -> None:
        super().reset(q0, qd0)
        s = self.state
        s.KD[:] = self._kd(np.diag(mass_matrix(self.model, q0)))
        s.pi_hat[:] = self._pi0
        s.m_hat[:] = self._pi0[0 : 10 * self.n : 10]
        s.count[0] = 0

    def reserve(self, periods: int) -> None:
        """Room in the history for ``periods`` more periods (the compiled loop calls this before each stretch)."""
        s = self.state
        need = int(s.count[0]) + int(periods)
        if self.keep_history and s.history.shape[0] < need:
            grown = np.empty((max(need, 2 * s.history.shape[0]), s.pi_hat.shape[0]))
            grown[: s.count[0]] = s.history[: s.count[0]]
            self._set_state(s._replace(history=grown))

    def error_gains(self, q0):
        d = np.diag(mass_matrix(self.model, q0))
        kd = self._kd(d) / d
        return self._lam * kd, self._lam + kd

    def metric_scale(self) -> np.ndarray:
        """S over the adapted parameters: H_ref⁻¹ per body, the largest the inverse metric (H_ref + κ H(π̂))⁻¹
        can become, so the rule bounds the fastest rate the law can reach; S_f for friction."""
        blocks = [np.linalg.inv(self._H_ref[b]) for b in self.bodies]
        if self.adapt_friction:
            blocks.append(np.diag(self.friction_scale**2))
        P = sum(len(b) for b in blocks)
        S, i = np.zeros((P, P)), 0
        for b in blocks:
            S[i : i + len(b), i : i + len(b)] = b
            i += len(b)
        return S

    def adapted_columns(self) -> np.ndarray:
        cols = [np.arange(10 * b, 10 * b + 10) for b in self.bodies]
        if self.adapt_friction:
            cols.append(np.arange(self.layout.friction_slice.start, self.layout.friction_slice.stop))
        return np.concatenate(cols) if cols else np.zeros(0, int)

    def torque(self, q, qd, qdd, q_des, qd_des, qdd_des) -> np.ndarray:
        q, qd, q_des, qd_des, qdd_des = self._vectors(q, qd, q_des, qd_des, qdd_des)
        return self._stepped_full(q, qd, q, q_des, qd_des, qdd_des, None)

    def _stepped_full(self, q, qd, qdd, q_des, qd_des, qdd_des, measured_qdd) -> np.ndarray:
        """One period of the compiled step from Python, and its refusal named."""
        self.reserve(1)
        if not python_step(self._held or self._hold(hold), q, qd, qdd, q_des, qd_des, qdd_des):
            body = int(self.state.failed[0])
            if body:
                raise SoarobotError(f"{self.name}: body {body} estimate lost positive definiteness")
            self._refuse(q, qd, measured_qdd)
        return self.tau

    def payload_estimate(self) -> tuple[float, np.ndarray]:
        """(mass, centre of mass in the tip frame) of the current payload estimate."""
        p = self.pi_hat[self.layout.payload_slice]
        return float(p[0]), p[1:4] / p[0] if p[0] > 0 else np.zeros(3)

    def config(self) -> dict:
        return {
            **super().config(),
            "params": self.params,
            "lam": self._lam.tolist(),
            "KD": self._KD.tolist(),
            "gamma": self.gamma,
            "payload0": self._pi0[10 * self.n : 10 * self.n + 10].tolist(),
            "eps": self.eps,
            "saturation": self.saturation,
            "update": "log-det barrier mirror descent (bodies), projected (friction)",
            "kappa": KAPPA,
        }


class ConsistentCraig(ConsistentSlotineLi):
    """Craig's adaptive computed torque (Craig 1985; thesis eqs. 5.24–5.25) on the full regressor, with the
    same parameter sets and the same consistent updates as :class:`ConsistentSlotineLi`:

    τ = Y(q, q̇, q̈_des + K_v ė + K_p e) π̂ (= 𝓜̂ (q̈_des + K_v ė + K_p e) + ĥ, friction at q̇), and the update
    driven by w = Yᵀ(q, q̇, q̈) 𝓜̂⁻¹ (P₂ e + P₃ ė), P₂ = 1/4, P₃ = 1/2 (eq. 5.29). Needs the measured q̈.
    𝓜̂ is the mass matrix of the estimated bodies (the payload at the tip frame) plus the armature, by the
    composite-body algorithm (:func:`_mass_matrix`)."""

    name = "act-full"
    needs_acceleration = True
    compile_seconds = 20  # the first run's compile of its loop with an empty cache (soarobot.simulation.loop)

    def __init__(
        self,
        model: SerialChain,
        params: str = "payload+friction",
        Kp=100.0,
        Kv=20.0,
        gamma=1.0,
        *,
        payload0=None,
        payload_ref="rated",
        eps: float = EPS,
        saturation: str = "freeze",
        history: bool = True,
        dt: float = 1e-3,
        gravity=None,
    ):
        super().__init__(
            model,
            params,
            gamma=gamma,
            payload0=payload0,
            payload_ref=payload_ref,
            eps=eps,
            saturation=saturation,
            history=history,
            dt=dt,
            gravity=gravity,
        )
        self._set_state(self.state._replace(craig=True, Kp=_gain(Kp, self.n, "Kp"), Kv=_gain(Kv, self.n, "Kv")))
        self.P2, self.P3 = self.state.P2, self.state.P3

    @property
    def _Kp(self) -> np.ndarray:
        return self.state.Kp

    @property
    def _Kv(self) -> np.ndarray:
        return self.state.Kv

    def error_gains(self, q0):
        return self._Kp.copy(), self._Kv.copy()

    def mass_matrix_hat(self, q) -> np.ndarray:
        """𝓜̂(q) of the current estimate, the armature included (:func:`_mass_matrix`)."""
        M = np.empty((self.n, self.n))
        if self._work is None:
            self._work = views(self.state, work(self.state))
        _mass_matrix(self.state, self._work.mass, np.array(as_vector(q, self.n, "q")), M)
        return M

    def torque(self, q, qd, qdd, q_des, qd_des, qdd_des) -> np.ndarray:
        q, qd, q_des, qd_des, qdd_des = self._vectors(q, qd, q_des, qd_des, qdd_des)
        if not (type(qdd) is _nd and qdd.dtype is _F8 and qdd.shape == self._shape and qdd.flags.c_contiguous):
            qdd = np.array(as_vector(qdd, self.n, "measured qdd"))
        return self._stepped_full(q, qd, qdd, q_des, qd_des, qdd_des, qdd)

    def config(self) -> dict:
        return {**super().config(), "Kp": self._Kp.tolist(), "Kv": self._Kv.tolist(), "P2": self.P2, "P3": self.P3}


CONTROLLER = ConsistentSlotineLi
