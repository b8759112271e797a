"""Writers of a SerialChain as URDF (for Pinocchio, ROS) and MJCF (for MuJoCo), from the one source.

Numbers are written with ``repr`` (17 significant digits), so a file read back gives the same floats.
"""

from __future__ import annotations

import os
from xml.sax.saxutils import quoteattr

import numpy as np

from .chain import SerialChain
from .spatial import matrix_to_rpy


def fmt(x) -> str:
    """Floats at full precision, space-separated."""
    return " ".join(repr(float(v)) for v in np.atleast_1d(x))


def _limit_attrs(chain: SerialChain, k: int) -> str:
    attrs = []
    if np.isfinite(chain.lower[k]):
        attrs.append(f'lower="{fmt(chain.lower[k])}" upper="{fmt(chain.upper[k])}"')
    attrs.append(f'effort="{fmt(chain.effort_limits[k]) if np.isfinite(chain.effort_limits[k]) else "0"}"')
    attrs.append(f'velocity="{fmt(chain.velocity_limits[k]) if np.isfinite(chain.velocity_limits[k]) else "0"}"')
    return " ".join(attrs)


def urdf_string(chain: SerialChain, *, extra_links: str = "") -> str:
    """The chain as a URDF document. Link frames are the joint frames; each inertial sits at the centre
    of mass with the inertia in the link's axes (rpy 0); the tip is a massless link on a fixed joint.
    ``extra_links`` is inserted verbatim inside <robot> (visual geometry, for instance)."""
    out = [f'<?xml version="1.0"?>', f"<robot name={quoteattr(chain.name)}>",
           f"  <link name={quoteattr(chain.link_names[0])}/>"]
    for k in range(chain.dof):
        I = chain.inertias[k]
        out += [
            f"  <link name={quoteattr(chain.link_names[k + 1])}>",
            "    <inertial>",
            f'      <origin xyz="{fmt(chain.coms[k])}" rpy="0 0 0"/>',
            f'      <mass value="{fmt(chain.masses[k])}"/>',
            f'      <inertia ixx="{fmt(I[0, 0])}" ixy="{fmt(I[0, 1])}" ixz="{fmt(I[0, 2])}" '
            f'iyy="{fmt(I[1, 1])}" iyz="{fmt(I[1, 2])}" izz="{fmt(I[2, 2])}"/>',
            "    </inertial>",
            "  </link>",
        ]
        X = chain.placements[k]
        lim_type = "prismatic" if chain.joint_types[k] == 1 else (
            "revolute" if np.isfinite(chain.lower[k]) else "continuous")
        out += [
            f"  <joint name={quoteattr(chain.joint_names[k])} type=\"{lim_type}\">",
            f"    <parent link={quoteattr(chain.link_names[k])}/>",
            f"    <child link={quoteattr(chain.link_names[k + 1])}/>",
            f'    <origin xyz="{fmt(X[:3, 3])}" rpy="{fmt(matrix_to_rpy(X[:3, :3]))}"/>',
            f'    <axis xyz="{fmt(chain.axes[k])}"/>',
            f"    <limit {_limit_attrs(chain, k)}/>",
        ]
        if chain.damping[k] or chain.friction[k]:
            out.append(f'    <dynamics damping="{fmt(chain.damping[k])}" friction="{fmt(chain.friction[k])}"/>')
        out.append("  </joint>")
    if chain.tip_name not in chain.link_names:
        out += [f"  <link name={quoteattr(chain.tip_name)}/>",
                f"  <joint name={quoteattr(chain.tip_name + '_joint')} type=\"fixed\">",
                f"    <parent link={quoteattr(chain.link_names[-1])}/>",
                f"    <child link={quoteattr(chain.tip_name)}/>",
                f'    <origin xyz="{fmt(chain.tip[:3, 3])}" rpy="{fmt(matrix_to_rpy(chain.tip[:3, :3]))}"/>',
                "  </joint>"]
    if extra_links:
        out.append(extra_links)
    out.append("</robot>")
    return "\n".join(out) + "\n"


def write_urdf(chain: SerialChain, path, **kw) -> str:
    """Write :func:`urdf_string` to ``path`` atomically; returns the path."""
    path = os.fspath(path)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(urdf_string(chain, **kw))
    os.replace(tmp, path)
    return path
