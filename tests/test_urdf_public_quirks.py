"""Quirks of public URDFs outside example-robot-data (pybullet_data, gym-ignition-models, rtb-data), each
reproduced by a small hand-made file: an XML declaration with version "0.0", relative ``file://`` mesh URIs,
``package://`` URIs whose package is no folder above the URDF, and a lower position limit above the upper one.
Each file loads, equals Pinocchio read from the same file, and its MJCF (with meshes) compiles."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from helpers import pin_model, rel_err
from test_core_chain import joint, link
from test_export_adjust_meshes import stl

import soarobot as so
from soarobot.recursions.export import mjcf_for_chain

ARM = '<link name="base"/>' + link("a") + link("b") + joint("j1", "base", "a") + joint("j2", "a", "b", axis="1 0 0")


def with_mesh(uri: str) -> str:
    return ARM.replace(
        '<link name="base"/>',
        f'<link name="base"><visual><geometry><mesh filename="{uri}"/></geometry></visual></link>',
    )


def urdf(path, body, decl='<?xml version="1.0"?>'):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f'{decl}\n<robot name="quirk">{body}</robot>')
    return str(path)


def agrees_with_pinocchio(path, chain):
    model, _ = pin_model(path, chain)
    data = model.createData()
    rng = np.random.default_rng(3)
    q, qd, qdd = rng.uniform(-1, 1, size=(3, chain.dof))
    assert rel_err(so.inverse_dynamics(chain, q, qd, qdd), pin.rnea(model, data, q, qd, qdd)) < 1e-9
    M = pin.crba(model, data, q)
    assert rel_err(so.mass_matrix(chain, q), np.triu(M) + np.triu(M, 1).T) < 1e-9


@pytest.mark.parametrize(
    "decl", ['<?xml version="0.0" ?>', "<?xml version='2.0' encoding='utf-8'?>", "", '\n\n\n<?xml version="1.0"?>']
)
def test_the_xml_declarations_version_is_not_read(tmp_path, decl):
    # pybullet_data declares version "0.0", or writes blank lines before the declaration: libxml2 refuses
    # both, Pinocchio's reader (TinyXML2) reads them
    path = urdf(tmp_path / "v.urdf", ARM, decl)
    chain = so.SerialChain.from_urdf(path)
    assert chain.dof == 2
    agrees_with_pinocchio(path, chain)


def test_a_declaration_after_markup_is_still_refused(tmp_path):
    # as Pinocchio refuses it
    path = urdf(tmp_path / "late.urdf", ARM, '<!-- generated -->\n<?xml version="1.0"?>')
    with pytest.raises(so.SoarobotError, match="not well-formed XML: XML declaration allowed only at the start"):
        so.SerialChain.from_urdf(path)


@pytest.mark.parametrize(
    "layout,uri,mesh",
    [
        # gym-ignition-models: file:// followed by a path relative to the URDF's folder
        ("flat", "file://meshes/base.stl", "meshes/base.stl"),
        # pybullet_data: package://meshes/… for the meshes folder beside the URDF
        ("flat", "package://meshes/base.stl", "meshes/base.stl"),
        # rtb-data: PKG/urdf/arm.urdf names its meshes package://PKG_support/…, kept in the package root
        ("ros", "package://arm_support/meshes/base.stl", "meshes/base.stl"),
    ],
)
def test_mesh_uris_of_public_packages_resolve_inside_the_model_folder(tmp_path, layout, uri, mesh):
    root = tmp_path / "arm_description"
    path = urdf(root / ("urdf" if layout == "ros" else "") / "arm.urdf", with_mesh(uri))
    (root / mesh).parent.mkdir(parents=True, exist_ok=True)
    stl(root / mesh)
    chain = so.SerialChain.from_urdf(path)
    assert [v.path for v in chain.visuals] == [str((root / mesh).resolve())]
    out = tmp_path / "out"
    out.mkdir()
    m = mujoco.MjModel.from_xml_path(mjcf_for_chain(chain, out))
    assert m.nmesh == 1
    agrees_with_pinocchio(path, chain)


@pytest.mark.parametrize(
    "uri,match",
    [
        ("file://localhost/etc/passwd", "scheme or host soarobot does not read"),
        ("file://../outside.stl", "lie outside the package root"),
    ],
)
def test_relative_file_uris_stay_inside_the_model_folder(tmp_path, uri, match):
    stl(tmp_path / "outside.stl")
    path = urdf(tmp_path / "m" / "arm.urdf", with_mesh(uri))
    with pytest.warns(so.SoarobotWarning, match=f"1 mesh .*{match}.*'{uri}'"):
        chain = so.SerialChain.from_urdf(path)
    assert chain.visuals[0].path is None


def test_package_fallback_reads_nothing_outside_the_package_root(tmp_path):
    # outside.stl lies beside the package root: the ROS-layout fallback may not climb to it
    stl(tmp_path / "outside.stl")
    path = urdf(tmp_path / "pkg" / "urdf" / "arm.urdf", with_mesh("package://other/../outside.stl"))
    with pytest.warns(so.SoarobotWarning, match="lie outside the package root"):
        assert so.SerialChain.from_urdf(path).visuals[0].path is None
    path = urdf(tmp_path / "pkg" / "urdf" / "arm.urdf", with_mesh("package://other/missing.stl"))
    with pytest.warns(
        so.SoarobotWarning,
        match=r"1 mesh file\(s\) not found \('package://other/missing.stl'\); "
        "looked in",
    ):
        so.SerialChain.from_urdf(path)


def test_lower_limit_above_upper_means_no_limit(tmp_path):
    # pybullet's cube_no_rotation.urdf: prismatic joints with lower 1, upper -1, i.e. unlimited
    body = ARM.replace('<limit lower="-2" upper="2"', '<limit lower="1" upper="-1"', 1)
    path = urdf(tmp_path / "free.urdf", body)
    with pytest.warns(
        so.SoarobotWarning,
        match=r"joint 'j1' has lower limit 1 above upper limit -1; read as no "
        r"position limit",
    ) as rec:
        chain = so.SerialChain.from_urdf(path)
    assert len(rec) == 1
    assert chain.lower[0] == -np.inf and chain.upper[0] == np.inf and chain.upper[1] == 2.0
    agrees_with_pinocchio(path, chain)
    with pytest.raises(so.SoarobotError, match="joint 'j1' has lower limit 1 above upper limit -1.*strict"):
        so.SerialChain.from_urdf(path, strict=True)


def test_an_obj_of_several_objects_keeps_all_its_faces(tmp_path):
    # pybullet_data's Panda meshes: MuJoCo's own OBJ reader keeps one object's faces of a file of several
    corners = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
    quads = [(1, 4, 3, 2), (5, 6, 7, 8), (1, 2, 6, 5), (2, 3, 7, 6), (3, 4, 8, 7), (4, 1, 5, 8)]
    lines = [f"v {0.1 * x} {0.1 * y} {0.1 * z}" for x, y, z in corners] + ["vt 0 0", "vn 0 0 1"]
    for i, (a, b, c, d) in enumerate(quads):
        if i % 3 == 0:
            lines.append(f"o part{i}")
        ref = "//1" if i < 3 else "/1/1"  # two face formats, as CAD exporters mix them
        lines += [f"f {a}{ref} {b}{ref} {c}{ref}", f"f {a}{ref} {c}{ref} {d}{ref}"]
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "box.obj").write_text("\n".join(lines) + "\n")
    chain = so.SerialChain.from_urdf(urdf(tmp_path / "arm.urdf", with_mesh("package://meshes/box.obj")))
    out = tmp_path / "out"
    out.mkdir()
    m = mujoco.MjModel.from_xml_path(mjcf_for_chain(chain, out))
    assert m.nmesh == 1 and m.mesh_facenum[0] == 12


@pytest.mark.parametrize("unit,size", [('<unit meter="0.0254" name="inch"/>', 0.0254 * 4), ("", 4.0)])
def test_collada_meshes_are_scaled_by_their_unit(tmp_path, unit, size):
    # rtb-data's KUKA meshes are SketchUp exports in inches; RViz and Gazebo scale COLLADA by its unit
    import trimesh

    dae = trimesh.creation.box((4, 4, 4)).export(file_type="dae")
    dae = dae.decode() if isinstance(dae, bytes) else dae
    (tmp_path / "link.dae").write_text(dae.replace("<up_axis>", unit + "<up_axis>", 1))
    chain = so.SerialChain.from_urdf(urdf(tmp_path / "arm.urdf", with_mesh("link.dae")))
    out = tmp_path / "out"
    out.mkdir()
    m = mujoco.MjModel.from_xml_path(mjcf_for_chain(chain, out))
    assert m.nmesh == 1
    assert np.ptp(m.mesh_vert, axis=0) == pytest.approx([size] * 3, rel=1e-6)


def test_inspect_names_a_damping_time_constant_near_the_control_period(tmp_path):
    # pybullet_data's iiwa: damping 0.5 N·m·s/rad on a wrist of about 1e-3 kg·m², a 2 ms time constant
    from soarobot.recursions.model_report import damping_time_constant, describe

    light = (
        link("b", m=0.05, ixx=1e-4, iyy=1e-4, izz=1e-4)
        .replace('ixy="0.01" ixz="-0.02"', 'ixy="0" ixz="0"')
        .replace('iyz="0.015"', 'iyz="0"')
    )
    body = ARM.replace(link("b"), light).replace("</joint>", '<dynamics damping="0.5"/></joint>')
    chain = so.SerialChain.from_urdf(urdf(tmp_path / "damped.urdf", body))
    name, tau = damping_time_constant(chain)
    M = so.mass_matrix(chain, np.zeros(2))
    assert name == "j2" and tau == pytest.approx(M[1, 1] / 0.5, rel=1e-12) and tau < 0.02
    assert f"damping: joint 'j2' has time constant {tau * 1e3:.3g} ms" in describe(chain)
    assert damping_time_constant(so.SerialChain.from_urdf(urdf(tmp_path / "free.urdf", ARM))) is None


def test_a_malformed_mesh_scale_drops_that_mesh_only(tmp_path):
    # pybullet_data's racecar_differential.urdf writes scale="1 1 1 1"; Pinocchio reads the file
    stl(tmp_path / "a.stl")
    body = with_mesh("a.stl").replace('<mesh filename="a.stl"/>', '<mesh filename="a.stl" scale="1 1 1 1"/>')
    path = urdf(tmp_path / "arm.urdf", body)
    with pytest.warns(
        so.SoarobotWarning,
        match=r"link 'base' mesh scale must be 3 numbers, got '1 1 1 1'; "
        r"visual mesh 'a.stl' is not drawn",
    ):
        chain = so.SerialChain.from_urdf(path)
    assert chain.visuals == ()
    agrees_with_pinocchio(path, chain)
    body = body.replace('scale="1 1 1 1"', 'scale="2 2 nan"')
    with pytest.warns(so.SoarobotWarning, match="mesh scale is not finite"):
        so.SerialChain.from_urdf(urdf(tmp_path / "nan.urdf", body))
