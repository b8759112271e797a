"""Issue 33 item 2: every scenario of the realistic study group run in quick form, through the command line,
with its outputs asserted. A copy of the shipped study with quick_duration 0.5 s (everything else as
shipped) runs noise seeds 0 and 1 of each of the group's scenarios (`soarobot study --config ... --quick
--only NAME-s0 NAME-s1 ...`); for each scenario: every run is on the industrial plant with its own noise
seed, filtered q̈ and the scenario's model error, truth and plant settings; the two seeds give different
records; and the summary's seed spreads hold, per controller, every ratio's mean over the two seeds with a
95 % Student-t interval recomputed here from the per-seed rows (t_{0.975, 1} = 12.706)."""

import json
import math

import numpy as np
import pytest

from soarobot.cli import main
from soarobot.study import DEFAULT_CONFIG, load_config
from soarobot.study.scenarios import IDENTIFIED

GROUP = load_config(group="realistic")
BASES = list(dict.fromkeys(s.base for s in GROUP.scenarios))
SEEDS = (0, 1)
QUICK = 0.5  # s
RATIOS = ("ratio_to_ctc", "tip_rms_ratio", "tip_max_ratio")
T_975_1 = 12.706204736174707  # Student's t, 97.5 % quantile, one degree of freedom


def test_the_realistic_group_is_the_ten_scenarios_tested_here():
    assert len(BASES) == 10 and all(b.startswith("real-") for b in BASES)


@pytest.fixture(scope="module")
def realistic(tmp_path_factory):
    folder = tmp_path_factory.mktemp("realistic")
    text = DEFAULT_CONFIG.read_text()
    assert text.count("\nquick_duration = 4.0") == 1
    path = folder / "study.toml"
    path.write_text(text.replace("\nquick_duration = 4.0", f"\nquick_duration = {QUICK}"))
    names = [f"{b}-s{k}" for b in BASES for k in SEEDS]
    out = folder / "out"
    assert (
        main(
            [
                "-q",
                "study",
                "--config",
                str(path),
                "--quick",
                "--only",
                *names,
                "--no-figures",
                "--jobs",
                "1",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    return out, summary


@pytest.mark.parametrize("base", BASES)
def test_realistic_scenario_quick(base, realistic):
    out, summary = realistic
    shipped = {s.name: s for s in GROUP.scenarios}
    rows = {s["name"]: s for s in summary["scenarios"]}
    assert not summary["diverged"]
    first = shipped[f"{base}-s0"]
    controllers = list(first.controllers)
    assert "ctc" in controllers
    # every run: the industrial plant, its noise seed, filtered q̈, the scenario's model error and truth
    ctc_rms = []
    for k in SEEDS:
        name = f"{base}-s{k}"
        assert list(rows[name]["controllers"]) == controllers
        for c in controllers:
            config = json.loads((out / name / c / "config.json").read_text())
            plant = config["plant"]
            assert plant["realism"]["preset"] == "industrial" and plant["seed"] == k
            assert plant["acceleration"] == "filtered" and config["duration"] == QUICK
            assert config["mass_factor"] == first.mass_factor and config["trajectory_name"] == first.trajectory
            for part, value in first.plant_settings.get("plant_set", {}).items():
                assert plant["realism"]["parts"][part] == value, (part, value)
            # the identified baseline: the robot and model of the study's identification (the uncertainty
            # scenarios, which make their own true robot, record it under "truth" instead of a scenario)
            scenario, identified = config.get("scenario", {}), out / "identified"
            assert ("scenario" in config) == (not first.truth)
            if first.plant_model == IDENTIFIED:
                assert scenario["plant_model"] == str(identified / "plant_robot.toml")
            if first.controller_runs.get(c, {}).get("model") == IDENTIFIED:
                assert scenario["model"] == str(identified / "model.toml")
                assert scenario["friction_feedforward"] == first.controller_runs[c]["friction_feedforward"]
            elif scenario:
                assert scenario["model"] is None
            for key, value in first.truth.items():  # the uncertainty scenarios' true robot
                assert config["truth"][key] == (list(value) if isinstance(value, tuple) else value), (key, value)
            metrics = json.loads((out / name / c / "metrics.json").read_text())
            assert metrics["samples"] == round(QUICK / 1e-3) and math.isfinite(metrics["rms_second_half"])
            if c == "ctc":
                ctc_rms.append(metrics["rms_second_half"])
    assert ctc_rms[0] != ctc_rms[1]  # another noise seed, another run
    if base == "real-sine-identified":  # the identified model with its friction tracks far better than CAD
        for k in SEEDS:
            assert rows[f"{base}-s{k}"]["controllers"]["ctc-identified"]["ratio_to_ctc"] < 0.5
    # the spreads: per controller and ratio, the mean of the seeds' values and its t-interval
    spread = summary["spreads"][base]
    assert spread["seeds"] == len(SEEDS) and "95 %" in spread["interval"]
    assert list(spread["controllers"]) == controllers
    for c in controllers:
        for ratio in RATIOS:
            r = spread["controllers"][c][ratio]
            values = [rows[f"{base}-s{k}"]["controllers"][c][ratio] for k in SEEDS]
            assert all(math.isfinite(v) for v in values) and r["n"] == 2 and r["left_out"] == 0
            assert r["mean"] == pytest.approx(np.mean(values), rel=1e-12)
            half = T_975_1 * abs(values[0] - values[1]) / 2  # t · s / √n with s = |a − b| / √2, n = 2
            assert r["low"] == pytest.approx(r["mean"] - half, rel=1e-9, abs=1e-15)
            assert r["high"] == pytest.approx(r["mean"] + half, rel=1e-9, abs=1e-15)
            assert r["low"] <= r["mean"] <= r["high"]
            if c == "ctc":
                assert values == [1.0, 1.0] and r["low"] == r["high"] == 1.0
        # ratio_to_ctc is the controller's joint error over computed torque's, seed by seed
        for k in SEEDS:
            row = rows[f"{base}-s{k}"]["controllers"]
            assert row[c]["ratio_to_ctc"] == pytest.approx(
                row[c]["joint_rms_deg"] / row["ctc"]["joint_rms_deg"], rel=1e-12
            )
