"""`soarobot study --group tree` (issue 30 item 3): the shipped tree group in quick form (2 s) on Baxter from
example-robot-data, both arms on mirrored ellipses with the controllers' masses ×1.5; the runs are the dual-arm
runs of `soarobot simulate` (19 joints, the MJCF in model/, every hand's errors), the summary's hand errors come
from the records, Slotine–Li and Craig leave a small fraction of computed torque's error, resume keeps the
finished runs, and what a tree run does not do is refused before anything runs."""

import json
import os
from importlib import metadata

import numpy as np
import pytest

from soarobot import SoarobotError
from soarobot.cli import main
from soarobot.study import DEFAULT_CONFIG, load_config
from soarobot.study.runner import preflight

QUICK = 2.0  # s, the quick runs: a half turn of the 4 s ellipses, errors scored over 1-2 s
CONTROLLERS = ("ctc", "tree-craig", "tree-slotine-li")
HANDS = ("left_gripper", "right_gripper")


def _has_example_robot_data() -> bool:
    try:
        metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        return False
    return True


needs_erd = pytest.mark.skipif(not _has_example_robot_data(), reason="example-robot-data (Baxter) is not installed")


def _config(folder, text=None):
    text = DEFAULT_CONFIG.read_text() if text is None else text
    assert text.count("\nquick_duration = 4.0") == 1
    path = folder / "study.toml"
    path.write_text(text.replace("\nquick_duration = 4.0", f"\nquick_duration = {QUICK}"))
    return path


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tree")
    path, out = _config(folder), folder / "out"
    assert main(["--quiet", "study", "--group", "tree", "--quick", "--config", str(path), "--out", str(out)]) == 0
    with open(out / "summary.json") as f:
        return path, out, json.load(f)


@needs_erd
def test_the_tree_group_runs_on_baxters_19_joints(study):
    from soarobot.recursions.frames import frame_pose
    from soarobot.simulation.dual_arm import read_tree

    _, out, summary = study
    (entry,) = summary["scenarios"]
    assert entry["name"] == "baxter-dual-x1.5" and entry["robot"] == "baxter" and entry["hands"] == list(HANDS)
    assert not summary["diverged"] and list(entry["controllers"]) == list(CONTROLLERS)
    rows = entry["controllers"]
    tree = None
    for c in CONTROLLERS:
        folder = out / entry["name"] / c
        config = json.loads((folder / "config.json").read_text())
        r = np.load(folder / "results.npz")
        assert len(config["joint_names"]) == 19 and r["q"].shape == (round(QUICK / 1e-3), 19)
        assert config["frames"] == list(HANDS) and config["loop"].startswith("python")
        assert config["scenario"]["kind"] == "dual-arm ellipses" and config["scenario"]["mass_factor"] == 1.5
        assert (folder / "model" / "baxter.xml").is_file()  # the MJCF the plant ran, which animate replays
        tree = tree or read_tree(config["robot"])
        # the hands' errors over the second half, recomputed from the record, = the summary's (mm)
        half = r["time"] >= QUICK / 2
        for h in HANDS:
            p_des = np.array([frame_pose(tree, q, h)[:3, 3] for q in r["q_des"][half]])
            p = np.array([frame_pose(tree, q, h)[:3, 3] for q in r["q"][half]])
            rms = 1e3 * np.sqrt(np.mean(np.sum((p_des - p) ** 2, axis=1)))
            assert rows[c]["hands"][h]["rms_second_half"] == pytest.approx(rms, rel=1e-9), (c, h)
    ctc, craig, sl = (rows[c] for c in CONTROLLERS)
    # measured (2 s, masses ×1.5): computed torque 36.2 mm on both hands (its gravity mismatch over K_p),
    # Craig 0.618 mm (0.017×), Slotine–Li 0.227 mm (0.0063×), pooled over the hands
    assert 30.0 < ctc["tip_rms_mm"] < 45.0
    assert sl["tip_rms_ratio"] < 0.02 and craig["tip_rms_ratio"] < 0.05
    for h in HANDS:
        assert sl["hands"][h]["rms_second_half_ratio"] < 0.02 and craig["hands"][h]["rms_second_half_ratio"] < 0.05
    assert sl["ratio_to_ctc"] < 0.05 and craig["ratio_to_ctc"] < 0.1  # joint RMS: 0.007× and 0.038×
    assert len(sl["mass_error_percent"]) == 19
    md = (out / "summary.md").read_text()
    assert "## Tree scenarios: the hands" in md and "19 bodies" in md
    figures = {p.name for p in (out / entry["name"]).iterdir() if p.suffix == ".png"}
    assert {"errors.png", "hand_error.png", "masses.png", "torques.png", "desired.png"} <= figures
    assert "tip_path.png" not in figures  # a tree's hand paths are animate's


@needs_erd
def test_animate_replays_a_tree_run_of_the_study(study):
    """The study's run folder is simulate's: animate's replay runs it on the run's own MJCF and poses the right
    hand from that MJCF's site, which is where the tree's frame_pose puts it."""
    from soarobot.recursions.frames import frame_pose
    from soarobot.render.replay import load_replay
    from soarobot.simulation.dual_arm import read_tree

    _, out, _ = study
    folder = out / "baxter-dual-x1.5" / "tree-slotine-li"
    replay = load_replay(folder)
    assert replay.mjcf == str(folder / "model" / "baxter.xml") and not replay.changed_files
    ((name, p_des, p),) = replay.more_tips
    r = np.load(folder / "results.npz")
    tree = read_tree(replay.config["robot"])
    every = slice(None, None, 100)
    for path, Q in ((p_des, r["q_des"]), (p, r["q"])):
        soa = np.array([frame_pose(tree, q, name)[:3, 3] for q in Q[every]])
        assert name == "right_gripper" and np.abs(path[every] - soa).max() < 1e-12
    assert np.abs(replay.tip_des - r["tip_des"][:, :3, 3]).max() == 0.0  # the left hand: the recorded tip


@needs_erd
def test_resume_keeps_the_finished_tree_runs(study):
    path, out, summary = study
    folder = out / "baxter-dual-x1.5"
    stamps = {c: (folder / c / "results.npz").stat().st_mtime_ns for c in CONTROLLERS}
    os.remove(folder / "tree-craig" / "done.json")  # as if interrupted
    args = ["--quiet", "study", "--group", "tree", "--quick", "--config", str(path), "--out", str(out), "--resume"]
    assert main([*args, "--no-figures"]) == 0
    after = {c: (folder / c / "results.npz").stat().st_mtime_ns for c in CONTROLLERS}
    assert after["ctc"] == stamps["ctc"] and after["tree-slotine-li"] == stamps["tree-slotine-li"]
    assert after["tree-craig"] != stamps["tree-craig"]
    with open(out / "summary.json") as f:
        again = json.load(f)
    for c in CONTROLLERS:  # the same job gives the same run
        old, new = summary["scenarios"][0]["controllers"][c], again["scenarios"][0]["controllers"][c]
        assert new["tip_rms_mm"] == old["tip_rms_mm"] and new["joint_rms_deg"] == old["joint_rms_deg"]


def test_tree_scenarios_refuse_what_a_tree_run_does_not_do(tmp_path):
    base = DEFAULT_CONFIG.read_text().split("\n[provenance]")[0]
    cases = [
        (base.replace('robot = "baxter"\n', ""), "needs a robot of its own"),
        (base.replace('hands = ["left_gripper", "right_gripper"]', 'hands = ["left_gripper"]'), "two link names"),
        (base.replace('name = "sine-known"', 'name = "sine-known"\nrobot = "baxter"'), "is a tree's"),
    ]
    for i, (text, match) in enumerate(cases):
        (tmp_path / f"bad{i}.toml").write_text(text)
        with pytest.raises(SoarobotError, match=match):
            load_config(tmp_path / f"bad{i}.toml", group="all")
    mine = 'mass_factor = 1.5\ncontrollers = ["ctc", "tree-craig", "tree-slotine-li"]'
    assert base.count(mine) == 1
    refused = [
        (mine, mine.replace('"tree-craig", "tree-slotine-li"', '"pdg"'), "law pdg"),
        (mine, mine.replace("1.5", "[1.5, 1.5]"), "19 factors"),
        (mine, mine + '\nfriction = "assumed"', "a true robot of its own \\(friction\\)"),
        (mine, mine + '\ndisturbance = [{kind = "step", target = "joint", value = [1.0], start = 0.1}]', "disturbance"),
        ("lam = 10.0\ngamma = 500.0", 'lam = 10.0\ngamma = "rule"', 'gamma = "rule"'),
        ("semi_axes = [0.10, 0.07]", "semi_axes = [0.10, 0.07]\nwidth = 1.0", "not \\['width'\\]"),
        ("semi_axes = [0.10, 0.07]\nperiod = 4.0", "semi_axes = [0.10, 0.07]\nperiod = 0.4", "maximum speed"),
    ]
    for i, (old, new, match) in enumerate(refused):
        assert base.count(old) == 1, old
        (tmp_path / f"no{i}.toml").write_text(base.replace(old, new))
        config = load_config(tmp_path / f"no{i}.toml", group="tree", quick=True)
        if _has_example_robot_data() or i == 0 or "friction" in new or "rule" in new:
            with pytest.raises(SoarobotError, match=match):
                preflight(config)


def test_without_example_robot_data_the_tree_scenario_says_what_is_missing(monkeypatch):
    real = metadata.distribution

    def distribution(name):
        if name == "example-robot-data":
            raise metadata.PackageNotFoundError(name)
        return real(name)

    monkeypatch.setattr(metadata, "distribution", distribution)
    config = load_config(group="tree", quick=True)
    with pytest.raises(SoarobotError, match="robot 'baxter' is read from example-robot-data, which is not installed"):
        preflight(config)
