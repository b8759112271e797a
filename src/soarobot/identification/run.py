"""`soarobot identify`: one identification written as a run folder.

Full identification (default): base-parameter map of the links plus friction; a Fourier excitation optimised for
the condition number; the data (from the MuJoCo plant of a "true" robot, or a CSV); OLS, WLS and the consistent
fit; validation on a second excitation (plant) or on the last VALIDATION_SHARE of the CSV; the identified model as
TOML and URDF.

The plant's true robot when no CSV is given: the nominal model with each link's mass and inertia scaled by a
seeded factor in [0.8, 1.2] (the CAD masses' stated uncertainty is about ±30 %) and joint friction of
PLANT_VISCOUS and PLANT_COULOMB times each joint's effort limit (an assumption of this demonstration: ABB
publishes no friction numbers). Payload identification (``payload=True``): the arm is identified first on that
measured robot (its files in ``arm/``); then the measured robot with the rated 150 kg payload (RATED_PAYLOAD)
merged into its last link runs a wrist excitation (last three joints, the rest of the arm held) under computed
torque on the nominal arm told the payload's mass (pipeline.declared_load), and the payload is estimated with
the exact, the identified and the CAD arm (payload.json's "arms", with the recording's clipped share).

Folder: excitation.json, data.csv (and validation.csv), base_parameters.txt/.json, estimates.json,
validation.json, figures/validation.png, model.toml and model.urdf (or payload.json and arm/), summary.txt; after a plant
run also the robot it measured, measured_robot.toml and .urdf (TRUTH_FILES), and base_parameter_errors.txt
(every base parameter's true value and each model's estimate and relative error, :mod:`.report`).
"""

from __future__ import annotations

import json
import os

import numpy as np

from ..model.chain import SerialChain
from ..recursions.regressors import parameter_vector, regressor_batch, with_payload
from . import pipeline as pl
from .base import base_parameters
from ..foundation.errors import SoarobotError
from ..foundation.runs import atomic_open, atomic_path
from .data import DEFAULT_CUTOFF, Record, check_cutoff, prepare, read_csv, record_from_run, write_csv
from .excitation import optimise_excitation
from .output import parameter_toml
from .report import base_parameter_errors, describe_errors, parameter_lines
from .report import payload_errors, payload_lines

PLANT_VISCOUS = 0.002  # N·m·s/rad per N·m of effort limit
PLANT_COULOMB = 0.005  # N·m per N·m of effort limit
VALIDATION_SHARE = 0.25
TRUTH_FILES = ("measured_robot.toml", "measured_robot.urdf")  # the made-up robot a plant run measured
# The realistic plant's parts for data like a robot's (ours): its Stribeck friction off, so that the friction
# is the measured robot's own, which measured_robot.toml states
SENSING_PLANT_SET = {"friction": False}
MAX_TORQUE_CONSTANT_ERROR = 0.5
PLANT_DT = 1e-3  # s, the plant run's sample period
FREQUENCY, WRIST_FREQUENCY = 0.1, 0.2  # Hz, the base frequency of the full and the wrist excitation
# Option limits (stated in docs/command-line.md): beyond them a run is a typing mistake, not an experiment
MAX_PERIODS = 20
MAX_NOISE = 0.1  # rad, σ of the position noise
MAX_TORQUE_NOISE = 1e4  # N·m
MAX_SEED = 2**31  # the validation excitation takes seed + 1000
MAX_MIN_SPEED = 10.0  # rad/s, the slowest joint speed whose rows the fit keeps (pipeline.FRICTION_MIN_SPEED)


def true_robot(nominal: SerialChain, seed: int) -> SerialChain:
    """The plant's robot for a demonstration (module docstring)."""
    rng = np.random.default_rng(seed)
    eff = np.where(np.isfinite(nominal.effort_limits), nominal.effort_limits, 100.0)
    return nominal.scaled(rng.uniform(0.8, 1.2, nominal.dof)).replace(
        damping=PLANT_VISCOUS * eff, friction=PLANT_COULOMB * eff
    )


def _json(obj) -> str:
    return json.dumps(obj, indent=1, default=lambda x: x.tolist() if isinstance(x, np.ndarray) else str(x))


def check_options(*, seed=0, noise=1e-5, torque_noise=0.0, periods=1, cutoff=None, min_speed=None) -> None:
    """Refuse, in one line, an option outside its stated range, before anything runs."""

    def number(v):
        return not isinstance(v, bool) and isinstance(v, (int, float)) and np.isfinite(v)

    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < MAX_SEED:
        raise SoarobotError(f"--seed must be an integer from 0 to {MAX_SEED - 1}, got {seed!r}")
    if not (number(noise) and 0 <= noise <= MAX_NOISE):
        raise SoarobotError(f"--noise must be a number from 0 to {MAX_NOISE:g} rad, got {noise!r}")
    if not (number(torque_noise) and 0 <= torque_noise <= MAX_TORQUE_NOISE):
        raise SoarobotError(f"--torque-noise must be a number from 0 to {MAX_TORQUE_NOISE:g} N·m, got {torque_noise!r}")
    if isinstance(periods, bool) or not isinstance(periods, (int, np.integer)) or not 1 <= periods <= MAX_PERIODS:
        raise SoarobotError(f"--periods must be an integer from 1 to {MAX_PERIODS}, got {periods!r}")
    if cutoff is not None and not number(cutoff):
        raise SoarobotError(f"--cutoff must be a finite number of Hz, got {cutoff!r}")
    if min_speed is not None and not (number(min_speed) and 0 <= min_speed <= MAX_MIN_SPEED):
        raise SoarobotError(f"--min-speed must be a number from 0 to {MAX_MIN_SPEED:g} rad/s, got {min_speed!r}")


def _sensing(plant_preset, torque_constant_error, from_csv, from_run, payload) -> dict | None:
    """The realistic measurement of a plant run (``--plant-preset``, ``--torque-constant-error``) checked, or
    None for the ideal one."""
    if plant_preset is not None or torque_constant_error:
        from ..plant.realistic import PRESETS

        if plant_preset not in PRESETS:
            raise SoarobotError(
                f"--plant-preset must be one of {list(PRESETS)} (--torque-constant-error needs one), "
                f"got {plant_preset!r}"
            )
        e = torque_constant_error
        if isinstance(e, bool) or not isinstance(e, (int, float)) or not 0 <= e <= MAX_TORQUE_CONSTANT_ERROR:
            raise SoarobotError(
                f"--torque-constant-error must be a number from 0 to {MAX_TORQUE_CONSTANT_ERROR:g}, got {e!r}"
            )
        if from_csv is not None or from_run is not None or payload:
            raise SoarobotError(
                "--plant-preset and --torque-constant-error shape a plant run's measurements; they "
                "take no --from-csv, --from-run or --payload"
            )
        return {"preset": plant_preset, "torque_constant_error": float(e)}
    return None


def run_identification(
    nominal: SerialChain,
    out: str,
    *,
    from_csv=None,
    from_run=None,
    payload=False,
    seed=0,
    noise=1e-5,
    torque_noise=0.0,
    periods=1,
    quick=False,
    cutoff=None,
    compare=False,
    plant_preset=None,
    torque_constant_error=0.0,
    min_speed=None,
    progress=print,
) -> dict:
    """Identify (module docstring) and write the run folder ``out``. Every option and the CSV (or the run folder
    ``from_run`` of ``soarobot simulate``) are checked before anything runs, and every result is computed before the
    first file is written, so a refusal leaves nothing behind; each file is written atomically.
    """
    from ..foundation.extras import require

    require("identify", "soarobot identify")
    say = progress or (lambda m: None)
    check_options(
        seed=seed, noise=noise, torque_noise=torque_noise, periods=periods, cutoff=cutoff, min_speed=min_speed
    )
    if from_csv is not None and from_run is not None:
        raise SoarobotError("--from-csv and --from-run both give the data; choose one")
    sensing = _sensing(plant_preset, torque_constant_error, from_csv, from_run, payload)
    if compare and (from_csv is not None or from_run is not None or payload):
        raise SoarobotError(
            "--compare tracks on the robot a plant run measured; it needs no --from-csv, --from-run "
            "or --payload (for recorded data: soarobot simulate --model, docs/identification.md)"
        )
    cut = DEFAULT_CUTOFF if cutoff is None else float(cutoff)
    opt = dict(candidates=10, refinements=10) if quick else {}
    # bad input fails before any file
    csv_record = (
        read_csv(from_csv, nominal)
        if from_csv is not None
        else record_from_run(from_run, nominal)
        if from_run is not None
        else None
    )
    if csv_record is None:  # the plant run's samples: periods of 1/f after a settling period
        samples = int(round(periods / (WRIST_FREQUENCY if payload else FREQUENCY) / PLANT_DT))
        check_cutoff(cut, PLANT_DT, min(samples, int(round(1 / FREQUENCY / PLANT_DT))))
    elif payload:
        check_cutoff(cut, csv_record.dt, len(csv_record.time))
    else:
        check_cutoff(cut, csv_record.dt, len(csv_record.time) - int(len(csv_record.time) * (1 - VALIDATION_SHARE)))
    if payload:
        files, result = _payload(nominal, csv_record, seed, noise, torque_noise, periods, opt, cut, say, min_speed)
    else:
        files, result = _full(
            nominal, csv_record, seed, noise, torque_noise, periods, opt, cut, say, compare, sensing, min_speed
        )
    write_files(out, files)
    return result


def write_files(out: str, files: dict) -> None:
    """Write ``files`` (name -> text, or a function that writes the file at a given path) into ``out``."""
    try:
        os.makedirs(os.path.join(out, "figures"), exist_ok=True)
        for name in files:
            os.makedirs(os.path.dirname(os.path.join(out, name)), exist_ok=True)
    except OSError as e:
        raise SoarobotError(f"cannot create {out}: {e.strerror}") from None
    for name, content in files.items():
        path = os.path.join(out, name)
        if callable(content):
            with atomic_path(path, os.path.splitext(name)[1]) as tmp:
                content(tmp)
        else:
            with atomic_open(path) as f:
                f.write(content)


def _record(rec: Record, chain: SerialChain):
    return lambda path: write_csv(rec, path, chain)


def _full(
    nominal, csv_record, seed, noise, torque_noise, periods, opt, cut, say, compare=False, sensing=None, min_speed=None
) -> tuple[dict, dict]:
    """The full identification (links and friction; with a realistic ``sensing`` chain also the drives'
    reflected inertia, the armature), computed: (files, result)."""
    armature = sensing is not None
    say(f"base parameters of {nominal.name}: links and friction" + (" and armature" if armature else ""))
    excite = base_parameters(nominal, friction=True)
    base = base_parameters(nominal, friction=True, armature=True) if armature else excite
    files = {"base_parameters.txt": base.describe() + "\n", "base_parameters.json": _json(base.to_dict())}
    say(base.describe().splitlines()[0])
    rec, vrec, truth = _records(
        nominal, excite, csv_record, seed, (noise, torque_noise, periods), opt, sensing, say, files
    )
    files["data.csv"], files["validation.csv"] = _record(rec, nominal), _record(vrec, nominal)
    say(f"zero-phase Butterworth (2nd order, forward-backward) at {cut:g} Hz; q̇, q̈ by central differences")
    data, vdata = prepare(rec, cut), prepare(vrec, cut)
    res = pl.identify(nominal, data, base, armature=armature, min_speed=min_speed, progress=say)
    beta_cad = base.base(parameter_vector(nominal, friction=True, armature=armature))
    links_only = np.array(res.consistent.full, dtype=np.float64)
    links_only[base.layout.friction_slice] = 0.0
    fits = {
        "CAD": beta_cad,
        "identified": base.base(links_only),
        "identified + friction": res.consistent.beta,
        "OLS": res.ols.beta,
        "WLS": res.wls.beta,
    }
    val = pl.validation(nominal, vdata, base, fits, armature=armature)
    shown = {k: val["predicted"][k] for k in ("CAD", "identified", "identified + friction")}
    files["figures/validation.png"] = lambda path: pl.plot_validation(
        vdata, {**val, "predicted": shown}, path, nominal.joint_names
    )
    report = _report(base, fits, val, truth, nominal, res, vdata, armature)
    model = pl.chain_from_full(nominal, res.consistent.full, armature=armature)
    from ..recursions.export import urdf_string

    files["estimates.json"] = _json(_estimates(base, res))
    files["validation.json"] = _json(report)
    files["model.toml"] = parameter_toml(model, f"{nominal.name} identified by soarobot identify (consistent fit)")
    files["model.urdf"] = urdf_string(model)
    if truth is not None:
        note = (
            f"the robot soarobot identify measured: {nominal.name} with its links scaled by seeded factors and "
            f"joint friction added (seed {seed}; soarobot.identification.run.true_robot)"
            + (
                f", the drives' reflected rotor inertia as armature (the {sensing['preset']!r} plant's; its "
                "elastic joints are not in this rigid model)"
                if sensing is not None
                else ""
            )
            + ". Not the nominal model."
        )
        files[TRUTH_FILES[0]] = parameter_toml(truth, note)
        files[TRUTH_FILES[1]] = urdf_string(truth)
        files["base_parameter_errors.txt"] = "\n".join(parameter_lines(report["base_parameter_error"])) + "\n"
    comparison = None
    if compare:
        from .compare import tracking_comparison

        comparison = tracking_comparison(nominal, model, truth, progress=say)
        files["comparison.json"] = _json(comparison)
    files["summary.txt"] = _summary(nominal, base, res, val, report, truth, comparison)
    if sensing is not None:
        files["summary.txt"] = (
            f"measurements: the {sensing['preset']!r} plant's sensing chain (q) and the drives' "
            f"currents (τ), torque constants off by up to ±{100 * sensing['torque_constant_error']:g} "
            "%; the armature identified too\n" + files["summary.txt"]
        )
    return files, {
        "identification": res,
        "validation": val,
        "report": report,
        "model": model,
        "base": base,
        "truth": truth,
        "comparison": comparison,
    }


def _records(nominal, excite, csv_record, seed, measurement, opt, sensing, say, files) -> tuple:
    """(the identification record, the validation record, the robot measured or None): the excitation optimised
    and run on the plant of a made-up true robot (``measurement`` = (σ_q, σ_τ, periods); its excitation into
    ``files``), or ``csv_record`` split into the two."""
    noise, torque_noise, periods = measurement
    truth = None
    record = dict(noise=(noise, 0, 0), torque_noise=torque_noise, dt=PLANT_DT)
    if sensing is not None:
        record.update(
            preset=sensing["preset"],
            plant_set=SENSING_PLANT_SET,
            torque_constant_error=sensing["torque_constant_error"],
        )
    if csv_record is None:
        traj, c = optimise_excitation(
            nominal, excite, groups={"friction": True}, seed=seed, frequency=FREQUENCY, progress=say, **opt
        )
        files["excitation.json"] = _json({**traj.config(), "condition_number_planned": c})
        truth = true_robot(nominal, seed)
        if sensing is not None:
            say(
                f"measured as a robot's controller would: the {sensing['preset']!r} plant's sensing chain for q, "
                f"the drives' currents for τ, torque constants off by up to ±{sensing['torque_constant_error']:g}"
            )
        say(
            f'the plant runs not {nominal.name} itself but a made-up "true" robot (its links scaled by seeded '
            f"factors in [0.8, 1.2], joint friction added; seed {seed}), written as {TRUTH_FILES[0]}"
        )
        say(
            f"excitation: {traj.a.shape[1]} harmonics of {traj.f} Hz, condition number {c:.1f}; running it on the "
            "MuJoCo plant"
        )
        rec = pl.record_on_plant(truth, nominal, traj, periods, seed=seed, progress=say, **record)
        vtraj, _ = optimise_excitation(
            nominal,
            excite,
            groups={"friction": True},
            seed=seed + 1000,
            frequency=FREQUENCY,
            candidates=5,
            refinements=0,
        )
        vrec = pl.record_on_plant(truth, nominal, vtraj, 1, seed=seed + 1, **record)
        if sensing is not None:  # the robot measured: its drives' rotor inertia is in every current
            from ..plant.realistic import plant_parts, with_known_motors

            truth = with_known_motors(truth, plant_parts(sensing["preset"], SENSING_PLANT_SET))
    else:
        rec = csv_record
        split = int(len(rec.time) * (1 - VALIDATION_SHARE))
        rec, vrec = (
            Record(rec.time[:split], rec.q[:split], rec.tau[:split]),
            Record(rec.time[split:], rec.q[split:], rec.tau[split:]),
        )
    return rec, vrec, truth


def _estimates(base, res) -> dict:
    return {
        "condition_number": res.condition,
        "timings_s": res.timings,
        "min_speed": res.min_speed,
        "rows_kept": res.rows_kept,
        "names": list(base.layout.names),
        "base_names": [base.names[i] for i in base.independent],
        "OLS": {"beta": res.ols.beta, "std": np.sqrt(np.diag(res.ols.cov)), "sigma": res.ols.sigma},
        "WLS": {"beta": res.wls.beta, "std": np.sqrt(np.diag(res.wls.cov)), "sigma": res.wls.sigma},
        "consistent": {"beta": res.consistent.beta, "full": res.consistent.full, **res.consistent.notes},
        "OLS_min_pseudo_inertia_eigenvalue_per_link": "not defined (OLS estimates base parameters only)",
    }


def _report(base, fits, val, truth, nominal, res, vdata, armature=False) -> dict:
    report = {
        "rms_torque": val["rms_torque"],
        "fits": val["fits"],
        "models": {
            "CAD": f"the nominal model {nominal.name} (its own friction: viscous "
            f"{_listed(nominal.damping)}, Coulomb {_listed(nominal.friction)})",
            "identified": "the consistent fit's links, without friction",
            "identified + friction": "the consistent fit (model.toml): links and friction",
            "OLS": "ordinary least squares, base parameters",
            "WLS": "weighted least squares",
        },
    }
    if truth is not None:
        beta_true = base.base(parameter_vector(truth, friction=True, armature=armature))
        names = [base.names[i] for i in base.independent]
        Yb = base.columns(regressor_batch(nominal, vdata.q, vdata.qd, vdata.qdd, friction=True, armature=armature))
        report["base_parameter_error"] = base_parameter_errors(
            names, fits, beta_true, Yb, np.asarray(val["rms_torque"])
        )
        report["true_base"] = beta_true.tolist()
        report["mass_error_consistent"] = (
            pl.chain_from_full(nominal, res.consistent.full, armature=armature).masses - truth.masses
        ).tolist()
    return report


def _listed(v) -> str:
    return "[" + ", ".join(f"{x:.4g}" for x in np.asarray(v)) + "]"


def _summary(nominal, base, res, val, report, truth, comparison=None) -> str:
    lines = [f"identification of {nominal.name}: {base.rank} base parameters, condition number {res.condition:.1f}"]
    if truth is not None:
        lines += [
            f'measured robot: not the nominal {nominal.name} but a made-up "true" robot (seeded), written as '
            f"{TRUTH_FILES[0]} and {TRUTH_FILES[1]}; simulate on it with --plant-model {TRUTH_FILES[0]}"
        ]
    lines += ["validation torque RMS error per joint, as a fraction of the RMS torque:"]
    for k, v in val["fits"].items():
        lines.append(f"  {k:22s} " + "  ".join(f"{100 * r:6.2f} %" for r in v["relative"]))
    if truth is not None:
        lines += describe_errors(report["base_parameter_error"])
    if comparison is not None:
        from .compare import describe

        lines += describe(comparison)
    return "\n".join(lines) + "\n"


def _against_the_truth(res: dict, est, estimates: dict, arms: dict, recording: dict) -> list[str]:
    """Into ``res`` (payload.json): the rated payload carried, ``est``'s errors, every arm's estimate and the
    recording's saturation; returns the summary's lines of it."""
    lines = []
    m, c, I = pl.RATED_PAYLOAD
    res["truth"] = {"mass": m, "com": c.tolist(), "inertia_about_com": I.tolist()}
    res["mass_error_relative"] = (est.mass - m) / m
    res["com_error_m"] = float(np.linalg.norm(est.com - c))
    res["inertia_error_relative"] = payload_errors(est, pl.RATED_PAYLOAD)["inertia_error_relative"]
    lines.append(
        f"against the truth: mass {100 * res['mass_error_relative']:+.3f} %, centre of mass "
        f"{1e3 * res['com_error_m']:.3f} mm off"
    )
    res["arms"] = {
        name: {**e.to_dict(), "arm": arms[name][1], **payload_errors(e, pl.RATED_PAYLOAD)}
        for name, e in estimates.items()
    }
    res["recording"] = recording
    lines += payload_lines(res["arms"])
    lines.append(
        f"recording: torque clipped at the effort limits in {100 * recording['saturated_fraction']:.1f} "
        "% of the control periods (per joint "
        + " ".join(f"{100 * x:.1f} %" for x in recording["saturated_fraction_per_joint"])
        + ")"
    )
    return lines


def _payload(
    nominal, csv_record, seed, noise, torque_noise, periods, opt, cut, say, min_speed=None
) -> tuple[dict, dict]:
    """Payload identification. From a plant run: the arm identified first as :func:`_full` does, on the same measured
    robot (its files in ``arm/``), then that robot carrying the rated payload runs the wrist excitation under
    computed torque on the nominal arm told of the payload's mass (pipeline.declared_load), and the payload is
    estimated with the exact arm (the measured robot), the identified arm and the CAD arm. From a CSV: with the
    nominal arm only.
    """
    truth, files, recording = None, {}, None
    arms = {"given": (nominal, f"the nominal model {nominal.name}")}
    if csv_record is None:
        say(
            "payload identification: the arm first, identified on the measured robot as soarobot identify does "
            "(files in arm/)"
        )
        arm_files, arm = _full(nominal, None, seed, noise, torque_noise, periods, opt, cut, say, min_speed=min_speed)
        files.update({f"arm/{k}": v for k, v in arm_files.items()})
        measured, declared = arm["truth"], pl.declared_load(pl.RATED_PAYLOAD)
        traj, c = pl.wrist_excitation(nominal, seed=seed, frequency=WRIST_FREQUENCY, payload=declared, progress=say)
        files["excitation.json"] = _json({**traj.config(), "condition_number_planned": c})
        truth = with_payload(measured, pl.RATED_PAYLOAD)
        say(
            f"wrist excitation: condition number {c:.1f}; the measured robot carries the rated "
            f"{pl.RATED_PAYLOAD[0]:g} kg; the controller, computed torque on {nominal.name}, is told its mass"
        )
        rec = pl.record_on_plant(
            truth,
            with_payload(nominal, declared),
            traj,
            periods,
            noise=(noise, 0, 0),
            torque_noise=torque_noise,
            seed=seed,
            dt=PLANT_DT,
            progress=say,
        )
        recording = {
            "controller_model": f"{nominal.name} with the declared load: {declared[0]:g} kg at the flange "
            "(centre of mass and inertia not told)",
            "saturated_fraction": float(rec.saturated.any(axis=1).mean()),
            "saturated_fraction_per_joint": rec.saturated.mean(axis=0).tolist(),
        }
        arms = {
            "exact": (measured, "the measured robot (arm/measured_robot.toml)"),
            "identified": (arm["model"], "the identified arm (arm/model.toml)"),
            "CAD": (nominal, f"the nominal model {nominal.name}"),
        }
    else:
        rec = csv_record
    files["data.csv"] = _record(rec, nominal)
    data = prepare(rec, cut)
    estimates = {name: pl.identify_payload(chain, data, friction=True) for name, (chain, _) in arms.items()}
    est = estimates["exact" if truth is not None else "given"]
    res = est.to_dict()
    res["arm"] = arms["exact" if truth is not None else "given"][1]
    lines = [
        f"payload: mass {est.mass:.4f} ± {est.mass_std:.4f} kg, centre of mass "
        f"{np.array2string(est.com * 1e3, precision=2)} ± {np.array2string(est.com_std * 1e3, precision=2)} mm "
        f"(tip frame), condition number {est.condition:.1f}, with {res['arm']}"
    ]
    if truth is not None:
        lines += _against_the_truth(res, est, estimates, arms, recording)
    files["payload.json"] = _json(res)
    files["summary.txt"] = "\n".join(lines) + "\n"
    return files, {"payload": est, "report": res, "estimates": estimates}
