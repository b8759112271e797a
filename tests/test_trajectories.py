"""Trajectories: analytic derivatives, the SOA-resolved tip ellipse, and refusal of trajectories a robot cannot follow."""

import numpy as np
import pytest

import soarobot as so
from soarobot.control.trajectories import JointSine, Quintic, TipEllipse, _hermite5, check_trajectory

Q0 = [0.0, 0.3, -0.3, 0.0, 0.6, 0.0]


@pytest.fixture(scope="module")
def irb():
    return so.load_irb6620()


@pytest.fixture(scope="module")
def ellipse(irb):
    return TipEllipse(irb, Q0, [0.3, 0.2], period=4.0, duration=2.0)


def _central(traj, t, h=1e-5):
    qp, qdp, _ = traj.sample(t + h)
    qm, qdm, _ = traj.sample(t - h)
    return (qp - qm) / (2 * h), (qdp - qdm) / (2 * h)


def test_joint_sine_values_and_derivatives():
    traj = JointSine(Q0, [0.5, 0.4, 0.4, 0.8, 0.6, 1.0], 0.25, phase=[0, 0.1, 0.2, 0.3, 0.4, 0.5])
    t = np.linspace(0.1, 7.9, 37)
    q, qd, qdd = traj.sample(t)
    assert np.allclose(q[:, 5], 1.0 * np.sin(2 * np.pi * 0.25 * t + 0.5), atol=1e-15)
    dq, dqd = _central(traj, t)
    assert np.abs(dq - qd).max() < 1e-8
    assert np.abs(dqd - qdd).max() < 1e-8
    q0, qd0, _ = traj.evaluate(0.0)
    assert np.allclose(q0, Q0 + 0.5 * np.sin([0, 0.1, 0.2, 0.3, 0.4, 0.5]) * [1, 0.8, 0.8, 1.6, 1.2, 2], atol=1e-15)


def test_quintic_rest_to_rest():
    a, b = np.array([0.0, 0.5, -1.0]), np.array([1.0, -0.5, 2.0])
    traj = Quintic(a, b, duration=2.0, t0=0.5)
    q, qd, qdd = traj.sample(np.array([0.0, 0.5, 1.5, 2.5, 3.0]))
    assert np.allclose(q[[0, 1]], a) and np.allclose(q[[3, 4]], b)
    assert np.allclose(q[2], (a + b) / 2)
    assert np.abs(qd[[0, 1, 3, 4]]).max() < 1e-15 and np.abs(qdd[[0, 1, 3, 4]]).max() < 1e-12
    assert np.allclose(qd[2], 1.875 * (b - a) / 2.0)  # peak speed 15/8 · Δq/T at mid-move
    t = np.linspace(0.6, 2.4, 19)
    dq, dqd = _central(traj, t)
    assert np.abs(dq - traj.sample(t)[1]).max() < 1e-8 and np.abs(dqd - traj.sample(t)[2]).max() < 1e-7


def test_hermite5_matches_end_values_and_reproduces_quintics():
    rng = np.random.default_rng(3)
    c = rng.normal(size=6)  # a quintic is reproduced exactly
    p = np.polynomial.Polynomial(c)
    h, x0 = 0.3, 0.2
    ends = [np.array([[f(x0)], [f(x0 + h)]]) for f in (p, p.deriv(), p.deriv(2))]
    s = np.linspace(0, 1, 11)[:, None]
    q, qd, qdd = _hermite5(h, s, ends[0][0], ends[1][0], ends[2][0], ends[0][1], ends[1][1], ends[2][1])
    x = x0 + h * s[:, 0]
    assert np.allclose(q[:, 0], p(x), atol=1e-12)
    assert np.allclose(qd[:, 0], p.deriv()(x), atol=1e-11)
    assert np.allclose(qdd[:, 0], p.deriv(2)(x), atol=1e-9)


def test_ellipse_is_the_tip_path_in_position_velocity_and_acceleration(irb, ellipse):
    t = np.linspace(0.0, 2.0, 57) + 0.0017  # off the 5 ms grid
    t = t[t <= 2.0]
    q, qd, qdd = ellipse.sample(t)
    T = ellipse.tip_target(t)
    w = 2 * np.pi / 4.0
    u, v = ellipse.u, ellipse.v
    for i, ti in enumerate(t):
        assert np.abs(so.tip_pose(irb, q[i]) - T[i]).max() < 1e-9
        pd = w * (-0.3 * np.sin(w * ti) * u + 0.2 * np.cos(w * ti) * v)
        pdd = -w * w * (0.3 * np.cos(w * ti) * u + 0.2 * np.sin(w * ti) * v)
        assert np.abs(so.jacobian(irb, q[i]) @ qd[i] - np.r_[0, 0, 0, pd]).max() < 1e-8
        assert np.abs(so.tip_acceleration(irb, q[i], qd[i], qdd[i]) - np.r_[0, 0, 0, pdd]).max() < 1e-5
    # it starts at the tip of q_start, keeps the start orientation, and lies in the world y-z plane
    assert np.allclose(ellipse.tip_target([0.0])[0], so.tip_pose(irb, Q0), atol=1e-12)
    assert np.allclose(T[:, 0, 3], T[0, 0, 3])
    with pytest.raises(so.SoarobotError, match="precomputed"):
        ellipse.sample([2.5])


def test_check_accepts_the_reference_sine_and_refuses_range_and_speed(irb):
    ok = JointSine(Q0, [0.5, 0.4, 0.4, 0.8, 0.6, 1.0], 0.25)
    check_trajectory(irb, ok, 10.0)
    wide = JointSine(Q0, [0.5, 0.4, 1.8, 0.8, 0.6, 1.0], 0.25)  # joint_3 reaches +1.5 rad > 70°
    with pytest.raises(so.SoarobotError, match="range of joint 'joint_3'"):
        check_trajectory(irb, wide, 10.0)
    fast = JointSine(
        Q0, [0.5, 0.4, 0.4, 0.8, 0.6, 1.0], [0.25] * 5 + [0.6]
    )  # joint_6: 2π·0.6·1.0 = 3.77 rad/s > 190°/s
    with pytest.raises(so.SoarobotError, match="maximum speed of joint 'joint_6'"):
        check_trajectory(irb, fast, 10.0)
    with pytest.raises(so.SoarobotError, match="7 joints"):
        check_trajectory(irb, JointSine(np.zeros(7), 0.1, 0.1), 1.0)


def test_the_runs_checked_samples_are_its_samples_and_checked_to_the_end(irb, ellipse):
    """checked_samples gives the run's samples as sample() does and refuses what check_trajectory refuses,
    with the same message, down to the last point t = N·dt, which the run does not sample."""
    from soarobot.control.trajectories import checked_samples

    t = np.arange(2000) * 1e-3
    for ok in (JointSine(Q0, [0.5, 0.4, 0.4, 0.8, 0.6, 1.0], 0.25), ellipse):
        for a, b in zip(checked_samples(irb, ok, 2.0, 1e-3, t), ok.sample(t)):
            assert a.shape == (2000, 6) and np.array_equal(a, b)
    hi = irb.upper[2]
    q_start, q_end = np.array(Q0), np.array(Q0)
    q_start[2], q_end[2] = hi - 1.0, hi + 1e-12  # inside the range until the move ends at t = 2 s
    late = Quintic(q_start, q_end, 1.0, t0=1.0)
    assert (late.sample(t)[0][:, 2] < hi).all()
    bad = (
        late,
        JointSine(Q0, [0.5, 0.4, 1.8, 0.8, 0.6, 1.0], 0.25),
        JointSine(Q0, [0.5, 0.4, 0.4, 0.8, 0.6, 1.0], [0.25] * 5 + [2.0]),
        JointSine(Q0, 1e99, 1e99),
    )
    for traj in bad:
        with pytest.raises(so.SoarobotError) as expected:
            check_trajectory(irb, traj, 2.0)
        with pytest.raises(so.SoarobotError) as got:
            checked_samples(irb, traj, 2.0, 1e-3, t)
        assert str(got.value) == str(expected.value)
        if traj is late:
            assert "range of joint 'joint_3' at t = 2.000 s" in str(got.value)


def test_ellipse_refuses_singular_and_unreachable_paths(irb):
    # with joint_5 at 0 the wrist is singular (axes 4 and 6 aligned)
    with pytest.raises(so.SoarobotError, match="singularity"):
        TipEllipse(irb, [0.0, 0.3, -0.3, 0.0, 0.0, 0.0], [0.05, 0.05], period=4.0, duration=0.2)
    with pytest.raises(so.SoarobotError, match="not reachable"):
        TipEllipse(irb, Q0, [0.1, 0.1], period=4.0, duration=2.0, centre=[4.0, 0.0, 1.0])
    with pytest.raises(so.SoarobotError, match="semi_axes"):
        TipEllipse(irb, Q0, [0.3, -0.2], period=4.0, duration=2.0)
    with pytest.raises(so.SoarobotError, match="plane"):
        TipEllipse(irb, Q0, [0.3, 0.2], period=4.0, duration=2.0, plane="ab")


def test_an_ellipse_solved_again_is_the_same_grid_and_another_robot_or_path_is_solved_anew(irb):
    from soarobot.control import trajectories as T

    T._GRIDS.clear()
    first = TipEllipse(irb, Q0, [0.3, 0.2], period=4.0, duration=2.0)
    again = TipEllipse(so.load_irb6620(), Q0, [0.3, 0.2], period=4.0, duration=2.0)  # another chain, same robot
    assert again._Q is first._Q and len(T._GRIDS) == 1
    assert not first._Q.flags.writeable  # shared: no trajectory can change another's grid
    T._GRIDS.clear()
    fresh = TipEllipse(irb, Q0, [0.3, 0.2], period=4.0, duration=2.0)  # solved from scratch: the same numbers
    ts = np.linspace(0.0, 2.0, 333)
    for a, b in zip(again.sample(ts), fresh.sample(ts)):
        assert np.array_equal(a, b)
    other_path = TipEllipse(irb, Q0, [0.3, 0.19], period=4.0, duration=2.0)
    assert other_path._Q is not fresh._Q and not np.array_equal(other_path._Q, fresh._Q)
    other_start = TipEllipse(irb, [0.0, 0.3, -0.3, 0.0, 0.5, 0.0], [0.3, 0.2], period=4.0, duration=2.0)
    assert not np.array_equal(other_start._Q, fresh._Q)
    kept = len(T._GRIDS)
    heavier = TipEllipse(irb.scaled(1.5), Q0, [0.3, 0.2], period=4.0, duration=2.0)  # another model: its own key
    assert len(T._GRIDS) == kept + 1 and heavier._Q is not fresh._Q


# ---------------------------------------------------------------------------------------------------------
# any number of joints: per-joint parameters, defaults from the robot, point-to-point, a CSV table of points
# ---------------------------------------------------------------------------------------------------------
from helpers import ERD_ARMS, erd_path  # noqa: E402

from soarobot.simulation.scenario import SINE_DEFAULTS, make_trajectory  # noqa: E402
from soarobot.control.trajectories import TableTrajectory, home_pose, pose_quality  # noqa: E402


@pytest.fixture(scope="module")
def panda():
    return so.load_robot(erd_path("panda_description/urdf/panda.urdf"), tip_link="panda_hand_tcp")


def test_joint_sine_takes_one_number_or_one_per_joint_on_seven_joints(panda):
    offset = [0.1, -0.5, 0.2, -2.0, 0.3, 1.5, 0.4]
    one = make_trajectory("joint-sine", panda, 4.0, offset=offset, amplitude=0.2, frequency=0.3)
    each = make_trajectory("joint-sine", panda, 4.0, offset=offset, amplitude=[0.2] * 7, frequency=[0.3] * 7)
    t = np.linspace(0, 4, 9)
    assert one.dof == 7 and all(np.array_equal(a, b) for a, b in zip(one.sample(t), each.sample(t)))
    q = one.sample(t)[0]
    assert np.allclose(q, np.array(offset) + 0.2 * np.sin(2 * np.pi * 0.3 * t)[:, None], atol=1e-15)
    check_trajectory(panda, one, 4.0)


@pytest.mark.parametrize(
    "kind, params, message",
    [
        ("joint-sine", {"offset": [0.0] * 6}, r"offset must be one number or 7 numbers, got shape \(6,\)"),
        ("joint-sine", {"amplitude": [0.1] * 8}, r"amplitude must be one number or 7 numbers, got shape \(8,\)"),
        ("joint-sine", {"frequency": [0.1, 0.2]}, r"frequency must be one number or 7 numbers"),
        ("ellipse", {"q_start": [0.0] * 6}, r"q_start must have shape \(7,\), got \(6,\)"),
        ("ellipse", {"semi_axes": [0.1, 0.1, 0.1]}, r"semi_axes must have shape \(2,\)"),
        ("ellipse", {"centre": [0.1, 0.1]}, r"centre must have shape \(3,\)"),
        ("point-to-point", {"q_end": [0.0] * 6}, r"q_end must have shape \(7,\), got \(6,\)"),
        ("point-to-point", {"move_time": 0.0}, r"move_time must be a finite number > 0 s, got 0.0"),
        ("joint-sine", {"q_end": [0.0] * 7}, r"trajectory 'joint-sine' has no parameter\(s\) \['q_end'\]"),
        ("csv", {}, r"trajectory 'csv' needs the path of its CSV file"),
    ],
)
def test_wrong_trajectory_parameters_are_refused_naming_them(panda, kind, params, message):
    with pytest.raises(so.SoarobotError, match=message):
        make_trajectory(kind, panda, 2.0, **params)


def test_point_to_point_hits_its_ends_at_rest(panda):
    a, b = home_pose(panda), home_pose(panda) + [0.3, -0.2, 0.1, 0.4, -0.3, 0.2, 0.5]
    traj = make_trajectory("point-to-point", panda, 3.0, q_start=a, q_end=b, move_time=2.0, t0=0.5)
    q, qd, qdd = traj.sample(np.array([0.0, 0.5, 2.5, 3.0]))
    assert np.allclose(q[:2], a, atol=1e-15) and np.allclose(q[2:], b, atol=1e-15)
    assert np.abs(qd).max() < 1e-15 and np.abs(qdd).max() < 1e-12
    # without move_time the peak speed 15/8 |Δq| / T is half of each joint's limit at most
    auto = make_trajectory("point-to-point", panda, 3.0, q_start=a, q_end=b)
    peak = np.abs(auto.sample(np.array([auto.duration / 2]))[1][0])
    assert peak.max() > 0 and (peak <= 0.5 * panda.velocity_limits + 1e-12).all()


def test_irb6620_defaults_are_the_study_numbers(irb):
    from soarobot.study import load_config

    study = load_config()
    for kind in ("joint-sine", "ellipse"):
        toml = next(s for s in study.scenarios if s.trajectory == kind).trajectory_params
        given, default = make_trajectory(kind, irb, 2.0, **toml), make_trajectory(kind, irb, 2.0)
        t = np.linspace(0, 2, 11)
        assert all(np.array_equal(x, y) for x, y in zip(given.sample(t), default.sample(t)))
    assert make_trajectory("joint-sine", irb, 2.0).config()["offset"] == SINE_DEFAULTS["offset"]


@pytest.mark.parametrize(
    "arm", [a for a in ERD_ARMS if a[0] in ("ur5", "panda", "xarm7", "z1", "kinova", "so100")], ids=lambda a: a[0]
)
def test_default_trajectories_stay_within_the_limits_of_each_arm(arm):
    name, rel, tip = arm
    chain = so.load_robot(erd_path(rel), tip_link=tip)
    home = home_pose(chain)
    assert ((home >= chain.lower) & (home <= chain.upper)).all() and pose_quality(chain, home) >= 0.05
    for kind in ("joint-sine", "point-to-point", "ellipse"):
        traj = make_trajectory(kind, chain, 4.0)
        assert traj.dof == chain.dof
        check_trajectory(chain, traj, 4.0)  # ranges, speeds, finiteness (the ellipse: reach, singularity)
    # the sinusoid moves every joint, by at most a quarter of its half-range and half its speed limit
    sine = make_trajectory("joint-sine", chain, 4.0)
    half = np.where(np.isfinite(chain.upper - chain.lower), (chain.upper - chain.lower) / 2, np.inf)
    assert (sine.amplitude > 0).all() and (sine.amplitude <= 0.25 * half + 1e-12).all()
    assert (sine.amplitude * 2 * np.pi * sine.frequency <= 0.5 * chain.velocity_limits + 1e-12).all()


def test_home_pose_avoids_collinear_axes(panda):
    mid = (panda.lower + panda.upper) / 2  # q_2 = 0: joints 1 and 3 on one line
    assert pose_quality(panda, mid) == 0.0
    assert pose_quality(panda, home_pose(panda)) > 0.1


# -- CSV ------------------------------------------------------------------------------------------------
def _write(path, rows, header=None):
    lines = ([header] if header else []) + [",".join(repr(float(x)) for x in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def _table(times, f):
    return [[t, *f(t)] for t in times]


def test_csv_spline_reproduces_a_rest_to_rest_cubic_and_is_c2(panda, tmp_path):
    # q(t) = a + b (3s² − 2s³), s = t/T, starts and ends at rest: the clamped spline through its samples is itself
    a, b, T = home_pose(panda), np.linspace(-0.3, 0.3, 7), 2.0

    def exact(t):
        s = t / T
        return a + b * (3 * s**2 - 2 * s**3), b * (6 * s - 6 * s**2) / T, b * (6 - 12 * s) / T**2

    knots = np.array([0.0, 0.3, 0.7, 1.0, 1.6, 2.0])  # uneven
    path = _write(tmp_path / "path.csv", _table(knots, lambda t: exact(t)[0]))
    traj = TableTrajectory.from_csv(path, panda)
    t = np.linspace(0, 2, 41)
    for got, want in zip(traj.sample(t), exact(t[:, None])):
        assert np.abs(got - want).max() < 1e-12
    # after the table the path holds its last point, at rest
    q, qd, qdd = traj.sample([2.5])
    assert np.allclose(q[0], exact(2.0)[0], atol=1e-14) and not qd.any() and not qdd.any()


def test_csv_spline_through_arbitrary_points_is_continuous_to_second_order(panda, tmp_path):
    rng = np.random.default_rng(5)
    knots = np.cumsum(rng.uniform(0.2, 0.6, 8)) - 0.2
    home = home_pose(panda)
    pts = home + rng.uniform(-0.2, 0.2, (8, 7))
    traj = TableTrajectory(knots, pts)
    assert np.abs(traj.sample(knots)[0] - pts).max() < 1e-13
    eps = 1e-9  # a jump in q̈ would be of order 1; the third derivative moves it by about 1e-7 here
    inner = knots[1:-1]
    for left, right in zip(traj.sample(inner - eps), traj.sample(inner + eps)):
        assert np.abs(left - right).max() < 1e-6  # q, q̇, q̈ continuous across the knots
    q, qd, qdd = traj.sample(knots[[0, -1]])
    assert np.abs(qd).max() < 1e-13  # "rest" ends
    dq, dqd = _central(traj, np.linspace(knots[0] + 0.01, knots[-1] - 0.01, 23), h=1e-6)
    t = np.linspace(knots[0] + 0.01, knots[-1] - 0.01, 23)
    assert np.abs(dq - traj.sample(t)[1]).max() < 1e-6 and np.abs(dqd - traj.sample(t)[2]).max() < 1e-4
    natural = TableTrajectory(knots, pts, boundary="natural")
    assert np.abs(natural.sample(knots[[0, -1]])[2]).max() < 1e-12
    with pytest.raises(so.SoarobotError, match="is defined on"):
        natural.sample([knots[-1] + 0.1])


def test_csv_header_may_reorder_the_joints_and_comments_are_skipped(panda, tmp_path):
    home = home_pose(panda)
    names = list(panda.joint_names)
    perm = [6, 0, 5, 1, 4, 2, 3]
    rows = [[t, *(home + 0.1 * t)[perm]] for t in (0.0, 1.0, 2.0)]
    path = _write(tmp_path / "named.csv", rows, header="time," + ",".join(names[k] for k in perm))
    path.write_text("# recorded by hand\n" + path.read_text())
    traj = TableTrajectory.from_csv(path, panda)
    assert np.allclose(traj.sample([1.0])[0][0], home + 0.1, atol=1e-14)


@pytest.mark.parametrize(
    "case, rows, message",
    [
        ("non-monotonic", [[0.0], [1.0], [1.0]], r"row 3 column 1: time 1 s is not after the previous row's 1 s"),
        ("decreasing", [[0.0], [2.0], [1.0]], r"row 3 column 1: time 1 s is not after"),
        ("nan", [[0.0], [1.0, "nan"]], r"row 2 column 3: nan is not finite"),
        ("text", [[0.0], [1.0, "abc"]], r"row 2 column 3: 'abc' is not a number"),
        ("columns", [[0.0], [1.0, "short"]], r"row 2: 7 columns, expected 8 \(time and the 7 joints of 'panda'\)"),
        ("one-row", [[0.0]], r"1 data row\(s\); a path needs at least 2"),
        ("negative-time", [[-1.0], [1.0]], r"row 1 column 1: time -1 s is negative"),
        (
            "limit",
            [[0.0], [1.0, "limit"]],
            r"row 2 column 5 \(joint 'panda_joint4'\): 0.5 is outside the joint's range",
        ),
    ],
)
def test_csv_refuses_bad_tables_naming_file_row_and_column(panda, tmp_path, case, rows, message):
    home = home_pose(panda)
    lines = []
    for r in rows:
        q = list(home)
        if len(r) > 1 and r[1] == "short":
            q = q[:-1]
        elif len(r) > 1 and r[1] == "limit":
            q[3] = 0.5  # panda_joint4 ranges over [-3.07, -0.07]
        elif len(r) > 1:
            q[1] = r[1]
        lines.append(",".join(str(x) for x in [r[0], *q]))
    path = tmp_path / f"{case}.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(
        so.SoarobotError,
        match=str(path).replace("\\", "\\\\") + " " + message if "data row" not in message else message,
    ) as e:
        TableTrajectory.from_csv(path, panda)
    assert "\n" not in str(e.value)


def test_csv_trajectory_by_name(panda, tmp_path):
    home = home_pose(panda)
    path = _write(tmp_path / "p.csv", [[0.0, *home], [1.0, *(home + 0.2)], [2.0, *home]])
    traj = make_trajectory("csv", panda, 2.0, path=str(path))
    assert isinstance(traj, TableTrajectory) and traj.config()["source"] == str(path)
    assert np.allclose(traj.evaluate(1.0)[0], home + 0.2, atol=1e-14)
    check_trajectory(panda, traj, 2.0)
