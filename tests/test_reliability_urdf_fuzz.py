"""Fuzzing the URDF loader with random mutations of real URDFs: it may accept a file or refuse it with our own
error, and nothing else may escape. Both outcomes must be common: a loader that refused everything (or
accepted everything) fails."""

import re
from collections import Counter

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import soarobot as so
from helpers import assert_both_outcomes, erd_path

# (URDF inside robots/, its tip link); the loader's default tip (None) is the end of the longest chain
SOURCES = [
    ("ur_description/urdf/ur5_robot.urdf", "wrist_3_link"),
    ("panda_description/urdf/panda.urdf", "panda_hand_tcp"),
    ("so_arm_description/urdf/so100.urdf", "jaw"),
]
TEXTS = [open(erd_path(p)).read() for p, _ in SOURCES]
NUMBER = re.compile(r"-?\d+(\.\d+)?(e-?\d+)?")
REPLACEMENTS = ["nan", "inf", "-1", "0", "1e308", "", "abc", "1 2", "-0"]
# what can break a file, and what a valid file survives (a number nudged by 0.1 %, white space between tags)
KINDS = ["number", "delete", "duplicate", "attr", "truncate", "nudge", "nudge", "nudge", "space", "space"]


@st.composite
def mutated(draw):
    """(URDF text with one to three mutations, tip link: the loader's default or the source's own)."""
    source = draw(st.integers(0, len(SOURCES) - 1))
    text = TEXTS[source]
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(KINDS))
        spans = [m.span() for m in NUMBER.finditer(text)]
        names = sorted(set(re.findall(r'(\w+)="', text)))
        if len(text) < 2 or (kind in ("number", "nudge") and not spans) or (kind == "attr" and not names):
            kind = "truncate"
        if kind in ("number", "nudge"):
            a, b = spans[draw(st.integers(0, len(spans) - 1))]
            new = repr(float(text[a:b]) * 1.001) if kind == "nudge" else draw(st.sampled_from(REPLACEMENTS))
            text = text[:a] + new + text[b:]
        elif kind == "space":
            ends = [m.end() for m in re.finditer(">", text)]
            a = ends[draw(st.integers(0, len(ends) - 1))] if ends else len(text)
            text = text[:a] + draw(st.sampled_from([" ", "\n", "\n  \t"])) + text[a:]
        elif kind == "delete":
            a = draw(st.integers(0, len(text) - 1))
            text = text[:a] + text[a + draw(st.integers(1, 200)) :]
        elif kind == "duplicate":
            a = draw(st.integers(0, len(text) - 1))
            text = text[:a] + text[a : a + draw(st.integers(1, 300))] + text[a:]
        elif kind == "attr":
            name = draw(st.sampled_from(names))
            text = text.replace(f'{name}="', f'{draw(st.sampled_from(names))}="', 1)
        else:
            text = text[: draw(st.integers(0, len(text)))]
    return text, draw(st.sampled_from([None, SOURCES[source][1]]))


def load(tmp_path, text, tip) -> str:
    """Load a mutated URDF: "refused" with our error, or "accepted" as a usable, physical chain."""
    path = tmp_path / "m.urdf"
    path.write_text(text)
    try:
        chain = so.SerialChain.from_urdf(path, tip_link=tip)
    except so.SoarobotError:
        return "refused"
    # accepted: it must be a usable, physical chain; a singular mass matrix (a mutation that removed a link's
    # mass) is named by the structural check, which forward dynamics and simulation use
    q = np.zeros(chain.dof)
    M = so.mass_matrix(chain, q)
    assert np.isfinite(M).all()
    assert np.linalg.eigvalsh(M)[0] > -1e-9 * max(1.0, np.abs(M).max())
    if chain.singular_joint() is None:
        assert np.isfinite(so.forward_dynamics(chain, q, q, q)).all()
    return "accepted"


def test_mutated_urdf_loads_or_raises_our_error(tmp_path):
    outcomes = Counter()

    @settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(mutated())
    def one(case):
        outcomes[load(tmp_path, *case)] += 1

    one()
    assert_both_outcomes(outcomes, 0.2)  # measured 34–40 % accepted
