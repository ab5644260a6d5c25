"""Slave-side FMU support: a safe pythonfmu slave base class and the import of the vendored core.

This module is copied *into* every FMU built by :func:`orchestrator.fmi.build_fmu`, as
``<vendored core package>/_fmu_support.py``, with its two helpers :mod:`.declaration`
(``_fmu_declaration.py``) and :mod:`.state_codec` (``_fmu_state.py``) beside it. It depends on
the standard library and pythonfmu only, uses no project imports, and loads the helpers from its
own folder (:func:`_helper`), so it stays importable on its own.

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
from typing import Any, Dict, List, Optional, Sequence

try:  # pythonfmu is always present inside an FMU (its builder ships a copy in resources/)
    from pythonfmu import Fmi2Slave
    from pythonfmu.enums import Fmi2Status
except ImportError:  # pragma: no cover - declarations stay usable without pythonfmu
    Fmi2Slave = object  # type: ignore[assignment,misc]
    Fmi2Status = None  # type: ignore[assignment]

#: the helper modules, by their name in this package and their file name inside an FMU
HELPERS = {"declaration": "_fmu_declaration.py", "state_codec": "_fmu_state.py"}


def _helper(name: str):
    """Helper module ``name`` of :data:`HELPERS`: ``orchestrator.fmi.<name>`` in the repository,
    the vendored file beside this one inside an FMU (as a submodule of the vendored package once
    that is imported, else loaded from the file under a name of its own)."""
    if __package__ == "orchestrator.fmi":
        return importlib.import_module(f"{__package__}.{name}")
    stem = HELPERS[name][:-3]
    if __package__:
        return importlib.import_module(f"{__package__}.{stem}")
    unique = f"{__name__}.{stem}"
    if unique not in sys.modules:
        spec = importlib.util.spec_from_file_location(unique, os.path.join(os.path.dirname(__file__), HELPERS[name]))
        module = importlib.util.module_from_spec(spec)
        sys.modules[unique] = module
        spec.loader.exec_module(module)
    return sys.modules[unique]


_declaration = _helper("declaration")
_state_codec = _helper("state_codec")
UNITS, Unit, Variable = _declaration.UNITS, _declaration.Unit, _declaration.Variable
as_variables, check_declaration = _declaration.as_variables, _declaration.check_declaration
register_variables, units_used = _declaration.register_variables, _declaration.units_used
StateFormatError = _state_codec.StateFormatError
encode_state, decode_state = _state_codec.encode_state, _state_codec.decode_state

#: Name of the JSON file the build writes into resources/ (model identifier, vendored names,
#: content hash and FMU-specific build options such as the rotor's station names).
BUILD_INFO_FILE = "frb_build_info.json"

#: Environment variable that overrides the stable cache directory of vendored cores.
CACHE_ENV = "FRB_COSIM_FMU_CACHE"
#: Set to "1" to skip the stable cache and import the core from resources/ directly.
NO_CACHE_ENV = "FRB_COSIM_FMU_NO_CACHE"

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
