"""The full-vector laws' update of each adapted body (issue 16, item 3; issue 32, items 1 and 2): one step of the
log-det barrier's natural gradient on the body's 10 inertial parameters, which keeps its pseudo-inertia J(π̂)
positive definite (physically consistent), the bodies' steps taken side by side as vector lanes. The law
(:mod:`soarobot.control.consistent`) calls :func:`_bodies_step` once a period; :func:`barrier_step` is one body's
step alone, for tests and for Python. The update's derivation is in :mod:`soarobot.control.adaptive`'s docstring.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from ..foundation._numba import njit

from ..recursions.regressors import pseudo_inertia

MIN_SHARE = 0.5  # a step may shrink a body's smallest pseudo-inertia eigenvalue to no less than this share
# A(e_i): the pseudo-inertia of the i-th unit parameter vector (the linear map π ↦ J is A)
_E = np.array([pseudo_inertia(np.eye(10)[i]) for i in range(10)])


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
