"""The mathematics of the paper, FMI-free: plant, E-SSPC, nonlinear H∞, trajectories, metrics.

Only the standard library and numpy are used here, so that the FMUs that bundle this package
run wherever Python and numpy do.
"""
