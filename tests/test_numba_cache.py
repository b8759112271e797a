"""numba's cache under processes compiling at once (soarobot.foundation._numba_cache): the interleaving that swaps
two entries of one function's index, forced, must leave every entry naming its own signature's code; two forks
compiling specialisations whose types print alike must not give them one symbol; and every soarobot module gets
its njit where both fixes are installed."""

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


# two NamedTuples that print alike (as computed torque's and PD + gravity's states: one class name, fields of one
# type, the fields' names apart, by which numba's dispatcher tells them apart), a function numba resolves by their
# class, and a cached function calling it: its two specialisations differ only in what they call
KIND = """
from typing import NamedTuple

class State(NamedTuple):
    {field}: float
"""
CALLS = """
import math

from numba import njit
from numba.extending import overload

import kind_a, kind_b

def value(s):
    raise NotImplementedError

@overload(value)
def _value(s):
    if getattr(s, "instance_class", None) is kind_a.State:
        return lambda s: s[0] + 1.0
    if getattr(s, "instance_class", None) is kind_b.State:
        return lambda s: s[0] + 2.0

@njit
def inner(s):
    acc = s[0]
{busy}
    return value(s) + 0.0 * acc

@njit(cache=True)
def through(s):
    return inner(s)
""".replace(
    # a body too long for LLVM to inline `inner` into `through`: then `through` calls it by its symbol, as the
    # loop calls its periods
    "{busy}",
    "\n".join(f"    acc = math.sin(acc * {i + 1.5}) + math.cos(acc + {i})" for i in range(60)),
)
# one process (as soarobot's, with the fixes), forking one child per kind that compiles `through` for it: both
# start from the parent's compile history, as a pool's workers do
FORKS = """
import os, sys
import soarobot.foundation._numba_cache  # noqa: F401
import numba  # noqa: F401
for kind in ("kind_a", "kind_b"):
    pid = os.fork()
    if pid == 0:
        import importlib
        calls, k = importlib.import_module("calls"), importlib.import_module(kind)
        calls.through(k.State(0.0))
        os._exit(0)
    assert os.waitpid(pid, 0)[1] == 0
"""
LOAD_BOTH = """
import calls, kind_a, kind_b
print(calls.through(kind_a.State(0.0)), calls.through(kind_b.State(0.0)))
print(sum(calls.through.stats.cache_hits.values()))
"""


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs fork")
def test_forks_compiling_types_that_print_alike_give_each_its_own_symbol(tmp_path):
    import os

    for name, text in (("kind_a", KIND.format(field="x")), ("kind_b", KIND.format(field="y")), ("calls", CALLS)):
        (tmp_path / f"{name}.py").write_text(text)
    src = str(SRC.parent)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), src]), NUMBA_CACHE_DIR=str(tmp_path / "nc"))
    subprocess.run([sys.executable, "-c", FORKS], env=env, check=True, timeout=300)
    out = subprocess.run([sys.executable, "-c", LOAD_BOTH], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    values, hits = out.stdout.split("\n")[:2]
    assert hits == "2"  # both loaded from the cache the forks wrote
    # each specialisation runs its own code (one symbol for both: the second call gave the first one's 1.0)
    assert values == "1.0 2.0"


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


def test_a_law_whose_state_numba_cannot_tell_from_another_is_refused():
    """numba's dispatcher fingerprints a NamedTuple by its class name, field names and values: a plug-in law whose
    State copies computed torque's in those would run computed torque's loop."""
    import types as pytypes
    from typing import NamedTuple

    import numpy as np

    from soarobot.control import base, ctc
    from soarobot.foundation.errors import SoarobotError

    fields = {name: np.ndarray for name in ctc.State._fields}
    copy = pytypes.ModuleType("my_law")
    copy.State = NamedTuple("State", list(fields.items()))
    with pytest.raises(
        SoarobotError, match=r"my_law: its State has the class name and fields of soarobot\.control\.ctc"
    ):
        base.register_law(copy)
    renamed = pytypes.ModuleType("my_law")
    renamed.State = NamedTuple("MyLawState", list(fields.items()))
    base.register_law(renamed)  # told apart by its name: accepted
    assert base.law_module(pytypes.SimpleNamespace(instance_class=renamed.State)) is renamed
    del base._LAW_OF_STATE[renamed.State]


def test_a_cache_that_cannot_be_locked_still_caches_and_says_so(tmp_path, monkeypatch):
    """A file system without flock (some network mounts) makes each save run numba's own unlocked one, with one
    warning naming the folder, rather than fail the compile."""
    import errno
    import warnings

    from soarobot.foundation import _numba_cache
    from soarobot.foundation.errors import SoarobotWarning

    module = f"unlockable_{time.time_ns()}"
    (tmp_path / f"{module}.py").write_text(SOURCE)
    monkeypatch.syspath_prepend(str(tmp_path))

    def no_flock(fd, how):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(_numba_cache.fcntl, "flock", no_flock)
    twice = importlib.import_module(module).twice
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        for signature in SIGNATURES:
            twice.compile(signature)
    said = [str(w.message) for w in seen if issubclass(w.category, SoarobotWarning)]
    assert len(said) == 1 and "cannot be locked (" in said[0] and "No locks available" in said[0]
    assert len(twice._cache._cache_file._load_index()) == 2  # both saved all the same
