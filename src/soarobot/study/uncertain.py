"""The uncertainty group's runs (issue 16, item 4), for :mod:`soarobot.study.runner`: a scenario of
``scenarios.toml`` with ``group = "uncertainty"`` names a true robot that differs from the controller's nominal
model (:mod:`soarobot.plant.uncertainty`: the rated payload carried from the start or picked up mid-run, every link's 10
parameters perturbed, assumed friction), and is run with computed torque, Craig and Slotine–Li on link masses,
and Craig and Slotine–Li on named sets of the full parameter vector (:mod:`soarobot.control.adaptive`).

This module builds such a run from the runner's job spec (the true robot, the payload plant, the controller),
resolves the scenario's gains (``gains = "rated-load"``: :func:`soarobot.control.adaptive.rated_load_gains`) and the
full-vector laws' ``gamma = "rule"`` (:func:`soarobot.control.adaptive.rule_gamma`, friction with its own factor), scores
the final estimates per parameter group against the truth, keeps each run's estimate history (``estimates.npz``
in its run folder, for the payload figures of :mod:`soarobot.study.uncertain_figures`), and says in numbers what
the trajectory excites.

The runs go through the compiled closed loop (:mod:`soarobot.simulation.loop`): :class:`soarobot.plant.payload.PayloadPlant`
is one of its plants (a payload event made between stretches) and the full-vector laws are plug-in laws of its
registry (:mod:`soarobot.control.consistent`), with the Python loop's record to the last bit.
"""

from __future__ import annotations

import os

import numpy as np

from ..foundation.errors import SoarobotError
from .scenarios import FULL_VECTOR_LAWS

ESTIMATES = "estimates.npz"  # in a run folder: the full-vector estimate π̂ every ESTIMATE_EVERY periods
ESTIMATE_EVERY = 10
GAIN_KEYS = {
    "ctc": ("Kp", "Kv"),
    "act": ("Kp", "Kv"),
    "act-full": ("Kp", "Kv"),
    "slotine-li": ("KD", "lam"),
    "slotine-li-full": ("KD", "lam"),
}
PARAMETER_NAMES = ("m", "m·cx", "m·cy", "m·cz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


def true_robot(nominal, truth: dict):
    """The plant's robot of a scenario's ``truth`` (scenarios.Scenario.truth) without its payload: the links
    perturbed (``inertia_spread``, ``inertia_seed``) and the joints given the assumed friction."""
    from ..plant.uncertainty import assumed_friction, perturb_inertial, with_friction

    robot = nominal
    if truth.get("inertia_spread"):
        robot = perturb_inertial(robot, truth["inertia_spread"], truth.get("inertia_seed", 0))
    if truth.get("friction"):
        scale = np.broadcast_to(np.asarray(truth.get("friction_scale", 1.0), float), (robot.dof,))
        viscous, coulomb = assumed_friction(robot)
        robot = with_friction(robot, viscous * scale, coulomb * scale)
    return robot


def plant_for(robot, truth: dict, folder: str, run: dict):
    """The MuJoCo plant of ``robot`` with ``truth``'s payload (carried from t = 0, or picked up at
    ``pickup_time``); its MJCF is exported into ``folder``."""
    from ..plant.payload import PayloadPlant

    if run.get("plant", "mujoco") != "mujoco":
        raise SoarobotError(
            f"an uncertainty scenario runs on the MuJoCo plant (the payload is a MuJoCo body), "
            f"not [run] plant = {run['plant']!r}"
        )
    payload, pick = truth.get("payload"), float(truth.get("pickup_time", 0.0))
    from ..plant.disturbances import from_config

    kw = {
        k: run[k]
        for k in ("control_dt", "physics_dt", "integrator", "acceleration", "filter_cutoff", "noise", "seed")
        if k in run
    }
    kw["disturbance"] = from_config(run.get("disturbance"), robot.dof)
    if run.get("plant_preset", "ideal") != "ideal" or run.get(
        "plant_set"
    ):  # the realistic parts (soarobot.plant.realistic)
        from ..plant.realistic import plant_parts, realistic_physics_dt

        kw["realism"] = plant_parts(run.get("plant_preset", "ideal"), run.get("plant_set"))
        kw["preset"] = run.get("plant_preset", "ideal")
        kw["physics_dt"] = realistic_physics_dt(kw["realism"], kw.get("physics_dt", 1e-3))
    return PayloadPlant(
        robot,
        folder,
        payload=payload if payload and pick == 0.0 else None,
        events=[(pick, payload)] if payload and pick > 0.0 else (),
        **kw,
    )


def make_law(law: str, model, params: dict, dt: float):
    """The controller of ``law`` around ``model`` with ``params`` (``friction_factor``, which the full-vector
    rule sets, is an attribute rather than a constructor argument)."""
    from ..control.adaptive import ConsistentCraig, ConsistentSlotineLi
    from ..foundation.checks import check_parameters
    from ..control import make_controller

    params = dict(params)
    factor = params.pop("friction_factor", None)
    if law == "act-full":  # ConsistentCraig passes its other keywords on to ConsistentSlotineLi
        check_parameters(
            ConsistentSlotineLi,
            {k: v for k, v in params.items() if k not in ("Kp", "Kv")},
            f"controller {law!r}",
            skip=("self", "model", "lam", "KD"),
        )
        c = ConsistentCraig(model, dt=dt, **params)
    else:
        c = make_controller(law, model, dt=dt, **params)
    if factor is not None:
        c.friction_factor = float(factor)
    return c


def rated_load(law: str, params: dict, model, q0) -> dict:
    """``params`` with the feedback gains designed for the rated load (:func:`soarobot.control.adaptive.rated_load_gains`):
    per joint the stiffness ω² m_j and damping 2ω m_j of a double pole at −ω, m_j = diag 𝓜(q0) with the rated
    payload.

    How that stiffness is reached depends on where the law's gains act. Computed torque multiplies its
    acceleration gains by the fixed payload-free 𝓜̂, so they are scaled by m_j / m̂_j; Slotine–Li's K_D is a
    torque gain, K_D = ω m_j. Craig's law (act, act-full) multiplies them by its own 𝓜̂(π̂), which adapts towards
    the loaded robot's 𝓜: K_p = ω², K_v = 2ω give ω² m_j there, and the scaled gains would multiply the
    stiffness by m_j / m̂_j a second time as soon as 𝓜̂ learns the payload (323× at joint 6; measured: with the
    payload known to 𝓜̂ from the start the 1 ms loop's spectral radius is 5.46 and every period saturates,
    docs/uncertainty.md)."""
    from ..control.adaptive import rated_load_gains

    if law not in GAIN_KEYS:
        raise SoarobotError(f'gains = "rated-load" has no gains for law {law!r}')
    g = rated_load_gains(model, q0)
    if law in ("act", "act-full"):
        g = {"Kp": g["lam"] ** 2, "Kv": 2.0 * g["lam"]}
    out = dict(params)
    for k in GAIN_KEYS[law]:
        v = g[k]
        out[k] = v.tolist() if isinstance(v, np.ndarray) else v
    return out


def full_vector_rule(
    law: str, model, params: dict, trajectory, duration: float, time_constant: float, dt: float
) -> dict:
    """``params`` with γ (and the friction block's factor) by :func:`soarobot.control.adaptive.rule_gamma` with
    ``per_group``: the fastest mode of the bodies and, on its own, of friction decays with ``time_constant``."""
    from ..control.adaptive import rule_gamma

    probe = make_law(law, model, {**params, "gamma": 1.0}, dt)
    gamma = rule_gamma(probe, trajectory, duration, time_constant, per_group=True)
    return {**params, "gamma": gamma, "friction_factor": probe.friction_factor}


def resolved_params(law: str, params: dict, gains: str, model, trajectory, q0, duration: float, T: float, dt: float):
    """``params`` with ``gains = "rated-load"`` (:func:`rated_load`, at the trajectory's start ``q0``) and then
    ``gamma = "rule"`` resolved: :func:`full_vector_rule` for a full-vector law, else
    :func:`soarobot.control.gains.rule_gamma` (adaptation time constant ``T`` s over ``duration`` s of
    ``trajectory``). What the study's pre-flight check makes of a controller's parameters, and a sweep's run."""
    from ..control import make_controller
    from ..control.gains import RULE, rule_gamma

    params = dict(params)
    if gains == "rated-load":  # before the rule: Γ follows the gains
        params.update(rated_load(law, params, model, q0))
    if params.get("gamma") == RULE and law in FULL_VECTOR_LAWS:
        params.update(full_vector_rule(law, model, params, trajectory, duration, T, dt))
    elif params.get("gamma") == RULE:
        probe = make_controller(law, model, dt=dt, **{**params, "gamma": 1.0})
        params["gamma"] = rule_gamma(probe, trajectory, duration, T)
    return params


def simulate_job(spec: dict, model_dir: str):
    """Run one job of an uncertainty scenario; returns (result, diverged message or None, estimate scores, the
    controller's estimate history every ESTIMATE_EVERY periods or None). The plant's MJCF is exported into
    ``model_dir`` (the study: ``model/<scenario>/`` in its folder, one file for all of a scenario's runs)."""
    from ..plant.base import PlantDiverged
    from ..model.robots import load_robot
    from ..simulation.simulator import simulate
    from ..simulation.scenario import controller_model, make_trajectory

    run, truth = spec["run"], spec["truth"]
    nominal = load_robot(run.get("robot", "irb6620"), tip_link=run.get("tip_link"))
    robot = true_robot(nominal, truth)
    plant = plant_for(robot, truth, model_dir, run)
    parts = None if plant.realism is None else plant.realism.parts  # the motors' inertia, known to the controller
    model = controller_model(nominal, spec["mass_factor"], run.get("model"), run.get("tip_link"), parts)
    c = make_law(spec["law"], model, spec["controller_params"], plant.control_dt)
    traj = make_trajectory(spec["trajectory"], nominal, spec["duration"], **spec["trajectory_params"])
    config = {
        "robot": run.get("robot", "irb6620"),
        "mass_factor": spec["mass_factor"],
        "duration": spec["duration"],
        "controller_name": spec["law"],
        "trajectory_name": spec["trajectory"],
        "plant_name": "mujoco",
        "truth": truth,
    }
    try:
        result = simulate(
            c,
            traj,
            plant,
            spec["duration"],
            config=config,
            allow_unstable=run.get("allow_unstable", False) or spec.get("gains") == "rated-load",
        )
        diverged = None
    except PlantDiverged as e:
        result, diverged = e.result, str(e)
    history = np.array(c.history[ESTIMATE_EVERY - 1 :: ESTIMATE_EVERY]) if getattr(c, "history", None) else None
    return result, diverged, estimate_errors(c, plant, robot), history


def _relative(est, true):
    est, true = np.asarray(est, float), np.asarray(true, float)
    return ((est - true) / np.where(true != 0, true, 1.0)).tolist()


def estimate_errors(c, plant, robot) -> dict:
    """The final estimates scored per parameter group against the plant's truth (``robot``: the links and
    friction without the payload; the payload from ``plant.true_payload``):

    - ``payload``: mass (kg) and its relative error, centre of mass (m, tip frame) and its distance from the
      true one (mm), the inertia about the centre of mass and its relative error ‖Î_c − I_c‖_F / ‖I_c‖_F; with no
      payload carried, the estimate alone (the truth is 0);
    - ``links``: each link's mass relative error, and for the full inertial set each link's inertia about its
      centre of mass, relative (Frobenius) error, and its centre-of-mass error (mm);
    - ``friction``: viscous and Coulomb estimates per joint and their relative errors (the truth is 0 when the
      scenario has no friction: then the estimates alone).
    """
    from ..control.adaptive import ConsistentSlotineLi
    from ..recursions.regressors import body_from_parameters

    if not hasattr(c, "phi_hat") or c.phi_hat is None:
        return {}
    out = {}
    n = robot.dof
    if not isinstance(c, ConsistentSlotineLi):
        out["links"] = {"mass_error_relative": _relative(c.phi_hat, robot.masses)}
        return out
    pi = c.pi_hat
    if c.adapt_payload:
        m, com, Ic = body_from_parameters(pi[c.layout.payload_slice])
        p = {"mass": m, "com": com.tolist(), "inertia_com": Ic.tolist()}
        true = plant.true_payload
        if true is not None:
            mt, ct, It = body_from_parameters(true)
            p.update(
                true_mass=mt,
                true_com=ct.tolist(),
                mass_error_relative=(m - mt) / mt,
                com_error_mm=1e3 * float(np.linalg.norm(com - ct)),
                inertia_error_relative=float(np.linalg.norm(Ic - It) / np.linalg.norm(It)),
            )
        out["payload"] = p
    if c.adapt_inertial:
        links = {
            "mass_error_relative": _relative(pi[0 : 10 * n : 10], robot.masses),
            "inertia_error_relative": [],
            "com_error_mm": [],
        }
        for k, true in enumerate(robot.inertial_parameters()):
            _, ce, Ie = body_from_parameters(pi[10 * k : 10 * k + 10])
            _, ct, It = body_from_parameters(true)
            links["inertia_error_relative"].append(float(np.linalg.norm(Ie - It) / np.linalg.norm(It)))
            links["com_error_mm"].append(1e3 * float(np.linalg.norm(ce - ct)))
        out["links"] = links
    if c.adapt_friction:
        f = pi[c.layout.friction_slice].reshape(n, 2)
        fr = {"viscous": f[:, 0].tolist(), "coulomb": f[:, 1].tolist()}
        if np.any(robot.friction) or np.any(robot.damping):
            fr.update(
                viscous_error_relative=_relative(f[:, 0], robot.damping),
                coulomb_error_relative=_relative(f[:, 1], robot.friction),
            )
        out["friction"] = fr
    return out


def save_estimates(folder: str, history, dt: float) -> None:
    """The estimate history into ``folder``/estimates.npz (time and π̂ every ESTIMATE_EVERY periods)."""
    from ..foundation.runs import atomic_open

    if history is None or not len(history):
        return
    with atomic_open(os.path.join(folder, ESTIMATES), "wb") as f:
        np.savez(f, time=(np.arange(len(history)) + 1) * ESTIMATE_EVERY * dt, pi_hat=history)


def excitation(model, trajectory, duration: float, dt: float, **gains) -> dict:
    """What the trajectory excites, for every group of the full vector: the diagonal of S^½ R S^½ of the
    adaptation-gain rule (:func:`soarobot.control.adaptive.excitation_matrix`) for Slotine–Li on the full vector with
    ``gains`` (its KD, lam; default the chapter-6 rule), each entry ÷ the largest of its group; and how many independent directions of each group's block have an eigenvalue of at
    least 1 % of the block's largest. Returns {group: {"relative": [...], "names": [...], "directions": k,
    "of": r}}."""
    from ..control.adaptive import ConsistentSlotineLi, excitation_matrix

    A = excitation_matrix(ConsistentSlotineLi(model, "full", dt=dt, **gains), trajectory, duration)
    n = model.dof
    groups = {
        "links": slice(0, 10 * n),
        "payload": slice(10 * n, 10 * n + 10),
        "friction": slice(10 * n + 10, A.shape[0]),
    }
    names = {
        "links": [f"link {k + 1} {p}" for k in range(n) for p in PARAMETER_NAMES],
        "payload": list(PARAMETER_NAMES),
        "friction": [f"joint {k + 1} {p}" for k in range(n) for p in ("viscous", "Coulomb")],
    }
    out = {}
    for g, sl in groups.items():
        block = A[sl, sl]
        d = np.diag(block)
        ev = np.linalg.eigvalsh(block)
        out[g] = {
            "relative": (d / d.max()).tolist(),
            "names": names[g],
            "directions": int((ev >= 0.01 * ev.max()).sum()),
            "of": len(d),
        }
    return out


def excitation_words(ex: dict) -> list[str]:
    """The lines of summary.md that say, from :func:`excitation`, what the trajectory excites and what not."""
    lines = []
    for g, e in ex.items():
        rel = np.asarray(e["relative"])
        order = np.argsort(-rel)
        strong = [f"{e['names'][i]} ({rel[i]:.2g})" for i in order if rel[i] >= 0.1]
        weak = [e["names"][i] for i in order if 1e-3 <= rel[i] < 0.1]
        none = [e["names"][i] for i in order if rel[i] < 1e-3]
        text = (
            f"- {g}: {e['directions']} of {e['of']} independent directions excited to at least 1 % of the "
            f"strongest. Well excited (≥ 0.1 of the group's best): {', '.join(strong[:8])}"
            + (" …" if len(strong) > 8 else "")
            + "."
        )
        if weak:
            text += (
                f" Weakly (10⁻³–0.1): {len(weak)} parameters" + (f", e.g. {', '.join(weak[:4])}" if weak else "") + "."
            )
        if none:
            text += f" Hardly at all (< 10⁻³): {len(none)}, e.g. {', '.join(none[:4])}."
        lines.append(text)
    return lines


__all__ = ["FULL_VECTOR_LAWS", "estimate_errors", "excitation", "excitation_words", "simulate_job", "true_robot"]
