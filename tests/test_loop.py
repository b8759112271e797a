"""The compiled closed loop (soarobot.simulation.loop) against the Python loop of simulate: the same record to the last bit."""

import contextlib
import re

import mujoco
import numpy as np
import pytest

import soarobot as so
from soarobot.control import ComputedTorque, make_controller
from soarobot.plant import MujocoPlant, PlantDiverged, SoaPlant
from soarobot.simulation.simulator import RESULT_ARRAYS, simulate
from soarobot.control.trajectories import JointSine


def _plant(kind, chain, **kw):
    return MujocoPlant(chain, so.irb6620_mjcf_path(), **kw) if kind == "mujoco" else SoaPlant(chain, **kw)


def _both(make_controller_, make_plant, trajectory, duration, **kw):
    """Run the same setup in both loops; return the two results and the two (plant, controller) pairs."""
    out = []
    for loop in ("python", "compiled"):
        c, p = make_controller_(), make_plant()
        out.append((simulate(c, trajectory, p, duration, loop=loop, **kw), p, c))
    return out


def _assert_same(a, b):
    for k in RESULT_ARRAYS:
        x, y = getattr(a, k), getattr(b, k)
        assert (x is None and y is None) or np.array_equal(x, y, equal_nan=True), k


MEASUREMENTS = {
    "ideal": {},
    "noisy": {"noise": (1e-5, 1e-4, 1e-2), "seed": 4},
    "filtered": {"acceleration": "filtered", "noise": (2e-6, 3e-5, 0.0), "seed": 1},
}


@pytest.mark.parametrize("plant", ["soa", "mujoco"])
@pytest.mark.parametrize("controller", ["ctc", "act", "slotine-li", "pdg", "passivity"])
@pytest.mark.parametrize("measurement", list(MEASUREMENTS))
def test_compiled_loop_gives_the_python_loops_record(irb, sine, plant, controller, measurement):
    (a, pa, ca), (b, pb, cb) = _both(
        lambda: make_controller(controller, irb.scaled(1.5)),
        lambda: _plant(plant, irb, **MEASUREMENTS[measurement]),
        sine,
        1.0,
    )
    assert a.config["loop"] == "python" and b.config["loop"] == "compiled"
    assert a.metrics["rms"] > 1e-5  # the model is wrong: a real error to track
    _assert_same(a, b)
    # the plant and the controller are left in the same state too
    assert pa.time == pb.time and np.array_equal(pa.q, pb.q) and np.array_equal(pa.qdd, pb.qdd)
    assert pa._rng.standard_normal() == pb._rng.standard_normal()
    assert np.array_equal(ca.demand, cb.demand)
    assert (ca.phi_hat is None and cb.phi_hat is None) or np.array_equal(ca.phi_hat, cb.phi_hat)


@pytest.mark.parametrize("plant", ["soa", "mujoco"])
@pytest.mark.parametrize(
    "controller,params",
    [
        ("act", {"saturation": "freeze"}),
        ("act", {"saturation": "project"}),
        ("act", {"saturation": "freeze", "regressor": "thesis"}),
        ("slotine-li", {"saturation": "freeze"}),
        ("slotine-li", {"saturation": "project"}),
    ],
)
def test_compiled_loop_gives_the_python_loops_record_with_a_saturation_policy(irb, plant, controller, params):
    """The adaptive laws' saturation policies (control.base.SATURATION) where the torque is clipped: the fast
    sinusoid of the study's sine-fast-x1.5 with the masses ×1.5, saturated in a fifth of the periods."""
    fast = JointSine([0.0, 0.3, -0.3, 0.0, 0.6, 0.0], [0.22, 0.2, 0.2, 0.34, 0.27, 0.43], 1.2)
    (a, *_), (b, *_) = _both(
        lambda: make_controller(controller, irb.scaled(1.5), gamma=5e4, **params), lambda: _plant(plant, irb), fast, 1.0
    )
    assert a.saturated.any(axis=1).mean() > 0.1
    assert np.abs(np.diff(a.phi_hat, axis=0)).max() > 0
    _assert_same(a, b)


def test_compiled_loop_with_substeps_euler_and_the_thesis_regressor(irb, sine):
    for plant in ("soa", "mujoco"):
        (a, *_), (b, *_) = _both(
            lambda: make_controller("act", irb.scaled(2.0), dt=4e-3, regressor="thesis"),
            lambda: _plant(plant, irb, control_dt=4e-3, physics_dt=1e-3, integrator="euler"),
            sine,
            2.0,
        )
        assert len(a.time) == 500
        _assert_same(a, b)


@pytest.mark.parametrize("integrator", ["rk4", "euler", "implicit", "implicitfast"])
def test_craigs_loop_steps_mujoco_in_parts_to_the_same_bit_with_a_joint_at_its_stop(irb, integrator):
    """Craig's law reads q̈, so each MuJoCo period ends with mj_forward and the next step skips the position and
    velocity stages it computed (loop._mujoco_steps): the same record as the Python loop's mj_step, also while
    joint 2 presses on its range's stop (a constraint) and with four physics steps a period."""
    past_the_stop = JointSine([0.0, 2.3, -0.3, 0.0, 0.6, 0.0], [0.5, 0.4, 0.4, 0.8, 0.6, 1.0], 0.25)
    for control_dt in (1e-3, 4e-3):
        (a, pa, _), (b, pb, _) = _both(
            lambda: make_controller("act", irb.scaled(1.5), dt=control_dt),
            lambda: _plant("mujoco", irb, integrator=integrator, control_dt=control_dt),
            past_the_stop,
            1.0,
            check=False,
        )
        assert pb.track_acceleration and a.q[:, 1].max() > irb.upper[1]
        _assert_same(a, b)
        assert np.array_equal(pa.qdd, pb.qdd)


def test_compiled_loop_maps_joints_and_gears_of_a_reordered_mjcf(irb, sine, tmp_path):
    """An MJCF whose first joint and motor are not the robot's, and whose motors have gear 2: the index maps
    and the gear division of the MuJoCo plant are taken by the compiled loop as by the Python one."""
    text = so.irb6620_mjcf_path().read_text()
    text = text.replace(
        "<worldbody>",
        '<worldbody>\n    <body name="cart" pos="3 0 0"><joint name="cart" type="slide" '
        'axis="1 0 0"/><inertial pos="0 0 0" mass="5" diaginertia="1 1 1"/></body>',
        1,
    )
    text = text.replace("<actuator>", '<actuator>\n    <motor name="cart" joint="cart" gear="1" ctrlrange="-1 1"/>', 1)
    for lo, hi in re.findall(r'gear="1" ctrlrange="(-[\d.]+) ([\d.]+)"', text):
        text = text.replace(f'gear="1" ctrlrange="{lo} {hi}"', f'gear="2" ctrlrange="{float(lo) / 2} {float(hi) / 2}"')
    path = tmp_path / "irb6620_cart.xml"
    path.write_text(text)
    make = lambda: MujocoPlant(irb, path)  # noqa: E731
    p = make()
    assert not p._contiguous and np.array_equal(p.gear, np.full(6, 2.0)) and np.allclose(p.limits, irb.effort_limits)
    (a, *_), (b, *_) = _both(lambda: make_controller("slotine-li", irb.scaled(0.5)), make, sine, 1.0)
    _assert_same(a, b)
    ref = simulate(make_controller("slotine-li", irb.scaled(0.5)), sine, SoaPlant(irb), 1.0)
    assert np.abs(b.q - ref.q).max() < 1e-9  # and it is still the same robot


def test_compiled_loop_stops_a_diverging_run_where_the_python_loop_does(irb, sine, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to MUJOCO_LOG.TXT in the working folder
    unlimited = irb.replace(effort_limits=np.full(6, np.inf))

    def mujoco_plant():
        model = mujoco.MjModel.from_xml_path(str(so.irb6620_mjcf_path()))
        model.actuator_ctrllimited[:] = 0
        return MujocoPlant(unlimited, model=model, control_dt=4e-3, physics_dt=4e-3)

    for make_plant in (mujoco_plant, lambda: SoaPlant(unlimited, control_dt=4e-3, physics_dt=4e-3)):
        errors = []
        for loop in ("python", "compiled"):
            c = make_controller("ctc", unlimited, Kp=1e7, Kv=2e3, dt=4e-3)
            with pytest.warns(so.SoarobotWarning), pytest.raises(PlantDiverged) as info:
                simulate(c, sine, make_plant(), 10.0, q0=sine.evaluate(0.0)[0] + 0.01, allow_unstable=True, loop=loop)
            errors.append(info.value)
        a, b = errors
        assert str(a) == str(b) and a.time == b.time
        assert 0 < len(a.result.time) < 2500
        _assert_same(a.result, b.result)


class _NanAfter(JointSine):
    """A sinusoid whose reference stops being finite after t = 0.3 s."""

    def sample(self, times):
        q, qd, qdd = super().sample(times)
        qdd[np.asarray(times) > 0.3] = np.nan
        return q, qd, qdd


def test_compiled_loop_raises_the_laws_own_error(irb, sine):
    bad = _NanAfter(sine.offset, sine.amplitude, sine.frequency)
    messages = []
    for loop in ("python", "compiled"):
        with pytest.raises(so.SoarobotError) as info:
            simulate(make_controller("ctc", irb), bad, SoaPlant(irb), 1.0, check=False, loop=loop)
        messages.append(str(info.value))
    assert messages[0] == messages[1] and "not finite" in messages[0]


class _MyComputedTorque(ComputedTorque):
    """A user's subclass: its own torque must be what runs."""

    def torque(self, q, qd, qdd, q_d, qd_d, qdd_d):
        return 0.5 * super().torque(q, qd, qdd, q_d, qd_d, qdd_d)


def test_subclasses_run_in_the_python_loop(irb, sine):
    c = _MyComputedTorque(irb)
    with pytest.raises(so.SoarobotError, match="_MyComputedTorque is not one of the built-in"):
        simulate(c, sine, SoaPlant(irb), 0.1, loop="compiled")
    r = simulate(c, sine, SoaPlant(irb), 0.5)
    assert r.config["loop"].startswith("python (controller class _MyComputedTorque")
    plain = simulate(ComputedTorque(irb), sine, SoaPlant(irb), 0.5)
    assert np.abs(r.tau[1:] - plain.tau[1:]).max() > 1.0  # the halved torque did run
    with pytest.raises(so.SoarobotError, match="loop must be one of"):
        simulate(ComputedTorque(irb), sine, SoaPlant(irb), 0.1, loop="fast")


def test_progress_is_reported_alike(irb, sine):
    calls = {}
    for loop in ("python", "compiled"):
        seen = calls[loop] = []
        simulate(make_controller("ctc", irb), sine, SoaPlant(irb), 0.503, progress=seen.append, loop=loop)
    assert calls["python"] == calls["compiled"] and len(calls["python"]) == 20 and calls["python"][-1] < 1.0


class _WrongShape(JointSine):
    """A trajectory whose sample() drops the last joint of q̈_d."""

    def sample(self, times):
        q, qd, qdd = super().sample(times)
        return q, qd, qdd[:, :-1]


def test_trajectory_samples_of_the_wrong_shape_are_refused(irb, sine):
    bad = _WrongShape(sine.offset, sine.amplitude, sine.frequency)
    for loop in ("python", "compiled"):
        with pytest.raises(so.SoarobotError, match=r"qdd_des of shape \(100, 5\) for 100 times, expected \(100, 6\)"):
            simulate(make_controller("ctc", irb), bad, SoaPlant(irb), 0.1, check=False, loop=loop)


def test_each_law_has_a_compiled_loop_of_its_own_and_its_first_run_says_so(irb, sine, monkeypatch):
    """One compiled loop per law and plant: the loop is typed by the law's state alone, so numba never types (nor
    compiles) the other laws' kernels; the first run of a law's loop in a process announces it unless it is
    compiled or cached already."""
    from soarobot.simulation import loop as loop_mod
    from soarobot.foundation import warmup

    monkeypatch.setattr(loop_mod, "_CHECKED", set())
    real, calls, said = loop_mod._run, [], []
    monkeypatch.setattr(loop_mod, "_run", lambda *args: calls.append(args) or real(*args))

    @contextlib.contextmanager
    def compiling(text):  # what the loop says around a compile (warmup.compiling)
        said.append(text)
        yield

    monkeypatch.setattr(loop_mod, "compiling", compiling)
    first = []
    for law in ("ctc", "pdg", "ctc"):
        simulate(make_controller(law, irb), sine, SoaPlant(irb), 0.01)
        first.append(calls[0])
        calls.clear()
    calls = first
    sigs = [tuple(real.typeof_pyval(a) for a in args) for args in calls]
    assert sigs[0] != sigs[1] and sigs[0] == sigs[2] and all(s in real.overloads for s in sigs)
    assert [type(args[1]).__module__ for args in calls] == [
        "soarobot.control.ctc",
        "soarobot.control.pdg",
        "soarobot.control.ctc",
    ]
    assert all(warmup.compiled_for(real, args) for args in calls) and said == []  # compiled: nothing to say
    monkeypatch.setattr(loop_mod, "compiled_for", lambda kernel, args: False)  # as if the cache were empty
    simulate(make_controller("pdg", irb), sine, SoaPlant(irb), 0.01)
    assert said == []  # looked up once a process, the first time
    monkeypatch.setattr(loop_mod, "_CHECKED", set())  # as in a new process
    simulate(make_controller("pdg", irb), sine, SoaPlant(irb), 0.01)
    assert len(said) == 1 and said[0].startswith("compiling the closed loop for pdg on the soa plant (first run")


def test_a_compile_says_it_is_still_running_and_how_long_it_took(monkeypatch):
    """warmup.compiling: the announcement, a line every TICK seconds while the block runs, then its duration;
    nothing at all when no command listens."""
    import io
    import time

    from soarobot.foundation import warmup

    monkeypatch.setattr(warmup, "TICK", 0.05)
    out = io.StringIO()
    with warmup.compiling("compiling x"):  # no listener: silent
        time.sleep(0.01)
    warmup.listen("soarobot test", out)
    try:
        with warmup.compiling("compiling x (up to ~15 s)"):
            time.sleep(0.18)
    finally:
        warmup.listen(None)
    lines = out.getvalue().splitlines()
    assert lines[0] == "soarobot test: compiling x (up to ~15 s)"
    assert 2 <= sum(line == "soarobot test: still compiling (0 s)" for line in lines) <= 4
    took = float(lines[-1].removeprefix("soarobot test: compiled in ").removesuffix(" s"))
    assert 0.15 <= took < 1.0


def test_a_command_running_several_laws_gets_the_one_loop_of_all_laws(irb, sine):
    """Within compile_laws_together a law runs in the loop of all laws (a Together state: its own, and one of
    every other law, never stepped), with the record of its own loop to the last bit."""
    from soarobot.control.registry import BUILT_IN, JOINED_CLASSES, Together, state_for
    from soarobot.foundation.warmup import compile_laws_together, laws_together

    c = make_controller("pdg", irb)
    assert state_for(c, laws_together()) is c.state and not laws_together()
    together = state_for(c, True)
    assert isinstance(together, Together) and together.states[together.which] is c.state
    assert [type(s).__module__ for s in together.states] == [cls.__module__ for cls in JOINED_CLASSES]
    # the full-vector laws (TOGETHER = False) keep their own loop: their kernel would lengthen every command's
    full = [cls for cls in BUILT_IN if cls not in JOINED_CLASSES]
    assert [cls.name for cls in full] == ["slotine-li-full", "act-full"]
    assert all(
        state_for(cls(irb), True) is not None and not isinstance(state_for(cls(irb), True), Together) for cls in full
    )
    for law in ("pdg", "act"):
        alone = simulate(make_controller(law, irb.scaled(1.5)), sine, SoaPlant(irb), 0.2)
        with compile_laws_together():
            both = simulate(make_controller(law, irb.scaled(1.5)), sine, SoaPlant(irb), 0.2)
        assert alone.config["loop"] == both.config["loop"] == "compiled" and not laws_together()
        _assert_same(alone, both)
