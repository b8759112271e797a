"""`soarobot compile` and the compile in the background after a first run (soarobot.cli.compile): which loops it
compiles, that what it compiled is what a later run loads from numba's cache, and when the background compile
starts and when it does not."""

import fcntl
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import soarobot as so

from soarobot.cli import compile as cc
from soarobot.cli import main
from soarobot.control.registry import MODULES


# A fresh process runs PD + gravity on the SOA plant for 0.05 s and prints where soarobot came from, whether numba
# compiled the loop (a numba:compile event for it) and how many signatures the loop holds.
RUN_PDG = textwrap.dedent(
    """
    from numba.core import event
    import soarobot
    from soarobot.simulation import loop
    from soarobot.simulation.scenario import run_scenario
    compiled = []
    class Seen(event.Listener):
        def on_start(self, ev):
            compiled.append(getattr(ev.data["dispatcher"], "py_func", None))
        def on_end(self, ev):
            pass
    event.register("numba:compile", Seen())
    run_scenario("pdg", "joint-sine", 1.0, 0.05, plant="soa")
    print(soarobot.__file__, loop._run.py_func in compiled, len(loop._run.overloads))
    """
)


def test_the_jobs_cover_every_law_state_once_and_the_study():
    todo = cc.jobs(("mujoco", "soa"), ("ideal", "industrial"))
    # the full-vector laws share one state and so one loop: one job for both
    states = {m.State for m in MODULES}
    assert len(states) == len(MODULES) - 1
    for plant, presets in (("mujoco", ("ideal", "industrial")), ("soa", ("ideal",))):
        for preset in presets:
            names = [j[0] for j in todo if j[1:3] == (plant, preset)]
            assert names.count("study") == 1
            laws = {m.State for m in MODULES if m.CONTROLLER.name in names}
            assert laws == states and len(names) == len(states) + 1, (plant, preset, names)
    assert not [j for j in todo if j[1] == "soa" and j[2] == "industrial"]  # the realistic parts are MuJoCo's
    assert [j[3] for j in todo] == sorted((j[3] for j in todo), reverse=True)  # the longest first
    assert [j[0] for j in cc.jobs(only=["act-full", "pdg"])] == ["act-full", "pdg"]
    with pytest.raises(cc.SoarobotError, match="no loop named 'craig'"):
        cc.jobs(only=["craig"])


def test_a_compiled_job_is_what_a_later_run_loads(tmp_path):
    """With an empty cache, `soarobot compile --only pdg --plant soa` compiles pdg's loop; a new process then runs
    pdg on the SOA plant without compiling its loop (no numba compile event for it), and says nothing of it."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), SOAROBOT_BACKGROUND_COMPILE="0")
    first = subprocess.run(
        [sys.executable, "-m", "soarobot", "compile", "--only", "pdg", "--plant", "soa", "--jobs", "1"],
        env=env,
        capture_output=True,
        text=True,
    )
    assert first.returncode == 0, first.stderr
    assert "[1/1] pdg's loop on the soa plant" in first.stderr and "compiled in" in first.stderr
    later = subprocess.run([sys.executable, "-c", RUN_PDG], env=env, capture_output=True, text=True)
    assert later.returncode == 0, later.stderr
    assert later.stdout.split()[1:] == ["False", "1"]  # loaded from the cache, not compiled


def test_compile_options_are_checked(capsys):
    assert main(["compile", "--jobs", "0"]) == 2
    assert "--jobs must be ≥ 1, got 0" in capsys.readouterr().err
    assert main(["compile", "--plant", "soa", "--preset", "industrial"]) == 2
    assert "nothing to compile" in capsys.readouterr().err
    assert main(["compile", "--only", "ctc2"]) == 2
    assert "no loop named 'ctc2'" in capsys.readouterr().err


@pytest.fixture
def popen(monkeypatch, tmp_path):
    """subprocess.Popen replaced by a recorder, the lock and log in tmp_path."""
    calls = []

    class Child:
        pid = 4242

    def record(argv, **kw):
        calls.append((argv, kw))
        return Child()

    monkeypatch.setattr(subprocess, "Popen", record)
    monkeypatch.setattr(cc, "_lock_path", lambda: str(tmp_path / "compile.lock"))
    return calls


def test_background_compile_starts_only_when_asked_or_watched(popen, monkeypatch, capsys, tmp_path):
    monkeypatch.delenv(cc.BACKGROUND, raising=False)
    cc.start_background("simulate")  # stderr is pytest's capture, not a terminal: a script's run
    assert popen == [] and capsys.readouterr().err == ""
    monkeypatch.setenv(cc.BACKGROUND, "0")
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    cc.start_background("simulate")
    assert popen == []
    monkeypatch.setenv(cc.BACKGROUND, "1")
    with open(tmp_path / "compile.lock", "w") as held:  # one is running already
        fcntl.flock(held, fcntl.LOCK_EX)
        cc.start_background("simulate")
    assert popen == []
    cc.start_background("study")
    ((argv, kw),) = popen
    assert argv[1:] == ["-m", "soarobot", "compile", "--quiet", "--background"] and kw["start_new_session"]
    err = capsys.readouterr().err
    assert err.startswith("soarobot study: compiling the other controllers' loops in the background") and "4242" in err


def test_the_background_compile_leaves_when_another_runs(monkeypatch, tmp_path):
    monkeypatch.setattr(cc, "_lock_path", lambda: str(tmp_path / "compile.lock"))
    monkeypatch.setattr(cc, "compile_all", lambda *a: pytest.fail("compiled while another held the lock"))
    with open(tmp_path / "compile.lock", "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        assert main(["compile", "--background"]) == 0


def test_a_command_that_compiled_starts_the_background_compile(monkeypatch, tmp_path):
    """After a simulate that met uncached kernels (warmup.compiled_cold), main starts the background compile;
    after one that did not, it does not."""
    from soarobot.foundation import warmup

    started = []
    monkeypatch.setattr(cc, "start_background", started.append)
    argv = ["-q", "simulate", "--duration", "0.01", "--no-figures", "--force", "--out", str(tmp_path / "r")]
    monkeypatch.setattr(warmup, "_cold", False)
    monkeypatch.setattr(warmup, "compiled_cold", lambda now=False: False)
    assert main(argv) == 0 and started == []
    monkeypatch.setattr(warmup, "compiled_cold", lambda now=False: True)
    assert main(argv) == 0 and started == ["simulate"]
    assert main(["-q", "export", "--robot", "irb6620", "--urdf", str(tmp_path / "x.urdf")]) == 0
    assert started == ["simulate"]  # export is not a command that compiles loops


def test_ctrl_c_stops_the_compile_and_its_workers_at_once(tmp_path):
    """Ctrl-C (SIGINT to the command's process group, as a terminal sends it) mid-compile: exit 130 within a few
    seconds, "interrupted", no "compiled in" line, and no worker left running."""
    import signal

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), SOAROBOT_BACKGROUND_COMPILE="0")
    child = subprocess.Popen(
        [sys.executable, "-m", "soarobot", "compile", "--jobs", "2"],
        env=env,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, which the signal goes to
    )
    time.sleep(6.0)  # imported, the workers forked and compiling
    os.killpg(child.pid, signal.SIGINT)
    t = time.perf_counter()
    _, err = child.communicate(timeout=60)
    assert child.returncode == 130 and time.perf_counter() - t < 10.0, err
    assert "soarobot compile: interrupted" in err and "compiled in" not in err, err
    with pytest.raises(ProcessLookupError):  # no process is left in its group
        os.killpg(child.pid, 0)


def test_a_reinstall_of_the_same_sources_keeps_the_compiled_loops(tmp_path):
    """An install writes every source file anew (new modification times, same content). The loops' stamps are the
    files' content hashes, as numba's own, so the loop compiled before is loaded after: a copy of the package,
    its loop compiled, every file rewritten an hour later, then the same run compiles nothing of the loop."""
    import shutil

    src = tmp_path / "src"
    shutil.copytree(Path(so.__file__).parent, src / "soarobot", ignore=shutil.ignore_patterns("__pycache__"))
    env = dict(
        os.environ,
        PYTHONPATH=str(src),
        NUMBA_CACHE_DIR=str(tmp_path / "numba"),
        SOAROBOT_BACKGROUND_COMPILE="0",
        MPLBACKEND="Agg",
    )

    def run():
        done = subprocess.run([sys.executable, "-c", RUN_PDG], env=env, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        return done.stdout.split()[:2]

    first = run()
    assert first == [str(src / "soarobot" / "__init__.py"), "True"]  # the copy, compiling its loop
    later = time.time() + 3600.0
    for f in src.rglob("*.py"):
        f.write_bytes(f.read_bytes())  # as an install writes it
        os.utime(f, (later, later))
    assert run() == [first[0], "False"]
