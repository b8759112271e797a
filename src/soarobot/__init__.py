"""soarobot: Spatial Operator Algebra models of serial robots, validated against Pinocchio and MuJoCo.

The public API is importable from here; the modules say which thesis chapter they implement.
"""

from .chain import SerialChain, check_link_inertia
from .dynamics import (GRAVITY, Operators, bias_forces, coriolis_matrix, forward_dynamics, forward_dynamics_batch,
                       gravity_torques, inverse_dynamics, inverse_dynamics_batch, kinetic_energy, mass_matrix,
                       mass_matrix_batch, mass_regressor, operators, tip_acceleration)
from .errors import SoarobotError
from .kinematics import (Kinematics, damped_pinv, forward_kinematics, inverse_kinematics, jacobian,
                         link_velocities, tip_pose, velocity_ik)
from .robots import (chain_from_parameters, irb6620_mjcf_path, irb6620_parameter_path, irb6620_scene_path,
                     irb6620_urdf_path, load_irb6620, load_robot)

__version__ = "0.1.0"

__all__ = [
    "GRAVITY", "Kinematics", "Operators", "SerialChain", "SoarobotError", "bias_forces", "check_link_inertia",
    "coriolis_matrix", "damped_pinv", "forward_dynamics", "forward_kinematics", "gravity_torques",
    "inverse_dynamics", "inverse_kinematics", "jacobian", "kinetic_energy", "link_velocities", "mass_matrix",
    "mass_regressor", "operators", "tip_acceleration", "tip_pose", "velocity_ik",
    "chain_from_parameters", "irb6620_mjcf_path", "irb6620_parameter_path", "irb6620_scene_path",
    "irb6620_urdf_path", "load_irb6620", "load_robot",
    "inverse_dynamics_batch", "mass_matrix_batch", "forward_dynamics_batch",
]
