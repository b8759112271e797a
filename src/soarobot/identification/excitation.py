"""Excitation trajectories for identification: a finite Fourier series per joint (Swevers, Ganseman, Tükel,
De Schutter & Van Brussel, IEEE T-RA 13(5), 1997),

    q_i(t) = q_i0 + Σ_{l=1..L} a_il/(ω_f l) sin(ω_f l t) − b_il/(ω_f l) cos(ω_f l t),   ω_f = 2π f_f,

periodic with period 1/f_f, so that the data can be averaged over periods and its spectrum is known (L harmonics
of f_f: the zero-phase filter's cutoff is set above them). The coefficients are chosen for a small condition
number of the stacked base regressor (its columns normalised, so units do not count) by a seeded random search
followed by a local refinement (random perturbations of shrinking size; numpy only), subject to the joint
position range (with a margin), speed and acceleration limits and, on the nominal model, the effort limits.
Every candidate is scaled into the limits before it is scored, so every trajectory tried is feasible.
"""

from __future__ import annotations

import numpy as np

from ..model.chain import SerialChain
from ..foundation.errors import SoarobotError
from ..recursions.regressors import parameter_vector, regressor_batch
from ..control.trajectories import Trajectory, home_pose
from .threads import serial_kernels

RANGE_MARGIN = 0.1  # of each joint's range kept free at both ends
SPEED_FRACTION = 0.8  # of the speed limit
ACCELERATION_TIME = 0.5  # s: the acceleration limit is the speed limit reached in this time (none is published)
EFFORT_FRACTION = 0.8  # of the effort limit, on the nominal model
MAX_AMPLITUDE = 1.0  # rad (or m) around the centre pose at most, so that the arm stays clear of the floor


class FourierExcitation(Trajectory):
    """The Fourier-series trajectory above: ``centre`` (n), ``a`` and ``b`` (n × L), base frequency ``f`` (Hz)."""

    name = "fourier"

    def __init__(self, centre, a, b, f: float):
        self.centre = np.asarray(centre, dtype=np.float64)
        self.a, self.b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        self.dof = self.centre.size
        if self.a.shape != self.b.shape or self.a.shape[0] != self.dof:
            raise SoarobotError(f"Fourier excitation: a {self.a.shape} and b {self.b.shape} must be ({self.dof}, L)")
        if not (np.isfinite(f) and f > 0):
            raise SoarobotError(f"Fourier excitation: base frequency must be > 0 Hz, got {f}")
        self.f = float(f)

    @property
    def period(self) -> float:
        return 1.0 / self.f

    def sample(self, times):
        t = np.asarray(times, dtype=np.float64).reshape(-1, 1, 1)
        L = self.a.shape[1]
        w = 2 * np.pi * self.f * np.arange(1, L + 1)  # (L,)
        s, c = np.sin(w * t), np.cos(w * t)  # (N, 1, L)
        q = self.centre + ((self.a * s - self.b * c) / w).sum(axis=2)
        qd = (self.a * c + self.b * s).sum(axis=2)
        qdd = ((-self.a * s + self.b * c) * w).sum(axis=2)
        return q, qd, qdd

    def config(self) -> dict:
        return {
            "type": self.name,
            "centre": self.centre.tolist(),
            "a": self.a.tolist(),
            "b": self.b.tolist(),
            "frequency": self.f,
        }


def limits(chain: SerialChain, centre) -> dict:
    """The bounds an excitation keeps: per joint the largest excursion from ``centre`` (the range less
    RANGE_MARGIN at each end, at most MAX_AMPLITUDE), speed, acceleration and effort."""
    lo, hi = (
        np.where(np.isfinite(chain.lower), chain.lower, -np.pi),
        np.where(np.isfinite(chain.upper), chain.upper, np.pi),
    )
    margin = RANGE_MARGIN * (hi - lo)
    room = np.minimum(centre - (lo + margin), (hi - margin) - centre)
    if (room <= 0).any():
        k = int(np.flatnonzero(room <= 0)[0])
        raise SoarobotError(f"excitation centre of joint {chain.joint_names[k]!r} is outside its range less the margin")
    vmax = np.where(np.isfinite(chain.velocity_limits), chain.velocity_limits, 2.0)
    return {
        "excursion": np.minimum(room, MAX_AMPLITUDE),
        "speed": SPEED_FRACTION * vmax,
        "acceleration": SPEED_FRACTION * vmax / ACCELERATION_TIME,
        "effort": EFFORT_FRACTION * np.asarray(chain.effort_limits),
    }


def _fit_into_limits(chain, traj, times, lim, joints, groups=None):
    """Scale the moving joints' coefficients so that the trajectory keeps the position, speed and acceleration
    bounds, then shrink until the nominal model's torques keep the effort bounds (EFFORT_FRACTION of the limit on
    the moving joints ``joints``, the limit itself on the held ones); (the trajectory, its regressor with
    ``groups`` at ``times``, (N, n, P)), or None if it cannot.

    The torques are the regressor's link columns times the nominal links' parameters plus the joints' damping
    and armature terms: the inverse dynamics (:func:`soarobot.inverse_dynamics_batch`, to round-off), from the
    regressor the search scores anyway, so that one batch kernel serves both (and the inverse dynamics' kernel
    is not compiled for it on a first run: 13 s here)."""
    n = chain.dof
    links = parameter_vector(chain)
    for _ in range(30):
        q, qd, qdd = traj.sample(times)
        ratio = np.max(
            [
                np.abs(q - traj.centre).max(axis=0) / lim["excursion"],
                np.abs(qd).max(axis=0) / lim["speed"],
                np.abs(qdd).max(axis=0) / lim["acceleration"],
            ],
            axis=0,
        )
        scale = np.where(ratio > 0, 1.0 / np.maximum(ratio, 1e-300), 1.0)
        if (scale < 1).any() or (scale > 1.05).any():
            s = np.minimum(scale, 1.0)[:, None]
            traj = FourierExcitation(traj.centre, traj.a * s, traj.b * s, traj.f)
            q, qd, qdd = traj.sample(times)
        Y = regressor_batch(chain, q, qd, qdd, **(groups or {}))
        tau = Y[..., : 10 * n] @ links + chain.damping * qd + chain.armature * qdd
        # a held joint's torque (gravity, mostly) is not the excitation's to shrink: it keeps the limit itself
        effort = np.where(joints, lim["effort"], lim["effort"] / EFFORT_FRACTION)
        over = (np.abs(tau).max(axis=0) / effort).max()
        if over <= 1.0:
            return traj, Y
        traj = FourierExcitation(traj.centre, traj.a * 0.85, traj.b * 0.85, traj.f)
    return None


def condition_number(Yb: np.ndarray) -> float:
    """Condition number of a stacked base regressor with its columns normalised (from the eigenvalues of its
    normal matrix: their ratio is its square)."""
    G = Yb.T @ Yb
    d = 1.0 / np.sqrt(np.where(np.diag(G) > 0, np.diag(G), 1.0))
    lam = np.linalg.eigvalsh(G * np.outer(d, d))
    return float(np.sqrt(lam[-1] / lam[0])) if lam[0] > 0 else np.inf


def score(chain, traj, times, base, groups, Y=None) -> float:
    """The condition number of ``traj``'s stacked base regressor at ``times`` (``Y``: its full regressor there,
    if computed already)."""
    if Y is None:
        q, qd, qdd = traj.sample(times)
        Y = regressor_batch(chain, q, qd, qdd, **groups)
    return condition_number(base.columns(Y.reshape(-1, base.layout.size)))


@serial_kernels()
def optimise_excitation(
    chain: SerialChain,
    base,
    *,
    joints=None,
    harmonics: int = 5,
    frequency: float = 0.1,
    centre=None,
    candidates: int = 40,
    refinements: int = 60,
    points: int = 200,
    seed: int = 0,
    groups=None,
    progress=None,
) -> tuple[FourierExcitation, float]:
    """A seeded Fourier excitation with a small base-regressor condition number (module docstring); returns it
    and that condition number (from ``points`` samples over one period). ``joints``: indices that move (default
    all; the others hold ``centre``, default :func:`soarobot.control.trajectories.home_pose`)."""
    n = chain.dof
    groups = groups or {}
    rng = np.random.default_rng(seed)
    centre = home_pose(chain) if centre is None else np.asarray(centre, dtype=np.float64)
    moving = np.zeros(n, bool)
    moving[list(range(n)) if joints is None else list(joints)] = True
    lim = limits(chain, centre)
    times = np.arange(points) / (points * frequency)
    best, best_c = None, np.inf
    for i in range(candidates + refinements):
        if i < candidates or best is None:
            a, b = (rng.normal(size=(n, harmonics)) * moving[:, None] for _ in range(2))
        else:
            step = 0.3 * (1 - (i - candidates) / refinements) + 0.02
            size = np.abs(best.a).max() + np.abs(best.b).max()
            a = best.a + step * size * rng.normal(size=best.a.shape) * moving[:, None]
            b = best.b + step * size * rng.normal(size=best.b.shape) * moving[:, None]
        fitted = _fit_into_limits(chain, FourierExcitation(centre, a, b, frequency), times, lim, moving, groups)
        if fitted is None:
            continue
        traj, Y = fitted
        c = score(chain, traj, times, base, groups, Y)
        if c < best_c:
            best, best_c = traj, c
        if progress is not None and (i + 1) % 10 == 0:
            progress(f"excitation: {i + 1}/{candidates + refinements} tried, condition number {best_c:.1f}")
    if best is None:
        raise SoarobotError(f"chain {chain.name!r}: no Fourier excitation within the limits was found")
    return best, best_c
