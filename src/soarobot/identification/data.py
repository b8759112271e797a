"""Identification data: recorded (time, q, τ), from the MuJoCo plant or a CSV, and q̇, q̈ from q by a zero-phase
filter.

Filter: a second-order Butterworth low-pass (bilinear transform with pre-warping), run forward then backward
(zero phase, the magnitude squared: −6 dB at the cutoff), with the signal extended at both ends by its point
reflection over ``pad`` samples so that the ends do not ring. q is filtered, then differentiated twice by
central differences; τ goes through the same filter so that the torque and the motion are delayed alike (by
nothing) and smoothed alike (Gautier's parallel filtering). The first and last ``trim`` samples are dropped.
The default cutoff is DEFAULT_CUTOFF, 10 Hz: twenty times the default excitation's highest harmonic (0.5 Hz), since
Coulomb friction makes the acceleration jump where a joint reverses, and a cutoff close to the harmonics (2 Hz
was tried: 5.6 % validation error on joint 1 against 2.8 % at 10 Hz) smears those jumps.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..foundation.errors import SoarobotError

DEFAULT_CUTOFF = 10.0  # Hz
MIN_SAMPLES = 200


@dataclass
class Record:
    """Samples of one run: ``time`` (N), ``q`` and ``tau`` (N × n); ``qd``, ``qdd`` after :func:`prepare`;
    ``saturated`` (N × n flags: the torque was clipped at the effort limit) from a plant run."""

    time: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    saturated: np.ndarray | None = None

    @property
    def dt(self) -> float:
        return float(np.median(np.diff(self.time)))


def butterworth2(cutoff: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of the second-order Butterworth low-pass at ``cutoff`` Hz for sample period ``dt`` (scipy's
    ``butter``: the bilinear transform with the cutoff pre-warped)."""
    from scipy import signal

    nyquist = 0.5 / dt
    if not 0 < cutoff < nyquist:
        raise SoarobotError(f"filter cutoff must be between 0 and the Nyquist frequency {nyquist:g} Hz, got {cutoff}")
    b, a = signal.butter(2, cutoff, btype="low", fs=1.0 / dt)
    return np.asarray(b, dtype=np.float64), np.asarray(a, dtype=np.float64)


def filtfilt(x: np.ndarray, cutoff: float, dt: float, pad: int | None = None) -> np.ndarray:
    """Zero-phase forward-backward Butterworth (module docstring) of the columns of x: scipy's ``filtfilt`` with the
    signal extended by its point reflection (``padtype="odd"``) over ``pad`` samples, three time constants of the
    cutoff by default, each pass started from the steady state of its first sample."""
    from scipy import signal

    b, a = butterworth2(cutoff, dt)
    x = np.asarray(x, dtype=np.float64)
    pad = min(len(x) - 1, int(3 / (cutoff * dt)) if pad is None else pad)
    return signal.filtfilt(b, a, x, axis=0, padtype="odd", padlen=pad)


def prepare(rec: Record, cutoff: float = DEFAULT_CUTOFF, trim: int | None = None) -> Record:
    """q̇ and q̈ from q, and τ filtered alike (module docstring); the ends trimmed."""
    dt = rec.dt
    qf = filtfilt(rec.q, cutoff, dt)
    qd = np.gradient(qf, rec.time, axis=0)
    qdd = np.gradient(qd, rec.time, axis=0)
    tf = filtfilt(rec.tau, cutoff, dt)
    trim = int(round(2 / (cutoff * dt))) if trim is None else trim
    if len(rec.time) - 2 * trim < MIN_SAMPLES:
        raise SoarobotError(
            f"too few samples: {len(rec.time)} leave {len(rec.time) - 2 * trim} after trimming the "
            f"filter's ends ({trim} at each), at least {MIN_SAMPLES} are needed"
        )
    s = slice(trim, len(rec.time) - trim)
    return Record(rec.time[s], qf[s], tf[s], qd[s], qdd[s])


def write_csv(rec: Record, path, chain) -> str:
    """The record as a joint CSV (:mod:`soarobot.foundation.jointcsv`): time, q, and q̇, q̈ where the record has them, τ."""
    from ..foundation.jointcsv import write

    return write(path, chain, rec.time, rec.q, rec.qd, rec.qdd, rec.tau)


def check_cutoff(cutoff: float, dt: float, samples: int, what: str = "--cutoff") -> float:
    """Refuse a filter cutoff that :func:`prepare` could not use on ``samples`` samples every ``dt`` s: not a
    finite number between 0 and the Nyquist frequency, or so low that trimming the filter's ends leaves fewer
    than MIN_SAMPLES. Checked before anything runs or is written."""
    nyquist = 0.5 / dt
    if isinstance(cutoff, bool) or not isinstance(cutoff, (int, float)) or not 0 < cutoff < nyquist:
        raise SoarobotError(
            f"{what} must be a number between 0 and the Nyquist frequency {nyquist:g} Hz, got {cutoff!r}"
        )
    trim = int(round(2 / (cutoff * dt)))
    if samples - 2 * trim < MIN_SAMPLES:
        raise SoarobotError(
            f"{what} {cutoff:g} Hz trims {trim} samples at each end of {samples}, leaving fewer "
            f"than the {MIN_SAMPLES} needed; raise it or record longer"
        )
    return float(cutoff)


MIN_DT = 1e-6  # s, the shortest sample period


def read_csv(path, chain) -> Record:
    """A joint CSV (:mod:`soarobot.foundation.jointcsv`, or an older header with a one-line warning) with time, q and τ of
    every joint of ``chain``; q̇ and q̈ columns, if any, are not used (they come from q by the zero-phase filter,
    as for a plant run). Refused in one line naming the file, row and column: what :func:`soarobot.foundation.jointcsv.read`
    refuses, time unevenly spaced or steps shorter than MIN_DT, a torque that is zero throughout, fewer than
    MIN_SAMPLES samples."""
    from ..foundation.jointcsv import read

    table = read(path, chain, need=("q", "tau"), what="CSV")
    where = f"CSV {os.fspath(path)}"
    if len(table.time) < MIN_SAMPLES:
        raise SoarobotError(f"{where}: {len(table.time)} samples, at least {MIN_SAMPLES} are needed")
    _check_time(table.time, table.rows, where)
    still = [chain.joint_names[k] for k in range(chain.dof) if not table.tau[:, k].any()]
    if still:
        raise SoarobotError(f"{where}: the torque of joint(s) {still} is zero throughout; nothing can be identified")
    return Record(table.time, table.q, table.tau)


def record_from_run(folder, chain) -> Record:
    """The record of a ``soarobot simulate`` run folder (its results.npz, every file checked first): time, the
    plant's q, and the torque it applied at the sample instants (:func:`soarobot.foundation.jointcsv.torque_at_samples`).
    The run's joints must be ``chain``'s."""
    from ..foundation.jointcsv import torque_at_samples
    from ..simulation.simulator import SimulationResult

    where = f"run folder {os.fspath(folder)}"
    res = SimulationResult.load(folder)
    joints = res.config.get("joint_names")
    if joints is not None and list(joints) != list(chain.joint_names):
        raise SoarobotError(
            f"{where}: its robot has joints {list(joints)}, {chain.name!r} has "
            f"{list(chain.joint_names)}; pass the run's robot with --robot"
        )
    if res.diverged:
        raise SoarobotError(f"{where}: the run diverged ({res.diverged}); its record is no measurement")
    if len(res.time) < MIN_SAMPLES:
        raise SoarobotError(f"{where}: {len(res.time)} samples, at least {MIN_SAMPLES} are needed")
    return Record(np.array(res.time), np.array(res.q), torque_at_samples(res.tau_applied))


def _check_time(t: np.ndarray, rows: np.ndarray, where: str) -> None:
    """Time steps (time already increases strictly) at least MIN_DT and even."""
    dts = np.diff(t)
    if dts.min() < MIN_DT:
        i = int(np.argmin(dts))
        raise SoarobotError(
            f"{where} row {rows[i + 1]} column 1: a time step of {dts[i]:g} s, shorter than {MIN_DT:g} s"
        )
    if dts.max() > 1.5 * np.median(dts):
        i = int(np.argmax(dts))
        raise SoarobotError(
            f"{where} row {rows[i + 1]} column 1: a gap of {dts[i]:g} s in time; the filter needs evenly spaced samples"
        )
