"""Three-way validation: SOA (the chain) against Pinocchio (from the URDF) and MuJoCo (from the MJCF we write).

At seeded random states inside the joint ranges it compares link and tip poses, the mass matrix, bias
forces, gravity torques and inverse dynamics, and, once, MuJoCo's compiled masses and inertias. Each
difference is ``max|a − b| / max(1, max|b|)`` over all samples (relative for large values, absolute
below 1). Engine conventions are matched here, not hidden: MuJoCo's ``qfrc_bias`` leaves out the
passive (damping) force that our bias forces include, and ``mj_inverse`` returns the applied force, so
passive forces are added back; Pinocchio knows no damping, so ``damping·q̇`` is added to its torques;
dry friction exists only in MuJoCo (a constraint), so MuJoCo runs with frictionloss 0 here.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field

import numpy as np

from ..model.chain import SerialChain
from .dynamics import bias_forces, gravity_torques, inverse_dynamics, mass_matrix
from ..foundation.errors import SoarobotError
from .export import mujoco_ready, write_mjcf, write_urdf
from .kinematics import forward_kinematics

TOLERANCE = 1e-8
QUANTITIES = (
    "link poses",
    "tip pose",
    "mass matrix",
    "bias forces",
    "gravity torques",
    "inverse dynamics",
    "compiled inertia",
)
ENGINES = ("pinocchio", "mujoco")


@dataclass(frozen=True)
class ValidationReport:
    """Maximum relative differences per quantity and engine (SOA is the reference), and the verdict."""

    robot: str
    samples: int
    seed: int
    tolerance: float
    urdf: str
    mjcf: str
    errors: dict = field(default_factory=dict)  # {quantity: {engine: difference}}
    # What the MJCF writer changed so that MuJoCo compiles the chain (one line per link), and the largest
    # relative difference those changes make in the mass matrix and inverse dynamics at the samples.
    adjustments: tuple = ()
    adjustment_effect: float = 0.0
    # Why Pinocchio's parser refused the URDF asked for, so that it read the chain written as URDF instead
    # (``validate(..., urdf_fallback=True)``); "" when it read the file itself.
    urdf_fallback: str = ""

    @property
    def worst(self) -> float:
        return max(e for per in self.errors.values() for e in per.values())

    @property
    def passed(self) -> bool:
        return self.worst <= self.tolerance

    def table(self) -> str:
        """The differences as a plain-text table, one row per quantity."""
        w = max(len(q) for q in self.errors)
        rows = [f"{'quantity':<{w}}  {'pinocchio':>10}  {'mujoco':>10}"]
        for q, per in self.errors.items():
            cells = [f"{per[e]:10.2e}" if e in per else f"{'-':>10}" for e in ENGINES]
            flag = "" if max(per.values()) <= self.tolerance else "  FAIL"
            rows.append(f"{q:<{w}}  {'  '.join(cells)}{flag}")
        for note in self.adjustments:
            rows.append(f"MJCF adjustment: {note}")
        if self.adjustments:
            rows.append(
                f"the MJCF adjustments change the mass matrix and inverse dynamics by {self.adjustment_effect:.2e} "
                "(model vs plant)"
            )
        verdict = "PASS" if self.passed else "FAIL"
        rows.append(
            f"{verdict}: worst {self.worst:.2e} (tolerance {self.tolerance:.0e}), {self.samples} samples, "
            f"seed {self.seed}"
        )
        return "\n".join(rows)

    def to_dict(self) -> dict:
        return {
            "robot": self.robot,
            "samples": self.samples,
            "seed": self.seed,
            "tolerance": self.tolerance,
            "urdf": self.urdf,
            "mjcf": self.mjcf,
            "errors": self.errors,
            "worst": self.worst,
            "passed": self.passed,
            "adjustments": list(self.adjustments),
            "adjustment_effect": self.adjustment_effect,
            "urdf_fallback": self.urdf_fallback,
        }


def random_states(chain: SerialChain, samples: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``samples`` seeded states (q, q̇, q̈): q uniform inside the joint ranges (±π where a side is open),
    velocities and accelerations standard normal."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(chain.lower), chain.lower, -np.pi)
    hi = np.where(np.isfinite(chain.upper), chain.upper, np.pi)
    n = chain.dof
    return rng.uniform(lo, hi, size=(samples, n)), rng.normal(size=(samples, n)), rng.normal(size=(samples, n))


def pinocchio_model(urdf_path, chain: SerialChain, model=None):
    """Pinocchio model of a URDF (``model``: the one Pinocchio already built from it) reduced to the chain's
    joints (the others locked at 0), with the chain's armature; and a function mapping our q to Pinocchio's
    configuration (continuous joints take cos, sin)."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(os.fspath(urdf_path)) if model is None else model
    missing = [j for j in chain.joint_names if not model.existJointName(j)]
    if missing:
        raise SoarobotError(f"URDF {urdf_path}: has no joints {missing} of chain {chain.name!r}")
    lock = [model.getJointId(name) for name in model.names[1:] if name not in chain.joint_names]
    if lock:
        model = pin.buildReducedModel(model, lock, pin.neutral(model))
    if list(model.names[1:]) != list(chain.joint_names):
        raise SoarobotError(
            f"URDF {urdf_path}: joint order {list(model.names[1:])} differs from the chain's {list(chain.joint_names)}"
        )
    model.armature = np.array(chain.armature)
    two = [j.nq == 2 for j in model.joints[1:]]

    def config(q):
        return np.concatenate([[np.cos(x), np.sin(x)] if c else [x] for x, c in zip(q, two)])

    return model, config


def _rel(a, b) -> float:
    a, b = np.asarray(a), np.asarray(b)
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


def validate(
    chain: SerialChain,
    *,
    urdf_path=None,
    mjcf_path=None,
    samples: int = 5,
    seed: int = 0,
    tolerance: float = TOLERANCE,
    urdf_fallback: bool = False,
) -> ValidationReport:
    """Compare SOA with Pinocchio (loading ``urdf_path``; default: the chain written as URDF) and MuJoCo
    (loading ``mjcf_path``; default: the chain written as MJCF) at ``samples`` seeded states.

    ``urdf_fallback``: when Pinocchio's parser refuses ``urdf_path`` although soarobot reads it (a root
    'world' that is not declared, revolute joints without <limit>, …), compare with the chain written as URDF
    instead and say why in ``report.urdf_fallback``. Pinocchio parses the file once either way."""
    if samples < 1:
        raise SoarobotError(f"samples must be ≥ 1, got {samples}")
    states = random_states(chain, samples, seed)
    plant, notes, effect, pin_model, why = chain, (), 0.0, None, ""
    if urdf_path is not None and urdf_fallback:
        pin_model, why = _read_with_pinocchio(urdf_path)
        urdf_path = urdf_path if pin_model is not None else None
    # Temporary files live in a private folder under fixed names: no name from the model becomes a path.
    with tempfile.TemporaryDirectory(prefix="soarobot-validate-") as tmp:
        if urdf_path is None:
            urdf_path = write_urdf(chain, os.path.join(tmp, "robot.urdf"))
        if mjcf_path is None:
            mjcf_path, _ = write_mjcf(chain, os.path.join(tmp, "robot.xml"), visuals=False)
            plant, notes = mujoco_ready(chain)
            effect = adjustment_effect(chain, plant, *states) if notes else 0.0
        errors = _compare(chain, urdf_path, mjcf_path, *states, plant=plant, pin_model=pin_model)
    return ValidationReport(
        robot=chain.name,
        samples=samples,
        seed=seed,
        tolerance=tolerance,
        urdf=os.fspath(urdf_path),
        mjcf=os.fspath(mjcf_path),
        errors=errors,
        adjustments=tuple(notes),
        adjustment_effect=effect,
        urdf_fallback=why,
    )


def _read_with_pinocchio(urdf_path):
    """(Pinocchio's model of the URDF file, "") or (None, why its parser refuses a file soarobot reads): joints
    hanging from an undeclared ``world`` link, revolute joints without <limit>, and the like."""
    import pinocchio as pin

    from ..model.chain import parse_urdf

    if parse_urdf(urdf_path).undeclared_world:
        return None, "its root 'world' is not declared"
    try:
        return pin.buildModelFromUrdf(os.fspath(urdf_path)), ""
    except (ValueError, RuntimeError) as e:
        return None, " ".join(str(e).split())[:200]


def adjustment_effect(chain: SerialChain, plant: SerialChain, Q, QD, QDD) -> float:
    """The largest relative difference the MJCF adjustments (:func:`soarobot.recursions.export.mujoco_ready`) make in the
    mass matrix and inverse dynamics at the given states: the model-vs-plant difference they cause."""
    worst = 0.0
    for q, qd, qdd in zip(Q, QD, QDD):
        worst = max(
            worst,
            _rel(mass_matrix(plant, q), mass_matrix(chain, q)),
            _rel(inverse_dynamics(plant, q, qd, qdd), inverse_dynamics(chain, q, qd, qdd)),
        )
    return worst


def _pinocchio_frames(chain, urdf_path, pin_model):
    """(model, data, configuration map, frame ids of the links and the tip) of Pinocchio's reading of the URDF."""
    pm, config = pinocchio_model(urdf_path, chain, pin_model)
    frames = []
    for name in (*chain.link_names[1:], chain.tip_name):
        if not pm.existFrame(name):
            raise SoarobotError(f"URDF {urdf_path}: has no frame {name!r}")
        frames.append(pm.getFrameId(name))
    return pm, pm.createData(), config, frames


def _mujoco_bodies(chain, mjcf_path):
    """(model without dry friction, data, body ids of the links, site id of the tip) of MuJoCo's MJCF."""
    import mujoco

    try:
        mm = mujoco.MjModel.from_xml_path(os.fspath(mjcf_path))
    except ValueError as e:
        raise SoarobotError(f"MJCF {mjcf_path} does not compile: {e}") from None
    if mm.nv != chain.dof:
        raise SoarobotError(f"MJCF {mjcf_path}: {mm.nv} degrees of freedom, the chain has {chain.dof}")
    mm.dof_frictionloss[:] = 0.0
    return mm, mujoco.MjData(mm), [mm.body(name).id for name in chain.link_names[1:]], mm.site(chain.tip_name).id


def _compare(chain, urdf_path, mjcf_path, Q, QD, QDD, plant=None, pin_model=None) -> dict:
    """The differences per quantity and engine. ``plant`` is the chain as the MJCF was written for it
    (:func:`soarobot.recursions.export.mujoco_ready`): MuJoCo's compiled inertias are checked against it, the dynamics
    against ``chain`` itself, so the adjustments show where they matter. ``pin_model``: Pinocchio's model of
    ``urdf_path`` if already built."""
    plant = chain if plant is None else plant
    import mujoco
    import pinocchio as pin

    from ..foundation.mujoco_compat import dense_mass_matrix

    pm, pd, config, frames = _pinocchio_frames(chain, urdf_path, pin_model)
    mm, md, bodies, site = _mujoco_bodies(chain, mjcf_path)

    diffs = {q: {} for q in QUANTITIES}

    def record(quantity, engine, ours, theirs):
        e = _rel(theirs, ours)
        diffs[quantity][engine] = max(diffs[quantity].get(engine, 0.0), e)

    # MuJoCo compiles inertias to principal axes: rebuild the tensor in the body frame, and compare it
    # relative to its own size (a light wrist link must not hide behind the scale of 1 kg·m²).
    for k, b in enumerate(bodies):
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, mm.body_iquat[b])
        R = R.reshape(3, 3)
        scale = max(float(np.abs(plant.inertias[k]).max()), 1e-300)
        record("compiled inertia", "mujoco", plant.masses[k], mm.body_mass[b])
        record("compiled inertia", "mujoco", plant.coms[k], mm.body_ipos[b])
        record("compiled inertia", "mujoco", plant.inertias[k] / scale, R @ np.diag(mm.body_inertia[b]) @ R.T / scale)
    damping = chain.damping
    for q, qd, qdd in zip(Q, QD, QDD):
        kin = forward_kinematics(chain, q)
        links = np.array([kin.link_transform(k) for k in range(chain.dof)] + [kin.tip])
        M, C = mass_matrix(chain, q), bias_forces(chain, q, qd)
        G, tau = gravity_torques(chain, q), inverse_dynamics(chain, q, qd, qdd)
        # Pinocchio
        x = config(q)
        pin.framesForwardKinematics(pm, pd, x)
        poses = np.array([pd.oMf[f].homogeneous for f in frames])
        record("link poses", "pinocchio", links[:-1], poses[:-1])
        record("tip pose", "pinocchio", links[-1], poses[-1])
        Mp = pin.crba(pm, pd, x)
        record("mass matrix", "pinocchio", M, np.triu(Mp) + np.triu(Mp, 1).T)
        record("bias forces", "pinocchio", C, pin.nonLinearEffects(pm, pd, x, qd) + damping * qd)
        record("gravity torques", "pinocchio", G, pin.computeGeneralizedGravity(pm, pd, x))
        record("inverse dynamics", "pinocchio", tau, pin.rnea(pm, pd, x, qd, qdd) + damping * qd)
        # MuJoCo
        md.qpos[:], md.qvel[:], md.qacc[:] = q, qd, qdd
        mujoco.mj_forward(mm, md)
        mj = np.zeros((chain.dof + 1, 4, 4))
        mj[:, 3, 3] = 1.0
        mj[:-1, :3, :3] = md.xmat[bodies].reshape(-1, 3, 3)
        mj[:-1, :3, 3] = md.xpos[bodies]
        mj[-1, :3, :3] = md.site_xmat[site].reshape(3, 3)
        mj[-1, :3, 3] = md.site_xpos[site]
        record("link poses", "mujoco", links[:-1], mj[:-1])
        record("tip pose", "mujoco", links[-1], mj[-1])
        record("mass matrix", "mujoco", M, dense_mass_matrix(mm, md))
        record("bias forces", "mujoco", C, md.qfrc_bias - md.qfrc_passive)
        md.qacc[:] = qdd
        mujoco.mj_inverse(mm, md)
        record("inverse dynamics", "mujoco", tau, md.qfrc_inverse)
        md.qvel[:] = 0.0
        mujoco.mj_forward(mm, md)
        record("gravity torques", "mujoco", G, md.qfrc_bias)
    return diffs
