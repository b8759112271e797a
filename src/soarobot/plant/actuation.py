"""From the law's torque to the torque the motors exert (issue 28, item 1), part of the realistic plant
(:mod:`soarobot.plant.realistic`):

- **computation delay and zero-order hold**: the torque the law computes from the measurement of period k is
  held constant over period k + d (d ≥ 1 whole control periods; d = 0 is the ideal plant's hold over period k);
- **current/torque loop**: a first-order lag τ̇ = (u − τ)/T_c, T_c = 1/(2π f_bw), integrated exactly over each
  physics step h (u is constant there): τ(t+h) = u + (τ(t) − u) e^(−h/T_c); the torque the physics gets over
  the step is the lag's mean over it, u + (τ(t) − u) (T_c/h)(1 − e^(−h/T_c));
- **torque noise and ripple**: a seeded Gaussian of standard deviation σ_τ per joint, drawn once per physics
  step, and a ripple a·sin(p·N·θ) that turns p times per motor turn (θ the motor-side joint angle, N the gear
  ratio); σ_τ and a are stated fractions of each joint's rated torque.

The state is an :class:`ActuationState` of arrays, so that a compiled loop can take it as it is.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..foundation.errors import SoarobotError


class ActuationState(NamedTuple):
    """The actuation chain's settings and memory (n joints)."""
    queue: np.ndarray    # (d + 1, n) ring of commanded torques, the oldest applied next
    head: np.ndarray     # (1,) int: the ring slot written next
    lag: np.ndarray      # (n,) the torque loop's output now
    decay: float         # e^(−h/T_c) per physics step, 0 without a lag
    mean_gain: float     # (T_c/h)(1 − e^(−h/T_c)), the step mean's share of (τ − u); 0 without a lag
    sigma: np.ndarray    # (n,) torque noise standard deviation (N·m)
    ripple: np.ndarray   # (n,) ripple amplitude (N·m)
    turns: np.ndarray    # (n,) ripple periods per joint radian: p·N
    limits: np.ndarray   # (n,) the actuators' effort limits


def lag_coefficients(bandwidth: float | None, h: float) -> tuple[float, float]:
    """(e^(−h/T_c), (T_c/h)(1 − e^(−h/T_c))) of a first-order lag of bandwidth ``bandwidth`` Hz over a step h;
    (0, 0) for no lag (the torque follows the command at once)."""
    if bandwidth is None:
        return 0.0, 0.0
    if not (math.isfinite(bandwidth) and bandwidth > 0):
        raise SoarobotError(f"current_loop bandwidth must be a finite number > 0 Hz, got {bandwidth}")
    tc = 1.0 / (2.0 * math.pi * bandwidth)
    decay = math.exp(-h / tc)
    return decay, tc / h * (1.0 - decay)


def actuation_state(n: int, delay: int, h: float, bandwidth, sigma, ripple, turns, limits) -> ActuationState:
    """An :class:`ActuationState` for n joints: ``delay`` whole periods, physics step ``h``, lag bandwidth
    (Hz or None), noise σ, ripple amplitude (N·m, per joint) and ripple periods per joint radian."""
    if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or delay < 0:
        raise SoarobotError(f"delay must be a whole number of control periods ≥ 0, got {delay!r}")
    decay, gain = lag_coefficients(bandwidth, h)
    vec = [np.broadcast_to(np.asarray(v, dtype=np.float64), (n,)).copy() for v in (sigma, ripple, turns, limits)]
    return ActuationState(np.zeros((delay + 1, n)), np.zeros(1, dtype=np.int64), np.zeros(n), decay, gain, *vec)


def actuation_reset(a: ActuationState, holding: np.ndarray) -> None:
    """The drives were holding ``holding`` before the run: every queued command and the lag start there."""
    a.queue[:] = holding
    a.head[0] = 0
    a.lag[:] = holding


def delayed(a: ActuationState, command: np.ndarray) -> np.ndarray:
    """Queue this period's ``command`` and return the one to hold now, commanded d periods ago (a copy)."""
    k = int(a.head[0])
    a.queue[k] = command
    k = (k + 1) % a.queue.shape[0]
    a.head[0] = k
    return a.queue[k].copy()


def torque_over_step(a: ActuationState, u: np.ndarray, theta: np.ndarray, z: np.ndarray | None) -> np.ndarray:
    """The torque the motors exert over one physics step under the held command ``u``: the lag's mean over
    the step plus ripple at the motor-side angle ``theta`` plus σ·``z`` (standard normals, or None), clipped at
    the effort limits; the lag advances by the step."""
    if a.decay == 0.0 and a.mean_gain == 0.0:
        tau = u.copy()
        a.lag[:] = u
    else:
        tau = u + (a.lag - u) * a.mean_gain
        a.lag[:] = u + (a.lag - u) * a.decay
    if a.ripple.any():
        tau += a.ripple * np.sin(a.turns * theta)
    if z is not None:
        tau += a.sigma * z
    return np.clip(tau, -a.limits, a.limits)
