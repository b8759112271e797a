"""Fuzzing (issue 8 §3) beyond the URDF loader (tests/test_reliability_urdf_fuzz.py): the study's TOML loader
and pre-flight check with random mutations of real configurations, and the URDF/MJCF writers on random chains
with extreme but valid values. Nothing may escape except SoarobotError; what is accepted must be usable, and
each fuzz test must reach both outcomes often (helpers.assert_both_outcomes)."""

import re
from collections import Counter

import mujoco
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import soarobot as so
from helpers import assert_both_outcomes, random_chain
from soarobot.recursions.export import mjcf_string, mujoco_ready, urdf_string
from soarobot.foundation.mujoco_compat import dense_mass_matrix
from soarobot.study.runner import preflight
from soarobot.study.scenarios import DEFAULT_CONFIG, load_config

SHIPPED = DEFAULT_CONFIG.read_text()
SMALL = (
    '[run]\nplant = "soa"\ncontrollers = ["ctc", "act", "slotine-li", "pdg"]\n[controller.act]\ngamma = 500.0\n'
    "Kp = 100.0\n[controller.slotine-li]\nlam = 10.0\n[trajectory.joint-sine]\nduration = 2.0\n"
    "offset = [0.0, 0.3, -0.3, 0.0, 0.6, 0.0]\namplitude = [0.5, 0.4, 0.4, 0.8, 0.6, 1.0]\nfrequency = 0.25\n"
    '[[scenario]]\nname = "a"\ntrajectory = "joint-sine"\nmass_factor = 1.5\n'
    '[[scenario]]\nname = "b"\ntrajectory = "joint-sine"\nmass_factor = 0.5\ncontrollers = ["ctc", "pdg"]\n'
)
VALUES = [
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e308",
    "-0.0",
    '"abc"',
    "true",
    "[]",
    "[1, 2]",
    "{}",
    "[[1]]",
    '"ellipse"',
    '"ctc"',
    "1979-05-27",
    '[1, "a"]',
    "{ x = 1 }",
    "3",
]
ASSIGNMENT = re.compile(r"^(\s*[\w.-]+\s*=\s*)(.+)$", re.M)
SETTINGS = settings(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


NUMBER = re.compile(r"\d+\.\d+")
# what can break a configuration, and what a valid one survives (numbers ×1.25, a comment or blank line)
KINDS = [
    "value",
    "delete-line",
    "duplicate-line",
    "key",
    "header",
    "truncate",
    "nudge",
    "nudge",
    "nudge",
    "nudge",
    "comment",
    "comment",
]


@st.composite
def mutated_toml(draw, source, most=3):
    """``source`` with one to ``most`` mutations."""
    text = source
    for _ in range(draw(st.integers(1, most))):
        kind = draw(st.sampled_from(KINDS))
        lines = text.splitlines(keepends=True)
        found = list(ASSIGNMENT.finditer(text))
        if kind == "value" and found:
            m = found[draw(st.integers(0, len(found) - 1))]
            text = text[: m.start(2)] + draw(st.sampled_from(VALUES)) + text[m.end(2) :]
        elif kind == "nudge" and found:
            m = found[draw(st.integers(0, len(found) - 1))]
            value = NUMBER.sub(lambda x: repr(1.25 * float(x.group())), m.group(2))
            text = text[: m.start(2)] + value + text[m.end(2) :]
        elif kind == "comment":
            i = draw(st.integers(0, len(lines)))
            lines[i:i] = [draw(st.sampled_from(["# a comment\n", "\n", "   \n"]))]
            text = "".join(lines)
        elif kind in ("delete-line", "duplicate-line") and lines:
            i = draw(st.integers(0, len(lines) - 1))
            lines[i : i + 1] = [] if kind == "delete-line" else [lines[i], lines[i]]
            text = "".join(lines)
        elif kind == "key" and found:
            m = found[draw(st.integers(0, len(found) - 1))]
            key = draw(
                st.sampled_from(
                    [
                        "name",
                        "duration",
                        "Kp",
                        "gamma",
                        "mass_factor",
                        "trajectory",
                        "controllers",
                        "robot",
                        "plant",
                        "control_dt",
                        "unknown",
                        "allow_unstable",
                    ]
                )
            )
            text = text[: m.start(1)] + f"{key} = " + text[m.end(1) :]
        elif kind == "header":
            text = text.replace(
                draw(st.sampled_from(["[run]", "[[scenario]]", "[controller.act]", "[trajectory.joint-sine]"])),
                draw(
                    st.sampled_from(
                        ["[scenario]", "[[run]]", "[controller.lqr]", "[oops]", "[trajectory]", "[[scenario]]"]
                    )
                ),
                1,
            )
        else:
            text = text[: draw(st.integers(0, len(text)))]
    return text


def load_shipped(tmp_path, text, quick) -> str:
    path = tmp_path / "s.toml"
    path.write_text(text)
    try:
        config = load_config(path, quick=quick)
    except so.SoarobotError:
        return "refused"
    assert config.scenarios and all(s.duration > 0 and "ctc" in s.controllers for s in config.scenarios)
    return "accepted"


def test_mutated_shipped_study_config_loads_or_raises_our_error(tmp_path):
    """Both outcomes common (measured 30–64 % accepted)."""
    outcomes = Counter()

    @SETTINGS
    @given(text=mutated_toml(SHIPPED), quick=st.booleans())
    def one(text, quick):
        outcomes[load_shipped(tmp_path, text, quick)] += 1

    one()
    assert_both_outcomes(outcomes, 0.15)


def load_and_run(tmp_path, text) -> str:
    """What the loader and the pre-flight check accept can be built: the first scenario's computed torque runs
    ten periods."""
    path = tmp_path / "s.toml"
    path.write_text(text)
    try:
        config = load_config(path)
        preflight(config)
    except so.SoarobotError:
        return "refused"
    from soarobot.simulation.scenario import run_scenario

    s = config.scenarios[0]
    r = run_scenario(
        "ctc",
        s.trajectory,
        s.mass_factor,
        0.01,
        plant=config.run.get("plant", "mujoco"),
        control_dt=config.run.get("control_dt", 1e-3),
        physics_dt=config.run.get("physics_dt", 1e-3),
        trajectory_params=s.trajectory_params,
        controller_params=s.controller_params["ctc"],
    )
    assert np.isfinite(r.q).all()
    return "accepted"


def test_mutated_study_config_passes_preflight_or_raises_our_error(tmp_path):
    """Both outcomes common (measured 37–48 % accepted)."""
    outcomes = Counter()

    @settings(SETTINGS, max_examples=60)
    @given(text=mutated_toml(SMALL, most=2))
    def one(text):
        outcomes[load_and_run(tmp_path, text)] += 1

    one()
    assert_both_outcomes(outcomes, 0.15)


@st.composite
def extreme_chains(draw):
    """Random chains with masses, lengths and joint terms over many orders of magnitude, limits absent or not."""
    n = draw(st.integers(1, 7))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    chain = random_chain(rng, n, prismatic_share=draw(st.sampled_from([0.0, 0.3, 1.0])))
    scale = 10.0 ** draw(st.integers(-4, 4))
    kw = dict(masses=chain.masses * scale, inertias=chain.inertias * scale)
    if draw(st.booleans()):
        kw.update(lower=np.full(n, -np.inf), upper=np.full(n, np.inf))
    if draw(st.booleans()):
        kw.update(
            armature=rng.uniform(0, 1, n),
            damping=rng.uniform(0, 10, n),
            friction=rng.uniform(0, 1, n),
            effort_limits=rng.choice([np.inf, 1e-3, 1e4], n),
            velocity_limits=rng.choice([np.inf, 0.5], n),
        )
    return chain.replace(**kw)


URDF_FIELDS = (
    "joint_types",
    "axes",
    "placements",
    "masses",
    "coms",
    "inertias",
    "lower",
    "upper",
    "velocity_limits",
    "effort_limits",
    "damping",
    "friction",
    "tip",
)


def assert_same_fields(back, chain):
    """Every field a URDF carries (all but the armature) read back as written (floats are written with repr)."""
    assert back.dof == chain.dof and back.joint_names == chain.joint_names
    for key in URDF_FIELDS:
        a, b = getattr(back, key), getattr(chain, key)
        assert np.allclose(a, b, rtol=1e-12, atol=1e-15 * max(1.0, np.abs(b[np.isfinite(b)]).max(initial=0))), key


@settings(SETTINGS, max_examples=80)
@given(chain=extreme_chains(), seed=st.integers(0, 1000))
def test_export_round_trip_on_random_chains(tmp_path, chain, seed):
    """URDF: read back field for field (floats are written with repr). MJCF: MuJoCo's M(q) and bias forces
    equal SOA's at a random state."""
    path = tmp_path / "r.urdf"
    path.write_text(urdf_string(chain))
    assert_same_fields(so.SerialChain.from_urdf(path, tip_link=chain.tip_name), chain)
    m = mujoco.MjModel.from_xml_string(mjcf_string(chain))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(seed)
    q, qd = rng.uniform(-1, 1, chain.dof), rng.normal(size=chain.dof)
    d.qpos[:], d.qvel[:] = q, qd
    mujoco.mj_forward(m, d)
    M = so.mass_matrix(chain, q)
    assert np.allclose(dense_mass_matrix(m, d), M, rtol=1e-9, atol=1e-12 * np.abs(M).max())
    bias = so.bias_forces(chain, q, qd) - chain.damping * qd  # MuJoCo's qfrc_bias leaves damping out
    assert np.allclose(d.qfrc_bias, bias, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(bias).max()))


def corrupt(tmp_path, chain, field, value) -> str:
    """Set the first entry of a chain field to an odd value: "refused" by SerialChain or the writers with our
    error, or "accepted" and exported to a URDF that reads back field by field and an MJCF whose masses,
    armature and damping are the chain's."""
    a = np.array(getattr(chain, field), dtype=np.float64)
    a.reshape(-1)[0] = value
    try:
        bad = chain.replace(**{field: a})
        text, xml = urdf_string(bad), mjcf_string(bad)
    except so.SoarobotError:
        return "refused"
    path = tmp_path / "r.urdf"
    path.write_text(text)
    assert_same_fields(so.SerialChain.from_urdf(path, tip_link=bad.tip_name), bad)
    m = mujoco.MjModel.from_xml_string(xml)
    plant, _ = mujoco_ready(bad)  # a mass below MuJoCo's minimum is raised, and the change recorded
    assert np.allclose(m.body_mass[-bad.dof :], plant.masses, rtol=1e-12, atol=0)
    assert np.allclose(m.dof_armature, bad.armature, rtol=1e-12) and np.allclose(m.dof_damping, bad.damping, rtol=1e-12)
    return "accepted"


def test_corrupted_chains_are_refused_or_export(tmp_path):
    outcomes = Counter()

    @settings(SETTINGS, max_examples=100)
    @given(
        chain=extreme_chains(),
        field=st.sampled_from(["masses", "coms", "damping", "armature", "effort_limits", "lower", "axes"]),
        value=st.sampled_from([np.nan, np.inf, -np.inf, -1.0, 0.0, 1e-300, 1e300, 0.5, 30.0]),
    )
    def one(chain, field, value):
        outcomes[corrupt(tmp_path, chain, field, value)] += 1

    one()
    assert_both_outcomes(outcomes, 0.12)  # measured 23–31 % accepted
