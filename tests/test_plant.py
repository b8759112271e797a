"""The plants: MuJoCo and SOA agree closed loop, zero-order hold and rates, measurement model, divergence."""

import mujoco
import numpy as np
import pytest

import soarobot as so
from soarobot.control import make_controller
from soarobot.plant import MujocoPlant, PlantDiverged, SoaPlant
from soarobot.simulation.simulator import simulate


@pytest.mark.parametrize(
    "controller, factor, control_dt, physics_dt",
    [("ctc", 2.0, 1e-3, 1e-3), ("act", 1.5, 1e-3, 1e-3), ("slotine-li", 0.5, 1e-3, 1e-3), ("act", 2.0, 4e-3, 1e-3)],
)
def test_soa_plant_and_mujoco_plant_give_the_same_closed_loop(irb, sine, controller, factor, control_dt, physics_dt):
    runs = []
    for plant in (
        MujocoPlant(irb, so.irb6620_mjcf_path(), control_dt=control_dt, physics_dt=physics_dt),
        SoaPlant(irb, control_dt=control_dt, physics_dt=physics_dt),
    ):
        c = make_controller(controller, irb.scaled(factor), dt=control_dt)
        runs.append(simulate(c, sine, plant, 4.0))
    a, b = runs
    assert a.metrics["rms"] > 1e-4  # a real tracking error, not a trivial run
    assert np.abs(a.q - b.q).max() < 1e-6
    assert np.abs(a.tau_applied - b.tau_applied).max() < 1e-6 * np.abs(a.tau_applied).max()
    if a.phi_hat is not None:
        assert np.abs(a.phi_hat - b.phi_hat).max() < 1e-6


def test_mujoco_plant_reads_the_mjcf(irb):
    p = MujocoPlant(irb, so.irb6620_mjcf_path(), control_dt=4e-3, physics_dt=1e-3)
    assert p.substeps == 4 and p.m.opt.timestep == 1e-3
    assert p.m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert np.allclose(p.limits, irb.effort_limits)
    assert np.allclose(p.true_masses, irb.masses, rtol=1e-12)


def test_zero_order_hold_and_integrators_agree_between_plants(irb):
    rng = np.random.default_rng(2)
    q0 = np.array([0.0, 0.3, -0.3, 0.0, 0.6, 0.0])
    for integrator in ("rk4", "euler"):
        a = MujocoPlant(irb, so.irb6620_mjcf_path(), control_dt=5e-3, physics_dt=1e-3, integrator=integrator)
        b = SoaPlant(irb, control_dt=5e-3, physics_dt=1e-3, integrator=integrator)
        for p in (a, b):
            p.reset(q0, np.zeros(6))
        for _ in range(100):
            tau = so.gravity_torques(irb, a.q) + rng.normal(size=6) * [20.0, 50.0, 20.0, 2.0, 2.0, 0.5]
            a.step(tau)
            b.step(tau)
        assert np.abs(a.q - b.q).max() < 1e-9
        assert np.abs(a.qdd - b.qdd).max() < 1e-6
        assert np.array_equal(a.applied, np.clip(tau, -irb.effort_limits, irb.effort_limits))


def test_settings_are_checked(irb):
    with pytest.raises(so.SoarobotError, match="integer multiple"):
        SoaPlant(irb, control_dt=1e-3, physics_dt=3e-4)
    with pytest.raises(so.SoarobotError, match="integrator"):
        SoaPlant(irb, integrator="implicitfast")
    with pytest.raises(so.SoarobotError, match="acceleration"):
        SoaPlant(irb, acceleration="exact")
    with pytest.raises(so.SoarobotError, match="noise"):
        SoaPlant(irb, noise=(0.0, -1.0, 0.0))
    with pytest.raises(so.SoarobotError, match="MJCF file not found"):
        MujocoPlant(irb, "/nonexistent/robot.xml")
    other = irb.replace(joint_names=tuple(f"j{k}" for k in range(6)))
    with pytest.raises(so.SoarobotError, match="no joint 'j0'"):
        MujocoPlant(other, so.irb6620_mjcf_path())


def test_filtered_finite_differences_follow_the_true_acceleration(irb, sine):
    p = SoaPlant(irb, acceleration="filtered", filter_cutoff=100.0)
    c = make_controller("ctc", irb)
    t = np.arange(2000) * 1e-3
    Q, Qd, Qdd = sine.sample(t)
    p.reset(Q[0], Qd[0])
    c.reset(Q[0], Qd[0])
    err, ref = [], []
    for k in range(len(t)):
        qm, qdm, qddm = p.measure(True)
        if k > 100:
            err.append(qddm - p.qdd)
            ref.append(p.qdd.copy())
        p.step(c.torque(qm, qdm, qddm, Q[k], Qd[k], Qdd[k]))
    err, ref = np.array(err), np.array(ref)
    # a lag of about 1/(2π·100 Hz) + half a period on the sinusoid: measured 1.6 % of the largest q̈
    assert np.abs(err).max() < 0.03 * np.abs(ref).max()
    assert np.abs(err).max() > 1e-5 * np.abs(ref).max()  # and it is not the true value


@pytest.mark.parametrize("cutoff", [5.0, 100.0])
def test_filtered_acceleration_has_the_step_response_of_its_cutoff(irb, cutoff):
    """The measurement filter alone, fed q̇ = a·t (the plant's state set directly, no physics): the one-period
    differences are the constant a from the first period on, so the filtered q̈ must be the step response of
    the continuous first-order low pass of cutoff f_c, a·(1 − exp(−2π f_c t)), at the sample times (time
    constant 1/(2π f_c): 31.8 ms at 5 Hz, 1.59 ms at 100 Hz)."""
    p = SoaPlant(irb, acceleration="filtered", filter_cutoff=cutoff)
    p.reset(np.array([0.0, 0.3, -0.3, 0.0, 0.6, 0.0]), np.zeros(6))
    a = np.array([1.0, -2.0, 3.0, -0.5, 0.25, 4.0])
    t = np.arange(1, 301) * p.control_dt
    measured = []
    for tk in t:
        p.qd[:] = a * tk
        measured.append(p.measure(True)[2].copy())
    expected = np.outer(1.0 - np.exp(-2.0 * np.pi * cutoff * t), a)
    assert np.abs(np.array(measured) - expected).max() < 1e-9 * np.abs(a).max()


def test_noise_is_seeded(irb):
    q0 = np.array([0.0, 0.3, -0.3, 0.0, 0.6, 0.0])
    draws = []
    for seed in (5, 5, 6):
        p = SoaPlant(irb, noise=(1e-3, 1e-2, 0.0), seed=seed)
        p.reset(q0, np.zeros(6))
        draws.append(np.array([np.concatenate(p.measure(False)[:2]) for _ in range(2000)]))
    assert np.array_equal(draws[0], draws[1]) and not np.array_equal(draws[0], draws[2])
    dev = draws[0] - np.concatenate([q0, np.zeros(6)])
    assert np.allclose(dev[:, :6].std(axis=0), 1e-3, rtol=0.1) and np.allclose(dev[:, 6:].std(axis=0), 1e-2, rtol=0.1)


def test_divergence_stops_the_run_with_the_record_so_far(irb, sine, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to MUJOCO_LOG.TXT in the working folder
    unlimited = irb.replace(effort_limits=np.full(6, np.inf))
    model = mujoco.MjModel.from_xml_path(str(so.irb6620_mjcf_path()))
    model.actuator_ctrllimited[:] = 0
    # explicit gains far beyond what a 4 ms step can integrate: ω_n·dt ≈ 12
    for plant in (
        MujocoPlant(unlimited, model=model, control_dt=4e-3, physics_dt=4e-3),
        SoaPlant(unlimited, control_dt=4e-3, physics_dt=4e-3),
    ):
        c = make_controller("ctc", unlimited, Kp=1e7, Kv=2e3, dt=4e-3)
        with pytest.raises(so.SoarobotError, match="clearly unstable"):  # refused unless allowed
            simulate(c, sine, plant, 10.0)
        with (
            pytest.warns(so.SoarobotWarning, match="clearly unstable"),
            pytest.raises(PlantDiverged, match="diverged|unstable") as info,
        ):
            simulate(c, sine, plant, 10.0, q0=sine.evaluate(0.0)[0] + 0.01, allow_unstable=True)
        r = info.value.result
        assert r is not None and r.diverged and 0 < len(r.time) < 2500
        assert np.isfinite(r.q[0]).all()


def test_contact_detection_is_off_only_when_no_geoms_can_collide(irb, tmp_path):
    p = MujocoPlant(irb, so.irb6620_mjcf_path())
    assert p.contacts is False and p.config()["contacts"] is False
    assert p.m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    # one geom that could collide (a floor with the default contype and conaffinity): contacts stay on
    text = so.irb6620_mjcf_path().read_text()
    text = text.replace(
        "<worldbody>", '<worldbody>\n    <geom name="floor" type="plane" size="5 5 0.1" pos="0 0 -1"/>', 1
    )
    path = tmp_path / "with_floor.xml"
    path.write_text(text)
    q = MujocoPlant(irb, path)
    assert q.contacts is True and not q.m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT)


def test_step_refuses_a_torque_of_the_wrong_shape(irb):
    for plant in (SoaPlant(irb), MujocoPlant(irb, so.irb6620_mjcf_path())):
        plant.reset(np.zeros(6), np.zeros(6))
        with pytest.raises(so.SoarobotError, match=r"tau must have shape \(6,\), got \(7,\)"):
            plant.step(np.zeros(7))
        with pytest.raises(so.SoarobotError, match=r"tau\[1\]"):
            plant.step([0.0, np.nan, 0, 0, 0, 0])
        plant.step([0.0] * 6)
        assert plant.time == plant.control_dt


def test_each_plant_has_its_own_model_and_an_edited_mjcf_is_compiled_again(irb, tmp_path):
    """A plant's mjModel is its own: another plant's timestep, integrator and flags never reach it. An MJCF read
    again is compiled again when its bytes changed (here an edit of the same length with the old modification
    time restored), and a file that names another (an include) is compiled again every time."""
    import os
    import shutil

    contact = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    a = MujocoPlant(irb, so.irb6620_mjcf_path(), control_dt=1e-3, physics_dt=1e-3, integrator="rk4")
    b = MujocoPlant(irb, so.irb6620_mjcf_path(), control_dt=1e-3, physics_dt=5e-4, integrator="euler")
    a.m.opt.disableflags &= ~contact
    c = MujocoPlant(irb, so.irb6620_mjcf_path())
    assert a.m is not b.m and a.m._address != b.m._address != c.m._address
    assert (a.m.opt.timestep, b.m.opt.timestep) == (1e-3, 5e-4)
    assert (a.m.opt.integrator, b.m.opt.integrator) == (
        mujoco.mjtIntegrator.mjINT_RK4,
        mujoco.mjtIntegrator.mjINT_EULER,
    )
    assert not a.m.opt.disableflags & contact and b.m.opt.disableflags & contact and c.m.opt.disableflags & contact
    assert np.array_equal(c.m.body_mass, a.m.body_mass) and np.allclose(c.true_masses, irb.masses, rtol=1e-12)

    for name in ("irb6620.xml", "scene.xml"):
        shutil.copy(so.irb6620_mjcf_path().parent / name, tmp_path / name)
    robot, scene = tmp_path / "irb6620.xml", tmp_path / "scene.xml"
    old = 'mass="103.00918365351384"'
    text = robot.read_text()
    assert old in text
    first, first_scene = MujocoPlant(irb, robot), MujocoPlant(irb, scene)
    stat = os.stat(robot)
    robot.write_text(text.replace(old, old.replace("103.0", "104.0")))
    os.utime(robot, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    assert os.stat(robot).st_size == stat.st_size and os.stat(robot).st_mtime_ns == stat.st_mtime_ns
    for plant, path in ((first, robot), (first_scene, scene)):
        again = MujocoPlant(irb, path)
        assert plant.true_masses[3] == pytest.approx(103.00918365351384, abs=1e-12)
        assert again.true_masses[3] == pytest.approx(104.00918365351384, abs=1e-12)
    robot.write_text(text.replace(old, 'mass="oops"'))
    with pytest.raises(so.SoarobotError, match=f"MJCF {robot} could not be loaded"):
        MujocoPlant(irb, robot)
    robot.unlink()
    with pytest.raises(so.SoarobotError, match=f"MJCF file not found: {robot}"):
        MujocoPlant(irb, robot)


def _collision_mjcf(folder):
    """The shipped MJCF with a ball on the tool that hits a wall standing in its path during the sine."""
    text = so.irb6620_mjcf_path().read_text()
    text = text.replace(
        '<site name="tool0"',
        '<geom name="ball" type="sphere" size="0.08" pos="0.1 0 0" contype="1" '
        'conaffinity="1" mass="0"/>\n<site name="tool0"',
        1,
    )
    text = text.replace(
        "<worldbody>",
        '<worldbody>\n<geom name="wall" type="box" size="0.05 0.6 0.6" pos="1.62 0 1.6" contype="1" conaffinity="1"/>',
        1,
    )
    path = folder / "collide.xml"
    path.write_text(text)
    return path


def _decorated_mjcf(folder):
    """The shipped MJCF with materials (one textured), a light, a camera, a site drawn with a material, and two
    sensors."""
    text = so.irb6620_mjcf_path().read_text()
    text = text.replace(
        "<worldbody>",
        '<asset><material name="red" rgba="1 0 0 1"/><texture name="grid" type="2d" '
        'builtin="checker" width="64" height="64" rgb1="0 0 0" rgb2="1 1 1"/><material name="g" '
        'texture="grid"/></asset>\n<worldbody>\n<light pos="0 0 3"/><camera name="c" pos="3 0 1" '
        'mode="targetbody" target="link_3"/>',
        1,
    )
    text = text.replace('<site name="tool0"', '<site name="s" material="red" size="0.02"/><site name="tool0"', 1)
    text = text.replace('rgba="0.93 0.45 0.1 1"', 'material="g"', 2)
    text = text.replace(
        "<actuator>",
        '<sensor><framepos objtype="site" objname="tool0"/><jointpos joint="joint_2"/></sensor>\n<actuator>',
        1,
    )
    path = folder / "decorated.xml"
    path.write_text(text)
    return path


def _records(law, chain, trajectory, mjcf, duration, **kw):
    plant = MujocoPlant(chain, mjcf, **kw)
    return plant, simulate(make_controller(law, chain.scaled(1.5)), trajectory, plant, duration, check=False)


def test_the_plant_simulates_the_mjcf_without_its_visual_geoms_to_the_same_bit(irb, sine, tmp_path, monkeypatch):
    """The MJCF without its visual geoms gives the records of the full MJCF to the last bit: the shipped one, with
    a joint at its range's stop, on RK4 and Euler; one whose tool ball hits a wall (contacts on); one with
    materials, a texture, a light, a camera, sites and sensors (whose readings agree too); the Panda's exported
    with its meshes."""
    import soarobot.plant.mujoco as plant_mod
    from soarobot.simulation.simulator import RESULT_ARRAYS
    from soarobot.simulation.scenario import export_plant_model, make_trajectory
    from soarobot.control.trajectories import JointSine

    from helpers import erd_path

    panda = so.SerialChain.from_urdf(erd_path("panda_description/urdf/panda.urdf"), tip_link="panda_hand_tcp")
    past_the_stop = JointSine([0.0, 2.3, -0.3, 0.0, 0.6, 0.0], [0.5, 0.4, 0.4, 0.8, 0.6, 1.0], 0.25)  # joint 2 > 2.443
    runs = [
        ("ctc", irb, past_the_stop, so.irb6620_mjcf_path(), 13, {"integrator": "rk4"}),
        ("act", irb, sine, so.irb6620_mjcf_path(), 13, {"integrator": "euler"}),
        ("pdg", irb, sine, _collision_mjcf(tmp_path), 13, {}),
        ("act", irb, sine, _decorated_mjcf(tmp_path), 13, {}),
        (
            "slotine-li",
            panda,
            make_trajectory("joint-sine", panda, 0.6),
            export_plant_model(panda, tmp_path / "panda"),
            11,
            {},
        ),
    ]
    for law, chain, trajectory, mjcf, visual, kw in runs:
        full = mujoco.MjModel.from_xml_path(str(mjcf))
        plant, fast = _records(law, chain, trajectory, mjcf, 0.6, **kw)
        sensed = plant.d.sensordata.copy()
        assert plant.m.ngeom == full.ngeom - visual and f"without its {visual} visual geoms" in plant.physics_model
        assert plant.config()["physics_model"] == plant.physics_model and plant.config()["mjcf"] == str(mjcf)
        with monkeypatch.context() as m:
            m.setattr(plant_mod, "_physics_model", lambda path, model: (model, "full"))
            m.setattr(plant_mod, "_COMPILED", {})
            plant, slow = _records(law, chain, trajectory, mjcf, 0.6, **kw)
        assert plant.m.ngeom == full.ngeom and np.array_equal(plant.d.sensordata, sensed)
        if chain is irb and trajectory is past_the_stop:
            assert slow.q[:, 1].max() > irb.upper[1]
        if "collide" in str(mjcf):
            assert plant.contacts
        for k in RESULT_ARRAYS:
            a, b = getattr(fast, k), getattr(slow, k)
            assert (a is None and b is None) or np.array_equal(a, b, equal_nan=True), (law, str(mjcf), k)


def test_the_full_mjcf_is_simulated_when_its_visual_geoms_could_matter(irb, tmp_path):
    """A rangefinder (which sees every geom) or a geom a tendon wraps around (kept, so that the ids after the
    discarded ones would move) keeps the full model, and the note says why."""
    text = so.irb6620_mjcf_path().read_text()
    ranged = tmp_path / "ranged.xml"
    ranged.write_text(text.replace("<actuator>", '<sensor><rangefinder site="tool0"/></sensor>\n<actuator>', 1))
    i = text.rindex('<geom class="visual" type="cylinder"')
    wrapped = text[:i] + '<geom name="wrap" ' + text[i + len("<geom ") :]
    wrapped = wrapped.replace('<site name="tool0"', '<site name="s5" pos="0 0.2 0"/>\n<site name="tool0"', 1)
    wrapped = wrapped.replace(
        "<actuator>",
        '<tendon><spatial name="t"><site site="s5"/><geom geom="wrap"/>'
        '<site site="tool0"/></spatial></tendon>\n<actuator>',
        1,
    )
    (tmp_path / "wrapped.xml").write_text(wrapped)
    for name, why in (("ranged.xml", "rangefinder"), ("wrapped.xml", "wrap_objid would differ")):
        plant = MujocoPlant(irb, tmp_path / name)
        assert plant.m.ngeom == 13 and "visual geoms included" in plant.physics_model
        assert why in plant.physics_model


def test_an_mjcf_with_meshes_is_compiled_once_per_content_wherever_it_lies(tmp_path, monkeypatch):
    """The same exported robot in two folders is compiled once (a run exports to a folder of its own); a mesh
    whose bytes change, here its STL header, is compiled again; a folder without its meshes is refused by MuJoCo
    as before."""
    import shutil

    import soarobot.plant.mujoco as plant_mod
    from soarobot.simulation.scenario import export_plant_model

    from helpers import erd_path

    panda = so.SerialChain.from_urdf(erd_path("panda_description/urdf/panda.urdf"), tip_link="panda_hand_tcp")
    a, b = export_plant_model(panda, tmp_path / "a"), export_plant_model(panda, tmp_path / "b")
    compiled = []
    load = mujoco.MjModel.from_xml_path
    monkeypatch.setattr(plant_mod, "_COMPILED", {})
    monkeypatch.setattr(mujoco.MjModel, "from_xml_path", lambda path: compiled.append(path) or load(path))
    first, second = MujocoPlant(panda, a), MujocoPlant(panda, b)
    assert compiled == [a] and first.m is not second.m and np.array_equal(first.m.body_mass, second.m.body_mass)
    stl = sorted((tmp_path / "b" / "panda_meshes").iterdir())[0]
    data = bytearray(stl.read_bytes())
    data[:5] = b"other"
    stl.write_bytes(bytes(data))
    MujocoPlant(panda, b)
    assert compiled == [a, b]
    shutil.rmtree(tmp_path / "a" / "panda_meshes")
    with pytest.raises(so.SoarobotError, match="could not be loaded"):
        MujocoPlant(panda, a)
