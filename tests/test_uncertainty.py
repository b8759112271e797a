"""Issue 16: the uncertain plant (payload, friction, per-parameter perturbation) and the consistent full-vector
Slotine–Li law (soarobot.plant.uncertainty, soarobot.control.adaptive). The closed-loop runs take the compiled
loop, whose record is the Python loop's to the last bit (tests/test_loop_uncertainty.py)."""

import warnings

import numpy as np
import pytest

import soarobot as so
from soarobot.control.adaptive import ConsistentSlotineLi, consistency_margins, parameter_set, rule_gamma
from soarobot.recursions.dynamics import inverse_dynamics
from soarobot.foundation.errors import SoarobotError
from soarobot.recursions.export import mjcf_for_chain
from soarobot.plant import MujocoPlant, SoaPlant
from soarobot.recursions.regressors import parameter_vector, pseudo_inertia, regressor, with_payload
from soarobot.simulation.simulator import simulate
from soarobot.simulation.scenario import make_trajectory
from soarobot.plant import PayloadPlant
from soarobot.plant.uncertainty import payload_parameters, perturb_inertial, with_friction


@pytest.fixture(scope="module")
def irb():
    return so.load_irb6620()


def test_perturbed_links_stay_consistent_and_differ(irb):
    for seed in range(5):
        t = perturb_inertial(irb, 0.3, seed)
        for k, pi in enumerate(t.inertial_parameters()):
            assert np.linalg.eigvalsh(pseudo_inertia(pi)).min() > 0
            assert abs(t.masses[k] / irb.masses[k] - 1) <= 0.3 + 1e-12
        assert not np.allclose(t.inertial_parameters(), irb.inertial_parameters(), rtol=1e-3)
    np.testing.assert_array_equal(
        perturb_inertial(irb, 0.3, 7).inertial_parameters(), perturb_inertial(irb, 0.3, 7).inertial_parameters()
    )


def test_tau_equals_Y_pi_with_payload_and_friction_on_the_perturbed_plant(irb):
    truth = with_friction(perturb_inertial(irb, 0.3, 3))
    p = payload_parameters("rated")
    pi = parameter_vector(truth, payload=p, friction=True)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-1, 1, (3, 6))
        Y = regressor(truth, q, qd, qdd, payload=True, friction=True)
        expect = inverse_dynamics(with_payload(truth, p), q, qd, qdd) + truth.friction * np.sign(qd)
        np.testing.assert_allclose(Y @ pi, expect, rtol=1e-10, atol=1e-8 * np.abs(expect).max())


def test_payload_event_equals_the_merged_export(irb, tmp_path):
    truth = with_friction(irb)
    q, qd = np.array([0.3, 0.2, -0.4, 0.5, 0.6, 0.7]), np.array([0.5, -0.3, 0.2, 0.4, -0.6, 0.8])
    picked = PayloadPlant(truth, tmp_path / "a", events=[(0.0, "rated")])
    (tmp_path / "b").mkdir()
    merged = with_payload(truth, payload_parameters("rated"))
    ref = MujocoPlant(merged, mjcf_for_chain(merged, tmp_path / "b", visuals=False))
    picked.reset(q, qd)
    ref.reset(q, qd)
    picked.step(np.zeros(6))  # the event fires before the first period
    ref.step(np.zeros(6))
    np.testing.assert_allclose(picked.q, ref.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(picked.true_masses, ref.true_masses, rtol=1e-12)
    bare = PayloadPlant(truth, tmp_path / "c")
    assert bare.true_masses[-1] == pytest.approx(irb.masses[-1])


def test_coulomb_friction_acts_and_the_closed_loop_stays_deterministic(irb, tmp_path):
    """The assumed friction reaches MuJoCo as joint damping and frictionloss (a constraint, not a sign(q̇) force),
    so two closed-loop runs of computed torque on the frictional plant are bit-identical, and differ from the run
    without friction."""
    from soarobot.control import make_controller

    D, dt = 0.5, 0.005
    traj = make_trajectory("joint-sine", irb, D)
    truth = with_friction(irb)
    runs = {}
    for name, chain in (("a", truth), ("b", truth), ("bare", irb)):
        plant = PayloadPlant(chain, tmp_path / name, control_dt=dt)
        if name == "a":
            np.testing.assert_array_equal(plant.m.dof_frictionloss, truth.friction)
            np.testing.assert_array_equal(plant.m.dof_damping, truth.damping)
        runs[name] = simulate(make_controller("ctc", irb, dt=dt), traj, plant, D, loop="python")
    assert np.array_equal(runs["a"].q, runs["b"].q) and np.array_equal(runs["a"].tau, runs["b"].tau)
    assert not np.allclose(runs["a"].q, runs["bare"].q, rtol=0, atol=1e-6)


def test_parameter_set_names():
    assert parameter_set("payload+friction") == (False, True, True)
    assert parameter_set("full") == (True, True, True)
    with pytest.raises(SoarobotError, match="masses"):
        parameter_set("masses+payload")


@pytest.mark.parametrize("params", ["payload+friction", "full"])
def test_estimates_stay_consistent_every_step_of_a_noisy_60s_run(irb, params):
    """60 s at a 5 ms control period, unknown rated payload, perturbed links and viscous friction, noisy q and
    q̇: after every period every adapted body's pseudo-inertia is positive definite and every friction
    estimate ≥ 0. (Tracking is not asserted: see the issue-16 report; "full" does not track here.)"""
    dt, D = 0.005, 60.0
    truth = with_payload(perturb_inertial(irb, 0.3, 1), payload_parameters("rated"))
    traj = make_trajectory("joint-sine", irb, D)
    c = ConsistentSlotineLi(irb, params, dt=dt)
    c.gamma = rule_gamma(c, traj, 10.0, 1.0)
    plant = SoaPlant(with_friction(truth, coulomb=0.0), control_dt=dt, physics_dt=dt / 5, noise=(1e-4, 1e-3, 0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        simulate(c, traj, plant, D, check=False)
    assert len(c.history) == int(round(D / dt))
    bodies = len(c.bodies)
    H = np.array(c.history)
    margins = np.array([consistency_margins(c, pi) for pi in H])
    assert margins[:, :bodies].min() > 0
    assert margins[:, bodies:].min() >= 0
    assert not np.allclose(H[-1], H[0])  # the estimates moved


@pytest.fixture(scope="module")
def rated_payload_runs(irb, tmp_path_factory):
    """20 s of the joint sinusoid on the MuJoCo IRB 6620 carrying the rated 150 kg, unknown to every controller;
    gains by adaptive.rated_load_gains; error = rms over the second half (after the estimates settle)."""
    from soarobot.control import make_controller
    from soarobot.control.gains import rule_gamma as mass_rule

    from soarobot.control.adaptive import rated_load_gains

    D, T = 20.0, 0.1
    traj = make_trajectory("joint-sine", irb, D)
    g = rated_load_gains(irb, traj.sample(np.array([0.0]))[0][0])
    folder = tmp_path_factory.mktemp("rated")
    masses0 = make_controller("slotine-li", irb, KD=g["KD"])
    payload = ConsistentSlotineLi(irb, "payload", KD=g["KD"])
    payload.gamma = rule_gamma(payload, traj, D, T)
    controllers = {
        "ctc": make_controller("ctc", irb, Kp=g["Kp"], Kv=g["Kv"]),
        "masses": make_controller("slotine-li", irb, KD=g["KD"], gamma=mass_rule(masses0, traj, D, T)),
        "payload": payload,
    }
    out = {}
    for name, c in controllers.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = simulate(c, traj, PayloadPlant(irb, folder, payload="rated"), D, allow_unstable=True)
        E = r.error[len(r.error) // 2 :]
        out[name] = float(np.sqrt((E**2).mean()))
    return out, payload


def test_payload_regressor_beats_computed_torque_under_unknown_rated_payload(rated_payload_runs):
    """Measured when built: payload-adaptive / computed torque = 0.196 (late rms 9.05e-3 vs 4.61e-2 rad); the
    test asks for a factor 4 (≤ 0.25). The estimate of the payload: 151.6 kg, COM z 0.268 m (truth 150, 0.3)."""
    err, c = rated_payload_runs
    assert err["payload"] <= 0.25 * err["ctc"]
    m, com = c.payload_estimate()
    assert abs(m - 150.0) < 15.0
    assert abs(com[2] - 0.3) < 0.06


def test_mass_only_law_cannot_reach_that_factor(rated_payload_runs):
    """Measured when built: mass-only Slotine–Li / computed torque = 0.882."""
    err, _ = rated_payload_runs
    assert err["masses"] > 0.25 * err["ctc"]


def test_craig_on_the_full_regressor_beats_computed_torque_under_cad_uncertainty(irb):
    """10 s on the SOA plant (5 ms period, noisy q and q̇), links perturbed by ±30 % per parameter. Measured when
    built: Craig on the inertial set / computed torque = 0.048 (5.13e-3 vs 1.07e-1 rad over the second half);
    the test asks for ≤ 0.1, with every estimate consistent after every period."""
    from soarobot.control.adaptive import ConsistentCraig
    from soarobot.control import make_controller

    D, dt = 10.0, 0.005
    traj = make_trajectory("joint-sine", irb, D)
    truth = perturb_inertial(irb, 0.3, 1)
    craig = ConsistentCraig(irb, "inertial", dt=dt)
    craig.gamma = rule_gamma(craig, traj, D, 0.1)
    err = {}
    for name, c in (("ctc", make_controller("ctc", irb, dt=dt)), ("craig", craig)):
        plant = SoaPlant(truth, control_dt=dt, physics_dt=dt / 5, noise=(1e-4, 1e-3, 0))
        err[name] = simulate(c, traj, plant, D).metrics["rms_second_half"]
    assert err["craig"] <= 0.1 * err["ctc"]
    assert min(consistency_margins(craig, pi).min() for pi in craig.history) > 0
