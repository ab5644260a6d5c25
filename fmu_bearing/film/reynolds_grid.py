"""Finite-volume grid for the dimensionless Reynolds equation of a plain journal film.

Coordinates (see docs/film_model.md):

* ``phi`` in [0, 2 pi): circumferential angle measured from the line of centres at the
  point of *maximum* film thickness, in the direction of positive rotation, so that the
  dimensionless film thickness is ``H = h / C = 1 + eps cos(phi)`` and the minimum film
  sits at ``phi = pi``.
* ``Z`` in [-1, 1]: axial coordinate ``z / (B/2)``.  Without journal tilt the film is
  symmetric about ``Z = 0``, so only the half ``Z`` in [0, 1] is solved, with a zero-flux
  (symmetry) condition at ``Z = 0`` and ambient pressure at the edge ``Z = 1``.

The circumferential nodes are uniform in a computational coordinate ``xi`` and mapped by
``phi = xi + beta sin(xi)``; ``beta`` grows with ``eps`` so that nodes cluster around the
minimum film thickness, where the pressure peak becomes narrow as ``eps -> 1`` (its width
scales with ``sqrt(1 - eps)``).  The mapping is odd in ``xi``, so the grid is mirror
symmetric about ``phi = 0`` as needed for the ``omega_eff < 0`` symmetry.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Default grid: 120 circumferential nodes, 41 axial nodes over the full width
#: (21 on the solved half, the edge node included).
DEFAULT_N_PHI = 120
DEFAULT_N_Z_HALF = 20

#: Upper bound of the clustering parameter (``dphi/dxi`` at the minimum film >= 1 - BETA_MAX).
BETA_MAX = 0.9


@dataclass(frozen=True)
class GridSpec:
    """Resolution of the finite-volume grid.

    n_phi: circumferential nodes (periodic), n_z_half: axial intervals on the half width
    ``Z in [0, 1]`` (the full width then has ``2 n_z_half + 1`` nodes).
    """

    n_phi: int = DEFAULT_N_PHI
    n_z_half: int = DEFAULT_N_Z_HALF

    def __post_init__(self):
        if self.n_phi < 16 or self.n_phi % 4:
            raise ValueError(f"n_phi must be a multiple of 4 and >= 16, got {self.n_phi}")
        if self.n_z_half < 4:
            raise ValueError(f"n_z_half must be >= 4, got {self.n_z_half}")

    def refined(self, factor: int = 2) -> "GridSpec":
        return GridSpec(self.n_phi * factor, self.n_z_half * factor)

    def coarsened(self, factor: int = 2) -> "GridSpec":
        return GridSpec(self.n_phi // factor, self.n_z_half // factor)

    def as_dict(self) -> dict:
        return {"n_phi": self.n_phi, "n_z_half": self.n_z_half,
                "n_z_full": 2 * self.n_z_half + 1, "beta_max": BETA_MAX,
                "clustering": "phi = xi + beta sin(xi), beta = min(1 - sqrt(1 - eps), beta_max)"}


def clustering_beta(eps: float) -> float:
    """Grid clustering parameter: ``beta = min(1 - sqrt(1 - eps), BETA_MAX)``."""
    return min(1.0 - np.sqrt(max(1.0 - eps, 0.0)), BETA_MAX)


def phi_nodes_and_faces(n_phi: int, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Circumferential node angles ``phi_i`` (n) and face angles ``phi_{i+1/2}`` (n, the
    face between node i and i+1; the last one lies past 2 pi)."""
    beta = clustering_beta(eps)
    xi = 2.0 * np.pi * np.arange(n_phi) / n_phi
    xf = xi + np.pi / n_phi
    return xi + beta * np.sin(xi), xf + beta * np.sin(xf)
