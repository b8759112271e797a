"""The numba plumbing of the per-call kernels: the dispatcher settings of an API kernel, its compiled entry
point, zero-copy views of a workspace, the cheap input checks, and the type aliases they share; numba's ``njit``
for every soarobot module, with the cache made process-safe (:mod:`soarobot.foundation._numba_cache`). Private to the
package; docs/performance.md says why each trick is there and what it saves.
"""

from __future__ import annotations

import functools
import inspect
import math
from typing import Callable, TypeVar

import numpy as np

# numba's cache, safe for processes compiling at once, before any kernel is compiled or loaded; every soarobot
# module takes its njit from here (tests/test_numba_cache.py checks that none takes it from numba)
from . import _numba_cache  # noqa: F401
from numba import njit
from numba.core import cgutils, types
from numba.core.imputils import impl_ret_borrowed
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

from .checks import MAX_ABS, as_vector
from .errors import SoarobotError


@njit(cache=True)
def finite(x):
    """Whether every entry of the vector x is finite (checked inside the kernels, where it costs nothing)."""
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
    return True


# How the public functions call these kernels, and why (the dispatcher's cost per argument, NRT, the entry
# point): docs/performance.md, "How a public call reaches its kernel".
F64_1D, F64_2D = "float64[::1]", "float64[:, ::1]"


def api_kernel(*arrays: str):
    """njit with caching and without NRT, for a kernel that only ever runs with the given argument types
    (numba's type strings): compiled (or loaded from numba's cache) on its first call through :func:`prime`,
    and never for other types, so that a wrong array is a TypeError at the dispatcher rather than a new
    compilation."""

    def wrap(fn):
        kernel = njit(cache=True, _nrt=False)(fn)
        kernel._can_compile = False  # what disable_compile() sets; it refuses a dispatcher with no signature yet
        kernel._api_signature = f"boolean({', '.join(arrays)})"
        return kernel

    return wrap


def prime(kernel) -> None:
    """Compile ``kernel`` (an :func:`api_kernel`) for its one signature, or load it from the cache."""
    if not kernel.overloads:
        kernel._can_compile = True
        try:
            kernel.compile(kernel._api_signature)
        finally:
            kernel._can_compile = False


# F64_DTYPE: the one native float64 descriptor, which a public function tests with `is` before it calls an
# entry point (lazy_entry) directly; docs/performance.md says why.
F64_DTYPE = np.dtype(np.float64)


def lazy_entry(kernel, namespace: dict, name: str):
    """A stand-in for the entry point of ``kernel`` (an :func:`api_kernel`), bound to ``name`` in ``namespace``
    (a module's globals): its first call compiles the kernel (or loads it from the cache) and binds the entry
    point itself to ``name`` in its place, so that the public function looks it up as one global."""

    def first_call(*args):
        prime(kernel)
        entry = namespace[name] = kernel.overloads[kernel.signatures[0]].entry_point
        return entry(*args)

    return first_call


@intrinsic
def view(typingctx, w, start, shape):
    """The C-contiguous array of ``shape`` (a tuple of integers) that starts at entry ``start`` (in memory order)
    of the C-contiguous array w, without a copy and without a check (the caller checks that w is large enough).
    numba's reshape of a slice calls a helper in C for each view: a fifth of the mass-matrix kernel at n = 6."""
    if not (
        isinstance(w, types.Array)
        and w.layout == "C"
        and isinstance(start, types.Integer)
        and isinstance(shape, types.UniTuple)
        and isinstance(shape.dtype, types.Integer)
    ):
        return None
    view = w.copy(ndim=shape.count, layout="C")

    def codegen(context, builder, sig, args):
        src = make_array(sig.args[0])(context, builder, args[0])
        out = make_array(sig.return_type)(context, builder)
        dims = [context.cast(builder, d, shape.dtype, types.intp) for d in cgutils.unpack_tuple(builder, args[2])]
        strides, step = [], src.itemsize
        for d in reversed(dims):  # row-major: the last index is the fastest
            strides.insert(0, step)
            step = builder.mul(step, d)
        data = builder.gep(src.data, [context.cast(builder, args[1], sig.args[1], types.intp)])
        populate_array(
            out, data=data, shape=dims, strides=strides, itemsize=src.itemsize, meminfo=src.meminfo, parent=None
        )
        return impl_ret_borrowed(context, builder, sig.return_type, out._getvalue())

    return view(w, start, shape), codegen


@njit(cache=True, inline="always")
def block(w, start, n, m):
    """The (n, m) array of the workspace w from entry ``start`` (a view: nothing is allocated)."""
    return view(w, start, (n, m))


@njit(cache=True, inline="always")
def block3(w, start, n):
    """The (n, 3, 3) array of the workspace w from entry ``start`` (a view)."""
    return view(w, start, (n, 3, 3))


@njit(cache=True)
def bounded(x):
    """Whether no entry of the vector x is beyond checks.MAX_ABS (a NaN fails the comparison)."""
    for i in range(x.shape[0]):
        if not abs(x[i]) <= MAX_ABS:
            return False
    return True


@njit(cache=True)
def fits(x, n):
    """Whether the vector x has length n, no entry beyond checks.MAX_ABS, and the layout its type says:
    contiguous and aligned (always so through the dispatcher; through an entry point, see lazy_entry, only
    this check ensures it)."""
    return x.shape[0] == n and x.strides[0] == 8 and x.ctypes.data % 8 == 0 and bounded(x)


@njit(cache=True)
def apart(out, x):
    """Whether the output array ``out`` shares no memory with the input vector ``x`` (both contiguous)."""
    a, b = out.ctypes.data, x.ctypes.data
    return a + 8 * out.size <= b or b + 8 * x.size <= a


nd, empty = np.ndarray, np.empty


def checked_call(kernel, A, named, out, shape):
    """The slow path of a public call: each input of ``named`` (array, name) converted and checked by
    :func:`soarobot.foundation.checks.as_vector` (one SoarobotError naming it), copied so that it is contiguous, writable
    and apart from ``out``; ``out`` checked, never converted (the result must land in the caller's array);
    then ``kernel`` (an :func:`api_kernel`) called on them with the api model A."""
    n = shape[-1]
    args = [np.array(as_vector(x, n, name), dtype=np.float64, order="C") for x, name in named]
    if out is None:
        out = np.empty(shape)
    elif not (
        type(out) is nd
        and out.dtype == np.float64
        and out.shape == shape
        and out.flags.c_contiguous
        and out.flags.writeable
    ):
        what = (
            type(out).__name__
            if not isinstance(out, np.ndarray)
            else f"{out.dtype} {out.shape}"
            + ("" if out.flags.c_contiguous else " not contiguous")
            + ("" if out.flags.writeable else " read-only")
        )
        raise SoarobotError(f"out must be a writable, contiguous float64 numpy array of shape {shape}, got {what}")
    prime(kernel)
    if not kernel(A, *args, out):
        raise AssertionError("a kernel refused inputs that soarobot.foundation.checks accepts")
    return out


_F = TypeVar("_F", bound=Callable)

# The public call, written once: the model kept with the chain (a KeyError only on the first call), exact
# ndarrays straight to the kernel, and whatever it refuses to checked_call. It is generated as source rather
# than made a closure over *args, so that each public function is the plain code it was by hand: a call through
# a generic wrapper costs a frame and a tuple more (docs/performance.md, "The public-call wrapper").
_VECTOR_CALL = """
def {name}{params}:
    try:
        A, n, z, shape, jshape = chain._cache[{key!r}]{gravity}
    except KeyError:
        A, n, z, shape, jshape = {model}(chain)
{before}    res = _empty({alloc}) if out is None else out
    if {exact} and (out is None or type(out) is _nd):
        try:
            if {kernel}(A, {call}, res):
                return res
        except TypeError:
            pass
    return _checked_call({kernel}, A, {named}, out, {shape})
"""
# ... and for a function of q alone with an entry point (lazy_entry) for the call without ``out``
_ENTRY_CALL = """
def {name}{params}:
    try:
        A, n, z, shape, jshape = chain._cache[{key!r}]
    except KeyError:
        A, n, z, shape, jshape = {model}(chain)
    if type(q) is _nd:
        if out is None:
            if q.ndim == 1 and q.dtype is _F64_DTYPE:  # the types the entry point may be given (lazy_entry)
                res = _empty({alloc})
                if {entry}(A, q, res):
                    return res
        elif type(out) is _nd:
            try:
                if {kernel}(A, q, out):
                    return out
            except TypeError:
                pass
    return _checked_call({kernel}, A, ((q, "q"),), out, {alloc})
"""


_HELPERS = {"_nd": nd, "_empty": empty, "_checked_call": checked_call, "_F64_DTYPE": F64_DTYPE}


def public_call(
    kernel: str,
    inputs: str = "",
    *,
    model: str = "_api_model",
    key: str = "api",
    gravity: bool = True,
    shape: str = "vector",
    call: str | None = None,
    named: str | None = None,
    before: str = "",
    entry: str | None = None,
) -> Callable[[_F], _F]:
    """Decorator: the public function whose signature and docstring are the decorated stub's, over the API
    kernel named ``kernel`` (a global of the stub's module, as are ``model`` and ``entry``, looked up at call time
    as a hand-written function would; the code is compiled in the module's globals, where lazy_entry rebinds an
    entry point, and binds there the four helpers it calls, :data:`_HELPERS`).

    ``inputs``: the array arguments (space-separated), each passed straight when it is an exact ndarray and
    named to :func:`checked_call` otherwise; ``call`` and ``named`` replace their default argument list and
    (array, name) pairs; ``before``: a line computed first. ``key``: the entry of ``chain._cache`` that holds
    the api model tuple (A, n, zeros, mass-matrix shape, Jacobian shape), made by ``model`` (also for a
    ``gravity`` other than the default). ``shape``: "vector" (n), "matrix" (n, n) or "jacobian" (6, n), the
    result's. With ``entry`` (a function of q alone), the call without ``out`` goes to that entry point."""
    alloc = {"vector": "n", "matrix": "shape", "jacobian": "jshape"}[shape]
    names = inputs.split()

    def make(stub: _F) -> _F:
        sig = inspect.signature(stub)
        bare = sig.replace(
            parameters=[p.replace(annotation=inspect.Parameter.empty) for p in sig.parameters.values()],
            return_annotation=inspect.Signature.empty,
        )
        fields = dict(name=stub.__name__, params=bare, key=key, model=model, alloc=alloc, kernel=kernel, entry=entry)
        if entry is not None:
            src = _ENTRY_CALL.format(**fields)
        else:
            src = _VECTOR_CALL.format(
                **fields,
                gravity=f" if gravity is None else {model}(chain, gravity)" if gravity else "",
                before=f"    {before}\n" if before else "",
                exact=" and ".join(f"type({x}) is _nd" for x in names),
                call=call or ", ".join(names),
                named=named or "(" + "".join(f"({x}, {x!r}), " for x in names) + ")",
                shape="(n,)" if shape == "vector" else alloc,
            )
        namespace = stub.__globals__
        for k, v in _HELPERS.items():
            if namespace.setdefault(k, v) is not v:
                raise AssertionError(f"{stub.__module__}.{k} is not the helper public_call binds under that name")
        exec(compile(src, f"<public_call {stub.__module__}.{stub.__name__}>", "exec"), namespace)  # noqa: S102
        return functools.wraps(stub)(namespace[stub.__name__])

    return make


# The other entry points (tip_acceleration, the controllers' torque) convert with asarray, order "C" (one
# memory layout for the kernels, so that no call recompiles them) and check the shape; the kernel checks
# finiteness and returns False, and reject then names the bad entry.
asarray, F64 = np.asarray, np.float64


def reject(n: int, *named) -> None:
    """Raise the :class:`SoarobotError` of :func:`checks.as_vector` for the first of the (array, name) pairs
    that has the wrong shape or an entry that is not finite."""
    for a, name in named:
        as_vector(a, n, name)
    raise AssertionError("a kernel reported a non-finite input that as_vector accepts")
