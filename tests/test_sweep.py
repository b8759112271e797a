"""`soarobot sweep` (issue 18): a small sweep on a LocalCluster started by the test (reached by its scheduler
address), its table and summary; the same table, to the bit, in this process without Dask, on that cluster,
after one of its workers is killed mid-sweep, and on the LocalCluster of one worker that `soarobot sweep` starts
itself, interrupted and resumed; bad sweep files refused before any run; diverged and failed runs as rows."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pyarrow.parquet as pq
import pytest

from soarobot.cli import main
from soarobot.sweep import load_sweep, run_sweep
from soarobot.sweep.spec import EXAMPLE

# 2 grid values × 4 random draws × 3 controllers = 24 runs of 1 s; at 3 Hz joint 6 (amplitude 1 rad) would
# need 19 rad/s, beyond its speed limit, so those 12 runs are refused rows
SMALL = """
[sweep]
title = "small"
controllers = ["ctc", "act", "slotine-li"]
batch_size = {batch}
[fixed]
duration = 1.0
noise_q = 1e-5
[grid]
"joint-sine.frequency" = [0.25, 3.0]
[random]
draws = 4
seed = 7
"mass_factor_link*" = {{ uniform = [0.7, 1.3] }}
"""


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    return write(tmp_path_factory.mktemp("sweep"), "small.toml", SMALL.format(batch=4))


@pytest.fixture(scope="module")
def serial(small, tmp_path_factory):
    """The reference: every batch run in this process, without Dask."""
    out = tmp_path_factory.mktemp("serial") / "out"
    run_sweep(load_sweep(small), out, workers=0, quiet=True, figures=False)
    return pq.read_table(out / "results.parquet")


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as c:
        yield c


def test_local_cluster_table_and_summary(small, serial, cluster, tmp_path, capsys):
    # the test's LocalCluster by its address (the interrupt test below has soarobot start its own)
    out = tmp_path / "out"
    assert main(["sweep", small, "--out", str(out), "--scheduler", cluster.scheduler_address, "--no-figures"]) == 0
    err = capsys.readouterr().err
    assert "dashboard http" in err and "2 workers ready" in err and "24/24 runs" in err and "runs/s" in err
    assert "ETA" in err
    table = pq.read_table(out / "results.parquet")
    assert table.equals(serial)  # 2 worker processes give the serial table, to the bit
    t = table.to_pydict()
    assert t["run"] == list(range(24)) and t["controller"] == ["ctc", "act", "slotine-li"] * 8
    assert t["draw"] == [d for d in range(8) for _ in range(3)]
    # draw d = grid point d // 4, random sample d % 4: the same masses at both frequencies, noise seed = sample
    freq, seed = np.array(t["joint-sine.frequency"]), np.array(t["seed"])
    assert (freq == np.repeat([0.25, 3.0], 12)).all() and (seed == np.tile(np.repeat(np.arange(4), 3), 2)).all()
    masses = np.array([t[f"mass_factor_link{k}"] for k in range(1, 7)]).T
    assert ((masses >= 0.7) & (masses <= 1.3)).all() and np.array_equal(masses[:12], masses[12:])
    assert len(np.unique(masses[::3].round(12))) == 24  # every link of every sample drawn apart
    status = np.array(t["status"])
    assert (status[freq == 0.25] == "ok").all() and (status[freq == 3.0] == "refused").all()
    assert all("speed" in m or "velocity" in m for m, s in zip(t["message"], status) if s == "refused")
    rms, ratio = np.array(t["rms_second_half"], dtype=float), np.array(t["ratio_rms_second_half"], dtype=float)
    ok = status == "ok"
    assert np.isfinite(rms[ok]).all() and np.isnan(rms[~ok]).all() and np.isnan(ratio[~ok]).all()
    ctc = rms[0::3]
    assert np.array_equal(ratio[0::3][:4], np.ones(4))
    assert np.allclose(ratio[1::3][:4], rms[1::3][:4] / ctc[:4], rtol=0, atol=0)
    # the adaptive laws learn the masses: ratios below 1 on this mismatch
    assert (ratio[ok & (np.arange(24) % 3 > 0)] < 1).all()
    summary = json.loads((out / "summary.json").read_text())
    act = summary["controllers"]["act"]
    assert (act["runs"], act["ok"], act["refused"], act["diverged"]) == (8, 4, 4, 0)
    assert act["metrics"]["rms_second_half"]["ratio_median"] == pytest.approx(np.median(ratio[1::3][:4]), rel=1e-12)
    assert act["metrics"]["rms_second_half"]["ratio_p95"] == pytest.approx(np.percentile(ratio[1::3][:4], 95))
    points = summary["grid_points"]  # per frequency: all the ratios at 0.25 Hz, none at 3 Hz (refused)
    assert [g["point"] for g in points] == [{"joint-sine.frequency": 0.25}, {"joint-sine.frequency": 3.0}]
    assert points[0]["controllers"]["act"]["metrics"]["rms_second_half"] == act["metrics"]["rms_second_half"]
    assert (
        points[1]["controllers"]["act"]["refused"] == 4
        and points[1]["controllers"]["act"]["metrics"]["rms_second_half"]["ratio_n"] == 0
    )
    md = (out / "summary.md").read_text()
    assert "| adaptive (Craig) | 8 | 4 | 0 | 0.0 | 4 | 0 | 0.0 |" in md
    assert f"{act['metrics']['rms_second_half']['ratio_median']:.3g}" in md and "100.0 % of 4" in md
    assert len(list((out / "batches").glob("batch-*.parquet"))) == 6
    assert not list(out.rglob("*.tmp"))


def worker_pids(address):
    from distributed import Client

    with Client(address) as c:
        return c.run(os.getpid)


def test_a_killed_worker_changes_nothing(small, serial, cluster, tmp_path):
    out = tmp_path / "out"
    victim = sorted(worker_pids(cluster.scheduler_address).values())[0]
    killed = []

    def kill_after_first_batch():  # SIGKILL one worker process as soon as a batch has finished
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not list((out / "batches").glob("batch-*.parquet")):
            time.sleep(0.005)
        os.kill(victim, signal.SIGKILL)
        killed.append(time.time())

    killer = threading.Thread(target=kill_after_first_batch)
    killer.start()
    run_sweep(load_sweep(small), out, scheduler=cluster.scheduler_address, quiet=True, figures=False)
    killer.join()
    assert killed
    assert pq.read_table(out / "results.parquet").equals(serial)
    later = [p for p in (out / "batches").glob("*.parquet") if p.stat().st_mtime > killed[0]]
    assert later, "the sweep had finished before the worker was killed"
    assert victim not in worker_pids(cluster.scheduler_address).values()


def batch_files(out):
    return {p.name: p.stat().st_mtime_ns for p in (out / "batches").glob("batch-*.parquet")}


# `soarobot sweep` with a Ctrl-C delivered the moment the first batch file is on disk: the sweep's own
# _write_batch, once it returns, sends SIGINT to the whole process group as a terminal's Ctrl-C does. The
# interrupt therefore lands at one known point of the sweep, whatever the machine's load; a test that polled for
# the file and then signalled landed wherever the sweep had got to by then (issue 33).
INTERRUPT_AFTER_FIRST_BATCH = """
import os, signal, sys
from soarobot.cli import main
from soarobot.sweep import execute

write = execute._write_batch

def write_then_interrupt(*args, **kwargs):
    write(*args, **kwargs)
    if not write_then_interrupt.sent:
        write_then_interrupt.sent = True
        os.killpg(0, signal.SIGINT)

write_then_interrupt.sent = False
execute._write_batch = write_then_interrupt
sys.argv = ["soarobot", *sys.argv[1:]]
sys.exit(main())
"""


def test_interrupted_sweep_exits_130_and_resume_runs_only_the_rest(serial, tmp_path, capsys):
    import psutil

    # one run per batch (the table does not depend on the batch size) so that the interrupt lands mid-sweep
    toml = write(tmp_path, "small.toml", SMALL.format(batch=1))
    out = tmp_path / "out"
    argv = ["sweep", toml, "--out", str(out), "--workers", "1", "--no-figures"]
    # its own session, so that the signal reaches the workers as a terminal's Ctrl-C does
    proc = psutil.Popen(
        [sys.executable, "-c", INTERRUPT_AFTER_FIRST_BATCH, *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    family = set()

    def watch():  # every process of the sweep's family while it runs (the LocalCluster's included)
        while proc.poll() is None:
            try:
                family.update(proc.children(recursive=True))
            except psutil.NoSuchProcess:
                return
            time.sleep(0.05)

    watcher = threading.Thread(target=watch)
    watcher.start()
    _, err = proc.communicate(timeout=300)
    watcher.join()
    assert proc.returncode == 130, err
    assert "interrupted" in err.splitlines()[-1], err
    assert family, "the sweep started no LocalCluster"
    _, alive = psutil.wait_procs(list(family), timeout=20)
    assert not alive, "the LocalCluster's processes outlived the interrupted sweep"
    kept = batch_files(out)
    assert len(kept) == 1 and not (out / "results.parquet").exists() and not list(out.rglob("*.tmp")), kept
    for name in kept:  # every batch file that exists is whole
        assert pq.read_table(out / "batches" / name).num_rows == 1
    assert main(["sweep", toml, "--out", str(out), "--resume", "--workers", "0", "--no-figures"]) == 0
    assert "(1 runs already done)" in capsys.readouterr().err
    after = batch_files(out)
    assert len(after) == 24 and all(after[k] == v for k, v in kept.items())  # the finished ones were not redone
    assert pq.read_table(out / "results.parquet").equals(serial)
    # a resume against another sweep file is refused
    other = write(tmp_path, "other.toml", SMALL.format(batch=1).replace("seed = 7", "seed = 8"))
    assert main(["sweep", other, "--out", str(out), "--resume", "--workers", "0"]) == 2
    assert "holds another sweep" in capsys.readouterr().err


BAD = [
    ("[fixed]\nmass_facter = 1.2\n", "unknown setting 'mass_facter'"),
    ('[grid]\n"act.gamma" = []\n', "[grid] act.gamma = [] is an empty grid"),
    ("[grid]\nKp = [100, -5]\n", "[grid] Kp = -5 is out of range"),
    ("[random]\ndraws = 5\nmass_factor_link7 = { uniform = [0.7, 1.3] }\n", "unknown setting 'mass_factor_link7'"),
    ("[random]\ndraws = 5\nmass_factor_link2 = { uniform = [0.0, 1.3] }\n", "mass_factor_link2 = 0.0 is out of range"),
    ('[random]\ndraws = 5\n"act.gamma" = { log_uniform = [500, 100] }\n', "empty range"),
    ('[fixed]\ntrajectory = "circle"\n', "trajectory = 'circle' is out of range"),
    ('[sweep]\ncontrollers = ["act"]\n', "must include 'ctc'"),
    ("[fixed]\nKp = 100.0\n[grid]\nKp = [1.0, 2.0]\n", "'Kp' is in both [fixed] and [grid]"),
    ('[fixed]\n"ellipse.plane" = "ab"\ntrajectory = "ellipse"\n', "ellipse plane 'ab'"),
    # the payload and the study's other uncertainty settings (their runs: tests/test_sweep_payload.py)
    ("[fixed]\npayload_mass = -1.0\n", "[fixed] payload_mass = -1.0 is out of range"),
    ('[fixed]\npayload = "anvil"\n', "[fixed] payload = 'anvil' is out of range"),
    ("[random]\ndraws = 2\npayload_mass = { uniform = [-5.0, 150.0] }\n", "payload_mass = -5.0 is out of range"),
    ("[fixed]\npayload_com = [0.0, 0.3]\n", "payload_com = [0.0, 0.3] is out of range"),
    ('[fixed]\npayload = "none"\npayload_mass = 50.0\n', "payload = 'none' with payload_mass = 50.0"),
    ("[fixed]\npayload_mass = 50.0\npayload_inertia = [1.0, 1.0, 5.0]\n", "payload_inertia = [1.0, 1.0, 5.0]"),
    ("[fixed]\nduration = 1.0\npayload_mass = 50.0\npickup_time = 2.0\n", "pickup_time = 2.0 s"),
    ("[fixed]\ninertia_spread = 1.5\n", "inertia_spread = 1.5 is out of range"),
    ('[fixed]\nfriction = "lots"\n', "friction = 'lots' is out of range"),
    ("[fixed]\nfriction_scale = [1.0, 2.0]\n", "friction_scale = [1.0, 2.0] is out of range"),
    ('[fixed]\ngains = "rated"\n', "gains = 'rated' is out of range"),
    ('[fixed]\n"slotine-li-full.params" = "links"\n', "unknown setting 'slotine-li-full.params'"),
    ('[sweep]\ncontrollers = ["ctc", "craig-ful"]\n', "controllers = ['ctc', 'craig-ful'] is out of range"),
    ('[sweep]\nplant = "soa"\n[fixed]\npayload_mass = 50.0\n', "plant = 'soa'"),
    ("[fixed]\ninertia_seed = 3\n", "inertia_seed is set but inertia_spread is not"),
    ('[fixed]\nfriction = "none"\nfriction_scale = 2.0\n', "friction_scale is set but no draw's friction makes it"),
    ("[fixed]\ninertia_seed = 3\ninertia_spread = 0.0\n", "inertia_spread = 0.0 in every draw"),
]


@pytest.mark.parametrize("text,message", BAD)
def test_bad_sweep_file_is_refused_in_one_line_before_any_run(tmp_path, capsys, text, message):
    path = write(tmp_path, "bad.toml", text)
    out = tmp_path / "out"
    assert main(["sweep", path, "--out", str(out), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and message in err and "bad.toml" in err, err
    assert not out.exists()


def test_diverged_and_failed_runs_are_rows(tmp_path, monkeypatch):
    import soarobot.simulation.scenario as simulation
    from soarobot.plant import PlantDiverged

    real = simulation.run_scenario

    def flaky(**kw):  # act diverges on sample 1, slotine-li fails numerically on sample 2, ctc saturates on 3
        if kw["controller"] == "ctc" and kw["seed"] == 3:
            kw = {**kw, "controller_params": {"Kp": 1e7}, "allow_unstable": True}
        if kw["controller"] == "act" and kw["seed"] == 1:
            raise PlantDiverged("mujoco plant diverged at t = 0.0420 s", 0.042)
        if kw["controller"] == "slotine-li" and kw["seed"] == 2:
            raise FloatingPointError("overflow")
        return real(**kw)

    monkeypatch.setattr(simulation, "run_scenario", flaky)
    # one frequency, one gain value (for the gain figure), one factor for all links (one mismatch panel)
    toml = write(
        tmp_path,
        "s.toml",
        SMALL.format(batch=4)
        .replace("[0.25, 3.0]", "[0.25]\ngamma = [500.0]")
        .replace('"mass_factor_link*"', "mass_factor"),
    )
    out = tmp_path / "out"
    summary = run_sweep(load_sweep(toml), out, workers=0, quiet=True)
    for name in ("ratio_ecdf.png", "error_vs_mismatch.png", "gain_heatmap.png"):
        assert (out / "figures" / name).read_bytes()[:4] == b"\x89PNG"
    t = pq.read_table(out / "results.parquet").to_pydict()
    assert t["status"] == ["ok"] * 4 + ["diverged"] + ["ok"] * 3 + ["error"] + ["ok"] * 3
    assert (
        t["message"][4] == "mujoco plant diverged at t = 0.0420 s" and t["message"][8] == "FloatingPointError: overflow"
    )
    assert t["rms_second_half"][4] is None and t["ratio_rms_second_half"][4] is None
    assert summary["controllers"]["act"]["diverged_fraction"] == 0.25
    assert summary["controllers"]["act"]["metrics"]["rms_second_half"]["ratio_n"] == 3
    assert summary["statuses"] == {"diverged": 1, "error": 1, "ok": 10}
    assert t["saturated_fraction"][9] > 0.9 and max(x for x in t["saturated_fraction"][:9] if x is not None) == 0
    assert summary["controllers"]["ctc"]["saturated_fraction"] == 0.25
    assert "| computed torque | 4 | 4 | 0 | 0.0 | 0 | 0 | 25.0 |" in (out / "summary.md").read_text()


def test_shipped_example_loads_and_samples_the_masses_within_30_percent():
    s = load_sweep(EXAMPLE)
    assert s.controllers == ("ctc", "act", "slotine-li") and s.n_draws == 200 and s.n_runs == 600
    draws = [s.draw(d) for d in range(s.n_draws)]
    f = np.array([[d[f"mass_factor_link{k}"] for k in range(1, 7)] for d in draws])
    assert ((f >= 0.7) & (f <= 1.3)).all() and f.std() > 0.15  # uniform on ±30 %: σ = 0.6/√12 ≈ 0.17
    assert [d["trajectory"] for d in draws] == ["joint-sine"] * 100 + ["ellipse"] * 100
    q = load_sweep(EXAMPLE, quick=True)
    assert q.n_draws == 20 and q.fixed["duration"] == 2.0
    assert q.draw(3)["mass_factor_link2"] == s.draw(3)["mass_factor_link2"]  # --quick's draws are a prefix


def test_dotted_settings_may_be_written_as_toml_tables(tmp_path):
    flat = load_sweep(
        write(
            tmp_path,
            "flat.toml",
            '[grid]\n"act.gamma" = [100.0, 200.0]\n[random]\ndraws = 2\n'
            '"joint-sine.frequency" = { uniform = [0.1, 0.2] }\n',
        )
    )
    nested = load_sweep(
        write(
            tmp_path,
            "nested.toml",
            "[grid.act]\ngamma = [100.0, 200.0]\n[random]\ndraws = 2\n"
            "[random.joint-sine]\nfrequency = { uniform = [0.1, 0.2] }\n",
        )
    )
    assert flat.swept == nested.swept == ["act.gamma", "joint-sine.frequency"]
    assert [flat.draw(d) for d in range(4)] == [nested.draw(d) for d in range(4)]
