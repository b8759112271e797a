"""The first run says it is compiling: soarobot.foundation.warmup reads numba's cache index without compiling anything."""

from __future__ import annotations

import importlib.util
import io
import sys

from soarobot.foundation import warmup


def _module(tmp_path, name):
    src = tmp_path / f"{name}.py"
    if not src.exists():
        src.write_text(
            "from numba import njit\n\n\n@njit(cache=True)\ndef twice(x):\n    return 2.0 * x\n\n\n"
            "@njit\ndef uncached(x):\n    return x\n"
        )
    spec = importlib.util.spec_from_file_location(name, src)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_a_module_is_cold_until_its_kernel_is_compiled_and_cached(tmp_path):
    mod = _module(tmp_path, "kernels_once")
    assert [k.py_func.__name__ for k in warmup._cached_kernels(mod)] == ["twice"]  # uncached kernels don't count
    out = io.StringIO()
    assert warmup.cold_modules([mod]) == ["kernels_once"]
    assert warmup.announce_compilation("none", extra=[mod], file=out)
    assert out.getvalue().count("\n") == 1 and "compiling the numerical kernels (kernels_once)" in out.getvalue()
    assert mod.twice(2.0) == 4.0  # compiles and writes the cache
    assert warmup.cold_modules([mod]) == []
    out = io.StringIO()
    assert not warmup.announce_compilation("none", extra=[mod], file=out) and out.getvalue() == ""
    # a second interpreter would load it: a fresh import of the same file finds the cache warm
    assert warmup.cold_modules([_module(tmp_path, "kernels_once")]) == []


def test_every_command_module_has_cached_kernels():
    import importlib

    for command, names in warmup.COMMAND_MODULES.items():
        for name in names:
            assert warmup._cached_kernels(importlib.import_module(f"soarobot.{name}")), (command, name)


def test_a_module_name_that_does_not_exist_is_an_error_not_a_cold_cache():
    """cold_modules reads numba's cache of the modules it is given; a name of no module (as after a module
    moved) raises instead of announcing nothing. simulate's extra module for the ellipse is one that exists."""
    import pytest

    with pytest.raises(ModuleNotFoundError):
        warmup.cold_modules(["trajectories"])
    assert warmup._cached_kernels(__import__("soarobot.control.trajectories", fromlist=["x"]))


def test_compiled_for_reads_the_signature_from_the_cache_and_announce_prints_only_when_listened_to(tmp_path):
    mod = _module(tmp_path, "kernels_per_signature")
    assert not warmup.compiled_for(mod.twice, (2.0,))
    assert mod.twice(2.0) == 4.0  # compiles (float64,) and caches it
    assert warmup.compiled_for(mod.twice, (3.0,)) and not warmup.compiled_for(mod.twice, (3,))
    fresh = _module(tmp_path, "kernels_per_signature")  # another interpreter's view: only the cache index
    assert not fresh.twice.overloads
    assert warmup.compiled_for(fresh.twice, (3.0,)) and not warmup.compiled_for(fresh.twice, (3,))
    out = io.StringIO()
    try:
        warmup.announce("not printed")
        warmup.listen("soarobot x", file=out)
        warmup.announce("compiling y")
        warmup.listen(None)
        warmup.announce("not printed either")
    finally:
        warmup.listen(None)
    assert out.getvalue() == "soarobot x: compiling y\n"


def test_the_loop_of_all_laws_is_found_in_the_cache_by_its_law_and_plant_slots(tmp_path, monkeypatch):
    """warmup.together_cached tells the loop of all laws (its law argument a Together state) on one plant (its
    argument not None) from a loop of one law, by the cache index alone."""
    src = tmp_path / "loop_like.py"
    src.write_text(
        "from typing import NamedTuple\n\nfrom numba import njit\n\n\n"
        "class Together(NamedTuple):\n    which: int\n\n\nclass One(NamedTuple):\n    which: int\n\n\n"
        "@njit(cache=True)\ndef run(k, law, soa, mujoco):\n"
        "    return k + law.which + (0 if soa is None else 2)\n"
    )

    def fresh():  # another interpreter's view: only the cache index
        spec = importlib.util.spec_from_file_location("loop_like", src)
        mod = importlib.util.module_from_spec(spec)
        monkeypatch.setitem(sys.modules, "loop_like", mod)  # the index names the state types by their module
        spec.loader.exec_module(mod)
        return mod

    mod = fresh()
    run = mod.run
    assert not warmup.together_cached(run, "mujoco") and not warmup.together_cached(run, "soa")
    assert run(0, mod.One(1), None, 1.5) == 1  # one law's loop on MuJoCo: not the one of all laws
    assert not warmup.together_cached(fresh().run, "mujoco")
    assert run(0, mod.Together(1), None, 1.5) == 1  # every law, on MuJoCo
    assert warmup.together_cached(fresh().run, "mujoco") and not warmup.together_cached(fresh().run, "soa")
    assert run(0, mod.Together(0), 0.5, None) == 2  # every law, on the SOA plant
    assert warmup.together_cached(fresh().run, "soa")


def test_a_kernel_compiled_beside_is_waited_for_then_found_and_the_block_ends_its_process(tmp_path):
    """compiled_beside: the second process holds its lock while it compiles, compiled_for waits for it and then
    finds the kernel in the cache (without the wait it would not: the process sleeps before it compiles); at
    the end of the block the variable is gone and the process has ended, also one that is still working."""
    import os
    import time

    mod = _module(tmp_path, "kernels_beside")

    def compile_late():
        time.sleep(1.0)
        mod.twice(2.0)

    with warmup.compiled_beside(compile_late) as child:
        assert child.is_alive() and os.environ.get(warmup.COMPILING_BESIDE)
        assert warmup.compiled_for(_module(tmp_path, "kernels_beside").twice, (3.0,))  # waited, then cached
        child.join(5.0)  # the lock is released as the process exits, a moment before it can be reaped
        assert child.exitcode == 0
    assert warmup.COMPILING_BESIDE not in os.environ
    assert not warmup.compiled_for(mod.twice, (3,))  # no process beside: nothing to wait for, not compiled
    t = time.perf_counter()
    with warmup.compiled_beside(time.sleep, 60.0) as child:
        assert child.is_alive()
    assert not child.is_alive() and time.perf_counter() - t < 10.0  # stopped, not waited for


def test_the_slots_together_cached_reads_are_the_loops_own():
    """warmup.together_cached finds the loop's law and plant slots by name (else it cannot tell, and nothing is
    compiled beside): they must be soarobot.simulation.loop._run's parameters."""
    import inspect

    from soarobot.simulation import loop

    names = list(inspect.signature(loop._run.py_func).parameters)
    assert warmup.LAW_ARGUMENT in names and set(warmup.PHYSICS_SLOTS.values()) <= set(names)


def test_a_kernels_cache_goes_stale_with_any_file_whose_code_it_can_hold():
    """numba checks a cached kernel's own file only: every soarobot kernel's stamp also covers every file of its
    layer and the layers below (soarobot.foundation._numba_cache), so that an edited callee recompiles the
    closed loops, the laws' Python steps and every other kernel instead of running the old code; and no file of a
    layer above."""
    import soarobot.control.ctc as ctc
    import soarobot.foundation._numba as plumbing
    import soarobot.model.spatial as spatial
    import soarobot.plant.base as plant_base
    import soarobot.plant.sensing as sensing
    import soarobot.recursions.dynamics as dynamics
    import soarobot.recursions.kinematics as kinematics
    from soarobot.foundation import warmup
    from soarobot.simulation import loop, simulator

    def covered(kernel):
        own, *others = kernel._cache._cache_file._source_stamp
        return set(others)

    def stamps(*modules):
        return {warmup.source_stamp(m.__file__) for m in modules}

    below = (ctc, plumbing, spatial, dynamics, kinematics)
    for kernel in (loop._run, loop._run_stepwise):
        assert stamps(*below, plant_base, sensing, simulator) <= covered(kernel)
    assert stamps(*below, plant_base) <= covered(ctc.python_step)
    assert stamps(plumbing, spatial, kinematics) <= covered(dynamics.aba_kernel)
    assert not stamps(ctc, plant_base, loop) & covered(dynamics.aba_kernel)  # nothing from the layers above
    assert stamps(plumbing) <= covered(spatial.cross) and not stamps(kinematics) & covered(spatial.cross)
