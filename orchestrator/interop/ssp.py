"""SSP 1.0 (System Structure and Parameterization) export of a system file; the import is in
:mod:`.ssp_import`.

:func:`export_ssp` writes the coupled system of a system file as an ``.ssp`` archive:

* ``SystemStructure.ssd`` -- one ``ssd:Component`` per component, with a connector for every
  variable that a connection uses or that ``[output] channels`` records (type and unit from the
  FMU's modelDescription); one ``ssd:Connection`` per connection *after* the automatic
  station/housing wiring of :mod:`orchestrator.cosim.system_file` (with ``linear_implicit = false``
  the linearization connections are left out, as the master leaves them out); ``ssd:Units``
  from the FMUs' UnitDefinitions; ``ssd:DefaultExperiment`` with start and stop time, carrying
  the macro step in the Open Simulation Platform's annotation (libcosim reads it);
* ``resources/<ModelIdentifier>.fmu`` -- the FMUs (built-in ones built, or taken from the build
  cache, exactly as ``frb-cosim run`` does);
* ``resources/<component>.ssv`` -- the component's parameters from the system file, typed from
  the modelDescription (Real with its unit), bound with ``ssd:ParameterBinding source=...``.
  The built-in rotor's ``rotor_file`` is not exported: the rotor FMU is built for that file and
  ships it as its default.
* an ``org.frb-cosim`` annotation holding what SSP 1.0 has no place for (stations, rotor and
  housing of the auto-wiring, the macro step and output interval, the [master] and [output]
  tables), so that :func:`import_ssp` gives back an equivalent system file.

:func:`import_ssp` reads an ``.ssp`` (or a plain ``.ssd`` next to its FMUs) and writes a system
file (TOML): FMUs of an archive are extracted next to it and referenced by relative path;
connections become ``[[connection]]`` entries, except those the station/housing wiring recreates
(when the frb-cosim annotation names the stations); parameters of component-level and
system-level bindings (inline or ``.ssv``, with ``prefix``) become ``parameters``. What the
system file cannot express (nested systems, connections to system connectors, non-identity
transformations, parameter mappings) is an error naming the element.

:func:`fmpy_parameter_set` turns the bindings into the ``parameter_set`` argument of
``fmpy.ssp.simulation.simulate_ssp`` (which does not read the bindings itself).
"""
from __future__ import annotations

import dataclasses
import math
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree import ElementTree as ET

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore

from orchestrator.cosim.toml_writer import key as toml_key
from orchestrator.cosim.toml_writer import value as _toml_value
from orchestrator.cosim.system_file import SystemDefinition, load_system_file

NS = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "frb": "urn:frb-cosim:ssp:1",
}
for _p, _u in NS.items():
    ET.register_namespace(_p, _u)

#: ssd:Annotation type of the frb-cosim system information.
FRB_ANNOTATION = "org.frb-cosim"
#: ssd:Annotation type libcosim reads (fixed-step algorithm and its base step).
OSP_ANNOTATION = "com.opensimulationplatform"
FMU_TYPE = "application/x-fmu-sharedlibrary"
SSV_TYPE = "application/x-ssp-parameter-set"
#: Base-unit exponents of ssc:BaseUnit (FMI 2.0 and SSP 1.0 share them).
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


# ============================================================================= FMU metadata

@dataclass(frozen=True)
class FmuVariable:
    name: str
    type: str
    causality: str
    variability: str
    unit: str | None


@dataclass
class FmuInfo:
    """What the SSP needs from one FMU's modelDescription.xml."""

    path: Path
    model_identifier: str
    variables: dict
    units: dict  # unit name -> (dict of base exponents, factor, offset)


def read_fmu_info(path) -> FmuInfo:
    """Variables (type, causality, unit) and UnitDefinitions of an FMI 2.0 FMU."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError) as exc:
        raise ValueError(f"FMU {path}: cannot read modelDescription.xml: {exc}") from None
    cs = root.find("CoSimulation")
    if root.get("fmiVersion") != "2.0" or cs is None:
        raise ValueError(f"FMU {path} is not an FMI 2.0 co-simulation FMU")
    units = {}
    for u in root.findall("UnitDefinitions/Unit"):
        b = u.find("BaseUnit")
        exps = {k: int(b.get(k, "0")) for k in BASE_UNITS} if b is not None else {}
        fac = float(b.get("factor", "1")) if b is not None else 1.0
        off = float(b.get("offset", "0")) if b is not None else 0.0
        units[u.get("name")] = ({k: e for k, e in exps.items() if e}, fac, off)
    variables = {}
    for sv in root.findall("ModelVariables/ScalarVariable"):
        typed = next(iter(sv), None)
        if typed is None:
            continue
        t = typed.tag
        unit = typed.get("unit")
        if t == "Real" and unit is None and typed.get("declaredType"):
            td = root.find(f"TypeDefinitions/SimpleType[@name='{typed.get('declaredType')}']/Real")
            unit = td.get("unit") if td is not None else None
        variables[sv.get("name")] = FmuVariable(sv.get("name"), t, sv.get("causality", "local"),
                                                sv.get("variability", "continuous"), unit)
    return FmuInfo(path, cs.get("modelIdentifier"), variables, units)


# ============================================================================= TOML writing

def system_value(v) -> str:
    """A TOML value of a system file: NaN and infinities are refused."""
    return _toml_value(v, finite=True)


def toml_text(tables: dict, prefix: str = "") -> str:
    """TOML for nested dicts: scalars first, then sub-tables with [a.b] headers."""
    lines = []
    scalars = {k: v for k, v in tables.items() if not isinstance(v, dict)}
    subs = {k: v for k, v in tables.items() if isinstance(v, dict)}
    if prefix and (scalars or not subs):
        lines.append(f"[{prefix}]")
    for k, v in scalars.items():
        lines.append(f"{toml_key(k)} = {system_value(v)}")
    if lines:
        lines.append("")
    for k, v in subs.items():
        lines.append(toml_text(v, f"{prefix}.{toml_key(k)}" if prefix else toml_key(k)))
    return "\n".join(lines)



# ============================================================================= export

def _fmt(x: float) -> str:
    return repr(float(x))


def _typed_value(name: str, value, var: FmuVariable, where: str):
    """(SSV element tag, value string) for a system-file parameter of an FMU variable."""
    if var.type == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{where}: {name} is a Real, got {value!r}")
        return "Real", _fmt(value)
    if var.type in ("Integer", "Enumeration"):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or float(value) != int(value):
            raise ValueError(f"{where}: {name} is an {var.type}, got {value!r}")
        return var.type, str(int(value))
    if var.type == "Boolean":
        if not isinstance(value, bool):
            raise ValueError(f"{where}: {name} is a Boolean, got {value!r}")
        return "Boolean", "true" if value else "false"
    if var.type == "String":
        if not isinstance(value, str):
            raise ValueError(f"{where}: {name} is a String, got {value!r}")
        return "String", value
    raise ValueError(f"{where}: {name} has the unsupported type {var.type}")


def exported_parameters(definition: SystemDefinition, name: str) -> dict:
    """The parameters of component ``name`` as the SSP carries them (built-in rotor: without
    ``rotor_file``, which the rotor FMU built for it ships as its default)."""
    c = definition.components[name]
    params = dict(c.parameters)
    if c.fmu == "FlexibleRotor":
        params.pop("rotor_file", None)
    return params


def _exported_connections(definition: SystemDefinition) -> list:
    li = definition.master.linear_implicit
    return [c for c in definition.connections if li or c.kind != "linearization"]


def _recorded_outputs(definition: SystemDefinition, infos: dict) -> dict:
    """Component -> recorded output names ([output] channels, globs expanded)."""
    import fnmatch

    out = {n: [] for n in definition.components}
    for pat in definition.channels:
        comp, vpat = pat.split(".", 1)
        for v in infos[comp].variables.values():
            if v.causality == "output" and fnmatch.fnmatchcase(v.name, vpat) and v.type in ("Real", "Boolean"):
                if v.name not in out[comp]:
                    out[comp].append(v.name)
    return out


def _ssv_document(name: str, params: list, units: dict) -> bytes:
    """An ssv:ParameterSet; ``params`` = [(name, tag, value, unit)]."""
    root = ET.Element(_q("ssv", "ParameterSet"), {"version": "1.0", "name": name})
    ps = ET.SubElement(root, _q("ssv", "Parameters"))
    used = []
    for pname, tag, value, unit in params:
        p = ET.SubElement(ps, _q("ssv", "Parameter"), {"name": pname})
        attrs = {"value": value}
        if unit:
            attrs["unit"] = unit
            if unit not in used:
                used.append(unit)
        ET.SubElement(p, _q("ssv", tag), attrs)
    if used and all(u in units for u in used):
        us = ET.SubElement(root, _q("ssv", "Units"))
        for u in used:
            _unit_element(us, u, units[u])
    return _pretty(root)


def _unit_element(parent, name, definition):
    exps, fac, off = definition
    u = ET.SubElement(parent, _q("ssc", "Unit"), {"name": name})
    attrs = {k: str(e) for k, e in exps.items()}
    if fac != 1.0:
        attrs["factor"] = _fmt(fac)
    if off != 0.0:
        attrs["offset"] = _fmt(off)
    ET.SubElement(u, _q("ssc", "BaseUnit"), attrs)


def _pretty(root) -> bytes:
    return parseString(ET.tostring(root, encoding="UTF-8")).toprettyxml(indent="  ", encoding="UTF-8")


def _raw_tables(definition: SystemDefinition) -> dict:
    """The [master] and [output] tables as written in the system file (future keys included)."""
    try:
        doc = tomllib.loads(definition.source_text)
    except tomllib.TOMLDecodeError:  # pragma: no cover - it was parsed before
        doc = {}
    return {k: doc[k] for k in ("master", "output") if isinstance(doc.get(k), dict)}


def export_ssp(system, out, *, fmu_dir=None, paths: dict | None = None) -> Path:
    """Write the system (a system file path or a :class:`SystemDefinition`) as ``out`` (.ssp).

    ``paths``: component -> .fmu to use instead of building; ``fmu_dir``: build cache for the
    built-in FMUs (as ``frb-cosim run --fmu-dir``). Returns the path written.
    """
    from orchestrator.cosim.master import resolve_fmu_paths

    definition = system if isinstance(system, SystemDefinition) else load_system_file(system)
    out = Path(out)
    if out.suffix.lower() != ".ssp":
        raise ValueError(f"the SSP file name must end in .ssp, got {out}")
    if paths is None:
        paths = resolve_fmu_paths(definition, fmu_dir)
    infos = {n: read_fmu_info(paths[n]) for n in definition.components}
    conns = _exported_connections(definition)

    # one archive entry per distinct FMU file
    sources, used_names = {}, set()
    for n in definition.components:
        p = Path(paths[n]).resolve()
        if p in sources:
            continue
        base = infos[n].model_identifier
        entry, k = f"resources/{base}.fmu", 1
        while entry in used_names:
            k += 1
            entry = f"resources/{base}_{k}.fmu"
        used_names.add(entry)
        sources[p] = entry

    # connectors: connection ends first, then recorded outputs
    connectors = {n: [] for n in definition.components}

    def add_connector(comp, var, where):
        v = infos[comp].variables.get(var)
        if v is None:
            raise ValueError(f"{where}: FMU {infos[comp].path.name} of component {comp!r} has no "
                             f"variable {var!r}")
        if var not in [x.name for x in connectors[comp]]:
            connectors[comp].append(v)

    for c in conns:
        where = f"connection {c.src} -> {c.dst}"
        add_connector(c.src_component, c.src_variable, where)
        add_connector(c.dst_component, c.dst_variable, where)
    for comp, names in _recorded_outputs(definition, infos).items():
        for var in names:
            add_connector(comp, var, "[output] channels")

    units_used = {}

    def note_unit(comp, unit):
        if unit and unit not in units_used and unit in infos[comp].units:
            units_used[unit] = infos[comp].units[unit]

    # parameter sets
    ssv_files = {}
    for n in definition.components:
        params = []
        where = f"[components.{n}.parameters]"
        for pname, value in exported_parameters(definition, n).items():
            v = infos[n].variables.get(pname)
            if v is None:
                raise ValueError(f"{where}: FMU {infos[n].path.name} has no variable {pname!r}")
            tag, text = _typed_value(pname, value, v, where)
            unit = v.unit if tag == "Real" else None
            note_unit(n, unit)
            params.append((pname, tag, text, unit))
        if params:
            ssv_files[n] = (f"resources/{n}.ssv", _ssv_document(n, params, infos[n].units))

    # the SSD
    name = definition.path.stem if definition.path else "system"
    root = ET.Element(_q("ssd", "SystemStructureDescription"), {"version": "1.0", "name": name})
    if definition.title:
        root.set("description", definition.title)
    root.set("generationTool", "frb-cosim ssp-export")
    system_el = ET.SubElement(root, _q("ssd", "System"), {"name": name})
    elements = ET.SubElement(system_el, _q("ssd", "Elements"))
    for n, spec in definition.components.items():
        comp = ET.SubElement(elements, _q("ssd", "Component"),
                             {"name": n, "type": FMU_TYPE, "source": sources[Path(paths[n]).resolve()]})
        if connectors[n]:
            cs = ET.SubElement(comp, _q("ssd", "Connectors"))
            for v in connectors[n]:
                kind = v.causality if v.causality in ("input", "output", "parameter", "calculatedParameter") \
                    else "output"
                el = ET.SubElement(cs, _q("ssd", "Connector"), {"name": v.name, "kind": kind})
                attrs = {}
                if v.type == "Real" and v.unit:
                    attrs["unit"] = v.unit
                    note_unit(n, v.unit)
                ET.SubElement(el, _q("ssc", v.type if v.type != "Enumeration" else "Integer"), attrs)
        if n in ssv_files:
            pb = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
            ET.SubElement(pb, _q("ssd", "ParameterBinding"), {"type": SSV_TYPE, "source": ssv_files[n][0]})
    if conns:
        ce = ET.SubElement(system_el, _q("ssd", "Connections"))
        for c in conns:
            ET.SubElement(ce, _q("ssd", "Connection"), {
                "startElement": c.src_component, "startConnector": c.src_variable,
                "endElement": c.dst_component, "endConnector": c.dst_variable})
    if units_used:
        ue = ET.SubElement(root, _q("ssd", "Units"))
        for u, d in units_used.items():
            _unit_element(ue, u, d)
    sim = definition.simulation
    de = ET.SubElement(root, _q("ssd", "DefaultExperiment"),
                       {"startTime": _fmt(sim.start_time), "stopTime": _fmt(sim.stop_time)})
    an = ET.SubElement(ET.SubElement(de, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                       {"type": OSP_ANNOTATION})
    alg = ET.SubElement(an, _q("osp", "Algorithm"))
    ET.SubElement(alg, _q("osp", "FixedStepAlgorithm"), {"baseStepSize": _fmt(sim.macro_step)})
    # frb-cosim annotation: what SSP 1.0 cannot say
    top = ET.SubElement(ET.SubElement(root, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                        {"type": FRB_ANNOTATION})
    info = ET.SubElement(top, _q("frb", "System"), {"title": definition.title})
    ET.SubElement(info, _q("frb", "Simulation"), {k: _fmt(v) for k, v in dataclasses.asdict(sim).items()})
    for n, spec in definition.components.items():
        attrs = {"name": n}
        if spec.builtin:
            attrs["builtin"] = spec.fmu
        for key in ("station", "rotor", "housing"):
            if getattr(spec, key) is not None:
                attrs[key] = getattr(spec, key)
        ET.SubElement(info, _q("frb", "Component"), attrs)
    tables = ET.SubElement(info, _q("frb", "Tables"))
    tables.text = toml_text(_raw_tables(definition))

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", _pretty(root))
        for src, entry in sources.items():
            z.write(src, entry)
        for entry, data in ssv_files.values():
            z.writestr(entry, data)
    os.replace(tmp, out)
    return out
