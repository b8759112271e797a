"""The study's own identification (issue 28 item 3: a fair computed-torque baseline): before the runs, the
robot that a scenario's plant runs is identified as ``soarobot identify`` would, on the same realistic plant,
and the controllers that ask for it get the identified model.

A scenario with ``plant_model = "identified"`` runs the robot the identification measured: ``soarobot
identify``'s made-up true robot (the nominal links scaled by seeded factors in [0.8, 1.2], joint friction
added; :func:`soarobot.identification.run.true_robot`, seed 0), so that the identified model describes the
plant it is used on, while the scenario's other controllers keep the nominal (CAD) model. A controller with
``model = "identified"`` takes the model identified from the plant's own sensing chain and drive currents
(``model.toml``: its links' base parameters, friction and the drives' armature), usually with
``friction_feedforward = "full"``.

The identification runs once per study, in ``<study>/identified/``, with the realistic preset of the scenarios
that use it (one preset for all of them) and its Stribeck friction off (``SENSING_PLANT_SET``, as ``soarobot
identify --plant-preset`` has it); ``done.json`` there, written last, records what it was run with, so that a
resumed study reuses it only if nothing changed. The runs' job specs carry the SHA-256 of the two files, so
that a run made with another identification is not kept on resume.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import replace

from ..foundation.errors import SoarobotError
from ..foundation.runs import read_json, write_atomic, write_json
from .scenarios import IDENTIFIED, StudyConfig

FOLDER = "identified"
MODEL, PLANT = "model.toml", "plant_robot.toml"  # the identified model, the robot the plant runs
SEED = 0  # the identification's seed: its excitation and its made-up true robot


def _wanted(config: StudyConfig) -> list:
    """The scenarios that use the identification."""
    return [
        s
        for s in config.scenarios
        if s.plant_model == IDENTIFIED or any(r.get("model") == IDENTIFIED for r in s.controller_runs.values())
    ]


def _preset(config: StudyConfig, scenarios: list) -> str:
    presets = {s.plant_settings.get("plant_preset", config.run.get("plant_preset", "ideal")) for s in scenarios}
    if len(presets) > 1:
        names = [s.name for s in scenarios]
        raise SoarobotError(
            f"{config.source}: the scenarios {names} use the study's identification with different plant "
            f"presets {sorted(presets)}; it is made once, on one preset"
        )
    return presets.pop()


def _sha256(folder: str) -> str:
    h = hashlib.sha256()
    for name in (MODEL, PLANT):
        with open(os.path.join(folder, name), "rb") as f:
            h.update(f.read())
    return h.hexdigest()


def identify_for_study(config: StudyConfig, out_dir: str, quick: bool, say) -> StudyConfig:
    """``config`` with every ``"identified"`` plant model and controller model replaced by the files of the
    study's identification (module docstring), which is run into ``out_dir``/identified/ unless a finished one
    made with the same settings is there. Unchanged when no scenario asks for it."""
    scenarios = _wanted(config)
    if not scenarios:
        return config
    from ..identification.output import parameter_toml
    from ..identification.run import run_identification, true_robot
    from ..model.robots import load_robot

    preset = _preset(config, scenarios)
    robot = config.run.get("robot", "irb6620")
    folder = os.path.join(out_dir, FOLDER)
    settings = {"robot": robot, "tip_link": config.run.get("tip_link"), "preset": preset, "quick": quick, "seed": SEED}
    done = os.path.join(folder, "done.json")
    record = read_json(done) if os.path.isfile(done) else {}
    if record.get("settings") != settings:
        nominal = load_robot(robot, tip_link=config.run.get("tip_link"))
        say(
            f"identifying the robot that {len({s.base or s.name for s in scenarios})} scenario(s) run, on the {preset!r} plant (soarobot "
            f"identify{' --quick' if quick else ''}{'' if preset == 'ideal' else f' --plant-preset {preset}'}), "
            f"into {folder}"
        )
        run_identification(
            nominal,
            folder,
            seed=SEED,
            quick=quick,
            plant_preset=None if preset == "ideal" else preset,
            progress=lambda m: say(f"  identify: {m}"),
        )
        note = (
            f"the robot the study's identification measured (soarobot identify's true robot, seed {SEED}): the "
            f"plant of the scenarios with plant_model = {IDENTIFIED!r}; the realistic plant adds its own motors"
        )
        write_atomic(os.path.join(folder, PLANT), parameter_toml(true_robot(nominal, SEED), note))
        record = {"settings": settings, "sha256": _sha256(folder)}
        write_json(done, record)
    paths = {
        "plant": os.path.abspath(os.path.join(folder, PLANT)),
        "model": os.path.abspath(os.path.join(folder, MODEL)),
    }
    digest = record["sha256"]

    def resolved(s):
        if s not in scenarios:
            return s
        runs = {
            c: {**r, "model": paths["model"]} if r.get("model") == IDENTIFIED else r
            for c, r in s.controller_runs.items()
        }
        return replace(
            s,
            plant_model=paths["plant"] if s.plant_model == IDENTIFIED else s.plant_model,
            controller_runs=runs,
            identified=digest,
        )

    return replace(config, scenarios=tuple(resolved(s) for s in config.scenarios))
