"""PD plus gravity compensation, the baseline: τ = K_p e + K_d ė + ĝ(q)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from ..foundation._numba import njit

from ..foundation._numba import finite as _finite
from ..model.chain import SerialChain
from ..recursions.dynamics import RneaData, mass_matrix
from ..recursions.dynamics import rnea_data as _rnea_data
from ..recursions.dynamics import rnea_in as _rnea_in
from ..foundation.errors import SoarobotError
from .base import law_entries, Controller, gain, saturate


class State(NamedTuple):
    """PD + gravity's arrays, the controller's own (not copies)."""

    model: np.ndarray  # the model believed in (kinematics.compiled_model, gravity included)
    Kp: np.ndarray  # proportional gain, N·m/rad (set at reset)
    Kd: np.ndarray  # derivative gain, N·m·s/rad (set at reset)
    limits: np.ndarray  # effort limits the demand is saturated at
    demand: np.ndarray  # out: the unsaturated torque
    tau: np.ndarray  # out: the saturated torque
    saturated: np.ndarray  # out: per-joint saturation flags


class Work(NamedTuple):
    zero: np.ndarray  # n zeros (only read): the Newton–Euler pass at rest
    rd: RneaData  # the Newton–Euler workspace


@njit(cache=True)
def work(s):
    """The work arrays of :func:`step`, made once per stretch of the compiled loop."""
    n = s.Kp.shape[0]
    return Work(np.zeros(n), _rnea_data(n))


@njit(cache=True, inline="always")
def step(s, w, q, qd, qdd, q_des, qd_des, qdd_des):
    """τ = K_p e + K_d ė + g(q), g by a Newton–Euler pass at rest, then the saturation."""
    if not (
        _finite(qd) and _finite(q_des) and _finite(qd_des) and _rnea_in(s.model, w.rd, q, w.zero, w.zero, s.demand)
    ):
        return False
    for i in range(q.shape[0]):
        s.demand[i] += s.Kp[i] * (q_des[i] - q[i]) + s.Kd[i] * (qd_des[i] - qd[i])
    return saturate(s.demand, s.limits, s.tau, s.saturated)


Held, HeldType, hold, python_step = law_entries(__name__)


class PDGravity(Controller):
    """PD plus gravity compensation, the baseline: τ = K_p e + K_d ė + ĝ(q).

    Defaults (set at :meth:`reset`): K_p = ω² · diag(𝓜̂(q0)) and K_d = 2ω · diag(𝓜̂(q0)) with ω = 10 rad/s,
    so each joint, seen alone with its inertia at q0, has the computed-torque loop's critically damped poles.
    Explicit ``Kp``/``Kd`` (N·m/rad, N·m·s/rad) replace them.
    """

    name = "pdg"
    compile_seconds = 8  # the first run's compile of its loop with an empty cache (soarobot.simulation.loop)

    def __init__(self, model: SerialChain, Kp=None, Kd=None, omega: float = 10.0, dt: float = 1e-3, gravity=None):
        super().__init__(model, dt, gravity)
        if not (math.isfinite(omega) and omega > 0):
            raise SoarobotError(f"omega must be a finite number > 0 rad/s, got {omega}")
        self.omega = float(omega)
        self._given = (None if Kp is None else gain(Kp, self.n, "Kp"), None if Kd is None else gain(Kd, self.n, "Kd"))
        self.state = State(
            self.compiled, np.zeros(self.n), np.zeros(self.n), self.limits, self.demand, self.tau, self.saturated
        )

    def _gains(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (
            self._given[0] if self._given[0] is not None else self.omega**2 * d,
            self._given[1] if self._given[1] is not None else 2 * self.omega * d,
        )

    def reset(self, q0, qd0) -> None:
        super().reset(q0, qd0)
        self.state.Kp[:], self.state.Kd[:] = self._gains(np.diag(mass_matrix(self.model, q0)))

    def error_gains(self, q0):
        """Each joint alone with its inertia m = diag 𝓜̂(q0): m ë + K_d ė + K_p e = 0."""
        d = np.diag(mass_matrix(self.model, q0))
        kp, kd = self._gains(d)
        return kp / d, kd / d

    def torque(self, q, qd, qdd, q_des, qd_des, qdd_des) -> np.ndarray:
        q, qd, q_des, qd_des, qdd_des = self._vectors(q, qd, q_des, qd_des, qdd_des)
        return self._stepped(python_step(self._held or self._hold(hold), q, qd, q, q_des, qd_des, q), q, qd)

    def config(self) -> dict:
        return {**super().config(), "Kp": self.state.Kp.tolist(), "Kd": self.state.Kd.tolist(), "omega": self.omega}


CONTROLLER = PDGravity
