"""Timing soarobot against Pinocchio and MuJoCo side by side (``soarobot bench``)."""
