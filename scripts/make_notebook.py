"""Write docs/notebooks/own-arm.ipynb, the notebook tutorial (your own arm from its URDF), without outputs.
tests/test_notebook.py executes it and checks its outputs; edit the cells here and run this script again.

    python scripts/make_notebook.py
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

PATH = Path(__file__).resolve().parents[1] / "docs" / "notebooks" / "own-arm.ipynb"

CELLS = [
    (
        "md",
        """# Your own arm, from its URDF to an identified model

This notebook takes a public arm that soarobot does not ship, the Universal Robots UR5 of
[example-robot-data](https://github.com/Gepetto/example-robot-data) (installed by soarobot's `test` extra), from
its URDF through the steps of the command-line tutorial (docs/tutorial-own-robot.md), in Python: inspect the
model, validate it against Pinocchio and MuJoCo, simulate two controllers on a MuJoCo plant exported from the
URDF, compare them over a small set of scenarios, identify the arm's dynamics, and control it with the
identified model. Every run is short (a second or two) so that the whole notebook runs in about a minute;
tests/test_notebook.py executes it. For your own arm, point `URDF` at its file.""",
    ),
    (
        "code",
        """%matplotlib inline
from importlib import metadata
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import soarobot as so
from soarobot.plant import MujocoPlant

dist = metadata.distribution("example-robot-data")
URDF = next(str(dist.locate_file(f)) for f in dist.files if str(f).endswith("ur_description/urdf/ur5_robot.urdf"))
arm = so.load_robot(URDF)
print(arm)""",
    ),
    (
        "md",
        """## Inspect: the model as soarobot reads it

Joints, limits, the bodies after merging fixed links, the tip, and any warning met while reading the file
(`soarobot inspect`).""",
    ),
    (
        "code",
        """from soarobot.recursions.model_report import describe, load_with_warnings

chain, seen = load_with_warnings(URDF)
print(describe(chain, seen))""",
    ),
    (
        "md",
        """## Validate: the same dynamics in SOA, Pinocchio and MuJoCo

Pinocchio reads the URDF itself; MuJoCo reads the MJCF soarobot writes from the chain. The numbers are the
largest relative differences over seeded random states (`soarobot validate`).""",
    ),
    (
        "code",
        """from soarobot.recursions.validate import validate

report = validate(arm, urdf_path=URDF, samples=3, seed=0)
print(report.table())
print(f"validation: max relative difference {report.worst:.1e}, below 1e-8: {report.worst < 1e-8}")""",
    ),
    (
        "md",
        """## Simulate: computed torque against Slotine–Li

The controller's model has every link's mass, first moment and inertia 1.3 times the true ones; the plant is
MuJoCo running the MJCF exported from the URDF (`MujocoPlant.from_chain`). The joint sinusoid's amplitudes and
frequency come from the arm's own ranges and speed limits.""",
    ),
    (
        "code",
        """T = 2.0
trajectory = so.make_trajectory("joint-sine", arm, T)
runs = {}
for name in ("ctc", "slotine-li"):
    controller = so.make_controller(name, arm.scaled(1.3))
    runs[name] = so.simulate(controller, trajectory, MujocoPlant.from_chain(arm), T)
    m = runs[name].metrics
    print(f"{name:10s} rms joint error {m['rms']:.2e} rad, tip {m['tip_position_rms_mm']:.2f} mm rms")

fig, axes = plt.subplots(1, 2, figsize=(10, 3.2), sharey=True)
for ax, (name, r) in zip(axes, runs.items()):
    ax.plot(r.time, np.degrees(r.error))
    ax.set(title=name, xlabel="time (s)")
axes[0].set_ylabel("joint error (deg)")
axes[1].legend(arm.joint_names, fontsize=7, ncol=2)
plt.show()""",
    ),
    (
        "md",
        """## A small comparison: two mass mismatches, two laws

The scenarios of a study, by names and numbers (`so.Scenario`, what `soarobot simulate` and a study file
take), here with the URDF as the robot: the robot's MJCF is exported for each run.""",
    ),
    (
        "code",
        """table = {}
for factor in (1.0, 1.5):
    for name in ("ctc", "slotine-li"):
        r = so.run_scenario(so.Scenario(name, "joint-sine", factor, 1.0, robot=URDF))
        table[(name, factor)] = r.metrics["rms_second_half"]
for (name, factor), rms in table.items():
    print(f"{name:10s} masses x{factor:g}: rms error, second half {rms:.2e} rad")

fig, ax = plt.subplots(figsize=(5, 3))
for k, name in enumerate(("ctc", "slotine-li")):
    ax.bar(np.arange(2) + 0.4 * k, [table[(name, f)] for f in (1.0, 1.5)], width=0.4, label=name)
ax.set(xticks=[0.2, 1.2], xticklabels=["masses known", "masses x1.5"], ylabel="rms error, 2nd half (rad)")
ax.legend()
plt.show()""",
    ),
    (
        "md",
        """## Identify the arm's dynamics

`run_identification` excites the arm on a MuJoCo plant of a made-up "true" arm (the CAD masses perturbed,
seeded), records, estimates the base parameters and writes the identified model (`model.toml`) and the arm it
measured (`measured_robot.toml`) into a folder (`soarobot identify`; `quick=True` is the short excitation
search).""",
    ),
    (
        "code",
        """from soarobot.identification.run import run_identification

run_identification(arm, "ur5-identified", quick=True, seed=0, progress=None)
print(Path("ur5-identified/summary.txt").read_text())
identified = so.load_robot("ur5-identified/model.toml")
measured = so.load_robot("ur5-identified/measured_robot.toml")
print("link masses (kg): CAD", np.round(arm.masses, 3))
print("                  measured", np.round(measured.masses, 3))
print("                  identified", np.round(identified.masses, 3))""",
    ),
    (
        "md",
        """## Control with the identified model

The plant now runs the measured arm (`plant_model`); computed torque uses the CAD model, then the identified
one with its friction fed forward (`simulate --plant-model ... --model ...`).""",
    ),
    (
        "code",
        """on_measured = so.Scenario("ctc", "joint-sine", 1.0, 2.0, robot=URDF,
                          plant_model="ur5-identified/measured_robot.toml")
cad = so.run_scenario(on_measured)
ident = so.run_scenario(on_measured.replace(model="ur5-identified/model.toml", friction_feedforward="full"))
print(f"rms joint error with the CAD model {cad.metrics['rms']:.2e} rad, "
      f"with the identified model {ident.metrics['rms']:.2e} rad")

fig, ax = plt.subplots(figsize=(6, 3))
ax.semilogy(cad.time, np.linalg.norm(cad.error, axis=1), label="CAD model")
ax.semilogy(ident.time, np.linalg.norm(ident.error, axis=1), label="identified model")
ax.set(xlabel="time (s)", ylabel="|e| (rad)", title="computed torque on the measured arm")
ax.legend()
plt.show()""",
    ),
    (
        "md",
        """## Next

- `soarobot animate RUN --out run.mp4` (or `so.simulate(...).save("run")` then `soarobot.render.animate`)
  replays a run on the arm's meshes.
- docs/python-api.md has the Python of every command; docs/writing-a-controller.md a law of your own.
- `soarobot study --config FILE` runs a study file with `robot = "path/to/arm.urdf"`.""",
    ),
]


def notebook():
    nb = new_notebook()
    nb.cells = [new_markdown_cell(text) if kind == "md" else new_code_cell(text) for kind, text in CELLS]
    nb.metadata = {
        "kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
        "language_info": {"name": "python"},
    }
    return nb


if __name__ == "__main__":
    PATH.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(notebook(), str(PATH))
    print(f"wrote {PATH}")
