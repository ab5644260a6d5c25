"""Dimensional forces and torques of one plain film, from the table or the short-bearing law.

A film is given by its diameter D, width B, radial clearance C [m] and viscosity eta [Pa s].
Its state is the eccentricity ratio eps, its rate eps_dot [1/s], the angular velocities of
journal and bushing omega_j, omega_b and of the line of centres delta_dot [rad/s], from
which ``omega_eff = omega_j + omega_b - 2 delta_dot`` ([Schweizer] eq. A.5).  See
film_kinematics for the formulas; forces are in the line-of-centres frame (e_r, e_t).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from .kinematics import couette_torque, force_scale, squeeze_velocity_and_angle
from .table import (F_FORCE_R, F_FORCE_T, F_P_MAX, F_PEAK_COS, F_PEAK_SIN, FIELDS,
                         FilmSlice, default_table, eval_slice)
from .short_bearing import short_bearing_coefficients

#: Indices of the output vector of :func:`film_state_table` / :func:`film_state_short`.
OUT_FR, OUT_FT, OUT_TJ, OUT_TB, OUT_PMAX, OUT_PHI_PEAK, OUT_HMIN, OUT_OMEGA_EFF = range(8)
N_OUT = 8


@nb.njit(cache=True)
def _assemble(phi_r, phi_t, scale, eps, clearance, eta, diameter, width, omega_j, omega_b,
              omega_eff, out):
    fr = scale * phi_r
    ft = scale * phi_t
    tc = couette_torque(eta, diameter, width, clearance, eps, omega_j, omega_b)
    tp = -0.5 * eps * clearance * ft
    out[OUT_FR] = fr
    out[OUT_FT] = ft
    out[OUT_TJ] = tc + tp
    out[OUT_TB] = -tc + tp
    out[OUT_HMIN] = clearance * (1.0 - eps)
    out[OUT_OMEGA_EFF] = omega_eff


@nb.njit(cache=True)
def film_state_table(coef, du, dalpha, eps_max, diameter, width, clearance, eta,
                     eps, eps_dot, omega_j, omega_b, delta_dot, work, out):
    """Finite-length film from a FilmSlice; ``work`` is scratch of shape (n_fields, 3).

    Returns the eval_slice status (0 = OK).  out: see OUT_* (peak pressure in Pa, its
    angle phi in rad from the maximum film thickness)."""
    omega_eff = omega_j + omega_b - 2.0 * delta_dot
    v, alpha = squeeze_velocity_and_angle(eps, eps_dot, omega_eff)
    status = eval_slice(coef, du, dalpha, eps_max, eps, alpha, work)
    if status != 0:
        return status
    scale = force_scale(eta, v, diameter, width, clearance)
    _assemble(work[F_FORCE_R, 0], work[F_FORCE_T, 0], scale, eps, clearance, eta, diameter,
              width, omega_j, omega_b, omega_eff, out)
    psi = 2.0 * clearance / diameter
    out[OUT_PMAX] = eta * v * work[F_P_MAX, 0] / (psi * psi)
    out[OUT_PHI_PEAK] = math.atan2(work[F_PEAK_SIN, 0], work[F_PEAK_COS, 0]) % (2.0 * math.pi)
    return 0


@nb.njit(cache=True)
def film_state_short(diameter, width, clearance, eta, eps, eps_dot, omega_j, omega_b,
                     delta_dot, out):
    """Short-bearing (Ocvirk, pi-film) film; same outputs as film_state_table except the
    peak pressure, which is evaluated on 720 points of the mid-plane."""
    if not (eps >= 0.0 and eps < 1.0):
        return 1
    omega_eff = omega_j + omega_b - 2.0 * delta_dot
    v, alpha = squeeze_velocity_and_angle(eps, eps_dot, omega_eff)
    b_over_d = width / diameter
    phi_r, phi_t = short_bearing_coefficients(b_over_d, eps, alpha)
    scale = force_scale(eta, v, diameter, width, clearance)
    _assemble(phi_r, phi_t, scale, eps, clearance, eta, diameter, width, omega_j, omega_b,
              omega_eff, out)
    pbest = 0.0
    phibest = math.pi
    for k in range(720):
        phi = 2.0 * math.pi * k / 720.0
        h = 1.0 + eps * math.cos(phi)
        p = -math.cos(phi + alpha) / (h * h * h)
        if p > pbest:
            pbest = p
            phibest = phi
    psi = 2.0 * clearance / diameter
    out[OUT_PMAX] = eta * v * 6.0 * b_over_d * b_over_d * pbest / (psi * psi)
    out[OUT_PHI_PEAK] = phibest
    return 0


@dataclass(frozen=True)
class FilmGeometry:
    """One plain film: diameter, width, radial clearance [m] and viscosity [Pa s]."""

    diameter: float
    width: float
    clearance: float
    eta: float

    def __post_init__(self):
        for name in ("diameter", "width", "clearance", "eta"):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0.0):
                raise ValueError(f"film {name} must be a positive finite number, got {val!r}")
        if self.clearance >= 0.5 * self.diameter:
            raise ValueError(f"film clearance {self.clearance} m is not small against the "
                             f"radius {0.5 * self.diameter} m")

    @property
    def b_over_d(self) -> float:
        return self.width / self.diameter


@dataclass(frozen=True)
class FilmResult:
    """Forces [N] on the journal along e_r / e_t, torques [N m] on journal and bushing,
    peak pressure [Pa] and its angle [rad], minimum film thickness [m], omega_eff [rad/s]."""

    force_r: float
    force_t: float
    torque_journal: float
    torque_bushing: float
    p_max: float
    phi_peak: float
    h_min: float
    omega_eff: float


class Film:
    """Python front end of one film: ``model`` is ``"finite"`` (the table) or ``"short"``."""

    def __init__(self, geometry: FilmGeometry, model: str = "finite", table=None):
        if model not in ("finite", "short"):
            raise ValueError(f"film model must be 'finite' or 'short', got {model!r}")
        self.geometry = geometry
        self.model = model
        self.slice: FilmSlice | None = None
        if model == "finite":
            self.slice = (table or default_table()).slice(geometry.b_over_d)
        self._work = np.empty((len(FIELDS), 3))

    def state(self, eps: float, eps_dot: float = 0.0, omega_journal: float = 0.0,
              omega_bushing: float = 0.0, delta_dot: float = 0.0) -> FilmResult:
        for name, val in (("eps", eps), ("eps_dot", eps_dot), ("omega_journal", omega_journal),
                          ("omega_bushing", omega_bushing), ("delta_dot", delta_dot)):
            if not math.isfinite(val):
                raise ValueError(f"film state {name} must be finite, got {val}")
        g = self.geometry
        out = np.empty(N_OUT)
        if self.model == "finite":
            s = self.slice
            status = film_state_table(s.coef, s.du, s.dalpha, s.eps_max, g.diameter, g.width,
                                      g.clearance, g.eta, eps, eps_dot, omega_journal,
                                      omega_bushing, delta_dot, self._work, out)
            limit = s.eps_max
        else:
            status = film_state_short(g.diameter, g.width, g.clearance, g.eta, eps, eps_dot,
                                      omega_journal, omega_bushing, delta_dot, out)
            limit = 1.0
        if status != 0:
            raise ValueError(f"eccentricity ratio eps={eps} outside the film model's range "
                             f"[0, {limit}] (eps near 1 needs a contact model)")
        return FilmResult(*(float(x) for x in out))
