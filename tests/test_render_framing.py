"""The video camera keeps the whole robot in the picture at any size: every robot geom's bounding sphere,
at every sampled instant, projects inside the view of a 640×480 frame, for arms 100 times smaller and 10
times larger than the IRB 6620, and the robot fills a fair part of the picture."""

import types

import mujoco
import numpy as np
import pytest
from test_core_chain import joint, link

import soarobot as so
from soarobot.recursions.export import mjcf_for_chain
from soarobot.render.video import _camera


def arm(tmp_path, scale):
    body = (
        '<link name="base"/>'
        + link("a")
        + link("b")
        + link("c")
        + joint("j1", "base", "a", xyz=f"0 0 {0.5 * scale}", rpy="0 0 0")
        + joint("j2", "a", "b", xyz=f"0 0 {0.3 * scale}", rpy="0 0 0", axis="0 1 0")
        + joint("j3", "b", "c", xyz=f"{0.8 * scale} 0 0", rpy="0 0 0", axis="0 1 0")
    )
    path = tmp_path / "arm.urdf"
    path.write_text(f'<robot name="arm">{body}</robot>')
    chain = so.SerialChain.from_urdf(path)
    return chain.replace(tip=np.r_[np.c_[np.eye(3), [0.6 * scale, 0, 0]], [[0, 0, 0, 1]]])


@pytest.mark.parametrize("scale", [0.01, 1.0, 30.0])
def test_the_whole_robot_is_in_view_at_any_size(tmp_path, scale):
    chain = arm(tmp_path, scale)
    model = mujoco.MjModel.from_xml_path(mjcf_for_chain(chain, tmp_path))
    rng = np.random.default_rng(1)
    q = rng.uniform(-1.5, 1.5, size=(20, chain.dof))
    tips = np.array([so.tip_pose(chain, x)[:3, 3] for x in q])
    replay = types.SimpleNamespace(model=model, q=q, qpos_adr=np.arange(chain.dof), tip_des=tips, tip=tips)
    cam = _camera(replay, None, None)
    scene, opt, data = mujoco.MjvScene(model, maxgeom=1000), mujoco.MjvOption(), mujoco.MjData(model)
    robot = np.flatnonzero((model.geom_bodyid > 0) & (model.geom_rgba[:, 3] > 0))
    assert robot.size >= 3
    half_v = np.tan(np.radians(model.vis.global_.fovy) / 2)  # the picture is 4:3, as _camera assumes by default
    half_h = half_v * 640 / 480
    widest = 0.0
    for x in q:
        data.qpos[:] = x
        mujoco.mj_forward(model, data)
        mujoco.mjv_updateScene(model, data, opt, None, cam, mujoco.mjtCatBit.mjCAT_ALL, scene)
        c = scene.camera[0]
        pos, fwd, up = np.array(c.pos), np.array(c.forward), np.array(c.up)
        right = np.cross(fwd, up)
        for g in robot:
            d = data.geom_xpos[g] - pos
            depth = d @ fwd
            r = model.geom_rbound[g]
            assert depth > r, "a geom is behind or around the camera"
            # the sphere's silhouette stays inside the frustum (a conservative bound: centre ± r / cos)
            for axis, half in ((right, half_h), (up, half_v)):
                reach = (abs(d @ axis) + r * np.sqrt(1 + half**2)) / depth
                assert reach <= half * 1.0001, (scale, model.geom(g).name)
                if axis is up:
                    widest = max(widest, reach / half)
    assert widest > 0.4  # the robot is not a speck in the middle of the floor
