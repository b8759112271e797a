"""`soarobot sweep` held to the standard of study and simulate (issue 27): its LocalCluster listens on
loopback only (the dashboard too) and prints the address it bound; one Ctrl-C is one line, exit 130, with no
worker tracebacks and no dask-scratch-space left behind; the output folder is locked; --resume notices a
changed robot file and refuses a foreign, truncated or symlinked batch in one line naming it; --force keeps
a figures/ folder soarobot did not write; a huge sweep is refused before its runs are built; --scheduler is
checked, and a port that is not Dask or never answers is refused in one line; a sweep file that is not UTF-8
or nests too deeply is one line; a duration that is no whole number of control periods is refused up front."""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from soarobot.cli import main
from soarobot.model.robots import irb6620_parameter_path
from soarobot.sweep import scheduler as dask_link

TINY = """
[sweep]
robot = "{robot}"
controllers = ["ctc"]
batch_size = 1
[fixed]
duration = 0.05
[random]
draws = 2
seed = {seed}
mass_factor = {{ uniform = [0.8, 1.2] }}
"""


def sweep_file(tmp_path, seed=1, robot="irb6620", name="s.toml"):
    path = tmp_path / name
    path.write_text(TINY.format(robot=robot, seed=seed))
    return str(path)


def sweep(*argv) -> int:
    return main(["-q", "sweep", *map(str, argv), "--workers", "0", "--no-figures"])


def one_line(capsys, *said) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and all(s in err for s in said), err
    return err


def snapshot(folder):
    return sorted((p.relative_to(folder).as_posix(), p.stat().st_mtime_ns) for p in folder.rglob("*"))


# ---------------------------------------------------------------------------------------------------------
# the LocalCluster: loopback, the printed address, Ctrl-C, scratch space
# ---------------------------------------------------------------------------------------------------------
def test_local_cluster_is_on_loopback_and_one_ctrl_c_is_one_line(tmp_path):
    import psutil

    toml = tmp_path / "s.toml"
    toml.write_text(
        TINY.format(robot="irb6620", seed=1)
        .replace("draws = 2", "draws = 400")
        .replace("duration = 0.05", "duration = 0.5")
    )
    out, scratch = tmp_path / "out", tmp_path / "tmp"
    scratch.mkdir()
    env = {**os.environ, "TMPDIR": str(scratch)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "soarobot.cli", "sweep", str(toml), "--out", str(out), "--workers", "1", "--no-figures"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        env=env,
    )
    deadline = time.monotonic() + 180
    while not list((out / "batches").glob("batch-*.parquet")) if (out / "batches").is_dir() else True:
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.02)
    family = [psutil.Process(proc.pid), *psutil.Process(proc.pid).children(recursive=True)]
    listening = [c.laddr for p in family for c in p.net_connections("tcp") if c.status == psutil.CONN_LISTEN]
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert listening and all(a.ip == "127.0.0.1" for a in listening), listening
    port = int(re.search(r"dashboard http://127\.0\.0\.1:(\d+)/", err).group(1))
    assert port in {a.port for a in listening}  # the printed address is the one bound
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "soarobot sweep: interrupted", err
    assert len([ln for ln in err.splitlines() if "run" not in ln and "Dask" not in ln]) <= 2, err
    assert not list(scratch.rglob("dask-scratch-space")), list(scratch.rglob("*"))


# ---------------------------------------------------------------------------------------------------------
# the output folder: lock, fingerprint by content, batches, --force
# ---------------------------------------------------------------------------------------------------------
HOLD_LOCK = """
import sys
from soarobot.foundation import runs
with runs.folder_lock(sys.argv[1]):
    print("locked", flush=True)
    sys.stdin.read()
"""


def test_a_second_sweep_into_a_locked_folder_is_refused_and_a_dead_holder_is_taken_over(tmp_path, capsys):
    toml, out = sweep_file(tmp_path), tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD_LOCK, str(out)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        before = snapshot(out)
        assert sweep(toml, "--out", out) == 2
        one_line(capsys, "is being written by another soarobot sweep", f"process {holder.pid} holds")
        assert snapshot(out) == before
    finally:
        holder.communicate("", timeout=30)
    # the holder is gone: its pid is still in the lock file, but the lock died with it
    assert (out / ".soarobot.lock").read_text().strip() == str(holder.pid)
    assert sweep(toml, "--out", out) == 0 and (out / "results.parquet").is_file()


def test_resume_notices_a_changed_robot_file(tmp_path, capsys):
    robot = tmp_path / "arm.toml"
    shutil.copy(irb6620_parameter_path(), robot)
    toml, out = sweep_file(tmp_path, robot="arm.toml"), tmp_path / "out"
    assert sweep(toml, "--out", out) == 0
    assert sweep(toml, "--out", out, "--resume") == 0  # unchanged: kept
    robot.write_text(robot.read_text().replace("mass = ", "mass = 1.01 * 0 + ", 0) + "\n# edited\n")
    capsys.readouterr()
    assert sweep(toml, "--out", out, "--resume") == 2
    one_line(capsys, "holds another sweep", "robot")


@pytest.fixture(scope="module")
def two_sweeps(tmp_path_factory):
    """Two finished sweeps of the same shape that differ in their seed."""
    tmp = tmp_path_factory.mktemp("two")
    outs = []
    for seed in (1, 2):
        toml, out = sweep_file(tmp, seed=seed, name=f"s{seed}.toml"), tmp / f"out{seed}"
        assert sweep(toml, "--out", out) == 0
        outs.append((toml, out))
    return outs


def foreign(a, b, batch):
    shutil.copy(b / "batches" / batch.name, batch)


def truncated(a, b, batch):
    batch.write_bytes(batch.read_bytes()[:200])


def symlinked(a, b, batch):
    batch.unlink()
    batch.symlink_to(b / "batches" / batch.name)


@pytest.mark.parametrize(
    "tamper, said",
    [(foreign, "was not written by this sweep"), (truncated, "is damaged"), (symlinked, "is a symbolic link")],
    ids=["foreign", "truncated", "symlink"],
)
def test_resume_refuses_a_batch_it_did_not_write_in_one_line_naming_it(two_sweeps, tmp_path, capsys, tamper, said):
    (toml, a), (_, b) = two_sweeps
    out = tmp_path / "out"
    shutil.copytree(a, out, symlinks=True)
    batch = out / "batches" / "batch-000001.parquet"
    tamper(out, b, batch)
    (out / "results.parquet").unlink()
    assert sweep(toml, "--out", out, "--resume") == 2
    one_line(capsys, said, "batch-000001.parquet")
    assert not (out / "results.parquet").exists()


def test_force_keeps_a_figures_folder_soarobot_did_not_write(two_sweeps, tmp_path):
    (toml, a), _ = two_sweeps
    out = tmp_path / "out"
    shutil.copytree(a, out)
    (out / "figures").mkdir()
    (out / "figures" / "mine.png").write_bytes(b"not soarobot's")
    (out / "figures" / "ratio_ecdf.png").write_bytes(b"an old one")
    (out / "notes.txt").write_text("mine")
    assert sweep(toml, "--out", out, "--force") == 0
    assert (out / "figures" / "mine.png").read_bytes() == b"not soarobot's" and (out / "notes.txt").is_file()
    assert not (out / "figures" / "ratio_ecdf.png").exists()  # the old sweep's figure went with --force


# ---------------------------------------------------------------------------------------------------------
# refused up front, in one line
# ---------------------------------------------------------------------------------------------------------
HUGE = """
[sweep]
controllers = ["ctc", "act"]
[grid]
Kp = [{values}]
Kv = [{values}]
[random]
draws = 1000
mass_factor = {{ uniform = [0.8, 1.2] }}
"""


def test_a_sweep_of_a_billion_runs_is_refused_before_its_runs_are_built(tmp_path, capsys):
    toml = tmp_path / "huge.toml"
    toml.write_text(HUGE.format(values=", ".join(str(100 + k) for k in range(710))))  # 710² × 1000 × 2 ≈ 1e9
    out = tmp_path / "out"
    assert main(["sweep", str(toml), "--out", str(out), "--workers", "0"]) == 2
    one_line(capsys, "1008200000 runs, more than the 1000000 a sweep may have")
    assert not out.exists()


def silent_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(4)
    held = []
    threading.Thread(target=lambda: held.extend(s.accept() for _ in range(4)), daemon=True).start()
    return s.getsockname()[1], s


def chatty_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(4)

    def serve():
        for _ in range(4):
            c, _ = s.accept()
            c.sendall(b"HTTP/1.1 200 OK\r\n\r\nhello" * 10)

    threading.Thread(target=serve, daemon=True).start()
    return s.getsockname()[1], s


@pytest.mark.parametrize(
    "address, said",
    [
        ("foo://", "only tcp:// addresses"),
        ("tcp://h:notaport", "the port must be a number"),
        ("tcp://[::1", "an IPv6 address is written [host]:port"),
        ("tcp://", "expected tcp://host:port"),
        ("tcp://h:99999", "the port must be a number"),
        ("", "give an address"),
    ],
)
def test_a_malformed_scheduler_address_is_one_line(tmp_path, capsys, address, said):
    out = tmp_path / "out"
    assert main(["sweep", sweep_file(tmp_path), "--out", str(out), "--scheduler", address]) == 2
    one_line(capsys, said)
    assert not out.exists()


@pytest.mark.parametrize(
    "server, said",
    [(silent_port, "nothing answered within 1 s"), (chatty_port, "is not a Dask scheduler")],
    ids=["silent", "not-dask"],
)
def test_a_scheduler_port_that_is_not_dask_is_refused_in_one_line(tmp_path, capsys, monkeypatch, server, said):
    monkeypatch.setattr(dask_link, "PROBE_SECONDS", 1.0)
    port, sock = server()
    out = tmp_path / "out"
    try:
        code = main(["sweep", sweep_file(tmp_path), "--out", str(out), "--scheduler", f"tcp://127.0.0.1:{port}"])
    finally:
        sock.close()
    assert code == 2
    one_line(capsys, said)
    assert not out.exists()


TEXT = TINY.format(robot="irb6620", seed=1)


@pytest.mark.parametrize(
    "data, said",
    [
        (TEXT.encode("utf-16"), "is UTF-16"),
        (("# café\n" + TEXT).encode("latin-1"), "is not UTF-8 text"),
        (bytes(range(256)) * 4, "binary"),
        (b"x = " + b"[" * 5000 + b"]" * 5000 + b"\n", "nest too deeply"),
        (TEXT.replace("duration = 0.05", "duration = 0.0505").encode(), "whole number of control periods"),
        (TEXT.replace('robot = "irb6620"', "robot = 5").encode(), "robot = 5 is out of range: it must be a string"),
    ],
    ids=["utf-16", "latin-1", "binary", "nested", "duration", "robot-type"],
)
def test_a_bad_sweep_file_is_one_line_and_writes_nothing(tmp_path, capsys, data, said):
    toml, out = tmp_path / "bad.toml", tmp_path / "out"
    toml.write_bytes(data)
    assert main(["sweep", str(toml), "--out", str(out), "--workers", "0"]) == 2
    one_line(capsys, said)
    assert not out.exists()


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    from soarobot.sweep import load_sweep

    plain, marked = tmp_path / "plain.toml", tmp_path / "marked.toml"
    plain.write_bytes(TEXT.encode())
    marked.write_bytes(b"\xef\xbb\xbf" + TEXT.encode())
    a, b = load_sweep(plain).describe(), load_sweep(marked).describe()
    assert a.pop("title") == "plain" and b.pop("title") == "marked" and a == b


def test_workers_have_an_upper_limit(tmp_path, capsys):
    most = 4 * (os.cpu_count() or 1)
    assert main(["sweep", sweep_file(tmp_path), "--out", str(tmp_path / "o"), "--workers", str(most + 1)]) == 2
    one_line(capsys, f"--workers must be from 0 to {most}")
