"""numba's on-disk cache, made safe for several processes compiling at once: two fixes of numba 0.68.

**The index.** numba saves a compiled specialisation of a cached function
(``numba.core.caching.IndexDataCacheFile.save``) by reading the function's index, taking the first data-file
number the index does not use, writing the index and then the data file, with nothing held between processes.
Two processes that compile different specialisations of one function at the same time -- a sweep's workers on
different laws, ``soarobot compile --jobs 2``, a background compile beside a run -- can take the same number:
the index then keeps one of the two entries, and when the other process writes its data file last, that entry
names the other specialisation's machine code. Eight processes each compiling one signature of one function
left such a swapped entry in 3 of 16 rounds here. Here every save holds an exclusive lock on a file beside the
function's index (``<index>.nbi.lock``) from reading the index until the data file is written, and every load
a shared one (``flock``; on Windows msvcrt's exclusive lock for both).

**The symbols.** numba names a compiled function's machine code by its module, name, argument types as text,
and a number counted from 1 in each process (``FunctionIdentity._unique_ids``). Two specialisations whose
argument types print alike -- computed torque's and PD + gravity's loops, whose states are NamedTuples named
``State`` with the same fields -- compiled by two processes that had compiled as many functions before (the
workers a pool forks, or two fresh commands) get the same symbol. A process that loads both from the cache
links the second call to the first one's code: PD + gravity ran computed torque's law on its own state and
diverged (what the fresh-clone CI of bb5a917 saw, its cache holding two ``_run`` entries of one symbol).
numba issue #10486 reports the same; PyTensor draws the numbers at random, as done here: 64 random bits per
function, so that no two processes share one, forked ones included.

Both hold for every cached numba function in the process: numba's classes are patched once, here, before any
soarobot kernel is compiled or loaded (the kernels get ``njit`` from :mod:`soarobot.foundation._numba`, which
imports this module first). tests/test_numba_cache.py forces both failures and checks that they are gone.

**The stamps.** numba checks a function's cache against its own source file only, so a cached kernel that
calls a kernel of another file runs the old callee after that file is edited. The cache of every soarobot
kernel is stamped here with the content hashes of every source file of its layer and the layers below
(:func:`soarobot.foundation.layers.files_up_to`), which hold all the code that can be compiled into it: an edit
to any of them compiles it again.
"""

from __future__ import annotations

import contextlib
import functools
import os
import secrets
import warnings

try:
    import fcntl
except ImportError:  # Windows: msvcrt's byte-range lock, exclusive only (not run on this project's machines)
    fcntl = None  # type: ignore[assignment]
    import msvcrt

from numba.core import bytecode, caching

from . import warmup
from .errors import SoarobotWarning
from .layers import RANK, files_up_to

_File = caching.IndexDataCacheFile
# numba's own methods (also when this module is reloaded: a lock taken twice by one process would wait forever)
_save = getattr(_File.save, "__wrapped__", _File.save)
_load = getattr(_File.load, "__wrapped__", _File.load)


def _open_lock(path: str) -> int:
    """The lock file's descriptor: made if missing; read-only where another user made it (flock needs no write)."""
    try:
        return os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except PermissionError:
        return os.open(path, os.O_RDONLY)


def _lock(fd: int, exclusive: bool) -> None:
    if fcntl is not None:
        fcntl.flock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
    else:
        msvcrt.locking(fd, msvcrt.LK_LOCK, 1)  # retries for about 10 s, then raises


_UNLOCKED: set = set()  # the cache folders said to be unlocked, once each


def _say_unlocked(path: str, error: OSError) -> None:
    folder = os.path.dirname(path)
    if folder not in _UNLOCKED:
        _UNLOCKED.add(folder)
        warnings.warn(
            f"numba's cache in {folder} cannot be locked ({error}): processes that compile at the same time may "
            "leave it naming one kernel's code for another's; compile in one process at a time there, or set "
            "NUMBA_CACHE_DIR to a local folder",
            SoarobotWarning,
            stacklevel=2,
        )


def _acquire(path: str, exclusive: bool) -> int | None:
    """The lock file's descriptor, its lock held; None where the lock cannot be had (a file system without flock,
    a lock file that cannot be opened: said once per folder) or is not needed (a load from a folder that is
    missing or not writable, where no process can save)."""
    try:
        fd = _open_lock(path)
    except OSError as e:
        if exclusive:
            _say_unlocked(path, e)
        return None
    try:
        _lock(fd, exclusive)
    except BaseException as e:
        os.close(fd)
        if not isinstance(e, OSError):
            raise
        _say_unlocked(path, e)
        return None
    return fd


@contextlib.contextmanager
def _locked(cache_file, exclusive: bool):
    """Hold the lock on ``<index>.lock`` of ``cache_file`` (exclusive to save, shared to load), where it can be
    had (:func:`_acquire`); else numba's own unlocked save and load run."""
    fd = _acquire(cache_file._index_path + ".lock", exclusive)
    if fd is None:
        yield
        return
    try:
        yield
    finally:
        try:
            if fcntl is None:
                msvcrt.locking(fd, msvcrt.LK_UNLCK, 1)
        finally:
            os.close(fd)  # releases flock's lock


def _locked_save(self, key, data):
    with _locked(self, exclusive=True):
        return _save(self, key, data)


def _locked_load(self, key):
    with _locked(self, exclusive=False):
        return _load(self, key)


_locked_save.__doc__ = f"numba's save under an exclusive lock (soarobot.foundation._numba_cache).\n\n{_save.__doc__}"
_locked_load.__doc__ = f"numba's load under a shared lock (soarobot.foundation._numba_cache).\n\n{_load.__doc__}"
_locked_save.__wrapped__, _locked_load.__wrapped__ = _save, _load  # type: ignore[attr-defined]
_File.save, _File.load = _locked_save, _locked_load


class _RandomIds:
    """An endless iterator of random 64-bit numbers: numba's function ids, unique across processes."""

    def __iter__(self):
        return self

    def __next__(self) -> int:
        return secrets.randbits(64)


if not hasattr(bytecode.FunctionIdentity, "_unique_ids"):  # the numba this was written for has it
    raise ImportError("numba.core.bytecode.FunctionIdentity has no _unique_ids: soarobot needs numba < 0.69")
bytecode.FunctionIdentity._unique_ids = _RandomIds()  # type: ignore[assignment]


_cache_init = getattr(caching.Cache.__init__, "__wrapped__", caching.Cache.__init__)


def _stamped_init(self, py_func):
    _cache_init(self, py_func)
    parts = getattr(py_func, "__module__", "").split(".")
    if len(parts) > 1 and parts[0] == "soarobot" and parts[1] in RANK:
        self._cache_file._source_stamp = (self._cache_file._source_stamp, *_layer_stamps(parts[1]))


@functools.lru_cache(maxsize=None)
def _layer_stamps(package: str) -> tuple:
    # once per layer and process: a file edited while the process runs is seen by the next process
    return tuple(warmup.source_stamp(f) for f in files_up_to(package))


_stamped_init.__wrapped__ = _cache_init  # type: ignore[attr-defined]
caching.Cache.__init__ = _stamped_init  # type: ignore[method-assign]
