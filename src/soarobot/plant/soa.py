"""The SOA model itself as the plant (forward dynamics by the innovations factorization)."""

from __future__ import annotations

import numpy as np

from ..model.chain import SerialChain
from ..recursions.dynamics import aba_kernel as _aba
from ..recursions.dynamics import tip_force_torques
from ..foundation.errors import SoarobotError
from ..recursions.kinematics import compiled_model, model_gravity
from .base import INTEGRATORS_SOA, Plant, SoaPhysics, soa_advance


class SoaPlant(Plant):
    """The SOA model as the plant: forward dynamics by the innovations factorization, integrated by RK4
    (default) or semi-implicit Euler. Joint armature and viscous damping of the chain are included;
    Coulomb friction and the joint-range stops (MuJoCo's limit constraints) are not: it equals the MuJoCo
    plant while the robot stays inside its ranges and the MJCF has no friction loss."""

    kind = "soa"

    def __init__(self, chain: SerialChain, *, gravity=None, realism=None, preset=None, **kw):
        super().__init__(chain, integrators=INTEGRATORS_SOA, **kw)
        self.model = compiled_model(chain, gravity)
        self.gravity = model_gravity(self.model)
        if realism is not None and realism.changes_mjcf:
            raise SoarobotError(
                "elastic joints, motor inertia and Stribeck friction are parts of the mujoco plant, not "
                "the soa plant (set elastic, friction and motor_inertia to none)"
            )
        self._attach(realism, preset)
        self._load = np.zeros(self.n)  # τ_d + 𝒥ᵀF_t of the last physics step

    def motor_state(self):
        """(angle, velocity) on the motor side now, during a period: the link's."""
        return self.q, self.qd

    def _reset_physics(self) -> None:
        _aba(self.model, self.q, self.qd, self.applied, self.qdd)

    def _advance(self) -> bool:
        if self.disturbance is not None:
            return self._advance_disturbed()
        return soa_advance(
            self.model,
            self.q,
            self.qd,
            self.applied,
            self.physics_dt,
            self.substeps,
            self.integrator == "rk4",
            self.qdd,
            self.track_acceleration,
        )

    def _substep(self, torque: np.ndarray, friction) -> bool:
        if friction is not None:
            raise SoarobotError(
                "the soa plant has no joint friction model; the Stribeck friction needs the mujoco plant"
            )
        if self.disturbance is not None:  # forward dynamics with f_tip and τ_d (eqs. 3.42, 4.1), 𝒥 at the step's start
            F, tau_d = self._disturbance_now()
            self._load[:] = tau_d + tip_force_torques(self.chain, self.q, F)
            torque = torque - self._load
        return soa_advance(
            self.model, self.q, self.qd, torque, self.physics_dt, 1, self.integrator == "rk4", self.qdd, False
        )

    def _finish_period(self) -> None:
        if self.track_acceleration:
            tau = self.applied if self.disturbance is None else self.applied - self._load
            _aba(self.model, self.q, self.qd, tau, self.qdd)

    def holding_torque(self) -> np.ndarray:
        from ..recursions.dynamics import inverse_dynamics

        return np.asarray(
            inverse_dynamics(self.chain, self.q, self.qd, np.zeros(self.n), gravity=self.gravity), dtype=np.float64
        )

    def compiled_physics(self) -> "SoaPhysics":
        """What the compiled closed loop (:mod:`soarobot.simulation.loop`) needs to take :meth:`_advance` itself."""
        return SoaPhysics(self.model, self.physics_dt, self.substeps, self.integrator == "rk4", self.track_acceleration)
