"""The lean install: `pip install soarobot` runs the main job; a command whose extra is missing says which to
install, in one line with exit 2 (soarobot.foundation.extras, pyproject.toml's optional dependencies).

The extras' modules are hidden in a subprocess (``sys.modules[name] = None``, which makes them unimportable
and unfound), so this runs in the test environment, where everything is installed."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from soarobot.foundation import extras

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
HIDDEN = [m for modules in extras.EXTRAS.values() for m in modules] + ["yourdfpy"]


def _run(argv: list[str], cwd) -> subprocess.CompletedProcess:
    code = "import sys; sys.modules.update(dict.fromkeys(%r)); from soarobot.cli import main; sys.exit(main(%r))" % (
        HIDDEN,
        argv,
    )
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]),
        "MPLBACKEND": "Agg",
    }
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


def test_the_extras_name_the_optional_dependencies_of_pyproject():
    """EXTRAS lists the import names of pyproject's sweep and identify extras, and none of them is a
    dependency of the lean install."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    names = {
        "distributed": "distributed",
        "dask": "dask",
        "pyarrow": "pyarrow",
        "cvxpy": "cvxpy",
        "clarabel": "clarabel",
    }
    for extra, modules in extras.EXTRAS.items():
        declared = {
            d.split(">")[0].split("=")[0].split("[")[0].strip() for d in project["optional-dependencies"][extra]
        }
        assert declared == {names[m] for m in modules}, extra
    core = {d.split(">")[0].split("=")[0].split("<")[0].split(";")[0].strip() for d in project["dependencies"]}
    assert not core & set(names.values()) and "yourdfpy" not in core


@pytest.mark.parametrize(
    "argv, extra", [(["sweep", "--quick", "--workers", "0"], "sweep"), (["identify", "--quick"], "identify")]
)
def test_a_command_without_its_extra_says_which_to_install(tmp_path, argv, extra):
    r = _run(argv + ["--out", str(tmp_path / "out")], tmp_path)
    assert r.returncode == 2, r.stderr[-2000:]
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and f"pip install 'soarobot[{extra}]'" in lines[0], r.stderr
    assert not (tmp_path / "out").exists()


def test_the_main_job_runs_without_the_extras(tmp_path):
    """simulate and a quick study scenario run with every extra's module unimportable."""
    r = _run(["simulate", "--duration", "0.2", "--no-figures", "--out", str(tmp_path / "sim")], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "sim" / "results.npz").is_file()
    r = _run(
        ["study", "--quick", "--only", "sine-known", "--jobs", "1", "--no-figures", "--out", str(tmp_path / "st")],
        tmp_path,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert "sine-known" in r.stdout and (tmp_path / "st" / "summary.json").is_file()
