"""Control of a kinematic tree (issue 30): computed torque and Slotine–Li's mass-adaptive law on every joint of a
:class:`~soarobot.model.tree.KinematicTree`, and a joint-space trajectory made of one trajectory per branch.

The laws are the chain's (:mod:`soarobot.control.ctc`, :mod:`soarobot.control.craig` with the SOA regressor,
:mod:`soarobot.control.slotine_li`) with the tree's
kernels (:mod:`soarobot.recursions.tree_dynamics`) in place of the chain's: the same gains under the same names
(``Kp``, ``Kv``; ``lam``, ``KD``, ``gamma``, docs/conventions.md), the same compiled pieces (the outer loop, the
sliding references, the gradient step and its projections, the saturation of :mod:`soarobot.control.base`),
and the :class:`~soarobot.control.base.Controller` interface, so :func:`~soarobot.control.base.check_loop` and
the Python closed loop run them. They are not built-in laws of :mod:`soarobot.control.registry`: the compiled
closed loop (:mod:`soarobot.simulation.loop`) does not run a tree; each period is a few compiled calls from Python.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..foundation.checks import as_vector
from ..foundation.errors import SoarobotError
from ..model.tree import KinematicTree
from ..recursions import tree_dynamics as td
from .base import (
    FREEZE,
    NONE,
    PROJECT,
    Controller,
    MassAdaptive,
    SlidingGains,
    cholesky_solve,
    clipped,
    gain,
    gradient_step,
    outer_loop,
    project_masses,
    projected_step,
    sliding,
)
from .trajectories import Trajectory, _times


class TreeController(Controller):
    """The :class:`Controller` interface around a tree believed in: ``model`` (the tree), ``table`` (its
    compiled table, :func:`~soarobot.recursions.tree_dynamics.compiled_tree`, gravity included), ``limits``
    (the demand is saturated there: ``effort_limits``, one per joint or a scalar, default the model's),
    ``demand``, ``tau``, ``saturated``. (Controller's own constructor compiles a chain; this one a tree.)"""

    def __init__(self, model: KinematicTree, dt: float = 1e-3, gravity=None, effort_limits=None):
        if not isinstance(model, KinematicTree):
            raise SoarobotError(f"a tree controller's model must be a KinematicTree, got {type(model).__name__}")
        if not (math.isfinite(dt) and dt > 0):
            raise SoarobotError(f"control period dt must be a finite number > 0 s, got {dt}")
        self.model, self.dt = model, float(dt)
        self.table = td.compiled_tree(model, gravity)
        self.gravity = self.table[-1, :3].copy()
        n = self.n = model.dof
        self._shape = (n,)
        self.limits = (
            np.array(model.effort_limits, dtype=np.float64)
            if effort_limits is None
            else gain(effort_limits, n, "effort_limits")
        )
        self.demand, self.tau = np.zeros(n), np.zeros(n)
        self.saturated = np.zeros(n, dtype=np.bool_)
        self._held = None  # the built-in laws' compiled-step state (Controller.__init__'s); a tree law has none

    def model_mass_matrix(self, q) -> np.ndarray:
        return td.mass_matrix(self.model, q)


class TreeComputedTorque(TreeController):
    """Computed torque on the whole tree, eq. 4.13: τ = 𝓜̂(q)(q̈_des + K_v ė + K_p e) + Ĉ(q, q̇), as one
    Newton–Euler pass over the parent array (:func:`~soarobot.recursions.tree_dynamics.tree_rnea`) at
    q̈ = v. Defaults K_p = 100, K_v = 20 (thesis §6.4), as :class:`~soarobot.control.ctc.ComputedTorque`."""

    name = "tree-ctc"

    def __init__(self, model: KinematicTree, Kp=100.0, Kv=20.0, dt: float = 1e-3, gravity=None, effort_limits=None):
        super().__init__(model, dt, gravity, effort_limits)
        self.Kp, self.Kv = gain(Kp, self.n, "Kp"), gain(Kv, self.n, "Kv")
        self._v = np.empty(self.n)

    def error_gains(self, q0):
        return self.Kp.copy(), self.Kv.copy()

    def torque(self, q, qd, qdd, q_des, qd_des, qdd_des) -> np.ndarray:
        q, qd, q_des, qd_des, qdd_des = self._vectors(q, qd, q_des, qd_des, qdd_des)
        outer_loop(self.Kp, self.Kv, q, qd, q_des, qd_des, qdd_des, self._v)
        return self._finish(td.tree_rnea(self.table, q, qd, self._v, self.demand), q, qd)

    def config(self) -> dict:
        return {**super().config(), "Kp": self.Kp.tolist(), "Kv": self.Kv.tolist()}


class SlidingState(NamedTuple):
    """The tree Slotine–Li law's arrays (the fields MassAdaptive and SlidingGains read)."""

    lam: np.ndarray
    KD: np.ndarray
    gamma: np.ndarray
    m_min: np.ndarray
    m_max: np.ndarray
    m_hat: np.ndarray
    saturation: int


class TreeSlotineLi(SlidingGains, MassAdaptive, TreeController):
    """Slotine–Li's adaptive law on the whole tree, estimating every body's mass, as
    :class:`~soarobot.control.slotine_li.SlotineLi`: s = ė + Λe, q̇_r = q̇_des + Λe, q̈_r = q̈_des + Λė,
    m̂ ← Π(m̂ + dt Γ Yᵀ s), τ = Y(q, q̇, q̇_r, q̈_r) m̂ + K_D s + armature ⊙ q̈_r + damping ⊙ q̇, with Y the
    tree's mass regressor (:func:`~soarobot.recursions.tree_dynamics.tree_mass_regressor`, eq. 5.1 over the
    parent array). Defaults Λ = 10 rad/s, K_D = Λ · diag(𝓜̂(q0)) at reset, Γ = 500 per body, bounds
    [0.1, 10] × the model's masses; ``saturation`` as the chain's law."""

    name = "tree-slotine-li"

    def __init__(
        self,
        model: KinematicTree,
        lam=10.0,
        KD=None,
        gamma=500.0,
        *,
        m_min=None,
        m_max=None,
        saturation: str = "none",
        dt: float = 1e-3,
        gravity=None,
        effort_limits=None,
    ):
        super().__init__(model, gamma, m_min, m_max, dt, gravity, saturation)  # MassAdaptive, then TreeController
        if effort_limits is not None:
            self.limits = gain(effort_limits, self.n, "effort_limits")
        self._sliding_gains(KD)
        self.state = SlidingState(gain(lam, self.n, "lam"), np.zeros(self.n), **self.adaptation())
        n = self.n
        self._rows, self._Y = np.empty((3, n)), np.empty((n, n))
        self._E, self._u, self._active = np.empty((n, n)), np.empty(n), np.zeros(n, dtype=np.bool_)
        self._armature = np.ascontiguousarray(model.armature, dtype=np.float64)
        self._damping = np.ascontiguousarray(model.damping, dtype=np.float64)

    def torque(self, q, qd, qdd, q_des, qd_des, qdd_des) -> np.ndarray:
        q, qd, q_des, qd_des, qdd_des = self._vectors(q, qd, q_des, qd_des, qdd_des)
        s, rows, Y = self.state, self._rows, self._Y
        sliding(s.lam, q, qd, q_des, qd_des, qdd_des, rows)
        if not td.tree_mass_regressor(self.table, q, qd, rows[0], rows[1], Y):
            return self._finish(False, q, qd)
        if s.saturation == NONE or not clipped(self.saturated):
            gradient_step(Y, rows[2], s.gamma, self.dt, s.m_hat)
        elif s.saturation == PROJECT:
            projected_step(Y, rows[2], s.gamma, self.dt, s.m_hat, Y, self.saturated, self.tau, *self._work())
        project_masses(s.m_hat, s.m_min, s.m_max)
        np.matmul(Y, s.m_hat, out=self.demand)
        self.demand += s.KD * rows[2] + self._armature * rows[1] + self._damping * qd
        return self._finish(True, q, qd)

    def _work(self) -> tuple:
        return self._E, self._u, self._active


class AdaptiveState(NamedTuple):
    """The tree Craig law's estimates and adaptation (the fields MassAdaptive reads)."""

    gamma: np.ndarray
    m_min: np.ndarray
    m_max: np.ndarray
    m_hat: np.ndarray
    saturation: int


class TreeAdaptiveComputedTorque(MassAdaptive, TreeController):
    """Craig's adaptive computed torque (Craig 1985; thesis eqs. 5.24–5.25) on the whole tree, estimating every
    body's mass, as :class:`~soarobot.control.craig.AdaptiveComputedTorque` with the SOA regressor:
    m̂ ← Π(m̂ + dt Γ Wᵀ M̂⁻¹ (P₂ e + P₃ ė)) with W = ``tree_mass_regressor`` at the measured q̈ (eq. 5.1 over the
    tree), M̂ = ``tree_crba`` at m̂ and P₂ = 1/4, P₃ = 1/2 (eq. 5.29); then τ = 𝓜̂(q)(q̈_des + K_v ė + K_p e) + Ĉ
    by ``tree_rnea`` at m̂ (eq. 5.24). Defaults K_p = 100, K_v = 20, Γ = 500 per body, bounds [0.1, 10] × the
    model's masses; ``saturation`` none, freeze or project as the chain's law. Needs the measured q̈."""

    name = "tree-act"
    needs_acceleration = True

    def __init__(
        self,
        model: KinematicTree,
        Kp=100.0,
        Kv=20.0,
        gamma=500.0,
        *,
        m_min=None,
        m_max=None,
        saturation: str = "none",
        dt: float = 1e-3,
        gravity=None,
        effort_limits=None,
    ):
        super().__init__(model, gamma, m_min, m_max, dt, gravity, saturation)  # MassAdaptive, then TreeController
        if effort_limits is not None:
            self.limits = gain(effort_limits, self.n, "effort_limits")
        self.Kp, self.Kv = gain(Kp, self.n, "Kp"), gain(Kv, self.n, "Kv")
        self.P2, self.P3 = 0.25, 0.5  # eq. 5.29: Bᵀ P = [P₂ I, P₃ I], as the chain's law
        self.state = AdaptiveState(**self.adaptation())
        self.table0, self.table = self.table, self.table.copy()  # the model at its own masses, and at m̂
        n = self.n
        self._W, self._M, self._D = np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
        self._x, self._v, self._a = np.empty(n), np.empty(n), np.empty(n)
        self._E, self._u, self._active = np.empty((n, n)), np.empty(n), np.zeros(n, dtype=np.bool_)

    def error_gains(self, q0):
        return self.Kp.copy(), self.Kv.copy()

    def reset(self, q0, qd0) -> None:
        super().reset(q0, qd0)
        td.tree_with_masses(self.table0, self.state.m_hat, self.table)

    def torque(self, q, qd, qdd, q_des, qd_des, qdd_des) -> np.ndarray:
        q, qd, q_des, qd_des, qdd_des = self._vectors(q, qd, q_des, qd_des, qdd_des)
        qdd = np.ascontiguousarray(as_vector(qdd, self.n, "measured qdd"), dtype=np.float64)
        s, held = self.state, clipped(self.saturated)
        if not (held and s.saturation == FREEZE):
            if not self._update(q, qd, qdd, q_des, qd_des, qdd_des, held and s.saturation == PROJECT):
                return self._finish(False, q, qd, qdd)
        outer_loop(self.Kp, self.Kv, q, qd, q_des, qd_des, qdd_des, self._v)
        return self._finish(td.tree_rnea(self.table, q, qd, self._v, self.demand), q, qd, qdd)

    def _update(self, q, qd, qdd, q_des, qd_des, qdd_des, project: bool) -> bool:
        """Eq. 5.25's step of m̂ (projected with the demand's sensitivity D = Y(q, q̇, q̇, v) when ``project``),
        bounded, and m̂ into the evaluated table; False when the regressor's inputs are not finite."""
        s, W, x = self.state, self._W, self._x
        if not td.tree_mass_regressor(self.table, q, qd, qd, qdd, W):
            return False
        td.tree_crba(self.table, q, self._M)
        np.add(self.P2 * (q_des - q), self.P3 * (qd_des - qd), out=x)
        cholesky_solve(self._M, x)
        if project:
            outer_loop(self.Kp, self.Kv, q, qd, q_des, qd_des, qdd_des, self._a)
            td.tree_mass_regressor(self.table, q, qd, qd, self._a, self._D)
            projected_step(W, x, s.gamma, self.dt, s.m_hat, self._D, self.saturated, self.tau, *self._work())
        else:
            gradient_step(W, x, s.gamma, self.dt, s.m_hat)
        project_masses(s.m_hat, s.m_min, s.m_max)
        td.tree_with_masses(self.table0, s.m_hat, self.table)
        return True

    def _work(self) -> tuple:
        return self._E, self._u, self._active

    def config(self) -> dict:
        return {**super().config(), "Kp": self.Kp.tolist(), "Kv": self.Kv.tolist(), "P2": self.P2, "P3": self.P3}


class BranchTrajectory(Trajectory):
    """A desired motion of a whole tree from one joint-space trajectory per branch: ``parts`` is a list of
    (trajectory, joint names), each trajectory giving those joints (of the tree, in the trajectory's order);
    every other joint is held at ``hold`` (n, the tree's order; default 0). A trajectory of a chain cut from the
    same URDF to one hand (its joint names are the tree's) is such a part."""

    name = "branches"

    def __init__(self, tree: KinematicTree, parts, hold=None):
        self.dof, self.tree = tree.dof, tree
        self.hold = np.zeros(tree.dof) if hold is None else as_vector(hold, tree.dof, "hold")
        self.parts, seen = [], set()
        for traj, names in parts:
            idx = []
            for name in names:
                if name not in tree.joint_names:
                    raise SoarobotError(f"branch trajectory: joint {name!r} is not one of tree {tree.name!r}'s")
                if name in seen:
                    raise SoarobotError(f"branch trajectory: joint {name!r} is given by two parts")
                seen.add(name)
                idx.append(tree.joint_names.index(name))
            if traj.dof != len(idx):
                raise SoarobotError(f"branch trajectory: a part of {traj.dof} joints is given {len(idx)} names")
            self.parts.append((traj, np.array(idx, dtype=np.int64)))

    def sample(self, times):
        t = _times(times)
        Q = np.tile(self.hold, (len(t), 1))
        Qd, Qdd = np.zeros_like(Q), np.zeros_like(Q)
        for traj, idx in self.parts:
            q, qd, qdd = traj.sample(t)
            Q[:, idx], Qd[:, idx], Qdd[:, idx] = q, qd, qdd
        return Q, Qd, Qdd

    def config(self) -> dict:
        return {
            "type": self.name,
            "hold": self.hold.tolist(),
            "parts": [
                {"joints": [self.tree.joint_names[i] for i in idx], "trajectory": traj.config()}
                for traj, idx in self.parts
            ],
        }


# the tree laws by their command-line names
TREE_CONTROLLERS = {"ctc": TreeComputedTorque, "act": TreeAdaptiveComputedTorque, "slotine-li": TreeSlotineLi}
