"""The model files ship as package data: a plain (non-editable) install can load the IRB 6620."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_models_link_points_at_the_one_source():
    link = ROOT / "src" / "soarobot" / "models"
    assert link.is_symlink() and link.resolve() == (ROOT / "models").resolve()


def test_wheel_ships_the_model_and_loads_it(tmp_path):
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(ROOT)],
        check=True,
        capture_output=True,
    )
    wheel = next(tmp_path.glob("soarobot-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    for f in ("irb6620.toml", "irb6620.urdf", "irb6620.xml", "scene.xml"):
        assert f"soarobot/models/irb6620/{f}" in names
    target = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(target)
    code = (
        "import soarobot as so, mujoco; c = so.load_irb6620(); assert so.irb6620_urdf_path().is_file(); "
        "m = mujoco.MjModel.from_xml_path(str(so.irb6620_scene_path())); "
        "print(so.__file__, c.dof, m.nu, round(float(c.masses.sum()), 1))"
    )
    env = dict(os.environ, PYTHONPATH=str(target))
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, check=True, capture_output=True, text=True
    ).stdout.split()
    assert out[0].startswith(str(target)) and out[1:] == ["6", "6", "617.5"]
