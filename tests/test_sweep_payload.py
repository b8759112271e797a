"""`soarobot sweep` over payloads (issue 32, item 2): a sweep's payload runs are the study's uncertainty runs, to the
bit (the study's own payload-pickup scenario, shortened, against a sweep of the rated payload and of 80 kg); the
full-vector law's record and payload estimate; the compiled loop; bad payload settings refused before any run,
naming the key and value (tests/test_sweep.py); the shipped example."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from soarobot.sweep import load_sweep, run_sweep

EXAMPLE = Path(__file__).resolve().parents[1] / "src" / "soarobot" / "sweep" / "irb6620-payload.toml"
METRICS = ["rms_second_half", "max_second_half", "tip_position_rms_mm_second_half", "saturated_fraction", "joint_rms"]
# 2 payload masses × 2 controllers, 0.5 s runs, the payload picked up at 0.25 s: the rated one (150 kg in the
# rated preset's shape is the preset, to the bit) and 80 kg
SWEEP = f"""
[sweep]
controllers = ["ctc", "slotine-li-full"]
metrics = {json.dumps(METRICS + ["payload_mass_estimate", "payload_mass_error_relative"])}
batch_size = 2
[fixed]
duration = 0.5
gains = "rated-load"
payload = "rated"
pickup_time = 0.25
[grid]
payload_mass = [150.0, 80.0]
"""


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    """The study's payload-pickup (0.5 s, pick-up at 0.25 s, ctc and slotine-li-full) and the sweep's table."""
    from soarobot.study.runner import run_study
    from soarobot.study.scenarios import load_config

    tmp = tmp_path_factory.mktemp("payload")
    config = load_config(only=["payload-pickup"])
    s = replace(config.scenarios[0], duration=0.5, pickup_time=0.25, controllers=("ctc", "slotine-li-full"))
    run_study(replace(config, scenarios=(s,)), tmp / "study", jobs=1, figures=False, quiet=True)
    path = tmp / "payload.toml"
    path.write_text(SWEEP)
    summary = run_sweep(load_sweep(str(path)), tmp / "sweep", workers=0, quiet=True, figures=False)
    table = pq.read_table(tmp / "sweep" / "results.parquet").to_pydict()
    return tmp, table, summary


def _study_run(folder: Path) -> dict:
    return json.loads((folder / "done.json").read_text())


def _row(table: dict, i: int) -> dict:
    return {k: v[i] for k, v in table.items()}


def _same(row: dict, metrics: dict) -> None:
    for m in METRICS:
        if m == "joint_rms":
            got = [row[f"joint_rms_{k + 1}"] for k in range(6)]
            assert got == metrics[m], (m, got, metrics[m])
        else:
            assert row[m] == metrics[m], (m, row[m], metrics[m])
    payload = metrics.get("estimates", {}).get("payload")
    if "payload_mass_estimate" not in row:
        return
    if payload is None:
        assert row["payload_mass_estimate"] is None
    else:
        assert row["payload_mass_estimate"] == payload["mass"]
        assert row["payload_mass_error_relative"] == payload["mass_error_relative"]


def test_payload_sweep_runs_are_the_study_runs_to_the_bit(both):
    tmp, table, _ = both
    assert table["status"] == ["ok"] * 4 and table["payload_mass"] == [150.0, 150.0, 80.0, 80.0]
    for i, c in enumerate(("ctc", "slotine-li-full")):  # draw 0: the study's rated payload
        _same(_row(table, i), _study_run(tmp / "study" / "payload-pickup" / c)["metrics"])


def test_a_drawn_payload_mass_is_the_study_job_of_that_payload(both, tmp_path):
    """Draw 1 (80 kg) against the study's job with its payload made here: 80 kg, the rated centre of mass, the
    rated block's inertia × 80/150, run by the study's run_job."""
    from soarobot.plant.uncertainty import RATED_PAYLOAD
    from soarobot.recursions.regressors import body_parameters
    from soarobot.study.runner import run_job

    tmp, table, _ = both
    m0, com, inertia = RATED_PAYLOAD
    p = body_parameters(80.0, np.asarray(com), np.asarray(inertia) * (80.0 / m0)).tolist()
    for i, c in ((2, "ctc"), (3, "slotine-li-full")):
        spec = _study_run(tmp / "study" / "payload-pickup" / c)["spec"]
        spec["truth"]["payload"] = p
        metrics = run_job(spec, str(tmp_path / "study" / "s" / c))
        _same(_row(table, i), json.loads(json.dumps(metrics)))


def test_the_full_vector_law_learns_the_payload_in_the_compiled_loop(both):
    _, table, summary = both
    for i in (1, 3):
        assert table["controller"][i] == "slotine-li-full" and table["status"][i] == "ok"
        assert 0 < table["payload_mass_estimate"][i] < 200 and np.isfinite(table["payload_mass_error_relative"][i])
    assert table["payload_mass_estimate"][0] is None  # computed torque estimates nothing
    timing = summary["timing"]
    assert timing["loops"] == {"compiled": 4}
    assert set(timing["run_wall_time_s_median"]) == {"ctc", "slotine-li-full"}


# The study's all-three (the rated payload, every link's parameters off by up to ±30 %, the assumed friction), 0.5 s
ALL_THREE = """
[sweep]
controllers = ["ctc", "slotine-li-payload-friction"]
metrics = ["rms_second_half", "max_second_half", "tip_position_rms_mm_second_half", "saturated_fraction", "joint_rms"]
[fixed]
duration = 0.5
gains = "rated-load"
payload = "rated"
inertia_spread = 0.3
inertia_seed = 1
friction = "assumed"
"""


def test_friction_and_cad_inertia_sweep_is_the_study_all_three(tmp_path):
    from soarobot.study.runner import run_study
    from soarobot.study.scenarios import load_config

    config = load_config(only=["all-three"])
    s = replace(config.scenarios[0], duration=0.5, controllers=("ctc", "slotine-li-payload-friction"))
    run_study(replace(config, scenarios=(s,)), tmp_path / "study", jobs=1, figures=False, quiet=True)
    (tmp_path / "s.toml").write_text(ALL_THREE)
    run_sweep(load_sweep(str(tmp_path / "s.toml")), tmp_path / "sweep", workers=0, quiet=True, figures=False)
    table = pq.read_table(tmp_path / "sweep" / "results.parquet").to_pydict()
    for i, c in enumerate(s.controllers):
        _same(_row(table, i), _study_run(tmp_path / "study" / "all-three" / c)["metrics"])


def test_shipped_payload_example_quick_draw_runs_its_study_laws_compiled():
    """The shipped example under --quick: its draws, the study's laws with their tables' parameters, and the
    first picked-up draw's runs (the pick-up at 10 s moved to half the 4 s run, as the study's --quick does)."""
    from soarobot.study.scenarios import group_controllers
    from soarobot.sweep.execute import run_batch
    from soarobot.sweep.table import sweep_runs
    from soarobot.sweep.spec import scenario_kwargs
    from soarobot.sweep.uncertain import job_spec

    s = load_sweep(EXAMPLE, quick=True)
    assert s.uncertain and s.n_runs == 2 * 10 * 4 and s.fixed["duration"] == 4.0
    masses = [s.draw(d)["payload_mass"] for d in range(s.n_draws)]
    assert min(masses) >= 10.0 and max(masses) <= 150.0 and len(set(masses)) == 10
    tables = group_controllers()[0]
    d = s.draws  # the first draw of the pick-up grid point
    for c in s.controllers[1:]:
        spec = job_spec(s, c, s.draw(d), scenario_kwargs(s, c, s.draw(d)))
        assert spec["law"] == tables[c][0] and spec["truth"]["pickup_time"] == 2.0
        assert spec["controller_params"].get("params") == tables[c][1].get("params")
        assert tables[c][1]["gamma"] == "rule" and not isinstance(spec["controller_params"]["gamma"], str)
    n = len(s.controllers)
    result = run_batch(s, sweep_runs(s, range(d * n, d * n + n)))
    assert [r["status"] for r in result["rows"]] == ["ok"] * n, result["rows"]
    assert [r["loop"] for r in result["rows"]] == ["compiled"] * n
    full = result["rows"][s.controllers.index("slotine-li-full")]["metrics"]
    assert 0 < full["payload_mass_estimate"] < 2 * masses[0] and np.isfinite(full["payload_com_error_mm"])


def test_the_mismatch_figure_draws_a_median_line_per_grid_point(tmp_path, monkeypatch):
    """Runs at two pick-up times differ by an order of magnitude at the same payload mass: one median line through
    both zigzags between them (seen in the example's full run), so the figure draws one line per grid point, each
    through its own runs' medians."""
    from types import SimpleNamespace

    import matplotlib

    matplotlib.use("Agg")
    from soarobot.sweep import report

    rng = np.random.default_rng(3)
    mass = np.tile(rng.uniform(10, 150, 40), 2)
    late = np.repeat([0.0, 10.0], 40)
    error = np.where(late > 0, 3.0, 0.1) * (1 + mass / 150)  # rad: ten times larger after a late pick-up
    data = {
        "controller": ["ctc"] * 80,
        "status": ["ok"] * 80,
        "draw": list(np.repeat([0, 1], 40) * 40 + np.tile(np.arange(40), 2)),
        "payload_mass": list(mass),
        "pickup_time": list(late),
        "rms_second_half": list(error),
    }
    sweep = SimpleNamespace(
        title="t",
        ratios=("rms_second_half",),
        controllers=("ctc",),
        grid={"pickup_time": [0.0, 10.0]},
        swept=["pickup_time", "payload_mass"],
        draws=40,
    )
    groups = report._other_grid_points(sweep, data, "payload_mass")
    assert [name for name, _ in groups] == [", pickup_time = 0.0", ", pickup_time = 10.0"]
    assert [int(rows.sum()) for _, rows in groups] == [40, 40]
    captured = {}
    monkeypatch.setattr(report, "_save", lambda fig, path, rect=None: captured.setdefault("fig", fig) and path)
    report._mismatch_figure(report._pyplot(), sweep, data, str(tmp_path))
    (ax,) = [a for a in captured["fig"].axes if a.get_visible()]
    lines = {line.get_label(): line.get_ydata() for line in ax.lines if line.get_label().startswith("computed")}
    early, later = lines["computed torque, pickup_time = 0.0"], lines["computed torque, pickup_time = 10.0"]
    deg = 180 / np.pi
    assert early.max() < 0.21 * deg and later.min() > 2.9 * deg  # each line stays with its own runs
