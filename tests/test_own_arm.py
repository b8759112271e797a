"""A 7-joint arm from its URDF alone, through the command line: simulate with every controller on the MuJoCo
plant exported on the fly, a study of it, trajectories given by flags and a CSV file, and a video of the run."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import erd_path

import soarobot as so
from soarobot.cli import main
from soarobot.simulation.scenario import Scenario, run_scenario
from soarobot.control.trajectories import home_pose

PANDA = erd_path("panda_description/urdf/panda.urdf")
ARM = ["--robot", PANDA, "--tip-link", "panda_hand_tcp"]


def simulate(tmp_path, name, *args, duration="1"):
    out = tmp_path / name
    code = main(["-q", "simulate", *ARM, "--duration", duration, "--out", str(out), "--no-figures", *args])
    return code, out


def record(out):
    with np.load(out / "results.npz") as z:
        return {k: z[k] for k in z.files}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The panda under each controller, 1 s of the default joint sinusoid: exact model for ctc, masses ×1.5
    for the others (and for a second ctc run, the reference they are compared with)."""
    tmp = tmp_path_factory.mktemp("panda")
    out = {}
    for name, args in [
        ("ctc", ["--controller", "ctc"]),
        ("ctc-x1.5", ["--controller", "ctc", "--mass-factor", "1.5"]),
        ("act", ["--controller", "act", "--mass-factor", "1.5"]),
        ("slotine-li", ["--controller", "slotine-li", "--mass-factor", "1.5"]),
        ("pdg", ["--controller", "pdg"]),
    ]:
        code, folder = simulate(tmp, name, *args)
        assert code == 0, name
        out[name] = folder
    return out


def test_every_controller_runs_on_the_mjcf_exported_from_the_urdf(runs):
    for name, folder in runs.items():
        config = json.loads((folder / "config.json").read_text())
        assert config["plant"]["type"] == "mujoco" and len(config["joint_names"]) == 7
        mjcf = config["plant"]["mjcf"]
        assert mjcf == str(folder / "model" / "panda.xml") and (folder / "model" / "scene.xml").is_file()
        manifest = json.loads((folder / "run.json").read_text())
        assert {m["path"] for m in manifest["model_files"]} >= {PANDA, mjcf}
        r = record(folder)
        assert r["q"].shape == (1000, 7) and np.isfinite(r["q"]).all()


def test_computed_torque_with_the_exact_model_tracks_within_1e_3_rad(runs):
    e = np.abs(record(runs["ctc"])["q_des"] - record(runs["ctc"])["q"])
    assert e.max() < 1e-3


def test_adaptive_laws_beat_computed_torque_with_the_wrong_masses(runs):
    def rms(name):
        return json.loads((runs[name] / "metrics.json").read_text())["rms"]

    assert rms("act") < 0.5 * rms("ctc-x1.5") and rms("slotine-li") < 0.5 * rms("ctc-x1.5")
    assert rms("ctc") < rms("pdg")  # PD + gravity lacks the model's inertia


def test_animate_renders_the_exported_model(runs, tmp_path):
    render = pytest.importorskip("soarobot.render")
    pytest.importorskip("imageio_ffmpeg")
    try:
        render.gl_backend()
    except so.SoarobotError as e:
        pytest.skip(f"no OpenGL backend for offscreen rendering: {e}")
    import imageio.v3 as iio

    gif = tmp_path / "panda.gif"
    assert (
        main(["-q", "animate", str(runs["ctc"]), "--out", str(gif), "--fps", "5", "--width", "96", "--height", "64"])
        == 0
    )
    frames = iio.imread(gif, index=None)
    assert frames.shape[:3] == (5, 64, 96) and frames.std() > 0


def test_trajectory_flags_reach_the_trajectory(tmp_path):
    start = home_pose(so.load_robot(PANDA, tip_link="panda_hand_tcp"))
    goal = start + np.array([0.2, -0.1, 0.1, 0.2, -0.2, 0.1, 0.3])
    code, out = simulate(
        tmp_path,
        "p2p",
        "--plant",
        "soa",
        "--trajectory",
        "point-to-point",
        "--start",
        *map(str, start),
        "--goal",
        *map(str, goal),
        "--move-time",
        "0.8",
    )
    assert code == 0
    traj = json.loads((out / "config.json").read_text())["trajectory"]
    assert traj["type"] == "point-to-point" and traj["duration"] == 0.8 and np.allclose(traj["q_end"], goal)
    r = record(out)
    assert np.allclose(r["q_des"][-1], goal, atol=1e-15)  # held at the goal after 0.8 s
    code, out = simulate(
        tmp_path, "sine", "--plant", "soa", "--amplitude", "0.1", "--frequency", "0.5", "--offset", *map(str, start)
    )
    traj = json.loads((out / "config.json").read_text())["trajectory"]
    assert code == 0 and traj["amplitude"] == [0.1] * 7 and traj["frequency"] == [0.5] * 7


def test_a_csv_path_from_the_command_line(tmp_path):
    home = home_pose(so.load_robot(PANDA, tip_link="panda_hand_tcp"))
    table = tmp_path / "path.csv"
    table.write_text(
        "\n".join(",".join(repr(float(x)) for x in [t, *(home + 0.3 * np.sin(t))]) for t in (0.0, 0.25, 0.5, 0.75, 1.0))
        + "\n"
    )
    code, out = simulate(tmp_path, "csv", "--plant", "soa", "--trajectory", "csv", "--csv-path", str(table))
    assert code == 0
    r = record(out)
    at = np.searchsorted(r["time"], 0.5)
    assert np.allclose(r["q_des"][at], home + 0.3 * np.sin(0.5), atol=1e-14)  # through the table's points
    assert np.abs(r["q_des"] - r["q"]).max() < 1e-3


@pytest.mark.parametrize(
    "args, message",
    [
        (["--goal", "0"], "--goal do not apply to trajectory 'joint-sine'"),
        (["--amplitude", "0.1", "0.2"], r"amplitude must be one number or 7 numbers, got shape \(2,\)"),
        (["--trajectory", "ellipse", "--start", "0", "0"], r"q_start must have shape \(7,\), got \(2,\)"),
        (["--trajectory", "csv"], "trajectory 'csv' needs the path of its CSV file"),
        # refused after the plant's MJCF was exported: the run folder is removed again
        (["--trajectory", "point-to-point", "--move-time", "0.1"], "exceeds the maximum speed of joint 'panda_joint1'"),
    ],
)
def test_bad_trajectory_flags_are_one_line_errors(tmp_path, capsys, args, message):
    import re

    code, out = simulate(tmp_path, "bad", *args)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and re.search(message, err[0]), err
    assert not out.exists()


def test_a_study_of_the_urdf_exports_its_plant_once(tmp_path):
    from soarobot.study import load_config, run_study

    toml = tmp_path / "panda.toml"
    toml.write_text(f"""
[run]
robot = "{PANDA}"
tip_link = "panda_hand_tcp"
controllers = ["ctc"]
quick_duration = 0.3

[trajectory.point-to-point]
move_time = 0.8

[[scenario]]
name = "move"
trajectory = "point-to-point"
duration = 0.5
""")
    summary = run_study(load_config(toml), tmp_path / "study", jobs=1, figures=False, quiet=True)
    assert not summary["diverged"]
    config = json.loads((tmp_path / "study" / "move" / "ctc" / "config.json").read_text())
    assert config["plant"]["mjcf"] == str(tmp_path / "study" / "model" / "panda.xml")
    assert config["scenario"]["tip_link"] == "panda_hand_tcp" and len(config["joint_names"]) == 7


def test_scenario_is_checked_and_run_scenario_takes_it_or_its_fields():
    s = Scenario("ctc", "joint-sine", 1.0, 0.05, robot=PANDA, tip_link="panda_hand_tcp", plant="soa")
    assert Scenario(**s.to_dict()) == s
    a, b = (
        run_scenario(s),
        run_scenario("ctc", "joint-sine", 1.0, 0.05, robot=PANDA, tip_link="panda_hand_tcp", plant="soa"),
    )
    assert np.array_equal(a.q, b.q) and a.config["scenario"] == s.to_dict()
    for bad, message in [
        ({"controller": "lqr"}, "controller must be one of"),
        ({"duration": -1.0}, "duration must be a finite number > 0 s"),
        ({"mass_factor": [1.0, 0.0]}, "mass_factor must be > 0"),
        ({"trajectory_params": {"radius": 1}}, r"has no parameter\(s\) \['radius'\]"),
        ({"mjcf": "arm.xml"}, "is for the mujoco plant, not 'soa'"),
    ]:
        with pytest.raises(so.SoarobotError, match=message):
            s.replace(**bad)


def test_a_study_takes_an_mjcf_of_its_own(tmp_path):
    from soarobot.simulation.scenario import export_plant_model
    from soarobot.study import load_config, run_study

    mjcf = export_plant_model(so.load_robot(PANDA, tip_link="panda_hand_tcp"), tmp_path / "mine")
    toml = tmp_path / "panda.toml"
    toml.write_text(f"""
[run]
robot = "{PANDA}"
tip_link = "panda_hand_tcp"
mjcf = "{mjcf}"
controllers = ["ctc"]

[[scenario]]
name = "sine"
trajectory = "joint-sine"
duration = 0.2
""")
    config = load_config(toml)
    assert config.run["mjcf"] == mjcf
    run_study(config, tmp_path / "study", jobs=1, figures=False, quiet=True)
    recorded = json.loads((tmp_path / "study" / "sine" / "ctc" / "config.json").read_text())["plant"]["mjcf"]
    assert recorded == mjcf and not (tmp_path / "study" / "model").exists()
