"""The study's adaptation-gain rule: one Γ = γ·S per adaptive controller and scenario (S the parameters' scale), set
so that the fastest mode of the averaged parameter-error dynamics (φ̃̇ ≈ −Γ R φ̃) has a stated time constant T,
whatever the robot's masses and units: γ = 1 / (T · λ_max(S^½ R S^½)). The derivation from eqs. 5.5 and 5.24–5.29
(Craig) and from Slotine–Li's law, and the choice of S and T, are in docs/gain-rule.md.
"""

from __future__ import annotations

import numpy as np

from ..foundation.errors import SoarobotError

RULE = "rule"  # the TOML value of gamma that asks for this rule
SAMPLES_PER_SECOND = 20.0  # the average over the desired trajectory: 20 samples/s, 16 per period at 1.2 Hz


def trajectory_samples(trajectory, duration: float):
    """``trajectory`` sampled at SAMPLES_PER_SECOND over [0, ``duration``] (at least two samples): what
    :meth:`Trajectory.sample` returns (q, q̇, q̈ rows)."""
    times = np.linspace(0.0, duration, max(2, int(round(duration * SAMPLES_PER_SECOND)) + 1))
    return trajectory.sample(times)


def excitation(controller, trajectory, duration: float) -> np.ndarray:
    """R of docs/gain-rule.md for an adaptive ``controller`` (an AdaptiveComputedTorque or SlotineLi, already
    built around its model) along ``trajectory`` over ``duration``: φ̃̇ ≈ −Γ R φ̃ averaged."""
    from . import AdaptiveComputedTorque, SlotineLi
    from ..recursions.dynamics import mass_matrix, mass_regressor

    model = controller.model
    Q, QD, QDD = trajectory_samples(trajectory, duration)
    controller.reset(Q[0], QD[0])
    n = model.dof
    R = np.zeros((n, n))
    phi0 = np.asarray(model.masses, float)
    if isinstance(controller, AdaptiveComputedTorque):
        kp, _ = controller.error_gains(Q[0])
        W = np.array([mass_regressor(model, q, qd, qdd) for q, qd, qdd in zip(Q, QD, QDD)])
        if controller.regressor == "thesis":
            W = np.array([np.outer(w @ phi0, phi0) / (phi0 @ phi0) for w in W])  # eq. 5.27 at the model's masses
        # M̂⁻¹ W at every sample in one call (LAPACK's solve for each, as one at a time)
        X = np.linalg.solve(np.array([mass_matrix(model, q) for q in Q]), W)
        for x in X:
            R += controller.P2 * x.T @ (x / kp[:, None])
    elif isinstance(controller, SlotineLi):
        kd = controller.KD
        for q, qd, qdd in zip(Q, QD, QDD):
            Y = mass_regressor(model, q, qd, qdd, qd_ref=qd)
            R += Y.T @ (Y / kd[:, None])
    else:
        raise SoarobotError(f"the adaptation-gain rule is for adaptive controllers, not {type(controller).__name__}")
    return R / len(Q)


def rule_gamma(controller, trajectory, duration: float, time_constant: float):
    """Γ by the rule of docs/gain-rule.md for this controller, model and trajectory: a float (γ·I) for the
    rank-one regressor of eq. 5.27, else one gain per link, γ·φ̂₀,k². ``time_constant`` is T in s."""
    if not (np.isfinite(time_constant) and time_constant > 0):
        raise SoarobotError(f"adaptation time constant must be a finite number > 0 s, got {time_constant!r}")
    R = excitation(controller, trajectory, duration)
    rank_one = getattr(controller, "regressor", "soa") == "thesis"
    scale = np.ones(len(R)) if rank_one else np.asarray(controller.model.masses, float)
    lam = float(np.linalg.eigvalsh(scale[:, None] * R * scale[None, :]).max())
    if not (np.isfinite(lam) and lam > 0):
        raise SoarobotError(f"the trajectory does not excite {type(controller).__name__}'s estimates (λ_max = {lam})")
    gamma = scale * scale / (time_constant * lam)
    return float(gamma[0]) if rank_one else gamma.tolist()
