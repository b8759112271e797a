"""The built-in laws, which the compiled closed loop can run: one module of this package each, listed in LAWS.

A law's module defines ``State`` (a NamedTuple of the controller's own arrays; every law's has ``limits``,
``demand``, ``tau`` and ``saturated``, an adaptive law's ``m_hat``), ``work(state)`` (its work arrays, made once
per stretch of the loop), ``step(state, work, q, qd, qdd, q_des, qd_des, qdd_des)`` (one control period, the
saturation included; False when an input or the torque is not finite), ``Held, HeldType, hold, python_step
= base.law_entries(__name__)`` (its state and work as one object, and its step called from Python) and
``CONTROLLER``, its :class:`~soarobot.control.base.Controller` subclass, whose instances hold their ``state``.
This module registers each (:func:`soarobot.control.base.register_law`).

The loop (:mod:`soarobot.simulation.loop`) calls :func:`law_work`, :func:`law_step` and :func:`law_outputs` (of
:mod:`soarobot.control.base`), which numba resolves by the state's type (``numba.extending.overload``): the
loop is compiled once per law, with that law's kernels alone; each law's ``python_step`` alike. A :class:`Together`
state (its law by number, and one state of every law that joins it) gives the one loop of all laws, the law chosen
at run time, which a command that runs several laws compiles once
(:func:`soarobot.foundation.warmup.compile_laws_together`). A law whose module sets ``TOGETHER = False`` (the
full-vector laws, whose kernel would lengthen that compile for every command) keeps its own loop there too.
Two modules may share one ``State`` (and so one step and one compiled loop), as the full-vector laws do.
"""

from __future__ import annotations

import importlib
from typing import NamedTuple

from numba.extending import overload

from . import base
from .base import law_outputs, law_step, law_work  # noqa: F401 - the loop's entry points, resolved by state type

# The modules of the built-in laws, in the order of Together's states. A new law is one module and one line here.
LAWS = (
    "ctc",  # computed torque
    "craig",  # Craig's adaptive computed torque
    "slotine_li",  # Slotine–Li, adaptive
    "pdg",  # PD + gravity
    "passivity",  # Slotine–Li's passivity-based law, not adaptive
    "consistent",  # Slotine–Li on the full parameter vector, consistent estimates (control.adaptive)
    "consistent_craig",  # Craig's law on the full parameter vector (the same kernel as "consistent")
)
MODULES = tuple(importlib.import_module(f"{__package__}.{name}") for name in LAWS)
BUILT_IN = tuple(m.CONTROLLER for m in MODULES)
for _m in MODULES:
    base.register_law(_m)
# the laws of the one loop of all laws, in Together's order: every law whose module does not set TOGETHER = False
JOINED = tuple(m for m in MODULES if getattr(m, "TOGETHER", True))
JOINED_CLASSES = tuple(m.CONTROLLER for m in JOINED)


class Together(NamedTuple):
    """The state of the one loop of all laws: ``which`` (an index into JOINED) runs, with ``states`` one state of
    every law of JOINED (the others' placeholders, never stepped)."""

    which: int
    states: tuple


def state_for(controller, together: bool):
    """The state the loop takes for ``controller`` (of a BUILT_IN class): its own, or with ``together`` (for a
    law of JOINED) a :class:`Together` of it and a placeholder of every other law of JOINED around the same
    model."""
    if not together or type(controller) not in JOINED_CLASSES:
        return controller.state
    which = JOINED_CLASSES.index(type(controller))
    states = tuple(
        controller.state if i == which else cls(controller.model, dt=controller.dt).state
        for i, cls in enumerate(JOINED_CLASSES)
    )
    return Together(which, states)


def _is_together(state_type) -> bool:
    return getattr(state_type, "instance_class", None) is Together


def _each_law(body: str, fallback: str) -> str:
    """impl source for a Together state: ``body`` for law i = state.which (``fallback`` after the last law, never
    reached, so that every path returns the same type)."""
    lines = [
        f"    {'if' if i == 0 else 'elif'} state.which == {i}:\n        return {body.format(i=i)}"
        for i in range(len(JOINED))
    ]
    return "\n".join(lines) + f"\n    return {fallback}\n"


def _compile(signature: str, src: str, names: dict):
    namespace = dict(names)
    exec(f"def impl{signature}:\n{src}", namespace)  # noqa: S102 - source made here from LAWS' length only
    return namespace["impl"]


@overload(law_work)
def _together_work(state):
    if _is_together(state):
        items = ", ".join(f"law_work(state.states[{i}])" for i in range(len(JOINED)))
        return _compile("(state)", f"    return ({items},)\n", {"law_work": law_work})
    return None


@overload(law_step)
def _together_step(state, work, q, qd, qdd, q_des, qd_des, qdd_des):
    if _is_together(state):
        src = _each_law("law_step(state.states[{i}], work[{i}], q, qd, qdd, q_des, qd_des, qdd_des)", "False")
        return _compile("(state, work, q, qd, qdd, q_des, qd_des, qdd_des)", src, {"law_step": law_step})
    return None


@overload(law_outputs)
def _together_outputs(state):
    if _is_together(state):
        src = _each_law("law_outputs(state.states[{i}])", "law_outputs(state.states[0])")
        return _compile("(state)", src, {"law_outputs": law_outputs})
    return None
