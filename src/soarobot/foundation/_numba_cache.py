"""numba's on-disk cache, made safe for several processes compiling at once.

numba saves a compiled specialisation of a cached function (``numba.core.caching.IndexDataCacheFile.save``)
by reading the function's index, taking the first data-file number the index does not use, writing the index
and then the data file, with nothing held between processes. Two processes that compile different
specialisations of one function at the same time -- a sweep's workers on different laws, ``soarobot compile
--jobs 2``, a background compile beside a run -- can take the same number: the index then keeps one of the two
entries, and when the other process writes its data file last, that entry names the other specialisation's
machine code. Every later process loads it for its own signature and runs it: a loop computing another law's
torques, or reading memory laid out for another law. Eight processes each compiling one signature of one
function left such a swapped entry in 3 of 16 rounds here (numba 0.68.1); tests/test_numba_cache.py forces the
interleaving and checks that every entry names its own signature's code.

Importing this module makes every save hold an exclusive lock on a file beside the function's index
(``<index>.nbi.lock``) from reading the index until the data file is written, and every load a shared one, for
every cached numba function in the process: numba's class is patched once, here. The lock is ``flock``
(POSIX); the kernels get ``njit`` from :mod:`soarobot.foundation._numba`, which imports this module first.
"""

from __future__ import annotations

import contextlib
import fcntl
import os

from numba.core import caching

_File = caching.IndexDataCacheFile
# numba's own methods (also when this module is reloaded: a lock taken twice by one process would wait forever)
_save = getattr(_File.save, "__wrapped__", _File.save)
_load = getattr(_File.load, "__wrapped__", _File.load)


@contextlib.contextmanager
def _locked(cache_file, exclusive: bool):
    """Hold ``flock`` on ``<index>.lock`` of ``cache_file`` (exclusive to save, shared to load)."""
    path = cache_file._index_path + ".lock"
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError:
        if exclusive:
            raise
        # the cache folder is missing or not writable: nothing is cached there yet, or no process can save
        # there, so there is no writer to wait for
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        yield
    finally:
        os.close(fd)  # releases the lock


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
