"""What every controller shares: the :class:`Controller` interface, the compiled pieces the built-in laws are
made of (saturation, the outer loop, the gradient update and its projection, a Cholesky solve), and the check
of the sampled loop's stability before a run (:func:`check_loop`).

Errors are e = q_des − q (eq. 4.3). The chain's armature and viscous damping are joint terms known to the
controller: they are added as ``armature ⊙ q̈_ref + damping ⊙ q̇`` outside the mass regressor, which covers
the link masses only (eq. 5.1).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from numba import types
from ..foundation._numba import njit
from numba.experimental import structref
from numba.extending import overload

from ..foundation._numba import F64 as _F64
from ..foundation._numba import asarray as _asarray
from ..foundation._numba import nd as _nd
from ..model.chain import SerialChain
from ..foundation.checks import as_per_joint, as_vector
from ..recursions.dynamics import mass_matrix
from ..foundation.errors import SoarobotError
from ..recursions.kinematics import armature as _armature
from ..recursions.kinematics import compiled_model, model_gravity
from ..recursions.kinematics import damping as _damping

_F8 = np.dtype(np.float64)


# ---------------------------------------------------------------------------------------------------------
# a law's state and work arrays as one object, for its step called from Python (Controller.torque)
# ---------------------------------------------------------------------------------------------------------
class Held(structref.StructRefProxy):
    """A built-in law's ``state`` and its ``work`` arrays (its module's State and Work), made once per
    controller: its ``python_step`` takes this one argument where the state alone has up to 17 arrays and
    numbers, each of which numba's dispatcher would type on every call (docs/performance.md)."""


def held_class(module: str) -> tuple[type, type]:
    """A law module's own :class:`Held` subclass and its numba type, named ``Held`` and ``HeldType`` in
    ``module`` (so that numba's cache finds them): one per law, because two laws whose states' fields have the
    same types (computed torque's and PD + gravity's) would otherwise share one constructor, which numba
    compiles for the first and then fails to cast the second into."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(t)) for name, t in fields)

    typ = type("HeldType", (types.StructRef,), {"preprocess_fields": preprocess_fields, "__module__": module})
    cls = type("Held", (Held,), {"__module__": module, "__doc__": Held.__doc__})
    structref.register(typ)
    structref.define_proxy(cls, typ, ["state", "work"])
    return cls, typ


# ---------------------------------------------------------------------------------------------------------
# a built-in law's pieces by its state's type: the registry (soarobot.control.registry) registers each law's
# module; numba resolves these functions by the state's type (numba.extending.overload), so that one
# compiled function serves every law, specialised per law
# ---------------------------------------------------------------------------------------------------------
_LAW_OF_STATE: dict = {}  # a law's State class -> its module (State, work, step, Held)


def register_law(module) -> None:
    """Make the law ``module`` (one of the registry's) known to :func:`law_work`, :func:`law_step`,
    :func:`law_outputs` and :func:`hold`. Refused for a ``State`` with the class name and field names of another
    law's: numba's dispatcher tells two NamedTuples apart by those and their values' types alone (not by class),
    so it would run the first law's compiled loop on the second one's state."""
    state = module.State
    for other, m in _LAW_OF_STATE.items():
        if other is not state and (other.__name__, other._fields) == (state.__name__, state._fields):
            raise SoarobotError(
                f"law module {module.__name__}: its State has the class name and fields of {m.__name__}'s "
                f"({state.__name__}{state._fields}), which numba's dispatcher cannot tell apart; rename the class"
            )
    _LAW_OF_STATE[state] = module


def law_module(state_type):
    """The registered module of the law whose state has numba type ``state_type``, or None."""
    return _LAW_OF_STATE.get(getattr(state_type, "instance_class", None))


def law_work(state):
    """The work arrays of the law of ``state`` (compiled code only)."""
    raise NotImplementedError("law_work runs in compiled code")


def law_step(state, work, q, qd, qdd, q_des, qd_des, qdd_des):
    """One control period of the law of ``state`` (compiled code only)."""
    raise NotImplementedError("law_step runs in compiled code")


def law_outputs(state):
    """(demand, tau, saturated, estimate) of the law of ``state``; the estimate is m_hat, or for a law without
    one an array that is never read (compiled code only)."""
    raise NotImplementedError("law_outputs runs in compiled code")


def law_held(state):
    """A new :class:`Held` of ``state`` and its work arrays (compiled code only)."""
    raise NotImplementedError("law_held runs in compiled code")


@overload(law_work)
def _law_work(state):
    m = law_module(state)
    if m is None:
        return None
    work = m.work
    return lambda state: work(state)


def law_step_inlined(state, work, q, qd, qdd, q_des, qd_des, qdd_des):
    """:func:`law_step` inlined into its caller (a law's ``python_step``; compiled code only). The loop of all laws
    calls :func:`law_step`, not inlined: five steps inlined into its one period made it compile far longer."""
    raise NotImplementedError("law_step_inlined runs in compiled code")


def _law_step_impl(state):
    m = law_module(state)
    if m is None:
        return None
    step = m.step
    return lambda state, work, q, qd, qdd, q_des, qd_des, qdd_des: step(state, work, q, qd, qdd, q_des, qd_des, qdd_des)


@overload(law_step)
def _law_step(state, work, q, qd, qdd, q_des, qd_des, qdd_des):
    return _law_step_impl(state)


@overload(law_step_inlined, inline="always")
def _law_step_inlined(state, work, q, qd, qdd, q_des, qd_des, qdd_des):
    return _law_step_impl(state)


@overload(law_outputs)
def _law_outputs(state):
    if law_module(state) is None:
        return None
    if "m_hat" in state.fields:
        return lambda state: (state.demand, state.tau, state.saturated, state.m_hat)
    return lambda state: (state.demand, state.tau, state.saturated, state.tau)


@overload(law_held)
def _law_held(state):
    m = law_module(state)
    if m is None:
        return None
    held_cls, work = m.Held, m.work
    return lambda state: held_cls(state, work(state))


def _hold(state):
    return law_held(state)


def _python_step(h, q, qd, qdd, q_des, qd_des, qdd_des):
    return law_step_inlined(h.state, h.work, q, qd, qdd, q_des, qd_des, qdd_des)


def law_entries(module: str) -> tuple:
    """``Held, HeldType, hold, python_step`` of the law module ``module`` (its ``__name__``): its own
    :class:`Held` class (:func:`held_class`), ``hold(state)`` (a new Held of the state and its work arrays)
    and ``python_step(h, q, qd, qdd, q_des, qd_des, qdd_des)`` (its step called from Python, what ``torque``
    calls). The two functions are compiled per law, each its own numba dispatcher: one dispatcher with every
    law's signature would choose among them by type conversion on every call (measured: computed torque's
    ``torque`` 2.08 → 2.34 µs, PD + gravity's 2.09 → 3.05)."""
    return (*held_class(module), njit(cache=True)(_hold), njit(cache=True)(_python_step))


# ---------------------------------------------------------------------------------------------------------
# the compiled pieces of the laws' steps (small functions, which LLVM inlines into each step)
# ---------------------------------------------------------------------------------------------------------
@njit(cache=True)
def saturate(demand, limit, tau, saturated):
    """tau = demand clipped at ±limit, and which entries were; whether every demand is finite (an input of
    1e200 is finite, but the torque it gives overflows: then the law refuses rather than return NaN)."""
    finite = True
    for i in range(demand.shape[0]):
        d = demand[i]
        finite = finite and math.isfinite(d)
        if d > limit[i]:
            tau[i], saturated[i] = limit[i], True
        elif d < -limit[i]:
            tau[i], saturated[i] = -limit[i], True
        else:
            tau[i], saturated[i] = d, False
    return finite


@njit(cache=True)
def outer_loop(Kp, Kv, q, qd, q_des, qd_des, qdd_des, v):
    """v = q̈_des + K_v ė + K_p e (``Kp``, ``Kv``)."""
    for i in range(q.shape[0]):
        v[i] = qdd_des[i] + Kv[i] * (qd_des[i] - qd[i]) + Kp[i] * (q_des[i] - q[i])


@njit(cache=True)
def gradient_step(W, v, gamma, dt, m_hat):
    """m̂ ← m̂ + dt Γ Wᵀ v, Γ diagonal: the update of both adaptive laws (eq. 5.25 with v = P x, Slotine–Li's
    with v = s)."""
    n = v.shape[0]
    for k in range(m_hat.shape[0]):
        x = 0.0
        for i in range(n):
            x += W[i, k] * v[i]
        m_hat[k] += dt * gamma[k] * x


# ---------------------------------------------------------------------------------------------------------
# what an adaptive law does with its estimates while the torque is clipped (anti-windup of the adaptation)
# ---------------------------------------------------------------------------------------------------------
# The policies, by their code in a law's state (the index here). "none": the update runs as the law is written
# (the thesis's eqs. 5.25, 5.29; Slotine & Li 1987), whatever the actuators did. "freeze": no update in a period
# whose previous command was clipped (conditional updating: the error that period saw is the clipped torque's,
# not the model's). "project": the update with the directions removed that would raise the demand of a joint
# clipped in the previous period, projected in the adaptation's own metric Γ⁻¹ (the gradient projection of
# Ioannou & Sun, Robust Adaptive Control, 1996, applied to the constraints σ_i ∂τ_i/∂m̂ · Δm̂ ≤ 0).
SATURATION = ("none", "freeze", "project")
NONE, FREEZE, PROJECT = 0, 1, 2


def saturation_policy(policy, allowed=SATURATION) -> int:
    """The code (an index into :data:`SATURATION`) of ``policy``, one of ``allowed``; else the error naming it."""
    if not isinstance(policy, str) or policy not in allowed:
        raise SoarobotError(
            f"saturation must be one of {list(allowed)} (what the estimates do while the torque is "
            f"clipped), got {policy!r}"
        )
    return SATURATION.index(policy)


@njit(cache=True)
def clipped(saturated):
    """Whether any joint's command was clipped (the flags of the period before, at the start of a step)."""
    for i in range(saturated.shape[0]):
        if saturated[i]:
            return True
    return False


@njit(cache=True)
def projected_step(W, v, gamma, dt, m_hat, D, saturated, tau, E, u, active):
    """m̂ ← m̂ + Δ with Δ the update dt Γ Wᵀ v of :func:`gradient_step` projected (policy "project") so that it
    raises no clipped joint's demand: for every joint i clipped in the period before (``saturated``, its sign σ_i
    that of ``tau``), σ_i D_i · Δ ≤ 0, D = ∂demand/∂m̂ at this period's state (n, L).

    The projection is in the metric Γ⁻¹ of the adaptation (Ioannou & Sun's gradient projection): with
    u = Γ^(-1/2) Δ and the constraint rows b_i = σ_i Γ^(1/2) D_i, a violated constraint (b_i · u > 0) is made
    active, b_i is orthonormalised against the active ones (Gram–Schmidt, into the rows of ``E``) and u loses its
    component along it; constraints are visited until none is violated, each at most once, so at most n passes.
    The result satisfies every active constraint with equality and every other one, and is the Γ⁻¹-nearest
    update on the active hyperplanes; with none violated it is the update itself (to rounding: Γ^(±1/2) are
    applied). ``u`` (L) and ``active`` (n, bool) are work arrays.

    Written with Γ^(1/2) rather than divisions by Γ in the inner products: that form (the same mathematics) gave
    the compiled loop and the Python loop results one ulp apart at the first projected period, inlined into the
    loop against compiled on its own; this one gives both the same bits (tests/test_loop.py)."""
    n, L = v.shape[0], m_hat.shape[0]
    for k in range(L):
        x = 0.0
        for i in range(n):
            x += W[i, k] * v[i]
        u[k] = dt * gamma[k] * x / math.sqrt(gamma[k])
    for i in range(n):
        active[i] = False
    basis = 0
    for _ in range(n):
        worst = -1
        for i in range(n):
            if saturated[i] and not active[i]:
                sign = 1.0 if tau[i] > 0.0 else -1.0
                g = 0.0
                for k in range(L):
                    g += sign * D[i, k] * math.sqrt(gamma[k]) * u[k]
                if g > 0.0:
                    worst = i
                    break
        if worst < 0:
            break
        active[worst] = True
        sign = 1.0 if tau[worst] > 0.0 else -1.0
        b = E[basis]
        size = 0.0
        for k in range(L):
            b[k] = sign * math.sqrt(gamma[k]) * D[worst, k]
            size += b[k] * b[k]
        for _twice in range(2):  # modified Gram–Schmidt, twice for orthogonality to rounding
            for j in range(basis):
                c = 0.0
                for k in range(L):
                    c += E[j, k] * b[k]
                for k in range(L):
                    b[k] -= c * E[j, k]
        rest = 0.0
        for k in range(L):
            rest += b[k] * b[k]
        if not rest > 1e-24 * size:  # in the span of the active normals, along which Δ has no component left
            continue
        rest = math.sqrt(rest)
        c = 0.0
        for k in range(L):
            b[k] /= rest
            c += b[k] * u[k]
        for k in range(L):
            u[k] -= c * b[k]
        basis += 1
    for k in range(L):
        m_hat[k] += math.sqrt(gamma[k]) * u[k]


@njit(cache=True)
def project_masses(m_hat, m_min, m_max):
    """Parameter resetting (thesis §5.3.4): keep every estimate inside [m_min, m_max] so M̂ stays positive definite."""
    for i in range(m_hat.shape[0]):
        if m_hat[i] < m_min[i]:
            m_hat[i] = m_min[i]
        elif m_hat[i] > m_max[i]:
            m_hat[i] = m_max[i]


@njit(cache=True)
def cholesky_solve(M, b):
    """b ← M⁻¹ b for a symmetric positive-definite M, overwriting M with its Cholesky factor."""
    n = b.shape[0]
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d -= M[j, k] * M[j, k]
        d = math.sqrt(d)
        M[j, j] = d
        for i in range(j + 1, n):
            x = M[i, j]
            for k in range(j):
                x -= M[i, k] * M[j, k]
            M[i, j] = x / d
    for i in range(n):
        x = b[i]
        for k in range(i):
            x -= M[i, k] * b[k]
        b[i] = x / M[i, i]
    for i in range(n - 1, -1, -1):
        x = b[i]
        for k in range(i + 1, n):
            x -= M[k, i] * b[k]
        b[i] = x / M[i, i]


@njit(cache=True)
def sliding(lam, q, qd, q_des, qd_des, qdd_des, rows):
    """Slotine–Li's references into ``rows`` (3, n): q̇_r = q̇_des + Λe, q̈_r = q̈_des + Λė, s = ė + Λe."""
    qd_r, qdd_r, sv = rows[0], rows[1], rows[2]
    for i in range(q.shape[0]):
        e = q_des[i] - q[i]
        ed = qd_des[i] - qd[i]
        qd_r[i] = qd_des[i] + lam[i] * e
        qdd_r[i] = qdd_des[i] + lam[i] * ed
        sv[i] = ed + lam[i] * e


@njit(cache=True)
def sliding_torque(model, KD, rows, qd, Y, m, demand):
    """demand = Y m + K_D s + armature ⊙ q̈_r + damping ⊙ q̇, with q̈_r and s the rows of :func:`sliding`."""
    qdd_r, sv = rows[1], rows[2]
    for i in range(qd.shape[0]):
        x = KD[i] * sv[i] + _armature(model, i) * qdd_r[i] + _damping(model, i) * qd[i]
        for k in range(m.shape[0]):
            x += Y[i, k] * m[k]
        demand[i] = x


# ---------------------------------------------------------------------------------------------------------
# controllers
# ---------------------------------------------------------------------------------------------------------
def gain(x, n: int, name: str) -> np.ndarray:
    """``x`` (one number or n) as n gains, each > 0; else the error naming ``name`` and the joint's index."""
    a = as_per_joint(x, n, name)
    if not (a > 0).all():
        k = int(np.flatnonzero(~(a > 0))[0])
        raise SoarobotError(f"{name}[{k}] is {a[k]}: it must be > 0")
    return a


class Controller(ABC):
    """A joint-space tracking controller: the model it believes in, its effort limits, the last torque.

    A subclass sets ``name`` (its key in :data:`CONTROLLERS` and the command line, if registered there) and
    ``needs_acceleration`` (whether :meth:`torque` reads the measured q̈), and implements:

    - :meth:`torque` ``(q, qd, qdd, q_des, qd_des, qdd_des) -> tau``, called once per control period with
      the measured state and the desired one: it writes the unsaturated torque into ``demand``, the torque
      saturated at ``limits`` into ``tau`` and the per-joint flags into ``saturated``, and returns ``tau``;
    - :meth:`error_gains` ``(q0) -> (K_p, K_v)``: the gains of the error dynamics ë + K_v ė + K_p e = 0 the
      law imposes near q0 when its model is exact, from which :func:`check_loop` judges the sampled loop's
      stability before a run.

    It may extend :meth:`reset` (called before each run with the initial state; call ``super().reset``),
    :meth:`config` (the resolved parameters, written to the run's config.json) and :attr:`phi_hat` (the
    link-mass estimates of an adaptive law, recorded every period). Two public helpers serve :meth:`torque`:
    :meth:`inputs` checks its inputs and returns them as float64 arrays, and :meth:`finish` saturates
    ``demand`` into ``tau`` and returns it (the built-in laws call the same code as ``_vectors`` and
    ``_finish``). docs/writing-a-controller.md has a worked example.

    The built-in laws (one module each in this package, listed in :mod:`soarobot.control.registry`) also keep
    their arrays in ``state``, the law's named tuple, which the compiled closed loop (:mod:`soarobot.simulation.loop`)
    hands to the law's compiled step; any other controller, a subclass of a built-in one included, runs in the
    Python loop of :func:`soarobot.simulation.simulator.simulate`.
    """

    name = "controller"
    needs_acceleration = False
    state: Any = None  # a built-in law's named state (its module's State), which its compiled step takes

    def __init__(self, model: SerialChain, dt: float = 1e-3, gravity=None):
        if not isinstance(model, SerialChain):
            raise SoarobotError(f"controller model must be a SerialChain, got {type(model).__name__}")
        if not (math.isfinite(dt) and dt > 0):
            raise SoarobotError(f"control period dt must be a finite number > 0 s, got {dt}")
        self.model = model
        self.dt = float(dt)
        # the compiled model of the chain believed in, gravity included (kinematics.compiled_model)
        self.compiled = compiled_model(model, gravity)
        self.gravity = model_gravity(self.compiled)
        n = self.n = model.dof
        self._shape = (n,)
        self.limits = np.array(model.effort_limits, dtype=np.float64)
        self.demand = np.zeros(n)
        self.tau = np.zeros(n)
        self.saturated = np.zeros(n, dtype=np.bool_)
        self._held: Held | None = None  # a built-in law's state and work arrays for its python_step

    def _hold(self, hold) -> Held:
        """``hold(state)`` (the law module's, :func:`law_entries`): the :class:`Held` of a built-in law's state
        and its work arrays, made on the first :meth:`torque` and kept; the state's arrays are the controller's
        own, updated in place."""
        self._held = hold(self.state)
        return self._held

    @property
    def phi_hat(self) -> np.ndarray | None:
        """The current link-mass estimates m̂ (adaptive controllers), else None. (The name is the record's,
        ``SimulationResult.phi_hat``.)"""
        return None

    def model_mass_matrix(self, q) -> np.ndarray:
        """𝓜̂(q) of the model believed in (eq. 3.43), which gains set at :meth:`reset` read."""
        return mass_matrix(self.model, q)

    @abstractmethod
    def torque(self, q, qd, qdd, q_des, qd_des, qdd_des) -> np.ndarray:
        """The torque for one control period from the measured (q, q̇, q̈) (q̈ only meaningful when
        ``needs_acceleration``) and the desired (q_des, q̇_des, q̈_des); see the class docstring."""

    @abstractmethod
    def error_gains(self, q0) -> tuple[np.ndarray, np.ndarray]:
        """(K_p, K_v) per joint of the error dynamics ë + K_v ė + K_p e = 0 this controller imposes when its
        model is exact, near q0 (see :func:`check_loop`)."""

    def reset(self, q0, qd0) -> None:
        """Before a run, at the initial state: clear the last torque (subclasses also reset estimates and fix
        gains that depend on 𝓜(q0))."""
        self.demand[:] = 0.0
        self.tau[:] = 0.0
        self.saturated[:] = False

    def reserve(self, periods: int) -> None:
        """Before the compiled loop runs ``periods`` more periods: a law that records something of its own every
        period (the full-vector laws' estimate history) makes room for it; nothing here."""

    def _vectors(self, q, qd, q_des, qd_des, qdd_des) -> tuple:
        """The inputs of :meth:`torque` as float64 arrays; a SoarobotError names the first that is not a vector
        of n real numbers. Their finiteness is checked inside the compiled step, where it costs nothing. Written
        out argument by argument, because this runs every control period and a loop over them is slower."""
        s = self._shape
        f8 = _F8
        try:
            if q.dtype is f8 and qd.dtype is f8 and q_des.dtype is f8 and qd_des.dtype is f8 and qdd_des.dtype is f8:
                a, b, c, d, e = (
                    _asarray(q, _F64, "C"),
                    _asarray(qd, _F64, "C"),
                    _asarray(q_des, _F64, "C"),
                    _asarray(qd_des, _F64, "C"),
                    _asarray(qdd_des, _F64, "C"),
                )
                if (
                    a.shape == s
                    and b.shape == s
                    and c.shape == s
                    and d.shape == s
                    and e.shape == s
                    and type(q) is _nd
                    and type(qd) is _nd
                    and type(q_des) is _nd
                    and type(qd_des) is _nd
                    and type(qdd_des) is _nd
                ):
                    return a, b, c, d, e
        except AttributeError:  # not arrays
            pass
        # soarobot.foundation.checks converts them (lists, other dtypes, strided), and refuses what is not n real numbers
        # (strings, complex, masked arrays), naming it
        return tuple(
            np.array(as_vector(x, self.n, name))
            for x, name in zip(
                (q, qd, q_des, qd_des, qdd_des), ("measured q", "measured qd", "q_des", "qd_des", "qdd_des")
            )
        )

    def inputs(self, q, qd, q_des, qd_des, qdd_des) -> tuple:
        """The inputs of :meth:`torque` (measured q, q̇ and desired q, q̇, q̈) as float64 arrays of n numbers,
        in that order; a :class:`~soarobot.foundation.errors.SoarobotError` names the first that is not a
        vector of n real numbers. Their finiteness is not checked here: :meth:`finish` checks the result."""
        return self._vectors(q, qd, q_des, qd_des, qdd_des)

    def finish(self, q=None, qd=None, qdd=None) -> np.ndarray:
        """The end of :meth:`torque`: ``demand`` (which the law has filled) saturated at ``limits`` into
        ``tau`` and the per-joint flags ``saturated``, and ``tau`` returned. A demand that is not finite is
        refused with a :class:`~soarobot.foundation.errors.SoarobotError`, naming the measured input (``q``,
        ``qd``, ``qdd``, when given) that is not finite, else the law's reference or gain."""
        if not saturate(self.demand, self.limits, self.tau, self.saturated):
            self._refuse(q, qd, qdd)
        return self.tau

    def _finish(self, ok: bool, q, qd, qdd=None) -> np.ndarray:
        """End of :meth:`torque`: ``demand`` saturated at ``limits`` into ``tau`` and ``saturated``, and
        ``tau`` returned; with ``ok`` False, the error naming the first input that is not finite."""
        if not ok:
            self._refuse(q, qd, qdd)
        saturate(self.demand, self.limits, self.tau, self.saturated)
        return self.tau

    def _stepped(self, ok: bool, q, qd, qdd=None) -> np.ndarray:
        """:meth:`_finish` after a built-in compiled step, which saturates itself."""
        if not ok:
            self._refuse(q, qd, qdd)
        return self.tau

    def _refuse(self, q, qd, qdd) -> None:
        for a, name in ((q, "measured q"), (qd, "measured qd"), (qdd, "measured qdd")):
            if a is not None:
                as_vector(a, self.n, name)
        raise SoarobotError(f"{self.name} controller: a reference or gain is not finite")

    def config(self) -> dict:
        """The resolved parameters, JSON-ready."""
        return {
            "type": self.name,
            "dt": self.dt,
            "model": self.model.name,
            "model_masses": self.model.masses.tolist(),
            "effort_limits": self.limits.tolist(),
        }


class MassAdaptive(Controller):
    """Shared parts of the adaptive controllers on link masses: the adaptation gain Γ (``gamma``, per link), the
    bounds of the projection, the estimate ``m_hat`` and the policy while the torque is clipped (``saturation``,
    one of :data:`SATURATION`, kept as its code), which start as :meth:`adaptation` for the law's state."""

    def __init__(self, model, gamma, m_min, m_max, dt, gravity, saturation="none"):
        super().__init__(model, dt, gravity)
        m0 = model.masses
        self.saturation = saturation
        self._adapted = dict(
            gamma=gain(gamma, self.n, "gamma"),
            m_min=gain(0.1 * m0 if m_min is None else m_min, self.n, "m_min"),
            m_max=gain(10.0 * m0 if m_max is None else m_max, self.n, "m_max"),
            m_hat=np.array(m0, dtype=np.float64),
            saturation=saturation_policy(saturation),
        )
        lo, hi = self._adapted["m_min"], self._adapted["m_max"]
        bad = np.flatnonzero(lo >= hi)
        if bad.size:
            k = int(bad[0])
            raise SoarobotError(f"link {model.link_names[k + 1]!r}: m_min {lo[k]} must be below m_max {hi[k]}")

    def adaptation(self) -> dict:
        """Γ, the bounds and m̂ as the law's state fields (``gamma``, ``m_min``, ``m_max``, ``m_hat``)."""
        return self._adapted

    @property
    def phi_hat(self) -> np.ndarray:
        return self.state.m_hat

    @property
    def gamma(self) -> np.ndarray:
        return self.state.gamma.copy()

    def reset(self, q0, qd0) -> None:
        super().reset(q0, qd0)
        s = self.state
        s.m_hat[:] = np.clip(self.model.masses, s.m_min, s.m_max)

    def config(self) -> dict:
        s = self.state
        return {
            **super().config(),
            "gamma": s.gamma.tolist(),
            "m_min": s.m_min.tolist(),
            "m_max": s.m_max.tolist(),
            "saturation": self.saturation,
        }


class SlidingGains:
    """Slotine–Li's gains for a law whose state has ``lam`` and ``KD``: K_D = Λ · diag(𝓜̂(q0)) set at reset
    unless given (``KD``), and the error dynamics near q0 for :func:`check_loop`."""

    def _sliding_gains(self, KD) -> None:
        self._KD_given = None if KD is None else gain(KD, self.n, "KD")

    @property
    def KD(self) -> np.ndarray:
        return self.state.KD.copy()

    def _kd(self, d: np.ndarray) -> np.ndarray:
        return self._KD_given if self._KD_given is not None else self.state.lam * d

    def reset(self, q0, qd0) -> None:
        super().reset(q0, qd0)
        self.state.KD[:] = self._kd(np.diag(self.model_mass_matrix(q0)))

    def error_gains(self, q0):
        """With q̈ = q̈_r + K_D s / m (joint inertia m = diag 𝓜̂(q0)), s = ė + Λe: ë + (Λ + K_D/m) ė + (Λ K_D/m) e = 0."""
        d = np.diag(self.model_mass_matrix(q0))
        kd = self._kd(d) / d
        lam = self.state.lam
        return lam * kd, lam + kd

    def config(self) -> dict:
        return {
            **super().config(),
            "lam": self.state.lam.tolist(),
            "KD": self.state.KD.tolist(),
            "KD_rule": "given" if self._KD_given is not None else "lam * diag(M_model(q0))",
        }


# ---------------------------------------------------------------------------------------------------------
# stability of the sampled loop
# ---------------------------------------------------------------------------------------------------------
# A spectral radius at or above this (the error grows by 1 % or more every period) is refused before a run
# unless the caller insists; between 1 and this a run only warns.
CLEARLY_UNSTABLE = 1.01


def loop_poles(Kp, Kv, dt: float) -> np.ndarray:
    """The two poles per joint (n, 2), complex, of the error dynamics ë + K_v ė + K_p e = 0 closed through a
    zero-order hold at period dt.

    Between samples the plant sees the constant acceleration u_k = −K_p e_k − K_v ė_k, so x = (e, ė) obeys
    x_{k+1} = A x_k + B u_k with A = [[1, dt], [0, 1]], B = [dt²/2, dt]. The closed-loop matrix
    A − B[K_p K_v] has the characteristic polynomial z² − (2 − K_v dt − K_p dt²/2) z + (1 − K_v dt + K_p dt²/2).
    """
    Kp, Kv = np.atleast_1d(np.asarray(Kp, dtype=np.float64)), np.atleast_1d(np.asarray(Kv, dtype=np.float64))
    dt = float(dt)
    a1 = -(2.0 - Kv * dt - 0.5 * Kp * dt * dt)
    a0 = 1.0 - Kv * dt + 0.5 * Kp * dt * dt
    root = np.sqrt((a1 * a1 - 4.0 * a0).astype(np.complex128))
    return np.stack([(-a1 + root) / 2.0, (-a1 - root) / 2.0], axis=-1)


def check_loop(controller: Controller, q0) -> dict:
    """Is ``controller``'s loop stable at its control period? JSON-ready answer.

    Criterion: with the model exact, each joint's error obeys ë + K_v ė + K_p e = 0 (computed torque and
    Craig's law: their K_p, K_v; PD + gravity: K_p/m, K_d/m; Slotine–Li: Λ K_D/m, Λ + K_D/m, with m the
    joint's inertia diag 𝓜̂(q0), a decoupled approximation). Sampled with a zero-order hold at dt, its poles
    are :func:`loop_poles`; the loop is stable when every pole lies inside the unit circle, which by Jury's
    conditions (|a₀| < 1, |a₁| < 1 + a₀) is 0 < K_p dt²/2 < K_v dt < 2. A model with masses ×k multiplies
    the gains the plant feels by about k, so a heavy model needs more margin than this check shows.

    Returns ``{"dt", "Kp", "Kv", "spectral_radius" (per joint), "max_spectral_radius", "status", "message"}``
    with ``status`` "stable", "unstable" (radius ≥ 1) or "clearly unstable" (radius ≥ CLEARLY_UNSTABLE, or
    gains so large that the poles overflow).
    """
    with np.errstate(all="ignore"):  # absurd gains overflow: a radius that is not finite is clearly unstable
        Kp, Kv = controller.error_gains(as_vector(q0, controller.n, "q0"))
        rho = np.abs(loop_poles(Kp, Kv, controller.dt)).max(axis=1)
    rho = np.where(np.isfinite(rho), rho, np.inf)
    worst = int(np.argmax(rho))
    r = float(rho[worst])
    status = "stable" if r < 1.0 else "clearly unstable" if r >= CLEARLY_UNSTABLE else "unstable"
    message = None
    if status != "stable":
        joint = controller.model.joint_names[worst]
        message = (
            f"{controller.name} loop is {status} at control period {controller.dt:g} s: joint {joint!r} "
            f"with error gains Kp = {Kp[worst]:.4g}, Kv = {Kv[worst]:.4g} has discrete poles of modulus "
            f"{r:.4g} (≥ 1; stable needs Kp·h²/2 < Kv·h < 2, here Kp·h²/2 = "
            f"{0.5 * Kp[worst] * controller.dt**2:.4g}, Kv·h = {Kv[worst] * controller.dt:.4g})"
        )
    return {
        "dt": controller.dt,
        "Kp": Kp.tolist(),
        "Kv": Kv.tolist(),
        "spectral_radius": rho.tolist(),
        "max_spectral_radius": r,
        "status": status,
        "message": message,
    }
