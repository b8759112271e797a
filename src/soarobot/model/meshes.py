"""Where a robot description's mesh files are, and how much of them soarobot reads.

A URDF's mesh is looked for where ROS puts it (docs/robot-descriptions.md): a relative path may climb out of
the URDF's folder up to the package root (the nearest folder above with a package.xml, or the folder above
``urdf/``/``robots/``); ``package://PKG/…`` is looked up on a search path (``--package-path``,
``ROS_PACKAGE_PATH``, then the URDF's own ancestors). Nothing outside those roots is read. A mesh only draws
the robot, so a mesh that cannot be used never refuses it: the reader warns once per kind of problem, naming
the count and the places looked, and the export draws capsules.

Every mesh or model file is read within stated limits (docs/command-line.md, "Limits"): MAX_MESH_BYTES on
disk, MAX_INFLATED_BYTES unpacked from a compressed mesh (.zae, .zip, any zip container).
"""

from __future__ import annotations

import os
import zipfile

from ..foundation.errors import SoarobotError

# 200 000 triangles (MuJoCo's limit for a mesh, export.MAX_STL_FACES) take 10 MB as binary STL and a few
# times that as text (OBJ, COLLADA); these bound a file well above any real mesh.
MAX_MESH_BYTES = 256 * 1024 * 1024
MAX_INFLATED_BYTES = 256 * 1024 * 1024
# Folders a ROS package keeps its URDFs in; their parent is the package root.
PACKAGE_SUBFOLDERS = ("urdf", "robots")


def check_mesh_file(path: str) -> None:
    """Refuse, naming the file, a mesh larger than MAX_MESH_BYTES or a zip container (a .zae, a .zip) whose
    members would inflate beyond MAX_INFLATED_BYTES. The sizes a zip declares bound what Python's reader
    inflates (it stops at the declared size and checks the CRC)."""
    size = os.path.getsize(path)
    if size > MAX_MESH_BYTES:
        raise SoarobotError(f"mesh {path} is {size} bytes, more than the {MAX_MESH_BYTES} read")
    with open(path, "rb") as f:
        magic = f.read(4)
    if magic == b"PK\x03\x04":
        try:
            with zipfile.ZipFile(path) as z:
                inflated = sum(i.file_size for i in z.infolist())
        except (zipfile.BadZipFile, OSError) as e:
            raise SoarobotError(f"mesh {path} is not a readable zip file: {e}") from None
        if inflated > MAX_INFLATED_BYTES:
            raise SoarobotError(
                f"mesh {path} inflates to {inflated} bytes, more than the {MAX_INFLATED_BYTES} accepted"
            )


def check_mjcf_sizes(path: str, limit: int) -> None:
    """An MJCF file within ``limit`` bytes, and every mesh it names within the mesh limits, before MuJoCo reads
    them."""
    import mujoco

    size = os.path.getsize(path)
    if size > limit:
        raise SoarobotError(f"MJCF {path} is {size} bytes, more than the {limit} accepted")
    try:
        spec = mujoco.MjSpec.from_file(path)
    except ValueError as e:
        raise SoarobotError(f"MJCF {path}: MuJoCo refuses it: {' '.join(str(e).split())}") from None
    for mesh in spec.meshes:
        if mesh.file:
            f = os.path.join(spec.modelfiledir, spec.meshdir, mesh.file)
            if os.path.isfile(f):
                check_mesh_file(f)


def package_root(folder: str) -> str:
    """The package root of a URDF in ``folder``: the nearest folder at or above it with a package.xml, else the
    parent of a ``urdf/`` or ``robots/`` folder, else the folder itself."""
    p = folder
    while True:
        if os.path.isfile(os.path.join(p, "package.xml")):
            return p
        parent = os.path.dirname(p)
        if parent == p:
            break
        p = parent
    return os.path.dirname(folder) if os.path.basename(folder) in PACKAGE_SUBFOLDERS else folder


def package_search_path(package_path=()) -> list[str]:
    """The folders ``package://`` names are looked up in, first to last: ``package_path``, then
    ``ROS_PACKAGE_PATH``; the URDF's own ancestors come after them (:func:`resolve_mesh`)."""
    dirs = [os.fspath(p) for p in package_path]
    dirs += [d for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    return [os.path.realpath(d) for d in dirs]


def _inside(root: str, candidate: str) -> bool:
    return os.path.commonpath([root, candidate]) == root


def _package_candidates(folder: str, root: str, pkg: str, rest: str, search: list[str]) -> list[tuple[str, str]]:
    """(allowed root, candidate file) for ``package://pkg/rest``, in the order they are tried."""
    out = []
    for d in search:
        for base in ((d,) if os.path.basename(d) == pkg else ()) + (os.path.join(d, pkg),):
            out.append((base, os.path.join(base, rest)))
    p = folder
    while True:  # a folder named pkg above the URDF
        if os.path.basename(p) == pkg:
            out.append((p, os.path.join(p, rest)))
        parent = os.path.dirname(p)
        if parent == p:
            break
        p = parent
    # pybullet_data writes package://meshes/a.obj for meshes/a.obj beside the URDF; in the ROS layout the
    # package root is the package, whatever it is called on disk (rtb-data, a renamed clone)
    out.append((folder, os.path.join(folder, pkg, rest)))
    out.append((root, os.path.join(root, rest)))
    return out


def resolve_mesh(tree_path: str, uri: str, package_path=()) -> tuple[str | None, str, list[str]]:
    """Where a URDF's mesh URI points: ``(file or None, problem, places looked)``. ``problem`` is "" when the
    file was found, else "missing" (no file where it may be), "outside" (it points beyond the roots, and is
    not read) or "scheme" (a URI soarobot does not read: another host, http://, …). Nothing outside the roots
    is opened or even tested for existence."""
    folder = os.path.realpath(os.path.dirname(os.path.abspath(tree_path)))
    root = package_root(folder)
    if uri.startswith("package://"):
        # package:///pkg/... (an empty host) names the same package as package://pkg/...
        pkg, _, rest = uri[len("package://") :].lstrip("/").partition("/")
        inside = os.path.normpath(rest) if rest else ""
        if (
            not pkg
            or pkg in (".", "..")
            or not rest
            or os.path.isabs(inside)
            or inside == ".."
            or inside.startswith(".." + os.sep)
        ):
            return None, "outside", []
        looked = []
        for allowed, candidate in _package_candidates(folder, root, pkg, inside, package_search_path(package_path)):
            allowed, candidate = os.path.realpath(allowed), os.path.realpath(candidate)
            if not _inside(allowed, candidate):
                continue  # a symlink out of the package
            looked.append(os.path.dirname(candidate))
            if os.path.isfile(candidate):
                return candidate, "", looked
        return None, "missing", looked
    local = uri
    if uri.startswith("file://"):
        rest = uri[len("file://") :]
        if rest.partition("/")[0].lower() == "localhost":
            return None, "scheme", []
        # file:///abs is absolute; file://meshes/a.stl is relative to the URDF's folder, as Gazebo's and
        # Pinocchio's mesh readers take it (gym-ignition's models write it so)
        local = rest
    if "://" in local or not local:
        return None, "scheme", []
    candidate = os.path.realpath(os.path.join(folder, local))
    if not _inside(root, candidate):
        return None, "outside", []
    return (
        (candidate, "", [os.path.dirname(candidate)])
        if os.path.isfile(candidate)
        else (None, "missing", [os.path.dirname(candidate)])
    )


def mesh_warnings(tree_path: str, problems: dict) -> list[str]:
    """One message per kind of problem for a URDF's meshes: ``problems`` maps a kind ("missing", "outside",
    "scheme") to the (uri, places looked) of each mesh that has it."""
    out = []
    for kind, items in problems.items():
        if not items:
            continue
        uris = sorted({u for u, _ in items})
        shown = ", ".join(repr(u) for u in uris[:3]) + (f" and {len(uris) - 3} more" if len(uris) > 3 else "")
        if kind == "missing":
            looked = sorted({p for _, places in items for p in places})
            out.append(
                f"URDF {tree_path}: {len(uris)} mesh file(s) not found ({shown}); looked in "
                + ", ".join(looked[:4])
                + (f" and {len(looked) - 4} more folders" if len(looked) > 4 else "")
                + " (give the package's parent folder with --package-path or ROS_PACKAGE_PATH); "
                "capsules are drawn instead"
            )
        elif kind == "outside":
            out.append(
                f"URDF {tree_path}: {len(uris)} mesh file(s) lie outside the package root "
                f"{package_root(os.path.realpath(os.path.dirname(os.path.abspath(tree_path))))} and the "
                f"package search path, and are not read ({shown}); capsules are drawn instead"
            )
        else:
            out.append(
                f"URDF {tree_path}: {len(uris)} mesh URI(s) use a scheme or host soarobot does not read "
                f"({shown}); capsules are drawn instead"
            )
    return out
