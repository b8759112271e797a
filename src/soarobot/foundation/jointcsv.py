"""The one CSV format soarobot exchanges joint records in: ``simulate --csv`` writes it (results.csv),
``identify`` writes it (data.csv, validation.csv) and reads it (``--from-csv``), and ``--trajectory csv`` reads
its positions. This module owns it: :func:`header`, :func:`to_text` / :func:`write` and :func:`read`.

Layout (ours: a column per signal, named so that a spreadsheet or pandas needs no other description):

- the first column is time, ``t [s]``;
- then every joint's position, in the robot's joint order, then every joint's velocity, acceleration and
  torque: ``<joint> q [rad]``, ``<joint> qd [rad/s]``, ``<joint> qdd [rad/s^2]``, ``<joint> tau [Nm]``, the
  joint named as in the robot file (a prismatic joint's units are m, m/s, m/s^2 and N);
- SI units and radians; numbers as Python writes a float (``repr``), so that reading gives the same bits;
- lines starting with ``#`` are comments; a UTF-8 byte-order mark is allowed.

A file may leave out whole signals (all the velocity columns, say), never one joint of a signal. The reader finds
columns by name, so their order is free; a column of the form ``<name> <signal> [<unit>]`` whose joint the robot
lacks, or whose unit is not the signal's, is refused; other columns are ignored.

The torque at a sample instant t_k. A simulated record holds the torque applied over [t_k, t_{k+1}) (a
zero-order hold); the motion at t_k is that of the mean of the torques held before and after it, (τ_{k−1} + τ_k)/2
(the first sample takes τ_0), and that is what ``simulate --csv`` writes as τ (:func:`torque_at_samples`). A
measured torque is written as it was measured.

Older headers are still read, each with a one-line :class:`~soarobot.foundation.errors.SoarobotWarning`: identify's
``time, q1..qn, tau1..taun``; simulate's ``time, q[0]..``, ``qd[0]..``, ``tau_applied[0]..`` (its held torque
then averaged as above); a trajectory table's ``time, <joint names>``.

Refused in one line naming the file, the row and the column: a cell that is not a plain finite number or is
beyond the bounds below (a unit mistake or garbage rather than a measurement), a missing or repeated column,
time not strictly increasing, a file larger than MAX_CSV_BYTES or not UTF-8 text.
"""

from __future__ import annotations

import csv
import math
import os
import re
import warnings
from dataclasses import dataclass

import numpy as np

from .errors import SoarobotError, SoarobotWarning

SIGNALS = ("q", "qd", "qdd", "tau")
TIME = "t [s]"
UNITS = {"revolute": ("rad", "rad/s", "rad/s^2", "Nm"), "prismatic": ("m", "m/s", "m/s^2", "N")}
# other spellings a reader accepts for the same unit
UNIT_ALIASES = {
    "N·m": "Nm",
    "N m": "Nm",
    "N*m": "Nm",
    "N.m": "Nm",
    "rad/s²": "rad/s^2",
    "rad/s2": "rad/s^2",
    "m/s²": "m/s^2",
    "m/s2": "m/s^2",
}
COLUMN = re.compile(r"^(?P<joint>.+) (?P<signal>q|qd|qdd|tau) \[(?P<unit>[^\]]*)\]$")

# What a file may hold (stated in docs/command-line.md)
MAX_CSV_BYTES = 64 << 20  # 64 MiB: about 400 000 samples of a six-joint arm at full precision
MAX_FIELD_CHARS = 64  # a number written out in full takes 25
MAX_ABS = {"t": 1e9, "q": 1e4, "qd": 1e6, "qdd": 1e8, "tau": 1e8}  # s; rad (1600 turns); rad/s; rad/s²; N·m


@dataclass
class JointTable:
    """A record read from a joint CSV: ``time`` (N,), and (N, n) arrays ``q``, ``qd``, ``qdd``, ``tau`` (None
    where the file has no such columns), in the robot's joint order. ``rows`` holds each sample's line number
    in the file (for messages), ``legacy`` the old header's kind if the file had one."""

    time: np.ndarray
    q: np.ndarray | None
    qd: np.ndarray | None
    qdd: np.ndarray | None
    tau: np.ndarray | None
    joint_names: tuple
    source: str
    rows: np.ndarray
    legacy: str | None = None


@dataclass(frozen=True)
class Joints:
    """The joints a CSV is written for when no chain is at hand (a saved run knows its joints' names and
    types): ``names`` and ``types`` ("revolute" or "prismatic")."""

    names: tuple
    types: tuple
    name: str = "robot"

    @property
    def joint_names(self) -> tuple:
        return tuple(self.names)

    @property
    def dof(self) -> int:
        return len(self.names)

    def joint_type_name(self, k: int) -> str:
        return self.types[k]


def _types(chain) -> list[str]:
    return [
        "prismatic" if t == "prismatic" else "revolute" for t in (chain.joint_type_name(k) for k in range(chain.dof))
    ]


def header(chain, signals=SIGNALS) -> list[str]:
    """The column names for ``chain`` (anything with ``joint_names``, ``dof`` and ``joint_type_name``) and the
    ``signals`` written, in the format's order."""
    types = _types(chain)
    out = [TIME]
    for s in SIGNALS:
        if s in signals:
            i = SIGNALS.index(s)
            out += [f"{name} {s} [{UNITS[types[k]][i]}]" for k, name in enumerate(chain.joint_names)]
    return out


def to_text(chain, time, q=None, qd=None, qdd=None, tau=None) -> str:
    """The CSV text of a record (signals that are None are left out)."""
    arrays = {"q": q, "qd": qd, "qdd": qdd, "tau": tau}
    time = np.asarray(time, dtype=np.float64).reshape(-1)
    given = [s for s in SIGNALS if arrays[s] is not None]
    cols = [time[:, None]]
    for s in given:
        a = np.asarray(arrays[s], dtype=np.float64)
        if a.shape != (len(time), chain.dof):
            raise SoarobotError(f"joint CSV: {s} has shape {a.shape}, expected {(len(time), chain.dof)}")
        cols.append(a)
    data = np.hstack(cols)
    lines = [",".join(_quoted(h) for h in header(chain, given))]
    lines += [",".join(repr(float(v)) for v in row) for row in data]
    return "\n".join(lines) + "\n"


def _quoted(cell: str) -> str:
    if any(c in cell for c in ',"\n\r'):
        return '"' + cell.replace('"', '""') + '"'
    return cell


def write(path, chain, time, q=None, qd=None, qdd=None, tau=None) -> str:
    """Write :func:`to_text` to ``path`` (atomically) and return the path."""
    from .runs import atomic_open

    text = to_text(chain, time, q, qd, qdd, tau)
    with atomic_open(path) as f:
        f.write(text)
    return os.fspath(path)


def torque_at_samples(held: np.ndarray) -> np.ndarray:
    """The torque at the sample instants of a zero-order-hold record (module docstring)."""
    held = np.asarray(held, dtype=np.float64)
    return np.vstack([held[:1], 0.5 * (held[1:] + held[:-1])])


def _rows(path, where: str) -> list[tuple[int, list[str]]]:
    """(line number in the file, cells) of every row that is not blank or a comment."""
    try:
        size = os.path.getsize(path)
        if size > MAX_CSV_BYTES:
            raise SoarobotError(f"{where}: {size} bytes, more than the {MAX_CSV_BYTES >> 20} MiB limit")
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            out = []
            for row in reader:
                if row and not row[0].lstrip().startswith("#") and any(c.strip() for c in row):
                    out.append((reader.line_num, row))
            return out
    except OSError as e:
        raise SoarobotError(f"{where}: cannot be read: {e.strerror}") from None
    except UnicodeDecodeError:
        raise SoarobotError(f"{where}: not a UTF-8 text file") from None
    except csv.Error as e:
        raise SoarobotError(f"{where}: not a CSV file ({e})") from None


def _columns_new(head, chain, where) -> dict:
    """{(signal, joint index): column} of a header in this format."""
    names = list(chain.joint_names)
    types = _types(chain)
    found: dict = {}
    for c, cell in enumerate(head[1:], start=1):
        m = COLUMN.match(cell)
        if m is None:
            continue  # a column of something else (a temperature, a note): not ours to read
        joint, signal, unit = m["joint"], m["signal"], m["unit"].strip()
        if joint not in names:
            raise SoarobotError(
                f"{where} column {c + 1} {cell!r}: {chain.name!r} has no joint {joint!r} (its "
                f"joints: {', '.join(names)})"
            )
        k = names.index(joint)
        want = UNITS[types[k]][SIGNALS.index(signal)]
        if UNIT_ALIASES.get(unit, unit) != want:
            raise SoarobotError(
                f"{where} column {c + 1} {cell!r}: unit {unit!r}, expected {want!r} (SI units and radians)"
            )
        if (signal, k) in found:
            raise SoarobotError(f"{where} column {c + 1} {cell!r} appears more than once")
        found[(signal, k)] = c
    return found


def _columns_legacy(head, chain, where) -> tuple[dict, str, bool]:
    """({(signal, joint index): column}, kind, torque held) of an older header, or ({}, "", False)."""
    n, names = chain.dof, list(chain.joint_names)
    cells = head[1:]
    index = {h: c for c, h in enumerate(head)}
    twice = sorted({h for h in cells if cells.count(h) > 1})
    if any(re.fullmatch(r"(q|tau)[1-9][0-9]*", h) for h in cells):
        found = {(s, k): index[f"{s}{k + 1}"] for s in ("q", "tau") for k in range(n) if f"{s}{k + 1}" in index}
        kind, held = "identify's time, q1..qn, tau1..taun", False
        wanted = [f"{s}{k + 1}" for s in ("q", "tau") for k in range(n)]
    elif "q[0]" in index:
        tau = "tau_applied" if "tau_applied[0]" in index else "tau"
        found = {}
        for s, col in (("q", "q"), ("qd", "qd"), ("tau", tau)):
            for k in range(n):
                if f"{col}[{k}]" in index:
                    found[(s, k)] = index[f"{col}[{k}]"]
        kind, held = f"simulate's time, q[i], qd[i], {tau}[i]", True
        wanted = [f"{c}[{k}]" for c in ("q", "qd", tau) for k in range(n)]
    elif sorted(cells) == sorted(names):
        found = {("q", k): index[j] for k, j in enumerate(names)}
        kind, held, wanted = "a trajectory table's time, <joint names>", False, names
    else:
        return {}, "", False
    dup = [h for h in twice if h in wanted]
    if dup:
        raise SoarobotError(f"{where}: column(s) {dup} appear more than once")
    return found, kind, held


def read(path, chain, *, need=("q",), what: str = "CSV") -> JointTable:
    """Read the joint CSV ``path`` for ``chain`` (module docstring); the signals in ``need`` must be there for
    every joint. A file in an older layout is read with a one-line warning."""
    path = os.fspath(path)
    where = f"{what} {path}"
    rows = _rows(path, where)
    if not rows:
        raise SoarobotError(f"{where}: empty (no header, no data)")
    line, head = rows[0]
    head = [h.strip() for h in head]
    n, names = chain.dof, list(chain.joint_names)
    legacy, held = None, False
    if head and head[0] == TIME:
        found = _columns_new(head, chain, where)
    elif head and head[0] == "time":
        found, legacy, held = _columns_legacy(head, chain, where)
        if not legacy:
            raise SoarobotError(
                f"{where} line {line}: header {','.join(head[:4])}… is no joint CSV; the first "
                f"column is {TIME!r}, then e.g. {header(chain)[1]!r} (docs/command-line.md)"
            )
    else:
        raise SoarobotError(
            f"{where} line {line}: the first column is {head[0] if head else ''!r}, expected "
            f"{TIME!r}; columns e.g. {header(chain)[1]!r}, {header(chain)[-1]!r}"
        )
    signals = {}
    for s in SIGNALS:
        have = [k for k in range(n) if (s, k) in found]
        if have and len(have) < n or (not have and s in need):
            missing = [header(chain, (s,))[1 + k] for k in range(n) if (s, k) not in found]
            if legacy and legacy.startswith("identify"):
                missing = [f"{s}{k + 1}" for k in range(n) if (s, k) not in found]
            raise SoarobotError(f"{where}: missing column(s) {missing}")
        if have:
            signals[s] = [found[(s, k)] for k in range(n)]
    if legacy:
        warnings.warn(
            SoarobotWarning(
                f"{where}: an older header ({legacy}), read; the format is now {TIME!r}, "
                f"{header(chain)[1]!r}, … (docs/command-line.md)"
            ),
            stacklevel=2,
        )
    data_rows = rows[1:]
    cols = [0] + [c for s in SIGNALS if s in signals for c in signals[s]]
    heads = [head[c] for c in cols]
    bounds = [MAX_ABS["t"]] + [MAX_ABS[s] for s in SIGNALS if s in signals for _ in range(n)]
    data = np.empty((len(data_rows), len(cols)))
    for i, (ln, row) in enumerate(data_rows):
        for j, c in enumerate(cols):
            data[i, j] = _value(row[c] if c < len(row) else None, where, ln, c, heads[j], bounds[j])
    lines = np.array([ln for ln, _ in data_rows], dtype=np.int64)
    t = data[:, 0]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        r = int(bad[0]) + 1
        raise SoarobotError(
            f"{where} row {lines[r]} column 1 {heads[0]!r}: time {float(t[r])!r} s is not after the "
            f"previous row's {float(t[r - 1])!r} s (time must increase strictly)"
        )
    out, j = {}, 1
    for s in SIGNALS:
        if s in signals:
            out[s] = data[:, j : j + n]
            j += n
    if held and "tau" in out:
        out["tau"] = torque_at_samples(out["tau"])
    return JointTable(t, out.get("q"), out.get("qd"), out.get("qdd"), out.get("tau"), tuple(names), path, lines, legacy)


def _value(cell, where: str, line: int, c: int, column: str, bound: float) -> float:
    at = f"{where} row {line} column {c + 1} {column!r}"
    if cell is None:
        raise SoarobotError(f"{at}: missing (the row is shorter than the header)")
    text = cell.strip()
    if len(text) > MAX_FIELD_CHARS or "_" in text:
        shown = text[:20] + "…" if len(text) > 20 else text
        raise SoarobotError(f"{at}: {shown!r} is not a number")
    try:
        x = float(text)
    except ValueError:
        raise SoarobotError(f"{at}: {text!r} is not a number") from None
    if not math.isfinite(x):
        raise SoarobotError(f"{at}: {text!r} is not a finite number")
    if abs(x) > bound:
        raise SoarobotError(f"{at}: {x:g} is beyond ±{bound:g} (SI units and radians?)")
    return x
