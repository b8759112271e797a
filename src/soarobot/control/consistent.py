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
barrier's natural-gradient step (:func:`soarobot.control.barrier.barrier_step`), per friction coefficient the projected gradient
F̂ ← max(0, F̂ + dt γ γ_f/γ f₀² w_f); none after a clipped period when the policy is "freeze", none at γ = 0.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from ..foundation._numba import njit

from ..foundation._numba import finite as _finite
from ..foundation._numba import view as _view
from ..foundation.checks import as_vector
from ..foundation.errors import SoarobotError
from ..model.chain import SerialChain
from ..recursions.dynamics import mass_matrix
from ..recursions.kinematics import poses as _poses
from ..recursions.kinematics import revolute as _revolute
from ..recursions.kinematics import tip_pose_kernel as _tip_pose
from ..recursions.regressors import _FRICTION, _PAYLOAD, _joint_table, parameter_layout
from ..recursions.regressors import _W_WIDTH, _full_again, _full_in
from .barrier import LANES, _LANES_ROWS, Barrier, _bodies_step, _fill_references, logdet_metric
from .base import Controller, cholesky_solve, clipped, law_entries, outer_loop, saturate, saturation_policy, sliding
from .base import gain as _gain

GROUPS = ("inertial", "payload", "friction")
EPS = 0.02  # rad/s, the Coulomb sign's tanh width
KAPPA = 1e-3  # the log-det barrier's weight against the quadratic part: small, so the metric is H_ref away from the boundary
# The initial payload estimate of a payload-adaptive controller: 10 % of the rated 150 kg at the flange centre, a
# 0.1 m solid sphere (its pseudo-inertia must be positive definite to start the log-det update).
PAYLOAD0 = (15.0, (0.0, 0.0, 0.0), np.eye(3) * 0.4 * 15.0 * 0.1**2)
TOGETHER = False  # not in the one loop of all laws (registry.Together): its kernel would lengthen that compile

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
    compile_seconds = 30  # the first run's compile of its loop with an empty cache (soarobot.simulation.loop): 26.7 s measured, load 1-2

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
    compile_seconds = 30  # the first run's compile of its loop with an empty cache (soarobot.simulation.loop): 26.7 s measured, load 1-2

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
