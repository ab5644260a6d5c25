"""Static analysis of the floating ring bearing: equilibrium under a load (ring speed from the
torque balance) and linearized film coefficients.
"""
