"""Meshes where ROS puts them: relative paths up to the package root, package:// through a search path, and
nothing outside the roots read (strace); mesh problems are one warning per kind, never a refusal; size limits
on every mesh read (a compressed mesh that inflates, a sparse STL)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile

import pytest
from test_export_adjust_meshes import stl as _stl
from test_urdf_public_quirks import urdf, with_mesh

import soarobot as so
from soarobot.recursions.export import mjcf_for_chain
from soarobot.model.meshes import MAX_INFLATED_BYTES, MAX_MESH_BYTES


def stl(path):
    path.parent.mkdir(parents=True, exist_ok=True)
    _stl(path)


@pytest.mark.parametrize("marker", ["package.xml", "urdf-folder"])
def test_relative_meshes_climb_to_the_package_root(tmp_path, marker):
    """The ROS layout: urdf/ beside meshes/, the mesh written ../meshes/… (refused before: 4 of 12 held-out URDFs)."""
    pkg = tmp_path / "my_robot_description"
    stl(pkg / "meshes" / "base.stl")
    sub = "urdf" if marker == "urdf-folder" else "description/xacro"
    if marker == "package.xml":
        (pkg / "package.xml").write_text("<package/>")
    up = "../" * len(sub.split("/"))
    path = urdf(pkg / sub / "arm.urdf", with_mesh(f"{up}meshes/base.stl"))
    chain = so.SerialChain.from_urdf(path)
    assert chain.visuals[0].path == str((pkg / "meshes" / "base.stl").resolve())
    out = tmp_path / "out"
    out.mkdir()
    assert __import__("mujoco").MjModel.from_xml_path(mjcf_for_chain(chain, out)).nmesh == 1


def test_package_uris_follow_the_search_path(tmp_path, monkeypatch):
    ws = tmp_path / "ws"
    stl(ws / "arm_meshes" / "meshes" / "base.stl")
    path = urdf(tmp_path / "desc" / "urdf" / "arm.urdf", with_mesh("package://arm_meshes/meshes/base.stl"))
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    with pytest.warns(so.SoarobotWarning, match="1 mesh file.*not found.*looked in"):
        assert so.SerialChain.from_urdf(path).visuals[0].path is None
    found = str((ws / "arm_meshes" / "meshes" / "base.stl").resolve())
    assert so.load_robot(path, package_path=[str(ws)]).visuals[0].path == found
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(ws))
    assert so.SerialChain.from_urdf(path).visuals[0].path == found


def test_missing_meshes_are_one_warning_with_the_count_and_places(tmp_path):
    body = with_mesh("package://gone/meshes/a.stl").replace(
        "</visual>",
        "</visual>"
        + "".join(
            f'<visual><geometry><mesh filename="package://gone/meshes/{c}.stl"/></geometry></visual>' for c in "bcd"
        ),
    )
    path = urdf(tmp_path / "pkg" / "urdf" / "arm.urdf", body)
    with pytest.warns(so.SoarobotWarning) as seen:
        so.SerialChain.from_urdf(path)
    messages = [str(w.message) for w in seen]
    assert len(messages) == 1 and "4 mesh file(s) not found" in messages[0] and "and 1 more" in messages[0]
    assert str((tmp_path / "pkg" / "meshes").resolve()) in messages[0]


@pytest.mark.skipif(shutil.which("strace") is None, reason="strace is not installed")
def test_nothing_outside_the_roots_is_opened(tmp_path):
    """strace: reading a URDF whose meshes point outside its package (../../, an absolute path, a symlink out)
    opens no file outside the package, while the mesh inside is read by the export."""
    secret = tmp_path / "secret"
    stl(secret / "s.stl")
    pkg = tmp_path / "pkg"
    stl(pkg / "meshes" / "in.stl")
    os.symlink(secret / "s.stl", pkg / "meshes" / "link.stl")
    body = with_mesh("../meshes/in.stl").replace(
        "</visual>",
        "</visual>"
        + "".join(
            f'<visual><geometry><mesh filename="{u}"/></geometry></visual>'
            for u in ("../../secret/s.stl", str(secret / "s.stl"), "../meshes/link.stl", "package://secret/s.stl")
        ),
    )
    path = urdf(pkg / "urdf" / "arm.urdf", body)
    out = tmp_path / "out"
    out.mkdir()
    script = (
        "import warnings, soarobot as so; from soarobot.recursions.export import mjcf_for_chain; "
        "warnings.simplefilter('ignore'); "
        f"mjcf_for_chain(so.SerialChain.from_urdf({path!r}), {str(out)!r})"
    )
    log = tmp_path / "trace"
    subprocess.run(
        ["strace", "-f", "-e", "trace=open,openat,openat2", "-o", str(log), sys.executable, "-c", script],
        check=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )
    opened = log.read_text()
    assert "meshes/in.stl" in opened
    assert str(secret) not in opened


def test_a_compressed_mesh_that_inflates_is_refused_naming_it(tmp_path):
    """A .zae (zipped COLLADA) declaring more than MAX_INFLATED_BYTES: the export warns naming the file and
    draws capsules, without inflating it."""
    pkg = tmp_path / "pkg"
    (pkg / "meshes").mkdir(parents=True)
    bomb = pkg / "meshes" / "bomb.zae"
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED) as z:
        chunk = b"\0" * (16 * 1024 * 1024)
        with z.open("bomb.dae", "w", force_zip64=True) as f:
            for _ in range(MAX_INFLATED_BYTES // len(chunk) + 1):
                f.write(chunk)
    assert bomb.stat().st_size < 2 * 1024 * 1024
    chain = so.SerialChain.from_urdf(urdf(pkg / "urdf" / "arm.urdf", with_mesh("../meshes/bomb.zae")))
    with pytest.warns(so.SoarobotWarning, match=rf"bomb.zae inflates to \d+ bytes, more than the {MAX_INFLATED_BYTES}"):
        mjcf_for_chain(chain, tmp_path)


def test_a_huge_sparse_mesh_is_not_read(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "meshes").mkdir(parents=True)
    big = pkg / "meshes" / "big.stl"
    with open(big, "wb") as f:
        f.truncate(MAX_MESH_BYTES + 1)  # sparse: no disk used
    chain = so.SerialChain.from_urdf(urdf(pkg / "urdf" / "arm.urdf", with_mesh("../meshes/big.stl")))
    with pytest.warns(
        so.SoarobotWarning,
        match=rf"big.stl is {MAX_MESH_BYTES + 1} bytes, more than the "
        rf"{MAX_MESH_BYTES} read",
    ):
        mjcf_for_chain(chain, tmp_path)
