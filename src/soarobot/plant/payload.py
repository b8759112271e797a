"""A MuJoCo plant whose payload changes during the run: picked up, changed or dropped."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ..model.chain import SerialChain
from ..foundation.errors import SoarobotError

from .mujoco import MujocoPlant


@dataclass(frozen=True)
class PayloadEvent:
    """At ``time`` s the payload becomes ``payload`` (10 parameters in the tip frame), or is dropped (None)."""

    time: float
    payload: np.ndarray | None


def _quat(R: np.ndarray) -> np.ndarray:
    from ..recursions.export import rotation_to_quat

    return np.asarray(rotation_to_quat(R), float)


class PayloadPlant(MujocoPlant):
    """(issue 16; moved here from soarobot.plant.uncertainty) The MuJoCo plant of ``truth`` (its friction included) carrying ``payload`` from t = 0 (None: no payload),
    with ``events`` (a list of :class:`PayloadEvent` or (time, payload) pairs) that set, change or drop it.

    The MJCF is exported from ``truth`` into ``folder`` (:func:`soarobot.recursions.export.mjcf_for_chain`). An event
    rewrites the tip body's ``body_mass``, ``body_ipos``, ``body_iquat`` and ``body_inertia`` with the link and
    the payload merged (:func:`soarobot.recursions.regressors.with_payload`) before the first control period that starts at
    or after its time (:meth:`_before_period`). It runs in the reference Python loop (not a built-in
    plant class). ``true_payload`` is the payload carried now, ``payload_at(t)`` at time t."""

    kind = "mujoco"

    def __init__(self, truth: SerialChain, folder, payload=None, events=(), **kw):
        from ..recursions.export import mjcf_for_chain
        from .uncertainty import payload_parameters

        self.bare = truth
        self.payload0 = None if payload is None else payload_parameters(payload)
        evs = []
        for e in events:
            t, p = (e.time, e.payload) if isinstance(e, PayloadEvent) else e
            if not (math.isfinite(float(t)) and float(t) >= 0):
                raise SoarobotError(f"payload event time must be a finite number ≥ 0 s, got {t!r}")
            evs.append(PayloadEvent(float(t), None if p is None else payload_parameters(p)))
        self.events = sorted(evs, key=lambda e: e.time)
        os.makedirs(os.fspath(folder), exist_ok=True)
        super().__init__(truth, mjcf_for_chain(truth, folder, visuals=False), **kw)
        import mujoco

        self._tip_body = int(
            self.m.jnt_bodyid[mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_JOINT, truth.joint_names[-1])]
        )
        self._next = 0
        self.true_payload = self.payload0

    def payload_at(self, t: float) -> np.ndarray | None:
        p = self.payload0
        for e in self.events:
            if e.time <= t + 1e-12:
                p = e.payload
        return p

    def set_payload(self, payload) -> None:
        """Carry ``payload`` (10 parameters in the tip frame, or None) from now on."""
        from ..recursions.regressors import body_from_parameters, with_payload
        from .uncertainty import payload_parameters

        p = None if payload is None else payload_parameters(payload)
        chain = self.bare if p is None else with_payload(self.bare, p)
        m, c, Ic = body_from_parameters(chain.inertial_parameters()[-1])
        d, R = np.linalg.eigh((Ic + Ic.T) / 2)
        if np.linalg.det(R) < 0:
            R[:, 0] = -R[:, 0]
        b = self._tip_body
        self.m.body_mass[b] = m
        self.m.body_ipos[b] = c
        self.m.body_iquat[b] = _quat(R)
        self.m.body_inertia[b] = d
        self.true_payload = p

    def _reset_physics(self) -> None:
        self._next = 0
        self.set_payload(self.payload0)
        super()._reset_physics()

    def _before_period(self) -> None:
        while self._next < len(self.events) and self.events[self._next].time <= self.time + 1e-12:
            self.set_payload(self.events[self._next].payload)
            self._next += 1

    def config(self) -> dict:
        return {
            **super().config(),
            "payload": None if self.payload0 is None else self.payload0.tolist(),
            "payload_events": [[e.time, None if e.payload is None else e.payload.tolist()] for e in self.events],
            "friction": {"viscous": self.bare.damping.tolist(), "coulomb": self.bare.friction.tolist()},
        }
