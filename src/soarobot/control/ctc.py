"""Computed torque with a PD outer loop (thesis §4.3.1, eq. 4.13): τ = 𝓜̂(q)(q̈_des + K_v ė + K_p e) + Ĉ(q, q̇)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from ..foundation._numba import njit

from ..model.chain import SerialChain
from ..recursions.dynamics import RneaData
from ..recursions.dynamics import rnea_data as _rnea_data
from ..recursions.dynamics import rnea_in as _rnea_in
from .base import law_entries, Controller, gain, outer_loop, saturate


class State(NamedTuple):
    """Computed torque's arrays, the controller's own (not copies)."""

    model: np.ndarray  # the model believed in (kinematics.compiled_model, gravity included)
    Kp: np.ndarray  # position gain K_p, 1/s²
    Kv: np.ndarray  # velocity gain K_v, 1/s
    limits: np.ndarray  # effort limits the demand is saturated at
    demand: np.ndarray  # out: the unsaturated torque
    tau: np.ndarray  # out: the saturated torque
    saturated: np.ndarray  # out: per-joint saturation flags


class Work(NamedTuple):
    v: np.ndarray  # the outer loop's acceleration q̈_des + K_v ė + K_p e
    rd: RneaData  # the Newton–Euler workspace


@njit(cache=True)
def work(s):
    """The work arrays of :func:`step`, made once per stretch of the compiled loop."""
    n = s.Kp.shape[0]
    return Work(np.empty(n), _rnea_data(n))


@njit(cache=True, inline="always")
def step(s, w, q, qd, qdd, q_des, qd_des, qdd_des):
    """Eq. 4.13 as one Newton–Euler pass at q̈ = v = q̈_des + K_v ė + K_p e, then the saturation. False when a
    measured input, or the torque, is not finite."""
    outer_loop(s.Kp, s.Kv, q, qd, q_des, qd_des, qdd_des, w.v)
    if not _rnea_in(s.model, w.rd, q, qd, w.v, s.demand):
        return False
    return saturate(s.demand, s.limits, s.tau, s.saturated)


Held, HeldType, hold, python_step = law_entries(__name__)


class ComputedTorque(Controller):
    """Computed torque with a PD outer loop, eq. 4.13: τ = 𝓜̂(q)(q̈_des + K_v ė + K_p e) + Ĉ(q, q̇).

    Defaults K_p = 100, K_v = 20 (thesis §6.4): with the exact model every joint's error obeys
    ë + 20ė + 100e = 0, a critically damped pair of poles at −10 rad/s (eq. 4.21).
    """

    name = "ctc"
    compile_seconds = 8  # the first run's compile of its loop with an empty cache (soarobot.simulation.loop)

    def __init__(self, model: SerialChain, Kp=100.0, Kv=20.0, dt: float = 1e-3, gravity=None):
        super().__init__(model, dt, gravity)
        self.state = State(
            self.compiled,
            gain(Kp, self.n, "Kp"),
            gain(Kv, self.n, "Kv"),
            self.limits,
            self.demand,
            self.tau,
            self.saturated,
        )

    def error_gains(self, q0):
        return self.state.Kp.copy(), self.state.Kv.copy()

    def torque(self, q, qd, qdd, q_des, qd_des, qdd_des) -> np.ndarray:
        q, qd, q_des, qd_des, qdd_des = self._vectors(q, qd, q_des, qd_des, qdd_des)
        return self._stepped(python_step(self._held or self._hold(hold), q, qd, q, q_des, qd_des, qdd_des), q, qd)

    def config(self) -> dict:
        return {**super().config(), "Kp": self.state.Kp.tolist(), "Kv": self.state.Kv.tolist()}


CONTROLLER = ComputedTorque
