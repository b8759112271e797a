"""Issue 33, item 2: every shipped scenario group and sweep file run by a test in quick form, with its outputs
asserted against the records they come from: each study group loads under --quick and passes the pre-flight
check; a tiny copy of the shipped study (quick_duration 0.5 s, everything else as shipped) runs the
uncertainty and disturbance groups whole and two realistic scenarios, and every run's metrics, the summary's
per-joint and ratio columns are recomputed from its results.npz; each shipped sweep file loads, passes its
pre-flight, and one draw's runs give table columns (per joint by name, the last joint included, and the
ratios) equal to what the same runs' records give."""

import json
from pathlib import Path

import numpy as np
import pytest

from soarobot.study import DEFAULT_CONFIG, load_config, run_study
from soarobot.study.runner import preflight
from soarobot.study.scenarios import GROUPS

SWEEPS = sorted(Path(__file__).resolve().parents[1].joinpath("src", "soarobot", "sweep").glob("*.toml"))
PAYLOAD_SWEEP = "irb6620-payload.toml"  # its quick draw: tests/test_sweep_payload.py
MASS_SWEEPS = [p for p in SWEEPS if p.name != PAYLOAD_SWEEP]


def test_the_shipped_sweep_files_are_the_ones_tested():
    assert [p.name for p in SWEEPS] == ["irb6620-noise.toml", PAYLOAD_SWEEP, "irb6620-uncertainty.toml"]


@pytest.mark.parametrize("group", GROUPS)
def test_every_study_group_loads_quick_and_passes_the_preflight(group):
    config = load_config(group=group, quick=True)
    full = load_config(group=group)
    assert [s.name for s in config.scenarios] == [s.name for s in full.scenarios] and config.scenarios
    assert all(s.group == group and s.duration == config.run["quick_duration"] == 4.0 for s in config.scenarios)
    for q, f in zip(config.scenarios, full.scenarios):
        assert q.controllers == f.controllers and "ctc" in q.controllers
        if f.payload is not None:  # a pick-up after half the quick run moves to half-way
            assert q.pickup_time == min(f.pickup_time, q.duration / 2)
        for tq, tf in zip(q.plant_settings.get("disturbance", []), f.plant_settings.get("disturbance", [])):
            for k in ("start", "duration", "rise"):
                if k in tf:
                    assert tq[k] == pytest.approx(tf[k] * q.duration / f.duration, rel=1e-12)
    preflight(config)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The shipped study with quick_duration 0.5 s: the uncertainty and disturbance groups, two realistic
    scenarios (seed 0) and the thesis's known-mass sinusoid (the disturbance's reference)."""
    folder = tmp_path_factory.mktemp("tiny")
    text = DEFAULT_CONFIG.read_text()
    assert text.count("\nquick_duration = 4.0") == 1
    path = folder / "study.toml"
    path.write_text(text.replace("\nquick_duration = 4.0", "\nquick_duration = 0.5"))
    names = [s.name for g in ("uncertainty", "disturbance") for s in load_config(path, group=g).scenarios] + [
        "real-sine-x2-s0",
        "real-payload-unknown-s0",
        "sine-known",
    ]
    config = load_config(path, quick=True, only=names)
    out = folder / "out"
    summary = run_study(config, out, jobs=1, figures=False, quiet=True)
    return config, out, summary


def test_tiny_study_metrics_and_summary_come_from_the_records(tiny):
    config, out, summary = tiny
    rows = {s["name"]: s for s in summary["scenarios"]}
    assert set(rows) == {s.name for s in config.scenarios} and not summary["diverged"]
    for s in config.scenarios:
        ref = None
        for c in s.controllers:
            folder = out / s.name / c
            r = np.load(folder / "results.npz")
            m = json.loads((folder / "metrics.json").read_text())
            t, e = r["time"], r["q_des"] - r["q"]
            assert len(t) == round(0.5 / 1e-3) and m["samples"] == len(t)
            half = t >= 0.25 - 1e-9
            joint = np.sqrt((e[half] ** 2).mean(axis=0))
            np.testing.assert_allclose(m["joint_rms_second_half"], joint, rtol=1e-12, err_msg=f"{s.name}/{c}")
            assert m["rms_second_half"] == pytest.approx(np.sqrt((e[half] ** 2).mean()), rel=1e-12)
            row = rows[s.name]["controllers"][c]
            np.testing.assert_allclose(row["joint_rms_per_joint_deg"], np.degrees(joint), rtol=1e-12)
            assert row["joint_rms_deg"] == pytest.approx(np.degrees(m["rms_second_half"]), rel=1e-12)
            assert row["joint_rms_whole_run_deg"] == pytest.approx(np.degrees(np.sqrt((e**2).mean())), rel=1e-12)
            if c == "ctc":
                ref = row["joint_rms_deg"]
            assert row["ratio_to_ctc"] == pytest.approx(row["joint_rms_deg"] / ref, rel=1e-12)


def test_tiny_study_runs_what_each_group_says(tiny):
    config, out, summary = tiny

    def cfg(s, c):
        return json.loads((out / s / c / "config.json").read_text())

    def rms(s, c):
        return json.loads((out / s / c / "metrics.json").read_text())["rms_second_half"]

    # uncertainty: the true robot of each scenario, the pick-up half-way, the full-vector laws told the truth
    assert cfg("payload-pickup", "ctc")["truth"] == {"payload": "rated", "pickup_time": 0.25}
    assert cfg("cad-uncertainty", "ctc")["truth"]["inertia_spread"] > 0
    assert cfg("friction-unknown", "ctc")["truth"]["friction"] == "assumed"
    for c in ("craig-full", "slotine-li-full", "slotine-li-payload-friction"):
        est = next(x for x in summary["scenarios"] if x["name"] == "payload-unknown")["controllers"][c]["estimates"]
        assert est["payload"]["true_mass"] == 150.0 and est["payload"]["true_com"] == [0.0, 0.0, 0.3]
    # disturbance: every time scaled by 0.5 / 10, the push raises computed torque's error over the undisturbed run
    push = cfg("dist-push", "ctc")["plant"]["disturbance"][0]
    assert (push["kind"], push["start"], push["duration"]) == ("push", pytest.approx(0.3), pytest.approx(0.1))
    step = cfg("dist-step", "ctc")["plant"]["disturbance"][0]
    assert step["kind"] == "step" and step["start"] == pytest.approx(0.3)
    for name in ("dist-push", "dist-step", "dist-random"):
        assert rms(name, "ctc") > 2 * rms("sine-known", "ctc"), name
    # realistic: the industrial plant, noise seed 0, filtered acceleration
    p = cfg("real-sine-x2-s0", "ctc")["plant"]
    assert p["realism"]["preset"] == "industrial" and p["seed"] == 0 and p["acceleration"] == "filtered"
    assert cfg("real-sine-x2-s0", "ctc")["mass_factor"] == 2.0


# ------------------------------------------------------------------------------------------------ sweeps
@pytest.mark.parametrize("path", MASS_SWEEPS, ids=[p.stem for p in MASS_SWEEPS])
def test_shipped_sweep_quick_draw_columns_come_from_its_runs(path):
    """The sweep file under --quick: its draws, its pre-flight, and one draw (with noise, for the noise sweep)
    run as a batch; the table's per-joint columns METRIC_1 … METRIC_6 hold the joints' values of the same runs
    redone here, by name, and ratio_METRIC is the run's over computed torque's."""
    from soarobot.simulation.scenario import run_scenario
    from soarobot.sweep import load_sweep
    from soarobot.sweep.execute import run_batch, scenario_kwargs
    from soarobot.sweep.spec import preflight as sweep_preflight
    from soarobot.sweep.table import batch_table, sweep_runs, with_ratios

    sweep = load_sweep(path, quick=True)
    full = load_sweep(path)
    assert sweep.fixed["duration"] == 2.0 and sweep.controllers == ("ctc", "act", "slotine-li")
    assert sweep.n_draws == sweep.n_draws // sweep.draws * sweep.draws and sweep.draws < full.draws
    assert "joint_rms_second_half" in sweep.metrics and sweep.n_links == 6
    sweep_preflight(sweep)
    d = 3 * sweep.draws if "noise_qd" in sweep.grid else 0
    settings = sweep.draw(d)
    if "noise_qd" in sweep.grid:
        assert settings["noise_qd"] == 1e-3 and settings["mass_factor"] == 2.0
    n = len(sweep.controllers)
    specs = sweep_runs(sweep, range(d * n, d * n + n))
    assert [s["controller"] for s in specs] == list(sweep.controllers)
    result = run_batch(sweep, specs)
    assert [r["status"] for r in result["rows"]] == ["ok"] * n, result["rows"]
    table = with_ratios(sweep, batch_table(sweep, result["rows"]).replace_schema_metadata(None)).to_pydict()
    ref = None
    for i, s in enumerate(specs):
        r = run_scenario(**scenario_kwargs(sweep, s["controller"], s["settings"]))
        e, t = r.error, r.time
        half = t >= 1.0 - 1e-9
        joint = np.sqrt((e[half] ** 2).mean(axis=0))
        for k in range(6):
            assert table[f"joint_rms_second_half_{k + 1}"][i] == pytest.approx(joint[k], rel=1e-12), (s, k)
        rms = float(np.sqrt((e[half] ** 2).mean()))
        assert table["rms_second_half"][i] == pytest.approx(rms, rel=1e-12)
        if s["controller"] == "ctc":
            ref = rms
        assert table["ratio_rms_second_half"][i] == pytest.approx(rms / ref, rel=1e-12)
        if "mass_error_relative_max" in sweep.metrics:
            if s["controller"] == "ctc":
                assert table["mass_error_relative_max"][i] is None
            else:
                rel = (r.phi_hat[-1] - r.true_masses) / r.true_masses
                assert table["mass_error_relative_max"][i] == pytest.approx(np.abs(rel).max(), rel=1e-12)
