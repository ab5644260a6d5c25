"""Campbell diagram of a rotor in its bearings, modes tracked across speeds by MAC.

Two bearing models:

* ``"frb"`` -- the floating ring bearings of a system file, linearized as in
  :mod:`orchestrator.analysis.stability_map` (the same model ``frb-cosim stability`` uses, [Bin]
  §3.3): at each speed each bearing's static equilibrium under the rotor weight share (ring
  speed from the torque balance), the inner film's K, C between journal and ring and the outer
  film's K, C between ring and housing, the ring a mass with two translational DOFs.  The films
  are NOT reduced to equivalent bearing coefficients: the ring stays a DOF, so ring modes and
  the two film whirls appear as modes of their own;
* ``"linear"`` -- the rotor file's own ``[[bearing]]`` coefficients (fmu_rotor.modal).

At each speed all oscillating eigenvalues ``lambda = sigma + i w_d`` (w_d > 0; rigid-body roots
dropped) are candidates; the first ``n_modes`` by |lambda| at the lowest speed start the tracks
and :func:`fmu_rotor.mode_tracking.track_modes` follows them (MAC of the eigenvectors of
neighbouring speeds, Hungarian assignment), so a branch keeps its colour through crossings and
is not dropped when another mode falls below it.  Critical speeds: where a forward-whirling
branch crosses an order line ``w_d = order * Omega`` (linear interpolation on the grid).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fmu_rotor.mode_tracking import track_modes
from fmu_rotor.modal import linear_model
from fmu_rotor.rotor_file import RotorDefinition

from .stability_map import STANDARD_GRAVITY, _Analysis, _check_speeds, _eigen


@dataclass
class Campbell:
    """Tracked modes over speed.  Arrays are (n_speeds, n_modes); NaN where a track has no
    mode.  ``shapes`` (n_speeds, n_modes, n_nodes, 2) complex x, y of every node, ``ring_shapes``
    (n_speeds, n_modes, n_stations, 2) the rings' x, y (NaN for plain / linear bearings), both
    scaled so the largest node translation is 1 and real."""

    speeds: np.ndarray              # rad/s
    frequency_hz: np.ndarray        # damped natural frequency w_d / 2 pi
    log_dec: np.ndarray             # -2 pi sigma / w_d (negative: unstable)
    forward: np.ndarray             # bool, forward whirl of the rotor nodes
    mac: np.ndarray                 # MAC of each tracking step (1 at the first speed)
    shapes: np.ndarray
    ring_shapes: np.ndarray
    node_z: np.ndarray              # m
    stations: dict                  # station name -> z [m]
    bearing_model: str              # "frb" or "linear"
    title: str = ""
    gravity: float = 0.0            # m/s^2 (frb)
    notes: list = field(default_factory=list)

    @property
    def n_modes(self) -> int:
        return self.frequency_hz.shape[1]

    def critical_speeds(self, order: float = 1.0) -> list[dict]:
        """Crossings of forward branches with ``w_d = order * Omega``: list of dicts with
        ``mode`` (1-based track), ``speed_rad_s``, ``speed_rpm``, ``frequency_hz``, ``log_dec``."""
        out = []
        w = self.speeds
        for k in range(self.n_modes):
            g = 2 * math.pi * self.frequency_hz[:, k] - order * w
            for i in range(len(w) - 1):
                a, b = g[i], g[i + 1]
                if not (np.isfinite(a) and np.isfinite(b)) or not (self.forward[i, k] and self.forward[i + 1, k]):
                    continue
                if a == 0.0 or a * b < 0.0:
                    t = 0.0 if a == 0.0 else a / (a - b)
                    s = w[i] + t * (w[i + 1] - w[i])
                    ld = self.log_dec[i, k] + t * (self.log_dec[i + 1, k] - self.log_dec[i, k])
                    out.append({"mode": k + 1, "order": order, "speed_rad_s": float(s),
                                "speed_rpm": float(s * 30.0 / math.pi),
                                "frequency_hz": float(order * s / (2 * math.pi)), "log_dec": float(ld)})
        return sorted(out, key=lambda d: d["speed_rad_s"])

    def index_of_speed(self, speed: float) -> int:
        """The grid index nearest ``speed`` [rad/s]."""
        return int(np.argmin(np.abs(self.speeds - float(speed))))

    def as_dict(self) -> dict:
        def col(a):
            return [[None if not np.isfinite(v) else float(v) for v in row] for row in a]
        return {"title": self.title, "bearing_model": self.bearing_model, "gravity_m_s2": self.gravity,
                "speeds_rad_s": self.speeds.tolist(),
                "speeds_rpm": (self.speeds * 30.0 / math.pi).tolist(),
                "frequency_hz": col(self.frequency_hz), "log_dec": col(self.log_dec),
                "whirl": [["forward" if f else "backward" for f in row] for row in self.forward],
                "tracking_mac": col(self.mac),
                "critical_speeds": self.critical_speeds(1.0), "notes": list(self.notes)}


def _oscillating(lam, vec):
    scale = np.abs(lam).max() if lam.size else 1.0
    keep = (lam.imag > 1e-9 * scale) & (np.abs(lam) > 1e-7 * scale)
    lam, vec = lam[keep], vec[:, keep]
    order = np.argsort(np.abs(lam), kind="stable")
    return lam[order], vec[:, order]


def _assemble(speeds, n_modes, eig_at, model, station_nodes, n_nodes, n_st):
    lams, vecs, rings_all = [], [], []
    for s in speeds:
        lam, vec, rings = eig_at(float(s))
        lam, vec = _oscillating(lam, vec)
        lams.append(lam)
        vecs.append(vec)
        rings_all.append(rings)
    if not lams[0].size:
        raise ValueError("the rotor has no oscillating mode at the lowest speed")
    index, mac = track_modes(vecs, lams, n_modes)
    ns = len(speeds)
    f = np.full((ns, n_modes), np.nan)
    ld = np.full((ns, n_modes), np.nan)
    fwd = np.zeros((ns, n_modes), dtype=bool)
    shapes = np.full((ns, n_modes, n_nodes, 2), np.nan, dtype=complex)
    rshapes = np.full((ns, n_modes, n_st, 2), np.nan, dtype=complex)
    n = model.ndof
    for i in range(ns):
        for k in range(n_modes):
            c = index[i, k]
            if c < 0:
                continue
            lk = lams[i][c]
            v = vecs[i][:, c]
            phys = (model.T @ v[:n]).reshape(-1, 4)
            xy = phys[:, :2]
            F = np.sum(np.abs(xy[:, 0] + 1j * xy[:, 1]) ** 2)
            B = np.sum(np.abs(xy[:, 0] - 1j * xy[:, 1]) ** 2)
            fwd[i, k] = (F >= B) == (speeds[i] >= 0.0)
            j = np.unravel_index(np.argmax(np.abs(xy)), xy.shape)
            norm = xy[j] if abs(xy[j]) > 0 else 1.0
            shapes[i, k] = xy / norm
            for st, r in enumerate(rings_all[i]):
                if r is not None:
                    rshapes[i, k, st] = v[r] / norm
            f[i, k] = lk.imag / (2 * math.pi)
            ld[i, k] = -2 * math.pi * lk.real / lk.imag
    if ns > 1 and speeds[0] == 0.0:
        # at rest each forward/backward pair is degenerate and its orbit sense arbitrary: the
        # limit Omega -> 0+ (the next speed) labels it
        fwd[0] = fwd[1]
    return f, ld, fwd, mac, shapes, rshapes


def campbell_frb(definition: RotorDefinition, bearing_parameters: dict, speeds,
                 gravity: float = STANDARD_GRAVITY, n_modes: int = 8, step: float = 1e-4) -> Campbell:
    """Campbell diagram of the rotor in its floating ring bearings, linearized at each speed
    [rad/s, > 0] as in :func:`orchestrator.analysis.stability_map.stability_map`."""
    sp = _check_speeds(speeds)
    an = _Analysis(definition, bearing_parameters, gravity, n_modes, step)

    def eig_at(s):
        lam, vec, rings, _ = an.eigen(s)
        return lam, vec, rings

    f, ld, fwd, mac, shapes, rshapes = _assemble(
        sp, n_modes, eig_at, an.model, None, definition.shaft.n_nodes, len(definition.bearings))
    return Campbell(speeds=sp, frequency_hz=f, log_dec=ld, forward=fwd, mac=mac, shapes=shapes,
                    ring_shapes=rshapes, node_z=np.asarray(definition.shaft.nodes, dtype=float),
                    stations={b.name: float(definition.shaft.nodes[b.node]) for b in definition.bearings},
                    bearing_model="frb", title=definition.title, gravity=an.gravity)


def campbell_linear(definition: RotorDefinition, speeds, n_modes: int = 8) -> Campbell:
    """Campbell diagram of the rotor on its rotor file's linear ``[[bearing]]`` coefficients."""
    sp = np.asarray(speeds, dtype=float).ravel()
    if sp.size == 0 or not np.all(np.isfinite(sp)):
        raise ValueError("Campbell diagram needs a non-empty list of finite speeds (rad/s)")
    if np.any(np.diff(sp) <= 0.0):
        raise ValueError("Campbell diagram speeds must rise strictly")
    if isinstance(n_modes, bool) or not isinstance(n_modes, int) or n_modes < 1:
        raise ValueError(f"number of modes must be a positive integer, got {n_modes!r}")
    model = linear_model(definition)

    def eig_at(s):
        lam, vec = _eigen(model.M, model.C + model.Cb + s * model.G, model.K + model.Kb)
        return lam, vec, [None] * model.station_idx.shape[0]

    f, ld, fwd, mac, shapes, rshapes = _assemble(
        sp, n_modes, eig_at, model, None, definition.shaft.n_nodes, len(definition.bearings))
    return Campbell(speeds=sp, frequency_hz=f, log_dec=ld, forward=fwd, mac=mac, shapes=shapes,
                    ring_shapes=rshapes, node_z=np.asarray(definition.shaft.nodes, dtype=float),
                    stations={b.name: float(definition.shaft.nodes[b.node]) for b in definition.bearings},
                    bearing_model="linear", title=definition.title, gravity=0.0)


def system_campbell(system, bearings: str = "frb", max_speed: float | None = None, points: int = 41,
                    n_modes: int = 8, gravity: float | None = None) -> Campbell:
    """Campbell diagram of a parsed system file (orchestrator.cosim.system_file): ``bearings
    "frb"`` its floating ring bearings linearized at ``points`` speeds from ``max_speed / points``
    to ``max_speed`` [rad/s, default: the rotor's run-up end speed] under the system's own gravity
    (``gravity`` overrides it), ``"linear"`` its rotor file's coefficients from rest."""
    from .stability_map import system_gravity, system_stability_inputs

    if bearings not in ("frb", "linear"):
        raise ValueError(f"bearings must be 'frb' or 'linear', got {bearings!r}")
    if isinstance(points, bool) or not isinstance(points, int) or points < 2:
        raise ValueError(f"points must be an integer >= 2, got {points!r}")
    definition, params, top = system_stability_inputs(system)
    w = top if max_speed is None else float(max_speed)
    if not (math.isfinite(w) and w > 0):
        raise ValueError(f"the highest speed must be > 0 rad/s, got {w!r} (the run-up has no end speed: "
                         f"give max_speed)")
    if bearings == "linear":
        return campbell_linear(definition, np.linspace(0.0, w, points), n_modes)
    g = system_gravity(system) if gravity is None else float(gravity)
    return campbell_frb(definition, params, np.linspace(w / points, w, points), gravity=g, n_modes=n_modes)


__all__ = ["Campbell", "campbell_frb", "campbell_linear", "system_campbell"]
