"""Controllers, one control period at a time, against the public SOA functions they stand for.

Those functions run the same O(n) kernels as the laws; that is an independent check only because
test_core_pinocchio pins every one of them against Pinocchio. Craig's law, the most involved, is checked against
the explicit operator form (so.operators) instead."""

import numpy as np
import pytest

import soarobot as so
from soarobot.control import AdaptiveComputedTorque, ComputedTorque, Passivity, PDGravity, SlotineLi, make_controller

Q0 = np.array([0.0, 0.3, -0.3, 0.0, 0.6, 0.0])


@pytest.fixture(scope="module")
def model():
    """The IRB 6620 believed 1.5× heavier, with joint armature and damping so the known joint terms are exercised."""
    irb = so.load_irb6620()
    return irb.replace(armature=[2.0, 3.0, 1.5, 0.4, 0.3, 0.1], damping=[5.0, 8.0, 4.0, 1.0, 0.8, 0.5]).scaled(1.5)


@pytest.fixture(scope="module")
def state():
    rng = np.random.default_rng(7)
    q = Q0 + rng.normal(scale=0.2, size=6)
    qd, qdd = rng.normal(size=6), rng.normal(size=6)
    q_d = q + rng.normal(scale=0.01, size=6)
    return q, qd, qdd, q_d, qd + rng.normal(scale=0.05, size=6), rng.normal(size=6)


def test_computed_torque_is_eq_4_13(model, state):
    q, qd, qdd, q_d, qd_d, qdd_d = state
    c = ComputedTorque(model)
    c.reset(q, qd)
    v = qdd_d + 20.0 * (qd_d - qd) + 100.0 * (q_d - q)
    expected = so.mass_matrix(model, q) @ v + so.bias_forces(model, q, qd)
    tau = c.torque(q, qd, qdd, q_d, qd_d, qdd_d)
    assert np.abs(tau - expected).max() < 1e-9 * np.abs(expected).max()
    assert not c.saturated.any()


def operator_torque(chain, q, qd, qdd):
    """τ = 𝓜θ̈ + C from the explicit operators 𝓜 = HᵀΦᵀMΦH and C (eqs. 3.43–3.44), not the O(n) recursions
    the control laws call: an independent reference for them."""
    ops = so.operators(chain, q, qd)
    return ops.mass_matrix @ qdd + ops.bias


def test_craig_update_is_eq_5_25_then_torque_eq_5_24(model, state):
    """Every quantity of the expected step from the operator form: W column k is the change of τ per kg of
    link k (τ is linear in the masses, eq. 5.1), M̂ the operator mass matrix at φ̂."""
    q, qd, qdd, q_d, qd_d, qdd_d = state
    c = AdaptiveComputedTorque(model, gamma=[500.0, 600.0, 700.0, 800.0, 900.0, 1000.0], dt=1e-3)
    c.reset(q, qd)
    phi0 = c.phi_hat.copy()
    assert np.array_equal(phi0, model.masses)
    e, ed = q_d - q, qd_d - qd
    tau0 = operator_torque(model.with_masses(phi0), q, qd, qdd)
    W = np.column_stack(
        [
            (operator_torque(model.with_masses(phi0 + phi0[k] * np.eye(6)[k]), q, qd, qdd) - tau0) / phi0[k]
            for k in range(6)
        ]
    )
    Mh = so.operators(model.with_masses(phi0), q, qd).mass_matrix
    phi1 = phi0 + 1e-3 * c.gamma * (W.T @ np.linalg.solve(Mh, 0.25 * e + 0.5 * ed))
    tau = c.torque(q, qd, qdd, q_d, qd_d, qdd_d)
    assert np.abs(c.phi_hat - phi1).max() < 1e-12 * phi1.max()
    assert np.abs(phi1 - phi0).max() > 1e-6 * phi0.max()  # the step is far larger than the tolerance
    v = qdd_d + 20.0 * ed + 100.0 * e
    expected = operator_torque(model.with_masses(phi1), q, qd, v)
    assert np.abs(tau - expected).max() < 1e-9 * np.abs(expected).max()


def test_thesis_regressor_is_rank_one_and_moves_all_masses_together(model, state):
    q, qd, qdd, q_d, qd_d, qdd_d = state
    c = AdaptiveComputedTorque(model, regressor="thesis")
    c.reset(q, qd)
    phi0 = c.phi_hat.copy()
    tau_hat = so.mass_regressor(model, q, qd, qdd) @ phi0  # the estimated model's link torques at the measured q̈
    W = np.outer(tau_hat, phi0) / (phi0 @ phi0)  # eq. 5.27, W = τ̂ φ̂^#, so that W φ̂ = τ̂
    Mh = so.mass_matrix(model, q)
    step = 1e-3 * 500.0 * (W.T @ np.linalg.solve(Mh, 0.25 * (q_d - q) + 0.5 * (qd_d - qd)))
    c.torque(q, qd, qdd, q_d, qd_d, qdd_d)
    assert np.abs(c.phi_hat - (phi0 + step)).max() < 1e-12 * phi0.max()
    ratio = (c.phi_hat - phi0) / phi0
    assert np.allclose(ratio, ratio[0], rtol=1e-9)  # the update is a common factor: the links are not separated


def test_slotine_li_law(model, state):
    q, qd, qdd, q_d, qd_d, qdd_d = state
    c = SlotineLi(model, lam=[10, 9, 8, 7, 6, 5], gamma=500.0)
    c.reset(Q0, np.zeros(6))
    lam = np.array([10, 9, 8, 7, 6, 5.0])
    assert np.allclose(c.KD, lam * np.diag(so.mass_matrix(model, Q0)))
    e, ed = q_d - q, qd_d - qd
    s, qdr, qddr = ed + lam * e, qd_d + lam * e, qdd_d + lam * ed
    Y = so.mass_regressor(model, q, qd, qddr, qd_ref=qdr)
    phi1 = model.masses + 1e-3 * 500.0 * Y.T @ s
    tau = c.torque(q, qd, np.full(6, np.nan), q_d, qd_d, qdd_d)  # q̈ is not used
    assert np.abs(c.phi_hat - phi1).max() < 1e-12 * phi1.max()
    expected = Y @ phi1 + c.KD * s + model.armature * qddr + model.damping * qd
    assert np.abs(tau - expected).max() < 1e-9 * np.abs(expected).max()
    # with q̇_r = q̇ and q̈_r = q̈ the regressor part is the inverse dynamics of the model
    c2 = SlotineLi(model, KD=np.ones(6), gamma=1e-12)
    c2.reset(q, qd)
    tau2 = c2.torque(q, qd, qdd, q, qd, qdd)
    assert np.abs(tau2 - so.inverse_dynamics(model, q, qd, qdd)).max() < 1e-9 * np.abs(tau2).max()


def test_passivity_law_is_slotine_li_with_the_masses_held(model, state):
    """τ = 𝓜 q̈_r + C q̇_r + g + K_D s (+ the joint terms), checked against the mass regressor at the model's masses
    and, with q̇_r = q̇ and q̈_r = q̈, against the inverse dynamics; the estimate stays None."""
    q, qd, qdd, q_d, qd_d, qdd_d = state
    c = Passivity(model, lam=[10, 9, 8, 7, 6, 5])
    c.reset(Q0, np.zeros(6))
    lam = np.array([10, 9, 8, 7, 6, 5.0])
    assert np.allclose(c.state.KD, lam * np.diag(so.mass_matrix(model, Q0))) and c.phi_hat is None
    e, ed = q_d - q, qd_d - qd
    s, qdr, qddr = ed + lam * e, qd_d + lam * e, qdd_d + lam * ed
    Y = so.mass_regressor(model, q, qd, qddr, qd_ref=qdr)
    tau = c.torque(q, qd, np.full(6, np.nan), q_d, qd_d, qdd_d)  # q̈ is not used
    expected = Y @ model.masses + c.state.KD * s + model.armature * qddr + model.damping * qd
    assert np.abs(c.demand - expected).max() < 1e-9 * np.abs(expected).max()
    assert np.array_equal(tau, np.clip(c.demand, -c.limits, c.limits))
    c2 = Passivity(model, KD=np.ones(6))
    c2.reset(q, qd)
    tau2 = c2.torque(q, qd, qdd, q, qd, qdd)
    assert np.abs(tau2 - so.inverse_dynamics(model, q, qd, qdd)).max() < 1e-9 * np.abs(tau2).max()


@pytest.mark.parametrize("plant", ["soa", "mujoco"])
def test_passivity_law_tracks_the_irb6620(plant):
    """On the IRB 6620, a 4 s joint sinusoid. With the exact model the law tracks to within 2 mrad over the second
    half (on the SOA plant 0.9 mrad, rms 0.23 mrad; computed torque's rms 0.07 mrad, Slotine–Li's 0.17 mrad): no
    worse than five times computed torque and twice Slotine–Li. With the model 1.5x too heavy its error stays
    bounded (SOA: rms 0.12 rad, below 1 rad everywhere) but, with nothing to adapt and no cancellation, it is
    far above computed torque's (rms 13 mrad) and Slotine–Li's (10 mrad): adaptation is what keeps it small."""
    from soarobot.simulation.scenario import run_scenario

    runs = {
        (law, k): run_scenario(law, "joint-sine", k, 4.0, plant=plant)
        for law in ("passivity", "slotine-li", "ctc")
        for k in (1.0, 1.5)
    }
    m = {key: r.metrics for key, r in runs.items()}
    exact = m[("passivity", 1.0)]
    assert exact["max_second_half"] < 2e-3
    assert exact["rms_second_half"] < 2 * m[("slotine-li", 1.0)]["rms_second_half"]
    assert exact["rms_second_half"] < 5 * m[("ctc", 1.0)]["rms_second_half"]
    wrong = runs[("passivity", 1.5)]
    assert wrong.diverged is None and np.abs(wrong.q - wrong.q_des).max() < 1.0
    assert m[("slotine-li", 1.5)]["rms"] < 0.2 * m[("passivity", 1.5)]["rms"]
    assert m[("ctc", 1.5)]["rms"] < 0.2 * m[("passivity", 1.5)]["rms"]


def test_pd_gravity(model, state):
    q, qd, qdd, q_d, qd_d, _ = state
    c = PDGravity(model)
    c.reset(Q0, np.zeros(6))
    d = np.diag(so.mass_matrix(model, Q0))
    tau = c.torque(q, qd, qdd, q_d, qd_d, np.zeros(6))
    expected = 100.0 * d * (q_d - q) + 20.0 * d * (qd_d - qd) + so.gravity_torques(model, q)
    assert np.abs(tau - expected).max() < 1e-9 * np.abs(expected).max()


def test_saturation_at_the_model_limits_keeps_the_demand(model, state):
    q, qd, qdd, q_d, qd_d, qdd_d = state
    c = ComputedTorque(model, Kp=1e5, Kv=1e3)
    c.reset(q, qd)
    far = q_d + np.array([0.5, -0.5, 0.5, -0.5, 0.5, -0.5])
    tau = c.torque(q, qd, qdd, far, qd_d, qdd_d)
    lim = model.effort_limits
    assert c.saturated.all()
    assert np.array_equal(np.abs(tau), lim)
    assert np.array_equal(np.sign(tau), np.sign(c.demand))
    assert (np.abs(c.demand) > lim).all()


def test_projection_keeps_estimates_in_bounds(model, state):
    q, qd, qdd, q_d, qd_d, qdd_d = state
    lo, hi = 0.5 * model.masses, 2.0 * model.masses
    for cls, kw in ((AdaptiveComputedTorque, {}), (SlotineLi, {})):
        c = cls(model, gamma=1e12, m_min=lo, m_max=hi, **kw)
        c.reset(q, qd)
        c.torque(q, qd, qdd, q_d + 0.3, qd_d + 1.0, qdd_d)
        assert ((c.phi_hat == lo) | (c.phi_hat == hi)).all()
        c.reset(q, qd)
        assert np.array_equal(c.phi_hat, model.masses)


def test_bad_inputs_are_refused(model, state):
    q, qd, qdd, q_d, qd_d, qdd_d = state
    c = make_controller("act", model)
    c.reset(q, qd)
    bad = q.copy()
    bad[2] = np.nan
    with pytest.raises(so.SoarobotError, match=r"measured q\[2\]"):
        c.torque(bad, qd, qdd, q_d, qd_d, qdd_d)
    bad = qdd.copy()
    bad[4] = np.inf
    with pytest.raises(so.SoarobotError, match=r"measured qdd\[4\]"):
        c.torque(q, qd, bad, q_d, qd_d, qdd_d)
    with pytest.raises(so.SoarobotError, match="unknown controller"):
        make_controller("lqr", model)
    with pytest.raises(so.SoarobotError, match=r"Kp\[0\]"):
        ComputedTorque(model, Kp=-1.0)
    with pytest.raises(so.SoarobotError, match="m_min"):
        SlotineLi(model, m_min=model.masses, m_max=model.masses)
    with pytest.raises(so.SoarobotError, match="regressor"):
        AdaptiveComputedTorque(model, regressor="dh")


@pytest.mark.parametrize("name", ["ctc", "act", "slotine-li", "pdg"])
def test_torque_inputs_of_the_wrong_shape_are_refused_and_lists_accepted(model, state, name):
    """The compiled steps read n entries of each input without bounds checks: a shorter vector must be refused,
    not read past its end."""
    q, qd, qdd, q_d, qd_d, qdd_d = state
    c = make_controller(name, model)
    c.reset(q, qd)
    ref = c.torque(q, qd, qdd, q_d, qd_d, qdd_d).copy()
    c.reset(q, qd)
    assert np.array_equal(c.torque(list(q), list(qd), list(qdd), list(q_d), list(qd_d), list(qdd_d)), ref)
    args = [q, qd, qdd, q_d, qd_d, qdd_d]
    names = ["measured q", "measured qd", "measured qdd", "q_des", "qd_des", "qdd_des"]
    for i, label in enumerate(names):
        if i == 2 and not c.needs_acceleration:
            continue  # q̈ is not an input of this law
        short = list(args)
        short[i] = args[i][:5]
        with pytest.raises(so.SoarobotError, match=rf"{label} must have shape \(6,\), got \(5,\)"):
            c.torque(*short)
