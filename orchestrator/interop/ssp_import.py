"""Reading an SSP 1.0 archive (``read_ssp``) and importing it as a system file (``import_ssp``,
``frb-cosim ssp-import``); the export is in :mod:`.ssp`."""
from __future__ import annotations

import json
import math
import os
import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from xml.etree import ElementTree as ET

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore

from orchestrator.cosim.system_file import load_system_text

from orchestrator.interop.ssp import FMU_TYPE, FRB_ANNOTATION, NS, SSV_TYPE, _q, system_value, toml_text


# ============================================================================= reading an SSP/SSD

@dataclass
class SspComponent:
    name: str
    source: str                    # as written in the SSD
    parameters: dict = field(default_factory=dict)
    builtin: str | None = None     # from the frb-cosim annotation
    station: str | None = None
    rotor: str | None = None
    housing: str | None = None


@dataclass
class SspSystem:
    name: str
    title: str
    components: dict
    connections: list              # (start element, start connector, end element, end connector)
    start_time: float | None
    stop_time: float | None
    macro_step: float | None
    output_interval: float | None
    tables: dict                   # [master], [output] from the frb-cosim annotation
    source_path: Path
    archive: bool


class _Source:
    """Files of an .ssp archive or next to a plain .ssd."""

    def __init__(self, path: Path):
        self.path = path
        self.archive = zipfile.is_zipfile(path)
        if self.archive:
            self.zip = zipfile.ZipFile(path)
            self.names = set(self.zip.namelist())
        elif path.suffix.lower() != ".ssd":
            raise ValueError(f"{path} is neither an SSP archive (zip) nor an .ssd file")

    def ssd(self) -> bytes:
        if self.archive:
            if "SystemStructure.ssd" not in self.names:
                raise ValueError(f"{self.path}: the archive has no SystemStructure.ssd")
            return self.zip.read("SystemStructure.ssd")
        return self.path.read_bytes()

    def read(self, rel: str, where: str) -> bytes:
        rel = _relative(rel, where)
        if self.archive:
            if rel not in self.names:
                raise ValueError(f"{where}: {rel} is not in {self.path.name}")
            return self.zip.read(rel)
        p = self.path.parent / rel
        if not p.is_file():
            raise ValueError(f"{where}: file {p} not found")
        return p.read_bytes()


def _relative(uri: str, where: str) -> str:
    if uri.startswith("file:"):
        uri = uri[5:].lstrip("/") if not uri.startswith("file:///") else uri[7:]
    if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", uri) or uri.startswith("/"):
        raise ValueError(f"{where}: only relative sources are supported, got {uri!r}")
    p = PurePosixPath(uri)
    if ".." in p.parts:
        raise ValueError(f"{where}: source {uri!r} leaves the archive")
    return p.as_posix()


def _units_of(root) -> dict:
    out = {}
    for u in root.findall("ssc:Unit", NS) + root.findall("ssv:Units/ssc:Unit", NS) + \
            root.findall("ssd:Units/ssc:Unit", NS):
        b = u.find("ssc:BaseUnit", NS)
        fac = float(b.get("factor", "1")) if b is not None else 1.0
        off = float(b.get("offset", "0")) if b is not None else 0.0
        out[u.get("name")] = (fac, off)
    return out


def _parameter_set(ps, units: dict, where: str) -> dict:
    """name -> Python value of an ssv:ParameterSet element (Real converted to SI by its unit)."""
    units = dict(units, **_units_of(ps))
    out = {}
    for p in ps.findall("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        typed = next(iter(p), None)
        if name is None or typed is None:
            raise ValueError(f"{where}: a Parameter without name or value")
        tag = typed.tag.split("}", 1)[-1]
        text = typed.get("value")
        pw = f"{where}: parameter {name!r}"
        try:
            if tag == "Real":
                v = float(text)
                unit = typed.get("unit")
                if unit in units:
                    fac, off = units[unit]
                    v = fac * v + off
                if not math.isfinite(v):
                    raise ValueError
            elif tag in ("Integer", "Enumeration"):
                v = int(text)
            elif tag == "Boolean":
                if text not in ("true", "false", "1", "0"):
                    raise ValueError
                v = text in ("true", "1")
            elif tag == "String":
                if text is None:
                    raise ValueError
                v = text
            else:
                raise ValueError(f"{pw}: type {tag} is not supported")
        except (TypeError, ValueError) as exc:
            if str(exc).startswith(pw):
                raise
            raise ValueError(f"{pw}: invalid {tag} value {text!r}") from None
        out[name] = v
    return out


def _bindings(element, src: _Source, units: dict, where: str) -> dict:
    """All parameters of an element's ParameterBindings (later bindings win), prefix applied."""
    out = {}
    for i, b in enumerate(element.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS), 1):
        bw = f"{where} ParameterBinding #{i}"
        if b.find("ssd:ParameterMapping", NS) is not None:
            raise ValueError(f"{bw}: ParameterMapping is not supported")
        btype = b.get("type", SSV_TYPE)
        if btype != SSV_TYPE:
            raise ValueError(f"{bw}: parameter source type {btype!r} is not supported (only {SSV_TYPE})")
        prefix = b.get("prefix", "")
        sets = []
        if b.get("source"):
            if b.get("sourceBase", "SSD") != "SSD":
                raise ValueError(f"{bw}: sourceBase {b.get('sourceBase')!r} is not supported")
            try:
                root = ET.fromstring(src.read(b.get("source"), bw))
            except ET.ParseError as exc:
                raise ValueError(f"{bw}: {b.get('source')} is not valid XML: {exc}") from None
            sets.append((root, f"{bw} ({b.get('source')})"))
        for ps in b.findall("ssd:ParameterValues/ssv:ParameterSet", NS):
            sets.append((ps, bw))
        for ps, w in sets:
            for k, v in _parameter_set(ps, units, w).items():
                out[prefix + k] = v
    return out


def read_ssp(path) -> SspSystem:
    """Parse an .ssp archive or .ssd file into an :class:`SspSystem` (flat systems only)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"SSP file {path} not found")
    src = _Source(path)
    try:
        root = ET.fromstring(src.ssd())
    except ET.ParseError as exc:
        raise ValueError(f"{path}: SystemStructure.ssd is not valid XML: {exc}") from None
    if root.tag != _q("ssd", "SystemStructureDescription"):
        raise ValueError(f"{path}: not an SSP 1.0 SystemStructureDescription (root {root.tag})")
    system = root.find("ssd:System", NS)
    if system is None:
        raise ValueError(f"{path}: the SSD has no System")
    sname = system.get("name", "system")
    units = _units_of(root)
    if system.find("ssd:Elements/ssd:System", NS) is not None:
        raise ValueError(f"{path}: nested systems (ssd:System inside {sname!r}) are not supported; "
                         f"flatten the system first")
    comps = {}
    for c in system.findall("ssd:Elements/ssd:Component", NS):
        name = c.get("name")
        where = f"{path.name}: component {name!r}"
        ctype = c.get("type", FMU_TYPE)
        if ctype != FMU_TYPE:
            raise ValueError(f"{where}: type {ctype!r} is not supported (only FMUs, {FMU_TYPE})")
        if not c.get("source"):
            raise ValueError(f"{where}: no source")
        comps[name] = SspComponent(name, c.get("source"), _bindings(c, src, units, where))
    if not comps:
        raise ValueError(f"{path}: the system {sname!r} has no components")
    # system-level bindings address '<component>.<variable>'
    for k, v in _bindings(system, src, units, f"{path.name}: system {sname!r}").items():
        comp, _, var = k.partition(".")
        if comp not in comps or not var:
            raise ValueError(f"{path.name}: system parameter {k!r} does not name a component's variable "
                             f"(components: {', '.join(comps)})")
        comps[comp].parameters[var] = v  # system level takes precedence
    conns = []
    for i, c in enumerate(system.findall("ssd:Connections/ssd:Connection", NS), 1):
        se, sc, ee, ec = (c.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector"))
        where = f"{path.name}: connection #{i} ({se}.{sc} -> {ee}.{ec})"
        if se is None or ee is None:
            raise ValueError(f"{where}: connections to the system's own connectors are not supported")
        for e in (se, ee):
            if e not in comps:
                raise ValueError(f"{where}: {e!r} is not a component")
        for t in c:
            tag = t.tag.split("}", 1)[-1]
            if tag == "LinearTransformation":
                if float(t.get("factor", "1")) != 1.0 or float(t.get("offset", "0")) != 0.0:
                    raise ValueError(f"{where}: a LinearTransformation other than identity is not supported")
            elif tag.endswith("Transformation"):
                raise ValueError(f"{where}: {tag} is not supported")
        conns.append((se, sc, ee, ec))
    start = stop = step = None
    de = root.find("ssd:DefaultExperiment", NS)
    if de is not None:
        start = float(de.get("startTime")) if de.get("startTime") else None
        stop = float(de.get("stopTime")) if de.get("stopTime") else None
        fsa = de.find("ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS)
        if fsa is not None and fsa.get("baseStepSize"):
            step = float(fsa.get("baseStepSize"))
    title, out_iv, tables = root.get("description", ""), None, {}
    for an in root.findall("ssd:Annotations/ssc:Annotation", NS):
        if an.get("type") != FRB_ANNOTATION:
            continue
        info = an.find("frb:System", NS)
        if info is None:
            continue
        title = info.get("title", title)
        s = info.find("frb:Simulation", NS)
        if s is not None:
            step = float(s.get("macro_step")) if s.get("macro_step") else step
            out_iv = float(s.get("output_interval")) if s.get("output_interval") else None
            start = start if start is not None else float(s.get("start_time", "0"))
            stop = stop if stop is not None else float(s.get("stop_time", "0")) or None
        for fc in info.findall("frb:Component", NS):
            c = comps.get(fc.get("name"))
            if c is not None:
                c.builtin = fc.get("builtin")
                c.station, c.rotor, c.housing = fc.get("station"), fc.get("rotor"), fc.get("housing")
        t = info.find("frb:Tables", NS)
        if t is not None and (t.text or "").strip():
            try:
                tables = tomllib.loads(t.text)
            except tomllib.TOMLDecodeError as exc:
                raise ValueError(f"{path.name}: the frb-cosim annotation's tables are not TOML: {exc}") from None
    return SspSystem(sname, title, comps, conns, start, stop, step, out_iv, tables, path, src.archive)


# ============================================================================= import

def _component_toml(name, fmu, params, station, rotor, housing) -> list:
    lines = [f"[components.{name}]", f"fmu = {system_value(fmu)}"]
    for key, val in (("station", station), ("rotor", rotor), ("housing", housing)):
        if val is not None:
            lines.append(f"{key} = {system_value(val)}")
    if params:
        lines.append(f"[components.{name}.parameters]")
        # quoted keys: FMU names are flat (a bare dotted key would do too, but not for every name)
        lines += [f"{json.dumps(k)} = {system_value(v)}" for k, v in params.items()]
    lines.append("")
    return lines


def _relpath(p: Path, base: Path) -> str:
    try:
        return Path(os.path.relpath(p, base)).as_posix()
    except ValueError:  # another drive (Windows)
        return p.as_posix()


def _system_file_names(names) -> dict:
    """SSP element name -> a component name the system file accepts (letters, digits,
    underscore; unique)."""
    out, used = {}, set()
    for n in names:
        base = re.sub(r"[^A-Za-z0-9_]", "_", n) or "component"
        if not re.match(r"^[A-Za-z_]", base):
            base = "c_" + base
        cand, k = base, 1
        while cand in used:
            k += 1
            cand = f"{base}_{k}"
        used.add(cand)
        out[n] = cand
    return out


def _safe_file_part(name: str) -> str:
    """``name`` as one harmless file name part: letters, digits, ``.``, ``-`` and ``_`` only, no
    leading dot (an SSD's component name may be ``../../x`` or an absolute path)."""
    part = re.sub(r"\.{2,}", "_", re.sub(r"[^A-Za-z0-9._-]+", "_", name)).lstrip(".") or "component"
    return part[:100]


def _fmu_destination(target: Path, component: str, file_name: str, data: bytes) -> Path:
    """Where an FMU of the archive goes inside ``target``: its own file name, or, if a different
    FMU of that name is there already, ``<component>_<name>`` (the component name sanitized),
    numbered if needed. The result is always a file directly inside ``target``."""
    base = _safe_file_part(file_name)
    candidates = [base, f"{_safe_file_part(component)}_{base}"]
    candidates += [f"{_safe_file_part(component)}_{k}_{base}" for k in range(2, 1000)]
    for name in candidates:
        dst = target / name
        if dst.resolve().parent != target or dst.is_symlink():
            continue
        if not dst.exists() or (dst.is_file() and dst.read_bytes() == data):
            return dst
    raise ValueError(f"component {component!r}: no free file name for {file_name} in {target}")


def import_ssp(path, out, *, fmu_dir=None) -> Path:
    """Write the system of an .ssp/.ssd as the system file ``out`` (TOML); returns ``out``.

    FMUs inside an archive are extracted to ``fmu_dir`` (default ``<out stem>_fmus/`` next to
    ``out``); those of a plain .ssd are referenced where they are. The written file is checked by
    loading it with :func:`orchestrator.cosim.system_file.load_system_text`.
    """
    ssp = read_ssp(path)
    rename = _system_file_names(ssp.components)
    out = Path(out)
    if out.suffix.lower() != ".toml":
        raise ValueError(f"the system file name must end in .toml, got {out}")
    out_dir = out.resolve().parent
    out_dir.mkdir(parents=True, exist_ok=True)
    # FMU files
    src = _Source(ssp.source_path)
    fmu_paths = {}
    if ssp.archive:
        target = Path(fmu_dir) if fmu_dir is not None else out_dir / f"{out.stem}_fmus"
        target.mkdir(parents=True, exist_ok=True)
        target_real = target.resolve()
        extracted = {}
        for c in ssp.components.values():
            rel = _relative(c.source, f"component {c.name!r}")
            if rel not in extracted:
                data = src.read(rel, f"component {c.name!r}")
                dst = _fmu_destination(target_real, c.name, PurePosixPath(rel).name, data)
                dst.write_bytes(data)
                extracted[rel] = dst.resolve()
            fmu_paths[c.name] = extracted[rel]
    else:
        for c in ssp.components.values():
            p = (ssp.source_path.resolve().parent / _relative(c.source, f"component {c.name!r}")).resolve()
            if not p.is_file():
                raise ValueError(f"component {c.name!r}: FMU {p} not found")
            fmu_paths[c.name] = p
    for n, p in fmu_paths.items():
        if not str(p).endswith(".fmu"):
            raise ValueError(f"component {n!r}: source {p.name} does not end in .fmu")

    sim_keys = {"start_time": ssp.start_time, "stop_time": ssp.stop_time, "macro_step": ssp.macro_step,
                "output_interval": ssp.output_interval}
    sim = {k: v for k, v in sim_keys.items() if v is not None}
    tables = dict(ssp.tables)
    if "master" not in tables:
        # SSP 1.0 says nothing about the algorithm; the SSP runners known here (fmpy.ssp,
        # libcosim's fixed-step algorithm) step every FMU from the outputs at the step start
        tables["master"] = {"algorithm": "jacobi"}

    def render(with_stations: bool, explicit: list) -> str:
        lines = []
        if ssp.title:
            lines.append(f"title = {system_value(ssp.title)}")
        lines.append(f"# imported from {ssp.source_path.name} by frb-cosim ssp-import")
        if ssp.macro_step is None:
            lines.append("# the SSP gives no macro step: [simulation] macro_step is the default")
        for n, m in rename.items():
            if n != m:
                lines.append(f"# SSP component {n!r} is component {m!r} here")
        lines.append("")
        for c in ssp.components.values():
            st = c.station if with_stations else None
            rotor = rename.get(c.rotor, c.rotor) if st else None
            housing = rename.get(c.housing, c.housing) if with_stations and c.housing else None
            lines += _component_toml(rename[c.name], _relpath(fmu_paths[c.name], out_dir), c.parameters,
                                     st, rotor, housing)
        for se, sc, ee, ec in explicit:
            lines += ["[[connection]]", f"from = {system_value(rename[se] + '.' + sc)}",
                      f"to = {system_value(rename[ee] + '.' + ec)}", ""]
        lines.append(toml_text({"simulation": sim}))
        lines.append(toml_text(tables))
        return "\n".join(lines)

    all_conns = list(ssp.connections)
    text = None
    if any(c.station or c.housing for c in ssp.components.values()):
        # let the auto-wiring recreate what it can; keep the rest explicit
        trial = load_system_text(render(True, []), name=str(out), base_dir=out_dir)
        auto = {(c.src_component, c.src_variable, c.dst_component, c.dst_variable)
                for c in trial.connections if trial.master.linear_implicit or c.kind != "linearization"}
        given = {(rename[a], b, rename[c], d) for a, b, c, d in all_conns}
        if auto <= given:
            text = render(True, [c for c in all_conns if (rename[c[0]], c[1], rename[c[2]], c[3]) not in auto])
    if text is None:
        text = render(False, all_conns)
    load_system_text(text, name=str(out), base_dir=out_dir)  # what we write must load
    out.write_text(text, encoding="utf-8")
    return out


# ============================================================================= fmpy.ssp helper

def fmpy_parameter_set(path):
    """The bindings of an .ssp as the ``parameter_set`` of ``fmpy.ssp.simulation.simulate_ssp``.

    fmpy 0.3's SSP runner does not apply the SSD's ParameterBindings itself and sets Real, Integer
    and Boolean values only (a Boolean from an SSV string would always come out true); this gives
    it names ``<component>.<variable>`` with Python values. A String parameter is an error naming
    it (fmpy.ssp cannot set it), and so is a component name that starts another one (fmpy.ssp
    assigns parameters by name prefix).
    """
    from fmpy.ssp.ssd import Parameter, ParameterSet

    ssp = read_ssp(path)
    names = list(ssp.components)
    for a in names:
        for b in names:
            if a != b and b.startswith(a):
                raise ValueError(f"components {a!r} and {b!r}: fmpy.ssp matches parameters to components "
                                 f"by name prefix and would give {b!r}'s parameters to {a!r}; rename one")
    ps = ParameterSet(name="bindings")
    for c in ssp.components.values():
        for k, v in c.parameters.items():
            if isinstance(v, str):
                raise ValueError(f"parameter {c.name}.{k} = {v!r} is a String, which fmpy.ssp cannot set")
            t = "Boolean" if isinstance(v, bool) else "Integer" if isinstance(v, int) else "Real"
            ps.parameters.append(Parameter(name=f"{c.name}.{k}", type=t, value=float(v) if t != "Integer" else v))
    return ps
