"""Slotine–Li's passivity-based law without adaptation (Slotine & Li 1987, eq. 9 with the parameters fixed; beyond
the thesis): τ = 𝓜̂(q) q̈_r + Ĉ(q, q̇) q̇_r + ĝ(q) + K_D s, s = ė + Λe, q̇_r = q̇_des + Λe.

With the model exact the closed loop is 𝓜ṡ + (C + K_D)s = 0 (C with 𝓜̇ − 2C skew-symmetric, so V = ½ sᵀ𝓜s
decreases) and ė + Λe = s: the error goes to zero without the cancellation of computed torque and without q̈.
It is Slotine–Li's adaptive law (:mod:`soarobot.control.slotine_li`) with the estimate held at the model's masses.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from ..foundation._numba import njit

from ..model.chain import SerialChain
from ..recursions.dynamics import mass_regressor_kernel as _mass_regressor
from .base import law_entries, Controller, SlidingGains, gain, saturate, sliding, sliding_torque
from .slotine_li import Work, work  # noqa: F401 - the same work arrays (q̇_r, q̈_r, s; Y), made by the same function


class State(NamedTuple):
    """The law's arrays, the controller's own (not copies)."""

    model: np.ndarray  # the model believed in (kinematics.compiled_model, gravity included)
    lam: np.ndarray  # Λ of s = ė + Λe, 1/s
    KD: np.ndarray  # K_D, N·m·s/rad (set at reset)
    masses: np.ndarray  # the model's link masses, which the mass regressor multiplies
    limits: np.ndarray  # effort limits the demand is saturated at
    demand: np.ndarray  # out: the unsaturated torque
    tau: np.ndarray  # out: the saturated torque
    saturated: np.ndarray  # out: per-joint saturation flags


@njit(cache=True, inline="always")
def step(s, w, q, qd, qdd, q_des, qd_des, qdd_des):
    """τ = Y(q, q̇, q̇_r, q̈_r) m + K_D s + armature ⊙ q̈_r + damping ⊙ q̇ (Y m = 𝓜 q̈_r + C q̇_r + g, eq. 5.1 with
    Slotine–Li's C), saturated."""
    sliding(s.lam, q, qd, q_des, qd_des, qdd_des, w.rows)
    if not _mass_regressor(s.model, q, qd, w.rows[0], w.rows[1], w.Y):
        return False
    sliding_torque(s.model, s.KD, w.rows, qd, w.Y, s.masses, s.demand)
    return saturate(s.demand, s.limits, s.tau, s.saturated)


Held, HeldType, hold, python_step = law_entries(__name__)


class Passivity(SlidingGains, Controller):
    """Slotine–Li's passivity-based law with fixed parameters (module docstring): no q̈, no estimate.

    Defaults as :class:`~soarobot.control.slotine_li.SlotineLi`'s: Λ = 10 rad/s and K_D = Λ · diag(𝓜̂(q0)) set at
    :meth:`reset` (``KD`` given, N·m·s/rad per joint, replaces it), so near q0 the error decays at about 10 rad/s.
    """

    name = "passivity"
    compile_seconds = 10  # the first run's compile of its loop with an empty cache (soarobot.simulation.loop)

    def __init__(self, model: SerialChain, lam=10.0, KD=None, dt: float = 1e-3, gravity=None):
        super().__init__(model, dt, gravity)
        self._sliding_gains(KD)
        self.state = State(
            self.compiled,
            gain(lam, self.n, "lam"),
            np.zeros(self.n),
            np.array(model.masses, dtype=np.float64),
            self.limits,
            self.demand,
            self.tau,
            self.saturated,
        )

    def torque(self, q, qd, qdd, q_des, qd_des, qdd_des) -> np.ndarray:
        q, qd, q_des, qd_des, qdd_des = self._vectors(q, qd, q_des, qd_des, qdd_des)
        return self._stepped(python_step(self._held or self._hold(hold), q, qd, q, q_des, qd_des, qdd_des), q, qd)


CONTROLLER = Passivity
