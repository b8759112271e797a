"""soarobot: Spatial Operator Algebra models of serial robots, validated against Pinocchio and MuJoCo.

The public API is importable from here; the modules say which thesis chapter they implement.
"""

from importlib import import_module as _import_module

# Public names and the module that defines each. They are imported on first use (PEP 562), so that
# `import soarobot.cli` -- every `soarobot` command line -- does not load numba, Pinocchio or MuJoCo before
# it knows which command runs.
_EXPORTS = {
    "model.chain": ("SerialChain", "check_link_inertia"),
    "recursions.dynamics": (
        "GRAVITY",
        "Operators",
        "bias_forces",
        "coriolis_matrix",
        "forward_dynamics",
        "gravity_torques",
        "inverse_dynamics",
        "kinetic_energy",
        "mass_matrix",
        "mass_regressor",
        "operators",
        "tip_acceleration",
        "tip_force_torques",
        "inverse_dynamics_batch",
        "mass_matrix_batch",
        "forward_dynamics_batch",
    ),
    "foundation.errors": ("SoarobotError", "SoarobotWarning"),
    "recursions.kinematics": ("Kinematics", "forward_kinematics", "jacobian", "link_velocities", "tip_pose"),
    "recursions.frames": ("frame_pose", "frame_jacobian"),
    "model.tree": ("KinematicTree",),
    "recursions.ik": ("damped_pinv", "inverse_kinematics", "velocity_ik"),
    "model.robots": (
        "chain_from_parameters",
        "irb6620_mjcf_path",
        "irb6620_parameter_path",
        "irb6620_scene_path",
        "irb6620_urdf_path",
        "load_irb6620",
        "load_robot",
    ),
    "control.trajectories": ("JointSine", "Quintic", "TipEllipse", "TableTrajectory", "check_trajectory"),
    "control": ("ComputedTorque", "AdaptiveComputedTorque", "SlotineLi", "PDGravity", "Passivity", "make_controller"),
    "plant": ("MujocoPlant", "SoaPlant", "PlantDiverged"),
    "simulation.simulator": ("simulate", "SimulationResult"),
    "simulation.scenario": ("run_scenario", "simulate_scenario", "Scenario", "make_trajectory", "make_plant"),
    "control.base": ("Controller", "check_loop"),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}


def __getattr__(name):
    if name not in _WHERE:
        raise AttributeError(f"module 'soarobot' has no attribute {name!r}")
    value = getattr(_import_module(f".{_WHERE[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_WHERE))


__version__ = "0.1.0"

__all__ = sorted(_WHERE)
