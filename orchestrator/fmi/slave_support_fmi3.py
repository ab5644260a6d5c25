"""Slave-side support of the FMI 3.0 Model Exchange FMUs (pythonfmu3): a safe ME base class.

Copied into an ME FMU by :mod:`.builder_fmi3` as ``<vendored core package>/_fmu_support3.py``,
beside ``_fmu_support.py`` (:mod:`.slave_support`, which the bootstrap uses to import the
vendored package) and ``_fmu_declaration.py`` (:mod:`.declaration`, the one :class:`Variable`).
Standard library, numpy and pythonfmu3 only; no project imports.

:class:`FmuModelExchangeBase` is a pythonfmu3 ``Fmi3SlaveBase`` + ``ModelExchange``. The FMU's
adapter (e.g. ``fmu_bearing/fmu_slave_me.py``) implements hooks, never FMI callbacks:

* ``fmu_declare()`` -> the variables (as for the FMI 2.0 FMUs) and ``fmu_states()`` -> the
  continuous states as ``(name, unit, description)``; each gets a local Float64 and a local
  ``der(name)`` whose ``derivative`` attribute names it (FMI 3.0, 2.4.8);
* ``fmu_initialize()`` -> the initial state vector (at fmi3ExitInitializationMode);
* ``fmu_derivatives(x)`` -> d(x)/dt at the current inputs (``self.values``) and time;
* ``fmu_outputs(x)`` -> the Real/Boolean outputs in declaration order, at state ``x``;
* ``fmu_cheap_outputs()`` -> ``{value reference: value}`` of outputs the last
  ``fmu_derivatives`` already gave (so that a host reading only those pays one evaluation);
* ``fmu_nominals()`` -> the states' nominal magnitudes.

Derivatives and outputs are evaluated lazily, once per change of the inputs, states or time.

pythonfmu3 0.3.4 has no way to return fmi3Error from Python. A Python exception in a callback
is reported as fmi3Fatal and the instance's Python objects are released
(PySlaveInstance::handle_py_exception; measured for get_float64), and one in
get_continuous_state_derivatives kills the host with SIGSEGV (pythonfmu3 prints and so clears
the Python error before it checks for one, then indexes the NULL result; measured: exit code 139
under fmpy, 2026-12-17). So nothing may raise here:
an error is logged with status error (category logStatusError) and latched; afterwards the
derivatives are zero (the states freeze), the outputs keep their last finite values, and every
further evaluation logs the error again.
"""
from __future__ import annotations

import importlib
import importlib.util
import math
import os
import sys
import traceback
from typing import Any, Dict, List, Optional, Sequence

try:  # pythonfmu3 is always present inside an ME FMU (its builder ships a copy in resources/)
    from pythonfmu3 import Fmi3Causality, Fmi3Initial, Fmi3SlaveBase, Fmi3Status, Fmi3Variability, ModelExchange
    from pythonfmu3.variables import Boolean, Float64, Int32, String
except ImportError:  # pragma: no cover - the module stays importable without pythonfmu3
    Fmi3SlaveBase = ModelExchange = object  # type: ignore[assignment,misc]
    Fmi3Causality = Fmi3Initial = Fmi3Status = Fmi3Variability = None  # type: ignore[assignment]
    Boolean = Float64 = Int32 = String = None  # type: ignore[assignment]


def _declaration_module():
    """orchestrator.fmi.declaration in the repository, the vendored copy inside an FMU."""
    if __package__ == "orchestrator.fmi":
        return importlib.import_module(f"{__package__}.declaration")
    if __package__:
        return importlib.import_module(f"{__package__}._fmu_declaration")
    unique = f"{__name__}._fmu_declaration"  # loaded from a file on its own (build tools)
    if unique not in sys.modules:
        spec = importlib.util.spec_from_file_location(
            unique, os.path.join(os.path.dirname(__file__), "_fmu_declaration.py"))
        module = importlib.util.module_from_spec(spec)
        sys.modules[unique] = module
        spec.loader.exec_module(module)
    return sys.modules[unique]


_declaration = _declaration_module()
Variable, as_variables, check_declaration = (_declaration.Variable, _declaration.as_variables,
                                             _declaration.check_declaration)


#: the independent variable every FMI 3.0 FMU declares (value reference 0 here)
TIME_VARIABLE = Variable("time", "independent", "continuous", "Real", "s", 0.0, "simulation time")


def state_variables(states: Sequence[Sequence[str]]) -> List[Variable]:
    """The locals of the continuous states ``(name, unit, description)`` and of their
    derivatives ``der(name)``, in that order (all states, then all derivatives)."""
    out = [Variable(name, "local", "continuous", "Real", unit, 0.0, desc, initial="calculated")
           for name, unit, desc in states]
    for name, unit, desc in states:
        out.append(Variable(f"der({name})", "local", "continuous", "Real", _der_unit(unit),
                            0.0, f"time derivative of {name}", initial="calculated"))
    return out


def _der_unit(unit: str) -> str:
    return {"m": "m/s", "m/s": "m/s2", "rad/s": "rad/s2", "rad": "rad/s"}.get(unit, "1/s")


class FmuError(Exception):
    """An error to be reported to the host (logged with status error) with this message."""


def _describe(exc: BaseException) -> str:
    if isinstance(exc, (FmuError, ValueError, ArithmeticError, KeyError, TypeError)):
        return f"{type(exc).__name__}: {exc}"
    tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
    return f"{type(exc).__name__}: {exc}\n{''.join(tb[-3:])}"


# kinds of value references in get_float64
_STORED, _OUTPUT, _STATE, _DERIV, _TIME = 0, 1, 2, 3, 4


class FmuModelExchangeBase(Fmi3SlaveBase, ModelExchange):
    """Safe pythonfmu3 Model Exchange slave (see the module docstring for the hooks)."""

    FmuError = FmuError
    Fmi3Status = Fmi3Status
    #: resources/frb_build_info.json of the FMU (set on the FMU's class by its slave script)
    build_info: Dict[str, Any] = {}

    def __init__(self, **kwargs):
        self.time = 0.0  # pythonfmu3's ModelExchange requires it
        super().__init__(**kwargs)
        self.values: List[Any] = []
        self.refs: Dict[str, int] = {}
        self.declaration: List[Variable] = []
        self.fmu_error: Optional[str] = None
        self.fmu_initialized = False
        self.fmu_start_time = 0.0
        self.x: List[float] = []
        self._n = 0
        self._dx: List[float] = []
        self._out: List[Any] = []
        self._fresh_dx = self._fresh_out = False
        self._kind: List[int] = []
        self._index: List[int] = []
        self._inputs: set = set()
        self._params: set = set()
        self._outputs_vr: List[int] = []
        try:
            decl = as_variables(self.fmu_declare())
            states = list(self.fmu_states())
            self.declaration = [TIME_VARIABLE] + decl + state_variables(states)
            check_declaration(self.declaration)
            self._n = len(states)
            self.x = [0.0] * self._n
            self._dx = [0.0] * self._n
            self.values = [v.start for v in self.declaration]
            self._register(1 + len(decl))
        except BaseException as exc:  # never let the constructor fail: report at first callback
            self.fmu_fail("instantiation failed: " + _describe(exc))

    # --- hooks -------------------------------------------------------------------------------
    def fmu_declare(self):  # pragma: no cover - abstract in practice
        raise FmuError(f"{type(self).__name__} does not declare its variables")

    def fmu_states(self):  # pragma: no cover
        return ()

    def fmu_initialize(self):  # pragma: no cover
        return [0.0] * self._n

    def fmu_derivatives(self, x):  # pragma: no cover
        return [0.0] * self._n

    def fmu_outputs(self, x):  # pragma: no cover
        return [self.values[vr] for vr in self._outputs_vr]

    def fmu_cheap_outputs(self) -> Dict[int, float]:
        return {}

    def fmu_nominals(self):
        return [1.0] * self._n

    # --- helpers ------------------------------------------------------------------------------
    def value(self, name: str) -> Any:
        return self.values[self.refs[name]]

    def fmu_fail(self, message: str) -> None:
        """Latch an error and log it with status error (first message wins the latch)."""
        if self.fmu_error is None:
            self.fmu_error = message
        try:
            self.log(message, Fmi3Status.error)
        except BaseException:  # pragma: no cover - logging must not fail either
            pass

    def _register(self, n_declared: int) -> None:
        kinds = {"Real": Float64, "Integer": Int32, "Boolean": Boolean, "String": String}
        n_state0 = n_declared
        n_der0 = n_declared + self._n
        out_k = 0
        for i, v in enumerate(self.declaration):
            extra = {}
            if v.type == "Real":
                extra["unit"] = v.unit
            if i >= n_der0:
                extra["derivative"] = n_state0 + (i - n_der0)
            sv = kinds[v.type](
                v.name,
                causality=getattr(Fmi3Causality, v.causality),
                variability=getattr(Fmi3Variability, v.variability),
                initial=None if v.initial is None else getattr(Fmi3Initial, v.initial),
                description=v.description,
                getter=(lambda i=i: self.values[i]),
                setter=(lambda value, i=i: self._set_checked(i, value)),
                **extra)
            if v.causality == "input" or v.causality == "parameter" or v.initial in ("exact", "approx"):
                sv.start = v.start
            self.register_variable(sv, nested=False)
            self.refs[v.name] = sv.value_reference
            if i == 0:
                self._kind.append(_TIME)
                self._index.append(-1)
            elif i >= n_der0:
                self._kind.append(_DERIV)
                self._index.append(i - n_der0)
            elif i >= n_state0:
                self._kind.append(_STATE)
                self._index.append(i - n_state0)
            elif v.causality == "output":
                self._kind.append(_OUTPUT)
                self._index.append(out_k)
                self._outputs_vr.append(i)
                out_k += 1
            else:
                self._kind.append(_STORED)
                self._index.append(-1)
            if v.causality == "input":
                self._inputs.add(i)
            elif v.causality == "parameter":
                self._params.add(i)
        self._out = [self.values[vr] for vr in self._outputs_vr]

    def _set_checked(self, vr: int, value: Any) -> None:
        v = self.declaration[vr]
        if vr not in self._inputs and vr not in self._params:
            raise FmuError(f"{v.name} is a {v.causality}; it cannot be set")
        if vr in self._params and self.fmu_initialized:
            raise FmuError(f"{v.name} is a fixed parameter; it cannot be set after initialization")
        if v.type == "Real":
            value = float(value)
            if not math.isfinite(value):
                raise FmuError(f"{v.name} = {value!r} {v.unit}: a Real must be finite")
        self.values[vr] = value
        self._fresh_dx = self._fresh_out = False

    def _evaluate_derivatives(self) -> None:
        if self.fmu_error is not None:
            self.fmu_fail(f"refusing to evaluate after an error: {self.fmu_error}")
            self._dx = [0.0] * self._n
        else:
            try:
                dx = [float(d) for d in self.fmu_derivatives(self.x)]
                if len(dx) != self._n or not all(math.isfinite(d) for d in dx):
                    raise FmuError(f"non-finite or missing derivatives {dx}")
                self._dx = dx
            except BaseException as exc:
                self.fmu_fail(f"derivatives at t = {self.time} s: " + _describe(exc))
                self._dx = [0.0] * self._n
        self._fresh_dx = True

    def _evaluate_outputs(self) -> None:
        if self.fmu_error is None:
            try:
                out = list(self.fmu_outputs(self.x))
                if len(out) != len(self._outputs_vr):
                    raise FmuError(f"{len(out)} outputs for {len(self._outputs_vr)} declared")
                for k, vr in enumerate(self._outputs_vr):
                    if self.declaration[vr].type == "Real":
                        out[k] = float(out[k])
                        if not math.isfinite(out[k]):
                            raise FmuError(f"output {self.declaration[vr].name} is not finite")
                    else:
                        out[k] = bool(out[k])
                self._out = out
                for k, vr in enumerate(self._outputs_vr):
                    self.values[vr] = out[k]
            except BaseException as exc:
                self.fmu_fail(f"outputs at t = {self.time} s: " + _describe(exc))
        self._fresh_out = True

    # --- FMI callbacks (none may raise) ----------------------------------------------------------
    def setup_experiment(self, start_time: float):
        self.fmu_start_time = float(start_time)
        self.time = float(start_time)

    def exit_initialization_mode(self):
        try:
            if self.fmu_error is not None:
                raise FmuError(self.fmu_error)
            x = [float(v) for v in self.fmu_initialize()]
            if len(x) != self._n or not all(math.isfinite(v) for v in x):
                raise FmuError(f"invalid initial state {x}")
            self.x = x
            self.fmu_initialized = True
            self._fresh_dx = self._fresh_out = False
        except BaseException as exc:
            self.fmu_fail("initialization failed: " + _describe(exc))

    def set_time(self, time: float):
        if time != self.time:
            self.time = float(time)
            self._fresh_dx = self._fresh_out = False

    def get_number_of_continuous_states(self) -> int:
        return self._n

    def get_continuous_states(self) -> List[float]:
        return list(self.x)

    def set_continuous_states(self, values: List[float]):
        try:
            x = [float(v) for v in values[:self._n]]
            if not all(math.isfinite(v) for v in x):
                bad = [n for n, v in zip(self._state_names(), x) if not math.isfinite(v)]
                raise FmuError(f"non-finite continuous states {bad}: {x}")
            if x != self.x:
                self.x = x
                self._fresh_dx = self._fresh_out = False
        except BaseException as exc:
            self.fmu_fail("fmi3SetContinuousStates: " + _describe(exc))

    def _state_names(self):
        return [self.declaration[i].name for i, k in enumerate(self._kind) if k == _STATE]

    def get_continuous_state_derivatives(self) -> List[float]:
        if not self._fresh_dx:
            self._evaluate_derivatives()
        return list(self._dx)

    def get_nominals_of_continuous_states(self, size: int) -> List[float]:
        try:
            nominals = [float(v) for v in self.fmu_nominals()]
            if len(nominals) == self._n and all(v > 0 and math.isfinite(v) for v in nominals):
                return nominals
        except BaseException as exc:
            self.fmu_fail("nominals: " + _describe(exc))
        return [1.0] * self._n

    def get_float64(self, vrs) -> List[float]:
        try:
            kind = self._kind
            if self.fmu_initialized:
                wants = {kind[vr] for vr in vrs}
                if _OUTPUT in wants and not self._fresh_out:
                    cheap = self.fmu_cheap_outputs() if self.fmu_error is None else {}
                    if cheap and all(kind[vr] != _OUTPUT or vr in cheap for vr in vrs):
                        if not self._fresh_dx:
                            self._evaluate_derivatives()
                        cheap = self.fmu_cheap_outputs()
                        return [cheap[vr] if kind[vr] == _OUTPUT else self._float(vr) for vr in vrs]
                    self._evaluate_outputs()
                if _DERIV in wants and not self._fresh_dx:
                    self._evaluate_derivatives()
            return [self._float(vr) for vr in vrs]
        except BaseException as exc:
            self.fmu_fail("fmi3GetFloat64: " + _describe(exc))
            return [0.0] * len(vrs)

    def _float(self, vr: int) -> float:
        k = self._kind[vr]
        if k == _STATE:
            return float(self.x[self._index[vr]])
        if k == _DERIV:
            return float(self._dx[self._index[vr]]) if self.fmu_initialized else 0.0
        if k == _TIME:
            return float(self.time)
        return float(self.values[vr])

    def get_boolean(self, vrs) -> List[bool]:
        try:
            if self.fmu_initialized and not self._fresh_out and any(self._kind[vr] == _OUTPUT for vr in vrs):
                self._evaluate_outputs()
            return [bool(self.values[vr]) for vr in vrs]
        except BaseException as exc:
            self.fmu_fail("fmi3GetBoolean: " + _describe(exc))
            return [False] * len(vrs)

    def get_int32(self, vrs) -> List[int]:
        try:
            return [int(self.values[vr]) for vr in vrs]
        except BaseException as exc:
            self.fmu_fail("fmi3GetInt32: " + _describe(exc))
            return [0] * len(vrs)

    def get_string(self, vrs) -> List[str]:
        try:
            return [str(self.values[vr]) for vr in vrs]
        except BaseException as exc:
            self.fmu_fail("fmi3GetString: " + _describe(exc))
            return [""] * len(vrs)

    def _set_many(self, what: str, vrs, values) -> None:
        for vr, value in zip(vrs, values):
            try:
                if vr < 0 or vr >= len(self.declaration):
                    raise FmuError(f"unknown value reference {vr}")
                self._set_checked(vr, value)
            except BaseException as exc:
                self.fmu_fail(f"{what}: " + _describe(exc))

    def set_float64(self, vrs, values):
        self._set_many("fmi3SetFloat64", vrs, values)

    def set_int32(self, vrs, values):
        self._set_many("fmi3SetInt32", vrs, values)

    def set_boolean(self, vrs, values):
        self._set_many("fmi3SetBoolean", vrs, values)

    def set_string(self, vrs, values):
        self._set_many("fmi3SetString", vrs, values)
