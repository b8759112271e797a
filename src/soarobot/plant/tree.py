"""The SOA model of a kinematic tree as the plant: forward dynamics by the articulated-body recursion over the
parent array (:func:`~soarobot.recursions.tree_dynamics.tree_aba`), integrated by RK4 or semi-implicit Euler.
The MuJoCo plant of a tree is :meth:`soarobot.plant.mujoco.MujocoPlant.from_chain` given the tree."""

from __future__ import annotations

import numpy as np

from ..foundation.errors import SoarobotError
from ..model.tree import KinematicTree
from ..recursions import tree_dynamics as td
from .base import INTEGRATORS_SOA, Plant


class TreeSoaPlant(Plant):
    """The tree's SOA model as the plant, as :class:`~soarobot.plant.soa.SoaPlant` is a chain's: armature and
    viscous damping included, no joint-range stops (it equals the MuJoCo plant of the same tree while the robot
    stays inside its ranges). Each physics step is four ``tree_aba`` calls (RK4, the default) or one (Euler)
    from Python; the realistic parts and disturbances of a chain's plants are not modelled for a tree."""

    kind = "soa"

    def __init__(self, tree: KinematicTree, *, gravity=None, **kw):
        if not isinstance(tree, KinematicTree):
            raise SoarobotError(f"TreeSoaPlant needs a KinematicTree, got {type(tree).__name__}")
        if kw.get("disturbance") is not None:
            raise SoarobotError("a tree's SOA plant takes no disturbance")
        super().__init__(tree, integrators=INTEGRATORS_SOA, **kw)
        self.table = td.compiled_tree(tree, gravity)
        self._k = np.empty((4, self.n))
        self._qa, self._va = np.empty(self.n), np.empty(self.n)

    def motor_state(self):
        """(angle, velocity) on the motor side now: the link's."""
        return self.q, self.qd

    def _f(self, q, qd, tau, out) -> bool:
        return bool(td.tree_aba(self.table, q, qd, tau, out))

    def _step(self, tau: np.ndarray) -> bool:
        """One physics step under constant ``tau``: classical RK4 on (q, q̇), or semi-implicit Euler (q̇ += dt q̈,
        then q += dt q̇, as MuJoCo's Euler)."""
        q, qd, dt, (k1, k2, k3, k4), qa, va = self.q, self.qd, self.physics_dt, self._k, self._qa, self._va
        if self.integrator != "rk4":
            if not self._f(q, qd, tau, k1):
                return False
            qd += dt * k1
            q += dt * qd
            return True
        if not self._f(q, qd, tau, k1):
            return False
        v2 = qd + 0.5 * dt * k1
        np.add(q, 0.5 * dt * qd, out=qa)
        if not self._f(qa, v2, tau, k2):
            return False
        v3 = qd + 0.5 * dt * k2
        np.add(q, 0.5 * dt * v2, out=qa)
        if not self._f(qa, v3, tau, k3):
            return False
        np.add(qd, dt * k3, out=va)
        np.add(q, dt * v3, out=qa)
        if not self._f(qa, va, tau, k4):
            return False
        q += dt / 6.0 * (qd + 2.0 * v2 + 2.0 * v3 + va)
        qd += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return True

    def _reset_physics(self) -> None:
        self._f(self.q, self.qd, self.applied, self.qdd)

    def _advance(self) -> bool:
        for _ in range(self.substeps):
            if not self._step(self.applied):
                return False
        self._finish_period()
        return bool(np.isfinite(self.q).all() and np.isfinite(self.qd).all())

    def _substep(self, torque: np.ndarray, friction) -> bool:
        if friction is not None:
            raise SoarobotError("a tree's SOA plant has no joint friction model")
        return self._step(torque)

    def _finish_period(self) -> None:
        if self.track_acceleration:
            self._f(self.q, self.qd, self.applied, self.qdd)

    def holding_torque(self) -> np.ndarray:
        return td.inverse_dynamics(self.chain, self.q, self.qd, np.zeros(self.n), gravity=self.table[-1, :3])
