"""The command line: help for every command with examples and exit codes, one-line errors, exit codes,
--quiet and --debug in either position, and a fast top-level help that imports no command module."""

from __future__ import annotations

import subprocess
import sys

import pytest

from soarobot import cli
from soarobot.cli import COMMANDS, EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED, main
from soarobot.foundation.errors import SoarobotError


def test_top_level_help_lists_every_command_and_the_exit_codes(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for name, _, help_text in COMMANDS:
        assert name in out
    assert "examples:" in out
    for code in ("0 ", "1 ", "2 ", "130"):
        assert f"\n  {code}" in out


def test_top_level_help_imports_no_command_module():
    code = (
        "import sys\nfrom soarobot.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('numba', 'mujoco', 'pinocchio', 'matplotlib', 'soarobot.model.chain') if m in sys.modules))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip().splitlines()[-1] == "[]"


@pytest.mark.parametrize("name", [c[0] for c in COMMANDS])
def test_every_command_has_help_with_examples_and_exit_status(name, capsys):
    with pytest.raises(SystemExit) as e:
        main([name, "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: soarobot {name}")
    assert "examples:\n  soarobot " + name in out
    assert "exit status" in out
    assert "--quiet" in out and "--debug" in out


def test_no_command_prints_help_and_fails(capsys):
    assert main([]) == EXIT_BAD_INPUT
    assert "COMMAND" in capsys.readouterr().out


def test_usage_error_exits_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["animate"])  # RUN_DIR and --out missing
    assert e.value.code == 2
    assert "required" in capsys.readouterr().err


def test_bad_input_is_one_line_without_traceback_and_debug_shows_it(tmp_path, capsys):
    argv = ["export", "--robot", str(tmp_path / "missing.urdf"), "--urdf", str(tmp_path / "x.urdf")]
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("soarobot export: error: robot ")
    assert "Traceback" not in err and "missing.urdf" in err
    with pytest.raises(SoarobotError, match="no such file"):
        main(["--debug"] + argv)
    with pytest.raises(SoarobotError):
        main(argv + ["--debug"])  # the switch works after the command too


def _fake_command(monkeypatch, exc):
    import soarobot.cli.export as mod

    def run(args):
        raise exc

    monkeypatch.setattr(mod, "run", run)


def test_internal_error_is_one_line_exit_1(monkeypatch, capsys):
    _fake_command(monkeypatch, TypeError("unexpected\nthing"))
    assert main(["export", "--robot", "irb6620"]) == EXIT_FAILED
    err = capsys.readouterr().err
    assert (
        err == "soarobot export: internal error: TypeError: unexpected thing (rerun with --debug for the traceback)\n"
    )
    with pytest.raises(TypeError):
        main(["--debug", "export", "--robot", "irb6620"])


def test_os_error_is_bad_input(monkeypatch, capsys):
    _fake_command(monkeypatch, PermissionError(13, "Permission denied", "/x"))
    assert main(["export", "--robot", "irb6620"]) == EXIT_BAD_INPUT
    assert "Permission denied" in capsys.readouterr().err


def test_interrupt_exits_130(monkeypatch, capsys):
    _fake_command(monkeypatch, KeyboardInterrupt())
    assert main(["export", "--robot", "irb6620"]) == EXIT_INTERRUPTED
    assert capsys.readouterr().err == "soarobot export: interrupted\n"


def test_quiet_in_either_position(tmp_path, capsys):
    for argv in (["--quiet", "export"], ["export", "-q"]):
        out = tmp_path / f"{len(argv[0])}.urdf"
        assert main(argv + ["--robot", "irb6620", "--urdf", str(out)]) == 0
        assert out.is_file()
        assert capsys.readouterr().out == ""
    assert main(["export", "--robot", "irb6620", "--urdf", str(tmp_path / "v.urdf")]) == 0
    assert "wrote" in capsys.readouterr().out


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.startswith("soarobot ")


def test_progress_printer(capsys):
    cli.progress_printer("frames")(0.5)
    cli.progress_printer("frames", quiet=True)(0.5)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "frames  50.0 %" in err


def test_simulate_offers_every_registered_law_with_its_own_gains(tmp_path, capsys):
    """The passivity law is on the command line through the registry alone: --lam reaches it (its config says
    Λ = 8) and --kp, a gain it does not have, is refused in one line."""
    import json

    out = tmp_path / "run"
    argv = [
        "simulate",
        "--controller",
        "passivity",
        "--plant",
        "soa",
        "--duration",
        "0.2",
        "--lam",
        "8",
        "--no-figures",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["controller"]["type"] == "passivity" and config["controller"]["lam"] == [8.0] * 6
    capsys.readouterr()
    assert main(["simulate", "--controller", "passivity", "--kp", "3", "--out", str(tmp_path / "x")]) == EXIT_BAD_INPUT
    assert "--kp do not apply to controller 'passivity'" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, said",
    [
        (["--trajectory", "point-to-point", "--goal", "0.1"], "--goal: q_end must have shape (6,), got (1,)"),
        (["--trajectory", "ellipse", "--start", "0.1", "0.2"], "--start: q_start must have shape (6,), got (2,)"),
        (["--amplitude", "0.1", "0.2"], "--amplitude: amplitude must be one number or 6 numbers"),
    ],
)
def test_a_bad_trajectory_option_is_named_as_the_option(tmp_path, capsys, argv, said):
    """The library names its parameter (q_end); the command line says which option set it (--goal)."""
    assert main(["simulate", *argv, "--duration", "0.1", "--no-figures", "--out", str(tmp_path / "r")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()  # the run's banner, then the one line of the error
    assert said in lines[-1] and sum("error" in line for line in lines) == 1, lines
    assert not (tmp_path / "r").exists()
