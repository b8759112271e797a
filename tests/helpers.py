"""Test helpers: Pinocchio models of our chains, example-robot-data arms, random chains."""

from __future__ import annotations

import os
import zlib
from importlib import metadata
from pathlib import Path

import numpy as np

import soarobot as so
from soarobot.recursions.export import write_urdf
from soarobot.recursions.validate import pinocchio_model


def erd_dir() -> Path:
    """The example-robot-data robots folder (the wheel ships data only, under cmeel.prefix)."""
    dist = metadata.distribution("example-robot-data")
    for f in dist.files or []:
        s = str(f)
        if s.endswith("robots/ur_description/urdf/ur5_robot.urdf"):
            return Path(dist.locate_file(f)).parents[2]
    raise RuntimeError("example-robot-data is installed but its robots folder was not found")


# (name, URDF path inside robots/, tip_link or None)
ERD_ARMS = [
    ("ur3", "ur_description/urdf/ur3_robot.urdf", None),
    ("ur5", "ur_description/urdf/ur5_robot.urdf", None),
    ("ur10", "ur_description/urdf/ur10_robot.urdf", None),
    ("panda", "panda_description/urdf/panda.urdf", "panda_hand_tcp"),
    ("xarm7", "xarm_description/urdf/xarm7.urdf", None),
    ("z1", "z1_description/urdf/z1.urdf", None),
    ("kinova", "kinova_description/robots/kinova.urdf", None),
    ("so100", "so_arm_description/urdf/so100.urdf", None),
]


def erd_path(rel: str) -> str:
    return str(erd_dir() / rel)


def pin_model(urdf_path: str, chain: so.SerialChain):
    """Pinocchio model of the URDF reduced to the chain's joints (validate.pinocchio_model), and the frame id
    of the chain's tip."""
    model, _ = pinocchio_model(urdf_path, chain)
    return model, model.getFrameId(chain.tip_name)


def erd_arm(name: str, rel: str, tip: str):
    """An example-robot-data arm of ERD_ARMS: its chain, Pinocchio model, tip frame id, and a generator seeded
    from its name (stable across processes, unlike hash())."""
    path = erd_path(rel)
    chain = so.SerialChain.from_urdf(path, tip_link=tip)
    model, fid = pin_model(path, chain)
    return chain, model, fid, np.random.default_rng(zlib.crc32(name.encode()))


def rel_err(a, b) -> float:
    a, b = np.asarray(a), np.asarray(b)
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


def random_state(chain: so.SerialChain, rng: np.random.Generator):
    lo = np.where(np.isfinite(chain.lower), chain.lower, -np.pi)
    hi = np.where(np.isfinite(chain.upper), chain.upper, np.pi)
    q = rng.uniform(lo, hi)
    return q, rng.normal(size=chain.dof), rng.normal(size=chain.dof)


def random_chain(
    rng: np.random.Generator, n: int, prismatic_share: float = 0.3, coordinate_axes: bool = False
) -> so.SerialChain:
    """A random serial chain: random joint types, axes and placements, full inertias with products of inertia.
    With ``coordinate_axes`` each axis is ±x, ±y or ±z of its joint frame, at random, and about half the
    placements have no rotation."""
    from soarobot.model.spatial import exp3

    types, axes, placements, masses, coms, inertias = [], [], [], [], [], []
    for k in range(n):
        types.append("prismatic" if rng.random() < prismatic_share else "revolute")
        a = rng.normal(size=3)
        if coordinate_axes:
            a = np.where(np.arange(3) == rng.integers(3), rng.choice([-1.0, 1.0]), 0.0)
        axes.append(a / np.linalg.norm(a))
        T = np.eye(4)
        T[:3, :3] = exp3(rng.normal(size=3))
        if coordinate_axes and rng.random() < 0.5:
            T[:3, :3] = np.eye(3)
        T[:3, 3] = rng.normal(scale=0.3, size=3)
        placements.append(T)
        masses.append(rng.uniform(0.2, 5.0))
        coms.append(rng.normal(scale=0.2, size=3))
        # principal moments satisfying the triangle inequality, rotated
        d = rng.uniform(0.01, 0.5, size=3)
        lo, hi = abs(d[0] - d[1]), d[0] + d[1]
        d[2] = lo + (hi - lo) * rng.uniform(0.05, 0.95)
        Rr = exp3(rng.normal(size=3))
        inertias.append(Rr @ np.diag(d) @ Rr.T)
    tip = np.eye(4)
    tip[:3, 3] = rng.normal(scale=0.2, size=3)
    return so.SerialChain.build(
        name="random",
        joint_names=[f"j{k}" for k in range(n)],
        link_names=[f"l{k}" for k in range(n + 1)],
        joint_types=types,
        axes=axes,
        placements=placements,
        masses=masses,
        coms=coms,
        inertias=inertias,
        lower=np.full(n, -2.0),
        upper=np.full(n, 2.0),
        tip=tip,
        tip_name="tip",
    )


def chain_and_pin(chain: so.SerialChain, tmp_dir) -> tuple:
    """Write the chain as URDF, read it back with Pinocchio."""
    path = os.path.join(str(tmp_dir), f"{chain.name}.urdf")
    write_urdf(chain, path)
    return pin_model(path, chain)


def pin_q(model, q) -> np.ndarray:
    """Our joint positions as a Pinocchio configuration (continuous joints take cos, sin)."""
    out, i = [], 0
    for j in model.joints[1:]:
        if j.nq == 2:
            out += [np.cos(q[i]), np.sin(q[i])]
        else:
            out.append(q[i])
        i += 1
    return np.array(out)


def assert_both_outcomes(outcomes: dict, min_share: float) -> None:
    """A fuzz test's tally {"accepted": n, "refused": m}: each branch must have run on at least ``min_share`` of
    the examples, so that neither the checks on accepted input nor the refusal is vacuous."""
    total = sum(outcomes.values())
    shares = {k: outcomes.get(k, 0) / max(total, 1) for k in ("accepted", "refused")}
    assert total >= 20 and min(shares.values()) >= min_share, (dict(outcomes), shares)


# MJCF arms that ship in registry packages. robosuite's own wheel pins numpy below 2 through its dependency
# mink, which breaks Pinocchio, so it is not installed: .ci/run downloads the pinned wheel without its
# dependencies and unpacks its robot assets into the folder SOAROBOT_ROBOSUITE_ASSETS names. robosuite-models
# (no dependencies) is in the test extra.
ROBOSUITE_ARMS = ("iiwa", "jaco", "kinova3", "panda", "sawyer", "spot_arm", "ur5e", "xarm7")
ROBOSUITE_MODELS_ARMS = ("arx5", "vx300s", "z1")


def _package_folder(name: str) -> Path | None:
    import importlib.util

    spec = importlib.util.find_spec(name)  # finds it without running the package
    return Path(spec.origin).parent if spec is not None and spec.origin else None


def robosuite_assets() -> Path | None:
    """robosuite's models/assets folder: from SOAROBOT_ROBOSUITE_ASSETS, or an installed robosuite."""
    env = os.environ.get("SOAROBOT_ROBOSUITE_ASSETS")
    if env:
        return Path(env)
    pkg = _package_folder("robosuite")
    return pkg / "models" / "assets" if pkg is not None else None


def mjcf_arms() -> list[tuple[str, str]]:
    """(name, robot.xml path) of every serial arm found; the test that uses them skips, with the reason, when a
    source is absent outside CI, and fails under CI."""
    out = []
    rs = robosuite_assets()
    if rs is not None:
        out += [(f"robosuite-{n}", str(rs / "robots" / n / "robot.xml")) for n in ROBOSUITE_ARMS]
    rm = _package_folder("robosuite_models")
    if rm is not None:
        out += [
            (f"robosuite_models-{n}", str(rm / "assets" / "robots" / n / "robot.xml")) for n in ROBOSUITE_MODELS_ARMS
        ]
    return out
