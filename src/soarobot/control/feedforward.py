"""Friction feed-forward around any controller (ours, for issue 29: a model identified with its friction used
as such): τ = τ_law + F_v ⊙ q̇_des + F_c ⊙ tanh(q̇_des / v_s), saturated at the law's effort limits; the law
itself then runs on its model without joint damping.

Both terms use the desired velocity, not the measured one, so the friction compensation is a pure
feed-forward and cannot change the loop's stability. The built-in laws' own term, damping ⊙ q̇ with the measured
q̇, is positive velocity feedback that only the plant's own damping cancels: with the IRB 6620's identified
wrist (viscous friction of joint 6 identified 80 % too high, 1.38 against 0.77 N·m·s/rad, on a link whose
inertia about the axis is 0.014 kg·m², so that K_v·M₆₆ = 0.29 N·m·s/rad), the excess of 0.61 N·m·s/rad exceeds
the outer loop's damping and joint 6 spun off (measured: 5.7 rad RMS error) once the Coulomb friction no longer
held it. The measured q̇ would also flip the Coulomb sign with every small tracking error near a reversal and
chatter at the control rate (Armstrong-Hélouvry, Dupont & Canudas de Wit 1994 discuss both choices).
``tanh`` with the smoothing speed v_s = SMOOTHING (ours: 0.01 rad/s, a hundredth of a typical joint's speed in
the excitation) makes the torque continuous through a reversal.

The wrapper is not a built-in law, so a run with it takes the Python loop of :func:`soarobot.simulation.simulator.simulate`.
"""

from __future__ import annotations

import numpy as np

from . import Controller, make_controller
from ..foundation.errors import SoarobotError

SMOOTHING = 0.01  # rad/s (m/s for a prismatic joint)


class FrictionFeedForward(Controller):
    """``inner``'s torque plus the feed-forward of viscous ``damping`` (N·m·s/rad per joint) and Coulomb
    ``friction`` (N·m per joint), both ≥ 0, from the desired velocity. ``inner``'s model should have no damping
    (module docstring)."""

    def __init__(self, inner: Controller, damping, friction, smoothing: float = SMOOTHING):
        super().__init__(inner.model, inner.dt)
        d, f = (np.asarray(x, dtype=np.float64).reshape(-1) for x in (damping, friction))
        for name, x, given in (("damping", d, damping), ("friction", f, friction)):
            if x.shape != (inner.n,) or not (np.isfinite(x).all() and (x >= 0).all()):
                raise SoarobotError(
                    f"friction feed-forward: {name} must be {inner.n} finite numbers ≥ 0, got "
                    f"{np.asarray(given).tolist()}"
                )
        if not (np.isfinite(smoothing) and smoothing > 0):
            raise SoarobotError(f"friction feed-forward: smoothing must be > 0 rad/s, got {smoothing}")
        self.inner, self.damping, self.friction, self.smoothing = inner, d, f, float(smoothing)
        self.name = f"{inner.name}+friction"
        self.needs_acceleration = inner.needs_acceleration
        self.limits = inner.limits

    @property
    def phi_hat(self):
        return self.inner.phi_hat

    def error_gains(self, q0):
        return self.inner.error_gains(q0)

    def reset(self, q0, qd0) -> None:
        super().reset(q0, qd0)
        self.inner.reset(q0, qd0)

    def torque(self, q, qd, qdd, q_des, qd_des, qdd_des) -> np.ndarray:
        self.inner.torque(q, qd, qdd, q_des, qd_des, qdd_des)
        v = np.asarray(qd_des, dtype=np.float64)
        np.add(self.inner.demand, self.damping * v + self.friction * np.tanh(v / self.smoothing), out=self.demand)
        return self._finish(True, q, qd, qdd)

    def config(self) -> dict:
        return {
            **self.inner.config(),
            "friction_feedforward": {
                "damping": self.damping.tolist(),
                "friction": self.friction.tolist(),
                "smoothing": self.smoothing,
            },
        }


MODES = ("none", "viscous", "full")


def controller_with_friction(name: str, model, mode: str = "viscous", **params) -> Controller:
    """The controller ``name`` (soarobot.control.make_controller, with ``params``) on ``model``, its joint
    friction used as ``mode`` says: "none" zeroes the model's damping and Coulomb friction; "viscous" leaves the
    law's own damping ⊙ q̇ term (the built-in behaviour); "full" runs the law without damping inside a
    :class:`FrictionFeedForward` of the model's damping and Coulomb friction."""
    if mode not in MODES:
        raise SoarobotError(f"friction feed-forward must be one of {list(MODES)}, got {mode!r}")
    zero = np.zeros(model.dof)
    if mode == "none":
        return make_controller(name, model.replace(damping=zero, friction=zero), **params)
    if mode == "viscous":
        return make_controller(name, model, **params)
    return FrictionFeedForward(
        make_controller(name, model.replace(damping=zero), **params), model.damping, model.friction
    )
