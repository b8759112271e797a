"""Run folders read back (issue 14): every reader (SimulationResult.load, the replay of animate/view, the
check --resume makes) refuses a tampered folder with one SoarobotError naming the file, and `soarobot view`
exits 2 in one line; a zip bomb is refused from its headers; --resume verifies each run before keeping it
and says what it redoes; a second writer of a study folder is refused by the folder's lock."""

from __future__ import annotations

import io
import json
import shutil
import subprocess
import sys
import time
import tracemalloc
import zipfile

import numpy as np
import pytest

from soarobot.foundation import runs
from soarobot.cli import main
from soarobot.foundation.errors import SoarobotError
from soarobot.render.replay import read_record
from soarobot.model.robots import irb6620_parameter_path
from soarobot.simulation.simulator import SimulationResult
from soarobot.simulation.scenario import run_scenario


def resume_check(d):
    """What --resume asks of a run folder before it keeps it (its reason to redo one, as an error here)."""
    why = runs.read_run(d).problem()
    if why is not None:
        raise SoarobotError(f"{d}: {why}")


READERS = {"load": SimulationResult.load, "replay": read_record, "resume": resume_check}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "run"
    run_scenario("ctc", duration=0.05, plant="soa").save(out)
    return out


def npz_bytes(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def rewrite(name: str, change):
    """A tampering that rewrites results.npz with ``change(arrays)``."""

    def tamper(d):
        a = dict(np.load(d / "results.npz"))
        change(a)
        (d / "results.npz").write_bytes(npz_bytes(a))

    return name, tamper


def text(file: str, content):
    def tamper(d):
        (d / file).write_bytes(content if isinstance(content, bytes) else content.encode())

    return f"{file}={content[:20]!r}", tamper


def truncate(n):
    def tamper(d):
        data = (d / "results.npz").read_bytes()
        (d / "results.npz").write_bytes(data[:n] if n >= 0 else data[: len(data) + n])

    return f"npz[:{n}]", tamper


def bomb(d):
    """A 60 MB array of zeros deflated to a few kB: refused from the zip header under a 1 MB limit."""
    with zipfile.ZipFile(d / "results.npz", "w", zipfile.ZIP_DEFLATED) as z:
        with z.open("time.npy", "w", force_zip64=True) as f:
            np.lib.format.write_array(f, np.zeros(60 << 17))


def pickled(d):
    a = dict(np.load(d / "results.npz"))
    a["q"] = np.array([{"x": 1}] * len(a["time"]), dtype=object)
    buf = io.BytesIO()
    np.savez(buf, **a)
    (d / "results.npz").write_bytes(buf.getvalue())


def wrong_columns(a):
    a["q"] = a["q"][:, :5]


TAMPERINGS = [
    *(truncate(n) for n in (0, 10, 200, 2000, -500, -1)),
    text("config.json", "[]"),
    text("config.json", '"x"'),
    text("config.json", "{"),
    text("config.json", '{"robot": 5}'),
    text("config.json", '{"plant": [1]}'),
    text("config.json", '{"joint_names": 3}'),
    text("config.json", '{"joint_names": [1, 2]}'),
    text("config.json", b"\xff\xfe{\x00}\x00"),
    text("config.json", "[" * 100000),
    text("run.json", "[]"),
    text("run.json", '{"model_files": "x"}'),
    text("run.json", '{"model_files": [1]}'),
    text("run.json", '{"status": 3}'),
    rewrite("q-wrong-columns", wrong_columns),
    rewrite("time-nan", lambda a: a["time"].__setitem__(1, np.nan)),
    rewrite("time-strings", lambda a: a.__setitem__("time", a["time"].astype(str))),
    rewrite("time-decreasing", lambda a: a.__setitem__("time", a["time"][::-1].copy())),
    rewrite(
        "time-empty",
        lambda a: [a.__setitem__(k, v[:0]) for k, v in list(a.items()) if k not in ("true_masses", "initial_masses")],
    ),
    rewrite("q-missing", lambda a: a.pop("q")),
    rewrite("unknown-array", lambda a: a.__setitem__("extra", np.zeros(3))),
    rewrite("saturated-float", lambda a: a.__setitem__("saturated", a["saturated"].astype(float))),
    rewrite("tip-3x3", lambda a: a.__setitem__("tip", a["tip"][:, :3, :3].copy())),
    rewrite("q-complex", lambda a: a.__setitem__("q", a["q"] + 1j)),
    rewrite("q-2d-time", lambda a: a.__setitem__("time", np.stack([a["time"]] * 2, axis=1))),
    ("npz-pickled-objects", pickled),
    ("zip-bomb", bomb),
]


@pytest.fixture
def small_inflate_limit(monkeypatch):
    monkeypatch.setattr(runs, "MAX_INFLATED_BYTES", 1 << 20)


def test_an_intact_run_folder_is_read_by_every_reader(run_dir):
    r = SimulationResult.load(run_dir)
    assert r.q.shape == (50, 6) and r.tip.shape == (50, 4, 4) and r.diverged is None
    assert read_record(run_dir)[1]["time"].shape == (50,)
    assert runs.read_run(run_dir).problem() is None


@pytest.mark.parametrize("name, tamper", TAMPERINGS, ids=[t[0] for t in TAMPERINGS])
def test_tampered_run_folders_are_one_clear_error(
    run_dir, tmp_path, name, tamper, small_inflate_limit, capsys, monkeypatch
):
    d = tmp_path / "run"
    shutil.copytree(run_dir, d)
    tamper(d)
    tracemalloc.start()
    try:
        for reader in READERS.values():
            with pytest.raises(SoarobotError) as e:
                reader(d)
            msg = str(e.value)
            assert "\n" not in msg and str(d) in msg, msg
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peak < 8 << 20  # nothing big was inflated or allocated to find that out
    monkeypatch.setenv("DISPLAY", ":0")  # the folder is refused before the display is looked at
    assert main(["view", str(d)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("soarobot view: error: ") and err.count("\n") == 1 and str(d) in err, err


def test_a_deflated_record_within_the_limit_is_read(run_dir, tmp_path):
    """The bound is on inflated size, not on compression: a compressed record of a run is read."""
    d = tmp_path / "run"
    shutil.copytree(run_dir, d)
    a = dict(np.load(d / "results.npz"))
    np.savez_compressed(d / "results.npz", **a)
    np.testing.assert_array_equal(SimulationResult.load(d).q, a["q"])


# ---------------------------------------------------------------------------------------------------------
# --resume verifies what it keeps
# ---------------------------------------------------------------------------------------------------------
@pytest.fixture
def study(tmp_path):
    """A finished two-scenario study on a copy of the IRB 6620's parameter file (so it can be changed); its
    own for each test, since the runs record the paths they were made from."""
    root = tmp_path / "study"
    root.mkdir()
    robot = root / "irb.toml"
    robot.write_bytes(irb6620_parameter_path().read_bytes())
    toml = root / "study.toml"
    toml.write_text(
        f'[run]\nrobot = "{robot}"\nplant = "soa"\ncontrollers = ["ctc"]\n'
        + "".join(f'[[scenario]]\nname = "s{k}"\ntrajectory = "joint-sine"\nduration = 0.2\n' for k in range(2))
    )
    assert main(["-q", "study", "--config", str(toml), "--out", str(root / "out"), "--jobs", "1", "--no-figures"]) == 0
    return root


def resume(study, tmp_path, capsys, tamper=lambda out, robot: None):
    root = study
    toml = root / "study.toml"
    out = root / "out"
    stamps = {p.parent.parent.name: p.stat().st_mtime_ns for p in out.glob("*/*/done.json")}
    tamper(out, root / "irb.toml")
    capsys.readouterr()
    assert main(["study", "--config", str(toml), "--out", str(out), "--jobs", "1", "--no-figures", "--resume"]) == 0
    err = capsys.readouterr().err
    redone = {
        p.parent.parent.name
        for p in out.glob("*/*/done.json")
        if p.stat().st_mtime_ns != stamps.get(p.parent.parent.name)
    }
    for p in out.glob("*/*"):
        assert runs.read_run(p).problem() is None  # after the resume every run verifies
    return err, redone


@pytest.mark.parametrize(
    "file, said",
    [
        ("results.npz", "is not a run folder (no results.npz)"),
        ("config.json", "config.json is missing"),
        ("run.json", "it has no run.json"),
        ("done.json", "it did not finish (no done.json)"),
    ],
)
def test_resume_redoes_a_run_whose_file_was_deleted_and_says_so(study, tmp_path, capsys, file, said):
    err, redone = resume(study, tmp_path, capsys, lambda out, robot: (out / "s0" / "ctc" / file).unlink())
    assert redone == {"s0"}
    assert "redoing s0/ctc: " in err and said in err, err


def test_resume_redoes_a_run_whose_results_were_changed(study, tmp_path, capsys):
    def tamper(out, robot):
        m = out / "s1" / "ctc" / "metrics.json"
        m.write_text(m.read_text().replace("0", "1", 1))

    err, redone = resume(study, tmp_path, capsys, tamper)
    assert redone == {"s1"} and "redoing s1/ctc: metrics.json differs from what the run wrote (SHA-256)" in err


def edit_done(change):
    def tamper(out, robot):
        p = out / "s1" / "ctc" / "done.json"
        done = json.loads(p.read_text())
        change(done["metrics"])
        p.write_text(json.dumps(done))

    return tamper


@pytest.mark.parametrize(
    "change", [lambda m: m.update(rms_second_half=7.6e-29), lambda m: m.clear()], ids=["tiny-ratio", "emptied"]
)
def test_resume_redoes_a_run_whose_done_json_was_edited(study, tmp_path, capsys, change):
    err, redone = resume(study, tmp_path, capsys, edit_done(change))
    assert redone == {"s1"} and "redoing s1/ctc: done.json differs from what the run wrote (SHA-256)" in err, err
    summary = json.loads((study / "out" / "summary.json").read_text())
    assert all(r["joint_rms_deg"] > 1e-6 for s in summary["scenarios"] for r in s["controllers"].values()), summary


def test_resume_refuses_done_json_metrics_that_cannot_be_summarised():
    from soarobot.study.runner import _bad_metrics

    assert _bad_metrics({"rms": 1.0, "rms_second_half": 0.5, "max_second_half": 1.0, "saturated_fraction": 0.0}) is None
    assert "no metrics" in _bad_metrics({})
    assert "rms_second_half is -1" in _bad_metrics(
        {"rms": 1.0, "rms_second_half": -1, "max_second_half": 1.0, "saturated_fraction": 0.0}
    )
    assert "rms is 'x'" in _bad_metrics({"rms": "x"})


def test_resume_redoes_every_run_when_the_robot_file_changed(study, tmp_path, capsys):
    def tamper(out, robot):
        robot.write_text(robot.read_text() + "\n# edited\n")

    err, redone = resume(study, tmp_path, capsys, tamper)
    assert redone == {"s0", "s1"} and err.count("changed since the run") == 2, err


def test_resume_removes_stale_temporary_files_and_keeps_verified_runs(study, tmp_path, capsys):
    def tamper(out, robot):
        (out / "s0" / "ctc" / ".results.npz.x1y2.tmp").write_bytes(b"partial")

    err, redone = resume(study, tmp_path, capsys, tamper)
    assert redone == set() and "removed" in err and ".results.npz.x1y2.tmp" in err
    assert not list(study.rglob("*.tmp"))


# ---------------------------------------------------------------------------------------------------------
# one writer per folder
# ---------------------------------------------------------------------------------------------------------
HOLD_LOCK = """
import sys, time
from soarobot.foundation import runs
with runs.folder_lock(sys.argv[1]):
    print("locked", flush=True)
    sys.stdin.read()
"""


def test_a_second_study_into_a_locked_folder_is_refused_and_writes_nothing(study, tmp_path, capsys):
    out = tmp_path / "out"
    shutil.copytree(study / "out", out)

    def files():  # the lock file holds its holder's pid, so it changes with the holder
        return sorted(
            (p.relative_to(out).as_posix(), p.stat().st_mtime_ns) for p in out.rglob("*") if p.name != runs.LOCK
        )

    before = files()
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD_LOCK, str(out)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        for extra in (["--force"], ["--resume"]):
            assert (
                main(
                    [
                        "study",
                        "--config",
                        str(study / "study.toml"),
                        "--out",
                        str(out),
                        "--jobs",
                        "1",
                        "--no-figures",
                        *extra,
                    ]
                )
                == 2
            )
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and "is being written by another soarobot study" in err, err
    finally:
        holder.communicate("", timeout=30)
    assert files() == before
    # the lock ends with the process that held it
    assert (
        main(
            [
                "-q",
                "study",
                "--config",
                str(study / "study.toml"),
                "--out",
                str(out),
                "--jobs",
                "1",
                "--no-figures",
                "--resume",
            ]
        )
        == 0
    )


def test_runs_started_in_the_same_second_get_distinct_folders(tmp_path):
    now = time.time()
    a, b = (runs.new_run_dir("simulate-ctc", parent=tmp_path, now=now) for _ in range(2))
    assert a != b and a.is_dir() and b.is_dir() and b.name == a.name + "-2"


def test_simulate_without_out_leaves_no_empty_folder_when_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--duration", "0.0005"]) == 2
    assert "whole number of control periods" in capsys.readouterr().err
    assert not any((tmp_path / "runs").iterdir())


def test_a_full_disk_names_the_file_and_leaves_no_temporary_file(tmp_path, monkeypatch):
    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(runs.os, "fsync", full)
    with pytest.raises(SoarobotError, match=r"cannot write .*config\.json: No space left on device"):
        runs.write_json(tmp_path / "config.json", {"a": 1})
    assert list(tmp_path.iterdir()) == []


def test_json_files_must_be_objects(tmp_path):
    (tmp_path / "x.json").write_text(json.dumps([1, 2]))
    with pytest.raises(SoarobotError, match="must hold a JSON object, got list"):
        runs.read_json(tmp_path / "x.json")
