"""The co-simulation master: couples FMUs through fmpy's low-level fmi2 calls (FMI only, no physics).

:func:`run_system` takes a :class:`~orchestrator.cosim.system_file.SystemDefinition`, builds/loads the
FMUs, sets parameters, initializes them in dependency order, and runs the macro-step loop:

* **Gauss-Seidel** (default): components are stepped one after the other in the order of a
  topological sort of the connections without the feedback ones (rotor, then structures, then
  bearings); a component's inputs from components already stepped are their outputs at the step
  end, the others (feedback) their outputs at the step start. An FMU with a String parameter
  ``inputs_at`` gets ``"step_end"`` when all its inputs come from components stepped before it.
* **Jacobi**: every component steps from the outputs at the step start (``inputs_at =
  "step_start"``).
* **Extrapolation** 0/1/2: inputs whose source has not been stepped yet get the polynomial
  through the source's last 1/2/3 accepted samples, evaluated at the step midpoint (0: the value
  at the step start).
* **Linear-implicit**: the automatic ``linearization`` connections (bearing ``journal.dF..`` ->
  rotor ``<station>.dF..``) are made; with ``linear_implicit = false`` they are left out and the
  rotor inputs set to 0.
* **Step control** (optional): every step starts from saved FMU states (fmi2GetFMUstate); the
  local error is estimated from the difference between the computed coupling outputs and their
  extrapolation from previous samples, or by step doubling; a rejected step is rolled back
  (fmi2SetFMUstate) and retried with a smaller step.

Per FMU and macro step the loop makes one fmi2SetReal, one fmi2DoStep and one fmi2GetReal on
preallocated ctypes value-reference arrays pointing into numpy buffers; connection values are
copied with numpy index arrays (wiring: :mod:`.plan`; the coupling steps: :mod:`.algorithms`;
step control: :mod:`.step_control`). Recorded outputs that are not coupling variables are read
only at output times. Failures (an FMU status above warning, a non-finite coupling value,
SIGINT) stop the run cleanly: the results file keeps every row recorded up to the last good
step and is marked failed/interrupted with a message naming the FMU and variable.
"""
from __future__ import annotations

import dataclasses
import fnmatch
import math
import signal
import sys
import threading
import time as _time
from functools import partial
from pathlib import Path

import numpy as np

from orchestrator.cosim.algorithms import STEPS, History
from orchestrator.cosim.fmu_runner import FmuCallError, builtin_fmu
from orchestrator.cosim.multirate import multirate_steps
from orchestrator.cosim.plan import CouplingError, System, build_plans
from orchestrator.cosim.results import ResultWriter
from orchestrator.cosim.step_control import controlled_steps
from orchestrator.cosim.summary import SUMMARY_FINAL, SUMMARY_MAX, RunSummary
from orchestrator.cosim.system_file import BUILTIN_FMUS, SystemDefinition, component_rates, fmu_options

__all__ = ["CouplingError", "RunSummary", "SUMMARY_FINAL", "SUMMARY_MAX", "resolve_fmu_paths", "run_system"]

_pc = _time.perf_counter


# ------------------------------------------------------------------------------ setup helpers

def _versions() -> dict:
    """Versions of Python and of the packages a run depends on (stored in the results)."""
    import platform

    out = {"python": platform.python_version()}
    for mod in ("numpy", "scipy", "numba", "fmpy", "pythonfmu", "h5py", "tqdm"):
        try:
            m = __import__(mod)
            out[mod] = getattr(m, "__version__", "?")
        except Exception:  # noqa: BLE001
            out[mod] = None
    try:
        from importlib.metadata import version

        out["frb-cosim"] = version("frb-cosim")
    except Exception:  # noqa: BLE001
        out["frb-cosim"] = None
    return out


def resolve_fmu_paths(definition: SystemDefinition, fmu_dir=None) -> dict:
    """Component -> .fmu path; built-in FMUs are built (or found) in the build cache."""
    paths = {}
    built = {}
    for c in definition.components.values():
        if c.fmu in BUILTIN_FMUS:
            opts = fmu_options(c)
            key = (c.fmu, tuple(sorted(opts.items())))
            if key not in built:
                built[key] = builtin_fmu(BUILTIN_FMUS[c.fmu], fmu_dir, **opts)
            paths[c.name] = built[key]
        else:
            paths[c.name] = Path(c.fmu)
    return paths


class _Sigint:
    """SIGINT sets a flag the loop polls (a KeyboardInterrupt raised inside an FMU's Python slave
    would turn into an FMU error)."""

    def __init__(self):
        self.flag = False
        self._old = None

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handler)
        return self

    def _handler(self, signum, frame):
        if self.flag:  # second Ctrl-C: give up at once
            raise KeyboardInterrupt
        self.flag = True

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        return False


def run_system(definition: SystemDefinition, out_dir, *, stop_time=None, macro_step=None, progress=True,
               fmu_dir=None, chunk_rows: int = 4096, paths: dict | None = None) -> RunSummary:
    """Run the co-simulation and write OUT/results.h5; returns a :class:`RunSummary`.

    ``paths``: component -> .fmu, to skip building; ``fmu_dir``: build cache for built-in FMUs.
    Bad definitions raise ValueError before anything runs; failures during the run are reported
    in the summary (status "failed"/"interrupted") and in the results file.
    """
    wall0 = _time.perf_counter()
    d = definition.with_overrides(stop_time=stop_time, macro_step=macro_step)
    component_rates(d)  # (multi-rate settings against an overridden macro_step)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if paths is None:
        paths = resolve_fmu_paths(d, fmu_dir)
    # SIGINT only sets a flag from here on (a KeyboardInterrupt raised inside an FMU's Python
    # slave would become an FMU error); the loop polls it, also right after the initialization
    with _Sigint() as sigint:
        return _run(d, out_dir, paths, progress, chunk_rows, wall0, sigint)


def _metadata(d: SystemDefinition, sysm: System, paths: dict) -> dict:
    """The run's description stored in the results file."""
    return {
        "title": d.title,
        "system_path": str(d.path) if d.path else None,
        "versions": _versions(),
        "simulation": dataclasses.asdict(d.simulation),
        "master": dataclasses.asdict(d.master),
        "order": sysm.order,
        "components": {
            n: {"fmu": str(paths[n]), "model_identifier": sysm.inst[n].loaded.model_identifier,
                "guid": sysm.inst[n].md.guid, "station": d.components[n].station,
                "rotor": d.components[n].rotor, "housing": d.components[n].housing,
                "parameters": sysm.inst[n].parameter_values()}
            for n in sysm.order},
        "bearings": {n: {"rotor": r, "station": s} for n, (r, s) in d.bearings.items()},
        "connections": [[c.src, c.dst, c.kind] for c in sysm.conns],
    }


def _run(d, out_dir, paths, progress, chunk_rows, wall0, sigint):
    """Load, check and wire the FMUs, open the results file and run the loop; the FMUs are closed
    and the results file marked on every way out."""
    sysm = System(d, paths)
    failed_comp = None
    writer = None
    try:
        sysm.prepare()
        for name in sysm.order:
            sysm.inst[name].set_parameters(sysm.params[name], f"[components.{name}.parameters]")
        sysm.bind()
        metadata = _metadata(d, sysm, paths)
        writer = ResultWriter(out_dir, sysm.channel_specs, metadata, d.source_text, chunk_rows=chunk_rows)
        summary = _loop(sysm, d, writer, progress, wall0, sigint)
        summary.out_dir = out_dir
        return summary
    except BaseException as exc:
        failed_comp = getattr(exc, "instance", None)
        if writer is not None and not writer.closed:
            writer.close("interrupted" if isinstance(exc, KeyboardInterrupt) else "failed", str(exc))
        raise
    finally:
        if writer is not None and not writer.closed:
            writer.close("failed", "closed without a status")
        sysm.close(failed=failed_comp or getattr(sysm, "failed", None))


# ------------------------------------------------------------------------------ the loop

class _Recorder:
    """Appends one results row per call: reads the recorded-only and Boolean outputs, keeps the
    maxima of the SUMMARY_MAX channels and the FMI time spent reading."""

    __slots__ = ("A", "writer", "ch_idx", "rec_get", "bool_get", "names", "sum_max", "sum_fin",
                 "ch_max", "last_row", "fmi_time")

    def __init__(self, sysm: System, writer: ResultWriter):
        self.A, self.writer, self.ch_idx = sysm.A, writer, sysm.ch_idx
        self.rec_get = [sysm.inst[n] for n in sysm.order if sysm.has_rec[n]]
        self.bool_get = [(sysm.inst[n], sysm.bool_pos[n]) for n in sysm.order if sysm.has_bool[n]]
        self.names = names = [c[0] for c in sysm.channel_specs]
        self.sum_max = [i for i, nm in enumerate(names) if any(fnmatch.fnmatchcase(nm, q) for q in SUMMARY_MAX)]
        self.sum_fin = [i for i, nm in enumerate(names) if any(fnmatch.fnmatchcase(nm, q) for q in SUMMARY_FINAL)]
        self.ch_max = np.full(len(self.sum_max), -np.inf)
        self.last_row = None
        self.fmi_time = 0.0

    def __call__(self, t: float) -> np.ndarray:
        a = _pc()
        for x in self.rec_get:
            x.get_recorded()
        self.fmi_time += _pc() - a
        for x, bp in self.bool_get:
            self.A[bp] = x.get_booleans()
        row = self.A[self.ch_idx]
        self.writer.append(t, row)
        self.last_row = row
        if self.sum_max:
            np.maximum(self.ch_max, row[self.sum_max], out=self.ch_max)
        return row

    def channel_max(self) -> dict:
        return {self.names[i]: float(v) for i, v in zip(self.sum_max, self.ch_max)}

    def channel_final(self) -> dict:
        row = self.last_row
        return {self.names[i]: float(row[i]) for i in self.sum_fin} if row is not None else {}


class _ProgressBar:
    """A tqdm bar of the simulated time on stderr, redrawn at most every 0.25 s (none without tqdm)."""

    __slots__ = ("bar", "t0", "shown", "last")

    def __init__(self, enabled: bool, t0: float, t_end: float):
        self.bar = None
        self.t0 = self.shown = t0
        self.last = _pc()
        if not enabled:
            return
        try:
            from tqdm import tqdm

            self.bar = tqdm(total=round(t_end - t0, 12), unit="s", unit_scale=False, desc="simulated time",
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.4g}/{total:.4g} s "
                                       "[{elapsed}<{remaining}, {rate_fmt}]", file=sys.stderr, dynamic_ncols=True)
        except Exception:  # noqa: BLE001
            self.bar = None

    def update(self, t: float):
        if self.bar is None:
            return
        now = _pc()
        if now - self.last > 0.25:
            self.bar.update(t - self.shown)
            self.shown, self.last = t, now

    def set(self, t: float):
        if self.bar is not None:
            self.bar.n = t - self.t0
            self.bar.refresh()

    def close(self, t: float | None):
        """Close the bar, first advancing it to ``t`` unless ``t`` is None."""
        if self.bar is not None:
            if t is not None:
                self.bar.update(max(0.0, t - self.shown))
            self.bar.close()


class _Clock:
    """End time and number of the last good macro step."""

    __slots__ = ("t", "steps")

    def __init__(self, t: float):
        self.t, self.steps = t, 0


def _initialize(sysm: System, plans, t0: float, t_end: float):
    """Setup, then exit initialization in order, each FMU with the outputs known so far; then give
    every FMU its inputs from all outputs at t0."""
    Y, U = sysm.Y, sysm.U
    for pl in plans:
        pl.inst.setup(t0, t_end)
    for pl in plans:
        x = pl.inst
        for zv in sysm.zero_inputs.get(x.name, ()):
            x.fmu.setReal([x.variables[zv].valueReference], [0.0])
    for pl in plans:
        if len(pl.src):
            U[pl.dst] = Y[pl.src]
        pl.inst.set_inputs()
        pl.inst.exit_initialization()
        pl.inst.get_outputs()
    for pl in plans:
        if len(pl.src):
            U[pl.dst] = Y[pl.src]
        pl.inst.set_inputs()
        pl.inst.time = t0


def _coupled_step(sysm: System, plans, hist: History):
    """The macro step ``macro_step(t, h)`` of the master's algorithm and extrapolation."""
    m = sysm.d.master

    def nonfinite(t1):
        for n in sysm.order:
            sysm.check_finite(n, t1)

    return partial(STEPS[m.algorithm], plans, sysm.Y, sysm.U, hist, m.extrapolation, nonfinite)


def _fixed_steps(sim, p: int, macro_step, hist: History, record: _Recorder, bar: _ProgressBar, sigint,
                 clock: _Clock):
    """Fixed macro steps on the grid t0 + k h up to stop_time, a results row every output_interval
    (rounded to whole steps); ``clock`` ends at the last good step."""
    t0, t_end, h0 = sim.start_time, sim.stop_time, sim.macro_step
    every = max(1, int(round(sim.output_interval / h0)))
    n_steps = int(math.ceil((t_end - t0) / h0 - 1e-9))
    k = 0
    try:
        while k < n_steps:
            if sigint.flag:
                raise KeyboardInterrupt
            t = t0 + k * h0
            h = min(h0, t_end - t) if k == n_steps - 1 else h0
            macro_step(t, h)
            k += 1
            t = t0 + k * h0 if k < n_steps else t_end
            if p:
                hist.push(t)
            if k % every == 0 or k == n_steps:
                record(t)
                bar.update(t)
    finally:
        clock.t = t0 if k == 0 else (t0 + k * h0 if k < n_steps else t_end)
        clock.steps = k


def _loop(sysm: System, d: SystemDefinition, writer: ResultWriter, progress: bool, wall0: float,
          sigint) -> RunSummary:
    """Initialize the FMUs and run the macro steps; failures end in the summary's status."""
    sim, m = d.simulation, d.master
    t0, t_end = sim.start_time, sim.stop_time
    plans = build_plans(sysm)
    record = _Recorder(sysm, writer)
    hist = History(max(m.extrapolation, 1) + 2, sysm.Y, t0)  # newest first
    scale = np.abs(sysm.Y).copy()
    macro_step = _coupled_step(sysm, plans, hist)
    bar = _ProgressBar(progress, t0, t_end)
    clock = _Clock(t0)
    status, message = "completed", ""
    rejected = 0
    failed_comp = None
    sysm.failed_variable = None
    loop0 = _pc()
    try:
        _initialize(sysm, plans, t0, t_end)  # (numba compiles on a cold cache happen here: setup, not loop time)
        record(t0)
        record.fmi_time = 0.0
        loop0 = bar.last = _pc()
        if sigint.flag:
            raise KeyboardInterrupt
        if max(component_rates(d).values()) > 1:
            multirate_steps(sim, sysm, plans, m.extrapolation, hist, record, bar, sigint, clock,
                            lambda t1: [sysm.check_finite(n, t1) for n in sysm.order])
        elif not m.step_control:
            _fixed_steps(sim, m.extrapolation, macro_step, hist, record, bar, sigint, clock)
        else:
            clock.t, clock.steps, rejected = controlled_steps(
                d, [pl.inst for pl in plans], macro_step, hist, record, scale, sigint, bar,
                sysm.Y, sysm.U, sysm.err_mask)
    except KeyboardInterrupt:
        status, message = "interrupted", f"interrupted by the user (SIGINT) at t = {clock.t:.9g} s"
    except FmuCallError as exc:
        status = "failed"
        message, failed_comp = _failure_message(sysm, exc, clock.t)
    except CouplingError as exc:
        status, message = "failed", str(exc) + f"; last good step ended at t = {clock.t:.9g} s"
    loop_time = _pc() - loop0
    bar.close(None if m.step_control else clock.t)
    sysm.failed = failed_comp
    writer.close(status, message)
    fmi_time = sum(pl.fmi_time for pl in plans)
    return RunSummary(
        status=status, message=message, steps=clock.steps, wall_time=_pc() - wall0,
        results_path=writer.path, sim_time=clock.t, start_time=t0, stop_time=t_end, rejected_steps=rejected,
        loop_time=loop_time, fmi_time=float(fmi_time + record.fmi_time), setup_time=loop0 - wall0,
        fmi_time_per_fmu={n: float(pl.fmi_time) for n, pl in zip(sysm.order, plans)},
        channel_max=record.channel_max(), channel_final=record.channel_final(),
        failed_component=failed_comp, failed_variable=sysm.failed_variable, rows=writer.rows)


def _failure_message(sysm: System, exc: FmuCallError, t: float) -> tuple[str, str | None]:
    """(message, failed component) of an FMU call error; a non-finite coupling value that reached
    the FMU first is named as the cause."""
    for n in sysm.order:
        try:
            sysm.check_finite(n, exc.time if exc.time is not None else t)
        except CouplingError as cause:
            return f"{cause}; then {exc}; last good step ended at t = {t:.9g} s", None
    return str(exc) + f"; last good step ended at t = {t:.9g} s", exc.instance
