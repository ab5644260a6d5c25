"""The floating ring's dynamics between its two films (numba kernels), one concern a module:

* ``state``: states, parameters, packed arrays, work-array layout, status codes and the
  records the kernels pass (Bearing, Step, RingState, Results);
* ``residual``: journal/housing motion in a step, both films, the right-hand side of ring and
  mount, its Jacobian;
* ``dense_solve``: the small LU solver of the Newton and linearization matrices;
* ``integrate``: the SDIRK integration over a macro step;
* ``linearization``: the step-end outputs and the journal-force linearizations;
* ``kernels``: the entry points called from Python (step_kernel, advance_kernel,
  derivatives_kernel).
"""
