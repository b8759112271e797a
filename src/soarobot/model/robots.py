"""Robots that ship with soarobot (the ABB IRB 6620), parameter files, and resolving a ``--robot`` argument.

A parameter file (TOML) is the human-readable source of a robot: joints parent to child, a tool frame
and per-link mass properties, each with a ``source`` note. Its format is documented by the shipped
example, ``models/irb6620/irb6620.toml``. The URDF and MJCF next to it are generated from it.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from .chain import MAX_URDF_BYTES, SerialChain
from ..foundation.errors import SoarobotError
from .spatial import rpy_to_matrix

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

# models/ at the repository root is the one copy; src/soarobot/models links to it and the build
# copies it into the package, so this path works for editable and plain installs alike.
MODELS_DIR = Path(__file__).resolve().parents[1] / "models"
ROBOTS = ("irb6620",)

_JOINT_KEYS = {
    "name",
    "parent",
    "child",
    "type",
    "xyz",
    "rpy",
    "rpy_deg",
    "axis",
    "range",
    "range_deg",
    "max_speed",
    "max_speed_deg_s",
    "effort",
    "armature",
    "damping",
    "friction",
    "source",
}
_TOOL_KEYS = {"name", "parent", "xyz", "rpy", "rpy_deg", "source"}
_LINK_KEYS = {"mass", "com", "inertia", "source"}
_INERTIA_KEYS = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")


def irb6620_parameter_path() -> Path:
    """The IRB 6620 parameter file, the source of every other IRB 6620 file."""
    return _model_file("irb6620", "irb6620.toml")


def irb6620_urdf_path() -> Path:
    """The shipped IRB 6620 URDF (generated from the parameter file)."""
    return _model_file("irb6620", "irb6620.urdf")


def irb6620_mjcf_path() -> Path:
    """The shipped IRB 6620 MJCF robot file (generated from the parameter file)."""
    return _model_file("irb6620", "irb6620.xml")


def irb6620_scene_path() -> Path:
    """The shipped MuJoCo scene: the IRB 6620 robot file plus floor and light."""
    return _model_file("irb6620", "scene.xml")


def load_irb6620() -> SerialChain:
    """The ABB IRB 6620-150/2.2 as a SerialChain (joint_1…joint_6, tip tool0), read from its parameter file."""
    return chain_from_parameters(irb6620_parameter_path())


MJCF_SUFFIXES = (".xml", ".mjcf")


def robot_kind(spec) -> str:
    """What a robot argument names: "shipped", "urdf", "xacro", "mjcf" or "parameters" (a .toml); refused
    otherwise."""
    spec = os.fspath(spec)
    if spec in ROBOTS:
        return "shipped"
    ext = os.path.splitext(spec)[1].lower()
    kinds = {".urdf": "urdf", ".xacro": "xacro", ".toml": "parameters", **{e: "mjcf" for e in MJCF_SUFFIXES}}
    if ext not in kinds:
        raise SoarobotError(
            f"robot {spec!r}: expected one of {list(ROBOTS)}, a .urdf, .xacro or MJCF (.xml) file "
            "or a .toml parameter file"
        )
    return kinds[ext]


def load_robot(
    spec, tip_link: str | None = None, *, lenient: bool = False, package_path=(), xacro_args=None, xacro_out=None
) -> SerialChain:
    """Resolve a robot argument: a shipped robot's name (``"irb6620"``), a URDF, a xacro file (expanded first,
    :func:`expand_xacro`, with ``xacro_args`` into ``xacro_out``), an MJCF file (.xml) or a parameter file
    (``.toml``). ``tip_link`` picks another tip link of the robot (``None``: the robot's own tip).
    ``lenient`` accepts an impossible inertia on a moving body (:meth:`SerialChain.from_urdf`);
    ``package_path`` is searched first for ``package://`` meshes."""
    spec = os.fspath(spec)
    kind = robot_kind(spec)
    if kind == "shipped":
        chain = load_irb6620()
        if tip_link is None or tip_link == chain.tip_name:
            return chain
        return SerialChain.from_urdf(irb6620_urdf_path(), tip_link=tip_link)
    if not os.path.isfile(spec):
        raise SoarobotError(f"robot {spec!r}: no such file")
    if xacro_args and kind != "xacro":
        raise SoarobotError(f"robot {spec!r}: xacro arguments apply to a .xacro file only")
    if kind == "urdf":
        return SerialChain.from_urdf(spec, tip_link=tip_link, lenient=lenient, package_path=package_path)
    if kind == "xacro":
        urdf = expand_xacro(spec, xacro_args or {}, xacro_out)
        return SerialChain.from_urdf(
            urdf, tip_link=tip_link, lenient=lenient, package_path=package_path, mesh_base=spec
        )
    if kind == "mjcf":
        return SerialChain.from_mjcf(spec, tip_link=tip_link, lenient=lenient)
    chain = chain_from_parameters(spec)
    if tip_link is not None and tip_link != chain.tip_name:
        raise SoarobotError(
            f"robot {spec!r}: a parameter file has one tip, {chain.tip_name!r}; "
            f"export it to URDF to choose tip {tip_link!r}"
        )
    return chain


def expand_xacro(path, args: dict, out=None) -> str:
    """Expand the xacro file ``path`` with the ``xacro`` package and its arguments ``args`` (name → value, as
    ``name:=value`` on xacro's command line) into the URDF ``out`` (default: a private temporary folder
    removed at exit); returns the URDF's path. A xacro error is one line naming the file."""
    import xacro

    path = os.fspath(path)
    _check_size(path, "xacro")
    for k in args:
        if not isinstance(k, str) or not k.isidentifier():
            raise SoarobotError(f"xacro argument name {k!r} is not a name")
    try:
        doc = xacro.process_file(path, mappings={str(k): str(v) for k, v in args.items()})
        text = doc.toprettyxml(indent="  ")
    except Exception as e:  # xacro raises its own types, ValueError, NameError, XML errors, …
        raise SoarobotError(
            f"xacro {path}: cannot be expanded: {type(e).__name__}: {' '.join(str(e).split())}"
        ) from None
    if out is None:
        import atexit
        import shutil
        import tempfile

        folder = tempfile.mkdtemp(prefix="soarobot-xacro-")
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
        out = os.path.join(folder, os.path.basename(path)[: -len(".xacro")].removesuffix(".urdf") + ".urdf")
    from ..foundation.runs import write_atomic

    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    return write_atomic(out, text)


# The chains read from parameter files in this process: resolved path -> (the file's bytes, the chain).
_READ: dict = {}


def chain_from_parameters(path) -> SerialChain:
    """Read a parameter file (TOML) into a SerialChain, converting ``*_deg`` and ``*_deg_s`` entries to radians.

    The file is read on every call; when its bytes are those it had when last parsed, the chain parsed then is
    handed out again as a chain object of the caller's own (:meth:`SerialChain.own_copy`): an edited file is always
    parsed again, and no caller shares another's cache."""
    path = Path(path)
    _check_size(path, "parameter file")
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_URDF_BYTES + 1)
    except OSError as e:
        raise SoarobotError(f"parameter file {path}: cannot be read: {e.strerror}") from None
    key = path.resolve()
    known = _READ.get(key)
    if known is not None and known[0] == data:
        return known[1].own_copy()
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise SoarobotError(
            f"parameter file {path}: not valid TOML: not UTF-8 ({e.reason} at byte {e.start})"
        ) from None
    except tomllib.TOMLDecodeError as e:
        raise SoarobotError(f"parameter file {path}: not valid TOML: {e}") from None
    chain = _chain_from_document(doc, path, key)
    _READ[key] = (data, chain)
    return chain


def _chain_from_document(doc: dict, path: Path, resolved: Path) -> SerialChain:
    """The chain of a parsed parameter file ``path``; errors name the file."""
    where = f"parameter file {path}"
    robot = _table(doc, "robot", where)
    joints = doc.get("joint")
    if not isinstance(joints, list) or not joints:
        raise SoarobotError(f"{where}: needs at least one [[joint]] table")
    links = _table(doc, "link", where)
    tool = _table(doc, "tool", where)
    base = _get(robot, "base_link", where + " [robot]", str)

    names, link_names, types, axes, placements = [], [base], [], [], []
    lower, upper, vel, eff, arm, damp, fric = [], [], [], [], [], [], []
    masses, coms, inertias = [], [], []
    for k, j in enumerate(joints):
        jw = f"{where} joint #{k + 1}" + (f" {j['name']!r}" if isinstance(j.get("name"), str) else "")
        _no_unknown(j, _JOINT_KEYS, jw)
        names.append(_get(j, "name", jw, str))
        parent, child = _get(j, "parent", jw, str), _get(j, "child", jw, str)
        if parent != link_names[-1]:
            raise SoarobotError(
                f"{jw}: parent {parent!r} must be the previous joint's child {link_names[-1]!r} "
                "(a serial chain, listed from the base)"
            )
        link_names.append(child)
        types.append(_get(j, "type", jw, str))
        placements.append(_frame(j, jw))
        axes.append(_vec(j, "axis", jw))
        lo, hi = _angle(j, "range", jw, 2, default=[-np.inf, np.inf])
        lower.append(lo)
        upper.append(hi)
        vel.append(_angle(j, "max_speed", jw, 1, default=[np.inf])[0])
        eff.append(_num(j, "effort", jw, np.inf))
        arm.append(_num(j, "armature", jw, 0.0))
        damp.append(_num(j, "damping", jw, 0.0))
        fric.append(_num(j, "friction", jw, 0.0))
        lw = f"{where} [link.{child}]"
        lk = links.get(child)
        if not isinstance(lk, dict):
            raise SoarobotError(f"{lw}: missing (every moving link needs mass, com and inertia)")
        _no_unknown(lk, _LINK_KEYS, lw)
        masses.append(_num(lk, "mass", lw))
        coms.append(_vec(lk, "com", lw))
        inertias.append(_inertia(lk, lw))
    tw = f"{where} [tool]"
    _no_unknown(tool, _TOOL_KEYS, tw)
    if _get(tool, "parent", tw, str) != link_names[-1]:
        raise SoarobotError(f"{tw}: parent must be the last link {link_names[-1]!r}")
    return SerialChain.build(
        name=_get(robot, "name", where + " [robot]", str),
        joint_names=names,
        link_names=link_names,
        joint_types=types,
        axes=axes,
        placements=placements,
        masses=masses,
        coms=coms,
        inertias=inertias,
        lower=lower,
        upper=upper,
        velocity_limits=vel,
        effort_limits=eff,
        armature=arm,
        damping=damp,
        friction=fric,
        tip=_frame(tool, tw),
        tip_name=_get(tool, "name", tw, str),
        source=str(resolved),
    )


def _check_size(path, what: str) -> None:
    """A model file within the URDF's size limit (docs/command-line.md, "Limits"), before anything reads it."""
    try:
        size = os.path.getsize(path)
    except OSError as e:
        raise SoarobotError(f"{what} {path}: cannot be read: {e.strerror}") from None
    if size > MAX_URDF_BYTES:
        raise SoarobotError(f"{what} {path} is {size} bytes, more than the {MAX_URDF_BYTES} accepted")


def _model_file(robot: str, name: str) -> Path:
    p = MODELS_DIR / robot / name
    if not p.is_file():
        raise SoarobotError(f"model file {p} is missing: the soarobot installation is incomplete")
    return p


def _table(doc: dict, key: str, where: str) -> dict:
    t = doc.get(key)
    if not isinstance(t, dict):
        raise SoarobotError(f"{where}: needs a [{key}] table")
    return t


def _no_unknown(t: dict, allowed: set, where: str) -> None:
    extra = sorted(set(t) - allowed)
    if extra:
        raise SoarobotError(f"{where}: unknown key(s) {extra} (allowed: {sorted(allowed)})")


def _get(t: dict, key: str, where: str, kind):
    if key not in t:
        raise SoarobotError(f"{where}: missing {key!r}")
    if not isinstance(t[key], kind):
        what = "number" if kind == (int, float) else kind.__name__
        raise SoarobotError(f"{where}: {key!r} must be a {what}, got {t[key]!r}")
    return t[key]


def _num(t: dict, key: str, where: str, default=None) -> float:
    if key not in t and default is not None:
        return float(default)
    v = _get(t, key, where, (int, float))
    if isinstance(v, bool) or not np.isfinite(v):
        raise SoarobotError(f"{where}: {key!r} must be a finite number, got {v!r}")
    return float(v)


def _vec(t: dict, key: str, where: str, n: int = 3, default=None) -> np.ndarray:
    if key not in t and default is not None:
        return np.array(default, dtype=np.float64)
    if n == 1 and isinstance(t.get(key), (int, float)):
        return np.array([_num(t, key, where)])
    v = _get(t, key, where, list)
    if len(v) != n or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        raise SoarobotError(f"{where}: {key!r} must be a list of {n} numbers, got {v!r}")
    return np.array(v, dtype=np.float64)


def _angle(t: dict, key: str, where: str, n: int, default) -> np.ndarray:
    """An angle entry given either in radians under ``key`` or in degrees under ``key_deg`` / ``key_deg_s``."""
    deg_key = next((k for k in (f"{key}_deg", f"{key}_deg_s") if k in t), None)
    if deg_key and key in t:
        raise SoarobotError(f"{where}: give {key!r} or {deg_key!r}, not both")
    if deg_key:
        return np.deg2rad(_vec(t, deg_key, where, n))
    return _vec(t, key, where, n, default=default)


def _frame(t: dict, where: str) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(_angle(t, "rpy", where, 3, default=[0.0, 0.0, 0.0]))
    T[:3, 3] = _vec(t, "xyz", where, default=[0.0, 0.0, 0.0])
    return T


def _inertia(t: dict, where: str) -> np.ndarray:
    d = _get(t, "inertia", where, dict)
    _no_unknown(d, set(_INERTIA_KEYS), where + " inertia")
    ixx, iyy, izz, ixy, ixz, iyz = (_num(d, k, where + " inertia") for k in _INERTIA_KEYS)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
