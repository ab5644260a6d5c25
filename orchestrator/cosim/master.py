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
copied with numpy index arrays. Recorded outputs that are not coupling variables are read only at
output times. Failures (an FMU status above warning, a non-finite coupling value, SIGINT) stop
the run cleanly: the results file keeps every row recorded up to the last good step and is
marked failed/interrupted with a message naming the FMU and variable.
"""
from __future__ import annotations

import dataclasses
import fnmatch
import math
import os
import signal
import sys
import threading
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orchestrator.cosim.fmu_runner import FmuCallError, FmuInstance, LoadedFmu, builtin_fmu
from orchestrator.cosim.results import ResultWriter
from orchestrator.cosim.system_file import BUILTIN_FMUS, FEEDBACK_KINDS, SystemDefinition, fmu_options

#: Channel-name patterns summarized at the end of a run: maximum and final value.
SUMMARY_MAX = ("*.eps",)
SUMMARY_FINAL = ("*.speed_ratio",)


class CouplingError(ValueError):
    """A non-finite value in a connection."""


@dataclass
class RunSummary:
    status: str
    message: str
    steps: int
    wall_time: float
    results_path: Path | None
    sim_time: float = 0.0
    start_time: float = 0.0
    stop_time: float = 0.0
    rejected_steps: int = 0
    loop_time: float = 0.0
    fmi_time: float = 0.0
    setup_time: float = 0.0
    fmi_time_per_fmu: dict = field(default_factory=dict)
    channel_max: dict = field(default_factory=dict)
    channel_final: dict = field(default_factory=dict)
    failed_component: str | None = None
    failed_variable: str | None = None
    out_dir: Path | None = None
    rows: int = 0

    @property
    def us_per_step(self) -> float:
        return 1e6 * self.loop_time / self.steps if self.steps else float("nan")

    @property
    def master_us_per_step(self) -> float:
        """Time per macro step outside the FMUs' fmi2SetReal/DoStep/GetReal calls (master overhead,
        including the output recording and its extra get calls)."""
        return 1e6 * (self.loop_time - self.fmi_time) / self.steps if self.steps else float("nan")

    def format(self) -> str:
        lines = [
            f"status:          {self.status}" + (f" ({self.message})" if self.message else ""),
            f"simulated:       {self.start_time:g} s -> {self.sim_time:.6g} s of {self.stop_time:g} s",
            f"macro steps:     {self.steps}" + (f" (+{self.rejected_steps} rejected)" if self.rejected_steps else ""),
            f"wall time:       {self.wall_time:.1f} s (setup {self.setup_time:.1f} s, loop {self.loop_time:.1f} s)",
            f"per macro step:  {self.us_per_step:.1f} us (FMUs {1e6 * self.fmi_time / max(self.steps, 1):.1f} us, "
            f"master {self.master_us_per_step:.1f} us)",
        ]
        if self.fmi_time_per_fmu and self.steps:
            lines.append("  per FMU:       " + ", ".join(
                f"{k} {1e6 * v / self.steps:.1f} us" for k, v in self.fmi_time_per_fmu.items()))
        if self.channel_max:
            lines.append("max:             " + ", ".join(f"{k} {v:.4g}" for k, v in self.channel_max.items()))
        if self.channel_final:
            lines.append("final:           " + ", ".join(f"{k} {v:.4g}" for k, v in self.channel_final.items()))
        if self.results_path:
            lines.append(f"results:         {self.results_path} ({self.rows} rows)")
        return "\n".join(lines)


# ------------------------------------------------------------------------------ setup helpers

def _gauss_seidel_order(definition: SystemDefinition) -> list[str]:
    """Topological sort of the non-feedback connections, ties in file order; cycles broken by
    file order (the first remaining component goes next)."""
    if definition.master.order:
        return list(definition.master.order)
    names = list(definition.components)
    deps = {n: set() for n in names}
    for c in definition.connections:
        if c.kind not in FEEDBACK_KINDS:
            deps[c.dst_component].add(c.src_component)
    order: list[str] = []
    left = list(names)
    while left:
        ready = [n for n in left if deps[n] <= set(order)]
        nxt = ready[0] if ready else left[0]
        order.append(nxt)
        left.remove(nxt)
    return order


def _versions() -> dict:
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


# ------------------------------------------------------------------------------ the run

class _System:
    """FMU instances, buffers and index arrays of one run."""

    def __init__(self, definition: SystemDefinition, paths: dict, extract_root=None):
        self.d = definition
        self.loaded: dict[Path, LoadedFmu] = {}
        self.inst: dict[str, FmuInstance] = {}
        m = definition.master
        self.order = _gauss_seidel_order(definition) if m.algorithm == "gauss-seidel" else list(definition.components)
        try:
            for name in self.order:
                p = Path(paths[name]).resolve()
                if p not in self.loaded:
                    self.loaded[p] = LoadedFmu(p, extract_root, component=name)
                self.inst[name] = FmuInstance(name, self.loaded[p])
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------ checks and wiring
    def prepare(self):
        d = self.d
        m = d.master
        conns = [c for c in d.connections if m.linear_implicit or c.kind != "linearization"]
        self.zero_inputs = {}  # component -> inputs held at 0 (linearization disabled)
        if not m.linear_implicit:
            for c in d.connections:
                if c.kind == "linearization":
                    self.zero_inputs.setdefault(c.dst_component, []).append(c.dst_variable)
        for c in d.connections:
            where = f"connection {c.src} -> {c.dst}" + (f" (automatic {c.kind} wiring)" if c.kind != "explicit" else "")
            sv = self.inst[c.src_component].variable(c.src_variable, where)
            dv = self.inst[c.dst_component].variable(c.dst_variable, where)
            if sv.causality != "output":
                raise ValueError(f"{where}: {c.src} is not an output (causality {sv.causality})")
            if dv.causality != "input":
                raise ValueError(f"{where}: {c.dst} is not an input (causality {dv.causality})")
            if sv.type != "Real" or dv.type != "Real":
                raise ValueError(f"{where}: only Real connections are supported ({sv.type} -> {dv.type})")
            if sv.unit and dv.unit and sv.unit != dv.unit:
                raise ValueError(f"{where}: unit {sv.unit!r} of {c.src} differs from unit {dv.unit!r} of {c.dst}")
        self.conns = conns
        pos = {n: i for i, n in enumerate(self.order)}
        # inputs_at: consistent with the algorithm
        self.params = {}
        for name, inst in self.inst.items():
            spec = d.components[name]
            params = dict(spec.parameters)
            v = inst.variables.get("inputs_at")
            if v is not None and v.causality == "parameter" and v.type == "String":
                srcs = {c.src_component for c in conns if c.dst_component == name}
                if m.algorithm == "gauss-seidel" and srcs and all(pos[s] < pos[name] for s in srcs):
                    want = "step_end"
                    why = "its inputs come from components stepped before it (Gauss-Seidel), i.e. at the step end"
                else:
                    want = "step_start"
                    why = ("the algorithm is Jacobi" if m.algorithm == "jacobi" else
                           "some of its inputs come from components stepped after it") + \
                          ", i.e. its inputs are the outputs at the step start"
                given = params.get("inputs_at")
                if given is not None and given != want:
                    raise ValueError(
                        f"parameter inputs_at = {given!r} of component {name!r} is inconsistent with "
                        f"[master] algorithm = {m.algorithm!r}: {why}, so it must be {want!r} "
                        f"(or leave it out and the master sets it)")
                params["inputs_at"] = want
            v = inst.variables.get("linearization")
            if v is not None and v.causality == "parameter" and v.type == "String":
                # the step linearization (ring dynamics condensed, drift) is what the rotor's
                # linear-implicit step needs when the bearing steps after it on the actual journal
                # path and its outputs reach the rotor as they are; otherwise the ring-held one
                ok = params.get("inputs_at") == "step_end" and m.extrapolation == 0
                want = "step" if ok else "ring_held"
                given = params.get("linearization")
                if given == "step" and not ok:
                    raise ValueError(
                        f"parameter linearization = 'step' of component {name!r} needs Gauss-Seidel with "
                        f"the bearing stepped after the rotor (inputs_at = 'step_end') and [master] "
                        f"extrapolation = 0; with this master it must be 'ring_held' (or leave it out)")
                params.setdefault("linearization", want)
            self.params[name] = params

    def bind(self):
        d = self.d
        rec_patterns = d.channels
        # coupling outputs per component (sources), in first-use order
        out_names = {n: [] for n in self.order}
        for c in self.conns:
            if c.src_variable not in out_names[c.src_component]:
                out_names[c.src_component].append(c.src_variable)
        in_names = {n: [c.dst_variable for c in self.conns if c.dst_component == n] for n in self.order}
        # channels
        channels = []  # (channel name, component, variable, kind)
        seen = set()
        for pat in rec_patterns:
            comp, vpat = pat.split(".", 1)
            inst = self.inst[comp]
            if any(ch in vpat for ch in "*?["):
                names = [v.name for v in inst.md.modelVariables
                         if v.causality == "output" and fnmatch.fnmatchcase(v.name, vpat)]
                if not names:
                    raise ValueError(f"channels in [output]: {pat!r} matches no output of {comp!r} "
                                     f"({inst.loaded.model_identifier})")
            else:
                v = inst.variable(vpat, f"channels in [output]: {pat!r}")
                if v.causality not in ("output", "input"):
                    raise ValueError(f"channels in [output]: {pat!r} is a {v.causality}, not an output or input")
                if v.causality == "input" and vpat not in in_names[comp]:
                    raise ValueError(f"channels in [output]: {pat!r} is an input that no connection drives")
                names = [vpat]
            for n in names:
                key = f"{comp}.{n}"
                if key in seen:
                    continue
                seen.add(key)
                v = inst.variables[n]
                if v.type not in ("Real", "Boolean"):
                    raise ValueError(f"channels in [output]: {key} has type {v.type}; only Real and Boolean are recorded")
                channels.append((key, comp, n, v))
        rec_only = {n: [] for n in self.order}
        bools = {n: [] for n in self.order}
        for key, comp, n, v in channels:
            if v.causality == "output":
                if v.type == "Boolean":
                    bools[comp].append(n)
                elif n not in out_names[comp]:
                    rec_only[comp].append(n)
        # one big buffer: [outputs | recorded-only outputs | inputs | booleans]
        n_out = sum(len(v) for v in out_names.values())
        n_rec = sum(len(v) for v in rec_only.values())
        n_in = sum(len(v) for v in in_names.values())
        n_bool = sum(len(v) for v in bools.values())
        A = np.zeros(n_out + n_rec + n_in + n_bool)
        self.A = A
        self.Y = A[:n_out]
        self.U = A[n_out + n_rec:n_out + n_rec + n_in]
        pos_out, pos_rec, pos_in, pos_bool = {}, {}, {}, {}
        a = 0
        self.out_slice = {}
        for n in self.order:
            k = len(out_names[n])
            self.inst[n].bind_outputs(out_names[n], A[a:a + k])
            self.out_slice[n] = slice(a, a + k)
            for j, v in enumerate(out_names[n]):
                pos_out[(n, v)] = a + j
            a += k
        for n in self.order:
            k = len(rec_only[n])
            self.inst[n].bind_recorded(rec_only[n], A[a:a + k])
            for j, v in enumerate(rec_only[n]):
                pos_rec[(n, v)] = a + j
            a += k
        u0 = a
        self.in_slice = {}
        for n in self.order:
            k = len(in_names[n])
            self.inst[n].bind_inputs(in_names[n], A[a:a + k])
            self.in_slice[n] = slice(a - u0, a - u0 + k)
            for j, v in enumerate(in_names[n]):
                pos_in[(n, v)] = a + j
            a += k
        self.bool_pos = {}
        for n in self.order:
            self.inst[n].bind_booleans(bools[n])
            self.bool_pos[n] = np.arange(a, a + len(bools[n]))
            for j, v in enumerate(bools[n]):
                pos_bool[(n, v)] = a + j
            a += len(bools[n])
        self.has_rec = {n: bool(rec_only[n]) for n in self.order}
        self.has_bool = {n: bool(bools[n]) for n in self.order}
        # connection index arrays (into Y for sources, into U for destinations), per destination
        self.src_of = {}
        self.dst_of = {}
        self.conn_of = {}
        for n in self.order:
            cs = [c for c in self.conns if c.dst_component == n]
            self.src_of[n] = np.array([pos_out[(c.src_component, c.src_variable)] for c in cs], dtype=np.intp)
            self.dst_of[n] = np.array([pos_in[(n, c.dst_variable)] - u0 for c in cs], dtype=np.intp)
            self.conn_of[n] = cs
        self.out_owner = []
        for n in self.order:
            self.out_owner += [(n, v) for v in out_names[n]]
        # outputs that enter the step-control error norm: every coupling output except those
        # that only feed linearization inputs (they shape the implicit treatment, not the state)
        lin_only = {(c.src_component, c.src_variable) for c in self.conns if c.kind == "linearization"} - \
            {(c.src_component, c.src_variable) for c in self.conns if c.kind != "linearization"}
        self.err_mask = np.array([o not in lin_only for o in self.out_owner], dtype=bool)
        # channel index into A
        idx = []
        self.channel_specs = []
        for key, comp, n, v in channels:
            if v.causality == "input":
                idx.append(pos_in[(comp, n)])
            elif v.type == "Boolean":
                idx.append(pos_bool[(comp, n)])
            elif (comp, n) in pos_out:
                idx.append(pos_out[(comp, n)])
            else:
                idx.append(pos_rec[(comp, n)])
            unit = v.unit or ""
            if not unit and v.type == "Real" and getattr(v, "declaredType", None) is not None:
                unit = getattr(v.declaredType, "unit", "") or ""
            self.channel_specs.append((key, unit, v.type))
        self.ch_idx = np.array(idx, dtype=np.intp)

    def source_name(self, i: int) -> str:
        n, v = self.out_owner[i]
        return f"{n}.{v}"

    def close(self, failed: str | None = None):
        for name, inst in list(self.inst.items()):
            inst.close(failed=(name == failed))
        for lf in self.loaded.values():
            lf.cleanup()


def _extrapolate(hist_t, hist_y, nh, t_target, order):
    """Polynomial through the last min(order, nh-1)+1 samples (hist_*[0] newest), at t_target."""
    k = min(order, nh - 1)
    if k <= 0:
        return hist_y[0].copy()
    ts = hist_t[:k + 1]
    out = np.zeros_like(hist_y[0])
    for i in range(k + 1):
        w = 1.0
        for j in range(k + 1):
            if j != i:
                w *= (t_target - ts[j]) / (ts[i] - ts[j])
        out += w * hist_y[i]
    return out


def run_system(definition: SystemDefinition, out_dir, *, stop_time=None, macro_step=None, progress=True,
               fmu_dir=None, chunk_rows: int = 4096, paths: dict | None = None) -> RunSummary:
    """Run the co-simulation and write OUT/results.h5; returns a :class:`RunSummary`.

    ``paths``: component -> .fmu, to skip building; ``fmu_dir``: build cache for built-in FMUs.
    Bad definitions raise ValueError before anything runs; failures during the run are reported
    in the summary (status "failed"/"interrupted") and in the results file.
    """
    wall0 = _time.perf_counter()
    d = definition.with_overrides(stop_time=stop_time, macro_step=macro_step)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if paths is None:
        paths = resolve_fmu_paths(d, fmu_dir)
    # SIGINT only sets a flag from here on (a KeyboardInterrupt raised inside an FMU's Python
    # slave would become an FMU error); the loop polls it, also right after the initialization
    sigint = _Sigint().__enter__()
    try:
        return _run(d, out_dir, paths, progress, chunk_rows, wall0, sigint)
    finally:
        sigint.__exit__()


def _run(d, out_dir, paths, progress, chunk_rows, wall0, sigint):
    sysm = _System(d, paths)
    failed_comp = None
    writer = None
    try:
        sysm.prepare()
        for name in sysm.order:
            sysm.inst[name].set_parameters(sysm.params[name], f"[components.{name}.parameters]")
        sysm.bind()
        metadata = {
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


def _loop(sysm: _System, d: SystemDefinition, writer: ResultWriter, progress: bool, wall0: float,
          sigint) -> RunSummary:
    sim, m = d.simulation, d.master
    order = sysm.order
    inst = [sysm.inst[n] for n in order]
    A, Y, U = sysm.A, sysm.Y, sysm.U
    src = [sysm.src_of[n] for n in order]
    dst = [sysm.dst_of[n] for n in order]
    pos = {n: i for i, n in enumerate(order)}
    gs = m.algorithm == "gauss-seidel"
    # for each component: which of its connections are "fresh" (source stepped before it in GS)
    fresh = []
    for n in order:
        cs = sysm.conn_of[n]
        fresh.append(np.array([gs and pos[c.src_component] < pos[n] for c in cs], dtype=bool))
    fsrc = [s[f] for s, f in zip(src, fresh)]
    fdst = [t[f] for t, f in zip(dst, fresh)]
    ssrc = [s[~f] for s, f in zip(src, fresh)]
    sdst = [t[~f] for t, f in zip(dst, fresh)]
    p = m.extrapolation
    ch_idx = sysm.ch_idx
    names = [c[0] for c in sysm.channel_specs]
    sum_max = [i for i, nm in enumerate(names) if any(fnmatch.fnmatchcase(nm, q) for q in SUMMARY_MAX)]
    sum_fin = [i for i, nm in enumerate(names) if any(fnmatch.fnmatchcase(nm, q) for q in SUMMARY_FINAL)]
    ch_max = np.full(len(sum_max), -np.inf)
    rec_get = [x for x, n in zip(inst, order) if sysm.has_rec[n]]
    bool_get = [(x, sysm.bool_pos[n]) for x, n in zip(inst, order) if sysm.has_bool[n]]
    t0, t_end, h0, dt_out = sim.start_time, sim.stop_time, sim.macro_step, sim.output_interval
    fmi_rec = [0.0]  # fmi2GetReal of recorded-only outputs
    pc = _time.perf_counter

    def initialize():
        """Setup, then exit initialization in order, each FMU with the outputs known so far."""
        for x in inst:
            x.setup(t0, t_end)
        for n, x in zip(order, inst):
            for zv in sysm.zero_inputs.get(n, ()):
                x.fmu.setReal([x.variables[zv].valueReference], [0.0])
        for i, x in enumerate(inst):
            # inputs from everything initialized so far (in order), then exit its initialization
            if len(src[i]):
                U[dst[i]] = Y[src[i]]
            x.set_inputs()
            x.exit_initialization()
            x.get_outputs()
        for i, x in enumerate(inst):  # now all outputs at t0 are known: give everyone its inputs
            if len(src[i]):
                U[dst[i]] = Y[src[i]]
            x.set_inputs()
            x.time = t0

    def check_finite(i, t):
        blk = sysm.inst[order[i]].out_buf
        if np.isfinite(blk).all():  # the cheap test overflowed only
            return
        j = int(np.flatnonzero(~np.isfinite(blk))[0])
        k = sysm.out_slice[order[i]].start + j
        srcname = sysm.source_name(k)
        dsts = [c.dst for c in sysm.conns if c.src == srcname]
        sysm.failed_variable = srcname
        raise CouplingError(f"non-finite value {blk[j]!r} in the connection {srcname} -> "
                            f"{', '.join(dsts)} (output {srcname.split('.', 1)[1]!r} of FMU "
                            f"{order[i]!r}) after the step to t = {t:.9g} s")

    def record(t):
        a = pc()
        for x in rec_get:
            x.get_recorded()
        fmi_rec[0] += pc() - a
        for x, bp in bool_get:
            A[bp] = x.get_booleans()
        row = A[ch_idx]
        writer.append(t, row)
        last_row[0] = row
        if sum_max:
            np.maximum(ch_max, row[sum_max], out=ch_max)
        return row

    # history of coupling outputs (newest first) for extrapolation / error estimates
    hist = _History(max(p, 1) + 2, Y, t0)
    scale = np.abs(Y).copy()
    push = hist.push

    dot = np.dot
    isfinite = math.isfinite
    plan = []
    for i, x in enumerate(inst):
        plan.append((i, x, x._set_real, x._do_step, x._get_real, x.component, x.in_vr, x.in_n, x.in_ptr,
                     x.out_vr, x.out_n, x.out_ptr, fdst[i], fsrc[i], sdst[i], ssrc[i], x.out_buf,
                     bool(len(fdst[i])), bool(len(sdst[i])), dst[i], src[i], bool(len(dst[i]))))
    fmi_acc = [0.0] * len(inst)

    def macro_step(t, h):
        """One coupled step from t to t + h (the history is updated by the caller)."""
        stale = hist.extrapolate(t + 0.5 * h, p) if p and hist.n > 1 else Y
        t1 = t + h
        if gs:
            for (i, x, sr, ds, gr, c, ivr, inn, ip, ovr, on, op, fd, fs, sd, ss, blk,
                 hf, hs, _d, _s, _h) in plan:
                if hs:
                    U[sd] = stale[ss]
                if hf:
                    U[fd] = Y[fs]
                a = pc()
                if inn:
                    st = sr(c, ivr, inn, ip)
                    if st > 1:
                        x._fail("fmi2SetReal", st, t)
                st = ds(c, t, h, 1)
                if st > 1:
                    x._fail("fmi2DoStep", st, t)
                if on:
                    st = gr(c, ovr, on, op)
                    if st > 1:
                        x._fail("fmi2GetReal", st, t1)
                fmi_acc[i] += pc() - a
            if not isfinite(dot(Y, Y)):  # NaN or inf (or an overflow of the square sum)
                for i in range(len(inst)):
                    check_finite(i, t1)
        else:
            for (i, x, sr, ds, gr, c, ivr, inn, ip, ovr, on, op, fd, fs, sd, ss, blk,
                 hf, hs, d_, s_, h_) in plan:
                if h_:
                    U[d_] = stale[s_]
            for (i, x, sr, ds, gr, c, ivr, inn, ip, ovr, on, op, fd, fs, sd, ss, blk,
                 hf, hs, d_, s_, h_) in plan:
                a = pc()
                if inn:
                    st = sr(c, ivr, inn, ip)
                    if st > 1:
                        x._fail("fmi2SetReal", st, t)
                st = ds(c, t, h, 1)
                if st > 1:
                    x._fail("fmi2DoStep", st, t)
                fmi_acc[i] += pc() - a
            for (i, x, sr, ds, gr, c, ivr, inn, ip, ovr, on, op, fd, fs, sd, ss, blk,
                 hf, hs, d_, s_, h_) in plan:
                a = pc()
                if on:
                    st = gr(c, ovr, on, op)
                    if st > 1:
                        x._fail("fmi2GetReal", st, t1)
                fmi_acc[i] += pc() - a
            if not isfinite(dot(Y, Y)):
                for i in range(len(inst)):
                    check_finite(i, t1)

    last_row = [None]
    pbar = None
    if progress:
        try:
            from tqdm import tqdm

            pbar = tqdm(total=round(t_end - t0, 12), unit="s", unit_scale=False, desc="simulated time",
                        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.4g}/{total:.4g} s "
                                   "[{elapsed}<{remaining}, {rate_fmt}]", file=sys.stderr, dynamic_ncols=True)
        except Exception:  # noqa: BLE001
            pbar = None
    status, message = "completed", ""
    steps = rejected = 0
    t = t0
    loop0 = pc()
    last_pbar = loop0
    shown = t0
    failed_comp = None
    sysm.failed_variable = None
    if True:
        try:
            initialize()  # (numba compiles on a cold cache happen here: setup, not loop time)
            record(t0)
            fmi_rec[0] = 0.0
            loop0 = last_pbar = pc()
            if sigint.flag:
                raise KeyboardInterrupt
            if not m.step_control:
                # fixed step: output every `every` steps, exact grid t0 + k h
                every = max(1, int(round(dt_out / h0)))
                n_steps = int(math.ceil((t_end - t0) / h0 - 1e-9))
                k = 0
                while k < n_steps:
                    if sigint.flag:
                        raise KeyboardInterrupt
                    t = t0 + k * h0
                    h = min(h0, t_end - t) if k == n_steps - 1 else h0
                    macro_step(t, h)
                    k += 1
                    steps = k
                    t = t0 + k * h0 if k < n_steps else t_end
                    if p:
                        push(t)
                    if k % every == 0 or k == n_steps:
                        record(t)
                        now = pc()
                        if pbar is not None and now - last_pbar > 0.25:
                            pbar.update(t - shown)
                            shown, last_pbar = t, now
            else:
                t, steps, rejected = _controlled(d, inst, macro_step, hist, record, scale, sigint,
                                                 pbar, pc, Y, U, sysm.err_mask)
        except KeyboardInterrupt:
            status, message = "interrupted", f"interrupted by the user (SIGINT) at t = {t:.9g} s"
        except FmuCallError as exc:
            status, message = "failed", str(exc) + f"; last good step ended at t = {t:.9g} s"
            failed_comp = exc.instance
            # a non-finite coupling value that reached the FMU first is the cause: name it
            for i in range(len(inst)):
                try:
                    check_finite(i, exc.time if exc.time is not None else t)
                except CouplingError as cause:
                    message = f"{cause}; then {exc}; last good step ended at t = {t:.9g} s"
                    failed_comp = None
                    break
        except CouplingError as exc:
            status, message = "failed", str(exc) + f"; last good step ended at t = {t:.9g} s"
            failed_comp = None
    loop_time = pc() - loop0
    if pbar is not None:
        if not m.step_control:
            pbar.update(max(0.0, t - shown))
        pbar.close()
    sysm.failed = failed_comp
    fin = {names[i]: float(last_row[0][i]) for i in sum_fin} if last_row[0] is not None else {}
    writer.close(status, message)
    summary = RunSummary(
        status=status, message=message, steps=steps, wall_time=_time.perf_counter() - wall0,
        results_path=writer.path, sim_time=t, start_time=t0, stop_time=t_end, rejected_steps=rejected,
        loop_time=loop_time, fmi_time=float(sum(fmi_acc) + fmi_rec[0]), setup_time=loop0 - wall0,
        fmi_time_per_fmu={n: float(v) for n, v in zip(order, fmi_acc)},
        channel_max={names[i]: float(v) for i, v in zip(sum_max, ch_max)},
        channel_final=fin, failed_component=failed_comp, failed_variable=sysm.failed_variable,
        rows=writer.rows)
    return summary


def _controlled(d, inst, macro_step, hist, record, scale, sigint, pbar, pc, Y, U, mask):
    """Macro-step control with rollback through fmi2GetFMUstate / fmi2SetFMUstate."""
    sim, m = d.simulation, d.master
    t0, t_end, dt_out = sim.start_time, sim.stop_time, sim.output_interval
    for x in inst:
        if not x.loaded.can_get_state:
            raise ValueError(f"[master.step_control] needs fmi2GetFMUstate, which FMU {x.name!r} "
                             f"({x.loaded.model_identifier}) does not support")
    p = m.extrapolation
    q = 2 if m.estimator == "doubling" else max(1, p + 1)  # order of the error estimate
    expo = 1.0 / (q + 1)
    h = sim.macro_step
    t = t0
    steps = rejected = 0
    next_out = t0 + dt_out
    shown, last = t0, pc()
    states = [None] * len(inst)
    Ysave, Usave = Y.copy(), U.copy()
    np.maximum(scale, np.abs(Y), out=scale)
    just_rejected = False

    def rollback():
        for i, x in enumerate(inst):
            x.set_state(states[i])
        Y[:], U[:] = Ysave, Usave

    try:
        while t < t_end - 1e-12 * max(1.0, abs(t_end)):
            if sigint.flag:
                raise KeyboardInterrupt
            for i, x in enumerate(inst):
                if states[i] is not None:
                    x.free_state(states[i])
                states[i] = x.get_state()
            Ysave[:], Usave[:] = Y, U
            saved = hist.save()
            ht = min(h, t_end - t, next_out - t)
            floor = np.where(mask & (scale > 0), scale, np.inf)
            macro_step(t, ht)
            if m.estimator == "extrapolation":
                if hist.n >= 2:
                    pred = hist.extrapolate(t + ht, q)
                    err = float(np.max(np.abs(Y - pred) / floor)) / m.tolerance if Y.size else 0.0
                else:
                    err = 0.0  # first step: nothing to compare with
            else:
                Yfull = Y.copy()
                rollback()
                macro_step(t, 0.5 * ht)
                hist.push(t + 0.5 * ht)
                macro_step(t + 0.5 * ht, 0.5 * ht)
                err = float(np.max(np.abs(Y - Yfull) / floor)) / m.tolerance if Y.size else 0.0
                err /= (2.0 ** q - 1.0)
            if err <= 1.0 or ht <= m.min_step * (1 + 1e-12):
                t = t + ht
                steps += 1
                hist.push(t)
                np.maximum(scale, np.abs(Y), out=scale)
                if t >= next_out - 1e-9 * dt_out or t >= t_end - 1e-12:
                    record(t)
                    next_out += dt_out
                    now = pc()
                    if pbar is not None and now - last > 0.25:
                        pbar.update(t - shown)
                        shown, last = t, now
                fac = 2.0 if err == 0.0 else min(2.0, max(0.2, 0.9 * err ** -expo))
                if just_rejected:  # no growth right after a rejection
                    fac = min(fac, 1.0)
                just_rejected = False
                if ht >= h * (1 - 1e-9) or fac < 1:  # a step cut short by the output grid keeps h
                    h = min(m.max_step, max(m.min_step, ht * fac))
            else:
                rejected += 1
                just_rejected = True
                rollback()
                hist.restore(saved)
                h = max(m.min_step, ht * max(0.2, 0.9 * err ** -expo))
    finally:
        for i, x in enumerate(inst):
            if states[i] is not None:
                x.free_state(states[i])
        if pbar is not None:
            pbar.n = t - t0
            pbar.refresh()
    return t, steps, rejected


class _History:
    """The last few accepted samples of the coupling outputs, newest first."""

    def __init__(self, size, Y, t0):
        self.Y = Y
        self.t = np.zeros(size)
        self.y = np.zeros((size, Y.size))
        self.t[0], self.y[0] = t0, Y
        self.n = 1

    def push(self, t):
        self.t[1:] = self.t[:-1]
        self.y[1:] = self.y[:-1]
        self.t[0] = t
        self.y[0] = self.Y
        self.n = min(self.n + 1, self.t.size)

    def save(self):
        return self.t.copy(), self.y.copy(), self.n

    def restore(self, saved):
        self.t[:], self.y[:], self.n = saved[0], saved[1], saved[2]

    def extrapolate(self, t_target, order):
        return _extrapolate(self.t, self.y, self.n, t_target, order)
