"""Monolithic reference: the rotor and every bearing integrated as ONE ODE with scipy (no FMI).

``run_reference(definition, out_dir)`` takes the same :class:`SystemDefinition` as the
co-simulation master, builds its :class:`~orchestrator.reference.model.MonolithicModel` (the same
physics cores in process, the ODE ``z' = f(t, z)`` of rotor, rings and mounts) and integrates it.

Integration: ``scipy.integrate.Radau`` (default) or ``LSODA`` stepped one step at a time, its
dense output sampled at the output interval and streamed to ``OUT/results.h5`` through
``orchestrator.cosim.results.ResultWriter`` (bounded memory, same layout as the master's), with the same channel names as the
co-simulation records.  Tolerances: ``rtol`` relative, ``atol`` relative to the state scales
(positions: the smallest film clearance C_min; velocities: 1e4 C_min /s; ring spin: 1e3 rad/s),
i.e. ``atol_i = atol * scale_i``.  The Jacobian is semi-analytic: the rotor part exactly, the
bearing blocks by central differences of the bearing kernel (orchestrator.reference.kernels).
"""
from __future__ import annotations

import fnmatch
import math
import platform
import sys
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orchestrator.cosim.results import ResultWriter

from .model import MonolithicModel, ReferenceError

METHODS = ("Radau", "LSODA")
DEFAULT_RTOL = 1e-8
DEFAULT_ATOL = 1e-8


@dataclass
class ReferenceSummary:
    """What :func:`run_reference` did (times in s)."""

    status: str
    message: str
    out_dir: Path
    results_path: Path
    method: str
    rtol: float
    atol: float
    start_time: float
    stop_time: float
    end_time: float
    n_samples: int
    n_states: int
    wall_time: float
    n_steps: int = 0
    n_rhs: int = 0
    n_jac: int = 0
    n_lu: int = 0
    channels: list = field(default_factory=list)

    def __str__(self) -> str:
        return (f"reference ({self.method}, rtol={self.rtol:g}, atol={self.atol:g}): {self.status}"
                f"{' - ' + self.message if self.message else ''}; t = {self.start_time:g} .. "
                f"{self.end_time:g} s, {self.n_samples} samples, {self.n_states} states, "
                f"{self.n_steps} steps, {self.n_rhs} f-evaluations, {self.n_jac} Jacobians, "
                f"{self.n_lu} LU; wall {self.wall_time:.2f} s -> {self.results_path}")



def resolve_channels(patterns, variables):
    """Expand the system's channel patterns ("comp.var"; fnmatch globs match outputs only,
    an exact name may also be an input) in pattern order, without duplicates, into
    ``[(name, unit, type)]``.  A pattern that matches nothing is an error."""
    if not patterns:
        raise ReferenceError("the system records no channels")
    info = {v[0]: v for v in variables}
    outputs = [v[0] for v in variables if v[3]]
    out = []
    seen = set()
    for pat in patterns:
        if pat in info:
            hits = [pat]
        else:
            hits = [n for n in outputs if fnmatch.fnmatchcase(n, pat)]
        if not hits:
            raise ReferenceError(f"channel {pat!r} matches no variable of the reference model")
        for h in hits:
            if h not in seen:
                seen.add(h)
                out.append(h)
    return [(n, info[n][1], info[n][2]) for n in out]


# ====================================================================== driver
def _metadata(definition, model, method, rtol, atol, stop, interval, macro_step):
    import importlib.metadata as im

    versions = {}
    for pkg in ("numpy", "scipy", "numba", "h5py", "fmpy", "frb-cosim"):
        try:
            versions[pkg] = im.version(pkg)
        except im.PackageNotFoundError:
            pass
    comps = {c.name: {"fmu": c.fmu, "station": c.station, "rotor": getattr(c, "rotor", None),
                      "housing": getattr(c, "housing", None), "parameters": dict(c.parameters)}
             for c in definition.components.values()}
    for name, core in model.bearings.items():  # every parameter, defaults included
        comps[name]["parameters"] = {k: v for k, v in core.p.items()}
    sim = definition.simulation
    return {
        "kind": "monolithic reference",
        "title": getattr(definition, "title", ""),
        "system_path": str(definition.path) if getattr(definition, "path", None) else None,
        "simulation": {"start_time": sim.start_time, "stop_time": stop, "macro_step": sim.macro_step,
                       "output_interval": sim.output_interval},
        "components": comps,
        "bearings": {spec.name: {"rotor": model.rotor_name, "station": model.stations[spec.name]}
                     for spec in model.bearing_specs},
        "solver": f"scipy.integrate.{method}", "rtol": rtol, "atol": atol,
        "atol_scales": {"position_m": model.cmin, "velocity_m_s": 1e4 * model.cmin,
                        "ring_speed_rad_s": 1e3},
        "start_time": model.t0, "stop_time": stop, "output_interval": interval,
        "macro_step_ignored": macro_step, "n_states": model.N, "rotor_dof": model.n,
        "rotor_file": str(model.rotor_file), "versions": versions,
        "python": platform.python_version(),
    }


def run_reference(definition, out_dir, *, stop_time=None, macro_step=None, rtol=DEFAULT_RTOL,
                  atol=DEFAULT_ATOL, method="Radau", progress=False, max_step=None,
                  first_step=None):
    """Integrate ``definition`` monolithically and write ``OUT/results.h5``.

    ``stop_time`` overrides the system's; ``macro_step`` is accepted for symmetry with the
    master and only recorded (the ODE solver chooses its own steps); ``rtol``/``atol`` see the
    module docstring; ``method`` "Radau" or "LSODA".  Samples at ``start_time + k *
    output_interval`` up to ``stop_time`` (inclusive).  Returns a :class:`ReferenceSummary`;
    a solver failure or Ctrl-C keeps the samples written so far (status "failed" /
    "interrupted")."""
    from scipy.integrate import LSODA, Radau

    if method not in METHODS:
        raise ReferenceError(f"method must be one of {METHODS}, got {method!r}")
    if not (rtol > 0 and atol > 0):
        raise ReferenceError("rtol and atol must be > 0")
    sim = definition.simulation
    t0 = float(sim.start_time)
    stop = float(sim.stop_time if stop_time is None else stop_time)
    interval = float(sim.output_interval)
    if not stop > t0:
        raise ReferenceError(f"stop_time {stop} s must be after start_time {t0} s")
    if not interval > 0:
        raise ReferenceError(f"output_interval must be > 0, got {interval}")
    model = MonolithicModel(definition)
    all_vars = model.variables()
    var_index = {v[0]: i for i, v in enumerate(all_vars)}
    channels = resolve_channels(list(definition.channels or []), all_vars)
    names = [c[0] for c in channels]
    meta = _metadata(definition, model, method, rtol, atol, stop, interval, macro_step)
    writer = ResultWriter(out_dir, channels, meta, system_text=getattr(definition, "source_text", "") or "")
    n_out = int(math.floor((stop - t0) / interval * (1 + 1e-12) + 1e-9))
    out_times = t0 + interval * np.arange(n_out + 1)
    out_times[-1] = min(out_times[-1], stop)
    if out_times[-1] < stop * (1 - 1e-12) - 1e-15:
        out_times = np.append(out_times, stop)
    atol_v = atol * model.scale
    kw = {}
    if max_step is not None:
        kw["max_step"] = max_step
    if first_step is not None:
        kw["first_step"] = first_step
    wall0 = _time.perf_counter()
    status, message = "completed", ""
    k_out = 0
    n_steps = 0
    solver = None
    t_end = t0
    bar = None
    if progress:
        try:
            from tqdm import tqdm
            bar = tqdm(total=round(stop - t0, 12), desc="reference, simulated time",
                       bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.4g}/{total:.4g} s "
                                  "[{elapsed}<{remaining}]", file=sys.stderr, dynamic_ncols=True)
        except ImportError:
            bar = None
    try:
        if method == "Radau":
            solver = Radau(model.fun, t0, model.z0.copy(), stop, rtol=rtol, atol=atol_v,
                           jac=model.jac, **kw)
        else:
            solver = LSODA(model.fun, t0, model.z0.copy(), stop, rtol=rtol, atol=atol_v,
                           jac=model.jac, **kw)

        pick = np.array([var_index[nm] for nm in names], dtype=np.int64)
        row = np.empty(model.n_variables)

        def emit(t, z):
            writer.append(t, model.sample_row(t, z, row)[pick])

        emit(t0, model.z0)
        k_out = 1
        while k_out < len(out_times):
            msg = solver.step()
            n_steps += 1
            if solver.status == "failed":
                status, message = "failed", f"solver failed at t = {solver.t} s: {msg}"
                break
            t_new = solver.t
            if k_out < len(out_times) and out_times[k_out] <= t_new:
                dense = solver.dense_output()
                while k_out < len(out_times) and out_times[k_out] <= t_new:
                    tk = out_times[k_out]
                    emit(tk, solver.y if tk == t_new else dense(tk))
                    k_out += 1
            if bar is not None:
                bar.update(t_new - t_end)
            t_end = t_new
            if solver.status == "finished" and k_out < len(out_times):
                emit(out_times[k_out], solver.y)
                k_out += 1
    except KeyboardInterrupt:
        status, message = "interrupted", f"interrupted at t = {t_end} s"
    except FloatingPointError as exc:
        status, message = "failed", str(exc)
    finally:
        if bar is not None:
            bar.close()
        writer.close(status=status, message=message)
    wall = _time.perf_counter() - wall0
    res_path = Path(out_dir) / "results.h5"
    summary = ReferenceSummary(
        status=status, message=message, out_dir=Path(out_dir), results_path=res_path,
        method=method, rtol=rtol, atol=atol, start_time=t0, stop_time=stop,
        end_time=float(out_times[k_out - 1]) if k_out else t0, n_samples=k_out, n_states=model.N,
        wall_time=wall, n_steps=n_steps, n_rhs=model.n_rhs,
        n_jac=model.n_jac, n_lu=int(getattr(solver, "nlu", 0) or 0), channels=names)
    return summary


def orbit_rms_error(ref, other, stations, rotor="rotor", t_min=0.0):
    """Relative RMS journal-orbit error ``e = sqrt(sum_s mean_t |r_s - r_s,ref|^2) /
    sqrt(sum_s mean_t |r_s,ref|^2)`` with ``r_s = (x_s, y_s)`` the journal centre of station s,
    over the common output times t >= t_min (structured arrays from load_results)."""
    t_ref, t_o = ref["time"], other["time"]
    common, i_r, i_o = np.intersect1d(np.round(t_ref, 12), np.round(t_o, 12), return_indices=True)
    sel = common >= t_min - 1e-12
    i_r, i_o = i_r[sel], i_o[sel]
    if i_r.size < 10:
        raise ValueError(f"only {i_r.size} common output times to compare")
    num = den = 0.0
    for s in stations:
        for c in ("x", "y"):
            a = ref[f"{rotor}.{s}.{c}"][i_r]
            b = other[f"{rotor}.{s}.{c}"][i_o]
            num += float(np.mean((b - a) ** 2))
            den += float(np.mean(a ** 2))
    return math.sqrt(num / den)


def orbit_envelope_error(ref, other, stations, rotor="rotor", window=0.25):
    """Relative RMS difference of the journal-orbit envelopes, for long run-ups through
    self-excited whirl where the orbits' phases decorrelate: per window of ``window`` s,
    ``A_w = sqrt(sum_s mean_{t in w} |r_s|^2)``; returns ``sqrt(mean_w (A_w - A_w,ref)^2) /
    sqrt(mean_w A_w,ref^2)`` over the common output times."""
    t_ref, t_o = ref["time"], other["time"]
    common, i_r, i_o = np.intersect1d(np.round(t_ref, 12), np.round(t_o, 12), return_indices=True)
    if i_r.size < 10:
        raise ValueError(f"only {i_r.size} common output times to compare")
    edges = np.arange(common[0], common[-1] + window, window)
    w = np.searchsorted(edges, common, side="right") - 1
    a_ref = np.zeros(edges.size)
    a_oth = np.zeros(edges.size)
    cnt = np.bincount(w, minlength=edges.size).astype(float)
    for s in stations:
        for c in ("x", "y"):
            a_ref += np.bincount(w, ref[f"{rotor}.{s}.{c}"][i_r] ** 2, minlength=edges.size)
            a_oth += np.bincount(w, other[f"{rotor}.{s}.{c}"][i_o] ** 2, minlength=edges.size)
    ok = cnt > 0
    a_ref = np.sqrt(a_ref[ok] / cnt[ok])
    a_oth = np.sqrt(a_oth[ok] / cnt[ok])
    return math.sqrt(float(np.mean((a_oth - a_ref) ** 2)) / float(np.mean(a_ref ** 2)))


__all__ = ["run_reference", "orbit_rms_error", "orbit_envelope_error", "MonolithicModel", "ReferenceSummary", "ReferenceError",
           "resolve_channels", "METHODS"]
