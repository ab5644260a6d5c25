"""Direct solution of the dimensionless finite-length Reynolds equation with cavitation.

The film between a journal and its bushing (docs/film_model.md, [RotorNoise] eq. 1-3) obeys, in
the frame of the line of centres,

    d/dphi(H^3 dPi/dphi) + (D/B)^2 d/dZ(H^3 dPi/dZ) = 6 omega_eff dH/dphi + 12 eps_dot cos(phi)

with ``Pi = p psi^2 / eta`` [1/s], ``psi = C/R`` and ``H = 1 + eps cos(phi)``.  Because
``dH/dphi = -eps sin(phi)`` the right-hand side is the single sinusoid
``12 v cos(phi + alpha)`` with the effective squeeze velocity ``v = hypot(eps_dot,
eps omega_eff / 2)`` [1/s] and the squeeze angle ``alpha = atan2(eps omega_eff / 2, eps_dot)``.
The cavitation (Swift-Stieber / Reynolds) condition ``Pi >= 0`` (gauge pressure, cavitation
at ambient pressure) is positively homogeneous, so ``Pi = v P(phi, Z; eps, alpha, B/D)``
exactly, with ``P`` the solution of the complementarity problem

    A P - b >= 0,   P >= 0,   P (A P - b) = 0,

where ``A P = b`` is the finite-volume form of
``-[d/dphi(H^3 dP/dphi) + (D/B)^2 d/dZ(H^3 dP/dZ)] = -12 cos(phi + alpha)``.
It is solved by projected SOR (Cryer 1971, as in [RotorNoise]) with nested iteration: the
problem is solved on a grid coarsened twice, then twice refined, each level starting from
the interpolated coarser solution.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from .reynolds_grid import GridSpec, phi_nodes_and_faces

#: Default convergence tolerance: max pressure change of one sweep relative to the peak.
DEFAULT_TOL = 1e-9
#: Over-relaxation factor of projected SOR.
DEFAULT_OMEGA_SOR = 1.88
MAX_SWEEPS = 200_000


@nb.njit(cache=True)
def _coefficients(phi, phif, eps, alpha, d_over_b_sq, nz):
    """Finite-volume coefficients on the half width (see module docstring).

    Returns cphi[i] (face i, between nodes i and i+1, per unit axial cell height),
    cz[i] (axial faces of column i), src[i] (b per unit axial cell height), dphi[i]
    (cell widths)."""
    n = phi.shape[0]
    dz = 1.0 / nz
    cphi = np.empty(n)
    cz = np.empty(n)
    src = np.empty(n)
    dphi = np.empty(n)
    two_pi = 2.0 * np.pi
    for i in range(n):
        ip = i + 1
        phi_next = phi[ip] if ip < n else phi[0] + two_pi
        hf = 1.0 + eps * np.cos(phif[i])
        cphi[i] = hf * hf * hf / (phi_next - phi[i])
        fprev = phif[i - 1] if i > 0 else phif[n - 1] - two_pi
        dphi[i] = phif[i] - fprev
        h = 1.0 + eps * np.cos(phi[i])
        cz[i] = d_over_b_sq * h * h * h * dphi[i] / dz
        src[i] = -12.0 * (np.sin(phif[i] + alpha) - np.sin(fprev + alpha))
    return cphi, cz, src, dphi


@nb.njit(cache=True)
def _psor(P, cphi, cz, src, nz, omega, tol, max_sweeps):
    """Projected SOR on the half-width grid; P has shape (n_phi, nz) (edge node excluded).

    Returns the number of sweeps, or -1 if not converged within max_sweeps."""
    n = P.shape[0]
    dz = 1.0 / nz
    for sweep in range(max_sweeps):
        dmax = 0.0
        pmax = 0.0
        for i in range(n):
            iw = i - 1 if i > 0 else n - 1
            ie = i + 1 if i < n - 1 else 0
            ce = cphi[i]
            cw = cphi[iw]
            czi = cz[i]
            for j in range(nz):
                hz = 0.5 * dz if j == 0 else dz
                s = hz * (ce * P[ie, j] + cw * P[iw, j] + src[i])
                diag = hz * (ce + cw) + czi
                if j + 1 < nz:
                    s += czi * P[i, j + 1]
                if j > 0:
                    s += czi * P[i, j - 1]
                    diag += czi
                old = P[i, j]
                new = old + omega * (s / diag - old)
                if new < 0.0:
                    new = 0.0
                d = abs(new - old)
                if d > dmax:
                    dmax = d
                if new > pmax:
                    pmax = new
                P[i, j] = new
        if dmax <= tol * pmax or pmax == 0.0:
            return sweep + 1
    return -1


@nb.njit(cache=True)
def _prolong(Pc, n_fine, nz_fine):
    """Linear interpolation from a twice coarser grid (nested nodes) to the fine grid."""
    nc, nzc = Pc.shape
    Pf = np.zeros((n_fine, nz_fine))
    for i in range(n_fine):
        ic = i // 2
        for j in range(nz_fine):
            jc = j // 2
            if i % 2 == 0:
                a = Pc[ic, jc] if jc < nzc else 0.0
                b = (Pc[ic, jc + 1] if jc + 1 < nzc else 0.0)
            else:
                icn = ic + 1 if ic + 1 < nc else 0
                a = 0.5 * ((Pc[ic, jc] if jc < nzc else 0.0) + (Pc[icn, jc] if jc < nzc else 0.0))
                b = 0.5 * ((Pc[ic, jc + 1] if jc + 1 < nzc else 0.0)
                           + (Pc[icn, jc + 1] if jc + 1 < nzc else 0.0))
            Pf[i, j] = a if j % 2 == 0 else 0.5 * (a + b)
    return Pf


@dataclass
class FilmSolution:
    """Dimensionless solution of one film state (all quantities per unit squeeze velocity v).

    force_r, force_t: Phi_r, Phi_t with ``F = eta v D B / psi^2 * Phi`` along the line of
        centres ``e_r`` (from bushing centre to journal centre) and ``e_t`` (e_r turned by
        +90 deg);
    torque_p: Theta_p, pressure torque on each surface by quadrature of the field,
        ``T_p = -C eta v D B / (2 psi^2) * Theta_p``; the exact identity is
        ``Theta_p = eps Phi_t`` (checked in tests, used by the tables);
    p_max, phi_peak: peak of P and its angle phi [rad];
    film_fraction: share of the film area with P > 0;
    sweeps: PSOR sweeps on the finest level; pressure, phi, z: the field on the half width.
    """

    b_over_d: float
    eps: float
    alpha: float
    force_r: float
    force_t: float
    torque_p: float
    p_max: float
    phi_peak: float
    film_fraction: float
    sweeps: int
    pressure: np.ndarray
    phi: np.ndarray
    z: np.ndarray


def _check_state(b_over_d: float, eps: float, alpha: float) -> None:
    if not np.isfinite(b_over_d) or b_over_d <= 0.0:
        raise ValueError(f"B/D must be a positive finite number, got {b_over_d}")
    if not np.isfinite(eps) or eps < 0.0 or eps >= 1.0:
        raise ValueError(f"eccentricity ratio eps must be in [0, 1), got {eps}")
    if not np.isfinite(alpha):
        raise ValueError(f"squeeze angle alpha must be finite, got {alpha}")


def _solve_level(grid: GridSpec, b_over_d, eps, alpha, P0, omega, tol):
    phi, phif = phi_nodes_and_faces(grid.n_phi, eps)
    cphi, cz, src, dphi = _coefficients(phi, phif, eps, alpha, 1.0 / b_over_d**2, grid.n_z_half)
    P = np.ascontiguousarray(P0, dtype=np.float64)
    sweeps = _psor(P, cphi, cz, src, grid.n_z_half, omega, tol, MAX_SWEEPS)
    if sweeps < 0:
        raise RuntimeError(f"projected SOR did not converge (B/D={b_over_d}, eps={eps}, "
                           f"alpha={alpha}, grid={grid})")
    return P, phi, phif, dphi, sweeps


def solve_film(b_over_d: float, eps: float, alpha: float, grid: GridSpec | None = None,
               tol: float = DEFAULT_TOL, omega: float = DEFAULT_OMEGA_SOR,
               levels: int = 3, initial: np.ndarray | None = None) -> FilmSolution:
    """Solve the dimensionless film for one state (B/D, eps, squeeze angle alpha [rad]).

    ``levels`` grids are used for nested iteration (the finest is ``grid``); ``initial``
    may give a starting field on the finest grid instead (then levels is ignored)."""
    _check_state(b_over_d, eps, alpha)
    grid = grid or GridSpec()
    if initial is not None:
        P, phi, phif, dphi, sweeps = _solve_level(grid, b_over_d, eps, alpha, initial, omega, tol)
    else:
        chain = [grid]
        for _ in range(levels - 1):
            g = chain[-1]
            if g.n_phi % 8 or g.n_z_half % 2 or g.n_z_half < 8:
                break
            chain.append(g.coarsened())
        P = np.zeros((chain[-1].n_phi, chain[-1].n_z_half))
        for k, g in enumerate(reversed(chain)):
            if k > 0:
                P = _prolong(P, g.n_phi, g.n_z_half)
            # coarse levels only need to be roughly right
            level_tol = tol if g is grid else max(tol, 1e-6)
            P, phi, phif, dphi, sweeps = _solve_level(g, b_over_d, eps, alpha, P, omega, level_tol)
    return _integrate(P, phi, phif, dphi, grid, b_over_d, eps, alpha, sweeps)


def _integrate(P, phi, phif, dphi, grid, b_over_d, eps, alpha, sweeps) -> FilmSolution:
    nz = grid.n_z_half
    dz = 1.0 / nz
    wz = np.full(nz, dz)
    wz[0] = 0.5 * dz          # trapezoid in Z on the half width; edge node has P = 0
    fprev = np.roll(phif, 1)
    fprev[0] -= 2.0 * np.pi
    # exact integrals of cos/sin over each control volume (midpoint in Z)
    ic = np.sin(phif) - np.sin(fprev)
    is_ = np.cos(fprev) - np.cos(phif)
    pz = P @ wz                # int_0^1 P dZ per column
    # full width = 2 x half width; Phi = (1/4) int int P (cos, sin) dphi dZ
    force_r = 0.5 * float(ic @ pz)
    force_t = 0.5 * float(is_ @ pz)
    # pressure torque integral Theta_p = (1/4) int int H dP/dphi dphi dZ (faces)
    hf = 1.0 + eps * np.cos(phif)
    pz_next = np.roll(pz, -1)
    torque_p = 0.5 * float(hf @ (pz_next - pz))
    area = (dphi[:, None] * wz[None, :])
    film_fraction = float(area[P > 0.0].sum() / area.sum())
    # peak: parabola through the largest node of the mid-plane and its neighbours
    i = int(np.argmax(P[:, 0]))
    p_max = float(P[i, 0])
    phi_peak = float(phi[i])
    n = P.shape[0]
    if p_max > 0.0:
        x0, x1, x2 = phi[i - 1] - (2 * np.pi if i == 0 else 0.0), phi[i], \
            phi[(i + 1) % n] + (2 * np.pi if i == n - 1 else 0.0)
        y0, y1, y2 = P[i - 1, 0], P[i, 0], P[(i + 1) % n, 0]
        # vertex of the parabola through the three points (Newton form)
        d01, d12 = (y1 - y0) / (x1 - x0), (y2 - y1) / (x2 - x1)
        curv = (d12 - d01) / (x2 - x0)
        if curv < 0.0:
            xp = 0.5 * (x0 + x1) - d01 / (2.0 * curv)
            yp = y0 + d01 * (xp - x0) + curv * (xp - x0) * (xp - x1)
            if x0 <= xp <= x2 and yp >= p_max:
                p_max, phi_peak = float(yp), float(xp % (2 * np.pi))
    z = np.linspace(0.0, 1.0, nz + 1)[:-1]
    return FilmSolution(b_over_d, eps, alpha, force_r, force_t, torque_p, p_max, phi_peak,
                        film_fraction, sweeps, P, phi, z)
