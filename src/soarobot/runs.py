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

    from soarobot import runs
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

from .errors import SoarobotError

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


def on_interrupt(signum, frame) -> None:
    """SIGINT handler of the command line: remember the interrupt, then raise it as usual."""
    _interrupted[0] = True
    raise KeyboardInterrupt


def clear_interrupt() -> None:
    """Forget a recorded interrupt (when the command that saw it has ended)."""
    _interrupted[0] = False


def raise_if_interrupted() -> None:
    """Raise KeyboardInterrupt if an interrupt arrived that something swallowed."""
    if _interrupted[0]:
        raise KeyboardInterrupt


@contextlib.contextmanager
def atomic_open(path, mode: str = "w"):
    """Open a temporary file next to ``path`` for writing; on a clean exit it is flushed to disk and renamed
    over ``path``, on an exception it is deleted and ``path`` is left as it was. ``mode`` is "w" or "wb"."""
    if mode not in ("w", "wb"):
        raise SoarobotError(f"atomic_open writes only, mode 'w' or 'wb', got {mode!r}")
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    try:
        fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=folder)
    except OSError as e:
        raise SoarobotError(f"cannot write {path}: {e.strerror}") from None
    try:
        with os.fdopen(fd, mode, **({"encoding": "utf-8"} if mode == "w" else {})) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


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
    out = {"python": platform.python_version()}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def machine() -> dict:
    """The machine a run ran on: OS, architecture, CPU model, logical cores and whether the CPU has
    AVX-512 (MuJoCo's results can differ in the last digits between CPUs with and without it)."""
    info = {"system": platform.system(), "release": platform.release(), "platform": platform.platform(),
            "architecture": platform.machine(), "cpu": platform.processor() or None, "cores": os.cpu_count(),
            "avx512": None}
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


def check_run_dir(path, force: bool = False) -> Path:
    """Refuse ``path`` if it is a file, or a folder that holds anything, unless ``force`` (then only a file is
    refused). Called before a long run starts, so that the refusal comes before the work."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise SoarobotError(f"output {path} exists and is not a folder")
    if path.is_dir() and not force and any(path.iterdir()):
        held = sorted(p.name for p in path.iterdir())
        shown = ", ".join(held[:4]) + (", …" if len(held) > 4 else "")
        what = "already holds a run" if set(held) & set(RUN_FILES) else "is not empty"
        raise SoarobotError(f"{path} {what} ({shown}); choose another folder, omit --out for a new timestamped "
                            "one, or pass --force to overwrite it")
    return path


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

    def write_json(self, rel, obj) -> Path:
        p = self.file(rel)
        write_json(p, obj)
        return p

    def write_text(self, rel, text: str) -> Path:
        p = self.file(rel)
        with atomic_open(p) as f:
            f.write(text)
        return p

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
        return p

    def write_figure(self, rel, fig, dpi: int = 120) -> Path:
        """A matplotlib figure as PNG (or the format of ``rel``'s suffix)."""
        p = self.file(rel)
        with atomic_open(p, "wb") as f:
            fig.savefig(f, format=p.suffix.lstrip(".") or "png", dpi=dpi, bbox_inches="tight")
        return p

    def record_model_files(self, paths) -> None:
        """Record the SHA-256 of each model file (URDF, MJCF, parameter file) the run used."""
        for path in paths:
            if path is not None and os.path.abspath(os.fspath(path)) not in {m["path"] for m in self.models}:
                self.models.append(model_file_record(path))

    def manifest(self, status: str) -> dict:
        return {"kind": self.kind, "status": status,
                "created": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(self.started)),
                "wall_time_s": round(time.time() - self.started, 3),
                "command": self.command, "cwd": os.getcwd(), "model_files": self.models,
                "versions": package_versions(), "machine": machine(), **self.extra,
                "files": sorted(self.files)}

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
@dataclass
class RunFolder:
    """A run folder read back: its ``config``, ``metrics`` and ``manifest`` ({} when a file is missing)."""

    path: Path
    config: dict
    metrics: dict
    manifest: dict

    def arrays(self, name: str = "results.npz") -> dict:
        """The arrays of ``results.npz`` (loaded now, all of them)."""
        import numpy as np

        p = self.path / name
        if not p.is_file():
            raise SoarobotError(f"run folder {self.path} holds no {name}")
        try:
            with np.load(p) as z:
                return {k: z[k] for k in z.files}
        except (OSError, ValueError) as e:
            raise SoarobotError(f"{p} could not be read: {e}") from None

    def changed_model_files(self) -> list[str]:
        """Model files recorded in the manifest whose content now differs from the run's (or are gone)."""
        out = []
        for m in self.manifest.get("model_files", []):
            p = m.get("path")
            if not p or not os.path.isfile(p) or file_sha256(p) != m.get("sha256"):
                out.append(p)
        return out


def read_run(path) -> RunFolder:
    """Read a run folder's JSON files; refuse a path that is not a run folder."""
    path = Path(path)
    if not path.is_dir():
        raise SoarobotError(f"run folder {path} does not exist")
    if not (path / "results.npz").is_file():
        raise SoarobotError(f"{path} is not a run folder (no results.npz)")

    def load(name):
        p = path / name
        if not p.is_file():
            return {}
        try:
            with open(p, encoding="utf-8") as f:
                return json.load(f)
        except (OSError, ValueError) as e:
            raise SoarobotError(f"{p} could not be read: {e}") from None

    return RunFolder(path=path, config=load("config.json"), metrics=load("metrics.json"), manifest=load(MANIFEST))

