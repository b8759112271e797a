"""The committed IRB 6620 files are exactly what the writers produce from the parameter file today."""

import mujoco
import numpy as np
import pytest

import soarobot as so
from soarobot.recursions.export import mjcf_string, scene_string, urdf_string


@pytest.mark.parametrize(
    "path, make",
    [
        (so.irb6620_urdf_path, lambda c: urdf_string(c)),
        (so.irb6620_mjcf_path, lambda c: mjcf_string(c)),
        (so.irb6620_scene_path, lambda c: scene_string("irb6620.xml", c.name)),
    ],
)
def test_committed_file_is_regenerated_identically(path, make):
    assert path().read_text() == make(so.load_irb6620()), (
        f"{path().name} is stale: run `soarobot export --robot irb6620 --urdf models/irb6620/irb6620.urdf "
        "--mjcf models/irb6620/irb6620.xml`"
    )


def test_shipped_scene_compiles_with_our_masses():
    chain = so.load_irb6620()
    m = mujoco.MjModel.from_xml_path(str(so.irb6620_scene_path()))
    assert (m.nu, m.njnt, m.nsite, m.nkey) == (6, 6, 1, 1)
    assert np.array_equal(m.body_mass[2:], chain.masses)
    assert m.body_mass[:2].sum() == 0.0
    assert [m.actuator(i).name for i in range(6)] == list(chain.joint_names)
    assert np.allclose(m.actuator_ctrlrange, np.c_[-chain.effort_limits, chain.effort_limits], rtol=0, atol=0)


def test_export_makes_its_output_folders(tmp_path, capsys):
    """`soarobot export --mjcf out/arm.xml`, as its --help shows it, with out/ not there yet."""
    from soarobot.cli import main

    mjcf, urdf = tmp_path / "out" / "deep" / "arm.xml", tmp_path / "other" / "arm.urdf"
    assert main(["export", "--robot", "irb6620", "--mjcf", str(mjcf), "--urdf", str(urdf)]) == 0
    assert mjcf.is_file() and (mjcf.parent / "scene.xml").is_file() and urdf.is_file()
    assert main(["export", "--robot", "irb6620", "--mjcf", str(mjcf)]) == 2
    assert "exists; pass --force to overwrite" in capsys.readouterr().err
