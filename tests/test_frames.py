"""frame_pose and frame_jacobian = Pinocchio's updateFramePlacements / getFrameJacobian, for every URDF link of a
serial chain (body frames, links merged by fixed joints, links below welded joints) in the three references.

Pinocchio reads the same URDF, reduced to the chain's joints (validate.pinocchio_model); a link is Pinocchio's
BODY frame of that name. Our rows are [ω; v], Pinocchio's [v; ω] (to_pinocchio_order swaps them).
Tolerance: 1e-12, relative to max(1, the quantity's size).
"""

import numpy as np
import pinocchio as pin
import pytest

import soarobot as so
from helpers import ERD_ARMS, erd_path, random_state, rel_err
from soarobot.model.spatial import to_pinocchio_order
from soarobot.recursions.frames import frame_names
from soarobot.recursions.validate import pinocchio_model

TOL = 1e-12
REFERENCES = {"world": pin.WORLD, "local": pin.LOCAL, "local_world_aligned": pin.LOCAL_WORLD_ALIGNED}
NO_FIXED_JOINT = {"so100"}  # its URDF has no fixed joint: every link is a body
ROBOTS = [("irb6620", None, None)] + ERD_ARMS


def _path(name, rel):
    return str(so.irb6620_urdf_path()) if name == "irb6620" else erd_path(rel)


def compare_frames(robot, model, config, q_samples):
    """The worst error of the poses and of each reference's Jacobians over every frame and sample."""
    data = model.createData()
    worst = {"pose": 0.0, **{r: 0.0 for r in REFERENCES}}
    for q in q_samples:
        qp = config(q)
        pin.computeJointJacobians(model, data, qp)
        pin.updateFramePlacements(model, data)
        for f in frame_names(robot):
            fid = model.getFrameId(f, pin.BODY)
            assert fid < len(model.frames), f"Pinocchio has no body frame {f!r}"
            worst["pose"] = max(worst["pose"], rel_err(so.frame_pose(robot, q, f), data.oMf[fid].homogeneous))
            for ref, pin_ref in REFERENCES.items():
                J = so.frame_jacobian(robot, q, f, ref)
                assert J.shape == (6, robot.dof)
                worst[ref] = max(
                    worst[ref], rel_err(to_pinocchio_order(J), pin.getFrameJacobian(model, data, fid, pin_ref))
                )
    return worst


@pytest.mark.parametrize("name,rel,tip", ROBOTS, ids=[r[0] for r in ROBOTS])
def test_every_link_frame_matches_pinocchio(name, rel, tip):
    path = _path(name, rel)
    chain = so.SerialChain.from_urdf(path, tip_link=tip)
    model, config = pinocchio_model(path, chain)
    rng = np.random.default_rng(7)
    # every URDF link the chain carries is a frame; some of them are merged into a body by a fixed joint
    names = frame_names(chain)
    assert set(names) >= set(chain.link_names) | {chain.tip_name}
    fixed = [f for f in names if f not in chain.link_names]
    assert bool(fixed) == (name not in NO_FIXED_JOINT), (name, fixed)
    worst = compare_frames(chain, model, config, [random_state(chain, rng)[0] for _ in range(3)])
    assert max(worst.values()) < TOL, (name, worst)


def test_the_tip_frame_is_the_tip_jacobian_and_pose(rng):
    chain = so.SerialChain.from_urdf(erd_path("panda_description/urdf/panda.urdf"), tip_link="panda_hand_tcp")
    for _ in range(3):
        q = random_state(chain, rng)[0]
        assert rel_err(so.frame_jacobian(chain, q, chain.tip_name), so.jacobian(chain, q)) < TOL
        assert rel_err(so.frame_pose(chain, q, chain.tip_name), so.tip_pose(chain, q)) < TOL


def test_frames_below_a_welded_joint_move_with_their_body(rng):
    """panda's fingers are welded (locked at 0): their links are frames of the hand's body."""
    chain = so.SerialChain.from_urdf(erd_path("panda_description/urdf/panda.urdf"), tip_link="panda_hand_tcp")
    assert "panda_finger_joint1" in chain.welded
    assert "panda_leftfinger" in frame_names(chain)
    q = random_state(chain, rng)[0]
    J = so.frame_jacobian(chain, q, "panda_leftfinger", "local_world_aligned")
    assert np.abs(J[:, -1]).max() > 0.01  # the last arm joint moves it


def test_a_frame_on_the_base_does_not_move_and_a_link_ignores_joints_beyond_it(rng):
    chain = so.SerialChain.from_urdf(erd_path("ur_description/urdf/ur5_robot.urdf"))
    q = random_state(chain, rng)[0]
    base = chain.link_names[0]
    assert np.array_equal(so.frame_jacobian(chain, q, base, "world"), np.zeros((6, 6)))
    J = so.frame_jacobian(chain, q, chain.link_names[2], "world")  # body 2: joints 0 and 1 only
    assert np.abs(J[:, :2]).max() > 0.1 and not J[:, 2:].any()


def test_a_chain_from_a_parameter_file_has_its_body_frames_and_tip(rng):
    chain = so.load_irb6620()
    assert frame_names(chain) == tuple(chain.link_names) + (chain.tip_name,)
    q = random_state(chain, rng)[0]
    assert rel_err(so.frame_pose(chain, q, chain.tip_name), so.tip_pose(chain, q)) < TOL
    kin = so.forward_kinematics(chain, q)
    assert rel_err(so.frame_pose(chain, q, chain.link_names[3]), kin.link_transform(2)) < TOL


def test_a_new_tip_is_the_tip_frame(rng):
    chain = so.SerialChain.from_urdf(erd_path("ur_description/urdf/ur5_robot.urdf"))
    tip = np.eye(4)
    tip[:3, 3] = [0.0, 0.1, 0.2]
    moved = chain.replace(tip=chain.tip @ tip)
    q = random_state(chain, rng)[0]
    assert rel_err(so.frame_pose(moved, q, moved.tip_name), so.tip_pose(moved, q)) < TOL
    assert rel_err(so.frame_jacobian(moved, q, moved.tip_name), so.jacobian(moved, q)) < TOL
    assert rel_err(so.frame_pose(moved, q, moved.tip_name), so.frame_pose(chain, q, chain.tip_name) @ tip) < TOL


def test_bad_frame_and_reference_are_named():
    chain = so.load_irb6620()
    with pytest.raises(so.SoarobotError, match="no frame 'nowhere'"):
        so.frame_pose(chain, np.zeros(6), "nowhere")
    with pytest.raises(so.SoarobotError, match="reference must be one of"):
        so.frame_jacobian(chain, np.zeros(6), chain.tip_name, "WORLD")
    with pytest.raises(so.SoarobotError, match="q"):
        so.frame_pose(chain, np.zeros(5), chain.tip_name)
