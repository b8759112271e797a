"""The replay: a run folder's recorded q(t) and tip paths, read and checked, and the MuJoCo model to show
them on (with a floor and lights)."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..foundation.errors import SoarobotError


@dataclass
class Replay:
    """A run folder ready to be shown: the MuJoCo ``model`` (with floor and lights), the qpos address of
    each recorded joint, the recorded ``time`` and ``q``, and the desired and actual tip positions."""

    run_dir: str
    mjcf: str
    model: object
    qpos_adr: np.ndarray
    time: np.ndarray
    q: np.ndarray
    tip_des: np.ndarray
    tip: np.ndarray
    config: dict
    changed_files: list  # model files whose content differs from the run's (see RunFolder.changed_model_files)
    # the other frames a tree's run names (config "frames" after the first, which is the tip): (name, desired
    # path, actual path), each (N, 3), from the MJCF's site of that name (:func:`_more_tips`)
    more_tips: tuple = ()

    @property
    def duration(self) -> float:
        """The span the run's samples stand for: N samples of period dt cover N·dt seconds."""
        t = self.time
        return float(t[-1] - t[0] + (t[1] - t[0])) if len(t) > 1 else 0.0

    def state_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, desired tip, actual tip) at time ``t``, linearly interpolated between samples."""
        T = self.time
        t = min(max(t, T[0]), T[-1])
        k = int(np.clip(np.searchsorted(T, t, side="right") - 1, 0, len(T) - 1))
        if k == len(T) - 1:
            return self.q[k], self.tip_des[k], self.tip[k]
        w = (t - T[k]) / (T[k + 1] - T[k])
        lerp = lambda a: (1 - w) * a[k] + w * a[k + 1]
        return lerp(self.q), lerp(self.tip_des), lerp(self.tip)


def _mjcf_for(run, mjcf) -> str:
    """The MJCF to show: ``mjcf`` if given, else the one the run's MuJoCo plant used, else the shipped IRB 6620
    if the run was of it."""
    from ..model.robots import irb6620_mjcf_path

    if mjcf is not None:
        path = os.fspath(mjcf)
    else:
        plant = run.config.get("plant", {}) if isinstance(run.config.get("plant"), dict) else {}
        robot = run.config.get("robot", plant.get("robot"))
        if plant.get("mjcf"):
            # recorded as given on the command line: relative to the folder the run was started in
            path = os.path.join(run.manifest.get("cwd", ""), plant["mjcf"])
        elif robot == "irb6620":
            path = os.fspath(irb6620_mjcf_path())
        else:
            raise SoarobotError(f"run {run.path} records no MJCF for robot {robot!r}; give one with --mjcf")
    if not os.path.isfile(path):
        raise SoarobotError(f"MJCF file not found: {path}")
    return path


def _load_spec(mjcf: str):
    import mujoco

    try:
        return mujoco.MjSpec.from_file(mjcf)
    except ValueError as e:
        raise SoarobotError(f"MJCF {mjcf} could not be loaded: {e}") from None


def _compile(spec, mjcf: str):
    try:
        return spec.compile()
    except ValueError as e:
        raise SoarobotError(f"MJCF {mjcf} could not be compiled: {e}") from None


def _lowest_point(model, qpos_adr: np.ndarray, q: np.ndarray) -> float:
    """The lowest z any geom's bounding sphere reaches over (a sample of) the motion."""
    import mujoco

    d = mujoco.MjData(model)
    solid = model.geom_type != int(mujoco.mjtGeom.mjGEOM_PLANE)
    low = 0.0
    for k in np.linspace(0, len(q) - 1, min(len(q), 50)).astype(int):
        d.qpos[qpos_adr] = q[k]
        mujoco.mj_kinematics(model, d)
        if solid.any():
            low = min(low, float((d.geom_xpos[solid, 2] - model.geom_rbound[solid]).min()))
    return low


def _dress(spec, width: int, height: int, floor_z: float):
    """Add what a picture needs to the robot's spec: a floor at ``floor_z`` and lights unless it has its own
    plane, an offscreen buffer at least the video's size, and a headlight that keeps the shadowed side
    readable."""
    import mujoco

    if not any(g.type == mujoco.mjtGeom.mjGEOM_PLANE for g in spec.geoms):
        spec.add_texture(
            name="soarobot_floor",
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
            mark=mujoco.mjtMark.mjMARK_EDGE,
            width=300,
            height=300,
            rgb1=[0.82, 0.84, 0.86],
            rgb2=[0.72, 0.74, 0.77],
            markrgb=[0.55, 0.57, 0.6],
        )
        spec.add_material(
            name="soarobot_floor", textures=["", "soarobot_floor"], texrepeat=[1, 1], texuniform=True, reflectance=0.0
        )
        spec.worldbody.add_geom(
            name="soarobot_floor",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[0, 0, 0.05],
            pos=[0, 0, floor_z],
            material="soarobot_floor",
            contype=0,
            conaffinity=0,
        )
        spec.worldbody.add_light(
            name="soarobot_key", pos=[2.0, -2.0, 4.0], dir=[-0.4, 0.4, -1.0], diffuse=[0.6, 0.6, 0.6], castshadow=True
        )
        spec.worldbody.add_light(
            name="soarobot_fill", pos=[-2.0, 3.0, 3.0], dir=[0.4, -0.6, -0.6], diffuse=[0.3, 0.3, 0.3], castshadow=False
        )
    vis = spec.visual
    vis.global_.offwidth = max(int(vis.global_.offwidth), width)
    vis.global_.offheight = max(int(vis.global_.offheight), height)
    vis.headlight.ambient = [0.35, 0.35, 0.35]
    vis.headlight.diffuse = [0.45, 0.45, 0.45]
    vis.quality.shadowsize = 2048
    vis.quality.numslices, vis.quality.numstacks = 16, 8
    return spec


def _qpos_addresses(model, joint_names, n: int, mjcf: str) -> np.ndarray:
    """qpos address of each recorded joint: by name when the run records the names, else the model's
    one-degree-of-freedom joints in order, which is only unambiguous when there are exactly n of them."""
    import mujoco

    one_dof = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    if joint_names:
        adr = []
        for name in joint_names:
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if j < 0:
                raise SoarobotError(f"MJCF {mjcf} has no joint {name!r}, which the run recorded")
            adr.append(int(model.jnt_qposadr[j]))
        return np.array(adr)
    joints = [j for j in range(model.njnt) if int(model.jnt_type[j]) in one_dof]
    if len(joints) != n or model.njnt != n:
        raise SoarobotError(
            f"the run records {n} joints without their names and MJCF {mjcf} has {model.njnt} "
            "joints; give the robot's own MJCF with --mjcf"
        )
    return np.array([int(model.jnt_qposadr[j]) for j in joints])


def _more_tips(model, adr: np.ndarray, config: dict, arrays: dict) -> tuple:
    """The desired and actual paths of the frames a tree's run names after its first (``config["frames"]``, the
    hands of :mod:`soarobot.simulation.dual_arm`; the first is the recorded tip): the world position of the
    MJCF's site of that name at every recorded q_des and q. A frame without a site is left out."""
    import mujoco

    names = config.get("frames") or []
    if len(names) < 2 or arrays.get("q_des") is None:
        return ()
    d = mujoco.MjData(model)
    out = []
    for name in names[1:]:
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, str(name))
        if site < 0:
            continue
        paths = []
        for Q in (np.asarray(arrays["q_des"], float), np.asarray(arrays["q"], float)):
            P = np.empty((len(Q), 3))
            for k, q in enumerate(Q):
                d.qpos[adr] = q
                mujoco.mj_kinematics(model, d)
                P[k] = d.site_xpos[site]
            paths.append(P)
        out.append((str(name), paths[0], paths[1]))
    return tuple(out)


def read_record(run_dir):
    """The run folder (:class:`soarobot.foundation.runs.RunFolder`) and its arrays, every file checked, the motion
    finite. Needs no MuJoCo, so a bad folder is refused before an OpenGL backend or a display is sought."""
    from ..foundation.runs import read_run

    run = read_run(run_dir)
    a = run.arrays(required=("time", "q", "tip_des", "tip"))  # shapes checked
    for k in ("q", "tip_des", "tip"):
        if not np.isfinite(a[k]).all():
            raise SoarobotError(
                f"{run.path}/results.npz: {k} has values that are not finite; there is no motion to show"
            )
    names = run.config.get("joint_names")
    if names is not None and len(names) != a["q"].shape[1]:
        raise SoarobotError(f"{run.path}: config.json names {len(names)} joints, results.npz records {a['q'].shape[1]}")
    return run, a


def load_replay(run_dir, mjcf=None, width: int = 640, height: int = 480, record=None) -> Replay:
    """Read a run folder (or take ``record`` from :func:`read_record`) and compile the model to replay it on
    (see :func:`_mjcf_for` for which MJCF)."""
    run, a = read_record(run_dir) if record is None else record
    time, q = np.asarray(a["time"], float), np.asarray(a["q"], float)
    path = _mjcf_for(run, mjcf)
    spec = _load_spec(path)
    bare = _compile(spec, path)
    adr = _qpos_addresses(bare, run.config.get("joint_names"), q.shape[1], path)
    # a robot that reaches below its mounting plane (the floor is not part of its model) would vanish
    # into our floor: put the floor under the lowest point of the motion instead
    floor_z = min(0.0, _lowest_point(bare, adr, q) - 0.05)
    model = _compile(_dress(spec, width, height, floor_z), path)
    changed = [p for p in run.changed_model_files() if p == os.path.abspath(path)]
    more = _more_tips(bare, adr, run.config, a)
    return Replay(
        run_dir=os.fspath(run_dir),
        mjcf=path,
        model=model,
        qpos_adr=adr,
        time=time,
        q=q,
        tip_des=np.asarray(a["tip_des"], float)[:, :3, 3],
        tip=np.asarray(a["tip"], float)[:, :3, 3],
        config=run.config,
        changed_files=changed,
        more_tips=more,
    )


def check_output(out, suffixes: tuple[str, ...], kind: str, force: bool) -> str:
    """``out`` as a path for a new ``kind`` (video, page) file: its name ends in one of ``suffixes``, it exists
    only with ``force``, and its folder exists; refused naming the file otherwise."""
    out = os.fspath(out)
    if not out.lower().endswith(suffixes):
        raise SoarobotError(f"{kind} {out}: the name must end in {' or '.join(suffixes)}")
    if os.path.exists(out) and not force:
        raise SoarobotError(f"{out} exists; pass --force to overwrite it")
    folder = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(folder):
        raise SoarobotError(f"folder {folder} for the {kind} does not exist")
    return out
