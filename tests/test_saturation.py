"""The adaptive laws' saturation policy (soarobot.control.base.SATURATION): "none" adapts as the thesis writes it,
"freeze" makes no update after a period whose torque was clipped, "project" only along directions that raise no
clipped joint's demand. Closed-loop numbers on a 2 s stretch of the study's sine-fast-x1.5 (the fast sinusoid,
the model's masses ×1.5) on the SOA plant, where every law is clipped in 20-30 % of the periods."""

import json

import numpy as np
import pytest

from soarobot.cli import EXIT_BAD_INPUT, main
from soarobot.control import make_controller
from soarobot.control.base import SATURATION, gradient_step, projected_step
from soarobot.foundation.errors import SoarobotError
from soarobot.control.gains import rule_gamma
from soarobot.plant import SoaPlant
from soarobot.simulation.simulator import RESULT_ARRAYS, simulate
from soarobot.study.summary import saturation_metrics
from soarobot.control.trajectories import JointSine

# the study's joint-sine-fast (scenarios.toml): 1.2 Hz, every joint under 98 % of its Table 6.2 speed
FAST = JointSine([0.0, 0.3, -0.3, 0.0, 0.6, 0.0], [0.22, 0.2, 0.2, 0.34, 0.27, 0.43], 1.2, 0.0)
DURATION = 2.0
# law, its parameters, and the bound on rms joint error with "freeze" ÷ with "none" (measured on this setup:
# 1.36, 1.04, 1.50; freezing trades some tracking for estimates that do not wind up)
LAWS = {
    "craig": ("act", {"regressor": "soa"}, 1.5),
    "craig-thesis": ("act", {"regressor": "thesis"}, 1.2),
    "slotine-li": ("slotine-li", {}, 1.65),
}


@pytest.fixture(scope="module")
def runs(irb):
    """Each law with Γ by the study's rule (T = 0.1 s over the 10 s trajectory) under each policy it takes."""
    out = {}
    for name, (law, params, _) in LAWS.items():
        probe = make_controller(law, irb.scaled(1.5), gamma=1.0, **params)
        gamma = rule_gamma(probe, FAST, 10.0, 0.1)
        for policy in SATURATION:
            if name == "craig-thesis" and policy == "project":
                continue
            c = make_controller(law, irb.scaled(1.5), gamma=gamma, saturation=policy, **params)
            out[name, policy] = simulate(c, FAST, SoaPlant(irb), DURATION)
    return out


@pytest.mark.parametrize("name", list(LAWS))
def test_freeze_holds_the_estimates_while_saturated_and_tracks_within_its_bound(runs, name):
    none, freeze = runs[name, "none"], runs[name, "freeze"]
    for r in (none, freeze):
        assert r.config["loop"] == "compiled"
        assert r.saturated.any(axis=1).mean() > 0.15  # measured 21.7-25.5 %
    after_clip = freeze.saturated.any(axis=1)[:-1]
    # no update at all in a period after a clipped one: the estimates are the same bits
    assert np.array_equal(freeze.phi_hat[1:][after_clip], freeze.phi_hat[:-1][after_clip])
    sat, uns = (
        np.asarray(saturation_metrics(freeze)[f"estimate_error_change_{k}_percent"])
        for k in ("saturated", "unsaturated")
    )
    assert np.array_equal(sat, np.zeros(6)) and np.abs(uns).max() > 1.0
    # without the policy the estimates move while saturated (measured: up to 100 % and 110 % of a link's mass
    # away from the truth for Craig's law, 2.4 % for Slotine–Li)
    moved = np.asarray(saturation_metrics(none)["estimate_error_change_saturated_percent"])
    assert np.abs(moved).max() > 1.0
    ratio = freeze.metrics["rms"] / none.metrics["rms"]
    assert ratio < LAWS[name][2], ratio


def test_freeze_leaves_craigs_per_link_estimates_nearer_the_truth(runs, irb):
    """Measured: final m̂/m = 1.65, 1.05, 0.69, 0.78, 0.73, 1.45 adapting while saturated; 1.45, 0.95, 1.07, 1.07,
    1.01, 1.04 frozen (the model starts at 1.5)."""
    err = {p: np.abs(runs["craig", p].phi_hat[-1] / irb.masses - 1) for p in ("none", "freeze")}
    assert err["freeze"].max() < 0.5 < err["none"].max()
    assert err["freeze"][2:].max() < 0.1 < err["none"][2:].min()


def test_project_adapts_while_saturated_but_less_and_tracks_no_worse(runs):
    for name in ("craig", "slotine-li"):
        none, project = runs[name, "none"], runs[name, "project"]
        after_clip = project.saturated.any(axis=1)[:-1]
        moved = np.abs(np.diff(project.phi_hat, axis=0)[after_clip]).sum()
        assert moved > 0  # not a freeze
        assert project.metrics["rms"] < 1.1 * none.metrics["rms"], name  # measured 0.81× and 1.02×


def test_without_saturation_every_policy_gives_the_none_record(irb, sine):
    """On the slow sinusoid nothing is clipped: "freeze" and "project" are then the law itself, bit for bit."""
    for law, params in (("act", {}), ("act", {"regressor": "thesis"}), ("slotine-li", {})):
        records = {}
        for policy in SATURATION:
            if policy == "project" and params:
                continue
            r = simulate(make_controller(law, irb.scaled(1.5), saturation=policy, **params), sine, SoaPlant(irb), 1.0)
            assert not r.saturated.any()
            records[policy] = r
        for policy, r in records.items():
            for k in RESULT_ARRAYS:
                a, b = getattr(records["none"], k), getattr(r, k)
                assert (a is None and b is None) or np.array_equal(a, b), (law, policy, k)
            assert r.config["controller"]["saturation"] == policy


def test_projected_step_keeps_every_clipped_demand_from_rising(rng):
    """Random regressors, errors and clipped joints: the projected update Δ satisfies σ_i D_i·Δ ≤ 0 for each
    joint i clipped (σ_i its torque's sign), is the unprojected one when it raises no clipped demand, and is a
    Γ⁻¹-orthogonal projection (⟨Δ₀ − Δ, Δ⟩_Γ⁻¹ = 0, so it never reverses the update)."""
    n, violated = 6, 0
    for _ in range(500):
        W, D = rng.standard_normal((n, n)), rng.standard_normal((n, n))
        v, gamma = rng.standard_normal(n), 10.0 ** rng.uniform(-2, 5, n)
        saturated = rng.random(n) < 0.5
        tau = np.where(rng.random(n) < 0.5, 1.0, -1.0)
        d0 = 1e-3 * gamma * (W.T @ v)
        d = np.zeros(n)
        projected_step(W, v, gamma, 1e-3, d, D, saturated, tau, np.empty((n, n)), np.empty(n), np.zeros(n, bool))
        scale = np.abs(D).max() * np.abs(d0).max()
        demand_change = tau * (D @ d)
        assert (demand_change[saturated] <= 1e-12 * scale).all()
        if (tau * (D @ d0))[saturated].max(initial=-1.0) <= 0:
            plain = np.zeros(n)
            gradient_step(W, v, gamma, 1e-3, plain)
            np.testing.assert_allclose(d, plain, rtol=1e-14, atol=0)  # the law's own update, to rounding
        else:
            violated += 1
            assert abs(((d0 - d) / gamma) @ d) <= 1e-10 * (d0 / gamma) @ d0
    assert violated > 100


def test_the_policy_is_checked_and_said(irb):
    import soarobot.control.adaptive  # noqa: F401 - registers the full-vector laws

    with pytest.raises(SoarobotError, match=r"saturation must be one of \['none', 'freeze', 'project'\].*'clamp'"):
        make_controller("act", irb, saturation="clamp")
    with pytest.raises(SoarobotError, match="'project' needs regressor 'soa'"):
        make_controller("act", irb, regressor="thesis", saturation="project")
    with pytest.raises(SoarobotError, match=r"saturation must be one of \['none', 'freeze'\]"):
        make_controller("slotine-li-full", irb, saturation="project")
    with pytest.raises(SoarobotError, match="no parameter"):
        make_controller("ctc", irb, saturation="freeze")
    assert make_controller("act-full", irb).config()["saturation"] == "freeze"  # the full-vector laws' default
    assert make_controller("slotine-li", irb).config()["saturation"] == "none"


def test_simulate_takes_saturation_for_the_adaptive_laws(tmp_path, capsys):
    out = tmp_path / "run"
    argv = [
        "simulate",
        "--controller",
        "slotine-li",
        "--plant",
        "soa",
        "--duration",
        "0.05",
        "--saturation",
        "freeze",
        "--no-figures",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    assert json.loads((out / "config.json").read_text())["controller"]["saturation"] == "freeze"
    capsys.readouterr()
    assert (
        main(["simulate", "--controller", "ctc", "--saturation", "freeze", "--out", str(tmp_path / "x")])
        == EXIT_BAD_INPUT
    )
    assert "--saturation do not apply to controller 'ctc'" in capsys.readouterr().err


def test_the_study_runs_the_fast_scenario_frozen():
    from soarobot.study.scenarios import load_config

    s = load_config(only=["sine-fast-x1.5-freeze"]).scenarios[0]
    assert s.group == "thesis" and s.mass_factor == 1.5
    assert s.controllers == ("ctc", "craig-500-freeze", "craig-thesis-freeze", "craig-freeze", "slotine-li-freeze")
    assert all(s.controller_params[c]["saturation"] == "freeze" for c in s.controllers[1:])
    plain = load_config(only=["sine-fast-x1.5"]).scenarios[0]
    for c in s.controllers[1:]:  # the same laws and parameters as sine-fast-x1.5's, frozen
        base = c.removesuffix("-freeze")
        assert {k: v for k, v in s.controller_params[c].items() if k != "saturation"} == plain.controller_params[base]
        assert s.law(c) == plain.law(base)
