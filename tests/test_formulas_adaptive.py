"""Issue 33, item 1: every update law and gain rule of soarobot.control.adaptive and soarobot.study.gains checked against
an independent statement of its formula: the log-det metric against a finite-difference Hessian of −log det J,
one period of each law against the update written out by hand (friction columns q̇ ⊙ s and tanh(q̇/ε) ⊙ s, the
body step through that finite-difference metric, the halving rule with numpy's eigenvalues), the torques against
the inverse dynamics of the estimated robot, and the gain rules against R built from inverse dynamics of the
robot with one link made heavier (the mass regressor's column by its definition), eigenvalues of R·S in place
of S^½ R S^½, and the docstrings' closed forms (the rank-one regressor's single eigenvalue, the rated-load
gains)."""

import numpy as np
import pytest

import soarobot as so
from soarobot.control.adaptive import (
    KAPPA,
    MIN_SHARE,
    PAYLOAD0,
    ConsistentCraig,
    ConsistentSlotineLi,
    _E,
    barrier_step,
    logdet_metric,
    rated_load_gains,
    rule_gamma,
)
from soarobot.control import AdaptiveComputedTorque, SlotineLi
from soarobot.recursions.dynamics import inverse_dynamics, mass_matrix
from soarobot.recursions.regressors import pseudo_inertia, regressor, with_payload
from soarobot.simulation.scenario import make_trajectory
from soarobot.control import gains
from soarobot.plant.uncertainty import assumed_friction, payload_parameters, with_friction

Q = np.array([0.3, -0.4, 0.5, 0.2, -0.6, 0.7])
QD = np.array([0.4, -0.3, 0.25, -0.5, 0.6, -0.01])  # joint 6 inside the tanh's width (ε = 0.02 rad/s)
QDD = np.array([0.5, 0.2, -0.3, 0.4, -0.2, 0.1])


def neg_logdet(pi):
    return -np.linalg.slogdet(pseudo_inertia(pi))[1]


def fd_hessian(pi, rel=3e-5):
    """The Hessian of −log det J(π) by central second differences, each step relative to the body's size."""
    pi = np.asarray(pi, float)
    h = rel * np.maximum(np.abs(pi), 1e-2 * np.abs(pi).max())
    H = np.empty((10, 10))
    for i in range(10):
        for j in range(10):
            ei, ej = np.eye(10)[i] * h[i], np.eye(10)[j] * h[j]
            H[i, j] = (
                neg_logdet(pi + ei + ej)
                - neg_logdet(pi + ei - ej)
                - neg_logdet(pi - ei + ej)
                + neg_logdet(pi - ei - ej)
            ) / (4 * h[i] * h[j])
    return 0.5 * (H + H.T)


@pytest.fixture(scope="module")
def irb():
    return so.load_irb6620()


@pytest.fixture(scope="module")
def irbf(irb):
    return with_friction(irb)


@pytest.mark.parametrize("body", ["link3", "payload0", "rated"])
def test_logdet_metric_is_the_hessian_of_minus_log_det(irb, body):
    pi = {
        "link3": irb.inertial_parameters()[2],
        "payload0": payload_parameters(PAYLOAD0),
        "rated": payload_parameters("rated"),
    }[body]
    H, ref = logdet_metric(pi), fd_hessian(pi)
    assert np.abs(H - ref).max() <= 2e-5 * np.abs(ref).max()
    # and its quadratic form is tr((J⁻¹ A(d))²), the second derivative along d of −log det J(π + t d)
    d = np.random.default_rng(1).normal(size=10) * np.abs(pi).max()
    Ji = np.linalg.inv(pseudo_inertia(pi))
    X = Ji @ pseudo_inertia(d)
    assert d @ H @ d == pytest.approx(np.trace(X @ X), rel=1e-10)


def test_barrier_step_is_the_natural_gradient_step_of_the_docstring(irb):
    """A small step: Δ = rate (H_ref + κ ∇²(−log det J)(π̂))⁻¹ w, with both Hessians by finite differences."""
    ref, pi = irb.inertial_parameters()[3], irb.inertial_parameters()[3] * 1.1
    w = np.random.default_rng(2).normal(size=10)
    rate = 1e-9
    out = pi.copy()
    assert barrier_step(out, w, rate, logdet_metric(ref), KAPPA, _E)
    expect = rate * np.linalg.solve(fd_hessian(ref) + KAPPA * fd_hessian(pi), w)
    np.testing.assert_allclose(out - pi, expect, rtol=1e-4, atol=1e-6 * np.abs(expect).max())
    assert KAPPA == 1e-3 and MIN_SHARE == 0.5  # the docstring's constants


def test_barrier_step_halves_until_the_smallest_eigenvalue_keeps_its_share(irb):
    """A step too long for the consistent set: the step taken is the full step halved k times, k the smallest
    for which J's smallest eigenvalue stays ≥ MIN_SHARE of the current one (numpy's eigvalsh of
    regressors.pseudo_inertia, not the kernel's)."""
    pi = payload_parameters(PAYLOAD0)
    H_ref = logdet_metric(payload_parameters("rated"))
    H = H_ref + KAPPA * logdet_metric(pi)
    w = -1.5 * H @ pi + 0.01 * np.abs(H @ pi).max() * np.random.default_rng(3).normal(size=10)  # full step ≈ −1.5 π
    full = np.linalg.solve(H, w)
    lam0 = np.linalg.eigvalsh(pseudo_inertia(pi))[0]
    k = next(k for k in range(60) if np.linalg.eigvalsh(pseudo_inertia(pi + full / 2**k))[0] >= 0.5 * lam0)
    assert k >= 2  # the case halves more than once
    out = pi.copy()
    barrier_step(out, w, 1.0, H_ref, KAPPA, _E)
    np.testing.assert_allclose(out, pi + full / 2**k, rtol=1e-9, atol=1e-12 * np.abs(pi).max())
    # a step that violates nothing is taken whole
    out = pi.copy()
    barrier_step(out, w, 2.0 ** -(k + 3), H_ref, KAPPA, _E)
    np.testing.assert_allclose(out, pi + full / 2 ** (k + 3), rtol=1e-9, atol=1e-12 * np.abs(pi).max())


def test_the_bodies_steps_side_by_side_are_each_bodys_step_to_the_bit(irb):
    """The full-vector update takes its bodies' steps LANES at a time (control.barrier._bodies_step): for 11
    bodies (two passes of 8 lanes) every body's new estimate is the one barrier_step gives it alone, bit for bit,
    on steps taken whole, halved and refused (a body not positive definite: the bodies before it step, the rest
    do not, and the body is named)."""
    from soarobot.control import barrier as cs

    rng = np.random.default_rng(5)
    links = irb.inertial_parameters()
    pis = np.array([links[b % 6] * rng.uniform(0.8, 1.2) for b in range(11)])  # positive definite, all
    refs = np.array([logdet_metric(links[(b + 2) % 6]) for b in range(11)])
    w = rng.standard_normal((11, 10)) * np.abs(pis).max(axis=1, keepdims=True) * 50.0
    for rate, broken in ((1e-6, None), (0.5, None), (1e-6, 9)):  # 0.5: most steps too long, halved
        pi = pis.copy()
        if broken is not None:
            pi[broken, 0] = -1.0  # a negative mass: J not positive definite
        one = pi.copy()
        ok_one = [barrier_step(one[b], w[b], rate, refs[b], KAPPA, _E) for b in range(11)]
        flat, failed = pi.reshape(-1).copy(), np.zeros(1, dtype=np.int64)
        ok = cs._bodies_step(
            flat,
            w.reshape(-1),
            np.arange(11),
            cs.lane_references(refs),
            rate,
            KAPPA,
            cs.lanes_scratch(),
            cs.barrier_scratch(),
            failed,
        )
        assert ok == all(ok_one) and failed[0] == (0 if broken is None else broken + 1)
        last = 11 if broken is None else broken
        assert np.array_equal(flat.reshape(11, 10)[:last], one[:last])
        assert np.array_equal(flat.reshape(11, 10)[last:], pi[last:])  # the rest as they were
        assert (one[:last] != pi[:last]).any(axis=1).all()  # every body before the broken one has moved


def desired(q, qd, e, ed, qdd_des):
    return q + e, qd + ed, qdd_des


def test_slotine_li_full_torque_is_the_inverse_dynamics_of_the_estimate(irbf):
    """γ = 0 and q̇ = q̇_r (s = 0): τ = Y π̂ + armature q̈_r is the inverse dynamics of the model with the initial
    payload merged into its last link, at (q, q̇, q̈_r), plus the Coulomb force fc·tanh(q̇/ε)."""
    c = ConsistentSlotineLi(irbf, "full", gamma=0.0, lam=8.0)
    c.reset(Q, QD)
    e = np.array([0.01, -0.02, 0.015, -0.01, 0.02, 0.005])
    qd_des = QD - 8.0 * e  # q̇_r = q̇_des + Λe = q̇
    qdd_des = QDD
    tau = c.torque(Q, QD, QDD, Q + e, qd_des, qdd_des).copy()
    qdd_r = qdd_des + 8.0 * (qd_des - QD)
    expect = inverse_dynamics(with_payload(irbf, payload_parameters(PAYLOAD0)), Q, QD, qdd_r) + irbf.friction * np.tanh(
        QD / c.eps
    )
    np.testing.assert_allclose(c.demand, expect, rtol=1e-10, atol=1e-9 * np.abs(expect).max())
    assert np.abs(tau).max() > 0


def test_slotine_li_full_one_period_update_written_out(irbf):
    """One period, s ≠ 0: the friction estimates move by dt γ f₀² (q̇ ⊙ s, tanh(q̇/ε) ⊙ s) and are clipped at 0;
    the payload by dt γ (H_ref + κ H(π̂))⁻¹ Y_pᵀ s with both metrics by finite differences; the links (not
    adapted in "payload+friction") not at all. Then τ = Y(π̂ after the update) + K_D s."""
    bare = irbf.replace(friction=np.zeros(6))  # Coulomb estimates start at 0: a negative step is clipped
    gamma, dt, lam = 3.0e-3, 2e-3, 10.0
    c = ConsistentSlotineLi(bare, "payload+friction", gamma=gamma, lam=lam, dt=dt, KD=np.full(6, 50.0))
    c.reset(Q, QD)
    e = np.array([0.01, 0.02, 0.015, 0.01, 0.02, 0.005])  # s·q̇ < 0 on joints 2, 4, 6: their Coulomb step is clipped
    ed = np.array([0.02, 0.01, -0.03, 0.02, -0.01, 0.04])
    q_des, qd_des = Q + e, QD + ed
    pi0 = c.pi_hat.copy()
    c.torque(Q, QD, QDD, q_des, qd_des, QDD)
    s = ed + lam * e
    fv0, fc0 = assumed_friction(bare)
    ff = c.friction_factor
    visc = np.maximum(bare.damping + dt * gamma * ff * fv0**2 * QD * s, 0)
    coul = np.maximum(0.0 + dt * gamma * ff * fc0**2 * np.tanh(QD / 0.02) * s, 0)
    fs = c.layout.friction_slice
    np.testing.assert_allclose(c.pi_hat[fs], np.column_stack([visc, coul]).ravel(), rtol=1e-12, atol=1e-15)
    assert (coul == 0).sum() == 3 and (coul > 0).sum() == 3  # the clip acts on some joints, not on all
    ps = c.layout.payload_slice
    Y = regressor(bare, Q, QD, QDD + lam * ed, qd_ref=QD + ed + lam * e, payload=True, friction=True, smooth=0.02)
    p0 = pi0[ps]
    step = (
        dt * gamma * np.linalg.solve(fd_hessian(payload_parameters("rated")) + KAPPA * fd_hessian(p0), Y[:, ps].T @ s)
    )
    np.testing.assert_allclose(c.pi_hat[ps] - p0, step, rtol=1e-4, atol=1e-6 * np.abs(step).max())
    np.testing.assert_array_equal(c.pi_hat[:60], pi0[:60])
    np.testing.assert_allclose(c.demand, Y @ c.pi_hat + 50.0 * s, rtol=1e-12, atol=1e-9)


def test_slotine_li_full_freezes_after_a_saturated_period(irbf):
    c = ConsistentSlotineLi(irbf, "friction", gamma=1.0, lam=10.0)
    c.reset(Q, QD)
    c.torque(Q, QD, QDD, Q + 50.0, QD, QDD)  # a huge error: the torque saturates
    assert c.saturated.any()
    before = c.pi_hat.copy()
    c.torque(Q, QD, QDD, Q + 0.01, QD + 0.01, QDD)
    np.testing.assert_array_equal(c.pi_hat, before)
    c.saturation = "none"  # the thesis's law: it adapts after a clipped period too
    c.torque(Q, QD, QDD, Q + 50.0, QD, QDD)
    assert c.saturated.any()
    before = c.pi_hat.copy()
    c.torque(Q, QD, QDD, Q + 0.01, QD + 0.01, QDD)
    assert not np.array_equal(c.pi_hat, before)


def test_craig_full_mass_matrix_torque_and_update_written_out(irbf):
    """𝓜̂ is the mass matrix of the model with the payload estimate merged (composite-body algorithm, not the
    regressor); τ the inverse dynamics of that robot at q̈ = q̈_des + K_v ė + K_p e plus fc·tanh(q̇/ε); the friction
    update dt γ f₀² (q̇ ⊙ v, tanh(q̇/ε) ⊙ v) with v = 𝓜̂⁻¹ (e/4 + ė/2)."""
    gamma, dt = 1e-3, 1e-3
    c = ConsistentCraig(irbf, "payload+friction", gamma=gamma, Kp=90.0, Kv=15.0, dt=dt)
    c.reset(Q, QD)
    merged = with_payload(irbf, payload_parameters(PAYLOAD0))
    M = mass_matrix(merged, Q)
    np.testing.assert_allclose(c.mass_matrix_hat(Q), M, rtol=1e-10, atol=1e-10 * np.abs(M).max())
    e = np.array([0.01, -0.02, 0.015, -0.01, 0.02, 0.005])
    ed = np.array([0.02, 0.01, -0.03, 0.02, -0.01, 0.04])
    pi0 = c.pi_hat.copy()
    c.torque(Q, QD, QDD, Q + e, QD + ed, QDD)
    v = np.linalg.solve(M, 0.25 * e + 0.5 * ed)
    fv0, fc0 = assumed_friction(irbf)
    fs = c.layout.friction_slice
    dv = dt * gamma * fv0**2 * QD * v
    dc = dt * gamma * fc0**2 * np.tanh(QD / 0.02) * v
    np.testing.assert_allclose(
        c.pi_hat[fs] - pi0[fs], np.column_stack([dv, dc]).ravel(), rtol=1e-6, atol=1e-9 * np.abs(dc).max()
    )  # rounding: a difference of numbers near 100
    # the torque uses the updated estimate: undo the (tiny) update's effect by comparing with it applied
    a = QDD + 15.0 * ed + 90.0 * e
    upd = irbf.replace(damping=c.pi_hat[fs][0::2], friction=c.pi_hat[fs][1::2])
    ps = c.layout.payload_slice
    expect = inverse_dynamics(with_payload(upd, c.pi_hat[ps]), Q, QD, a) + upd.friction * np.tanh(QD / 0.02)
    np.testing.assert_allclose(c.demand, expect, rtol=1e-10, atol=1e-9 * np.abs(expect).max())


# ------------------------------------------------------------------------------------------------ gain rules
def heavier_column_regressor(model, q, qd, qdd):
    """The mass regressor by its definition (eq. 5.1): column k = the torque per kilogram of link k, from the
    inverse dynamics of the robot with link k's density doubled minus the robot's own."""
    base = inverse_dynamics(model, q, qd, qdd)
    cols = []
    for k in range(model.dof):
        f = np.ones(model.dof)
        f[k] = 2.0
        cols.append((inverse_dynamics(model.scaled(f), q, qd, qdd) - base) / model.masses[k])
    return np.column_stack(cols)


def samples(traj, D):
    t = np.arange(int(round(D * gains.SAMPLES_PER_SECOND)) + 1) * (D / round(D * gains.SAMPLES_PER_SECOND))
    return traj.sample(t)


@pytest.fixture(scope="module")
def sine3(irb):
    return make_trajectory("joint-sine", irb, 3.0)


def test_study_rule_for_slotine_li_from_its_definition(irb, sine3):
    """Γ_k = m_k² / (T λ_max(diag(m) R diag(m))), R = ⟨Yᵀ K_D⁻¹ Y⟩: here R from the heavier-link regressor, and
    λ_max as the largest eigenvalue of R·diag(m²) (the same spectrum, another matrix)."""
    c = SlotineLi(irb, KD=np.array([900.0, 700.0, 400.0, 60.0, 30.0, 5.0]))
    Qs, QDs, QDDs = samples(sine3, 3.0)
    R = np.mean(
        [W.T @ np.diag(1 / c._KD_given) @ W for W in (heavier_column_regressor(irb, *x) for x in zip(Qs, QDs, QDDs))],
        axis=0,
    )
    np.testing.assert_allclose(gains.excitation(c, sine3, 3.0), R, rtol=1e-8, atol=1e-10 * np.abs(R).max())
    lam = np.linalg.eigvals(R @ np.diag(irb.masses**2)).real.max()
    np.testing.assert_allclose(gains.rule_gamma(c, sine3, 3.0, 0.2), irb.masses**2 / (0.2 * lam), rtol=1e-8)


def test_study_rule_for_craig_from_its_definition(irb, sine3):
    """Craig, SOA regressor: R = P₂ ⟨Wᵀ 𝓜⁻¹ K_p⁻¹ 𝓜⁻¹ W⟩ with P₂ = 1/4; the thesis's rank-one regressor: the
    docstring's closed form γ = ‖φ̂₀‖² / (T P₂ ⟨‖K_p^(-1/2) 𝓜⁻¹ τ̂‖²⟩), τ̂ the model's inverse dynamics."""
    Kp = np.array([100.0, 120.0, 90.0, 80.0, 110.0, 100.0])
    Qs, QDs, QDDs = samples(sine3, 3.0)
    c = AdaptiveComputedTorque(irb, Kp=Kp)
    R = np.zeros((6, 6))
    acc = 0.0
    for q, qd, qdd in zip(Qs, QDs, QDDs):
        X = np.linalg.solve(mass_matrix(irb, q), heavier_column_regressor(irb, q, qd, qdd))
        R += 0.25 * X.T @ np.diag(1 / Kp) @ X
        u = np.linalg.solve(mass_matrix(irb, q), inverse_dynamics(irb, q, qd, qdd)) / np.sqrt(Kp)
        acc += u @ u
    R /= len(Qs)
    np.testing.assert_allclose(gains.excitation(c, sine3, 3.0), R, rtol=1e-8, atol=1e-10 * np.abs(R).max())
    lam = np.linalg.eigvals(R @ np.diag(irb.masses**2)).real.max()
    np.testing.assert_allclose(gains.rule_gamma(c, sine3, 3.0, 0.1), irb.masses**2 / (0.1 * lam), rtol=1e-8)
    thesis = AdaptiveComputedTorque(irb, Kp=Kp, regressor="thesis")
    phi = irb.masses
    expect = (phi @ phi) / (0.1 * 0.25 * acc / len(Qs))
    assert gains.rule_gamma(thesis, sine3, 3.0, 0.1) == pytest.approx(expect, rel=1e-8)


@pytest.mark.parametrize("law", ["slotine-li", "craig"])
def test_full_vector_rule_and_friction_factor_from_their_definition(irbf, sine3, law):
    """γ = 1 / (T λ_max(R S)), R = ⟨Y_aᵀ K_D⁻¹ Y_a⟩ (Craig: P₂ ⟨Xᵀ K_p⁻¹ X⟩, X = 𝓜̂⁻¹ Y_a), S = blockdiag(H_ref⁻¹ for
    the payload, diag(f₀²) for friction); per_group: friction_factor = λ_max(R S) / λ_max(R_ff S_f)."""
    kd = np.array([900.0, 700.0, 400.0, 60.0, 30.0, 5.0])
    c = (
        ConsistentSlotineLi(irbf, "payload+friction", KD=kd)
        if law == "slotine-li"
        else ConsistentCraig(irbf, "payload+friction", Kp=kd / 5)
    )
    Qs, QDs, QDDs = samples(sine3, 3.0)
    cols = np.r_[60:70, 70:82]
    merged = with_payload(irbf, payload_parameters(PAYLOAD0))
    R = np.zeros((22, 22))
    for q, qd, qdd in zip(Qs, QDs, QDDs):
        Y = regressor(irbf, q, qd, qdd, payload=True, friction=True, smooth=0.02)[:, cols]
        if law == "slotine-li":
            R += Y.T @ np.diag(1 / kd) @ Y
        else:
            X = np.linalg.solve(mass_matrix(merged, q), Y)
            R += 0.25 * X.T @ np.diag(5 / kd) @ X
    R /= len(Qs)
    fv0, fc0 = assumed_friction(irbf)
    S = np.zeros((22, 22))
    S[:10, :10] = np.linalg.inv(fd_hessian(payload_parameters("rated")))
    S[10:, 10:] = np.diag(np.column_stack([fv0, fc0]).ravel() ** 2)
    top = np.linalg.eigvals(R @ S).real.max()
    top_f = np.linalg.eigvals(R[10:, 10:] @ S[10:, 10:]).real.max()
    g = rule_gamma(c, sine3, 3.0, 0.5, per_group=True)
    assert g == pytest.approx(1 / (0.5 * top), rel=1e-4)
    assert c.friction_factor == pytest.approx(top / top_f, rel=1e-4)
    assert c.friction_factor > 10  # the reason for per_group: friction is slow with γ alone


def test_rated_load_gains_are_the_double_pole_of_the_loaded_joint_inertia(irb):
    """K_p = ω² m_j/m̂_j, K_v = 2ω m_j/m̂_j, K_D = ω m_j, Λ = ω, with m_j the diagonal of 𝓜 of the robot carrying
    the rated payload, here from inverse dynamics differences (𝓜 e_j = τ(q, 0, e_j) − τ(q, 0, 0))."""
    loaded = with_payload(irb, payload_parameters("rated"))
    z = np.zeros(6)

    def diag(chain):
        g = inverse_dynamics(chain, Q, z, z)
        return np.array([inverse_dynamics(chain, Q, z, np.eye(6)[j])[j] - g[j] for j in range(6)])

    m, mh = diag(loaded), diag(irb)
    g = rated_load_gains(irb, Q, omega=7.0)
    np.testing.assert_allclose(g["Kp"], 49.0 * m / mh, rtol=1e-9)
    np.testing.assert_allclose(g["Kv"], 14.0 * m / mh, rtol=1e-9)
    np.testing.assert_allclose(g["KD"], 7.0 * m, rtol=1e-9)
    assert g["lam"] == 7.0
    assert m[5] / mh[5] > 100  # the wrist carries far more than its own inertia


def test_assumed_friction_by_hand(irb):
    """Coulomb = 2 % of the effort limit, viscous 2 % of it at the maximum speed: joint 1 of the IRB 6620
    (4400 N·m, 100 °/s) has 88 N·m and 88 / (100π/180) = 50.42 N·m·s/rad; the wrist's joint 6 (383 N·m,
    190 °/s) 7.66 N·m and 2.310 N·m·s/rad."""
    fv, fc = assumed_friction(irb)
    assert fc[0] == pytest.approx(88.0, rel=1e-12) and fc[5] == pytest.approx(7.66, rel=1e-12)
    assert fv[0] == pytest.approx(88.0 / np.radians(100.0), rel=1e-9)
    assert fv[5] == pytest.approx(7.66 / np.radians(190.0), rel=1e-9)
    f = with_friction(irb)
    np.testing.assert_array_equal(f.damping, fv)
    np.testing.assert_array_equal(f.friction, fc)
