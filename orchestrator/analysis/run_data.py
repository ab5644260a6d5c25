"""A run's recorded channels as the run-up analysis reads them (results.h5, orchestrator.cosim.results)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orchestrator.cosim.results import load_results, read_info, results_path


class AnalysisError(ValueError):
    """The results cannot be analysed (the message says which channel or setting is missing)."""


@dataclass
class BearingSignals:
    name: str
    rotor: str
    station: str
    channel: str                      # name of the whirl signal, "<rotor>.<station>.x+iy"
    z: np.ndarray                     # journal relative to housing, x + i y [m]
    ring_omega: np.ndarray | None     # [rad/s]; zeros for a fixed ring
    fixed: bool
    c_inner: float | None             # radial clearances [m] from the parameters
    c_outer: float | None
    z_ring: np.ndarray | None = None  # ring centre relative to the bore, x + i y [m]
    z_journal_ring: np.ndarray | None = None   # journal relative to ring [m]
    eps_inner: np.ndarray | None = None
    eps_outer: np.ndarray | None = None


@dataclass
class RunData:
    path: Path
    info: dict
    t: np.ndarray
    omega: np.ndarray                 # shaft speed [rad/s]
    phi: np.ndarray                   # shaft angle [rad]
    speed_channel: str
    bearings: list
    channels: set
    results: np.ndarray
    notes: list = field(default_factory=list)

    @property
    def speed_hz(self) -> np.ndarray:
        return self.omega / (2.0 * math.pi)


def _param(comps, comp, name):
    v = comps.get(comp, {}).get("parameters", {}).get(name)
    return v


def load_run(results_dir) -> RunData:
    """Read the results and put together the signals the classification needs."""
    path = results_path(results_dir)
    try:
        info = read_info(path)
        r = load_results(path)
    except BlockingIOError as exc:
        raise AnalysisError(f"cannot read {path}: it is locked by another process (is a run still "
                            f"writing it?): {exc}") from None
    except (OSError, KeyError) as exc:
        raise AnalysisError(f"cannot read {path} as frb-cosim results: {type(exc).__name__}: {exc}") from None
    names = set(r.dtype.names) - {"time"}
    meta = info.get("metadata", {}) or {}
    bearings_meta = meta.get("bearings", {}) or {}
    comps = meta.get("components", {}) or {}
    notes = []
    if len(r) == 0:
        raise AnalysisError(f"{path} has no rows (run status {info['status']}: {info['message'] or 'no message'})")
    t = np.asarray(r["time"], dtype=float)
    if bearings_meta:
        rotor = next(iter(bearings_meta.values()))["rotor"]
    else:
        rotors = [n for n, c in comps.items() if c.get("model_identifier") == "FlexibleRotor"]
        rotor = rotors[0] if rotors else None
    if rotor is None:
        cands = sorted(n for n in names if n.endswith(".omega") and n.count(".") == 1)
        rotor = cands[0].split(".")[0] if cands else "rotor"
    speed_channel = f"{rotor}.omega"
    if speed_channel not in names:
        raise AnalysisError(f"{path}: the shaft speed channel {speed_channel} was not recorded "
                            f"(channels: {', '.join(sorted(names)) or 'none'})")
    omega = np.asarray(r[speed_channel], dtype=float)
    if f"{rotor}.phi" in names:
        phi = np.asarray(r[f"{rotor}.phi"], dtype=float)
    else:
        phi = np.concatenate([[0.0], np.cumsum(0.5 * (omega[1:] + omega[:-1]) * np.diff(t))])
    bearings = []
    for b, bm in bearings_meta.items():
        rot, st = bm["rotor"], bm["station"]
        kx, ky = f"{rot}.{st}.x", f"{rot}.{st}.y"
        if kx not in names or ky not in names:
            notes.append(f"bearing {b}: journal channels {kx}/{ky} not recorded, not classified")
            continue
        hx = r[f"{b}.housing.x"] if f"{b}.housing.x" in names else 0.0
        hy = r[f"{b}.housing.y"] if f"{b}.housing.y" in names else 0.0
        z = (r[kx] - hx) + 1j * (r[ky] - hy)
        fixed = bool(_param(comps, b, "ring.fixed"))
        if fixed:
            ring_omega = np.zeros_like(t)
        elif f"{b}.ring.omega" in names:
            ring_omega = np.asarray(r[f"{b}.ring.omega"], dtype=float)
        else:
            ring_omega = None
            notes.append(f"bearing {b}: {b}.ring.omega not recorded, inner/outer whirl not attributed")
        ci, co = _param(comps, b, "inner.C"), _param(comps, b, "outer.C")
        bs = BearingSignals(b, rot, st, f"{rot}.{st}.x+iy", z, ring_omega, fixed,
                            float(ci) if isinstance(ci, (int, float)) and ci > 0 else None,
                            float(co) if isinstance(co, (int, float)) and co > 0 else None)
        if not fixed and f"{b}.ring.x" in names and f"{b}.ring.y" in names:
            zr = r[f"{b}.ring.x"] + 1j * r[f"{b}.ring.y"]
            zh = (hx + (r[f"{b}.mount.x"] if f"{b}.mount.x" in names else 0.0)) + \
                1j * (hy + (r[f"{b}.mount.y"] if f"{b}.mount.y" in names else 0.0))
            bs.z_ring = zr - zh
            bs.z_journal_ring = (r[kx] + 1j * r[ky]) - zr
        if f"{b}.inner.eps" in names:
            bs.eps_inner = np.asarray(r[f"{b}.inner.eps"], dtype=float)
        if f"{b}.outer.eps" in names and not fixed:
            bs.eps_outer = np.asarray(r[f"{b}.outer.eps"], dtype=float)
        bearings.append(bs)
    if not bearings_meta:
        notes.append("the results metadata names no bearings: nothing to classify")
    return RunData(path, info, t, omega, phi, speed_channel, bearings, names, r, notes)


# ------------------------------------------------------------------------------ short-time spectra
