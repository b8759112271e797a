"""Run folders: contents, refusal to overwrite, --force, atomic writes, the manifest."""

from __future__ import annotations

import hashlib
import json
import os
from importlib import metadata

import numpy as np
import pytest

import soarobot as so
from soarobot.foundation import runs
from soarobot.cli import main


def test_open_run_writes_files_and_manifest(tmp_path):
    model = tmp_path / "robot.xml"
    model.write_text("<mujoco/>\n")
    out = tmp_path / "run"
    t = np.arange(5) * 0.1
    q = np.arange(10.0).reshape(5, 2)
    with runs.open_run(out, kind="test", command=["soarobot", "x"]) as run:
        run.write_json("config.json", {"a": np.float64(1.5), "v": np.array([1, 2])})
        run.write_arrays("results.npz", {"time": t, "q": q, "true_masses": np.array([1.0, 2.0])}, csv=True)
        run.record_model_files([model, model])
    m = json.loads((out / "run.json").read_text())
    assert m["kind"] == "test" and m["status"] == "complete" and m["command"] == ["soarobot", "x"]
    assert m["files"] == ["config.json", "results.csv", "results.npz"]
    assert m["model_files"] == [{"path": str(model), "sha256": hashlib.sha256(b"<mujoco/>\n").hexdigest(), "bytes": 10}]
    assert m["versions"]["numpy"] == metadata.version("numpy") == np.__version__
    assert m["machine"]["cores"] == os.cpu_count()
    assert json.loads((out / "config.json").read_text()) == {"a": 1.5, "v": [1, 2]}
    # CSV: one row per sample, (N, 2) split into q[0], q[1]; per-run arrays (length 2 != 5) left out
    lines = (out / "results.csv").read_text().splitlines()
    assert lines[0] == "time,q[0],q[1]"
    np.testing.assert_array_equal(np.loadtxt(out / "results.csv", delimiter=",", skiprows=1), np.column_stack([t, q]))
    back = runs.read_run(out)
    np.testing.assert_array_equal(back.arrays()["q"], q)
    assert back.changed_model_files() == []
    model.write_text("<mujoco model='changed'/>\n")
    assert back.changed_model_files() == [str(model)]


def test_refuses_to_overwrite_and_force_removes_only_the_old_run(tmp_path):
    out = tmp_path / "run"
    with runs.open_run(out, kind="test") as run:
        run.write_text("figures/old.txt", "old figure")
        run.write_text("results.csv", "old csv")
    (out / "notes.txt").write_text("mine")
    with pytest.raises(so.SoarobotError, match="already holds a run"):
        runs.open_run(out, kind="test").__enter__()
    assert (out / "results.csv").read_text() == "old csv"
    with runs.open_run(out, kind="test", force=True) as run:
        run.write_text("results.csv", "new csv")
    assert (out / "results.csv").read_text() == "new csv"
    assert not (out / "figures").exists()  # the old run's figure is gone with its empty folder
    assert (out / "notes.txt").read_text() == "mine"  # a file no run wrote is kept
    other = tmp_path / "other"
    other.mkdir()
    (other / "x").write_text("")
    with pytest.raises(so.SoarobotError, match="is not empty"):
        runs.check_run_dir(other)
    (tmp_path / "file").write_text("")
    with pytest.raises(so.SoarobotError, match="not a folder"):
        runs.check_run_dir(tmp_path / "file", force=True)


def test_failed_block_marks_the_manifest(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(RuntimeError, match="boom"):
        with runs.open_run(out, kind="test") as run:
            run.write_text("a.txt", "a")
            raise RuntimeError("boom")
    m = json.loads((out / "run.json").read_text())
    assert m["status"] == "failed: RuntimeError: boom" and m["files"] == ["a.txt"]


def test_atomic_open_keeps_the_old_file_on_error(tmp_path):
    p = tmp_path / "f.json"
    p.write_text("old")
    with pytest.raises(ZeroDivisionError):
        with runs.atomic_open(p) as f:
            f.write("half")
            1 / 0
    assert p.read_text() == "old"
    assert os.listdir(tmp_path) == ["f.json"]  # no temporary file left
    with runs.atomic_open(p, "wb") as f:
        f.write(b"new")
        assert p.read_text() == "old"  # the target changes only at the rename
    assert p.read_bytes() == b"new" and sorted(os.listdir(tmp_path)) == ["f.json"]
    with pytest.raises(so.SoarobotError, match="mode"):
        with runs.atomic_open(p, "a"):
            pass


def test_default_run_dir_is_timestamped_and_unique(tmp_path):
    a = runs.default_run_dir("sim", parent=tmp_path, now=0)
    assert a.parent == tmp_path and a.name.startswith("sim-") and len(a.name) == len("sim-YYYYMMDD-HHMMSS")
    a.mkdir()
    b = runs.default_run_dir("sim", parent=tmp_path, now=0)
    assert b.name == a.name + "-2"


def test_read_run_refuses_what_is_not_a_run(tmp_path):
    with pytest.raises(so.SoarobotError, match="does not exist"):
        runs.read_run(tmp_path / "missing")
    with pytest.raises(so.SoarobotError, match="not a run folder"):
        runs.read_run(tmp_path)


def test_simulate_writes_a_complete_run_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["--quiet", "simulate", "--controller", "act", "--duration", "0.2", "--csv"]) == 0
    (out,) = (tmp_path / "runs").iterdir()  # no --out: a new timestamped folder under runs/
    assert out.name.startswith("simulate-act-joint-sine-")
    names = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert names == ["config.json", "figures/tracking.png", "metrics.json", "results.csv", "results.npz", "run.json"]
    manifest = json.loads((out / "run.json").read_text())
    assert manifest["status"] == "complete" and manifest["kind"] == "simulate"
    assert sorted(manifest["files"]) == [n for n in names if n != "run.json"]
    hashes = {os.path.basename(m["path"]): m["sha256"] for m in manifest["model_files"]}
    assert hashes == {
        "irb6620.toml": runs.file_sha256(so.irb6620_parameter_path()),
        "irb6620.xml": runs.file_sha256(so.irb6620_mjcf_path()),
    }
    config = json.loads((out / "config.json").read_text())
    assert config["controller_name"] == "act" and config["duration"] == 0.2
    assert config["joint_names"] == list(so.load_irb6620().joint_names)
    z = np.load(out / "results.npz")
    assert z["q"].shape == (200, 6)
    csv = np.loadtxt(out / "results.csv", delimiter=",", skiprows=1)
    assert csv.shape[0] == 200
    np.testing.assert_array_equal(csv[:, 0], z["time"])
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["samples"] == 200
    assert (out / "figures/tracking.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    before = (out / "results.npz").read_bytes()
    assert main(["--quiet", "simulate", "--duration", "0.1", "--out", str(out)]) == 2  # refused, untouched
    assert (out / "results.npz").read_bytes() == before
    assert main(["--quiet", "simulate", "--duration", "0.1", "--out", str(out), "--force", "--no-figures"]) == 0
    assert not (out / "results.csv").exists() and not (out / "figures").exists()
    assert np.load(out / "results.npz")["q"].shape == (100, 6)
