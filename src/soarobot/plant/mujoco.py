"""The MuJoCo plant: the MJCF (or the URDF exported to it) compiled by MuJoCo, the true robot."""

from __future__ import annotations

import copy
import os
import re

import numpy as np

from ..model.chain import SerialChain
from ..model.tree import KinematicTree
from .elastic import ROTOR_SUFFIX
from ..foundation.errors import SoarobotError
from .base import INTEGRATORS_MUJOCO, MujocoPhysics, Plant, PlantDiverged


# The MJCF models compiled in this process, by everything each is made of (:func:`_inputs`): (the physics model,
# its note). A robot exported from its URDF is written to a new folder for every run, so the key is the content,
# not the path: compiling an MJCF with meshes costs far more than reading and hashing its files
# (docs/performance.md, "Caches kept in a process"). Up to _COMPILED_KEPT models are kept.
_COMPILED: dict = {}
_COMPILED_KEPT = 16
_NAMES_A_FILE = re.compile(rb"\bfile\s*=")
_INCLUDE = re.compile(rb"<\s*include\b")


def _load_mjcf(path: str):
    """(model, note): a new mjModel of the MJCF file ``path`` for the plant to simulate, of the caller's own (a
    plant sets its timestep, integrator and flags on it), and the one line :func:`_physics_model` says of it.
    The file (and every file it names) is read on every call; an MJCF made of the same bytes as one compiled
    before is copied from that compiled model (mj_copyModel) instead of compiled again."""
    import mujoco

    if not os.path.isfile(path):
        raise SoarobotError(f"MJCF file not found: {path}")
    key = _inputs(path)
    known = _COMPILED.get(key) if key is not None else None
    if known is not None:
        return copy.copy(known[0]), known[1]
    try:
        full = mujoco.MjModel.from_xml_path(path)
    except ValueError as e:
        raise SoarobotError(f"MJCF {path} could not be loaded: {e}") from None
    model, note = _physics_model(path, full)
    if key is not None and _inputs(path) == key:  # nothing changed meanwhile
        if len(_COMPILED) >= _COMPILED_KEPT:
            _COMPILED.pop(next(iter(_COMPILED)))
        _COMPILED[key] = (copy.copy(model), note)
    return model, note


def _inputs(path: str) -> bytes | None:
    """A digest of everything the MJCF ``path`` compiles from: its bytes, and the name and bytes of every mesh
    and texture file it names. None (not to be kept) when that cannot be told: a file that cannot be read, an
    include, or a ``file`` attribute that is not a mesh's or a texture's (a height field, a skin, a model to
    attach), cube-map texture files, or ``strippath``."""
    import hashlib

    data = _read_bytes(path)
    if data is None:
        return None
    digest = hashlib.blake2b(data, digest_size=32)
    named = len(_NAMES_A_FILE.findall(data))
    if named:
        import mujoco

        if _INCLUDE.search(data):
            return None
        try:
            spec = mujoco.MjSpec.from_file(path)
        except ValueError:
            return None
        if (
            spec.strippath
            or any(h.file for h in spec.hfields)
            or any(k.file for k in spec.skins)
            or any(any(getattr(t, "cubefiles", ())) for t in spec.textures)
        ):
            return None
        files = [os.path.join(spec.modelfiledir, spec.meshdir, m.file) for m in spec.meshes if m.file] + [
            os.path.join(spec.modelfiledir, spec.texturedir, t.file) for t in spec.textures if t.file
        ]
        if len(files) != named:
            return None
        for f in files:
            content = _read_bytes(f)
            if content is None:
                return None
            digest.update(f"\0{len(content)}\0{os.path.basename(f)}\0".encode())
            digest.update(content)
    return digest.digest()


# What MuJoCo's discardvisual may change in a compiled model besides the geoms, meshes, materials and textures it
# leaves out: their arrays and names, the bodies' geom and bounding-volume ranges (collision only), the material
# other elements are drawn with (site_matid, tendon_matid, …), and the size statistics (stat, dof_length, from
# the bodies' geoms), which are copied from the full model.
_VISUAL_ARRAYS = (
    "geom_",
    "mesh_",
    "bvh_",
    "oct_",
    "mat_",
    "tex_",
    "hfield_",
    "name_",
    "names",
    "paths",
    "_sizes",
    "body_geomadr",
    "body_geomnum",
    "body_bvhadr",
    "body_bvhnum",
    "dof_length",
)
_VISUAL_SUFFIXES = ("_matid",)


def _physics_model(path: str, full):
    """(model, note): the model MuJoCo simulates for the MJCF ``path``, whose full compiled model is ``full``.

    Each of MuJoCo's four RK4 stages computes the pose of every geom, and a visual geom (contype = conaffinity
    = 0: it collides with nothing) only costs time there: the shipped IRB 6620's 13 take about 6 % of a step.
    The plant therefore simulates the MJCF compiled with MuJoCo's own ``discardvisual``, which leaves out the
    visual geoms that nothing in the MJCF names, and the meshes, materials and textures only they use (a body
    whose inertia came from a discarded geom gets it as an explicit inertial). It is taken only when every
    other array of the compiled model equals the full model's (the bodies' masses, inertias and frames, the
    joints, dofs, actuators, sensors, tendons, equalities, …), and not when a rangefinder (which would not see
    the discarded geoms), a geom plugin or fluid forces on geoms could tell the two apart; else the full
    model is simulated. Renderers load the MJCF themselves and show every geom. The note says which model."""
    import mujoco

    if not ((full.geom_contype == 0) & (full.geom_conaffinity == 0)).any():
        return full, "the MJCF as compiled (no visual geoms)"
    if (
        (full.geom_plugin >= 0).any()
        or (full.geom_fluid[:, 0] != 0).any()
        or (full.sensor_type == int(mujoco.mjtSensor.mjSENS_RANGEFINDER)).any()
    ):
        return full, (
            "the MJCF as compiled, visual geoms included (it has a rangefinder, a geom plugin or fluid forces on geoms)"
        )
    try:
        spec = mujoco.MjSpec.from_file(path)
        spec.compiler.discardvisual = True
        model = spec.compile()
    except (ValueError, AttributeError) as e:
        return full, f"the MJCF as compiled, visual geoms included (MuJoCo could not compile it without them: {e})"
    model.dof_length[:] = full.dof_length
    for name in ("center", "extent", "meaninertia", "meanmass", "meansize"):
        setattr(model.stat, name, getattr(full.stat, name))
    differ = [
        name
        for name in dir(full)
        if not name.startswith(_VISUAL_ARRAYS)
        and not name.endswith(_VISUAL_SUFFIXES)
        and isinstance(getattr(full, name, None), np.ndarray)
        and not np.array_equal(getattr(full, name), getattr(model, name, None), equal_nan=True)
    ]
    if differ:
        return full, f"the MJCF as compiled, visual geoms included (without them {', '.join(differ[:4])} would differ)"
    return model, (
        f"the MJCF without its {full.ngeom - model.ngeom} visual geoms (contype = conaffinity = 0), same physics"
    )


def _realistic_mjcf(path: str, chain: SerialChain, parts):
    """(model, note): the MJCF ``path`` with the elastic joints and friction of ``parts`` (soarobot.plant.elastic)."""
    from .elastic import realistic_model
    from .realistic import elastic_constants, friction_constants

    kw = {}
    if parts.elastic:
        kw["stiffness"], kw["damping"], kw["rotor_inertia"] = elastic_constants(parts, chain.dof)
    elif parts.motor_inertia is not None:
        kw["rotor_inertia"] = elastic_constants(parts, chain.dof, rigid=True)[2]
    if parts.friction:
        kw["viscous"], kw["coulomb"], _ = friction_constants(parts, chain)
    if not os.path.isfile(path):
        raise SoarobotError(f"MJCF file not found: {path}")
    return realistic_model(path, chain.joint_names, **kw)


def _read_bytes(path: str) -> bytes | None:
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError:
        return None


def own_mjcf(chain: SerialChain) -> str | None:
    """The MJCF ``chain`` was read from (its ``source`` ends in .xml or .mjcf), or the shipped IRB 6620's MJCF for
    a chain read from the shipped parameter file; else None (a URDF, another parameter file, a chain built in
    Python: its MuJoCo plant is exported from it)."""
    from ..model.robots import MJCF_SUFFIXES, irb6620_mjcf_path, irb6620_parameter_path

    source = chain.source
    if not source:
        return None
    if source.lower().endswith(MJCF_SUFFIXES):
        return source
    if os.path.realpath(source) == os.path.realpath(irb6620_parameter_path()):
        return str(irb6620_mjcf_path())
    return None


def _joint_addresses(m, chain: SerialChain) -> tuple:
    """(qpos and dof address of each of ``chain``'s joints in the MuJoCo model ``m``, its motor, and the qpos and
    dof address the motor drives: the joint's own, or its rotor hinge when the joint is elastic)."""
    import mujoco

    qadr, dadr, act, mqadr, mdadr = [], [], [], [], []
    trntype, trnid = np.array(m.actuator_trntype), np.array(m.actuator_trnid[:, 0])  # each read makes a view
    for name in chain.joint_names:
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            raise SoarobotError(f"MJCF has no joint {name!r} (chain {chain.name!r})")
        if int(m.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            raise SoarobotError(f"MJCF joint {name!r} is not a hinge or slide joint")
        qadr.append(int(m.jnt_qposadr[j]))
        dadr.append(int(m.jnt_dofadr[j]))
        # an elastic joint's motor drives its rotor hinge (soarobot.plant.elastic), which the encoder reads
        r = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name + ROTOR_SUFFIX)
        driven = j if r < 0 else r
        mqadr.append(int(m.jnt_qposadr[driven]))
        mdadr.append(int(m.jnt_dofadr[driven]))
        motors = np.flatnonzero((trntype == int(mujoco.mjtTrn.mjTRN_JOINT)) & (trnid == driven)).tolist()
        if len(motors) != 1:
            raise SoarobotError(
                f"MJCF joint {m.joint(driven).name!r} needs exactly one motor acting on it, found {len(motors)}"
            )
        act.append(motors[0])
    return qadr, dadr, act, mqadr, mdadr


def _actuator_limits(m, act, gear) -> np.ndarray:
    """The joint torque limit of each motor ``act``: its control range times its gear, or its force range, or
    none (inf)."""
    limits = []
    for k, a in enumerate(act):
        if m.actuator_ctrllimited[a]:
            limits.append(min(abs(m.actuator_ctrlrange[a, 0]), abs(m.actuator_ctrlrange[a, 1])) * abs(gear[k]))
        elif m.actuator_forcelimited[a]:
            limits.append(min(abs(m.actuator_forcerange[a, 0]), abs(m.actuator_forcerange[a, 1])))
        else:
            limits.append(np.inf)
    return np.array(limits)


class MujocoPlant(Plant):
    """The MJCF robot in MuJoCo, the true robot. ``chain`` is the SOA description of the same robot: its joint
    names pick the MuJoCo joints and motors (one motor per joint acting on it), and it scores tip poses.

    The physics timestep and integrator are set on the loaded model, and contact detection is switched off
    when no two geoms can collide (``contacts`` False); the motors' force limits are the MJCF's
    ``ctrlrange`` (or ``forcerange``). The MJCF's own joint damping, armature and friction loss are
    part of the plant. An MJCF is simulated without its visual geoms when that leaves its physics as it is
    (:func:`_physics_model`; ``physics_model`` and the config say which model runs); ``m`` is the model
    simulated. :meth:`from_chain` builds the plant of any chain, exporting an MJCF for one read from a URDF or
    a parameter file.
    """

    kind = "mujoco"

    def __init__(self, chain: SerialChain, mjcf=None, *, model=None, realism=None, preset=None, **kw):
        import mujoco

        super().__init__(chain, integrators=INTEGRATORS_MUJOCO, **kw)
        if model is None:
            if mjcf is None:
                raise SoarobotError(
                    f"MujocoPlant needs an MJCF path or a loaded mujoco.MjModel; "
                    f"MujocoPlant.from_chain(chain) builds the plant of any chain ({chain.name!r})"
                )
            path = os.fspath(mjcf)
            if realism is not None and realism.changes_mjcf:
                model, self.physics_model = _realistic_mjcf(path, chain, realism)
            else:
                model, self.physics_model = _load_mjcf(path)
            self.mjcf = path
        else:
            self.mjcf, self.physics_model = None, "the mjModel given, as it is"
        m = self.m = model
        m.opt.timestep = self.physics_dt
        m.opt.integrator = {
            "rk4": mujoco.mjtIntegrator.mjINT_RK4,
            "euler": mujoco.mjtIntegrator.mjINT_EULER,
            "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
            "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
        }[self.integrator]
        # When no pair of geoms can touch (no explicit pairs, and no geom with a contype, or none with a
        # conaffinity, as in the shipped MJCF whose geoms are visual only), contact detection finds nothing
        # and only costs time (docs/performance.md, "Caches kept in a process"). It is then switched off.
        self.contacts = bool(
            m.npair > 0 or getattr(m, "nflex", 0) > 0 or (m.geom_contype.any() and m.geom_conaffinity.any())
        )
        if not self.contacts:
            m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        self.d = mujoco.MjData(m)
        self._mj = mujoco
        qadr, dadr, act, mqadr, mdadr = _joint_addresses(m, chain)
        self._qadr, self._dadr, self._act = np.array(qadr), np.array(dadr), np.array(act)
        self._mqadr, self._mdadr = np.array(mqadr), np.array(mdadr)
        self.elastic = not np.array_equal(self._mdadr, self._dadr)
        if self.elastic:
            self.motor_q, self.motor_qd = np.zeros(self.n), np.zeros(self.n)
        self.gear = np.array(m.actuator_gear[self._act, 0])
        self.limits = _actuator_limits(m, self._act, self.gear)
        self._bad = [
            int(mujoco.mjtWarning.mjWARN_BADQACC),
            int(mujoco.mjtWarning.mjWARN_BADQVEL),
            int(mujoco.mjtWarning.mjWARN_BADQPOS),
            int(mujoco.mjtWarning.mjWARN_BADCTRL),
        ]
        contiguous = (
            np.array_equal(self._qadr, np.arange(self.n))
            and np.array_equal(self._dadr, np.arange(self.n))
            and np.array_equal(self._act, np.arange(self.n))
            and m.nq == self.n
            and m.nv == self.n
            and m.nu == self.n
        )
        self._contiguous = contiguous
        self._unit_gear = bool(np.all(self.gear == 1.0))
        self._ctrl = np.zeros(m.nu)
        tip = getattr(chain, "tip_name", None)  # a KinematicTree has no one tip
        self._tip_site = -1 if tip is None else mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, tip)
        if self.disturbance is not None and self.disturbance.has_tip_force and self._tip_site < 0:
            raise SoarobotError(f"a tip force needs a site named {chain.tip_name!r} (the chain's tip) in the MJCF")
        self._attach(realism, preset)

    @classmethod
    def from_chain(cls, chain: SerialChain | KinematicTree, *, mjcf=None, folder=None, **options) -> "MujocoPlant":
        """The MuJoCo plant of ``chain``, whichever file it was read from; ``options`` as :class:`MujocoPlant`
        and :class:`~soarobot.plant.base.Plant` take them (``control_dt``, ``physics_dt``, ``integrator``,
        ``acceleration``, ``noise``, ``seed``, ``realism``, ...).

        The MJCF it runs: ``mjcf`` if given; else the chain's own MJCF (the file it was read from, or the
        shipped MJCF of the shipped IRB 6620's parameter file); else (a chain from a URDF or a parameter file,
        or one built in Python) the MJCF exported from the chain
        (:func:`soarobot.recursions.export.mjcf_for_chain`, the robot file named after the chain beside
        ``scene.xml``) into ``folder``, created if needed, or, without one, into a temporary folder that lives
        as long as the plant (``plant.mjcf`` names the file; a renderer reads it). This is the plant that
        :func:`soarobot.simulation.scenario.make_plant` and ``soarobot simulate`` build.

        A :class:`~soarobot.model.tree.KinematicTree` (read from a URDF) is always exported
        (:func:`soarobot.recursions.export.tree_mjcf_string`: every joint, a site per merged URDF link, the motors
        limited at the URDF's efforts); the plant's joints are then the tree's, in the tree's order.

        A chain changed after it was read (``scaled``, ``with_masses``, ``replace``) no longer matches its own
        MJCF: when the MJCF's link masses are not the chain's, the plant is refused, naming the first link that
        differs (give ``mjcf`` or export: ``MujocoPlant.from_chain(chain.replace(source=""))``)."""
        if not isinstance(chain, (SerialChain, KinematicTree)):
            raise SoarobotError(
                f"MujocoPlant.from_chain needs a SerialChain or a KinematicTree, got {type(chain).__name__}"
            )
        keep = None
        if mjcf is None:
            mjcf = own_mjcf(chain) if isinstance(chain, SerialChain) else None
            if mjcf is not None:
                plant = cls(chain, mjcf, **options)
                masses = plant.true_masses
                bad = np.flatnonzero(~np.isclose(masses, chain.masses, rtol=1e-9, atol=1e-12))
                if bad.size:
                    k = int(bad[0])
                    raise SoarobotError(
                        f"MujocoPlant.from_chain: link {chain.link_names[k + 1]!r} of chain {chain.name!r} has mass "
                        f"{chain.masses[k]:.9g} kg, its MJCF {mjcf} {masses[k]:.9g} kg (the chain was changed after "
                        "it was read): give mjcf=, or export the chain's own MJCF with chain.replace(source='')"
                    )
                return plant
            from ..recursions.export import mjcf_for_chain

            if folder is None:
                import tempfile

                keep = tempfile.TemporaryDirectory(prefix="soarobot-plant-")
                folder = keep.name
            mjcf = mjcf_for_chain(chain, folder, named=True)
        plant = cls(chain, mjcf, **options)
        plant._model_folder = keep  # the temporary folder of the exported MJCF, removed with the plant
        return plant

    def motor_state(self):
        """(angle, velocity) on the motor side now, during a period: the rotor's, or the link's when rigid."""
        d = self.d
        return d.qpos[self._mqadr], d.qvel[self._mdadr]

    def config(self) -> dict:
        return {**super().config(), "mjcf": self.mjcf, "contacts": self.contacts, "physics_model": self.physics_model}

    @property
    def true_masses(self) -> np.ndarray:
        """Mass of each joint's body plus the bodies welded to it (no joint of their own), from the MJCF."""
        m = self.m
        owner = np.full(m.nbody, -1)
        jbody = {
            int(m.jnt_bodyid[mj]): k
            for k, mj in enumerate(
                [self._mj.mj_name2id(m, self._mj.mjtObj.mjOBJ_JOINT, nm) for nm in self.chain.joint_names]
            )
        }
        out = np.zeros(self.n)
        for b in range(1, m.nbody):
            if b in jbody:
                owner[b] = jbody[b]
            elif m.body_jntnum[b] == 0:
                owner[b] = owner[m.body_parentid[b]]
            if owner[b] >= 0:
                out[owner[b]] += m.body_mass[b]
        return out

    def unstable(self) -> PlantDiverged | None:
        """The error for MuJoCo's instability warnings during the period that ends at time + control_dt, if any."""
        warn = self.d.warning.number
        for w in self._bad:
            if warn[w]:
                # MuJoCo resets its data (and d.time) when it meets a bad state: the run's clock tells when
                t = self.time + self.control_dt
                return PlantDiverged(
                    f"MuJoCo reported an unstable simulation at t = {t:.4f} s "
                    f"({self._mj.mjtWarning(w).name}; physics_dt {self.physics_dt} s, integrator "
                    f"{self.integrator}): reduce the timestep or the gains",
                    t,
                )
        return None

    def compiled_physics(self) -> "MujocoPhysics":
        """What the compiled closed loop (:mod:`soarobot.simulation.loop`) needs to take :meth:`_advance` itself: the
        mjModel and mjData addresses, views of the mjData arrays it reads and writes, the index maps."""
        d = self.d
        return MujocoPhysics(
            self.m._address,
            d._address,
            d.qpos,
            d.qvel,
            d.qacc,
            d.ctrl,
            d.qfrc_actuator,
            d.warning.number,
            np.array(self._bad, dtype=np.int64),
            self._qadr.astype(np.int64),
            self._dadr.astype(np.int64),
            self._act.astype(np.int64),
            np.ascontiguousarray(self.gear, dtype=np.float64),
            self.substeps,
            self.track_acceleration,
        )

    def _read(self) -> None:
        d = self.d
        if self._contiguous:
            self.q[:] = d.qpos
            self.qd[:] = d.qvel
        else:
            self.q[:] = d.qpos[self._qadr]
            self.qd[:] = d.qvel[self._dadr]
        if self.elastic:
            self.motor_q[:] = d.qpos[self._mqadr]
            self.motor_qd[:] = d.qvel[self._mdadr]

    def _accel(self) -> None:
        self._mj.mj_forward(self.m, self.d)
        self.qdd[:] = self.d.qacc if self._contiguous else self.d.qacc[self._dadr]

    def _apply_disturbance(self) -> None:
        """Add this physics step's disturbance to qfrc_applied: −τ_d at the link joints' dof addresses and the
        environment's force −F_t on the tip, at the tip site, by mj_applyFT (MuJoCo's own Jacobian there)."""
        mj, m, d = self._mj, self.m, self.d
        F, tau_d = self._disturbance_now()
        d.qfrc_applied[self._dadr] -= tau_d
        if self.disturbance.has_tip_force:
            mj.mj_kinematics(m, d)  # the pose at this step's start: mj_step left the one before it
            mj.mj_comPos(m, d)
            mj.mj_applyFT(
                m, d, -F[3:], -F[:3], d.site_xpos[self._tip_site], int(m.site_bodyid[self._tip_site]), d.qfrc_applied
            )

    def _reset_physics(self) -> None:
        mj, m, d = self._mj, self.m, self.d
        mj.mj_resetData(m, d)
        d.qpos[self._qadr] = self.q
        d.qvel[self._dadr] = self.qd
        if self.elastic:  # the springs unloaded until preload_rotors says otherwise
            d.qpos[self._mqadr] = self.q
            d.qvel[self._mdadr] = self.qd
            self.motor_q[:], self.motor_qd[:] = self.q, self.qd
        d.ctrl[:] = 0.0
        self._accel()

    def holding_torque(self) -> np.ndarray:
        """MuJoCo's bias force at the link joints (gravity and velocity terms) less their passive forces (the
        MJCF's springs and dampers) at the present state, as :meth:`Plant.holding_torque`. With elastic joints the
        bias alone: at rest the gear springs carry it to the rotors, whose own bias is nil."""
        self._mj.mj_forward(self.m, self.d)
        d = self.d
        if self.elastic:
            return np.array(d.qfrc_bias[self._dadr])
        return np.array(d.qfrc_bias[self._dadr] - d.qfrc_passive[self._dadr])

    def preload_rotors(self, deflection) -> None:
        """Turn each elastic joint's rotor ``deflection`` (n,) rad ahead of its link, the spring's static
        wind-up under the holding torque, and recompute the state there."""
        if self.elastic:
            self.d.qpos[self._mqadr] = self.q + np.asarray(deflection, dtype=np.float64)
            self._read()
            self._accel()

    def _substep(self, torque: np.ndarray, friction) -> bool:
        d = self.d
        self._ctrl[self._act] = torque / self.gear
        d.ctrl[:] = self._ctrl
        # the step's applied joint forces are made afresh: the Stribeck excess on the motor side, then the
        # disturbance, which adds to qfrc_applied and never assigns it
        d.qfrc_applied[:] = 0.0
        if friction is not None:
            d.qfrc_applied[self._mdadr] += friction
        if self.disturbance is not None:
            self._apply_disturbance()
        self._mj.mj_step(self.m, d, 1)
        return True

    def _finish_period(self) -> None:
        unstable = self.unstable()  # MuJoCo's warning counters keep a bad state of any step of the period
        if unstable is not None:
            raise unstable
        self._read()
        if self.track_acceleration:
            self._accel()

    def _advance(self) -> bool:
        d = self.d
        if self._contiguous and self._unit_gear:
            d.ctrl[:] = self.applied
        else:
            self._ctrl[self._act] = self.applied / self.gear
            d.ctrl[:] = self._ctrl
        if self.disturbance is not None:
            return self._advance_disturbed()
        self._mj.mj_step(self.m, d, self.substeps)
        unstable = self.unstable()
        if unstable is not None:
            raise unstable
        self._read()
        self.applied[:] = d.qfrc_actuator if self._contiguous else d.qfrc_actuator[self._mdadr]
        if self.track_acceleration:
            self._accel()
        # MuJoCo checks qpos, qvel and qacc itself (the warnings above); a NaN torque is refused before.
        return True
