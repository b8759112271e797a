"""xacro input: a .xacro expanded by the xacro package with arguments from the API and the command line, then
read as a URDF; the expanded URDF kept in a simulate run's folder."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from helpers import robosuite_assets

import soarobot as so
from soarobot.cli import main

XACRO = """<?xml version="1.0"?>
<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="twolink">
  <xacro:arg name="mass" default="2.0"/>
  <xacro:macro name="limb" params="name parent axis">
    <link name="${name}">
      <inertial><mass value="$(arg mass)"/><origin xyz="0 0 0.2"/>
        <inertia ixx="0.02" iyy="0.02" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    </link>
    <joint name="${name}_joint" type="revolute"><parent link="${parent}"/><child link="${name}"/>
      <origin xyz="0 0 0.4"/><axis xyz="${axis}"/><limit lower="-2" upper="2" effort="50" velocity="2"/></joint>
  </xacro:macro>
  <link name="base"/>
  <xacro:limb name="upper" parent="base" axis="0 0 1"/>
  <xacro:limb name="lower" parent="upper" axis="0 1 0"/>
</robot>
"""


def _write(tmp_path):
    path = tmp_path / "desc" / "urdf" / "twolink.urdf.xacro"
    path.parent.mkdir(parents=True)
    path.write_text(XACRO)
    return str(path)


def test_a_xacro_with_an_argument_and_a_macro(tmp_path):
    path = _write(tmp_path)
    chain = so.load_robot(path)
    assert chain.joint_names == ("upper_joint", "lower_joint") and np.allclose(chain.masses, 2.0)
    heavy = so.load_robot(path, xacro_args={"mass": "5.5"})
    assert np.allclose(heavy.masses, 5.5)
    broken = tmp_path / "broken.xacro"
    broken.write_text(XACRO.replace("${axis}", "${no_such_property}"))
    with pytest.raises(so.SoarobotError, match=r"xacro .*broken.xacro: cannot be expanded: .*no_such_property"):
        so.load_robot(broken)


def test_xacro_arguments_on_the_command_line_and_the_run_folder(tmp_path, capsys):
    path = _write(tmp_path)
    assert main(["inspect", path, "--xacro-arg", "mass:=3.25"]) == 0
    assert "mass 3.25" in capsys.readouterr().out
    out = tmp_path / "run"
    assert (
        main(
            [
                "--quiet",
                "simulate",
                "--robot",
                path,
                "--xacro-arg",
                "mass:=3.25",
                "--plant",
                "soa",
                "--duration",
                "0.05",
                "--out",
                str(out),
                "--no-figures",
            ]
        )
        == 0
    )
    kept = out / "model" / "twolink.urdf"
    assert kept.is_file() and 'value="3.25"' in kept.read_text()
    config = json.loads((out / "config.json").read_text())
    assert config["scenario"]["robot"] == str(kept)
    with pytest.raises(SystemExit) as e:
        main(["inspect", path, "--xacro-arg", "bad"])
    assert e.value.code == 2


def test_a_real_xacro_robosuite_panda():
    assets = robosuite_assets()
    if assets is None:
        if os.environ.get("CI"):
            pytest.fail("robosuite's assets are missing under CI (.ci/run unpacks them)")
        pytest.skip("robosuite's assets not found (set SOAROBOT_ROBOSUITE_ASSETS, as .ci/run does)")
    path = assets / "bullet_data" / "panda_description" / "urdf" / "panda_arm.urdf.xacro"
    chain = so.load_robot(path)
    assert chain.dof == 7 and chain.joint_names[0] == "panda_joint1"
    assert sum(v.path is not None for v in chain.visuals) == len(chain.visuals) > 0  # package:// resolved


@pytest.mark.parametrize("name", ["big.urdf.xacro", "big.toml"])
def test_model_files_have_a_size_limit(tmp_path, name):
    from soarobot.model.chain import MAX_URDF_BYTES

    path = tmp_path / name
    with open(path, "wb") as f:
        f.truncate(MAX_URDF_BYTES + 1)  # sparse
    with pytest.raises(
        so.SoarobotError,
        match=rf"{name} is {MAX_URDF_BYTES + 1} bytes, more than the "
        rf"{MAX_URDF_BYTES} accepted",
    ):
        so.load_robot(path)
