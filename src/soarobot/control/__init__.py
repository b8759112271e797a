"""Joint-space tracking controllers (thesis ch. 4 and 5), each holding the SOA model it believes in.

Every controller has the same interface (:class:`~soarobot.control.base.Controller`), used by both plants of
:mod:`soarobot.plant`:

- ``reset(q0, qd0)`` before a run (adaptive estimates back to the model's masses, gains that depend on
  M(q0) fixed);
- ``torque(q, qd, qdd, q_des, qd_des, qdd_des) -> tau`` once per control period, which returns the torque sent
  to the actuators, saturated at the model's effort limits; ``demand`` holds the unsaturated torque and
  ``saturated`` the per-joint flags of the last call; adaptive controllers update their link-mass estimates
  (``phi_hat``, the record's name for m̂) in discrete time at the control period ``dt``.

Each built-in law is one module of this package (its named state, its compiled step, its controller class),
listed in :mod:`soarobot.control.registry`, through which the compiled closed loop knows them.
"""

from __future__ import annotations

from ..foundation.checks import check_parameters
from ..foundation.errors import SoarobotError
from .base import CLEARLY_UNSTABLE, Controller, check_loop, loop_poles
from .craig import AdaptiveComputedTorque
from .ctc import ComputedTorque
from .passivity import Passivity
from .pdg import PDGravity
from .registry import BUILT_IN, LAWS
from .slotine_li import SlotineLi

CONTROLLERS = {c.name: c for c in BUILT_IN}  # what make_controller finds by name
# the laws' numbers before the registry, kept for code that named them: their index in registry.LAWS
LAW_CTC, LAW_CRAIG, LAW_SLOTINE_LI, LAW_PDG = (LAWS.index(m) for m in ("ctc", "craig", "slotine_li", "pdg"))

__all__ = [
    "AdaptiveComputedTorque",
    "BUILT_IN",
    "CLEARLY_UNSTABLE",
    "CONTROLLERS",
    "ComputedTorque",
    "Controller",
    "LAW_CRAIG",
    "LAW_CTC",
    "LAW_PDG",
    "LAW_SLOTINE_LI",
    "PDGravity",
    "Passivity",
    "SlotineLi",
    "check_loop",
    "loop_poles",
    "make_controller",
]


def make_controller(name: str, model, **params) -> Controller:
    """The controller called ``name`` (one of :data:`CONTROLLERS`: ctc, act, slotine-li, pdg, passivity,
    slotine-li-full, act-full) around ``model``, with keyword parameters."""
    if name not in CONTROLLERS:
        raise SoarobotError(f"unknown controller {name!r}; choose one of {sorted(CONTROLLERS)}")
    check_parameters(CONTROLLERS[name], params, f"controller {name!r}", skip=("self", "model"))
    return CONTROLLERS[name](model, **params)
