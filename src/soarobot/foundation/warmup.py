"""Saying so before numba compiles: the first run after an install spends 10–20 s compiling kernels.

numba caches each compiled kernel (``cache=True``) in an index file ``<module>.<function>-<line>.pyXY.nbi``
next to the source (``__pycache__``, or ``NUMBA_CACHE_DIR``, or a per-user folder when the package folder is
read-only). An index is fresh when it was written by this numba version for the source file as it is now;
its entries are keyed by signature and by the CPU the code was compiled for. :func:`cold_modules` reads
those indexes (a few small pickles, no compilation) and :func:`announce_compilation` prints one line when a
command is about to compile, so that the wait is not silent.

The compiled closed loop (:mod:`soarobot.simulation.loop`) is one kernel compiled once per law and plant, each with only
its own law's kernels: it checks its own signature (:func:`compiled_for`) just before its first period and
says which law it compiles through :func:`announce`, which prints only once a command has called
:func:`listen` (library use stays silent). A command that runs several laws, each once or more (the study),
runs within :func:`compile_laws_together`: then one loop with all the laws is compiled, once, rather than
one per law, each of which would compile the kernels the laws share again.

That loop is the longest compile of a first study (about half of it). :func:`compiled_beside` lets a second
process compile it (:func:`soarobot.simulation.scenario.loop_compiled_beside`) while the study's own process does its pre-flight check, which compiles kernels of its own
(the regressors, the ellipse's inverse kinematics): on two cores the two compiles overlap instead of following
each other. A process that reaches the loop meanwhile (a worker of the study's pool) waits for that compile in
:func:`compiled_for` and then loads the loop from numba's cache, rather than compile it a second time. numba's
cache is one index and data file per function; processes that compile kernels at once, different ones or
specialisations of one, leave it whole only with the lock and the random function numbers of
:mod:`soarobot.foundation._numba_cache`.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import inspect
import multiprocessing
import os
import signal
import sys
import tempfile

# The modules whose kernels each command compiles on every first run (a command adds those it needs only
# sometimes: "trajectories" for the ellipse). simulate's closed loop, with the kinematics, dynamics, control
# and plant kernels it calls, announces itself per law instead (soarobot.simulation.loop): beside it simulate compiles
# only a few small kernels (the records' tip poses, a law's set-up), under a second together.
_LOOP_MODULES = (
    "recursions.kinematics",
    "recursions.dynamics",
    "control",
    "plant",
    "simulation.loop",
    "simulation.simulator",
)
COMMAND_MODULES = {
    "simulate": (),
    "study": (*_LOOP_MODULES, "control.trajectories"),
    "validate": ("recursions.kinematics", "recursions.dynamics"),
    "bench": _LOOP_MODULES,
}


def _cached_kernels(module) -> list:
    """The numba dispatchers of ``module`` (of a package: of its modules imported) that cache their compiled code."""
    from numba.core.caching import NullCache
    from numba.core.registry import CPUDispatcher

    inside = (
        [m for name, m in sorted(sys.modules.items()) if name.startswith(module.__name__ + ".")]
        if hasattr(module, "__path__")
        else []
    )
    return [
        v
        for m in (module, *inside)
        for v in vars(m).values()
        if isinstance(v, CPUDispatcher)
        and getattr(v, "_cache", None) is not None
        and not isinstance(v._cache, NullCache)
    ]


def _cached_signatures(kernel, magic) -> list:
    """The signatures (tuples of numba types) that ``kernel``'s fresh cache index holds compiled for this CPU
    (``magic``)."""
    index = kernel._cache._cache_file._load_index()  # {} when missing, stale or from another numba
    return [key[0] for key in index if isinstance(key, tuple) and len(key) > 1 and key[1] == magic]


def _is_cached(kernel, magic, sig=None) -> bool:
    """Whether ``kernel`` has a fresh cache index with an entry compiled for this CPU (``magic``), and with
    ``sig`` (a tuple of numba types) for that signature alone."""
    signatures = _cached_signatures(kernel, magic)
    return bool(signatures) if sig is None else sig in signatures


def cold_modules(modules) -> list[str]:
    """Those of ``modules`` (names inside soarobot, or module objects) none of whose cached kernels is in
    numba's cache for this CPU: the ones that will compile on first use. Empty if the cache cannot be read
    (another numba's layout): then nothing is announced rather than something wrong."""
    cold = []
    # a name that is no module is a mistake of the caller's, not an unreadable cache: it raises
    loaded = [
        (name, importlib.import_module(f"soarobot.{name}") if isinstance(name, str) else name) for name in modules
    ]
    try:
        magic = None
        for name, module in loaded:
            kernels = _cached_kernels(module)
            if not kernels:
                continue
            if magic is None:
                magic = kernels[0].targetctx.codegen().magic_tuple()
            if not any(_is_cached(k, magic) for k in kernels):
                cold.append(name if isinstance(name, str) else module.__name__)
    except (AttributeError, ImportError, OSError, EOFError, ValueError, TypeError):
        return []
    return cold


def announce_compilation(command: str, extra=(), file=None, quiet: bool = False) -> bool:
    """Print one line on ``file`` (stderr; nothing when ``quiet``) if ``command`` (a key of COMMAND_MODULES,
    plus the modules ``extra``) is about to compile numba kernels that are not cached yet; return whether it
    is."""
    cold = cold_modules(tuple(COMMAND_MODULES.get(command, ())) + tuple(extra))
    if not cold:
        return False
    compiled_cold(True)
    if quiet:
        return True
    print(
        f"soarobot {command}: compiling the numerical kernels ({', '.join(cold)}) for their first use; this takes "
        "10-20 s once, later runs load them from numba's cache",
        file=file or sys.stderr,
        flush=True,
    )
    return True


_listener = None  # (label, file) that announce() prints with; None (silent) until a command calls listen()


def listen(label: str, file=None) -> None:
    """Let :func:`announce` print on ``file`` (stderr), each line starting with ``label`` (the command);
    ``listen(None)`` silences it again."""
    global _listener
    _listener = None if label is None else (label, file)


def announce(text: str) -> None:
    """Print ``text`` as one line, after the label given to :func:`listen`; nothing if none was."""
    if _listener is not None:
        label, file = _listener
        print(f"{label}: {text}", file=file or sys.stderr, flush=True)


_cold = False  # whether this process has compiled for a first run (announce_compilation, compiling)


def compiled_cold(now: bool = False) -> bool:
    """Whether this process has met kernels numba had not cached (``now``: it is meeting them)."""
    global _cold
    _cold = _cold or now
    return _cold


TICK = 5.0  # s between the lines that say a compile is still running


@contextlib.contextmanager
def compiling(text: str):
    """Around a call that compiles: :func:`announce` ``text``, then every TICK seconds how long it has taken
    so far, and at the end how long it took, so that a wait the estimate got wrong is still not silent. Silent
    when no command listens (library use)."""
    compiled_cold(True)
    if _listener is None:
        yield
        return
    import threading
    import time

    announce(text)
    start, done = time.perf_counter(), threading.Event()

    def tick():
        while not done.wait(TICK):
            announce(f"still compiling ({time.perf_counter() - start:.0f} s)")

    ticker = threading.Thread(target=tick, daemon=True)
    ticker.start()
    try:
        yield
    finally:
        done.set()
        ticker.join()
    announce(f"compiled in {time.perf_counter() - start:.1f} s")  # not when the block failed or was interrupted


def compiled_for(kernel, args) -> bool:
    """Whether the numba dispatcher ``kernel`` has code for the arguments ``args``: compiled in this process,
    or in a fresh entry of numba's cache for this CPU (the index is keyed by the argument types, as numba
    types them at the call). True when the cache cannot be read (another numba's layout): nothing is
    announced rather than something wrong.

    If a second process is compiling the closed loop (:func:`compiled_beside`) and the code is not cached yet,
    this first waits for that process to end, so that the caller loads what it compiled."""
    try:
        sig = tuple(kernel.typeof_pyval(a) for a in args)
        if sig in kernel.overloads:
            return True
        magic = kernel.targetctx.codegen().magic_tuple()
        return _is_cached(kernel, magic, sig) or (_wait_for_beside() and _is_cached(kernel, magic, sig))
    except (AttributeError, OSError, EOFError, ValueError, TypeError):
        return True


LAWS_TOGETHER = "SOAROBOT_LOOP_LAWS"  # "together": the one loop of all laws (an environment variable, so
# that the worker processes of a pool, forked or spawned, see it too)


@contextlib.contextmanager
def compile_laws_together(together: bool = True):
    """Within the block, in this process and those it starts, the compiled closed loop is the one of all laws
    (``together=False``: each law's own loop, as ``simulate`` runs it, also inside a block that says together)."""
    before = os.environ.get(LAWS_TOGETHER)
    if together:
        os.environ[LAWS_TOGETHER] = "together"
    else:
        os.environ.pop(LAWS_TOGETHER, None)
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(LAWS_TOGETHER, None)
        else:
            os.environ[LAWS_TOGETHER] = before


def laws_together() -> bool:
    """Whether the compiled closed loop is the one of all laws (:func:`compile_laws_together`)."""
    return os.environ.get(LAWS_TOGETHER) == "together"


COMPILING_BESIDE = "SOAROBOT_COMPILING_BESIDE"  # the lock file a second process holds while it compiles (an
# environment variable, so that the workers a command forks or spawns wait for it too)
LAW_ARGUMENT = "law"  # soarobot.simulation.loop._run's argument that holds the law's state (a Together: all laws)
PHYSICS_SLOTS = {"soa": "soa", "mujoco": "mujoco"}  # its plant argument, by plant


@contextlib.contextmanager
def compiled_beside(compile, *args):
    """Within the block, ``compile(*args)`` runs in a second process (forked when the block starts), holding a
    lock that :func:`compiled_for` waits on; yields that process. At the end of the block the process is
    stopped if it is still running. It ignores Ctrl-C (the command's own process stops it) and says nothing:
    if its compile fails, the command's process meets the same failure where it runs the kernel, and reports
    it there. Where processes cannot be forked or files locked (Windows), nothing starts and None is yielded:
    the command compiles as before."""
    try:
        import fcntl

        context = multiprocessing.get_context("fork")
    except (ImportError, ValueError):
        yield None
        return
    fd, path = tempfile.mkstemp(prefix="soarobot-compiling-", suffix=".lock")
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)  # held by the open file, which the forked process shares
        child = context.Process(target=_beside, args=(compile, args), daemon=True)
        child.start()
    except BaseException:
        os.unlink(path)
        raise
    finally:
        os.close(fd)  # from here the lock is the second process's alone: it ends when that process does
    before = os.environ.get(COMPILING_BESIDE)
    os.environ[COMPILING_BESIDE] = path
    try:
        yield child
    finally:
        if before is None:
            os.environ.pop(COMPILING_BESIDE, None)
        else:
            os.environ[COMPILING_BESIDE] = before
        if child.is_alive():
            child.terminate()
            child.join(5.0)
        if child.is_alive():
            child.kill()
        child.join()
        os.unlink(path)


def _beside(compile, args) -> None:
    """The second process of :func:`compiled_beside`."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.environ.pop(COMPILING_BESIDE, None)  # it must not wait for itself
    try:
        compile(*args)
    except Exception:  # noqa: BLE001 -- reported by the command's own process, which compiles it then
        os._exit(1)


def _wait_for_beside() -> bool:
    """Wait for the second process of :func:`compiled_beside` to end, if one is compiling; whether one was."""
    path = os.environ.get(COMPILING_BESIDE)
    if not path:
        return False
    import fcntl

    try:
        with open(path, "rb") as f:
            fcntl.flock(f, fcntl.LOCK_SH)  # granted once the compiling process has ended
    except OSError:  # the block has ended and removed the file
        return False
    return True


def together_cached(kernel, plant: str) -> bool:
    """Whether numba's cache holds, for this CPU, ``kernel`` (:func:`soarobot.simulation.loop._run`) compiled as the one
    loop of all laws (its law argument a ``Together`` state, :func:`compile_laws_together`) on ``plant``
    ("mujoco", "soa": its argument not None). True when that cannot be read: then nothing is compiled beside."""
    from numba.core import types

    try:
        names = list(inspect.signature(kernel.py_func).parameters)
        law, physics = names.index(LAW_ARGUMENT), names.index(PHYSICS_SLOTS[plant])
        signatures = _cached_signatures(kernel, kernel.targetctx.codegen().magic_tuple())
    except (AttributeError, KeyError, OSError, EOFError, ValueError, TypeError):
        return True
    return any(
        isinstance(sig, tuple)
        and getattr(getattr(sig[law], "instance_class", None), "__name__", None) == "Together"
        and sig[physics] != types.none
        for sig in signatures
    )


def source_stamp(path: str) -> bytes:
    """A source file's stamp as numba (0.68) records a kernel's own: the SHA-256 of its content, so that a
    reinstall that writes the same file anew (a new modification time) keeps the cache. Every soarobot kernel's
    cache adds the stamps of the files whose code it can hold (soarobot.foundation._numba_cache)."""
    st = os.stat(path)
    return _content_hash(path, st.st_mtime, st.st_size)


@functools.lru_cache(maxsize=None)
def _content_hash(path: str, mtime: float, size: int) -> bytes:
    # keyed by the modification time and size too, so that a file changed while the process runs is read again
    import hashlib

    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).digest()
