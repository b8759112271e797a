"""Every URDF in example-robot-data, found on disk rather than listed by hand: every serial path from the root
to a leaf with at least two movable joints loads, equals Pinocchio (read from the same file) to 1e-9 relative
in inverse dynamics, mass matrix, forward dynamics (where 𝓜 is positive definite) and the tip Jacobian, and
its MJCF compiles and equals the chain MuJoCo is given (exactly the chain where no adjustment was needed, the
adjusted one otherwise) to 1e-8."""

import time
import warnings

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from helpers import erd_dir, erd_path, rel_err

import soarobot as so
from soarobot.model.chain import build_chain, merge_fixed_links, parse_urdf, select_path
from soarobot.recursions.export import mjcf_string, mujoco_ready
from soarobot.foundation.mujoco_compat import dense_mass_matrix

STATES = 2  # per path: a few random states, one Pinocchio model per file
# Paths that cannot be checked, per file: (reason, number of paths). "*" marks a file refused as a whole.
MIMIC = "a joint on the path mimics another (mimic joints are not modelled)"
EXPECTED_UNCHECKED = {
    "alex_description/urdf/alex_psyonic_hands.urdf": {(MIMIC, 8)},
    "baxter_description/urdf/baxter.urdf": {(MIMIC, 2)},
    "panda_description/urdf/panda.urdf": {(MIMIC, 1)},
    "panda_description/urdf/panda_collision.urdf": {(MIMIC, 1)},
    "pr2_description/urdf/pr2.urdf": {(MIMIC, 8)},
    "romeo_description/urdf/romeo.urdf": {(MIMIC, 8)},
    "talos_data/robots/talos_full_v2.urdf": {(MIMIC, 8)},
    "talos_data/robots/talos_full_v2_box.urdf": {(MIMIC, 8)},
    "talos_data/robots/talos_left_arm.urdf": {(MIMIC, 4)},
    "talos_data/robots/talos_reduced.urdf": {(MIMIC, 8)},
    "talos_data/robots/talos_reduced_box.urdf": {(MIMIC, 8)},
    "talos_data/robots/talos_reduced_corrected.urdf": {(MIMIC, 8)},
    "tiago_pro_description/robots/tiago_pro.urdf": {(MIMIC, 6)},
    # a negative principal moment far beyond round-off on a moving link: refused on the paths it moves with
    # (its link 'body', fixed to the base, is only a warning, as TIAGo's antenna is: TIAGo loads)
    "romeo_description/urdf/romeo_laas_small.urdf": {
        ("link 'LHipPitch_link': inertia has a negative principal moment", 13),
        ("link 'RHipPitch_link': inertia has a negative principal moment", 13),
    },
    # a wrapper with no <link> (it includes the UR3 by xacro)
    "ur_description/urdf/ur3.urdf": {("* has no links", 1)},
}


def _reason(leaf: str, message: str) -> str:
    if "mimics another joint" in message:
        return MIMIC
    return ("* " if leaf == "*" else "") + message.split(" (principal moments")[0]


def leaves_with_paths(tree):
    """(leaf, movable joints on the root-to-leaf path) for every leaf."""
    out = []
    for link in tree.links:
        if tree.children[link]:
            continue
        joints, l = [], link
        while l in tree.parent_joint:
            j = tree.parent_joint[l]
            joints.append(j)
            l = j.parent
        out.append((link, [j for j in reversed(joints) if j.type != "fixed"]))
    return out


def pin_config(model, chain, q):
    """Our q on the chain's joints as a configuration of the full Pinocchio model (every other joint at its
    neutral position, i.e. locked at 0 as the chain welds it); and the velocity indices of the chain's joints."""
    x = pin.neutral(model)
    idx = []
    for name, qk in zip(chain.joint_names, q):
        j = model.joints[model.getJointId(name)]
        if j.nq == 2:
            x[j.idx_q : j.idx_q + 2] = np.cos(qk), np.sin(qk)
        else:
            x[j.idx_q] = qk
        idx.append(j.idx_v)
    return x, np.array(idx)


def check_path(path, tree, leaf, model, data, rng):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", so.SoarobotWarning)
        base, tip, joints = select_path(tree, None, leaf)
        chain = build_chain(tree, base, tip, joints, merge_fixed_links(tree, base, joints))
    warned = sum(issubclass(w.category, so.SoarobotWarning) for w in caught)
    plant, notes = mujoco_ready(chain)
    mm = mujoco.MjModel.from_xml_string(mjcf_string(chain, visuals=False))
    mm.dof_frictionloss[:] = 0.0  # dry friction is a MuJoCo constraint, not part of the rigid-body model
    md = mujoco.MjData(mm)
    fid = model.getFrameId(leaf, pin.BODY)
    regular = chain.singular_joint() is None
    lo = np.where(np.isfinite(chain.lower), chain.lower, -np.pi)
    hi = np.where(np.isfinite(chain.upper), chain.upper, np.pi)
    worst = {"pin": 0.0, "mujoco": 0.0, "adjust": 0.0}
    for _ in range(STATES):
        q, qd, qdd = rng.uniform(lo, hi), rng.normal(size=chain.dof), rng.normal(size=chain.dof)
        x, iv = pin_config(model, chain, q)
        v, a = np.zeros(model.nv), np.zeros(model.nv)
        v[iv], a[iv] = qd, qdd
        tau = so.inverse_dynamics(chain, q, qd, qdd)
        M = so.mass_matrix(chain, q)
        J = so.jacobian(chain, q)
        tau_p = pin.rnea(model, data, x, v, a)[iv] + chain.damping * qd
        Mp = pin.crba(model, data, x)
        Mp = (np.triu(Mp) + np.triu(Mp, 1).T)[np.ix_(iv, iv)]
        pin.computeJointJacobians(model, data, x)
        pin.framesForwardKinematics(model, data, x)
        Jp = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:, iv]
        errs = [rel_err(tau, tau_p), rel_err(M, Mp), rel_err(J, np.r_[Jp[3:], Jp[:3]])]
        if regular:
            t = rng.normal(size=chain.dof)
            nle = pin.nonLinearEffects(model, data, x, v)[iv] + chain.damping * qd
            errs.append(rel_err(so.forward_dynamics(chain, q, qd, t), np.linalg.solve(Mp, t - nle)))
        worst["pin"] = max(worst["pin"], *errs)
        md.qpos[:], md.qvel[:], md.qacc[:] = q, qd, qdd
        mujoco.mj_forward(mm, md)
        md.qacc[:] = qdd  # mj_forward overwrote it with its own accelerations
        mujoco.mj_inverse(mm, md)
        # mj_inverse gives the applied force, damping included, as our inverse dynamics does
        worst["mujoco"] = max(
            worst["mujoco"],
            rel_err(dense_mass_matrix(mm, md), so.mass_matrix(plant, q)),
            rel_err(md.qfrc_inverse, so.inverse_dynamics(plant, q, qd, qdd)),
        )
        worst["adjust"] = max(worst["adjust"], rel_err(so.mass_matrix(plant, q), M))
    return chain, notes, worst, warned


def test_every_serial_path_in_example_robot_data():
    start = time.perf_counter()
    files = sorted(erd_dir().rglob("*.urdf"))
    assert len(files) > 50
    rng = np.random.default_rng(0)
    checked, unchecked, adjusted, warned = 0, {}, 0, 0
    for f in files:
        rel = str(f.relative_to(erd_dir()))
        try:
            tree = parse_urdf(f)
        except so.SoarobotError as e:
            unchecked[(rel, "*")] = str(e).split(": ", 1)[-1]
            continue
        model = pin.buildModelFromUrdf(str(f))
        data = model.createData()
        for leaf, movable in leaves_with_paths(tree):
            if len(movable) < 2:
                continue
            try:
                chain, notes, worst, w = check_path(f, tree, leaf, model, data, rng)
            except so.SoarobotError as e:
                unchecked[(rel, leaf)] = str(e).split(": ", 1)[-1]
                continue
            assert worst["pin"] < 1e-9, (rel, leaf, worst)
            assert worst["mujoco"] < 1e-8, (rel, leaf, worst)
            if not notes:
                assert worst["adjust"] == 0.0
            adjusted += bool(notes)
            warned += bool(w)
            checked += 1
    elapsed = time.perf_counter() - start
    print(
        f"\nexample-robot-data: {len(files)} URDFs, {checked} serial paths checked against Pinocchio and MuJoCo "
        f"({adjusted} with recorded MJCF adjustments, {warned} with a triangle-inequality warning), "
        f"{len(unchecked)} not checked, {elapsed:.1f} s"
    )
    for key, reason in sorted(unchecked.items()):
        print(f"  not checked: {key[0]} -> {key[1]}: {reason}")
    assert checked > 100
    summary = {}
    for (rel, leaf), reason in unchecked.items():
        summary.setdefault(rel, []).append(_reason(leaf, reason))
    assert {rel: {(r, reasons.count(r)) for r in reasons} for rel, reasons in summary.items()} == EXPECTED_UNCHECKED


def test_tiago_loads_with_a_warning_for_its_antenna():
    """TIAGo's antenna, fixed to the base off the arm, has a principal moment of −3.5e-8 kg·m²: a warning naming
    it (the chain's dynamics do not depend on it), and the arm agrees with Pinocchio."""
    path = erd_path("tiago_description/robots/tiago.urdf")
    with pytest.warns(
        so.SoarobotWarning,
        match="link 'base_antenna_left_link': inertia has a negative principal moment.*fixed to the base",
    ):
        chain = so.SerialChain.from_urdf(path, tip_link="arm_tool_link")
    assert chain.dof == 8
    model = pin.buildModelFromUrdf(path)
    _, _, worst, _ = check_path(
        path, parse_urdf(path), "arm_tool_link", model, model.createData(), np.random.default_rng(0)
    )
    assert worst["pin"] < 1e-9 and worst["mujoco"] < 1e-8, worst
