"""The simulated robot a controller drives, and the imperfections of a real one.

- :mod:`.base`: what every plant shares (the zero-order hold, the measurement, the compiled parts the closed
  loop calls, :class:`Plant`, :class:`PlantDiverged`);
- :mod:`.soa`: the SOA model itself as the plant; :mod:`.mujoco`: the MJCF in MuJoCo, the true robot;
  :mod:`.payload`: a MuJoCo plant whose payload changes during the run;
- :mod:`.sensing`, :mod:`.actuation`, :mod:`.elastic`, :mod:`.realistic`: the realistic measurement and
  actuation chain, joint elasticity and Stribeck friction, and their presets; :mod:`.disturbances`: the tip
  force and joint torque over time; :mod:`.uncertainty`: the true robot of a run whose model is wrong.
"""

from .base import Measurement, Plant, PlantDiverged, PlantState
from .mujoco import MujocoPlant
from .payload import PayloadEvent, PayloadPlant
from .soa import SoaPlant

__all__ = [
    "Measurement",
    "MujocoPlant",
    "PayloadEvent",
    "PayloadPlant",
    "Plant",
    "PlantDiverged",
    "PlantState",
    "SoaPlant",
]
