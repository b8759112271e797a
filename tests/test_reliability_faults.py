"""Faults during a run (issue 8 §2) and determinism (§4): a divergence stops the run and keeps what was computed
with a marker; the adaptive estimates stay inside the projection's bounds under noisy q̈ for 60 s; saturated
torques are reported; the same configuration and seed give the same bits."""

import json

import numpy as np
import pytest

import soarobot as so
from soarobot.cli import main
from soarobot.simulation.scenario import run_scenario

NOISY = dict(plant="soa", acceleration="filtered", noise=(1e-5, 1e-3, 0.0), seed=3)


def read(folder, name):
    return json.loads((folder / name).read_text())


def test_divergence_stops_the_run_saves_it_and_marks_it(tmp_path, monkeypatch, capsys):
    """At a 0.2 s control period the thesis's gains are clearly unstable (K_v·h = 4); forced, MuJoCo blows up
    before the end: exit 1, the samples before are saved, run.json and the metrics say so, and the time the
    message names is the end of the last saved period."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its own MUJOCO_LOG.TXT in the working folder
    argv = ["simulate", "--control-dt", "0.2", "--physics-dt", "0.2", "--duration", "4", "--out", "run"]
    assert main(argv) == 2  # refused before the run without --allow-unstable
    assert not (tmp_path / "run").exists()
    assert main([*argv, "--allow-unstable"]) == 1
    err = capsys.readouterr().err
    assert "warning: ctc loop is clearly unstable at control period 0.2 s" in err
    run = tmp_path / "run"
    metrics = read(run, "metrics.json")
    samples = metrics["samples"]
    assert 0 < samples < round(4 / 0.2)  # the run ended early
    assert (
        f"run failed: MuJoCo reported an unstable simulation at t = {samples * 0.2:.4f} s" in err
        and "partial run saved" in err
    )
    assert read(run, "run.json")["status"].startswith("diverged: MuJoCo reported an unstable simulation")
    assert metrics["diverged"].startswith("MuJoCo reported")
    with np.load(run / "results.npz") as z:
        assert z["time"].tolist() == pytest.approx([0.2 * k for k in range(samples)])
        assert np.isfinite(z["q"]).all() and np.isfinite(z["tau"]).all()
    assert read(run, "config.json")["loop_check"]["status"] == "clearly unstable"


def test_a_diverging_study_run_is_kept_and_marked(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its own MUJOCO_LOG.TXT in the working folder
    toml = tmp_path / "s.toml"
    toml.write_text(
        '[run]\ncontrol_dt = 0.2\nphysics_dt = 0.2\nallow_unstable = true\ncontrollers = ["ctc"]\n'
        '[[scenario]]\nname = "coarse"\ntrajectory = "joint-sine"\nduration = 4.0\n'
    )
    out = tmp_path / "study"
    assert main(["--quiet", "study", "--config", str(toml), "--out", str(out), "--jobs", "1", "--no-figures"]) == 1
    summary = read(out, "summary.json")
    assert summary["diverged"] == ["coarse/ctc"]
    done = read(out / "coarse" / "ctc", "done.json")
    assert done["metrics"]["diverged"].startswith("MuJoCo reported") and 0 < done["metrics"]["samples"] < 4 / 0.2
    with np.load(out / "coarse" / "ctc" / "results.npz") as z:
        assert len(z["time"]) == done["metrics"]["samples"]
    assert any("clearly unstable" in w for w in done["metrics"]["warnings"])
    assert read(out / "coarse" / "ctc", "run.json")["status"].startswith("diverged")


@pytest.fixture(scope="module")
def noisy_drift():
    """Craig's law for 60 s with q̈ from filtered finite differences of a noisy q̇ (σ = 1e-3 rad/s, i.e.
    ≈ 1 rad/s² before the filter) and Γ = 5e5, high enough for the noise to push estimates to the bounds;
    once with the default bounds [0.1, 10]×m₀ and once with bounds 100 times wider."""
    r = run_scenario("act", "joint-sine", 1.5, 60.0, controller_params={"gamma": 5e5}, **NOISY)
    m0 = np.array(r.initial_masses)
    with pytest.warns(so.SoarobotWarning, match="torque saturated"):
        wide = run_scenario(
            "act",
            "joint-sine",
            1.5,
            60.0,
            controller_params={"gamma": 5e5, "m_min": 1e-3 * m0, "m_max": 1e3 * m0},
            **NOISY,
        )
    return r, wide


def test_adaptive_drift_is_bounded_by_the_projection(noisy_drift):
    r, wide = noisy_drift
    c = r.config["controller"]
    lo, hi = np.array(c["m_min"]), np.array(c["m_max"])
    assert r.diverged is None and len(r.time) == 60000 and np.isfinite(r.phi_hat).all()
    assert (r.phi_hat >= lo).all() and (r.phi_hat <= hi).all()
    at_bound = (r.phi_hat == lo) | (r.phi_hat == hi)
    assert at_bound.any(axis=0)[5] and at_bound[:, 5].mean() > 0.05  # measured 25 %: the projection works
    # without the bounds the same noise drives link 6's estimate far beyond them: the projection is what held it
    assert wide.phi_hat[:, 5].max() > 2 * hi[5] or wide.phi_hat[:, 5].min() < lo[5] / 2
    assert wide.metrics["saturated_fraction"] > 0.5  # measured 98 %: the wandering model asks for absurd torques
    # and the tracking stays bounded (measured: max 0.052 rad, second-half RMS 0.015 rad)
    assert r.metrics["max"] < 0.1 and r.metrics["rms_second_half"] < 0.03
    assert r.metrics["saturated_fraction"] == 0.0


def test_torque_saturation_is_logged(tmp_path, capsys):
    """A model 5 times too heavy asks joint 3 for more than its effort limit."""
    with pytest.warns(
        so.SoarobotWarning,
        match=r"torque saturated at the effort limits in .* % of the control "
        r"periods \(joint_3 .* %\)",
    ):
        r = run_scenario("ctc", "joint-sine", 5.0, 4.0, plant="soa")
    m = r.metrics
    assert m["saturated_fraction"] > 0 and m["saturated_fraction_per_joint"][2] > 0
    assert any("joint_3" in w for w in r.config["warnings"])
    out = tmp_path / "cli"
    assert (
        main(
            [
                "--quiet",
                "simulate",
                "--mass-factor",
                "5",
                "--plant",
                "soa",
                "--duration",
                "4",
                "--out",
                str(out),
                "--no-figures",
            ]
        )
        == 0
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("soarobot simulate: warning: torque saturated") and "joint_3" in err[0]
    assert read(out, "metrics.json")["saturated_fraction"] == m["saturated_fraction"]
    assert read(out, "run.json")["warnings"] == r.config["warnings"]
    clean = run_scenario("ctc", "joint-sine", 1.0, 1.0, plant="soa")
    assert clean.metrics["saturated_fraction"] == 0.0 and clean.config["warnings"] == []


def test_same_configuration_and_seed_give_identical_bits(tmp_path):
    """Twice the same noisy adaptive run on MuJoCo through the command line: every array equal bit for bit;
    another seed differs."""
    argv = [
        "--quiet",
        "simulate",
        "--controller",
        "act",
        "--acceleration",
        "filtered",
        "--noise",
        "1e-5",
        "1e-3",
        "0",
        "--duration",
        "1",
        "--no-figures",
        "--csv",
    ]
    for name, seed in (("a", "7"), ("b", "7"), ("c", "8")):
        assert main([*argv, "--seed", seed, "--out", str(tmp_path / name)]) == 0
    runs = {}
    for name in "abc":
        with np.load(tmp_path / name / "results.npz") as z:
            runs[name] = {k: z[k] for k in z.files}
    assert runs["a"].keys() == runs["b"].keys() and "phi_hat" in runs["a"]
    for k in runs["a"]:
        assert runs["a"][k].dtype == runs["b"][k].dtype and runs["a"][k].tobytes() == runs["b"][k].tobytes(), k
    assert read(tmp_path / "a", "metrics.json") == read(tmp_path / "b", "metrics.json")
    assert (tmp_path / "a" / "results.csv").read_bytes() == (tmp_path / "b" / "results.csv").read_bytes()
    assert not np.array_equal(runs["a"]["q"], runs["c"]["q"])
    # the SOA plant too, with noise on the ideal q̈
    twice = [
        run_scenario("act", "joint-sine", 2.0, 1.0, plant="soa", noise=(1e-5, 1e-4, 1e-2), seed=11) for _ in range(2)
    ]
    for k in ("q", "qd", "tau", "phi_hat", "tip"):
        assert getattr(twice[0], k).tobytes() == getattr(twice[1], k).tobytes(), k
