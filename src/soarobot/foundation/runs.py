"""Run folders: where a simulation or a study leaves everything needed to find, trust and replay it.

A run folder holds

- ``config.json``   the resolved configuration (every default filled in), enough to rerun it;
- ``results.npz``   the time series (``results.csv`` too on request), ``metrics.json`` the scores;
- ``figures/``      PNG figures;
- ``run.json``      the manifest: what kind of run, when, the command line, the model files with their
                    SHA-256, the package versions and the machine, the status, and every file written.

Nothing is overwritten silently: :func:`open_run` refuses a folder that already holds anything unless
``force`` is given, and then removes only the files the previous run's manifest lists. Every file is
written atomically (a temporary file in the same folder renamed over the target), so an interrupted run
never leaves a half-written file behind; the manifest is written last, and its ``status`` says whether
the run completed.

Python use::

    from soarobot.foundation import runs
    with runs.open_run(runs.default_run_dir("simulate"), kind="simulate", force=False) as run:
        run.write_json("config.json", config)
        run.write_arrays("results.npz", {"time": t, "q": q}, csv=True)
        run.write_json("metrics.json", metrics)
        run.write_figure("figures/tracking.png", fig)
        run.record_model_files([mjcf_path])
    folder = runs.read_run(run.path)        # RunFolder: .config, .metrics, .manifest, .arrays()
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import platform
import sys
import tempfile
import time
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

from .errors import SoarobotError, one_line

MANIFEST = "run.json"
RUN_FILES = (MANIFEST, "config.json", "results.npz", "metrics.json")
DEFAULT_PARENT = "runs"
# Distributions whose versions decide a run's numbers (MuJoCo's differ across versions and CPUs).
PACKAGES = ("soarobot", "numpy", "numba", "llvmlite", "pin", "mujoco", "matplotlib", "imageio", "imageio-ffmpeg")


# ---------------------------------------------------------------------------------------------------------
# atomic writes
# ---------------------------------------------------------------------------------------------------------
# Ctrl-C raises KeyboardInterrupt wherever the interpreter is, also inside a destructor, which swallows it
# ("Exception ignored in ...": seen when it lands while numba compiles). The command line therefore records
# the interrupt too, and long jobs call raise_if_interrupted between their steps, so none is lost.
_interrupted = [False]
_deferred = [0]  # > 0 while a cleanup that must not be cut short runs (see interrupts_deferred)
SIGNALS = ("SIGINT", "SIGTERM")  # both end a command the same way: cleanly, exit 130


def on_interrupt(signum, frame) -> None:
    """SIGINT/SIGTERM handler of the command line: remember the interrupt, then raise KeyboardInterrupt,
    except while a cleanup runs (:func:`interrupts_deferred`), which a second Ctrl-C must not cut short."""
    _interrupted[0] = True
    if not _deferred[0]:
        raise KeyboardInterrupt


def install_interrupt_handlers() -> dict:
    """Route SIGINT and SIGTERM to :func:`on_interrupt` (main thread only); returns the previous handlers."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return {}
    return {s: signal.signal(s, on_interrupt) for s in (getattr(signal, n) for n in SIGNALS)}


def ignore_interrupts() -> None:
    """Ignore SIGINT and SIGTERM from now on (main thread only): for a process whose exit status is set."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        for name in SIGNALS:
            signal.signal(getattr(signal, name), signal.SIG_IGN)


def restore_interrupt_handlers(previous: dict) -> None:
    """Put back the signal handlers ``previous`` ({signal: handler}, as saved when they were replaced)."""
    import signal

    for s, handler in previous.items():
        signal.signal(s, handler)


@contextlib.contextmanager
def interrupts_deferred():
    """A block that interrupts do not cut short: they are recorded (and raised afterwards by
    :func:`raise_if_interrupted`), so stopping the workers and removing temporary files always completes."""
    _deferred[0] += 1
    try:
        yield
    finally:
        _deferred[0] -= 1


def clear_interrupt() -> None:
    """Forget a recorded interrupt (when the command that saw it has ended)."""
    _interrupted[0] = False


def interrupted() -> bool:
    """Whether an interrupt arrived since the last :func:`clear_interrupt`."""
    return _interrupted[0]


def raise_if_interrupted() -> None:
    """Raise KeyboardInterrupt if an interrupt arrived that something swallowed."""
    if _interrupted[0]:
        raise KeyboardInterrupt


@contextlib.contextmanager
def atomic_path(path, suffix: str = ".tmp"):
    """A temporary file's path next to ``path`` (its name ends in ``suffix``, e.g. ".mp4" for a writer that
    goes by the extension), for something to write; on a clean exit it is renamed over ``path``, on an
    exception deleted, ``path`` left as it was. An OSError (a full disk) becomes a SoarobotError naming
    ``path``."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    try:
        fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=suffix, dir=folder)
        os.close(fd)
    except OSError as e:
        raise SoarobotError(f"cannot write {path}: {e.strerror}") from None
    try:
        try:
            yield tmp
            os.chmod(tmp, 0o644)
            os.replace(tmp, path)
        except OSError as e:  # a full disk, a quota: say which file could not be written
            raise SoarobotError(f"cannot write {path}: {e.strerror or e}") from None
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_open(path, mode: str = "w"):
    """Open a temporary file next to ``path`` for writing (:func:`atomic_path`); on a clean exit it is
    flushed to disk and renamed over ``path``, on an exception it is deleted and ``path`` is left as it
    was. ``mode`` is "w" or "wb"."""
    if mode not in ("w", "wb"):
        raise SoarobotError(f"atomic_open writes only, mode 'w' or 'wb', got {mode!r}")
    with atomic_path(path) as tmp:
        with open(tmp, mode, **({"encoding": "utf-8"} if mode == "w" else {})) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())


def is_temporary(name: str) -> bool:
    """Whether ``name`` is one of :func:`atomic_open`'s temporary files (left behind only by SIGKILL)."""
    return name.startswith(".") and name.endswith(".tmp")


def remove_temporary_files(folder) -> list[Path]:
    """Delete :func:`atomic_open`'s leftover temporary files under ``folder``; returns what was removed."""
    removed = []
    for p in Path(folder).rglob(".*.tmp"):
        if p.is_file() and is_temporary(p.name):
            p.unlink()
            removed.append(p)
    return removed


def write_atomic(path, text: str) -> str:
    """Write ``text`` to ``path`` through a temporary file in the same folder (:func:`atomic_open`), so that a
    reader never sees a half-written file and a failed write leaves the old one in place; returns the path."""
    with atomic_open(path) as f:
        f.write(text)
    return os.fspath(path)


def write_json(path, obj) -> str:
    """Write ``obj`` as indented JSON to ``path`` atomically; returns the path."""
    with atomic_open(path) as f:
        json.dump(obj, f, indent=2, allow_nan=True, default=_jsonable)
        f.write("\n")
    return os.fspath(path)


def _jsonable(x):
    """numpy scalars and arrays, and paths, as JSON values."""
    if hasattr(x, "tolist"):
        return x.tolist()
    if isinstance(x, os.PathLike):
        return os.fspath(x)
    raise TypeError(f"{type(x).__name__} is not JSON serialisable")


# ---------------------------------------------------------------------------------------------------------
# provenance: file hashes, versions, machine
# ---------------------------------------------------------------------------------------------------------
def file_sha256(path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError as e:
        raise SoarobotError(f"cannot read model file {os.fspath(path)}: {e.strerror}") from None
    return h.hexdigest()


def model_file_record(path) -> dict:
    """``{"path": absolute path, "sha256": ..., "bytes": ...}`` for one model file."""
    p = os.path.abspath(os.fspath(path))
    return {"path": p, "sha256": file_sha256(p), "bytes": os.path.getsize(p)}


def package_versions(names=PACKAGES) -> dict:
    """Installed version of each distribution in ``names`` (None if it is not installed), and Python's."""
    return dict(_versions(tuple(names)))


@functools.lru_cache(maxsize=None)
def _versions(names: tuple) -> tuple:
    """:func:`package_versions`, read once per process: reading the installed metadata is slow
    (docs/performance.md, "Caches kept in a process") and the installed versions do not change under it."""
    out = {"python": platform.python_version()}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return tuple(out.items())


def machine() -> dict:
    """The machine a run ran on: OS, architecture, CPU model, logical cores and whether the CPU has
    AVX-512 (MuJoCo's results can differ in the last digits between CPUs with and without it)."""
    info = {
        "system": platform.system(),
        "release": platform.release(),
        "platform": platform.platform(),
        "architecture": platform.machine(),
        "cpu": platform.processor() or None,
        "cores": os.cpu_count(),
        "avx512": None,
    }
    with contextlib.suppress(OSError):
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            text = f.read()
        for line in text.splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and not info["cpu"]:
                info["cpu"] = value.strip()
            if key.strip() == "flags":
                info["avx512"] = "avx512f" in value.split()
                break
    return info


# ---------------------------------------------------------------------------------------------------------
# folders
# ---------------------------------------------------------------------------------------------------------
def default_run_dir(label: str, parent=DEFAULT_PARENT, now: float | None = None) -> Path:
    """A new folder name ``parent/label-YYYYMMDD-HHMMSS`` (local time), with ``-2``, ``-3``… appended if that
    name is taken, so two runs started in the same second do not collide."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(now))
    base = Path(parent) / f"{label}-{stamp}"
    path, k = base, 1
    while path.exists():
        k += 1
        path = base.with_name(f"{base.name}-{k}")
    return path


def new_run_dir(label: str, parent=DEFAULT_PARENT, now: float | None = None) -> Path:
    """A folder named as by :func:`default_run_dir`, created here: ``mkdir`` fails if another process made
    the same name first, and then the next suffix is tried, so runs started at the same moment never share
    a folder."""
    try:
        Path(parent).mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise SoarobotError(f"cannot create {parent}: {e.strerror}") from None
    while True:
        path = default_run_dir(label, parent, now)
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue
        except OSError as e:
            raise SoarobotError(f"cannot create run folder {path}: {e.strerror}") from None


def check_run_dir(path, force: bool = False) -> Path:
    """Refuse ``path`` if it is a file, or a folder that holds anything, unless ``force`` (then only a file is
    refused). Called before a long run starts, so that the refusal comes before the work."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise SoarobotError(f"output {path} exists and is not a folder")
    held = sorted(p.name for p in path.iterdir() if p.name != LOCK) if path.is_dir() else []
    if held and not force:
        shown = ", ".join(held[:4]) + (", …" if len(held) > 4 else "")
        what = "already holds a run" if set(held) & set(RUN_FILES) else "is not empty"
        raise SoarobotError(
            f"{path} {what} ({shown}); choose another folder, omit --out for a new timestamped "
            "one, or pass --force to overwrite it"
        )
    return path


LOCK = ".soarobot.lock"  # in a folder being written: held (flock) by the process writing it


@contextlib.contextmanager
def folder_lock(folder, what: str = "soarobot"):
    """Hold an exclusive lock on ``folder`` (an ``fcntl.flock`` on ``folder/.soarobot.lock``, which then holds
    this process's id) for the block; a second writer is refused at once with a SoarobotError naming the
    holder's process id. The kernel drops the lock when the process ends, however it ends, so the lock of a
    dead holder is simply taken over. Without fcntl (Windows) no lock is taken."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    path = Path(folder) / LOCK
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
    except OSError as e:
        raise SoarobotError(f"cannot lock {folder}: {path}: {e.strerror}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
            pid = f"process {holder}" if holder.isdigit() else "another process"
            raise SoarobotError(
                f"{folder} is being written by another {what} ({pid} holds {path}); wait for it "
                "to finish or choose another folder"
            ) from None
        with contextlib.suppress(OSError):  # the holder's id, for the message above
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)


def _remove_previous(path: Path) -> None:
    """With --force: delete the files an earlier run listed in its manifest (and the manifest), so no stale
    result (an old CSV, an old figure) survives next to the new run. Files it did not write are kept."""
    mpath = path / MANIFEST
    if not mpath.is_file():
        return
    try:
        with open(mpath, encoding="utf-8") as f:
            files = json.load(f).get("files", [])
    except (OSError, ValueError):
        files = []
    root = path.resolve()
    for rel in files:
        p = (path / rel).resolve()
        if root in p.parents and p.is_file():
            p.unlink()
    mpath.unlink()
    figs = path / "figures"
    if figs.is_dir() and not any(figs.iterdir()):
        figs.rmdir()


@dataclass
class RunWriter:
    """An open run folder (see :func:`open_run`). Every ``write_*`` is atomic and records the file."""

    path: Path
    kind: str
    command: list | None = None
    files: list = field(default_factory=list)
    hashes: dict = field(default_factory=dict)  # file -> SHA-256 of what was written
    models: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)
    status: str = "complete"
    started: float = field(default_factory=time.time)

    def file(self, rel) -> Path:
        """The absolute path of ``rel`` inside the run folder, its parent folders created, recorded."""
        rel = Path(rel)
        if rel.is_absolute() or ".." in rel.parts:
            raise SoarobotError(f"run file {rel} must be a relative path inside the run folder")
        p = self.path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        if rel.as_posix() not in self.files:
            self.files.append(rel.as_posix())
        return p

    def _written(self, rel, p: Path) -> Path:
        self.hashes[Path(rel).as_posix()] = file_sha256(p)
        return p

    def write_json(self, rel, obj) -> Path:
        p = self.file(rel)
        write_json(p, obj)
        return self._written(rel, p)

    def write_text(self, rel, text: str) -> Path:
        p = self.file(rel)
        write_atomic(p, text)
        return self._written(rel, p)

    def write_arrays(self, rel, arrays: dict, csv: bool = False) -> Path:
        """``arrays`` (name -> array, first axis = sample) as ``.npz``; with ``csv`` also a CSV of the same name
        with one row per sample (see :func:`arrays_to_csv`). Uncompressed: a run's time series are doubles
        that deflate by only a quarter, at ten times the cost of writing them (0.17 s against 0.016 s for
        10 s at 1 kHz)."""
        import numpy as np

        p = self.file(rel)
        with atomic_open(p, "wb") as f:
            np.savez(f, **arrays)
        if csv:
            self.write_text(Path(rel).with_suffix(".csv"), arrays_to_csv(arrays))
        return self._written(rel, p)

    def write_figure(self, rel, fig, dpi: int = 120) -> Path:
        """A matplotlib figure as PNG (or the format of ``rel``'s suffix)."""
        p = self.file(rel)
        with atomic_open(p, "wb") as f:
            fig.savefig(f, format=p.suffix.lstrip(".") or "png", dpi=dpi, bbox_inches="tight")
        return self._written(rel, p)

    def record_model_files(self, paths) -> None:
        """Record the SHA-256 of each model file (URDF, MJCF, parameter file) the run used."""
        for path in paths:
            if path is not None and os.path.abspath(os.fspath(path)) not in {m["path"] for m in self.models}:
                self.models.append(model_file_record(path))

    def manifest(self, status: str) -> dict:
        return {
            "kind": self.kind,
            "status": status,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(self.started)),
            "wall_time_s": round(time.time() - self.started, 3),
            "command": self.command,
            "cwd": os.getcwd(),
            "model_files": self.models,
            "versions": package_versions(),
            "machine": machine(),
            **self.extra,
            "files": sorted(self.files),
            "sha256": dict(sorted(self.hashes.items())),
        }

    def finish(self, status: str | None = None) -> Path:
        """Write the manifest ``run.json`` with ``status`` (default: :attr:`status`, "complete" unless the
        caller set it, e.g. to "diverged: …" for a partial run). It is written last, so a manifest that says
        "complete" marks a whole run."""
        p = self.path / MANIFEST
        write_json(p, self.manifest(self.status if status is None else status))
        return p


@contextlib.contextmanager
def open_run(path, kind: str, force: bool = False, command=None):
    """Create the run folder ``path`` (refused if it holds anything, unless ``force``) and yield a
    :class:`RunWriter`. On leaving the block the manifest is written with the writer's ``status``
    ("complete" unless set), or with "failed: <error>" if the block raised (the error still propagates). ``command`` defaults to sys.argv."""
    path = check_run_dir(path, force)
    if force and path.is_dir():
        _remove_previous(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise SoarobotError(f"cannot create run folder {path}: {e.strerror}") from None
    run = RunWriter(path=path, kind=kind, command=list(sys.argv) if command is None else list(command))
    try:
        yield run
    except BaseException as e:
        run.finish(f"failed: {type(e).__name__}: {e}" if str(e) else f"failed: {type(e).__name__}")
        raise
    run.finish()


def seal(folder, rel: str, obj) -> None:
    """Write ``obj`` as JSON to file ``rel`` of a finished run folder after its manifest (a study's
    done.json, the mark that the run finished), the manifest first extended with that file's SHA-256 so
    that reading the run back verifies it as it verifies the others. Cut short between the two, the folder
    lacks the file, as a run that did not finish does."""
    text = json.dumps(obj, indent=2, allow_nan=True, default=_jsonable) + "\n"
    path = Path(folder) / MANIFEST
    manifest = read_json(path)
    manifest["files"] = sorted(set(manifest.get("files", [])) | {rel})
    hashes = {**manifest.get("sha256", {}), rel: hashlib.sha256(text.encode()).hexdigest()}
    manifest["sha256"] = dict(sorted(hashes.items()))
    write_json(path, manifest)
    with atomic_open(Path(folder) / rel) as f:
        f.write(text)


def arrays_to_csv(arrays: dict) -> str:
    """One row per sample; an array of shape (N, a, b, …) becomes columns ``name[i,j,…]``; arrays whose first
    axis is not the sample count (per-run values such as true masses) are left out of the CSV."""
    import numpy as np

    if not arrays:
        return ""
    N = max(len(np.atleast_1d(a)) for a in arrays.values())
    cols, heads = [], []
    for name, a in arrays.items():
        a = np.asarray(a)
        if a.ndim == 0 or a.shape[0] != N:
            continue
        flat = a.reshape(N, -1).astype(np.float64)
        if a.ndim == 1:
            heads.append(name)
        else:
            heads.extend(f"{name}[{','.join(map(str, idx))}]" for idx in np.ndindex(*a.shape[1:]))
        cols.append(flat)
    lines = [",".join(heads)]
    lines.extend(",".join(repr(float(v)) for v in row) for row in np.hstack(cols))
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------------------------
# A run folder's files are checked before anything in them is used: the JSON files must be objects of the
# documented types, results.npz a zip of plain arrays (no pickles) whose members' sizes are read from the
# zip headers before anything is decompressed, and the arrays must have the shapes of one run (see
# check_record). Members stored uncompressed (as soarobot writes them) can only be as large as the file;
# compressed ones may inflate to MAX_INFLATED_BYTES in all. So reading a results.npz never takes more
# memory than its size on disk plus that (a 2.5 MB zip bomb cannot take gigabytes).
MAX_INFLATED_BYTES = 256 << 20
MAX_JSON_BYTES = 64 << 20  # 64 MiB: the largest config.json, metrics.json, run.json or done.json
MAX_NPZ_MEMBERS = 64


def read_json(path, what: str | None = None, kind=dict):
    """A JSON file of at most MAX_JSON_BYTES whose top level is a ``kind``, or a SoarobotError naming it."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_JSON_BYTES:
            raise SoarobotError(f"{p} is {size} bytes, more than the {MAX_JSON_BYTES >> 20} MiB a run file may be")
        with open(p, "rb") as f:
            obj = json.loads(f.read().decode("utf-8"))
    except (OSError, ValueError, RecursionError) as e:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        raise SoarobotError(f"{p} could not be read: {one_line(e)}") from None
    if not isinstance(obj, kind):
        raise SoarobotError(
            f"{p} must hold a JSON {'object' if kind is dict else kind.__name__}, got {type(obj).__name__}"
        )
    return obj


def load_npz(path, max_inflated: int | None = None) -> dict:
    """The arrays of an .npz file, checked before loading: a zip of at most MAX_NPZ_MEMBERS .npy files whose
    uncompressed members together are no larger than the file and whose compressed members inflate to at
    most ``max_inflated`` bytes (default MAX_INFLATED_BYTES), each array's header consistent with its
    member's size; no pickled objects. Any damage (a truncated file, a bad header) is one SoarobotError
    naming the file."""
    import zipfile

    import numpy as np

    p = Path(path)
    limit = MAX_INFLATED_BYTES if max_inflated is None else max_inflated
    try:
        size = p.stat().st_size
        with zipfile.ZipFile(p) as z:
            infos = z.infolist()
            if len(infos) > MAX_NPZ_MEMBERS:
                raise SoarobotError(f"{p} holds {len(infos)} members, more than a run's {MAX_NPZ_MEMBERS}")
            stored = sum(i.file_size for i in infos if i.compress_type == zipfile.ZIP_STORED)
            inflated = sum(i.file_size for i in infos if i.compress_type != zipfile.ZIP_STORED)
            if stored > size:
                raise SoarobotError(f"{p}: its zip headers claim {stored} bytes of data in a {size}-byte file")
            if inflated > limit:
                raise SoarobotError(
                    f"{p} would inflate to {inflated} bytes, more than the {limit}-byte limit "
                    "for compressed members (a zip bomb?)"
                )
            out = {}
            for info in infos:
                if not info.filename.endswith(".npy") or "/" in info.filename:
                    raise SoarobotError(f"{p}: member {info.filename!r} is not an array")
                with z.open(info) as f:
                    # the header's shape is checked against the member size before the data is read
                    fmt = np.lib.format
                    major, _ = fmt.read_magic(f)
                    shape, _, dtype = (fmt.read_array_header_1_0 if major == 1 else fmt.read_array_header_2_0)(f)
                    if dtype.hasobject:
                        raise SoarobotError(f"{p}: array {info.filename[:-4]!r} holds Python objects")
                    if int(np.prod(shape, dtype=np.int64)) * dtype.itemsize > info.file_size:
                        raise SoarobotError(f"{p}: array {info.filename[:-4]!r} is shorter than its header says")
                with z.open(info) as f:
                    out[info.filename[:-4]] = np.lib.format.read_array(f, allow_pickle=False)
            return out
    except SoarobotError:
        raise
    except (
        OSError,
        ValueError,
        EOFError,
        KeyError,
        zipfile.BadZipFile,
        zipfile.LargeZipFile,
        TypeError,
        SyntaxError,
        NotImplementedError,
        OverflowError,
        MemoryError,
    ) as e:
        raise SoarobotError(
            f"{p} could not be read (damaged or not an .npz file): {type(e).__name__}: {one_line(e)}"
        ) from None


# The result arrays of one run and their shapes: N samples, n joints, L links with a mass (any sizes).
RECORD_SHAPES = {
    "time": ("N",),
    "q": ("N", "n"),
    "qd": ("N", "n"),
    "q_des": ("N", "n"),
    "qd_des": ("N", "n"),
    "qdd_des": ("N", "n"),
    "tau_demand": ("N", "n"),
    "tau": ("N", "n"),
    "tau_applied": ("N", "n"),
    "saturated": ("N", "n"),
    "phi_hat": ("N", "L"),
    "tip_des": ("N", 4, 4),
    "tip": ("N", 4, 4),
    "true_masses": ("L",),
    "initial_masses": ("L",),
}


def check_record(arrays: dict, where, required=("time", "q")) -> dict:
    """Refuse arrays that are not the record of one run: each known array numeric (``saturated`` boolean)
    with the shape in RECORD_SHAPES (the same N, n and L throughout), ``time`` finite and increasing, at
    least one sample, and every name in ``required`` present. Unknown arrays are refused too."""
    import numpy as np

    unknown = sorted(set(arrays) - set(RECORD_SHAPES))
    if unknown:
        raise SoarobotError(f"{where} holds arrays a run does not record: {', '.join(unknown)}")
    missing = [k for k in required if k not in arrays]
    if missing:
        raise SoarobotError(f"{where} lacks {', '.join(missing)}; it is not a simulation run")
    sizes: dict = {}
    for name, a in arrays.items():
        kinds = "b" if name == "saturated" else "biuf"
        if a.dtype.kind not in kinds:
            raise SoarobotError(
                f"{where}: {name} must be {'booleans' if kinds == 'b' else 'real numbers'}, got dtype {a.dtype}"
            )
        shape = RECORD_SHAPES[name]
        if a.ndim != len(shape):
            raise SoarobotError(f"{where}: {name} must have {len(shape)} dimensions, got shape {a.shape}")
        for dim, want in zip(a.shape, shape):
            if isinstance(want, int):
                if dim != want:
                    raise SoarobotError(f"{where}: {name} must have shape {shape}, got {a.shape}")
            elif sizes.setdefault(want, dim) != dim:
                raise SoarobotError(
                    f"{where}: {name} has shape {a.shape}, but other arrays have {want} = {sizes[want]}"
                )
    t = arrays.get("time")
    if t is not None:
        if len(t) < 1 or not np.isfinite(t).all() or (len(t) > 1 and not (np.diff(t) > 0).all()):
            raise SoarobotError(f"{where}: time must be at least one finite, increasing sample")
    return arrays


@dataclass
class RunFolder:
    """A run folder read back and checked: its ``config``, ``metrics`` and ``manifest`` ({} when a file is
    missing), each a JSON object."""

    path: Path
    config: dict
    metrics: dict
    manifest: dict

    def arrays(self, name: str = "results.npz", required=("time", "q")) -> dict:
        """The arrays of ``results.npz``, checked (:func:`load_npz`, :func:`check_record`)."""
        p = self.path / name
        if not p.is_file():
            raise SoarobotError(f"run folder {self.path} holds no {name}")
        return check_record(load_npz(p), p, required)

    def changed_model_files(self) -> list[str]:
        """Model files recorded in the manifest whose content now differs from the run's (or are gone)."""
        out = []
        for m in self.manifest.get("model_files", []):
            p = m.get("path")
            if not p or not os.path.isfile(p) or file_sha256(p) != m.get("sha256"):
                out.append(p)
        return out

    def problem(self) -> str | None:
        """Why this run cannot be trusted as finished, or None: its manifest must say it completed (or
        diverged, a finished outcome), every file it lists must exist with the SHA-256 it records, and the
        model files must be unchanged."""
        status = self.manifest.get("status")
        if not self.manifest:
            return "it has no run.json"
        if not isinstance(status, str) or not (status == "complete" or status.startswith("diverged")):
            return f"run.json says {status!r}"
        hashes = self.manifest.get("sha256")
        if not isinstance(hashes, dict) or not hashes:
            return "run.json records no file hashes"
        unlisted = sorted(set(RUN_FILES[1:]) - set(hashes))
        if unlisted:
            return f"run.json does not list {unlisted[0]}"
        for rel, sha in sorted(hashes.items()):
            f = self.path / rel
            if not isinstance(rel, str) or ".." in Path(rel).parts or Path(rel).is_absolute():
                return f"run.json lists a file outside the run folder: {rel!r}"
            if not f.is_file():
                return f"{rel} is missing"
            if file_sha256(f) != sha:
                return f"{rel} differs from what the run wrote (SHA-256)"
        changed = self.changed_model_files()
        if changed:
            return f"model file {changed[0]} changed since the run"
        return None


def _check_types(where, obj: dict, types: dict) -> None:
    for key, kind in types.items():
        if key in obj and obj[key] is not None and not isinstance(obj[key], kind):
            names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
            raise SoarobotError(f"{where}: {key} must be a {names}, got {type(obj[key]).__name__}")


def read_run(path) -> RunFolder:
    """Read a run folder's JSON files, checked; refuse a path that is not a run folder. The arrays are read
    by :meth:`RunFolder.arrays`."""
    path = Path(path)
    if not path.is_dir():
        raise SoarobotError(f"run folder {path} does not exist")
    if not (path / "results.npz").is_file():
        raise SoarobotError(f"{path} is not a run folder (no results.npz)")

    def load(name):
        p = path / name
        return read_json(p) if p.is_file() else {}

    run = RunFolder(path=path, config=load("config.json"), metrics=load("metrics.json"), manifest=load(MANIFEST))
    _check_types(
        path / "config.json",
        run.config,
        {"robot": str, "plant": dict, "diverged": str, "joint_names": list, "warnings": list},
    )
    names = run.config.get("joint_names")
    if names is not None and not all(isinstance(n, str) for n in names):
        raise SoarobotError(f"{path / 'config.json'}: joint_names must be a list of names")
    _check_types(
        path / MANIFEST, run.manifest, {"status": str, "cwd": str, "files": list, "model_files": list, "sha256": dict}
    )
    for m in run.manifest.get("model_files", []):
        if not isinstance(m, dict) or not isinstance(m.get("path"), str) or not isinstance(m.get("sha256"), str):
            raise SoarobotError(f"{path / MANIFEST}: each model_files entry must have a path and a sha256")
    plant = run.config.get("plant") or {}
    _check_types(path / "config.json", plant, {"mjcf": str, "robot": str})
    return run
