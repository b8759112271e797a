"""Writing an identified model: a parameter TOML in the format of models/irb6620/irb6620.toml (read back by
:func:`soarobot.model.robots.chain_from_parameters`) and a URDF (:func:`soarobot.recursions.export.urdf_string`)."""

from __future__ import annotations

import numpy as np

from ..model.chain import SerialChain
from ..model.spatial import matrix_to_rpy


def _num(x: float) -> str:
    x = float(x)
    return "inf" if x == np.inf else ("-inf" if x == -np.inf else repr(x))


def _list(v) -> str:
    return "[" + ", ".join(_num(x) for x in v) + "]"


def toml_string(text: str) -> str:
    """``text`` as a TOML basic string: quotes, backslashes and every control character escaped, so any name
    (a quote, a ``#``, a newline, any Unicode) reads back as itself."""
    out = []
    for ch in str(text):
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F or 0x80 <= ord(ch) < 0xA0:
            out.append(f"\\u{ord(ch):04X}")
        elif 0xD800 <= ord(ch) < 0xE000:  # a lone surrogate is no character; TOML cannot hold it
            out.append("\\uFFFD")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _comment(line: str) -> str:
    """A comment line: characters a TOML comment may not hold (control characters) shown as \\uXXXX."""
    return "# " + toml_string(line)[1:-1].replace('\\"', '"').replace("\\\\", "\\")


def parameter_toml(chain: SerialChain, note: str = "") -> str:
    """The chain as a parameter file (SI units, radians); every name escaped (:func:`toml_string`)."""
    q = toml_string
    out = [_comment(line) for line in (note or f"soarobot model of {chain.name}").split("\n")]
    out += [
        "",
        "[robot]",
        f"name = {q(chain.name)}",
        f"base_link = {q(chain.link_names[0])}",
        f"tip_link = {q(chain.tip_name)}",
    ]
    for k in range(chain.dof):
        T = chain.placements[k]
        out += [
            "",
            "[[joint]]",
            f"name = {q(chain.joint_names[k])}",
            f"parent = {q(chain.link_names[k])}",
            f"child = {q(chain.link_names[k + 1])}",
            f'type = "{chain.joint_type_name(k)}"',
            f"xyz = {_list(T[:3, 3])}",
            f"rpy = {_list(matrix_to_rpy(T[:3, :3]))}",
            f"axis = {_list(chain.axes[k])}",
        ]
        if np.isfinite(chain.lower[k]) or np.isfinite(chain.upper[k]):
            out.append(f"range = {_list([chain.lower[k], chain.upper[k]])}")
        if np.isfinite(chain.velocity_limits[k]):
            out.append(f"max_speed = {_num(chain.velocity_limits[k])}")
        if np.isfinite(chain.effort_limits[k]):
            out.append(f"effort = {_num(chain.effort_limits[k])}")
        out += [
            f"armature = {_num(chain.armature[k])}",
            f"damping = {_num(chain.damping[k])}",
            f"friction = {_num(chain.friction[k])}",
        ]
    T = chain.tip
    out += [
        "",
        "[tool]",
        f"name = {q(chain.tip_name)}",
        f"parent = {q(chain.link_names[-1])}",
        f"xyz = {_list(T[:3, 3])}",
        f"rpy = {_list(matrix_to_rpy(T[:3, :3]))}",
    ]
    for k in range(chain.dof):
        I = chain.inertias[k]
        out += [
            "",
            f"[link.{q(chain.link_names[k + 1])}]",
            f"mass = {_num(chain.masses[k])}",
            f"com = {_list(chain.coms[k])}",
            f"inertia = {{ ixx = {_num(I[0, 0])}, iyy = {_num(I[1, 1])}, izz = {_num(I[2, 2])}, "
            f"ixy = {_num(I[0, 1])}, ixz = {_num(I[0, 2])}, iyz = {_num(I[1, 2])} }}",
        ]
    return "\n".join(out) + "\n"
