"""Slotine–Li adaptive control (Slotine & Li 1987; beyond the thesis) estimating the link masses: no q̈ needed."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from ..foundation._numba import njit

from ..model.chain import SerialChain
from ..recursions.dynamics import mass_regressor_kernel as _mass_regressor
from .base import (
    clipped,
    gain,
    gradient_step,
    project_masses,
    projected_step,
    saturate,
    sliding,
    sliding_torque,
    law_entries,
    MassAdaptive,
    NONE,
    PROJECT,
    SlidingGains,
)


class State(NamedTuple):
    """Slotine–Li's arrays, the controller's own (not copies)."""

    model: np.ndarray  # the model believed in (kinematics.compiled_model, gravity included)
    lam: np.ndarray  # Λ of the sliding variable s = ė + Λe, 1/s
    KD: np.ndarray  # K_D, N·m·s/rad (set at reset)
    gamma: np.ndarray  # adaptation gain Γ, per link
    m_min: np.ndarray  # projection bounds on m_hat
    m_max: np.ndarray
    dt: float  # the control period (s)
    saturation: int  # the policy while the torque is clipped: base.NONE, FREEZE or PROJECT (base.SATURATION)
    m_hat: np.ndarray  # the link-mass estimates, updated in place
    limits: np.ndarray  # effort limits the demand is saturated at
    demand: np.ndarray  # out: the unsaturated torque
    tau: np.ndarray  # out: the saturated torque
    saturated: np.ndarray  # out: per-joint saturation flags


class Work(NamedTuple):
    rows: np.ndarray  # (3, n): q̇_r, q̈_r, s
    Y: np.ndarray  # the regressor Y(q, q̇, q̇_r, q̈_r) (n, n)
    E: np.ndarray  # (n, n): the projection's orthonormal constraint rows (base.projected_step)
    u: np.ndarray  # (n,): the projected update
    active: np.ndarray  # (n,) bool: the projection's active constraints


@njit(cache=True)
def work(s):
    """The work arrays of :func:`step`, made once per stretch of the compiled loop."""
    n = s.lam.shape[0]
    return Work(np.empty((3, n)), np.empty((n, n)), np.empty((n, n)), np.empty(n), np.zeros(n, dtype=np.bool_))


@njit(cache=True, inline="always")
def step(s, w, q, qd, qdd, q_des, qd_des, qdd_des):
    """s = ė + Λe, q̇_r = q̇_des + Λe, q̈_r = q̈_des + Λė, m̂ ← Π(m̂ + dt Γ Yᵀ s), then
    τ = Y(q, q̇, q̇_r, q̈_r) m̂ + K_D s + armature ⊙ q̈_r + damping ⊙ q̇, saturated.

    After a period whose torque was clipped (``s.saturated`` still holds its flags), ``s.saturation`` FREEZE
    skips the update and PROJECT takes it projected (:func:`~soarobot.control.base.projected_step`) with
    D = Y, the demand's own sensitivity to m̂: it raises no clipped joint's demand this period."""
    sliding(s.lam, q, qd, q_des, qd_des, qdd_des, w.rows)
    if not _mass_regressor(s.model, q, qd, w.rows[0], w.rows[1], w.Y):
        return False
    if s.saturation == NONE or not clipped(s.saturated):
        gradient_step(w.Y, w.rows[2], s.gamma, s.dt, s.m_hat)
        project_masses(s.m_hat, s.m_min, s.m_max)
    elif s.saturation == PROJECT:
        projected_step(w.Y, w.rows[2], s.gamma, s.dt, s.m_hat, w.Y, s.saturated, s.tau, w.E, w.u, w.active)
        project_masses(s.m_hat, s.m_min, s.m_max)
    sliding_torque(s.model, s.KD, w.rows, qd, w.Y, s.m_hat, s.demand)
    return saturate(s.demand, s.limits, s.tau, s.saturated)


Held, HeldType, hold, python_step = law_entries(__name__)


class SlotineLi(SlidingGains, MassAdaptive):
    """Slotine–Li adaptive control (Slotine & Li 1987; beyond the thesis): no q̈ needed.

    s = ė + Λe, q̇_r = q̇_des + Λe, τ = Y(q, q̇, q̇_r, q̈_r) m̂ + K_D s, m̂̇ = Γ Yᵀ s, with Y the SOA mass
    regressor built with a C for which 𝓜̇ − 2C is skew-symmetric, and the same projection as Craig's law.

    ``saturation`` (default "none", the law as published) says what the estimates do after a period whose
    torque was clipped at the effort limits: "none" adapt as always; "freeze" not at all (the error that
    period left is the clipped torque's, which the update would read as a model error and wind up on); "project"
    only along directions that do not raise a clipped joint's demand, in Γ's metric (Ioannou & Sun 1996's
    gradient projection; :func:`~soarobot.control.base.projected_step`). Slotine–Li has no integrator
    besides the estimates, so this is its whole anti-windup.

    Defaults: Λ = 10 rad/s and K_D = Λ · diag(𝓜̂(q0)) set at :meth:`reset`. With the exact model the loop is
    𝓜ṡ + (C + K_D)s = 0 and ė + Λe = s, so near q0 both s and e decay at about 10 rad/s: the same double pole
    at −10 rad/s as computed torque with K_p = 100, K_v = 20. Γ = 500 per link, as for Craig's law.
    ``KD`` given explicitly (N·m·s/rad per joint) replaces the 𝓜̂(q0)-based default.
    """

    name = "slotine-li"
    # the first run's compile of its loop with an empty cache (soarobot.simulation.loop): 8.9 s and 12.7 s
    # measured on the same 2-core machine on two days
    compile_seconds = 15

    def __init__(
        self,
        model: SerialChain,
        lam=10.0,
        KD=None,
        gamma=500.0,
        *,
        m_min=None,
        m_max=None,
        saturation: str = "none",
        dt: float = 1e-3,
        gravity=None,
    ):
        super().__init__(model, gamma, m_min, m_max, dt, gravity, saturation)
        self._sliding_gains(KD)
        self.state = State(
            self.compiled,
            gain(lam, self.n, "lam"),
            np.zeros(self.n),
            dt=self.dt,
            limits=self.limits,
            demand=self.demand,
            tau=self.tau,
            saturated=self.saturated,
            **self.adaptation(),
        )

    def torque(self, q, qd, qdd, q_des, qd_des, qdd_des) -> np.ndarray:
        q, qd, q_des, qd_des, qdd_des = self._vectors(q, qd, q_des, qd_des, qdd_des)
        return self._stepped(python_step(self._held or self._hold(hold), q, qd, q, q_des, qd_des, qdd_des), q, qd)


CONTROLLER = SlotineLi
