"""The sweep file (TOML): its settings, read and checked before any run starts, and the runs it samples.

A sweep is a set of *draws*; each draw is one value of every setting, and every controller of the sweep runs
on every draw, so the runs of one draw differ only in the controller (they are paired: each run's error is
divided by computed torque's on the same draw). The draws are the grid points of ``[grid]`` (the Cartesian
product of its value lists, first key slowest) times ``[random] draws`` seeded random samples: draw
d = g·R + r takes grid point g and random sample r, and sample r's values depend only on ``[random] seed``
and r (so every grid point sees the same random samples, and a shorter sweep's samples are a prefix of a
longer one's).

Setting names (values in SI units and radians):

- ``trajectory`` ("joint-sine", "ellipse"), ``duration`` (s);
- ``mass_factor`` (all links) and ``mass_factor_link1`` … ``mass_factor_linkN``: the controller's model has
  link k's mass, first moment and inertia × mass_factor × mass_factor_linkK (each 1 unless set);
  ``"mass_factor_link*"`` in ``[random]`` draws every link's factor independently from one distribution;
- gains: ``Kp``, ``Kv`` (computed torque and Craig's law, which share the outer loop eq. 4.13), ``gamma``
  (Γ of both adaptive laws), ``lam`` (Λ of Slotine–Li); ``CONTROLLER.PARAM`` sets one controller's
  parameter (``act.gamma``, ``pdg.Kp``, ``slotine-li.KD`` …) and wins over the shared name;
- ``TRAJECTORY.PARAM``: a trajectory parameter (``joint-sine.frequency``, ``joint-sine.amplitude``,
  ``ellipse.period``, ``ellipse.semi_axes`` …), used by the runs of that trajectory;
- measurement noise ``noise_q``, ``noise_qd``, ``noise_qdd`` (standard deviations, rad, rad/s, rad/s²) and
  its ``seed`` (default: the random sample's index r);
- the plant: ``control_dt``, ``physics_dt`` (s), ``integrator``, ``acceleration``, ``filter_cutoff`` (Hz),
  ``allow_unstable``;
- the true robot of the study's uncertainty scenarios (:mod:`soarobot.study.uncertain`, whose code runs them:
  :mod:`soarobot.sweep.uncertain`): ``payload`` ("none" or a preset of
  :data:`soarobot.plant.uncertainty.PAYLOADS`, "rated": 150 kg, centre of mass 0.3 m out of the flange, a uniform
  0.4 × 0.4 × 0.2 m block), ``payload_mass`` (kg; 0: none; the preset's inertia scaled with it, the same block of
  that mass; a payload of the rated preset when ``payload`` is not set), ``payload_com`` (m, 3 numbers, tip frame),
  ``payload_inertia`` (kg·m², the 3 principal moments about the centre of mass in the tip frame's axes),
  ``pickup_time`` (s; 0: carried from the start, else picked up then; under --quick at most half the run, as the
  study), ``inertia_spread`` (every link's 10 parameters perturbed by up to ± this fraction, in [0, 1); 0: none)
  and its ``inertia_seed``, ``friction`` ("none" or "assumed": the joints get
  :func:`soarobot.plant.uncertainty.assumed_friction`) and ``friction_scale`` (× that friction, one number or one
  per joint); ``gains`` ("as-given", or "rated-load": every controller's feedback gains designed for the rated
  payload, :func:`soarobot.study.uncertain.rated_load`); ``adaptation_time`` (s, T of ``gamma = "rule"``; default
  the study's [run] adaptation_time).

Controllers: ``ctc``, ``act``, ``slotine-li``, ``pdg`` (soarobot.control's defaults, and the shared gains above),
and the laws of the study's uncertainty group under the study's names and with the parameters of its
[controller.NAME] tables in scenarios.toml (read from there, :func:`soarobot.sweep.uncertain.study_controllers`): ``craig-masses``,
``slotine-li-masses``, ``craig-full``, ``slotine-li-full``, ``slotine-li-payload-friction``; ``NAME.PARAM``
overrides one of them (``craig-full.gamma = 0.01``). A sweep with any of these settings or laws runs every run
through the study's uncertainty code (the payload plant, the true robot, the rule's Γ): the MuJoCo plant only,
without ``mjcf``, ``plant_model`` or another ``friction_feedforward``.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..foundation.errors import SoarobotError
from .uncertain import BASE_CONTROLLERS, study_controllers

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

EXAMPLE = Path(__file__).with_name("irb6620-uncertainty.toml")
CONTROLLERS = BASE_CONTROLLERS  # and the study's laws, known_controllers()
TRAJECTORIES = ("joint-sine", "ellipse")
REFERENCE = "ctc"  # the controller the error ratios divide by
STATUSES = ("ok", "diverged", "refused", "error")
SWEEP_KEYS = {
    "robot",
    "plant",
    "mjcf",
    "controllers",
    "metrics",
    "ratios",
    "batch_size",
    "quick_duration",
    "quick_draws",
    "title",
    "model",
    "plant_model",
    "friction_feedforward",
}
# model: the controllers' model file instead of the robot; plant_model: the plant's (e.g. identify's
# measured_robot.toml); friction_feedforward: soarobot.simulation.scenario.FRICTION_FEEDFORWARD (Scenario's fields)
FRICTION_MODES = ("none", "viscous", "full")
RANDOM_KINDS = ("uniform", "log_uniform", "integers", "choice")
# Metrics of soarobot.simulation.simulator.compute_metrics: one number per run, or one per joint (link for the masses);
# PAYLOAD_METRICS: a full-vector law's final payload estimate scored against the truth
# (soarobot.study.uncertain.estimate_errors: kg, relative, mm, relative), null for the other laws
PAYLOAD_METRICS = (
    "payload_mass_estimate",
    "payload_mass_error_relative",
    "payload_com_error_mm",
    "payload_inertia_error_relative",
)
SCALAR_METRICS = (
    "rms",
    "max",
    "rms_second_half",
    "max_second_half",
    "tip_position_rms_mm",
    "tip_position_max_mm",
    "tip_position_rms_mm_second_half",
    "tip_position_max_mm_second_half",
    "tip_orientation_rms_rad",
    "tip_orientation_max_rad",
    "saturated_fraction",
    "mass_error_relative_max",
    *PAYLOAD_METRICS,
)
VECTOR_METRICS = (
    "joint_rms",
    "joint_max",
    "joint_rms_second_half",
    "joint_max_second_half",
    "saturated_fraction_per_joint",
    "max_abs_tau",
    "final_masses",
    "mass_error_relative",
)
DEFAULT_METRICS = (
    "rms_second_half",
    "max_second_half",
    "tip_position_rms_mm_second_half",
    "tip_position_max_mm_second_half",
    "saturated_fraction",
    "mass_error_relative_max",
)
DEFAULT_RATIOS = ("rms_second_half", "tip_position_rms_mm_second_half")
# Shared gain names and the controllers that take them
SHARED_GAINS = {"Kp": ("ctc", "act"), "Kv": ("ctc", "act"), "gamma": ("act", "slotine-li"), "lam": ("slotine-li",)}
INTEGRATORS = ("rk4", "euler", "implicit", "implicitfast")
# The most runs a sweep may have: ~40 CPU-hours of 10 s runs, a results table of a few hundred MB. Larger
# studies are several sweeps (their draws are seeded, so they can be split without changing a value).
MAX_RUNS = 1_000_000


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _numbers(v) -> list:
    """The numbers in a value (itself, or the entries of a list), or None if anything else is in it."""
    items = v if isinstance(v, list) else [v]
    return items if items and all(_number(x) for x in items) else None


def _positive(v):
    xs = _numbers(v)
    return None if xs is not None and all(x > 0 for x in xs) else "a finite number > 0 (or a list of them)"


def _positive_number(v):
    return None if _number(v) and v > 0 else "a finite number > 0"


def _non_negative(v):
    return None if _number(v) and v >= 0 else "a finite number ≥ 0"


def _finite(v):
    return None if _numbers(v) is not None else "a finite number (or a list of them)"


def _one_of(names):
    return lambda v: None if v in names else f"one of {list(names)}"


def _seed(v):
    return None if isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**63 else "an integer ≥ 0"


def _flag(v):
    return None if isinstance(v, bool) else "true or false"


def _three(check, each: str):
    return lambda v: None if isinstance(v, list) and len(v) == 3 and check(v) is None else f"3 numbers, each {each}"


def _payload_preset(v):
    from ..plant.uncertainty import PAYLOADS

    return None if v == "none" or v in PAYLOADS else f"'none' or a payload preset of {list(PAYLOADS)}"


def _fraction(v):
    return None if _number(v) and 0 <= v < 1 else "a number in [0, 1)"


GAINS = ("as-given", "rated-load")  # soarobot.study.scenarios.GAINS
# the settings of the study's uncertainty scenarios (soarobot.sweep.uncertain)
TRUTH_SETTINGS = {
    "payload": (_payload_preset, False),
    "payload_mass": (_non_negative, True),
    "payload_com": (_three(_finite, "finite"), True),
    "payload_inertia": (_three(_positive, "> 0"), True),
    "pickup_time": (_non_negative, True),
    "inertia_spread": (_fraction, True),
    "inertia_seed": (_seed, False),
    "friction": (_one_of(("none", "assumed")), False),
    "gains": (_one_of(GAINS), False),
    "adaptation_time": (_positive_number, True),
}


# setting -> (check returning None or what the value must be, float columns: ints are stored as floats)
FIXED_SETTINGS = {
    "trajectory": (_one_of(TRAJECTORIES), False),
    "duration": (_positive_number, True),
    "mass_factor": (_positive_number, True),
    "noise_q": (_non_negative, True),
    "noise_qd": (_non_negative, True),
    "noise_qdd": (_non_negative, True),
    "seed": (_seed, False),
    "control_dt": (_positive_number, True),
    "physics_dt": (_positive_number, True),
    "integrator": (_one_of(INTEGRATORS), False),
    "acceleration": (_one_of(("ideal", "filtered")), False),
    "filter_cutoff": (_positive_number, True),
    "allow_unstable": (_flag, False),
    **{g: (_positive, True) for g in SHARED_GAINS},
    **TRUTH_SETTINGS,
}
# trajectory parameters with a range (the others need only be finite numbers, or a string for the plane)
TRAJECTORY_RANGES = {
    "frequency": _non_negative,
    "period": _positive,
    "semi_axes": _positive,
    "grid_dt": _positive,
    "min_singular_value": _positive,
}


def known_controllers() -> tuple[str, ...]:
    """The controllers a sweep may run: the built-in laws and the study's uncertainty laws (by their keys)."""
    return CONTROLLERS + tuple(study_controllers())


def _controller_parameters(name: str) -> list[str]:
    """The parameters a sweep may set of controller ``name`` (its law's, without the study's parameter set)."""
    from ..control import CONTROLLERS as classes

    law = study_controllers()[name][0] if name in study_controllers() else name
    skip = ("self", "model", "dt", "gravity", "params", "history", "payload0", "payload_ref")
    return [p for p in inspect.signature(classes[law]).parameters if p not in skip]


def _trajectory_parameters(name: str) -> list[str]:
    from ..control.trajectories import JointSine, TipEllipse

    cls, skip = (JointSine, ("self",)) if name == "joint-sine" else (TipEllipse, ("self", "chain", "duration"))
    return [p for p in inspect.signature(cls).parameters if p not in skip]


def setting_check(key: str, n_links: int):
    """(check, stored as float) of setting ``key`` for a robot of ``n_links`` links, or None if unknown."""
    if key in FIXED_SETTINGS:
        return FIXED_SETTINGS[key]
    if key == "friction_scale":  # one factor, or one per joint
        return (
            lambda v: (
                _positive(v)
                or (None if not isinstance(v, list) or len(v) in (1, n_links) else f"1 or {n_links} numbers")
            ),
            True,
        )
    if key.startswith("mass_factor_link"):
        k = key[len("mass_factor_link") :]
        return (_positive_number, True) if k.isdigit() and 1 <= int(k) <= n_links else None
    owner, _, param = key.partition(".")
    if owner in known_controllers() and param in _controller_parameters(owner):
        return (_one_of(("soa", "thesis")), False) if param == "regressor" else (_positive, True)
    if owner in TRAJECTORIES and param in _trajectory_parameters(owner):
        if param == "plane":
            return (lambda v: None if isinstance(v, str) or _numbers(v) else "a plane name or vectors", False)
        return TRAJECTORY_RANGES.get(param, _finite), True
    return None


def _known_settings(n_links: int) -> str:
    return (
        f"{sorted(FIXED_SETTINGS)}, friction_scale, mass_factor_link1..{n_links}, CONTROLLER.PARAM "
        f"(controllers {list(known_controllers())}), TRAJECTORY.PARAM (trajectories {list(TRAJECTORIES)})"
    )


@dataclass(frozen=True)
class Distribution:
    """A ``[random]`` setting: ``kind`` (uniform, log_uniform, integers: [lo, hi], both ends included for
    integers; choice: a list of values) and its ``args``."""

    kind: str
    args: tuple

    def sample(self, rng: np.random.Generator):
        if self.kind == "uniform":
            return float(rng.uniform(self.args[0], self.args[1]))
        if self.kind == "log_uniform":
            return float(math.exp(rng.uniform(math.log(self.args[0]), math.log(self.args[1]))))
        if self.kind == "integers":
            return int(rng.integers(self.args[0], self.args[1], endpoint=True))
        return self.args[int(rng.integers(len(self.args)))]


@dataclass(frozen=True)
class Sweep:
    """A checked sweep file: the fixed settings, the grid, the random distributions and what to keep."""

    source: str
    title: str
    robot: str
    plant: str
    mjcf: str | None
    n_links: int
    controllers: tuple[str, ...]
    metrics: tuple[str, ...]
    ratios: tuple[str, ...]
    fixed: dict
    grid: dict  # key -> list of values
    random: dict  # key -> Distribution
    draws: int  # random samples per grid point (1 without [random])
    seed: int
    batch_size: int  # 0: chosen from the run duration
    float_keys: frozenset = field(default_factory=frozenset)
    model: str | None = None
    plant_model: str | None = None
    friction_feedforward: str = "viscous"
    quick: bool = False  # loaded with --quick: a pickup_time is then at most half the run, as in the study

    @property
    def uncertain(self) -> bool:
        """Whether the runs are the study's uncertainty scenarios (:mod:`soarobot.sweep.uncertain`): a true-robot
        setting or one of the study's laws."""
        keys = set(self.fixed) | set(self.grid) | set(self.random)
        return bool(keys & {*TRUTH_SETTINGS, "friction_scale"}) or any(
            c in study_controllers() for c in self.controllers
        )

    @property
    def swept(self) -> list[str]:
        """The settings that vary, in file order (grid first)."""
        return list(self.grid) + list(self.random)

    @property
    def n_draws(self) -> int:
        return math.prod(len(v) for v in self.grid.values()) * self.draws

    @property
    def n_runs(self) -> int:
        return self.n_draws * len(self.controllers)

    def draw(self, d: int) -> dict:
        """The settings of draw ``d``: the fixed ones, grid point d // draws, random sample d % draws."""
        g, r = divmod(d, self.draws)
        values = dict(self.fixed)
        sizes = [len(v) for v in self.grid.values()]
        for key, i in zip(self.grid, np.unravel_index(g, sizes) if sizes else ()):
            values[key] = self.grid[key][int(i)]
        if self.random:
            rng = np.random.default_rng([self.seed, r])
            for key, dist in self.random.items():
                values[key] = dist.sample(rng)
        values.setdefault("seed", r)
        return {k: float(v) if k in self.float_keys and _number(v) else v for k, v in values.items()}

    def runs(self) -> list[dict]:
        """Every run: ``run`` (its index), ``draw``, ``controller`` and the draw's ``settings``."""
        out = []
        for d in range(self.n_draws):
            settings = self.draw(d)
            for c in self.controllers:
                out.append({"run": len(out), "draw": d, "controller": c, "settings": settings})
        return out

    def duration(self) -> float:
        """The longest run duration (s) among the settings."""
        if "duration" in self.grid:
            return float(max(self.grid["duration"]))
        if "duration" in self.random:
            d = self.random["duration"]
            return float(max(d.args) if d.kind == "choice" else d.args[1])
        return float(self.fixed.get("duration", 10.0))

    def describe(self) -> dict:
        """JSON-ready: everything that decides the runs (its hash tells whether --resume may reuse a folder)."""
        return {
            "title": self.title,
            "robot": self.robot,
            "plant": self.plant,
            "mjcf": self.mjcf,
            "controllers": list(self.controllers),
            "metrics": list(self.metrics),
            "ratios": list(self.ratios),
            "fixed": self.fixed,
            "grid": self.grid,
            "random": {k: {d.kind: list(d.args)} for k, d in self.random.items()},
            "draws": self.draws,
            "seed": self.seed,
            "float_keys": sorted(self.float_keys),
            # only when set, so that the fingerprint of a sweep written before they existed stays the same
            **{k: v for k, v in (("model", self.model), ("plant_model", self.plant_model)) if v is not None},
            **({"friction_feedforward": self.friction_feedforward} if self.friction_feedforward != "viscous" else {}),
            **({"quick": True} if self.quick and "pickup_time" in self.swept + list(self.fixed) else {}),
        }

    def fingerprint(self, batch_size: int) -> str:
        text = json.dumps({**self.describe(), "batch_size": batch_size}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


def _bad(path, where: str, key: str, value, must: str) -> SoarobotError:
    return SoarobotError(f"{path}: {where} {key} = {value!r} is out of range: it must be {must}")


def _check_value(path, where: str, key: str, value, n_links: int):
    check = setting_check(key, n_links)
    if check is None:
        raise SoarobotError(f"{path}: {where} has an unknown setting {key!r}; known: {_known_settings(n_links)}")
    must = check[0](value)
    if must is not None:
        raise _bad(path, where, key, value, must)
    return check


def _distribution(path, key: str, spec, n_links: int) -> Distribution:
    where = f"[random] {key}"
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in RANDOM_KINDS:
        raise SoarobotError(
            f"{path}: {where} must be one of {{ uniform = [lo, hi] }}, {{ log_uniform = [lo, hi] }}, "
            f"{{ integers = [lo, hi] }}, {{ choice = [values] }}; got {spec!r}"
        )
    kind, args = next(iter(spec.items()))
    if not isinstance(args, list) or not args:
        raise SoarobotError(f"{path}: {where} {kind} needs a non-empty list, got {args!r}")
    if kind != "choice":
        ints = kind == "integers"
        if len(args) != 2 or not all(_number(a) and (not ints or isinstance(a, int)) for a in args):
            raise SoarobotError(
                f"{path}: {where} {kind} needs [lo, hi], two {'integers' if ints else 'numbers'}, got {args!r}"
            )
        if not args[0] < args[1]:
            raise SoarobotError(f"{path}: {where} {kind} = {args!r} is an empty range: lo must be < hi")
        if kind == "log_uniform" and args[0] <= 0:
            raise SoarobotError(f"{path}: {where} log_uniform = {args!r} must have lo > 0")
    for a in args:  # the ends of a range are its extreme values: each must be in the setting's range
        _check_value(path, f"[random] ({kind})", key, a, n_links)
    return Distribution(kind, tuple(args))


def _flatten(table: dict, random: bool, prefix: str = "") -> dict:
    """Nested tables as dotted keys ({"act": {"gamma": 1}} -> {"act.gamma": 1}); in [random] a table without
    tables in it is a distribution ({ uniform = [lo, hi] }), a value."""
    out = {}
    for key, value in table.items():
        name = prefix + key
        if isinstance(value, dict) and not (random and not any(isinstance(v, dict) for v in value.values())):
            out.update(_flatten(value, random, name + "."))
        else:
            out[name] = value
    return out


def load_sweep(path=None, *, quick: bool = False, progress=None) -> Sweep:
    """Read and check a sweep file (default: the shipped example). Any problem is a one-line
    :class:`SoarobotError` naming the file, the key and the value. ``quick`` shortens every run to
    ``[sweep] quick_duration`` (2 s) and the random sample to ``quick_draws`` (10) draws. A sweep of more
    than MAX_RUNS runs is refused before any run is built; ``progress(text)`` hears how the check of a
    large grid goes."""
    from ..foundation.checks import read_text_file

    path = os.fspath(path) if path is not None else str(EXAMPLE)
    if not os.path.isfile(path):
        raise SoarobotError(f"sweep file {path} does not exist")
    try:
        raw = tomllib.loads(read_text_file(path, "sweep file"))
    except tomllib.TOMLDecodeError as e:
        raise SoarobotError(f"{path} is not valid TOML: {e}") from None
    except RecursionError:
        raise SoarobotError(f"{path} is not valid TOML: its tables or lists nest too deeply") from None
    sweep = _checked(path, raw, quick)
    preflight(sweep, progress)
    return sweep


def _checked(path: str, raw: dict, quick: bool) -> Sweep:
    """The sweep of a parsed file, every setting checked (:func:`load_sweep`)."""
    tables = _checked_tables(path, raw)
    head = tables["sweep"]
    h = _checked_head(path, head)
    robot, plant, mjcf, n_links, controllers = h["robot"], h["plant"], h["mjcf"], h["n_links"], h["controllers"]
    fixed, grid, random, float_keys, draws, seed = _checked_settings(path, tables, n_links)
    if quick:
        fixed = {k: v for k, v in fixed.items() if k != "duration"}
        grid = {k: v for k, v in grid.items() if k != "duration"}
        random = {k: v for k, v in random.items() if k != "duration"}
        fixed["duration"] = float(head.get("quick_duration", 2.0))
        float_keys.add("duration")
        draws = min(draws, int(head.get("quick_draws", 10)))
    sweep = Sweep(
        source=path,
        title=str(head.get("title", Path(path).stem)),
        robot=robot,
        plant=plant,
        mjcf=mjcf,
        n_links=n_links,
        controllers=tuple(controllers),
        metrics=h["metrics"],
        ratios=tuple(h["ratios"]),
        fixed=fixed,
        grid=grid,
        random=random,
        draws=draws,
        seed=seed,
        batch_size=h["batch_size"],
        float_keys=frozenset(float_keys),
        model=h["model"],
        plant_model=h["plant_model"],
        friction_feedforward=h["friction"],
        quick=quick,
    )
    if sweep.uncertain:
        from .uncertain import check_sweep

        check_sweep(sweep)
    if sweep.n_runs > MAX_RUNS:
        raise SoarobotError(
            f"{path}: {sweep.n_draws} draws × {len(controllers)} controller(s) = {sweep.n_runs} "
            f"runs, more than the {MAX_RUNS} a sweep may have; split it into several sweeps"
        )
    return sweep


def _checked_tables(path: str, raw: dict) -> dict:
    """The file's four tables, [fixed], [grid] and [random] flattened (dotted keys)."""
    unknown = set(raw) - {"sweep", "fixed", "grid", "random"}
    if unknown:
        raise SoarobotError(
            f"{path}: unknown table(s) {sorted(unknown)}; a sweep file has [sweep], [fixed], [grid], [random]"
        )
    tables = {}
    for name in ("sweep", "fixed", "grid", "random"):
        tables[name] = raw.get(name, {})
        if not isinstance(tables[name], dict):
            raise SoarobotError(f"{path}: [{name}] must be a table, got {tables[name]!r}")
        if name != "sweep":  # joint-sine.frequency = … unquoted is a TOML table: the same setting
            tables[name] = _flatten(tables[name], name == "random")
    return tables


def _checked_head(path: str, head: dict) -> dict:
    """The checked settings of [sweep]: robot, plant and model files (relative to the sweep file), its number of
    links, controllers, metrics and ratios, batch size and friction feed-forward."""
    from ..model.robots import load_robot

    unknown = set(head) - SWEEP_KEYS
    if unknown:
        raise SoarobotError(f"{path}: [sweep] has unknown key(s) {sorted(unknown)}; known: {sorted(SWEEP_KEYS)}")
    robot, plant, mjcf = head.get("robot", "irb6620"), head.get("plant", "mujoco"), head.get("mjcf")
    for key, value in (("robot", robot), ("mjcf", mjcf or ""), ("title", head.get("title", ""))):
        if not isinstance(value, str):
            raise _bad(path, "[sweep]", key, value, "a string")
    if mjcf is not None and not os.path.isabs(mjcf):  # relative to the sweep file, so a sweep can ship its model
        mjcf = os.path.join(os.path.dirname(os.path.abspath(path)), mjcf)
    if robot != "irb6620" and not os.path.isabs(robot) and robot.endswith((".urdf", ".toml")):
        robot = os.path.join(os.path.dirname(os.path.abspath(path)), robot)
    if plant not in ("mujoco", "soa"):
        raise _bad(path, "[sweep]", "plant", plant, "'mujoco' or 'soa'")
    files = {}
    for key in ("model", "plant_model"):
        value = head.get(key)
        if value is not None and not isinstance(value, str):
            raise _bad(path, "[sweep]", key, value, "a string (a parameter file or URDF)")
        if value is not None and not os.path.isabs(value):  # relative to the sweep file, as mjcf
            value = os.path.join(os.path.dirname(os.path.abspath(path)), value)
        files[key] = value
    friction = head.get("friction_feedforward", "viscous")
    if friction not in FRICTION_MODES:
        raise _bad(path, "[sweep]", "friction_feedforward", friction, f"one of {list(FRICTION_MODES)}")
    if files["plant_model"] is not None and mjcf is not None:
        raise SoarobotError(f"{path}: [sweep] plant_model and mjcf both name the plant; give one")
    try:
        n_links = load_robot(robot).dof
    except SoarobotError as e:
        raise SoarobotError(f"{path}: [sweep] robot: {e}") from None
    controllers = head.get("controllers", ["ctc", "act", "slotine-li"])
    if (
        not isinstance(controllers, list)
        or not controllers
        or len(set(controllers)) != len(controllers)
        or any(c not in known_controllers() for c in controllers)
    ):
        raise _bad(
            path, "[sweep]", "controllers", controllers, f"a list of distinct names from {list(known_controllers())}"
        )
    if REFERENCE not in controllers:
        raise SoarobotError(
            f"{path}: [sweep] controllers = {controllers!r} must include {REFERENCE!r}, the "
            "reference of the error ratios"
        )
    metrics = head.get("metrics", list(DEFAULT_METRICS))
    ratios = head.get("ratios", list(DEFAULT_RATIOS))
    for key, names, known in (
        ("metrics", metrics, SCALAR_METRICS + VECTOR_METRICS),
        ("ratios", ratios, SCALAR_METRICS),
    ):
        if not isinstance(names, list) or any(m not in known for m in names):
            raise _bad(path, "[sweep]", key, names, f"a list of names from {list(known)}")
    # the summary needs the ratio metrics and the saturation
    metrics = tuple(dict.fromkeys(list(metrics) + list(ratios) + ["saturated_fraction"]))
    batch_size = head.get("batch_size", 0)
    if not (isinstance(batch_size, int) and not isinstance(batch_size, bool) and batch_size >= 0):
        raise _bad(path, "[sweep]", "batch_size", batch_size, "an integer ≥ 0 (0: chosen from the duration)")
    for key, default in (("quick_duration", 2.0), ("quick_draws", 10)):
        if key in head and _positive(head[key]) is not None:
            raise _bad(path, "[sweep]", key, head[key], "a finite number > 0")

    return {
        "robot": robot,
        "plant": plant,
        "mjcf": mjcf,
        "n_links": n_links,
        "controllers": controllers,
        "metrics": metrics,
        "ratios": ratios,
        "batch_size": batch_size,
        "friction": friction,
        "model": files["model"],
        "plant_model": files["plant_model"],
    }


def _checked_settings(path: str, tables: dict, n_links: int) -> tuple:
    """(fixed, grid, random, the float keys, draws, seed) of [fixed], [grid] and [random], each setting given once."""
    float_keys, seen = set(), {}
    fixed = {}
    for key, value in tables["fixed"].items():
        check = _check_value(path, "[fixed]", key, value, n_links)
        fixed[key] = value
        if check[1]:
            float_keys.add(key)
        seen[key] = "fixed"
    grid = {}
    for key, values in tables["grid"].items():
        if key in seen:
            raise SoarobotError(f"{path}: {key!r} is in both [{seen[key]}] and [grid]; give each setting once")
        if not isinstance(values, list):
            raise SoarobotError(f"{path}: [grid] {key} must be a list of values, got {values!r}")
        if not values:
            raise SoarobotError(f"{path}: [grid] {key} = [] is an empty grid: give at least one value")
        for v in values:
            check = _check_value(path, "[grid]", key, v, n_links)
        if len({json.dumps(v) for v in values}) != len(values):
            raise SoarobotError(f"{path}: [grid] {key} = {values!r} lists a value twice")
        if check[1]:
            float_keys.add(key)
        grid[key] = values
        seen[key] = "grid"
    rand = dict(tables["random"])
    draws, seed = rand.pop("draws", None), rand.pop("seed", 0)
    if rand and draws is None:
        raise SoarobotError(f"{path}: [random] needs draws = N, the number of random samples")
    if draws is not None and not (isinstance(draws, int) and not isinstance(draws, bool) and draws >= 1):
        raise _bad(path, "[random]", "draws", draws, "an integer ≥ 1")
    if _seed(seed) is not None:
        raise _bad(path, "[random]", "seed", seed, "an integer ≥ 0")
    random = {}
    for key, spec in rand.items():
        keys = [f"mass_factor_link{k + 1}" for k in range(n_links)] if key == "mass_factor_link*" else [key]
        for k in keys:
            if k in seen:
                raise SoarobotError(f"{path}: {k!r} is in both [{seen[k]}] and [random]; give each setting once")
            random[k] = _distribution(path, k, spec, n_links)
            if setting_check(k, n_links)[1]:
                float_keys.add(k)
            seen[k] = "random"
    draws = draws or 1
    for key in ("duration", "control_dt"):  # every draw of them must be a whole number of control periods
        if key in random and random[key].kind not in ("choice", "integers"):
            raise SoarobotError(
                f"{path}: [random] {key} must be drawn by choice = [...] (or integers): a "
                "continuous draw is almost never a whole number of control periods"
            )
    return fixed, grid, random, float_keys, draws, seed


def preflight(sweep: Sweep, progress=None) -> None:
    """Build the plant, every controller and the trajectory of the first draw of each grid point (without
    running them), so that a setting the objects refuse (a wrong plane name, a control period that is no
    multiple of the physics step, a wrong per-joint list) stops the sweep before any run. A run that is
    refused only for its drawn values (an unstable gain, a trajectory too fast for the joints) is a row."""
    from ..model.robots import load_robot

    truth = load_robot(sweep.robot)
    try:
        if sweep.plant_model is not None:  # the same joints as the robot, or refused
            from ..simulation.scenario import plant_model

            plant_model(truth, sweep.plant_model)
        if sweep.model is not None:
            from ..simulation.scenario import controller_model

            controller_model(truth, 1.0, sweep.model)
    except SoarobotError as e:
        raise SoarobotError(f"{sweep.source}: [sweep]: {e}") from None
    points, last = sweep.n_draws // sweep.draws, time.monotonic()
    for d in range(0, sweep.n_draws, sweep.draws):
        if progress is not None and time.monotonic() - last > 2.0:
            last = time.monotonic()
            progress(f"  checking the settings: grid point {d // sweep.draws + 1} of {points}")
        settings = sweep.draw(d)
        for c in sweep.controllers:
            try:
                build_run(
                    sweep,
                    c,
                    settings,
                    truth=truth,
                    plant=d == 0 and c == sweep.controllers[0],
                    trajectory=c == sweep.controllers[0],
                    check=False,
                )
            except SoarobotError as e:
                where = ", ".join(f"{k} = {settings[k]!r}" for k in sweep.grid) or "the fixed settings"
                raise SoarobotError(f"{sweep.source}: {where}, controller {c!r}: {e}") from None
            except TypeError as e:
                raise SoarobotError(f"{sweep.source}: controller {c!r}: a value of the wrong type ({e})") from None


def scenario_kwargs(sweep: Sweep, controller: str, s: dict) -> dict:
    """The keyword arguments of :func:`soarobot.simulation.scenario.run_scenario` for ``controller`` on settings ``s``."""
    n = sweep.n_links
    base = s.get("mass_factor", 1.0)
    links = [f"mass_factor_link{k + 1}" for k in range(n)]
    mass = [base * s.get(k, 1.0) for k in links] if any(k in s for k in links) else base
    params = {g: s[g] for g, owners in SHARED_GAINS.items() if g in s and controller in owners}
    params.update({k.split(".", 1)[1]: v for k, v in s.items() if k.startswith(controller + ".")})
    trajectory = s.get("trajectory", "joint-sine")
    tparams = {k.split(".", 1)[1]: v for k, v in s.items() if k.startswith(trajectory + ".")}
    noise = [float(s.get(k, 0.0)) for k in ("noise_q", "noise_qd", "noise_qdd")]
    plant = {k: s[k] for k in ("control_dt", "physics_dt", "integrator", "acceleration", "filter_cutoff") if k in s}
    return dict(
        controller=controller,
        trajectory=trajectory,
        mass_factor=mass,
        duration=float(s.get("duration", 10.0)),
        robot=sweep.robot,
        plant=sweep.plant,
        mjcf=sweep.mjcf,
        noise=noise if any(noise) else None,
        seed=int(s["seed"]),
        controller_params=params,
        trajectory_params=tparams,
        allow_unstable=bool(s.get("allow_unstable", False)),
        model=sweep.model,
        plant_model=sweep.plant_model,
        friction_feedforward=sweep.friction_feedforward,
        **plant,
    )


def build_run(
    sweep: Sweep, controller: str, settings: dict, *, truth, plant: bool, trajectory: bool, check: bool = True
) -> None:
    """Build (and drop) the objects of one run without running it: the pre-flight check of the sweep file."""
    from ..foundation.checks import whole_periods
    from ..control import make_controller
    from ..simulation.scenario import make_plant, model_with_mass_factor
    from ..control.trajectories import sample_count

    kw = scenario_kwargs(sweep, controller, settings)
    if trajectory:
        _build_trajectory(kw, truth)
    if sweep.uncertain:  # the study's uncertainty runs (soarobot.sweep.uncertain)
        from .uncertain import build_run as build_uncertain

        build_uncertain(sweep, controller, settings, kw, truth_robot=truth, plant=plant)
        return
    dt = kw.get("control_dt", 1e-3)
    sample_count(kw["duration"], dt)
    whole_periods(kw["duration"], dt)  # as the run itself will require
    make_controller(controller, model_with_mass_factor(truth, kw["mass_factor"]), dt=dt, **kw["controller_params"])
    if plant:
        make_plant(
            kw["plant"],
            truth,
            kw["robot"],
            kw["mjcf"],
            noise=kw["noise"],
            seed=kw["seed"],
            **{
                k: kw[k] for k in ("control_dt", "physics_dt", "integrator", "acceleration", "filter_cutoff") if k in kw
            },
        )


def _build_trajectory(kw: dict, truth) -> None:
    """Build (and drop) the trajectory of scenario_kwargs ``kw``: the pre-flight check of its parameters."""
    from ..simulation.scenario import make_trajectory

    params = dict(kw["trajectory_params"])
    if kw["trajectory"] == "ellipse":  # a coarse grid is enough to find a bad parameter
        params["grid_dt"] = max(float(params.get("grid_dt", 0.0)), 0.05)
        duration = max(0.05, round(kw["duration"] / 0.05) * 0.05)
    else:
        duration = kw["duration"]
    make_trajectory(kw["trajectory"], truth, duration, **params)
