"""The closed loop: a run described by names and numbers (scenario), the reference and compiled loops, results."""
