"""Writers of a SerialChain as URDF (for Pinocchio, ROS) and MJCF (for MuJoCo), from the one source, and of a
KinematicTree as MJCF (:func:`tree_mjcf_string`: the same bodies, joints, inertials and motors, nested over the
parent array).

The MJCF carries the meshes of the URDF the chain was read from, and the changes MuJoCo needs to compile a
chain (:func:`mujoco_ready`), each recorded as a comment. :func:`mjcf_for_chain` makes a MuJoCo plant's
files in a folder (fixed names, or the robot file named after the chain for a run's model folder); :func:`write_files` writes a set of files all or nothing.

Numbers are written with ``repr`` (17 significant digits), so a file read back gives the same floats.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import os
import tempfile
import warnings
from xml.sax.saxutils import quoteattr

import numpy as np

from ..model.chain import SerialChain
from ..model.tree import KinematicTree
from .dynamics import GRAVITY
from ..foundation.errors import SoarobotError, SoarobotWarning
from ..model.spatial import matrix_to_rpy


def fmt(x) -> str:
    """Floats at full precision, space-separated (−0.0 written as 0.0)."""
    return " ".join(repr(float(v) + 0.0) for v in np.atleast_1d(x))


def _limit_attrs(chain: SerialChain, k: int) -> str:
    # URDF has no one-sided range, and its effort or velocity 0 means "no limit": refuse what would read back
    # as something else
    jn, lo, hi = chain.joint_names[k], chain.lower[k], chain.upper[k]
    if not (np.isfinite(lo) and np.isfinite(hi)) and not (lo == -np.inf and hi == np.inf):
        raise SoarobotError(f"joint {jn!r}: a URDF holds a bounded position range or none, not [{lo}, {hi}]")
    for name, v in (("effort", chain.effort_limits[k]), ("velocity", chain.velocity_limits[k])):
        if v == 0:
            raise SoarobotError(f"joint {jn!r}: a URDF cannot hold a {name} limit of 0 (it reads 0 as no limit)")
    attrs = []
    if np.isfinite(chain.lower[k]):
        attrs.append(f'lower="{fmt(chain.lower[k])}" upper="{fmt(chain.upper[k])}"')
    attrs.append(f'effort="{fmt(chain.effort_limits[k]) if np.isfinite(chain.effort_limits[k]) else "0"}"')
    attrs.append(f'velocity="{fmt(chain.velocity_limits[k]) if np.isfinite(chain.velocity_limits[k]) else "0"}"')
    return " ".join(attrs)


def urdf_string(chain: SerialChain, *, extra_links: str = "") -> str:
    """The chain as a URDF document. Link frames are the joint frames; each inertial sits at the centre
    of mass with the inertia in the link's axes (rpy 0); the tip is a massless link on a fixed joint.
    ``extra_links`` is inserted verbatim inside <robot> (visual geometry, for instance)."""
    out = [
        '<?xml version="1.0"?>',
        f"<robot name={quoteattr(chain.name)}>",
        f"  <link name={quoteattr(chain.link_names[0])}/>",
    ]
    for k in range(chain.dof):
        I = chain.inertias[k]
        out += [
            f"  <link name={quoteattr(chain.link_names[k + 1])}>",
            "    <inertial>",
            f'      <origin xyz="{fmt(chain.coms[k])}" rpy="0 0 0"/>',
            f'      <mass value="{fmt(chain.masses[k])}"/>',
            f'      <inertia ixx="{fmt(I[0, 0])}" ixy="{fmt(I[0, 1])}" ixz="{fmt(I[0, 2])}" '
            f'iyy="{fmt(I[1, 1])}" iyz="{fmt(I[1, 2])}" izz="{fmt(I[2, 2])}"/>',
            "    </inertial>",
            "  </link>",
        ]
        X = chain.placements[k]
        lim_type = (
            "prismatic" if chain.joint_types[k] == 1 else ("revolute" if np.isfinite(chain.lower[k]) else "continuous")
        )
        out += [
            f'  <joint name={quoteattr(chain.joint_names[k])} type="{lim_type}">',
            f"    <parent link={quoteattr(chain.link_names[k])}/>",
            f"    <child link={quoteattr(chain.link_names[k + 1])}/>",
            f'    <origin xyz="{fmt(X[:3, 3])}" rpy="{fmt(matrix_to_rpy(X[:3, :3]))}"/>',
            f'    <axis xyz="{fmt(chain.axes[k])}"/>',
            f"    <limit {_limit_attrs(chain, k)}/>",
        ]
        if chain.damping[k] or chain.friction[k]:
            out.append(f'    <dynamics damping="{fmt(chain.damping[k])}" friction="{fmt(chain.friction[k])}"/>')
        out.append("  </joint>")
    if chain.tip_name not in chain.link_names:
        tip_joint = chain.tip_name + "_joint"
        while tip_joint in chain.joint_names:  # joint names must stay unique
            tip_joint += "_"
        out += [
            f"  <link name={quoteattr(chain.tip_name)}/>",
            f'  <joint name={quoteattr(tip_joint)} type="fixed">',
            f"    <parent link={quoteattr(chain.link_names[-1])}/>",
            f"    <child link={quoteattr(chain.tip_name)}/>",
            f'    <origin xyz="{fmt(chain.tip[:3, 3])}" rpy="{fmt(matrix_to_rpy(chain.tip[:3, :3]))}"/>',
            "  </joint>",
        ]
    if extra_links:
        out.append(extra_links)
    out.append("</robot>")
    return "\n".join(out) + "\n"


def write_urdf(chain: SerialChain, path, **kw) -> str:
    """Write :func:`urdf_string` to ``path`` atomically; returns the path."""
    from ..foundation.runs import write_atomic

    return write_atomic(path, urdf_string(chain, **kw))


def write_files(files: dict) -> list[str]:
    """Write several files all or nothing: each (str or bytes) goes to a temporary file in its target folder,
    and only when all are written are they renamed into place; on any failure the temporary files are removed
    and every target is left as it was. A missing ``*_meshes`` folder (of an MJCF export) is created, and
    removed again on failure. Returns the paths in order."""
    temps, made = [], []
    try:
        for path, content in files.items():
            folder = os.path.dirname(os.path.abspath(path))
            if folder.endswith("_meshes") and not os.path.isdir(folder) and os.path.isdir(os.path.dirname(folder)):
                os.mkdir(folder)
                made.append(folder)
            try:
                fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=folder)
            except OSError as e:
                raise SoarobotError(f"cannot write {path}: {e.strerror}") from None
            temps.append((tmp, path))
            data = content.encode("utf-8") if isinstance(content, str) else content
            try:
                with os.fdopen(fd, "wb") as f:
                    f.write(data)
                    f.flush()
                    os.fsync(f.fileno())
            except OSError as e:
                raise SoarobotError(f"cannot write {path}: {e.strerror}") from None
            os.chmod(tmp, 0o644)
        for tmp, path in temps:
            os.replace(tmp, path)
    except BaseException:
        for tmp, _ in temps:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        for folder in made:
            with contextlib.suppress(OSError):
                os.rmdir(folder)
        raise
    return [os.fspath(p) for p in files]


# ---------------------------------------------------------------------------------------------------------
# MJCF
# ---------------------------------------------------------------------------------------------------------
# Visual geometry is drawn as capsules of this density (aluminium castings), so a heavy link looks thick.
_VISUAL_DENSITY = 2700.0
_ORANGE, _GREY = "0.93 0.45 0.1 1", "0.25 0.25 0.27 1"


def rotation_to_quat(R) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w ≥ 0, of a rotation matrix (Shepperd's method: divide by the largest
    of the four candidate terms, so no precision is lost near any rotation)."""
    R = np.asarray(R, dtype=np.float64)
    t = np.trace(R)
    cands = [t, R[0, 0], R[1, 1], R[2, 2]]
    i = int(np.argmax(cands))
    if i == 0:
        w = 0.5 * np.sqrt(1.0 + t)
        q = [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)]
    else:
        a, b, c = (i - 1, i % 3, (i + 1) % 3)
        v = np.zeros(3)
        v[a] = 0.5 * np.sqrt(1.0 + 2 * R[a, a] - t)
        v[b] = (R[b, a] + R[a, b]) / (4 * v[a])
        v[c] = (R[c, a] + R[a, c]) / (4 * v[a])
        w = (R[c, b] - R[b, c]) / (4 * v[a])
        q = [w, *v]
    q = np.array(q)
    return q if q[0] >= 0 else -q


def _pose_attrs(T) -> str:
    """MJCF pos/quat attributes of a transform (quat left out when it is the identity)."""
    attrs = f'pos="{fmt(T[:3, 3])}"'
    if not np.array_equal(T[:3, :3], np.eye(3)):
        attrs += f' quat="{fmt(rotation_to_quat(T[:3, :3]))}"'
    return attrs


# MuJoCo refuses a moving body whose mass or a principal moment is below mjMINVAL (1e-15), and principal
# moments that break A + B ≥ C. Where a chain has such a body, the MJCF carries these floors instead, and says
# so in a comment: a mass of MIN_MASS kg, principal moments of at least MIN_MOMENT kg·m² or RELATIVE_MOMENT of
# the body's largest, and the two smaller moments raised until A + B exceeds C by BALANCE_MARGIN.
MIN_MASS = 1e-9
MIN_MOMENT = 1e-12
RELATIVE_MOMENT = 1e-9
BALANCE_MARGIN = 1e-9


def mujoco_ready(chain: SerialChain) -> tuple[SerialChain, list[str]]:
    """The chain as MuJoCo compiles it, and one line per changed link saying what was changed and why.
    Unchanged links keep their exact numbers; a chain MuJoCo takes as it is comes back unchanged."""
    masses, inertias, notes = _mujoco_inertias(chain)
    if not notes:
        return chain, []
    return chain.replace(masses=masses, inertias=inertias), notes


def tree_mujoco_ready(tree: KinematicTree) -> tuple[KinematicTree, list[str]]:
    """:func:`mujoco_ready` for a kinematic tree: the same floors, body by body."""
    masses, inertias, notes = _mujoco_inertias(tree)
    if not notes:
        return tree, []
    return dataclasses.replace(tree, masses=masses, inertias=inertias, _cache={}), notes


def _mujoco_inertias(robot) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The moving bodies' masses and inertias of ``robot`` (a chain or a tree) with MuJoCo's floors, and one note
    per changed body (:func:`mujoco_ready`)."""
    masses, inertias = robot.masses.copy(), robot.inertias.copy()
    notes = []
    for k in range(robot.dof):
        link, m, I = robot.link_names[k + 1], float(robot.masses[k]), robot.inertias[k]
        changes = []
        if m < MIN_MASS:
            masses[k] = MIN_MASS
            changes.append(f"mass {m:.6g} -> {MIN_MASS:g} kg (MuJoCo needs mass on a moving body)")
        w, R = np.linalg.eigh((I + I.T) / 2)
        e = w.copy()
        floor = max(MIN_MOMENT, RELATIVE_MOMENT * max(e[2], 0.0))
        if e[0] < floor:
            e = np.maximum(e, floor)
            changes.append(
                f"principal moments {_g(w)} -> at least {floor:.3g} kg·m² (MuJoCo needs inertia on a moving body)"
            )
        if e[0] + e[1] < e[2] * (1 + BALANCE_MARGIN):
            d = e[2] * (1 + BALANCE_MARGIN) - e[0] - e[1]
            before = e.copy()
            e[0] += d / 2
            e[1] += d / 2
            changes.append(f"principal moments {_g(before)} -> {_g(e)} kg·m² (balanced: MuJoCo needs A + B ≥ C)")
        if changes:
            if not np.array_equal(e, w):
                inertias[k] = R @ np.diag(e) @ R.T
            notes.append(f"link {link!r}: " + "; ".join(changes))
    return masses, inertias, notes


def _g(v) -> str:
    return "[" + ", ".join(f"{float(x):.6g}" for x in v) + "]"


def _comment(text: str) -> str:
    """An XML comment; ``--`` may not appear inside one."""
    return "<!-- " + text.replace("--", "- -").rstrip("-") + " -->"


def _link_end(robot, k: int) -> np.ndarray:
    """Where link k's drawing ends, in its body frame: the next joint (a tree's: its first child's), else the
    chain's tip or, on a tree's leaf, the farthest URDF link merged into the body."""
    if isinstance(robot, KinematicTree):
        kids = robot.children(k)
        if kids:
            return robot.placements[kids[0]][:3, 3]
        ends = [T[:3, 3] for _, b, T in robot.frames if b == k + 1]
        return max(ends, key=lambda p: float(np.linalg.norm(p))) if ends else np.zeros(3)
    return robot.placements[k + 1][:3, 3] if k + 1 < robot.dof else robot.tip[:3, 3]


def _visual_legs(chain, k: int) -> tuple[list, float]:
    """The path of link k from its joint to the next joint (or the tip, :func:`_link_end`) as two legs, first
    along the joint axis and then across (an offset shoulder becomes a column plus an arm), and a radius: that
    of a cylinder as long as the link with its mass at the visual density."""
    axis = chain.axes[k]
    end = _link_end(chain, k)
    along = (end @ axis) * axis
    legs = [(np.zeros(3), along), (along, end)]
    length = max(sum(float(np.linalg.norm(b - a)) for a, b in legs), 0.04)
    return legs, float(np.clip(np.sqrt(chain.masses[k] / (_VISUAL_DENSITY * np.pi * length)), 0.01, 0.25))


def _visual_geoms(chain, k: int) -> list[str]:
    """Capsules along link k's legs and a short cylinder on its joint axis that marks the drive."""
    axis = chain.axes[k]
    legs, r = _visual_legs(chain, k)
    out = [
        f'<geom class="visual" type="cylinder" fromto="{fmt(-0.6 * r * axis)} {fmt(0.6 * r * axis)}" '
        f'size="{fmt(1.1 * r)}" rgba="{_GREY}"/>'
    ]
    for a, b in legs:
        if np.linalg.norm(b - a) > 1e-9:
            out.append(
                f'<geom class="visual" type="capsule" fromto="{fmt(a)} {fmt(b)}" size="{fmt(r)}" rgba="{_ORANGE}"/>'
            )
    return out


def mjcf_string(chain: SerialChain, *, visuals: bool = True, meshes: dict | None = None) -> str:
    """The chain as an MJCF robot file (MuJoCo Menagerie style), written directly from the chain.

    Each link is a body whose frame is the link frame, with its joint at the body origin, the inertial
    at the COM with ``fullinertia`` in the body axes, and the joint's range, armature, damping and
    frictionloss. Every joint gets a motor (gear 1, ctrlrange = effort limit when finite). The tip is a
    site. Geometry is visual only: it neither collides nor carries mass (``inertiafromgeom="false"``),
    so MuJoCo's body masses and inertias are exactly the chain's (:func:`mujoco_ready`'s, where MuJoCo needs
    a change; each change is a comment naming the link). A ``home`` keyframe holds q = 0 (moved into range
    where 0 is outside it).

    ``meshes`` maps body index (0 the base, k the child of joint k) to a list of (asset file relative to the
    MJCF, pose in the body frame, scale, rgba): those bodies are drawn with their meshes instead of capsules.
    """
    chain, notes = mujoco_ready(chain)
    meshes = meshes or {}
    n = chain.dof
    out = _mjcf_header(chain, notes, meshes if visuals else {})
    out.append("  <worldbody>")

    def mesh_geoms(k: int) -> list[str]:
        return [
            f'<geom class="visual" type="mesh" mesh="mesh_{k}_{i}" {_pose_attrs(pose)} '
            f'rgba="{fmt(rgba if rgba is not None else [0.7, 0.7, 0.7, 1.0])}"/>'
            for i, (_, pose, _, rgba) in enumerate(meshes[k])
        ]

    # MuJoCo reserves the name "world": a base link called so is the world body itself.
    base_body = chain.link_names[0] != "world"
    indent = "    "
    if base_body:
        out.append(f"{indent}<body name={quoteattr(chain.link_names[0])}>")
        indent += "  "
    if visuals and 0 in meshes:
        out += [f"{indent}{g}" for g in mesh_geoms(0)]
    elif visuals:
        # A plinth from the base plane up to the first joint (at least 0.1 high), wider than the first link.
        x, y, z = chain.placements[0][:3, 3]
        out.append(
            f'{indent}<geom class="visual" type="cylinder" fromto="{fmt([x, y, 0.0])} {fmt([x, y, max(z, 0.1)])}" '
            f'size="{fmt(1.6 * _visual_legs(chain, 0)[1])}" rgba="{_GREY}"/>'
        )
    for k in range(n):
        out += _mjcf_link(
            chain,
            k,
            indent,
            mesh_geoms(k + 1) if visuals and k + 1 in meshes else _visual_geoms(chain, k) if visuals else [],
        )
        indent += "  "
    out.append(f'{indent}<site name={quoteattr(chain.tip_name)} {_pose_attrs(chain.tip)} size="0.01"/>')
    while len(indent) > 4:
        indent = indent[:-2]
        out.append(f"{indent}</body>")
    out += ["  </worldbody>", *_mjcf_footer(chain, chain.effort_limits)]
    return "\n".join(out) + "\n"


def _mjcf_footer(robot, efforts) -> list[str]:
    """The MJCF's lines after <worldbody>: a motor per joint (gear 1, ctrlrange the effort limit when finite), the
    ``home`` keyframe (q = 0 moved into range) and the closing tag."""
    n = robot.dof
    out = ["  <actuator>"]
    for k in range(n):
        e = efforts[k]
        rng = f' ctrlrange="{fmt([-e, e])}"' if np.isfinite(e) else ' ctrllimited="false"'
        out.append(
            f'    <motor name={quoteattr(robot.joint_names[k])} joint={quoteattr(robot.joint_names[k])} gear="1"{rng}/>'
        )
    home = np.clip(np.zeros(n), robot.lower, robot.upper)
    return [
        *out,
        "  </actuator>",
        "  <keyframe>",
        f'    <key name="home" qpos="{fmt(home)}" ctrl="{fmt(np.zeros(n))}"/>',
        "  </keyframe>",
        "</mujoco>",
    ]


def _mjcf_header(chain, notes, meshes: dict) -> list[str]:
    """The MJCF's lines before <worldbody>: the changes made for MuJoCo as comments, the compiler, gravity, the
    defaults (visual geoms neither collide nor carry mass) and the mesh assets."""
    name = quoteattr(chain.name)
    out = [
        f"<mujoco model={name}>",
        *(f"  {_comment('soarobot changed ' + note)}" for note in notes),
        '  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>',
        f'  <option gravity="{fmt(GRAVITY)}"/>',
        "  <default>",
        # MuJoCo reserves "main" and our own "visual", and refuses an empty class name
        f"    <default class={quoteattr(chain.name if chain.name not in ('', 'main', 'visual') else 'robot')}>",
        '      <default class="visual">',
        '        <geom contype="0" conaffinity="0" group="2" mass="0"/>',
        "      </default>",
        "    </default>",
        "  </default>",
    ]
    assets = [(k, i, item) for k, items in sorted(meshes.items()) for i, item in enumerate(items)]
    if assets:
        out.append("  <asset>")
        for k, i, (file, _, scale, _) in assets:
            # visual meshes carry no mass; "shell" keeps MuJoCo from refusing open or flat meshes for their volume
            out.append(f'    <mesh name="mesh_{k}_{i}" file={quoteattr(file)} scale="{fmt(scale)}" inertia="shell"/>')
        out.append("  </asset>")
    return out


def _mjcf_link(chain, k: int, indent: str, geoms: list[str]) -> list[str]:
    """The opening of link k + 1's body: its placement, joint (range, armature, damping, frictionloss; a tree has
    no friction), inertial and ``geoms``."""
    I = chain.inertias[k]
    lo, hi = chain.lower[k], chain.upper[k]
    joint = [
        f"name={quoteattr(chain.joint_names[k])}",
        f'type="{"slide" if chain.joint_types[k] == 1 else "hinge"}"',
        f'axis="{fmt(chain.axes[k])}"',
    ]
    if np.isfinite(lo) or np.isfinite(hi):
        joint.append(f'range="{fmt(_finite_range(lo, hi))}"')
    for key, attr in (("armature", "armature"), ("damping", "damping"), ("friction", "frictionloss")):
        if hasattr(chain, key):
            joint.append(f'{attr}="{fmt(getattr(chain, key)[k])}"')
    return [
        f"{indent}<body name={quoteattr(chain.link_names[k + 1])} {_pose_attrs(chain.placements[k])}>",
        f"{indent}  <joint {' '.join(joint)}/>",
        f'{indent}  <inertial pos="{fmt(chain.coms[k])}" mass="{fmt(chain.masses[k])}" '
        f'fullinertia="{fmt([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}"/>',
        *(f"{indent}  {g}" for g in geoms),
    ]


def _finite_range(lo: float, hi: float) -> list[float]:
    """MJCF has no one-sided joint ranges: an open side is closed far away (1e10)."""
    return [lo if np.isfinite(lo) else -1e10, hi if np.isfinite(hi) else 1e10]


def tree_mjcf_string(tree: KinematicTree, *, visuals: bool = True) -> str:
    """The tree as an MJCF robot file, written as :func:`mjcf_string` writes a chain's: a body per moving body
    (the link frame, its joint at the origin, the inertial at the COM with ``fullinertia``, range, armature,
    damping), nested as the parent array says (body k + 1 inside body ℘(k) + 1), a motor per joint
    (``ctrlrange`` the URDF's effort limit where it has one) and the ``home`` keyframe. Every URDF link merged into a
    body by a fixed joint (``tree.frames``) becomes a site of that body at its pose, so a hand or a gripper
    frame can be read in MuJoCo. Visual geometry is capsules (the tree carries no meshes); masses and inertias
    are exactly the tree's, or :func:`tree_mujoco_ready`'s where MuJoCo needs a change (each a comment)."""
    tree, notes = tree_mujoco_ready(tree)
    out = [*_mjcf_header(tree, notes, {}), "  <worldbody>"]
    # MuJoCo reserves the name "world": a base link called so is the world body itself.
    base_body = tree.link_names[0] != "world"
    indent = "      " if base_body else "    "
    if base_body:
        out.append(f"    <body name={quoteattr(tree.link_names[0])}>")
    if visuals:
        out += [f"{indent}{g}" for g in _tree_base_geoms(tree)]
    out += _tree_sites(tree, 0, indent)
    for k in tree.children(-1):
        out += _tree_body(tree, k, indent, visuals)
    if base_body:
        out.append("    </body>")
    out += ["  </worldbody>", *_mjcf_footer(tree, tree.effort_limits)]
    return "\n".join(out) + "\n"


def _tree_body(tree: KinematicTree, k: int, indent: str, visuals: bool) -> list[str]:
    """Body k + 1 of the tree with its sites and, nested inside it, the bodies of its child joints."""
    out = _mjcf_link(tree, k, indent, _visual_geoms(tree, k) if visuals else [])
    out += _tree_sites(tree, k + 1, indent + "  ")
    for c in tree.children(k):
        out += _tree_body(tree, c, indent + "  ", visuals)
    return [*out, f"{indent}</body>"]


def _tree_sites(tree: KinematicTree, body: int, indent: str) -> list[str]:
    """A site for every URDF link merged into ``body`` (not the body's own link), in group 3, which MuJoCo's
    renderers do not draw by default."""
    return [
        f'{indent}<site name={quoteattr(name)} {_pose_attrs(T)} size="0.01" group="3"/>'
        for name, b, T in tree.frames
        if b == body and name != tree.link_names[body]
    ]


def _tree_base_geoms(tree: KinematicTree) -> list[str]:
    """The fixed base drawn as a grey capsule from its origin to each joint on it (a torso to its shoulders)."""
    out = []
    for k in tree.children(-1):
        end = tree.placements[k][:3, 3]
        if np.linalg.norm(end) > 1e-9:
            out.append(
                f'<geom class="visual" type="capsule" fromto="0 0 0 {fmt(end)}" '
                f'size="{fmt(1.2 * _visual_legs(tree, k)[1])}" rgba="{_GREY}"/>'
            )
    return out


def scene_string(robot_file: str, model: str) -> str:
    """A MuJoCo scene (Menagerie layout) that includes ``robot_file`` and adds a floor, sky and light."""
    return (
        "\n".join(
            [
                f"<mujoco model={quoteattr(model + ' scene')}>",
                f"  <include file={quoteattr(robot_file)}/>",
                '  <statistic center="0.6 0 1" extent="2.5"/>',
                "  <visual>",
                '    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>',
                '    <global azimuth="150" elevation="-20"/>',
                "  </visual>",
                "  <asset>",
                '    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>',
                '    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4" '
                'rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>',
                '    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>',
                "  </asset>",
                "  <worldbody>",
                '    <light pos="0 0 4" dir="0 0 -1" directional="true"/>',
                '    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane"/>',
                "  </worldbody>",
                "</mujoco>",
            ]
        )
        + "\n"
    )


# Formats copied as they are; others (and ASCII STL, which MuJoCo does not read) are converted to binary STL
# with trimesh. OBJ is converted too: of a file holding several objects ("o" lines) MuJoCo's OBJ reader
# keeps one object's faces (pybullet_data's Panda link5.obj: 250 of 18327 triangles), so links vanish.
# MuJoCo's STL reader takes at most MAX_STL_FACES triangles.
_MUJOCO_MESHES = (".stl", ".msh")
MAX_STL_FACES = 200000


def _mesh_bytes(visual) -> tuple[bytes, str]:
    """A mesh file's bytes in a format MuJoCo reads, and its extension (converted once per file version and
    process: a study exports the same robot for every run)."""
    from ..model.meshes import check_mesh_file

    st = os.stat(visual.path)
    check_mesh_file(visual.path)  # the size limits, before any reader sees it
    return _mesh_bytes_of(visual.path, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=512)
def _mesh_bytes_of(path: str, mtime_ns: int, size: int) -> tuple[bytes, str]:
    import struct

    ext = os.path.splitext(path)[1].lower()
    if ext in _MUJOCO_MESHES:
        with open(path, "rb") as f:
            data = f.read()
        if ext != ".stl":
            return data, ext
        faces = struct.unpack("<I", data[80:84])[0] if len(data) >= 84 else -1
        if len(data) == 84 + 50 * faces:  # binary STL
            if not 0 < faces <= MAX_STL_FACES:
                raise SoarobotError(f"{faces} triangles; MuJoCo reads 1 to {MAX_STL_FACES}")
            records = np.frombuffer(data, dtype=np.uint8, offset=84).reshape(faces, 50)
            corners = records[:, 12:48].copy().view("<f4").reshape(-1, 3)
            if len(np.unique(corners, axis=0)) < 4:
                raise SoarobotError("fewer than 4 distinct vertices; MuJoCo needs 4")
            return data, ext
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh")
        if ext == ".dae":
            mesh.apply_scale(_collada_unit(path))
        data = mesh.export(file_type="stl")
    except Exception as e:  # trimesh raises many types (a missing reader, a broken file)
        raise SoarobotError(f"cannot convert {type(e).__name__}: {' '.join(str(e).split())[:120]}") from None
    faces = len(getattr(mesh, "faces", ()))
    if not 0 < faces <= MAX_STL_FACES:
        raise SoarobotError(f"{faces} triangles; MuJoCo reads 1 to {MAX_STL_FACES}")
    if len(np.unique(np.asarray(mesh.vertices), axis=0)) < 4:
        raise SoarobotError("fewer than 4 distinct vertices; MuJoCo needs 4")
    return data, ".stl"


def _collada_unit(path: str) -> float:
    """Metres per unit of a COLLADA file (its ``<asset><unit meter=…>``, 1 when absent). trimesh reads the
    coordinates as they stand; RViz and Gazebo scale them by the unit, and CAD exports use inches and
    millimetres (rtb-data's KUKA KR 210 meshes: inches, 39 times too large without it)."""
    import re

    with open(path, "rb") as f:
        head = f.read(65536).decode("utf-8", "replace")
    asset = re.search(r"<asset\b.*?</asset>", head, re.S)
    unit = re.search(r"<unit\b[^>]*\bmeter\s*=\s*[\"']([^\"']+)[\"']", asset.group(0)) if asset else None
    if unit is None:
        return 1.0
    try:
        meter = float(unit.group(1))
    except ValueError:
        raise SoarobotError(f"COLLADA unit meter={unit.group(1)!r} is not a number") from None
    if not (np.isfinite(meter) and meter > 0):
        raise SoarobotError(f"COLLADA unit meter={unit.group(1)!r} is not a length > 0")
    return meter


def plan_meshes(chain: SerialChain, mesh_folder: str, rel_folder: str) -> tuple[dict, dict]:
    """The meshes of the chain's bodies as MJCF assets: ``(meshes, files)`` where ``meshes`` is the argument of
    :func:`mjcf_string` and ``files`` maps each file to write (in ``mesh_folder``, fixed names
    ``body<k>_<i>.stl``, never a name from the URDF) to its bytes. A body uses its visual meshes, or its
    collision meshes when none of those can be used; a mesh that cannot be found or read gives one warning
    naming it, and a body left with no mesh is drawn as capsules."""
    meshes, files = {}, {}
    for k in range(chain.dof + 1):
        for kind in ("visual", "collision"):
            items = [v for v in chain.visuals if v.body == k and v.kind == kind]
            usable = []
            for v in items:
                if v.path is None:
                    continue  # the reader warned once for all of them (meshes.mesh_warnings)
                try:
                    data, ext = _mesh_bytes(v)
                except (SoarobotError, OSError) as e:
                    then = "its collision meshes are used" if kind == "visual" else "capsules are drawn"
                    warnings.warn(
                        f"link {v.link!r}: {kind} mesh {v.uri!r} cannot be used ({e}); {then} where no mesh is left",
                        SoarobotWarning,
                        stacklevel=3,
                    )
                    continue
                name = f"body{k}_{len(usable)}{ext}"
                files[os.path.join(mesh_folder, name)] = data
                usable.append((f"{rel_folder}/{name}", v.pose, v.scale, v.rgba))
            if usable:
                meshes[k] = usable
                break
    return meshes, files


def mjcf_files(chain: SerialChain | KinematicTree, path, *, scene_path=None, visuals: bool = True) -> dict:
    """Every file of an MJCF export, as ``{path: content}``: the robot file at ``path``, the scene (default
    ``scene.xml`` next to it) and the meshes, in a folder ``<robot file stem>_meshes`` next to the robot file.
    A :class:`KinematicTree` is written by :func:`tree_mjcf_string` (no meshes)."""
    path = os.fspath(path)
    scene_path = os.path.join(os.path.dirname(path), "scene.xml") if scene_path is None else os.fspath(scene_path)
    if os.path.abspath(scene_path) == os.path.abspath(path):
        raise SoarobotError(f"the MJCF robot file and its scene must be different files, both are {path}")
    rel = os.path.relpath(os.path.abspath(path), os.path.dirname(os.path.abspath(scene_path)))
    meshes: dict = {}
    files: dict = {}
    if visuals and isinstance(chain, SerialChain) and chain.visuals:
        folder = os.path.dirname(os.path.abspath(path))
        stem = os.path.splitext(os.path.basename(path))[0] + "_meshes"
        # MuJoCo reads mesh files relative to the file it loads: relative paths when the scene sits next to the
        # robot file (a folder that can be moved whole), absolute ones when it does not.
        same = os.path.dirname(os.path.abspath(scene_path)) == folder
        meshes, mesh_files = plan_meshes(
            chain, os.path.join(folder, stem), stem if same else os.path.join(folder, stem)
        )
        files.update(mesh_files)
    if isinstance(chain, KinematicTree):
        text = tree_mjcf_string(chain, visuals=visuals)
    else:
        text = mjcf_string(chain, visuals=visuals, meshes=meshes)
    _check_compiles(
        path,
        text,
        {
            file: files[os.path.join(os.path.dirname(os.path.abspath(path)), file)]
            for items in meshes.values()
            for file, *_ in items
        },
    )
    out = {path: text, scene_path: scene_string(rel, chain.name)}
    out.update(files)
    return out


def _check_compiles(path: str, text: str, assets: dict) -> None:
    """Compile the robot file in memory before anything is written: an export never leaves an MJCF that MuJoCo
    refuses. A refusal here is soarobot's fault (the writer should have made the change), named in one line."""
    import mujoco

    try:
        mujoco.MjModel.from_xml_string(text, assets)
    except ValueError as e:
        raise SoarobotError(f"MuJoCo refuses the MJCF written for {path}: {' '.join(str(e).split())}") from None


def write_mjcf(chain: SerialChain | KinematicTree, path, *, scene_path=None, visuals: bool = True) -> tuple[str, str]:
    """Write the MJCF robot file to ``path``, a scene including it to ``scene_path`` (default: ``scene.xml`` in
    the same folder) and the meshes it draws, all or nothing; returns the robot file and scene paths."""
    written = write_files(mjcf_files(chain, path, scene_path=scene_path, visuals=visuals))
    return written[0], written[1]


def mjcf_for_chain(chain: SerialChain | KinematicTree, folder, *, visuals: bool = True, named: bool = False) -> str:
    """Export the chain (or a kinematic tree) as a MuJoCo plant into ``folder`` and return the file a plant
    loads. The one MJCF writer for a folder:

    - ``named=False``: ``folder`` must exist (a private temporary folder is the usual place); fixed names
      ``robot.xml``, ``scene.xml``, ``robot_meshes/``; returns the scene. No name from the model becomes a
      file name.
    - ``named=True``: the model folder of a run, created if needed; the robot file is named after the chain
      (every character other than a letter, digit, '-' or '_' made '_', e.g. ``panda.xml``) beside
      ``scene.xml``; returns the robot file, the path a run records."""
    folder = os.fspath(folder)
    if named:
        os.makedirs(folder, exist_ok=True)
    elif not os.path.isdir(folder):
        raise SoarobotError(f"mjcf_for_chain: folder {folder} does not exist")
    stem = ("".join(c if c.isalnum() or c in "-_" else "_" for c in chain.name) or "robot") if named else "robot"
    robot, scene = write_mjcf(
        chain, os.path.join(folder, f"{stem}.xml"), scene_path=os.path.join(folder, "scene.xml"), visuals=visuals
    )
    return robot if named else scene
