"""One closed-loop run of a kinematic tree: a tree controller (:mod:`soarobot.control.tree`) tracking a desired
motion of every joint on a plant of the tree (the MuJoCo plant exported from the same URDF), with the poses of
named frames (the hands) desired and reached.

The periods run in :func:`soarobot.simulation.simulator._python_loop`, the reference loop every chain run can
take (``plant.measure``, ``controller.torque``, ``plant.step``): the compiled closed loop does not run a tree.
The record is a :class:`~soarobot.simulation.simulator.SimulationResult` whose ``tip`` and ``tip_des`` are the
first frame's poses, so that a tree's run folder is saved, read and animated as a chain's; every frame's poses
are in :class:`TreeRun`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.trajectories import Trajectory, _check_samples, sample_count
from ..foundation.errors import SoarobotError
from ..model.tree import KinematicTree
from ..plant.base import Plant, PlantDiverged
from ..recursions.frames import frame_names, frame_pose
from .loop import Desired
from .simulator import SimulationResult, _empty_records, _loop_check, _python_loop, _saturation_warning


@dataclass
class TreeRun:
    """A tree's run: ``result`` (the record, its tip the first frame's), ``frames`` (names) and their world poses
    ``frame_des`` and ``frame`` (F, N, 4, 4) along the desired and the reached motion."""

    result: SimulationResult
    frames: tuple
    frame_des: np.ndarray
    frame: np.ndarray

    def position_error(self) -> np.ndarray:
        """‖p_des − p‖ of every frame at every sample (F, N), m."""
        return np.linalg.norm(self.frame_des[:, :, :3, 3] - self.frame[:, :, :3, 3], axis=-1)

    def task_metrics(self) -> dict:
        """Per frame: the RMS and largest position error over the run and over its second half (t ≥ duration/2),
        m; and the same over all frames together."""
        e = self.position_error()
        half = self.result.time >= 0.5 * float(self.result.config["duration"])
        out: dict = {}
        for name, row in zip(self.frames, e):
            out[name] = _errors(row, half)
        out["all"] = _errors(e.T, half)
        return out


def _errors(e: np.ndarray, half: np.ndarray) -> dict:
    return {
        "rms": float(np.sqrt(np.mean(np.square(e)))),
        "max": float(np.max(e)),
        "rms_second_half": float(np.sqrt(np.mean(np.square(e[half])))),
        "max_second_half": float(np.max(e[half])),
    }


def frame_poses(tree: KinematicTree, Q: np.ndarray, frame: str) -> np.ndarray:
    """The world pose (N, 4, 4) of ``frame`` at every row of Q (:func:`~soarobot.recursions.frames.frame_pose`)."""
    return np.array([frame_pose(tree, q, frame) for q in Q]).reshape(len(Q), 4, 4)


def simulate_tree(
    controller,
    trajectory: Trajectory,
    plant: Plant,
    duration: float,
    *,
    frames=(),
    q0=None,
    qd0=None,
    check: bool = True,
    allow_unstable: bool = False,
    progress=None,
    config: dict | None = None,
) -> TreeRun:
    """Run a tree ``controller`` on a ``plant`` of the same tree (``plant.chain``, a KinematicTree) tracking
    ``trajectory`` (every joint, e.g. a :class:`~soarobot.control.tree.BranchTrajectory`) for ``duration`` s, and
    pose ``frames`` (URDF link names) along the desired and the reached motion.

    As :func:`~soarobot.simulation.simulator.simulate`: the robot starts on the trajectory unless (q0, q̇0) are
    given, the sampled loop's stability is checked first (:func:`~soarobot.control.check_loop`; a clearly
    unstable loop is refused unless ``allow_unstable``), and a divergence raises :class:`PlantDiverged` with the
    record so far as its ``result`` (a TreeRun); saturated torques are warned about (the plant's effort limits
    are the URDF's). With ``check`` the desired motion is first refused if it leaves a joint's range or passes
    its speed limit (the URDF's), naming the joint and the time, as a chain's run is."""
    tree = plant.chain
    if not isinstance(tree, KinematicTree):
        raise SoarobotError(f"simulate_tree needs a plant of a KinematicTree, got one of {type(tree).__name__}")
    n, dt = plant.n, plant.control_dt
    if controller.n != n or trajectory.dof != n:
        raise SoarobotError(f"controller ({controller.n}), trajectory ({trajectory.dof}) and plant ({n}) joints differ")
    if abs(controller.dt - dt) > 1e-12:
        raise SoarobotError(f"controller period {controller.dt} s differs from the plant's control period {dt} s")
    known = frame_names(tree)
    for f in frames:
        if f not in known:
            raise SoarobotError(f"frame {f!r} is not a link of tree {tree.name!r}")
    N = sample_count(duration, dt)
    t = np.arange(N) * dt
    Q, QD, QDD = (np.ascontiguousarray(a, dtype=np.float64) for a in trajectory.sample(t))
    if Q.shape != (N, n) or QD.shape != (N, n) or QDD.shape != (N, n):
        raise SoarobotError(f"{trajectory.name} trajectory's samples must have shape {(N, n)}, got {Q.shape}")
    if check:  # the chain's check of a desired motion: finite, inside the ranges, within the speed limits
        _check_samples(tree, trajectory, t, Q, QD, QDD)
    q0, qd0 = (Q[0] if q0 is None else q0), (QD[0] if qd0 is None else qd0)
    loop_check, notes = _loop_check(controller, q0, allow_unstable)
    plant.reset(q0, qd0, track_acceleration=controller.needs_acceleration and plant.acceleration == "ideal")
    controller.reset(plant.q.copy(), plant.qd.copy())
    adaptive = controller.phi_hat is not None
    rec = _empty_records(N, n, adaptive)
    done, err = N, None
    try:
        _python_loop(controller, plant, Desired(Q, QD, QDD), rec, adaptive, N, max(1, N // 20), progress)
    except PlantDiverged as e:
        done, err = e.period + 1, e
    _saturation_warning(rec.saturated[:done], tree.joint_names, notes)
    cfg = {
        **(config or {}),
        "duration": float(duration),
        "robot": tree.source or tree.name,
        "joint_names": list(tree.joint_names),
        "controller": controller.config(),
        "trajectory": trajectory.config(),
        "plant": plant.config(),
        "loop_check": loop_check,
        "loop": "python (a kinematic tree runs in the Python loop)",
        "warnings": notes,
        "frames": list(frames),
    }
    run = _tree_run(tree, controller, plant, rec, (t, Q, QD, QDD), done, tuple(frames), cfg)
    if err is not None:
        run.result.diverged = str(err)
        err.result = run
        raise err
    return run


def _tree_run(tree, controller, plant, rec, desired, done: int, frames: tuple, cfg: dict) -> TreeRun:
    """The record of the first ``done`` periods and the frames' poses."""
    t, Q, QD, QDD = (a[:done] for a in desired)
    q = rec.q[:done]
    des = np.array([frame_poses(tree, Q, f) for f in frames]).reshape(len(frames), done, 4, 4)
    got = np.array([frame_poses(tree, q, f) for f in frames]).reshape(len(frames), done, 4, 4)
    first_des, first = (des[0], got[0]) if frames else (np.tile(np.eye(4), (done, 1, 1)),) * 2
    result = SimulationResult(
        time=t,
        q=q,
        qd=rec.qd[:done],
        q_des=Q,
        qd_des=QD,
        qdd_des=QDD,
        tau_demand=rec.tau_demand[:done],
        tau=rec.tau[:done],
        tau_applied=rec.tau_applied[:done],
        saturated=rec.saturated[:done],
        phi_hat=rec.m_hat[:done] if controller.phi_hat is not None else None,
        tip_des=first_des,
        tip=first,
        true_masses=plant.true_masses,
        initial_masses=np.array(controller.model.masses),
        config=cfg,
    )
    return TreeRun(result, frames, des, got)


__all__ = ["TreeRun", "frame_poses", "simulate_tree"]
