"""The one exception type soarobot raises for bad input, and the checks that raise it."""

from __future__ import annotations

import numpy as np


class SoarobotError(ValueError):
    """Bad input to soarobot: a model, an array, a file or a setting that cannot be used.

    It subclasses ValueError so that callers who only know the standard library can still catch it.
    The message names the offending link, joint, field or value.
    """


class SoarobotWarning(UserWarning):
    """Something the user should know before trusting a result that was still computed: a control loop that
    is unstable at its sampling period, saturated torques. The command line prints each as one line on
    stderr; runs also record them in their configuration and manifest."""


def _floats(x, name: str) -> np.ndarray:
    """``x`` as a float64 array, or our error naming ``name`` when it is not numbers (a string, a ragged list)."""
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        shown = x.tolist() if isinstance(x, np.ndarray) else x
        raise SoarobotError(f"{name} must be numbers, got {shown!r}") from None


def as_vector(x, n: int, name: str) -> np.ndarray:
    """Return ``x`` as a finite float64 vector of length ``n``, or raise naming ``name``."""
    a = _floats(x, name)
    if a.shape != (n,):
        raise SoarobotError(f"{name} must have shape ({n},), got {a.shape}")
    if not np.isfinite(a).all():
        bad = int(np.flatnonzero(~np.isfinite(a))[0])
        raise SoarobotError(f"{name}[{bad}] is {a[bad]}: every entry must be finite")
    return a


def as_flat_vector(x, name: str) -> np.ndarray:
    """``x`` flattened to a finite float64 vector of whatever length it has, or raise naming ``name``."""
    flat = np.ravel(np.asarray(x, dtype=object))
    return as_vector(flat, flat.size, name)


def as_per_joint(x, n: int, name: str) -> np.ndarray:
    """``x`` (one number, or ``n`` numbers) as a finite float64 vector of length ``n``, or raise naming ``name``."""
    a = _floats(x, name)
    if a.ndim == 0:
        a = np.full(n, float(a))
    elif a.shape != (n,):
        raise SoarobotError(f"{name} must be one number or {n} numbers, got shape {a.shape}")
    return as_vector(a, n, name)


def as_batch(x, n: int, name: str) -> np.ndarray:
    """Return ``x`` as a finite float64 array of shape (N, n), or raise naming ``name``."""
    a = _floats(x, name)
    if a.ndim != 2 or a.shape[1] != n:
        raise SoarobotError(f"{name} must have shape (N, {n}), got {a.shape}")
    if not np.isfinite(a).all():
        row, col = (int(i[0]) for i in np.nonzero(~np.isfinite(a)))
        raise SoarobotError(f"{name}[{row}, {col}] is {a[row, col]}: every entry must be finite")
    return np.ascontiguousarray(a)


def as_matrix(x, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Return ``x`` as a finite float64 array of exactly ``shape``, or raise naming ``name``."""
    a = _floats(x, name)
    if a.shape != tuple(shape):
        raise SoarobotError(f"{name} must have shape {tuple(shape)}, got {a.shape}")
    if not np.isfinite(a).all():
        raise SoarobotError(f"{name} has entries that are not finite: {a}")
    return a
