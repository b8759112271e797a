"""The identification's numerical kernels on one thread (ours, issue 29 item 5).

The excitation search alternates, for each of its ~100 candidates, numba's parallel batch kernels on a few
hundred states (the regressor, the inverse dynamics: well under a millisecond of work each) with small BLAS
and LAPACK calls (the normal matrix of the stacked regressor, its eigenvalues). Each library keeps its worker
threads spinning for a while after a call, waiting for the next one; on a machine with few cores (2 here) the
spinning threads of one take the cores the other's workers need: a batch of 200 inverse dynamics that takes
0.3 ms on one thread took 4–9 ms on two, and the 7-joint search 1.0–6 s instead of 0.3 s. The least squares'
normal matrix of 70 000 rows, on OpenBLAS's two threads while another process holds a core, took 0.2–5.9 s
instead of 0.1 s on one. So the identification runs its kernels on one thread (docs/performance.md has the
measurements). Each row of a batch kernel is computed on its own, so numba's thread count changes no bit of a
result; OpenBLAS's splits a matrix product by blocks of its output, so neither does it (the identification's
estimates before and after were compared bit for bit, docs/performance.md).

The BLAS: the thread count is set through each OpenBLAS library loaded, numpy's wheels' own (``numpy.libs``) and
scipy's copy (cvxpy loads scipy), by their ``*_set_num_threads*`` functions (what threadpoolctl does). With
another BLAS (a numpy built against MKL or Accelerate) the BLAS threads are left as they are: only the speed
differs, never a result.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import glob
import os

_OPENBLAS_NAMES = (
    ("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
    ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
    ("openblas_get_num_threads", "openblas_set_num_threads"),
)


def _loaded_openblas() -> list[str]:
    """The OpenBLAS libraries in this process: numpy's (``numpy.libs``), and scipy's own copy once scipy is
    loaded (cvxpy loads it; its threads spin as numpy's do), from /proc/self/maps where there is one."""
    import numpy

    paths = glob.glob(
        os.path.join(
            os.path.dirname(os.path.dirname(os.path.abspath(numpy.__file__))), "numpy.libs", "lib*openblas*.so*"
        )
    )
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as f:
            mapped = {line.split()[-1] for line in f if line.rstrip().split()[-1].startswith("/")}
        paths += [p for p in mapped if "openblas" in os.path.basename(p) and ".so" in os.path.basename(p)]
    except OSError:  # not Linux: numpy's library only
        pass
    return sorted({p for p in paths if os.path.isfile(p)})


@functools.lru_cache(maxsize=None)
def _openblas(path: str):
    """(get, set) of the thread count of the OpenBLAS library at ``path``, or None."""
    try:
        lib = ctypes.CDLL(path)  # already loaded: the same library, not a second copy
    except OSError:
        return None
    for get, put in _OPENBLAS_NAMES:
        if hasattr(lib, get) and hasattr(lib, put):
            g, s = getattr(lib, get), getattr(lib, put)
            g.restype, s.restype, s.argtypes = ctypes.c_int, None, [ctypes.c_int]
            return g, s
    return None


def openblas_libraries() -> list:
    """(get, set) of each OpenBLAS library loaded in this process (none with another BLAS)."""
    return [b for b in (_openblas(p) for p in _loaded_openblas()) if b is not None]


@contextlib.contextmanager
def serial_kernels():
    """numba's parallel kernels and numpy's OpenBLAS on one thread within the block (as a decorator: within the
    call); the thread counts before it restored after."""
    import numba

    before = numba.get_num_threads()
    blas = [(get, put, get()) for get, put in openblas_libraries()]
    numba.set_num_threads(1)
    for _, put, _ in blas:
        put(1)
    try:
        yield
    finally:
        numba.set_num_threads(before)
        for _, put, count in blas:
            put(count)
