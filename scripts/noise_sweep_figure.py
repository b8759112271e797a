"""The noise sweep's figure and table: each law's error ÷ computed torque's against the q̇ noise σ_q̇, the mean
over the noise seeds with its 95 % t-interval, and where each law stops beating computed torque.

    soarobot sweep src/soarobot/sweep/irb6620-noise.toml --out noise-sweep
    python scripts/noise_sweep_figure.py noise-sweep [--out docs/figures/noise-sweep.png]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from soarobot.study.summary import mean_interval

LABELS = {"act": "Craig, eq. 5.27, Γ = 1.58e7 (the study's rule), q̈ filtered", "slotine-li": "Slotine–Li, Γ = 500"}
RATIOS = (
    ("ratio_rms_second_half", "joint RMS ÷ computed torque's"),
    ("ratio_tip_position_rms_mm_second_half", "tip RMS ÷ computed torque's"),
)


def table(data: dict) -> dict:
    """{ratio: {controller: [(σ_q̇, mean_interval over the seeds), …]}}."""
    ctrl, sigma = np.array(data["controller"]), np.array(data["noise_qd"], float)
    out = {}
    for key, _ in RATIOS:
        r = np.array(data[key], float)
        out[key] = {
            c: [(float(s), mean_interval(r[(ctrl == c) & (sigma == s)])) for s in np.unique(sigma)] for c in LABELS
        }
    return out


def crossing(rows) -> float | None:
    """The smallest σ_q̇ of the sweep at which the mean ratio is ≥ 1 (the law no longer beats computed torque)."""
    for s, r in rows:
        if r["mean"] >= 1.0:
            return s
    return None


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("folder", help="the sweep's output folder (results.parquet)")
    p.add_argument("--out", default="docs/figures/noise-sweep.png")
    args = p.parse_args(argv)
    data = pq.read_table(Path(args.folder) / "results.parquet").to_pydict()
    t = table(data)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, (key, title) in zip(axes, RATIOS):
        for c, rows in t[key].items():
            s = np.array([x for x, _ in rows])
            x = np.where(s > 0, s, s[s > 0].min() / 10)  # σ = 0 (the ideal plant) drawn a decade left
            m = np.array([r["mean"] for _, r in rows])
            lo, hi = np.array([r["low"] for _, r in rows]), np.array([r["high"] for _, r in rows])
            ax.loglog(x, m, "o-", label=LABELS[c])
            ax.fill_between(x, np.maximum(lo, 1e-4), hi, alpha=0.25)
        ax.axhline(1.0, color="k", ls="--", lw=1, label="computed torque")
        ax.axvline(1e-5, color="grey", ls=":", lw=1, label="industrial encoder level")
        ax.set_xlabel("σ of the q̇ measurement (rad/s); leftmost point: none")
        ax.set_ylabel(title)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    seeds = sorted({r["n"] for rows in t[RATIOS[0][0]].values() for _, r in rows})
    fig.suptitle(
        f"IRB 6620, joint sinusoid, model masses ×2: mean over {'/'.join(map(str, seeds))} noise seeds, "
        "band: 95 % t-interval",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    report = {
        key: {
            c: {"stops_beating_ctc_at_sigma_qd": crossing(rows), "rows": [{"sigma_qd": s, **r} for s, r in rows]}
            for c, rows in t[key].items()
        }
        for key, _ in RATIOS
    }
    print(json.dumps(report, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
