"""The study's disturbance and realistic groups: scenarios over noise seeds, plant settings per scenario, and the
ratios' means with 95 % t-intervals."""

import math

import numpy as np
import pytest

from soarobot.foundation.errors import SoarobotError
from soarobot.study.runner import _job_spec, figure_names, job_scenario
from soarobot.study.scenarios import load_config
from soarobot.study.summary import mean_interval, seed_spreads


def test_mean_interval_is_the_student_t_interval():
    r = mean_interval([1.0, 2.0, 3.0, 4.0, 5.0])
    # t_{0.975, 4} = 2.776445, s = sqrt(2.5)
    half = 2.7764451051977987 * math.sqrt(2.5) / math.sqrt(5)
    assert r["mean"] == 3.0 and r["n"] == 5 and r["left_out"] == 0
    assert r["low"] == pytest.approx(3.0 - half, rel=1e-12) and r["high"] == pytest.approx(3.0 + half, rel=1e-12)
    r = mean_interval([1.0, math.nan, 3.0])
    assert r["n"] == 2 and r["left_out"] == 1 and r["mean"] == 2.0


def test_realistic_group_runs_each_scenario_over_ten_noise_seeds():
    config = load_config(group="realistic")
    bases = sorted({s.base for s in config.scenarios})
    assert len(bases) == 10 and all(s.base for s in config.scenarios)
    for base in bases:
        seeded = [s for s in config.scenarios if s.base == base]
        assert [s.plant_settings["seed"] for s in seeded] == list(range(10))
    s = config.scenarios[3]
    spec = _job_spec(config, s, "craig")
    assert spec["run"]["seed"] == 3 and spec["run"]["plant_preset"] == "industrial"
    sc = job_scenario(spec)
    assert sc.seed == 3 and sc.plant_preset == "industrial"
    # only the first seed is drawn
    assert figure_names(config.scenarios[0]) and not figure_names(config.scenarios[1])
    # --only takes the base name for all its seeds
    assert len(load_config(only=["real-sine-x2"]).scenarios) == 10


def test_disturbance_group_scales_its_times_under_quick():
    full = load_config(group="disturbance").scenario("dist-push").plant_settings["disturbance"][0]
    quick = load_config(group="disturbance", quick=True).scenario("dist-push").plant_settings["disturbance"][0]
    assert full["start"] == 6.0 and quick["start"] == pytest.approx(6.0 * 4.0 / 10.0)
    assert quick["duration"] == pytest.approx(2.0 * 0.4) and quick["rise"] == pytest.approx(0.1 * 0.4)


def test_bad_scenario_plant_settings_are_named(tmp_path):
    base = open(load_config().source).read().split("\n[provenance]\n")[0]
    for extra, match in (
        ("seeds = 1\n", "seeds"),
        ("noise = [1, 2]\n", "noise"),
        ('disturbance = [{kind = "kick", target = "tip", value = [0, 0, 0, 0, 0, 0]}]\n', "kind"),
    ):
        path = tmp_path / "s.toml"
        path.write_text(base.replace('name = "sine-known"\n', 'name = "sine-known"\n' + extra, 1))
        with pytest.raises(SoarobotError, match=match):
            load_config(path)


def test_seed_spreads_summarise_every_ratio():
    config = load_config(only=["real-sine-x2"])
    rng = np.random.default_rng(0)
    entries = []
    for s in config.scenarios:
        rows = {
            c: {
                "label": c,
                "ratio_to_ctc": 1.0 if c == "ctc" else rng.uniform(0.1, 0.3),
                "tip_rms_ratio": 1.0,
                "tip_max_ratio": 1.0,
            }
            for c in s.controllers
        }
        entries.append({"title": s.title, "thesis": s.thesis, "controllers": rows})
    spreads = seed_spreads(config, entries)
    r = spreads["real-sine-x2"]["controllers"]["craig"]["ratio_to_ctc"]
    values = [e["controllers"]["craig"]["ratio_to_ctc"] for e in entries]
    assert r["n"] == 10 and r["mean"] == pytest.approx(np.mean(values))
    assert r["low"] < np.mean(values) < r["high"]


def test_friction_unknown_scales_the_wrist_friction_so_every_joint_moves():
    from soarobot.model.robots import load_robot
    from soarobot.study.uncertain import true_robot
    from soarobot.plant.uncertainty import assumed_friction

    s = load_config(only=["friction-unknown"]).scenarios[0]
    robot = true_robot(load_robot("irb6620"), s.truth)
    viscous, coulomb = assumed_friction(robot)
    scale = np.array([1.0, 1.0, 1.0, 1.0, 0.25, 0.03])
    assert np.allclose(robot.friction, coulomb * scale) and np.allclose(robot.damping, viscous * scale)
    # the stated reason: computed torque's feedback K_p 𝓜_jj e reaches the Coulomb level by e = amplitude / 4
    import soarobot as so

    amplitude = np.array(s.trajectory_params["amplitude"])
    q0 = np.array(s.trajectory_params["offset"])
    stiffness = 100.0 * np.diag(so.mass_matrix(so.load_irb6620(), q0))
    assert (robot.friction / stiffness <= amplitude / 4 * 1.05).all()
    assert not (coulomb / stiffness <= amplitude / 4).all()  # without the scale the wrist would not


def test_torques_figure_draws_the_demand_beyond_the_limits(monkeypatch, tmp_path):
    from types import SimpleNamespace

    from soarobot.study import figures

    s = load_config(only=["sine-fast-x1.5"]).scenarios[0]
    t = np.linspace(0, 1, 200)
    demand = np.outer(np.sin(2 * np.pi * t), [5000.0, 100, 100, 10, 10, 10])
    limits = [4400.0, 15230, 2770, 736, 736, 383]
    clipped = np.clip(demand, -np.array(limits), limits)
    runs = {"ctc": SimpleNamespace(time=t, tau=clipped, tau_demand=demand, config={"plant": {"effort_limits": limits}})}
    s = type(s)(**{**s.__dict__, "controllers": ("ctc",)})
    saved = {}
    monkeypatch.setattr(figures, "_save", lambda fig, path, grid=None: saved.update(fig=fig))
    figures._torques(figures._pyplot(), "head", s, runs, [f"joint {k + 1}" for k in range(6)], str(tmp_path))
    ax = saved["fig"].axes[0]
    dotted = [line for line in ax.get_lines() if line.get_linestyle() == ":"]
    assert dotted, "the demand beyond the limit is not drawn"
    y = np.concatenate([line.get_ydata() for line in dotted])
    assert np.nanmax(y) > 4400.0  # above the limit, which the clipped torque never is
    assert not [line for line in saved["fig"].axes[1].get_lines() if line.get_linestyle() == ":"]
