"""API inputs (issue 14): arrays that are not real numbers (objects, dicts, bytes, strings such as "1",
complex numbers, masked arrays) and values that are not finite or beyond MAX_ABS are refused with one
SoarobotError naming the argument, instead of a raw TypeError, a silent coercion or NaN outputs; IK checks
its target and tolerance; PD + gravity refuses a NaN target as computed torque does; `view` on a display
that cannot be opened exits 2."""

from __future__ import annotations

import numpy as np
import pytest

import soarobot as so
from soarobot.foundation.checks import MAX_ABS, as_batch, as_matrix, as_pose, as_vector, positive_number
from soarobot.cli import main
from soarobot.foundation.errors import SoarobotError

N = 6
BAD = {
    "objects": (np.array([object()] * N, dtype=object), "must be real numbers"),
    "mixed-list": ([0.0, "a", 0, 0, 0, 0], "must be real numbers"),
    "dict": ({"q": 1}, "must be numbers"),
    "bytes": (b"\x00" * N, "must be numbers"),
    "string": ("1", "must be numbers"),
    "strings": (np.array(["1"] * N), "must be real numbers, got strings"),
    "complex": ([1 + 2j] + [0] * (N - 1), "complex"),
    "complex-array": (np.zeros(N, complex), "complex"),
    "masked": (np.ma.array(np.zeros(N), mask=[1] + [0] * (N - 1)), "masked array"),
    "ragged": ([[0.0], [0.0, 1.0]], "must be numbers"),
    "nan": ([np.nan] + [0.0] * (N - 1), "finite"),
    "inf": ([0.0] * (N - 1) + [np.inf], "finite"),
    "huge": ([1e200] + [0.0] * (N - 1), r"at most 1e\+100"),
    "datetimes": (np.array(["2020-01-01"] * N, dtype="datetime64[D]"), "dates"),
}


# The entry points that check their arrays with soarobot.foundation.checks (the per-call functions, below, take float64
# arrays on their fast path and everything else through the same checks).
CALLS = {
    "forward_kinematics": lambda irb, x: so.forward_kinematics(irb, x),
    "link_velocities": lambda irb, x: so.link_velocities(irb, np.zeros(N), x),
    "operators": lambda irb, x: so.operators(irb, x, np.zeros(N)),
    "controller-gain": lambda irb, x: so.make_controller("ctc", irb, dt=1e-3, Kp=x),
    "mass-factor": lambda irb, x: __import__("soarobot.simulation.scenario").simulation.scenario.model_with_mass_factor(
        irb, x
    ),
}
NAMES = {
    "forward_kinematics": "q",
    "link_velocities": "qd",
    "operators": "q",
    "controller-gain": "Kp",
    "mass-factor": "mass_factor",
}


@pytest.mark.parametrize("kind", BAD)
@pytest.mark.parametrize("call", CALLS)
def test_bad_arrays_are_one_error_naming_the_argument(irb, kind, call):
    x, said = BAD[kind]
    if call == "mass-factor" and kind == "ragged":
        said = "must be numbers"
    with pytest.raises(SoarobotError, match=said) as e:
        CALLS[call](irb, x)
    assert "\n" not in str(e.value) and NAMES[call] in str(e.value)


# The per-call functions (compiled kernels with a fast path for float64 arrays): the bad input in each position.
HOT = {
    "inverse_dynamics": (lambda c, a: so.inverse_dynamics(c, *a), ("q", "qd", "qdd")),
    "bias_forces": (lambda c, a: so.bias_forces(c, *a), ("q", "qd")),
    "gravity_torques": (lambda c, a: so.gravity_torques(c, *a), ("q",)),
    "mass_matrix": (lambda c, a: so.mass_matrix(c, *a), ("q",)),
    "forward_dynamics": (lambda c, a: so.forward_dynamics(c, *a), ("q", "qd", "tau")),
    "mass_regressor": (lambda c, a: so.mass_regressor(c, a[0], a[1], a[3], a[2]), ("q", "qd", "qd_ref", "qdd")),
    "jacobian": (lambda c, a: so.jacobian(c, *a), ("q",)),
}
HOT_OUT = {
    "inverse_dynamics": (N,),
    "bias_forces": (N,),
    "gravity_torques": (N,),
    "mass_matrix": (N, N),
    "forward_dynamics": (N,),
    "mass_regressor": (N, N),
    "jacobian": (6, N),
}


def _hot_args(call, bad_at, x):
    names = HOT[call][1]
    return [x if k == bad_at else np.full(N, 0.1 * (k + 1)) for k in range(len(names))]


@pytest.mark.parametrize("kind", BAD)
@pytest.mark.parametrize("call", HOT)
def test_bad_arrays_to_the_per_call_functions_are_one_error_naming_the_argument(irb, kind, call):
    x, said = BAD[kind]
    fn, names = HOT[call]
    for at in {0, len(names) - 1}:
        with pytest.raises(SoarobotError, match=said) as e:
            fn(irb, _hot_args(call, at, x))
        assert "\n" not in str(e.value) and str(e.value).startswith(names[at]), str(e.value)


@pytest.mark.parametrize("call", HOT)
def test_per_call_functions_take_every_real_array_and_out(irb, call):
    """Lists, float32, ints, read-only, strided and byte-swapped arrays give the float64 answer to the last bit;
    ``out=`` receives it (also when it is one of the inputs); an unusable ``out`` is refused, naming it."""
    fn, names = HOT[call]
    args = _hot_args(call, -1, None)
    want = fn(irb, args)
    strided = np.zeros(2 * N)
    strided[::2] = args[0]
    readonly = args[0].copy()
    readonly.flags.writeable = False
    for q in (list(args[0]), tuple(args[0]), args[0].astype(">f8"), strided[::2], readonly):
        np.testing.assert_array_equal(fn(irb, [q] + args[1:]), want)
    ints = [np.arange(N) for _ in names]
    np.testing.assert_array_equal(fn(irb, ints), fn(irb, [a.astype(float) for a in ints]))
    if call == "jacobian":
        out = np.empty(HOT_OUT[call])
        assert so.jacobian(irb, args[0], out=out) is out
    else:
        name = {"mass_regressor": "mass_regressor"}.get(call, call)
        out = np.empty(HOT_OUT[call])
        got = getattr(so, name)(
            irb, *(args if call != "mass_regressor" else (args[0], args[1], args[3], args[2])), out=out
        )
        assert got is out
    np.testing.assert_array_equal(out, want)
    if len(HOT_OUT[call]) == 1:  # out is also an input: the answer is as if it were not
        alias = [a.copy() for a in args]
        fn2 = getattr(so, call)
        got = fn2(irb, *(alias if call != "mass_regressor" else (alias[0], alias[1], alias[3], alias[2])), out=alias[0])
        np.testing.assert_array_equal(got, want)
    for bad in (
        np.empty(HOT_OUT[call], np.float32),
        np.empty((N + 1,) + HOT_OUT[call][1:]),
        [0.0] * N,
        np.ma.array(np.empty(HOT_OUT[call])),
        readonly if len(HOT_OUT[call]) == 1 else np.empty(HOT_OUT[call]).T,
    ):
        kwargs = {"out": bad}
        with pytest.raises(SoarobotError, match="out must be a writable, contiguous float64") as e:
            fn2 = getattr(so, call)
            fn2(irb, *(args if call != "mass_regressor" else (args[0], args[1], args[3], args[2])), **kwargs)
        assert "\n" not in str(e.value)


@pytest.mark.parametrize("call", HOT)
def test_per_call_functions_on_arrays_of_eight_byte_items_that_are_not_float64_vectors(irb, call):
    """Arrays that a compiled entry point would read as a float64 vector, since it checks only the item size
    (kinematics._lazy_entry): int64, uint64 and float64 with metadata give the float64 answer, a reversed or
    misaligned view that of its copy, and float64 arrays of another shape are refused naming the argument."""
    fn, names = HOT[call]
    args = _hot_args(call, -1, None)
    want = fn(irb, args)
    ints = np.arange(N)
    as_float = fn(irb, [ints.astype(float)] + args[1:])
    for q in (ints, ints.astype(np.uint64), ints.astype(np.dtype(np.float64, metadata={"unit": "rad"}))):
        np.testing.assert_array_equal(fn(irb, [q] + args[1:]), as_float)
    reversed_ = np.ascontiguousarray(args[0][::-1])[::-1]
    raw = np.zeros(8 * N + 1, np.uint8)
    misaligned = np.frombuffer(raw.data, np.float64, N, offset=1)
    misaligned[:] = args[0]
    assert not misaligned.flags.aligned
    for q in (reversed_, misaligned):
        np.testing.assert_array_equal(fn(irb, [q] + args[1:]), want)
    for q in (args[0][None], args[0][:, None], np.zeros(()), np.zeros((N, N))):
        with pytest.raises(SoarobotError, match=rf"^{names[0]} must have shape \({N},\)"):
            fn(irb, [q] + args[1:])


def test_a_velocity_beyond_the_bound_is_refused_by_the_per_call_functions(irb):
    """qd = 1e200 gave NaN torques: the per-call functions refuse it, naming the entry."""
    z, huge = np.zeros(N), np.full(N, 1e200)
    with pytest.raises(SoarobotError, match=r"qd\[0\] is 1e\+200"):
        so.inverse_dynamics(irb, z, huge, z)
    with pytest.raises(SoarobotError, match=r"tau\[0\] is 1e\+200"):
        so.forward_dynamics(irb, z, z, huge)


@pytest.mark.parametrize("name", ["ctc", "act", "slotine-li", "pdg"])
def test_controllers_refuse_a_nan_torque_and_arrays_that_are_not_real_numbers(irb, name):
    """qd = 1e200 gave NaN torques from computed torque: a law whose torque is not finite refuses, naming the
    measured qd (the others saturate a finite torque); strings, complex and masked arrays are refused rather than
    coerced; float32 and lists give the float64 answer."""
    c = so.make_controller(name, irb, dt=1e-3)
    z = np.zeros(N)
    try:
        tau = c.torque(z, np.full(N, 1e200), z, z, z, z)
    except SoarobotError as e:
        assert str(e).startswith("measured qd[0] is 1e+200: every entry must be at most") and "\n" not in str(e)
    else:
        assert np.isfinite(tau).all() and name != "ctc"
    for kind in ("strings", "complex-array", "masked", "objects"):
        x, said = BAD[kind]
        used = ((0, "measured q"), (4, "qd_des")) + (((2, "measured qdd"),) if name == "act" else ())  # qdd: Craig's
        for at, label in used:
            args = [z] * 6
            args[at] = x
            with pytest.raises(SoarobotError, match=said) as e:
                c.torque(*args)
            assert str(e.value).startswith(label), str(e.value)
    c.reset(z, z)
    want = c.torque(z, z, z, np.full(N, 0.1), z, z).copy()
    c.reset(z, z)
    np.testing.assert_array_equal(c.torque([0.0] * N, z.astype(np.float32), z, [0.1] * N, z, z), want)


def test_good_arrays_of_every_real_kind_are_accepted(irb):
    want = so.forward_kinematics(irb, np.zeros(N)).p
    for q in (
        [0] * N,
        (0.0,) * N,
        np.zeros(N, np.float32),
        np.zeros(N, int),
        np.zeros(N, bool),
        np.zeros(N, object),
        [np.float64(0)] * N,
    ):
        np.testing.assert_array_equal(so.forward_kinematics(irb, q).p, want)


def test_the_bound_is_documented_and_enforced_on_batches_and_matrices():
    assert MAX_ABS == 1e100
    Q = np.zeros((3, N))
    Q[1, 2] = 1e101
    with pytest.raises(SoarobotError, match=r"Q\[1, 2\] is 1e\+101"):
        as_batch(Q, N, "Q")
    np.testing.assert_array_equal(as_vector([MAX_ABS] * N, N, "q"), np.full(N, MAX_ABS))
    with pytest.raises(SoarobotError, match="must have shape"):
        as_matrix(np.zeros((3, 3)), (4, 4), "T")


def test_poses_and_numbers():
    T = np.eye(4)
    assert as_pose(T, "T") is not None
    T[3, 0] = 1
    with pytest.raises(SoarobotError, match="bottom row"):
        as_pose(T, "T")
    for bad in (np.nan, -1.0, 0.0, "1", True, None):
        with pytest.raises(SoarobotError, match="tol"):
            positive_number(bad, "tol")
    assert positive_number(0, "x", allow_zero=True) == 0.0


@pytest.mark.parametrize("tol", [np.nan, -1e-9, 0.0, "1e-9"])
def test_ik_refuses_a_tolerance_that_is_not_a_positive_number(irb, tol):
    T = so.tip_pose(irb, np.zeros(N))
    with pytest.raises(SoarobotError, match="tol must be"):
        so.inverse_kinematics(irb, T, tol=tol)


def test_ik_refuses_a_target_whose_bottom_row_is_not_0001(irb):
    T = so.tip_pose(irb, np.zeros(N))
    np.testing.assert_allclose(so.tip_pose(irb, so.inverse_kinematics(irb, T)), T, atol=1e-9)
    for row in ([0, 0, 0, 2], [1, 0, 0, 1], [0, 0, 0, 0]):
        B = T.copy()
        B[3] = row
        with pytest.raises(SoarobotError, match=r"bottom row \[0, 0, 0, 1\]"):
            so.inverse_kinematics(irb, B)


@pytest.mark.parametrize("name", ["pdg", "ctc"])
@pytest.mark.parametrize("which", [3, 4])  # q_d, qd_d
def test_a_nan_target_is_refused_by_pd_gravity_as_by_computed_torque(irb, name, which):
    c = so.make_controller(name, irb, dt=1e-3)
    args = [np.zeros(N) for _ in range(6)]
    args[which] = np.full(N, np.nan)
    with pytest.raises(SoarobotError, match="not finite"):
        c.torque(*args)
    args[which] = np.zeros(N)
    assert np.isfinite(c.torque(*args)).all()


def test_view_on_a_display_that_cannot_be_opened_exits_2(tmp_path, monkeypatch, capsys):
    pytest.importorskip("glfw")
    run = tmp_path / "run"
    so.run_scenario("ctc", duration=0.01, plant="soa").save(run)
    monkeypatch.setenv("DISPLAY", "/nonexistent/socket:7")
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    assert main(["view", str(run), "--once"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("soarobot view: error: cannot open the viewer: GLFW cannot start") and err.count("\n") == 1


def test_a_negative_seed_is_refused_through_the_api():
    """The command line refuses --seed -1; run_scenario (a Scenario) does too, in our words, not numpy's."""
    from soarobot.simulation.scenario import run_scenario

    with pytest.raises(so.SoarobotError, match="seed must be a whole number ≥ 0"):
        run_scenario("ctc", "joint-sine", 1.0, 0.2, seed=-1)
