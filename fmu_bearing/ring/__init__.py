"""The floating ring's dynamics between its two films: state, residual, SDIRK integration
within a macro step and the step's linearization (numba kernels).
"""
