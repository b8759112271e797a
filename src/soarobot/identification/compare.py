"""Closing the loop (issue 29 item 1): track on the robot that was identified with the CAD model, the identified
model and the identified model with its friction fed forward, under computed torque and Slotine–Li.

Each run is what ``soarobot simulate`` runs for the pair of commands in docs/identification.md: the plant is the
measured robot (its MJCF exported from it), the trajectory the robot's default joint sinusoid for DURATION
seconds, the laws at their default gains, and the controller's model

- "CAD": the nominal model as simulate uses it by default (``--friction-feedforward viscous``: the laws'
  damping term with the CAD file's damping, zero for the IRB 6620);
- "identified": model.toml without friction (``--model model.toml --friction-feedforward none``);
- "identified + friction": model.toml with its viscous and Coulomb friction fed forward
  (``--model model.toml --friction-feedforward full``);
- "measured robot": the plant's own model, friction fed forward: the floor no model can go below with these
  gains (``--model measured_robot.toml --friction-feedforward full``).

The margin is the CAD model's RMS joint error over each model's (> 1: the model tracks better than CAD), pooled
over the joints and per joint. The pooled RMS is dominated by the joint that tracks worst: on the IRB 6620 that
is the wrist's joint 6, whose link is light (M₆₆ ≈ 0.014 kg·m²), so that at the default K_p = 100 an error of
1 rad asks for 1.4 N·m, less than its Coulomb friction (1.9 N·m); it tracks only as well as its friction is
known.
"""

from __future__ import annotations

import tempfile

import numpy as np

from ..model.chain import SerialChain

DURATION = 10.0  # s
CONTROLLERS = ("ctc", "slotine-li")
# model name -> (which chain, friction mode of soarobot.control.feedforward.controller_with_friction)
MODELS = {
    "CAD": ("nominal", "viscous"),
    "identified": ("identified", "none"),
    "identified + friction": ("identified", "full"),
    "measured robot": ("measured", "full"),
}


def tracking_comparison(
    nominal: SerialChain,
    identified: SerialChain,
    measured: SerialChain,
    *,
    duration: float = DURATION,
    controllers=CONTROLLERS,
    progress=None,
) -> dict:
    """Every (controller, model) run of the module docstring on the MuJoCo plant of ``measured``: RMS joint error
    (pooled and per joint) and the margin over CAD."""
    from ..recursions.export import mjcf_for_chain
    from ..control.feedforward import controller_with_friction
    from ..plant.mujoco import MujocoPlant
    from ..simulation.scenario import make_trajectory
    from ..simulation.simulator import simulate

    say = progress or (lambda m: None)
    chains = {"nominal": nominal, "identified": identified, "measured": measured}
    traj = make_trajectory("joint-sine", nominal, duration)
    out = {"duration": duration, "trajectory": traj.config(), "controllers": {}}
    with tempfile.TemporaryDirectory(prefix="soarobot-compare-") as folder:
        mjcf = mjcf_for_chain(measured, folder, named=True)
        for c in controllers:
            rows = {}
            for name, (which, mode) in MODELS.items():
                ctrl = controller_with_friction(c, chains[which], mode, dt=1e-3)
                res = simulate(ctrl, traj, MujocoPlant(measured, mjcf), duration)
                m = res.metrics
                rows[name] = {
                    "rms": m["rms"],
                    "joint_rms": m["joint_rms"],
                    "max": m["max"],
                    "saturated_fraction": m["saturated_fraction"],
                }
                say(f"tracking on the measured robot, {c}, {name}: RMS joint error {m['rms']:.3e} rad")
            for r in rows.values():
                r["margin_over_CAD"] = rows["CAD"]["rms"] / r["rms"]
                r["joint_margin_over_CAD"] = (
                    np.asarray(rows["CAD"]["joint_rms"]) / np.asarray(r["joint_rms"])
                ).tolist()
            out["controllers"][c] = rows
    return out


def describe(comparison: dict) -> list[str]:
    """The comparison as lines of text (summary.txt)."""
    lines = [
        f"tracking on the measured robot (joint-sine {comparison['duration']:g} s, default gains): RMS joint "
        "error in rad, and the CAD model's over it"
    ]
    for c, rows in comparison["controllers"].items():
        for name, r in rows.items():
            per = " ".join(f"{x:.2e}" for x in r["joint_rms"])
            lines.append(
                f"  {c:10s} {name:22s} {r['rms']:.3e} (×{r['margin_over_CAD']:.3g}); per joint {per} "
                f"(×{' ×'.join(f'{m:.3g}' for m in r['joint_margin_over_CAD'])})"
            )
    return lines


def margins(comparison: dict) -> dict:
    """{controller: {model: margin over CAD}}."""
    return {
        c: {k: float(np.round(r["margin_over_CAD"], 6)) for k, r in rows.items()}
        for c, rows in comparison["controllers"].items()
    }
