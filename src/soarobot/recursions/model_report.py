"""What a user must see before trusting a model read from a URDF: the chain, the merged bodies, the tip,
every warning; and the ``soarobot inspect`` command that prints it.

The bodies are those the dynamics uses (fixed links merged, thesis §3.1: one body per moving joint), so
the masses, centres of mass and principal moments shown are the ones every computation sees.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..model.bodies import principal_moments
from ..model.chain import SerialChain
from ..foundation.errors import SoarobotWarning


def _v(x, digits: int = 4) -> str:
    return "[" + ", ".join(f"{float(v):.{digits}g}" for v in np.atleast_1d(x)) + "]"


def _limit(lo: float, hi: float) -> str:
    return "none" if not (np.isfinite(lo) or np.isfinite(hi)) else f"[{lo:.4g}, {hi:.4g}]"


def load_with_warnings(
    path, tip_link: str | None = None, *, strict: bool = False, **options
) -> tuple[SerialChain, list[str]]:
    """Read a robot file (a URDF as :meth:`SerialChain.from_urdf`, ``strict`` included; a xacro, an MJCF or a
    parameter file as :func:`soarobot.model.robots.load_robot` with ``options``) and return the chain and the
    warnings the reading gave."""
    import os

    from ..model.robots import load_robot, robot_kind

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SoarobotWarning)
        if robot_kind(path) == "urdf" and os.path.isfile(path) and "xacro_args" not in options:
            chain = SerialChain.from_urdf(path, tip_link=tip_link, strict=strict, **options)
        else:
            chain = load_robot(path, tip_link, **options)
    return chain, [str(w.message) for w in caught if issubclass(w.category, SoarobotWarning)]


# Damping time constants below this (s) are shown: 20 control periods at the default 1 ms.
DAMPING_NOTE_BELOW = 0.02


def damping_time_constant(chain: SerialChain) -> tuple[str, float] | None:
    """The damped joint whose velocity decays fastest under its own damping, 𝓜_kk(q) / damping_k at q = 0
    (clipped into the joint ranges), and that time constant in s; None without damping. A controller holds its
    torque over a control period while the damping torque changes with q̇, so tracking is exact only for
    periods well below this (pybullet_data's iiwa: 2 ms on its 0.3 kg wrist)."""
    from ..model.chain import _mass_matrix_numpy

    damped = np.flatnonzero(chain.damping > 0)
    if not damped.size:
        return None
    M = _mass_matrix_numpy(chain, np.clip(np.zeros(chain.dof), chain.lower, chain.upper))
    tau = np.diag(M)[damped] / chain.damping[damped]
    k = int(damped[np.argmin(tau)])
    return chain.joint_names[k], float(tau.min())


def describe(chain: SerialChain, warnings_seen=()) -> str:
    """A plain-text report of the chain: joints (type, axis, limits), each moving body after merging (mass,
    centre of mass, principal moments, the URDF links merged into it), the tip, the total moving mass, the
    structural mass-matrix check, a damping time constant near the control period, the changes MuJoCo needs,
    and the warnings given."""
    from .export import mujoco_ready

    n = chain.dof
    lines = [
        f"robot {chain.name!r}: {n} moving joints" + (f", from {chain.source}" if chain.source else ""),
        f"base {chain.link_names[0]!r}, tip {chain.tip_name!r}",
        "",
        "joints (axis in the joint frame; limits in rad or m, rad/s or m/s, N·m or N):",
    ]
    w = max(len(j) for j in chain.joint_names)
    for k, j in enumerate(chain.joint_names):
        kind = chain.joint_type_name(k)
        if kind == "revolute" and not (np.isfinite(chain.lower[k]) or np.isfinite(chain.upper[k])):
            kind = "continuous"
        lines.append(
            f"  {k + 1:>3} {j:<{w}}  {kind:<10} axis {_v(chain.axes[k])}  range {_limit(chain.lower[k], chain.upper[k])}"
            f"  velocity {chain.velocity_limits[k]:.4g}  effort {chain.effort_limits[k]:.4g}"
            + (f"  damping {chain.damping[k]:.4g}" if chain.damping[k] else "")
            + (f"  friction {chain.friction[k]:.4g}" if chain.friction[k] else "")
        )
    lines += [
        "",
        "bodies after merging fixed links (mass kg; centre of mass m, in the link frame; principal moments "
        "about it, kg·m²):",
    ]
    w = max(len(x) for x in chain.link_names)
    for k in range(n):
        name = chain.link_names[k + 1]
        merged = chain.merged[k + 1][1:] if len(chain.merged) > k + 1 else ()
        lines.append(
            f"  {name:<{w}}  mass {chain.masses[k]:<10.5g} com {_v(chain.coms[k])}  moments "
            f"{_v(principal_moments(chain.inertias[k]))}" + (f"  merged: {', '.join(merged)}" if merged else "")
        )
    if chain.merged and len(chain.merged[0]) > 1:
        lines.append(f"  fixed to the base (not moving, no effect on the dynamics): {', '.join(chain.merged[0][1:])}")
    if chain.welded:
        lines.append(f"  joints off the chain, locked at 0 and merged: {', '.join(chain.welded)}")
    tip = chain.tip
    lines += [
        "",
        f"tip {chain.tip_name!r}: at {_v(tip[:3, 3])} m in the frame of {chain.link_names[-1]!r}",
        f"total moving mass {chain.masses.sum():.6g} kg",
    ]
    meshes = [v for v in chain.visuals if v.kind == "visual"]
    if chain.visuals:
        missing = sum(v.path is None for v in chain.visuals)
        lines.append(
            f"meshes: {len(meshes)} visual, {len(chain.visuals) - len(meshes)} collision"
            + (f", {missing} not found" if missing else "")
        )
    reason = chain.singular_joint()
    lines.append(
        "mass matrix: regular (forward dynamics and simulation can run)"
        if reason is None
        else f"mass matrix: SINGULAR, forward dynamics and simulation are refused: {reason}"
    )
    slow = damping_time_constant(chain)
    if slow is not None and slow[1] < DAMPING_NOTE_BELOW:
        lines.append(
            f"damping: joint {slow[0]!r} has time constant {slow[1] * 1e3:.3g} ms (𝓜_kk / damping at q = 0); "
            "torque held over a control period that is not well below it tracks less exactly (--control-dt)"
        )
    _, notes = mujoco_ready(chain)
    for note in notes:
        lines.append(f"MJCF export changes {note}")
    lines.append("")
    lines += [f"warning: {m}" for m in warnings_seen] or ["no warnings"]
    return visible("\n".join(lines))


# Characters a terminal acts on instead of showing: C0 controls but the newline, DEL, C1 controls (U+0080 to
# U+009F, e.g. U+009B, a CSI), and the bidirectional marks, embeddings, overrides and isolates, which reorder
# what follows them on the line.
_INVISIBLE = (
    {c for c in range(0x20) if c != 0x0A}
    | set(range(0x7F, 0xA0))
    | {0x061C, 0x200E, 0x200F}
    | set(range(0x202A, 0x202F))
    | set(range(0x2066, 0x206A))
)


def visible(text: str) -> str:
    """``text`` with every character a terminal would act on written as a visible escape (``\\x9b``,
    ``\\u202e``): a name in a model file must not move the cursor or reverse the line it is printed on."""
    return "".join(
        (f"\\x{ord(ch):02x}" if ord(ch) < 0x100 else f"\\u{ord(ch):04x}") if ord(ch) in _INVISIBLE else ch
        for ch in text
    )
