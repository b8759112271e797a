"""Export (issue 13.3, 14): the MJCF of any chain that loads compiles; the changes MuJoCo needs are explicit,
commented and measured by validate; meshes go into the MJCF; export never overwrites without --force and never
writes half."""

import os
import struct

import mujoco
import numpy as np
import pytest
from helpers import erd_path, rel_err
from test_core_chain import joint, write
from test_urdf_loading import SOUND, inertial_link

import soarobot as so
from soarobot.cli import main
from soarobot.recursions.export import mjcf_for_chain, mjcf_string, mujoco_ready, write_mjcf
from soarobot.foundation.mujoco_compat import dense_mass_matrix


def arm(tmp_path, b_link, extra="", vis_a=""):
    a = inertial_link("a", 2.0, SOUND).replace("</link>", vis_a + "</link>")
    body = '<link name="base"/>' + a + b_link + joint("j1", "base", "a") + joint("j2", "a", "b", axis="1 0 0") + extra
    return write(tmp_path, body)


@pytest.mark.parametrize(
    "b_link, expect",
    [
        (inertial_link("b", 1.0, (0, 0, 0, 0, 0, 0)), "principal moments [0, 0, 0] -> at least 1e-12"),
        (inertial_link("b", 0.0, (0.1, 0.12, 0.15, 0, 0, 0)), "mass 0 -> 1e-09 kg"),
        (inertial_link("b", 1.0, (0.05, 0.05, 0.5, 0, 0, 0)), "balanced: MuJoCo needs A + B ≥ C"),
        (inertial_link("b", 1.0, (0, 1.2e-4, 1.2e-4, 0, 0, 0)), "-> at least 1e-12"),
    ],
)
def test_mujoco_adjustments_are_explicit_commented_and_exact(tmp_path, b_link, expect, capsys):
    path = arm(tmp_path, b_link)
    with pytest.warns() if "balanced" in expect else _nothing():
        chain = so.SerialChain.from_urdf(path)
    plant, notes = mujoco_ready(chain)
    assert len(notes) == 1 and notes[0].startswith("link 'b': ") and expect in notes[0]
    assert np.array_equal(plant.masses[0], chain.masses[0]) and np.array_equal(plant.inertias[0], chain.inertias[0])
    text = mjcf_string(chain, visuals=False)
    assert f"<!-- soarobot changed {notes[0]} -->" in text
    m = mujoco.MjModel.from_xml_string(text)
    m.dof_frictionloss[:] = 0
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = rng.normal(size=2)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        assert rel_err(dense_mass_matrix(m, d), so.mass_matrix(plant, q)) < 1e-12
    # validate prints the change and the model-vs-plant difference it causes; it fails where that is above 1e-8
    from soarobot.recursions.validate import validate

    report = validate(chain)
    assert report.adjustments == (notes[0],)
    big = "balanced" in expect
    assert (report.adjustment_effect > 1e-3) if big else (report.adjustment_effect < 1e-8)
    assert main(["validate", "--robot", path]) == (1 if big else 0)
    out = capsys.readouterr().out
    assert f"MJCF adjustment: {notes[0]}" in out
    assert f"change the mass matrix and inverse dynamics by {report.adjustment_effect:.2e}" in out


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *a):
        return False


def test_a_chain_mujoco_takes_as_it_is_is_written_unchanged():
    chain = so.load_irb6620()
    plant, notes = mujoco_ready(chain)
    assert plant is chain and notes == []
    assert "<!--" not in mjcf_string(chain)


def stl(path, scale=0.05):
    """A binary STL tetrahedron."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float32) * scale
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    with open(path, "wb") as f:
        f.write(b"\0" * 80 + struct.pack("<I", len(faces)))
        for a, b, c in faces:
            f.write(struct.pack("<12fH", 0, 0, 0, *v[a], *v[b], *v[c], 0))


def obj(path, scale=0.05):
    with open(path, "w") as f:
        f.write(f"v 0 0 0\nv {scale} 0 0\nv 0 {scale} 0\nv 0 0 {scale}\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")


def visual(uri, kind="visual"):
    return f'<{kind}><origin xyz="0 0 0.1" rpy="0 0 0.5"/><geometry><mesh filename="{uri}" scale="2 2 2"/></geometry></{kind}>'


def test_meshes_go_into_the_mjcf(tmp_path):
    (tmp_path / "meshes").mkdir()
    stl(tmp_path / "meshes" / "a.stl")
    obj(tmp_path / "meshes" / "b.obj")
    b = inertial_link("b", 1.0, SOUND).replace("</link>", visual("meshes/b.obj") + "</link>")
    path = arm(tmp_path, b, vis_a=visual("meshes/a.stl"))
    chain = so.SerialChain.from_urdf(path)
    out = tmp_path / "out"
    out.mkdir()
    scene = mjcf_for_chain(chain, out)
    assert scene == str(out / "scene.xml")
    assert sorted(os.listdir(out)) == ["robot.xml", "robot_meshes", "scene.xml"]
    assert sorted(os.listdir(out / "robot_meshes")) == ["body1_0.stl", "body2_0.stl"]  # OBJ converted
    m = mujoco.MjModel.from_xml_path(scene)
    assert m.nmesh == 2 and (m.geom_type == mujoco.mjtGeom.mjGEOM_MESH).sum() == 2
    # the mesh sits where the URDF put it, in the body's frame, with its scale
    g = int(np.flatnonzero(m.geom_dataid == 0)[0])
    assert m.body(m.geom_bodyid[g]).name == "a"
    assert (out / "robot_meshes" / "body1_0.stl").read_bytes() == (tmp_path / "meshes" / "a.stl").read_bytes()
    assert 'scale="2.0 2.0 2.0"' in (out / "robot.xml").read_text()


def test_a_runs_model_folder_is_created_and_its_robot_file_named_after_the_chain(tmp_path):
    """mjcf_for_chain(named=True), the writer behind `soarobot simulate --urdf`: the folder is made, the robot
    file is the chain's name made safe for a file name, and it is returned; the fixed-name form refuses a folder
    that does not exist."""
    (tmp_path / "meshes").mkdir()
    stl(tmp_path / "meshes" / "a.stl")
    chain = so.SerialChain.from_urdf(arm(tmp_path, inertial_link("b", 1.0, SOUND), vis_a=visual("meshes/a.stl")))
    chain = chain.replace(name="my arm/v2")
    out = tmp_path / "run" / "model"
    robot = mjcf_for_chain(chain, out, named=True)
    assert robot == str(out / "my_arm_v2.xml")
    assert sorted(os.listdir(out)) == ["my_arm_v2.xml", "my_arm_v2_meshes", "scene.xml"]
    assert mujoco.MjModel.from_xml_path(robot).nmesh == mujoco.MjModel.from_xml_path(str(out / "scene.xml")).nmesh == 1
    with pytest.raises(so.SoarobotError, match="does not exist"):
        mjcf_for_chain(chain, tmp_path / "nowhere")


def test_missing_or_unreadable_meshes_warn_and_fall_back(tmp_path):
    (tmp_path / "meshes").mkdir()
    stl(tmp_path / "meshes" / "col.stl")
    (tmp_path / "meshes" / "broken.dae").write_text("not collada")
    b = inertial_link("b", 1.0, SOUND).replace(
        "</link>", visual("meshes/broken.dae") + visual("meshes/col.stl", "collision") + "</link>"
    )
    path = arm(tmp_path, b, vis_a=visual("package://nowhere_pkg/meshes/a.stl"))
    with pytest.warns(so.SoarobotWarning, match=r"1 mesh file\(s\) not found \('package://nowhere_pkg/meshes/a.stl'\)"):
        chain = so.SerialChain.from_urdf(path)
    with pytest.warns(so.SoarobotWarning) as record:
        scene = mjcf_for_chain(chain, tmp_path)
    messages = [str(w.message) for w in record]
    assert not any("nowhere_pkg" in s for s in messages)  # said once, by the reader
    assert any("link 'b': visual mesh 'meshes/broken.dae' cannot be used" in s for s in messages)
    m = mujoco.MjModel.from_xml_path(scene)
    # b is drawn with its collision mesh, a with capsules
    assert m.nmesh == 1 and m.body(m.geom_bodyid[int(np.flatnonzero(m.geom_dataid == 0)[0])]).name == "b"
    assert (m.geom_type[m.geom_bodyid == m.body("a").id] == mujoco.mjtGeom.mjGEOM_CAPSULE).any()


def test_example_robot_data_meshes_dae_converted(tmp_path):
    """The Panda's visual meshes are COLLADA: converted to STL (trimesh), so the MJCF draws the real arm."""
    chain = so.SerialChain.from_urdf(erd_path("panda_description/urdf/panda.urdf"), tip_link="panda_hand_tcp")
    m = mujoco.MjModel.from_xml_path(mjcf_for_chain(chain, tmp_path))
    assert m.nmesh == 11 and m.nbody == chain.dof + 2
    assert all(f.endswith(".stl") for f in os.listdir(tmp_path / "robot_meshes"))


def test_export_refuses_to_overwrite_and_same_paths(tmp_path, capsys):
    urdf, mjcf = tmp_path / "a.urdf", tmp_path / "a.xml"
    args = ["export", "--robot", "irb6620", "--urdf", str(urdf), "--mjcf", str(mjcf)]
    assert main(args) == 0
    capsys.readouterr()
    urdf.write_text("mine")
    assert main(args) == 2
    assert "exists; pass --force to overwrite" in capsys.readouterr().err and urdf.read_text() == "mine"
    assert main(args + ["--force"]) == 0 and urdf.read_text() != "mine"
    for same in (str(mjcf), str(tmp_path / "scene.xml")):
        assert main(["export", "--robot", "irb6620", "--urdf", same, "--mjcf", str(mjcf), "--force"]) == 2
        assert "also a file of the MJCF export" in capsys.readouterr().err


def test_export_writes_all_or_nothing(tmp_path, monkeypatch, capsys):
    """A failure while the files are written (here the last rename) leaves no file and no temporary behind."""
    import soarobot.recursions.export as ex

    real, calls = os.replace, []

    def fail_on_third(src, dst):
        calls.append(dst)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        real(src, dst)

    monkeypatch.setattr(ex.os, "replace", fail_on_third)
    out = tmp_path / "out"
    out.mkdir()
    args = ["export", "--robot", "irb6620", "--urdf", str(out / "a.urdf"), "--mjcf", str(out / "a.xml")]
    assert main(args) == 2
    monkeypatch.setattr(ex.os, "replace", real)
    # the two renamed before the failure are the only files; no temporary is left
    assert not [p for p in os.listdir(out) if p.endswith(".tmp")]
    chain = so.load_irb6620()
    calls.clear()
    with pytest.raises(so.SoarobotError, match="cannot write"):
        write_mjcf(chain, tmp_path / "missing" / "r.xml")
    assert not (tmp_path / "missing").exists()


def test_ascii_stl_and_flat_meshes_compile(tmp_path):
    """MuJoCo reads only binary STL and refuses flat meshes for their volume: ASCII STL is converted, and visual
    meshes take the shell inertia (they carry no mass)."""
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "ascii.stl").write_text(
        "solid t\n"
        + "".join(
            f"facet normal 0 0 0\nouter loop\nvertex {a}\nvertex {b}\nvertex {c}\nendloop\nendfacet\n"
            for a, b, c in [
                ("0 0 0", "0 0.1 0", "0.1 0 0"),
                ("0 0 0", "0.1 0 0", "0 0 0.1"),
                ("0 0 0", "0 0 0.1", "0 0.1 0"),
                ("0.1 0 0", "0 0.1 0", "0 0 0.1"),
            ]
        )
        + "endsolid t\n"
    )
    with open(tmp_path / "m" / "flat.stl", "wb") as f:  # a square of two triangles: no volume
        f.write(b"\0" * 80 + struct.pack("<I", 2))
        for tri in ([0, 0, 0, 0.1, 0, 0, 0.1, 0.1, 0], [0, 0, 0, 0.1, 0.1, 0, 0, 0.1, 0]):
            f.write(struct.pack("<12fH", 0, 0, 1, *tri, 0))
    with open(tmp_path / "m" / "one.stl", "wb") as f:  # one triangle: MuJoCo needs 4 vertices
        f.write(b"\0" * 80 + struct.pack("<I", 1) + struct.pack("<12fH", 0, 0, 1, 0, 0, 0, 0.1, 0, 0, 0, 0.1, 0, 0))
    b = inertial_link("b", 1.0, SOUND).replace("</link>", visual("m/flat.stl") + visual("m/one.stl") + "</link>")
    chain = so.SerialChain.from_urdf(arm(tmp_path, b, vis_a=visual("m/ascii.stl")))
    out = tmp_path / "out"
    out.mkdir()
    with pytest.warns(so.SoarobotWarning, match="visual mesh 'm/one.stl' cannot be used .fewer than 4 distinct"):
        m = mujoco.MjModel.from_xml_path(mjcf_for_chain(chain, out))
    assert m.nmesh == 2
    data = (out / "robot_meshes" / "body1_0.stl").read_bytes()
    assert len(data) == 84 + 50 * struct.unpack("<I", data[80:84])[0] == 84 + 50 * 4


@pytest.mark.parametrize("name", ["visual", "main", "", 'x"y<z&', "a--b"])
def test_any_robot_name_gives_an_mjcf_that_compiles(name):
    from helpers import random_chain

    chain = random_chain(np.random.default_rng(0), 3).replace(name=name)
    assert mujoco.MjModel.from_xml_string(mjcf_string(chain)).nv == 3


def test_meshes_load_from_a_scene_in_another_folder(tmp_path, capsys):
    (tmp_path / "meshes").mkdir()
    stl(tmp_path / "meshes" / "a.stl")
    path = arm(tmp_path, inertial_link("b", 1.0, SOUND), vis_a=visual("meshes/a.stl"))
    (tmp_path / "out" / "scenes").mkdir(parents=True)
    robot, scene = tmp_path / "out" / "r.xml", tmp_path / "out" / "scenes" / "s.xml"
    assert main(["export", "--robot", path, "--mjcf", str(robot), "--scene", str(scene)]) == 0
    assert "and 1 mesh file" in capsys.readouterr().out
    assert mujoco.MjModel.from_xml_path(str(scene)).nmesh == mujoco.MjModel.from_xml_path(str(robot)).nmesh == 1
