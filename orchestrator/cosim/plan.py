"""The wiring of one run: FMU instances, the Gauss-Seidel order, the value buffer and the per-FMU plan.

:class:`System` loads the FMUs, checks the connections against their modelDescriptions, sets the
master-owned parameters (``inputs_at``, ``linearization``) and lays every coupling, recorded and
input value out in one numpy buffer ``A`` (views ``Y``: coupling outputs, ``U``: inputs).
:class:`FmuPlan` is what the coupling steps need of one FMU: its raw fmi2 functions, ctypes
value-reference arrays and the index arrays that copy its inputs out of ``Y``.
"""
from __future__ import annotations

import fnmatch
from pathlib import Path

import numpy as np

from fmu_bearing.bearing_params import effective_linearization
from orchestrator.cosim.fmu_runner import FmuInstance, LoadedFmu
from orchestrator.cosim.system_file import FEEDBACK_KINDS, SystemDefinition, component_rates


class CouplingError(ValueError):
    """A non-finite value in a connection."""


def gauss_seidel_order(definition: SystemDefinition) -> list[str]:
    """The [master] order, else a topological sort of the non-feedback connections, ties and
    cycles broken by file order; in a multi-rate run the slower components come first (stable:
    the order within one macro step is kept)."""
    order = _single_rate_order(definition)
    rates = component_rates(definition)
    if max(rates.values()) > 1:
        order = sorted(order, key=lambda n: -rates[n])
    return order


def _single_rate_order(definition: SystemDefinition) -> list[str]:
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


def _string_parameter(inst: FmuInstance, name: str) -> bool:
    v = inst.variables.get(name)
    return v is not None and v.causality == "parameter" and v.type == "String"


def master_parameters(name: str, inst: FmuInstance, params: dict, conns: list, pos: dict, m) -> dict:
    """``params`` with the master-owned ``inputs_at`` and ``linearization`` set (when the FMU has
    them); a given value the algorithm contradicts is a ValueError."""
    srcs = {c.src_component for c in conns if c.dst_component == name}
    return coupling_parameters(name, params, m, inputs_at=_string_parameter(inst, "inputs_at"),
                               linearization=_string_parameter(inst, "linearization"),
                               sources_before=bool(srcs) and all(pos[s] < pos[name] for s in srcs))


def coupling_parameters(name: str, params: dict, m, *, inputs_at: bool, linearization: bool,
                        sources_before: bool) -> dict:
    """:func:`master_parameters` of a component that has the String parameters ``inputs_at`` /
    ``linearization`` (flags) and whose inputs all come from components stepped before it
    (``sources_before``); also what ``frb-cosim export-fmu`` gives the bearings it couples."""
    params = dict(params)
    if inputs_at:
        if m.algorithm == "gauss-seidel" and sources_before:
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
    if linearization:
        # the rotor gets the outputs as they are only without extrapolation
        ok = m.extrapolation == 0 and effective_linearization(
            {"inputs_at": params.get("inputs_at"), "linearization": "step"}) == "step"
        given = params.get("linearization")
        if given == "step" and not ok:
            raise ValueError(
                f"parameter linearization = 'step' of component {name!r} needs Gauss-Seidel with "
                f"the bearing stepped after the rotor (inputs_at = 'step_end') and [master] "
                f"extrapolation = 0; with this master it must be 'ring_held' (or leave it out)")
        params.setdefault("linearization", "step" if ok else "ring_held")
    return params


def _check_connection(c, inst: dict) -> None:
    where = f"connection {c.src} -> {c.dst}" + (f" (automatic {c.kind} wiring)" if c.kind != "explicit" else "")
    sv = inst[c.src_component].variable(c.src_variable, where)
    dv = inst[c.dst_component].variable(c.dst_variable, where)
    if sv.causality != "output":
        raise ValueError(f"{where}: {c.src} is not an output (causality {sv.causality})")
    if dv.causality != "input":
        raise ValueError(f"{where}: {c.dst} is not an input (causality {dv.causality})")
    if sv.type != "Real" or dv.type != "Real":
        raise ValueError(f"{where}: only Real connections are supported ({sv.type} -> {dv.type})")
    if sv.unit and dv.unit and sv.unit != dv.unit:
        raise ValueError(f"{where}: unit {sv.unit!r} of {c.src} differs from unit {dv.unit!r} of {c.dst}")


def _channel_variables(pat: str, inst: FmuInstance, in_names: list) -> list[str]:
    """The variable names one [output] channels entry of component ``inst`` stands for."""
    comp, vpat = pat.split(".", 1)
    if any(ch in vpat for ch in "*?["):
        names = [v.name for v in inst.md.modelVariables
                 if v.causality == "output" and fnmatch.fnmatchcase(v.name, vpat)]
        if not names:
            raise ValueError(f"channels in [output]: {pat!r} matches no output of {comp!r} "
                             f"({inst.loaded.model_identifier})")
        return names
    v = inst.variable(vpat, f"channels in [output]: {pat!r}")
    if v.causality not in ("output", "input"):
        raise ValueError(f"channels in [output]: {pat!r} is a {v.causality}, not an output or input")
    if v.causality == "input" and vpat not in in_names:
        raise ValueError(f"channels in [output]: {pat!r} is an input that no connection drives")
    return [vpat]


class System:
    """FMU instances, buffers and index arrays of one run."""

    def __init__(self, definition: SystemDefinition, paths: dict, extract_root=None):
        self.d = definition
        self.loaded: dict[Path, LoadedFmu] = {}
        self.inst: dict[str, FmuInstance] = {}
        self.failed = None
        self.failed_variable = None
        m = definition.master
        self.order = gauss_seidel_order(definition) if m.algorithm == "gauss-seidel" else list(definition.components)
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
        """Check the connections, choose those made, and the parameters of every component."""
        d = self.d
        m = d.master
        conns = [c for c in d.connections if m.linear_implicit or c.kind != "linearization"]
        self.zero_inputs = {}  # component -> inputs held at 0 (linearization disabled)
        if not m.linear_implicit:
            for c in d.connections:
                if c.kind == "linearization":
                    self.zero_inputs.setdefault(c.dst_component, []).append(c.dst_variable)
        for c in d.connections:
            _check_connection(c, self.inst)
        self.conns = conns
        pos = {n: i for i, n in enumerate(self.order)}
        self.params = {name: master_parameters(name, inst, d.components[name].parameters, conns, pos, m)
                       for name, inst in self.inst.items()}

    def _channels(self, in_names: dict) -> list:
        """(channel name, component, variable name, variable) of every recorded channel."""
        channels = []
        seen = set()
        for pat in self.d.channels:
            comp = pat.split(".", 1)[0]
            inst = self.inst[comp]
            for n in _channel_variables(pat, inst, in_names[comp]):
                key = f"{comp}.{n}"
                if key in seen:
                    continue
                seen.add(key)
                v = inst.variables[n]
                if v.type not in ("Real", "Boolean"):
                    raise ValueError(f"channels in [output]: {key} has type {v.type}; only Real and Boolean are recorded")
                channels.append((key, comp, n, v))
        return channels

    def bind(self):
        """Lay out the buffer [outputs | recorded-only outputs | inputs | booleans] and bind the FMUs to it."""
        # coupling outputs per component (sources), in first-use order
        out_names = {n: [] for n in self.order}
        for c in self.conns:
            if c.src_variable not in out_names[c.src_component]:
                out_names[c.src_component].append(c.src_variable)
        in_names = {n: [c.dst_variable for c in self.conns if c.dst_component == n] for n in self.order}
        channels = self._channels(in_names)
        rec_only = {n: [] for n in self.order}
        bools = {n: [] for n in self.order}
        for key, comp, n, v in channels:
            if v.causality == "output":
                if v.type == "Boolean":
                    bools[comp].append(n)
                elif n not in out_names[comp]:
                    rec_only[comp].append(n)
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
        self._index_connections(pos_out, pos_in, u0)
        self.out_owner = []
        for n in self.order:
            self.out_owner += [(n, v) for v in out_names[n]]
        # the step-control error norm leaves out outputs that only feed linearization inputs
        lin_only = {(c.src_component, c.src_variable) for c in self.conns if c.kind == "linearization"} - \
            {(c.src_component, c.src_variable) for c in self.conns if c.kind != "linearization"}
        self.err_mask = np.array([o not in lin_only for o in self.out_owner], dtype=bool)
        self._index_channels(channels, pos_out, pos_rec, pos_in, pos_bool)

    def _index_connections(self, pos_out: dict, pos_in: dict, u0: int):
        """Per destination component: its connections and their index arrays into Y and U."""
        self.src_of = {}
        self.dst_of = {}
        self.conn_of = {}
        for n in self.order:
            cs = [c for c in self.conns if c.dst_component == n]
            self.src_of[n] = np.array([pos_out[(c.src_component, c.src_variable)] for c in cs], dtype=np.intp)
            self.dst_of[n] = np.array([pos_in[(n, c.dst_variable)] - u0 for c in cs], dtype=np.intp)
            self.conn_of[n] = cs

    def _index_channels(self, channels, pos_out, pos_rec, pos_in, pos_bool):
        """Channel index array into A and the (name, unit, type) specs of the results file."""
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

    # ------------------------------------------------------------ during the run
    def source_name(self, i: int) -> str:
        n, v = self.out_owner[i]
        return f"{n}.{v}"

    def check_finite(self, name: str, t: float) -> None:
        """Raise CouplingError naming the first non-finite coupling output of component ``name``."""
        blk = self.inst[name].out_buf
        if np.isfinite(blk).all():
            return
        j = int(np.flatnonzero(~np.isfinite(blk))[0])
        srcname = self.source_name(self.out_slice[name].start + j)
        dsts = [c.dst for c in self.conns if c.src == srcname]
        self.failed_variable = srcname
        raise CouplingError(f"non-finite value {blk[j]!r} in the connection {srcname} -> "
                            f"{', '.join(dsts)} (output {srcname.split('.', 1)[1]!r} of FMU "
                            f"{name!r}) after the step to t = {t:.9g} s")

    def close(self, failed: str | None = None):
        for name, inst in list(self.inst.items()):
            inst.close(failed=(name == failed))
        for lf in self.loaded.values():
            lf.cleanup()


class FmuPlan:
    """What one macro step needs of one FMU: its fmi2 calls, value references and input copies.

    ``fresh_*``: the connections whose source is stepped before this FMU (Gauss-Seidel), copied
    from the outputs at the step end; ``stale_*``: the others, copied from the outputs at the step
    start (or their extrapolation). ``dst``/``src``: all its connections (initialization).
    """

    __slots__ = ("inst", "set_real", "do_step", "get_real", "component",
                 "in_vr", "in_n", "in_ptr", "out_vr", "out_n", "out_ptr",
                 "fresh_dst", "fresh_src", "stale_dst", "stale_src", "has_fresh", "has_stale",
                 "dst", "src", "fmi_time")

    def __init__(self, inst: FmuInstance, dst: np.ndarray, src: np.ndarray, fresh: np.ndarray):
        self.inst = inst
        self.set_real, self.do_step, self.get_real = inst._set_real, inst._do_step, inst._get_real
        self.component = inst.component
        self.in_vr, self.in_n, self.in_ptr = inst.in_vr, inst.in_n, inst.in_ptr
        self.out_vr, self.out_n, self.out_ptr = inst.out_vr, inst.out_n, inst.out_ptr
        self.dst, self.src = dst, src
        self.fresh_dst, self.fresh_src = dst[fresh], src[fresh]
        self.stale_dst, self.stale_src = dst[~fresh], src[~fresh]
        self.has_fresh = bool(len(self.fresh_dst))
        self.has_stale = bool(len(self.stale_dst))
        self.fmi_time = 0.0  # s in this FMU's fmi2SetReal/DoStep/GetReal


def build_plans(sysm: System) -> list[FmuPlan]:
    """One FmuPlan per component, in stepping order."""
    gs = sysm.d.master.algorithm == "gauss-seidel"
    pos = {n: i for i, n in enumerate(sysm.order)}
    plans = []
    for n in sysm.order:
        fresh = np.array([gs and pos[c.src_component] < pos[n] for c in sysm.conn_of[n]], dtype=bool)
        plans.append(FmuPlan(sysm.inst[n], sysm.dst_of[n], sysm.src_of[n], fresh))
    return plans
