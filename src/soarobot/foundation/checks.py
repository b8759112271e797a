"""Input checking: every value that comes from a user (an array to the API, a name from a file, a number
on the command line) is checked here, and refused with one :class:`soarobot.foundation.errors.SoarobotError` naming it.

Arrays: numbers only. Real numbers: float, int, bool arrays and Python numbers are converted to float64;
strings (also ``"1"``), bytes, complex numbers, objects that are not numbers, dicts and masked arrays are
refused rather than coerced, truncated or unmasked. Every entry must be finite and at most
:data:`MAX_ABS` in magnitude: the recursions square velocities, so a value of 1e200 would overflow to inf
and give NaN torques instead of an error.

Names that become file or folder names (study scenarios, run folders): see :func:`check_file_name`.
"""

from __future__ import annotations

import math
import re

import numpy as np

from .errors import SoarobotError

# The largest magnitude accepted in an input array. Products of two such numbers (v·v, m·v) stay finite
# in float64 (1e200 < 1.8e308), with room for the sums and the inertia factors around them.
MAX_ABS = 1e100

# A name that is used as a file or folder name: letters, digits, '.', '_' and '-', starting with a letter
# or digit (so never '.', '..', a hidden file or an option), at most NAME_MAX_LENGTH characters.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
NAME_MAX_LENGTH = 64
# Names Windows reserves for devices, whatever the suffix: refused everywhere so a study folder copies.
_DEVICE_NAMES = {"con", "prn", "aux", "nul", *(f"com{i}" for i in range(10)), *(f"lpt{i}" for i in range(10))}


def real_array(x, name: str) -> np.ndarray:
    """``x`` as a float64 array, or our error naming ``name`` when it is not real numbers."""
    if isinstance(x, np.ma.MaskedArray):
        raise SoarobotError(f"{name} is a masked array; pass plain numbers (np.ma.filled(x, value) says which)")
    if isinstance(x, (str, bytes, dict)):
        raise SoarobotError(f"{name} must be numbers, got {_short(x)}")
    try:
        a = np.asarray(x)
    except (TypeError, ValueError):  # ragged nested lists
        raise SoarobotError(f"{name} must be numbers, got {_short(x)}") from None
    if a.dtype.kind == "O":  # a list mixing numbers and other things: each element must be a real number
        for v in a.flat:
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise SoarobotError(f"{name} must be real numbers, got an element {_short(v)}")
        a = a.astype(np.float64)
    elif a.dtype.kind not in "biuf":
        what = {
            "c": "complex numbers",
            "U": "strings",
            "S": "bytes",
            "M": "dates",
            "m": "time spans",
            "V": "records",
        }.get(a.dtype.kind, f"dtype {a.dtype}")
        raise SoarobotError(f"{name} must be real numbers, got {what} {_short(x)}")
    return np.asarray(a, dtype=np.float64)


def _short(x) -> str:
    """``x`` for a message: its repr, cut to 60 characters."""
    shown = x.tolist() if isinstance(x, np.ndarray) and x.size <= 20 else x
    text = repr(shown)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_entries(a: np.ndarray, name: str) -> np.ndarray:
    """Refuse the first entry of ``a`` that is not finite or beyond :data:`MAX_ABS`, naming its index."""
    bad = ~np.isfinite(a) | (np.abs(np.where(np.isfinite(a), a, 0.0)) > MAX_ABS)
    if bad.any():
        idx = tuple(int(i[0]) for i in np.nonzero(bad))
        where = f"{name}[{', '.join(map(str, idx))}]" if idx else name
        v = a[idx]
        rule = (
            "every entry must be finite"
            if not np.isfinite(v)
            else f"every entry must be at most {MAX_ABS:g} in magnitude"
        )
        raise SoarobotError(f"{where} is {v}: {rule}")
    return a


def as_vector(x, n: int, name: str) -> np.ndarray:
    """Return ``x`` as a finite float64 vector of length ``n``, or raise naming ``name``."""
    a = real_array(x, name)
    if a.shape != (n,):
        raise SoarobotError(f"{name} must have shape ({n},), got {a.shape}")
    return _check_entries(a, name)


def as_flat_vector(x, name: str) -> np.ndarray:
    """``x`` flattened to a finite float64 vector of whatever length it has, or raise naming ``name``."""
    a = np.ravel(real_array(x, name))
    return as_vector(a, a.size, name)


def as_per_joint(x, n: int, name: str) -> np.ndarray:
    """``x`` (one number, or ``n`` numbers) as a finite float64 vector of length ``n``, or raise naming ``name``."""
    a = real_array(x, name)
    if a.ndim == 0:
        a = np.full(n, float(a))
    elif a.shape != (n,):
        raise SoarobotError(f"{name} must be one number or {n} numbers, got shape {a.shape}")
    return as_vector(a, n, name)


def as_batch(x, n: int, name: str) -> np.ndarray:
    """Return ``x`` as a finite float64 array of shape (N, n), or raise naming ``name``."""
    a = real_array(x, name)
    if a.ndim != 2 or a.shape[1] != n:
        raise SoarobotError(f"{name} must have shape (N, {n}), got {a.shape}")
    return np.ascontiguousarray(_check_entries(a, name))


def as_matrix(x, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Return ``x`` as a finite float64 array of exactly ``shape``, or raise naming ``name``."""
    a = real_array(x, name)
    if a.shape != tuple(shape):
        raise SoarobotError(f"{name} must have shape {tuple(shape)}, got {a.shape}")
    return _check_entries(a, name)


def as_pose(T, name: str) -> np.ndarray:
    """A 4×4 homogeneous transform: finite, bottom row exactly [0, 0, 0, 1], rotation orthonormal with
    determinant +1 to 1e-6."""
    T = as_matrix(T, (4, 4), name)
    if not np.array_equal(T[3], [0.0, 0.0, 0.0, 1.0]):
        raise SoarobotError(f"{name} must be a homogeneous transform with bottom row [0, 0, 0, 1], got {T[3].tolist()}")
    R = T[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
        raise SoarobotError(f"{name}: its 3×3 rotation block is not a rotation (RᵀR ≠ I or det R < 0)")
    return T


def positive_number(x, name: str, *, allow_zero: bool = False, at_least: float | None = None, unit: str = "") -> float:
    """A real, finite number > 0 (≥ 0 with ``allow_zero``; ≥ ``at_least`` if given), or raise naming ``name``
    (and the ``unit`` the bound is in, e.g. "s")."""
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise SoarobotError(f"{name} must be a number, got {_short(x)}")
    try:
        v = float(x)
    except OverflowError:  # an int beyond the float range
        v = math.inf
    low = 0.0 if at_least is None else at_least
    if not math.isfinite(v) or v < low or (v == low and not allow_zero and at_least is None):
        bound = f"≥ {at_least:g}" if at_least is not None else "≥ 0" if allow_zero else "> 0"
        raise SoarobotError(f"{name} must be a finite number {bound}{' ' + unit if unit else ''}, got {x!r}")
    return v


def check_file_name(name, what: str, reserved=()) -> str:
    """``name`` if it can be used as a file or folder name as it is, else a SoarobotError naming ``what``.

    The rule (one for every name that becomes a path): a string of letters, digits, '.', '_' and '-' that
    starts with a letter or digit, at most :data:`NAME_MAX_LENGTH` characters, not a Windows device name
    (con, nul, com1, …) and not one of ``reserved`` (compared ignoring case, as on macOS and Windows file
    systems). So no '/', '..', NUL, spaces or leading '.' can make it point outside its folder or hide it."""
    if not isinstance(name, str):
        raise SoarobotError(f"{what} must be a string, got {_short(name)}")
    if len(name) > NAME_MAX_LENGTH or not NAME_PATTERN.fullmatch(name):
        raise SoarobotError(
            f"{what} {name!r} cannot be a folder name: use 1 to {NAME_MAX_LENGTH} letters, digits, "
            "'.', '_' or '-', starting with a letter or digit"
        )
    folded = name.lower()
    if folded.split(".")[0] in _DEVICE_NAMES or folded.endswith("."):
        raise SoarobotError(f"{what} {name!r} is a name Windows reserves (or ends in '.'); choose another")
    if folded in {r.lower() for r in reserved}:
        raise SoarobotError(
            f"{what} {name!r} is reserved (soarobot writes {', '.join(sorted(reserved))} there); choose another"
        )
    return name


def unique_file_names(names, what: str, reserved=()) -> list[str]:
    """Check each of ``names`` with :func:`check_file_name` and refuse two that would share a folder (equal
    ignoring case)."""
    seen: dict[str, str] = {}
    for name in names:
        check_file_name(name, what, reserved)
        other = seen.get(name.lower())
        if other is not None:
            raise SoarobotError(
                f"{what}s {other!r} and {name!r} would share one folder; names must differ (ignoring case)"
            )
        seen[name.lower()] = name
    return list(names)


def whole_periods(duration: float, dt: float, what: str = "duration") -> int:
    """The number N of control periods ``dt`` in ``duration``, refused unless N·dt = duration to 1e-9 (the
    rule :func:`soarobot.simulation.simulator.simulate` applies, checked here before any run starts)."""
    d, h = positive_number(duration, what), positive_number(dt, "control period")
    N = int(round(d / h)) if d / h < 2**62 else 0
    if N < 1 or abs(N * h - d) > 1e-9 * max(1.0, d):
        raise SoarobotError(f"{what} {duration} s must be a whole number of control periods ({dt} s)")
    return N


# Most physics steps per control period: more would mean a physics_dt far below anything a simulation
# needs (1e-300 s would give 1e297 steps, which no integer type holds).
MAX_SUBSTEPS = 100_000
# 10 MiB: the largest robot description (URDF, MJCF, xacro) read; the largest URDF in example-robot-data
# (tiago_dual) is 130 links and 0.2 MB
MAX_DESCRIPTION_BYTES = 10 * 1024 * 1024
MAX_TEXT_BYTES = 16 << 20  # 16 MiB: the largest TOML or parameter file read


def read_text_file(path, what: str, max_bytes: int = MAX_TEXT_BYTES) -> str:
    """A text file's content as UTF-8, one SoarobotError naming ``what`` and the file otherwise: larger than
    ``max_bytes``, UTF-16 or UTF-32 (recognised by their byte-order mark or zero bytes: save it as UTF-8),
    binary (a NUL byte) or not UTF-8. A UTF-8 byte-order mark is dropped (editors on Windows write one)."""
    import os

    p = os.fspath(path)
    try:
        size = os.path.getsize(p)
        if size > max_bytes:
            raise SoarobotError(f"{what} {p} is {size} bytes, more than the {max_bytes >> 20} MiB limit")
        with open(p, "rb") as f:
            data = f.read(max_bytes + 1)
    except OSError as e:
        raise SoarobotError(f"cannot read {what} {p}: {e.strerror}") from None
    for bom, name in (
        (b"\xff\xfe\x00\x00", "UTF-32"),
        (b"\x00\x00\xfe\xff", "UTF-32"),
        (b"\xff\xfe", "UTF-16"),
        (b"\xfe\xff", "UTF-16"),
    ):
        if data.startswith(bom):
            raise SoarobotError(f"{what} {p} is {name}; save it as UTF-8")
    if b"\x00" in data:
        even, odd = data[0::2].count(0), data[1::2].count(0)
        kind = "UTF-16 or UTF-32 without a byte-order mark" if max(even, odd) > len(data) // 4 else "binary"
        raise SoarobotError(f"{what} {p} is {kind} (it holds NUL bytes); save it as UTF-8 text")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SoarobotError(f"{what} {p} is not UTF-8 text (byte {e.start}: {data[e.start : e.start + 1]!r})") from None
    return text[1:] if text.startswith("\ufeff") else text


def check_parameters(function, params: dict, what: str, skip=()) -> None:
    """Refuse keyword ``params`` that ``function`` does not take, naming them and the ones it does."""
    import inspect

    known = [p for p in inspect.signature(function).parameters if p not in skip]
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise SoarobotError(f"{what} has no parameter(s) {unknown}; it takes {known}")
