"""§4's claim checked: under computed torque a bounded disturbance ω(t) = 𝓜⁻¹τ_d (eq. 4.8) gives a bounded
tracking error, and the bound scales with ‖ω‖.

With the exact model the error obeys ë + K_v ė + K_p e = ω per joint (eq. 4.10 closed by the PD of eq. 4.13);
at K_p = 100, K_v = 20 the loop is critically damped, its impulse response h(t) = t e^{−10t} is ≥ 0 and
∫h = 1/K_p, so |e_i(t)| ≤ sup|ω_i| / K_p from a zero start. The script runs the study's sinusoid on the MuJoCo
plant with the bounded random load torque of ``soarobot.plant.disturbances`` at several amplitudes, computes ω along
each run from the recorded q, and plots the measured max |e_i| against sup|ω_i| / K_p (masses known), beside the
same runs with the model's masses ×2, where no such bound holds but the error still grows with ‖ω‖.

    python scripts/disturbance_bound.py [--out docs/figures/disturbance-bound.png] [--duration 10]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

import soarobot as so
from soarobot.plant.disturbances import from_config

BASE = [300.0, 450.0, 70.0, 1.5, 0.25, 0.01]  # N·m: about diag 𝓜(q₀) × 1 rad/s² (study/scenarios.toml)
SCALES = (0.25, 0.5, 1.0, 2.0, 4.0)
KP = 100.0


def run(scale: float, mass_factor: float, duration: float):
    items = [
        {
            "kind": "random",
            "target": "joint",
            "value": [scale * b for b in BASE],
            "bandwidth": 2.0,
            "components": 8,
            "seed": 1,
        }
    ]
    res = so.run_scenario(
        "ctc", "joint-sine", mass_factor, duration, disturbance=items, controller_params={"Kp": KP, "Kv": 20.0}
    )
    dist = from_config(items, 6)
    chain = so.load_irb6620()
    omega = np.array([np.linalg.solve(so.mass_matrix(chain, q), dist.joint_torque(t)) for t, q in zip(res.time, res.q)])
    return np.abs(res.error).max(axis=0), np.abs(omega).max(axis=0) / KP


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default="docs/figures/disturbance-bound.png")
    p.add_argument("--duration", type=float, default=10.0)
    args = p.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    calm = {f: np.abs(so.run_scenario("ctc", "joint-sine", f, args.duration).error).max(axis=0) for f in (1.0, 2.0)}
    rows = {f: [run(s, f, args.duration) for s in SCALES] for f in (1.0, 2.0)}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), sharey=False)
    for ax, f in zip(axes, (1.0, 2.0)):
        err = np.array([r[0] for r in rows[f]])
        bound = np.array([r[1] for r in rows[f]])
        for j in range(6):
            ax.loglog(bound[:, j], err[:, j], "o-", label=f"joint {j + 1}")
        lim = np.array([bound.min() / 2, bound.max() * 2])
        ax.loglog(lim, lim, "k--", lw=1, label="sup|ω|/K_p (§4's bound, exact model)")
        ax.set_xlabel("sup |ω_i| / K_p over the run (rad), ω = M(q)⁻¹τ_d (eq. 4.8)")
        ax.set_ylabel("max |e_i| over the run (rad)")
        ax.set_title(f"computed torque, model masses ×{f:g}" + (" (exact)" if f == 1.0 else ""))
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(
        "Bounded random load torque τ_d at ×0.25 … ×4 its study amplitude: the error stays bounded and scales with ‖ω‖",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(
        json.dumps(
            {
                "scales": SCALES,
                "without_disturbance_max_error_rad": {str(k): v.tolist() for k, v in calm.items()},
                **{
                    f"x{f:g}": {
                        "max_error_rad": [r[0].tolist() for r in rows[f]],
                        "bound_rad": [r[1].tolist() for r in rows[f]],
                    }
                    for f in rows
                },
            },
            indent=1,
        )
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
