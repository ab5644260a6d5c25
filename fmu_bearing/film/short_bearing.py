"""Analytic short-bearing (Ocvirk) film with rotation and squeeze and the pi-film condition.

For ``B/D -> 0`` the circumferential Poiseuille term drops out of the Reynolds equation and
``(D/B)^2 d/dZ(H^3 dP/dZ) = 12 cos(phi + alpha)`` gives, with ``P(Z = +-1) = 0`` and the
cavitation condition ``P >= 0`` (exact here, since each ``phi`` is a 1-D problem),

    P = 6 (B/D)^2 (1 - Z^2) max(0, -cos(phi + alpha)) / H^3,

the classic short-bearing solution with squeeze (e.g. van de Vrande 2001).  Its force
integrals ``Phi = (1/4) int int P (cos phi, sin phi) dphi dZ`` over the pressure zone
``phi in [pi/2 - alpha, 3 pi/2 - alpha]`` are evaluated in closed form with the Sommerfeld
substitution ``tan(gamma/2) = sqrt((1 - eps)/(1 + eps)) tan(phi/2)``, under which
``dphi / H^3 = (1 - eps^2)^(-5/2) (1 - eps cos gamma)^2 dgamma``.
"""
from __future__ import annotations

import math

import numba as nb


@nb.njit(cache=True)
def _gamma(phi, eps):
    """Sommerfeld angle of ``phi`` in (-2 pi, 2 pi], continuous and increasing."""
    k = math.sqrt((1.0 - eps) / (1.0 + eps))
    return 2.0 * math.atan2(k * math.sin(0.5 * phi), math.cos(0.5 * phi))


@nb.njit(cache=True)
def short_bearing_coefficients(b_over_d, eps, alpha):
    """Dimensionless short-bearing forces ``(Phi_r, Phi_t)`` per unit squeeze velocity v."""
    two_pi = 2.0 * math.pi
    alpha = alpha % two_pi
    ga = _gamma(0.5 * math.pi - alpha, eps)
    gb = _gamma(1.5 * math.pi - alpha, eps)
    e2 = eps * eps
    s = math.sqrt(1.0 - e2)
    # integrals over [ga, gb] of (cos g - eps)^2, sin g (cos g - eps), sin^2 g
    d_g = gb - ga
    d_s2 = math.sin(2.0 * gb) - math.sin(2.0 * ga)
    j_cc = 0.5 * d_g + 0.25 * d_s2 - 2.0 * eps * (math.sin(gb) - math.sin(ga)) + e2 * d_g
    j_sc = 0.5 * (math.sin(gb) ** 2 - math.sin(ga) ** 2) + eps * (math.cos(gb) - math.cos(ga))
    j_ss = 0.5 * d_g - 0.25 * d_s2
    f = (1.0 - e2) ** -2.5
    i_cc = f * j_cc
    i_sc = f * s * j_sc
    i_ss = f * (1.0 - e2) * j_ss
    ca = math.cos(alpha)
    sa = math.sin(alpha)
    k = 2.0 * b_over_d * b_over_d
    return k * (-ca * i_cc + sa * i_sc), k * (-ca * i_sc + sa * i_ss)
