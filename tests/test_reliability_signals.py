"""Signals (issue 14): a `soarobot study` process given any number of SIGINTs (Ctrl-C, to the whole process
group as a terminal sends it), or one SIGTERM to the main process alone, exits 130 within a bounded time,
with every worker stopped, no traceback and no temporary file left; in the run phase and in the figure phase.

Each case waits for the study to reach the phase (a finished run, a figure written), signals it and then
waits at most BOUND seconds: a hang fails the test instead of stalling CI."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from soarobot.study.runner import STOP_SECONDS

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="reads process groups from /proc")


def config(scenarios: int, duration: float) -> str:
    return '[run]\ncontrollers = ["ctc", "pdg"]\n' + "".join(
        f'[[scenario]]\nname = "s{k}"\ntrajectory = "joint-sine"\nmass_factor = {1 + 0.25 * k}\nduration = {duration}\n'
        for k in range(scenarios)
    )


# after the last signal: the workers' STOP_SECONDS plus the interpreter's exit on a loaded 2-core machine
BOUND = STOP_SECONDS + 25


def live_members(pgid: int) -> list[int]:
    """Processes of group ``pgid`` that are alive (zombies, which only wait to be reaped, are not)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        fields = text[text.rindex(")") + 2 :].split()  # after "pid (comm) ": state, ppid, pgrp, ...
        if int(fields[2]) == pgid and fields[0] != "Z":
            out.append(int(stat.parent.name))
    return out


def start(tmp_path: Path, figures: bool):
    toml = tmp_path / "study.toml"
    # runs long enough to be in the pool when the first one is done; short ones before the figures
    toml.write_text(config(8, 1.0) if figures else config(6, 4.0))
    out = tmp_path / "out"
    argv = ["study", "--config", str(toml), "--out", str(out), "--jobs", "2"] + ([] if figures else ["--no-figures"])
    proc = subprocess.Popen(
        [sys.executable, "-m", "soarobot.cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    return proc, out


def wait_for(proc, out: Path, pattern: str, count: int = 1) -> None:
    deadline = time.monotonic() + 120
    while len(list(out.glob(pattern))) < count and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, "the study ended before it could be interrupted: " + proc.stderr.read()


def send(proc, sig, count: int, gap: float, group: bool) -> None:
    for k in range(count):
        try:
            (os.killpg if group else os.kill)(proc.pid, sig)
        except ProcessLookupError:  # it has already ended: the later signals have nothing to hit
            return
        if k + 1 < count:
            time.sleep(gap)


def check_stopped(proc, out: Path) -> None:
    try:
        _, err = proc.communicate(timeout=BOUND)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"the study did not end within {BOUND} s of the last signal")
    assert proc.returncode == 130, err
    assert err.rstrip().endswith("soarobot study: interrupted") and "Traceback" not in err, err
    deadline = time.monotonic() + 10
    while live_members(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert live_members(proc.pid) == [], "workers outlived the study"
    assert not list(out.rglob("*.tmp")) and not (out / "summary.json").exists()


@pytest.mark.parametrize(
    "sig, count, gap, group",
    [
        ("SIGINT", 2, 1.0, True),  # the reported hang: two Ctrl-C one second apart while runs are in the pool
        ("SIGINT", 6, 0.05, True),  # a burst, landing while the workers are being stopped
        ("SIGTERM", 1, 0.0, False),  # to the main process only: it must stop its workers itself
    ],
    ids=["two-sigint-1s", "sigint-burst", "sigterm-main-only"],
)
def test_signals_in_the_run_phase_end_in_130_with_workers_stopped(tmp_path, sig, count, gap, group):
    proc, out = start(tmp_path, figures=False)
    wait_for(proc, out, "*/*/done.json")
    send(proc, getattr(signal, sig), count, gap, group)
    check_stopped(proc, out)


def test_two_sigints_in_the_figure_phase_end_in_130_without_worker_tracebacks(tmp_path):
    proc, out = start(tmp_path, figures=True)
    # a scenario's figures are drawn, one task for all of them, as soon as its runs are in, beside the runs
    # still waiting: its first figure on disk means a worker is drawing the others, with seven scenarios to go
    wait_for(proc, out, "*/*.png")
    send(proc, signal.SIGINT, 2, 0.3, True)
    check_stopped(proc, out)


WORKER_STOPPED_TWICE = """
import os, signal, sys
from soarobot.foundation.runs import atomic_open
from soarobot.study import runner

real_unlink = os.unlink
def unlink(path):  # a second SIGTERM just as the clean-up deletes the temporary file
    os.kill(os.getpid(), signal.SIGTERM)
    return real_unlink(path)
os.unlink = unlink

def job(path):
    with atomic_open(path, "w") as f:
        f.write("half")
        os.kill(os.getpid(), signal.SIGTERM)  # the first: the job unwinds
        raise AssertionError("SIGTERM did not stop the job")

runner._worker_init()
runner._in_worker(job, sys.argv[1])
"""


def test_a_worker_stopped_twice_still_deletes_its_temporary_file(tmp_path):
    # the pool's management thread SIGTERMs every worker once one has ended (Python's terminate_broken), so a
    # worker can get a second SIGTERM while it unwinds from the first
    proc = subprocess.run(
        [sys.executable, "-c", WORKER_STOPPED_TWICE, str(tmp_path / "x.txt")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 128 + signal.SIGTERM, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [], proc.stderr
