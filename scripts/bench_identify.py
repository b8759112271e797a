"""Time identification from 10 s of 1 kHz data (10 000 samples, 6 joints) on the IRB 6620: the least squares
(regressor, condition number, OLS and WLS) and the physically consistent fit (cvxpy + Clarabel), each the best
of 3 runs, with the zero-phase filtering timed apart. Data: the exact torques of a perturbed IRB 6620 (links
×0.8…1.2, viscous 30 N·m·s/rad, Coulomb 15 N·m) on a Fourier excitation, plus 2 N·m Gaussian torque noise.

Then issue 29 item 5: the whole identification of a 7-joint arm (the Panda), 10 000 samples, from the
base-parameter map to the consistent fit, excitation search included: in this process (best and worst of 3),
in a fresh interpreter (numba's compilations from its disk cache; best and worst of 3), and in a fresh
interpreter with numba's cache empty (the first run after an install, every kernel compiled).

Run: python scripts/bench_identify.py > scripts/bench_identify.txt (output committed beside it)."""

import time

import numpy as np

import soarobot as so
from soarobot.bench.suite import machine
from soarobot.identification import pipeline as pl
from soarobot.identification.base import base_parameters
from soarobot.identification.data import Record, prepare
from soarobot.identification.excitation import optimise_excitation
from soarobot.recursions.regressors import parameter_vector


def irb6620_bench():
    chain = so.load_irb6620()
    truth = chain.scaled(np.linspace(0.8, 1.2, 6)).replace(damping=np.full(6, 30.0), friction=np.full(6, 15.0))
    t0 = time.perf_counter()
    base = base_parameters(chain, friction=True)
    t_base = time.perf_counter() - t0
    t0 = time.perf_counter()
    traj, cond = optimise_excitation(chain, base, groups={"friction": True}, seed=0)
    t_exc = time.perf_counter() - t0
    t = np.arange(10_000) * 1e-3
    q, qd, qdd = traj.sample(t)
    tau = so.inverse_dynamics_batch(truth, q, qd, qdd) + truth.friction * np.sign(qd)
    tau += np.random.default_rng(0).normal(scale=2.0, size=tau.shape)
    raw = Record(t, q + np.random.default_rng(1).normal(scale=1e-6, size=q.shape), tau)
    prepare(raw, 10.0)  # compile the filter
    t0 = time.perf_counter()
    prepare(raw, 10.0)
    t_filter = time.perf_counter() - t0
    exact = Record(t, q, tau, qd, qdd)
    pl.identify(chain, exact, base, consistent_fit=False)  # compile the batched regressor
    ls, con = [], []
    for _ in range(3):
        res = pl.identify(chain, exact, base)
        ls.append(res.timings["least_squares_s"])
        con.append(res.timings["consistent_s"])
    beta = base.base(parameter_vector(truth, friction=True))
    m = machine()
    print(f"machine: {m['cpu']}, {m['logical_cpus']} logical CPUs, load average {m['load_average']}, {m['date']}")
    print(f"IRB 6620, {len(t)} samples x 6 joints, {base.rank} base parameters of {base.layout.size}")
    print(f"base-parameter map (150 random states, pivoted QR)   {t_base:7.2f} s")
    print(f"excitation search (40 candidates + 60 refinements)   {t_exc:7.2f} s  (condition number {cond:.1f})")
    print(f"zero-phase filter and differentiation (q and tau)     {t_filter:7.3f} s")
    print(f"least squares: regressor, condition, OLS, WLS         {min(ls):7.3f} s  (limit 2 s)")
    print(
        f"consistent fit (cvxpy + {res.consistent.notes['solver']})                   {min(con):7.3f} s  (limit 30 s)"
    )
    print(
        f"WLS largest base-parameter error / its std            {np.max(np.abs(res.wls.beta - beta) / np.sqrt(np.diag(res.wls.cov))):7.2f}"
    )
    print(
        f"consistent fit smallest pseudo-inertia eigenvalue     {res.consistent.notes['min_pseudo_inertia_eigenvalue']:.3g}"
    )


# issue 29 item 5: a 7-joint arm (example-robot-data's Panda), 10 000 samples, the whole identification from the
# base-parameter map to the consistent fit, excitation search included; warm (compiled code already loaded in
# this process) and cold (a fresh interpreter: numba's cached compilations loaded from disk, or compiled)
def seven_joint_pipeline():
    import os
    import sys

    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
    from helpers import erd_path

    panda = so.SerialChain.from_urdf(erd_path("panda_description/urdf/panda.urdf"), tip_link="panda_hand_tcp")
    truth7 = panda.scaled(np.linspace(0.8, 1.2, 7)).replace(damping=np.full(7, 0.5), friction=np.full(7, 0.8))
    steps = {}
    t0 = time.perf_counter()
    base7 = base_parameters(panda, friction=True)
    steps["base-parameter map"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    traj7, _ = optimise_excitation(panda, base7, groups={"friction": True}, seed=0)
    steps["excitation search"] = time.perf_counter() - t0
    t7 = np.arange(10_000) * 1e-3
    q7, qd7, qdd7 = traj7.sample(t7)
    tau7 = so.inverse_dynamics_batch(truth7, q7, qd7, qdd7) + truth7.friction * np.sign(qd7)
    tau7 += np.random.default_rng(0).normal(scale=0.1, size=tau7.shape)
    t0 = time.perf_counter()
    data7 = prepare(Record(t7, q7 + np.random.default_rng(1).normal(scale=1e-6, size=q7.shape), tau7), 10.0)
    steps["zero-phase filter"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    res7 = pl.identify(panda, data7, base7)
    steps["least squares and consistent fit"] = time.perf_counter() - t0
    return base7, len(data7.time), steps, res7


def fresh(cache_dir=None) -> float:
    """The 7-joint total in a fresh interpreter: numba's compilations loaded from its disk cache, or, with an
    empty ``cache_dir`` (NUMBA_CACHE_DIR), compiled as on the first run after an install."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, **({"NUMBA_CACHE_DIR": cache_dir} if cache_dir else {}))
    return float(
        subprocess.run(
            [sys.executable, __file__, "--seven-joint-only"], capture_output=True, text=True, check=True, env=env
        ).stdout.split()[-1]
    )


if __name__ == "__main__":
    import sys
    import tempfile

    if "--seven-joint-only" in sys.argv:
        _, _, steps, _ = seven_joint_pipeline()
        print(sum(steps.values()))
        sys.exit(0)
    irb6620_bench()
    cold = [fresh() for _ in range(3)]
    with tempfile.TemporaryDirectory() as empty:
        first = fresh(empty)
    runs = [seven_joint_pipeline() for _ in range(3)]
    base7, n7, _, _ = runs[0]
    steps = {k: min(r[2][k] for r in runs) for k in runs[0][2]}
    totals = [sum(r[2].values()) for r in runs]
    print(
        f"Panda (7 joints), 10 000 samples ({n7} after the filter's ends), {base7.rank} base parameters of "
        f"{base7.layout.size}, the whole identification (in this process, compiled code loaded; each step's "
        "best of 3):"
    )
    for k, v in steps.items():
        print(f"  {k:38s} {v:7.2f} s")
    print(f"  {'total (best, worst of 3)':38s} {min(totals):7.2f} s  {max(totals):.2f} s  (limit 10 s)")
    print(
        f"  {'total in a fresh interpreter':38s} {min(cold):7.2f} s  {max(cold):.2f} s  (best, worst of 3; "
        "numba's compilations from its disk cache)"
    )
    print(f"  {'total, first run after an install':38s} {first:7.2f} s  (numba's cache empty: every kernel compiled)")
    print(f"load average after: {machine()['load_average']}")
