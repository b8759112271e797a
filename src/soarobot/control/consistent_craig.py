"""Craig's law on the full parameter vector (:class:`~soarobot.control.consistent.ConsistentCraig`) as a law of
the compiled closed loop: the state, work arrays and step of :mod:`soarobot.control.consistent`, one kernel for
both full-vector laws (``State.craig`` chooses), so that the two share one compiled loop."""

from __future__ import annotations

from .consistent import (  # noqa: F401 - the law's parts
    TOGETHER,
    ConsistentCraig,
    Held,
    HeldType,
    State,
    Work,
    hold,
    python_step,
    step,
    work,
)

CONTROLLER = ConsistentCraig
