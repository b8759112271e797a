"""SerialChain: the immutable description of a fixed-base serial manipulator, its URDF import and validation.

Frames follow URDF: joint k sits at ``placements[k]`` in the frame of link k−1 (link 0 is the base),
its axis is given in its own frame, and link k's frame is the joint frame moved by ``q[k]`` along or
about that axis. So link k's origin lies on joint k's axis, as SOA assumes (thesis fig. 3.1).

Inertial parameters of a link in Pinocchio's order, about the link frame's origin and in its axes:
``[m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` (:meth:`SerialChain.inertial_parameters`).
"""

from __future__ import annotations

import dataclasses
import io
import os
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .errors import SoarobotError
from .spatial import check_transform

REVOLUTE, PRISMATIC = 0, 1
JOINT_TYPES = {"revolute": REVOLUTE, "prismatic": PRISMATIC}
_TYPE_NAMES = {v: k for k, v in JOINT_TYPES.items()}

# A URDF larger than this is refused before it is parsed (the largest arm URDFs are a few hundred kB).
MAX_URDF_BYTES = 20 * 1024 * 1024
# A moving link lighter (kg) or with a principal moment smaller (kg·m²) than this cannot be simulated: its mass
# matrix is numerically singular and MuJoCo refuses bodies under 1e-15. Real links are far above it (the
# smallest moment of the arms in the tests is 3e-6).
MIN_LINK_INERTIA = 1e-12
# Above these a model is no robot and its dynamics would overflow: lengths (link offsets, centres of mass) in m,
# link masses in kg, rotational inertias in kg·m². The largest industrial arms are a few metres and tonnes.
MAX_LENGTH = 1e4
MAX_MASS = 1e8
MAX_INERTIA = MAX_MASS * MAX_LENGTH**2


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
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def build(cls, *, name, joint_names, link_names, joint_types, axes, placements, masses, coms, inertias,
              lower=None, upper=None, velocity_limits=None, effort_limits=None, armature=None, damping=None,
              friction=None, tip=None, tip_name="tip", welded=(), source="") -> "SerialChain":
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
            name=str(name), joint_names=tuple(joint_names), link_names=tuple(link_names),
            joint_types=_frozen(types, np.int64), axes=_frozen(axes), placements=_frozen(placements),
            masses=_frozen(masses), coms=_frozen(coms), inertias=_frozen(inertias),
            lower=_frozen(opt(lower, -inf)), upper=_frozen(opt(upper, inf)),
            velocity_limits=_frozen(opt(velocity_limits, inf)), effort_limits=_frozen(opt(effort_limits, inf)),
            armature=_frozen(opt(armature, np.zeros(n))), damping=_frozen(opt(damping, np.zeros(n))),
            friction=_frozen(opt(friction, np.zeros(n))), tip=_frozen(np.eye(4) if tip is None else tip),
            tip_name=str(tip_name), welded=tuple(welded), source=str(source),
        )

    def __post_init__(self):
        self._validate()

    # -- validation -------------------------------------------------------------------------------------
    def _validate(self) -> None:
        n = self.dof
        if n == 0:
            raise SoarobotError(f"chain {self.name!r} has no moving joints")
        if len(self.link_names) != n + 1:
            raise SoarobotError(f"chain {self.name!r}: {n} joints need {n + 1} link names, got {len(self.link_names)}")
        shapes = {"joint_types": (n,), "axes": (n, 3), "placements": (n, 4, 4), "masses": (n,), "coms": (n, 3),
                  "inertias": (n, 3, 3), "lower": (n,), "upper": (n,), "velocity_limits": (n,),
                  "effort_limits": (n,), "armature": (n,), "damping": (n,), "friction": (n,), "tip": (4, 4)}
        for key, shape in shapes.items():
            if getattr(self, key).shape != shape:
                raise SoarobotError(f"chain {self.name!r}: {key} must have shape {shape}, got {getattr(self, key).shape}")
        for key in ("axes", "placements", "masses", "coms", "inertias", "armature", "damping", "friction", "tip"):
            a = getattr(self, key)
            if not np.isfinite(a).all():
                k = int(np.flatnonzero(~np.isfinite(a.reshape(len(a), -1)).all(axis=1))[0]) if a.ndim > 1 and key != "tip" else 0
                raise SoarobotError(f"chain {self.name!r}: {key} has a value that is not finite (at index {k}): {a[k] if key != 'tip' else a}")
        for k, jn in enumerate(self.joint_names):
            norm = float(np.linalg.norm(self.axes[k]))
            if abs(norm - 1.0) > 1e-9:
                raise SoarobotError(f"joint {jn!r}: axis {self.axes[k].tolist()} is not a unit vector (norm {norm:.12g})")
            try:
                check_transform(self.placements[k], f"joint {jn!r} placement")
            except SoarobotError as e:
                raise SoarobotError(str(e)) from None
            if np.isnan(self.lower[k]) or np.isnan(self.upper[k]) or self.lower[k] > self.upper[k]:
                raise SoarobotError(f"joint {jn!r}: position limits [{self.lower[k]}, {self.upper[k]}] are not an interval")
            for key in ("velocity_limits", "effort_limits", "armature", "damping", "friction"):
                v = getattr(self, key)[k]
                if not v >= 0:
                    raise SoarobotError(f"joint {jn!r}: {key[:-1] if key.endswith('s') else key} must be ≥ 0, got {v}")
        check_transform(self.tip, f"tip frame {self.tip_name!r}")
        for key, values in (("placement offset", self.placements[:, :3, 3]), ("centre of mass", self.coms),
                            ("tip offset", self.tip[None, :3, 3])):
            far = np.abs(values).max(axis=1)
            if far.max() > MAX_LENGTH:
                k = int(np.argmax(far))
                name = self.tip_name if key == "tip offset" else self.link_names[k + 1]
                raise SoarobotError(f"{key} of {name!r} is {values[k].tolist()} m, beyond the {MAX_LENGTH:g} m a robot can have")
        for k in range(n):
            check_link_inertia(self.link_names[k + 1], self.masses[k], self.inertias[k], floor=MIN_LINK_INERTIA)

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
        Jo = np.array([self.inertias[k] + self.masses[k] * (self.coms[k] @ self.coms[k] * np.eye(3)
                       - np.outer(self.coms[k], self.coms[k])) for k in range(self.dof)])
        arrays = (self.joint_types, self.axes, self.placements, self.masses, first, Jo, self.armature, self.damping)
        return tuple(np.ascontiguousarray(a) for a in arrays)

    # -- variants ---------------------------------------------------------------------------------------
    def replace(self, **changes) -> "SerialChain":
        """A copy with some fields changed (validated again)."""
        changes.setdefault("_cache", {})
        return dataclasses.replace(self, **{k: (_frozen(v, getattr(self, k).dtype) if isinstance(getattr(self, k), np.ndarray) else v)
                                            for k, v in changes.items()})

    def scaled(self, factor) -> "SerialChain":
        """The same chain with every link's mass, first moment and rotational inertia multiplied by ``factor``
        (a scalar, or one factor per link): the same shape at another density, so torque stays linear in
        the masses (eq. 5.1). ``scaled(1.5)`` is the thesis's "masses presumed 1.5 times heavier"."""
        f = np.broadcast_to(np.asarray(factor, dtype=np.float64), (self.dof,)) if np.ndim(factor) == 0 \
            else np.asarray(factor, dtype=np.float64)
        if f.shape != (self.dof,):
            raise SoarobotError(f"scaled: need a scalar or {self.dof} factors, got shape {f.shape}")
        for k, fk in enumerate(f):
            if not (np.isfinite(fk) and fk > 0):
                raise SoarobotError(f"scaled: factor for link {self.link_names[k + 1]!r} must be a finite number > 0, got {fk}")
        return self.replace(masses=self.masses * f, inertias=self.inertias * f[:, None, None])

    def with_masses(self, masses) -> "SerialChain":
        """The same chain with the link masses set to ``masses`` at the same density shape."""
        m = np.asarray(masses, dtype=np.float64)
        if m.shape != (self.dof,):
            raise SoarobotError(f"with_masses: need {self.dof} masses, got shape {m.shape}")
        return self.scaled(m / self.masses)

    # -- import -----------------------------------------------------------------------------------------
    @classmethod
    def from_urdf(cls, path, base_link: str | None = None, tip_link: str | None = None) -> "SerialChain":
        """Read a fixed-base serial chain from a URDF file.

        Fixed joints are merged into their parent link (inertias combined in the parent frame, rotations
        included). Continuous joints are revolute joints without position limits. If the movable joints
        branch, ``tip_link`` picks the branch; joints off the path from ``base_link`` to ``tip_link`` are
        locked at zero and their links merged, and they are listed in ``chain.welded``. The tip frame is
        ``tip_link`` (default: the child link of the last movable joint).
        """
        return _chain_from_urdf(path, base_link, tip_link)


def check_link_inertia(link: str, mass: float, inertia: np.ndarray, floor: float = 0.0) -> None:
    """Raise unless the link has positive mass and a symmetric, positive-definite rotational inertia about
    its centre of mass whose principal moments satisfy the triangle inequality (A + B ≥ C); with ``floor``,
    also unless the mass and every principal moment are at least ``floor``."""
    if not (np.isfinite(mass) and mass > 0):
        raise SoarobotError(f"link {link!r}: mass must be > 0, got {mass}")
    if mass > MAX_MASS:
        raise SoarobotError(f"link {link!r}: mass {mass} kg is beyond the {MAX_MASS:g} kg a robot link can have")
    I = np.asarray(inertia, dtype=np.float64)
    if I.shape != (3, 3) or not np.isfinite(I).all():
        raise SoarobotError(f"link {link!r}: inertia must be a finite 3×3 matrix, got {I.tolist()}")
    if np.abs(I).max() > MAX_INERTIA:
        raise SoarobotError(f"link {link!r}: inertia {I.tolist()} is beyond the {MAX_INERTIA:g} kg·m² a robot link can have")
    scale = max(np.abs(I).max(), 1e-300)
    if np.abs(I - I.T).max() > 1e-9 * scale:
        raise SoarobotError(f"link {link!r}: inertia is not symmetric: {I.tolist()}")
    eig = np.linalg.eigvalsh((I + I.T) / 2)
    if eig[0] <= 0:
        raise SoarobotError(f"link {link!r}: inertia is not positive definite (principal moments {eig.tolist()})")
    if eig[0] + eig[1] < eig[2] * (1 - 1e-9):
        raise SoarobotError(f"link {link!r}: principal moments {eig.tolist()} break the triangle inequality A + B ≥ C")
    if mass < floor or eig[0] < floor:
        raise SoarobotError(f"link {link!r}: mass {mass:g} kg or smallest principal moment {eig[0]:g} kg·m² is below "
                            f"{floor:g}, too small to simulate")


# ---------------------------------------------------------------------------------------------------------
# URDF import
# ---------------------------------------------------------------------------------------------------------
@dataclass
class _Body:
    """A rigid body being assembled from URDF links: mass, COM and inertia about the COM, in one frame."""
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def add(self, mass: float, com: np.ndarray, inertia: np.ndarray) -> None:
        """Merge another body given in this body's frame (parallel-axis theorem about the new COM)."""
        if mass <= 0:
            return
        total = self.mass + mass
        c = (self.mass * self.com + mass * com) / total
        def shift(m, r):
            d = r - c
            return m * (d @ d * np.eye(3) - np.outer(d, d))
        self.inertia = self.inertia + shift(self.mass, self.com) + inertia + shift(mass, com)
        self.mass, self.com = total, c


def read_urdf_safely(path) -> bytes:
    """Read a URDF file and check it is plain, well-formed XML with a <robot> root.

    Refused: files over MAX_URDF_BYTES, any DOCTYPE (so no entity expansion and no external entities are
    ever resolved), and malformed XML. Returns the file's bytes.
    """
    from lxml import etree

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise SoarobotError(f"URDF file not found: {path}")
    size = os.path.getsize(path)
    if size > MAX_URDF_BYTES:
        raise SoarobotError(f"URDF {path} is {size} bytes, more than the {MAX_URDF_BYTES} accepted")
    with open(path, "rb") as f:
        data = f.read()
    if b"<!DOCTYPE" in data or b"<!ENTITY" in data:
        raise SoarobotError(f"URDF {path} declares a DOCTYPE or entities, which are not accepted")
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, dtd_validation=False,
                             huge_tree=False)
    try:
        root = etree.fromstring(data, parser=parser)
    except etree.XMLSyntaxError as e:
        raise SoarobotError(f"URDF {path} is not well-formed XML: {e}") from None
    if root.tag != "robot":
        raise SoarobotError(f"URDF {path}: root element is <{root.tag}>, expected <robot>")
    _check_mesh_paths(root, path)
    return data


def _check_mesh_paths(root, path: str) -> None:
    """Refuse mesh files that lie outside the URDF's folder. ``package://`` URIs name a ROS package and are
    left alone; meshes are never read by soarobot, but a model that points outside its folder is not one we
    pass on to other tools (the MJCF and URDF writers)."""
    folder = os.path.realpath(os.path.dirname(os.path.abspath(path)))
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name.startswith("package://"):
            continue
        local = name[len("file://"):] if name.startswith("file://") else name
        if "://" in local:
            raise SoarobotError(f"URDF {path}: mesh {name!r} uses a URI scheme that is not accepted")
        resolved = os.path.realpath(os.path.join(folder, local))
        if os.path.commonpath([folder, resolved]) != folder:
            link = next((a.get("name") for a in mesh.iterancestors("link")), "?")
            raise SoarobotError(f"URDF {path}: link {link!r} mesh {name!r} lies outside the model folder {folder}")


def _chain_from_urdf(path, base_link, tip_link) -> SerialChain:
    import yourdfpy

    data = read_urdf_safely(path)
    try:
        urdf = yourdfpy.URDF.load(io.BytesIO(data), build_scene_graph=False, load_meshes=False,
                                  load_collision_meshes=False)
    except Exception as e:  # yourdfpy raises a variety of types on bad content
        raise SoarobotError(f"URDF {path} could not be read: {type(e).__name__}: {e}") from None
    robot = urdf.robot
    links = {l.name: l for l in robot.links}
    children: dict[str, list] = {name: [] for name in links}
    parent_joint = {}
    for j in robot.joints:
        for end in (j.parent, j.child):
            if end not in links:
                raise SoarobotError(f"URDF {path}: joint {j.name!r} refers to a link {end!r} that does not exist")
        if j.child in parent_joint:
            raise SoarobotError(f"URDF {path}: link {j.child!r} is the child of two joints")
        children[j.parent].append(j)
        parent_joint[j.child] = j
    roots = [name for name in links if name not in parent_joint]
    if base_link is None:
        if len(roots) != 1:
            raise SoarobotError(f"URDF {path}: expected one root link, found {roots}; pass base_link")
        base_link = roots[0]
    elif base_link not in links:
        raise SoarobotError(f"URDF {path}: base_link {base_link!r} is not a link (links: {sorted(links)})")

    def movable(j):
        return j.type != "fixed"

    def subtree_has_movable(link):
        return any(movable(j) or subtree_has_movable(j.child) for j in children[link])

    if tip_link is None:
        # Follow the movable joints; stop where none is left below. Two branches with movable joints: ask.
        path_links, link = [base_link], base_link
        while True:
            nxt = [j for j in children[link] if movable(j) or subtree_has_movable(j.child)]
            if not nxt:
                break
            if len(nxt) > 1:
                leaves = sorted(_leaves(children, link))
                raise SoarobotError(f"URDF {path}: the chain branches at link {link!r}; pass tip_link, one of {leaves}")
            link = nxt[0].child
            path_links.append(link)
        tip_link = link
        # The tip is the child of the last movable joint on the path.
        while tip_link != base_link and not movable(parent_joint[tip_link]):
            tip_link = parent_joint[tip_link].parent
    if tip_link not in links:
        raise SoarobotError(f"URDF {path}: tip_link {tip_link!r} is not a link (links: {sorted(links)})")
    # The path from base to tip.
    path_joints, link = [], tip_link
    while link != base_link:
        if link not in parent_joint:
            raise SoarobotError(f"URDF {path}: tip_link {tip_link!r} is not below base_link {base_link!r}")
        path_joints.append(parent_joint[link])
        link = parent_joint[link].parent
    path_joints.reverse()
    for j in path_joints:
        if j.type not in ("fixed", "revolute", "continuous", "prismatic"):
            raise SoarobotError(f"URDF {path}: joint {j.name!r} is of type {j.type!r}, which is not modelled "
                                "(revolute, continuous, prismatic and fixed only)")
    on_path = {j.name for j in path_joints}

    def number(value, what: str, shape=()):
        """A URDF attribute as float(s): yourdfpy passes through text it could not read as a number."""
        try:
            a = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise SoarobotError(f"URDF {path}: {what} is not a number: {value!r}") from None
        if a.shape != shape:
            raise SoarobotError(f"URDF {path}: {what} must have shape {shape}, got {value!r}")
        return a if shape else float(a)

    def origin(o, what: str) -> np.ndarray:
        return np.eye(4) if o is None else number(o, f"{what} origin", (4, 4))

    def inertial_of(link_name):
        inert = links[link_name].inertial
        mass = 0.0 if inert is None or inert.mass is None else number(inert.mass, f"link {link_name!r} mass")
        if mass == 0:
            return 0.0, np.zeros(3), np.zeros((3, 3))  # a massless frame link
        T = origin(inert.origin, f"link {link_name!r} inertial")
        I = number(inert.inertia, f"link {link_name!r} inertia", (3, 3)) if inert.inertia is not None else np.zeros((3, 3))
        try:
            check_link_inertia(link_name, mass, I)
        except SoarobotError as e:
            raise SoarobotError(f"URDF {path}: {e}") from None
        return mass, T[:3, 3], T[:3, :3] @ I @ T[:3, :3].T

    welded: list[str] = []

    def absorb(body: _Body, link_name: str, T: np.ndarray, skip: set):
        """Merge link_name (at T in the body frame) and everything below it not on the path."""
        m, c, I = inertial_of(link_name)
        body.add(m, T[:3, :3] @ c + T[:3, 3], T[:3, :3] @ I @ T[:3, :3].T)
        for j in children[link_name]:
            if j.name in skip:
                continue
            if movable(j):
                welded.append(j.name)
            absorb(body, j.child, T @ origin(j.origin, f"joint {j.name!r}"), skip)

    # Group the path into moving bodies: each movable joint starts a body; fixed joints extend it.
    if not any(movable(j) for j in path_joints):
        raise SoarobotError(f"URDF {path}: no movable joint between {base_link!r} and {tip_link!r}")
    placements, names, link_names, types, axes = [], [], [base_link], [], []
    lower, upper, vel, eff, damping, friction = [], [], [], [], [], []
    T_acc = np.eye(4)  # placement of the next joint relative to the current body frame
    for j in path_joints:
        T_acc = T_acc @ origin(j.origin, f"joint {j.name!r}")
        if not movable(j):
            continue
        placements.append(T_acc)
        T_acc = np.eye(4)
        names.append(j.name)
        link_names.append(j.child)
        types.append(PRISMATIC if j.type == "prismatic" else REVOLUTE)
        axis = number(j.axis if j.axis is not None else [1.0, 0.0, 0.0], f"joint {j.name!r} axis", (3,))
        nrm = np.linalg.norm(axis)
        if not nrm > 0:
            raise SoarobotError(f"URDF {path}: joint {j.name!r} has a zero axis")
        if abs(nrm - 1.0) > 1e-6:
            raise SoarobotError(f"URDF {path}: joint {j.name!r} axis {axis.tolist()} is not a unit vector")
        axes.append(axis / nrm)
        lim = j.limit
        if j.type == "continuous" or lim is None or lim.lower is None or lim.upper is None:
            lo, hi = -np.inf, np.inf
        else:
            lo, hi = number(lim.lower, f"joint {j.name!r} lower limit"), number(lim.upper, f"joint {j.name!r} upper limit")
        lower.append(lo)
        upper.append(hi)
        # URDF has no "no limit": 0 (or an absent attribute) stands for it
        velocity = number(lim.velocity, f"joint {j.name!r} velocity limit") if lim is not None and lim.velocity is not None else 0.0
        effort = number(lim.effort, f"joint {j.name!r} effort limit") if lim is not None and lim.effort is not None else 0.0
        vel.append(velocity if velocity else np.inf)
        eff.append(effort if effort else np.inf)
        dyn = j.dynamics
        damping.append(number(dyn.damping, f"joint {j.name!r} damping") if dyn is not None and dyn.damping is not None else 0.0)
        friction.append(number(dyn.friction, f"joint {j.name!r} friction") if dyn is not None and dyn.friction is not None else 0.0)
    # Tip frame: the fixed joints after the last movable one.
    tip = T_acc
    # Inertia of each moving body: its link, its fixed descendants on the path up to the next movable joint,
    # and every branch off the path.
    masses, coms, inertias = [], [], []
    path_fixed_after, current = {}, None  # fixed joints before the first movable one belong to the base
    for j in path_joints:
        if movable(j):
            current = j.child
            path_fixed_after[current] = []
        elif current is not None:
            path_fixed_after[current].append(j)
    for body_link in link_names[1:]:
        body = _Body()
        absorb(body, body_link, np.eye(4), on_path)
        T = np.eye(4)
        for fj in path_fixed_after[body_link]:
            T = T @ origin(fj.origin, f"joint {fj.name!r}")
            absorb(body, fj.child, T, on_path)
        if body.mass <= 0:
            raise SoarobotError(f"URDF {path}: link {body_link!r} has no mass (missing <inertial>, and nothing "
                                "fixed to it carries mass)")
        masses.append(body.mass)
        coms.append(body.com)
        inertias.append(body.inertia)
    name = robot.name or os.path.splitext(os.path.basename(os.fspath(path)))[0]
    return SerialChain.build(
        name=name, joint_names=names, link_names=link_names, joint_types=types, axes=axes, placements=placements,
        masses=masses, coms=coms, inertias=inertias, lower=lower, upper=upper, velocity_limits=vel,
        effort_limits=eff, damping=damping, friction=friction, tip=tip, tip_name=tip_link, welded=welded,
        source=os.path.abspath(os.fspath(path)))


def _leaves(children, link):
    out = []
    for j in children[link]:
        sub = _leaves(children, j.child)
        out.extend(sub if sub else [j.child])
    return out
