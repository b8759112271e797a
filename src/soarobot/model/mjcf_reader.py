"""MJCF → SerialChain: a serial chain read from a MuJoCo model file through MuJoCo's own compiled model.

The numbers are those of ``mujoco.MjModel`` (``body_mass``, ``body_ipos``, ``body_iquat``, ``body_inertia``,
``body_pos``/``body_quat``, ``jnt_pos``/``jnt_axis``, ``dof_armature``, ``dof_damping``, ``dof_frictionloss``,
``jnt_range``, the motors' ranges), so an inertia MuJoCo infers from a body's geoms is the one read here and the
one the MuJoCo plant simulates. What the chain cannot carry is refused in one line, or warned about when the
chain's dynamics do not depend on it (docs/robot-descriptions.md, the MJCF table).

Frames: link k's frame is the MuJoCo body frame of joint k's body moved to the joint's anchor (``jnt_pos``),
axes unchanged, so that it lies on the joint axis as SOA assumes; MuJoCo moves a body by ``qpos − qpos0``,
and a chain joint must have ``ref`` 0 so that q is qpos.
"""

from __future__ import annotations

import os
import warnings

import numpy as np

from .bodies import PRISMATIC, REVOLUTE, Body, check_link_inertia
from ..foundation.checks import MAX_DESCRIPTION_BYTES
from ..foundation.errors import SoarobotError, SoarobotWarning

MAX_MJCF_BYTES = MAX_DESCRIPTION_BYTES
# The gravity SOA's recursions assume by default (dynamics.GRAVITY), which the plant must share.
_GRAVITY = np.array([0.0, 0.0, -9.81])


def mjcf_chain_arguments(path, tip_link: str | None = None, *, lenient: bool = False) -> dict:
    """Read the serial chain of the MJCF file ``path`` from the world body to ``tip_link`` (a body name; default:
    the body of the last joint, where the joints do not branch): the arguments of ``SerialChain.build``, which
    :meth:`soarobot.model.chain.SerialChain.from_mjcf` calls. ``lenient`` accepts an impossible inertia on a moving
    body with a warning (it is refused otherwise)."""
    import mujoco

    from .meshes import check_mjcf_sizes

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise SoarobotError(f"MJCF file not found: {path}")
    check_mjcf_sizes(path, MAX_MJCF_BYTES)
    try:
        m = mujoco.MjModel.from_xml_path(path)
    except ValueError as e:
        raise SoarobotError(f"MJCF {path}: MuJoCo refuses it: {' '.join(str(e).split())}") from None
    where = f"MJCF {path}"
    _check_model(m, where)
    bodies = _path_bodies(m, where, tip_link)
    _check_off_path(m, where, bodies)
    return _build(m, where, path, bodies, lenient)


def _name(m, kind, i: int) -> str:
    import mujoco

    return mujoco.mj_id2name(m, kind, i) or ""


def _body_name(m, b: int) -> str:
    import mujoco

    return _name(m, mujoco.mjtObj.mjOBJ_BODY, b) or ("world" if b == 0 else f"body{b}")


def _check_model(m, where: str) -> None:
    """What the whole model must satisfy: SOA's gravity, and no tendon or equality constraint that couples."""
    import mujoco

    if np.abs(np.asarray(m.opt.gravity) - _GRAVITY).max() > 1e-12:
        raise SoarobotError(
            f"{where}: gravity is {np.asarray(m.opt.gravity).tolist()} m/s²; soarobot's models use {_GRAVITY.tolist()}"
        )
    for t in range(m.ntendon):
        name = _name(m, mujoco.mjtObj.mjOBJ_TENDON, t) or f"#{t}"
        acts = [
            a
            for a in range(m.nu)
            if int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_TENDON) and int(m.actuator_trnid[a, 0]) == t
        ]
        if m.tendon_stiffness[t] or m.tendon_damping[t] or m.tendon_limited[t] or acts:
            raise SoarobotError(
                f"{where}: tendon {name!r} couples joints (stiffness, damping, a limit or an "
                "actuator); tendons are not modelled"
            )
        warnings.warn(
            f"{where}: tendon {name!r} is ignored: it has no stiffness, damping, limit or actuator, so "
            "the dynamics do not depend on it",
            SoarobotWarning,
            stacklevel=4,
        )
    for e in range(m.neq):
        name = _name(m, mujoco.mjtObj.mjOBJ_EQUALITY, e) or f"#{e}"
        if m.eq_active0[e]:
            raise SoarobotError(
                f"{where}: equality constraint {name!r} is active; equality constraints (closed "
                "loops, coupled joints) are not modelled"
            )
        warnings.warn(
            f"{where}: equality constraint {name!r} is inactive at start and ignored", SoarobotWarning, stacklevel=4
        )


def _joints_of(m, b: int) -> list[int]:
    return list(range(int(m.body_jntadr[b]), int(m.body_jntadr[b]) + int(m.body_jntnum[b])))


def _path_bodies(m, where: str, tip_link) -> list[int]:
    """The bodies from the world (0) to the tip body, in order."""
    import mujoco

    children: dict[int, list[int]] = {b: [] for b in range(m.nbody)}
    for b in range(1, m.nbody):
        children[int(m.body_parentid[b])].append(b)
    has_joint_below = np.zeros(m.nbody, bool)
    for b in range(m.nbody - 1, 0, -1):  # children have larger ids than their parents
        has_joint_below[b] |= m.body_jntnum[b] > 0
        has_joint_below[int(m.body_parentid[b])] |= has_joint_below[b]
    if tip_link is None:
        b = 0
        while True:
            nxt = [c for c in children[b] if has_joint_below[c]]
            if not nxt:
                break
            if len(nxt) > 1:
                leaves = [_body_name(m, c) for c in range(m.nbody) if not children[c] and _is_below(m, c, b)]
                raise SoarobotError(
                    f"{where}: the chain branches at body {_body_name(m, b)!r}; pass tip_link, one "
                    f"of {sorted(leaves)[:20]}"
                )
            b = nxt[0]
        while b != 0 and m.body_jntnum[b] == 0:
            b = int(m.body_parentid[b])
        if b == 0:
            raise SoarobotError(f"{where}: has no joint")
        tip = b
    else:
        tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, tip_link)
        if tip < 0:
            names = sorted(_body_name(m, b) for b in range(1, m.nbody))
            raise SoarobotError(f"{where}: tip_link {tip_link!r} is not a body (bodies: {names[:20]})")
    bodies = [tip]
    while bodies[-1] != 0:
        bodies.append(int(m.body_parentid[bodies[-1]]))
    bodies.reverse()
    for b in bodies:
        _check_path_body(m, where, b)
    if not any(m.body_jntnum[b] for b in bodies):
        raise SoarobotError(f"{where}: no joint between the world and {_body_name(m, tip)!r}")
    return bodies


def _is_below(m, b: int, top: int) -> bool:
    while b > top:
        b = int(m.body_parentid[b])
    return b == top


def _check_path_body(m, where: str, b: int) -> None:
    import mujoco

    joints = _joints_of(m, b)
    body = _body_name(m, b)
    if len(joints) > 1:
        raise SoarobotError(f"{where}: body {body!r} has {len(joints)} joints; a serial chain has one per body")
    for j in joints:
        jname = _name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        kind = int(m.jnt_type[j])
        if kind == int(mujoco.mjtJoint.mjJNT_FREE):
            raise SoarobotError(
                f"{where}: body {body!r} has a free joint (a floating base); soarobot models fixed-base chains"
            )
        if kind == int(mujoco.mjtJoint.mjJNT_BALL):
            raise SoarobotError(f"{where}: joint {jname or body!r} is a ball joint; hinge and slide joints only")
        if not jname:
            raise SoarobotError(
                f"{where}: the joint of body {body!r} has no name; the chain and its plant match joints by name"
            )
        if m.qpos0[m.jnt_qposadr[j]] != 0:
            raise SoarobotError(
                f"{where}: joint {jname!r} has ref {m.qpos0[m.jnt_qposadr[j]]:g}; a chain joint "
                "needs ref 0 (q is then MuJoCo's qpos)"
            )
        if m.jnt_stiffness[j]:
            raise SoarobotError(
                f"{where}: joint {jname!r} has a spring (stiffness {m.jnt_stiffness[j]:g}); "
                "joint springs are not modelled"
            )
    if m.body_gravcomp[b]:
        raise SoarobotError(
            f"{where}: body {body!r} has gravcomp {m.body_gravcomp[b]:g}; gravity compensation is not modelled"
        )


def _check_off_path(m, where: str, bodies: list[int]) -> None:
    """Joints off the path: refused on a subtree carried by a moving body (the chain's dynamics would depend on
    them), warned about where they hang from the fixed base or from a tree of their own (they do not)."""
    import mujoco

    on_path = set(bodies)
    first_moving = next(i for i, b in enumerate(bodies) if m.body_jntnum[b])
    moving = set(bodies[first_moving:])
    ignored = []
    for b in range(1, m.nbody):
        if b in on_path or not m.body_jntnum[b]:
            continue
        carrier = b
        while carrier not in on_path:
            carrier = int(m.body_parentid[carrier])
        names = [_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"of body {_body_name(m, b)!r}" for j in _joints_of(m, b)]
        if carrier in moving:
            raise SoarobotError(
                f"{where}: joint {names[0]!r} is off the chain to {_body_name(m, bodies[-1])!r} but "
                f"moves with body {_body_name(m, carrier)!r}; the chain's dynamics would depend on it "
                "(choose another tip_link, or remove it)"
            )
        ignored.extend(names)
    if ignored:
        warnings.warn(
            f"{where}: {len(ignored)} joint(s) off the chain, on bodies fixed to the world, are not part of "
            f"it and do not change its dynamics: {', '.join(ignored[:8])}" + (" …" if len(ignored) > 8 else ""),
            SoarobotWarning,
            stacklevel=4,
        )


def _pose(pos, quat) -> np.ndarray:
    import mujoco

    T = np.eye(4)
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat, dtype=np.float64))
    T[:3, :3] = R.reshape(3, 3)
    T[:3, 3] = pos
    return T


def _shift(v) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = v
    return T


def _add_body(m, acc: Body, b: int, T: np.ndarray) -> None:
    """Merge MuJoCo body ``b``, whose frame is ``T`` in the accumulating body's frame."""
    Ti = T @ _pose(m.body_ipos[b], m.body_iquat[b])
    R = Ti[:3, :3]
    acc.add(float(m.body_mass[b]), Ti[:3, 3], R @ np.diag(m.body_inertia[b]) @ R.T)


def _build(m, where: str, path: str, bodies: list[int], lenient: bool) -> dict:
    import mujoco

    on_path = set(bodies)
    children: dict[int, list[int]] = {b: [] for b in range(m.nbody)}
    for b in range(1, m.nbody):
        children[int(m.body_parentid[b])].append(b)
    # owner[b] = (chain body index, pose of MuJoCo body b in that chain body's link frame)
    owner, k, anchor, T = {0: (0, np.eye(4))}, 0, np.zeros(3), np.eye(4)
    placements, joints = [], []
    for b in bodies[1:]:
        T = T @ _pose(m.body_pos[b], m.body_quat[b])
        if m.body_jntnum[b]:
            j = int(m.body_jntadr[b])
            joints.append(j)
            placements.append(_shift(-anchor) @ T @ _shift(m.jnt_pos[j]) if k else T @ _shift(m.jnt_pos[j]))
            k, anchor, T = k + 1, np.array(m.jnt_pos[j]), np.eye(4)
        owner[b] = (k, _shift(-anchor) @ T if k else T)
    tip = owner[bodies[-1]][1]
    n = k
    acc = [Body() for _ in range(n + 1)]
    merged: list[list[str]] = [[] for _ in range(n + 1)]
    stack = [(b, *owner[b]) for b in reversed(bodies)]
    while stack:
        b, c, Tb = stack.pop()
        if b:
            _add_body(m, acc[c], b, Tb)
            merged[c].append(_body_name(m, b))
        for ch in children[b]:
            if ch not in on_path and not m.body_jntnum[ch] and not _has_joint_below(m, ch, children):
                stack.append((ch, c, Tb @ _pose(m.body_pos[ch], m.body_quat[ch])))
    names = [_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints]
    link_names = [_body_name(m, bodies[0])] + [_body_name(m, int(m.jnt_bodyid[j])) for j in joints]
    # the base's name: the last body on the path before the first joint
    first = next(i for i, b in enumerate(bodies) if m.body_jntnum[b])
    link_names[0] = _body_name(m, bodies[first - 1])
    for c in range(1, n + 1):
        label = link_names[c] if len(merged[c]) == 1 else f"{link_names[c]} (merged with {', '.join(merged[c][1:])})"
        try:
            msg = check_link_inertia(label, acc[c].mass, acc[c].inertia)
        except SoarobotError as e:
            if not lenient:
                raise SoarobotError(f"{where}: {e} (accepted with --lenient)") from None
            msg = f"{e}; accepted (--lenient)"
        if msg is not None:
            warnings.warn(f"{where}: {msg}", SoarobotWarning, stacklevel=4)
    dofs = [int(m.jnt_dofadr[j]) for j in joints]
    limited = [bool(m.jnt_limited[j]) for j in joints]
    return dict(
        name=bytes(m.names[: bytes(m.names).index(b"\0")]).decode() or os.path.splitext(os.path.basename(path))[0],
        joint_names=names,
        link_names=link_names,
        joint_types=[PRISMATIC if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_SLIDE) else REVOLUTE for j in joints],
        axes=[m.jnt_axis[j] / np.linalg.norm(m.jnt_axis[j]) for j in joints],
        placements=placements,
        masses=[a.mass for a in acc[1:]],
        coms=[a.com for a in acc[1:]],
        inertias=[a.inertia for a in acc[1:]],
        lower=[m.jnt_range[j, 0] if lim else -np.inf for j, lim in zip(joints, limited)],
        upper=[m.jnt_range[j, 1] if lim else np.inf for j, lim in zip(joints, limited)],
        effort_limits=[_effort_limit(m, where, j) for j in joints],
        armature=m.dof_armature[dofs],
        damping=m.dof_damping[dofs],
        friction=m.dof_frictionloss[dofs],
        tip=tip,
        tip_name=_body_name(m, bodies[-1]),
        source=os.path.abspath(path),
        merged=merged,
    )


def _has_joint_below(m, b: int, children) -> bool:
    stack = [b]
    while stack:
        x = stack.pop()
        if m.body_jntnum[x]:
            return True
        stack.extend(children[x])
    return False


def _effort_limit(m, where: str, j: int) -> float:
    """The joint's torque limit: the smallest of its force range and its motors' control or force range times the
    gear; inf when none is stated. An actuator that is not a motor is warned about: the plant drives motors."""
    import mujoco

    limits = []
    if m.jnt_actfrclimited[j]:
        limits.append(min(abs(m.jnt_actfrcrange[j, 0]), abs(m.jnt_actfrcrange[j, 1])))
    for a in range(m.nu):
        if int(m.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT) or int(m.actuator_trnid[a, 0]) != j:
            continue
        motor = (
            int(m.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
            and int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE)
            and m.actuator_gainprm[a, 0] == 1
        )
        name = _name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"#{a}"
        if not motor:
            warnings.warn(
                f"{where}: actuator {name!r} on joint {_name(m, mujoco.mjtObj.mjOBJ_JOINT, j)!r} is not a "
                "torque motor; soarobot's MuJoCo plant applies torques through motors",
                SoarobotWarning,
                stacklevel=5,
            )
            continue
        gear = abs(m.actuator_gear[a, 0])
        if m.actuator_ctrllimited[a]:
            limits.append(min(abs(m.actuator_ctrlrange[a, 0]), abs(m.actuator_ctrlrange[a, 1])) * gear)
        if m.actuator_forcelimited[a]:
            limits.append(min(abs(m.actuator_forcerange[a, 0]), abs(m.actuator_forcerange[a, 1])))
    return float(min(limits)) if limits else np.inf
