"""Transcripts of the docs that are run again here, so they stay what the commands print (issue 31, item 6):
the unstable-loop example of docs/command-line.md, the bad sweep files of docs/sweep.md, and the study's
banner (its count of controllers, as docs/tutorial-own-robot.md shows it)."""

from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace

from soarobot.cli import main

DOCS = Path(__file__).resolve().parents[1] / "docs"


def transcript(page: str, command: str) -> list[str]:
    """The lines after ``$ command`` in a page's code block, up to the next prompt."""
    text = (DOCS / page).read_text(encoding="utf-8")
    block = text.split(f"$ {command}\n", 1)[1]
    return block.split("\n$ ", 1)[0].split("\n```", 1)[0].splitlines()


def test_unstable_loop_transcript(tmp_path, monkeypatch, capfd):
    command = "soarobot simulate --control-dt 0.2 --physics-dt 0.2 --duration 4 --allow-unstable --out runs/coarse"
    shown = [line for line in transcript("command-line.md", command) if line.startswith("soarobot ")]
    assert len(shown) == 4  # the loop check, MuJoCo's warning, the saturation, the failure
    monkeypatch.chdir(tmp_path)
    assert main(command.split()[1:]) == 1
    printed = [line for line in capfd.readouterr().err.splitlines() if line.startswith("soarobot ")]
    assert printed == shown
    assert (tmp_path / "runs" / "coarse" / "run.json").is_file()  # the partial run


def test_bad_sweep_files_shown_and_refused(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    for name in ("bad.toml", "bad2.toml"):
        contents = transcript("sweep.md", f"cat {name}")
        assert any(line.startswith("[grid]") for line in contents), name
        (tmp_path / name).write_text("\n".join(contents) + "\n", encoding="utf-8")
        shown = transcript("sweep.md", f"soarobot sweep {name}")
        assert main(["sweep", name]) == 2
        assert capfd.readouterr().err.splitlines() == shown[:1]
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
            p for p in ("bad.toml", "bad2.toml") if (tmp_path / p).exists()
        )  # nothing written


def test_study_banner_counts_the_controllers():
    from soarobot.study.runner import _count_text

    def scenarios(*counts):
        return [SimpleNamespace(controllers=("c",) * k) for k in counts]

    assert _count_text(scenarios(4, 4)) == "2 scenarios × 4 controllers"
    assert _count_text(scenarios(5)) == "1 scenario × 5 controllers"
    assert _count_text(scenarios(1)) == "1 scenario × 1 controller"
    assert _count_text(scenarios(4, 6, 5)) == "3 scenarios × 4–6 controllers"
    shown = (DOCS / "tutorial-own-robot.md").read_text(encoding="utf-8")
    m = re.search(r"soarobot study: (\d+) scenarios × (\d+) controllers = (\d+) runs", shown)
    assert m and int(m.group(1)) * int(m.group(2)) == int(m.group(3))
