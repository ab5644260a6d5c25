"""Rotor definition file (TOML): parsing and validation into dataclasses.

The format is documented in docs/rotor_file.md.  All values are SI except the
unbalance (magnitude in g mm, phase in degrees, as usually quoted; see
:class:`Unbalance` for the conversion).  Node indices are 0-based into
``shaft.nodes``.  Every error is a :class:`ValueError` that names the table
and key, e.g. ``unknown key 'mas' in [[disk]] #1``.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as _toml  # type: ignore[no-redef]

#: Path of the default turbocharger rotor shipped with the package.
DEFAULT_ROTOR_FILE = str(Path(__file__).resolve().parent / "data" / "default_turbocharger.toml")


@dataclass(frozen=True)
class Material:
    name: str
    E: float  # Young's modulus, Pa
    G: float  # shear modulus, Pa
    rho: float  # density, kg/m^3 (0 allowed: massless shaft)


@dataclass(frozen=True)
class Shaft:
    nodes: tuple[float, ...]  # axial positions, m, strictly increasing
    outer_diameter: tuple[float, ...]  # per element, m
    inner_diameter: tuple[float, ...]  # per element, m
    material: tuple[str, ...]  # per element

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    @property
    def n_elements(self) -> int:
        return len(self.nodes) - 1


@dataclass(frozen=True)
class Disk:
    name: str
    node: int
    mass: float  # kg
    Ip: float  # polar moment of inertia, kg m^2
    Id: float  # diametral (transverse) moment of inertia, kg m^2


@dataclass(frozen=True)
class LinearCoefficients:
    """2x2 stiffness [N/m] and damping [N s/m]; force on the rotor is -K q - C qd."""

    kxx: float = 0.0
    kxy: float = 0.0
    kyx: float = 0.0
    kyy: float = 0.0
    cxx: float = 0.0
    cxy: float = 0.0
    cyx: float = 0.0
    cyy: float = 0.0

    def k_matrix(self):
        return ((self.kxx, self.kxy), (self.kyx, self.kyy))

    def c_matrix(self):
        return ((self.cxx, self.cxy), (self.cyx, self.cyy))


@dataclass(frozen=True)
class Bearing(LinearCoefficients):
    """A bearing station (FMU interface); coefficients are for linear analysis only."""

    name: str = ""
    node: int = 0


@dataclass(frozen=True)
class Support(LinearCoefficients):
    """A linear spring/damper to ground that is always part of the rotor model."""

    name: str = ""
    node: int = 0


@dataclass(frozen=True)
class PointMass:
    node: int
    mass: float  # kg, acts on x and y only


@dataclass(frozen=True)
class Unbalance:
    node: int
    magnitude: float  # g mm (as in the file)
    phase: float  # deg

    @property
    def me_kg_m(self) -> float:
        """Unbalance m*e in kg m (1 g mm = 1e-6 kg m)."""
        return self.magnitude * 1e-6

    @property
    def phase_rad(self) -> float:
        return math.radians(self.phase)


@dataclass(frozen=True)
class Probe:
    name: str
    node: int


@dataclass(frozen=True)
class Damping:
    type: str = "none"  # "none", "rayleigh" or "modal"
    alpha: float = 0.0  # 1/s, Rayleigh C = alpha M + beta K
    beta: float = 0.0  # s
    ratio: float = 0.0  # modal damping ratio of the free-free elastic modes


@dataclass(frozen=True)
class Gravity:
    vector: tuple[float, float] = (0.0, 0.0)  # (gx, gy), m/s^2

    @property
    def enabled(self) -> bool:
        return self.vector != (0.0, 0.0)


@dataclass(frozen=True)
class Speed:
    """Run-up profile: hold start_speed until start_time, ramp at constant
    acceleration to end_speed, hold end_speed.  Speeds rad/s, times s."""

    start_speed: float = 0.0
    end_speed: float = 0.0
    ramp_time: float = 0.0
    start_time: float = 0.0

    @property
    def acceleration(self) -> float:
        if self.ramp_time == 0.0:
            return 0.0
        return (self.end_speed - self.start_speed) / self.ramp_time


@dataclass(frozen=True)
class RotorDefinition:
    materials: dict
    shaft: Shaft
    disks: tuple[Disk, ...] = ()
    bearings: tuple[Bearing, ...] = ()
    supports: tuple[Support, ...] = ()
    point_masses: tuple[PointMass, ...] = ()
    unbalances: tuple[Unbalance, ...] = ()
    probes: tuple[Probe, ...] = ()
    damping: Damping = field(default_factory=Damping)
    gravity: Gravity = field(default_factory=Gravity)
    speed: Speed = field(default_factory=Speed)
    title: str = ""
    source: str = "<text>"

    @property
    def station_names(self) -> list[str]:
        return [b.name for b in self.bearings]

    @property
    def probe_names(self) -> list[str]:
        return [p.name for p in self.probes]


# ----------------------------------------------------------------------------- parsing helpers

_TOP_KEYS = {
    "title", "materials", "shaft", "disk", "bearing", "support", "point_mass",
    "unbalance", "probe", "damping", "gravity", "speed",
}
_COEFF_KEYS = ("kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy")


def _check_keys(table: dict, allowed, where: str, required=()):
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table")
    for key in table:
        if key not in allowed:
            raise ValueError(f"unknown key '{key}' in {where}")
    for key in required:
        if key not in table:
            raise ValueError(f"missing key '{key}' in {where}")


def _number(value, where: str, *, positive=False, nonneg=False, allow_inf=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where} must be a number, got {value!r}")
    x = float(value)
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise ValueError(f"{where} must be finite, got {value!r}")
    if positive and not x > 0.0:
        raise ValueError(f"{where} must be > 0, got {value!r}")
    if nonneg and not x >= 0.0:
        raise ValueError(f"{where} must be >= 0, got {value!r}")
    return x


def _string(value, where: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ValueError(f"{where} must be a non-empty string, got {value!r}")
    return value


def _node(value, where: str, n_nodes: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{where} must be an integer node index, got {value!r}")
    if not 0 <= value < n_nodes:
        raise ValueError(f"{where} = {value} is out of range: nodes are 0..{n_nodes - 1} (0-based)")
    return value


def _array_table(doc, key):
    items = doc.get(key, [])
    if isinstance(items, dict):
        raise ValueError(f"'{key}' must be an array of tables: write [[{key}]], not [{key}]")
    if not isinstance(items, list):
        raise ValueError(f"'{key}' must be an array of tables [[{key}]]")
    return items


def _per_element(value, where: str, n_el: int, **kw) -> tuple[float, ...]:
    if isinstance(value, list):
        if len(value) != n_el:
            raise ValueError(f"{where} has {len(value)} entries, expected one per element ({n_el})")
        return tuple(_number(v, f"{where}[{i}]", **kw) for i, v in enumerate(value))
    return tuple([_number(value, where, **kw)] * n_el)


def _coefficients(t: dict, where: str) -> dict:
    return {k: _number(t[k], f"{where} {k}") for k in _COEFF_KEYS if k in t}


def _unique(names, what):
    seen = set()
    for n in names:
        if n in seen:
            raise ValueError(f"duplicate {what} name '{n}'")
        seen.add(n)


# ----------------------------------------------------------------------------- main entry points

def load_rotor_text(text: str, source: str = "<text>") -> RotorDefinition:
    """Parse and validate a rotor definition given as TOML text."""
    try:
        doc = _toml.loads(text)
    except _toml.TOMLDecodeError as exc:
        raise ValueError(f"{source}: invalid TOML: {exc}") from None
    try:
        return _build(doc, source)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def load_rotor_file(path) -> RotorDefinition:
    """Read, parse and validate a rotor definition file (TOML)."""
    p = Path(os.fspath(path))
    if not p.is_file():
        raise ValueError(f"rotor file not found: {p}")
    return load_rotor_text(read_utf8(p, "rotor file"), source=str(p))


def read_utf8(path, what: str = "file") -> str:
    """The text of ``path``; a file that is not UTF-8 or cannot be read is a one-line ValueError
    naming it (a bare UnicodeDecodeError does not say which file)."""
    p = Path(os.fspath(path))
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ValueError(f"{what} {p}: cannot be read: {exc.strerror or exc}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{what} {p}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); "
                         f"save it as UTF-8") from None


def _build(doc: dict, source: str) -> RotorDefinition:
    for key in doc:
        if key not in _TOP_KEYS:
            raise ValueError(f"unknown top-level key or table '{key}'")
    title = doc.get("title", "")
    if not isinstance(title, str):
        raise ValueError("title must be a string")
    materials = _materials(doc)
    shaft = _shaft(doc, materials)
    nn = len(shaft.nodes)
    return RotorDefinition(
        materials=materials, shaft=shaft, disks=_disks(doc, nn), bearings=_bearings(doc, nn),
        supports=_supports(doc, nn), point_masses=_point_masses(doc, nn), unbalances=_unbalances(doc, nn),
        probes=_probes(doc, nn), damping=_damping(doc), gravity=_gravity(doc), speed=_speed(doc), title=title,
        source=source,
    )


def _materials(doc):
    """``[materials.NAME]``: E, G [Pa], rho [kg/m^3] of each material."""
    mats_doc = doc.get("materials")
    if not isinstance(mats_doc, dict) or not mats_doc:
        raise ValueError("missing [materials.NAME] table (at least one material)")
    materials = {}
    for name, t in mats_doc.items():
        where = f"[materials.{name}]"
        _check_keys(t, {"E", "G", "rho"}, where, required=("E", "G", "rho"))
        materials[name] = Material(
            name=name,
            E=_number(t["E"], f"{where} E", positive=True),
            G=_number(t["G"], f"{where} G", positive=True, allow_inf=True),
            rho=_number(t["rho"], f"{where} rho", nonneg=True),
        )
    return materials


def _shaft(doc, materials):
    """``[shaft]``: node positions [m], per-element diameters [m] and materials."""
    sh = doc.get("shaft")
    if sh is None:
        raise ValueError("missing [shaft] table")
    _check_keys(sh, {"nodes", "outer_diameter", "inner_diameter", "material"}, "[shaft]",
                required=("nodes", "outer_diameter", "material"))
    nodes_raw = sh["nodes"]
    if not isinstance(nodes_raw, list) or len(nodes_raw) < 2:
        raise ValueError("[shaft] nodes must be a list of at least 2 axial positions (m)")
    nodes = tuple(_number(v, f"[shaft] nodes[{i}]") for i, v in enumerate(nodes_raw))
    for i in range(len(nodes) - 1):
        if not nodes[i + 1] > nodes[i]:
            raise ValueError(f"[shaft] nodes must be strictly increasing: nodes[{i + 1}] = {nodes[i + 1]} "
                             f"<= nodes[{i}] = {nodes[i]}")
    n_el = len(nodes) - 1
    od = _per_element(sh["outer_diameter"], "[shaft] outer_diameter", n_el, positive=True)
    idia = _per_element(sh.get("inner_diameter", 0.0), "[shaft] inner_diameter", n_el, nonneg=True)
    for i, (o, d) in enumerate(zip(od, idia)):
        if not d < o:
            raise ValueError(f"[shaft] inner_diameter[{i}] = {d} must be smaller than outer_diameter[{i}] = {o}")
    mat = sh["material"]
    if isinstance(mat, list):
        if len(mat) != n_el:
            raise ValueError(f"[shaft] material has {len(mat)} entries, expected one per element ({n_el})")
        mats = tuple(_string(m, f"[shaft] material[{i}]") for i, m in enumerate(mat))
    else:
        mats = (_string(mat, "[shaft] material"),) * n_el
    for i, m in enumerate(mats):
        if m not in materials:
            raise ValueError(f"[shaft] material[{i}] = '{m}' is not defined in [materials]")
    shaft = Shaft(nodes, od, idia, mats)
    return shaft


def _disks(doc, nn):
    """``[[disk]]``: rigid wheels (mass [kg], Ip, Id [kg m^2]) at nodes."""
    disks = []
    for i, t in enumerate(_array_table(doc, "disk")):
        w = f"[[disk]] #{i + 1}"
        _check_keys(t, {"name", "node", "mass", "Ip", "Id"}, w, required=("node", "mass", "Ip", "Id"))
        disks.append(Disk(
            name=_string(t.get("name", f"disk{i + 1}"), f"{w} name"),
            node=_node(t["node"], f"{w} node", nn),
            mass=_number(t["mass"], f"{w} mass", nonneg=True),
            Ip=_number(t["Ip"], f"{w} Ip", nonneg=True),
            Id=_number(t["Id"], f"{w} Id", nonneg=True),
        ))
    _unique([d.name for d in disks], "disk")
    return tuple(disks)


def _bearings(doc, nn):
    """``[[bearing]]``: named bearing stations with linear coefficients."""
    bearings = []
    for i, t in enumerate(_array_table(doc, "bearing")):
        w = f"[[bearing]] #{i + 1}"
        _check_keys(t, {"name", "node", *_COEFF_KEYS}, w, required=("name", "node"))
        name = _string(t["name"], f"{w} name")
        if not all(c.isalnum() or c == "_" for c in name):
            raise ValueError(f"{w} name '{name}' may only contain letters, digits and '_'")
        bearings.append(Bearing(name=name, node=_node(t["node"], f"{w} node", nn), **_coefficients(t, w)))
    _unique([b.name for b in bearings], "bearing")
    _unique([b.node for b in bearings], "bearing node")
    return tuple(bearings)


def _supports(doc, nn):
    """``[[support]]``: linear supports at nodes."""
    supports = []
    for i, t in enumerate(_array_table(doc, "support")):
        w = f"[[support]] #{i + 1}"
        _check_keys(t, {"name", "node", *_COEFF_KEYS}, w, required=("node",))
        supports.append(Support(name=_string(t.get("name", f"support{i + 1}"), f"{w} name"),
                                node=_node(t["node"], f"{w} node", nn), **_coefficients(t, w)))
    return tuple(supports)


def _point_masses(doc, nn):
    """``[[point_mass]]``: lumped masses [kg] at nodes."""
    pms = []
    for i, t in enumerate(_array_table(doc, "point_mass")):
        w = f"[[point_mass]] #{i + 1}"
        _check_keys(t, {"node", "mass"}, w, required=("node", "mass"))
        pms.append(PointMass(node=_node(t["node"], f"{w} node", nn), mass=_number(t["mass"], f"{w} mass", positive=True)))
    return tuple(pms)


def _unbalances(doc, nn):
    """``[[unbalance]]``: magnitude [kg m] and phase [rad] at nodes."""
    unbs = []
    for i, t in enumerate(_array_table(doc, "unbalance")):
        w = f"[[unbalance]] #{i + 1}"
        _check_keys(t, {"node", "magnitude", "phase"}, w, required=("node", "magnitude"))
        unbs.append(Unbalance(node=_node(t["node"], f"{w} node", nn),
                              magnitude=_number(t["magnitude"], f"{w} magnitude", nonneg=True),
                              phase=_number(t.get("phase", 0.0), f"{w} phase")))
    return tuple(unbs)


def _probes(doc, nn):
    """``[[probe]]``: named output points at nodes."""
    probes = []
    for i, t in enumerate(_array_table(doc, "probe")):
        w = f"[[probe]] #{i + 1}"
        _check_keys(t, {"name", "node"}, w, required=("name", "node"))
        name = _string(t["name"], f"{w} name")
        if not all(c.isalnum() or c == "_" for c in name):
            raise ValueError(f"{w} name '{name}' may only contain letters, digits and '_'")
        probes.append(Probe(name=name, node=_node(t["node"], f"{w} node", nn)))
    _unique([p.name for p in probes], "probe")
    return tuple(probes)


def _damping(doc):
    """``[damping]``: rayleigh (alpha, beta), modal (ratio) or none."""
    damping = Damping()
    if "damping" in doc:
        t = doc["damping"]
        _check_keys(t, {"type", "alpha", "beta", "ratio"}, "[damping]", required=("type",))
        typ = t["type"]
        if typ == "rayleigh":
            if "ratio" in t:
                raise ValueError("[damping] key 'ratio' is only used with type = \"modal\"")
            damping = Damping("rayleigh", alpha=_number(t.get("alpha", 0.0), "[damping] alpha", nonneg=True),
                              beta=_number(t.get("beta", 0.0), "[damping] beta", nonneg=True))
        elif typ == "modal":
            if "alpha" in t or "beta" in t:
                raise ValueError("[damping] keys 'alpha'/'beta' are only used with type = \"rayleigh\"")
            if "ratio" not in t:
                raise ValueError("missing key 'ratio' in [damping] (type = \"modal\")")
            r = _number(t["ratio"], "[damping] ratio", nonneg=True)
            if r >= 1.0:
                raise ValueError(f"[damping] ratio must be < 1, got {r}")
            damping = Damping("modal", ratio=r)
        elif typ == "none":
            if len(t) > 1:
                raise ValueError("[damping] type = \"none\" takes no other keys")
        else:
            raise ValueError(f"[damping] type must be \"rayleigh\", \"modal\" or \"none\", got {typ!r}")
    return damping


def _gravity(doc):
    """``[gravity]``: g along -y or a vector [gx, gy] [m/s^2]."""
    gravity = Gravity()
    if "gravity" in doc:
        t = doc["gravity"]
        _check_keys(t, {"g", "vector"}, "[gravity]")
        if ("g" in t) == ("vector" in t):
            raise ValueError("[gravity] needs exactly one of 'g' (along -y) or 'vector' ([gx, gy])")
        if "g" in t:
            gravity = Gravity((0.0, -_number(t["g"], "[gravity] g", nonneg=True)))
        else:
            v = t["vector"]
            if not isinstance(v, list) or len(v) != 2:
                raise ValueError("[gravity] vector must be a list [gx, gy] in m/s^2")
            gravity = Gravity((_number(v[0], "[gravity] vector[0]"), _number(v[1], "[gravity] vector[1]")))
    return gravity


def _speed(doc):
    """``[speed]``: the run-up profile (rad/s, s, rad/s^2)."""
    speed = Speed()
    if "speed" in doc:
        t = doc["speed"]
        _check_keys(t, {"start_speed", "end_speed", "ramp_time", "acceleration", "start_time"}, "[speed]",
                    required=("start_speed",))
        w0 = _number(t["start_speed"], "[speed] start_speed")
        w1 = _number(t.get("end_speed", w0), "[speed] end_speed")
        t0 = _number(t.get("start_time", 0.0), "[speed] start_time", nonneg=True)
        if "ramp_time" in t and "acceleration" in t:
            raise ValueError("[speed] give either 'ramp_time' or 'acceleration', not both")
        if w1 == w0:
            if "ramp_time" in t or "acceleration" in t:
                _number(t.get("ramp_time", t.get("acceleration")), "[speed] ramp_time/acceleration")
            ramp = 0.0
        elif "ramp_time" in t:
            ramp = _number(t["ramp_time"], "[speed] ramp_time", positive=True)
        elif "acceleration" in t:
            a = _number(t["acceleration"], "[speed] acceleration", positive=True)
            ramp = abs(w1 - w0) / a
        else:
            raise ValueError("[speed] end_speed differs from start_speed: give 'ramp_time' (s) or 'acceleration' (rad/s^2)")
        speed = Speed(w0, w1, ramp, t0)
    return speed
