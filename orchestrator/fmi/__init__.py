"""Generic FMU export: one variable declaration -> pythonfmu slave, modelDescription, docs, .fmu.

* :mod:`.slave_support` (vendored into every FMU): :class:`Variable`, :data:`UNITS`,
  :func:`register_variables`, :class:`FmuSlaveBase`, the stable-cache import of the core.
* :mod:`.builder`: :func:`build_fmu` (staging, vendoring under unique names, pythonfmu build,
  modelDescription post-processing, documentation/index.html).
* :mod:`.registry`: the buildable FMUs (:class:`FmuBuildSpec`, :func:`register_fmu`,
  :func:`build_registered`). A package joins by providing ``<package>.fmu_interface.build_definition``.
"""
from orchestrator.fmi.builder import BuildError, build_fmu, postprocess_model_description, render_documentation
from orchestrator.fmi.registry import FMU_REGISTRY, FmuBuildSpec, build_registered, build_spec_fmu, load_spec, register_fmu
from orchestrator.fmi.slave_support import UNITS, FmuError, FmuSlaveBase, Unit, Variable, register_variables

__all__ = [
    "BuildError", "build_fmu", "postprocess_model_description", "render_documentation",
    "FMU_REGISTRY", "FmuBuildSpec", "build_registered", "build_spec_fmu", "load_spec", "register_fmu",
    "UNITS", "FmuError", "FmuSlaveBase", "Unit", "Variable", "register_variables",
]
