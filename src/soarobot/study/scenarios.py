"""The study's configuration: the TOML file of scenarios, read and checked before anything runs. The shipped file
has two groups: ``thesis`` (chapter 6: the model's masses wrong by a factor) and ``uncertainty`` (issue 16: a true
robot with an unknown payload, per-parameter inertia errors or friction, :mod:`soarobot.plant.uncertainty`)."""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..foundation.checks import positive_number, read_text_file
from ..foundation.errors import SoarobotError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

DEFAULT_CONFIG = Path(__file__).with_name("scenarios.toml")
# the controllers a [controller.NAME] can run: soarobot.control's, and soarobot.control.adaptive's full-vector laws
# (act-full: Craig, slotine-li-full: Slotine–Li, on the parameter set `params`)
LAWS = ("ctc", "act", "slotine-li", "pdg", "act-full", "slotine-li-full")
FULL_VECTOR_LAWS = ("act-full", "slotine-li-full")
CONTROLLER_LABELS = {
    "ctc": "computed torque",
    "act": "adaptive (Craig)",
    "slotine-li": "adaptive (Slotine–Li)",
    "pdg": "PD + gravity",
    "act-full": "Craig, full vector",
    "slotine-li-full": "Slotine–Li, full vector",
}
# A scenario's group: `soarobot study` runs "thesis" by default, --group uncertainty or all the others.
GROUPS = ("thesis", "uncertainty", "realistic", "disturbance", "tree")
GAINS = ("as-given", "rated-load")  # a scenario's feedback gains: the [controller] tables' own, or for the rated load
TRAJECTORY_NAMES = ("joint-sine", "ellipse", "point-to-point", "csv")  # the types a [trajectory.NAME] can be
# A scenario of a kinematic tree (soarobot.study.tree, issue 30): its own `robot` ("baxter", example-robot-data's,
# or a tree's URDF) and `hands` (its two hand links), the trajectory of type "dual-ellipse" (both hands on mirrored
# ellipses, soarobot.simulation.dual_arm); [run]'s robot is the chain scenarios'.
TREE_TRAJECTORIES = ("dual-ellipse",)
# robot: a shipped name, a URDF or a parameter file, and tip_link another tip of it; model: a parameter file or URDF
# for the controllers instead of the robot (e.g. from soarobot identify); mjcf: the MuJoCo plant's
# file (default: the shipped one, or one exported from the robot into the study folder). Relative paths are
# relative to the study file's folder, as in a sweep file. plant_model: a parameter file or URDF the plant runs
# instead of the robot (e.g. identify's measured_robot.toml); friction_feedforward: none, viscous (default) or full
# (soarobot.simulation.scenario.FRICTION_FEEDFORWARD).
RUN_KEYS = {
    "robot": str,
    "tip_link": str,
    "model": str,
    "plant": str,
    "mjcf": str,
    "control_dt": float,
    "physics_dt": float,
    "integrator": str,
    "acceleration": str,
    "controllers": list,
    "quick_duration": float,
    "allow_unstable": bool,
    "adaptation_time": float,
    "plant_preset": str,
    "plant_set": dict,
    "plant_model": str,
    "friction_feedforward": str,
}
# the true robot of an uncertainty scenario: `payload` (a preset of soarobot.plant.uncertainty, carried from
# `pickup_time` s on), every link's 10 parameters perturbed by `inertia_spread` with `inertia_seed`, and
# `friction` ("assumed": soarobot.plant.uncertainty.assumed_friction); `gains` as GAINS
TRUTH_KEYS = ("payload", "pickup_time", "inertia_spread", "inertia_seed", "friction", "friction_scale")
# a scenario's own plant settings, beside [run]'s: measurement noise (σ of q, q̇, q̈), the q̈ the laws get, its
# filter, a disturbance (soarobot.plant.disturbances: a list of term tables), and the realistic plant's preset and
# per-part overrides (soarobot.plant.realistic: plant_preset, plant_set); `seeds` = N runs it over the noise
# seeds 0 … N − 1 (scenarios NAME-s0 … NAME-sN−1, summarised as means with 95 % intervals)
PLANT_SETTINGS = ("noise", "acceleration", "filter_cutoff", "disturbance", "plant_preset", "plant_set")
# A scenario's plant_model and a [controller.NAME]'s model (beside its law's parameters): a parameter file or URDF
# the plant runs, or the controller takes as its model, instead of the robot; or IDENTIFIED: what the study's
# own identification gives (soarobot.study.identified: the robot it measures, the model it identifies).
# A controller's friction_feedforward: what it makes of its model's joint friction (FRICTION_FEEDFORWARD).
IDENTIFIED = "identified"
ADAPTATION_TIME = 0.1  # s, [run] adaptation_time when the file gives none
CONTROLLER_RUN_KEYS = ("model", "friction_feedforward")
SCENARIO_KEYS = {
    "name",
    "group",
    "thesis",
    "title",
    "trajectory",
    "mass_factor",
    "duration",
    "controllers",
    "gains",
    "seeds",
    "plant_model",
    "robot",
    "hands",
    *TRUTH_KEYS,
    *PLANT_SETTINGS,
}
# keys that name or describe rather than set: they need no provenance tag
UNTAGGED = {"label", "law", "type", "name", "title", "thesis", "trajectory", "group"}
TAG_KINDS = ("thesis", "chosen")
DONE = "done.json"  # written last in a run folder: the job it holds finished


@dataclass(frozen=True)
class Scenario:
    """One scenario: a trajectory tracked by each of ``controllers`` with the model's masses ×``mass_factor``
    (one factor, or one per link). ``laws`` maps each controller name to the soarobot.control law it runs,
    ``labels`` to its label in tables and figures."""

    name: str
    title: str
    thesis: str
    trajectory: str
    trajectory_params: dict
    mass_factor: float | tuple
    duration: float
    controllers: tuple[str, ...]
    controller_params: dict = field(default_factory=dict)  # name -> parameters
    trajectory_type: str = ""
    laws: dict = field(default_factory=dict)
    labels: dict = field(default_factory=dict)
    group: str = "thesis"
    payload: str | None = None  # a payload preset the plant carries from pickup_time on (None: none)
    pickup_time: float = 0.0
    inertia_spread: float = 0.0  # 0: the links as the model has them
    inertia_seed: int = 0
    friction: str | None = None  # "assumed": the joints have soarobot.plant.uncertainty.assumed_friction
    friction_scale: float | tuple | None = None  # × that friction, per joint or for all
    gains: str = "as-given"
    plant_settings: dict = field(default_factory=dict)  # PLANT_SETTINGS given, and "seed" for a seeded copy
    plant_model: str | None = None  # a file the plant runs instead of the robot, or IDENTIFIED
    controller_runs: dict = field(default_factory=dict)  # name -> its CONTROLLER_RUN_KEYS given
    identified: str = ""  # the SHA-256 of the study's identification's files, once they are made
    base: str = ""  # the scenario's name before its expansion over seeds ("" when it has none)
    robot: str | None = None  # a tree scenario's own robot (soarobot.study.tree); None: [run]'s chain
    hands: tuple = ()  # the tree's two hand links (() : the dual-arm scenario's default)

    @property
    def truth(self) -> dict:
        """What makes the plant's robot differ from the model beyond the mass factor ({} for a thesis scenario)."""
        out = {}
        if self.payload is not None:
            out.update(payload=self.payload, pickup_time=self.pickup_time)
        if self.inertia_spread:
            out.update(inertia_spread=self.inertia_spread, inertia_seed=self.inertia_seed)
        if self.friction is not None:
            out["friction"] = self.friction
            if self.friction_scale is not None:
                out["friction_scale"] = self.friction_scale
        return out

    @property
    def uniform(self) -> bool:
        """Whether every link's mass is wrong by the same factor."""
        return not isinstance(self.mass_factor, tuple) or len(set(self.mass_factor)) == 1

    def law(self, controller: str) -> str:
        return self.laws.get(controller, controller)

    def job(self, controller: str) -> dict:
        """What of this scenario determines the run of ``controller`` (a job spec's fields beside its "run"
        settings, soarobot.study.runner and soarobot.study.tree)."""
        return {
            "scenario": self.name,
            "controller": controller,
            "law": self.law(controller),
            "trajectory": self.trajectory_type or self.trajectory,
            "trajectory_params": self.trajectory_params,
            "mass_factor": self.mass_factor,
            "duration": self.duration,
            "controller_params": self.controller_params.get(controller, {}),
        }

    def label(self, controller: str) -> str:
        return self.labels.get(controller, CONTROLLER_LABELS.get(controller, controller))


@dataclass(frozen=True)
class StudyConfig:
    run: dict
    scenarios: tuple[Scenario, ...]
    source: str
    provenance: dict = field(default_factory=dict)  # "section.name.key" -> "thesis ...: ..." / "chosen: ..."
    quick: bool = False  # loaded with quick: the durations are quick_duration (and the identification --quick)

    def scenario(self, name: str) -> Scenario:
        for s in self.scenarios:
            if s.name == name:
                return s
        raise SoarobotError(f"no scenario {name!r} in {self.source}; there are {[s.name for s in self.scenarios]}")


def _finite_numbers(value, what: str):
    """Trajectory parameters: numbers or lists of numbers must be finite."""
    items = value if isinstance(value, list) else [value]
    for v in items:
        if isinstance(v, (int, float)) and not isinstance(v, bool) and not math.isfinite(v):
            raise SoarobotError(f"{what} has a value that is not finite: {value!r}")
    return value


def _table(value, what: str) -> dict:
    if not isinstance(value, dict):
        raise SoarobotError(f"{what} must be a table, got {value!r}")
    return value


def _mass_factor(value, what: str):
    """One factor > 0 for every link, or a list of them (one per link; the length is checked against the robot
    before the runs)."""
    if isinstance(value, list):
        if not value:
            raise SoarobotError(f"{what} must be a number or a non-empty list of numbers, got []")
        return tuple(positive_number(v, what) for v in value)
    return positive_number(value, what)


def _beside(config, name: str) -> str:
    """A relative file name of a study file resolved against that file's folder; a shipped robot's name (no
    file extension) and an absolute path as given."""
    if not os.path.splitext(name)[1] or os.path.isabs(name):
        return name
    return os.path.join(os.path.dirname(os.path.abspath(config)), name)


def _named_sections(raw: dict, kind: str, known, path, kind_key: str) -> dict:
    """The [kind.NAME] tables, each of a known kind (``kind_key``, default NAME) and every number in them
    finite; returns NAME -> (its kind, its other settings)."""
    sections = _table(raw.get(kind, {}), f"{path}: [{kind}]")
    out = {}
    for name, params in sections.items():
        params = dict(_table(params, f"{path}: [{kind}.{name}]"))
        of = params.pop(kind_key, name)
        if of not in known:
            raise SoarobotError(f"{path}: [{kind}.{name}] {kind_key} {of!r} is not one of {list(known)}")
        label = params.pop("label", None)
        if label is not None and not isinstance(label, str):
            raise SoarobotError(f"{path}: [{kind}.{name}] label must be a string, got {label!r}")
        for k, v in params.items():
            _finite_numbers(v, f"{path}: [{kind}.{name}] {k}")
        if isinstance(params.get("gamma"), str) and params["gamma"] != "rule":
            raise SoarobotError(
                f'{path}: [{kind}.{name}] gamma must be a number, a list or "rule", got {params["gamma"]!r}'
            )
        out[name] = (of, params, label)
    return out


def group_controllers(group: str = "uncertainty", path=None) -> tuple[dict, float]:
    """The controllers the scenarios of ``group`` run in the study file (default: the shipped one), as its
    [controller.NAME] tables give them, NAME -> (law, parameters, label), the parameters a fresh copy; and its
    ``[run] adaptation_time`` (s, T of ``gamma = "rule"``). Where the sweep's study laws
    (:mod:`soarobot.sweep.uncertain`) read their defaults from."""
    path = DEFAULT_CONFIG if path is None else Path(os.fspath(path))
    raw = _read_config(path)
    tables = _named_sections(raw, "controller", LAWS, path, "law")
    listed = raw.get("scenario", [])
    names = dict.fromkeys(
        c
        for s in (listed if isinstance(listed, list) else [])
        if isinstance(s, dict) and s.get("group", "thesis") == group
        for c in s.get("controllers", [])
    )
    out = {c: tables.get(c, (c, {}, None)) for c in names}
    return out, float(_run_table(raw, path).get("adaptation_time", ADAPTATION_TIME))


def _check_provenance(raw: dict, path) -> dict:
    """The [provenance] table: when present, every setting in the file has a tag "thesis <where>: …" or
    "chosen: <reason>", and every tag names a setting that is there."""
    tags = _table(raw.get("provenance", {}), f"{path}: [provenance]")
    if not tags:
        return {}
    for key, tag in tags.items():
        if not isinstance(tag, str) or not tag.startswith(TAG_KINDS) or ":" not in tag:
            raise SoarobotError(
                f'{path}: [provenance] {key!r} must be a string "thesis <where>: …" or "chosen: <reason>", got {tag!r}'
            )
    settings = [f"run.{k}" for k in _table(raw.get("run", {}), f"{path}: [run]")]
    for kind in ("controller", "trajectory"):
        for name, params in _table(raw.get(kind, {}), f"{path}: [{kind}]").items():
            settings += [f"{kind}.{name}.{k}" for k in _table(params, f"{path}: [{kind}.{name}]") if k not in UNTAGGED]
    listed = raw.get("scenario", [])
    for s in listed if isinstance(listed, list) else []:
        if isinstance(s, dict):
            settings += [f"scenario.{s.get('name')}.{k}" for k in s if k not in UNTAGGED]
    missing = [k for k in settings if k not in tags]
    if missing:
        raise SoarobotError(
            f"{path}: [provenance] has no tag for {missing[0]!r}"
            + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else "")
        )
    stale = sorted(set(tags) - set(settings))
    if stale:
        raise SoarobotError(f"{path}: [provenance] tags {stale[0]!r}, which is no setting in the file")
    return dict(tags)


def _truth(s: dict, where: str, duration: float, quick: bool) -> dict:
    """A scenario's group, gains and true-robot keys (TRUTH_KEYS), checked; under ``quick`` a pick-up later than
    half the run is moved to half-way."""
    out = {"group": s.get("group", "thesis"), "gains": s.get("gains", "as-given")}
    if out["group"] not in GROUPS:
        raise SoarobotError(f"{where}: group must be one of {list(GROUPS)}, got {out['group']!r}")
    if out["gains"] not in GAINS:
        raise SoarobotError(f"{where}: gains must be one of {list(GAINS)}, got {out['gains']!r}")
    if "payload" in s:
        from ..plant.uncertainty import PAYLOADS

        if not isinstance(s["payload"], str) or s["payload"] not in PAYLOADS:
            raise SoarobotError(f"{where}: payload must be one of the presets {list(PAYLOADS)}, got {s['payload']!r}")
        out["payload"] = s["payload"]
        t = s.get("pickup_time", 0.0)
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not (0 <= t < (math.inf if quick else duration)):
            raise SoarobotError(
                f"{where}: pickup_time must be a number of seconds in [0, duration {duration:g}), got {t!r}"
            )
        out["pickup_time"] = min(float(t), duration / 2) if quick else float(t)
    elif "pickup_time" in s:
        raise SoarobotError(f"{where}: pickup_time needs a payload")
    if "inertia_spread" in s:
        v = s["inertia_spread"]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0 < v < 1):
            raise SoarobotError(f"{where}: inertia_spread must be a number in (0, 1), got {v!r}")
        seed = s.get("inertia_seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise SoarobotError(f"{where}: inertia_seed must be a whole number ≥ 0, got {seed!r}")
        out.update(inertia_spread=float(v), inertia_seed=seed)
    elif "inertia_seed" in s:
        raise SoarobotError(f"{where}: inertia_seed needs an inertia_spread")
    if "friction" in s:
        if s["friction"] != "assumed":
            raise SoarobotError(
                f'{where}: friction must be "assumed" (soarobot.plant.uncertainty.assumed_friction), '
                f"got {s['friction']!r}"
            )
        out["friction"] = "assumed"
        if "friction_scale" in s:  # per joint (or one for all), on both the viscous and the Coulomb coefficient
            out["friction_scale"] = _mass_factor(s["friction_scale"], f"{where} friction_scale")
    elif "friction_scale" in s:
        raise SoarobotError(f"{where}: friction_scale needs a friction")
    return out


def _checked_plant_set(table: dict, run: dict, where: str) -> dict:
    """``table``'s plant_set checked against its plant_preset, each falling back to [run]'s, on [run]'s plant
    (soarobot.plant.realistic.check_scenario_parts); the error names ``where``."""
    from ..plant.realistic import check_scenario_parts

    try:
        return check_scenario_parts(
            table.get("plant_preset", run.get("plant_preset", "ideal")),
            table.get("plant_set", run.get("plant_set", {})),
            run.get("plant", "mujoco"),
        )
    except SoarobotError as e:
        raise SoarobotError(f"{where}: {e}") from None


def _plant_settings(s: dict, run: dict, where: str, time_scale: float = 1.0) -> dict:
    """A scenario's PLANT_SETTINGS, checked as the plant and soarobot.plant.disturbances check them (a plant_set against
    the scenario's preset, else [run]'s); every time of a disturbance ×``time_scale`` (under --quick:
    quick_duration / duration)."""
    out = {k: s[k] for k in PLANT_SETTINGS if k in s}
    if "disturbance" in out:
        from ..plant.disturbances import terms_from_config

        try:
            terms = [t.config() for t in terms_from_config(out["disturbance"])]
            for t in terms:
                t.update({k: t[k] * time_scale for k in ("start", "duration", "rise") if k in t})
            out["disturbance"] = [t.config() for t in terms_from_config(terms)]
        except SoarobotError as e:
            raise SoarobotError(f"{where}: {e}") from None
    if "acceleration" in out and out["acceleration"] not in ("ideal", "filtered"):
        raise SoarobotError(f'{where}: acceleration must be "ideal" or "filtered", got {out["acceleration"]!r}')
    if "noise" in out:
        v = out["noise"]
        if not (
            isinstance(v, list)
            and len(v) == 3
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x >= 0 for x in v)
        ):
            raise SoarobotError(f"{where}: noise must be three standard deviations ≥ 0 (q, q̇, q̈), got {v!r}")
        out["noise"] = [float(x) for x in v]
    if "plant_preset" in out or "plant_set" in out:  # soarobot.plant.realistic's parts
        out["plant_set"] = _checked_plant_set(out, run, where)
    if "filter_cutoff" in out:
        out["filter_cutoff"] = positive_number(out["filter_cutoff"], f"{where} filter_cutoff")
    return out


def _own_robot(path, s: dict, where: str, trajectory_type: str) -> dict:
    """A tree scenario's ``robot`` (a URDF file resolved beside the study file, or "baxter") and ``hands`` (two
    link names), checked for their types; a scenario of a tree trajectory needs a robot, and only such a one
    takes one. What they name is checked before the runs (soarobot.study.tree.preflight)."""
    robot, hands = s.get("robot"), s.get("hands", [])
    tree = trajectory_type in TREE_TRAJECTORIES
    if robot is None and not tree:
        if "hands" in s:
            raise SoarobotError(f"{where}: hands are for a scenario with a robot of its own (a tree)")
        return {}
    if not isinstance(robot, str) or not robot:
        raise SoarobotError(
            f'{where}: trajectory type {trajectory_type!r} needs a robot of its own (a tree: robot = "baxter" or a '
            f"URDF), got {robot!r}"
            if tree
            else f'{where}: robot must be a tree\'s URDF or "baxter", got {robot!r}'
        )
    if not tree:
        raise SoarobotError(
            f"{where}: a scenario with a robot of its own ({robot!r}) is a tree's, which runs trajectory type "
            f"{' or '.join(TREE_TRAJECTORIES)}, not {trajectory_type!r}"
        )
    if not (isinstance(hands, list) and len(hands) in (0, 2) and all(isinstance(h, str) and h for h in hands)):
        raise SoarobotError(f"{where}: hands must be two link names (the left hand's, the right's), got {hands!r}")
    return {"robot": _beside(path, robot), "hands": tuple(hands)}


def _over_seeds(s: Scenario, seeds, where: str) -> list:
    """``s`` alone, or with ``seeds`` = N its N copies NAME-s0 … over the plant's noise seeds 0 … N − 1."""
    if seeds is None:
        return [s]
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 2 <= seeds <= 1000:
        raise SoarobotError(f"{where}: seeds must be a whole number in [2, 1000], got {seeds!r}")

    return [
        replace(s, name=f"{s.name}-s{k}", base=s.name, plant_settings={**s.plant_settings, "seed": k})
        for k in range(seeds)
    ]


def load_config(path=None, *, quick: bool = False, only=None, group: str | None = "thesis") -> StudyConfig:
    """Read a study configuration (default: the shipped ``scenarios.toml``), check every value, and return it.

    ``quick`` sets every scenario's duration to ``run.quick_duration``; ``group`` keeps the scenarios of one
    group ("thesis", the default, or "uncertainty"; "all" or None: every one); ``only`` keeps the named scenarios
    of any group instead (unknown names are an error). A file with a ``[provenance]`` table (the shipped one has it) must tag every
    setting in it, "thesis <equation, table or section>: …" or "chosen: <reason>", and no setting it lacks;
    a file without one loads with no stated origins (``StudyConfig.provenance`` empty).
    """
    path = DEFAULT_CONFIG if path is None else Path(os.fspath(path))
    raw = _read_config(path)
    run = _run_table(raw, path)
    provenance = _check_provenance(raw, path)
    controllers = _named_sections(raw, "controller", LAWS, path, "law")
    controller_runs = {
        name: _controller_run(params, path, f"[controller.{name}]") for name, (_, params, _) in controllers.items()
    }
    trajectories = _named_sections(raw, "trajectory", (*TRAJECTORY_NAMES, *TREE_TRAJECTORIES), path, "type")
    for of, params, _ in trajectories.values():
        if of == "csv" and isinstance(params.get("path"), str):
            params["path"] = _beside(path, params["path"])
    listed = raw.get("scenario", [])
    if not isinstance(listed, list):
        raise SoarobotError(f"{path}: scenarios are [[scenario]] tables, got scenario = {listed!r}")
    scenarios = [
        x
        for i, s in enumerate(listed)
        for x in _scenario(path, i, s, run, (controllers, controller_runs), trajectories, quick)
    ]
    if only:  # a seeded scenario is named by its base name, or one seed's
        only = [x for n in only for x in ([s.name for s in scenarios if s.base == n] or [n])]
    if len({s.name for s in scenarios}) != len(scenarios):
        raise SoarobotError(f"{path}: scenario names must be unique")
    if not scenarios:
        raise SoarobotError(f"{path} defines no [[scenario]]")
    config = StudyConfig(run=run, scenarios=tuple(scenarios), source=str(path), provenance=provenance, quick=quick)
    if only:
        return replace(config, scenarios=tuple(config.scenario(n) for n in only))
    if group not in (None, "all", *GROUPS):
        raise SoarobotError(f"group must be one of {[*GROUPS, 'all']}, got {group!r}")
    if group in GROUPS:
        kept = tuple(s for s in scenarios if s.group == group)
        if not kept:
            raise SoarobotError(f"{path} has no scenario in group {group!r}")
        config = replace(config, scenarios=kept)
    return config


def _read_config(path: Path) -> dict:
    """The study file's TOML, its sections checked by name."""
    if not path.is_file():
        raise SoarobotError(f"study configuration not found: {path}")
    text = read_text_file(path, "study configuration")  # UTF-8 only: UTF-16/32 and binary refused
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SoarobotError(f"study configuration {path} is not valid TOML: {e}") from None
    unknown = set(raw) - {"run", "controller", "trajectory", "scenario", "provenance"}
    if unknown:
        raise SoarobotError(f"{path}: unknown section(s) {sorted(unknown)}")
    return raw


def _run_table(raw: dict, path: Path) -> dict:
    """[run] checked (known keys, their types, positive numbers) with its defaults filled in."""
    run = dict(_table(raw.get("run", {}), f"{path}: [run]"))
    for key, value in run.items():
        if key not in RUN_KEYS:
            raise SoarobotError(f"{path}: [run] has an unknown key {key!r}; known: {sorted(RUN_KEYS)}")
        if not isinstance(value, RUN_KEYS[key]) and not (RUN_KEYS[key] is float and isinstance(value, int)):
            raise SoarobotError(f"{path}: [run] {key} must be a {RUN_KEYS[key].__name__}, got {value!r}")
    if "plant_preset" in run or "plant_set" in run:
        run["plant_set"] = _checked_plant_set(run, run, f"{path}: [run]")
    run.setdefault("robot", "irb6620")
    for key in ("robot", "model", "mjcf", "plant_model"):  # a file named in the study file is found beside it
        if key in run:
            run[key] = _beside(path, run[key])
    run.setdefault("plant", "mujoco")
    run.setdefault("controllers", list(LAWS))
    run.setdefault("quick_duration", 4.0)
    for key in ("control_dt", "physics_dt", "quick_duration", "adaptation_time"):
        if key in run:
            run[key] = positive_number(run[key], f"{path}: [run] {key}")
    return run


def _controller_run(params: dict, path, where: str) -> dict:
    """The CONTROLLER_RUN_KEYS of a [controller.NAME] table, taken out of its law's ``params`` and checked."""
    from ..simulation.scenario import FRICTION_FEEDFORWARD

    out = {k: params.pop(k) for k in CONTROLLER_RUN_KEYS if k in params}
    if "model" in out:
        if not isinstance(out["model"], str) or not out["model"]:
            raise SoarobotError(f"{path}: {where} model must be a file name or {IDENTIFIED!r}, got {out['model']!r}")
        if out["model"] != IDENTIFIED:
            out["model"] = _beside(path, out["model"])
    if "friction_feedforward" in out and out["friction_feedforward"] not in FRICTION_FEEDFORWARD:
        raise SoarobotError(
            f"{path}: {where} friction_feedforward must be one of {list(FRICTION_FEEDFORWARD)}, got "
            f"{out['friction_feedforward']!r}"
        )
    return out


def _scenario(path: Path, i: int, s, run: dict, controllers: tuple, trajectories: dict, quick: bool) -> list:
    """The i-th [[scenario]] table checked against [run] and the named controller sections (and their
    CONTROLLER_RUN_KEYS) and trajectory sections: its Scenario, or its copies over the noise seeds
    (:func:`_over_seeds`)."""
    controllers, controller_runs = controllers
    known_controllers = list(dict.fromkeys([*LAWS, *controllers]))
    known_trajectories = list(dict.fromkeys([*TRAJECTORY_NAMES, *TREE_TRAJECTORIES, *trajectories]))
    s = _table(s, f"{path}: scenario {i + 1}")
    where = f"{path}: scenario {s.get('name', i + 1)!r}"
    unknown = set(s) - SCENARIO_KEYS
    if unknown:
        raise SoarobotError(f"{where} has unknown key(s) {sorted(unknown)}; known: {sorted(SCENARIO_KEYS)}")
    for key in ("name", "trajectory"):
        if not isinstance(s.get(key), str) or not s.get(key):
            raise SoarobotError(f"{where} needs a {key}")
    if s["trajectory"] not in known_trajectories:
        raise SoarobotError(f"{where}: unknown trajectory {s['trajectory']!r}; choose from {known_trajectories}")
    ttype, tparams, _ = trajectories.get(s["trajectory"], (s["trajectory"], {}, None))
    tparams = dict(tparams)
    duration = s.get("duration", tparams.pop("duration", 10.0))
    tparams.pop("duration", None)
    full = positive_number(duration, f"{where} duration")
    duration = run["quick_duration"] if quick else full
    names = s.get("controllers", run["controllers"])
    if not isinstance(names, list) or not all(isinstance(c, str) for c in names):
        raise SoarobotError(f"{where}: controllers must be a list of names, got {names!r}")
    names = tuple(names)
    if len(set(names)) != len(names):
        raise SoarobotError(f"{where}: a controller is listed twice in {list(names)}")
    for c in names:
        if c not in known_controllers:
            raise SoarobotError(f"{where}: unknown controller {c!r}; choose from {known_controllers}")
    if "ctc" not in names or controllers.get("ctc", ("ctc",))[0] != "ctc":
        raise SoarobotError(f"{where}: the controllers must include 'ctc' (law ctc), the reference for the ratios")
    sections = {c: controllers.get(c, (c, {}, None)) for c in names}
    truth = _truth(s, where, float(duration), quick)
    plant = s.get("plant_model")
    if plant is not None and (not isinstance(plant, str) or not plant):
        raise SoarobotError(f"{where}: plant_model must be a file name or {IDENTIFIED!r}, got {plant!r}")

    one = Scenario(
        name=s["name"],
        title=str(s.get("title", s["name"])),
        thesis=str(s.get("thesis", "")),
        trajectory=s["trajectory"],
        trajectory_params=tparams,
        mass_factor=_mass_factor(s.get("mass_factor", 1.0), f"{where} mass_factor"),
        duration=float(duration),
        controllers=names,
        controller_params={c: dict(sections[c][1]) for c in names},
        trajectory_type=ttype,
        laws={c: sections[c][0] for c in names},
        labels={c: sections[c][2] or CONTROLLER_LABELS.get(c, c) for c in names},
        plant_settings=_plant_settings(s, run, where, float(duration) / full),
        plant_model=plant if plant in (None, IDENTIFIED) else _beside(path, plant),
        controller_runs={c: controller_runs[c] for c in names if controller_runs.get(c)},
        **_own_robot(path, s, where, ttype),
        **truth,
    )
    if one.truth and (one.plant_model is not None or one.controller_runs):
        raise SoarobotError(
            f"{where}: a scenario with a true robot of its own (payload, inertia spread, friction) takes no "
            "plant_model, nor controllers with a model or friction_feedforward of their own"
        )
    return _over_seeds(one, s.get("seeds"), where)
