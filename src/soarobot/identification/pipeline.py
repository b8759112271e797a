"""The identification pipeline: excite, record, find the base parameters, estimate (OLS, WLS, a
physically consistent fit), validate on another trajectory; and payload identification with the arm known.

Recording on the plant: the excitation runs under computed torque on the nominal model (gains RECORD_GAINS) on the MuJoCo plant of
the true robot, for whole periods after one settling period that is dropped; q is the plant's position plus
seeded Gaussian noise of the plant's σ_q (its ``noise`` option), τ the torque the plant applied plus
``torque_noise`` (N·m, per joint, Gaussian). Torques and positions are taken at the control instants; the
torque is held over each period (zero-order hold), so the torque that matches the motion at t_k is the mean of
the torques held before and after it, (τ_{k−1} + τ_k)/2, which is what the record gives.
"""

from __future__ import annotations

import os
import tempfile
import time as _time
from dataclasses import dataclass, field

import numpy as np

from ..model.chain import SerialChain
from ..foundation.errors import SoarobotError
from ..recursions.regressors import body_from_parameters, parameter_layout, parameter_vector, regressor_batch
from .base import BaseMap
from .data import Record
from .estimate import Fit, consistent, ols, stack, wls
from .excitation import FourierExcitation, condition_number, optimise_excitation
from .threads import serial_kernels

# Computed-torque gains while recording (ω_n = 50 rad/s, critically damped): stiff enough that the wrist joints,
# whose links weigh a few kilograms, overcome their unmodelled Coulomb friction instead of sticking (at the
# simulate default K_p = 100, K_v = 20, joint 6 of the IRB 6620 moved at 0.08 of its planned 1.55 rad/s).
RECORD_GAINS = (2500.0, 100.0)
LIMIT_CLEARANCE = 0.01  # rad (or m): closer than this to a range limit, a run is refused
MAX_CONDITION = 1e3  # a run whose normalised base regressor is worse conditioned than this is refused
# Rows of a joint moving slower than this are left out of the fits with friction (ours, issue 29 item 3): the
# MuJoCo plant's friction loss is a soft constraint, reaching its Coulomb level F_c only above a speed that grows
# as the joint's inertia falls (measured on the IRB 6620's measured robot: 100 % of F_c above 0.03 rad/s on
# joints 1-5; on joint 6, 28 % at 0.03-0.05, 54 % at 0.05-0.1, 87 % at 0.1-0.15, 99.5 % at 0.15-0.2 rad/s), so
# F_c sign(q̇) is wrong below it, and a fit over all rows made F_v up to 80 % too large and F_c 30 % too small
FRICTION_MIN_SPEED = 0.2  # rad/s


# The load data the recording controller is given in payload identification (ours): the rated mass at the
# flange, its centre of mass and inertia unknown (what the identification finds). Without it computed torque on
# the arm alone lacks the payload's 2270 N·m of gravity at joint 3 of the IRB 6620, the arm sags up to 0.7 rad
# and the torque was clipped in 55 % of the periods (joint 3 in 52 %); smaller excitations did not help (0.3 of
# the amplitude: 83 %), since the missing gravity, not the motion, asks for the torque.
def declared_load(payload) -> tuple:
    """(mass, centre of mass, inertia about it) of the load data for ``payload``: its mass at the flange."""
    return (float(payload[0]), np.zeros(3), np.zeros((3, 3)))


RATED_PAYLOAD = (150.0, np.array([0.0, 0.0, 0.2]), np.diag([1.5, 1.5, 1.0]))  # IRB 6620 preset (see README)


def _check_clear_of_limits(truth: SerialChain, res) -> None:
    """Refuse a run in which a joint came within LIMIT_CLEARANCE of its range limit: there it feels the limit's
    constraint force, which no torque sensor records."""
    near = (res.q < truth.lower + LIMIT_CLEARANCE) | (res.q > truth.upper - LIMIT_CLEARANCE)
    if near.any():
        k = int(np.flatnonzero(near.any(axis=0))[0])
        i = int(np.flatnonzero(near[:, k])[0])
        raise SoarobotError(
            f"joint {truth.joint_names[k]!r} reached its range limit at t = {res.time[i]:.3f} s "
            f"(q = {res.q[i, k]:.4f} rad): the limit's force is not in the torques; the tracking "
            "error is too large for this excitation (a payload the controller does not know?)"
        )


def record_on_plant(
    truth: SerialChain,
    model: SerialChain,
    traj,
    periods: int,
    *,
    mjcf=None,
    noise=(0.0, 0.0, 0.0),
    torque_noise=0.0,
    seed: int = 0,
    dt: float = 1e-3,
    progress=None,
    preset=None,
    plant_set=None,
    torque_constant_error: float = 0.0,
) -> Record:
    """Run ``traj`` for one settling period plus ``periods`` periods (module docstring) and return the record of the
    last ``periods``.

    With a realistic ``preset`` (soarobot.plant.realistic, ``plant_set`` its overrides) the record is what a robot's
    controller logs instead (ours, issue 29 item 3): q as its sensing chain measures it (the encoder, on the rotor
    where the joints are elastic), and the torque from the motor currents: the output of the drives' current loop at
    each sample instant (the delayed command through the torque lag; the ripple and the torque noise the motors
    exert are in no current), clipped at the effort limits and scaled by a torque constant off by a seeded factor 1
    + ε_j, ε_j uniform in ±``torque_constant_error``, plus ``torque_noise``.
    """
    from ..control import ComputedTorque
    from ..recursions.export import mjcf_for_chain
    from ..foundation.jointcsv import torque_at_samples
    from ..plant.mujoco import MujocoPlant
    from ..simulation.simulator import simulate

    def build(path):
        if preset is None:
            return MujocoPlant(truth, path, control_dt=dt, noise=noise, seed=seed)
        from ..simulation.scenario import plant_from_preset

        return plant_from_preset(
            preset, truth, plant_set, mjcf=path, robot=truth.name, control_dt=dt, noise=noise, seed=seed
        )

    if mjcf is None:  # the plant's model in a temporary folder, removed once the plant has read it
        with tempfile.TemporaryDirectory(prefix="soarobot-ident-") as folder:
            plant = build(mjcf_for_chain(truth, folder, visuals=False))
    else:
        plant = build(mjcf)
    period = traj.period
    duration = round((periods + 1) * period / dt) * dt

    def every_quarter(f):
        if progress is not None and round(20 * f) % 5 == 0:
            progress(f"plant run {100 * f:.0f} %")

    law = ComputedTorque(model, Kp=RECORD_GAINS[0], Kv=RECORD_GAINS[1], dt=dt)
    realism = getattr(plant, "realism", None)
    controller = law if realism is None else _DriveLog(law, realism)
    res = simulate(controller, traj, plant, duration, check=False, progress=every_quarter)
    if res.diverged:
        raise SoarobotError(f"the excitation run diverged: {res.diverged}")
    _check_clear_of_limits(truth, res)
    keep = res.time >= period - 1e-12
    rng = np.random.default_rng(seed + 1)
    if realism is None:
        held = torque_at_samples(res.tau_applied)
        q = res.q[keep] + rng.normal(scale=float(noise[0]), size=res.q[keep].shape)
        tau = held[keep]
    else:  # the sensing chain's q (its noise included) and the drives' currents
        limits = np.asarray(plant.limits, dtype=np.float64)
        q = np.array(controller.q_log)[keep]
        gain = 1.0 + np.random.default_rng([seed, 29]).uniform(-torque_constant_error, torque_constant_error, truth.dof)
        tau = np.clip(np.array(controller.current_log), -limits, limits)[keep] * gain
    tau = tau + rng.normal(scale=1.0, size=tau.shape) * np.asarray(torque_noise)
    return Record(res.time[keep] - res.time[keep][0], q, tau, saturated=np.array(res.saturated[keep]))


class _DriveLog:
    """A controller that passes ``law``'s torque through and logs, each control period, the measured q it was
    given and the drives' current-loop output (the torque the currents say) at that instant."""

    def __init__(self, law, realism):
        self._law, self._realism = law, realism
        self.q_log, self.current_log = [], []

    def __getattr__(self, name):  # everything else is the law's
        return getattr(self._law, name)

    def reset(self, q0, qd0) -> None:
        self._law.reset(q0, qd0)
        self.q_log.clear()
        self.current_log.clear()

    def torque(self, q, qd, qdd, q_des, qd_des, qdd_des):
        self.q_log.append(np.array(q, dtype=np.float64))
        self.current_log.append(self._realism.actuation.lag.copy())
        return self._law.torque(q, qd, qdd, q_des, qd_des, qdd_des)


def _groups(friction: bool, armature: bool) -> dict:
    return {"friction": friction, "armature": armature}


@dataclass
class Identification:
    """Everything one identification produced."""

    base: BaseMap
    condition: float
    ols: Fit
    wls: Fit
    consistent: Fit | None
    timings: dict = field(default_factory=dict)
    min_speed: float | list = 0.0  # rad/s: each joint's rows slower than this were left out of the fits
    rows_kept: float = 1.0  # the share of the stacked rows the fits used


def check_excitation(Wb: np.ndarray, max_condition: float = MAX_CONDITION) -> float:
    """The condition number of the stacked base regressor ``Wb``; a run above ``max_condition`` is refused as too
    little excited."""
    c = condition_number(Wb)
    if not c <= max_condition:
        raise SoarobotError(
            f"the run is too little excited: the base regressor's condition number is {c:.3g} "
            f"(at most {max_condition:g}); run a longer or richer excitation"
        )
    return c


@serial_kernels()
def slow_rows(qd: np.ndarray, min_speed) -> np.ndarray | None:
    """The (sample, joint) rows to keep, sample-major: |q̇_j| ≥ ``min_speed`` (a number, or one per joint, rad/s or
    m/s); None when nothing is left out (``min_speed`` 0)."""
    v = np.broadcast_to(np.asarray(min_speed, dtype=np.float64), (qd.shape[1],))
    if not (np.isfinite(v).all() and (v >= 0).all()):
        raise SoarobotError(f"min_speed must be finite and ≥ 0 for every joint, got {min_speed!r}")
    if not v.any():
        return None
    return (np.abs(qd) >= v).reshape(-1)


def identify(
    nominal: SerialChain,
    rec: Record,
    base: BaseMap,
    *,
    friction=True,
    armature=False,
    consistent_fit=True,
    prior_weight=1e-3,
    max_condition=MAX_CONDITION,
    min_speed=None,
    progress=None,
) -> Identification:
    """OLS, WLS and the consistent fit from a prepared record (q̇, q̈ set).

    ``min_speed`` (rad/s, default FRICTION_MIN_SPEED with ``friction``, else 0): a joint's rows at samples where
    that joint moves slower are left out of every fit (ours, issue 29 item 3): there the plant's friction is not
    the model's F_c sign(q̇) (FRICTION_MIN_SPEED); the other joints' rows of the sample stay."""
    say = progress or (lambda msg: None)
    n = nominal.dof
    groups = _groups(friction, armature)
    t0 = _time.perf_counter()
    Y = regressor_batch(nominal, rec.q, rec.qd, rec.qdd, **groups)
    W, tau = stack(Y, rec.tau)
    speed = (FRICTION_MIN_SPEED if friction else 0.0) if min_speed is None else min_speed
    keep = slow_rows(rec.qd, speed)
    joint = None
    if keep is not None:
        joint = np.tile(np.arange(n), len(rec.time))[keep]
        W, tau = W[keep], tau[keep]
        count = np.bincount(joint, minlength=n)
        if count.min() < W.shape[1]:
            k = int(np.argmin(count))
            raise SoarobotError(
                f"the run is too little excited: joint {nominal.joint_names[k]!r} moves at "
                f"{np.broadcast_to(speed, (n,))[k]:g} rad/s or faster (min_speed, --min-speed) in "
                f"only {count[k]} of {len(rec.time)} samples, fewer than the {W.shape[1]} "
                "parameters"
            )
    Wb = base.columns(W)
    t1 = _time.perf_counter()
    try:
        cond = check_excitation(Wb, max_condition)
    except SoarobotError as e:
        if keep is None:
            raise
        raise SoarobotError(
            f"{e} (each joint's rows slower than {speed} rad/s left out: min_speed, --min-speed; 0 keeps them)"
        ) from None
    f_ols = ols(Wb, tau, n, joint)
    f_wls = wls(Wb, tau, n, f_ols.sigma, joint)
    t2 = _time.perf_counter()
    left = "" if keep is None else f" ({100 * (1 - keep.mean()):.1f} % of the rows, the slow ones, left out)"
    say(
        f"least squares on {len(rec.time)} samples{left}: condition number {cond:.1f}, residual σ per joint "
        f"{np.array2string(f_wls.sigma, precision=3)} N·m ({t2 - t0:.2f} s)"
    )
    f_con = None
    if consistent_fit:
        prior = parameter_vector(nominal, **groups)
        f_con = consistent(W, tau, n, base.layout, prior, sigma=f_ols.sigma, prior_weight=prior_weight, joint=joint)
        f_con.beta = base.base(f_con.full)
        say(
            f"consistent fit ({f_con.notes['solver']}): smallest pseudo-inertia eigenvalue "
            f"{f_con.notes['min_pseudo_inertia_eigenvalue']:.3g} ({_time.perf_counter() - t2:.2f} s)"
        )
    return Identification(
        base,
        cond,
        f_ols,
        f_wls,
        f_con,
        {
            "regressor_s": t1 - t0,
            "least_squares_s": t2 - t0,
            "consistent_s": _time.perf_counter() - t2 if consistent_fit else None,
        },
        np.asarray(speed, dtype=np.float64).tolist(),
        1.0 if keep is None else float(keep.mean()),
    )


def chain_from_full(nominal: SerialChain, full: np.ndarray, friction=True, armature=False) -> SerialChain:
    """The nominal chain with the links' inertial parameters (and friction, armature) replaced by ``full``."""
    layout = parameter_layout(nominal.dof, **_groups(friction, armature))
    masses, coms, inertias = [], [], []
    for k in range(nominal.dof):
        m, c, I = body_from_parameters(full[layout.body_slice(k)])
        masses.append(max(m, 0.0))
        coms.append(c)
        inertias.append((I + I.T) / 2)
    changes = {"masses": masses, "coms": coms, "inertias": inertias}
    if friction:
        f = np.clip(full[layout.friction_slice].reshape(-1, 2), 0, None)
        changes.update(damping=f[:, 0], friction=f[:, 1])
    if armature:
        changes["armature"] = np.clip(full[layout.armature_slice], 0, None)
    return nominal.replace(**changes)


@serial_kernels()
def validation(nominal: SerialChain, rec: Record, base: BaseMap, fits: dict, friction=True, armature=False) -> dict:
    """Torque prediction of each fit on a prepared record: RMS error per joint, and as a fraction of the RMS
    torque; and the predictions for the figure."""
    Y = regressor_batch(nominal, rec.q, rec.qd, rec.qdd, **_groups(friction, armature))
    Yb = base.columns(Y)
    rms_tau = np.sqrt((rec.tau**2).mean(axis=0))
    out = {"rms_torque": rms_tau.tolist(), "fits": {}, "predicted": {}}
    for name, beta in fits.items():
        pred = Yb @ beta
        err = np.sqrt(((pred - rec.tau) ** 2).mean(axis=0))
        out["fits"][name] = {"rms_error": err.tolist(), "relative": (err / np.maximum(rms_tau, 1e-12)).tolist()}
        out["predicted"][name] = pred
    return out


def plot_validation(rec: Record, val: dict, path, joint_names) -> str:
    """validation.png at ``path``: each joint's measured torque on the held-out run against every fit's prediction,
    with its relative RMS error; returns the path."""
    from ..foundation.plots import pyplot

    plt = pyplot()

    n = rec.tau.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(9, 1.8 * n), sharex=True)
    for j, ax in enumerate(np.atleast_1d(axes)):
        ax.plot(rec.time, rec.tau[:, j], "k", lw=1.2, label="measured")
        for name, pred in val["predicted"].items():
            rel = val["fits"][name]["relative"][j]
            ax.plot(rec.time, pred[:, j], lw=0.9, ls="--", label=f"{name} ({100 * rel:.1f} % RMS)")
        ax.set_ylabel(f"{joint_names[j]}\nN·m", fontsize=8)
        ax.legend(fontsize=6, loc="upper right", ncol=4)
    np.atleast_1d(axes)[-1].set_xlabel("time (s)")
    fig.suptitle("validation trajectory: measured against predicted joint torque", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return os.fspath(path)


# ---------------------------------------------------------------------------------------------------------
# payload identification
# ---------------------------------------------------------------------------------------------------------
@dataclass
class PayloadEstimate:
    """The payload's 10 parameters about the tip frame with their covariance, and mass, centre of mass and
    inertia about the centre of mass with standard deviations (first-order propagation)."""

    pi: np.ndarray
    cov: np.ndarray
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    mass_std: float
    com_std: np.ndarray
    condition: float

    def to_dict(self) -> dict:
        return {
            "parameters": self.pi.tolist(),
            "covariance": self.cov.tolist(),
            "mass": self.mass,
            "mass_std": self.mass_std,
            "com": self.com.tolist(),
            "com_std": self.com_std.tolist(),
            "inertia_about_com": self.inertia.tolist(),
            "condition_number": self.condition,
        }


@serial_kernels()
def identify_payload(arm: SerialChain, rec: Record, *, friction=False, max_condition=MAX_CONDITION) -> PayloadEstimate:
    """Least squares for the payload's 10 parameters with the arm's model known: τ − τ_arm(q, q̇, q̈) = Y_p π_p,
    the arm's torque from its own parameters (and friction if ``friction``). Covariance σ̂²(Y_pᵀY_p)⁻¹ from the
    residuals (σ̂ per joint, rows weighted by 1/σ̂_j)."""
    n = arm.dof
    Y = regressor_batch(arm, rec.q, rec.qd, rec.qdd, payload=True, friction=friction)
    layout = parameter_layout(n, payload=True, friction=friction)
    known = parameter_vector(arm, payload=np.zeros(10), friction=friction)
    W, tau = stack(Y, rec.tau)
    Wp = W[:, layout.payload_slice]
    y = tau - W @ known
    cond = check_excitation(Wp, max_condition)
    first = ols(Wp, y, n)
    f = wls(Wp, y, n, first.sigma)
    pi, cov = f.beta, f.cov
    m = float(pi[0])
    c = pi[1:4] / m
    # c = h/m: ∂c/∂m = −h/m², ∂c/∂h = I/m
    J = np.zeros((3, 10))
    J[:, 0] = -pi[1:4] / m**2
    J[:, 1:4] = np.eye(3) / m
    com_cov = J @ cov @ J.T
    _, _, I = body_from_parameters(pi)
    return PayloadEstimate(pi, cov, m, c, I, float(np.sqrt(cov[0, 0])), np.sqrt(np.diag(com_cov)), cond)


def wrist_excitation(
    arm: SerialChain, *, seed=0, frequency=0.2, payload=None, progress=None
) -> tuple[FourierExcitation, float]:
    """A short excitation of the wrist axes (the last three joints; the others hold the home pose) optimised for
    the payload columns' condition number with the arm known; its torques kept within the effort limits with
    ``payload`` (mass, centre of mass, inertia: the load the controller is told of) at the tip."""
    if payload is not None:
        from ..recursions.regressors import with_payload

        arm = with_payload(arm, payload)
    n = arm.dof
    layout = parameter_layout(n, payload=True)
    # the payload columns form the "base" here: all 10 are identifiable from a moving wrist under gravity
    pay = BaseMap(
        layout,
        np.arange(layout.payload_slice.start, layout.payload_slice.stop),
        np.arange(0, layout.payload_slice.start),
        np.zeros((10, layout.payload_slice.start)),
        tuple(layout.names),
        np.ones(10),
    )
    return optimise_excitation(
        arm,
        pay,
        joints=range(max(0, n - 3), n),
        frequency=frequency,
        seed=seed,
        groups={"payload": True},
        progress=progress,
    )
