"""Bootstrap of every frb-cosim FMI 3.0 Model Exchange slave script (pythonfmu3).

:func:`orchestrator.fmi.builder_fmi3.slave_script_text` writes the script as two constants,
``_MODEL_IDENTIFIER`` and ``_SLAVE_ADAPTER``, then this text, then
``class <model>(_Adapter, _SupportBase, Fmi3SlaveBase)`` (pythonfmu3 finds the FMU's class by
that pattern: ``Fmi3SlaveBase`` must be named among its bases on the class line).

The vendored package is imported with the FMI 2.0 machinery (``_fmu_support.bootstrap``: the
stable per-user cache, unique names); the base class is ``_fmu_support3.FmuModelExchangeBase``.
Module level must never raise: every error is caught, and then the class is a stand-in that
only reports it.
"""
from pythonfmu3 import Fmi3SlaveBase, Fmi3Status, ModelExchange  # shipped in resources/ by pythonfmu3


_Base3 = Fmi3SlaveBase  # pythonfmu3 takes the first class naming Fmi3SlaveBase as the FMU's: not this one


class _NoAdapter:
    pass


class _StandIn(_Base3, ModelExchange):
    """Stand-in when the support code or the adapter cannot be loaded: logs the error at every
    callback and answers without raising (an exception would free the instance)."""

    def __init__(self, **kwargs):
        self.time = 0.0
        super().__init__(**kwargs)
        self._report()

    def _report(self, *args):
        self.log(str(_load_error), Fmi3Status.error)

    exit_initialization_mode = _report

    def get_continuous_state_derivatives(self):
        self._report()
        return [0.0] * 64

    def get_continuous_states(self):
        return [0.0] * 64

    def set_continuous_states(self, values):
        self._report()

    def get_float64(self, vrs):
        return [0.0] * len(vrs)

    def get_int32(self, vrs):
        return [0] * len(vrs)

    def get_boolean(self, vrs):
        return [False] * len(vrs)

    def get_string(self, vrs):
        return [""] * len(vrs)

    def set_float64(self, vrs, values):
        self._report()

    set_int32 = set_boolean = set_string = set_float64


def _bootstrap():
    """Return (adapter class, base class, build info, error message or None)."""
    try:
        import importlib
        import importlib.util
        import json
        import os
        import sys

        here = os.path.dirname(os.path.abspath(__file__))
        with open(os.path.join(here, "frb_build_info.json"), "r", encoding="utf-8") as f:
            info = json.load(f)
        package = info["primary_package"]
        if package + "._fmu_support3" in sys.modules:  # another instance of this FMU loaded it
            core = sys.modules[package]
            info = dict(info, imported_from="loaded")
        else:
            path = os.path.join(here, package, "_fmu_support.py")
            spec = importlib.util.spec_from_file_location(package + "__bootstrap", path)
            boot = importlib.util.module_from_spec(spec)
            sys.modules[spec.name] = boot  # dataclasses need their module registered (unique name)
            spec.loader.exec_module(boot)
            _support, core, info = boot.bootstrap(here)
        support3 = importlib.import_module(package + "._fmu_support3")
        module_name, class_name = _SLAVE_ADAPTER.split(":")
        adapter = getattr(importlib.import_module(core.__name__ + "." + module_name), class_name)
        return adapter, support3.FmuModelExchangeBase, info, None
    except BaseException as exc:  # noqa: BLE001 - must not escape into the host
        return _NoAdapter, _StandIn, {}, (f"{_MODEL_IDENTIFIER}: cannot load the vendored physics core: "
                                          f"{type(exc).__name__}: {exc}")


_Adapter, _SupportBase, _build_info, _load_error = _bootstrap()
