"""What a real drive measures (issue 28, item 1): the joint angle from a motor encoder through the gear, and
q̇, q̈ from filtered differences of it. Part of the realistic plant (:mod:`soarobot.plant.realistic`).

One control period of length T, joint by joint:

- **encoder**: the motor-side angle (the rotor of an elastic joint, else the link) read in steps of
  Δ = 2π / (counts · N) rad at the joint, N the gear ratio: q_m = Δ·round(θ/Δ), |q_m − θ| ≤ Δ/2;
- **q̇**: the one-period backward difference v_k = (q_k − q_{k−1}) / T through a first-order low-pass
  ŷ_k = ŷ_{k−1} + α (v_k − ŷ_{k−1}), α = 1 − exp(−2π f_c T) (the matched-pole discretisation of
  ω_c / (s + ω_c)); its transfer function from q is H_v(z) = (1 − z⁻¹)/T · α / (1 − (1 − α) z⁻¹);
- **q̈**: the same difference and low-pass applied to the filtered q̇, with its own cutoff (what Craig's law,
  eqs. 5.24–5.29, is given instead of the exact q̈).

Group delay at low frequency (in periods): ½ for the backward difference and (1 − α)/α for the low-pass, so
q̇ lags by T (½ + (1 − α_v)/α_v) and q̈ by that plus T (½ + (1 − α_a)/α_a) (:func:`group_delay`).

The state is a :class:`SensingState` of arrays, which the compiled closed loop takes as it is
(:func:`sense_kernel`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from ..foundation._numba import njit

from ..foundation.errors import SoarobotError


def quantisation_step(counts: int, gear) -> np.ndarray:
    """The joint-side encoder step Δ = 2π / (counts · |N|) rad per joint (counts per motor turn, gear ratios N)."""
    N = np.abs(np.asarray(gear, dtype=np.float64))
    if not (isinstance(counts, (int, np.integer)) and counts > 0) or not (np.isfinite(N).all() and (N > 0).all()):
        raise SoarobotError(
            f"encoder: counts per motor turn must be a whole number > 0 and gear ratios finite and "
            f"> 0, got {counts!r} and {N.tolist()}"
        )
    return 2.0 * math.pi / (counts * N)


def quantise(x: np.ndarray, step: np.ndarray) -> np.ndarray:
    """x read by an encoder of step ``step`` (0: exact): step · round(x / step), rounding half to even."""
    out = np.array(x, dtype=np.float64)
    on = step > 0
    out[on] = step[on] * np.round(out[on] / step[on])
    return out


def lowpass_alpha(cutoff: float | None, dt: float) -> float:
    """α = 1 − exp(−2π f_c dt) of the first-order low-pass; 1 (no filtering) for ``cutoff`` None."""
    if cutoff is None:
        return 1.0
    if not (math.isfinite(cutoff) and cutoff > 0):
        raise SoarobotError(f"filter cutoff must be a finite number > 0 Hz, got {cutoff}")
    return 1.0 - math.exp(-2.0 * math.pi * cutoff * dt)


def group_delay(alpha: float, dt: float) -> float:
    """Low-frequency group delay (s) of a one-period backward difference followed by the low-pass of ``alpha``."""
    return dt * (0.5 + (1.0 - alpha) / alpha)


class SensingState(NamedTuple):
    """The sensing chain's settings and memory (n joints)."""

    step: np.ndarray  # encoder step Δ at the joint (n,), 0 where exact
    alpha_v: float  # q̇ low-pass coefficient (1: the bare difference)
    alpha_a: float  # q̈ low-pass coefficient
    diff_v: bool  # q̇ from differences (else the true motor-side q̇)
    diff_a: bool  # q̈ from differences (else the plant's true q̈)
    dt: float  # control period T (s)
    q: np.ndarray  # measured q of this period (n,)
    q_prev: np.ndarray  # measured q of the period before (n,)
    qd: np.ndarray  # filtered q̇ (n,)
    qd_prev: np.ndarray  # filtered q̇ of the period before (n,)
    qdd: np.ndarray  # filtered q̈ (n,)


def sensing_state(
    n: int, dt: float, step, velocity_cutoff, acceleration_cutoff, diff_v: bool, diff_a: bool
) -> SensingState:
    """A :class:`SensingState` for n joints at period ``dt`` (cutoffs in Hz, None for a bare difference)."""
    step = np.zeros(n) if step is None else np.asarray(step, dtype=np.float64)
    return SensingState(
        step,
        lowpass_alpha(velocity_cutoff, dt),
        lowpass_alpha(acceleration_cutoff, dt),
        bool(diff_v),
        bool(diff_a),
        float(dt),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
    )


def sensing_reset(s: SensingState, theta: np.ndarray, theta_dot: np.ndarray) -> None:
    """Start at rest on the reading of ``theta`` (the filters' memory at the true q̇ and zero q̈)."""
    s.q[:] = quantise(theta, s.step)
    s.q_prev[:] = s.q
    s.qd[:] = theta_dot
    s.qd_prev[:] = theta_dot
    s.qdd[:] = 0.0


def sense(
    s: SensingState, theta: np.ndarray, theta_dot: np.ndarray, qdd_true: np.ndarray, q_noise: np.ndarray | None
) -> None:
    """One period's reading of the motor-side angle ``theta`` (plus ``q_noise`` if given) into s.q, s.qd and
    s.qdd; where a quantity is not from differences, the plant's true one (``theta_dot``, ``qdd_true``).
    Through :func:`sense_kernel`, which the compiled closed loop calls too (the same bits in both loops)."""
    n = s.q.shape[0]
    noisy = q_noise is not None
    z = np.ascontiguousarray(q_noise, dtype=np.float64) if noisy else np.zeros(n)
    sense_kernel(
        s,
        np.ascontiguousarray(theta, dtype=np.float64),
        np.ascontiguousarray(theta_dot, dtype=np.float64),
        np.ascontiguousarray(qdd_true, dtype=np.float64),
        z,
        noisy,
    )


@njit(cache=True)
def sense_kernel(s, theta, theta_dot, qdd_true, q_noise, noisy):
    """:func:`sense` joint by joint: the encoder Δ·rint(θ/Δ) (rint rounds half to even, as numpy's round), plus
    ``q_noise`` when ``noisy``; q̇ and q̈ by the filtered one-period differences of the module docstring."""
    for i in range(s.q.shape[0]):
        s.q_prev[i] = s.q[i]
        x = theta[i]
        if s.step[i] > 0:
            x = s.step[i] * np.rint(x / s.step[i])
        if noisy:
            x += q_noise[i]
        s.q[i] = x
        s.qd_prev[i] = s.qd[i]
        if s.diff_v:
            s.qd[i] += s.alpha_v * ((s.q[i] - s.q_prev[i]) / s.dt - s.qd[i])
        else:
            s.qd[i] = theta_dot[i]
        if s.diff_a:
            s.qdd[i] += s.alpha_a * ((s.qd[i] - s.qd_prev[i]) / s.dt - s.qdd[i])
        else:
            s.qdd[i] = qdd_true[i]
