"""A sweep's output folder: locked while a sweep writes it, fingerprinted by the content of what decides its
runs (the sweep file, the robot file, the MJCF, the meshes), and its batch files checked before --resume keeps
them: each carries the fingerprint of its sweep and must hold exactly its runs; a foreign, damaged or
symlinked batch is refused in one line naming it."""

from __future__ import annotations

import contextlib
import os

from ..foundation.errors import SoarobotError, one_line
from ..foundation.runs import LOCK, file_sha256, folder_lock

MAX_BATCH_BYTES = 64 << 20  # 64 MiB: a batch of a few hundred rows is tens of kB
BATCH_KEY = b"sweep"  # the batch file's schema metadata: the fingerprint of the sweep that wrote it


def input_files(sweep) -> dict:
    """{absolute path: SHA-256} of every file that decides the sweep's runs."""
    from ..model.robots import irb6620_parameter_path, load_robot

    paths = [sweep.source]
    paths.append(irb6620_parameter_path() if sweep.robot == "irb6620" else sweep.robot)
    if sweep.mjcf:
        paths.append(sweep.mjcf)
    paths += [p for p in (sweep.model, sweep.plant_model) if p]
    paths += [v.path for v in load_robot(sweep.robot).visuals if v.path]
    if sweep.uncertain:  # the study's laws' parameters, and its adaptation time, come from its scenarios.toml
        from ..study.scenarios import DEFAULT_CONFIG

        paths.append(DEFAULT_CONFIG)
    out = {}
    for p in paths:
        p = os.path.abspath(os.fspath(p))
        if p not in out:
            out[p] = file_sha256(p)
    return out


def entries(out_dir: str) -> list[str]:
    """What a folder holds, the lock file left out."""
    return sorted(set(os.listdir(out_dir)) - {LOCK}) if os.path.isdir(out_dir) else []


@contextlib.contextmanager
def locked(out_dir: str):
    """The folder ``out_dir`` (made if missing) locked for the block; a folder this made and that holds
    nothing but the lock afterwards (a refusal before any output) is removed again."""
    made = not os.path.exists(out_dir)
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as e:
        raise SoarobotError(f"cannot create {out_dir}: {e.strerror}") from None
    try:
        with folder_lock(out_dir, "soarobot sweep"):
            yield
    finally:
        if made and not entries(out_dir):
            with contextlib.suppress(OSError):
                os.unlink(os.path.join(out_dir, LOCK))
                os.rmdir(out_dir)


def check_batch(path: str, fingerprint: str, runs: list[int]) -> None:
    """Refuse a batch file that --resume must not keep: a symlink, too large, damaged, written by another
    sweep or not holding exactly ``runs``."""
    import pyarrow.parquet as pq

    name = os.path.basename(path)
    if os.path.islink(path):
        raise SoarobotError(
            f"{path} is a symbolic link; a sweep's batches are files it wrote itself: remove it and --resume again"
        )
    size = os.path.getsize(path)
    if size > MAX_BATCH_BYTES:
        raise SoarobotError(f"{path} is {size} bytes, more than the {MAX_BATCH_BYTES >> 20} MiB a batch may be")
    try:
        f = pq.ParquetFile(path)
        meta = f.schema_arrow.metadata or {}
        held = f.read(columns=["run"]).column("run").to_pylist()
    except Exception as e:  # noqa: BLE001 - pyarrow raises many kinds for a damaged file
        raise SoarobotError(
            f"{path} is damaged ({type(e).__name__}: {one_line(e)}); remove it and --resume again"
        ) from None
    if meta.get(BATCH_KEY, b"").decode("ascii", "replace") != fingerprint:
        raise SoarobotError(
            f"{path} was not written by this sweep (its fingerprint differs); remove it and --resume again"
        )
    if held != runs:
        raise SoarobotError(
            f"{path} holds runs {held[:3]}… but {name} is runs {runs[0]}-{runs[-1]}; remove it and --resume again"
        )


def remove_outputs(out_dir: str, outputs, figure_names) -> None:
    """With --force: delete what a sweep writes (its files by name, batch-*.parquet in batches/, its figures
    in figures/); anything else in the folder, a figures/ the user made included, is kept."""
    import shutil

    for name in outputs:
        p = os.path.join(out_dir, name)
        if name in ("batches", "figures"):
            if os.path.isdir(p) and not os.path.islink(p):
                keep = (
                    (lambda n: not (n.startswith("batch-") and n.endswith(".parquet")))
                    if name == "batches"
                    else (lambda n: n not in figure_names)
                )
                for n in os.listdir(p):
                    if not keep(n) and os.path.isfile(os.path.join(p, n)):
                        os.unlink(os.path.join(p, n))
                with contextlib.suppress(OSError):
                    os.rmdir(p)  # only if it is empty now
        elif os.path.isfile(p) or os.path.islink(p):
            os.unlink(p)
        elif os.path.isdir(p):
            shutil.rmtree(p)
