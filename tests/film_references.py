"""Independent references for the film tests (no code shared with fmu_bearing).

* :func:`long_bearing_full_film` -- the infinitely long 360 deg film.  On a periodic 1-D
  domain the cavitation condition only lifts the full-film (Sommerfeld) pressure by a
  constant until its minimum touches zero, which changes no force; the finite film with
  ambient pressure at its edges tends to it as B/D grows (error ~ D/B).
* :func:`reference_lcp_forces` -- a second finite-difference discretization of the
  *unsplit* Reynolds equation (uniform grid over the full width, right-hand side
  ``6 omega_eff dH/dphi + 12 eps_dot cos(phi)`` as written in [RotorNoise]), solved with a
  primal-dual active-set method and sparse LU instead of projected SOR.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.integrate import quad


def long_bearing_full_film(eps: float, alpha: float) -> tuple[float, float]:
    """(Phi_r, Phi_t) per unit squeeze velocity of the infinitely long film, for the source
    ``12 cos(phi + alpha)``: ``H^3 P' = 12 sin(phi + alpha) + K`` with K from periodicity,
    and ``Phi = (1/4) int_{-1}^{1} int P (cos, sin) dphi dZ = (1/2) int P (cos, sin) dphi``."""
    def h3(p):
        return (1.0 + eps * np.cos(p)) ** 3

    opts = dict(limit=400, epsabs=1e-10, epsrel=1e-10)
    k = -12.0 * quad(lambda p: np.sin(p + alpha) / h3(p), 0, 2 * np.pi, **opts)[0] / \
        quad(lambda p: 1.0 / h3(p), 0, 2 * np.pi, **opts)[0]
    # by parts: int P cos = -int P' sin, int P sin = int P' cos (periodic P)
    dp = lambda p: (12.0 * np.sin(p + alpha) + k) / h3(p)  # noqa: E731
    fr = -0.5 * quad(lambda p: dp(p) * np.sin(p), 0, 2 * np.pi, **opts)[0]
    ft = 0.5 * quad(lambda p: dp(p) * np.cos(p), 0, 2 * np.pi, **opts)[0]
    return fr, ft


def reference_lcp_forces(b_over_d: float, eps: float, eps_dot: float, omega_eff: float,
                         n_phi: int = 180, n_z: int = 41) -> tuple[float, float]:
    """(F_r, F_t) / (eta D B / psi^2) [1/s] from the unsplit equation on a uniform grid.

    Nodes phi_i = 2 pi i / n_phi, Z_k = -1 + 2k/(n_z - 1) (edge nodes at P = 0)."""
    d_phi = 2 * np.pi / n_phi
    d_z = 2.0 / (n_z - 1)
    k2 = 1.0 / b_over_d ** 2
    phi = d_phi * np.arange(n_phi)
    nzi = n_z - 2                       # interior axial nodes
    n = n_phi * nzi
    idx = lambda i, k: (i % n_phi) * nzi + k  # noqa: E731
    h_face = (1 + eps * np.cos(phi + 0.5 * d_phi)) ** 3      # face i+1/2
    h_node = (1 + eps * np.cos(phi)) ** 3
    rows, cols, vals = [], [], []
    b = np.empty(n)
    for i in range(n_phi):
        ce, cw = h_face[i] / d_phi ** 2, h_face[i - 1] / d_phi ** 2
        cz = k2 * h_node[i] / d_z ** 2
        rhs = 6 * omega_eff * (-eps * np.sin(phi[i])) + 12 * eps_dot * np.cos(phi[i])
        for k in range(nzi):
            r = idx(i, k)
            rows += [r, r, r]
            cols += [r, idx(i + 1, k), idx(i - 1, k)]
            vals += [ce + cw + 2 * cz, -ce, -cw]
            if k > 0:
                rows.append(r), cols.append(idx(i, k - 1)), vals.append(-cz)
            if k < nzi - 1:
                rows.append(r), cols.append(idx(i, k + 1)), vals.append(-cz)
            b[r] = -rhs
    A = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    active = b <= 0.0
    p = np.zeros(n)
    for _ in range(200):
        free = ~active
        p = np.zeros(n)
        if free.any():
            p[free] = spla.spsolve(A[free][:, free].tocsc(), b[free])
        lam = A @ p - b
        new_active = (free & (p < 0.0)) | (active & (lam > 0.0))
        if np.array_equal(new_active, active):
            break
        active = new_active
    else:
        raise RuntimeError("active-set reference did not converge")
    p = np.maximum(p, 0.0).reshape(n_phi, nzi)
    wz = np.full(nzi, d_z)              # edge nodes carry P = 0 (trapezoid rule)
    pz = p @ wz
    return 0.25 * d_phi * float(np.cos(phi) @ pz), 0.25 * d_phi * float(np.sin(phi) @ pz)
