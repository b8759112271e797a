"""A sweep's runs of the study's uncertainty scenarios: a payload (carried, or picked up mid-run), CAD inertias wrong
parameter by parameter, joint friction, the rated-load gains and the study's full-vector laws (settings and laws in
:mod:`soarobot.sweep.spec`'s docstring).

Each run is a job of the study's uncertainty group, built here from the draw's settings, and run by the study's
own code, :func:`soarobot.study.uncertain.simulate_job`: the true robot (:func:`soarobot.study.uncertain.true_robot`),
the payload plant (:class:`soarobot.plant.payload.PayloadPlant`) and the compiled closed loop, the controllers'
parameters resolved as the study's pre-flight check resolves them (:func:`soarobot.study.uncertain.resolved_params`:
the rated-load gains, then ``gamma = "rule"``). A run's metrics are the study's run's to the last bit
(tests/test_sweep_payload.py).
"""

from __future__ import annotations

import atexit
import functools
import json
import math
import shutil
import tempfile

import numpy as np

from ..foundation.errors import SoarobotError

# the four laws of soarobot.control a sweep always knows (soarobot.sweep.spec.CONTROLLERS)
BASE_CONTROLLERS = ("ctc", "act", "slotine-li", "pdg")
PAYLOAD_PARTS = ("payload_mass", "payload_com", "payload_inertia")
_RESOLVED: dict = {}  # the resolved parameters of a controller on a draw, by what decides them (this process)
_RESOLVED_KEPT = 64
_MODEL_DIR: list = []  # this process's folder for the plants' exported MJCFs


@functools.lru_cache(maxsize=1)
def study_controllers() -> dict:
    """The laws of the study's uncertainty group that a sweep may name beside the four of soarobot.control: NAME ->
    (law, parameters, label) of its [controller.NAME] table (:func:`soarobot.study.scenarios.group_controllers`;
    read once: copy the parameters before changing them)."""
    from ..study.scenarios import group_controllers

    return {k: v for k, v in group_controllers()[0].items() if k not in BASE_CONTROLLERS}


def check_sweep(sweep) -> None:
    """Refuse what an uncertainty sweep (a :class:`soarobot.sweep.spec.Sweep`) cannot run, as the study refuses it
    for its uncertainty scenarios."""
    where = f"{sweep.source}: [sweep]"
    if sweep.plant != "mujoco":
        raise SoarobotError(
            f"{where} plant = {sweep.plant!r}: a sweep with a payload, friction, inertia spread, rated-load gains "
            "or a study law runs on the MuJoCo plant (the payload is a MuJoCo body); use plant = 'mujoco'"
        )
    for key, value in (("mjcf", sweep.mjcf), ("plant_model", sweep.plant_model)):
        if value is not None:
            raise SoarobotError(
                f"{where} {key} = {value!r}: a sweep with a true robot of its own (payload, friction, inertia "
                "spread) or a study law exports its plant from the robot; give no mjcf or plant_model"
            )
    if "pickup_time" in sweep.random and not sweep.quick:
        d = sweep.random["pickup_time"]
        top = max(d.args) if d.kind == "choice" else d.args[1]
        if not top < sweep.duration():
            raise SoarobotError(
                f"{sweep.source}: [random] pickup_time reaches {top!r} s, not before the end of the run "
                f"({sweep.duration():g} s)"
            )
    if sweep.friction_feedforward != "viscous":
        raise SoarobotError(
            f"{where} friction_feedforward = {sweep.friction_feedforward!r}: the study's uncertainty runs take "
            "the default ('viscous')"
        )
    _needs(sweep, "inertia_seed", "inertia_spread", lambda v: v != 0)
    _needs(sweep, "friction_scale", "friction", lambda v: v == "assumed")


def _needs(sweep, key: str, other: str, takes_effect) -> None:
    """Refuse ``key`` set while no draw's ``other`` makes it count (``takes_effect(value)``), as the study does:
    a setting that no run reads is a mistake, not a default."""
    keys = {**sweep.fixed, **sweep.grid, **sweep.random}
    if key not in keys:
        return
    if other in sweep.random:
        return  # drawn: some draws may take it
    values = sweep.grid.get(other, [sweep.fixed[other]] if other in sweep.fixed else [])
    if not any(takes_effect(v) for v in values):
        raise SoarobotError(
            f"{sweep.source}: {key} is set but no draw's {other} makes it count ({other} = {values[0]!r} in every draw)"
            if values
            else f"{sweep.source}: {key} is set but {other} is not: {key} needs an {other}"
        )


def payload(s: dict):
    """The draw's payload: None, a preset's name when the draw takes it as it is, or its 10 inertial parameters
    (soarobot.plant.uncertainty.payload_parameters) with ``payload_mass`` (the preset's inertia × mass ÷ its
    mass: the same block of that mass), ``payload_com`` and ``payload_inertia`` in place of the preset's."""
    from ..plant.uncertainty import PAYLOADS, payload_parameters

    given = [k for k in PAYLOAD_PARTS if k in s]
    preset = s.get("payload", "rated" if given else "none")
    if preset == "none":
        given += ["pickup_time"] if "pickup_time" in s else []
        if given:
            raise SoarobotError(f"payload = 'none' with {', '.join(f'{k} = {s[k]!r}' for k in given)}: set a payload")
        return None
    if s.get("payload_mass") == 0:
        return None
    if not given:
        return preset
    m0, c0, I0 = PAYLOADS[preset]
    m = float(s.get("payload_mass", m0))
    inertia = np.diag(np.asarray(s["payload_inertia"], float)) if "payload_inertia" in s else I0 * (m / m0)
    try:
        return payload_parameters((m, s.get("payload_com", c0), inertia)).tolist()
    except SoarobotError as e:
        raise SoarobotError(
            f"payload_inertia = {s.get('payload_inertia')!r}: {e} (the principal moments must satisfy the "
            "triangle inequality)"
        ) from None


def truth(sweep, s: dict) -> dict:
    """The study's ``truth`` (soarobot.study.scenarios.Scenario.truth) of draw ``s``."""
    out: dict = {}
    p = payload(s)
    duration = float(s.get("duration", 10.0))
    if p is not None:
        t = float(s.get("pickup_time", 0.0))
        if sweep.quick:  # as the study under --quick: a pick-up later than half the run moved to half-way
            t = min(t, duration / 2)
        if not t < duration:
            raise SoarobotError(
                f"pickup_time = {t!r} s: a pick-up must come before the end of the run ({duration:g} s)"
            )
        out.update(payload=p, pickup_time=t)
    if s.get("inertia_spread", 0.0):
        out.update(inertia_spread=float(s["inertia_spread"]), inertia_seed=int(s.get("inertia_seed", 0)))
    if s.get("friction", "none") == "assumed":
        out["friction"] = "assumed"
        if "friction_scale" in s:
            f = s["friction_scale"]
            out["friction_scale"] = [float(x) for x in f] if isinstance(f, list) else float(f)
    return out


def _run_settings(kw: dict) -> dict:
    """The job's ``run`` (the study's [run] keys plant_for and simulate_job read) of scenario_kwargs ``kw``."""
    run = {"robot": kw["robot"], "plant": "mujoco", "allow_unstable": kw["allow_unstable"]}
    run.update(
        {k: kw[k] for k in ("control_dt", "physics_dt", "integrator", "acceleration", "filter_cutoff") if k in kw}
    )
    if kw["noise"] is not None:
        run.update(noise=kw["noise"], seed=kw["seed"])
    if kw["model"] is not None:
        run["model"] = kw["model"]
    return run


def _resolved(law: str, params: dict, gains: str, kw: dict, s: dict) -> dict:
    """``params`` resolved as the study's pre-flight check does (:func:`soarobot.study.uncertain.resolved_params`),
    on the trajectory the study checks (an ellipse on its coarse grid); kept per process by what decides them."""
    from ..model.robots import load_robot
    from ..simulation.scenario import controller_model, make_trajectory
    from ..study.runner import PREFLIGHT_GRID_DT
    from ..study.scenarios import group_controllers
    from ..study.uncertain import resolved_params

    if gains != "rated-load" and params.get("gamma") != "rule":
        return params
    T = float(s["adaptation_time"]) if "adaptation_time" in s else group_controllers()[1]
    dt = float(kw.get("control_dt", 1e-3))
    what = [law, params, gains, kw["robot"], kw["model"], kw["mass_factor"], kw["trajectory"]]
    key = json.dumps(what + [kw["trajectory_params"], kw["duration"], T, dt], sort_keys=True, default=str)
    if key not in _RESOLVED:
        nominal = load_robot(kw["robot"])
        model = controller_model(nominal, kw["mass_factor"], kw["model"])
        tparams = dict(kw["trajectory_params"])
        if kw["trajectory"] == "ellipse":
            tparams["grid_dt"] = max(float(tparams.get("grid_dt", PREFLIGHT_GRID_DT)), PREFLIGHT_GRID_DT)
        traj = make_trajectory(kw["trajectory"], nominal, kw["duration"], **tparams)
        q0 = traj.evaluate(0.0)[0]
        if len(_RESOLVED) >= _RESOLVED_KEPT:
            _RESOLVED.pop(next(iter(_RESOLVED)))
        _RESOLVED[key] = resolved_params(law, params, gains, model, traj, q0, kw["duration"], T, dt)
    return dict(_RESOLVED[key])


def job_spec(sweep, controller: str, s: dict, kw: dict) -> dict:
    """The study's job spec (soarobot.study.runner._job_spec's fields) of ``controller`` on draw ``s``, whose
    :func:`soarobot.sweep.spec.scenario_kwargs` are ``kw``: a study law with its [controller.NAME] table's
    parameters, the sweep's ``NAME.PARAM`` over them; the four others with the sweep's parameters, as in a
    mass-factor sweep."""
    law, params = controller, dict(kw["controller_params"])
    if controller in study_controllers():
        law, table, _ = study_controllers()[controller]
        params = {**table, **params}
    gains = s.get("gains", "as-given")
    return {
        "scenario": "sweep",
        "controller": controller,
        "law": law,
        "trajectory": kw["trajectory"],
        "trajectory_params": kw["trajectory_params"],
        "mass_factor": kw["mass_factor"],
        "duration": kw["duration"],
        "controller_params": _resolved(law, params, gains, kw, s),
        "run": _run_settings(kw),
        "truth": truth(sweep, s),
        "gains": gains,
    }


def _model_dir() -> str:
    """This process's folder for the plants' exported MJCFs (removed at exit): a worker of a remote cluster
    writes nothing where the client's files are."""
    if not _MODEL_DIR:
        folder = tempfile.mkdtemp(prefix="soarobot-sweep-plant-")
        atexit.register(shutil.rmtree, folder, True)
        _MODEL_DIR.append(folder)
    return _MODEL_DIR[0]


def run(sweep, controller: str, s: dict, kw: dict) -> tuple:
    """One run (``kw`` its scenario_kwargs): (result, diverged message or None, the payload metrics of
    :data:`soarobot.sweep.spec.PAYLOAD_METRICS`)."""
    from ..study.uncertain import simulate_job

    spec = job_spec(sweep, controller, s, kw)
    result, diverged, estimates, _ = simulate_job(spec, _model_dir())
    p = estimates.get("payload", {}) if estimates else {}
    scores = {
        "payload_mass_estimate": p.get("mass"),
        "payload_mass_error_relative": p.get("mass_error_relative"),
        "payload_com_error_mm": p.get("com_error_mm"),
        "payload_inertia_error_relative": p.get("inertia_error_relative"),
    }
    return result, diverged, {k: v for k, v in scores.items() if v is not None and math.isfinite(v)}


def build_run(sweep, controller: str, s: dict, kw: dict, *, truth_robot, plant: bool) -> None:
    """The pre-flight check of one run (:func:`soarobot.sweep.spec.preflight`): its truth, the true robot, the
    controller with its resolved parameters and, with ``plant``, the payload plant, without running them."""
    from ..foundation.checks import whole_periods
    from ..control.trajectories import sample_count
    from ..simulation.scenario import controller_model
    from ..study.uncertain import make_law, plant_for, true_robot

    spec = job_spec(sweep, controller, s, kw)
    dt = float(spec["run"].get("control_dt", 1e-3))
    sample_count(spec["duration"], dt)
    whole_periods(spec["duration"], dt)
    robot = true_robot(truth_robot, spec["truth"])
    model = controller_model(truth_robot, spec["mass_factor"], spec["run"].get("model"))
    make_law(spec["law"], model, spec["controller_params"], dt)
    if plant:
        plant_for(robot, spec["truth"], _model_dir(), spec["run"])
