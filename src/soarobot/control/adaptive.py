"""Slotine–Li adaptive control of the full parameter vector with physically consistent estimates (issue 16,
item 3): any subset of the groups ``inertial`` (the 10 parameters of every link), ``payload`` (the 10 of a body at
the tip) and ``friction`` (viscous and Coulomb per joint), chosen by name, e.g. "payload+friction" or "full"
(all three). The link-mass law of :mod:`soarobot.control` (``masses``) is the special case this generalises.

The law (Slotine & Li 1987), with e = q_des − q: s = ė + Λe, q̇_r = q̇_des + Λe, q̈_r = q̈_des + Λė,

    τ = Y(q, q̇, q̇_r, q̈_r) π̂ + K_D s + armature ⊙ q̈_r,

Y the full regressor of :mod:`soarobot.recursions.regressors` (its friction columns at the measured q̇, the Coulomb sign
smoothed to tanh(q̇/ε), ε = ``eps``, default 0.02 rad/s), and the estimates of the adapted groups updated from
w = Yᵀ s as follows.

**Bodies (links, payload): mirror descent with a log-determinant barrier on the pseudo-inertia.** The update
is d/dt ∇ψ(π̂) = γ w (Wensing & Slotine 2020; Boffi & Slotine 2021), i.e. π̂̇ = γ (∇²ψ(π̂))⁻¹ w, a natural
gradient on the manifold of physically consistent parameters with the Hessian metric (Lee, Kwon & Park 2018),
for the potential

    ψ(π) = ½ (π − π_ref)ᵀ H_ref (π − π_ref) − κ log det J(π),

J the 4×4 pseudo-inertia (Wensing, Kim & Slotine 2018), H_ref = ∇²(−log det J)(π_ref) at the body's reference
(the model's link; for the payload, the catalogue's rated payload, the class the controller is told to expect),
κ = KAPPA. V = ½sᵀ𝓜s + γ⁻¹ Σ_b d_ψ(π_b ‖ π̂_b), with d_ψ the Bregman divergence of ψ in place of Slotine and Li's
quadratic, gives V̇ = −sᵀK_D s as in the cited papers. The barrier makes the metric blow up where det J → 0,
so the estimate cannot leave the consistent set; the quadratic part keeps the metric bounded below, so the rate
stays bounded when an estimate grows (the pure −log det J potential, tried first, has J⁻¹ moving linearly and
runs an estimate that must grow tenfold, 15 → 150 kg, to infinity in finite time). Each period takes
Δ = dt γ (∇²ψ(π̂))⁻¹ w, halved until J(π̂ + Δ)'s smallest eigenvalue keeps at least MIN_SHARE of J(π̂)'s (a
fraction-to-the-boundary rule): J stays positive definite at every step, by construction and checked.
Today's mass clipping is the box-constrained one-parameter analogue.

**Friction: a projected gradient.** F̂ ← max(0, F̂ + dt γ S_f w_f), S_f = diag(f₀²), f₀ the class-typical
magnitudes of :func:`soarobot.plant.uncertainty.assumed_friction` (the controller's prior, not the truth).

**Craig's law** (:class:`ConsistentCraig`) uses the same sets and updates, driven by w = Yᵀ(q, q̇, q̈) 𝓜̂⁻¹
(P₂ e + P₃ ė) (thesis eq. 5.25 with the full regressor), and needs the measured q̈.

**Gains: one rule for every parameter set** (:func:`rule_gamma`), the rule of :mod:`soarobot.control.gains`
extended: R = ⟨Y_aᵀ K_D⁻¹ Y_a⟩ (Craig: P₂ ⟨Xᵀ K_p⁻¹ X⟩, X = 𝓜̂⁻¹ Y_a) along the desired trajectory (Y_a the adapted
columns), S the bound on the inverse
metric (blocks H_ref⁻¹ for bodies, which (∇²ψ(π̂))⁻¹ never exceeds; S_f for friction; for a point mass this
is gains.py's diag(m̂₀²)), and γ = 1 / (T λ_max(S^½ R S^½)): the fastest averaged mode of the estimate error decays
with time constant T whatever the set. With ``per_group`` (the study uses it) the friction block is given its
own factor so that its own fastest mode also has time constant T: with γ alone it is set by a body direction
and the friction estimates hardly move (docs/uncertainty.md).

The laws' state and their one compiled step are in :mod:`soarobot.control.consistent`, a plug-in law of the
compiled closed loop (both loops run that step, so their records agree to the last bit); this module re-exports
the classes and holds the gain rules.
"""

from __future__ import annotations

import numpy as np

from ..foundation.errors import SoarobotError
from ..model.chain import SerialChain
from ..plant.uncertainty import check_consistent, payload_parameters
from ..recursions.dynamics import mass_matrix
from ..recursions.regressors import regressor

# The laws, their state and their compiled step live in control/consistent.py (one module of the compiled loop's
# registry); these names are kept here, where they were first written.
from .barrier import MIN_SHARE, _E, barrier_step, logdet_metric  # noqa: F401 - re-exported
from .consistent import (  # noqa: F401 - re-exported
    EPS,
    GROUPS,
    KAPPA,
    PAYLOAD0,
    ConsistentCraig,
    ConsistentSlotineLi,
    parameter_set,
)


def rule_gamma(
    controller: ConsistentSlotineLi, trajectory, duration: float, time_constant: float, *, per_group: bool = False
) -> float:
    """γ by the module docstring's rule for this controller, model and trajectory (T = ``time_constant`` s).
    ``per_group``: also set ``controller.friction_factor`` so that the friction block's own fastest mode has
    time constant T (the bodies' γ alone leaves friction slow; measured in docs/uncertainty.md)."""
    if not (np.isfinite(time_constant) and time_constant > 0):
        raise SoarobotError(f"adaptation time constant must be a finite number > 0 s, got {time_constant!r}")
    A = excitation_matrix(controller, trajectory, duration)
    top = float(np.linalg.eigvalsh(A).max())
    if not (np.isfinite(top) and top > 0):
        raise SoarobotError(f"the trajectory does not excite the {controller.params} estimates (λ_max = {top})")
    if per_group and controller.adapt_friction and controller.bodies:
        f = slice(10 * len(controller.bodies), A.shape[0])  # the friction block of A
        top_f = float(np.linalg.eigvalsh(A[f, f]).max())
        controller.friction_factor = top / top_f if top_f > 0 else 1.0
    return 1.0 / (time_constant * top)


def excitation_matrix(controller: ConsistentSlotineLi, trajectory, duration: float) -> np.ndarray:
    """S^½ R S^½ of the module docstring's rule for this controller along ``trajectory`` over ``duration``:
    R = ⟨Yᵀ K_D⁻¹ Y⟩ (Slotine–Li) or P₂ ⟨Xᵀ K_p⁻¹ X⟩ with X = M̂⁻¹ Y (Craig) over the adapted columns, S the
    metric's scale, so that each parameter is in its own relative unit. The controller is reset to the
    trajectory's start."""
    from .gains import trajectory_samples

    Q, QD, QDD = trajectory_samples(trajectory, duration)
    controller.reset(Q[0], QD[0])
    cols = controller.adapted_columns()
    R = np.zeros((len(cols), len(cols)))
    craig = isinstance(controller, ConsistentCraig)
    for q, qd, qdd in zip(Q, QD, QDD):
        Y = regressor(controller.model, q, qd, qdd, qd_ref=qd, payload=True, friction=True, smooth=controller.eps)[
            :, cols
        ]
        if craig:  # gains.py's Craig form: R = P₂ ⟨Xᵀ K_p⁻¹ X⟩, X = M̂⁻¹ Y
            X = np.linalg.solve(controller.mass_matrix_hat(q), Y)
            R += controller.P2 * X.T @ (X / controller._Kp[:, None])
        else:
            R += Y.T @ (Y / controller._KD[:, None])
    R /= len(Q)
    S = controller.metric_scale()
    w, V = np.linalg.eigh(S)
    Sh = (V * np.sqrt(np.maximum(w, 0))) @ V.T
    return Sh @ R @ Sh


def consistency_margins(controller: ConsistentSlotineLi, pi=None) -> np.ndarray:
    """The smallest pseudo-inertia eigenvalue of every adapted body, and the smallest friction estimate."""
    pi = controller.pi_hat if pi is None else pi
    out = [check_consistent(pi[10 * b : 10 * b + 10], f"body {b + 1}", -np.inf) for b in controller.bodies]
    if controller.adapt_friction:
        out.append(float(pi[controller.layout.friction_slice].min()))
    return np.array(out)


def rated_load_gains(model: SerialChain, q0, payload="rated", omega: float = 10.0) -> dict:
    """Feedback gains designed for the robot carrying its rated payload, the one rule the issue-16 comparison
    uses for every controller: per joint, the stiffness ω² m_j and damping 2ω m_j of a double pole at −ω, with
    m_j = diag 𝓜(q0) of ``model`` with ``payload`` merged into its last link (an industrial drive is tuned for
    its rated load). Returns {"Kp", "Kv"} for computed torque on ``model`` (acceleration units, so K = ω² m_j /
    m̂_j) and {"KD", "lam"} for Slotine–Li (K_D = ω m_j, Λ = ω).

    Why: gains proportional to the payload-free model's inertia (the chapter-6 rule) give the IRB 6620's wrist,
    whose flange weighs 2.6 kg, a stiffness 165× (joint 5) and 323× (joint 6) too low for the rated 150 kg at
    the joint-sine start pose, and every controller's error is then of the order of a radian (measured: computed
    torque rms 1.06 rad over 20 s). The sampled-loop check of :func:`soarobot.control.check_loop` evaluates these
    gains with the model's (payload-free) inertia and calls them unstable; with the payload carried they are
    not, so runs with them pass ``allow_unstable=True``. Without the payload (dropped, or before a pick-up) the
    wrist loop with these gains *is* unstable at 1 ms."""
    from ..recursions.regressors import with_payload

    q0 = np.asarray(q0, dtype=np.float64)
    m_rated = np.diag(mass_matrix(with_payload(model, payload_parameters(payload)), q0))
    m_hat = np.diag(mass_matrix(model, q0))
    r = m_rated / m_hat
    return {"Kp": omega**2 * r, "Kv": 2 * omega * r, "KD": omega * m_rated, "lam": float(omega)}
