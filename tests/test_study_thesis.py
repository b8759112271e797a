"""The study answers the thesis's question (issue 15), `--quick` sized: Craig's law with eq. 5.27's regressor and
the study's gain rule beats computed torque under the thesis's uniform mismatch, the thesis's literal Γ = 500
barely moves, the rank-one regressor fails where the links are wrong by different factors while the per-link one
and Slotine–Li do not, the fast scenario drives computed torque into the Table 6.2 limits, and every setting of
the shipped configuration says where it comes from."""

import json

import numpy as np
import pytest

from soarobot import SoarobotError
from soarobot.cli import main
from soarobot.control import make_controller
from soarobot.model.robots import load_robot
from soarobot.simulation.scenario import make_trajectory, model_with_mass_factor
from soarobot.study import DEFAULT_CONFIG, load_config
from soarobot.control.gains import rule_gamma

THESIS = ("6.6.2", "6.6.3", "6.6.4", "6.7.2", "6.7.3")  # the thesis's scenarios with a wrong model


@pytest.fixture(scope="session")
def quick_study(tmp_path_factory):
    """The shipped study under --quick (every scenario 4 s), run once for every study test."""
    out = tmp_path_factory.mktemp("study") / "quick"
    assert main(["--quiet", "study", "--quick", "--out", str(out)]) == 0
    with open(out / "summary.json") as f:
        return out, json.load(f)


FIGURES = ["desired.png", "errors.png", "torques.png", "masses.png"]


def test_quick_study_writes_every_file(quick_study):
    out, summary = quick_study
    config = load_config(quick=True)
    assert (out / "summary.md").read_text().count("\n") > len(config.scenarios) * 4
    for s in config.scenarios:
        for name in FIGURES + (["tip_path.png", "tip_error.png"] if s.trajectory == "ellipse" else []):
            path = out / s.name / name
            assert path.is_file() and path.stat().st_size > 10_000, path
        for c in s.controllers:
            for name in ("results.npz", "metrics.json", "config.json", "done.json"):
                assert (out / s.name / c / name).is_file()
    assert not summary["diverged"]
    assert len(summary["scenarios"]) == 11
    assert {s["thesis"] for s in summary["scenarios"]} == {
        "6.6.1",
        "6.6.2",
        "6.6.3",
        "6.6.4",
        "6.7.1",
        "6.7.2",
        "6.7.3",
        "",
    }


def test_adaptive_controllers_beat_computed_torque_in_tip_space_under_every_mismatch(quick_study):
    """The per-link regressor and Slotine–Li beat computed torque at the tip whenever the masses are wrong
    (Slotine–Li's joint RMS can be worse: its wrist joints, which hardly move the tip, track loosely)."""
    _, summary = quick_study
    mismatched = [s for s in summary["scenarios"] if s["mass_factor"] != 1.0 and not s["name"].endswith("-freeze")]
    assert len(mismatched) == 8
    for s in mismatched:
        rows = s["controllers"]
        for c in ("craig", "slotine-li"):
            assert rows[c]["tip_rms_ratio"] < 0.7, (s["name"], c, rows[c]["tip_rms_ratio"])
        assert rows["craig"]["ratio_to_ctc"] < 0.7, (s["name"], rows["craig"]["ratio_to_ctc"])
        # the mismatch is what hurts computed torque: ≥ 100× its exact-model error on the same trajectory
        exact = next(
            (x for x in summary["scenarios"] if x["trajectory"] == s["trajectory"] and x["mass_factor"] == 1.0), None
        )
        if exact is not None:
            assert rows["ctc"]["joint_rms_deg"] > 100 * exact["controllers"]["ctc"]["joint_rms_deg"]


def test_summary_numbers_come_from_the_runs(quick_study):
    out, summary = quick_study
    s = summary["scenarios"][2]
    with open(out / s["name"] / "craig" / "metrics.json") as f:
        m = json.load(f)
    row = s["controllers"]["craig"]
    assert row["joint_rms_deg"] == pytest.approx(m["rms_second_half"] * 180 / 3.141592653589793)
    assert row["tip_rms_mm"] == pytest.approx(m["tip_position_rms_mm_second_half"])
    assert row["mass_error_percent"] == pytest.approx([100 * x for x in m["mass_error_relative"]])
    with open(out / s["name"] / "ctc" / "metrics.json") as f:
        ref = json.load(f)
    assert row["tip_max_ratio"] == pytest.approx(
        m["tip_position_max_mm_second_half"] / ref["tip_position_max_mm_second_half"]
    )


def _scenarios(summary, thesis=None, uniform=True):
    return [s for s in summary["scenarios"] if (s["thesis"] in thesis if thesis else True) and s["uniform"] == uniform]


def test_the_thesis_law_with_the_gain_rule_beats_computed_torque_under_uniform_mismatch(quick_study):
    # measured (--quick): craig-thesis at 0.006-0.014× computed torque's joint RMS and 0.008-0.021× its tip
    # RMS over the second half; the thesis's literal Γ = 500 at 0.94-0.999× on both
    _, summary = quick_study
    scenarios = _scenarios(summary, THESIS)
    assert len(scenarios) == 5
    for s in scenarios:
        rows = s["controllers"]
        assert rows["craig-thesis"]["ratio_to_ctc"] < 0.05, s["name"]
        assert rows["craig-thesis"]["tip_rms_ratio"] < 0.05, s["name"]
        assert rows["craig-thesis"]["tip_max_ratio"] < 0.1, s["name"]
        assert rows["craig-thesis"]["mass_error_max_percent"] < 5, s["name"]  # uniform: one scalar to find
        assert 0.9 < rows["craig-500"]["ratio_to_ctc"] < 1.0, s["name"]  # Γ = 500 barely moves on 600 kg of arm


def test_the_rank_one_regressor_fails_where_links_are_wrong_by_different_factors(quick_study):
    # measured (--quick): craig-thesis 1.04-1.38× computed torque's joint RMS and 3.3-4.0× its tip RMS; the
    # per-link regressor 0.07-0.17× and 0.20-0.35×; Slotine–Li 0.12-0.38× and 0.09-0.10×
    _, summary = quick_study
    uneven = _scenarios(summary, uniform=False)
    assert {s["name"] for s in uneven} == {"sine-uneven", "ellipse-uneven"}
    for s in uneven:
        rows = s["controllers"]
        assert rows["craig-thesis"]["ratio_to_ctc"] > 1.0, s["name"]
        assert rows["craig-thesis"]["tip_rms_ratio"] > 2.0, s["name"]
        assert rows["craig-thesis"]["tip_rms_ratio"] > 5 * rows["craig"]["tip_rms_ratio"], s["name"]
        for c in ("craig", "slotine-li"):
            assert rows[c]["ratio_to_ctc"] < 0.5, (s["name"], c)
            assert rows[c]["tip_rms_ratio"] < 0.5, (s["name"], c)


def test_the_fast_scenario_saturates_computed_torque_at_the_table_6_2_limits(quick_study):
    out, summary = quick_study
    s = next(x for x in summary["scenarios"] if x["name"] == "sine-fast-x1.5")
    ctc = s["controllers"]["ctc"]
    assert ctc["saturated_percent"] > 5  # measured 17 %
    assert ctc["demand_over_limit"][0] > 1 and ctc["demand_over_limit"][2] > 1  # joints 1 and 3
    for c, row in s["controllers"].items():
        assert row["saturated_percent"] > 5, c
        if c != "ctc":  # the estimates keep moving while saturated
            assert np.abs(row["estimate_error_change_saturated_percent"]).max() > 0, c
    assert (out / "sine-fast-x1.5" / "torques.png").stat().st_size > 10_000
    assert "At the torque limits" in (out / "summary.md").read_text()


def test_the_fast_scenario_frozen_holds_every_estimate_while_saturated(quick_study):
    """sine-fast-x1.5-freeze: the four adaptive laws of sine-fast-x1.5 with saturation = "freeze". Measured
    (--quick): no estimate moves in a period after a clipped one (0 % against +185 %/+205 % of a link's mass
    away from the truth for Craig's rule-gain laws adapting), the tip RMS 0.20-0.32× computed torque's for the
    rule-gain laws (0.66-1.09× their unfrozen ratio), the joint RMS 1.02-1.63× the unfrozen law's."""
    _, summary = quick_study
    frozen, plain = (
        next(x for x in summary["scenarios"] if x["name"] == n) for n in ("sine-fast-x1.5-freeze", "sine-fast-x1.5")
    )
    for c, row in frozen["controllers"].items():
        if c == "ctc":
            continue
        base = plain["controllers"][c.removesuffix("-freeze")]
        assert row["estimate_error_change_saturated_percent"] == [0.0] * 6, c
        assert row["saturated_percent"] > 10, c
        assert row["tip_rms_ratio"] < 1.2 * base["tip_rms_ratio"], c
        assert row["joint_rms_deg"] < 1.8 * base["joint_rms_deg"], c
        if c != "craig-500-freeze":
            assert row["tip_rms_ratio"] < 0.5, c
    assert max(abs(x) for x in plain["controllers"]["craig"]["estimate_error_change_saturated_percent"]) > 100


def test_every_setting_of_the_shipped_configuration_has_a_provenance_tag():
    config = load_config()
    tags = config.provenance
    assert tags and all(t.startswith(("thesis ", "chosen: ")) for t in tags.values())
    # every thesis tag names where: a section, an equation or a table
    assert all(any(w in t for w in ("§", "eq.", "Table")) for t in tags.values() if t.startswith("thesis"))
    for s in config.scenarios:
        assert f"scenario.{s.name}.mass_factor" in tags
        if s.thesis:
            assert tags[f"scenario.{s.name}.mass_factor"].startswith(f"thesis §{s.thesis}")
    assert tags["controller.craig-500.gamma"].startswith("thesis §6.5")
    assert tags["controller.craig-thesis.gamma"].startswith("chosen")
    text = DEFAULT_CONFIG.read_text()
    for line, match in [
        ('"run.control_dt" = ', "no tag for 'run.control_dt'"),
        ('"trajectory.ellipse.period" = ', "no tag for 'trajectory.ellipse.period'"),
    ]:
        bad = "\n".join(x for x in text.splitlines() if not x.startswith(line))
        with pytest.raises(SoarobotError, match=match):
            load_config_text(bad)
    with pytest.raises(SoarobotError, match="which is no setting"):
        load_config_text(text + '"run.nonsense" = "chosen: nothing"\n')
    with pytest.raises(SoarobotError, match="must be a string"):
        load_config_text(text.replace('"run.plant" = "chosen:', '"run.plant" = "because:'))


def load_config_text(text, _dir=[]):
    import tempfile
    from pathlib import Path

    if not _dir:
        _dir.append(tempfile.mkdtemp())
    path = Path(_dir[0]) / "s.toml"
    path.write_text(text)
    return load_config(path)


def test_the_gain_rule_scales_with_the_square_of_the_masses():
    """Under a uniform mismatch k, eq. 5.27's M̂⁻¹τ̂ does not depend on k, so the rule's Γ goes as k² (gains.py)."""
    truth = load_robot("irb6620")
    trajectory = make_trajectory("joint-sine", truth, 4.0)
    g = [
        rule_gamma(make_controller("act", model_with_mass_factor(truth, k), regressor="thesis"), trajectory, 4.0, 0.1)
        for k in (1.0, 2.0)
    ]
    assert g[1] / g[0] == pytest.approx(4.0, rel=1e-9)
    per_link = rule_gamma(make_controller("act", truth), trajectory, 4.0, 0.1)
    assert np.allclose(np.asarray(per_link) / truth.masses**2, per_link[0] / truth.masses[0] ** 2)


def test_ratio_columns_are_recomputed_from_the_records(quick_study):
    """The headline ratio columns: for every scenario and controller, the joint RMS and the tip RMS and max
    over t ≥ duration/2, recomputed from the run's own results.npz and divided by computed torque's, equal
    the summary's ratios, their cells in summary.md and the "adaptive beats CTC" verdict."""
    from soarobot.study.summary import COLUMNS

    out, summary = quick_study
    lines = (out / "summary.md").read_text().split("\n\n")[1].splitlines()  # the comparison table
    index = {key: 4 + i for i, (key, _, _) in enumerate(COLUMNS)}  # scenario, §, masses, controller first
    table = {}
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        table[cells[0].split(" ")[0], cells[3]] = cells
    assert len(table) == sum(len(s["controllers"]) for s in summary["scenarios"])
    for s in summary["scenarios"]:
        measured = {}
        for c in s["controllers"]:
            duration = json.loads((out / s["name"] / c / "config.json").read_text())["duration"]
            with np.load(out / s["name"] / c / "results.npz") as z:
                half = z["time"] >= duration / 2 - 1e-9
                assert 0 < half.sum() < len(half)
                dp = np.linalg.norm(z["tip_des"][:, :3, 3] - z["tip"][:, :3, 3], axis=1)[half] * 1e3
                measured[c] = (np.sqrt(np.mean((z["q_des"] - z["q"])[half] ** 2)), np.sqrt(np.mean(dp**2)), dp.max())
        ref = measured["ctc"]
        for c, row in s["controllers"].items():
            joint, tip_rms, tip_max = measured[c]
            assert row["joint_rms_deg"] == pytest.approx(np.degrees(joint), rel=1e-9), (s["name"], c)
            for key, value, r in (
                ("ratio_to_ctc", joint, ref[0]),
                ("tip_rms_ratio", tip_rms, ref[1]),
                ("tip_max_ratio", tip_max, ref[2]),
            ):
                assert row[key] == pytest.approx(value / r, rel=1e-9), (s["name"], c, key)
                assert table[s["name"], row["label"]][index[key]] == f"{value / r:.3f}", (s["name"], c, key)
        if s["mass_factor"] != 1.0:
            for c, beats in summary["adaptive_beats_ctc"][s["name"]].items():
                assert beats == bool(measured[c][0] < ref[0]), (s["name"], c)
