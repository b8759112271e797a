"""docs/python-api.md runs as written: its ```python blocks executed in order, in one namespace, in an empty
folder (a block after `<!-- not run by the tests: REASON -->` is only compiled; one after `<!-- needs an OpenGL
backend -->` runs where offscreen rendering works)."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

PAGE = Path(__file__).resolve().parents[1] / "docs" / "python-api.md"
BLOCK = re.compile(r"(?:<!-- (?P<note>[^\n]*?) -->\n)?^```python\n(?P<code>.*?)^```$", re.S | re.M)
COMMANDS = ("simulate", "study", "validate", "export", "inspect", "identify", "sweep", "animate", "bench")


def blocks():
    return [(m["note"], m["code"]) for m in BLOCK.finditer(PAGE.read_text(encoding="utf-8"))]


def gl_problem() -> str | None:
    from soarobot import render

    try:
        render.gl_backend()
    except Exception as e:  # the reason, shown by the skip
        return str(e)
    return None


def test_every_command_has_a_section():
    text = PAGE.read_text(encoding="utf-8")
    for command in COMMANDS:
        assert re.search(rf"^## `soarobot {command}\b", text, re.M), command


def test_page_runs_as_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "python_api_page"}
    out = io.StringIO()
    ran, skipped = 0, []
    for k, (note, code) in enumerate(blocks()):
        where = f"{PAGE.name} block {k + 1}"
        compiled = compile(code, where, "exec")
        if note and note.startswith("not run by the tests:"):
            assert len(note) > len("not run by the tests: ") + 10, f"{where}: say why it is not run"
            skipped.append(where)
            continue
        if note == "needs an OpenGL backend" and gl_problem() is not None:
            skipped.append(where)
            continue
        assert note is None or note == "needs an OpenGL backend", f"{where}: unknown note {note!r}"
        with contextlib.redirect_stdout(out):
            exec(compiled, namespace)
        ran += 1
    text = out.getvalue()
    assert ran >= 10 and len(skipped) <= 2, (ran, skipped)
    # what the snippets printed and wrote: the checks they make, and their files
    assert "inverse dynamics" in text and "SOA" in text
    assert namespace["report"].passed and namespace["report"].worst < 1e-8
    assert (tmp_path / "run-act" / "results.npz").is_file()
    assert (tmp_path / "export" / "irb6620.urdf").is_file() and (tmp_path / "export" / "scene.xml").is_file()
    assert (tmp_path / "study" / "summary.md").is_file() and (tmp_path / "sweep" / "results.parquet").is_file()
    assert namespace["sweep_summary"]["runs"] == 4
    assert (tmp_path / "ident" / "measured_robot.toml").is_file()
    # the identified model tracks the measured robot better than the CAD one
    assert namespace["with_identified"].metrics["rms"] < namespace["cad"].metrics["rms"]
    assert namespace["identified"].joint_names == namespace["irb"].joint_names
    if gl_problem() is None:
        assert (tmp_path / "run-act.gif").stat().st_size > 1000
    else:
        pytest.skip(f"ran all but the animate block: {gl_problem()}")
