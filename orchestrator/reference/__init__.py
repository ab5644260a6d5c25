"""The monolithic reference: the physics of a system file as one ODE, integrated with scipy,
from the same cores the FMUs wrap (verification of the co-simulation).
"""
