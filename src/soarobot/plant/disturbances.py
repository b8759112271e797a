"""Disturbances as functions of time: the spatial tip force F_t of eq. 3.42 and the joint torque τ_d of eq. 4.1.

Signs are the thesis's, in which both add to the torque the joints must supply
(τ = 𝓜θ̈ + C + 𝒥ᵀF_t + τ_d, eqs. 3.42 and 4.1):

- ``tip_force(t)``: F_t = [n; f] (N·m, N), world axes, about the tip frame's origin: the force the tip exerts on
  its environment. A push *on* the tool of force p is F_t = −p.
- ``joint_torque(t)``: τ_d (N·m or N per joint): a load that opposes the motors; the plant's acceleration is
  𝓜⁻¹(τ − C − 𝒥ᵀF_t − τ_d).

Under computed torque with the exact model the error obeys ë + K_v ė + K_p e = ω with ω = 𝓜⁻¹τ_d (eq. 4.8, up to
the sign of e), so a bounded τ_d gives a bounded ω and, by §4's argument, a bounded error.

A disturbance is a sum of terms, each a profile in time times a vector of amplitudes (one per component):

- ``step``: the amplitudes from ``start`` on;
- ``pulse``: the amplitudes for ``start ≤ t < start + duration``;
- ``random``: a bounded, band-limited, seeded signal (ours, for eq. 4.8's ω(t)): per component a sum of
  ``components`` sines with frequencies drawn uniformly in (0, ``bandwidth``] Hz, random phases and positive
  weights normalised to sum to 1, so that |w_i(t)| ≤ amplitude_i for every t (the stated bound), from ``start``;
- ``push``: contact-like: a raised-cosine rise over ``rise`` seconds from ``start``, held, and a raised-cosine
  release of ``rise`` seconds ending at ``start + duration``; continuous with a continuous derivative, as a
  contact force that builds up and lets go.

Every profile is a pure function of t (no state), so that substeps and RK4 stages see the same value at the
same time. :func:`from_config` builds a :class:`Disturbance` from the dicts a TOML file or ``config()`` gives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from ..foundation._numba import njit

from ..foundation.errors import SoarobotError

KINDS = ("step", "pulse", "random", "push")
TARGETS = ("tip", "joint")
_KEYS = {"kind", "target", "value", "start", "duration", "rise", "bandwidth", "components", "seed"}


@dataclass(frozen=True)
class Term:
    """One disturbance term: ``kind`` (:data:`KINDS`) on ``target`` ("tip": 6 components [n; f], "joint": n),
    amplitudes ``value``; times in s, ``bandwidth`` in Hz."""

    kind: str
    target: str
    value: tuple
    start: float = 0.0
    duration: float = math.inf
    rise: float = 0.05
    bandwidth: float = 2.0
    components: int = 8
    seed: int = 0
    _sines: tuple = field(default=(), repr=False, compare=False)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise SoarobotError(f"disturbance kind must be one of {list(KINDS)}, got {self.kind!r}")
        if self.target not in TARGETS:
            raise SoarobotError(f"disturbance target must be one of {list(TARGETS)}, got {self.target!r}")
        v = np.asarray(self.value, dtype=np.float64).reshape(-1)
        if v.size == 0 or not np.isfinite(v).all():
            raise SoarobotError(f"disturbance value must be finite numbers, got {self.value!r}")
        if self.target == "tip" and v.size != 6:
            raise SoarobotError(f"a tip disturbance's value is a 6-vector [n; f], got {v.size} numbers")
        object.__setattr__(self, "value", tuple(v.tolist()))
        for key in ("start", "duration", "rise", "bandwidth"):
            x = float(getattr(self, key))
            if math.isnan(x) or (key != "start" and not x > 0) or (key == "start" and not math.isfinite(x)):
                raise SoarobotError(f"disturbance {key} must be a number {'> 0' if key != 'start' else ''}, got {x}")
            object.__setattr__(self, key, x)
        if self.kind == "push" and not 2 * self.rise <= self.duration < math.inf:
            raise SoarobotError(f"a push needs a finite duration ≥ 2 × rise ({2 * self.rise} s), got {self.duration}")
        if isinstance(self.components, bool) or int(self.components) != self.components or self.components < 1:
            raise SoarobotError(f"disturbance components must be a whole number ≥ 1, got {self.components!r}")
        if self.kind == "random":
            rng = np.random.default_rng(int(self.seed))
            shape = (v.size, int(self.components))
            freq = self.bandwidth * (1.0 - rng.random(shape))  # in (0, bandwidth]
            phase = 2 * np.pi * rng.random(shape)
            weight = rng.random(shape) + 1e-3
            weight /= weight.sum(axis=1, keepdims=True)
            object.__setattr__(self, "_sines", (2 * np.pi * freq, phase, weight * v[:, None]))

    def __call__(self, t: float) -> np.ndarray:
        return self.values(np.array([float(t)]))[0]

    def values(self, t) -> np.ndarray:
        """The term at each time of ``t`` (T,): (T, components). The profiles are evaluated by compiled kernels
        (:func:`_push_profiles`, :func:`_random_sums`), so that one time and many give the same bits: the
        compiled closed loop evaluates a stretch's times at once, the Python loop one at a time."""
        t = np.ascontiguousarray(t, dtype=np.float64).reshape(-1)
        v = np.asarray(self.value)
        out = np.zeros((t.size, v.size))
        on = t >= self.start
        s = t - self.start
        if self.kind == "step":
            out[on] = v
        elif self.kind == "pulse":
            out[on & (s < self.duration)] = v
        elif self.kind == "push":
            profile = np.empty(t.size)
            _push_profiles(s, self.rise, self.duration, profile)
            out[on] = v * profile[on, None]
        else:
            live = on & (s < self.duration)
            sums = np.empty((t.size, v.size))
            omega, phase, amp = self._sines
            _random_sums(s, omega, phase, amp, sums)
            out[live] = sums[live]
        return out

    @property
    def bound(self) -> np.ndarray:
        """|term(t)| ≤ bound for every t, per component."""
        return np.abs(np.asarray(self.value))

    def config(self) -> dict:
        out = {"kind": self.kind, "target": self.target, "value": list(self.value), "start": self.start}
        if self.duration < math.inf:
            out["duration"] = self.duration
        if self.kind == "push":
            out["rise"] = self.rise
        if self.kind == "random":
            out.update(bandwidth=self.bandwidth, components=int(self.components), seed=int(self.seed))
        return out


@njit(cache=True)
def _push_profiles(s, rise, duration, out):
    """The push's profile at each time s since its start: 0 → 1 by a raised cosine over ``rise``, held, 1 → 0
    over the last ``rise`` of ``duration``, 0 after."""
    for k in range(s.shape[0]):
        x = s[k]
        if x >= duration:
            out[k] = 0.0
        else:
            edge = min(x, duration - x)
            out[k] = 1.0 if edge >= rise else 0.5 - 0.5 * math.cos(math.pi * edge / rise)


@njit(cache=True)
def _random_sums(s, omega, phase, amp, out):
    """The random term's components at each time s since its start: Σ_c amp_ic sin(ω_ic s + φ_ic), summed in
    order of c."""
    for k in range(s.shape[0]):
        for i in range(omega.shape[0]):
            acc = 0.0
            for c in range(omega.shape[1]):
                acc += amp[i, c] * math.sin(omega[i, c] * s[k] + phase[i, c])
            out[k, i] = acc


class Disturbance:
    """A tip force and a joint torque as functions of time, the sum of its :class:`Term` s, for an n-joint
    robot. ``tip_force(t)`` → (6,), ``joint_torque(t)`` → (n,)."""

    def __init__(self, terms, n: int):
        self.n = int(n)
        self.terms = tuple(terms)
        for term in self.terms:
            if term.target == "joint" and len(term.value) not in (1, self.n):
                raise SoarobotError(
                    f"a joint disturbance's value has one number or one per joint ({self.n}), got {len(term.value)}"
                )
        self._tip = tuple(t for t in self.terms if t.target == "tip")
        self._joint = tuple(t for t in self.terms if t.target == "joint")

    def tip_force(self, t: float) -> np.ndarray:
        out = np.zeros(6)
        for term in self._tip:
            out += term(t)
        return out

    def joint_torque(self, t: float) -> np.ndarray:
        out = np.zeros(self.n)
        for term in self._joint:
            out += term(t)  # a single number broadcasts to every joint
        return out

    def tip_force_at(self, t) -> np.ndarray:
        """:meth:`tip_force` at each time of ``t`` (T,): (T, 6), the same bits as one time at a time."""
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        out = np.zeros((t.size, 6))
        for term in self._tip:
            out += term.values(t)
        return out

    def joint_torque_at(self, t) -> np.ndarray:
        """:meth:`joint_torque` at each time of ``t`` (T,): (T, n), the same bits as one time at a time."""
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        out = np.zeros((t.size, self.n))
        for term in self._joint:
            out += term.values(t)
        return out

    @property
    def has_tip_force(self) -> bool:
        return bool(self._tip)

    def joint_bound(self) -> np.ndarray:
        """|τ_d(t)| ≤ this, per joint, for every t (the sum of the terms' bounds)."""
        out = np.zeros(self.n)
        for term in self._joint:
            out += term.bound
        return out

    def config(self) -> list:
        """The terms as dicts, for a run's config.json; :func:`from_config` rebuilds the disturbance."""
        return [term.config() for term in self.terms]


def terms_from_config(items) -> list:
    """The :class:`Term` s of a list of term dicts (a TOML array of tables, or ``Disturbance.config()``); one
    dict alone is a list of one. Each dict: ``kind``, ``target``, ``value`` and the keys its kind takes (module
    docstring)."""
    if isinstance(items, dict):
        items = [items]
    if not isinstance(items, (list, tuple)):
        raise SoarobotError(f"disturbance must be a list of tables, got {type(items).__name__}")
    terms = []
    for i, item in enumerate(items):
        if not isinstance(item, dict):
            raise SoarobotError(f"disturbance {i + 1} must be a table, got {type(item).__name__}")
        unknown = sorted(set(item) - _KEYS)
        if unknown:
            raise SoarobotError(f"disturbance {i + 1} has unknown key(s) {unknown}; it takes {sorted(_KEYS)}")
        for key in ("kind", "target", "value"):
            if key not in item:
                raise SoarobotError(f"disturbance {i + 1} needs a {key!r}")
        try:
            terms.append(Term(**item))
        except (TypeError, ValueError) as e:
            raise SoarobotError(f"disturbance {i + 1}: {e}") from None
    return terms


def from_config(items, n: int) -> Disturbance | None:
    """A :class:`Disturbance` for an n-joint robot from term dicts (:func:`terms_from_config`), or None for None
    or no terms."""
    if items is None:
        return None
    terms = terms_from_config(items)
    return Disturbance(terms, n) if terms else None
