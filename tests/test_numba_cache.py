"""numba's cache under processes compiling at once (soarobot.foundation._numba_cache): the interleaving that swaps
two entries of one function's index, forced, must leave every entry naming its own signature's code; and every
soarobot module gets its njit where the lock is installed."""

from __future__ import annotations

import ast
import importlib
import multiprocessing
import subprocess
import sys
import time
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "soarobot"

# one cached function, two specialisations with different machine code
SOURCE = """
from numba import njit

@njit(cache=True)
def twice(x):
    return x * 2
"""
SIGNATURES = ("int64(int64)", "float64(float64)")


def _compile_one(folder, module, signature, pause_before_data, pause_before_index, barrier):
    """Compile ``signature`` of ``module``.twice in a process of its own, as a soarobot process does (with the lock),
    with numba's save slowed where the race lies: both processes read the index, meet, then one writes its index
    at once and its data file late, the other its index late and its data file at once -- the interleaving that,
    without a lock, leaves the index naming the first one's code for the second one's signature."""
    import threading

    sys.path.insert(0, folder)
    import soarobot.foundation._numba_cache  # noqa: F401  (what every soarobot module imports first)
    from numba.core import caching

    numba_save_index, numba_save_data = caching.IndexDataCacheFile._save_index, caching.IndexDataCacheFile._save_data

    def save_index(self, overloads):
        try:
            barrier.wait(timeout=3)  # with the lock the other process cannot arrive: the barrier breaks
        except threading.BrokenBarrierError:
            pass
        time.sleep(pause_before_index)
        numba_save_index(self, overloads)

    def save_data(self, name, data):
        time.sleep(pause_before_data)
        numba_save_data(self, name, data)

    caching.IndexDataCacheFile._save_index = save_index
    caching.IndexDataCacheFile._save_data = save_data
    importlib.import_module(module).twice.compile(signature)


def test_two_processes_saving_two_specialisations_at_once_keep_each_its_own_code(tmp_path, monkeypatch):
    module = f"racing_{time.time_ns()}"  # a name no other run's cache holds, wherever NUMBA_CACHE_DIR points
    (tmp_path / f"{module}.py").write_text(SOURCE)
    spawn = multiprocessing.get_context("spawn")
    barrier = spawn.Barrier(2)
    pauses = ((1.0, 0.0), (0.0, 0.5))  # (before its data, before its index) of each process
    workers = [
        spawn.Process(target=_compile_one, args=(str(tmp_path), module, sig, *pause, barrier))
        for sig, pause in zip(SIGNATURES, pauses)
    ]
    for w in workers:
        w.start()
    for w in workers:
        w.join(60)
    assert [w.exitcode for w in workers] == [0, 0]

    monkeypatch.syspath_prepend(str(tmp_path))
    twice = importlib.import_module(module).twice
    for signature in SIGNATURES:
        twice.compile(signature)  # loaded from the cache where the index has an entry
    # each entry's code is compiled for its own argument types (a swapped entry brings the other's)
    assert sorted(str(args[0]) for args in twice.overloads) == ["float64", "int64"]
    # and neither was lost: both came from the cache, nothing compiled here
    assert sum(twice.stats.cache_hits.values()) == 2 and not twice.stats.cache_misses
    assert twice(3) == 6 and twice(1.5) == 3.0


def _imports_numba_njit(path: Path) -> bool:
    tree = ast.parse(path.read_text(), str(path))
    return any(
        isinstance(node, ast.ImportFrom)
        and node.module == "numba"
        and any(alias.name in ("njit", "jit") for alias in node.names)
        for node in ast.walk(tree)
    )


def test_every_module_takes_njit_where_the_cache_is_locked():
    direct = [str(p.relative_to(SRC)) for p in sorted(SRC.rglob("*.py")) if _imports_numba_njit(p)]
    assert direct == ["foundation/_numba.py"]


@pytest.mark.parametrize("module", ["soarobot.model.spatial", "soarobot.simulation.loop"])
def test_the_lock_is_on_once_a_kernel_module_is_imported(module):
    code = f"import {module}; from numba.core.caching import IndexDataCacheFile as F; print(F.save.__module__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "soarobot.foundation._numba_cache"
