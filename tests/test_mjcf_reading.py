"""What an MJCF may hold beyond a serial chain: refused in one line where the chain's dynamics depend on it,
a warning where they do not (docs/robot-descriptions.md, the MJCF table); inertias MuJoCo infers from geoms."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import soarobot as so

ARM = """<mujoco model="arm"><compiler angle="radian"/>{extra}
  <worldbody>{world}
    <body name="l1" pos="0 0 0.1">
      <joint name="j1" axis="0 0 1" pos="0 0 0.05" {j1}/>
      <geom type="capsule" fromto="0 0 0 0 0 0.4" size="0.05" density="1000"/>
      <body name="l2" pos="0 0 0.4" euler="0.3 0 0">
        <joint name="j2" axis="0 1 0" range="-1 1" armature="0.1" damping="0.5" frictionloss="0.2"/>
        <geom type="box" size="0.05 0.05 0.2" pos="0 0 0.2" mass="2"/>{l2}
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="j1" ctrlrange="-40 40" gear="2"/><motor joint="j2" ctrlrange="-30 30"/></actuator>
</mujoco>"""


def write(tmp_path, extra="", world="", j1="", l2=""):
    path = tmp_path / "arm.xml"
    path.write_text(ARM.format(extra=extra, world=world, j1=j1, l2=l2))
    return str(path)


def test_a_chain_with_inertias_inferred_from_geoms(tmp_path):
    path = write(tmp_path)
    chain = so.load_robot(path)
    m = mujoco.MjModel.from_xml_path(path)
    assert chain.joint_names == ("j1", "j2") and chain.tip_name == "l2"
    assert np.allclose(chain.masses, m.body_mass[1:]) and chain.masses[0] > 0
    assert chain.effort_limits.tolist() == [80.0, 30.0]
    assert chain.armature[1] == 0.1 and chain.damping[1] == 0.5 and chain.friction[1] == 0.2
    assert chain.lower[1] == -1 and chain.upper[1] == 1 and chain.lower[0] == -np.inf
    # link 1's frame is at the joint anchor, 0.05 above the body frame
    assert np.allclose(chain.placements[0][:3, 3], [0, 0, 0.15]) and np.allclose(chain.coms[0], [0, 0, 0.15])


@pytest.mark.parametrize(
    "edit,match",
    [
        ({"j1": 'type="ball"'}, "joint 'j1' is a ball joint"),
        ({"world": '<body name="free"><freejoint/><geom size="0.1"/></body>'}, None),
        (
            {"l2": '<body name="side"><joint name="js" axis="1 0 0"/><geom size="0.02" mass="0.1"/></body>'},
            "joint 'js' is off the chain to 'l2' but moves with body 'l2'",
        ),
        (
            {
                "extra": '<tendon><fixed name="t" stiffness="3"><joint joint="j1" coef="1"/><joint joint="j2" coef="1"/>'
                "</fixed></tendon>"
            },
            "tendon 't' couples joints",
        ),
        (
            {"extra": '<equality><joint name="e" joint1="j1" joint2="j2"/></equality>'},
            "equality constraint 'e' is active",
        ),
        ({"extra": '<option gravity="0 0 -1.62"/>'}, r"gravity is \[0.0, 0.0, -1.62\]"),
        ({"j1": 'ref="0.3"'}, "joint 'j1' has ref 0.3"),
        ({"j1": 'stiffness="10"'}, "joint 'j1' has a spring"),
    ],
)
def test_what_changes_the_chain_is_refused(tmp_path, edit, match):
    path = write(tmp_path, **edit)
    if match is None:  # a free body of its own, not on the chain: a warning
        with pytest.warns(so.SoarobotWarning, match="joint.* off the chain, on bodies fixed to the world"):
            assert so.load_robot(path, tip_link="l2").dof == 2
        return
    with pytest.raises(so.SoarobotError, match=match):
        so.load_robot(path, tip_link="l2")


@pytest.mark.parametrize(
    "edit,match",
    [
        (
            {"world": '<body name="other" pos="1 0 0"><joint name="k1" axis="0 0 1"/><geom size="0.1"/></body>'},
            "1 joint.* off the chain, on bodies fixed to the world.*k1",
        ),
        ({"extra": '<tendon><fixed name="t"><joint joint="j1" coef="1"/></fixed></tendon>'}, "tendon 't' is ignored"),
        (
            {"extra": '<equality><joint name="e" joint1="j1" joint2="j2" active="false"/></equality>'},
            "equality constraint 'e' is inactive",
        ),
    ],
)
def test_what_does_not_change_the_chain_is_a_warning(tmp_path, edit, match):
    path = write(tmp_path, **edit)
    with pytest.warns(so.SoarobotWarning, match=match):
        chain = so.load_robot(path, tip_link="l2")
    assert chain.joint_names == ("j1", "j2")


def test_the_plant_of_an_mjcf_robot_is_that_file(tmp_path):
    from soarobot.simulation.scenario import make_plant

    path = write(tmp_path)
    plant = make_plant("mujoco", so.load_robot(path), path)
    assert plant.mjcf == path
