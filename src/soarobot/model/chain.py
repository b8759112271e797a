"""SerialChain: the immutable description of a fixed-base serial manipulator, its URDF import and validation.

Frames follow URDF: joint k sits at ``placements[k]`` in the frame of link k−1 (link 0 is the base),
its axis is given in its own frame, and link k's frame is the joint frame moved by ``q[k]`` along or
about that axis. So link k's origin lies on joint k's axis, as SOA assumes (thesis fig. 3.1).

Inertial parameters of a link in Pinocchio's order, about the link frame's origin and in its axes:
``[m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` (:meth:`SerialChain.inertial_parameters`).
"""

from __future__ import annotations

import dataclasses
import warnings
import os
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .bodies import MAX_LENGTH, PRISMATIC, REVOLUTE, Body, check_arrays, check_axis, check_link_inertia
from ..foundation.checks import MAX_DESCRIPTION_BYTES
from ..foundation.errors import SoarobotError, SoarobotWarning
from .spatial import check_transform

JOINT_TYPES = {"revolute": REVOLUTE, "prismatic": PRISMATIC}
_TYPE_NAMES = {v: k for k, v in JOINT_TYPES.items()}

# Stated limits of a URDF, checked before its tree is built (docs/command-line.md, "Limits"). The largest
# URDF in example-robot-data (tiago_dual) is 130 links and 0.2 MB; a humanoid reaches a few hundred kB.
MAX_URDF_BYTES = MAX_DESCRIPTION_BYTES
MAX_LINKS = 512
# Joints from the root to the deepest link: MuJoCo's XML reader refuses elements nested about 500 deep, and
# the MJCF nests one body per moving joint.
MAX_DEPTH = 256


def _frozen(a, dtype=np.float64) -> np.ndarray:
    a = np.array(a, dtype=dtype, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class SerialChain:
    """A fixed-base serial chain of n revolute or prismatic joints.

    Per joint k (arrays of length n, first axis): ``joint_types`` (0 revolute, 1 prismatic), ``axes`` (unit,
    in the joint frame), ``placements`` (4×4, joint frame in link k−1's frame), ``lower``/``upper``
    position limits (±inf when absent), ``velocity_limits`` and ``effort_limits`` (inf when absent),
    ``armature`` (reflected rotor inertia added to M's diagonal), ``damping`` (viscous, N·m·s/rad) and
    ``friction`` (Coulomb, N·m; used by the MuJoCo export only).
    Per moving link k: ``masses``, ``coms`` (centre of mass in the link frame) and ``inertias``
    (3×3 rotational inertia about the centre of mass, in the link frame's axes).
    ``tip`` is the tip frame in link n's frame. ``welded`` names joints of the source model that were
    locked at zero and merged because they were off the path to the tip.
    """

    name: str
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]  # n + 1 names: the base first
    joint_types: np.ndarray
    axes: np.ndarray
    placements: np.ndarray
    masses: np.ndarray
    coms: np.ndarray
    inertias: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity_limits: np.ndarray
    effort_limits: np.ndarray
    armature: np.ndarray
    damping: np.ndarray
    friction: np.ndarray
    tip: np.ndarray
    tip_name: str = "tip"
    welded: tuple[str, ...] = ()
    source: str = ""
    # From a URDF: per body (0 the base, k the child of joint k) the URDF links merged into it, and the
    # visual meshes (:class:`Visual`) the MJCF writer draws.
    merged: tuple[tuple[str, ...], ...] = ()
    visuals: tuple = ()
    # From a URDF: every URDF link carried by the chain as (name, body, 4×4 pose in the body frame), body 0 the
    # base and k the child of joint k (recursions/frames.py reads it: the frames of any link).
    frames: tuple = ()
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def build(
        cls,
        *,
        name,
        joint_names,
        link_names,
        joint_types,
        axes,
        placements,
        masses,
        coms,
        inertias,
        lower=None,
        upper=None,
        velocity_limits=None,
        effort_limits=None,
        armature=None,
        damping=None,
        friction=None,
        tip=None,
        tip_name="tip",
        welded=(),
        source="",
        merged=(),
        visuals=(),
        frames=(),
    ) -> "SerialChain":
        """Construct and validate a chain; optional per-joint arrays default to no limit and zero."""
        n = len(joint_names)
        inf = np.full(n, np.inf)

        def opt(x, default):
            return default if x is None else x

        types = [JOINT_TYPES[t] if isinstance(t, str) and t in JOINT_TYPES else t for t in joint_types]
        for j, t in zip(joint_names, types):
            if t not in (REVOLUTE, PRISMATIC):
                raise SoarobotError(f"joint {j!r}: type {t!r} is not modelled (revolute or prismatic only)")
        return cls(
            name=str(name),
            joint_names=tuple(joint_names),
            link_names=tuple(link_names),
            joint_types=_frozen(types, np.int64),
            axes=_frozen(axes),
            placements=_frozen(placements),
            masses=_frozen(masses),
            coms=_frozen(coms),
            inertias=_frozen(inertias),
            lower=_frozen(opt(lower, -inf)),
            upper=_frozen(opt(upper, inf)),
            velocity_limits=_frozen(opt(velocity_limits, inf)),
            effort_limits=_frozen(opt(effort_limits, inf)),
            armature=_frozen(opt(armature, np.zeros(n))),
            damping=_frozen(opt(damping, np.zeros(n))),
            friction=_frozen(opt(friction, np.zeros(n))),
            tip=_frozen(np.eye(4) if tip is None else tip),
            tip_name=str(tip_name),
            welded=tuple(welded),
            source=str(source),
            merged=tuple(tuple(m) for m in merged),
            visuals=tuple(visuals),
            frames=tuple((str(f), int(b), _frozen(T)) for f, b, T in frames),
        )

    def __post_init__(self):
        self._validate()

    # -- validation -------------------------------------------------------------------------------------
    def _validate(self) -> None:
        n = self.dof
        shapes = {
            "joint_types": (n,),
            "axes": (n, 3),
            "placements": (n, 4, 4),
            "masses": (n,),
            "coms": (n, 3),
            "inertias": (n, 3, 3),
            "lower": (n,),
            "upper": (n,),
            "velocity_limits": (n,),
            "effort_limits": (n,),
            "armature": (n,),
            "damping": (n,),
            "friction": (n,),
            "tip": (4, 4),
        }
        check_arrays("chain", self, shapes)
        for key in ("axes", "placements", "masses", "coms", "inertias", "armature", "damping", "friction", "tip"):
            a = getattr(self, key)
            if not np.isfinite(a).all():
                k = int(np.flatnonzero(~np.isfinite(a.reshape(len(a), -1)).all(axis=1))[0]) if key != "tip" else 0
                raise SoarobotError(
                    f"chain {self.name!r}: {key} has a value that is not finite (at index {k}): {a[k] if key != 'tip' else a}"
                )
        for k, jn in enumerate(self.joint_names):
            check_axis(jn, self.axes[k])
            try:
                check_transform(self.placements[k], f"joint {jn!r} placement")
            except SoarobotError as e:
                raise SoarobotError(str(e)) from None
            if np.isnan(self.lower[k]) or np.isnan(self.upper[k]) or self.lower[k] > self.upper[k]:
                raise SoarobotError(
                    f"joint {jn!r}: position limits [{self.lower[k]}, {self.upper[k]}] are not an interval"
                )
            for key in ("velocity_limits", "effort_limits", "armature", "damping", "friction"):
                v = getattr(self, key)[k]
                if not v >= 0:
                    raise SoarobotError(f"joint {jn!r}: {key[:-1] if key.endswith('s') else key} must be ≥ 0, got {v}")
        check_transform(self.tip, f"tip frame {self.tip_name!r}")
        for key, values in (
            ("placement offset", self.placements[:, :3, 3]),
            ("centre of mass", self.coms),
            ("tip offset", self.tip[None, :3, 3]),
        ):
            far = np.abs(values).max(axis=1)
            if far.max() > MAX_LENGTH:
                k = int(np.argmax(far))
                name = self.tip_name if key == "tip offset" else self.link_names[k + 1]
                raise SoarobotError(
                    f"{key} of {name!r} is {values[k].tolist()} m, beyond the {MAX_LENGTH:g} m a robot can have"
                )
        for k in range(n):
            check_link_inertia(self.link_names[k + 1], self.masses[k], self.inertias[k])

    # -- derived quantities -----------------------------------------------------------------------------
    @property
    def dof(self) -> int:
        return len(self.joint_names)

    def __len__(self) -> int:
        return self.dof

    def __repr__(self) -> str:
        kinds = "".join("RP"[t] for t in self.joint_types)
        extra = f", welded={list(self.welded)}" if self.welded else ""
        return f"SerialChain({self.name!r}, dof={self.dof}, joints={kinds}, tip={self.tip_name!r}{extra})"

    def joint_type_name(self, k: int) -> str:
        return _TYPE_NAMES[int(self.joint_types[k])]

    def inertial_parameters(self) -> np.ndarray:
        """(n, 10) inertial parameters per link about the link frame, in Pinocchio's order
        ``[m, m·c, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]``."""
        out = np.empty((self.dof, 10))
        for k in range(self.dof):
            m, c = self.masses[k], self.coms[k]
            J = self.inertias[k] + m * (c @ c * np.eye(3) - np.outer(c, c))
            out[k] = [m, *(m * c), J[0, 0], J[0, 1], J[1, 1], J[0, 2], J[1, 2], J[2, 2]]
        return out

    @cached_property
    def kernel_data(self) -> tuple:
        """Contiguous arrays for the compiled recursions: types, axes, placements, m, m·c and the rotational
        inertia about the link origin (all in the link frame), armature, damping."""
        first = self.masses[:, None] * self.coms
        Jo = np.array(
            [
                self.inertias[k]
                + self.masses[k] * (self.coms[k] @ self.coms[k] * np.eye(3) - np.outer(self.coms[k], self.coms[k]))
                for k in range(self.dof)
            ]
        )
        arrays = (self.joint_types, self.axes, self.placements, self.masses, first, Jo, self.armature, self.damping)
        return tuple(np.ascontiguousarray(a) for a in arrays)

    # -- variants ---------------------------------------------------------------------------------------
    def replace(self, **changes) -> "SerialChain":
        """A copy with some fields changed (validated again)."""
        changes.setdefault("_cache", {})
        return dataclasses.replace(
            self,
            **{
                k: (_frozen(v, getattr(self, k).dtype) if isinstance(getattr(self, k), np.ndarray) else v)
                for k, v in changes.items()
            },
        )

    def scaled(self, factor) -> "SerialChain":
        """The same chain with every link's mass, first moment and rotational inertia multiplied by ``factor``
        (a scalar, or one factor per link): the same shape at another density, so torque stays linear in
        the masses (eq. 5.1). ``scaled(1.5)`` is the thesis's "masses presumed 1.5 times heavier"."""
        f = (
            np.broadcast_to(np.asarray(factor, dtype=np.float64), (self.dof,))
            if np.ndim(factor) == 0
            else np.asarray(factor, dtype=np.float64)
        )
        if f.shape != (self.dof,):
            raise SoarobotError(f"scaled: need a scalar or {self.dof} factors, got shape {f.shape}")
        for k, fk in enumerate(f):
            if not (np.isfinite(fk) and fk > 0):
                raise SoarobotError(
                    f"scaled: factor for link {self.link_names[k + 1]!r} must be a finite number > 0, got {fk}"
                )
        return self.replace(masses=self.masses * f, inertias=self.inertias * f[:, None, None])

    def own_copy(self) -> "SerialChain":
        """A new SerialChain object with this one's fields (read-only arrays and strings, so shared) and a cache of
        its own. It starts with what this one's holds of the singular-mass-matrix check (immutable, so shared)
        and of the kernels' link table (writable, so copied); scratch arrays and the other tables are built by
        each caller."""
        own = object.__new__(SerialChain)
        for f in dataclasses.fields(SerialChain):
            object.__setattr__(own, f.name, getattr(self, f.name))
        cache = {k: self._cache[k] for k in ("singular",) if k in self._cache}
        if "link_table" in self._cache:
            cache["link_table"] = self._cache["link_table"].copy()
        object.__setattr__(own, "_cache", cache)
        return own

    def with_masses(self, masses) -> "SerialChain":
        """The same chain with the link masses set to ``masses`` at the same density shape."""
        m = np.asarray(masses, dtype=np.float64)
        if m.shape != (self.dof,):
            raise SoarobotError(f"with_masses: need {self.dof} masses, got shape {m.shape}")
        for k in np.flatnonzero(self.masses == 0):
            raise SoarobotError(
                f"with_masses: link {self.link_names[k + 1]!r} has no mass, so it has no density shape to scale"
            )
        return self.scaled(m / self.masses)

    def singular_joint(self) -> str | None:
        """:func:`singular_joint` of this chain (cached)."""
        if "singular" not in self._cache:
            self._cache["singular"] = singular_joint(self)
        return self._cache["singular"]

    def check_nonsingular(self, what: str = "forward dynamics") -> None:
        """Raise, naming the joint, when the mass matrix is singular (:func:`singular_joint`): ``what``
        (forward dynamics, a simulation) needs 𝓜⁻¹. Inverse dynamics, 𝓜 and the Jacobian do not."""
        reason = self.singular_joint()
        if reason is not None:
            raise SoarobotError(f"chain {self.name!r}: {what} needs a regular mass matrix, but {reason}")

    # -- import -----------------------------------------------------------------------------------------
    @classmethod
    def from_urdf(
        cls,
        path,
        base_link: str | None = None,
        tip_link: str | None = None,
        *,
        strict: bool = False,
        lenient: bool = False,
        package_path=(),
        mesh_base=None,
    ) -> "SerialChain":
        """Read a fixed-base serial chain from a URDF file.

        Fixed joints are merged into their parent link (inertias combined in the parent frame, rotations
        included). Continuous joints are revolute joints without position limits. If the movable joints
        branch, ``tip_link`` picks the branch; joints off the path from ``base_link`` to ``tip_link`` are
        locked at zero and their links merged, and they are listed in ``chain.welded``. The tip frame is
        ``tip_link`` (default: the child link of the last movable joint).

        The inertias are those Pinocchio reads: a link without ``<inertial>`` weighs nothing, a zero-mass
        link keeps its rotational inertia, point masses and degenerate (rod) inertias are kept as they are.
        Plausibility is judged on the merged moving bodies: one :class:`~soarobot.foundation.errors.SoarobotWarning`
        per body whose principal moments break the triangle inequality (refused when ``strict``).
        Numbers that are not finite are refused wherever they stand. An impossible inertia (a negative mass
        or principal moment, an asymmetric matrix) is refused on a link that moves with the chain, unless
        ``lenient`` (negative principal moments are then clipped to 0, with a warning); on a link merged into
        the fixed base, or above ``base_link``, it is a warning naming the link, since the chain's dynamics
        do not depend on it. A joint whose parent is an undeclared ``world`` link hangs from a fixed root of
        that name. A lower position limit above the upper one is read as no limit, with a warning
        (pybullet's convention; refused when ``strict``). Meshes are looked for as
        :func:`soarobot.model.meshes.resolve_mesh` says (``package_path`` first for ``package://``); one that cannot
        be used is a warning, never a refusal; ``mesh_base`` is the file they are relative to (default: the
        URDF; a xacro file's expansion names the xacro file).
        """
        return _chain_from_urdf(
            path, base_link, tip_link, strict=strict, lenient=lenient, package_path=package_path, mesh_base=mesh_base
        )

    @classmethod
    def from_mjcf(cls, path, tip_link: str | None = None, *, lenient: bool = False) -> "SerialChain":
        """Read a fixed-base serial chain from an MJCF file through MuJoCo's compiled model
        (:func:`soarobot.model.mjcf_reader.mjcf_chain_arguments`): the masses and inertias MuJoCo simulates, including
        those it infers from geoms."""
        from .mjcf_reader import mjcf_chain_arguments

        return cls.build(**mjcf_chain_arguments(path, tip_link, lenient=lenient))


def _mass_matrix_numpy(chain: SerialChain, q: np.ndarray) -> np.ndarray:
    """𝓜(q) by composite rigid bodies in world axes, plain numpy: the structural check below must not depend
    on the compiled kernels (it runs before them, on any chain)."""
    from .spatial import exp3

    n = chain.dof
    T = np.eye(4)
    S = np.zeros((n, 6))
    inert = np.zeros((n, 6, 6))
    for k in range(n):
        T = T @ chain.placements[k]
        a_w, p = T[:3, :3] @ chain.axes[k], T[:3, 3].copy()
        S[k] = np.r_[0.0, 0.0, 0.0, a_w] if chain.joint_types[k] == PRISMATIC else np.r_[a_w, np.cross(p, a_w)]
        move = np.eye(4)
        if chain.joint_types[k] == PRISMATIC:
            move[:3, 3] = chain.axes[k] * q[k]
        else:
            move[:3, :3] = exp3(chain.axes[k] * q[k])
        T = T @ move
        m, R = chain.masses[k], T[:3, :3]
        c = T[:3, :3] @ chain.coms[k] + T[:3, 3]
        cx = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
        inert[k, :3, :3] = R @ chain.inertias[k] @ R.T + m * cx @ cx.T
        inert[k, :3, 3:] = m * cx
        inert[k, 3:, :3] = m * cx.T
        inert[k, 3:, 3:] = m * np.eye(3)
    composite = np.cumsum(inert[::-1], axis=0)[::-1]  # links k..n−1
    M = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            M[i, j] = M[j, i] = S[i] @ composite[j] @ S[j]
    return M + np.diag(chain.armature)


def singular_joint(chain: SerialChain) -> str | None:
    """Why the chain's mass matrix 𝓜 is singular, naming the joint, or None when it is regular.

    𝓜(q) is analytic in q, so a matrix singular at a random configuration is singular (almost) everywhere:
    it is tested at two seeded random configurations inside the joint ranges. The usual cause is a moving
    joint whose link and everything below carry no mass and no inertia about its axis, with no armature;
    that joint is named. Otherwise the joint with the largest share of 𝓜's null vector is named."""
    rng = np.random.default_rng(12345)
    # within the range, at most π either side of the range's point nearest 0: a one-sided range above π or
    # limits of 1e307 still give a finite interval and configurations the kinematics accept
    centre = np.clip(0.0, chain.lower, chain.upper)
    lo = np.maximum(chain.lower, centre - np.pi)
    hi = np.minimum(chain.upper, centre + np.pi)
    found = []
    for _ in range(2):
        M = _mass_matrix_numpy(chain, lo + (hi - lo) * rng.random(chain.dof))  # (hi − lo may be −0.0)
        d = np.diag(M).copy()
        scale = max(float(d.max()), 1e-300)
        empty = np.flatnonzero(d <= 1e-12 * scale)
        if empty.size:
            found.append(("empty", int(empty[0])))
            continue
        Dn = 1.0 / np.sqrt(d)
        w, V = np.linalg.eigh(Dn[:, None] * M * Dn[None, :])
        if w[0] > 1e-12 * w[-1]:
            return None
        found.append(("dependent", int(np.argmax(np.abs(V[:, 0])))))
    kind, k = found[0]
    joint = chain.joint_names[k]
    if kind == "empty":
        return (
            f"joint {joint!r} moves no mass: its link and every link below it carry no mass or inertia "
            "about its axis, and its armature is 0"
        )
    return f"the mass matrix is singular; joint {joint!r} moves no inertia of its own (its motion duplicates others')"


# ---------------------------------------------------------------------------------------------------------
# URDF import: reading (limits, encoding, names), path selection, fixed-link merging, building the chain
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Visual:
    """A mesh drawn on a body: ``body`` indexes ``chain.link_names`` (0 the base), ``pose`` is the mesh frame in
    the body frame, ``path`` the resolved file (None when it could not be found), ``uri`` as the URDF wrote it,
    ``scale`` per axis, ``link`` the URDF link it came from and ``kind`` "visual" or "collision"."""

    body: int
    uri: str
    path: str | None
    pose: np.ndarray
    scale: tuple
    link: str
    kind: str = "visual"
    rgba: tuple | None = None


@dataclass
class _Link:
    name: str
    mass: float
    com: np.ndarray  # in the link frame
    inertia: np.ndarray  # about the COM, in the link frame's axes
    meshes: list  # (kind, uri, pose in the link frame, scale, rgba)
    problem: str = ""  # why its inertia is impossible, judged where the link stands


@dataclass
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float
    velocity: float
    effort: float
    damping: float
    friction: float
    mimic: bool


@dataclass
class UrdfTree:
    """A URDF read into plain numbers: links (inertials rotated into the link axes), joints, the tree."""

    path: str
    name: str
    links: dict
    joints: list
    children: dict
    parent_joint: dict
    root: str
    undeclared_world: bool = False


def _read_urdf_root(path):
    """Read a URDF file and check it is plain, UTF-8, well-formed XML with a <robot> root, within the limits;
    returns its bytes and the parsed root element.

    Refused: files over MAX_URDF_BYTES, text that is not UTF-8 (UTF-16/32, a byte-order mark other than
    UTF-8's, or another declared encoding; the DOCTYPE check below reads the decoded text, so no encoding
    hides one), any DOCTYPE or entity (so nothing is ever expanded or fetched), malformed XML, more than
    MAX_LINKS links or joints.
    """
    import re

    from lxml import etree

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise SoarobotError(f"URDF file not found: {path}")
    size = os.path.getsize(path)
    if size > MAX_URDF_BYTES:
        raise SoarobotError(f"URDF {path} is {size} bytes, more than the {MAX_URDF_BYTES} accepted")
    with open(path, "rb") as f:
        data = f.read(MAX_URDF_BYTES + 1)
    for bom, enc in (
        (b"\xff\xfe\x00\x00", "UTF-32"),
        (b"\x00\x00\xfe\xff", "UTF-32"),
        (b"\xff\xfe", "UTF-16"),
        (b"\xfe\xff", "UTF-16"),
    ):
        if data.startswith(bom):
            raise SoarobotError(f"URDF {path} is {enc} text; only UTF-8 is accepted")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise SoarobotError(f"URDF {path} is not UTF-8 text (byte {e.start}); only UTF-8 is accepted") from None
    if "\x00" in text:
        raise SoarobotError(f"URDF {path} contains NUL characters (UTF-16 or UTF-32 text?); only UTF-8 is accepted")
    decl = re.match(r"\s*<\?xml[^>]*?encoding\s*=\s*[\"']([^\"']+)[\"']", text)
    if decl and decl.group(1).strip().lower().replace("_", "-") not in ("utf-8", "utf8", "us-ascii", "ascii"):
        raise SoarobotError(f"URDF {path} declares encoding {decl.group(1)!r}; only UTF-8 is accepted")
    # Comments may mention a DOCTYPE (a ROS URDF's header note); markup outside them may not. The parsed tree is
    # checked again below, so no way of hiding a declaration from this regular expression gets one in.
    markup = re.sub(r"<!--.*?-->", "", text, flags=re.S).upper()
    if "<!DOCTYPE" in markup or "<!ENTITY" in markup:
        raise SoarobotError(f"URDF {path} declares a DOCTYPE or entities, which are not accepted")
    parser = etree.XMLParser(
        resolve_entities=False,
        no_network=True,
        load_dtd=False,
        dtd_validation=False,
        huge_tree=False,
        remove_comments=True,
        remove_pis=True,
    )
    # The leading XML declaration has done its work (the encoding is checked above). It is dropped, with
    # blank lines before it: Pinocchio's parser (TinyXML2) reads both, and pybullet_data's files declare
    # version "0.0" or start with blank lines, which libxml2 refuses. A declaration after other markup
    # stays and is refused as malformed, as Pinocchio refuses it.
    text = re.sub(r"\A(\ufeff)?\s*<\?xml\s[^>]*?\?>", "", text, count=1)
    try:
        root = etree.fromstring(text.encode("utf-8"), parser=parser)
    except etree.XMLSyntaxError as e:
        raise SoarobotError(f"URDF {path} is not well-formed XML: {e}") from None
    info = root.getroottree().docinfo
    if info.doctype or info.internalDTD is not None:
        raise SoarobotError(f"URDF {path} declares a DOCTYPE or entities, which are not accepted")
    if root.tag != "robot":
        raise SoarobotError(f"URDF {path}: root element is <{root.tag}>, expected <robot>")
    for tag in ("link", "joint"):
        count = sum(1 for _ in root.iterchildren(tag))
        if count > MAX_LINKS:
            raise SoarobotError(f"URDF {path} has {count} {tag}s, more than the {MAX_LINKS} accepted")
    return data, root


def _floats(text, what: str, path: str, count: int, default=None) -> np.ndarray:
    """A URDF attribute of ``count`` space-separated numbers (finite), or ``default`` when absent."""
    if text is None:
        if default is None:
            raise SoarobotError(f"URDF {path}: {what} is missing")
        return np.array(default, dtype=np.float64)
    parts = text.split()
    try:
        a = np.array([float(x) for x in parts], dtype=np.float64)
    except ValueError:
        raise SoarobotError(f"URDF {path}: {what} is not a number: {text!r}") from None
    if a.size != count:
        raise SoarobotError(f"URDF {path}: {what} must be {count} number{'s' if count > 1 else ''}, got {text!r}")
    if not np.isfinite(a).all():
        raise SoarobotError(f"URDF {path}: {what} is not finite: {text!r}")
    return a


def _origin(el, what: str, path: str) -> np.ndarray:
    from .spatial import rpy_to_matrix

    T = np.eye(4)
    if el is not None:
        T[:3, 3] = _floats(el.get("xyz"), f"{what} origin xyz", path, 3, [0, 0, 0])
        T[:3, :3] = rpy_to_matrix(_floats(el.get("rpy"), f"{what} origin rpy", path, 3, [0, 0, 0]))
    return T


def _name(el, what: str, path: str) -> str:
    name = el.get("name")
    if name is None or not name.strip():
        raise SoarobotError(f"URDF {path}: a {what} has an empty name")
    if any(ord(ch) < 32 for ch in name):
        raise SoarobotError(f"URDF {path}: {what} name {name!r} contains control characters")
    return name


def parse_urdf(path) -> UrdfTree:
    """Read a URDF into a :class:`UrdfTree`: every number checked (finite, masses ≥ 0, physical inertias,
    wherever the link stands), names unique and non-empty, one tree with one root, the stated limits."""
    path = os.fspath(path)
    _, root = _read_urdf_root(path)
    # Named materials declared at the robot level, which visuals may refer to by name
    colors = {}
    for m in root.iterchildren("material"):
        color = m.find("color")
        if m.get("name") and color is not None:
            colors[m.get("name")] = tuple(
                _floats(color.get("rgba"), f"material {m.get('name')!r} color", path, 4, [0.7, 0.7, 0.7, 1])
            )
    links: dict[str, _Link] = {}
    for el in root.iterchildren("link"):
        name = _name(el, "link", path)
        if name in links:
            raise SoarobotError(f"URDF {path}: link {name!r} is declared twice")
        mass, com, inertia, problem = _urdf_inertial(el, name, path)
        links[name] = _Link(name, mass, com, inertia, _urdf_meshes(el, name, path, colors), problem)
    joints, seen = [], set()
    for el in root.iterchildren("joint"):
        name = _name(el, "joint", path)
        if name in seen:
            raise SoarobotError(f"URDF {path}: joint {name!r} is declared twice")
        seen.add(name)
        joints.append(_urdf_joint(el, name, path))
    return _tree(path, root.get("name") or "", links, joints)


def _urdf_inertial(el, name: str, path: str) -> tuple:
    """(mass, centre of mass, inertia about it in the link frame, the problem of an impossible inertia or "")
    of the URDF link element ``el``; the problem is judged where the link stands (build_chain)."""
    mass, com, inertia, problem = 0.0, np.zeros(3), np.zeros((3, 3)), ""
    inert = el.find("inertial")
    if inert is not None:
        m_el, i_el = inert.find("mass"), inert.find("inertia")
        mass = float(_floats(m_el.get("value") if m_el is not None else None, f"link {name!r} mass", path, 1, [0.0])[0])
        I = np.zeros((3, 3))
        if i_el is not None:
            v = {
                k: float(_floats(i_el.get(k), f"link {name!r} inertia {k}", path, 1, [0.0])[0])
                for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
            }
            I = np.array(
                [[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]]
            )
        T = _origin(inert.find("origin"), f"link {name!r} inertial", path)
        try:
            check_link_inertia(name, mass, I)
        except SoarobotError as e:  # judged where the link stands (build_chain)
            problem = str(e)
        com, inertia = T[:3, 3], T[:3, :3] @ I @ T[:3, :3].T
    return mass, com, inertia, problem


def _urdf_meshes(el, name: str, path: str, colors: dict) -> list:
    """(kind, uri, origin, scale, rgba) of each visual and collision mesh of the URDF link element ``el``."""
    meshes = []
    for kind in ("visual", "collision"):
        for v_el in el.iterchildren(kind):
            mesh = v_el.find("geometry/mesh")
            if mesh is None:
                continue
            uri = mesh.get("filename") or ""
            try:
                scale = tuple(_floats(mesh.get("scale"), f"link {name!r} mesh scale", path, 3, [1, 1, 1]))
            except SoarobotError as e:
                # drawing only (Pinocchio reads pybullet_data's racecar with scale "1 1 1 1"): warn, skip
                warnings.warn(f"{e}; {kind} mesh {uri!r} is not drawn", SoarobotWarning, stacklevel=4)
                continue
            color, material = v_el.find("material/color"), v_el.find("material")
            rgba = (
                tuple(_floats(color.get("rgba"), f"link {name!r} color", path, 4, [0.7, 0.7, 0.7, 1]))
                if color is not None
                else colors.get(material.get("name") if material is not None else None)
            )
            meshes.append((kind, uri, _origin(v_el.find("origin"), f"link {name!r} {kind}", path), scale, rgba))
    return meshes


def _urdf_joint(el, name: str, path: str) -> "_Joint":
    """The URDF joint element ``el`` read and checked: type, ends, origin, axis, limits, dynamics, mimic."""
    jtype = el.get("type") or ""
    ends = []
    for end in ("parent", "child"):
        e = el.find(end)
        if e is None or not (e.get("link") or "").strip():
            raise SoarobotError(f"URDF {path}: joint {name!r} has no {end} link")
        ends.append(e.get("link"))
    what = f"joint {name!r}"
    lim, dyn = el.find("limit"), el.find("dynamics")
    lower = upper = None
    velocity = effort = 0.0
    if lim is not None:
        if lim.get("lower") is not None or lim.get("upper") is not None:
            lower = float(_floats(lim.get("lower"), f"{what} lower limit", path, 1, [0.0])[0])
            upper = float(_floats(lim.get("upper"), f"{what} upper limit", path, 1, [0.0])[0])
        velocity = float(_floats(lim.get("velocity"), f"{what} velocity limit", path, 1, [0.0])[0])
        effort = float(_floats(lim.get("effort"), f"{what} effort limit", path, 1, [0.0])[0])
    damping = friction = 0.0
    if dyn is not None:
        damping = float(_floats(dyn.get("damping"), f"{what} damping", path, 1, [0.0])[0])
        friction = float(_floats(dyn.get("friction"), f"{what} friction", path, 1, [0.0])[0])
    ax = el.find("axis")
    axis = _floats(ax.get("xyz") if ax is not None else None, f"{what} axis", path, 3, [1.0, 0.0, 0.0])
    return _Joint(
        name,
        jtype,
        ends[0],
        ends[1],
        _origin(el.find("origin"), what, path),
        axis,
        -np.inf if lower is None else lower,
        np.inf if upper is None else upper,
        velocity,
        effort,
        damping,
        friction,
        el.find("mimic") is not None,
    )


def _tree(path, name, links, joints) -> UrdfTree:
    """Link the joints into a tree; an undeclared ``world`` parent becomes the fixed root."""
    undeclared_world = False
    if "world" not in links and any(j.parent == "world" for j in joints):
        links["world"] = _Link("world", 0.0, np.zeros(3), np.zeros((3, 3)), [])
        undeclared_world = True
    children: dict[str, list] = {n: [] for n in links}
    parent_joint = {}
    for j in joints:
        for end in (j.parent, j.child):
            if end not in links:
                raise SoarobotError(f"URDF {path}: joint {j.name!r} refers to a link {end!r} that does not exist")
        if j.child in parent_joint:
            raise SoarobotError(f"URDF {path}: link {j.child!r} is the child of two joints")
        children[j.parent].append(j)
        parent_joint[j.child] = j
    if "world" in parent_joint:
        raise SoarobotError(
            f"URDF {path}: link 'world' is the child of joint {parent_joint['world'].name!r}; "
            "'world' names the fixed ground and can only be the root"
        )
    roots = [n for n in links if n not in parent_joint]
    if not links:
        raise SoarobotError(f"URDF {path}: has no links")
    if len(roots) != 1:
        raise SoarobotError(
            f"URDF {path}: expected one root link, found {roots[:10]}"
            + (" (the joints form a loop)" if not roots else "")
        )
    # Depth of every link, iteratively (a long fixed tail must not recurse); a link never reached lies on a loop.
    depth, stack = {roots[0]: 0}, [roots[0]]
    while stack:
        link = stack.pop()
        for j in children[link]:
            depth[j.child] = depth[link] + 1
            if depth[j.child] > MAX_DEPTH:
                raise SoarobotError(
                    f"URDF {path}: link {j.child!r} is {depth[j.child]} joints below the root, "
                    f"more than the {MAX_DEPTH} accepted"
                )
            stack.append(j.child)
    if len(depth) != len(links):
        loop = sorted(set(links) - set(depth))[:5]
        raise SoarobotError(f"URDF {path}: links {loop} are not connected to the root {roots[0]!r} (a loop?)")
    return UrdfTree(path, name, links, joints, children, parent_joint, roots[0], undeclared_world)


def _movable(j: _Joint) -> bool:
    return j.type != "fixed"


def _leaves(tree: UrdfTree, link: str) -> list[str]:
    """The leaf links below ``link`` (iteratively)."""
    out, stack = [], [link]
    while stack:
        l = stack.pop()
        kids = tree.children[l]
        if not kids and l != link:
            out.append(l)
        stack.extend(j.child for j in reversed(kids))
    return out


def select_path(tree: UrdfTree, base_link=None, tip_link=None) -> tuple[str, str, list]:
    """The base, the tip and the joints between them. Without ``tip_link``, the movable joints are followed from
    the base until none is left below (a branch with movable joints on two sides must be chosen); the tip is
    then the child of the last movable joint."""
    path = tree.path
    links, children, parent_joint = tree.links, tree.children, tree.parent_joint
    if base_link is None:
        base_link = tree.root
    elif base_link not in links:
        raise SoarobotError(f"URDF {path}: base_link {base_link!r} is not a link (links: {sorted(links)[:20]})")
    # Which links have a movable joint somewhere below (bottom-up, without recursion).
    order, stack = [], [base_link]
    while stack:
        l = stack.pop()
        order.append(l)
        stack.extend(j.child for j in children[l])
    moving_below = {}
    for l in reversed(order):
        moving_below[l] = any(_movable(j) or moving_below[j.child] for j in children[l])
    if tip_link is None:
        link = base_link
        while True:
            nxt = [j for j in children[link] if _movable(j) or moving_below[j.child]]
            if not nxt:
                break
            if len(nxt) > 1:
                raise SoarobotError(
                    f"URDF {path}: the chain branches at link {link!r}; pass tip_link, one of "
                    f"{sorted(_leaves(tree, link))}"
                )
            link = nxt[0].child
        while link != base_link and not _movable(parent_joint[link]):
            link = parent_joint[link].parent
        tip_link = link
    if tip_link not in links:
        raise SoarobotError(f"URDF {path}: tip_link {tip_link!r} is not a link (links: {sorted(links)[:20]})")
    joints, link = [], tip_link
    while link != base_link:
        if link not in parent_joint:
            raise SoarobotError(f"URDF {path}: tip_link {tip_link!r} is not below base_link {base_link!r}")
        joints.append(parent_joint[link])
        link = parent_joint[link].parent
    joints.reverse()
    for j in joints:
        if j.type not in ("fixed", "revolute", "continuous", "prismatic"):
            raise SoarobotError(
                f"URDF {path}: joint {j.name!r} is of type {j.type!r}, which is not modelled "
                "(revolute, continuous, prismatic and fixed only)"
            )
        if j.mimic:
            raise SoarobotError(
                f"URDF {path}: joint {j.name!r} on the chain mimics another joint; mimic joints "
                "are not modelled (choose a tip_link whose path has none)"
            )
    if not any(_movable(j) for j in joints):
        raise SoarobotError(f"URDF {path}: no movable joint between {base_link!r} and {tip_link!r}")
    return base_link, tip_link, joints


def merge_fixed_links(tree: UrdfTree, base_link: str, path_joints: list) -> dict:
    """Group the links into the bodies the dynamics sees. Body 0 is the base and everything rigidly fixed to
    it; body k the child of the k-th movable joint on the path, with its fixed descendants on the path up to
    the next movable joint and every branch off the path (movable joints off the path are locked at zero,
    "welded"). Returns the bodies (:class:`Body`), the URDF links merged into each, the meshes on each (in
    the body frame), the welded joints and the tip frame in the last body's frame."""
    on_path = {j.name for j in path_joints}
    owner = {base_link: (0, np.eye(4))}  # link -> (body, pose in the body frame)
    T_acc, body = np.eye(4), 0
    for j in path_joints:
        T_acc = T_acc @ j.origin
        if _movable(j):
            body, T_acc = body + 1, np.eye(4)
        owner[j.child] = (body, T_acc)
    tip = T_acc
    n = body
    bodies = [Body() for _ in range(n + 1)]
    merged: list[list[str]] = [[] for _ in range(n + 1)]
    meshes: list[list] = [[] for _ in range(n + 1)]
    welded: list[str] = []
    frames: list = []
    # Depth-first from the path links into everything hanging off them, with an explicit stack. Absurd
    # magnitudes (1e308) overflow here; the merged bodies are then refused as not finite in build_chain.
    stack = [(link, b, T) for link, (b, T) in owner.items()]
    stack.reverse()
    with np.errstate(over="ignore", invalid="ignore"):
        while stack:
            link_name, b, T = stack.pop()
            link = tree.links[link_name]
            R = T[:3, :3]
            bodies[b].add(link.mass, R @ link.com + T[:3, 3], R @ link.inertia @ R.T)
            merged[b].append(link_name)
            frames.append((link_name, b, T))
            meshes[b].extend(
                (kind, uri, T @ pose, scale, rgba, link_name) for kind, uri, pose, scale, rgba in link.meshes
            )
            for j in tree.children[link_name]:
                if j.name in on_path:
                    continue
                if _movable(j):
                    welded.append(j.name)
                stack.append((j.child, b, T @ j.origin))
    return {"bodies": bodies, "merged": merged, "meshes": meshes, "welded": welded, "tip": tip, "frames": frames}


def _chain_from_urdf(
    path, base_link, tip_link, *, strict: bool = False, lenient: bool = False, package_path=(), mesh_base=None
) -> SerialChain:
    tree = parse_urdf(path)
    base_link, tip_link, path_joints = select_path(tree, base_link, tip_link)
    groups = merge_fixed_links(tree, base_link, path_joints)
    return build_chain(
        tree,
        base_link,
        tip_link,
        path_joints,
        groups,
        strict=strict,
        lenient=lenient,
        package_path=package_path,
        mesh_base=mesh_base,
    )


def _judge_bodies(tree: UrdfTree, link_names: list, groups: dict, *, strict: bool, lenient: bool) -> list:
    """The merged bodies' inertias as the chain carries them. A link with an impossible inertia: a warning
    naming it when it is fixed to the base or not on the chain (the chain's dynamics do not depend on it),
    refused on a moving body unless ``lenient``. A moving body breaking A + B ≥ C: a warning (refused when
    ``strict``)."""
    path, bodies = tree.path, groups["bodies"]
    in_base = set(groups["merged"][0])
    carried = {l for m in groups["merged"][1:] for l in m}
    for name, link in tree.links.items():
        if link.problem and name not in carried:
            where = "is fixed to the base" if name in in_base else "is not on the chain"
            warnings.warn(
                f"URDF {path}: {link.problem}; the link {where}, so the chain's dynamics do not depend on it",
                SoarobotWarning,
                stacklevel=5,
            )
    inertias = []
    for k, b in enumerate(bodies[1:], start=1):
        where = (
            link_names[k]
            if len(groups["merged"][k]) == 1
            else f"{link_names[k]} (merged with {', '.join(groups['merged'][k][1:])})"
        )
        bad = [tree.links[l].problem for l in groups["merged"][k] if tree.links[l].problem]
        try:
            if bad:
                raise SoarobotError(bad[0])
            msg = check_link_inertia(where, b.mass, b.inertia, strict=strict)
        except SoarobotError as e:
            if not lenient or not np.isfinite(b.inertia).all() or b.mass < 0:
                raise SoarobotError(f"URDF {path}: {e}" + ("" if lenient else " (--lenient accepts it)")) from None
            eig, V = np.linalg.eigh((b.inertia + b.inertia.T) / 2)
            b.inertia = V @ np.diag(np.maximum(eig, 0.0)) @ V.T
            msg = f"{e}; accepted with --lenient, negative principal moments clipped to 0 on body {where!r}"
        if msg is not None:
            warnings.warn(f"URDF {path}: {msg}", SoarobotWarning, stacklevel=5)
        inertias.append(b.inertia)
    return inertias


def _visuals(tree: UrdfTree, groups: dict, package_path, mesh_base=None) -> list:
    """The meshes of the bodies, resolved; one warning per kind of problem (:func:`soarobot.model.meshes.mesh_warnings`)."""
    from .meshes import mesh_warnings, resolve_mesh

    visuals, problems = [], {"missing": [], "outside": [], "scheme": []}
    for k, items in enumerate(groups["meshes"]):
        for kind, uri, pose, scale, rgba, link in items:
            found, problem, looked = resolve_mesh(mesh_base or tree.path, uri, package_path)
            if problem:
                problems[problem].append((uri, looked))
            visuals.append(Visual(body=k, uri=uri, path=found, pose=pose, scale=scale, link=link, kind=kind, rgba=rgba))
    for msg in mesh_warnings(mesh_base or tree.path, problems):
        warnings.warn(msg, SoarobotWarning, stacklevel=5)
    return visuals


def build_chain(
    tree: UrdfTree,
    base_link: str,
    tip_link: str,
    path_joints: list,
    groups: dict,
    *,
    strict: bool = False,
    lenient: bool = False,
    package_path=(),
    mesh_base=None,
) -> SerialChain:
    """The SerialChain of the merged bodies: joint data from the path's movable joints, inertias from the
    bodies (judged by :func:`_judge_bodies`), meshes resolved (:func:`_visuals`)."""
    path = tree.path
    movable = [j for j in path_joints if _movable(j)]
    placements, T_acc = [], np.eye(4)
    for j in path_joints:
        T_acc = T_acc @ j.origin
        if _movable(j):
            placements.append(T_acc)
            T_acc = np.eye(4)
    axes = []
    for j in movable:
        nrm = np.linalg.norm(j.axis)
        if not nrm > 0:
            raise SoarobotError(f"URDF {path}: joint {j.name!r} has a zero axis")
        if abs(nrm - 1.0) > 1e-6:
            raise SoarobotError(f"URDF {path}: joint {j.name!r} axis {j.axis.tolist()} is not a unit vector")
        axes.append(j.axis / nrm)
    link_names = [base_link] + [j.child for j in movable]
    lower = [-np.inf if j.type == "continuous" else j.lower for j in movable]
    upper = [np.inf if j.type == "continuous" else j.upper for j in movable]
    for k, j in enumerate(movable):
        if lower[k] > upper[k]:
            # pybullet's convention (its cube_no_rotation.urdf): a lower limit above the upper one means none
            msg = (
                f"URDF {path}: joint {j.name!r} has lower limit {lower[k]:g} above upper limit {upper[k]:g}; "
                "read as no position limit (pybullet's convention)"
            )
            if strict:
                raise SoarobotError(msg + " (refused in strict mode)")
            warnings.warn(msg, SoarobotWarning, stacklevel=4)
            lower[k], upper[k] = -np.inf, np.inf
    bodies = groups["bodies"]
    inertias = _judge_bodies(tree, link_names, groups, strict=strict, lenient=lenient)
    visuals = _visuals(tree, groups, package_path, mesh_base)
    name = tree.name or os.path.splitext(os.path.basename(path))[0]
    moving = bodies[1:]
    return SerialChain.build(
        name=name,
        joint_names=[j.name for j in movable],
        link_names=link_names,
        joint_types=[PRISMATIC if j.type == "prismatic" else REVOLUTE for j in movable],
        axes=axes,
        placements=placements,
        masses=[b.mass for b in moving],
        coms=[b.com for b in moving],
        inertias=inertias,
        lower=lower,
        upper=upper,
        # URDF has no "no limit": 0 (or an absent attribute) stands for it
        velocity_limits=[j.velocity if j.velocity else np.inf for j in movable],
        effort_limits=[j.effort if j.effort else np.inf for j in movable],
        damping=[j.damping for j in movable],
        friction=[j.friction for j in movable],
        tip=groups["tip"],
        tip_name=tip_link,
        welded=groups["welded"],
        source=os.path.abspath(path),
        merged=groups["merged"],
        visuals=visuals,
        frames=groups.get("frames", ()),
    )
