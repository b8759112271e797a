"""A MuJoCo plant whose payload changes during the run: picked up, changed or dropped."""

from __future__ import annotations

import copy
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


# The mjModels of the MJCFs exported here in this process, by their files' bytes (a study exports the same true
# robot for each of a scenario's runs; compiling it is most of a plant's set-up), copied before any payload is set.
_COMPILED: dict = {}
_COMPILED_KEPT = 8


def _exported_key(scene: str) -> bytes | None:
    """A digest of the exported scene and robot files, None when the robot names another file (a mesh)."""
    import hashlib

    digest = hashlib.blake2b(digest_size=32)
    for f in (scene, os.path.join(os.path.dirname(scene), "robot.xml")):
        try:
            with open(f, "rb") as fh:
                data = fh.read()
        except OSError:
            return None
        if b"file=" in data and not f.endswith("scene.xml"):
            return None
        digest.update(len(data).to_bytes(8, "little"))
        digest.update(data)
    return digest.digest()


def _quat(R: np.ndarray) -> np.ndarray:
    from ..recursions.export import rotation_to_quat

    return np.asarray(rotation_to_quat(R), float)


class PayloadPlant(MujocoPlant):
    """(issue 16; moved here from soarobot.plant.uncertainty) The MuJoCo plant of ``truth`` (its friction included) carrying ``payload`` from t = 0 (None: no payload),
    with ``events`` (a list of :class:`PayloadEvent` or (time, payload) pairs) that set, change or drop it.

    The MJCF is exported from ``truth`` into ``folder`` (:func:`soarobot.recursions.export.mjcf_for_chain`). An event
    rewrites the tip body's ``body_mass``, ``body_ipos``, ``body_iquat`` and ``body_inertia`` with the link and
    the payload merged (:func:`soarobot.recursions.regressors.with_payload`) before the first control period that starts at
    or after its time (:meth:`_before_period`); the compiled closed loop stops its stretch there and makes the change
    between stretches (:meth:`next_change`, :mod:`soarobot.simulation.loop`). ``true_payload`` is the payload carried
    now, ``payload_at(t)`` at time t."""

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
        path = mjcf_for_chain(truth, folder, visuals=False)
        key = _exported_key(path) if kw.get("realism") is None else None  # a realistic plant builds its own
        known = _COMPILED.get(key) if key is not None else None
        if known is None:
            super().__init__(truth, path, **kw)
            if key is not None:
                if len(_COMPILED) >= _COMPILED_KEPT:
                    _COMPILED.pop(next(iter(_COMPILED)))
                _COMPILED[key] = (copy.copy(self.m), self.physics_model)
        else:  # the same export as one compiled before: its mjModel copied (mj_copyModel), not compiled again
            super().__init__(truth, model=copy.copy(known[0]), **kw)
            self.mjcf, self.physics_model = path, known[1]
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

    def next_change(self) -> float:
        return self.events[self._next].time if self._next < len(self.events) else math.inf

    def config(self) -> dict:
        return {
            **super().config(),
            "payload": None if self.payload0 is None else self.payload0.tolist(),
            "payload_events": [[e.time, None if e.payload is None else e.payload.tolist()] for e in self.events],
            "friction": {"viscous": self.bare.damping.tolist(), "coulomb": self.bare.friction.tolist()},
        }
