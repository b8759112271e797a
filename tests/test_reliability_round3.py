"""Issue 27's smaller findings outside sweep and identify: a study payload given as a table is one line, not a
TypeError; a NaN payload mass names the payload, and a non-finite mass names its link; animate refuses a
record whose times would make trillions of frames before rendering any, and a config.json whose controller
is a list is no internal error; a study's done.json is covered by the run's checksums (see
test_reliability_runfolders)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from soarobot.cli import main
from soarobot.foundation.errors import SoarobotError
from soarobot.recursions.regressors import with_payload
from soarobot.model.robots import load_irb6620


def test_a_study_payload_that_is_a_table_is_one_line(tmp_path, capsys):
    toml, out = tmp_path / "study.toml", tmp_path / "out"
    toml.write_text(
        '[run]\ncontrollers = ["ctc"]\n[[scenario]]\nname = "p"\ntrajectory = "joint-sine"\n'
        'duration = 0.2\ngroup = "uncertainty"\npayload = { mass = -5 }\n'
    )
    assert main(["study", "--config", str(toml), "--out", str(out), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "payload must be one of the presets" in err, err
    assert not out.exists()


@pytest.mark.parametrize(
    "payload, said",
    [
        ((float("nan"), np.zeros(3), np.eye(3)), "payload: mass must be a finite number ≥ 0 kg, got nan"),
        ((-5.0, np.zeros(3), np.eye(3)), "payload: mass must be a finite number ≥ 0 kg, got -5.0"),
        ((5.0, [0, 0, float("inf")], np.eye(3)), "payload: centre of mass must be 3 finite numbers"),
        ((5.0, np.zeros(3), "heavy"), "payload: inertia must be 3×3 finite numbers"),
    ],
)
def test_a_bad_payload_names_the_payload(payload, said):
    with pytest.raises(SoarobotError, match=said):
        with_payload(load_irb6620(), payload)


def test_a_non_finite_mass_names_its_own_link():
    chain = load_irb6620()
    masses = chain.masses.copy()
    masses[3] = np.nan
    with pytest.raises(SoarobotError, match=r"masses has a value that is not finite \(at index 3\): nan"):
        chain.replace(masses=masses)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "r"
    assert main(["-q", "simulate", "--duration", "0.2", "--out", str(out), "--no-figures"]) == 0
    return out


def test_animate_refuses_a_record_whose_times_would_make_trillions_of_frames(run_dir, tmp_path, capsys):
    run = tmp_path / "r"
    shutil.copytree(run_dir, run)
    arrays = dict(np.load(run / "results.npz"))
    arrays["time"] = arrays["time"] * 1e12
    np.savez(run / "results.npz", **arrays)
    assert main(["animate", str(run), "--out", str(tmp_path / "v.mp4")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert "more than the 216000 a video may have" in err[-1] and len(err) == 2, err  # "rendering …" and it
    assert not (tmp_path / "v.mp4").exists()


def test_animate_on_a_config_whose_controller_is_a_list_is_no_internal_error(run_dir, tmp_path, capsys):
    from soarobot.render.replay import read_record

    run = tmp_path / "r"
    shutil.copytree(run_dir, run)
    config = json.loads((run / "config.json").read_text())
    config["controller"] = ["ctc", "act"]
    (run / "config.json").write_text(json.dumps(config))
    try:
        read_record(run)
    except SoarobotError as e:
        assert "\n" not in str(e)


def test_a_study_finds_its_robot_file_beside_it_as_a_sweep_does(tmp_path, monkeypatch):
    from soarobot.model.robots import irb6620_parameter_path
    from soarobot.study import load_config

    folder, elsewhere = tmp_path / "study", tmp_path / "elsewhere"
    folder.mkdir()
    elsewhere.mkdir()
    shutil.copy(irb6620_parameter_path(), folder / "arm.toml")
    toml = folder / "study.toml"
    toml.write_text(
        '[run]\nrobot = "arm.toml"\ncontrollers = ["ctc"]\n[[scenario]]\nname = "a"\n'
        'trajectory = "joint-sine"\nduration = 0.2\n'
    )
    monkeypatch.chdir(elsewhere)
    config = load_config(toml)
    assert config.run["robot"] == str(folder / "arm.toml")
    assert load_config(toml).run["robot"] == config.run["robot"]


def test_a_trajectory_table_has_a_size_limit_and_may_start_with_a_byte_order_mark(tmp_path, monkeypatch):
    import soarobot.control.trajectories as tr

    chain = load_irb6620()
    rows = "".join(f"{t},0,0,0,0,0,0\n" for t in (0.0, 1.0))
    plain, marked = tmp_path / "plain.csv", tmp_path / "marked.csv"
    plain.write_text(rows)
    marked.write_bytes(b"\xef\xbb\xbf" + rows.encode())
    assert np.array_equal(tr.read_csv_table(plain, chain)[0], tr.read_csv_table(marked, chain)[0])
    monkeypatch.setattr(tr, "MAX_TABLE_BYTES", 1 << 20)
    plain.write_text(rows + "# padding\n" * 200_000)
    with pytest.raises(SoarobotError, match="more than the 1 MiB limit"):
        tr.read_csv_table(plain, chain)
