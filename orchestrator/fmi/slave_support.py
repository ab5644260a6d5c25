"""Slave-side FMU support: variable declarations, units, a safe pythonfmu slave base class.

This module is copied *into* every FMU built by :func:`orchestrator.fmi.build_fmu`,
as ``<vendored core package>/_fmu_support.py``. It therefore depends on the standard library
and pythonfmu only, uses no relative or project imports, and must stay importable on its own.

What lives here
---------------
* :class:`Variable` -- the one declaration of an FMU variable (name, causality, variability,
  type, unit, start, description, initial, display unit). Each FMU declares its variables once
  (e.g. ``fmu_rotor/fmu_interface.py``); the pythonfmu registration, the modelDescription.xml
  post-processing, the FMU's documentation/index.html and the tests all derive from that list.
* :data:`UNITS` -- the unit definitions (SI base-unit exponents and display units) that the
  build writes into ``<UnitDefinitions>``.
* :func:`register_variables` -- registers a list of :class:`Variable` on a pythonfmu slave.
* :class:`FmuSlaveBase` -- a pythonfmu ``Fmi2Slave`` that never lets an exception escape into
  the host: errors are caught, logged with ``Fmi2Status.error`` and latched; ``do_step`` then
  returns ``False`` (pythonfmu reports that as fmi2Discard, the only non-OK status pythonfmu
  0.7.0 can return without tearing down the Python instance). It checks every Real that is set
  for NaN/inf, and saves/restores the complete state (registered values *and* hidden state)
  for fmi2Get/SetFMUstate and, as bytes that cannot carry code (:func:`encode_state`), for
  fmi2(De)SerializeFMUstate.
* :func:`stable_import` -- imports the vendored core package from a stable per-user cache
  directory (copied there once, atomically, keyed by its content hash), so that numba's
  ``cache=True`` finds its cache again although every FMU extraction folder is new.
"""
from __future__ import annotations

import importlib
import importlib.util
import json
import math
import operator
import os
import pickle
import shutil
import sys
import tempfile
import traceback
from dataclasses import dataclass
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

try:  # pythonfmu is always present inside an FMU (its builder ships a copy in resources/)
    from pythonfmu import Fmi2Slave
    from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
    from pythonfmu.variables import Boolean, Integer, Real, String
except ImportError:  # pragma: no cover - declarations stay usable without pythonfmu
    Fmi2Slave = object  # type: ignore[assignment,misc]
    Fmi2Causality = Fmi2Initial = Fmi2Status = Fmi2Variability = None  # type: ignore[assignment]
    Boolean = Integer = Real = String = None  # type: ignore[assignment]

#: Name of the JSON file the build writes into resources/ (model identifier, vendored names,
#: content hash and FMU-specific build options such as the rotor's station names).
BUILD_INFO_FILE = "frb_build_info.json"

#: Environment variable that overrides the stable cache directory of vendored cores.
CACHE_ENV = "FRB_COSIM_FMU_CACHE"
#: Set to "1" to skip the stable cache and import the core from resources/ directly.
NO_CACHE_ENV = "FRB_COSIM_FMU_NO_CACHE"

# --------------------------------------------------------------------------------------------
# Units
# --------------------------------------------------------------------------------------------

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Unit:
    """One FMI 2.0 ``<Unit>``: SI base-unit exponents plus optional display units.

    ``display_units`` maps a display unit name to ``(factor, offset)`` with
    ``display_value = factor * value + offset`` (FMI 2.0, section 2.2.2).
    """

    name: str
    base: Tuple[Tuple[str, int], ...] = ()
    display_units: Tuple[Tuple[str, float, float], ...] = ()
    label: str = ""


#: Every unit an FMU of this project may use, keyed by its name (Modelica unit syntax).
UNITS: Dict[str, Unit] = {
    u.name: u
    for u in (
        Unit("1", (), (), "dimensionless"),
        Unit("m", (("m", 1),), (("mm", 1e3, 0.0), ("um", 1e6, 0.0)), "length"),
        Unit("m/s", (("m", 1), ("s", -1)), (("mm/s", 1e3, 0.0),), "velocity"),
        Unit("m/s2", (("m", 1), ("s", -2)), (), "acceleration"),
        Unit("s", (("s", 1),), (("ms", 1e3, 0.0), ("us", 1e6, 0.0)), "time"),
        Unit("kg", (("kg", 1),), (("g", 1e3, 0.0),), "mass"),
        Unit("kg.m2", (("kg", 1), ("m", 2)), (), "moment of inertia"),
        Unit("kg.m", (("kg", 1), ("m", 1)), (("g.mm", 1e6, 0.0),), "unbalance"),
        Unit("N", (("kg", 1), ("m", 1), ("s", -2)), (), "force"),
        Unit("N.s", (("kg", 1), ("m", 1), ("s", -1)), (), "impulse"),
        Unit("N.m", (("kg", 1), ("m", 2), ("s", -2)), (), "torque"),
        Unit("J", (("kg", 1), ("m", 2), ("s", -2)), (), "energy"),
        Unit("1/s", (("s", -1),), (), "rate"),
        Unit("N/m", (("kg", 1), ("s", -2)), (("N/mm", 1e-3, 0.0),), "stiffness"),
        Unit("N.s/m", (("kg", 1), ("s", -1)), (), "damping"),
        Unit("rad", (("rad", 1),), (("deg", 180.0 / math.pi, 0.0),), "angle"),
        Unit("rad/s", (("rad", 1), ("s", -1)), (("rpm", 60.0 / _TWO_PI, 0.0),), "angular velocity"),
        Unit("rad/s2", (("rad", 1), ("s", -2)), (), "angular acceleration"),
        Unit("Pa", (("kg", 1), ("m", -1), ("s", -2)), (("bar", 1e-5, 0.0),), "pressure"),
        Unit("Pa.s", (("kg", 1), ("m", -1), ("s", -1)), (("mPa.s", 1e3, 0.0),), "dynamic viscosity"),
        Unit("K", (("K", 1),), (("degC", 1.0, -273.15),), "temperature"),
        Unit("W", (("kg", 1), ("m", 2), ("s", -3)), (), "power"),
    )
}

# --------------------------------------------------------------------------------------------
# Declarations
# --------------------------------------------------------------------------------------------

CAUSALITIES = ("parameter", "calculatedParameter", "input", "output", "local")
VARIABILITIES = ("constant", "fixed", "tunable", "discrete", "continuous")
TYPES = ("Real", "Integer", "Boolean", "String")
INITIALS = ("exact", "approx", "calculated")


@dataclass(frozen=True)
class Variable:
    """The single declaration of one FMU variable.

    ``initial`` defaults to ``"exact"`` for outputs (so that ``fmpy validate`` finds the
    ModelStructure consistent), and is left to the FMI default otherwise. Real variables need a
    ``unit`` from :data:`UNITS`; ``display_unit`` must be one of that unit's display units.
    """

    name: str
    causality: str
    variability: str
    type: str
    unit: Optional[str]
    start: Any
    description: str
    initial: Optional[str] = None
    display_unit: Optional[str] = None

    def __post_init__(self) -> None:
        where = f"variable {self.name!r}"
        if not self.name or not isinstance(self.name, str):
            raise ValueError("variable name must be a non-empty string")
        if self.causality not in CAUSALITIES:
            raise ValueError(f"{where}: causality {self.causality!r} not in {CAUSALITIES}")
        if self.variability not in VARIABILITIES:
            raise ValueError(f"{where}: variability {self.variability!r} not in {VARIABILITIES}")
        if self.type not in TYPES:
            raise ValueError(f"{where}: type {self.type!r} not in {TYPES}")
        if self.initial is None and self.causality == "output":
            object.__setattr__(self, "initial", "exact")
        if self.initial is not None and self.initial not in INITIALS:
            raise ValueError(f"{where}: initial {self.initial!r} not in {INITIALS}")
        if self.type != "Real" and self.variability == "continuous":
            raise ValueError(f"{where}: {self.type} variables must not be continuous (use discrete)")
        if self.causality in ("parameter", "calculatedParameter") and self.variability not in ("fixed", "tunable"):
            raise ValueError(f"{where}: a parameter must be fixed or tunable")
        if self.type == "Real":
            if self.unit not in UNITS:
                raise ValueError(f"{where}: Real needs a unit from UNITS, got {self.unit!r}")
            if self.display_unit is not None and self.display_unit not in {d[0] for d in UNITS[self.unit].display_units}:
                raise ValueError(f"{where}: display unit {self.display_unit!r} is not defined for {self.unit!r}")
            if not isinstance(self.start, (int, float)) or isinstance(self.start, bool) or not math.isfinite(self.start):
                raise ValueError(f"{where}: Real start must be a finite number, got {self.start!r}")
            object.__setattr__(self, "start", float(self.start))
        else:
            if self.unit is not None or self.display_unit is not None:
                raise ValueError(f"{where}: FMI 2.0 allows units on Real variables only")
            expected = {"Integer": int, "Boolean": bool, "String": str}[self.type]
            if not isinstance(self.start, expected) or (self.type == "Integer" and isinstance(self.start, bool)):
                raise ValueError(f"{where}: {self.type} start must be {expected.__name__}, got {self.start!r}")
        if not self.description:
            raise ValueError(f"{where}: a description is required")


def as_variables(declaration: Iterable[Any]) -> List[Variable]:
    """An FMU's declaration as checked :class:`Variable` objects. Each FMU package declares its
    variables as plain data (dicts with the field names of :class:`Variable`, see
    ``fmu_bearing/fmu_interface.py``) so that it imports nothing from the export machinery."""
    out = []
    for v in declaration:
        if isinstance(v, Variable):
            out.append(v)
        elif isinstance(v, Mapping):
            out.append(Variable(**v))
        else:
            raise TypeError(f"a variable declaration must be a mapping or a Variable, got {v!r}")
    return out


def check_declaration(variables: Sequence[Variable]) -> None:
    """Raise ValueError if names repeat (all else is checked per variable)."""
    seen = set()
    for v in variables:
        if v.name in seen:
            raise ValueError(f"variable {v.name!r} declared twice")
        seen.add(v.name)


def units_used(variables: Iterable[Variable]) -> List[Unit]:
    """The :class:`Unit` objects the given variables refer to, in first-use order."""
    out: List[Unit] = []
    for v in variables:
        if v.unit is not None and UNITS[v.unit] not in out:
            out.append(UNITS[v.unit])
    return out


def _enum(enum_cls, name):
    return None if name is None else getattr(enum_cls, name)


def register_variables(
    slave,
    variables: Sequence[Variable],
    getter: Callable[[int], Callable[[], Any]],
    setter: Callable[[int], Callable[[Any], None]],
) -> Dict[str, int]:
    """Register ``variables`` on a pythonfmu ``Fmi2Slave`` in declaration order.

    ``getter(i)`` / ``setter(i)`` return the accessor functions of the i-th variable. The value
    reference pythonfmu assigns is the registration index; the mapping name -> value reference
    is returned. Nested attribute lookup for dotted names is not used.
    """
    check_declaration(variables)
    kinds = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
    refs: Dict[str, int] = {}
    base = len(slave.vars)
    for i, v in enumerate(variables):
        sv = kinds[v.type](
            v.name,
            start=v.start,
            causality=_enum(Fmi2Causality, v.causality),
            variability=_enum(Fmi2Variability, v.variability),
            initial=_enum(Fmi2Initial, v.initial),
            description=v.description,
            getter=getter(base + i),
            setter=None if v.variability == "constant" else setter(base + i),
        )
        slave.register_variable(sv, nested=False)
        refs[v.name] = sv.value_reference
    return refs


# --------------------------------------------------------------------------------------------
# Vendored core import through a stable cache directory
# --------------------------------------------------------------------------------------------

_COMPLETE_MARKER = ".frb_vendored_complete"


def cache_root() -> str:
    """The per-user directory holding copies of vendored cores (may not exist yet)."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return env
    xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(xdg, "frb-cosim", "fmu-cores")


def _copy_to_cache(src_pkg: str, package: str, content_hash: str) -> Optional[str]:
    """Copy ``src_pkg`` (a package directory) to ``<cache>/<package>/<package>`` once.

    Returns the container directory (the one to import the package from) or None if the cache
    is not usable. The copy is made in a temporary sibling and renamed into place, so a
    concurrent process either sees the complete copy or none.
    """
    root = cache_root()
    container = os.path.join(root, package)
    marker = os.path.join(container, _COMPLETE_MARKER)
    try:
        with open(marker, "r", encoding="utf-8") as f:
            if f.read().strip() == content_hash:
                return container
        return None  # exists but belongs to something else: leave it alone
    except OSError:
        pass
    try:
        os.makedirs(root, exist_ok=True)
        tmp = tempfile.mkdtemp(prefix=f".{package}.tmp-", dir=root)
        try:
            shutil.copytree(
                src_pkg,
                os.path.join(tmp, package),
                ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc"),
            )
            with open(os.path.join(tmp, _COMPLETE_MARKER), "w", encoding="utf-8") as f:
                f.write(content_hash)
            try:
                os.rename(tmp, container)
            except OSError:  # another process won the race: use its copy
                shutil.rmtree(tmp, ignore_errors=True)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        with open(marker, "r", encoding="utf-8") as f:
            return container if f.read().strip() == content_hash else None
    except OSError:
        return None


def _import_package_from(container: str, package: str):
    init = os.path.join(container, package, "__init__.py")
    spec = importlib.util.spec_from_file_location(
        package, init, submodule_search_locations=[os.path.join(container, package)]
    )
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import {package} from {container}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[package] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(package, None)
        raise
    return module


def stable_import(resources: str, package: str, content_hash: str):
    """Import the vendored package ``package`` shipped in ``resources``.

    A package already imported in this process (same name = same content hash) is reused.
    Otherwise the package is copied once to the stable cache (see :func:`cache_root`) and
    imported from there; if that is impossible it is imported from ``resources`` directly.
    Returns ``(module, where)`` with ``where`` in ``{"loaded", "cache", "resources"}``.
    """
    mod = sys.modules.get(package)
    if mod is not None:
        return mod, "loaded"
    src = os.path.join(resources, package)
    if os.environ.get(NO_CACHE_ENV, "") != "1":
        container = _copy_to_cache(src, package, content_hash)
        if container is not None:
            try:
                return _import_package_from(container, package), "cache"
            except ImportError:
                pass
    return _import_package_from(resources, package), "resources"


def load_build_info(resources: str) -> Dict[str, Any]:
    with open(os.path.join(resources, BUILD_INFO_FILE), "r", encoding="utf-8") as f:
        return json.load(f)


def bootstrap(resources: str):
    """Import the FMU's primary vendored package and return ``(support, core, build_info)``.

    ``support`` is this module as imported from inside the vendored package (one identity
    for :class:`Variable` and :class:`FmuSlaveBase` per FMU), ``core`` the package itself.
    """
    info = load_build_info(resources)
    package = info["primary_package"]
    core, where = stable_import(resources, package, info["content_hash"])
    for other in info.get("core_packages", []):
        if other != package:
            stable_import(resources, other, info["content_hash"])
    support = importlib.import_module(package + "._fmu_support")
    info = dict(info, imported_from=where)
    return support, core, info



# --------------------------------------------------------------------------------------------
# FMU state bytes: a format that cannot run code
# --------------------------------------------------------------------------------------------
#
# fmi2DeSerializeFMUstate hands the FMU bytes from outside (a file, a network, another tool), so
# they are data, never code: no pickle. Layout (all integers little-endian):
#
#   8 bytes  magic b"FRBSTAT\0"
#   4 bytes  format version (uint32, STATE_VERSION)
#   8 bytes  header length H (uint64)
#   8 bytes  data length D (uint64)
#   H bytes  header: UTF-8 JSON, the tree of the state (see _encode_node)
#   D bytes  data: the raw little-endian buffers of the arrays and byte strings, back to back
#
# The total must be exactly 28 + H + D bytes. Header nodes are {"t": tag, ...}: "n" None,
# "b" bool, "i" int, "f" float (as float.hex, so NaN/inf and every bit survive), "c" complex,
# "s" str, "l" list, "u" tuple, "d" dict (keys and values as node lists), "y" bytes and "a" a
# numpy array (dtype from a whitelist, shape, offset and length into the data); a numpy scalar is
# a 0-d array with "scalar": true. Every offset, length, shape, nesting depth and count is
# checked before anything is allocated; anything else is a StateFormatError.

STATE_MAGIC = b"FRBSTAT\0"
STATE_VERSION = 1
_STATE_PREFIX = 28
#: dtypes a state may hold (little-endian only; no object or structured dtypes)
STATE_DTYPES = ("|b1", "|i1", "|u1", "<i2", "<u2", "<i4", "<u4", "<i8", "<u8", "<f4", "<f8", "<c8", "<c16")
STATE_MAX_DEPTH = 32
STATE_MAX_NODES = 1_000_000
STATE_MAX_HEADER = 64 * 2 ** 20


class StateFormatError(ValueError):
    """Serialized FMU state bytes that are not a valid state of this format."""


def _np():
    import numpy as np  # lazily: numpy is only needed when a state holds arrays

    return np


def _encode_node(obj, data: bytearray, depth: int = 0):
    if depth > STATE_MAX_DEPTH:
        raise StateFormatError(f"state nested deeper than {STATE_MAX_DEPTH}")
    if obj is None:
        return {"t": "n"}
    if isinstance(obj, bool):
        return {"t": "b", "v": obj}
    if isinstance(obj, int) and type(obj).__module__ == "builtins":
        return {"t": "i", "v": str(int(obj))}
    if isinstance(obj, float) and type(obj) is float:
        return {"t": "f", "v": obj.hex()}
    if isinstance(obj, complex) and type(obj) is complex:
        return {"t": "c", "v": [obj.real.hex(), obj.imag.hex()]}
    if isinstance(obj, str):
        return {"t": "s", "v": str(obj)}
    if isinstance(obj, (bytes, bytearray)):
        off = len(data)
        data += bytes(obj)
        return {"t": "y", "off": off, "len": len(obj)}
    if isinstance(obj, list):
        return {"t": "l", "v": [_encode_node(x, data, depth + 1) for x in obj]}
    if isinstance(obj, tuple):
        return {"t": "u", "v": [_encode_node(x, data, depth + 1) for x in obj]}
    if isinstance(obj, dict):
        return {"t": "d", "k": [_encode_node(k, data, depth + 1) for k in obj],
                "v": [_encode_node(v, data, depth + 1) for v in obj.values()]}
    np = _np()
    if isinstance(obj, (np.ndarray, np.generic)):
        scalar = isinstance(obj, np.generic)
        a = np.asarray(obj)
        dt = a.dtype.newbyteorder("<") if a.dtype.byteorder not in ("|", "<", "=") else a.dtype
        dt = np.dtype(dt.str.replace("=", "<"))
        if dt.str not in STATE_DTYPES:
            raise StateFormatError(f"arrays of dtype {a.dtype} cannot be saved in an FMU state")
        raw = np.ascontiguousarray(a, dtype=dt).tobytes()
        off = len(data)
        data += raw
        node = {"t": "a", "dtype": dt.str, "shape": list(a.shape), "off": off, "len": len(raw)}
        if scalar:
            node["scalar"] = True
        return node
    if isinstance(obj, float):  # float subclasses (numpy handled above)
        return {"t": "f", "v": float(obj).hex()}
    if isinstance(obj, int):
        return {"t": "i", "v": str(int(obj))}
    raise StateFormatError(f"a {type(obj).__name__} cannot be saved in an FMU state")


def encode_state(state) -> bytes:
    """``state`` (None, bool, int, float, complex, str, bytes, numpy arrays and scalars, and
    lists, tuples and dicts of them) as bytes of the format above."""
    import struct

    data = bytearray()
    header = json.dumps(_encode_node(state, data), separators=(",", ":")).encode("utf-8")
    return b"".join((STATE_MAGIC, struct.pack("<IQQ", STATE_VERSION, len(header), len(data)),
                     header, bytes(data)))


class _Decoder:
    def __init__(self, data: memoryview):
        self.data = data
        self.nodes = 0

    def _span(self, node, what):
        off, n = node.get("off"), node.get("len")
        if not (type(off) is int and type(n) is int and 0 <= off and 0 <= n and off + n <= len(self.data)):
            raise StateFormatError(f"{what}: offset {off!r} / length {n!r} outside the {len(self.data)} data bytes")
        return off, n

    def node(self, node, depth=0):
        self.nodes += 1
        if self.nodes > STATE_MAX_NODES:
            raise StateFormatError(f"more than {STATE_MAX_NODES} nodes")
        if depth > STATE_MAX_DEPTH:
            raise StateFormatError(f"nested deeper than {STATE_MAX_DEPTH}")
        if not isinstance(node, dict):
            raise StateFormatError(f"a node must be an object, got {type(node).__name__}")
        t = node.get("t")
        v = node.get("v")
        if t == "n":
            return None
        if t == "b" and type(v) is bool:
            return v
        if t == "i" and type(v) is str and 0 < len(v) <= 40:
            try:
                return int(v)
            except ValueError:
                pass
        if t == "f" and type(v) is str and len(v) <= 40:
            try:
                return float.fromhex(v)
            except ValueError:
                pass
        if t == "c" and type(v) is list and len(v) == 2 and all(type(x) is str and len(x) <= 40 for x in v):
            try:
                return complex(float.fromhex(v[0]), float.fromhex(v[1]))
            except ValueError:
                pass
        if t == "s" and type(v) is str:
            return v
        if t in ("l", "u") and type(v) is list:
            items = [self.node(x, depth + 1) for x in v]
            return items if t == "l" else tuple(items)
        if t == "d" and type(v) is list and type(node.get("k")) is list and len(node["k"]) == len(v):
            out = {}
            for k, x in zip(node["k"], v):
                key = self.node(k, depth + 1)
                try:
                    hash(key)
                except TypeError:
                    raise StateFormatError("a dict key is not hashable") from None
                out[key] = self.node(x, depth + 1)
            return out
        if t == "y":
            off, n = self._span(node, "bytes")
            return bytes(self.data[off:off + n])
        if t == "a":
            dtype, shape = node.get("dtype"), node.get("shape")
            if dtype not in STATE_DTYPES:
                raise StateFormatError(f"array dtype {dtype!r} is not allowed")
            if not (type(shape) is list and len(shape) <= 32 and all(type(d) is int and d >= 0 for d in shape)):
                raise StateFormatError(f"array shape {shape!r} is invalid")
            off, n = self._span(node, "array")
            np = _np()
            dt = np.dtype(dtype)
            count = 1
            for d in shape:
                count *= d
            if count * dt.itemsize != n:
                raise StateFormatError(f"array of shape {tuple(shape)} and dtype {dtype} needs "
                                       f"{count * dt.itemsize} bytes, the state gives {n}")
            a = np.frombuffer(self.data[off:off + n], dtype=dt, count=count).reshape(shape)
            a = a.astype(dt.newbyteorder("="), copy=True)  # native order, writable, own memory
            if node.get("scalar") is True:
                if a.ndim:
                    raise StateFormatError("a numpy scalar must have shape ()")
                return a[()]
            return a
        raise StateFormatError(f"invalid node {str(node)[:80]}")


def decode_state(blob) -> Any:
    """The state saved by :func:`encode_state`; StateFormatError (a ValueError) for anything that
    is not exactly such bytes. Never runs code: JSON and raw buffers only."""
    import struct

    if not isinstance(blob, (bytes, bytearray, memoryview)):
        raise StateFormatError(f"state bytes expected, got {type(blob).__name__}")
    blob = memoryview(blob).cast("B")
    if len(blob) < _STATE_PREFIX or bytes(blob[:8]) != STATE_MAGIC:
        raise StateFormatError("not a frb-cosim FMU state (bad magic number)")
    version, hlen, dlen = struct.unpack("<IQQ", blob[8:_STATE_PREFIX])
    if version != STATE_VERSION:
        raise StateFormatError(f"state format version {version} is not supported (this FMU reads {STATE_VERSION})")
    if hlen > STATE_MAX_HEADER or _STATE_PREFIX + hlen + dlen != len(blob):
        raise StateFormatError(f"state length {len(blob)} does not match its header ({hlen} + {dlen} bytes)")
    try:
        header = json.loads(bytes(blob[_STATE_PREFIX:_STATE_PREFIX + hlen]).decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise StateFormatError(f"state header is not valid JSON: {exc}") from None
    return _Decoder(blob[_STATE_PREFIX + hlen:]).node(header)

# --------------------------------------------------------------------------------------------
# The slave base class
# --------------------------------------------------------------------------------------------


class FmuError(Exception):
    """An error to be reported to the host as an FMI error status with this message."""


def _describe(exc: BaseException) -> str:
    if isinstance(exc, (FmuError, ValueError, KeyError, FileNotFoundError, TypeError)):
        return f"{type(exc).__name__}: {exc}"
    tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
    return f"{type(exc).__name__}: {exc}\n{''.join(tb[-3:])}"


_STATE_KEYS = ("values", "error", "initialized", "start_time", "hidden")


class FmuSlaveBase(Fmi2Slave):
    """Safe pythonfmu slave. An FMU's adapter class (a mixin in its core package, e.g.
    ``fmu_bearing/fmu_slave.py``) implements the ``fmu_*`` hooks, never FMI callbacks; the FMU's
    class derives from the adapter and this base. The adapter reaches :class:`FmuError`,
    ``Fmi2Status`` and the FMU's build info through the attributes below, so that it needs no
    import from here.

    Hooks (all optional except :meth:`fmu_declare` and :meth:`fmu_step`):

    * ``fmu_declare()`` -> the declaration, dicts of :class:`Variable`'s fields or Variables
      (called in ``__init__``);
    * ``fmu_initialize()`` -- build the physics core from the parameter values (called at
      exit_initialization_mode; the values are in ``self.values``, indexed by value reference,
      and by name through :meth:`value`);
    * ``fmu_step(t, h)`` -- advance one communication step; write outputs into ``self.values``;
    * ``fmu_get_hidden_state()`` / ``fmu_set_hidden_state(state)`` -- everything not in
      ``self.values`` (the core's state vectors, counters ...), exact, and made of what
      :func:`encode_state` can write (None, bool, int, float, complex, str, bytes, numpy arrays
      and scalars of plain numeric dtypes, and lists, tuples and dicts of them).

    Any exception raised in a hook is caught, logged with ``Fmi2Status.error`` and latched:
    every later ``do_step`` returns False (fmi2Discard in pythonfmu 0.7.0) and logs again.
    """

    FmuError = FmuError
    Fmi2Status = Fmi2Status
    #: resources/frb_build_info.json of the FMU (set on the FMU's class by its slave script)
    build_info: Dict[str, Any] = {}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.values: List[Any] = []
        self.refs: Dict[str, int] = {}
        self.declaration: List[Variable] = []
        self.fmu_error: Optional[str] = None
        self.fmu_initialized = False
        self.fmu_start_time = 0.0
        self._real_checks: Dict[int, str] = {}
        self._fixed_refs: set = set()
        self._is_real: List[bool] = []
        self._real_inputs: set = set()
        # value references seen in get_real / set_real, by (first vr, n): get_real -> (the vrs
        # as a list, getter), set_real -> (the vrs, start, stop) of a contiguous block of Real
        # inputs; None when not applicable (a master passes the same references each step)
        self._get_ranges: Dict[Any, Any] = {}
        self._set_ranges: Dict[Any, Any] = {}
        try:
            self.declaration = as_variables(self.fmu_declare())
            self.values = [v.start for v in self.declaration]
            self.refs = register_variables(self, self.declaration, self._make_getter, self._make_setter)
            self._real_checks = {self.refs[v.name]: v.name for v in self.declaration if v.type == "Real"}
            self._real_inputs = {self.refs[v.name] for v in self.declaration
                                 if v.type == "Real" and v.causality == "input"}
            self._is_real = [v.type == "Real" for v in self.declaration]
            self._fixed_refs = {
                self.refs[v.name] for v in self.declaration
                if v.variability in ("fixed", "constant") and v.causality in ("parameter", "calculatedParameter", "local")
            }
        except BaseException as exc:  # never let the constructor fail: report at first callback
            self.fmu_fail("instantiation failed: " + _describe(exc))

    # --- hooks -------------------------------------------------------------------------------
    def fmu_declare(self) -> Sequence[Variable]:  # pragma: no cover - abstract in practice
        raise FmuError(f"{type(self).__name__} does not declare its variables")

    def fmu_initialize(self) -> None:
        pass

    def fmu_step(self, current_time: float, step_size: float) -> None:  # pragma: no cover
        raise FmuError(f"{type(self).__name__} does not implement fmu_step")

    def fmu_get_hidden_state(self) -> Any:
        return None

    def fmu_set_hidden_state(self, state: Any) -> None:
        pass

    # --- helpers for subclasses --------------------------------------------------------------
    def value(self, name: str) -> Any:
        return self.values[self.refs[name]]

    def set_value(self, name: str, value: Any) -> None:
        self.values[self.refs[name]] = value

    def fmu_fail(self, message: str) -> None:
        """Latch an error and log it with status error (first message wins the latch)."""
        if self.fmu_error is None:
            self.fmu_error = message
        try:
            self.log(message, Fmi2Status.error)
        except BaseException:  # pragma: no cover - logging must not fail either
            pass

    def _make_getter(self, i: int):
        values = self.values
        return lambda: values[i]

    def _make_setter(self, i: int):
        def set_(v, _i=i):
            self._set_checked(_i, v)
        return set_

    def _set_checked(self, vr: int, v: Any) -> None:
        name = self._real_checks.get(vr)
        if name is not None:
            try:
                ok = math.isfinite(v)
            except TypeError:
                ok = False
            if not ok:
                self.fmu_fail(f"{name} = {v!r} rejected: not a finite number")
                return
            v = float(v)
        if self.fmu_initialized and vr in self._fixed_refs:
            self.fmu_fail(f"{self.declaration[vr].name}: a fixed parameter cannot be changed after initialization")
            return
        self.values[vr] = v

    # --- FMI callbacks: each one catches everything ------------------------------------------
    def _guard(self, what: str, fn, *args) -> bool:
        try:
            fn(*args)
            return True
        except BaseException as exc:
            self.fmu_fail(f"{what}: " + _describe(exc))
            return False

    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None):
        try:
            self.fmu_start_time = float(start_time)
            if not math.isfinite(self.fmu_start_time):
                self.fmu_fail(f"setup_experiment: start time {start_time!r} is not finite")
        except BaseException as exc:
            self.fmu_fail("setup_experiment: " + _describe(exc))
        return None

    def enter_initialization_mode(self):
        return None

    def exit_initialization_mode(self):
        if self.fmu_error is not None:
            self.log(f"initialization skipped after an earlier error: {self.fmu_error}", Fmi2Status.error)
            return None
        if self._guard("initialization", self.fmu_initialize):
            self.fmu_initialized = True
        return None

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.fmu_error is not None:
            self.log(f"do_step refused after an earlier error: {self.fmu_error}", Fmi2Status.error)
            return False
        if not self.fmu_initialized:
            self.fmu_fail("do_step called before exit_initialization_mode")
            return False
        if not (step_size > 0.0 and math.isfinite(step_size) and math.isfinite(current_time)):
            self.fmu_fail(f"do_step: invalid time {current_time!r} or step size {step_size!r}")
            return False
        try:
            self.fmu_step(current_time, step_size)
            return True
        except BaseException as exc:
            self.fmu_fail(f"do_step at t={current_time!r}, h={step_size!r}: " + _describe(exc))
            return False

    def terminate(self):
        return None

    # --- fast, non-raising value access (pythonfmu's versions raise on type mismatch) --------
    def _getter_of(self, vrs):
        """(list(vrs), getter) with getter(values) -> the list of the values at ``vrs`` (a
        slice when they are contiguous), if all of them are Real; else None."""
        real = self._real_checks
        if not all(isinstance(vr, int) and vr in real for vr in vrs):
            return None
        r = self._range_of(vrs, real)
        if r is not None:
            return r[0], lambda v, a=r[1], b=r[2]: v[a:b]
        if len(vrs) == 1:
            return list(vrs), lambda v, a=vrs[0]: [v[a]]
        pick = operator.itemgetter(*vrs)
        return list(vrs), lambda v: list(pick(v))

    @staticmethod
    def _range_of(vrs, allowed):
        """(list(vrs), start, stop) if ``vrs`` is start, start + 1, ..., stop - 1 and all of them
        are in ``allowed``, else None."""
        a = vrs[0]
        if isinstance(a, int) and list(vrs) == list(range(a, a + len(vrs))) \
                and all(vr in allowed for vr in vrs):
            return list(vrs), a, a + len(vrs)
        return None

    def get_real(self, vrs):
        values = self.values
        is_real = self._is_real
        try:
            if vrs:  # a master reading the same value references each step: one getter
                key = (vrs[0], len(vrs))
                r = self._get_ranges.get(key, False)
                if r is False:
                    r = self._get_ranges[key] = self._getter_of(vrs)
                if r is not None and vrs == r[0]:
                    return r[1](values)
            n = len(is_real)
            bad = [vr for vr in vrs if not (isinstance(vr, int) and 0 <= vr < n and is_real[vr])]
            if bad:
                # pythonfmu 0.7.0 returns fmi2OK from fmi2GetReal whatever Python does (an
                # exception would be fmi2Fatal and end the instance): log, latch, read as 0.0
                self.fmu_fail(self._unknown_refs_message("getReal", "Real", bad))
            return [values[vr] if vr not in bad else 0.0 for vr in vrs]
        except BaseException as exc:
            self.fmu_fail("getReal: " + _describe(exc))
            return [0.0] * len(vrs)

    def _unknown_refs_message(self, what: str, kind: str, bad) -> str:
        names = []
        for vr in bad[:8]:
            if isinstance(vr, int) and 0 <= vr < len(self.declaration):
                v = self.declaration[vr]
                names.append(f"{vr} ({v.name} is {v.type})")
            else:
                names.append(f"{vr} (no such variable)")
        more = f" and {len(bad) - 8} more" if len(bad) > 8 else ""
        return (f"{what}: value reference{'s' if len(bad) > 1 else ''} {', '.join(names)}{more} "
                f"{'are' if len(bad) > 1 else 'is'} not a {kind} variable of this FMU")

    def get_integer(self, vrs):
        try:
            decl = self.declaration
            bad = [vr for vr in vrs if not (isinstance(vr, int) and 0 <= vr < len(decl) and decl[vr].type == "Integer")]
            if bad:
                self.fmu_fail(self._unknown_refs_message("getInteger", "Integer", bad))
                return [int(self.values[vr]) if vr not in bad else 0 for vr in vrs]
            return [int(self.values[vr]) for vr in vrs]
        except BaseException as exc:
            self.fmu_fail("getInteger: " + _describe(exc))
            return [0] * len(vrs)

    def get_boolean(self, vrs):
        try:
            decl = self.declaration
            bad = [vr for vr in vrs if not (isinstance(vr, int) and 0 <= vr < len(decl) and decl[vr].type == "Boolean")]
            if bad:
                self.fmu_fail(self._unknown_refs_message("getBoolean", "Boolean", bad))
                return [bool(self.values[vr]) if vr not in bad else False for vr in vrs]
            return [bool(self.values[vr]) for vr in vrs]
        except BaseException as exc:
            self.fmu_fail("getBoolean: " + _describe(exc))
            return [False] * len(vrs)

    def get_string(self, vrs):
        try:
            decl = self.declaration
            bad = [vr for vr in vrs if not (isinstance(vr, int) and 0 <= vr < len(decl) and decl[vr].type == "String")]
            if bad:
                self.fmu_fail(self._unknown_refs_message("getString", "String", bad))
                return [str(self.values[vr]) if vr not in bad else "" for vr in vrs]
            return [str(self.values[vr]) for vr in vrs]
        except BaseException as exc:
            self.fmu_fail("getString: " + _describe(exc))
            return [""] * len(vrs)

    def _set_many(self, kind: str, vrs, values) -> None:
        try:
            decl = self.declaration
            for vr, v in zip(vrs, values):
                if vr < 0 or vr >= len(decl) or decl[vr].type != kind:
                    self.fmu_fail(self._unknown_refs_message(f"set{kind}", kind, [vr]))
                    continue
                self._set_checked(vr, v)
        except BaseException as exc:
            self.fmu_fail(f"set{kind}: " + _describe(exc))

    def set_real(self, vrs, values):
        # hot path: inlined finite check for Real inputs
        try:
            if vrs:  # a block of Real inputs, all finite (a NaN or inf makes the sum non-finite)
                key = (vrs[0], len(vrs))
                r = self._set_ranges.get(key, False)
                if r is False:
                    r = self._set_ranges[key] = self._range_of(vrs, self._real_inputs)
                if r is not None and vrs == r[0] and math.isfinite(sum(values)):
                    self.values[r[1]:r[2]] = values
                    return
            checks = self._real_checks
            store = self.values
            fixed = self._fixed_refs if self.fmu_initialized else ()
            isfinite = math.isfinite
            for vr, v in zip(vrs, values):
                if vr in checks and vr not in fixed and isfinite(v):
                    store[vr] = v
                else:
                    self._set_many("Real", (vr,), (v,))
        except BaseException as exc:
            self.fmu_fail("setReal: " + _describe(exc))

    def set_integer(self, vrs, values):
        self._set_many("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set_many("Boolean", vrs, values)

    def set_string(self, vrs, values):
        self._set_many("String", vrs, values)

    # --- FMU state: everything (in memory a deep copy; as bytes, encode_state) ------------------
    def _get_fmu_state(self):
        try:
            return {
                "values": list(self.values),
                "error": self.fmu_error,
                "initialized": self.fmu_initialized,
                "start_time": self.fmu_start_time,
                "hidden": pickle.loads(pickle.dumps(self.fmu_get_hidden_state(), protocol=pickle.HIGHEST_PROTOCOL)),
            }
        except BaseException as exc:
            self.fmu_fail("getFMUstate: " + _describe(exc))
            return {"invalid": True}

    def _set_fmu_state(self, state):
        try:
            if isinstance(state, dict) and state.get("invalid"):
                raise FmuError("the FMU state is invalid: "
                               + str(state.get("reason") or "its capture had failed"))
            if not isinstance(state, dict) or not all(k in state for k in _STATE_KEYS):
                raise FmuError("the FMU state is invalid: it lacks "
                               + ", ".join(k for k in _STATE_KEYS if not isinstance(state, dict) or k not in state))
            if not isinstance(state["values"], list) or len(state["values"]) != len(self.values):
                raise FmuError("the FMU state belongs to a different FMU")
            for v, old in zip(state["values"], self.values):
                if isinstance(v, str) != isinstance(old, str):
                    raise FmuError("the FMU state belongs to a different FMU (value types differ)")
            self.values[:] = state["values"]
            self.fmu_error = state["error"]
            self.fmu_initialized = state["initialized"]
            self.fmu_start_time = state["start_time"]
            # copy again: the same state object may be restored several times
            self.fmu_set_hidden_state(pickle.loads(pickle.dumps(state["hidden"], protocol=pickle.HIGHEST_PROTOCOL)))
        except BaseException as exc:
            self.fmu_fail("setFMUstate: " + _describe(exc))

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        try:
            return encode_state(state)
        except BaseException as exc:  # an exception here would be fmi2Fatal: save the reason
            return encode_state({"invalid": True, "reason": f"the state could not be serialized: {exc}"})

    @staticmethod
    def _fmu_state_from_bytes(state: bytes):
        """Never unpickles: the bytes come from outside the FMU (decode_state: JSON and raw
        arrays, all sizes checked). Bytes that are not a valid state give an invalid state
        with the reason; pythonfmu 0.7.0 offers no way to fail fmi2DeSerializeFMUstate itself
        without tearing the instance down, so the error is reported by the fmi2SetFMUstate that
        tries to use it (logged with status error, latched: the next fmi2DoStep is refused)."""
        try:
            decoded = decode_state(state)
        except BaseException as exc:
            return {"invalid": True, "reason": f"fmi2DeSerializeFMUstate: {exc}"}
        if not isinstance(decoded, dict):
            return {"invalid": True, "reason": "fmi2DeSerializeFMUstate: the state is not a mapping"}
        return decoded
