"""The SOA recursions on a chain's compiled model: kinematics, IK, dynamics, regressors; export and validation."""
