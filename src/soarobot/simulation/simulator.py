"""One closed-loop run: a controller tracking a trajectory on a plant (thesis ch. 6), its record and metrics.

:func:`simulate` takes the objects (a controller from :mod:`soarobot.control`, a trajectory from
:mod:`soarobot.control.trajectories`, a plant from :mod:`soarobot.plant`) and returns a :class:`SimulationResult`;
:mod:`soarobot.simulation.scenario` builds them from a run described by names and numbers.

Timing: the run has N = duration / control_dt control periods. Sample k is taken at t_k = k·control_dt:
the measured state goes to the controller, whose torque is held over [t_k, t_{k+1}). The record holds the
N samples t_0 … t_{N−1}; "second half" means t ≥ duration/2.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field

import numpy as np
from ..foundation._numba import njit

from ..model.chain import SerialChain
from ..control import Controller, check_loop
from ..foundation.errors import SoarobotError, SoarobotWarning
from ..recursions.kinematics import compiled_model
from ..recursions.kinematics import poses as _poses
from ..recursions.kinematics import tip_pose_kernel as _tip_pose
from .loop import CompiledLoop, Desired, Records
from .loop import unavailable as loop_unavailable
from ..plant.base import Plant, PlantDiverged
from ..control.trajectories import Trajectory, checked_samples, sample_count

RESULT_ARRAYS = (
    "time",
    "q",
    "qd",
    "q_des",
    "qd_des",
    "qdd_des",
    "tau_demand",
    "tau",
    "tau_applied",
    "saturated",
    "phi_hat",
    "tip_des",
    "tip",
    "true_masses",
    "initial_masses",
)


@dataclass
class SimulationResult:
    """The record of one run. Per sample k (first axis, N samples): ``time``; true ``q``, ``qd``; desired
    ``q_des``, ``qd_des``, ``qdd_des``; the controller's unsaturated ``tau_demand``, the commanded (saturated)
    ``tau`` and the plant's ``tau_applied`` (held over [t_k, t_{k+1})); ``saturated`` flags per joint;
    ``phi_hat`` (link-mass estimates after the update at t_k, adaptive controllers only, else None);
    ``tip_des`` and ``tip`` (4×4 world poses). ``true_masses`` are the plant's link masses and
    ``initial_masses`` the controller model's. ``config`` is the resolved configuration; ``diverged`` the
    divergence message if the run stopped early."""

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    qdd_des: np.ndarray
    tau_demand: np.ndarray
    tau: np.ndarray
    tau_applied: np.ndarray
    saturated: np.ndarray
    phi_hat: np.ndarray | None
    tip_des: np.ndarray
    tip: np.ndarray
    true_masses: np.ndarray
    initial_masses: np.ndarray
    config: dict = field(default_factory=dict)
    diverged: str | None = None
    _metrics: dict | None = field(default=None, repr=False)

    @property
    def error(self) -> np.ndarray:
        """Joint tracking error e = q_d − q (eq. 4.3), (N, n)."""
        return self.q_des - self.q

    @property
    def metrics(self) -> dict:
        """See :func:`compute_metrics`."""
        if self._metrics is None:
            self._metrics = compute_metrics(self)
        return self._metrics

    def save(self, out_dir, force: bool = False, *, csv: bool = False, figures: bool = False, command=None) -> None:
        """Write the run folder ``out_dir`` (see :mod:`soarobot.foundation.runs`): ``config.json`` (the resolved
        configuration and the divergence message), ``results.npz`` (and ``results.csv`` with ``csv``),
        ``metrics.json``, with ``figures`` ``figures/tracking.png`` (:func:`soarobot.foundation.plots.tracking_figure`),
        and ``run.json`` (model files' SHA-256, versions, machine, status). A folder that already holds
        anything is refused unless ``force``. Every file is written atomically."""
        from ..foundation import runs

        arrays = {k: getattr(self, k) for k in RESULT_ARRAYS if getattr(self, k) is not None}
        with runs.open_run(out_dir, kind="simulate", force=force, command=command) as run:
            run.record_model_files(_model_files(self.config))
            run.write_json("config.json", {**self.config, "diverged": self.diverged})
            run.write_arrays("results.npz", arrays)
            if csv:
                run.write_text("results.csv", self.joint_csv())
            run.write_json("metrics.json", self.metrics)
            if figures:
                from ..foundation.plots import tracking_figure

                run.write_figure("figures/tracking.png", tracking_figure(self))
            if self.diverged is not None:
                run.status = f"diverged: {self.diverged}"
            run.extra["warnings"] = list(self.config.get("warnings", []))

    def joint_csv(self) -> str:
        """The record as a joint CSV (:mod:`soarobot.foundation.jointcsv`): time, the plant's q and q̇, q̈ by central
        differences of q̇ (the plant's acceleration is not recorded), and the applied torque at the sample
        instants (:func:`soarobot.foundation.jointcsv.torque_at_samples`)."""
        from ..foundation.jointcsv import Joints, to_text, torque_at_samples

        if "joint_names" not in self.config or "joint_types" not in self.config:
            raise SoarobotError(
                "the run's config names no joint_names and joint_types (a run from an older "
                "soarobot?): its CSV's columns and units are unknown"
            )
        joints = Joints(tuple(self.config["joint_names"]), tuple(self.config["joint_types"]))
        qdd = np.gradient(self.qd, self.time, axis=0) if len(self.time) > 1 else np.zeros_like(self.qd)
        return to_text(joints, self.time, self.q, self.qd, qdd, torque_at_samples(self.tau_applied))

    @classmethod
    def load(cls, out_dir) -> "SimulationResult":
        """Read a run folder written by :meth:`save`, every file checked first (:func:`soarobot.foundation.runs.read_run`)."""
        from ..foundation import runs

        run = runs.read_run(out_dir)
        a = run.arrays(required=tuple(k for k in RESULT_ARRAYS if k != "phi_hat"))
        config = dict(run.config)
        diverged = config.pop("diverged", None)
        return cls(**{k: a.get(k) for k in RESULT_ARRAYS}, config=config, diverged=diverged)


def _model_files(config: dict) -> list:
    """The files that define a run's robot: its parameter file or URDF, and the plant's MJCF."""
    from ..model.robots import irb6620_parameter_path

    robot = config.get("robot")
    files = [irb6620_parameter_path()] if robot == "irb6620" else [robot] if robot and os.path.isfile(robot) else []
    for key in ("model", "plant_model"):  # the controller's and the plant's model files
        path = (config.get("scenario") or {}).get(key)
        if path and os.path.isfile(path):
            files.append(path)
    plant = config.get("plant")
    if isinstance(plant, dict) and plant.get("mjcf"):
        files.append(plant["mjcf"])
    return files


def _rms(x, axis=0):
    return np.sqrt(np.mean(np.square(x), axis=axis))


def compute_metrics(r: SimulationResult) -> dict:
    """Tracking metrics of a run, JSON-ready.

    Joint errors in rad: ``joint_rms``/``joint_max`` per joint over the whole run and ``*_second_half`` over
    t ≥ duration/2; ``rms``/``rms_second_half`` pool all joints (the RMS of every entry of e), ``max``/
    ``max_second_half`` the largest |e|. Tip: position error ‖p_d − p‖ RMS and max in mm (whole run and second
    half), orientation error: the angle of R_d Rᵀ, RMS and max in rad. ``saturated_fraction``: share of control
    periods in which at least one joint's torque was saturated, and per joint. For adaptive runs,
    ``final_masses``, ``mass_error_relative`` = (φ̂_end − m_true)/m_true per link and its largest magnitude.
    """
    e = r.error
    if len(e) == 0:
        return {"samples": 0}
    duration = float(r.config.get("duration", r.time[-1] + (r.time[1] - r.time[0] if len(r.time) > 1 else 0.0)))
    half = r.time >= duration / 2 - 1e-9
    if not half.any():
        half = np.ones(len(e), dtype=bool)
    eh = e[half]
    dp = np.linalg.norm(r.tip_des[:, :3, 3] - r.tip[:, :3, 3], axis=1) * 1e3
    # rotation angle between R_d and R from ‖R_d − R‖_F = 2√2 sin(θ/2), accurate for small angles
    chord = np.linalg.norm((r.tip_des[:, :3, :3] - r.tip[:, :3, :3]).reshape(len(e), 9), axis=1)
    ang = 2.0 * np.arcsin(np.minimum(chord / (2.0 * np.sqrt(2.0)), 1.0))
    m = {
        "samples": int(len(e)),
        "duration": duration,
        "rms": float(_rms(e.ravel())),
        "max": float(np.abs(e).max()),
        "rms_second_half": float(_rms(eh.ravel())),
        "max_second_half": float(np.abs(eh).max()),
        "joint_rms": _rms(e).tolist(),
        "joint_max": np.abs(e).max(axis=0).tolist(),
        "joint_rms_second_half": _rms(eh).tolist(),
        "joint_max_second_half": np.abs(eh).max(axis=0).tolist(),
        "tip_position_rms_mm": float(_rms(dp)),
        "tip_position_max_mm": float(dp.max()),
        "tip_position_rms_mm_second_half": float(_rms(dp[half])),
        "tip_position_max_mm_second_half": float(dp[half].max()),
        "tip_orientation_rms_rad": float(_rms(ang)),
        "tip_orientation_max_rad": float(ang.max()),
        "saturated_fraction": float(r.saturated.any(axis=1).mean()),
        "saturated_fraction_per_joint": r.saturated.mean(axis=0).tolist(),
        "max_abs_tau": np.abs(r.tau).max(axis=0).tolist(),
        "diverged": r.diverged,
    }
    if r.phi_hat is not None:
        final = r.phi_hat[-1]
        rel = (final - r.true_masses) / r.true_masses
        m.update(
            {
                "final_masses": final.tolist(),
                "true_masses": r.true_masses.tolist(),
                "mass_error_relative": rel.tolist(),
                "mass_error_relative_max": float(np.abs(rel).max()),
            }
        )
    return m


@njit(cache=True)
def _tip_batch(L, Q, out):
    """World tip pose (4×4) for every row of Q."""
    N, n = Q.shape
    R, p, h, Rt, pt = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((3, 3)), np.empty(3)
    for s in range(N):
        _poses(L, Q[s], R, p, h)
        _tip_pose(L, R, p, Rt, pt)
        for i in range(3):
            for j in range(3):
                out[s, i, j] = Rt[i, j]
            out[s, i, 3] = pt[i]
            out[s, 3, i] = 0.0
        out[s, 3, 3] = 1.0


def _tip_poses(chain: SerialChain, Q: np.ndarray) -> np.ndarray:
    out = np.empty((len(Q), 4, 4))
    _tip_batch(compiled_model(chain), np.ascontiguousarray(Q), out)
    return out


# The desired runs sampled in this process, by everything they depend on (the trajectory's sample_key, the
# run's N and dt, the chain's compiled model and, when checked, its limits): (Q, Q̇, Q̈, tip poses), read-only.
# A study runs every controller of a scenario on the same trajectory, and sampling, checking and posing it costs
# ten times a copy (docs/performance.md, "Caches kept in a process"). A hit is copied, so that every result
# owns its arrays. Up to _DESIRED_KEPT runs of at most _DESIRED_BYTES each are kept.
_DESIRED: dict = {}
_DESIRED_KEPT = 8
_DESIRED_BYTES = 16 << 20
LOOPS = ("auto", "compiled", "python")  # simulate's choice of loop
# The most periods of one compiled-loop call when no progress is reported: its noise draws are (periods, 3, n).
MAX_STRETCH = 1 << 16


def _desired(chain: SerialChain, trajectory: Trajectory, duration: float, dt: float, t: np.ndarray, check: bool):
    """(Q_des, QD_des, QDD_des, tip_des): ``trajectory`` sampled at the run's times t = k·dt, k = 0 … N−1 (with
    ``check`` checked against the chain, :func:`checked_samples`), and the tip poses of Q_des if the trajectory
    has a :meth:`~soarobot.control.trajectories.Trajectory.sample_key` (else None, computed after the run). Samples
    not of shape (N, dof) are refused naming the trajectory."""
    from ..control.trajectories import grid_key

    sample_key = getattr(trajectory, "sample_key", None)  # a trajectory need not derive from Trajectory
    parts, key = (sample_key() if sample_key is not None else None), None
    if parts is not None:
        limits = (chain.lower, chain.upper, chain.velocity_limits) if check else ()
        key = (type(trajectory), check, grid_key(*parts, compiled_model(chain), *limits, [len(t), dt]))
        known = _DESIRED.get(key)
        if known is not None:
            return tuple(a.copy() for a in known)
    samples = checked_samples(chain, trajectory, duration, dt, t) if check else trajectory.sample(t)
    desired = [np.ascontiguousarray(a, dtype=np.float64) for a in samples]
    for name, a in zip(("q_des", "qd_des", "qdd_des"), desired):
        if a.shape != (len(t), chain.dof):  # the compiled loop reads these rows unchecked
            raise SoarobotError(
                f"{trajectory.name} trajectory's sample() gave {name} of shape {a.shape} for "
                f"{len(t)} times, expected {(len(t), chain.dof)}"
            )
    if key is None:
        return (*desired, None)
    desired.append(_tip_poses(chain, desired[0]))
    if sum(a.nbytes for a in desired) <= _DESIRED_BYTES:
        if len(_DESIRED) >= _DESIRED_KEPT:
            _DESIRED.pop(next(iter(_DESIRED)))
        kept = tuple(a.copy() for a in desired)
        for a in kept:
            a.flags.writeable = False
        _DESIRED[key] = kept
    return tuple(desired)


def _python_loop(
    controller: Controller, plant: Plant, desired: Desired, rec: Records, adaptive: bool, N: int, every: int, progress
) -> None:
    """The reference closed loop: periods 0 … N−1 through the public interfaces alone (``plant.measure``,
    ``controller.torque``, ``plant.step``), recorded into ``rec``. Any controller and plant run here; the
    compiled loop (:mod:`soarobot.simulation.loop`) takes the same steps in the same order for the built-in ones and
    gives the same record to the last bit (tests/test_loop.py). A divergence is raised with its ``period``."""
    need_qdd = controller.needs_acceleration
    for k in range(N):
        try:
            qm, qdm, qddm = plant.measure(need_qdd)
            tau = controller.torque(qm, qdm, qddm, desired.q[k], desired.qd[k], desired.qdd[k])
            rec.q[k], rec.qd[k], rec.tau_demand[k], rec.tau[k] = plant.q, plant.qd, controller.demand, tau
            rec.saturated[k] = controller.saturated
            if adaptive:
                rec.m_hat[k] = controller.phi_hat
            plant.step(tau)
        except PlantDiverged as e:
            e.period = k
            raise
        rec.tau_applied[k] = plant.applied
        if progress is not None and (k + 1) % every == 0:
            progress((k + 1) / N)


def _periods(controller: Controller, trajectory: Trajectory, plant: Plant, duration: float, loop: str):
    """(N, compiled, why not compiled) of a run, after checking that its parts fit together (joints, control
    period, a whole number of periods, the loop asked for)."""
    n = plant.n
    if controller.n != n or trajectory.dof != n:
        raise SoarobotError(
            f"controller ({controller.n}), trajectory ({trajectory.dof}) and plant ({n}) must have "
            "the same number of joints"
        )
    dt = plant.control_dt
    if abs(controller.dt - dt) > 1e-12:
        raise SoarobotError(f"controller period {controller.dt} s differs from the plant's control period {dt} s")
    sample_count(duration, dt)
    if loop not in LOOPS:
        raise SoarobotError(f"loop must be one of {list(LOOPS)}, got {loop!r}")
    why_not = loop_unavailable(controller, plant)
    if loop == "compiled" and why_not is not None:
        raise SoarobotError(f"the compiled closed loop cannot run this: {why_not}; use loop='python'")
    N = int(round(duration / dt))
    if N < 1 or abs(N * dt - duration) > 1e-9 * max(1.0, duration):
        raise SoarobotError(f"duration {duration} s must be a whole number of control periods ({dt} s)")
    return N, loop != "python" and why_not is None, why_not


def _run_periods(
    controller, plant, desired: Desired, rec: Records, adaptive: bool, N: int, compiled: bool, progress
) -> None:
    """Periods 0 … N−1 in the compiled loop or the Python one, ``progress`` called every 5 %."""
    every = max(1, N // 20)
    if not compiled:
        _python_loop(controller, plant, desired, rec, adaptive, N, every, progress)
        return
    # stretches of `every` periods, with the same progress calls as the Python loop; without progress calls as
    # few stretches as the noise draws of one stretch allow (each call has a fixed cost)
    fast = CompiledLoop(controller, plant, desired, rec, adaptive)
    stretch = every if progress is not None else min(N, MAX_STRETCH)
    for k0 in range(0, N, stretch):
        k1 = min(k0 + stretch, N)
        fast.run(k0, k1)
        if progress is not None and k1 % every == 0:
            progress(k1 / N)


def _loop_check(controller: Controller, q0, allow_unstable: bool) -> tuple[dict, list]:
    """The sampled loop's check at ``q0`` (:func:`soarobot.control.check_loop`): a clearly unstable loop refused
    unless ``allow_unstable``, any other than stable warned about; (the check, the run's notes so far)."""
    loop_check, notes = check_loop(controller, q0), []
    if loop_check["status"] != "stable":
        if loop_check["status"] == "clearly unstable" and not allow_unstable:
            raise SoarobotError(
                loop_check["message"] + "; lower the gains or the control period, or allow it "
                "(allow_unstable=True, --allow-unstable) to watch it diverge"
            )
        notes.append(loop_check["message"])
        warnings.warn(SoarobotWarning(loop_check["message"]), stacklevel=3)
    return loop_check, notes


def _empty_records(N: int, n: int, adaptive: bool) -> Records:
    """The run's records, NaN (False for the saturation flags) until a period writes them."""
    nan = lambda: np.full((N, n), np.nan)  # noqa: E731
    return Records(
        q=nan(),
        qd=nan(),
        tau_demand=nan(),
        tau=nan(),
        saturated=np.zeros((N, n), dtype=bool),
        m_hat=nan() if adaptive else np.zeros((0, n)),
        tau_applied=nan(),
    )


def _percent(f: float) -> str:
    """A share as a percentage, to 0.1, or to two digits below 0.1 % (a few periods of a long run are not "0.0")."""
    return f"{100 * f:.1f}" if 100 * f >= 0.1 else f"{100 * f:.2g}"


def _saturation_warning(sat: np.ndarray, joint_names, notes: list) -> None:
    """Warn (and add to ``notes``) when any period's torque was saturated, with each joint's share."""
    if sat.any():
        share = sat.mean(axis=0)
        joints = ", ".join(f"{name} {_percent(f)} %" for name, f in zip(joint_names, share) if f > 0)
        notes.append(
            f"torque saturated at the effort limits in {_percent(sat.any(axis=1).mean())} % of the "
            f"control periods ({joints})"
        )
        warnings.warn(SoarobotWarning(notes[-1]), stacklevel=3)


def _run_config(config, duration: float, controller: Controller, trajectory: Trajectory, plant: Plant) -> dict:
    """The run's config: ``config``'s entries, then what the run was (duration, joints, controller, trajectory,
    plant) where ``config`` does not say."""
    cfg = dict(config or {})
    cfg.setdefault("duration", float(duration))
    cfg.setdefault("joint_names", list(plant.chain.joint_names))
    cfg.setdefault("joint_types", [plant.chain.joint_type_name(k) for k in range(plant.n)])
    cfg.setdefault("controller", controller.config())
    cfg.setdefault("trajectory", trajectory.config())
    cfg.setdefault("plant", plant.config())
    return cfg


def simulate(
    controller: Controller,
    trajectory: Trajectory,
    plant: Plant,
    duration: float,
    *,
    q0=None,
    qd0=None,
    check: bool = True,
    allow_unstable: bool = False,
    progress=None,
    config: dict | None = None,
    loop: str = "auto",
) -> SimulationResult:
    """Run ``controller`` on ``plant`` tracking ``trajectory`` for ``duration`` seconds.

    The robot starts at (q0, q̇0), by default on the trajectory, (q_des(0), q̇_des(0)). The controller's period must
    equal the plant's control period. With ``check`` the trajectory is first checked against the plant robot's joint
    ranges and speeds (:func:`check_trajectory`). Before the run the sampled loop's stability is checked
    (:func:`soarobot.control.check_loop`, recorded as ``config["loop_check"]``): an unstable loop is warned about, a
    clearly unstable one refused unless ``allow_unstable``. After it, saturated torques are warned about. Warnings
    are :class:`SoarobotWarning` and are listed in ``config["warnings"]``. ``progress(fraction)`` is called about
    every 5 %. A divergence raises :class:`PlantDiverged` with the record so far as its ``result``.

    ``loop``: "compiled" runs the periods in :mod:`soarobot.simulation.loop` (built-in controllers and plants only,
    refused otherwise), "python" in the reference loop :func:`_python_loop`, which calls ``plant.measure``,
    ``controller.torque`` and ``plant.step``; both give the same record to the last bit. "auto" (default) takes the
    compiled loop when it can. ``config["loop"]`` says which ran, and why not the compiled one.
    """
    n, dt = plant.n, plant.control_dt
    N, compiled, why_not = _periods(controller, trajectory, plant, duration, loop)
    t = np.arange(N) * dt
    Q_des, QD_des, QDD_des, tip_des = _desired(plant.chain, trajectory, duration, dt, t, check)
    q0, qd0 = (Q_des[0] if q0 is None else q0), (QD_des[0] if qd0 is None else qd0)
    loop_check, notes = _loop_check(controller, q0, allow_unstable)
    need_qdd = controller.needs_acceleration
    plant.reset(q0, qd0, track_acceleration=need_qdd and plant.acceleration == "ideal")
    controller.reset(plant.q.copy(), plant.qd.copy())
    adaptive = controller.phi_hat is not None
    rec = _empty_records(N, n, adaptive)
    desired = Desired(Q_des, QD_des, QDD_des)
    diverged, done, err = None, N, None
    try:
        _run_periods(controller, plant, desired, rec, adaptive, N, compiled, progress)
    except PlantDiverged as e:
        diverged, done, err = str(e), e.period + 1, e
    sl, sat = slice(0, done), rec.saturated
    _saturation_warning(sat[sl], plant.chain.joint_names, notes)
    cfg = _run_config(config, duration, controller, trajectory, plant)
    cfg["loop_check"] = loop_check
    cfg["loop"] = "compiled" if compiled else "python" if loop == "python" else f"python ({why_not})"
    cfg["warnings"] = notes
    target = trajectory.tip_target(t[sl])
    result = SimulationResult(
        time=t[sl],
        q=rec.q[sl],
        qd=rec.qd[sl],
        q_des=Q_des[sl],
        qd_des=QD_des[sl],
        qdd_des=QDD_des[sl],
        tau_demand=rec.tau_demand[sl],
        tau=rec.tau[sl],
        tau_applied=rec.tau_applied[sl],
        saturated=sat[sl],
        phi_hat=rec.m_hat[sl] if adaptive else None,
        tip_des=target
        if target is not None
        else _tip_poses(plant.chain, Q_des[sl])
        if tip_des is None
        else tip_des[sl],
        tip=_tip_poses(plant.chain, rec.q[sl]),
        true_masses=plant.true_masses,
        initial_masses=np.array(controller.model.masses),
        config=cfg,
        diverged=diverged,
    )
    if diverged is not None:
        err.result = result
        raise err
    return result
