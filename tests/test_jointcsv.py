"""The one joint CSV format (soarobot.foundation.jointcsv, issue 29 item 4): written and read back to the bit; what
`simulate --csv` writes is read by `identify --from-csv` and by `--trajectory csv`; a simulate run folder is read
by `identify --from-run`; older headers read with a one-line notice; bad input refused in one line (exit 2)
naming the file, row and column."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import soarobot as so
from helpers import erd_path
from soarobot.foundation import jointcsv
from soarobot.cli import main
from soarobot.foundation.errors import SoarobotError, SoarobotWarning
from soarobot.identification.data import read_csv, record_from_run
from soarobot.foundation.runs import arrays_to_csv
from soarobot.control.trajectories import read_csv_table

IRB = so.load_irb6620()


def _signals(n=50, dof=6, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    return t, *(rng.normal(size=(n, dof)) for _ in range(4))


def test_round_trip_to_the_bit_with_names_and_units_from_the_robot(tmp_path):
    t, q, qd, qdd, tau = _signals()
    path = jointcsv.write(tmp_path / "r.csv", IRB, t, q, qd, qdd, tau)
    with open(path, encoding="utf-8") as f:
        head = f.readline().strip().split(",")
    assert head[:2] == ["t [s]", "joint_1 q [rad]"] and head[7] == "joint_1 qd [rad/s]"
    assert head[13] == "joint_1 qdd [rad/s^2]" and head[-1] == "joint_6 tau [Nm]" and len(head) == 25
    table = jointcsv.read(path, IRB, need=jointcsv.SIGNALS)
    for got, want in zip((table.time, table.q, table.qd, table.qdd, table.tau), (t, q, qd, qdd, tau)):
        assert got.tobytes() == want.tobytes()
    assert table.legacy is None and table.rows[0] == 2
    # a prismatic joint has its own units; columns found by name, in any order
    two = jointcsv.Joints(("slide", "turn"), ("prismatic", "revolute"))
    text = jointcsv.to_text(two, t, q[:, :2], None, None, tau[:, :2])
    assert text.splitlines()[0] == "t [s],slide q [m],turn q [rad],slide tau [N],turn tau [Nm]"
    lines = text.splitlines()
    swapped = [",".join(np.array(r.split(","))[[0, 4, 3, 2, 1]]) for r in lines]
    (tmp_path / "s.csv").write_text("# a comment\n" + "\n".join(swapped) + "\n")
    back = jointcsv.read(tmp_path / "s.csv", two, need=("q", "tau"))
    assert back.q.tobytes() == q[:, :2].tobytes() and back.tau.tobytes() == tau[:, :2].tobytes()
    assert back.qd is None and back.rows[0] == 3


BAD = {
    "unknown joint": (
        lambda h, r: (h.replace("joint_2 q", "joint_9 q"), r),
        r"column 3 'joint_9 q \[rad\]': 'irb6620' has no joint 'joint_9'",
    ),
    "unit": (
        lambda h, r: (h.replace("joint_3 q [rad]", "joint_3 q [deg]"), r),
        r"column 4 'joint_3 q \[deg\]': unit 'deg', expected 'rad'",
    ),
    "missing joint": (
        lambda h, r: (h.replace("joint_4 tau [Nm]", "note"), r),
        r"missing column\(s\) \['joint_4 tau \[Nm\]'\]",
    ),
    "text": (
        lambda h, r: (h, r[:3] + [r[3].replace(r[3].split(",")[5], "abc", 1)] + r[4:]),
        r"row 5 column 6 'joint_5 q \[rad\]': 'abc' is not a number",
    ),
    "time": (
        lambda h, r: (h, r[:3] + [r[4], r[3]] + r[5:]),
        r"row 6 column 1 't \[s\]': time 0.003 s is not after the previous row's 0.004 s",
    ),
    "short row": (
        lambda h, r: (h, r[:3] + [",".join(r[3].split(",")[:-1])] + r[4:]),
        r"row 5 column 25 'joint_6 tau \[Nm\]': missing",
    ),
    "first column": (lambda h, r: (h.replace("t [s]", "seconds"), r), r"line 1: the first column is 'seconds'"),
    "empty": (lambda h, r: ("", []), r"empty"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_input_is_one_line_naming_file_row_and_column(tmp_path, capsys, case):
    t, q, qd, qdd, tau = _signals(n=300)
    head, *rows = jointcsv.to_text(IRB, t, q, qd, qdd, tau).splitlines()
    change, said = BAD[case]
    head, rows = change(head, rows)
    path = tmp_path / "bad.csv"
    path.write_text("\n".join([head, *rows]) + "\n")
    with pytest.raises(SoarobotError, match=said) as e:
        jointcsv.read(path, IRB, need=("q", "tau"))
    assert str(path) in str(e.value) and "\n" not in str(e.value)
    assert main(["--quiet", "identify", "--from-csv", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and not (tmp_path / "out").exists()


def test_older_headers_are_read_with_a_one_line_notice(tmp_path):
    t, q, qd, _, tau = _signals(n=300)
    ident = tmp_path / "ident.csv"
    ident.write_text(
        arrays_to_csv(
            {"time": t, **{f"q{k + 1}": q[:, k] for k in range(6)}, **{f"tau{k + 1}": tau[:, k] for k in range(6)}}
        )
    )
    sim = tmp_path / "sim.csv"  # what simulate --csv wrote before: the held torque, averaged on reading
    sim.write_text(arrays_to_csv({"time": t, "q": q, "qd": qd, "tau": tau + 1, "tau_applied": tau}))
    traj = tmp_path / "traj.csv"
    traj.write_text("time," + ",".join(IRB.joint_names) + "\n0,0,0,0,0,0,0\n1,0.1,0.1,0.1,0.1,0.1,0.1\n")
    for path, kind in ((ident, "identify's"), (sim, "simulate's")):
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            table = jointcsv.read(path, IRB, need=("q", "tau"))
        assert len(w) == 1 and w[0].category is SoarobotWarning and kind in str(w[0].message)
        assert "\n" not in str(w[0].message) and table.q.tobytes() == q.tobytes()
    assert np.array_equal(table.tau, jointcsv.torque_at_samples(tau)) and table.qd.tobytes() == qd.tobytes()
    with pytest.warns(SoarobotWarning, match="an older header"):
        assert read_csv_table(traj, IRB)[1][1, 0] == 0.1


def test_simulate_csv_is_read_by_identify_and_by_the_csv_trajectory(tmp_path, capsys):
    """What simulate --csv writes: the joint format, its q̇ the record's, q̈ its central differences, τ the applied
    torque at the sample instants; read back as a trajectory (positions) and as identification data."""
    out = tmp_path / "sim"
    assert main(["--quiet", "simulate", "--duration", "0.5", "--no-figures", "--csv", "--out", str(out)]) == 0
    res = so.SimulationResult.load(out)
    table = jointcsv.read(out / "results.csv", IRB, need=jointcsv.SIGNALS)
    assert table.q.tobytes() == res.q.tobytes() and table.qd.tobytes() == res.qd.tobytes()
    assert np.array_equal(table.tau, jointcsv.torque_at_samples(res.tau_applied))
    assert np.allclose(table.qdd[1:-1], (res.qd[2:] - res.qd[:-2]) / 2e-3, rtol=0, atol=1e-9)
    assert np.array_equal(read_csv(out / "results.csv", IRB).q, res.q)
    t, Q = read_csv_table(out / "results.csv", IRB)
    assert np.array_equal(t, res.time) and np.array_equal(Q, res.q)
    again = tmp_path / "again"
    assert (
        main(
            [
                "--quiet",
                "simulate",
                "--trajectory",
                "csv",
                "--csv-path",
                str(out / "results.csv"),
                "--boundary",
                "natural",
                "--duration",
                "0.4",
                "--no-figures",
                "--out",
                str(again),
            ]
        )
        == 0
    )
    assert json.loads((again / "metrics.json").read_text())["rms"] < 1e-4


def test_identify_from_a_simulate_run_folder(tmp_path, capsys):
    """A simulate run of an exciting trajectory (a Fourier excitation as a joint CSV, the recording gains),
    identified with --from-run: its joints are checked, and the record's torques are the motion's (the plant
    is the CAD arm without friction: the CAD model predicts the held-out torques to 0.002 %, WLS to 2.2 %, 0.9 %
    with the rows slower than 0.2 rad/s kept, --min-speed 0)."""
    from soarobot.identification.base import base_parameters
    from soarobot.identification.excitation import optimise_excitation
    from soarobot.identification.pipeline import RECORD_GAINS

    base = base_parameters(IRB, friction=True)
    traj, _ = optimise_excitation(IRB, base, groups={"friction": True}, candidates=4, refinements=0, seed=3)
    t = np.arange(0, 10.0, 0.01)
    path = jointcsv.write(tmp_path / "excitation.csv", IRB, t, traj.sample(t)[0])
    sim = tmp_path / "sim"
    assert (
        main(
            [
                "--quiet",
                "simulate",
                "--trajectory",
                "csv",
                "--csv-path",
                path,
                "--boundary",
                "natural",
                "--duration",
                "9.99",
                "--kp",
                str(RECORD_GAINS[0]),
                "--kv",
                str(RECORD_GAINS[1]),
                "--no-figures",
                "--out",
                str(sim),
            ]
        )
        == 0
    )
    out = tmp_path / "id"
    assert main(["--quiet", "identify", "--from-run", str(sim), "--out", str(out)]) == 0
    val = json.loads((out / "validation.json").read_text())
    assert max(val["fits"]["CAD"]["relative"]) < 1e-3 and max(val["fits"]["WLS"]["relative"]) < 0.03, val["fits"]
    ur5 = so.SerialChain.from_urdf(erd_path("ur_description/urdf/ur5_robot.urdf"))
    with pytest.raises(SoarobotError, match=r"its robot has joints \['joint_1'.*pass the run's robot with --robot"):
        record_from_run(sim, ur5)
