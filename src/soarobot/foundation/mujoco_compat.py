"""The one place that absorbs MuJoCo API changes across the versions soarobot supports, and reaches MuJoCo's
C functions for compiled code.

Supported: MuJoCo 3.14 to 4.x (pyproject.toml). Earlier versions compile an MJCF's full inertia matrices
to a relative error of 2e-7 to 6e-7, where the three-way validation's tolerance is 1e-8; 3.14 and later
agree with the SOA model to 1e-15. ``mj_fullM`` takes ``(model, data, dst)``, and ``MjData.qM`` is not used
(4.x removed it from the Python bindings). CHANGELOG.md lists the versions the suite was run on.
"""

from __future__ import annotations

# mujoco is imported where it is used: soarobot.simulation.loop imports this module for mj_call, and importing soarobot
# does not load MuJoCo.
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic


def dense_mass_matrix(model, data) -> np.ndarray:
    """The joint-space mass matrix M(q) (nv×nv, armature included) at the state last computed in ``data``
    (call ``mj_forward`` or at least ``mj_crb`` first)."""
    import mujoco

    dst = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, dst)
    return dst


# ---------------------------------------------------------------------------------------------------------
# MuJoCo's C functions for compiled code
# ---------------------------------------------------------------------------------------------------------
# The compiled closed loop (soarobot.simulation.loop) calls mj_step and mj_forward itself, on the model and data the
# Python bindings allocated: their ``_address`` is the mjModel*/mjData* pointer. The functions come from
# the library the bindings load (shipped inside the mujoco package), so both act on the same structs. Their
# addresses reach compiled code as plain int64 arguments, called through :func:`mj_call`: nothing but integers
# is unboxed, and no address is a constant of the machine code, so the kernels that call them can be cached.
# Pointers travel as int64, which the 64-bit calling conventions pass exactly like pointers.
def _call_codegen(ints: int):
    """The code of a call ``function(model, data, *ints)``: two pointers (int64) and ``ints`` C ints (int32)."""

    def codegen(context, builder, signature, args):
        address, m, d, *rest = args
        i64, i32 = ir.IntType(64), ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i64, i64] + [i32] * ints)
        builder.call(builder.inttoptr(address, fnty.as_pointer()), [m, d] + [builder.trunc(x, i32) for x in rest])
        return context.get_dummy_value()

    return codegen


def _all_integers(*ts) -> bool:
    return all(isinstance(t, types.Integer) for t in ts)


@intrinsic
def mj_call(typingctx, function, model, data):
    """``function(model, data)`` in compiled code, for the address of a C function
    ``void f(const mjModel*, mjData*)`` and the two struct addresses, all int64."""
    if not _all_integers(function, model, data):
        return None
    return types.void(types.int64, types.int64, types.int64), _call_codegen(0)


@intrinsic
def mj_call_int(typingctx, function, model, data, a):
    """``function(model, data, a)`` for ``void f(const mjModel*, mjData*, int)`` (mj_RungeKutta)."""
    if not _all_integers(function, model, data, a):
        return None
    return types.void(types.int64, types.int64, types.int64, types.int64), _call_codegen(1)


@intrinsic
def mj_call_int2(typingctx, function, model, data, a, b):
    """``function(model, data, a, b)`` for ``void f(const mjModel*, mjData*, int, int)`` (mj_forwardSkip)."""
    if not _all_integers(function, model, data, a, b):
        return None
    return types.void(types.int64, types.int64, types.int64, types.int64, types.int64), _call_codegen(2)


@intrinsic
def mj_call_ft(typingctx, function, model, data, force, torque, point, body, target):
    """``function(model, data, force, torque, point, body, target)`` for mj_applyFT, ``void f(const mjModel*,
    mjData*, const mjtNum force[3], const mjtNum torque[3], const mjtNum point[3], int body, mjtNum* qfrc_target)``:
    the arrays by address (``a.ctypes.data``), all int64."""
    if not _all_integers(function, model, data, force, torque, point, body, target):
        return None

    def codegen(context, builder, signature, args):
        address, m, d, f, t, p, b, q = args
        i64, i32 = ir.IntType(64), ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i64] * 5 + [i32, i64])
        builder.call(builder.inttoptr(address, fnty.as_pointer()), [m, d, f, t, p, builder.trunc(b, i32), q])
        return context.get_dummy_value()

    return types.void(*([types.int64] * 8)), codegen


def _library_path() -> str | None:
    import glob
    import os

    import mujoco

    here = os.path.dirname(mujoco.__file__)
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(glob.glob(os.path.join(here, pattern)))
        if found:
            return found[0]
    return None


_LIBRARY = None
_C_FUNCTIONS: tuple | None = None
_C_FUNCTIONS_WHY: str | None = None


def _addresses(names) -> tuple:
    import ctypes

    return tuple(int(ctypes.cast(getattr(_LIBRARY, name), ctypes.c_void_p).value) for name in names)


def c_functions():
    """The addresses (int) of mj_step and mj_forward, for :func:`mj_call` in compiled code, or None when they
    cannot be had here (see :func:`c_functions_unavailable`)."""
    global _LIBRARY, _C_FUNCTIONS, _C_FUNCTIONS_WHY
    if _C_FUNCTIONS is None and _C_FUNCTIONS_WHY is None:
        import ctypes

        path = _library_path()
        if ctypes.sizeof(ctypes.c_void_p) != 8:
            _C_FUNCTIONS_WHY = "not a 64-bit Python"
        elif path is None:
            import mujoco

            _C_FUNCTIONS_WHY = f"no MuJoCo library found next to {mujoco.__file__}"
        else:
            try:
                _LIBRARY = ctypes.CDLL(path)
                _C_FUNCTIONS = _addresses(("mj_step", "mj_forward"))
            except (OSError, AttributeError) as e:
                _C_FUNCTIONS_WHY = f"MuJoCo library {path} could not be used: {e}"
    return _C_FUNCTIONS


def c_force_functions() -> tuple:
    """The addresses of (mj_kinematics, mj_comPos, mj_applyFT), with which the compiled loop applies a tip force as
    the MuJoCo plant does (``MujocoPlant._apply_disturbance``); call only when :func:`c_functions` is not None."""
    return _addresses(("mj_kinematics", "mj_comPos", "mj_applyFT"))


def c_functions_unavailable() -> str | None:
    """Why :func:`c_functions` gives None, or None if it does not."""
    c_functions()
    return _C_FUNCTIONS_WHY


# mj_step is mj_checkPos, mj_checkVel, mj_forward, mj_checkAcc, then the integrator (MuJoCo's documentation gives
# its implementation): its parts, to call with the forward pass's position and velocity stages skipped.
_INTEGRATORS = {
    "rk4": ("mj_RungeKutta", 4),
    "euler": ("mj_Euler", 0),
    "implicit": ("mj_implicit", 0),
    "implicitfast": ("mj_implicit", 0),
}
_STEP_PARTS: dict = {}


def c_step_parts(integrator: str) -> tuple:
    """mj_step in parts for compiled code, for ``integrator`` (a MujocoPlant integrator name): the addresses of
    (mj_checkPos, mj_checkVel, mj_checkAcc, mj_forwardSkip), mjSTAGE_VEL, the integrator's function (mj_Euler,
    mj_RungeKutta or mj_implicit) and the stage count it takes (4 for mj_RungeKutta, else 0: none). All zeros
    when they cannot be had (the caller then calls mj_step)."""
    if integrator not in _STEP_PARTS:
        import mujoco

        parts = (0,) * 7
        if c_functions() is not None and integrator in _INTEGRATORS:
            name, stages = _INTEGRATORS[integrator]
            try:
                *checks, skip, integrate = _addresses(
                    ("mj_checkPos", "mj_checkVel", "mj_checkAcc", "mj_forwardSkip", name)
                )
                parts = (*checks, skip, int(mujoco.mjtStage.mjSTAGE_VEL), integrate, stages)
            except AttributeError:
                pass
        _STEP_PARTS[integrator] = parts
    return _STEP_PARTS[integrator]
