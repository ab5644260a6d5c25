"""One oil film: the finite-length Reynolds solution (grid, solver), its dimensionless table
and the short-bearing law, and the film forces and friction torques built from them.
"""
