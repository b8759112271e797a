"""The benchmark compares like with like: its Pinocchio counterparts compute the same numbers (no timing
is asserted here)."""

from __future__ import annotations

import numpy as np

import soarobot as so
from soarobot.bench import suite as bench


def test_pinocchio_counterparts_agree(tmp_path):
    chain = so.load_irb6620()
    model = bench.pinocchio_model(chain, str(tmp_path))
    rows = bench.per_call(chain, model, repeat=1)
    calls = [
        "inverse dynamics",
        "mass matrix",
        "bias forces",
        "forward dynamics",
        "tip Jacobian",
        "mass regressor",
        "gravity torques",
    ]  # each also with out=
    assert [r["quantity"] for r in rows] == (
        calls[:-1] + ["full regressor", "gravity torques"] + [c + " out=" for c in calls]
    )
    for r in rows:
        assert r["max_rel_diff"] < 1e-12, r


def test_bench_quick_runs_and_prints_every_ratio(monkeypatch, capsys):
    """`soarobot bench --quick` end to end, each timed loop cut to one call (no time is judged): every per-call
    row (with and without out=) and every controller-step row has its ratio against Pinocchio."""
    from soarobot.cli import main

    monkeypatch.setattr(bench, "_loops", lambda fn, target: (fn(), 1)[1])
    monkeypatch.setattr(bench, "SCALING_N_QUICK", (6, 25, 26))
    monkeypatch.setattr(bench, "DENSE_MAX_N_QUICK", 6)
    assert main(["bench", "--quick", "--batch", "20", "-q"]) == 0
    out = capsys.readouterr().out
    labels = (
        "inverse dynamics",
        "mass matrix",
        "bias forces",
        "forward dynamics",
        "tip Jacobian",
        "mass regressor",
        "gravity torques",
    )
    for row in [r for label in labels for r in (label, label + " out=")] + ["full regressor"]:  # it has no out=
        line = next((x for x in out.splitlines() if x.strip().startswith(row + " ") or x.strip() == row), None)
        assert line is not None, row
        ratio = float(line[len(row) + 2 :].split()[2])
        assert ratio > 0
    assert "controller" in out and "closed loop" in out


def test_scaling_chain_matches_pinocchio_and_fit(tmp_path):
    import pinocchio as pin

    for n in (1, 7, 30):
        chain = bench.scaling_chain(n)
        assert chain.dof == n and np.isclose(chain.masses.sum(), 1.0)
        model = bench.pinocchio_model(chain, str(tmp_path))
        q, qd, qdd = bench._state(chain, seed=n)
        tau = pin.rnea(model, model.createData(), q, qd, qdd)
        assert np.abs(so.inverse_dynamics(chain, q, qd, qdd) - tau).max() < 1e-12 * max(1.0, np.abs(tau).max())
    # the fit recovers a known power law
    ns = np.array([6, 12, 25, 50, 100, 200])
    assert abs(bench._exponent(ns, 3.0 * ns**1.5, 0) - 1.5) < 1e-12
    assert abs(bench._exponent(ns, 2.0 + ns, bench.FIT_FROM_N) - 1.0) < 0.05


def test_closed_loop_bench_rows_describe_the_runs():
    """One row per case, in order, with the steps of the run and its derived rates consistent (the wall times
    themselves are not compared: timing is not asserted)."""
    from soarobot.foundation.warmup import compile_laws_together

    cases = (
        ("ctc", "soa", "rk4", "compiled"),
        ("act", "mujoco", "rk4", "compiled"),
        ("ctc", "mujoco", "euler", "python"),
        ("slotine-li", "mujoco", "rk4", "compiled", "industrial"),
        ("act", "mujoco", "rk4", "own"),
    )
    with compile_laws_together():  # as soarobot bench runs it
        rows = bench.closed_loop(0.2, 1, cases=cases)
    assert [(r["controller"], r["plant"], r["integrator"], r["loop"]) for r in rows] == [c[:4] for c in cases]
    assert [r["preset"] for r in rows] == ["ideal"] * 3 + ["industrial", "ideal"]
    assert [r["substeps"] for r in rows] == [1, 1, 1, 4, 1]  # the industrial plant's 0.25 ms physics step
    # the compiled cases ran the one loop of all laws, "own" Craig's own loop, whatever the block said
    assert [r["together"] for r in rows] == [True, True, False, True, False]
    for row in rows:
        assert row["steps"] == round(0.2 / 1e-3)  # the duration at the 1 ms control period
        assert np.isclose(row["us_per_step"], row["wall_s"] / row["steps"] * 1e6, rtol=1e-12)
        assert np.isclose(row["real_time_factor"], row["duration_s"] / row["wall_s"], rtol=1e-12)
        assert np.isfinite(row["physics_us_per_step"])
        assert np.isclose(row["period_over_physics"], row["period_us"] / row["physics_us_per_step"], rtol=1e-12)
        # the free-motion mj_step exists for the MuJoCo plants only, a realistic one's per period of substeps
        assert (row["free_step_us"] is None) == (row["plant"] == "soa")
        if row["free_step_us"] is not None:
            assert np.isclose(row["period_over_free_step"], row["period_us"] / row["free_step_us"], rtol=1e-12)
