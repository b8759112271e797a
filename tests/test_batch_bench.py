"""The benchmark compares like with like: its Pinocchio counterparts compute the same numbers (no timing
is asserted here)."""

from __future__ import annotations

import numpy as np

import soarobot as so
from soarobot import bench


def test_pinocchio_counterparts_agree(tmp_path):
    chain = so.load_irb6620()
    model = bench.pinocchio_model(chain, str(tmp_path))
    rows = bench.per_call(chain, model, repeat=1)
    assert [r["quantity"] for r in rows] == ["inverse dynamics", "mass matrix", "bias forces", "forward dynamics",
                                             "tip Jacobian", "mass regressor"]
    for r in rows:
        assert r["max_rel_diff"] < 1e-12, r
        assert r["soa_us"] > 0 and r["pin_us"] > 0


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


def test_closed_loop_bench_puts_the_physics_under_the_whole_period():
    rows = bench.closed_loop(0.2, 1, cases=(("ctc", "soa", "rk4", "compiled"), ("act", "mujoco", "rk4", "compiled"),
                                            ("ctc", "mujoco", "euler", "python")))
    for row in rows:
        assert row["steps"] == 200
        assert 0 < row["physics_us_per_step"] < row["us_per_step"]
    # RK4 evaluates the dynamics four times per step, Euler once
    assert rows[1]["physics_us_per_step"] > 2 * rows[2]["physics_us_per_step"]
