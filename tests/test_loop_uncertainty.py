"""Issue 32, item 2: the uncertainty runs in the compiled closed loop. The full-vector consistent laws
(soarobot.control.consistent, Slotine–Li and Craig with the log-det barrier's natural-gradient update) as plug-in
laws, and the payload plant's events (soarobot.plant.payload: a payload picked up and dropped between stretches),
against the reference Python loop: the same record, estimates and estimate history to the last bit."""

import warnings

import numpy as np
import pytest

import soarobot as so
from soarobot.control import make_controller
from soarobot.control.adaptive import ConsistentCraig, ConsistentSlotineLi
from soarobot.control.trajectories import JointSine
from soarobot.plant import PayloadPlant, SoaPlant
from soarobot.plant.uncertainty import payload_parameters, perturb_inertial, with_friction
from soarobot.simulation import loop
from soarobot.simulation.simulator import RESULT_ARRAYS, simulate

SINE = JointSine([0.0, 0.3, -0.3, 0.0, 0.6, 0.0], [0.3, 0.25, 0.25, 0.5, 0.4, 0.6], 0.5)
FULL = {"slotine-li-full": ConsistentSlotineLi, "act-full": ConsistentCraig}
# γ large enough that every adapted group moves in a few tenths of a second (the study's rule gives 5e-3 to 1e-2
# for 20 s runs), the friction group faster still
GAMMA = {"slotine-li-full": 0.05, "act-full": 0.5}


@pytest.fixture(scope="module")
def irb():
    return so.load_irb6620()


@pytest.fixture(scope="module")
def truth(irb):
    return with_friction(perturb_inertial(irb, 0.3, 2))


def _both(make_controller_, make_plant, duration, **kw):
    """The run in both loops, each on a fresh controller and plant: [(result, plant, controller)] × 2."""
    out = []
    for which in ("python", "compiled"):
        c, p = make_controller_(), make_plant()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out.append((simulate(c, SINE, p, duration, loop=which, allow_unstable=True, **kw), p, c))
    return out


def _assert_same(pair):
    (a, pa, ca), (b, pb, cb) = pair
    assert a.config["loop"] == "python" and b.config["loop"] == "compiled", b.config["loop"]
    for k in RESULT_ARRAYS:
        x, y = getattr(a, k), getattr(b, k)
        assert (x is None and y is None) or np.array_equal(x, y, equal_nan=True), k
    assert pa.time == pb.time and np.array_equal(pa.q, pb.q) and np.array_equal(pa.qdd, pb.qdd)
    assert pa._rng.standard_normal() == pb._rng.standard_normal()
    assert np.array_equal(ca.demand, cb.demand)
    if isinstance(ca, ConsistentSlotineLi):
        assert np.array_equal(ca.pi_hat, cb.pi_hat)
        assert np.array_equal(np.array(ca.history), np.array(cb.history))
    return a, ca


def _full_law(law, model, params="full", **kw):
    c = FULL[law](model, params, gamma=GAMMA[law], **kw)
    c.friction_factor = 20.0
    return c


@pytest.mark.parametrize("law", list(FULL))
@pytest.mark.parametrize("plant", ["mujoco", "soa"])
def test_full_vector_laws_compiled_equal_python(irb, truth, tmp_path, law, plant):
    """The full vector (links, payload, friction) on a robot whose every link is off by up to ±30 % and that has
    friction, carrying the rated payload, with noisy q and q̇: the estimates of every group move, and both loops
    agree to the bit, the full estimate's history included. On MuJoCo Craig's law reads q̈, so its loop takes each
    period's first step in parts (loop._mujoco_steps)."""

    def make_plant():
        noise = {"noise": (1e-6, 1e-5, 0.0), "seed": 3}
        if plant == "soa":
            from soarobot.recursions.regressors import with_payload

            return SoaPlant(with_payload(truth, payload_parameters("rated")), **noise)
        return PayloadPlant(truth, tmp_path / "m", payload="rated", **noise)

    pair = _both(lambda: _full_law(law, irb), make_plant, 0.4)
    a, c = _assert_same(pair)
    H = np.array(c.history)
    assert H.shape == (400, c.layout.size) and loop.unavailable(c, pair[1][1]) is None
    moved = np.abs(H[-1] - H[0])
    for group in (slice(0, 60), c.layout.payload_slice, c.layout.friction_slice):
        assert moved[group].max() > 0, group
    assert a.metrics["rms"] > 1e-4


@pytest.mark.parametrize("law", ["slotine-li-full", "act-full", "ctc", "act"])
def test_payload_picked_up_and_dropped_compiled_equals_python(irb, tmp_path, law):
    """The rated payload picked up at 0.1 s and dropped at 0.25 s (a time between two periods' starts, which the
    plant rounds to the next period): the compiled loop stops its stretch at each event and the plant makes it
    before that period's physics, as in the Python loop; for a law that reads q̈ (the MuJoCo plant then ends each
    period with mj_forward) that period's first step is a whole mj_step. Noisy measurement, so the draws must
    continue across the split stretches."""

    def make_plant():
        events = [(0.1, "rated"), (0.2505, None)]
        return PayloadPlant(with_friction(irb), tmp_path / "m", events=events, noise=(1e-6, 1e-5, 1e-3), seed=7)

    def make_law():
        return _full_law(law, irb, "payload+friction") if law in FULL else make_controller(law, irb.scaled(1.2))

    pair = _both(make_law, make_plant, 0.35)
    a, _ = _assert_same(pair)
    pb = pair[1][1]
    assert pb.true_payload is None and pb._next == 2 and loop.unavailable(pair[1][2], pb) is None
    # the payload acted: the same run without events leaves this one at the pick-up's period (k = 100)
    bare = PayloadPlant(with_friction(irb), tmp_path / "m", noise=(1e-6, 1e-5, 1e-3), seed=7)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = simulate(make_law(), SINE, bare, 0.35, allow_unstable=True)
    assert np.array_equal(a.q[:101], ref.q[:101]) and np.abs(a.q - ref.q).max() > 1e-4


def test_the_period_after_a_payload_event_needs_its_whole_first_step(irb, tmp_path, monkeypatch):
    """Without the whole mj_step in the period after the event (loop.WHOLE_STEPS), Craig's loop would reuse the
    forward pass made at the old inertia and leave the Python loop's record: the change of inertia is seen."""
    from soarobot.foundation.mujoco_compat import c_step_parts

    if c_step_parts("rk4")[0] == 0:
        pytest.skip("MuJoCo's step parts are not reachable: every step is a whole mj_step")

    def make_plant():
        return PayloadPlant(irb, tmp_path / "m", events=[(0.05, "rated")])

    monkeypatch.setattr(loop, "WHOLE_STEPS", c_step_parts("rk4"))
    (a, *_), (b, *_) = _both(lambda: make_controller("act", irb), make_plant, 0.1)
    assert np.array_equal(a.q[:51], b.q[:51]) and not np.array_equal(a.q, b.q)


def test_full_vector_law_refused_in_the_compiled_loop_names_the_body(irb, tmp_path):
    """A body whose estimate is not physically consistent: the compiled loop stops at that period and the law's
    own message (from the same step run again) names the body."""
    from soarobot.foundation.errors import SoarobotError

    c = _full_law("slotine-li-full", irb, "payload")
    c._pi0[60] = -1.0  # a payload of negative mass: its pseudo-inertia is not positive definite
    with pytest.raises(SoarobotError, match="body 7 estimate lost positive definiteness"):
        simulate(c, SINE, SoaPlant(irb), 0.05, loop="compiled")


@pytest.mark.parametrize("law", ["slotine-li-full", "ctc"])
def test_payload_pickup_on_the_industrial_plant_compiled_equals_python(irb, tmp_path, law):
    """The realistic group's payload runs (realistic plant, soarobot.simulation.loop._run_stepwise): the industrial
    preset (encoders, filters, delay, current loop, torque noise and ripple, elastic joints, Stribeck friction)
    on the payload plant, the rated payload picked up at 0.05 s."""
    from soarobot.plant.realistic import plant_parts, realistic_physics_dt, with_known_motors

    parts = plant_parts("industrial")

    def make_plant():
        return PayloadPlant(
            with_friction(irb),
            tmp_path / "m",
            events=[(0.05, "rated")],
            realism=parts,
            preset="industrial",
            physics_dt=realistic_physics_dt(parts, 1e-3),
            noise=(1e-6, 1e-5, 0.0),
            seed=2,
        )

    model = with_known_motors(irb, parts)

    def make_law():
        return _full_law(law, model, "payload+friction") if law in FULL else make_controller(law, model)

    (a, pa, _), (b, pb, _) = pair = _both(make_law, make_plant, 0.12)
    _assert_same(pair)
    assert pb.realism is not None and pb.true_payload is not None
    assert np.array_equal(pa.realism.actuation.lag, pb.realism.actuation.lag)
    assert pa.realism._rng.standard_normal() == pb.realism._rng.standard_normal()


@pytest.mark.parametrize("law", list(FULL))
def test_simulate_runs_the_full_vector_laws_compiled_from_the_command_line(tmp_path, law):
    """The registry puts the full-vector laws on `soarobot simulate --controller` (their default set,
    payload + friction), and the run goes through the compiled loop."""
    import json

    from soarobot.cli import main

    out = tmp_path / "run"
    argv = ["-q", "simulate", "--controller", law, "--duration", "0.1", "--no-figures", "--out", str(out)]
    assert main(argv) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["loop"] == "compiled" and config["controller"]["type"] == law
    assert config["controller"]["params"] == "payload+friction"


@pytest.mark.parametrize("together", [False, True])
def test_the_compiled_loop_is_in_numbas_cache_after_a_run(irb, together):
    """The loop a run compiled is written to numba's cache, a law's own loop and the one loop of all laws alike,
    so that the next process loads it rather than compiling it again (a function passed to compiled code as a
    value is a dynamic global, which numba does not cache: a version of the loop that did so compiled in every
    process)."""
    import contextlib

    from soarobot.foundation import warmup

    with warmup.compile_laws_together() if together else contextlib.nullcontext():
        simulate(make_controller("pdg", irb), SINE, SoaPlant(irb), 0.01)
    kernel = loop._run
    magic = kernel.targetctx.codegen().magic_tuple()
    assert kernel.overloads and all(warmup._is_cached(kernel, magic, sig) for sig in kernel.overloads)
