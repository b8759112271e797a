"""The catalogue of bad inputs (issue 8 §1): each one through the Python API and through the command line.

API: a SoarobotError whose message names the offending item. Command line: exit 2, exactly one line on
stderr naming the item, and the working folder (where the outputs would go, --out or the default) left
exactly as it was: no run folder, no partial file.
"""

import json
import math
import os
import re

import numpy as np
import pytest

import soarobot as so
import soarobot.model.chain  # noqa: F401 (for so.model.chain)
from helpers import erd_path
from soarobot.cli import main
from soarobot.control import check_loop, loop_poles, make_controller
from soarobot.plant import SoaPlant
from soarobot.simulation.simulator import simulate
from soarobot.simulation.scenario import make_trajectory, model_with_mass_factor, run_scenario
from soarobot.study.runner import preflight
from soarobot.study.scenarios import load_config
from soarobot.control.trajectories import JointSine, check_trajectory
from test_core_chain import joint, link

IRB = so.load_irb6620()
Q0 = np.array([0.0, 0.3, -0.3, 0.0, 0.6, 0.0])
SINE = "offset = [0.0, 0.3, -0.3, 0.0, 0.6, 0.0]\namplitude = [0.5, 0.4, 0.4, 0.8, 0.6, 1.0]\nfrequency = 0.25\n"
ELLIPSE = 'q_start = [0.0, 0.3, -0.3, 0.0, 0.6, 0.0]\nsemi_axes = [0.3, 0.2]\nperiod = 4.0\nplane = "yz"\n'


# ---------------------------------------------------------------------------------------------------------
# inputs: URDFs, parameter files, study configurations
# ---------------------------------------------------------------------------------------------------------
def urdf(body: str) -> str:
    return f'<?xml version="1.0"?>\n<robot name="bad">{body}</robot>'


def one_link(**kw) -> str:
    return urdf('<link name="base"/>' + link("a", rpy="0 0 0", **kw) + joint("j1", "base", "a"))


def with_mesh(filename: str) -> str:
    vis = f'<visual><geometry><mesh filename="{filename}"/></geometry></visual>'
    return urdf('<link name="base"/>' + link("a").replace("</link>", vis + "</link>") + joint("j1", "base", "a"))


LAUGHS = (
    '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY a "lol"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">'
    '<!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;"><!ENTITY d "&c;&c;&c;&c;&c;&c;&c;&c;&c;&c;">]>'
    '<robot name="&d;"><link name="a"/></robot>'
)
EXTERNAL_FILE = (
    '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
    '<robot name="&x;"><link name="a"/></robot>'
)
EXTERNAL_NET = (
    '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY % p SYSTEM "http://127.0.0.1:9/evil.dtd"> %p;]>'
    '<robot name="r"><link name="a"/></robot>'
)

URDFS = {  # name -> file text (None: made by the test), the message's pattern
    "malformed": ("<robot><link name='a'></robot>", r"not well-formed XML"),
    "oversized": (None, r"bytes, more than the \d+ accepted"),
    "entity-expansion": (LAUGHS, r"declares a DOCTYPE or entities"),
    "external-entity-file": (EXTERNAL_FILE, r"declares a DOCTYPE or entities"),
    "external-entity-network": (EXTERNAL_NET, r"declares a DOCTYPE or entities"),
    # meshes outside the package root, or with another scheme, are a warning (tests/test_urdf_meshes.py)
    "branching": ("panda", r"branches at link 'panda_hand'; pass tip_link, one of .*panda_leftfinger"),
    # a zero-mass link and a triangle-inequality violation load, as Pinocchio reads them (tests/test_urdf_loading.py)
    "negative-mass": (one_link(m=-2.0), r"link 'a': mass must be ≥ 0, got -2"),
    "nan-mass": (one_link(m="nan"), r"link 'a' mass is not finite: 'nan'"),
    "inertia-not-pd": (one_link(ixx=-0.3), r"link 'a': inertia has a negative principal moment"),
}


def urdf_file(tmp_path, name: str) -> str:
    text = URDFS[name][0]
    if text == "panda":
        return erd_path("panda_description/urdf/panda.urdf")
    folder = tmp_path / "model" / "urdf"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.urdf"
    if text is None:  # sparse: larger than the cap without writing it
        with open(path, "wb") as f:
            f.truncate(so.model.chain.MAX_URDF_BYTES + 1)
    else:
        path.write_text(text)
    return str(path)


def parameter_file(tmp_path, old: str, new: str) -> str:
    text = so.irb6620_parameter_path().read_text()
    assert old in text
    path = tmp_path / "model" / "robot.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text.replace(old, new, 1))
    return str(path)


def study_file(
    tmp_path,
    *,
    run="",
    controller="",
    sine=SINE,
    ellipse=ELLIPSE,
    trajectory="joint-sine",
    mass_factor="1.0",
    controllers='["ctc", "act"]',
) -> str:
    text = (
        f"[run]\ncontrollers = {controllers}\n{run}\n{controller}\n[trajectory.joint-sine]\nduration = 4.0\n"
        f"{sine}\n[trajectory.ellipse]\nduration = 4.0\n{ellipse}\n"
        f'[[scenario]]\nname = "s1"\ntrajectory = "{trajectory}"\nmass_factor = {mass_factor}\n'
    )
    path = tmp_path / "model" / "study.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return str(path)


def study_api(**kw):
    return lambda tmp: preflight(load_config(study_file(tmp, **kw)))


def study_cli(**kw):
    return lambda tmp: ["study", "--config", study_file(tmp, **kw), "--out", "study", "--jobs", "1", "--no-figures"]


def simulate_cli(*options):
    return lambda tmp: ["simulate", "--duration", "0.5", "--out", "run", *options]


def sine(**kw):
    return JointSine(**{"offset": Q0, "amplitude": [0.5, 0.4, 0.4, 0.8, 0.6, 1.0], "frequency": 0.25, **kw})


def ctc_run(**gains):
    return lambda tmp: simulate(make_controller("ctc", IRB, **gains), sine(), SoaPlant(IRB), 0.5)


# ---------------------------------------------------------------------------------------------------------
# the catalogue: (id, API call, its message, command line, its message)
# ---------------------------------------------------------------------------------------------------------
def export_cli(make):
    return lambda tmp: ["export", "--robot", make(tmp), "--urdf", "out/robot.urdf", "--mjcf", "out/robot.xml"]


CATALOGUE = [
    *[
        (
            f"urdf-{name}",
            (lambda tmp, name=name: so.SerialChain.from_urdf(urdf_file(tmp, name))),
            pattern,
            export_cli(lambda tmp, name=name: urdf_file(tmp, name)),
            pattern,
        )
        for name, (_, pattern) in URDFS.items()
    ],
    (
        "parameters-negative-mass",
        lambda tmp: so.load_robot(parameter_file(tmp, "mass = 117.52655070160134", "mass = -117.5")),
        r"link_2.*mass",
        export_cli(lambda tmp: parameter_file(tmp, "mass = 117.52655070160134", "mass = -117.5")),
        r"link_2.*mass",
    ),
    # NaN / inf in states, torques and configuration values
    (
        "nan-q",
        lambda tmp: so.inverse_dynamics(IRB, [np.nan] + [0.0] * 5, np.zeros(6), np.zeros(6)),
        r"q\[0\] is nan",
        study_cli(sine=SINE.replace("0.3, -0.3", "nan, -0.3", 1)),
        r"\[trajectory.joint-sine\] offset .*not finite",
    ),
    (
        "inf-qd",
        lambda tmp: so.inverse_dynamics(IRB, np.zeros(6), [0, 0, np.inf, 0, 0, 0], np.zeros(6)),
        r"qd\[2\] is inf",
        simulate_cli("--noise", "0", "inf", "0"),
        r"noise must be three standard deviations",
    ),
    (
        "nan-tau",
        lambda tmp: so.forward_dynamics(IRB, np.zeros(6), np.zeros(6), [0, 0, 0, np.nan, 0, 0]),
        r"tau\[3\] is nan",
        simulate_cli("--kp", "nan"),
        r"Kp\[0\] is nan",
    ),
    (
        "nan-measurement",
        lambda tmp: make_controller("ctc", IRB).torque(Q0, np.full(6, np.nan), None, Q0, Q0, Q0),
        r"measured qd\[0\] is nan",
        simulate_cli("--kv", "inf"),
        r"Kv\[0\] is inf",
    ),
    (
        "nan-control-dt",
        lambda tmp: SoaPlant(IRB, control_dt=math.nan),
        r"control_dt must be a finite number",
        simulate_cli("--control-dt", "nan"),
        r"control_dt must be a finite number > 0 s, got nan",
    ),
    (
        "inf-duration",
        lambda tmp: simulate(make_controller("ctc", IRB), sine(), SoaPlant(IRB), math.inf),
        r"duration must be a finite number",
        simulate_cli("--duration", "inf"),
        r"duration must be a finite number",
    ),
    (
        "nan-filter-cutoff",
        lambda tmp: SoaPlant(IRB, filter_cutoff=math.nan),
        r"filter_cutoff",
        simulate_cli("--filter-cutoff", "nan"),
        r"filter_cutoff must be a finite number > 0 Hz",
    ),
    (
        "inf-gain-in-study",
        lambda tmp: load_config(study_file(tmp, controller="[controller.act]\ngamma = inf\n")),
        r"\[controller.act\] gamma has a value that is not finite",
        study_cli(controller="[controller.act]\ngamma = inf\n"),
        r"\[controller.act\] gamma .*not finite",
    ),
    (
        "nan-dt-in-study",
        lambda tmp: load_config(study_file(tmp, run="control_dt = nan")),
        r"\[run\] control_dt must be a finite number > 0",
        study_cli(run="control_dt = nan"),
        r"\[run\] control_dt",
    ),
    # wrong shapes and types
    (
        "shape-q",
        lambda tmp: so.mass_matrix(IRB, np.zeros(5)),
        r"q must have shape \(6,\), got \(5,\)",
        study_cli(sine=SINE.replace("0.6, 1.0]", "0.6]")),
        r"scenario 's1': amplitude must be one number or 6 numbers",
    ),
    (
        "shape-qd",
        lambda tmp: so.forward_dynamics(IRB, np.zeros(6), np.zeros((6, 1)), np.zeros(6)),
        r"qd must have shape \(6,\), got \(6, 1\)",
        study_cli(trajectory="ellipse", ellipse=ELLIPSE.replace("0.6, 0.0]", "0.6]")),
        r"scenario 's1': q_start must have shape \(6,\), got \(5,\)",
    ),
    (
        "type-amplitude",
        lambda tmp: sine(amplitude="big"),
        r"amplitude must be numbers, got 'big'",
        study_cli(sine=SINE.replace("[0.5, 0.4, 0.4, 0.8, 0.6, 1.0]", '"big"')),
        r"scenario 's1': amplitude must be numbers",
    ),
    # names
    (
        "unknown-controller",
        lambda tmp: make_controller("lqr", IRB),
        r"unknown controller 'lqr'",
        simulate_cli("--controller", "lqr"),
        r"argument --controller: invalid choice: 'lqr'",
    ),
    (
        "unknown-controller-in-study",
        lambda tmp: load_config(study_file(tmp, controllers='["ctc", "lqr"]')),
        r"scenario 's1': unknown controller 'lqr'",
        study_cli(controllers='["ctc", "lqr"]'),
        r"scenario 's1': unknown controller 'lqr'",
    ),
    (
        "unknown-trajectory",
        lambda tmp: make_trajectory("circle", IRB, 1.0),
        r"unknown trajectory 'circle'",
        simulate_cli("--trajectory", "circle"),
        r"argument --trajectory: invalid choice: 'circle'",
    ),
    (
        "unknown-parameter",
        lambda tmp: make_controller("ctc", IRB, kp=5.0),
        r"controller 'ctc' has no parameter\(s\) \['kp'\]",
        study_cli(controller="[controller.ctc]\nkp = 5.0\n"),
        r"controller 'ctc'.*has no parameter\(s\) \['kp'\]",
    ),
    # trajectories the robot cannot follow
    (
        "joint-range",
        lambda tmp: check_trajectory(IRB, sine(amplitude=3.5), 4.0),
        r"leaves the range of joint 'joint_1'",
        study_cli(sine=SINE.replace("[0.5, 0.4", "[3.5, 0.4")),
        r"scenario 's1': joint-sine trajectory leaves the range of joint 'joint_1'",
    ),
    (
        "joint-speed",
        lambda tmp: check_trajectory(IRB, sine(frequency=2.0), 4.0),
        r"exceeds the maximum speed of joint 'joint_1'",
        study_cli(sine=SINE.replace("frequency = 0.25", "frequency = 2.0")),
        r"scenario 's1': joint-sine trajectory exceeds the maximum speed of joint 'joint_1'",
    ),
    (
        "unreachable-ellipse",
        lambda tmp: make_trajectory("ellipse", IRB, 4.0, q_start=Q0, semi_axes=[3.0, 2.0]),
        r"ellipse: the tip pose at t = .* is not reachable",
        study_cli(trajectory="ellipse", ellipse=ELLIPSE.replace("[0.3, 0.2]", "[3.0, 2.0]")),
        r"scenario 's1': ellipse: the tip pose at t = .* is not reachable",
    ),
    # the controller's model
    (
        "mass-factor-zero",
        lambda tmp: run_scenario("ctc", "joint-sine", 0.0, 0.5),
        r"mass_factor must be > 0",
        simulate_cli("--mass-factor", "0"),
        r"mass_factor must be > 0",
    ),
    (
        "mass-factor-negative",
        lambda tmp: model_with_mass_factor(IRB, [1, 1, -1, 1, 1, 1]),
        r"mass_factor must be > 0",
        study_cli(mass_factor="-1.0"),
        r"scenario 's1' mass_factor must be a finite number > 0",
    ),
    (
        "mass-factor-nan",
        lambda tmp: IRB.scaled(math.nan),
        r"factor for link 'link_1' must be a finite number > 0",
        simulate_cli("--mass-factor", "nan"),
        r"mass_factor\[0\] is nan",
    ),
    # gains the sampled loop cannot follow
    (
        "unstable-gains",
        ctc_run(Kv=1e9),
        r"ctc loop is clearly unstable at control period 0.001 s: joint 'joint_1'",
        simulate_cli("--kv", "1e9"),
        r"clearly unstable at control period 0.001 s.*Kv·h = 1e\+06.*--allow-unstable",
    ),
    (
        "unstable-period",
        lambda tmp: run_scenario("ctc", "joint-sine", 1.0, 2.0, control_dt=0.2, physics_dt=0.2),
        r"clearly unstable at control period 0.2 s",
        simulate_cli("--control-dt", "0.1", "--physics-dt", "0.1", "--kv", "25"),
        r"clearly unstable at control period 0.1 s",
    ),
    (
        "unstable-gains-in-study",
        study_api(controller="[controller.act]\nKp = 1e7\nKv = 2e3\n"),
        r"scenario 's1': act loop is clearly unstable",
        study_cli(controller="[controller.act]\nKp = 1e7\nKv = 2e3\n"),
        r"act loop is clearly unstable.*allow_unstable = true",
    ),
]


def _snapshot(folder):
    return sorted(
        (os.path.relpath(os.path.join(d, f), folder), os.stat(os.path.join(d, f)).st_mtime_ns)
        for d, _, files in os.walk(folder)
        for f in files
    ) + sorted(os.path.relpath(os.path.join(d, s), folder) for d, subs, _ in os.walk(folder) for s in subs)


@pytest.mark.parametrize("api, api_match, cli, cli_match", [c[1:] for c in CATALOGUE], ids=[c[0] for c in CATALOGUE])
def test_bad_input(api, api_match, cli, cli_match, tmp_path, monkeypatch, capsys):
    with pytest.raises(so.SoarobotError, match=api_match):
        api(tmp_path)
    argv = cli(tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    (work / "notes.txt").write_text("the user's file\n")
    monkeypatch.chdir(work)
    before = _snapshot(tmp_path)
    capsys.readouterr()
    try:
        code = main(["--quiet", *argv])
    except SystemExit as e:  # argparse's usage errors
        code = e.code
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"soarobot {argv[0]}: error: ") and "Traceback" not in err
    assert re.search(cli_match, lines[0]), lines[0]
    assert _snapshot(tmp_path) == before  # nothing written, nothing touched


# ---------------------------------------------------------------------------------------------------------
# the sampled-loop criterion, and the warning before a run
# ---------------------------------------------------------------------------------------------------------
def test_loop_poles_are_the_eigenvalues_of_the_sampled_loop():
    rng = np.random.default_rng(0)
    for _ in range(200):
        h = 10 ** rng.uniform(-4, -1)
        Kp, Kv = 10 ** rng.uniform(0, 7), 10 ** rng.uniform(-1, 4)
        A = np.array([[1.0, h], [0.0, 1.0]]) - np.array([[h * h / 2], [h]]) @ np.array([[Kp, Kv]])
        # simulate the double integrator under the held input: same map
        x = rng.normal(size=2)
        u = -Kp * x[0] - Kv * x[1]
        assert np.allclose(A @ x, [x[0] + h * x[1] + h * h / 2 * u, x[1] + h * u], rtol=1e-12, atol=1e-12 * abs(u) * h)
        assert np.allclose(
            np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(loop_poles(Kp, Kv, h)[0]), rtol=1e-7, atol=1e-9
        )
        stable = np.abs(loop_poles(Kp, Kv, h)).max() < 1
        assert stable == (Kp * h * h / 2 < Kv * h < 2)  # Jury's conditions, as the docstring states
    # the thesis's gains at 1 kHz: a double pole near e^(−10 h)
    assert np.allclose(np.abs(loop_poles(100.0, 20.0, 1e-3)), math.exp(-0.01), rtol=2e-3)


def test_every_controller_reports_its_loop(tmp_path):
    for name in ("ctc", "act", "slotine-li", "pdg"):
        loop = check_loop(make_controller(name, IRB), Q0)
        # the defaults put every controller's error poles at −10 rad/s: Kp = 100, Kv = 20 per joint
        assert loop["status"] == "stable" and np.allclose(loop["Kp"], 100.0) and np.allclose(loop["Kv"], 20.0), name
    r = run_scenario("ctc", "joint-sine", 1.0, 0.2, plant="soa")
    assert r.config["loop_check"]["status"] == "stable" and r.config["warnings"] == []
    assert 0.98 < r.config["loop_check"]["max_spectral_radius"] < 1.0


def test_unstable_loop_is_warned_about_before_the_run(tmp_path, monkeypatch, capsys):
    """Kv·h = 2.005 puts a pole at −1.005: unstable, not clearly so: the run goes ahead, warned about."""
    with pytest.warns(so.SoarobotWarning, match=r"ctc loop is unstable at control period 0.001 s.*Kv·h = 2.005"):
        r = run_scenario("ctc", "joint-sine", 1.0, 0.1, plant="soa", controller_params={"Kv": 2005.0})
    assert r.config["loop_check"]["status"] == "unstable"
    assert 1.0 < r.config["loop_check"]["max_spectral_radius"] < 1.01
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--plant", "soa", "--kv", "2005", "--duration", "0.1", "--out", "run"]) == 0
    err = capsys.readouterr().err.splitlines()
    warned = [i for i, line in enumerate(err) if line.startswith("soarobot simulate: warning: ctc loop is unstable")]
    progress = [i for i, line in enumerate(err) if "simulate" in line and "%" in line and "warning" not in line]
    assert len(warned) == 1 and progress and warned[0] < progress[0]  # before the run, one line
    assert "unstable" in json.loads((tmp_path / "run" / "config.json").read_text())["loop_check"]["status"]
    assert any("loop is unstable" in w for w in json.loads((tmp_path / "run" / "run.json").read_text())["warnings"])


@pytest.mark.parametrize(
    "lower, upper",
    [(4.0, np.inf), (-np.inf, -4.0), (-3e307, 3e307), (2.0, 2.0), (0.0, -0.0)],
    ids=["one-sided-above-pi", "one-sided-below-minus-pi", "limits-1e307", "a-point", "zero-and-minus-zero"],
)
def test_the_singularity_check_takes_any_joint_range(lower, upper):
    """singular_joint samples configurations in the joint ranges: a one-sided range beyond ±π, limits of 1e307
    (found by the URDF fuzzer: 'high - low < 0' and 'w[0] is 3e307') and a zero-width range (0 to −0 too) give a finite
    interval; a singular chain is still named."""
    irb = so.load_irb6620()
    lo, hi = np.array(irb.lower), np.array(irb.upper)
    lo[0], hi[0] = lower, upper
    assert irb.replace(lower=lo, upper=hi).singular_joint() is None
    empty = irb.replace(
        lower=lo,
        upper=hi,
        masses=np.r_[irb.masses[:5], 0.0],
        inertias=np.r_[irb.inertias[:5], np.zeros((1, 3, 3))],
        armature=np.zeros(6),
    )
    assert "joint_6" in empty.singular_joint()
