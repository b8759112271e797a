"""Nothing lost (issue 8 §5): a real `soarobot study` process interrupted with SIGINT mid-run exits 130, keeps
the runs that finished and leaves no temporary file; `--resume` then does only the rest."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from soarobot.cli import main

SCENARIOS = 5
CONFIG = '[run]\ncontrollers = ["ctc", "pdg"]\n' + "".join(
    f'[[scenario]]\nname = "s{k}"\ntrajectory = "joint-sine"\nmass_factor = {1 + 0.25 * k}\nduration = 4.0\n'
    for k in range(SCENARIOS)
)


def done_files(out):
    return {p.parent.relative_to(out).as_posix(): p.stat().st_mtime_ns for p in out.glob("*/*/done.json")}


@pytest.mark.parametrize("jobs", [1, 2])
def test_sigint_mid_study_then_resume(tmp_path, jobs, capsys):
    toml = tmp_path / "study.toml"
    toml.write_text(CONFIG)
    out = tmp_path / "out"
    argv = ["study", "--config", str(toml), "--out", str(out), "--jobs", str(jobs), "--no-figures"]
    # its own session, so that the signal reaches the workers as a terminal's Ctrl-C does
    proc = subprocess.Popen(
        [sys.executable, "-m", "soarobot.cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    deadline = time.monotonic() + 120
    while not done_files(out) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, "the study ended before it could be interrupted: " + proc.stderr.read()
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "soarobot study: interrupted" in err and "Traceback" not in err
    finished = done_files(out)
    total = 2 * SCENARIOS
    assert 1 <= len(finished) < total, finished
    assert not list(out.rglob("*.tmp")) and not (out / "summary.json").exists()
    for run in finished:  # a finished run is whole
        folder = out / run
        assert json.loads((folder / "run.json").read_text())["status"] == "complete"
        assert (folder / "results.npz").is_file() and (folder / "metrics.json").is_file()

    capsys.readouterr()
    assert main(["--quiet", *argv, "--resume"]) == 0
    after = done_files(out)
    assert len(after) == total
    assert all(after[run] == stamp for run, stamp in finished.items())  # not redone
    summary = json.loads((out / "summary.json").read_text())
    assert [s["name"] for s in summary["scenarios"]] == [f"s{k}" for k in range(SCENARIOS)]
    assert summary["diverged"] == []


def test_an_interrupt_swallowed_by_a_destructor_still_stops_the_study(tmp_path, monkeypatch):
    """Ctrl-C that lands inside a destructor (numba compiling) is swallowed by Python; the command line has
    recorded it, and the study stops at the next finished run: exit 130, finished runs kept."""
    import soarobot.study.runner as runner
    from soarobot.foundation import runs

    toml = tmp_path / "study.toml"
    toml.write_text(CONFIG)
    out = tmp_path / "out"
    real = runner.run_job
    calls = []

    def job_swallowing_an_interrupt(spec, folder):
        calls.append(folder)
        if len(calls) == 2:
            try:
                runs.on_interrupt(signal.SIGINT, None)  # what the handler does on Ctrl-C ...
            except KeyboardInterrupt:
                pass  # ... and what a destructor does with it
        return real(spec, folder)

    monkeypatch.setattr(runner, "run_job", job_swallowing_an_interrupt)
    argv = ["--quiet", "study", "--config", str(toml), "--out", str(out), "--jobs", "1", "--no-figures"]
    assert main(argv) == 130
    assert len(calls) == 2 and len(done_files(out)) == 2
    assert main(argv[:-1] + ["--no-figures", "--resume"]) == 0  # the recorded interrupt was forgotten
    assert len(done_files(out)) == 2 * SCENARIOS
