"""The study file: which parameters of a system file to vary, how to sample them, what to read back.

A study file is TOML (documented in docs/study_file.md). :func:`load_study_file` /
:func:`load_study_text` parse and check it and return a :class:`StudyDefinition`:

* ``system``: the system file the study varies (docs/system_file.md), ``[simulation]``
  overrides of its stop time, macro step and output interval;
* ``[parameters."<name>"]``: a variable of the study with ``range = [lo, hi]`` (optionally
  ``scale = "log"``, ``n_levels`` for a full factorial) or ``levels = [...]``. It sets one or
  more targets (``targets = [...]``, default: the name itself), each either an FMU parameter
  ``"component.parameter"`` or a value inside a TOML file that a ``*_file`` parameter names,
  ``"component.file_parameter:path.to[0].key"`` (e.g. ``"rotor.rotor_file:unbalance[0].magnitude"``:
  the study writes a modified copy of the rotor file per run);
* ``[fixed]``: ``"component.parameter" = value`` set in every run (e.g. a viscosity model);
* ``[sampling]``: ``method = "full_factorial" | "latin_hypercube" | "monte_carlo"``,
  ``n_samples``, ``seed``, ``levels``;
* ``responses``: names of ``frb-cosim analyze`` responses (docs of orchestrator.analysis.runup);
* ``[analysis]``: keyword options passed to ``runup_analysis.analyze``;
* ``[run]``: ``timeout_s`` per run.

Errors name the key and its table, like orchestrator.cosim.system_file does.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore

from orchestrator.analysis.options import SUB_KINDS as RANGE_KINDS  # Sub1, Sub2, Sub3, TotalInstability
from orchestrator.cosim.system_file import (DEFAULT_SYSTEM_FILE, SystemDefinition, _check_keys,
                                            load_system_file, parse_toml)
from orchestrator.cosim.toml_writer import dump_toml
from fmu_rotor.rotor_file import read_utf8
from orchestrator.study.doc_paths import format_path, get_path, parse_path, set_path
from orchestrator.study.sampling import sample

METHODS = ("full_factorial", "latin_hypercube", "monte_carlo")
SCALES = ("linear", "log")

#: Output interval of the study's runs when neither the study nor the system file asks for a
#: coarser one [s]: 10 kHz sampling resolves the 1x component up to 5 kHz (300 000 rpm) and
#: halves the storage of the default turbocharger's 5e-5 s.
STUDY_OUTPUT_INTERVAL_S = 1.0e-4

#: Responses of ``frb-cosim analyze`` (docs/analysis contract). ``<b>`` is a bearing component.
RANGE_RESPONSES = ("amplitude_m", "duration_s", "onset_speed_hz", "end_speed_hz")
GLOBAL_RESPONSES = ("synchronous.amplitude_m", "eps_max", "h_min_m", "power_loss_max_W", "power_loss_mean_W")
BEARING_RESPONSES = ("eps_max.<b>.inner", "eps_max.<b>.outer", "h_min_m.<b>.inner", "h_min_m.<b>.outer",
                     "ring_speed_ratio.<b>", "power_loss_max_W.<b>", "power_loss_mean_W.<b>")

#: Responses used when the study file has no ``responses`` list.
DEFAULT_RESPONSES = ("Sub1.amplitude_m", "Sub2.amplitude_m", "Sub3.amplitude_m", "TotalInstability.amplitude_m",
                     "Sub1.duration_s", "Sub2.duration_s", "Sub3.duration_s", "eps_max", "h_min_m",
                     "ring_speed_ratio.<b>", "power_loss_max_W")

_TOP = ("title", "system", "responses", "parameters", "fixed", "sampling", "simulation", "analysis", "run")
_PARAM = ("range", "levels", "scale", "n_levels", "targets")
_SAMPLING = ("method", "n_samples", "seed", "levels")
_SIM = ("stop_time", "macro_step", "output_interval")
_RUN = ("timeout_s",)


# ------------------------------------------------------------------------------------ types

@dataclass(frozen=True)
class Target:
    """Where a study variable goes: FMU parameter ``component.parameter``, or, with ``file_path``,
    the value at that path inside the TOML file the String parameter ``parameter`` names."""

    component: str
    parameter: str
    file_path: tuple = ()          # keys (str) and array indices (int); () = the FMU parameter itself
    base_file: str | None = None   # the TOML file edited (file_path given)

    @property
    def text(self) -> str:
        s = f"{self.component}.{self.parameter}"
        return s + (":" + format_path(self.file_path) if self.file_path else "")


@dataclass(frozen=True)
class ParameterSpec:
    name: str
    targets: tuple
    lo: float | None = None
    hi: float | None = None
    levels: tuple | None = None
    scale: str = "linear"
    n_levels: int | None = None

    @property
    def numeric(self) -> bool:
        if self.levels is None:
            return True
        return all(_is_number(v) for v in self.levels)

    def bounds(self) -> tuple[float, float]:
        """The interval the variable is normalized over (the range, or min/max of numeric levels)."""
        if self.levels is None:
            return self.lo, self.hi
        if not self.numeric:
            raise ValueError(f"parameter {self.name!r} has non-numeric levels; it cannot be normalized")
        vals = [float(v) for v in self.levels]
        return min(vals), max(vals)

    def normalize(self, values):
        """Values -> [0, 1] over :meth:`bounds` (in log space for ``scale = "log"``); [Koutsovasilis]
        App. A.1 regresses on normalized variables."""
        import numpy as np

        lo, hi = self.bounds()
        v = np.asarray(values, dtype=float)
        if self.scale == "log":
            lo, hi, v = math.log(lo), math.log(hi), np.log(v)
        if hi == lo:
            return np.zeros_like(v)
        return (v - lo) / (hi - lo)

    def from_unit(self, u: float):
        """A point u in [0, 1) of the unit interval -> a value (continuous for a range, the
        level of index floor(u n) for levels)."""
        if self.levels is not None:
            return self.levels[min(int(u * len(self.levels)), len(self.levels) - 1)]
        if self.scale == "log":
            return float(math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo))))
        return float(self.lo + u * (self.hi - self.lo))

    def factorial_levels(self) -> tuple:
        if self.levels is not None:
            return self.levels
        n = self.n_levels
        if n == 1:
            return (self.from_unit(0.5),)
        return tuple(self.from_unit(i / (n - 1)) if i < n - 1 else float(self.hi) for i in range(n))


@dataclass(frozen=True)
class Sampling:
    method: str
    n_samples: int | None = None
    seed: int | None = None
    levels: int | None = None


@dataclass(frozen=True)
class StudyDefinition:
    path: Path | None
    source_text: str
    title: str
    system: SystemDefinition
    system_path: Path
    parameters: tuple
    sampling: Sampling
    responses: tuple
    simulation: dict                    # stop_time, macro_step, output_interval actually used
    analysis: dict = field(default_factory=dict)
    timeout_s: float | None = None
    fixed: tuple = ()                   # (Target, value) set in every run
    base_dir: Path | None = None        # relative paths of the study file resolve against it

    @property
    def parameter_names(self) -> list[str]:
        return [p.name for p in self.parameters]

    @property
    def bearings(self) -> list[str]:
        return bearing_components(self.system)

    def design(self) -> list[dict]:
        """The sampling plan: one ``{parameter name: value}`` per run, in run order."""
        return sample(self.parameters, self.sampling)

    def fingerprint(self) -> str:
        """Hash of what every run shares (system file text and path, simulation settings, targets,
        analysis options): a study output directory belongs to one fingerprint. Sampling and
        responses are not in it, so a grown design or another response list reuses the runs."""
        doc = {"system_text": self.system.source_text, "system_path": str(self.system_path),
               "simulation": self.simulation, "analysis": self.analysis,
               "targets": {p.name: [t.text for t in p.targets] for p in self.parameters},
               "fixed": {t.text: v for t, v in self.fixed}}
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:16]


# ------------------------------------------------------------------------------------ helpers

def _is_number(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)


def bearing_components(system: SystemDefinition) -> list[str]:
    """Components the analysis reports per bearing: those on a rotor station or built-in bearings."""
    return [c.name for c in system.components.values() if c.station or c.fmu == "FloatingRingBearing"]


def response_names(bearings) -> list[str]:
    """Every response name the contract defines, for these bearing components."""
    out = [f"{k}.{r}" for k in RANGE_KINDS for r in RANGE_RESPONSES]
    out += list(GLOBAL_RESPONSES)
    for b in bearings:
        out += [r.replace("<b>", b) for r in BEARING_RESPONSES]
    return out


# ------------------------------------------------------------------------------------ parsing

def load_study_file(path) -> StudyDefinition:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"study file {path} not found")
    return load_study_text(read_utf8(path, "study file"), name=str(path), base_dir=path.resolve().parent,
                           _path=path.resolve())


def load_study_text(text: str, name: str = "<string>", base_dir=None, _path=None) -> StudyDefinition:
    """Parse a study file from text; relative paths resolve against ``base_dir`` (default cwd)."""
    doc = parse_toml(text, name)
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    _check_keys(doc, _TOP, "the study file (top level)")
    title = doc.get("title", "")
    if not isinstance(title, str):
        raise ValueError(f"title in the study file must be a string, got {title!r}")
    system_path, system = _system(doc, base)
    sim = _simulation(doc, system)
    parameters, seen_targets = _parameters(doc, system)
    fixed = _fixed(doc, system, seen_targets)
    sampling, parameters = _sampling(doc, parameters)
    responses = _responses(doc, system)
    adoc, timeout = _run_settings(doc)
    study = StudyDefinition(_path, text, title or system.title, system, Path(system_path), tuple(parameters),
                            sampling, tuple(responses), sim, dict(adoc),
                            None if timeout is None else float(timeout), tuple(fixed), base)
    study.design()  # sampling errors now, not at run time
    return study


def _system(doc: dict, base: Path):
    """``system``: the path of the system file (or "default") and its parsed definition."""
    sysref = doc.get("system", "default")
    if not isinstance(sysref, str) or not sysref:
        raise ValueError(f"system in the study file must be a path to a system file or \"default\", got {sysref!r}")
    if sysref == "default":
        system_path = DEFAULT_SYSTEM_FILE
    else:
        p = Path(sysref)
        system_path = (p if p.is_absolute() else base / p).resolve()
        if not system_path.is_file():
            raise ValueError(f"system = {sysref!r} in the study file: file {system_path} not found")
    try:
        system = load_system_file(system_path)
    except ValueError as exc:
        raise ValueError(f"system file {system_path} (system in the study file): {exc}") from None
    return system_path, system


def _simulation(doc: dict, system: SystemDefinition) -> dict:
    """``[simulation]``: stop time, macro step and output interval of every run."""
    sdoc = doc.get("simulation", {})
    if not isinstance(sdoc, dict):
        raise ValueError("simulation in the study file must be a table ([simulation])")
    _check_keys(sdoc, _SIM, "[simulation]")
    for k, v in sdoc.items():
        if not _is_number(v) or v <= 0:
            raise ValueError(f"{k} in [simulation] must be a finite number > 0, got {v!r}")
    s0 = system.simulation
    sim = {"stop_time": float(sdoc.get("stop_time", s0.stop_time)),
           "macro_step": float(sdoc.get("macro_step", s0.macro_step))}
    sim["output_interval"] = float(sdoc.get("output_interval",
                                            max(s0.output_interval, STUDY_OUTPUT_INTERVAL_S, sim["macro_step"])))
    if sim["stop_time"] <= s0.start_time:
        raise ValueError(f"stop_time in [simulation] ({sim['stop_time']}) must be after the system's "
                         f"start_time ({s0.start_time})")
    if sim["output_interval"] < sim["macro_step"] * (1 - 1e-9):
        raise ValueError(f"output_interval in [simulation] ({sim['output_interval']}) must not be smaller "
                         f"than macro_step ({sim['macro_step']})")
    return sim


def _parameters(doc: dict, system: SystemDefinition):
    """``[parameters]``: the varied parameters, and which parameter sets each target."""
    pdoc = doc.get("parameters")
    if not isinstance(pdoc, dict) or not pdoc:
        raise ValueError("[parameters] is missing or empty: give at least one parameter, e.g. "
                         "[parameters.\"compressor_bearing.inner.C\"] with range = [6e-6, 10e-6]")
    pdoc = _parameter_tables(pdoc)
    parameters = []
    seen_targets: dict[str, str] = {}
    for pname, ptab in pdoc.items():
        spec = _parameter(pname, ptab, system)
        for t in spec.targets:
            if t.text in seen_targets:
                raise ValueError(f"target {t.text!r} is set by both [parameters.\"{seen_targets[t.text]}\"] "
                                 f"and [parameters.\"{pname}\"]")
            seen_targets[t.text] = pname
        parameters.append(spec)
    # a file parameter cannot be both varied as a whole and edited inside
    for t, owner in seen_targets.items():
        if ":" in t and t.split(":")[0] in seen_targets:
            raise ValueError(f"[parameters.\"{owner}\"] edits {t.split(':')[0]} while "
                             f"[parameters.\"{seen_targets[t.split(':')[0]]}\"] replaces it")
    return parameters, seen_targets


def _fixed(doc: dict, system: SystemDefinition, seen_targets: dict) -> list:
    """``[fixed]``: (target, value) set in every run; a target may not also be varied."""
    fdoc = doc.get("fixed", {})
    if not isinstance(fdoc, dict):
        raise ValueError("fixed in the study file must be a table ([fixed], \"component.parameter\" = value)")
    fixed = []
    for key, v in _flatten(fdoc).items():
        where = f"[fixed] entry {key!r}"
        if isinstance(v, float) and not math.isfinite(v) or not isinstance(v, (bool, int, float, str)):
            raise ValueError(f"{where} must be a finite number, a boolean or a string, got {v!r}")
        t = _target(key, where, system)
        if t.text in seen_targets:
            raise ValueError(f"{where} is also varied by [parameters.\"{seen_targets[t.text]}\"]")
        if t.file_path and not _is_number(v):
            raise ValueError(f"{where} is a value in a file; it takes a number, got {v!r}")
        seen_targets[t.text] = "[fixed]"
        fixed.append((t, v))
    return fixed


def _sampling(doc: dict, parameters: list):
    """``[sampling]``: the design method; a full factorial gives each ranged parameter its levels."""
    sdoc = doc.get("sampling")
    if not isinstance(sdoc, dict):
        raise ValueError("[sampling] is missing: give method = \"full_factorial\", \"latin_hypercube\" "
                         "or \"monte_carlo\"")
    _check_keys(sdoc, _SAMPLING, "[sampling]")
    method = sdoc.get("method")
    if method not in METHODS:
        raise ValueError(f"method in [sampling] must be one of {', '.join(METHODS)}, got {method!r}")
    n_samples, seed, levels = sdoc.get("n_samples"), sdoc.get("seed"), sdoc.get("levels")
    for key, v, lo in (("n_samples", n_samples, 1), ("seed", seed, 0), ("levels", levels, 1)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < lo):
            raise ValueError(f"{key} in [sampling] must be an integer >= {lo}, got {v!r}")
    if method == "full_factorial":
        if n_samples is not None:
            raise ValueError("n_samples in [sampling] does not apply to full_factorial (the number of runs is "
                             "the product of the levels)")
        with_levels = []
        for p in parameters:
            if p.levels is None and p.n_levels is None:
                if levels is None:
                    raise ValueError(f"[parameters.\"{p.name}\"] has a range: a full factorial needs n_levels "
                                     f"there or levels in [sampling]")
                p = _replace(p, n_levels=levels)
            with_levels.append(p)
        parameters = with_levels
    else:
        if n_samples is None:
            raise ValueError(f"n_samples in [sampling] is required for {method}")
        if seed is None:
            raise ValueError(f"seed in [sampling] is required for {method} (the plan must be reproducible)")
        if levels is not None:
            raise ValueError(f"levels in [sampling] applies to full_factorial only, not {method}")
        for p in parameters:
            if p.n_levels is not None:
                raise ValueError(f"n_levels in [parameters.\"{p.name}\"] applies to full_factorial only")
    sampling = Sampling(method, n_samples, seed, levels)
    return sampling, parameters


def _responses(doc: dict, system: SystemDefinition) -> list:
    """``responses``: names of analyze() results, ``<b>`` expanded over the bearing components."""
    bearings = bearing_components(system)
    rdoc = doc.get("responses", list(DEFAULT_RESPONSES))
    if not isinstance(rdoc, list) or not rdoc or not all(isinstance(r, str) for r in rdoc):
        raise ValueError(f"responses in the study file must be a non-empty list of response names, got {rdoc!r}")
    known = response_names(bearings)
    responses: list[str] = []
    for r in rdoc:
        expanded = [r.replace("<b>", b) for b in bearings] if "<b>" in r else [r]
        for e in expanded:
            if e not in known:
                raise ValueError(f"response {e!r} in responses is not a response of frb-cosim analyze for this "
                                 f"system; known: {', '.join(known)}")
            if e not in responses:
                responses.append(e)
    return responses


def _run_settings(doc: dict):
    """``[analysis]`` (options of analyze(), checked now) and ``[run]`` (timeout_s)."""
    adoc = doc.get("analysis", {})
    if not isinstance(adoc, dict):
        raise ValueError("analysis in the study file must be a table ([analysis], options of analyze())")
    from orchestrator.analysis.options import options_from

    try:
        options_from(**adoc)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"[analysis]: {exc}") from None
    rundoc = doc.get("run", {})
    if not isinstance(rundoc, dict):
        raise ValueError("run in the study file must be a table ([run])")
    _check_keys(rundoc, _RUN, "[run]")
    timeout = rundoc.get("timeout_s")
    if timeout is not None and (not _is_number(timeout) or timeout <= 0):
        raise ValueError(f"timeout_s in [run] must be a number > 0 [s], got {timeout!r}")
    return adoc, timeout


def _flatten(d: dict, prefix: str = "") -> dict:
    """Unquoted dotted keys arrive as nested tables: back to "a.b.c" names."""
    out = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, name + "."))
        else:
            out[name] = v
    return out


def _parameter_tables(pdoc: dict) -> dict:
    """[parameters] entries are tables; an unquoted dotted name (parameters.rotor.unbalance_scale)
    arrives nested: flatten until a table holds one of the parameter keys."""
    out = {}

    def walk(prefix, node):
        if not isinstance(node, dict):
            raise ValueError(f"[parameters] entry {prefix!r} must be a table with range or levels "
                             f"(quote dotted names: [parameters.\"rotor.unbalance_scale\"])")
        if any(k in node for k in _PARAM) or not node:
            out[prefix] = node
            return
        for k, v in node.items():
            walk(f"{prefix}.{k}" if prefix else k, v)

    for k, v in pdoc.items():
        walk(k, v)
    return out


def _replace(p: ParameterSpec, **kw) -> ParameterSpec:
    import dataclasses

    return dataclasses.replace(p, **kw)


def _parameter(pname: str, ptab: dict, system: SystemDefinition) -> ParameterSpec:
    where = f"[parameters.\"{pname}\"]"
    _check_keys(ptab, _PARAM, where)
    has_range, has_levels = "range" in ptab, "levels" in ptab
    if has_range == has_levels:
        raise ValueError(f"{where} needs exactly one of range = [lo, hi] or levels = [...]")
    lo = hi = levels = None
    scale = ptab.get("scale", "linear")
    if scale not in SCALES:
        raise ValueError(f"scale in {where} must be one of {', '.join(SCALES)}, got {scale!r}")
    if has_range:
        r = ptab["range"]
        if not isinstance(r, list) or len(r) != 2 or not all(_is_number(x) for x in r):
            raise ValueError(f"range in {where} must be [lo, hi] (two finite numbers), got {r!r}")
        lo, hi = float(r[0]), float(r[1])
        if not lo < hi:
            raise ValueError(f"range in {where} must have lo < hi, got {r!r}")
        if scale == "log" and lo <= 0:
            raise ValueError(f"scale = \"log\" in {where} needs lo > 0, got {lo!r}")
    else:
        lv = ptab["levels"]
        if not isinstance(lv, list) or not lv:
            raise ValueError(f"levels in {where} must be a non-empty list, got {lv!r}")
        for x in lv:
            if isinstance(x, float) and not math.isfinite(x):
                raise ValueError(f"levels in {where} must be finite, got {x!r}")
            if not isinstance(x, (bool, int, float, str)):
                raise ValueError(f"levels in {where} must be numbers, booleans or strings, got {x!r}")
        if len({json.dumps(x) for x in lv}) != len(lv):
            raise ValueError(f"levels in {where} repeat a value: {lv!r}")
        if scale == "log" and not all(_is_number(x) and x > 0 for x in lv):
            raise ValueError(f"scale = \"log\" in {where} needs levels > 0")
        levels = tuple(lv)
    n_levels = ptab.get("n_levels")
    if n_levels is not None:
        if not has_range:
            raise ValueError(f"n_levels in {where} applies to a range (levels are given)")
        if isinstance(n_levels, bool) or not isinstance(n_levels, int) or n_levels < 1:
            raise ValueError(f"n_levels in {where} must be an integer >= 1, got {n_levels!r}")
    tdoc = ptab.get("targets", [pname])
    if not isinstance(tdoc, list) or not tdoc or not all(isinstance(t, str) for t in tdoc):
        raise ValueError(f"targets in {where} must be a non-empty list of \"component.parameter\" strings, "
                         f"got {tdoc!r}")
    targets = tuple(_target(t, where, system) for t in tdoc)
    if len({t.text for t in targets}) != len(targets):
        raise ValueError(f"targets in {where} repeat a target")
    spec = ParameterSpec(pname, targets, lo, hi, levels, scale, n_levels)
    for t in targets:
        if t.file_path:
            for v in ([lo, hi] if has_range else list(levels)):
                if not _is_number(v):
                    raise ValueError(f"{where}: {t.text} is a value in a file; it takes numbers, got {v!r}")
    return spec


def _target(text: str, where: str, system: SystemDefinition) -> Target:
    what = f"target {text!r} of {where}"
    ref, _, path_text = text.partition(":")
    if "." not in ref:
        raise ValueError(f"{what} is not of the form \"component.parameter\" (or "
                         f"\"component.file_parameter:path\")")
    comp, param = ref.split(".", 1)
    if comp not in system.components:
        raise ValueError(f"{what} names the unknown component {comp!r} (components of the system: "
                         f"{', '.join(system.components)})")
    if not param:
        raise ValueError(f"{what} has no parameter name")
    if not path_text and ":" not in text:
        return Target(comp, param)
    path = parse_path(path_text, what)
    if not param.endswith("_file"):
        raise ValueError(f"{what}: only a file parameter (name ending in _file) can be edited with ':path'")
    c = system.components[comp]
    base = c.parameters.get(param)
    if not base:
        if c.fmu == "FlexibleRotor" and param == "rotor_file":
            from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE

            base = DEFAULT_ROTOR_FILE
        else:
            raise ValueError(f"{what}: component {comp!r} does not set {param!r} in the system file, so there "
                             f"is no file to edit")
    try:
        fdoc = tomllib.loads(read_utf8(base))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{what}: cannot read {base} as TOML: {exc}") from None
    value = get_path(fdoc, path, f"{what} (in {base})")
    if not _is_number(value):
        raise ValueError(f"{what}: the value at that path in {base} is {value!r}, not a number")
    return Target(comp, param, path, str(base))


# ------------------------------------------------------------------------------------ one run's system

def apply_values(study: StudyDefinition, values: dict, run_dir) -> tuple[SystemDefinition, dict]:
    """The system definition of one run: the study's simulation settings, the [fixed] values, each
    parameter's targets set to its value; edited files (``file_parameter:path`` targets) are written into ``run_dir``
    and their parameters point there. Returns (definition, {written file: base file})."""
    import dataclasses

    d = study.system
    comps = {n: dataclasses.replace(c, parameters=dict(c.parameters)) for n, c in d.components.items()}
    edits: dict[tuple, dict] = {}
    assignments = list(study.fixed)
    for p in study.parameters:
        if p.name not in values:
            raise ValueError(f"no value for parameter {p.name!r}")
        assignments += [(t, values[p.name]) for t in p.targets]
    for t, v in assignments:
        if t.file_path:
            key = (t.component, t.parameter)
            if key not in edits:
                edits[key] = {"base": t.base_file,
                              "doc": tomllib.loads(read_utf8(t.base_file))}
            set_path(edits[key]["doc"], t.file_path, v)
        else:
            comps[t.component].parameters[t.parameter] = v
    written = {}
    run_dir = Path(run_dir)
    for (comp, param), e in edits.items():
        run_dir.mkdir(parents=True, exist_ok=True)
        dst = (run_dir / f"{comp}.{param}.toml").resolve()
        dst.write_text(f"# {Path(e['base']).name} with the study's values of this run\n" + dump_toml(e["doc"]),
                       encoding="utf-8")
        comps[comp].parameters[param] = str(dst)
        written[str(dst)] = e["base"]
    sim = dataclasses.replace(d.simulation, **study.simulation)
    return dataclasses.replace(d, components=comps, simulation=sim), written
