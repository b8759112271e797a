"""A dual-arm scenario on a kinematic tree (issue 30, item 3): both hands trace ellipses mirrored about the robot's
sagittal plane, every other joint (a head, the grippers' fingers) held still, under a tree controller whose
model's masses are wrong, on the MuJoCo plant exported from the same URDF.

Each arm's joint path is the chain's :class:`~soarobot.control.trajectories.TipEllipse` (SOA inverse kinematics,
thesis §6.7) on a :class:`~soarobot.model.chain.SerialChain` cut from the URDF to that hand; the chains' joints
are the tree's by name (:class:`~soarobot.control.tree.BranchTrajectory`). The right hand's ellipse is the left's
reflected by S = I − 2nnᵀ (n the plane's normal, the base's y axis on Baxter): centre S c, plane S u, S v,
orientation S R S. The right arm starts at the reflection of the left's joint pose (joint j turned by ±q_j as its
axis reflects to minus or plus the right joint's), refined by inverse kinematics when the arms are not exact
mirror images; by symmetry the two inverse-kinematics paths are then mirror images too.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..control.trajectories import TipEllipse, home_pose
from ..control.tree import TREE_CONTROLLERS, BranchTrajectory
from ..foundation.errors import SoarobotError, SoarobotWarning
from ..model.chain import SerialChain
from ..model.tree import KinematicTree
from ..plant.mujoco import MujocoPlant
from ..plant.tree import TreeSoaPlant
from ..recursions.frames import frame_jacobian
from ..recursions.ik import inverse_kinematics
from ..recursions.kinematics import tip_pose
from .tree import TreeRun, simulate_tree

HANDS = ("left_gripper", "right_gripper")
# Baxter's left arm (s0, s1, e0, e1, w0, w1, w2) with the hand in front of the torso, pointing down, well inside
# every joint range and away from singularities along the default ellipse.
BAXTER_LEFT_START = (-0.45, -0.55, 0.0, 1.25, 0.0, 0.9, 0.0)
SEMI_AXES = (0.10, 0.07)  # m
PERIOD = 4.0  # s
PLANE = ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0))  # the base's y-z plane: the hands move toward and away from each other
SAGITTAL_NORMAL = (0.0, 1.0, 0.0)  # Baxter's sagittal plane is the base's x-z plane
# the planes an ellipse can be given in by name (simulate's --plane, a study's [trajectory] plane)
PLANES = {"xy": ((1, 0, 0), (0, 1, 0)), "yz": ((0, 1, 0), (0, 0, 1)), "xz": ((1, 0, 0), (0, 0, 1))}
ERD_BAXTER = "robots/baxter_description/urdf/baxter.urdf"  # where example-robot-data ships Baxter


@dataclass(frozen=True)
class DualArm:
    """The scenario's robot and motion: ``tree`` (read from ``urdf``), the two hand chains ``arms``, the whole
    tree's ``trajectory`` and the ``hands`` (frame names) it moves, for ``duration`` s."""

    urdf: str
    tree: KinematicTree
    arms: tuple
    trajectory: BranchTrajectory
    hands: tuple
    duration: float


def baxter_urdf() -> str:
    """example-robot-data's Baxter URDF (the wheel ships data only, under cmeel.prefix); refused, naming the
    package, when it is not installed."""
    from importlib import metadata

    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise SoarobotError("robot 'baxter' is read from example-robot-data, which is not installed") from None
    for f in dist.files or []:
        if str(f).endswith(ERD_BAXTER):
            return str(dist.locate_file(f))
    raise SoarobotError(f"example-robot-data is installed but has no {ERD_BAXTER.removeprefix('robots/')}")


def read_tree(urdf) -> KinematicTree:
    """The tree of ``urdf`` with every joint, mimic joints as independent ones (the controller drives each
    finger), inertia notes silenced (CAD inertias that break the triangle inequality, as on Baxter)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SoarobotWarning)
        return KinematicTree.from_urdf(urdf, mimic_independent=True)


def reflection(normal) -> np.ndarray:
    """S = I − 2nnᵀ, the reflection about the plane through the origin with normal ``normal``."""
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    return np.eye(3) - 2.0 * np.outer(n, n)


def mirrored_start(left: SerialChain, right: SerialChain, q_left, S: np.ndarray) -> np.ndarray:
    """The right arm's joint pose whose hand is the left hand's reflection: joint j at −q_j where its axis at
    q = 0 is S times the left joint's (a reflected rotation turns the other way), +q_j where it is −S times it;
    then inverse kinematics to the reflected hand pose, from there, when that is not exact already."""
    zl, zr = np.zeros(left.dof), np.zeros(right.dof)
    hl = frame_jacobian(left, zl, left.tip_name, "world")[:3]
    hr = frame_jacobian(right, zr, right.tip_name, "world")[:3]
    signs = -np.sign(np.einsum("ik,ik->k", hr, S @ hl))
    q = np.clip(signs * np.asarray(q_left, dtype=np.float64), right.lower, right.upper)
    T = tip_pose(left, q_left)
    target = np.eye(4)
    target[:3, :3], target[:3, 3] = S @ T[:3, :3] @ S, S @ T[:3, 3]
    reached = tip_pose(right, q)
    if np.abs(reached - target).max() > 1e-9:
        q = inverse_kinematics(right, target, q)
    return q


def held_pose(tree: KinematicTree) -> np.ndarray:
    """Where the joints on neither arm are held by default: q = 0 moved at least a quarter of its range inside
    it (a finger whose range ends at 0 is held a quarter open, off the stop, where MuJoCo's limit constraint would
    act and the SOA model has none)."""
    lo, hi = tree.lower, tree.upper
    span = np.where(np.isfinite(hi - lo), hi - lo, 0.0)
    return np.clip(
        np.zeros(tree.dof), np.where(np.isfinite(lo), lo + span / 4, lo), np.where(np.isfinite(hi), hi - span / 4, hi)
    )


def dual_arm_ellipses(
    urdf,
    duration: float,
    *,
    hands=HANDS,
    left_start=None,
    semi_axes=SEMI_AXES,
    period: float = PERIOD,
    plane=PLANE,
    normal=SAGITTAL_NORMAL,
    hold=None,
) -> DualArm:
    """Both hands of the tree of ``urdf`` tracing mirrored ellipses for ``duration`` s (see the module): the
    left hand's ellipse starts at its pose at ``left_start`` (default: :data:`BAXTER_LEFT_START` on Baxter, else
    the arm's home pose) with ``semi_axes`` (m) in ``plane`` (two orthogonal unit vectors, world), one turn per
    ``period`` s; the right hand's is its reflection about the plane with normal ``normal``. Every joint on
    neither arm is held at ``hold`` (the tree's order; default :func:`held_pose`)."""
    tree = read_tree(urdf)
    left, right = (SerialChain.from_urdf(urdf, tip_link=h) for h in hands)
    if left_start is None:
        baxter = left.joint_names == tuple(f"left_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"))
        left_start = BAXTER_LEFT_START if baxter else home_pose(left)
    q_left = np.asarray(left_start, dtype=np.float64)
    S = reflection(normal)
    u, v = (np.asarray(x, dtype=np.float64) for x in plane)
    q_right = mirrored_start(left, right, q_left, S)
    ellipse_left = TipEllipse(left, q_left, semi_axes, period, duration, plane=np.array([u, v]))
    R, c = ellipse_left.orientation, ellipse_left.centre
    ellipse_right = TipEllipse(
        right, q_right, semi_axes, period, duration, plane=np.array([S @ u, S @ v]), orientation=S @ R @ S, centre=S @ c
    )
    if hold is None:
        hold = held_pose(tree)
    trajectory = BranchTrajectory(
        tree, [(ellipse_left, left.joint_names), (ellipse_right, right.joint_names)], hold=hold
    )
    return DualArm(str(urdf), tree, (left, right), trajectory, tuple(hands), float(duration))


def run_dual_arm(
    scenario: DualArm,
    controller: str = "ctc",
    mass_factor=1.0,
    *,
    folder=None,
    plant: str = "mujoco",
    params: dict | None = None,
    plant_options: dict | None = None,
    allow_unstable: bool = False,
    progress=None,
) -> TreeRun:
    """Run ``controller`` (a key of :data:`~soarobot.control.tree.TREE_CONTROLLERS`: "ctc", "slotine-li", with
    ``params`` its gains) whose model is the scenario's tree with every body's mass and inertia × ``mass_factor``
    on the MuJoCo plant exported from the true tree (into ``folder``, or a temporary one), or with ``plant="soa"``
    on the true tree's SOA model (:class:`~soarobot.plant.tree.TreeSoaPlant`); ``plant_options`` as the plant
    takes them (``control_dt`` default 1 ms). The hands are posed along the run
    (:func:`~soarobot.simulation.tree.simulate_tree`)."""
    if controller not in TREE_CONTROLLERS:
        raise SoarobotError(f"unknown tree controller {controller!r}; choose one of {sorted(TREE_CONTROLLERS)}")
    tree = scenario.tree
    options = dict(plant_options or {})
    options.setdefault("control_dt", 1e-3)
    law = TREE_CONTROLLERS[controller](tree.scaled(mass_factor), dt=options["control_dt"], **(params or {}))
    if plant not in ("mujoco", "soa"):
        raise SoarobotError(f"a tree's plant is 'mujoco' or 'soa', got {plant!r}")
    true = (
        MujocoPlant.from_chain(tree, folder=folder, **options) if plant == "mujoco" else TreeSoaPlant(tree, **options)
    )
    config = {
        "scenario": {
            "kind": "dual-arm ellipses",
            "urdf": scenario.urdf,
            "hands": list(scenario.hands),
            "controller": controller,
            "mass_factor": np.asarray(mass_factor, dtype=float).tolist(),
        }
    }
    return simulate_tree(
        law,
        scenario.trajectory,
        true,
        scenario.duration,
        frames=scenario.hands,
        allow_unstable=allow_unstable,
        progress=progress,
        config=config,
    )
