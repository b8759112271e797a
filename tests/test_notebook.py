"""docs/notebooks/own-arm.ipynb, the notebook tutorial, runs: executed by a Jupyter kernel (nbclient), its
outputs checked (the validation below 1e-8, the runs' numbers, figures inline), and its cells what
scripts/make_notebook.py writes."""

from __future__ import annotations

import re
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "docs" / "notebooks" / "own-arm.ipynb"

nbformat = pytest.importorskip("nbformat", reason="the test extra installs nbformat, nbclient and ipykernel")
nbclient = pytest.importorskip("nbclient")


def text_of(cell) -> str:
    return "".join(
        o.get("text", "") + "".join(o.get("data", {}).get("text/plain", "")) for o in cell.get("outputs", [])
    )


def test_notebook_cells_are_the_scripts():
    sys.path.insert(0, str(ROOT / "scripts"))
    import make_notebook

    nb = nbformat.read(str(NOTEBOOK), as_version=4)
    assert [(c.cell_type, c.source) for c in nb.cells] == [
        ("markdown" if k == "md" else "code", t) for k, t in make_notebook.CELLS
    ], "run scripts/make_notebook.py"
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit it without outputs"


def test_notebook_runs(tmp_path):
    nb = nbformat.read(str(NOTEBOOK), as_version=4)
    start = time.perf_counter()
    nbclient.NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    ).execute()
    took = time.perf_counter() - start
    code = [c for c in nb.cells if c.cell_type == "code"]
    for c in code:
        errors = [o for o in c.outputs if o.output_type == "error"]
        assert not errors, errors
    out = "\n".join(text_of(c) for c in code)
    m = re.search(r"validation: max relative difference (\S+), below 1e-8: True", out)
    assert m and float(m.group(1)) < 1e-8, out[:2000]
    rms = {k: float(v) for k, v in re.findall(r"^(ctc|slotine-li)\s+rms joint error (\S+) rad", out, re.M)}
    assert set(rms) == {"ctc", "slotine-li"} and all(0 < v < 0.1 for v in rms.values()), rms
    assert "identification of ur5" in out
    m = re.search(r"with the CAD model (\S+) rad, with the identified model (\S+) rad", out)
    assert m and float(m.group(2)) < float(m.group(1)), out[-1500:]
    images = [o for c in code for o in c.outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 3
    assert (tmp_path / "ur5-identified" / "model.toml").is_file()
    print(f"notebook executed in {took:.0f} s")
