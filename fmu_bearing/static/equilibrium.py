"""Static equilibrium of the floating ring bearing under a static journal load (no FMI).

Unknowns: the journal centre relative to the ring, the ring centre relative to the bore and
the ring speed.  Equations (docs/bearing_model.md, [Bin] eq. 3):

    F_i(x_J - x_R, omega_J, omega_R) + W       = 0     journal: inner film carries the load W
    -F_i + F_o(x_R, omega_R) + m_R g            = 0     ring: the outer film carries W + m_R g
    T_b,i + T_j,o                               = 0     ring spin: inner drive = outer brake

``W`` [N] is the static load on the journal (e.g. its share of the rotor weight, along -y),
``g`` the gravity vector acting on the ring.  All film forces and torques come from the
bearing core's own film model (``FloatingRingBearingCore.derivatives``, i.e. film_global
with the core's table slices or short-bearing law, viscosities and contact settings); no
film formula is repeated here.  The bore is the housing at rest (rigid mount).

Solution: for a trial ring speed each film is solved on its own (2 x 2 damped Newton in
``d / C``); the ring speed is then the root of the net ring torque, bracketed around the
concentric estimate of [Bin] eq. 4 and found by Brent's method.  With ``ring.fixed`` the
bearing is a plain journal bearing and only the inner film is solved (``omega_R = 0``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..bearing_core import BearingError, FloatingRingBearingCore
from ..film.table import default_table
from ..ring.state import N_JOURNAL, N_STATE

#: Newton tolerance of a film solve: residual force relative to the load
FORCE_RTOL = 1e-10
#: relative tolerance of the ring speed (to omega_J)
SPEED_RTOL = 1e-11


def concentric_speed_ratio(p: dict) -> float:
    """omega_R / omega_J of concentric films from the Petroff torques ([Bin] eq. 4)."""
    ri, ro = 0.5 * p["inner.D"], 0.5 * p["outer.D"]
    k = (p["outer.eta"] / p["inner.eta"]) * (ro / ri) ** 3 * (p["outer.B"] / p["inner.B"]) \
        * (p["inner.C"] / p["outer.C"])
    return 1.0 / (1.0 + k)


@dataclass(frozen=True)
class FilmEquilibrium:
    """One film at equilibrium: gap d = x_inner_member - x_outer_member [m]."""

    gap: np.ndarray           # (2,) m
    eps: float                # eccentricity ratio
    attitude_deg: float       # angle from the load direction to the gap, in the sense of rotation
    force: np.ndarray         # (2,) N, film force on the inner member (journal / ring)
    omega_sum: float          # omega_inner_member + omega_outer_member [rad/s]


@dataclass(frozen=True)
class BearingEquilibrium:
    """Static equilibrium of one floating ring (or plain, ``ring_fixed``) bearing."""

    omega_journal: float      # rad/s
    omega_ring: float         # rad/s (0 for a fixed ring)
    load: np.ndarray          # (2,) N, static load on the journal
    ring_weight: np.ndarray   # (2,) N, m_R g on the ring
    journal: np.ndarray       # (2,) m, journal centre (bore at 0)
    ring: np.ndarray          # (2,) m, ring centre
    inner: FilmEquilibrium
    outer: FilmEquilibrium | None
    ring_torque_residual: float   # N m, net torque on the ring at the solution
    ring_fixed: bool

    @property
    def speed_ratio(self) -> float:
        return self.omega_ring / self.omega_journal

    def as_dict(self) -> dict:
        d = {"omega_journal_rad_s": self.omega_journal, "omega_ring_rad_s": self.omega_ring,
             "ring_speed_ratio": self.speed_ratio, "load_N": self.load.tolist(),
             "journal_m": self.journal.tolist(), "ring_m": self.ring.tolist(),
             "inner_eps": self.inner.eps, "inner_attitude_deg": self.inner.attitude_deg,
             "ring_fixed": self.ring_fixed}
        if self.outer is not None:
            d.update(outer_eps=self.outer.eps, outer_attitude_deg=self.outer.attitude_deg,
                     ring_torque_residual_Nm=self.ring_torque_residual)
        return d


class FilmModel:
    """The bearing core's two films as functions of the journal, ring and spin state.

    ``FilmModel(parameters)`` takes the FloatingRingBearing parameters (FMU names, defaults
    of bearing_params); an elastic mount is refused (the linear analysis assumes the bore is
    the housing at rest)."""

    def __init__(self, parameters: dict | None = None):
        params = dict(parameters or {})
        self.table = default_table() if params.get("film_model", "finite") == "finite" else None
        self.core = FloatingRingBearingCore(params, table=self.table)
        p = self.core.p
        if p["mount.elastic"]:
            raise ValueError("the linear analysis supports rigid mounts only (mount.elastic = false)")
        self.p = p
        self.ring_fixed = bool(p["ring.fixed"])
        self.m_ring = p["ring.m"]
        self.j_ring = p["ring.J"]
        self.g = p["gravity"]
        self.eta_inner, self.eta_outer = self.core.viscosities
        self._y = np.zeros(N_STATE)
        self._j = np.zeros(N_JOURNAL)

    def clearance(self, film: str) -> float:
        return self.p[f"{film}.C"]

    def evaluate(self, xj, vj, omega_j, xr, vr, omega_r):
        """Inner film force on the journal, outer film force on the ring (N, each (2,)) and
        the net torque on the ring (N m), the ring spin state given (gravity excluded)."""
        y = self._y
        j = self._j
        j[0], j[1], j[2], j[3], j[4] = xj[0], xj[1], vj[0], vj[1], omega_j
        if not self.ring_fixed:
            y[0], y[1], y[2], y[3], y[4] = xr[0], xr[1], vr[0], vr[1], omega_r
        try:
            dy, fx, fy = self.core.derivatives(y, j)
        except BearingError as exc:
            raise ValueError(str(exc)) from None
        fi = np.array([fx, fy])
        if self.ring_fixed:
            return fi, -fi, 0.0
        # ring: m a = -F_i + F_o - m g e_y  ->  F_o
        fo = self.m_ring * np.array([dy[2], dy[3] + self.g]) + fi
        return fi, fo, self.j_ring * dy[4]

    def inner_force(self, gap, vgap, omega_j, omega_r):
        """Inner film force on the journal (ring at rest at 0, journal at ``gap``)."""
        fi, _, _ = self.evaluate(gap, vgap, omega_j, (0.0, 0.0), (0.0, 0.0), omega_r)
        return fi

    def outer_force(self, xr, vr, omega_r):
        """Outer film force on the ring (journal moving with the ring: inner film at rest)."""
        if self.ring_fixed:
            raise ValueError("a fixed ring has no outer film")
        _, fo, _ = self.evaluate(xr, vr, 0.0, xr, vr, omega_r)
        return fo


def _solve_film(force_of, c, load, eps_limit, z0, what):
    """Gap d (m) with force_of(d) + load = 0, by a damped Newton iteration in z = d / c."""
    load = np.asarray(load, dtype=float)
    w = float(np.hypot(*load))
    if w == 0.0:
        return np.zeros(2), force_of(np.zeros(2))
    z = np.array(z0, dtype=float)
    h = 1e-7
    for _ in range(100):
        f = force_of(z * c)
        r = (f + load) / w
        if np.hypot(*r) <= FORCE_RTOL:
            return z * c, f
        jac = np.empty((2, 2))
        for k in range(2):
            zp = z.copy()
            zm = z.copy()
            zp[k] += h
            zm[k] -= h
            jac[:, k] = (force_of(zp * c) - force_of(zm * c)) / (2.0 * h * w)
        try:
            dz = -np.linalg.solve(jac, r)
        except np.linalg.LinAlgError:
            raise ValueError(f"{what}: singular film Jacobian at eps = {np.hypot(*z):.4g}") from None
        n = np.hypot(*dz)
        if n > 0.2:
            dz *= 0.2 / n
        znew = z + dz
        while np.hypot(*znew) > eps_limit:
            dz *= 0.5
            znew = z + dz
            if np.hypot(*dz) < 1e-9:
                raise ValueError(f"{what}: the film cannot carry the load {w:.4g} N below "
                                 f"eps = {eps_limit} (contact.eps); lower the load or raise the speed")
        z = znew
    raise ValueError(f"{what}: film equilibrium did not converge (eps = {np.hypot(*z):.4g})")


def _film_equilibrium(gap, force, load, omega_sum, c):
    eps = float(np.hypot(*gap) / c)
    if eps > 0.0 and np.hypot(*load) > 0.0:
        ang = math.atan2(gap[1], gap[0]) - math.atan2(load[1], load[0])
        att = math.degrees((ang + math.pi) % (2.0 * math.pi) - math.pi)
        if omega_sum < 0.0:
            att = -att
    else:
        att = 0.0
    return FilmEquilibrium(gap=np.array(gap, dtype=float), eps=eps, attitude_deg=att,
                           force=np.array(force, dtype=float), omega_sum=omega_sum)


def bearing_equilibrium(model: FilmModel | dict | None, omega_journal: float, load,
                        ring_gravity=None, omega_ring: float | None = None) -> BearingEquilibrium:
    """Equilibrium of one bearing at journal speed ``omega_journal`` [rad/s] under the static
    journal load ``load`` (Fx, Fy) [N]; ``ring_gravity`` (gx, gy) [m/s^2] acts on the ring
    (default: the bearing parameter ``gravity`` along -y).  ``omega_ring`` [rad/s] prescribes
    the ring speed instead of the torque balance (e.g. a measured or published speed ratio;
    the torque residual is then reported, not zero).  See the module docstring."""
    if not isinstance(model, FilmModel):
        model = FilmModel(model)
    if isinstance(omega_journal, bool) or not isinstance(omega_journal, (int, float, np.floating)) \
            or not math.isfinite(omega_journal) or omega_journal <= 0.0:
        raise ValueError(f"journal speed must be a finite number > 0 rad/s for a static "
                         f"equilibrium, got {omega_journal!r}")
    omega_journal = float(omega_journal)
    load = np.asarray(load, dtype=float).reshape(-1)
    if load.shape != (2,) or not np.all(np.isfinite(load)):
        raise ValueError(f"journal load must be two finite numbers (Fx, Fy) in N, got {load.tolist()}")
    g_vec = np.array([0.0, -model.g]) if ring_gravity is None else np.asarray(ring_gravity, dtype=float)
    if g_vec.shape != (2,) or not np.all(np.isfinite(g_vec)):
        raise ValueError(f"ring gravity must be (gx, gy) in m/s^2, got {g_vec.tolist()}")
    eps_lim = model.p["contact.eps"]
    ci = model.clearance("inner")
    zero = np.zeros(2)

    def inner(omega_r, z0):
        return _solve_film(lambda d: model.inner_force(d, zero, omega_journal, omega_r), ci, load,
                           eps_lim, z0, f"inner film at {omega_journal * 30 / math.pi:.0f} rpm")

    if model.ring_fixed:
        gap, f = inner(0.0, (0.0, 0.0))
        return BearingEquilibrium(
            omega_journal=omega_journal, omega_ring=0.0, load=load, ring_weight=zero,
            journal=gap, ring=zero.copy(), inner=_film_equilibrium(gap, f, load, omega_journal, ci),
            outer=None, ring_torque_residual=0.0, ring_fixed=True)

    co = model.clearance("outer")
    ring_load = load + model.m_ring * g_vec       # carried by the outer film
    state = {"zi": np.zeros(2), "zo": np.zeros(2)}

    def films(omega_r):
        gi, fi = inner(omega_r, state["zi"])
        go, fo = _solve_film(lambda d: model.outer_force(d, zero, omega_r), co, ring_load, eps_lim,
                             state["zo"], f"outer film at ring speed {omega_r * 30 / math.pi:.0f} rpm")
        state["zi"], state["zo"] = gi / ci, go / co
        return gi, fi, go, fo

    def torque(omega_r):
        gi, fi, go, fo = films(omega_r)
        _, _, t = model.evaluate(go + gi, zero, omega_journal, go, zero, omega_r)
        return t

    if omega_ring is not None:
        if not (isinstance(omega_ring, (int, float, np.floating)) and math.isfinite(omega_ring)
                and 0.0 < omega_ring < omega_journal):
            raise ValueError(f"prescribed ring speed must be in (0, omega_journal) rad/s, got {omega_ring!r}")
        omega_r = float(omega_ring)
        gi, fi, go, fo = films(omega_r)
        _, _, t = model.evaluate(go + gi, zero, omega_journal, go, zero, omega_r)
        return BearingEquilibrium(
            omega_journal=omega_journal, omega_ring=omega_r, load=load,
            ring_weight=model.m_ring * g_vec, journal=go + gi, ring=go,
            inner=_film_equilibrium(gi, fi, load, omega_journal + omega_r, ci),
            outer=_film_equilibrium(go, fo, ring_load, omega_r, co),
            ring_torque_residual=float(t), ring_fixed=False)

    lam0 = concentric_speed_ratio(dict(model.p, **{"inner.eta": model.eta_inner,
                                                  "outer.eta": model.eta_outer}))
    lo = hi = lam0 * omega_journal
    t_lo = t_hi = torque(lo)
    # bracket the root of the net ring torque (positive: the ring is driven faster)
    for _ in range(60):
        if t_lo > 0.0 and t_hi > 0.0:
            lo, t_lo = hi, t_hi
            hi = min(hi * 1.15, omega_journal)
            t_hi = torque(hi)
            if hi >= omega_journal and t_hi > 0.0:
                raise ValueError("ring torque balance: no ring speed below the journal speed")
        elif t_lo < 0.0 and t_hi < 0.0:
            hi, t_hi = lo, t_lo
            lo = lo / 1.15
            t_lo = torque(lo)
        else:
            break
    else:
        raise ValueError("ring torque balance: could not bracket the ring speed")
    if t_lo == 0.0:
        omega_r = lo
    elif t_hi == 0.0:
        omega_r = hi
    else:
        omega_r = brentq(torque, lo, hi, xtol=SPEED_RTOL * omega_journal, rtol=1e-14)
    gi, fi, go, fo = films(omega_r)
    _, _, t = model.evaluate(go + gi, zero, omega_journal, go, zero, omega_r)
    return BearingEquilibrium(
        omega_journal=omega_journal, omega_ring=float(omega_r), load=load,
        ring_weight=model.m_ring * g_vec, journal=go + gi, ring=go,
        inner=_film_equilibrium(gi, fi, load, omega_journal + omega_r, ci),
        outer=_film_equilibrium(go, fo, ring_load, omega_r, co),
        ring_torque_residual=float(t), ring_fixed=False)


__all__ = ["FilmModel", "BearingEquilibrium", "FilmEquilibrium", "bearing_equilibrium",
           "concentric_speed_ratio"]
