"""Bootstrap of every frb-cosim FMU slave script.

:func:`orchestrator.fmi.builder.slave_script_text` writes the FMU's slave script as two
constants, ``_MODEL_IDENTIFIER`` and ``_SLAVE_ADAPTER`` (``"module:Class"`` inside the primary
vendored package), then this text, then ``class <model>(*_slave_bases())``.

The bootstrap loads the vendored support module and core package (resources/frb_build_info.json)
and the adapter class; the FMU's class is the adapter on top of ``FmuSlaveBase``. Module level
must never raise (pythonfmu would crash the host): every error is caught, and then the class is
a stand-in that only reports it and answers every callback without raising.
"""
from pythonfmu import Fmi2Slave  # pythonfmu ships a copy of itself in resources/


class _StandIn(Fmi2Slave):
    """Stand-in when the support code or the adapter cannot be loaded: reports the error, never
    steps, and answers every other callback without raising (a Python exception would end the
    instance and crash the host at its next call)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._report()

    def _report(self, *args):
        from pythonfmu.enums import Fmi2Status
        self.log(str(_load_error), Fmi2Status.error)

    exit_initialization_mode = _report

    def do_step(self, current_time, step_size):
        self._report()
        return False

    def get_real(self, vrs):
        return [0.0] * len(vrs)

    def get_integer(self, vrs):
        return [0] * len(vrs)

    def get_boolean(self, vrs):
        return [False] * len(vrs)

    def get_string(self, vrs):
        return [""] * len(vrs)

    def set_real(self, vrs, values):
        self._report()

    set_integer = set_boolean = set_string = set_real

    def _get_fmu_state(self):
        return {}

    _set_fmu_state = _report
    _fmu_state_to_bytes = staticmethod(lambda state: b"")
    _fmu_state_from_bytes = staticmethod(lambda data: {})


def _bootstrap():
    """Return (base classes of the slave, build info, error message or None)."""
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
        if package + "._fmu_support" in sys.modules:  # another instance of this FMU loaded it
            support, core = sys.modules[package + "._fmu_support"], sys.modules[package]
            info = dict(info, imported_from="loaded")
        else:
            path = os.path.join(here, package, "_fmu_support.py")
            spec = importlib.util.spec_from_file_location(package + "__bootstrap", path)
            boot = importlib.util.module_from_spec(spec)
            sys.modules[spec.name] = boot  # dataclasses need their module registered (unique name)
            spec.loader.exec_module(boot)
            support, core, info = boot.bootstrap(here)
        module_name, class_name = _SLAVE_ADAPTER.split(":")
        adapter = getattr(importlib.import_module(core.__name__ + "." + module_name), class_name)
        return (adapter, support.FmuSlaveBase), info, None
    except BaseException as exc:  # noqa: BLE001 - must not escape into the host
        return (_StandIn,), {}, (f"{_MODEL_IDENTIFIER}: cannot load the vendored physics core: "
                                 f"{type(exc).__name__}: {exc}")


_bases, _build_info, _load_error = _bootstrap()


def _slave_bases():
    return _bases
