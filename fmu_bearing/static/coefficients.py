"""Linearized stiffness and damping of the inner and outer film at a static equilibrium.

Convention (Lund): for small motions about the equilibrium the film force on the film's inner
member (the journal for the inner film, the ring for the outer film) is

    F = F_0 - K d - C d_dot,     K = [[K_xx, K_xy], [K_yx, K_yy]]  [N/m],  C likewise [N s/m],

with ``d`` the displacement of the inner member relative to the outer member (journal minus
ring, ring minus bore) in the global x, y frame (y up, rotation about +z from x toward y).
The spins are held at their equilibrium values (the ring speed is slow compared with the
translational dynamics, and at equilibrium the torque balance decouples to first order only
approximately; this is the usual practice of [Bin] and of Lund's method).

:func:`film_coefficients` takes central differences of the bearing core's film forces
(FilmModel): position steps ``step C``, velocity steps ``step C max(eps, 1e-6) omega_sum / 2``
(so that the squeeze angle changes by about ``step``; the film force is exactly linear at
eps = 0, where the pressure field only rotates with the squeeze angle).
:func:`analytic_coefficients` is the chain rule through the film table's own derivatives
(FilmSlice.evaluate gives d Phi / d eps and d Phi / d alpha); in the frame (e_r, e_t) of the
line of centres, with ``s = eta D B / psi^2`` and ``a = eps omega_sum / 2``:

    K_rr = -s (omega_sum / 2) (Phi_r + eps dPhi_r/deps) / C     K_rt = F_t / e
    K_tr = -s (omega_sum / 2) (Phi_t + eps dPhi_t/deps) / C     K_tt = -F_r / e
    C_rr = s dPhi_r/dalpha / C        C_rt = s Phi_r / C
    C_tr = s dPhi_t/dalpha / C        C_tt = s Phi_t / C
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..film.table import F_FORCE_R, F_FORCE_T
from .equilibrium import BearingEquilibrium, FilmModel

DEFAULT_STEP = 1e-4


@dataclass(frozen=True)
class FilmCoefficients:
    """K [N/m] and C [N s/m] of one film (module docstring convention)."""

    film: str
    K: np.ndarray
    C: np.ndarray

    def as_dict(self) -> dict:
        names = ("xx", "xy", "yx", "yy")
        d = {f"K_{n}": float(v) for n, v in zip(names, self.K.ravel())}
        d.update({f"C_{n}": float(v) for n, v in zip(names, self.C.ravel())})
        return d


def _film_force(model: FilmModel, eq: BearingEquilibrium, film: str):
    if film == "inner":
        return (lambda d, v: model.inner_force(d, v, eq.omega_journal, eq.omega_ring),
                eq.inner)
    if film == "outer":
        if eq.ring_fixed:
            raise ValueError("a plain bearing (ring.fixed) has no outer film")
        return (lambda d, v: model.outer_force(d, v, eq.omega_ring), eq.outer)
    raise ValueError(f"film must be 'inner' or 'outer', got {film!r}")


def film_coefficients(model: FilmModel, eq: BearingEquilibrium, film: str,
                      step: float = DEFAULT_STEP) -> FilmCoefficients:
    """K and C of ``film`` by central differences of the core's film force (module doc)."""
    if not (isinstance(step, (int, float)) and math.isfinite(step) and 0.0 < step < 0.1):
        raise ValueError(f"finite-difference step must be in (0, 0.1) (relative to C), got {step!r}")
    force, fe = _film_force(model, eq, film)
    c = model.clearance(film)
    eps = fe.eps
    if eps + step > model.p["contact.eps"]:
        raise ValueError(f"{film} film at eps = {eps:.4f}: too close to contact for coefficients")
    hx = step * c
    # velocity step: the squeeze angle moves by ~ step (the force is linear at eps = 0)
    hv = step * c * 0.5 * abs(fe.omega_sum) * max(eps, 1e-6) if fe.omega_sum != 0.0 else step * c
    d0 = fe.gap
    v0 = np.zeros(2)
    K = np.empty((2, 2))
    C = np.empty((2, 2))
    for k in range(2):
        e = np.zeros(2)
        e[k] = 1.0
        K[:, k] = -(force(d0 + hx * e, v0) - force(d0 - hx * e, v0)) / (2.0 * hx)
        C[:, k] = -(force(d0, v0 + hv * e) - force(d0, v0 - hv * e)) / (2.0 * hv)
    return FilmCoefficients(film, K, C)


def analytic_coefficients(model: FilmModel, eq: BearingEquilibrium, film: str) -> FilmCoefficients:
    """K and C of ``film`` from the film table's derivatives (finite film model, eps > 0)."""
    if model.table is None:
        raise ValueError("analytic coefficients need the finite film model (film table)")
    _, fe = _film_force(model, eq, film)
    p = model.p
    eps = fe.eps
    if eps <= 0.0:
        raise ValueError("analytic coefficients need eps > 0 (the line of centres is undefined)")
    dia, width, c = p[f"{film}.D"], p[f"{film}.B"], p[f"{film}.C"]
    eta = model.eta_inner if film == "inner" else model.eta_outer
    psi = 2.0 * c / dia
    s = eta * dia * width / psi ** 2
    w = fe.omega_sum
    if w <= 0.0:
        raise ValueError("analytic coefficients need a positive omega_sum (alpha = pi/2)")
    tab = model.table.slice(width / dia).evaluate(eps, 0.5 * math.pi)
    pr, pr_e, pr_a = tab[F_FORCE_R]
    pt, pt_e, pt_a = tab[F_FORCE_T]
    v = 0.5 * eps * w
    fr, ft = s * v * pr, s * v * pt
    e = eps * c
    Kp = np.array([[-s * 0.5 * w * (pr + eps * pr_e) / c, ft / e],
                   [-s * 0.5 * w * (pt + eps * pt_e) / c, -fr / e]])
    Cp = np.array([[s * pr_a / c, s * pr / c],
                   [s * pt_a / c, s * pt / c]])
    er = fe.gap / np.hypot(*fe.gap)
    R = np.array([[er[0], -er[1]], [er[1], er[0]]])     # columns e_r, e_t
    return FilmCoefficients(film, R @ Kp @ R.T, R @ Cp @ R.T)


@dataclass(frozen=True)
class BearingCoefficients:
    equilibrium: BearingEquilibrium
    inner: FilmCoefficients
    outer: FilmCoefficients | None

    def as_dict(self) -> dict:
        d = {"equilibrium": self.equilibrium.as_dict(), "inner": self.inner.as_dict()}
        if self.outer is not None:
            d["outer"] = self.outer.as_dict()
        return d


def bearing_coefficients(model: FilmModel, eq: BearingEquilibrium,
                         step: float = DEFAULT_STEP) -> BearingCoefficients:
    """Both films' coefficients at ``eq`` (outer None for a plain bearing)."""
    inner = film_coefficients(model, eq, "inner", step)
    outer = None if eq.ring_fixed else film_coefficients(model, eq, "outer", step)
    return BearingCoefficients(eq, inner, outer)


__all__ = ["FilmCoefficients", "BearingCoefficients", "film_coefficients",
           "analytic_coefficients", "bearing_coefficients"]
