"""KinematicTree: the immutable description of a fixed-base kinematic tree (a robot whose joints branch), read
from a URDF with every movable joint kept.

The bodies are numbered as the SOA recursions over a tree need them (Jain's tree form of the operators of
thesis ch. 3): body 0 is the fixed base (the URDF root and everything fixed to it), body k + 1 the child of
movable joint k. Joints are numbered depth-first from the root, each URDF link's children in the order the
file declares them, so a joint's parent joint always comes before it: ``parent[k] < k``, with ``parent[k] = -1``
for a joint on the base. ``parent`` is the tree's *parent array*; a serial chain is the tree with
``parent[k] = k − 1``.

Frames follow URDF, as :mod:`soarobot.model.chain` does: joint k sits at ``placements[k]`` in the frame of its
parent body, its axis is in its own frame, and body k + 1's frame is the joint frame moved by ``q[k]``. Fixed
joints are merged into their parent body (inertias combined in the parent frame); every URDF link keeps its
pose in the body it was merged into (``frames``), so that any link is a frame (recursions/frames.py).
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..foundation.errors import SoarobotError, SoarobotWarning
from .bodies import PRISMATIC, REVOLUTE, Body, check_arrays, check_axis, check_link_inertia
from .chain import _frozen
from .spatial import check_transform

_KINDS = {"revolute": REVOLUTE, "continuous": REVOLUTE, "prismatic": PRISMATIC}


@dataclass(frozen=True, eq=False)
class KinematicTree:
    """A fixed-base tree of n revolute or prismatic joints over a parent array.

    Per joint k (arrays of length n): ``parent`` (the joint whose child body carries joint k, −1 for the base),
    ``joint_types`` (0 revolute, 1 prismatic), ``axes`` (unit, joint frame), ``placements`` (4×4, the joint frame
    in its parent body's frame), ``lower``/``upper`` (±inf when absent), ``damping`` (viscous), ``armature``,
    ``velocity_limits`` and ``effort_limits`` (the URDF's, inf when absent or 0, as a SerialChain reads them).
    Per moving body k + 1 (arrays of length n, index k): ``masses``, ``coms`` (body frame), ``inertias`` (about
    the centre of mass, body axes). ``link_names`` has n + 1 entries, the base first; ``frames`` lists every URDF
    link as (name, body, 4×4 pose in the body frame); ``mimic`` names the joints that mimic another in the URDF
    and are modelled as independent joints (as Pinocchio does by default).
    """

    name: str
    joint_names: tuple
    link_names: tuple
    parent: np.ndarray
    joint_types: np.ndarray
    axes: np.ndarray
    placements: np.ndarray
    masses: np.ndarray
    coms: np.ndarray
    inertias: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    damping: np.ndarray
    armature: np.ndarray
    velocity_limits: np.ndarray
    effort_limits: np.ndarray
    frames: tuple = ()
    mimic: tuple = ()
    source: str = ""
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def build(
        cls,
        *,
        name,
        joint_names,
        link_names,
        parent,
        joint_types,
        axes,
        placements,
        masses,
        coms,
        inertias,
        lower=None,
        upper=None,
        damping=None,
        armature=None,
        frames=None,
        mimic=(),
        source="",
        velocity_limits=None,
        effort_limits=None,
    ) -> "KinematicTree":
        """Construct and validate a tree; limits (position, velocity, effort) default to none, damping and
        armature to zero, ``frames`` to the body frames themselves."""
        n = len(joint_names)
        types = [_KINDS.get(t, t) if isinstance(t, str) else t for t in joint_types]
        for j, t in zip(joint_names, types):
            if t not in (REVOLUTE, PRISMATIC):
                raise SoarobotError(f"joint {j!r}: type {t!r} is not modelled (revolute or prismatic only)")
        if frames is None:
            frames = [(ln, b, np.eye(4)) for b, ln in enumerate(link_names)]

        def opt(x, default):
            return default if x is None else x

        return cls(
            name=str(name),
            joint_names=tuple(joint_names),
            link_names=tuple(link_names),
            parent=_frozen(parent, np.int64),
            joint_types=_frozen(types, np.int64),
            axes=_frozen(axes),
            placements=_frozen(placements),
            masses=_frozen(masses),
            coms=_frozen(coms),
            inertias=_frozen(inertias),
            lower=_frozen(opt(lower, np.full(n, -np.inf))),
            upper=_frozen(opt(upper, np.full(n, np.inf))),
            damping=_frozen(opt(damping, np.zeros(n))),
            armature=_frozen(opt(armature, np.zeros(n))),
            velocity_limits=_frozen(opt(velocity_limits, np.full(n, np.inf))),
            effort_limits=_frozen(opt(effort_limits, np.full(n, np.inf))),
            frames=tuple((str(f), int(b), _frozen(T)) for f, b, T in frames),
            mimic=tuple(mimic),
            source=str(source),
        )

    def __post_init__(self):
        n = self.dof
        shapes = {
            "parent": (n,),
            "joint_types": (n,),
            "axes": (n, 3),
            "placements": (n, 4, 4),
            "masses": (n,),
            "coms": (n, 3),
            "inertias": (n, 3, 3),
            "lower": (n,),
            "upper": (n,),
            "damping": (n,),
            "armature": (n,),
            "velocity_limits": (n,),
            "effort_limits": (n,),
        }
        check_arrays("tree", self, shapes)
        for k, jn in enumerate(self.joint_names):
            if not -1 <= self.parent[k] < k:
                raise SoarobotError(
                    f"joint {jn!r}: parent {int(self.parent[k])} must be −1 (the base) or a joint "
                    f"before it (0 … {k - 1}): a parent array lists parents first"
                )
            check_axis(jn, self.axes[k])
            check_transform(self.placements[k], f"joint {jn!r} placement")
            for key in ("damping", "armature"):
                v = getattr(self, key)[k]
                if not v >= 0:
                    raise SoarobotError(f"joint {jn!r}: {key} must be ≥ 0, got {v}")
            for key in ("velocity_limits", "effort_limits"):
                v = getattr(self, key)[k]
                if not v > 0:
                    raise SoarobotError(f"joint {jn!r}: {key} must be > 0 (inf for none), got {v}")
            check_link_inertia(self.link_names[k + 1], self.masses[k], self.inertias[k])
        for key in ("placements", "masses", "coms", "inertias"):
            if not np.isfinite(getattr(self, key)).all():
                raise SoarobotError(f"tree {self.name!r}: {key} has a value that is not finite")
        names = [f for f, _, _ in self.frames]
        if len(set(names)) != len(names):
            raise SoarobotError(f"tree {self.name!r}: frame names are not unique")
        for f, b, T in self.frames:
            if not 0 <= b <= n:
                raise SoarobotError(f"frame {f!r}: body {b} is not one of the tree's 0 … {n}")

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    def __len__(self) -> int:
        return self.dof

    def __repr__(self) -> str:
        return f"KinematicTree({self.name!r}, dof={self.dof}, leaves={len(self.leaves())})"

    def children(self, k: int) -> list[int]:
        """The joints whose parent is joint k (k = −1: the joints on the base)."""
        return [int(j) for j in np.flatnonzero(self.parent == k)]

    def leaves(self) -> list[int]:
        """The joints no other joint hangs from."""
        return [k for k in range(self.dof) if k not in set(self.parent.tolist())]

    def ancestors(self, k: int) -> list[int]:
        """Joint k and the joints from it down to the base, k first (the support of body k + 1)."""
        out = []
        while k >= 0:
            out.append(k)
            k = int(self.parent[k])
        return out

    def scaled(self, factor) -> "KinematicTree":
        """The same tree with every body's mass and rotational inertia (about its centre of mass) multiplied by
        ``factor`` (a scalar, or one factor per moving body), as :meth:`SerialChain.scaled`: the same shape at
        another density, so torque stays linear in the masses (eq. 5.1)."""
        f = np.asarray(factor, dtype=np.float64)
        f = np.broadcast_to(f, (self.dof,)) if f.ndim == 0 else f
        if f.shape != (self.dof,):
            raise SoarobotError(f"scaled: need a scalar or {self.dof} factors, got shape {f.shape}")
        for k, fk in enumerate(f):
            if not (np.isfinite(fk) and fk > 0):
                raise SoarobotError(
                    f"scaled: factor for body {self.link_names[k + 1]!r} must be a finite number > 0, got {fk}"
                )
        return dataclasses.replace(
            self, masses=_frozen(self.masses * f), inertias=_frozen(self.inertias * f[:, None, None]), _cache={}
        )

    def is_chain(self) -> bool:
        """Whether the tree is one serial chain (parent[k] = k − 1)."""
        return bool(np.array_equal(self.parent, np.arange(-1, self.dof - 1)))

    @classmethod
    def from_urdf(cls, path, *, mimic_independent: bool = False) -> "KinematicTree":
        """Read a fixed-base tree from a URDF, keeping every revolute, continuous and prismatic joint.

        Fixed joints are merged into their parent body as :meth:`SerialChain.from_urdf` merges them
        (:class:`~soarobot.model.bodies.Body`, the inertias Pinocchio reads). Continuous joints are revolute joints
        without limits. Any other joint type (floating, planar) is refused, naming it. A joint that mimics another
        is refused unless ``mimic_independent``, which models it as an independent joint (what Pinocchio's URDF
        reader does unless told ``mimic=True``); ``tree.mimic`` then names them. A moving body whose inertia is
        impossible is refused; one whose principal moments break the triangle inequality is a warning naming it.
        """
        from .chain import parse_urdf

        tree = parse_urdf(path)
        urdf = tree.path
        mimic = _checked_joints(tree, mimic_independent)
        bodies, joints, parents, placements, frames = _walk(tree)
        if not joints:
            raise SoarobotError(f"URDF {urdf}: has no movable joint")
        # The joints were numbered when their parent link was reached, which is not yet depth-first across
        # siblings' subtrees; renumber them depth-first so that parents come first along every branch.
        order = _depth_first(parents)
        new = {old: i for i, old in enumerate(order)}
        joints = [joints[o] for o in order]
        parents = [-1 if parents[o] < 0 else new[parents[o]] for o in order]
        placements = [placements[o] for o in order]
        moving = [bodies[o + 1] for o in order]
        frames = [(f, 0 if b == 0 else new[b - 1] + 1, T) for f, b, T in frames]
        axes = []
        for j in joints:
            nrm = np.linalg.norm(j.axis)
            if not nrm > 0 or abs(nrm - 1.0) > 1e-6:
                raise SoarobotError(f"URDF {urdf}: joint {j.name!r} axis {j.axis.tolist()} is not a unit vector")
            axes.append(j.axis / nrm)
        for k, b in enumerate(moving):
            msg = check_link_inertia(joints[k].child, b.mass, b.inertia)
            if msg is not None:
                warnings.warn(f"URDF {urdf}: {msg}", SoarobotWarning, stacklevel=2)
        lower = [-np.inf if j.type == "continuous" else j.lower for j in joints]
        upper = [np.inf if j.type == "continuous" else j.upper for j in joints]
        name = tree.name or os.path.splitext(os.path.basename(urdf))[0]
        return cls.build(
            name=name,
            joint_names=[j.name for j in joints],
            link_names=[tree.root] + [j.child for j in joints],
            parent=parents,
            joint_types=[_KINDS[j.type] for j in joints],
            axes=axes,
            placements=placements,
            masses=[b.mass for b in moving],
            coms=[b.com for b in moving],
            inertias=[b.inertia for b in moving],
            lower=lower,
            upper=upper,
            damping=[j.damping for j in joints],
            velocity_limits=[j.velocity if j.velocity else np.inf for j in joints],
            effort_limits=[j.effort if j.effort else np.inf for j in joints],
            frames=frames,
            mimic=mimic,
            source=os.path.abspath(urdf),
        )


def _depth_first(parents: list) -> list:
    """The joints in depth-first order (each one's children in the order given) for a parent list whose
    entries may point forward: the old index of each new position."""
    kids: dict = {}
    for k, p in enumerate(parents):
        kids.setdefault(p, []).append(k)
    out, stack = [], list(reversed(kids.get(-1, [])))
    while stack:
        k = stack.pop()
        out.append(k)
        stack.extend(reversed(kids.get(k, [])))
    return out


def _checked_joints(tree, mimic_independent: bool) -> list[str]:
    """The names of the URDF's mimic joints, after refusing a joint type a fixed-base tree does not model and,
    unless ``mimic_independent``, any mimic joint (KinematicTree.from_urdf)."""
    urdf = tree.path
    bad = [j for j in tree.joints if j.type not in ("fixed", "revolute", "continuous", "prismatic")]
    if bad:
        raise SoarobotError(
            f"URDF {urdf}: joint {bad[0].name!r} is of type {bad[0].type!r}, which a fixed-base "
            "tree does not model (revolute, continuous, prismatic and fixed only)"
        )
    mimic = [j.name for j in tree.joints if j.mimic and j.type != "fixed"]
    if mimic and not mimic_independent:
        raise SoarobotError(
            f"URDF {urdf}: joints {mimic} mimic another joint; pass mimic_independent=True to "
            "model them as independent joints (as Pinocchio does by default)"
        )
    return mimic


def _walk(tree) -> tuple:
    """Depth-first through the URDF ``tree`` from its root: the bodies (fixed joints merged into their parent's),
    the movable joints with their parent joints and placements, and every link's (name, body, pose in the body)."""
    urdf = tree.path
    bodies, link_body = [Body()], []
    joints, parents, placements, frames = [], [], [], []
    # Depth-first from the root, children in file order: (link, its body, its pose in that body, the joint
    # index of the body's joint (−1 for the base)).
    stack = [(tree.root, 0, np.eye(4))]
    with np.errstate(over="ignore", invalid="ignore"):
        while stack:
            link_name, b, T = stack.pop()
            link = tree.links[link_name]
            R = T[:3, :3]
            bodies[b].add(link.mass, R @ link.com + T[:3, 3], R @ link.inertia @ R.T)
            frames.append((link_name, b, T))
            link_body.append((link_name, b))
            if link.problem and b > 0:
                raise SoarobotError(f"URDF {urdf}: {link.problem}")
            if link.problem:
                warnings.warn(
                    f"URDF {urdf}: {link.problem}; the link is fixed to the base, so the tree's "
                    "dynamics do not depend on it",
                    SoarobotWarning,
                    stacklevel=4,
                )
            pushed = []
            for j in tree.children[link_name]:
                if j.type == "fixed":
                    pushed.append((j.child, b, T @ j.origin))
                    continue
                joints.append(j)
                parents.append(b - 1)
                placements.append(T @ j.origin)
                bodies.append(Body())
                pushed.append((j.child, len(joints), np.eye(4)))
            stack.extend(reversed(pushed))
    return bodies, joints, parents, placements, frames
