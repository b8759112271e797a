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
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..model.chain import SerialChain
from . import CONTROLLERS, Controller
from .base import gain as _gain
from .base import saturation_policy
from ..recursions.dynamics import mass_matrix
from ..foundation.errors import SoarobotError
from ..recursions.regressors import parameter_layout, pseudo_inertia, regressor
from ..plant.uncertainty import assumed_friction, check_consistent, payload_parameters

GROUPS = ("inertial", "payload", "friction")
EPS = 0.02  # rad/s, the Coulomb sign's tanh width
MIN_SHARE = 0.5  # a step may shrink a body's smallest pseudo-inertia eigenvalue to no less than this share
KAPPA = 1e-3  # the log-det barrier's weight against the quadratic part: small, so the metric is H_ref away from the boundary

# A(e_i): the pseudo-inertia of the i-th unit parameter vector (the linear map π ↦ J is A)
_E = np.array([pseudo_inertia(np.eye(10)[i]) for i in range(10)])


def parameter_set(name: str) -> tuple[bool, bool, bool]:
    """(inertial, payload, friction) of a set's name: groups joined by "+", or "full" for all three."""
    if not isinstance(name, str) or not name:
        raise SoarobotError(f"parameter set must be a name like 'payload+friction', got {name!r}")
    parts = GROUPS if name == "full" else tuple(name.split("+"))
    bad = [p for p in parts if p not in GROUPS]
    if bad:
        raise SoarobotError(
            f"parameter set {name!r}: unknown group {bad[0]!r}; choose from {list(GROUPS)} or "
            "'full' ('masses' is the link-mass law, control.SlotineLi)"
        )
    return tuple(g in parts for g in GROUPS)


@njit(cache=True)
def _pseudo(pi, J):
    xx, xy, yy, xz, yz, zz = pi[4], pi[5], pi[6], pi[7], pi[8], pi[9]
    half = 0.5 * (xx + yy + zz)
    J[0, 0], J[1, 1], J[2, 2] = half - xx, half - yy, half - zz
    J[0, 1] = J[1, 0] = -xy
    J[0, 2] = J[2, 0] = -xz
    J[1, 2] = J[2, 1] = -yz
    J[0, 3] = J[3, 0] = pi[1]
    J[1, 3] = J[3, 1] = pi[2]
    J[2, 3] = J[3, 2] = pi[3]
    J[3, 3] = pi[0]


@njit(cache=True)
def _logdet_hessian(pi, E, H):
    """H (10, 10) = ∇²(−log det J(π)) = tr(J⁻¹ E_i J⁻¹ E_j); False if J is not positive definite."""
    J = np.empty((4, 4))
    _pseudo(pi, J)
    lam = np.linalg.eigvalsh(J)
    if not lam[0] > 0:
        return False
    Ji = np.linalg.inv(J)
    X = np.empty((10, 4, 4))
    for i in range(10):
        X[i] = Ji @ E[i]
    for i in range(10):
        for j in range(i, 10):
            t = 0.0
            for a in range(4):
                for b in range(4):
                    t += X[i, a, b] * X[j, b, a]
            H[i, j] = H[j, i] = t
    return True


@njit(cache=True)
def barrier_step(pi, w, rate, H_ref, kappa, E):
    """One natural-gradient step of a body's 10 parameters ``pi`` (in place) on ψ = ½ (π − π_ref)ᵀ H_ref
    (π − π_ref) − κ log det J(π): Δ = rate · (H_ref + κ ∇²(−log det J(π̂)))⁻¹ w, halved until the new
    pseudo-inertia's smallest eigenvalue is at least MIN_SHARE of the current one (module docstring). False
    if the current J is not positive definite."""
    H = np.empty((10, 10))
    if not _logdet_hessian(pi, E, H):
        return False
    J = np.empty((4, 4))
    _pseudo(pi, J)
    floor = MIN_SHARE * np.linalg.eigvalsh(J)[0]
    d = np.linalg.solve(H_ref + kappa * H, w) * rate
    trial = np.empty(10)
    for _ in range(60):
        trial[:] = pi + d
        _pseudo(trial, J)
        if np.linalg.eigvalsh(J)[0] >= floor:
            pi[:] = trial
            return True
        d *= 0.5
    return True  # no step: the estimate stays where it is, still consistent


def logdet_metric(pi) -> np.ndarray:
    """∇²ψ(π) of ψ = −log det J(π): the 10×10 matrix tr(J⁻¹ E_i J⁻¹ E_j)."""
    Ji = np.linalg.inv(pseudo_inertia(pi))
    X = np.einsum("ab,ibc->iac", Ji, _E)
    return np.einsum("iac,jca->ij", X, X)


class ConsistentSlotineLi(Controller):
    """Slotine–Li on the full regressor with physically consistent estimates (module docstring).

    ``params``: the adapted groups ("inertial", "payload", "friction", joined by "+", or "full"). ``payload0``:
    the initial payload estimate (preset name, (mass, com, inertia) or 10 parameters in the tip frame; default
    :data:`PAYLOAD0`); used only when the payload is adapted. The link estimates start at the model's, the
    friction estimates at the model's damping and friction (a friction group that is not adapted stays there).
    ``gamma``: γ (a number; the study's rule gives it, :func:`rule_gamma`). Λ, K_D as :class:`control.SlotineLi`.
    ``saturation``: what the estimates do after a period whose torque was clipped, as for the link-mass laws
    (:data:`soarobot.control.base.SATURATION`): "freeze" (the default here, these laws' behaviour since they were
    written) skips the update, since the applied torque was not Y π̂ + K_D s and the update would wind up;
    "none" adapts as always. ``history``: record π̂ after every period in ``self.history`` (a list of arrays)."""

    name = "slotine-li-full"

    def __init__(
        self,
        model: SerialChain,
        params: str = "payload+friction",
        lam=10.0,
        KD=None,
        gamma=1.0,
        *,
        payload0=None,
        payload_ref="rated",
        eps: float = EPS,
        saturation: str = "freeze",
        history: bool = True,
        dt: float = 1e-3,
        gravity=None,
    ):
        super().__init__(model, dt, gravity)
        self.params = params
        self.adapt_inertial, self.adapt_payload, self.adapt_friction = parameter_set(params)
        if not (np.isfinite(gamma) and gamma >= 0):
            raise SoarobotError(f"gamma must be a finite number ≥ 0, got {gamma!r}")
        if not (np.isfinite(eps) and eps > 0):
            raise SoarobotError(f"eps (the Coulomb tanh width) must be a number > 0 rad/s, got {eps!r}")
        self.gamma, self.eps, self.keep_history = float(gamma), float(eps), bool(history)
        saturation_policy(saturation, ("none", "freeze"))  # "project": the link-mass laws only
        self.saturation = saturation
        self.friction_factor = 1.0  # γ_friction / γ (rule_gamma(per_group=True) sets it)
        self._lam = _gain(lam, self.n, "lam")
        self._KD_given = None if KD is None else _gain(KD, self.n, "KD")
        self._KD = np.zeros(self.n)
        n = self.n
        self.layout = parameter_layout(n, payload=True, friction=True)
        p0 = payload_parameters(PAYLOAD0 if payload0 is None else payload0)
        self._pi0 = np.concatenate(
            [
                model.inertial_parameters().reshape(-1),
                p0 if self.adapt_payload else np.zeros(10),
                np.column_stack([model.damping, model.friction]).reshape(-1),
            ]
        )
        fv, fc = assumed_friction(model)
        self.friction_scale = np.column_stack([fv, fc]).reshape(-1)
        self.bodies = ([*range(n)] if self.adapt_inertial else []) + ([n] if self.adapt_payload else [])
        refs = [*model.inertial_parameters(), payload_parameters(payload_ref)]
        self._H_ref = {b: logdet_metric(refs[b]) for b in self.bodies}
        self.pi_hat = self._pi0.copy()
        self.history: list[np.ndarray] = []
        self._armature = np.asarray(model.armature, float)

    @property
    def phi_hat(self) -> np.ndarray:
        """The link-mass estimates (what the shared record holds); the full vector is ``pi_hat``."""
        return self.pi_hat[0 : 10 * self.n : 10].copy()

    def _kd(self, d):
        return self._KD_given if self._KD_given is not None else self._lam * d

    def reset(self, q0, qd0) -> None:
        super().reset(q0, qd0)
        self._KD[:] = self._kd(np.diag(mass_matrix(self.model, q0)))
        self.pi_hat[:] = self._pi0
        self.history = []

    def error_gains(self, q0):
        d = np.diag(mass_matrix(self.model, q0))
        kd = self._kd(d) / d
        return self._lam * kd, self._lam + kd

    def metric_scale(self) -> np.ndarray:
        """S over the adapted parameters: H_ref⁻¹ per body, the largest the inverse metric (H_ref + κ H(π̂))⁻¹
        can become, so the rule bounds the fastest rate the law can reach (module docstring); S_f for friction."""
        blocks = [np.linalg.inv(self._H_ref[b]) for b in self.bodies]
        if self.adapt_friction:
            blocks.append(np.diag(self.friction_scale**2))
        P = sum(len(b) for b in blocks)
        S, i = np.zeros((P, P)), 0
        for b in blocks:
            S[i : i + len(b), i : i + len(b)] = b
            i += len(b)
        return S

    def adapted_columns(self) -> np.ndarray:
        cols = [np.arange(10 * b, 10 * b + 10) for b in self.bodies]
        if self.adapt_friction:
            cols.append(np.arange(self.layout.friction_slice.start, self.layout.friction_slice.stop))
        return np.concatenate(cols) if cols else np.zeros(0, int)

    def torque(self, q, qd, qdd, q_des, qd_des, qdd_des) -> np.ndarray:
        q, qd, q_des, qd_des, qdd_des = self._vectors(q, qd, q_des, qd_des, qdd_des)
        ok = np.isfinite(q).all() and np.isfinite(qd).all()
        if not ok:
            return self._finish(False, q, qd)
        lam = self._lam
        e, ed = q_des - q, qd_des - qd
        s = ed + lam * e
        qd_r, qdd_r = qd_des + lam * e, qdd_des + lam * ed
        Y = regressor(
            self.model,
            q,
            qd,
            qdd_r,
            qd_ref=qd_r,
            payload=True,
            friction=True,
            smooth=self.eps,
            gravity=self.gravity if hasattr(self, "gravity") else None,
        )
        self._update(Y.T @ s)
        if self.keep_history:
            self.history.append(self.pi_hat.copy())
        self.demand[:] = Y @ self.pi_hat + self._KD * s + self._armature * qdd_r
        return self._finish(True, q, qd)

    def _update(self, w: np.ndarray) -> None:
        """One period's update of the adapted estimates from w (module docstring); none after a period whose
        torque was clipped when ``saturation`` is "freeze"."""
        if self.gamma == 0 or (self.saturation == "freeze" and self.saturated.any()):
            return
        rate = self.dt * self.gamma
        for b in self.bodies:
            sl = slice(10 * b, 10 * b + 10)
            if not barrier_step(self.pi_hat[sl], np.ascontiguousarray(w[sl]), rate, self._H_ref[b], KAPPA, _E):
                raise SoarobotError(f"{self.name}: body {b + 1} estimate lost positive definiteness")
        if self.adapt_friction:
            fs = self.layout.friction_slice
            step = rate * self.friction_factor * self.friction_scale**2 * w[fs]
            self.pi_hat[fs] = np.maximum(self.pi_hat[fs] + step, 0.0)

    def payload_estimate(self) -> tuple[float, np.ndarray]:
        """(mass, centre of mass in the tip frame) of the current payload estimate."""
        p = self.pi_hat[self.layout.payload_slice]
        return float(p[0]), p[1:4] / p[0] if p[0] > 0 else np.zeros(3)

    def config(self) -> dict:
        return {
            **super().config(),
            "params": self.params,
            "lam": self._lam.tolist(),
            "KD": self._KD.tolist(),
            "gamma": self.gamma,
            "payload0": self._pi0[10 * self.n : 10 * self.n + 10].tolist(),
            "eps": self.eps,
            "saturation": self.saturation,
            "update": "log-det barrier mirror descent (bodies), projected (friction)",
            "kappa": KAPPA,
        }


# The initial payload estimate of a payload-adaptive controller: 10 % of the rated 150 kg at the flange centre, a
# 0.1 m solid sphere (its pseudo-inertia must be positive definite to start the log-det update).
PAYLOAD0 = (15.0, (0.0, 0.0, 0.0), np.eye(3) * 0.4 * 15.0 * 0.1**2)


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


class ConsistentCraig(ConsistentSlotineLi):
    """Craig's adaptive computed torque (Craig 1985; thesis eqs. 5.24–5.25) on the full regressor, with the
    same parameter sets and the same consistent updates as :class:`ConsistentSlotineLi`:

    τ = Y(q, q̇, q̈_des + K_v ė + K_p e) π̂ (= 𝓜̂ (q̈_des + K_v ė + K_p e) + ĥ, friction at q̇), and the update
    driven by w = Yᵀ(q, q̇, q̈) 𝓜̂⁻¹ (P₂ e + P₃ ė), P₂ = 1/4, P₃ = 1/2 (eq. 5.29). Needs the measured q̈.
    𝓜̂ is built from the regressor, column i = Y(q, 0, e_i) π̂ without gravity."""

    name = "act-full"
    needs_acceleration = True

    def __init__(self, model: SerialChain, params: str = "payload+friction", Kp=100.0, Kv=20.0, gamma=1.0, **kw):
        super().__init__(model, params, gamma=gamma, **kw)
        self._Kp, self._Kv = _gain(Kp, self.n, "Kp"), _gain(Kv, self.n, "Kv")
        self.P2, self.P3 = 0.25, 0.5

    def error_gains(self, q0):
        return self._Kp.copy(), self._Kv.copy()

    def mass_matrix_hat(self, q) -> np.ndarray:
        n, z = self.n, np.zeros(self.n)
        M = np.empty((n, n))
        for i in range(n):
            e = np.zeros(n)
            e[i] = 1.0
            M[:, i] = regressor(self.model, q, z, e, payload=True, friction=True, gravity=np.zeros(3)) @ self.pi_hat
        M += np.diag(self._armature)
        return 0.5 * (M + M.T)

    def torque(self, q, qd, qdd, q_des, qd_des, qdd_des) -> np.ndarray:
        q, qd, q_des, qd_des, qdd_des = self._vectors(q, qd, q_des, qd_des, qdd_des)
        qdd = np.asarray(qdd, dtype=np.float64)
        if not (np.isfinite(q).all() and np.isfinite(qd).all() and np.isfinite(qdd).all()):
            return self._finish(False, q, qd, qdd)
        e, ed = q_des - q, qd_des - qd
        Y = regressor(self.model, q, qd, qdd, payload=True, friction=True, smooth=self.eps, gravity=self.gravity)
        v = np.linalg.solve(self.mass_matrix_hat(q), self.P2 * e + self.P3 * ed)
        self._update(Y.T @ v)
        if self.keep_history:
            self.history.append(self.pi_hat.copy())
        a = qdd_des + self._Kv * ed + self._Kp * e
        Ya = regressor(self.model, q, qd, a, payload=True, friction=True, smooth=self.eps, gravity=self.gravity)
        self.demand[:] = Ya @ self.pi_hat + self._armature * a
        return self._finish(True, q, qd)

    def config(self) -> dict:
        return {**super().config(), "Kp": self._Kp.tolist(), "Kv": self._Kv.tolist(), "P2": self.P2, "P3": self.P3}


CONTROLLERS["slotine-li-full"] = ConsistentSlotineLi
CONTROLLERS["act-full"] = ConsistentCraig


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
