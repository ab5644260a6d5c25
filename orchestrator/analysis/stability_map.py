"""Linear stability of a rotor in floating ring (or plain) bearings against speed.

[Bin] §3.3 (Fig. 4-5): at every shaft speed Omega the bearings are linearized about their
static equilibrium and the eigenvalues of the whole system give damped frequencies and
logarithmic decrements.  Here:

* rotor: the full FE model of :func:`fmu_rotor.modal.linear_model` (massless DOFs condensed)
  with its structural damping C, gyroscopic matrix Omega G and [[support]] springs; the rotor
  file's own linear [[bearing]] coefficients are NOT used (the films replace them);
* static journal loads: the rotor's weight shared by the bearings, from the rotor statics with
  the bearing stations held (exact for two bearings, which make the rotor statically
  determinate), gravity ``g`` along -y (the ring's own weight is added to its outer film);
* each bearing: its static equilibrium and film coefficients
  (fmu_bearing.static.equilibrium / frb_coefficients), the ring speed from the torque balance;
  the ring is a mass ``m_R`` with two translational DOFs between the inner film (to the
  journal) and the outer film (to the rigid housing); a fixed ring gives a plain bearing;
* the first-order system of rotor + rings, its eigenvalues ``lambda = sigma + i w_d``;
  ``log_dec = -2 pi sigma / w_d``; oscillating modes (w_d > 0) ordered by rising undamped
  natural frequency ``|lambda|`` (as fmu_rotor.modal);
* threshold of instability: the lowest speed at which the largest real part of all eigenvalues
  crosses zero (for an oscillating mode: its log decrement crosses 0), bracketed on the speed
  grid and refined by Brent's method;
* mode tracking: ``StabilityMap.tracked`` follows the first ``n_modes`` modes of the lowest
  speed over the grid by the MAC of the eigenvectors of neighbouring speeds (Hungarian
  assignment, fmu_rotor.mode_tracking), so that one track is one physical mode;
  ``SpeedPoint.modes`` stays ordered by |lambda| at each speed.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq

from fmu_bearing.static.coefficients import bearing_coefficients
from fmu_bearing.static.equilibrium import FilmModel, bearing_equilibrium

from fmu_rotor.assembly import ReducedModel
from fmu_rotor.mode_tracking import track_modes
from fmu_rotor.modal import linear_model
from fmu_rotor.rotor_file import Gravity, RotorDefinition

STANDARD_GRAVITY = 9.80665   # m/s^2


@dataclass(frozen=True)
class StabilityMode:
    frequency_hz: float        # damped natural frequency w_d / (2 pi)
    log_dec: float             # -2 pi sigma / w_d (negative: unstable)
    eigenvalue: complex        # 1/s
    whirl: str                 # "forward" / "backward" (orbit of the rotor nodes vs the spin)
    whirl_ratio: float         # w_d / Omega
    ring_share: float          # largest |ring| / |journal| amplitude ratio over the bearings

    def as_dict(self) -> dict:
        return {"frequency_hz": self.frequency_hz, "log_dec": self.log_dec,
                "sigma_1_s": self.eigenvalue.real, "whirl": self.whirl,
                "whirl_ratio": self.whirl_ratio, "ring_share": self.ring_share}


@dataclass(frozen=True)
class SpeedPoint:
    speed: float                          # rad/s
    bearings: dict                        # station -> BearingCoefficients
    modes: list                           # first n_modes StabilityMode by rising |lambda|
    max_real: float                       # largest real part of all eigenvalues [1/s]

    def as_dict(self) -> dict:
        return {"speed_rad_s": self.speed, "speed_rpm": self.speed * 30.0 / math.pi,
                "max_real_part_1_s": self.max_real,
                "bearings": {k: v.as_dict() for k, v in self.bearings.items()},
                "modes": [m.as_dict() for m in self.modes]}


@dataclass
class StabilityMap:
    speeds: np.ndarray                    # rad/s
    points: list                          # SpeedPoint per speed
    loads: dict                           # station -> static journal load (Fx, Fy) [N]
    gravity: float                        # m/s^2 along -y
    threshold: float | None               # rad/s; None if stable over the whole grid
    unstable_from_start: bool             # unstable already at the lowest speed
    threshold_mode: StabilityMode | None  # the mode that crosses zero first
    title: str = ""
    tracked: list | None = None           # per speed: StabilityMode per track (None: no mode)
    tracking_mac: np.ndarray | None = None  # (n_speeds, n_tracks) MAC of each tracking step

    def _table(self, attr, n_modes, tracked):
        rows = self.tracked if tracked and self.tracked is not None else [p.modes for p in self.points]
        n = n_modes or max(len(r) for r in rows)
        out = np.full((len(rows), n), np.nan)
        for i, r in enumerate(rows):
            for k, m in enumerate(r[:n]):
                if m is not None:
                    out[i, k] = getattr(m, attr)
        return out

    def log_dec(self, n_modes: int | None = None, tracked: bool = False) -> np.ndarray:
        """(n_speeds, n_modes) log decrements: modes by |lambda| at each speed, or, with
        ``tracked``, along the MAC tracks (column k = one physical mode)."""
        return self._table("log_dec", n_modes, tracked)

    def frequency_hz(self, n_modes: int | None = None, tracked: bool = False) -> np.ndarray:
        """(n_speeds, n_modes) damped natural frequencies [Hz], as :meth:`log_dec`."""
        return self._table("frequency_hz", n_modes, tracked)

    def growth_efolds(self, acceleration: float) -> np.ndarray:
        """Accumulated e-folds ``N(Omega_k) = int sigma_max dt`` of the least stable eigenvalue
        along a run-up at constant ``acceleration`` [rad/s^2] from the first speed of the map,
        ``dt = dOmega / acceleration`` (trapezoidal rule on the speed grid).  A perturbation
        grows by ``exp(N)``: a linear instability shows in a run-up only once N has reached
        ln(visible / initial amplitude), i.e. after the threshold (fast ramps: later)."""
        if not (isinstance(acceleration, (int, float)) and math.isfinite(acceleration) and acceleration > 0):
            raise ValueError(f"run-up acceleration must be > 0 rad/s^2, got {acceleration!r}")
        sig = np.array([p.max_real for p in self.points])
        dn = 0.5 * (sig[1:] + sig[:-1]) * np.diff(self.speeds) / acceleration
        return np.concatenate([[0.0], np.cumsum(dn)])

    def as_dict(self) -> dict:
        thr = self.threshold
        return {
            "title": self.title, "gravity_m_s2": self.gravity,
            "static_loads_N": {k: list(map(float, v)) for k, v in self.loads.items()},
            "threshold_rad_s": thr, "threshold_rpm": None if thr is None else thr * 30.0 / math.pi,
            "unstable_from_start": self.unstable_from_start,
            "threshold_mode": None if self.threshold_mode is None else self.threshold_mode.as_dict(),
            "points": [p.as_dict() for p in self.points],
            "tracked_modes": None if self.tracked is None else [
                [None if m is None else m.as_dict() for m in row] for row in self.tracked],
        }


# ---------------------------------------------------------------------------------- statics
def static_journal_loads(definition: RotorDefinition, gravity: float = STANDARD_GRAVITY) -> np.ndarray:
    """Static load on each bearing journal (n_st, 2) [N]: the rotor weight (g along -y)
    shared by the bearing stations, from the rotor statics with the stations held."""
    if not (isinstance(gravity, (int, float)) and math.isfinite(gravity) and gravity >= 0.0):
        raise ValueError(f"gravity must be a finite number >= 0 m/s^2, got {gravity!r}")
    model = linear_model(dataclasses.replace(definition, gravity=Gravity((0.0, -float(gravity)))))
    n = model.ndof
    s = model.station_idx.ravel()
    o = np.setdiff1d(np.arange(n), s)
    f = model.f_gravity
    q_o = np.zeros(0)
    if o.size:
        koo = model.K[np.ix_(o, o)]
        if np.linalg.cond(koo) > 1e13:
            raise ValueError("the rotor is not held by its bearing stations alone (singular "
                             "statics): the static bearing loads are undefined")
        q_o = np.linalg.solve(koo, f[o])
    bearing_force = model.K[np.ix_(s, o)] @ q_o - f[s]      # force of the bearings on the journals
    return (-bearing_force).reshape(-1, 2)


# ---------------------------------------------------------------------------------- system
@dataclass(frozen=True)
class LinearBearing:
    """Linear model of one bearing station: the inner film (K_inner, C_inner: 2 x 2, N/m and
    N s/m, force on the journal ``-K d - C d_dot`` with d = journal - ring) and, for a floating
    ring, the ring mass m_ring [kg] on the outer film (K_outer, C_outer: ring - housing).
    ``m_ring = None``: the inner film acts between the journal and the housing (plain bearing)."""

    K_inner: np.ndarray
    C_inner: np.ndarray
    m_ring: float | None = None
    K_outer: np.ndarray | None = None
    C_outer: np.ndarray | None = None

    @classmethod
    def from_coefficients(cls, bc, m_ring: float) -> "LinearBearing":
        if bc.outer is None:
            return cls(bc.inner.K, bc.inner.C)
        return cls(bc.inner.K, bc.inner.C, float(m_ring), bc.outer.K, bc.outer.C)


def system_matrices(model: ReducedModel, speed: float, bearings: list):
    """M, C, K of rotor + rings at ``speed`` [rad/s] (rotor C includes Omega G; the rotor file's
    own [[bearing]] coefficients are not used) and the ring DOF indices per station."""
    n = model.ndof
    if len(bearings) != model.station_idx.shape[0]:
        raise ValueError(f"{len(bearings)} linear bearings for {model.station_idx.shape[0]} stations")
    n_ring = sum(0 if b.m_ring is None else 2 for b in bearings)
    N = n + n_ring
    M = np.zeros((N, N))
    C = np.zeros((N, N))
    K = np.zeros((N, N))
    M[:n, :n] = model.M
    C[:n, :n] = model.C + speed * model.G
    K[:n, :n] = model.K
    rings = []
    r0 = n
    for st, b in enumerate(bearings):
        j = model.station_idx[st]
        ji = np.ix_(j, j)
        K[ji] += b.K_inner
        C[ji] += b.C_inner
        if b.m_ring is None:
            rings.append(None)
            continue
        r = np.array([r0, r0 + 1])
        r0 += 2
        rings.append(r)
        ri, jr, rj = np.ix_(r, r), np.ix_(j, r), np.ix_(r, j)
        M[ri] += b.m_ring * np.eye(2)
        K[jr] -= b.K_inner
        K[rj] -= b.K_inner
        K[ri] += b.K_inner + b.K_outer
        C[jr] -= b.C_inner
        C[rj] -= b.C_inner
        C[ri] += b.C_inner + b.C_outer
    return M, C, K, rings


def system_modes(model: ReducedModel, speed: float, bearings: list, n_modes: int | None = None):
    """(all eigenvalues [1/s], first ``n_modes`` oscillating StabilityMode by rising |lambda|)
    of rotor + linear bearings at ``speed`` [rad/s]."""
    M, C, K, rings = system_matrices(model, speed, bearings)
    lam, vec = _eigen(M, C, K)
    return lam, _modes(model, speed, lam, vec, rings, n_modes if n_modes is not None else lam.size)


def _eigen(M, C, K):
    N = M.shape[0]
    s = math.sqrt(max(np.abs(K).max(), 1e-300) / max(np.abs(M).max(), 1e-300))
    Z = np.zeros((N, N))
    I = np.eye(N)
    A = np.block([[Z, s * I], [-K / s, -C]])
    B = np.block([[I, Z], [Z, M]])
    lam, vec = sla.eig(A, B)
    ok = np.isfinite(lam)
    return lam[ok], vec[:N, ok]


def _modes(model, speed, lam, vec, rings, n_modes):
    scale = np.abs(lam).max() if lam.size else 1.0
    keep = lam.imag > 1e-9 * scale
    lam_o, vec_o = lam[keep], vec[:, keep]
    order = np.argsort(np.abs(lam_o), kind="stable")[:n_modes]
    n = model.ndof
    phys = model.T @ vec_o[:n, order]
    X, Y = phys[0::4], phys[1::4]
    fwd = np.sum(np.abs(X + 1j * Y) ** 2, axis=0)
    bwd = np.sum(np.abs(X - 1j * Y) ** 2, axis=0)
    modes = []
    for k, idx in enumerate(order):
        lk = complex(lam_o[idx])
        v = vec_o[:, idx]
        share = 0.0
        for st, r in enumerate(rings):
            if r is None:
                continue
            aj = np.linalg.norm(v[model.station_idx[st]])
            ar = np.linalg.norm(v[r])
            share = max(share, ar / aj if aj > 0 else math.inf)
        forward = (fwd[k] >= bwd[k]) == (speed >= 0.0)
        wd = lk.imag
        modes.append(StabilityMode(frequency_hz=wd / (2 * math.pi), log_dec=-2 * math.pi * lk.real / wd,
                                   eigenvalue=lk, whirl="forward" if forward else "backward",
                                   whirl_ratio=wd / speed if speed else math.inf, ring_share=share))
    return modes


class _Analysis:
    def __init__(self, definition, bearing_parameters, gravity, n_modes, step):
        if not isinstance(definition, RotorDefinition):
            raise ValueError("definition must be a RotorDefinition (use load_rotor_file)")
        if isinstance(n_modes, bool) or not isinstance(n_modes, int) or n_modes < 1:
            raise ValueError(f"number of modes must be a positive integer, got {n_modes!r}")
        names = definition.station_names
        missing = [s for s in names if s not in bearing_parameters]
        unknown = [s for s in bearing_parameters if s not in names]
        if missing or unknown:
            raise ValueError(f"bearing parameters per station: missing {missing}, unknown {unknown} "
                             f"(rotor stations: {names})")
        self.definition = definition
        self.model = linear_model(definition)
        self.gravity = float(gravity)
        self.loads = static_journal_loads(definition, self.gravity)
        self.films = []
        for s in names:
            p = dict(bearing_parameters[s] or {})
            p["gravity"] = self.gravity        # the ring feels the same gravity as the rotor
            self.films.append(FilmModel(p))
        self.n_modes = n_modes
        self.step = step

    def _linear(self, coeffs):
        return [LinearBearing.from_coefficients(bc, fm.m_ring) for bc, fm in zip(coeffs, self.films)]

    def eigen(self, speed):
        """(eigenvalues, eigenvectors of the DOFs rotor + rings, ring DOF indices per station,
        bearing coefficients) of the system linearized at ``speed`` [rad/s]."""
        speed = float(speed)
        coeffs = []
        for load, fm in zip(self.loads, self.films):
            eq = bearing_equilibrium(fm, speed, load, ring_gravity=(0.0, -self.gravity))
            coeffs.append(bearing_coefficients(fm, eq, self.step))
        M, C, K, rings = system_matrices(self.model, speed, self._linear(coeffs))
        lam, vec = _eigen(M, C, K)
        return lam, vec, rings, coeffs

    def point(self, speed, with_modes=True, pool=None):
        """SpeedPoint at ``speed``; ``pool`` (a list) receives (all oscillating StabilityModes by
        |lambda|, their eigenvectors) for the mode tracking."""
        speed = float(speed)
        lam, vec, rings, coeffs = self.eigen(speed)
        max_re = float(lam.real.max())
        modes = []
        if with_modes:
            every = _modes(self.model, speed, lam, vec, rings, lam.size)
            modes = every[:self.n_modes]
            if pool is not None:
                scale = np.abs(lam).max() if lam.size else 1.0
                keep = lam.imag > 1e-9 * scale
                order = np.argsort(np.abs(lam[keep]), kind="stable")
                pool.append((every, vec[:, keep][:, order]))
        names = self.definition.station_names
        return SpeedPoint(speed=speed, bearings=dict(zip(names, coeffs)), modes=modes, max_real=max_re)

    def unstable_mode(self, point_speed):
        """The mode with the largest real part at ``point_speed``."""
        p = self.point(point_speed, with_modes=False)
        coeffs = [p.bearings[s] for s in self.definition.station_names]
        M, C, K, rings = system_matrices(self.model, p.speed, self._linear(coeffs))
        lam, vec = _eigen(M, C, K)
        k = int(np.argmax(np.where(lam.imag >= 0, lam.real, -np.inf)))
        if abs(lam[k].imag) <= 1e-9 * np.abs(lam).max():
            return None
        return _modes(self.model, p.speed, lam[k:k + 1], vec[:, k:k + 1], rings, 1)[0]


def _check_speeds(speeds):
    sp = np.asarray(speeds, dtype=float).ravel()
    if sp.size == 0 or not np.all(np.isfinite(sp)) or np.any(sp <= 0.0):
        raise ValueError("stability map speeds must be a non-empty list of finite speeds > 0 rad/s "
                         "(a film carries no static load at rest)")
    if np.any(np.diff(sp) <= 0.0):
        raise ValueError("stability map speeds must rise strictly")
    return sp


def stability_map(definition: RotorDefinition, bearing_parameters: dict, speeds,
                  gravity: float = STANDARD_GRAVITY, n_modes: int = 6, step: float = 1e-4,
                  refine: bool = True, progress=None) -> StabilityMap:
    """Log decrements of the first ``n_modes`` modes over ``speeds`` [rad/s] and the threshold.

    ``bearing_parameters``: {station name: FloatingRingBearing parameters} for every bearing
    station of the rotor; ``gravity`` [m/s^2] along -y sets the static loads (0: concentric
    films, no load); ``step`` the relative finite-difference step of the film coefficients."""
    sp = _check_speeds(speeds)
    an = _Analysis(definition, bearing_parameters, gravity, n_modes, step)
    points, pools = [], []
    for i, s in enumerate(sp):
        points.append(an.point(s, pool=pools))
        if progress:
            progress(i + 1, sp.size)
    growth = np.array([p.max_real for p in points])
    threshold, from_start, mode = None, bool(growth[0] > 0.0), None
    if from_start:
        threshold = float(sp[0])
        mode = an.unstable_mode(sp[0])
    else:
        up = np.nonzero(growth > 0.0)[0]
        if up.size:
            k = int(up[0])
            lo, hi = float(sp[k - 1]), float(sp[k])
            if refine:
                threshold = brentq(lambda w: an.point(w, with_modes=False).max_real, lo, hi,
                                   xtol=1e-4 * hi, rtol=1e-6)
            else:
                threshold = lo + (hi - lo) * (-growth[k - 1]) / (growth[k] - growth[k - 1])
            mode = an.unstable_mode(min(hi, threshold * (1 + 1e-3)))
    index, mac = track_modes([v for _, v in pools], [np.array([m.eigenvalue for m in ms]) for ms, _ in pools],
                             n_modes)
    tracked = [[pools[i][0][c] if c >= 0 else None for c in index[i]] for i in range(len(pools))]
    return StabilityMap(speeds=sp, points=points,
                        loads={s: an.loads[i].copy() for i, s in enumerate(definition.station_names)},
                        gravity=an.gravity, threshold=threshold, unstable_from_start=from_start,
                        threshold_mode=mode, title=definition.title, tracked=tracked, tracking_mac=mac)


def plot_stability_map(smap: StabilityMap, path, n_modes: int | None = None, speed_unit: str = "rpm") -> None:
    """Write :func:`orchestrator.analysis.campbell_plots.stability_map_figure` to ``path``."""
    from .campbell_plots import stability_map_figure

    stability_map_figure(smap, speed_unit=speed_unit, n_modes=n_modes).savefig(path, dpi=120)


# ---------------------------------------------------------------------------------- system files
def system_stability_inputs(system):
    """(rotor definition, {station: bearing parameters}, top speed [rad/s]) of a parsed system
    file (orchestrator.cosim.system_file.SystemDefinition: one FlexibleRotor, FloatingRingBearing
    components on its stations).  The top speed is the rotor's run-up end speed."""
    from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE, load_rotor_file

    comps = system.components
    rotors = [c for c in comps.values() if c.fmu == "FlexibleRotor"]
    if len(rotors) != 1:
        raise ValueError(f"the stability map needs exactly one FlexibleRotor component, found {len(rotors)}")
    rotor = rotors[0]
    rp = dict(rotor.parameters)
    definition = load_rotor_file(rp.get("rotor_file") or DEFAULT_ROTOR_FILE)
    bearings = {}
    for c in comps.values():
        if c is rotor:
            continue
        if c.station is None or c.fmu != "FloatingRingBearing":
            raise ValueError(f"component {c.name} ({c.fmu}) is not a FloatingRingBearing on a rotor "
                             f"station: the stability map knows only rotor + floating ring bearings")
        if c.station not in definition.station_names:
            raise ValueError(f"component {c.name}: station {c.station!r} is not a bearing station of "
                             f"the rotor (stations: {definition.station_names})")
        bearings[c.station] = dict(c.parameters)
    top = float(rp.get("speed.end_speed", definition.speed.end_speed))
    return definition, bearings, abs(top)


def system_gravity(system) -> float:
    """Gravity g [m/s^2] along -y of a parsed system file, the one the run uses: its rotor
    file's ``[gravity]`` (absent: 0) acts on the rotor, each FloatingRingBearing's ``gravity``
    parameter (default of bearing_params: 0) on its ring.  They must agree (a run with gravity
    on the rotor but not on the rings, or the reverse, has no single static load case to
    linearize about): a clear error otherwise, naming the values."""
    from fmu_bearing.bearing_params import PARAMETER_DEFAULTS
    from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE, load_rotor_file

    comps = system.components
    rotor = next((c for c in comps.values() if c.fmu == "FlexibleRotor"), None)
    if rotor is None:
        raise ValueError("the system has no FlexibleRotor component")
    definition = load_rotor_file(dict(rotor.parameters).get("rotor_file") or DEFAULT_ROTOR_FILE)
    gx, gy = definition.gravity.vector
    if gx != 0.0 or gy > 0.0:
        raise ValueError(f"the rotor file's gravity {definition.gravity.vector} m/s^2 is not along -y: "
                         f"the linear analysis loads the bearings along -y only (give --gravity)")
    g_rotor = abs(float(gy))     # gy <= 0 here; abs also avoids printing -0
    found = {f"rotor {rotor.name} (rotor file [gravity])": g_rotor}
    for c in comps.values():
        if c.fmu == "FloatingRingBearing":
            g = dict(c.parameters).get("gravity", PARAMETER_DEFAULTS["gravity"])
            found[f"bearing {c.name} (parameter gravity)"] = float(g)
    if len(set(found.values())) > 1:
        listing = ", ".join(f"{k} = {v:g}" for k, v in found.items())
        raise ValueError(f"gravity differs between the system's components ({listing} m/s^2): the rotor "
                         f"file's [gravity] g and every bearing's gravity parameter must be equal (or "
                         f"give --gravity to linearize with another value)")
    return g_rotor


def system_runup_acceleration(system) -> float | None:
    """Constant acceleration [rad/s^2] of the system's FlexibleRotor run-up (None if it holds
    its speed), from its speed.* parameters or the rotor file's [speed]."""
    from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE, load_rotor_file

    rotor = next(c for c in system.components.values() if c.fmu == "FlexibleRotor")
    rp = dict(rotor.parameters)
    sp = load_rotor_file(rp.get("rotor_file") or DEFAULT_ROTOR_FILE).speed
    w0 = float(rp.get("speed.start_speed", sp.start_speed))
    w1 = float(rp.get("speed.end_speed", sp.end_speed))
    tr = float(rp.get("speed.ramp_time", sp.ramp_time))
    if tr <= 0 or w1 == w0:
        return None
    return abs(w1 - w0) / tr


__all__ = ["StabilityMap", "StabilityMode", "SpeedPoint", "LinearBearing", "system_matrices",
           "system_modes", "stability_map", "static_journal_loads",
           "plot_stability_map", "system_stability_inputs",
           "system_runup_acceleration", "system_gravity", "STANDARD_GRAVITY"]
