"""Names never become paths, and late failures come first (issue 14): a scenario name that is not a plain
folder name, is reserved, or collides with another ignoring case is refused in one line, exit 2, before
anything is written; `--only X X` runs X once; values that used to fail after earlier scenarios were
written (a duration that is not a whole number of control periods, a non-numeric grid_dt) or as internal
errors (--physics-dt 1e-300, --seed -1, a TOML that is not UTF-8) are refused up front too."""

from __future__ import annotations

import json

import numpy as np
import pytest

from soarobot.foundation.checks import check_file_name, unique_file_names
from soarobot.cli import main
from soarobot.foundation.errors import SoarobotError
from soarobot.study import load_config, run_study


def scenario(name: str, duration: float = 0.2, trajectory: str = "joint-sine", extra: str = "") -> str:
    return f'[[scenario]]\nname = {json.dumps(name)}\ntrajectory = "{trajectory}"\nduration = {duration}\n{extra}'


def study_toml(tmp_path, *scenarios: str, head: str = "") -> str:
    path = tmp_path / "study.toml"
    path.write_text('[run]\ncontrollers = ["ctc"]\nplant = "soa"\n' + head + "".join(scenarios))
    return str(path)


def snapshot(folder):
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


BAD_NAMES = [
    "../x",
    "/abs/x",
    "a/",
    "./a",
    "a/b",
    "..",
    ".hidden",
    "",
    "a b",
    "x\x00y",
    "summary.json",
    "SUMMARY.md",
    "con",
    "nul.txt",
    "trailing.",
    "é",
    "a" * 65,
    "-rf",
]


@pytest.mark.parametrize("name", BAD_NAMES, ids=[repr(n)[:20] for n in BAD_NAMES])
def test_a_scenario_name_that_is_not_a_folder_name_is_refused_before_anything_is_written(tmp_path, capsys, name):
    toml = study_toml(tmp_path, scenario("ok"), scenario(name))
    before = snapshot(tmp_path)
    out = tmp_path / "out"
    if name:  # the TOML loader itself refuses an empty name
        with pytest.raises(SoarobotError, match="scenario name"):
            run_study(load_config(toml), out, jobs=1, figures=False, quiet=True)
    assert main(["study", "--config", toml, "--out", str(out), "--jobs", "1", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("soarobot study: error: ") and err.count("\n") == 1, err
    assert snapshot(tmp_path) == before  # no out folder, nothing outside it


def test_names_equal_ignoring_case_would_share_a_folder_and_are_refused(tmp_path, capsys):
    toml = study_toml(tmp_path, scenario("Sine"), scenario("sine"))
    assert main(["study", "--config", toml, "--out", str(tmp_path / "out"), "--no-figures"]) == 2
    assert "'Sine' and 'sine' would share one folder" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_only_the_same_name_twice_runs_it_once(tmp_path, capsys):
    toml = study_toml(tmp_path, scenario("a"), scenario("b"))
    out = tmp_path / "out"
    assert (
        main(["-q", "study", "--config", toml, "--out", str(out), "--jobs", "1", "--no-figures", "--only", "a", "a"])
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert [s["name"] for s in summary["scenarios"]] == ["a"]
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["a"]


def test_the_name_rule(tmp_path):
    for good in ("sine-x2", "ellipse_1.5", "A0", "x" * 64):
        assert check_file_name(good, "name") == good
    with pytest.raises(SoarobotError, match="must be a string"):
        check_file_name(3, "name")
    assert unique_file_names(["a", "b"], "name") == ["a", "b"]
    with pytest.raises(SoarobotError, match="share one folder"):
        unique_file_names(["a", "b", "a"], "name")


@pytest.mark.parametrize(
    "second, said",
    [
        (scenario("late", duration=0.2005), "duration 0.2005 s must be a whole number of control periods"),
        (
            scenario("late", trajectory="ellipse", extra='[trajectory.ellipse]\ngrid_dt = "x"\n'),
            "grid_dt must be a number, got 'x'",
        ),
    ],
    ids=["duration", "grid_dt"],
)
def test_late_failures_are_refused_before_the_first_scenario_is_written(tmp_path, capsys, second, said):
    toml = study_toml(tmp_path, scenario("first"), second)
    assert main(["study", "--config", toml, "--out", str(tmp_path / "out"), "--jobs", "1", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and said in err and "scenario 'late'" in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "argv, said",
    [
        (["--physics-dt", "1e-300"], "more than 100000"),
        (["--seed", "-1", "--noise", "0", "1e-4", "0"], "argument --seed: must be a whole number ≥ 0, got -1"),
        (["--duration", "0.0105"], "whole number of control periods"),
    ],
    ids=["physics-dt", "seed", "duration"],
)
def test_simulate_refuses_up_front_in_one_line(tmp_path, monkeypatch, capsys, argv, said):
    monkeypatch.chdir(tmp_path)
    try:
        code = main(["-q", "simulate", "--plant", "soa", "--duration", "0.01", *argv])
    except SystemExit as e:  # a usage error: argparse exits
        code = e.code
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and said in err and "internal error" not in err, err
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())


def test_a_study_has_a_stated_limit_on_scenarios(tmp_path, monkeypatch, capsys):
    from soarobot.study import runner

    monkeypatch.setattr(runner, "MAX_SCENARIOS", 2)
    toml = study_toml(tmp_path, *(scenario(f"s{k}") for k in range(3)))
    assert main(["study", "--config", toml, "--out", str(tmp_path / "out"), "--no-figures"]) == 2
    assert "defines 3 scenarios, more than the 2 a study runs" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_every_warning_is_one_line(monkeypatch, capsys):
    """numpy's warnings on absurd input (rpy = inf gives sin(inf)) and ours: one line each on stderr."""
    import warnings

    import soarobot.cli.export as command
    from soarobot.foundation.errors import SoarobotWarning

    def run(args):
        with np.errstate(all="warn"):
            np.sin(np.array([np.inf]))
        warnings.warn("torque\nsaturated", SoarobotWarning)
        return 0

    monkeypatch.setattr(command, "run", run)
    assert main(["export", "--robot", "irb6620"]) == 0
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("soarobot export: warning: RuntimeWarning: invalid value encountered in sin (")
    assert lines[1:] == ["soarobot export: warning: torque saturated"]


@pytest.mark.parametrize("quiet", [True, False])
def test_mujoco_warnings_are_one_line_none_with_quiet_and_no_log_file(tmp_path, monkeypatch, capfd, quiet):
    import mujoco

    from soarobot.cli import _route_mujoco_warnings

    monkeypatch.chdir(tmp_path)
    m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><body><joint/><geom size=".1"/></body></worldbody></mujoco>')
    d = mujoco.MjData(m)
    restore = _route_mujoco_warnings("simulate", quiet)
    try:
        d.qvel[0] = np.nan
        mujoco.mj_step(m, d)
    finally:
        restore()
    out, err = capfd.readouterr()
    assert out == "" and list(tmp_path.iterdir()) == []  # no MUJOCO_LOG.TXT
    assert err == (
        ""
        if quiet
        else "soarobot simulate: warning: MuJoCo: Nan, Inf or huge value in QVEL at DOF 0. "
        "The simulation is unstable. Time = 0.0000.\n"
    )
