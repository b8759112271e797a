"""Desired trajectories q_d(t), q̇_d(t), q̈_d(t) for the controllers (thesis §4.2, §6.6, §6.7).

Every trajectory answers ``evaluate(t)`` for one time and ``sample(times)`` for many, returning
``(q_d, q̇_d, q̈_d)``; joint-space trajectories are analytic. The operational-space ellipse is turned into
joint space by the SOA once, on a time grid: positions by the iterative inverse kinematics, velocities by
J⁺V (eq. 3.26) and accelerations by J⁺(V̇ − J̇q̇); between grid points it is interpolated by quintic
Hermite polynomials, which match q, q̇ and q̈ at both ends.

:func:`check_trajectory` refuses a trajectory that leaves the joint ranges or speed limits of a chain
(thesis Table 6.2), or whose Jacobian comes close to singular.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np
from numba import njit

from .chain import SerialChain
from .dynamics import _tip_acceleration
from .errors import SoarobotError, as_flat_vector, as_matrix, as_per_joint, as_vector
from .kinematics import (DAMPING_MAX, IK_MAX_ITER, IK_TOL, SIGMA_MIN, _damped_solve, _ik, _jacobian,
                         _smallest_singular_value, ik_failure, link_table, tip_pose)

# A trajectory whose tip Jacobian has a smallest singular value below this is refused as too close to a
# singularity (rows are [ω; v], so the value mixes rad and m; 0.05 keeps the pseudo-inverse's gain
# below 20 and well away from the damped region of :func:`soarobot.kinematics.damped_pinv`).
MIN_SINGULAR_VALUE = 0.05


GRID_UNREACHABLE, GRID_SINGULAR = 1, 2


@njit(cache=True)
def _ellipse_grid(L, Rd, P, Pd, Pdd, q_start, lo, hi, h, min_sv, Q, Qd, Qdd, info):
    """Joint positions, velocities and accelerations on the grid of a tip path with fixed orientation Rd and
    positions P (velocities Pd, accelerations Pdd): q_k by :func:`soarobot.kinematics.inverse_kinematics`'s
    iteration seeded with the Taylor prediction from q_{k−1} (the first from q_start), which leaves it one
    Newton step or two; q̇_k = J⁺[0; ṗ] (eq. 3.26) and q̈_k = J⁺([0; p̈] − J̇q̇), J̇q̇ the tip acceleration at
    q̈ = 0, with the plain pseudo-inverse (the point is refused first if σ_min(J) < min_sv). Returns
    (status, k): 0, or GRID_UNREACHABLE or GRID_SINGULAR at grid point k with the IK residual or σ_min in
    info[0]."""
    N, n = Q.shape
    q, qd, qdd, zero = np.empty(n), np.empty(n), np.empty(n), np.zeros(n)
    J, v, acc, err = np.empty((6, n)), np.zeros(6), np.empty(6), np.empty(1)
    for i in range(n):
        q[i] = q_start[i]
    for k in range(N):
        for i in range(n):
            q[i] = min(max(q[i], lo[i]), hi[i])
        if not _ik(L, Rd, P[k], q, lo, hi, False, IK_TOL, IK_MAX_ITER, SIGMA_MIN, DAMPING_MAX, err):
            info[0] = err[0]
            return GRID_UNREACHABLE, k
        _jacobian(L, q, J)
        sv = _smallest_singular_value(J)
        if sv < min_sv:
            info[0] = sv
            return GRID_SINGULAR, k
        for i in range(3):
            v[i], v[3 + i] = 0.0, Pd[k, i]
        _damped_solve(J, 0, v, 0.0, 0.0, qd)  # no damping: the plain pseudo-inverse
        _tip_acceleration(L, q, qd, zero, acc)
        for i in range(3):
            v[i], v[3 + i] = -acc[i], Pdd[k, i] - acc[3 + i]
        _damped_solve(J, 0, v, 0.0, 0.0, qdd)
        for i in range(n):
            Q[k, i], Qd[k, i], Qdd[k, i] = q[i], qd[i], qdd[i]
            q[i] += h * qd[i] + 0.5 * h * h * qdd[i]
    return 0, 0


def _times(times) -> np.ndarray:
    t = np.asarray(times, dtype=np.float64)
    if t.ndim != 1 or not np.isfinite(t).all():
        raise SoarobotError(f"times must be a finite 1-D array, got shape {t.shape}")
    return t


class Trajectory(ABC):
    """A desired joint trajectory for ``dof`` joints. Subclasses implement :meth:`sample`."""

    dof: int
    name: str = "trajectory"

    @abstractmethod
    def sample(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, q̇_d, q̈_d), each of shape (len(times), dof)."""

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, q̇_d, q̈_d) at one time."""
        q, qd, qdd = self.sample(np.array([float(t)]))
        return q[0], qd[0], qdd[0]

    def tip_target(self, times) -> np.ndarray | None:
        """The desired tip poses (N, 4, 4) if the trajectory is defined in operational space, else None."""
        return None

    @abstractmethod
    def config(self) -> dict:
        """The parameters that rebuild this trajectory, as JSON-ready values."""


class JointSine(Trajectory):
    """q_d,i(t) = offset_i + amplitude_i · sin(2π frequency_i t + phase_i), for every joint (thesis §6.6)."""

    name = "joint-sine"

    def __init__(self, offset, amplitude, frequency, phase=0.0):
        self.offset = as_flat_vector(offset, "offset")
        n = self.dof = self.offset.size
        self.amplitude = as_per_joint(amplitude, n, "amplitude")
        self.frequency = as_per_joint(frequency, n, "frequency")
        self.phase = as_per_joint(phase, n, "phase")
        if (self.frequency < 0).any():
            k = int(np.flatnonzero(self.frequency < 0)[0])
            raise SoarobotError(f"frequency[{k}] is {self.frequency[k]}: frequencies must be ≥ 0 Hz")

    def sample(self, times):
        t = _times(times)[:, None]
        w = 2.0 * np.pi * self.frequency
        arg = w * t + self.phase
        s, c = np.sin(arg), np.cos(arg)
        return self.offset + self.amplitude * s, self.amplitude * w * c, -self.amplitude * w * w * s

    def config(self) -> dict:
        return {"type": self.name, "offset": self.offset.tolist(), "amplitude": self.amplitude.tolist(),
                "frequency": self.frequency.tolist(), "phase": self.phase.tolist()}


class Quintic(Trajectory):
    """A point-to-point move from ``q_start`` to ``q_end`` over ``duration`` seconds from ``t0``, with zero
    velocity and acceleration at both ends: q = q_s + (q_e − q_s)(10s³ − 15s⁴ + 6s⁵), s = (t − t0)/T.
    Before t0 it holds q_start, after t0 + T it holds q_end."""

    name = "quintic"

    def __init__(self, q_start, q_end, duration: float, t0: float = 0.0):
        self.q_start = as_flat_vector(q_start, "q_start")
        self.dof = self.q_start.size
        self.q_end = as_vector(q_end, self.dof, "q_end")
        if not (math.isfinite(duration) and duration > 0):
            raise SoarobotError(f"quintic duration must be a finite number > 0 s, got {duration}")
        self.duration, self.t0 = float(duration), float(t0)

    def sample(self, times):
        T = self.duration
        s = np.clip((_times(times) - self.t0) / T, 0.0, 1.0)[:, None]
        d = self.q_end - self.q_start
        pos = s**3 * (10 - 15 * s + 6 * s * s)
        vel = 30 * s * s * (1 - s) ** 2 / T
        acc = 60 * s * (1 - s) * (1 - 2 * s) / T**2
        return self.q_start + d * pos, d * vel, d * acc

    def config(self) -> dict:
        return {"type": self.name, "q_start": self.q_start.tolist(), "q_end": self.q_end.tolist(),
                "duration": self.duration, "t0": self.t0}


def _hermite5(h, s, q0, v0, a0, q1, v1, a1):
    """Quintic Hermite interpolation on an interval of length h at fractions s (N, 1): value and the first two
    time derivatives, matching (q, q̇, q̈) at both ends."""
    s2, s3, s4, s5 = s * s, s**3, s**4, s**5
    # basis polynomials and their s-derivatives
    H = [1 - 10 * s3 + 15 * s4 - 6 * s5, s - 6 * s3 + 8 * s4 - 3 * s5, 0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5,
         10 * s3 - 15 * s4 + 6 * s5, -4 * s3 + 7 * s4 - 3 * s5, 0.5 * s3 - s4 + 0.5 * s5]
    dH = [-30 * s2 + 60 * s3 - 30 * s4, 1 - 18 * s2 + 32 * s3 - 15 * s4, s - 4.5 * s2 + 6 * s3 - 2.5 * s4,
          30 * s2 - 60 * s3 + 30 * s4, -12 * s2 + 28 * s3 - 15 * s4, 1.5 * s2 - 4 * s3 + 2.5 * s4]
    ddH = [-60 * s + 180 * s2 - 120 * s3, -36 * s + 96 * s2 - 60 * s3, 1 - 9 * s + 18 * s2 - 10 * s3,
           60 * s - 180 * s2 + 120 * s3, -24 * s + 84 * s2 - 60 * s3, 3 * s - 12 * s2 + 10 * s3]
    coef = [q0, h * v0, h * h * a0, q1, h * v1, h * h * a1]
    q = sum(b * c for b, c in zip(H, coef))
    qd = sum(b * c for b, c in zip(dH, coef)) / h
    qdd = sum(b * c for b, c in zip(ddH, coef)) / (h * h)
    return q, qd, qdd


class TipEllipse(Trajectory):
    """The tip traces an ellipse at a fixed tool orientation (thesis §6.7), turned into joint space by SOA.

    p(t) = centre + a cos(ωt) u + b sin(ωt) v with ω = 2π/period, where u and v span the ellipse's plane
    (``plane``: two orthogonal unit vectors, or "xy", "yz", "xz" for world planes) and a, b are the
    ``semi_axes``. The tool keeps ``orientation`` (3×3, world), by default the tip's at ``q_start``. By
    default the centre is placed so that the ellipse starts (t = 0) at the tip of ``q_start``.

    On the grid t_k = k·``grid_dt`` over [0, ``duration``]: q_k by :func:`inverse_kinematics` seeded with
    q_{k−1} (the first from ``q_start``), q̇_k = J⁺V with V = [0; ṗ] (eq. 3.26), q̈_k = J⁺(V̇ − J̇q̇) with
    V̇ = [0; p̈] and J̇q̇ from :func:`soarobot.dynamics.tip_acceleration` at zero q̈. A grid point where the
    tip Jacobian's smallest singular value is below ``min_singular_value`` is refused.
    """

    name = "ellipse"
    _PLANES = {"xy": ((1, 0, 0), (0, 1, 0)), "yz": ((0, 1, 0), (0, 0, 1)), "xz": ((1, 0, 0), (0, 0, 1))}

    def __init__(self, chain: SerialChain, q_start, semi_axes, period: float, duration: float, *,
                 centre=None, plane="yz", orientation=None, grid_dt: float = 5e-3,
                 min_singular_value: float = MIN_SINGULAR_VALUE):
        n = chain.dof
        self.dof = n
        self.chain = chain
        self.q_start = as_vector(q_start, n, "q_start")
        self.semi_axes = as_vector(semi_axes, 2, "semi_axes")
        if (self.semi_axes <= 0).any():
            raise SoarobotError(f"semi_axes must both be > 0 m, got {self.semi_axes.tolist()}")
        for name, val in (("period", period), ("duration", duration), ("grid_dt", grid_dt)):
            if not (math.isfinite(val) and val > 0):
                raise SoarobotError(f"ellipse {name} must be a finite number > 0 s, got {val}")
        self.period, self.duration, self.grid_dt = float(period), float(duration), float(grid_dt)
        sample_count(self.duration, self.grid_dt)
        self.min_singular_value = float(min_singular_value)
        if isinstance(plane, str):
            if plane not in self._PLANES:
                raise SoarobotError(f"ellipse plane {plane!r} is not one of {sorted(self._PLANES)} or two vectors")
            self.plane_name = plane
            u, v = (np.array(x, dtype=np.float64) for x in self._PLANES[plane])
        else:
            P = as_matrix(plane, (2, 3), "plane")
            u, v = P[0], P[1]
            self.plane_name = None
            if abs(np.linalg.norm(u) - 1) > 1e-9 or abs(np.linalg.norm(v) - 1) > 1e-9 or abs(u @ v) > 1e-9:
                raise SoarobotError(f"ellipse plane vectors must be orthogonal unit vectors, got {P.tolist()}")
        self.u, self.v = u, v
        T0 = tip_pose(chain, self.q_start)
        self.orientation = T0[:3, :3].copy() if orientation is None else as_matrix(orientation, (3, 3), "orientation")
        a, b = self.semi_axes
        self.centre = T0[:3, 3] - a * u if centre is None else as_vector(centre, 3, "centre")
        self._build_grid()

    # -- Cartesian path ------------------------------------------------------------------------------
    def _cartesian(self, t):
        w = 2.0 * np.pi / self.period
        a, b = self.semi_axes
        c, s = np.cos(w * t)[:, None], np.sin(w * t)[:, None]
        p = self.centre + a * c * self.u + b * s * self.v
        pd = w * (-a * s * self.u + b * c * self.v)
        pdd = -w * w * (a * c * self.u + b * s * self.v)
        return p, pd, pdd

    def tip_target(self, times) -> np.ndarray:
        p = self._cartesian(_times(times))[0]
        T = np.tile(np.eye(4), (len(p), 1, 1))
        T[:, :3, :3] = self.orientation
        T[:, :3, 3] = p
        return T

    def _build_grid(self) -> None:
        chain, n = self.chain, self.dof
        steps = int(math.ceil(self.duration / self.grid_dt - 1e-9))
        t = np.arange(steps + 1) * self.grid_dt
        P, Pd, Pdd = (np.ascontiguousarray(a) for a in self._cartesian(t))
        Q, Qd, Qdd = np.empty((len(t), n)), np.empty((len(t), n)), np.empty((len(t), n))
        lo, hi = (np.ascontiguousarray(a, dtype=np.float64) for a in (chain.lower, chain.upper))
        info = np.empty(1)
        status, k = _ellipse_grid(link_table(chain), np.ascontiguousarray(self.orientation), P, Pd, Pdd,
                                  self.q_start, lo, hi, self.grid_dt, self.min_singular_value, Q, Qd, Qdd, info)
        if status == GRID_UNREACHABLE:
            raise SoarobotError(f"ellipse: the tip pose at t = {t[k]:.3f} s is not reachable: "
                                f"{ik_failure(chain, info[0], IK_MAX_ITER)}")
        if status == GRID_SINGULAR:
            raise SoarobotError(f"ellipse passes too close to a singularity of {chain.name!r} at t = {t[k]:.3f} s: "
                                f"smallest singular value of the tip Jacobian {info[0]:.4f} < {self.min_singular_value}")
        self._t, self._Q, self._Qd, self._Qdd = t, Q, Qd, Qdd

    def sample(self, times):
        t = _times(times)
        if (t < -1e-12).any() or (t > self._t[-1] + 1e-9).any():
            raise SoarobotError(f"ellipse was precomputed on [0, {self._t[-1]:.6g}] s; asked for t in "
                                f"[{t.min():.6g}, {t.max():.6g}] s")
        h = self.grid_dt
        k = np.clip(np.floor(t / h + 1e-9).astype(np.int64), 0, len(self._t) - 2)
        s = np.clip((t - self._t[k]) / h, 0.0, 1.0)[:, None]
        return _hermite5(h, s, self._Q[k], self._Qd[k], self._Qdd[k], self._Q[k + 1], self._Qd[k + 1], self._Qdd[k + 1])

    def config(self) -> dict:
        return {"type": self.name, "q_start": self.q_start.tolist(), "semi_axes": self.semi_axes.tolist(),
                "period": self.period, "duration": self.duration, "centre": self.centre.tolist(),
                "plane": self.plane_name or [self.u.tolist(), self.v.tolist()],
                "orientation": self.orientation.tolist(), "grid_dt": self.grid_dt,
                "min_singular_value": self.min_singular_value}


# Runs are recorded in memory, about 0.75 kB per control period for six joints: this cap keeps a record
# under about 1.5 GB (33 minutes at 1 kHz).
MAX_SAMPLES = 2_000_000


def sample_count(duration: float, dt: float) -> int:
    """The number of whole periods dt in ``duration``, refused unless both are finite and > 0 and the count
    is at most MAX_SAMPLES."""
    for name, v in (("duration", duration), ("period", dt)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not (math.isfinite(v) and v > 0):
            raise SoarobotError(f"{name} must be a finite number > 0 s, got {v!r}")
    ratio = duration / dt + 1e-9
    if not ratio < MAX_SAMPLES + 1:  # also when the ratio overflows
        raise SoarobotError(f"duration {duration:g} s is {ratio:.3g} periods of {dt:g} s, more than the "
                            f"{MAX_SAMPLES:.0e} a run can record; shorten it or lengthen the control period")
    return math.floor(ratio)


def check_trajectory(chain: SerialChain, trajectory: Trajectory, duration: float, dt: float = 1e-3) -> None:
    """Refuse (SoarobotError) a trajectory that, sampled every ``dt`` over [0, duration], is not finite, leaves
    a joint range or exceeds a joint's maximum speed (thesis Table 6.2)."""
    if trajectory.dof != chain.dof:
        raise SoarobotError(f"trajectory has {trajectory.dof} joints, chain {chain.name!r} has {chain.dof}")
    t = np.arange(sample_count(duration, dt) + 1) * dt
    with np.errstate(all="ignore"):  # absurd parameters overflow; refused just below
        q, qd, qdd = trajectory.sample(t)
    for what, a in (("position", q), ("velocity", qd), ("acceleration", qdd)):
        bad = np.argwhere(~np.isfinite(a))
        if bad.size:
            i, k = bad[0]
            raise SoarobotError(f"{trajectory.name} trajectory's {what} of joint {chain.joint_names[k]!r} is not finite "
                                f"at t = {t[i]:.3f} s")
    for k, name in enumerate(chain.joint_names):
        lo, hi, vmax = chain.lower[k], chain.upper[k], chain.velocity_limits[k]
        out = np.flatnonzero((q[:, k] < lo) | (q[:, k] > hi))
        if out.size:
            i = out[0]
            raise SoarobotError(f"{trajectory.name} trajectory leaves the range of joint {name!r} at t = {t[i]:.3f} s: "
                                f"q = {q[i, k]:.4f} rad, range [{lo:.4f}, {hi:.4f}] rad")
        fast = np.flatnonzero(np.abs(qd[:, k]) > vmax)
        if fast.size:
            i = fast[0]
            raise SoarobotError(f"{trajectory.name} trajectory exceeds the maximum speed of joint {name!r} at "
                                f"t = {t[i]:.3f} s: |q̇| = {abs(qd[i, k]):.4f} rad/s > {vmax:.4f} rad/s")
