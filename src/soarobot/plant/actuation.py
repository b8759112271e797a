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

The state is an :class:`ActuationState` of arrays, which the compiled closed loop takes as it is
(:func:`delay_kernel`, :func:`torque_kernel`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from ..foundation._numba import njit

from ..foundation.errors import SoarobotError


class ActuationState(NamedTuple):
    """The actuation chain's settings and memory (n joints)."""

    queue: np.ndarray  # (d + 1, n) ring of commanded torques, the oldest applied next
    head: np.ndarray  # (1,) int: the ring slot written next
    lag: np.ndarray  # (n,) the torque loop's output now
    decay: float  # e^(−h/T_c) per physics step, 0 without a lag
    mean_gain: float  # (T_c/h)(1 − e^(−h/T_c)), the step mean's share of (τ − u); 0 without a lag
    sigma: np.ndarray  # (n,) torque noise standard deviation (N·m)
    ripple: np.ndarray  # (n,) ripple amplitude (N·m)
    turns: np.ndarray  # (n,) ripple periods per joint radian: p·N
    limits: np.ndarray  # (n,) the actuators' effort limits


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
    u = np.empty(a.lag.shape[0])
    delay_kernel(a, np.ascontiguousarray(command, dtype=np.float64), u)
    return u


@njit(cache=True)
def delay_kernel(a, command, u):
    """:func:`delayed` into ``u``: ``command`` queued at the ring's head, the head moved on, the oldest command
    (now under the head) copied out."""
    k = a.head[0]
    a.queue[k, :] = command
    k = (k + 1) % a.queue.shape[0]
    a.head[0] = k
    u[:] = a.queue[k]


def torque_over_step(a: ActuationState, u: np.ndarray, theta: np.ndarray, z: np.ndarray | None) -> np.ndarray:
    """The torque the motors exert over one physics step under the held command ``u``: the lag's mean over
    the step plus ripple at the motor-side angle ``theta`` plus σ·``z`` (standard normals, or None), clipped at
    the effort limits; the lag advances by the step. Through :func:`torque_kernel`, which the compiled closed
    loop calls too."""
    n = a.lag.shape[0]
    tau = np.empty(n)
    noisy = z is not None
    torque_kernel(
        a,
        np.ascontiguousarray(u, dtype=np.float64),
        np.ascontiguousarray(theta, dtype=np.float64),
        np.ascontiguousarray(z, dtype=np.float64) if noisy else np.zeros(n),
        noisy,
        tau,
    )
    return tau


@njit(cache=True)
def torque_kernel(a, u, theta, z, noisy, tau):
    """:func:`torque_over_step` joint by joint into ``tau``: u + (τ_lag − u)·mean_gain (u itself without a lag),
    + a·sin(p N θ) when any joint has ripple, + σ z when ``noisy``, clipped at ±limits; τ_lag ← u + (τ_lag − u)·e^(−h/T_c)."""
    lagged = a.decay != 0.0 or a.mean_gain != 0.0
    ripple = False
    for i in range(u.shape[0]):
        ripple |= a.ripple[i] != 0.0
    for i in range(u.shape[0]):
        if lagged:
            t = u[i] + (a.lag[i] - u[i]) * a.mean_gain
            a.lag[i] = u[i] + (a.lag[i] - u[i]) * a.decay
        else:
            t = u[i]
            a.lag[i] = u[i]
        if ripple:
            t += a.ripple[i] * np.sin(a.turns[i] * theta[i])
        if noisy:
            t += a.sigma[i] * z[i]
        tau[i] = min(max(t, -a.limits[i]), a.limits[i])
