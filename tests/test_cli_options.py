"""Issue 33 item 2: every option of every `soarobot` command is exercised by a test that passes it and asserts
what it changes (a number, a file's content, a configuration field, or an error naming the bad value).

OPTION_TESTS maps (command, option) to the tests that do so ("name" here, "file.py::name" elsewhere). The
options come from the argument parser itself, so an option added without an entry here fails
test_every_parser_option_has_a_test; each named test must exist and mention the option in its own source (its
body, decorators, the fixtures it takes and the module-level tables and helpers it names).

The tests below cover what no other test did: the robot options (--tip-link, --xacro-arg, --package-path,
--lenient) on every command that reads a robot, every simulate trajectory and controller parameter, the
camera and speed of animate and view, --debug and --quiet on every command, bench's outputs, the sweep file
argument, --quick and --dashboard, and --group of study. Commands run through soarobot.cli.main and the files
they write are read back."""

from __future__ import annotations

import argparse
import ast
import functools
import importlib
import json
import os
import pkgutil
import re
import struct
from pathlib import Path

import numpy as np
import pytest

import soarobot as so
from soarobot import cli
from soarobot.cli import main

TESTS = Path(__file__).resolve().parent

# ------------------------------------------------------------------------------------------------------------
# the table
# ------------------------------------------------------------------------------------------------------------
ROBOT_OPTION_TESTS = {
    "--tip-link": ("test_tip_link_reaches_every_robot_command",),
    "--xacro-arg": ("test_xacro_arg_reaches_every_robot_command",),
    "--package-path": ("test_package_path_reaches_every_robot_command",),
    "--lenient": ("test_lenient_reaches_every_robot_command",),
}
GLOBAL_SWITCH_TESTS = {
    "--debug": ("test_debug_after_every_command_shows_the_traceback",),
    "--quiet": ("test_quiet_after_every_command",),
}
SIMULATE = "test_simulate_option_reaches_the_run"

OPTION_TESTS: dict[tuple[str, str], tuple[str, ...]] = {
    # top level
    ("soarobot", "--version"): ("test_cli.py::test_version",),
    ("soarobot", "--debug"): ("test_cli.py::test_bad_input_is_one_line_without_traceback_and_debug_shows_it",),
    ("soarobot", "--quiet"): ("test_cli.py::test_quiet_in_either_position",),
    # export
    **{("export", o): t for o, t in {**GLOBAL_SWITCH_TESTS, **ROBOT_OPTION_TESTS}.items()},
    ("export", "--robot"): ("test_export_mjcf.py::test_cli_export_irb6620_matches_shipped",),
    ("export", "--urdf"): ("test_export_mjcf.py::test_cli_export_erd_arm",),
    ("export", "--mjcf"): ("test_export_mjcf.py::test_cli_export_irb6620_matches_shipped",),
    ("export", "--scene"): ("test_export_adjust_meshes.py::test_meshes_load_from_a_scene_in_another_folder",),
    ("export", "--no-visuals"): ("test_export_no_visuals_leaves_the_geometry_out",),
    ("export", "--force"): ("test_export_adjust_meshes.py::test_export_refuses_to_overwrite_and_same_paths",),
    # inspect
    **{("inspect", o): t for o, t in {**GLOBAL_SWITCH_TESTS, **ROBOT_OPTION_TESTS}.items()},
    ("inspect", "path"): ("test_urdf_loading.py::test_inspect_shows_the_model",),
    ("inspect", "--strict"): (
        "test_urdf_loading.py::test_triangle_inequality_warns_once_per_merged_body_and_strict_refuses",
    ),
    # validate
    **{("validate", o): t for o, t in {**GLOBAL_SWITCH_TESTS, **ROBOT_OPTION_TESTS}.items()},
    ("validate", "--robot"): ("test_validate_samples_seed_json_and_robot",),
    ("validate", "--samples"): ("test_validate_samples_seed_json_and_robot",),
    ("validate", "--seed"): ("test_validate_samples_seed_json_and_robot",),
    ("validate", "--json"): ("test_validate_samples_seed_json_and_robot",),
    # simulate
    **{("simulate", o): t for o, t in {**GLOBAL_SWITCH_TESTS, **ROBOT_OPTION_TESTS}.items()},
    **{
        ("simulate", o): (SIMULATE,)
        for o in (
            "--controller",
            "--trajectory",
            "--mass-factor",
            "--duration",
            "--csv",
            "--no-figures",
            "--plant",
            "--mjcf",
            "--control-dt",
            "--physics-dt",
            "--integrator",
            "--acceleration",
            "--filter-cutoff",
            "--noise",
            "--loop",
            "--offset",
            "--amplitude",
            "--frequency",
            "--phase",
            "--start",
            "--goal",
            "--move-time",
            "--semi-axes",
            "--centre",
            "--plane",
            "--period",
            "--csv-path",
            "--boundary",
            "--kp",
            "--kv",
            "--gamma",
            "--lam",
            "--regressor",
        )
    },
    ("simulate", "--out"): ("test_runs.py::test_simulate_writes_a_complete_run_folder",),
    ("simulate", "--hands"): ("test_tree_control.py::test_simulate_runs_the_dual_arm_scenario",),
    ("simulate", "--force"): ("test_runs.py::test_simulate_writes_a_complete_run_folder",),
    ("simulate", "--robot"): (
        "test_urdf_xacro.py::test_xacro_arguments_on_the_command_line_and_the_run_folder",
        "test_tip_link_reaches_every_robot_command",
    ),
    ("simulate", "--model"): ("test_model_file.py::test_the_command_line_takes_a_model_file_and_refuses_other_joints",),
    ("simulate", "--plant-model"): (
        "test_closing_the_loop.py::test_the_documented_pair_of_commands_gives_the_reported_numbers",
    ),
    ("simulate", "--friction-feedforward"): (
        "test_closing_the_loop.py::test_the_documented_pair_of_commands_gives_the_reported_numbers",
    ),
    ("simulate", "--seed"): ("test_simulate_seed_draws_the_noise",),
    ("simulate", "--allow-unstable"): (
        "test_reliability_faults.py::test_divergence_stops_the_run_saves_it_and_marks_it",
    ),
    ("simulate", "--plant-preset"): ("test_plant_realistic.py::test_simulate_command_takes_the_preset_and_parts",),
    ("simulate", "--plant-set"): ("test_plant_realistic.py::test_simulate_command_takes_the_preset_and_parts",),
    ("simulate", "--saturation"): ("test_saturation.py::test_simulate_takes_saturation_for_the_adaptive_laws",),
    # animate and view
    **{("animate", o): t for o, t in GLOBAL_SWITCH_TESTS.items()},
    ("animate", "run_dir"): ("test_render.py::test_animate_mp4_has_the_expected_frames",),
    ("animate", "--out"): ("test_render.py::test_animate_mp4_has_the_expected_frames",),
    ("animate", "--fps"): ("test_render.py::test_animate_mp4_has_the_expected_frames",),
    ("animate", "--width"): ("test_render.py::test_animate_mp4_has_the_expected_frames",),
    ("animate", "--height"): ("test_render.py::test_animate_mp4_has_the_expected_frames",),
    ("animate", "--force"): ("test_render.py::test_animate_mp4_has_the_expected_frames",),
    ("animate", "--mjcf"): ("test_animate_mjcf_speed_and_camera",),
    ("animate", "--speed"): ("test_animate_mjcf_speed_and_camera",),
    ("animate", "--azimuth"): ("test_animate_mjcf_speed_and_camera",),
    ("animate", "--elevation"): ("test_animate_mjcf_speed_and_camera",),
    ("animate", "--html"): (
        "test_render_html.py::test_page_draws_the_robot_and_the_scrubber_moves_it",
        "test_render_html.py::test_page_data_and_refusals",
    ),
    **{("view", o): t for o, t in GLOBAL_SWITCH_TESTS.items()},
    ("view", "run_dir"): ("test_render.py::test_view_without_display_says_so", "test_view_passes_its_options"),
    ("view", "--mjcf"): ("test_view_passes_its_options",),
    ("view", "--speed"): ("test_view_passes_its_options",),
    ("view", "--once"): (
        "test_view_passes_its_options",
        "test_reliability_api.py::test_view_on_a_display_that_cannot_be_opened_exits_2",
    ),
    # study
    **{("study", o): t for o, t in GLOBAL_SWITCH_TESTS.items()},
    ("study", "--group"): (
        "test_study_group_runs_that_group_only",
        "test_study_uncertainty.py::test_the_command_line_refuses_only_with_group",
    ),
    ("study", "--out"): ("test_study_thesis.py::test_quick_study_writes_every_file",),
    ("study", "--only"): ("test_reliability_names.py::test_only_the_same_name_twice_runs_it_once",),
    ("study", "--quick"): (
        "test_study_thesis.py::test_quick_study_writes_every_file",
        "test_study_group_runs_that_group_only",
    ),
    ("study", "--config"): ("test_study_group_runs_that_group_only",),
    ("study", "--jobs"): ("test_study_jobs_is_checked_and_used",),
    ("study", "--resume"): ("test_study_uncertainty.py::test_payload_unknown_figures_and_resume",),
    ("study", "--force"): (
        "test_reliability_runfolders.py::test_a_second_study_into_a_locked_folder_is_refused_and_writes_nothing",
        "test_study_force_overwrites_a_finished_study",
    ),
    ("study", "--no-figures"): ("test_study_group_runs_that_group_only",),
    # sweep
    **{("sweep", o): t for o, t in GLOBAL_SWITCH_TESTS.items()},
    ("sweep", "config"): ("test_sweep_file_quick_and_quiet",),
    ("sweep", "--out"): ("test_sweep_file_quick_and_quiet",),
    ("sweep", "--scheduler"): ("test_sweep.py::test_local_cluster_table_and_summary",),
    ("sweep", "--workers"): (
        "test_reliability_sweep.py::test_workers_have_an_upper_limit",
        "test_sweep_file_quick_and_quiet",
    ),
    ("sweep", "--dashboard"): ("test_sweep_dashboard_is_checked_naming_the_value",),
    ("sweep", "--resume"): ("test_sweep.py::test_interrupted_sweep_exits_130_and_resume_runs_only_the_rest",),
    ("sweep", "--force"): ("test_reliability_sweep.py::test_force_keeps_a_figures_folder_soarobot_did_not_write",),
    ("sweep", "--quick"): ("test_sweep_file_quick_and_quiet",),
    ("sweep", "--no-figures"): ("test_sweep_file_quick_and_quiet",),
    # identify
    **{("identify", o): t for o, t in GLOBAL_SWITCH_TESTS.items()},
    ("identify", "--robot"): ("test_identify_options.py::test_identify_tip_link_ends_the_chain_there",),
    ("identify", "--tip-link"): ("test_identify_options.py::test_identify_tip_link_ends_the_chain_there",),
    ("identify", "--from-csv"): ("test_identification.py::test_identify_command_from_csv",),
    ("identify", "--from-run"): ("test_jointcsv.py::test_identify_from_a_simulate_run_folder",),
    ("identify", "--payload"): (
        "test_formulas_identification.py::test_payload_command_reports_against_the_rated_payload",
    ),
    ("identify", "--out"): ("test_identification.py::test_identify_command_from_csv",),
    ("identify", "--seed"): (
        "test_identify_options.py::test_identify_seed_repeats_and_changes_the_run",
        "test_identify_options.py::test_identify_payload_seed_noise_and_periods",
    ),
    ("identify", "--noise"): ("test_identify_options.py::test_identify_payload_seed_noise_and_periods",),
    ("identify", "--torque-noise"): (
        "test_identify_options.py::test_identify_torque_noise_raises_the_error_figures",
        "test_identify_options.py::test_identify_payload_seed_noise_and_periods",
    ),
    ("identify", "--periods"): (
        "test_identify_options.py::test_identify_periods_records_more_samples",
        "test_identify_options.py::test_identify_payload_seed_noise_and_periods",
    ),
    ("identify", "--cutoff"): ("test_identify_options.py::test_identify_cutoff_is_used_and_reported",),
    ("identify", "--min-speed"): (
        "test_identification.py::test_identify_command_from_csv",
        "test_identification.py::test_a_min_speed_outside_its_range_is_refused_in_one_line",
    ),
    ("identify", "--compare"): ("test_closing_the_loop.py::test_the_identified_model_beats_cad_on_the_measured_robot",),
    ("identify", "--plant-preset"): ("test_identify_options.py::test_identify_on_the_industrial_plant",),
    ("identify", "--torque-constant-error"): ("test_identify_options.py::test_identify_on_the_industrial_plant",),
    ("identify", "--quick"): ("test_identify_options.py::test_identify_quick_shortens_the_excitation_search",),
    # compile
    **{("compile", o): t for o, t in GLOBAL_SWITCH_TESTS.items()},
    ("compile", "--plant"): ("test_compile_command.py::test_a_compiled_job_is_what_a_later_run_loads",),
    ("compile", "--preset"): ("test_compile_command.py::test_compile_options_are_checked",),
    ("compile", "--only"): ("test_compile_command.py::test_a_compiled_job_is_what_a_later_run_loads",),
    ("compile", "--jobs"): ("test_compile_command.py::test_compile_options_are_checked",),
    ("compile", "--background"): ("test_compile_command.py::test_the_background_compile_leaves_when_another_runs",),
    # bench
    **{("bench", o): t for o, t in GLOBAL_SWITCH_TESTS.items()},
    ("bench", "--robot"): ("test_bench_outputs",),
    ("bench", "--quick"): ("test_bench_outputs",),
    ("bench", "--json"): ("test_bench_outputs",),
    ("bench", "--output"): ("test_bench_outputs",),
    ("bench", "--plot"): ("test_bench_outputs",),
    ("bench", "--batch"): ("test_bench_outputs",),
}


# Every shipped study group and sweep file (issue 33 item 2): the tests that run it in quick form and assert its
# outputs; the groups come from soarobot.study.scenarios.GROUPS, the sweep files from src/soarobot/sweep/*.toml.
SHIPPED_TESTS: dict[str, tuple[str, ...]] = {
    "group thesis": (
        "test_study_thesis.py::test_summary_numbers_come_from_the_runs",  # all 11, --quick (4 s)
        "test_study_thesis.py::test_ratio_columns_are_recomputed_from_the_records",
    ),
    "group uncertainty": (
        "test_shipped_files.py::test_tiny_study_metrics_and_summary_come_from_the_records",
        "test_shipped_files.py::test_tiny_study_runs_what_each_group_says",
    ),
    "group disturbance": (
        "test_shipped_files.py::test_tiny_study_metrics_and_summary_come_from_the_records",
        "test_shipped_files.py::test_tiny_study_runs_what_each_group_says",
        "test_study_group_runs_that_group_only",
    ),
    "group realistic": ("test_study_realistic_quick.py::test_realistic_scenario_quick",),  # all 9, seeds 0 and 1
    "group tree": ("test_study_tree.py::test_the_tree_group_runs_on_baxters_19_joints",),  # Baxter, 2 s
    "sweep irb6620-noise.toml": ("test_shipped_files.py::test_shipped_sweep_quick_draw_columns_come_from_its_runs",),
    "sweep irb6620-uncertainty.toml": (
        "test_shipped_files.py::test_shipped_sweep_quick_draw_columns_come_from_its_runs",
    ),
    "sweep irb6620-payload.toml": (
        "test_sweep_payload.py::test_shipped_payload_example_quick_draw_runs_its_study_laws_compiled",
    ),
}


def test_every_shipped_group_and_sweep_file_has_a_quick_test():
    from soarobot.study.scenarios import GROUPS

    sweeps = sorted(TESTS.parent.joinpath("src", "soarobot", "sweep").glob("*.toml"))
    shipped = {f"group {g}" for g in GROUPS} | {f"sweep {p.name}" for p in sweeps}
    assert set(SHIPPED_TESTS) == shipped, sorted(shipped ^ set(SHIPPED_TESTS))
    for what, refs in SHIPPED_TESTS.items():
        for ref in refs:
            path, name = _resolve(ref)
            source = _source_of_test(path, name) if path.is_file() else None
            assert source is not None, f"{what}: no test {ref}"
            if what.startswith("sweep"):
                assert "SWEEPS" in source or what.split()[1] in source, (what, ref)
            elif what != "group thesis":  # the thesis group is what `soarobot study` runs by default
                group = what.split()[1]
                assert group in source or "BASES" in source, (what, ref)
            else:
                assert '"study", "--quick"' in source, (what, ref)


def parser_options() -> dict[tuple[str, str], argparse.Action]:
    """Every option of the top-level parser and of each command's parser, keyed (command, first option string)
    (a positional argument by its name); --help is left out."""
    found = {}
    top = cli._parser()
    for a in top._actions:
        if a.option_strings and not isinstance(a, argparse._HelpAction):
            found[("soarobot", a.option_strings[0])] = a
    for name, _module, _help in cli.COMMANDS:
        p = cli._parser(name)
        (sub,) = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        for a in sub.choices[name]._actions:
            if not isinstance(a, argparse._HelpAction):
                found[(name, a.option_strings[0] if a.option_strings else a.dest)] = a
    return found


def test_every_parser_option_has_a_test():
    options = parser_options()
    missing = sorted(set(options) - set(OPTION_TESTS))
    stale = sorted(set(OPTION_TESTS) - set(options))
    assert not missing, f"options without a test in OPTION_TESTS: {missing}"
    assert not stale, f"OPTION_TESTS names options the parser does not have: {stale}"
    assert {c for c, _ in options} == {"soarobot", *(c[0] for c in cli.COMMANDS)}


def _resolve(ref: str) -> tuple[Path, str]:
    file, _, name = ref.rpartition("::")
    return (TESTS / file if file else Path(__file__)), name


@functools.lru_cache(maxsize=None)
def _parsed(path: Path) -> tuple[list[str], ast.Module]:
    src = path.read_text(encoding="utf-8")
    return src.splitlines(), ast.parse(src)


def _segment(lines: list[str], node) -> str:
    return "\n".join(lines[node.lineno - 1 : node.end_lineno])


@functools.lru_cache(maxsize=None)
def _source_of_test(path: Path, name: str) -> str | None:
    """The test's source with its decorators, the fixtures it takes and the module-level names it refers to
    (tables, helpers, fixtures), two levels deep; None if the module has no such test."""
    lines, tree = _parsed(path)
    top = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            top[node.name] = node
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for t in node.targets if isinstance(node, ast.Assign) else [node.target]:
                if isinstance(t, ast.Name):
                    top[t.id] = node
    node = top.get(name)
    if not isinstance(node, ast.FunctionDef):
        return None
    seen, parts, todo = {name}, [], [(node, 0)]
    while todo:
        n, depth = todo.pop()
        parts.append(_segment(lines, n))
        if isinstance(n, ast.FunctionDef):
            parts += [_segment(lines, d) for d in n.decorator_list]
            names = {a.arg for a in n.args.args}
        else:
            names = set()
        names |= {x.id for x in ast.walk(n) if isinstance(x, ast.Name)}
        if depth < 2:
            for other in sorted(names - seen):
                if other in top:
                    seen.add(other)
                    todo.append((top[other], depth + 1))
    return "\n".join(parts)


def test_every_named_test_exists_and_passes_its_option():
    problems = []
    for (command, option), refs in OPTION_TESTS.items():
        assert refs, (command, option)
        for ref in refs:
            path, name = _resolve(ref)
            source = _source_of_test(path, name) if path.is_file() else None
            if source is None:
                problems.append(f"{command} {option}: no test {ref}")
                continue
            if option.startswith("-"):
                spelled = (
                    [option]
                    if command == "soarobot" or option not in ("--quiet", "--debug")
                    else [option, "-q"]
                    if option == "--quiet"
                    else [option]
                )
                if not any(s in source for s in spelled):
                    problems.append(f"{command} {option}: {ref} does not pass it")
            if (
                command != "soarobot"
                and f'"{command}"' not in source
                and f"'{command}'" not in source
                and command not in ("view",)
                and not re.search(rf"\b{command}\b", source)
            ):
                problems.append(f"{command} {option}: {ref} does not run the {command} command")
    assert not problems, "\n".join(problems)


# ------------------------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------------------------
ROBOT_COMMANDS = ("export", "inspect", "validate", "simulate")


def _link(name: str, mass: float, moments=(0.02, 0.02, 0.01), visual: str = "") -> str:
    ixx, iyy, izz = moments
    return (
        f'<link name="{name}"><inertial><mass value="{mass}"/><origin xyz="0 0 0.2"/>'
        f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial>{visual}</link>'
    )


def _joint(name: str, parent: str, child: str, axis: str) -> str:
    return (
        f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="0 0 0.4"/><axis xyz="{axis}"/><limit lower="-2" upper="2" effort="50" velocity="2"/>'
        f"</joint>"
    )


def tri_urdf(name="tri", prefix="", moments_c=(0.02, 0.02, 0.01), visual_a="") -> str:
    """Three revolute joints j1-j3 moving links a, b, c (joint and robot names may take a prefix)."""
    return (
        f'<?xml version="1.0"?>\n<robot name="{prefix}{name}"><link name="base"/>'
        + _link("a", 2.0, visual=visual_a)
        + _link("b", 1.5)
        + _link("c", 1.0, moments_c)
        + _joint(f"{prefix}j1", "base", "a", "0 0 1")
        + _joint(f"{prefix}j2", "a", "b", "0 1 0")
        + _joint(f"{prefix}j3", "b", "c", "0 1 0")
        + "</robot>\n"
    )


def write(path: Path, text: str) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return str(path)


def write_stl(path: Path) -> None:
    """A binary STL tetrahedron, 0.1 m."""
    v = [(0, 0, 0), (0.1, 0, 0), (0, 0.1, 0), (0, 0, 0.1)]
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    data = b"\0" * 80 + struct.pack("<I", len(faces))
    for f in faces:
        data += struct.pack("<12fH", 0.0, 0.0, 0.0, *v[f[0]], *v[f[1]], *v[f[2]], 0)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)


def run_robot_command(command: str, robot: str, extra: list, folder: Path, capsys) -> tuple[int, str, str]:
    """``command`` on ``robot`` (a cheap form of each: one validation sample, 20 ms of simulation), its output
    files in ``folder``; returns (exit status, stdout, stderr)."""
    folder.mkdir(parents=True, exist_ok=True)
    argv = {
        "inspect": ["inspect", robot],
        "export": ["export", "--robot", robot, "--urdf", str(folder / "r.urdf"), "--mjcf", str(folder / "r.xml")],
        "validate": ["validate", "--robot", robot, "--samples", "1"],
        "simulate": ["simulate", "--robot", robot, "--duration", "0.02", "--no-figures", "--out", str(folder / "run")],
    }[command]
    capsys.readouterr()
    code = main(argv + list(extra))
    out, err = capsys.readouterr()
    return code, out, err


def chain_seen(command: str, folder: Path, out: str) -> dict:
    """What the command worked on: its joint names (validate: the number of joints) and its tip link."""
    if command == "inspect":
        names = re.findall(r"^\s+\d+ (\S+)\s+revolute", out, flags=re.M)
        tip = re.search(r"base '[^']*', tip '([^']*)'", out).group(1)
        return {"dof": len(names), "names": names, "tip": tip}
    if command == "export":
        chain = so.SerialChain.from_urdf(folder / "r.urdf")
        return {"dof": chain.dof, "names": list(chain.joint_names), "tip": chain.tip_name, "robot": chain.name}
    if command == "validate":
        m = re.search(r"SerialChain\('([^']*)', dof=(\d+), joints=\w+, tip='([^']*)'", out)
        return {"dof": int(m.group(2)), "tip": m.group(3), "robot": m.group(1)}
    config = json.loads((folder / "run" / "config.json").read_text())
    return {"dof": len(config["joint_names"]), "names": config["joint_names"], "tip": None, "config": config}


# ------------------------------------------------------------------------------------------------------------
# the robot options on every command that reads a robot
# ------------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("command", ROBOT_COMMANDS)
def test_tip_link_reaches_every_robot_command(command, tmp_path, capsys):
    """--tip-link b ends the three-joint chain at link b: two joints; a link that is not there is refused,
    naming it."""
    robot = write(tmp_path / "tri.urdf", tri_urdf())
    code, out, err = run_robot_command(command, robot, [], tmp_path / "whole", capsys)
    assert code == 0, err
    whole = chain_seen(command, tmp_path / "whole", out)
    assert whole["dof"] == 3
    code, out, err = run_robot_command(command, robot, ["--tip-link", "b"], tmp_path / "b", capsys)
    assert code == 0, err
    cut = chain_seen(command, tmp_path / "b", out)
    assert cut["dof"] == 2 and cut.get("names", ["j1", "j2"]) == ["j1", "j2"]
    if command in ("inspect", "validate"):
        assert cut["tip"] == "b" and whole["tip"] == "c"
    if command == "simulate":
        assert cut["config"]["scenario"]["tip_link"] == "b"
        assert np.load(tmp_path / "b" / "run" / "results.npz")["q"].shape[1] == 2
    code, out, err = run_robot_command(command, robot, ["--tip-link", "nope"], tmp_path / "bad", capsys)
    errors = [line for line in err.splitlines() if "error" in line]
    assert code == 2 and len(errors) == 1 and "tip_link 'nope' is not a link" in errors[0], err


XACRO = """<?xml version="1.0"?>
<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="tri">
  <xacro:arg name="prefix" default="x_"/>
  <xacro:arg name="last" default="revolute"/>
  <link name="base"/>
  LINKS
  JOINTS
</robot>
"""


@pytest.mark.parametrize("command", ROBOT_COMMANDS)
def test_xacro_arg_reaches_every_robot_command(command, tmp_path, capsys):
    """A .xacro whose arguments name the joints (`prefix`, default x_) and make the last one revolute or fixed
    (`last`): with --xacro-arg prefix:=left_ --xacro-arg last:=fixed the chain is left_j1, left_j2; without,
    x_j1 to x_j3; a malformed argument is refused naming it."""
    body = tri_urdf(prefix="$(arg prefix)").split('<link name="base"/>')[1].split("</robot>")[0]
    links = "".join(re.findall(r"<link .*?</link>", body))
    joints = "".join(re.findall(r"<joint .*?</joint>", body))
    last = joints.rindex('type="revolute"')
    joints = joints[:last] + 'type="$(arg last)"' + joints[last + len('type="revolute"') :]
    robot = write(tmp_path / "desc" / "tri.urdf.xacro", XACRO.replace("LINKS", links).replace("JOINTS", joints))
    for extra, prefix, dof in (
        ([], "x_", 3),
        (["--xacro-arg", "prefix:=left_", "--xacro-arg", "last:=fixed"], "left_", 2),
    ):
        folder = tmp_path / prefix
        code, out, err = run_robot_command(command, robot, extra, folder, capsys)
        assert code == 0, err
        seen = chain_seen(command, folder, out)
        assert seen["dof"] == dof, seen
        if "names" in seen:
            assert seen["names"] == [f"{prefix}j{k}" for k in range(1, dof + 1)], seen
        if command == "simulate":  # the run keeps the URDF the arguments expanded to, and runs on it
            kept = Path(seen["config"]["scenario"]["robot"])
            assert kept == folder / "run" / "model" / "tri.urdf"
            assert ('type="fixed"' in kept.read_text()) == bool(extra) and f'"{prefix}j1"' in kept.read_text()
    with pytest.raises(SystemExit) as e:
        main([command, *(["--robot"] if command != "inspect" else []), robot, "--xacro-arg", "prefix=left_"])
    assert e.value.code == 2 and "expected NAME:=VALUE, got 'prefix=left_'" in capsys.readouterr().err


@pytest.mark.parametrize("command", ROBOT_COMMANDS)
def test_package_path_reaches_every_robot_command(command, tmp_path, capsys, monkeypatch):
    """A package:// mesh found only through --package-path: without it one warning says it is missing, with it
    there is none, inspect counts it found and export copies it beside the MJCF."""
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    ws = tmp_path / "ws"
    write_stl(ws / "tri_meshes" / "meshes" / "a.stl")
    visual = '<visual><geometry><mesh filename="package://tri_meshes/meshes/a.stl"/></geometry></visual>'
    robot = write(tmp_path / "desc" / "urdf" / "tri.urdf", tri_urdf(visual_a=visual))
    code, out, err = run_robot_command(command, robot, [], tmp_path / "without", capsys)
    assert code == 0, err
    assert "mesh file(s) not found" in out + err
    code, out, err = run_robot_command(command, robot, ["--package-path", str(ws)], tmp_path / "with", capsys)
    assert code == 0, err
    assert "not found" not in out + err, out + err
    if command == "inspect":
        assert "meshes: 1 visual, 0 collision\n" in out
    if command == "export":
        copied = list((tmp_path / "with").rglob("*.stl"))
        assert len(copied) == 1 and copied[0].read_bytes() == (ws / "tri_meshes" / "meshes" / "a.stl").read_bytes()
        assert not list((tmp_path / "without").rglob("*.stl"))
    if command == "simulate":
        config = json.loads((tmp_path / "with" / "run" / "config.json").read_text())
        assert config["scenario"]["robot_options"]["package_path"] == [str(ws)]


@pytest.mark.parametrize("command", ROBOT_COMMANDS)
def test_lenient_reaches_every_robot_command(command, tmp_path, capsys):
    """Link c with a negative principal moment: refused naming the link without --lenient; with it accepted,
    the moment clipped to 0, with a warning."""
    robot = write(tmp_path / "tri.urdf", tri_urdf(moments_c=(-1e-4, 0.02, 0.01)))
    code, out, err = run_robot_command(command, robot, [], tmp_path / "strict", capsys)
    assert code == 2 and "link 'c'" in err and "negative principal moment" in err and "--lenient" in err, err
    code, out, err = run_robot_command(command, robot, ["--lenient"], tmp_path / "lenient", capsys)
    assert "accepted with --lenient" in out + err
    if command == "validate":  # compared: Pinocchio reads the URDF's negative moment, MuJoCo the clipped one
        assert code == 1 and "MJCF adjustment: link 'c': principal moments [0, 0.01, 0.02]" in out, out
    else:
        assert code == 0, err
    if command == "inspect":
        assert re.search(r"^\s+c\s+mass 1\s+com .* moments \[0, ", out, flags=re.M), out
    if command == "export":
        with pytest.warns(so.SoarobotWarning, match=r"link 'c': principal moments \[0.0, 0.01, 0.02\]"):
            back = so.SerialChain.from_urdf(tmp_path / "lenient" / "r.urdf")  # the clipped moment, written
        assert np.linalg.eigvalsh(back.inertias[2])[0] == pytest.approx(0.0, abs=1e-12)
    if command == "simulate":
        config = json.loads((tmp_path / "lenient" / "run" / "config.json").read_text())
        assert config["scenario"]["robot_options"] == {"lenient": True}


# ------------------------------------------------------------------------------------------------------------
# --debug and --quiet after every command
# ------------------------------------------------------------------------------------------------------------
def _bad_input(command: str, tmp: Path) -> list[str]:
    """A cheap bad input for each command, refused before any real work."""
    missing = str(tmp / "missing.urdf")
    return {
        "export": ["export", "--robot", missing, "--urdf", str(tmp / "x.urdf")],
        "inspect": ["inspect", missing],
        "validate": ["validate", "--robot", missing],
        "simulate": ["simulate", "--robot", missing, "--out", str(tmp / "run")],
        "animate": ["animate", str(tmp / "no-run"), "--out", str(tmp / "v.mp4")],
        "view": ["view", str(tmp / "no-run")],
        "study": ["study", "--config", str(tmp / "missing.toml"), "--out", str(tmp / "s")],
        "sweep": ["sweep", str(tmp / "missing.toml"), "--out", str(tmp / "s"), "--workers", "0"],
        "identify": ["identify", "--robot", missing, "--out", str(tmp / "i")],
        "bench": ["bench", "--batch", "0"],
        "compile": ["compile", "--jobs", "0"],
    }[command]


@pytest.mark.parametrize("command", [c[0] for c in cli.COMMANDS])
def test_debug_after_every_command_shows_the_traceback(command, tmp_path, capsys):
    """Bad input is one line and exit 2; `COMMAND ... --debug` raises it instead (the traceback)."""
    argv = _bad_input(command, tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if "error" in line]
    assert len(errors) == 1 and errors[0].startswith(f"soarobot {command}: error: ") and "Traceback" not in err, err
    with pytest.raises(so.SoarobotError) as e:
        main(argv + ["--debug"])
    assert str(e.value).splitlines()[0] in errors[0]


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """A 0.1 s simulate run folder, for animate and view."""
    out = tmp_path_factory.mktemp("run") / "run"
    assert main(["-q", "simulate", "--duration", "0.1", "--no-figures", "--out", str(out)]) == 0
    return out


@pytest.fixture
def fake_view(monkeypatch):
    """soarobot.render.view replaced by a recorder (no display here)."""
    calls = []
    render = _library_module("view", "render")
    monkeypatch.setattr(render, "view", lambda run_dir, **kw: calls.append((str(run_dir), kw)))
    return calls


def _library_module(attr: str, name: str):
    """The soarobot module named ``name`` (a flat module or one inside a package) that defines ``attr``."""
    for info in pkgutil.walk_packages(so.__path__, "soarobot."):
        if info.name.rsplit(".", 1)[-1] == name and not info.name.startswith("soarobot.cli"):
            mod = importlib.import_module(info.name)
            if hasattr(mod, attr):
                return mod
    raise AssertionError(f"no soarobot module {name} with {attr}")


def _quiet_case(command: str, tmp: Path, short_run: Path, sweep_file: str) -> tuple[list, object]:
    """(argv, check(out, err, quiet)) for each command: what --quiet leaves out, and what it keeps."""
    robot = write(tmp / "tri.urdf", tri_urdf())
    n = [0]

    def fresh(name):
        n[0] += 1
        return str(tmp / f"{name}{n[0]}")

    if command == "export":
        return (
            lambda: ["export", "--robot", robot, "--urdf", fresh("x") + ".urdf"],
            lambda out, err, q: (out == "") if q else "wrote" in out,
        )
    if command == "inspect":  # no progress to leave out: the report is the result
        return (lambda: ["inspect", robot], lambda out, err, q: "3 moving joints" in out and err == "")
    if command == "validate":
        return (
            lambda: ["validate", "--robot", robot, "--samples", "1"],
            lambda out, err, q: "PASS" in out and (("SOA vs Pinocchio" in out) != q),
        )
    if command == "simulate":
        return (
            lambda: ["simulate", "--duration", "0.02", "--no-figures", "--out", fresh("run")],
            lambda out, err, q: "rms error" in out and (("simulating ctc on mujoco" in err and "100.0 %" in err) != q),
        )
    if command == "animate":
        return (
            lambda: [
                "animate",
                str(short_run),
                "--out",
                fresh("v") + ".gif",
                "--fps",
                "10",
                "--width",
                "32",
                "--height",
                "32",
            ],
            lambda out, err, q: "wrote" in out and (("rendering" in err) != q),
        )
    if command == "view":
        return (lambda: ["view", str(short_run), "--once"], lambda out, err, q: out == "" and err == "")
    if command == "study":
        return (
            lambda: [
                "study",
                "--config",
                STUDY_FILE(tmp),
                "--quick",
                "--no-figures",
                "--jobs",
                "1",
                "--group",
                "disturbance",
                "--out",
                fresh("study"),
            ],
            # --quiet keeps the results table (stdout) and drops the banner and progress (stderr)
            lambda out, err, q: "dist-mini" in out and ((err == "") if q else "soarobot study: 1 scenario" in err),
        )
    if command == "sweep":
        return (
            lambda: ["sweep", sweep_file, "--workers", "0", "--no-figures", "--out", fresh("sweep")],
            lambda out, err, q: out.startswith("3 runs: 3 ok") and (("3 draws" in err) != q),
        )
    if command == "identify":
        return (
            lambda: ["identify", "--payload", "--quick", "--out", fresh("ident")],
            lambda out, err, q: "\npayload: mass" in "\n" + out and (("excitation: 10/" in out) != q),
        )
    if command == "compile":  # no results to keep: quiet leaves out every line
        return (
            lambda: ["compile", "--only", "pdg", "--plant", "soa", "--jobs", "1"],
            lambda out, err, q: out == "" and ((err == "") if q else "[1/1] pdg's loop on the soa plant" in err),
        )
    if command == "bench":
        return (
            lambda: ["bench", "--quick", "--batch", "5", "--robot", robot],
            lambda out, err, q: "inverse dynamics" in out and (("bench:" in err) != q),
        )
    raise AssertionError(command)


@pytest.mark.parametrize("command", [c[0] for c in cli.COMMANDS])
def test_quiet_after_every_command(command, tmp_path, capsys, short_run, fake_view, fast_bench, monkeypatch):
    """`COMMAND ... --quiet` (and -q) keeps the results and leaves out the progress lines the command prints
    without it."""
    if command == "animate":
        _need_rendering()
    sweep_file = write(tmp_path / "s.toml", SWEEP.format(title="quiet"))
    make, check = _quiet_case(command, tmp_path, short_run, sweep_file)
    for switch in ([], ["--quiet"], ["-q"]):
        capsys.readouterr()
        assert main(make() + switch) == 0
        out, err = capsys.readouterr()
        assert check(out, err, bool(switch)), (switch, out[-2000:], err[-2000:])
    if command == "view":
        assert len(fake_view) == 3


# ------------------------------------------------------------------------------------------------------------
# simulate: every trajectory, controller and plant parameter
# ------------------------------------------------------------------------------------------------------------
IRB = so.load_irb6620()
START = [0.0, 0.2, -0.2, 0.0, 0.5, 0.0]
GOAL = [0.1, 0.3, -0.1, 0.1, 0.6, 0.1]


def _path_csv(folder: Path) -> str:
    t = np.linspace(0.0, 1.0, 11)
    rows = ["t [s]," + ",".join(f"joint_{k} q [rad]" for k in range(1, 7))]
    rows += [",".join(repr(float(x)) for x in (ti, *(0.1 * ti + 0.05 * k for k in range(6)))) for ti in t]
    return write(folder / "path.csv", "\n".join(rows) + "\n")


def _shipped_mjcf_copy(folder: Path) -> str:
    return write(folder / "copy" / "irb6620.xml", so.irb6620_mjcf_path().read_text())


# id: (argv, check(config, metrics, record, folder)); every run 0.05 s unless the argv says otherwise
SIMULATE_CASES = {
    "controller": (
        ["--controller", "act"],
        lambda c, m, z, f: (
            c["controller"]["type"] == "act"
            and c["controller_name"] == "act"
            and np.allclose(z["initial_masses"], IRB.masses, rtol=1e-12)
        ),
    ),
    "mass-factor": (
        ["--mass-factor", "1.5"],
        lambda c, m, z, f: (
            c["mass_factor"] == 1.5
            and np.allclose(c["controller"]["model_masses"], 1.5 * IRB.masses, rtol=1e-12)
            and np.allclose(z["true_masses"], IRB.masses, rtol=1e-12)
        ),
    ),
    "duration": (
        ["--duration", "0.07"],
        lambda c, m, z, f: m["samples"] == 70 and len(z["time"]) == 70 and c["duration"] == 0.07,
    ),
    "csv": (["--csv"], lambda c, m, z, f: np.loadtxt(f / "results.csv", delimiter=",", skiprows=1).shape[0] == 50),
    "figures": ([], lambda c, m, z, f: (f / "figures" / "tracking.png").read_bytes()[:4] == b"\x89PNG"),
    "no-figures": (["--no-figures"], lambda c, m, z, f: not (f / "figures").exists()),
    "plant": (["--plant", "soa"], lambda c, m, z, f: c["plant"]["type"] == "soa" and "mjcf" not in c["plant"]),
    "mjcf": (["--mjcf", "COPY"], lambda c, m, z, f: c["plant"]["mjcf"] == str(f.parent / "copy" / "irb6620.xml")),
    "control-dt": (
        ["--control-dt", "0.002", "--physics-dt", "0.001"],
        lambda c, m, z, f: (
            c["controller"]["dt"] == 0.002
            and c["plant"]["substeps"] == 2
            and m["samples"] == 25
            and np.allclose(np.diff(z["time"]), 0.002)
        ),
    ),
    "physics-dt": (
        ["--physics-dt", "0.0005"],
        lambda c, m, z, f: c["plant"]["physics_dt"] == 0.0005 and c["plant"]["substeps"] == 2 and m["samples"] == 50,
    ),
    "integrator": (["--integrator", "implicitfast"], lambda c, m, z, f: c["plant"]["integrator"] == "implicitfast"),
    "integrator-soa": (
        ["--plant", "soa", "--integrator", "euler"],
        lambda c, m, z, f: (c["plant"]["type"], c["plant"]["integrator"]) == ("soa", "euler"),
    ),
    "acceleration": (
        ["--controller", "act", "--acceleration", "filtered", "--filter-cutoff", "50"],
        lambda c, m, z, f: c["plant"]["acceleration"] == "filtered" and c["plant"]["filter_cutoff"] == 50,
    ),
    "noise": (["--noise", "1e-5", "2e-4", "0"], lambda c, m, z, f: c["plant"]["noise"] == [1e-5, 2e-4, 0.0]),
    "loop": (["--loop", "python"], lambda c, m, z, f: c["loop"] == "python" and c["scenario"]["loop"] == "python"),
    "joint-sine": (
        ["--offset", "0.1", "--amplitude", "0.2", "--frequency", "0.3", "--phase", "0.5"],
        lambda c, m, z, f: (
            c["trajectory"]
            == {
                "type": "joint-sine",
                "offset": [0.1] * 6,
                "amplitude": [0.2] * 6,
                "frequency": [0.3] * 6,
                "phase": [0.5] * 6,
            }
            and np.allclose(z["q_des"][0], 0.1 + 0.2 * np.sin(0.5), atol=1e-12)
            and np.allclose(z["q_des"][-1], 0.1 + 0.2 * np.sin(2 * np.pi * 0.3 * z["time"][-1] + 0.5), atol=1e-12)
        ),
    ),
    "joint-sine-per-joint": (
        ["--amplitude", "0.1", "0.2", "0.3", "0.4", "0.5", "0.6", "--phase", "1.5707963267948966"],
        lambda c, m, z, f: (
            c["trajectory"]["amplitude"] == [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
            and np.allclose(
                z["q_des"][0] - np.array(c["trajectory"]["offset"]), [0.1, 0.2, 0.3, 0.4, 0.5, 0.6], atol=1e-12
            )
        ),
    ),
    "point-to-point": (
        [
            "--trajectory",
            "point-to-point",
            "--start",
            *map(str, START),
            "--goal",
            *map(str, GOAL),
            "--move-time",
            "0.5",
        ],
        lambda c, m, z, f: (
            c["trajectory"]["type"] == "point-to-point"
            and c["trajectory"]["q_start"] == START
            and c["trajectory"]["q_end"] == GOAL
            and c["trajectory"]["duration"] == 0.5
            and np.allclose(z["q_des"][0], START, atol=1e-12)
        ),
    ),
    "ellipse": (
        [
            "--trajectory",
            "ellipse",
            "--semi-axes",
            "0.1",
            "0.05",
            "--centre",
            "1.5",
            "0",
            "1.6",
            "--plane",
            "xz",
            "--period",
            "3",
            "--start",
            *map(str, START),
        ],
        lambda c, m, z, f: (
            c["trajectory"]["type"] == "ellipse"
            and c["trajectory"]["semi_axes"] == [0.1, 0.05]
            and c["trajectory"]["centre"] == [1.5, 0.0, 1.6]
            and c["trajectory"]["plane"] == "xz"
            and c["trajectory"]["period"] == 3.0
            and c["trajectory"]["q_start"] == START
            # the desired tip starts a semi-axis from the centre and stays in the centre's plane y = 0
            and np.allclose(z["tip_des"][0, :3, 3], [1.6, 0.0, 1.6], atol=1e-9)
            and np.allclose(z["tip_des"][:, 1, 3], 0.0, atol=1e-9)
        ),
    ),
    "csv-path": (
        ["--trajectory", "csv", "--csv-path", "PATH", "--boundary", "natural"],
        lambda c, m, z, f: (
            c["trajectory"]["type"] == "csv"
            and c["trajectory"]["boundary"] == "natural"
            and c["trajectory"]["source"] == str(f.parent / "path.csv")
            and np.allclose(z["q_des"][0], [0.05 * k for k in range(6)], atol=1e-9)
        ),
    ),
    "csv-rest": (
        ["--trajectory", "csv", "--csv-path", "PATH"],
        lambda c, m, z, f: c["trajectory"]["boundary"] == "rest" and np.allclose(z["qd_des"][0], 0.0, atol=1e-12),
    ),
    "kp-kv": (
        ["--kp", "90", "--kv", "15"],
        lambda c, m, z, f: c["controller"]["Kp"] == [90.0] * 6 and c["controller"]["Kv"] == [15.0] * 6,
    ),
    "gamma-regressor": (
        ["--controller", "act", "--gamma", "123", "--regressor", "thesis"],
        lambda c, m, z, f: c["controller"]["gamma"] == [123.0] * 6 and c["controller"]["regressor"] == "thesis",
    ),
    "lam": (
        ["--controller", "slotine-li", "--lam", "7", "--gamma", "55"],
        lambda c, m, z, f: c["controller"]["lam"] == [7.0] * 6 and c["controller"]["gamma"] == [55.0] * 6,
    ),
    "trajectory": (
        ["--trajectory", "ellipse"],
        lambda c, m, z, f: c["trajectory_name"] == "ellipse" and c["trajectory"]["type"] == "ellipse",
    ),
}


@pytest.mark.parametrize("case", SIMULATE_CASES)
def test_simulate_option_reaches_the_run(case, tmp_path):
    """Each option lands in config.json (the resolved configuration) and, where it shapes the motion, in the
    record: the desired path starts where the trajectory options say."""
    argv, check = SIMULATE_CASES[case]
    argv = [_shipped_mjcf_copy(tmp_path) if a == "COPY" else _path_csv(tmp_path) if a == "PATH" else a for a in argv]
    out = tmp_path / "run"
    duration = [] if "--duration" in argv else ["--duration", "0.05"]
    figures = [] if case in ("figures", "no-figures") else ["--no-figures"]
    assert main(["-q", "simulate", *duration, *figures, "--out", str(out), *argv]) == 0
    config = json.loads((out / "config.json").read_text())
    metrics = json.loads((out / "metrics.json").read_text())
    with np.load(out / "results.npz") as z:
        arrays = {k: z[k] for k in z.files}
    record = type("Record", (), {"files": list(arrays), "__getitem__": lambda self, k: arrays[k]})()
    assert check(config, metrics, record, out), json.dumps(
        {k: config[k] for k in ("trajectory", "controller", "plant")}
    )[:3000]


def test_simulate_option_refusals_name_the_value(tmp_path, capsys):
    """Choices and values out of range are refused naming the value."""
    for argv, said in (
        (["--controller", "bogus"], "invalid choice: 'bogus'"),
        (["--trajectory", "spiral"], "invalid choice: 'spiral'"),
        (["--plane", "ab"], "invalid choice: 'ab'"),
        (["--seed", "-1"], "-1"),
        (["--boundary", "loose"], "invalid choice: 'loose'"),
        (["--regressor", "x"], "invalid choice: 'x'"),
    ):
        with pytest.raises(SystemExit) as e:
            main(["simulate", *argv, "--out", str(tmp_path / "x")])
        assert e.value.code == 2 and said in capsys.readouterr().err, argv


def test_simulate_seed_draws_the_noise(tmp_path):
    """With measurement noise, the same --seed gives the same record to the bit and another seed another."""

    def run(seed, name):
        out = tmp_path / name
        assert (
            main(
                [
                    "-q",
                    "simulate",
                    "--duration",
                    "0.05",
                    "--no-figures",
                    "--noise",
                    "1e-4",
                    "1e-3",
                    "0",
                    "--seed",
                    str(seed),
                    "--out",
                    str(out),
                ]
            )
            == 0
        )
        with np.load(out / "results.npz") as z:
            return json.loads((out / "config.json").read_text())["plant"]["seed"], z["tau"].copy()

    s3, a = run(3, "a")
    s3b, b = run(3, "b")
    s4, c = run(4, "c")
    assert (s3, s3b, s4) == (3, 3, 4)
    assert np.array_equal(a, b) and not np.allclose(a, c, rtol=0, atol=1e-9)


# ------------------------------------------------------------------------------------------------------------
# export, validate
# ------------------------------------------------------------------------------------------------------------
def test_export_no_visuals_leaves_the_geometry_out(tmp_path, capsys):
    """--no-visuals: the MJCF has no visual geoms (the shipped IRB 6620 has its meshes otherwise); the physics
    is the same."""
    import mujoco

    for name, extra in (("with", []), ("without", ["--no-visuals"])):
        assert main(["-q", "export", "--robot", "irb6620", "--mjcf", str(tmp_path / name / "r.xml"), *extra]) == 0
    a = mujoco.MjModel.from_xml_path(str(tmp_path / "with" / "scene.xml"))
    b = mujoco.MjModel.from_xml_path(str(tmp_path / "without" / "scene.xml"))
    visual = lambda m: sum(1 for g in range(m.ngeom) if m.geom_contype[g] == 0 and m.geom_bodyid[g] > 0)
    assert visual(a) >= 6 and visual(b) == 0 and a.ngeom > b.ngeom
    assert np.array_equal(a.body_mass, b.body_mass) and np.array_equal(a.body_inertia, b.body_inertia)


def test_validate_samples_seed_json_and_robot(tmp_path, capsys):
    """--json reports what --samples, --seed and --robot set; another seed draws other states (other
    differences), the same seed the same ones."""
    robot = write(tmp_path / "tri.urdf", tri_urdf())

    def report(*extra):
        capsys.readouterr()
        assert main(["validate", "--json", *extra]) == 0
        return json.loads(capsys.readouterr().out)

    a = report("--robot", robot, "--samples", "3", "--seed", "4")
    assert (a["robot"], a["samples"], a["seed"], a["urdf"]) == ("tri", 3, 4, robot) and a["passed"]
    assert report("--robot", robot, "--samples", "3", "--seed", "4")["errors"] == a["errors"]
    assert report("--robot", robot, "--samples", "3", "--seed", "5")["errors"] != a["errors"]
    assert report("--samples", "1")["robot"] == "irb6620"
    capsys.readouterr()
    assert main(["validate", "--robot", robot, "--samples", "2", "--seed", "9"]) == 0
    assert "2 samples, seed 9" in capsys.readouterr().out


# ------------------------------------------------------------------------------------------------------------
# animate, view
# ------------------------------------------------------------------------------------------------------------
def _need_rendering():
    try:
        import imageio  # noqa: F401
        import imageio_ffmpeg  # noqa: F401

        _library_module("gl_backend", "render").gl_backend()
    except (ImportError, so.SoarobotError) as e:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(f"CI=true but rendering is not available: {e}")
        pytest.skip(f"rendering is not available: {e}")


def test_animate_mjcf_speed_and_camera(short_run, tmp_path, capsys):
    """--speed 2 halves the frames (round(duration × fps / speed)); --azimuth and --elevation move the camera
    (other pixels); --mjcf renders on the file given (a copy with the arm painted blue: bluer frames) and the
    output line names it."""
    import imageio.v3 as iio

    _need_rendering()

    def animate(name, *extra):
        out = tmp_path / f"{name}.gif"
        capsys.readouterr()
        assert (
            main(
                ["animate", str(short_run), "--out", str(out), "--fps", "40", "--width", "96", "--height", "64", *extra]
            )
            == 0
        )
        return capsys.readouterr().out, iio.imread(out, index=None)

    line, base = animate("base")
    assert base.shape[0] == 4 and "4 frames" in line
    line, fast = animate("fast", "--speed", "2")
    assert fast.shape[0] == 2 and "2 frames" in line
    _, turned = animate("azimuth", "--azimuth", "60")
    _, raised = animate("elevation", "--elevation", "-60")
    assert not np.array_equal(turned[0], base[0]) and not np.array_equal(raised[0], base[0])
    assert not np.array_equal(turned[0], raised[0])
    blue = tmp_path / "blue" / "irb6620.xml"
    text = so.irb6620_mjcf_path().read_text()
    assert 'rgba="0.93 0.45 0.1 1"' in text
    write(blue, text.replace('rgba="0.93 0.45 0.1 1"', 'rgba="0.1 0.2 0.95 1"'))
    for mesh_dir in so.irb6620_mjcf_path().parent.iterdir():
        if mesh_dir.is_dir():
            os.symlink(mesh_dir, blue.parent / mesh_dir.name)
    line, painted = animate("blue", "--mjcf", str(blue))
    assert f"model {blue}" in line
    bluish = lambda img: int((img[..., 2].astype(int) > img[..., 0].astype(int) + 60).sum())
    assert bluish(painted[-1]) > 4 * bluish(base[-1]) + 20


def test_view_passes_its_options(short_run, tmp_path, fake_view):
    """view hands the run folder, --speed, --mjcf and --once (no loop) to the viewer."""
    mjcf = _shipped_mjcf_copy(tmp_path)
    assert main(["view", str(short_run)]) == 0
    assert main(["view", str(short_run), "--speed", "0.5", "--mjcf", mjcf, "--once"]) == 0
    assert fake_view == [
        (str(short_run), {"speed": 1.0, "mjcf": None, "loop": True}),
        (str(short_run), {"speed": 0.5, "mjcf": mjcf, "loop": False}),
    ]


# ------------------------------------------------------------------------------------------------------------
# study
# ------------------------------------------------------------------------------------------------------------
def STUDY_FILE(folder: Path) -> str:  # noqa: N802 (used like a constant)
    """The shipped study with quick_duration 0.1 s and one extra 'disturbance' scenario, dist-mini (computed
    torque only), the only one of its group."""
    from soarobot.study import DEFAULT_CONFIG

    path = folder / "mini-study.toml"
    if not path.exists():
        text = DEFAULT_CONFIG.read_text()
        head, sep, provenance = text.partition("\n[provenance]\n")
        assert sep and text.count("\nquick_duration = 4.0") == 1
        head = head.replace("\nquick_duration = 4.0", "\nquick_duration = 0.1")
        # keep the thesis's and the uncertainty's scenarios, replace the disturbance group by one scenario
        keep = [b for b in head.split("\n[[scenario]]\n")]
        kept = [keep[0]] + [b for b in keep[1:] if 'group = "disturbance"' not in b]
        mini = (
            'name = "dist-mini"\ngroup = "disturbance"\ntitle = "a step load torque, computed torque only"\n'
            'trajectory = "joint-sine"\nmass_factor = 1.0\ncontrollers = ["ctc"]\n'
            'disturbance = [{kind = "step", target = "joint", value = [300.0, 450.0, 70.0, 1.5, 0.25, 0.01], '
            "start = 6.0}]\n"
        )
        body = "\n[[scenario]]\n".join(kept + [mini])
        provenance = "\n".join(line for line in provenance.splitlines() if "scenario.dist-" not in line)
        provenance += "".join(
            f'\n"scenario.dist-mini.{k}" = "chosen: a test of the command line"'
            for k in ("mass_factor", "disturbance", "controllers")
        )
        path.write_text(body + sep + provenance + "\n")
    return str(path)


def test_study_group_runs_that_group_only(tmp_path, capsys):
    """--group disturbance with --config and --quick runs that group's one scenario, 0.1 s (quick_duration), its
    step scaled into the quick run; --no-figures draws nothing."""
    out = tmp_path / "out"
    assert (
        main(
            [
                "-q",
                "study",
                "--config",
                STUDY_FILE(tmp_path),
                "--group",
                "disturbance",
                "--quick",
                "--no-figures",
                "--jobs",
                "1",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert [s["name"] for s in summary["scenarios"]] == ["dist-mini"]
    assert list(summary["scenarios"][0]["controllers"]) == ["ctc"]
    config = json.loads((out / "dist-mini" / "ctc" / "config.json").read_text())
    assert config["duration"] == 0.1 and config["plant"]["disturbance"][0]["start"] == pytest.approx(0.06)
    assert json.loads((out / "dist-mini" / "ctc" / "metrics.json").read_text())["samples"] == 100
    assert not list(out.rglob("*.png"))
    with pytest.raises(SystemExit) as e:
        main(["-q", "study", "--group", "bogus", "--out", str(tmp_path / "x")])
    assert e.value.code == 2 and "invalid choice: 'bogus'" in capsys.readouterr().err


def test_study_jobs_is_checked_and_used(tmp_path, capsys, monkeypatch):
    """--jobs below 1 is refused naming the value; --jobs N reaches the study runner."""
    assert main(["study", "--jobs", "0", "--out", str(tmp_path / "x")]) == 2
    assert "--jobs must be ≥ 1, got 0" in capsys.readouterr().err and not (tmp_path / "x").exists()
    from soarobot.study import runner

    seen = {}
    monkeypatch.setattr(runner, "run_study", lambda config, out, **kw: seen.update(kw) or {"diverged": []})
    assert (
        main(
            [
                "-q",
                "study",
                "--config",
                STUDY_FILE(tmp_path),
                "--group",
                "disturbance",
                "--quick",
                "--jobs",
                "3",
                "--out",
                str(tmp_path / "y"),
            ]
        )
        == 0
    )
    assert seen["jobs"] == 3 and seen["figures"] is True and seen["quiet"] is True


def test_study_force_overwrites_a_finished_study(tmp_path, capsys):
    """A finished study's folder is refused without --force and rewritten with it."""
    out = tmp_path / "out"
    argv = [
        "-q",
        "study",
        "--config",
        STUDY_FILE(tmp_path),
        "--group",
        "disturbance",
        "--quick",
        "--no-figures",
        "--jobs",
        "1",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    first = (out / "dist-mini" / "ctc" / "results.npz").stat().st_mtime_ns
    capsys.readouterr()
    assert main(argv) == 2
    assert str(out) in capsys.readouterr().err
    assert main(argv + ["--force"]) == 0
    assert (out / "dist-mini" / "ctc" / "results.npz").stat().st_mtime_ns != first


# ------------------------------------------------------------------------------------------------------------
# sweep
# ------------------------------------------------------------------------------------------------------------
SWEEP = """
[sweep]
title = "{title}"
controllers = ["ctc"]
batch_size = 1
quick_duration = 0.03
quick_draws = 2
[fixed]
duration = 0.05
[random]
draws = 3
seed = 1
mass_factor = {{ uniform = [0.8, 1.2] }}
"""


def test_sweep_file_quick_and_quiet(tmp_path, capsys):
    """The sweep file given is the one run (its title in summary.json); --quick runs its quick_draws draws of
    quick_duration; without --quick all its draws at full duration; --no-figures draws nothing."""
    path = write(tmp_path / "mine.toml", SWEEP.format(title="my little sweep"))
    full, quick = tmp_path / "full", tmp_path / "quick"
    assert main(["-q", "sweep", path, "--workers", "0", "--no-figures", "--out", str(full)]) == 0
    assert main(["-q", "sweep", path, "--workers", "0", "--no-figures", "--quick", "--out", str(quick)]) == 0
    import pyarrow.parquet as pq

    for folder, runs, duration in ((full, 3, 0.05), (quick, 2, 0.03)):
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["source"] == path and summary["runs"] == runs, summary
        table = pq.read_table(folder / "results.parquet").to_pydict()
        assert table["status"] == ["ok"] * runs and len(set(table["mass_factor"])) == runs
        assert "my little sweep" in (folder / "summary.md").read_text()
        assert not (folder / "figures").exists()
        sweep = json.loads((folder / "sweep.json").read_text())
        assert sweep["sweep"]["title"] == "my little sweep" and sweep["sweep"]["fixed"]["duration"] == duration
        assert sweep["draws"] == runs
    # the quick draws are the first draws of the full sweep
    assert (
        pq.read_table(quick / "results.parquet").to_pydict()["mass_factor"]
        == pq.read_table(full / "results.parquet").to_pydict()["mass_factor"][:2]
    )


def test_sweep_dashboard_is_checked_naming_the_value(tmp_path, capsys):
    """--dashboard HOST:PORT is checked before anything runs: a malformed one is refused naming it."""
    path = write(tmp_path / "s.toml", SWEEP.format(title="d"))
    assert main(["sweep", path, "--dashboard", "no-port-here", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--dashboard" in err and "no-port-here" in err, err
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------------------------------------------------
# bench
# ------------------------------------------------------------------------------------------------------------
@pytest.fixture
def fast_bench(monkeypatch):
    """bench's timed loops cut to one call each and its scaling section to two short chains (no time is
    judged here, only what is measured and written)."""
    from soarobot.bench import suite as bench

    monkeypatch.setattr(bench, "_loops", lambda fn, target: (fn(), 1)[1])
    monkeypatch.setattr(bench, "SCALING_N_QUICK", (6, 25, 26))
    monkeypatch.setattr(bench, "DENSE_MAX_N_QUICK", 6)
    return bench


def test_bench_outputs(tmp_path, capsys, fast_bench):
    """--robot is the robot timed, --batch the batched section's size, --quick the quick sections, --output the
    same JSON as --json prints, --plot a PNG."""
    robot = write(tmp_path / "tri.urdf", tri_urdf())
    out, png = tmp_path / "b.json", tmp_path / "b.png"
    assert (
        main(
            [
                "-q",
                "bench",
                "--quick",
                "--robot",
                robot,
                "--batch",
                "7",
                "--json",
                "--output",
                str(out),
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    printed = json.loads(capsys.readouterr().out)
    written = json.loads(out.read_text())
    assert printed == written
    assert (written["robot"], written["dof"], written["quick"]) == ("tri", 3, True)
    assert written["batched"] and all(row["N"] == 7 for row in written["batched"]), written["batched"]
    assert written["scaling"]["n"] == [6, 25, 26]  # the quick scaling section (cut to three chains here)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
