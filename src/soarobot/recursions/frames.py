"""The pose and the Jacobian of any frame of a robot: every URDF link, whether it moves with a joint of its own
or is merged into a body by a fixed joint, on a serial chain or on a kinematic tree (thesis §3.2, eq. 3.22
for a point other than the tip).

A frame is named by its URDF link name. A :class:`~soarobot.model.chain.SerialChain` read from a URDF knows
every link it carries (``chain.frames``: the links of its path, those merged into its bodies by fixed joints,
and the links below welded joints); a chain from a parameter file or an MJCF knows its body frames
(``chain.link_names``) and its tip (``chain.tip_name``). A :class:`~soarobot.model.tree.KinematicTree` knows
every link of its URDF.

The Jacobian's rows are **angular first, ``[ω; v]``**, as everywhere in soarobot. Pinocchio's are linear
first, ``[v; ω]``: ``soarobot.model.spatial.to_pinocchio_order(J)`` is Pinocchio's matrix (the two halves
swapped), for each of the three references, which mean what Pinocchio's ``ReferenceFrame`` values mean:

* ``"world"`` (Pinocchio's ``WORLD``): the frame's spatial velocity in world axes, its linear part the
  velocity of the body point at the world origin. Column k: ``[h_k; O_k × h_k]`` (revolute) or ``[0; h_k]``
  (prismatic). It does not depend on where the frame sits on its body.
* ``"local_world_aligned"`` (``LOCAL_WORLD_ALIGNED``): world axes, linear part the velocity of the frame's
  origin p_f: ``[h_k; h_k × (p_f − O_k)]`` or ``[0; h_k]``, i.e. φ_{f,k} H_k (eqs. 3.6, 3.22).
* ``"local"`` (``LOCAL``): the same velocity in the frame's own axes, ``diag(R_fᵀ, R_fᵀ)`` times the above.

Columns of joints that do not support the frame's body (on another branch, or beyond it) are zero.
"""

from __future__ import annotations

import numpy as np

from ..foundation.checks import as_vector
from ..foundation.errors import SoarobotError
from ..model.chain import SerialChain
from ..model.tree import KinematicTree

REFERENCES = ("world", "local", "local_world_aligned")


def frame_names(robot) -> tuple[str, ...]:
    """The names :func:`frame_pose` and :func:`frame_jacobian` accept for ``robot``."""
    return tuple(_frames(robot))


def _frames(robot) -> dict:
    """name -> (body, 4×4 pose in the body frame): body 0 is the base, body k the child of joint k − 1 (joints
    counted from 0), so that body k's pose is the poses' entry k − 1."""
    key = "frames"
    cache = robot._cache
    if key not in cache:
        if isinstance(robot, KinematicTree) or robot.frames:
            out = {f: (b, T) for f, b, T in robot.frames}
        else:
            out = {name: (b, np.eye(4)) for b, name in enumerate(robot.link_names)}
        if isinstance(robot, SerialChain):  # the tip as the chain holds it (a chain.replace(tip=…) included)
            out[robot.tip_name] = (robot.dof, np.array(robot.tip))
        cache[key] = out
    return cache[key]


def _frame(robot, frame: str):
    if not isinstance(robot, (SerialChain, KinematicTree)):
        raise SoarobotError(f"need a SerialChain or a KinematicTree, got {type(robot).__name__}")
    frames = _frames(robot)
    if frame not in frames:
        names = sorted(frames)
        raise SoarobotError(
            f"{type(robot).__name__} {robot.name!r} has no frame {frame!r} (frames: "
            f"{names[:30]}{' …' if len(names) > 30 else ''})"
        )
    return frames[frame]


def _poses(robot, q):
    """(R, p, h, parent) of the moving bodies at q."""
    q = as_vector(q, robot.dof, "q")
    if isinstance(robot, SerialChain):
        from .kinematics import pose_arrays

        R, p, h = pose_arrays(robot, np.ascontiguousarray(q, dtype=np.float64))
        return R, p, h, np.arange(-1, robot.dof - 1)
    from .tree_dynamics import link_poses

    R, p, h = link_poses(robot, q)
    return R, p, h, robot.parent


def _pose(R, p, body, T):
    if body == 0:
        return np.array(T, dtype=np.float64)
    Tb = np.eye(4)
    Tb[:3, :3], Tb[:3, 3] = R[body - 1], p[body - 1]
    return Tb @ T


def frame_pose(robot, q, frame: str) -> np.ndarray:
    """The 4×4 world pose of ``frame`` (a URDF link name) at configuration ``q``: its body's pose T_k (the
    product of eq. 2.19's transforms from the base) times the frame's fixed pose in that body; Pinocchio's
    ``data.oMf[frame]`` after ``updateFramePlacements``."""
    body, T = _frame(robot, frame)
    R, p, _, _ = _poses(robot, q)
    return _pose(R, p, body, T)


def frame_jacobian(robot, q, frame: str, reference: str = "local_world_aligned") -> np.ndarray:
    """The 6×n Jacobian of ``frame`` (a URDF link name) at ``q``, rows ``[ω; v]``, in ``reference`` axes:
    "world", "local" or "local_world_aligned", as Pinocchio's ``getFrameJacobian`` with ``WORLD``, ``LOCAL``,
    ``LOCAL_WORLD_ALIGNED`` (the module's docstring gives each column; Pinocchio's rows are ``[v; ω]``). For the
    chain's tip frame, "local_world_aligned" is :func:`soarobot.jacobian` (eq. 3.22)."""
    if reference not in REFERENCES:
        raise SoarobotError(f"reference must be one of {list(REFERENCES)}, got {reference!r}")
    body, T = _frame(robot, frame)
    R, p, h, parent = _poses(robot, q)
    Tf = _pose(R, p, body, T)
    pf = Tf[:3, 3]
    J = np.zeros((6, robot.dof))
    k = body - 1
    types = robot.joint_types
    while k >= 0:
        if types[k] == 0:
            J[:3, k] = h[k]
            J[3:, k] = np.cross(p[k], h[k]) if reference == "world" else np.cross(h[k], pf - p[k])
        else:
            J[3:, k] = h[k]
        k = int(parent[k])
    if reference == "local":
        Rt = Tf[:3, :3].T
        J[:3], J[3:] = Rt @ J[:3], Rt @ J[3:]
    return J
