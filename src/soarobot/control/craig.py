"""Craig's adaptive computed torque (Craig 1985; thesis eqs. 5.24–5.25) estimating the link masses, with the SOA
mass regressor (eq. 5.1) or the thesis's rank-one regressor (eq. 5.27)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from ..foundation._numba import njit

from ..foundation._numba import finite as _finite
from ..model.chain import SerialChain
from ..foundation.checks import as_vector
from ..recursions.dynamics import CrbaData, RneaData
from ..recursions.dynamics import crba_data as _crba_data
from ..recursions.dynamics import crba_in as _crba_in
from ..recursions.dynamics import mass_regressor_kernel as _mass_regressor
from ..recursions.dynamics import rnea_data as _rnea_data
from ..recursions.dynamics import rnea_in as _rnea_in
from ..foundation.errors import SoarobotError
from ..recursions.kinematics import with_masses as _with_masses
from .base import (
    cholesky_solve,
    clipped,
    gain,
    gradient_step,
    outer_loop,
    project_masses,
    projected_step,
    saturate,
    FREEZE,
    law_entries,
    MassAdaptive,
    PROJECT,
)

_nd, _F8 = np.ndarray, np.dtype(np.float64)


class State(NamedTuple):
    """Craig's law's arrays and settings, the controller's own (not copies)."""

    model0: np.ndarray  # the model believed in, at its own masses (kinematics.compiled_model)
    model: np.ndarray  # model0 at the masses m_hat, which the law evaluates
    Kp: np.ndarray  # position gain K_p, 1/s²
    Kv: np.ndarray  # velocity gain K_v, 1/s
    gamma: np.ndarray  # adaptation gain Γ, per link
    m_min: np.ndarray  # projection bounds on m_hat
    m_max: np.ndarray
    P2: float  # Bᵀ P = [P₂ I, P₃ I] of eq. 5.29
    P3: float
    thesis: bool  # the thesis's rank-one regressor (eq. 5.27) instead of the SOA one
    dt: float  # the control period (s)
    saturation: int  # the policy while the torque is clipped: base.NONE, FREEZE or PROJECT (base.SATURATION)
    m_hat: np.ndarray  # the link-mass estimates, updated in place
    limits: np.ndarray  # effort limits the demand is saturated at
    demand: np.ndarray  # out: the unsaturated torque
    tau: np.ndarray  # out: the saturated torque
    saturated: np.ndarray  # out: per-joint saturation flags


class Work(NamedTuple):
    W: np.ndarray  # the regressor (n, n)
    M_hat: np.ndarray  # 𝓜̂(q) (n, n), then its Cholesky factor
    v: np.ndarray  # Bᵀ P ψ, then M̂⁻¹ of it, then the outer loop's acceleration
    rd: RneaData  # the Newton–Euler workspace
    cd: CrbaData  # the composite-rigid-body workspace
    D: np.ndarray  # (n, n): the demand's sensitivity to m̂ (policy "project")
    a: np.ndarray  # (n,): the outer loop's acceleration before the update (policy "project")
    E: np.ndarray  # (n, n): the projection's orthonormal constraint rows (base.projected_step)
    u: np.ndarray  # (n,): the projected update
    active: np.ndarray  # (n,) bool: the projection's active constraints


@njit(cache=True)
def work(s):
    """The work arrays of :func:`step`, made once per stretch of the compiled loop."""
    n = s.Kp.shape[0]
    return Work(
        np.empty((n, n)),
        np.empty((n, n)),
        np.empty(n),
        _rnea_data(n),
        _crba_data(n),
        np.empty((n, n)),
        np.empty(n),
        np.empty((n, n)),
        np.empty(n),
        np.zeros(n, dtype=np.bool_),
    )


@njit(cache=True, inline="always")
def step(s, w, q, qd, qdd, q_des, qd_des, qdd_des):
    """Update m̂ by eq. 5.25 (one explicit step of length dt, then the projection), then the torque of eq. 5.24
    with the new estimate; ``s.model`` holds ``s.model0`` at the masses m̂.

    m̂̇ = Γ Wᵀ(q, q̇, q̈) M̂⁻¹(q) Bᵀ P ψ with Bᵀ P ψ = P₂ e + P₃ ė (eq. 5.29). W is the SOA regressor (eq. 5.1),
    or with ``thesis`` the rank-one W = τ̂ m̂ᵀ/(m̂ᵀm̂) of eq. 5.27, τ̂ = the estimated model's torque at the
    measured q̈, so that W m̂ = M̂ q̈ + Ĉ (eq. 5.35) holds but the columns no longer separate the links.

    After a period whose torque was clipped (``s.saturated`` still holds its flags), ``s.saturation`` FREEZE
    skips the update (and the regressor, 𝓜̂ and its solve, which only it needs) and PROJECT takes it projected
    (:func:`~soarobot.control.base.projected_step`) with D = Y(q, q̇, q̇, q̈_des + K_v ė + K_p e), the SOA
    regressor at the outer loop's acceleration, which is ∂τ/∂m̂ of eq. 5.24's torque for either regressor.
    """
    v = w.v
    if not _finite(qdd):
        return False
    held = clipped(s.saturated)
    if not (held and s.saturation == FREEZE):
        if not _update(s, w, q, qd, qdd, q_des, qd_des, qdd_des, held and s.saturation == PROJECT):
            return False
    outer_loop(s.Kp, s.Kv, q, qd, q_des, qd_des, qdd_des, v)
    if not _rnea_in(s.model, w.rd, q, qd, v, s.demand):
        return False
    return saturate(s.demand, s.limits, s.tau, s.saturated)


@njit(cache=True, inline="always")
def _update(s, w, q, qd, qdd, q_des, qd_des, qdd_des, project):
    """Eq. 5.25's step of m̂ (projected when ``project``, see :func:`step`), bounded, and m̂ into ``s.model``;
    False when the regressor's inputs are not finite."""
    n = q.shape[0]
    W, v, m_hat = w.W, w.v, s.m_hat
    if not _mass_regressor(s.model, q, qd, qd, qdd, W):
        return False
    if s.thesis:
        nrm = 0.0
        for k in range(n):
            nrm += m_hat[k] * m_hat[k]
        for i in range(n):
            x = 0.0
            for k in range(n):
                x += W[i, k] * m_hat[k]
            for k in range(n):
                W[i, k] = x * m_hat[k] / nrm
    _crba_in(s.model, w.cd, q, w.M_hat)
    for i in range(n):
        v[i] = s.P2 * (q_des[i] - q[i]) + s.P3 * (qd_des[i] - qd[i])
    cholesky_solve(w.M_hat, v)
    if project:
        outer_loop(s.Kp, s.Kv, q, qd, q_des, qd_des, qdd_des, w.a)
        _mass_regressor(s.model, q, qd, qd, w.a, w.D)
        projected_step(W, v, s.gamma, s.dt, m_hat, w.D, s.saturated, s.tau, w.E, w.u, w.active)
    else:
        gradient_step(W, v, s.gamma, s.dt, m_hat)
    project_masses(m_hat, s.m_min, s.m_max)
    _with_masses(s.model0, m_hat, s.model)
    return True


Held, HeldType, hold, python_step = law_entries(__name__)


class AdaptiveComputedTorque(MassAdaptive):
    """Craig's adaptive computed torque (Craig 1985; thesis eqs. 5.24–5.25) estimating the link masses.

    τ = 𝓜̂(q)(q̈_des + K_v ė + K_p e) + Ĉ(q, q̇) with the model at masses m̂, and m̂̇ = Γ Wᵀ M̂⁻¹ Bᵀ P ψ with
    P of eq. 5.29 (P₂ = 1/4, P₃ = 1/2, so Bᵀ P ψ = (e + 2ė)/4). Defaults K_p = 100, K_v = 20, Γ = 500·I
    (thesis §6.5). m̂ starts at the model's masses and is kept inside [m_min, m_max] (default 0.1× and 10×
    the model's masses), the parameter resetting of §5.3.4. The law needs the measured q̈.

    ``regressor="soa"`` (default) uses the SOA mass regressor, W·m = τ exactly (eq. 5.1); ``"thesis"`` uses
    the thesis's eq. 5.27, W = τ̂ m̂^# (see :func:`step`).

    ``saturation`` (default "none": the thesis's law, which adapts whatever the actuators did) says what m̂ does
    after a period whose torque was clipped at the effort limits: "freeze" no update (conditional updating:
    the error ψ that period produced is the clipped torque's, and eq. 5.25 would read it as a mass error and
    wind the estimates up, +450 %/+600 % of a link's mass on the study's sine-fast-x1.5); "project" only the
    part of the update that raises no clipped joint's demand, in Γ's metric (Ioannou & Sun 1996's gradient
    projection). Craig's law has no integrator besides m̂, so this is its whole anti-windup.
    """

    name = "act"
    needs_acceleration = True
    compile_seconds = 20  # the first run's compile of its loop with an empty cache (soarobot.simulation.loop)

    def __init__(
        self,
        model: SerialChain,
        Kp=100.0,
        Kv=20.0,
        gamma=500.0,
        *,
        regressor: str = "soa",
        m_min=None,
        m_max=None,
        saturation: str = "none",
        dt: float = 1e-3,
        gravity=None,
    ):
        super().__init__(model, gamma, m_min, m_max, dt, gravity, saturation)
        if regressor not in ("soa", "thesis"):
            raise SoarobotError(f"regressor must be 'soa' or 'thesis', got {regressor!r}")
        self.regressor = regressor
        if regressor == "thesis" and saturation == "project":
            # measured (2 s of the study's joint-sine-fast, masses ×1.5, SOA plant): the estimates ran to their
            # bounds, 13.8× and 0.15× the truth, and the joint error grew 25-fold against "none"
            raise SoarobotError(
                "saturation 'project' needs regressor 'soa': eq. 5.27's update moves m̂ only along "
                "Γ m̂ (every link by one factor), and the projection's directions leave that line, "
                "which the rank-one W then follows to the mass bounds; use 'freeze'"
            )
        # eq. 5.29: P = ¼ [[(2k_p + k_v) I, I], [I, 2 I]]; only Bᵀ P = [P₂ I, P₃ I] enters the law
        self.P2, self.P3 = 0.25, 0.5
        self.state = State(
            self.compiled,
            self.compiled.copy(),
            gain(Kp, self.n, "Kp"),
            gain(Kv, self.n, "Kv"),
            P2=self.P2,
            P3=self.P3,
            thesis=regressor == "thesis",
            dt=self.dt,
            limits=self.limits,
            demand=self.demand,
            tau=self.tau,
            saturated=self.saturated,
            **self.adaptation(),
        )

    def error_gains(self, q0):
        return self.state.Kp.copy(), self.state.Kv.copy()

    def reset(self, q0, qd0) -> None:
        super().reset(q0, qd0)
        s = self.state
        s.model[:] = s.model0
        _with_masses(s.model0, s.m_hat, s.model)

    def torque(self, q, qd, qdd, q_des, qd_des, qdd_des) -> np.ndarray:
        q, qd, q_des, qd_des, qdd_des = self._vectors(q, qd, q_des, qd_des, qdd_des)
        if not (type(qdd) is _nd and qdd.dtype is _F8 and qdd.shape == self._shape and qdd.flags.c_contiguous):
            qdd = np.array(as_vector(qdd, self.n, "measured qdd"))
        return self._stepped(
            python_step(self._held or self._hold(hold), q, qd, qdd, q_des, qd_des, qdd_des), q, qd, qdd
        )

    def config(self) -> dict:
        return {
            **super().config(),
            "Kp": self.state.Kp.tolist(),
            "Kv": self.state.Kv.tolist(),
            "regressor": self.regressor,
            "P2": self.P2,
            "P3": self.P3,
        }


CONTROLLER = AdaptiveComputedTorque
