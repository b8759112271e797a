"""Desired trajectories q_d(t), q̇_d(t), q̈_d(t) for the controllers (thesis §4.2, §6.6, §6.7).

Every trajectory answers ``evaluate(t)`` for one time and ``sample(times)`` for many, returning
``(q_d, q̇_d, q̈_d)``; the joint sinusoid and the point-to-point quintic are analytic, a path through a
table of points (:class:`TableTrajectory`, e.g. from a CSV file) is a C² cubic spline. The
operational-space ellipse is turned into joint space by the SOA once, on a time grid: positions by the
iterative inverse kinematics, velocities by J⁺V (eq. 3.26) and accelerations by J⁺(V̇ − J̇q̇); between grid
points it is interpolated by quintic Hermite polynomials, which match q, q̇ and q̈ at both ends.

For a robot given without trajectory parameters, :func:`home_pose`, :func:`default_amplitude`,
:func:`default_frequency`, :func:`default_move_time` and :func:`reach` derive them from its joint ranges,
speed limits and size.

:func:`check_trajectory` refuses a trajectory that leaves the joint ranges or speed limits of a chain
(thesis Table 6.2), or whose Jacobian comes close to singular.
"""

from __future__ import annotations

import hashlib
import math
import os
from abc import ABC, abstractmethod

import numpy as np
from ..foundation._numba import njit

from ..model.chain import SerialChain
from ..recursions.dynamics import tip_acceleration_kernel as _tip_acceleration
from ..foundation.checks import real_array, as_flat_vector, as_matrix, as_per_joint, as_vector
from ..foundation.errors import SoarobotError
from ..recursions.ik import DAMPING_MAX, IK_MAX_ITER, IK_TOL, SIGMA_MIN, ik_failure
from ..recursions.ik import damped_solve as _damped_solve
from ..recursions.ik import ik_kernel as _ik
from ..recursions.ik import smallest_singular_value as _smallest_singular_value
from ..recursions.kinematics import compiled_model, tip_pose
from ..recursions.kinematics import jacobian_kernel as _jacobian

# A trajectory whose tip Jacobian has a smallest singular value below this is refused as too close to a
# singularity (rows are [ω; v], so the value mixes rad and m; 0.05 keeps the pseudo-inverse's gain
# below 20 and well away from the damped region of :func:`soarobot.recursions.ik.damped_pinv`).
MIN_SINGULAR_VALUE = 0.05


GRID_UNREACHABLE, GRID_SINGULAR = 1, 2


@njit(cache=True)
def _ellipse_grid(L, Rd, P, Pd, Pdd, q_start, lo, hi, h, min_sv, Q, Qd, Qdd, info):
    """Joint positions, velocities and accelerations on the grid of a tip path with fixed orientation Rd and
    positions P (velocities Pd, accelerations Pdd): q_k by :func:`soarobot.recursions.ik.inverse_kinematics`'s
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


# Joint-space grids of ellipses solved in this process, by everything the solution depends on: the compiled
# model's bytes (geometry, inertias, gravity), the orientation, the sampled Cartesian path, the start, the
# limits and the two settings. A study builds the same ellipse for every controller of a scenario; solving it
# costs hundreds of times its key (docs/performance.md, "Caches kept in a process"). The arrays are read-only, shared by the trajectories of one key.
_GRIDS: dict = {}
_GRIDS_KEPT = 16


def grid_key(*parts) -> bytes:
    """A SHA-256 digest of the arrays ``parts`` (shape and float64 bytes each): the cache key of a sampled grid."""
    h = hashlib.sha256()
    for a in parts:
        a = np.asarray(a, dtype=np.float64)
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.digest()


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

    def sample_key(self) -> tuple | None:
        """The arrays that decide :meth:`sample` entirely, by which ``simulate`` keeps a run's samples for the
        next run of the same trajectory; None (here, and in any class that does not say) when not known."""
        return None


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
        return {
            "type": self.name,
            "offset": self.offset.tolist(),
            "amplitude": self.amplitude.tolist(),
            "frequency": self.frequency.tolist(),
            "phase": self.phase.tolist(),
        }

    def sample_key(self) -> tuple | None:
        return (self.offset, self.amplitude, self.frequency, self.phase) if type(self) is JointSine else None


class Quintic(Trajectory):
    """A point-to-point move from ``q_start`` to ``q_end`` over ``duration`` seconds from ``t0``, with zero
    velocity and acceleration at both ends: q = q_s + (q_e − q_s)(10s³ − 15s⁴ + 6s⁵), s = (t − t0)/T.
    Before t0 it holds q_start, after t0 + T it holds q_end."""

    name = "point-to-point"

    def __init__(self, q_start, q_end, duration: float, t0: float = 0.0):
        self.q_start = as_flat_vector(q_start, "q_start")
        self.dof = self.q_start.size
        self.q_end = as_vector(q_end, self.dof, "q_end")
        if not (math.isfinite(duration) and duration > 0):
            raise SoarobotError(f"quintic duration must be a finite number > 0 s, got {duration}")
        if isinstance(t0, bool) or not isinstance(t0, (int, float, np.floating)) or not math.isfinite(t0):
            raise SoarobotError(f"quintic t0 must be a finite number of seconds, got {t0!r}")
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
        return {
            "type": self.name,
            "q_start": self.q_start.tolist(),
            "q_end": self.q_end.tolist(),
            "duration": self.duration,
            "t0": self.t0,
        }

    def sample_key(self) -> tuple | None:
        return (self.q_start, self.q_end, [self.duration, self.t0]) if type(self) is Quintic else None


def _hermite5(h, s, q0, v0, a0, q1, v1, a1):
    """Quintic Hermite interpolation on an interval of length h at fractions s (N, 1): value and the first two
    time derivatives, matching (q, q̇, q̈) at both ends."""
    s2, s3, s4, s5 = s * s, s**3, s**4, s**5
    # basis polynomials and their s-derivatives
    H = [
        1 - 10 * s3 + 15 * s4 - 6 * s5,
        s - 6 * s3 + 8 * s4 - 3 * s5,
        0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5,
        10 * s3 - 15 * s4 + 6 * s5,
        -4 * s3 + 7 * s4 - 3 * s5,
        0.5 * s3 - s4 + 0.5 * s5,
    ]
    dH = [
        -30 * s2 + 60 * s3 - 30 * s4,
        1 - 18 * s2 + 32 * s3 - 15 * s4,
        s - 4.5 * s2 + 6 * s3 - 2.5 * s4,
        30 * s2 - 60 * s3 + 30 * s4,
        -12 * s2 + 28 * s3 - 15 * s4,
        1.5 * s2 - 4 * s3 + 2.5 * s4,
    ]
    ddH = [
        -60 * s + 180 * s2 - 120 * s3,
        -36 * s + 96 * s2 - 60 * s3,
        1 - 9 * s + 18 * s2 - 10 * s3,
        60 * s - 180 * s2 + 120 * s3,
        -24 * s + 84 * s2 - 60 * s3,
        3 * s - 12 * s2 + 10 * s3,
    ]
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
    V̇ = [0; p̈] and J̇q̇ from :func:`soarobot.recursions.dynamics.tip_acceleration` at zero q̈. A grid point where the
    tip Jacobian's smallest singular value is below ``min_singular_value`` is refused.
    """

    name = "ellipse"
    _PLANES = {"xy": ((1, 0, 0), (0, 1, 0)), "yz": ((0, 1, 0), (0, 0, 1)), "xz": ((1, 0, 0), (0, 0, 1))}

    def __init__(
        self,
        chain: SerialChain,
        q_start,
        semi_axes,
        period: float,
        duration: float,
        *,
        centre=None,
        plane="yz",
        orientation=None,
        grid_dt: float = 5e-3,
        min_singular_value: float = MIN_SINGULAR_VALUE,
    ):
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
        model, R = compiled_model(chain), np.ascontiguousarray(self.orientation)
        key = grid_key(model, R, P, Pd, Pdd, self.q_start, lo, hi, self.grid_dt, self.min_singular_value)
        if key in _GRIDS:  # the same robot and path solved before in this process (the study's runs share one)
            self._t, self._Q, self._Qd, self._Qdd = t, *_GRIDS[key]
            return
        info = np.empty(1)
        status, k = _ellipse_grid(
            model, R, P, Pd, Pdd, self.q_start, lo, hi, self.grid_dt, self.min_singular_value, Q, Qd, Qdd, info
        )
        if status == GRID_UNREACHABLE:
            raise SoarobotError(
                f"ellipse: the tip pose at t = {t[k]:.3f} s is not reachable: {ik_failure(chain, info[0], IK_MAX_ITER)}"
            )
        if status == GRID_SINGULAR:
            raise SoarobotError(
                f"ellipse passes too close to a singularity of {chain.name!r} at t = {t[k]:.3f} s: "
                f"smallest singular value of the tip Jacobian {info[0]:.4f} < {self.min_singular_value}"
            )
        for a in (Q, Qd, Qdd):
            a.flags.writeable = False  # shared by every ellipse of this key
        if len(_GRIDS) >= _GRIDS_KEPT:
            _GRIDS.pop(next(iter(_GRIDS)))
        _GRIDS[key] = (Q, Qd, Qdd)
        self._t, self._Q, self._Qd, self._Qdd = t, Q, Qd, Qdd

    def sample(self, times):
        t = _times(times)
        if (t < -1e-12).any() or (t > self._t[-1] + 1e-9).any():
            raise SoarobotError(
                f"ellipse was precomputed on [0, {self._t[-1]:.6g}] s; asked for t in [{t.min():.6g}, {t.max():.6g}] s"
            )
        h = self.grid_dt
        k = np.clip(np.floor(t / h + 1e-9).astype(np.int64), 0, len(self._t) - 2)
        s = np.clip((t - self._t[k]) / h, 0.0, 1.0)[:, None]
        return _hermite5(h, s, self._Q[k], self._Qd[k], self._Qdd[k], self._Q[k + 1], self._Qd[k + 1], self._Qdd[k + 1])

    def config(self) -> dict:
        return {
            "type": self.name,
            "q_start": self.q_start.tolist(),
            "semi_axes": self.semi_axes.tolist(),
            "period": self.period,
            "duration": self.duration,
            "centre": self.centre.tolist(),
            "plane": self.plane_name or [self.u.tolist(), self.v.tolist()],
            "orientation": self.orientation.tolist(),
            "grid_dt": self.grid_dt,
            "min_singular_value": self.min_singular_value,
        }


class TableTrajectory(Trajectory):
    """A joint path through a table of points (thesis §4.2, "a prescribed path q_d(t)"): times t_0 < … < t_m
    and joint positions, interpolated per joint by a cubic spline, which is C² (positions, velocities and
    accelerations continuous) and passes through every point.

    ``boundary`` sets the spline's two free conditions: "rest" (default) clamps q̇ = 0 at the first and last
    point, so the robot starts and ends at rest and the path is held at its end points outside
    [t_0, t_m] (q̈ jumps there, q̇ does not); "natural" sets q̈ = 0 at both ends, and sampling outside
    [t_0, t_m] is refused. Read a CSV file with :meth:`from_csv`.
    """

    name = "csv"
    BOUNDARIES = ("rest", "natural")

    def __init__(self, times, positions, *, boundary: str = "rest", source: str = "table"):
        t = real_array(times, f"{source} times")
        Q = real_array(positions, f"{source} positions")
        if t.ndim != 1 or Q.ndim != 2 or Q.shape[0] != t.size:
            raise SoarobotError(f"{source}: times (m,) and positions (m, n) expected, got {t.shape} and {Q.shape}")
        if t.size < 2:
            raise SoarobotError(f"{source}: {t.size} point(s); a path needs at least 2")
        if not (np.isfinite(t).all() and np.isfinite(Q).all()):
            raise SoarobotError(f"{source}: times and positions must be finite")
        if (t < 0).any():
            raise SoarobotError(f"{source}: time {t[t < 0][0]:g} s is negative; the run starts at t = 0")
        step = np.diff(t)
        if (step <= 0).any():
            k = int(np.flatnonzero(step <= 0)[0])
            raise SoarobotError(
                f"{source}: time {t[k + 1]:g} s at point {k + 2} is not after {t[k]:g} s: times must increase strictly"
            )
        if boundary not in self.BOUNDARIES:
            raise SoarobotError(f"{source}: boundary {boundary!r} is not one of {list(self.BOUNDARIES)}")
        self.dof, self.boundary, self.source = Q.shape[1], boundary, source
        self.times, self.positions = t, Q
        from scipy.interpolate import CubicSpline  # here: scipy.interpolate takes a while to import

        # scipy's cubic spline, C²; "rest" clamps q̇ = 0 at both ends, "natural" sets q̈ = 0 there
        self._spline = CubicSpline(t, Q, axis=0, bc_type="clamped" if boundary == "rest" else "natural")

    @classmethod
    def from_csv(cls, path, chain: SerialChain, *, boundary: str = "rest") -> "TableTrajectory":
        """The table in the CSV file ``path``: one row per point, time (s) in the first column and the joint
        positions of ``chain`` (rad, or m for a prismatic joint) in the next n, in the chain's joint order.
        A first row that is not numbers is a header; if it names every joint of the chain, its order is
        used instead. Lines starting with '#' are comments. Refused, naming the file, row and column: a
        wrong number of columns, a cell that is not a finite number, times that do not increase strictly,
        fewer than two rows, a position outside its joint's range."""
        times, Q = read_csv_table(path, chain)
        return cls(times, Q, boundary=boundary, source=os.fspath(path))

    def sample(self, times):
        t = _times(times)
        t0, t1 = self.times[0], self.times[-1]
        if self.boundary == "natural" and ((t < t0 - 1e-12).any() or (t > t1 + 1e-9).any()):
            raise SoarobotError(
                f"{self.source}: the path is defined on [{t0:g}, {t1:g}] s; asked for t in "
                f"[{t.min():.6g}, {t.max():.6g}] s (boundary 'rest' holds the end points)"
            )
        tc = np.clip(t, t0, t1)
        q, qd, qdd = self._spline(tc), self._spline(tc, 1), self._spline(tc, 2)
        outside = ((t < t0) | (t > t1))[:, None]  # held at the end points (boundary "rest")
        return q, np.where(outside, 0.0, qd), np.where(outside, 0.0, qdd)

    def config(self) -> dict:
        return {
            "type": self.name,
            "source": self.source,
            "boundary": self.boundary,
            "times": self.times.tolist(),
            "positions": self.positions.tolist(),
        }


MAX_TABLE_BYTES = 64 << 20  # 64 MiB: a trajectory table of about 400 000 rows (stated in docs/command-line.md)


def read_csv_table(path, chain: SerialChain) -> tuple[np.ndarray, np.ndarray]:
    """Times (m,) and joint positions (m, n) from a CSV file, checked as :meth:`TableTrajectory.from_csv` says."""
    import csv

    path = os.fspath(path)
    n, names = chain.dof, list(chain.joint_names)
    try:
        size = os.path.getsize(path)
        if size > MAX_TABLE_BYTES:
            raise SoarobotError(
                f"trajectory table {path}: {size} bytes, more than the {MAX_TABLE_BYTES >> 20} MiB limit"
            )
        with open(path, newline="", encoding="utf-8-sig") as f:
            lines = [(i + 1, row) for i, row in enumerate(csv.reader(f)) if row and not row[0].lstrip().startswith("#")]
    except OSError as e:
        raise SoarobotError(f"trajectory table {path}: cannot be read: {e.strerror}") from None
    except (UnicodeDecodeError, csv.Error) as e:
        raise SoarobotError(f"trajectory table {path}: not a CSV text file: {e}") from None
    order = list(range(n))
    if lines and lines[0][1] and lines[0][1][0].strip() == "t [s]":  # a joint CSV (soarobot.foundation.jointcsv): its q
        from ..foundation.jointcsv import read

        table = read(path, chain, need=("q",), what="trajectory table")
        return _checked_table(path, chain, table.time, table.q, list(table.rows), None)
    if lines and not _numbers(lines[0][1]):
        line, header = lines.pop(0)
        cells = [c.strip() for c in header[1:]]
        if sorted(cells) == sorted(names):
            order = [cells.index(j) for j in names]
            import warnings

            from ..foundation.errors import SoarobotWarning

            warnings.warn(
                SoarobotWarning(
                    f"trajectory table {path}: an older header (time, <joint names>), read; "
                    f"the format is now 't [s]', '{names[0]} q [rad]', … "
                    "(docs/command-line.md)"
                ),
                stacklevel=2,
            )
    if len(lines) < 2:
        raise SoarobotError(f"trajectory table {path}: {len(lines)} data row(s); a path needs at least 2")
    data = np.empty((len(lines), n + 1))
    for r, (line, row) in enumerate(lines):
        if len(row) != n + 1:
            raise SoarobotError(
                f"trajectory table {path} row {line}: {len(row)} columns, expected {n + 1} (time and "
                f"the {n} joints of {chain.name!r})"
            )
        for c, cell in enumerate(row):
            try:
                v = float(cell)
            except ValueError:
                raise SoarobotError(
                    f"trajectory table {path} row {line} column {c + 1}: {cell.strip()!r} is not a number"
                ) from None
            if not math.isfinite(v):
                raise SoarobotError(f"trajectory table {path} row {line} column {c + 1}: {cell.strip()} is not finite")
            data[r, c] = v
    t, Q = data[:, 0], data[:, 1:][:, order]
    return _checked_table(path, chain, t, Q, [line for line, _ in lines], order)


def _checked_table(path, chain: SerialChain, t, Q, rows, order) -> tuple[np.ndarray, np.ndarray]:
    """The table's times and positions checked: at least two rows, time ≥ 0 and increasing, positions in range.
    ``order[k]`` is joint k's column after the time (None: a joint CSV, whose columns the reader named)."""
    names = list(chain.joint_names)
    if len(t) < 2:
        raise SoarobotError(f"trajectory table {path}: {len(t)} data row(s); a path needs at least 2")
    if t[0] < 0:
        raise SoarobotError(f"trajectory table {path} row {rows[0]} column 1: time {t[0]:g} s is negative")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        r = int(bad[0]) + 1
        raise SoarobotError(
            f"trajectory table {path} row {rows[r]} column 1: time {t[r]:g} s is not after the "
            f"previous row's {t[r - 1]:g} s (times must increase strictly)"
        )
    out = (Q < chain.lower) | (Q > chain.upper)
    if out.any():
        r, k = (int(i[0]) for i in np.nonzero(out))
        column = f"column {order[k] + 2}" if order is not None else f"column '{names[k]} q'"
        raise SoarobotError(
            f"trajectory table {path} row {rows[r]} {column} (joint {names[k]!r}): "
            f"{Q[r, k]:g} is outside the joint's range [{chain.lower[k]:.4g}, {chain.upper[k]:.4g}]"
        )
    return t, Q


def _numbers(row) -> bool:
    try:
        [float(c) for c in row]
    except ValueError:
        return False
    return True


# ---------------------------------------------------------------------------------------------------------
# defaults derived from a robot's own limits
# ---------------------------------------------------------------------------------------------------------
# When a user gives no trajectory parameters, they are derived from the chain: the home pose is the middle
# of each joint's range (0 for a joint without limits), bent if that pose is near a singularity; the
# sinusoid's amplitude is AMPLITUDE_FRACTION of each joint's half-range (at most MAX_AMPLITUDE, and at
# most 90 % of the way to the nearer limit), its frequency the thesis's 0.25 Hz unless a joint's peak speed
# would exceed SPEED_FRACTION of its limit; the ellipse's semi-axes are ELLIPSE_FRACTION of the arm's
# reach (the summed joint offsets and tip).
AMPLITUDE_FRACTION = 0.25
MAX_AMPLITUDE = 0.5  # rad (m for a prismatic joint: PRISMATIC_AMPLITUDE)
PRISMATIC_AMPLITUDE = 0.1
SPEED_FRACTION = 0.5
MAX_FREQUENCY = 0.25  # Hz
ELLIPSE_FRACTION = 0.1
ELLIPSE_PERIOD = 4.0  # s


def _half_ranges(chain: SerialChain) -> tuple[np.ndarray, np.ndarray]:
    """Middle and half-width of each joint's range; for a joint without finite limits 0 and inf."""
    lo, hi = np.asarray(chain.lower), np.asarray(chain.upper)
    finite = np.isfinite(lo) & np.isfinite(hi)
    with np.errstate(invalid="ignore"):  # inf − inf where a joint has no limits: not used
        return np.where(finite, 0.5 * (lo + hi), np.clip(0.0, lo, hi)), np.where(finite, 0.5 * (hi - lo), np.inf)


def pose_quality(chain: SerialChain, q) -> float:
    """How far ``q`` is from a degenerate pose: the smallest singular value of the tip Jacobian (of its
    position rows for fewer than six joints), or 0 if two joint axes lie on one line or nearly (two Jacobian
    columns at a cosine above COLLINEAR_COSINE, as a redundant arm's joints 1 and 3 at q_2 ≈ 0), which the singular values of a redundant arm
    do not show but which leaves the mass matrix nearly singular in that pair's motion."""
    from ..recursions.kinematics import jacobian

    J = jacobian(chain, q)
    J = J if chain.dof >= 6 else J[3:]
    cols = J / np.maximum(np.linalg.norm(J, axis=0), 1e-300)
    G = np.abs(cols.T @ cols)[np.triu_indices(chain.dof, 1)]
    if G.size and G.max() > COLLINEAR_COSINE:
        return 0.0
    return float(np.linalg.svd(J, compute_uv=False)[-1])


COLLINEAR_COSINE = 0.995  # about 0.1 rad between two joints' Jacobian columns
HOME_CANDIDATES = 64  # poses tried when the middle of the ranges is degenerate


def home_pose(chain: SerialChain) -> np.ndarray:
    """A pose to start from when the user gives none: the middle of each joint's range (0 without limits)
    if its :func:`pose_quality` is at least 2·MIN_SINGULAR_VALUE, else the best of HOME_CANDIDATES poses
    drawn (fixed seed, so always the same) within half of each joint's half-range (at most π/2) of it."""
    mid, half = _half_ranges(chain)
    if pose_quality(chain, mid) >= 2 * MIN_SINGULAR_VALUE:
        return mid
    width = np.minimum(0.5 * half, np.pi / 2)
    draws = np.random.default_rng(0).uniform(-1.0, 1.0, size=(HOME_CANDIDATES, chain.dof))
    return max((mid + width * d for d in draws), key=lambda q: pose_quality(chain, q))


def default_amplitude(chain: SerialChain, offset) -> np.ndarray:
    """AMPLITUDE_FRACTION of each joint's half-range, at most MAX_AMPLITUDE (PRISMATIC_AMPLITUDE for a
    prismatic joint) and at most 90 % of the way from ``offset`` to the nearer limit."""
    _, half = _half_ranges(chain)
    cap = np.where(np.asarray(chain.joint_types) == 1, PRISMATIC_AMPLITUDE, MAX_AMPLITUDE)
    room = 0.9 * np.minimum(np.asarray(offset) - chain.lower, chain.upper - np.asarray(offset))
    return np.maximum(np.minimum.reduce([AMPLITUDE_FRACTION * half, cap, room]), 0.0)


def default_frequency(chain: SerialChain, amplitude) -> float:
    """MAX_FREQUENCY, lowered so that no joint's peak speed 2πf·amplitude exceeds SPEED_FRACTION of its limit."""
    amp = np.asarray(amplitude, dtype=float)
    with np.errstate(divide="ignore"):
        f = SPEED_FRACTION * np.asarray(chain.velocity_limits) / (2 * np.pi * amp)
    return float(min(MAX_FREQUENCY, f.min()))


def default_move_time(chain: SerialChain, q_start, q_end) -> float:
    """The quintic's duration that keeps every joint's peak speed 15/8·|Δq|/T within SPEED_FRACTION of its
    limit, at least 1 s."""
    dq = np.abs(np.asarray(q_end) - np.asarray(q_start))
    return float(max(1.0, (1.875 * dq / (SPEED_FRACTION * np.asarray(chain.velocity_limits))).max()))


def reach(chain: SerialChain) -> float:
    """An upper bound of the distance from the first joint to the tip: the summed lengths of the joint
    offsets after the first and of the tip offset."""
    return float(sum(np.linalg.norm(X[:3, 3]) for X in chain.placements[1:]) + np.linalg.norm(chain.tip[:3, 3]))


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
        raise SoarobotError(
            f"duration {duration:g} s is {ratio:.3g} periods of {dt:g} s, more than the "
            f"{MAX_SAMPLES:.0e} a run can record; shorten it or lengthen the control period"
        )
    return math.floor(ratio)


def check_trajectory(chain: SerialChain, trajectory: Trajectory, duration: float, dt: float = 1e-3) -> None:
    """Refuse (SoarobotError) a trajectory that, sampled every ``dt`` over [0, duration], is not finite, leaves
    a joint range or exceeds a joint's maximum speed (thesis Table 6.2)."""
    if trajectory.dof != chain.dof:
        raise SoarobotError(f"trajectory has {trajectory.dof} joints, chain {chain.name!r} has {chain.dof}")
    t = np.arange(sample_count(duration, dt) + 1) * dt
    with np.errstate(all="ignore"):  # absurd parameters overflow; refused just below
        q, qd, qdd = trajectory.sample(t)
    _check_samples(chain, trajectory, t, q, qd, qdd)


def checked_samples(chain: SerialChain, trajectory: Trajectory, duration: float, dt: float, times: np.ndarray):
    """``trajectory.sample(times)`` for the run's times ``times`` = k·dt, k = 0 … N−1, checked as
    :func:`check_trajectory` checks it, on these samples and the one at t = N·dt: the run's samples are
    not computed twice. Samples that are not the (N, dof) arrays the run needs are returned unchecked, for the
    caller to refuse."""
    if trajectory.dof != chain.dof:
        raise SoarobotError(f"trajectory has {trajectory.dof} joints, chain {chain.name!r} has {chain.dof}")
    N = sample_count(duration, dt)
    with np.errstate(all="ignore"):  # absurd parameters overflow; refused just below
        samples = trajectory.sample(times)
        if len(times) != N or any(np.shape(a) != (N, chain.dof) for a in samples):
            check_trajectory(chain, trajectory, duration, dt)
            return samples
        end = trajectory.sample(np.array([N * dt]))
        if _within(chain, *samples) and _within(chain, *end):
            return samples
    t = np.arange(N + 1) * dt  # something is refused: find the first offence as check_trajectory does
    _check_samples(chain, trajectory, t, *(np.concatenate([a, b]) for a, b in zip(samples, end)))
    return samples


def _within(chain: SerialChain, q, qd, qdd) -> bool:
    """Whether every sample is finite, inside the joint ranges and within the speed limits (NaN is not)."""
    return bool(
        np.isfinite(q).all()
        and np.isfinite(qd).all()
        and np.isfinite(qdd).all()
        and (q >= chain.lower).all()
        and (q <= chain.upper).all()
        and (np.abs(qd) <= chain.velocity_limits).all()
    )


def _check_samples(chain: SerialChain, trajectory: Trajectory, t, q, qd, qdd) -> None:
    """Refuse samples (q, q̇, q̈) at times t that are not finite, leave a joint range or exceed a speed limit."""
    for what, a in (("position", q), ("velocity", qd), ("acceleration", qdd)):
        bad = np.argwhere(~np.isfinite(a))
        if bad.size:
            i, k = bad[0]
            raise SoarobotError(
                f"{trajectory.name} trajectory's {what} of joint {chain.joint_names[k]!r} is not finite "
                f"at t = {t[i]:.3f} s"
            )
    for k, name in enumerate(chain.joint_names):
        lo, hi, vmax = chain.lower[k], chain.upper[k], chain.velocity_limits[k]
        out = np.flatnonzero((q[:, k] < lo) | (q[:, k] > hi))
        if out.size:
            i = out[0]
            raise SoarobotError(
                f"{trajectory.name} trajectory leaves the range of joint {name!r} at t = {t[i]:.3f} s: "
                f"q = {q[i, k]:.4f} rad, range [{lo:.4f}, {hi:.4f}] rad"
            )
        fast = np.flatnonzero(np.abs(qd[:, k]) > vmax)
        if fast.size:
            i = fast[0]
            raise SoarobotError(
                f"{trajectory.name} trajectory exceeds the maximum speed of joint {name!r} at "
                f"t = {t[i]:.3f} s: |q̇| = {abs(qd[i, k]):.4f} rad/s > {vmax:.4f} rad/s"
            )
