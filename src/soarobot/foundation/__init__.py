"""The layer everything stands on: errors, input checks, run folders, plots, the MuJoCo C API, numba's cache."""
