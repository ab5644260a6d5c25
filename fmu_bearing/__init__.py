"""Full-floating ring bearing: finite-length Reynolds films, dimensionless tables, ring dynamics.

The physics modules of this package use relative imports only and depend on numpy, scipy and
numba alone, so that they can be shipped inside an FMU under another package name.
"""
from .numba_source_stamp import register_source_tree as _register_source_tree

# the kernels here call each other across modules: stamp their numba cache entries with the
# whole package (a change to film/global_forces.py alone must recompile the ring's kernels)
_register_source_tree(__path__[0], __path__)
