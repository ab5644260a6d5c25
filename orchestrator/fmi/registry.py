"""The FMUs ``frb-cosim build`` knows, and how to build one from its spec.

Each FMU package provides an interface module (``fmu_bearing.fmu_interface``,
``fmu_rotor.fmu_interface``) with ``build_definition(**options) -> dict``: plain data with the
fields of :class:`FmuBuildSpec` (the variables as dicts of :class:`Variable`'s fields), so that
the physics packages import nothing from here. The registry maps a short key (``rotor``,
``bearing``) to that module's name and turns the definition into a checked :class:`FmuBuildSpec`.
Options a definition does not accept (e.g. ``rotor_file`` for the bearing) are an error only if
given explicitly.
"""
from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Mapping, Optional, Tuple

from orchestrator.fmi.builder import DEFAULT_REQUIREMENTS, BuildError, build_fmu
from orchestrator.fmi.slave_support import Variable, as_variables


@dataclass(frozen=True)
class FmuBuildSpec:
    """Everything needed to build one FMU (see :func:`orchestrator.fmi.build_fmu`)."""

    model_identifier: str
    slave_adapter: str
    core_packages: Tuple[Path, ...]
    variables: Tuple[Variable, ...]
    model_description_html: str = ""
    description: str = ""
    extra_resources: Mapping[str, Path | bytes] = field(default_factory=dict)  # bytes: made at build time
    build_options: Mapping[str, Any] = field(default_factory=dict)
    default_experiment: Optional[Mapping[str, float]] = None
    version: str = "0.1.0"
    requirements: Tuple[str, ...] = DEFAULT_REQUIREMENTS


#: key -> module providing ``build_definition(**options)``; in ``frb-cosim build`` order.
FMU_REGISTRY: Dict[str, str] = {
    "bearing": "fmu_bearing.fmu_interface",
    "rotor": "fmu_rotor.fmu_interface",
}


#: FMUs built from a system file (``frb-cosim export-fmu``), not by ``frb-cosim build``: key ->
#: module providing ``build_definition(system=...)``, ``system`` being the plain-data system
#: description that ``orchestrator.cosim.fmu_export`` makes of a system file.
SYSTEM_FMU_REGISTRY: Dict[str, str] = {
    "turbocharger": "fmu_turbocharger.fmu_interface",
}


def register_fmu(key: str, module_name: str) -> None:
    """Add (or replace) a buildable FMU."""
    FMU_REGISTRY[key] = module_name


def load_spec(key: str, **options) -> Optional[FmuBuildSpec]:
    """The build spec of FMU ``key``, or None if its interface module does not exist (yet)."""
    registry = {**FMU_REGISTRY, **SYSTEM_FMU_REGISTRY}
    if key not in registry:
        raise BuildError(f"unknown FMU {key!r}; known: {', '.join(registry)}")
    name = registry[key]
    try:
        module = importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name is not None and name.startswith(exc.name):
            return None
        raise
    fn: Callable[..., dict] = getattr(module, "build_definition", None)
    if fn is None:
        return None
    accepted = inspect.signature(fn).parameters
    extra = [k for k, v in options.items() if v is not None and k not in accepted]
    if extra:
        raise BuildError(f"the {key} FMU does not take the option(s) {', '.join(extra)}")
    kwargs = {k: v for k, v in options.items() if k in accepted and v is not None}
    definition = dict(fn(**kwargs))
    try:
        definition["variables"] = tuple(as_variables(definition["variables"]))
        definition["core_packages"] = tuple(Path(p) for p in definition["core_packages"])
        definition["extra_resources"] = {k: v if isinstance(v, (bytes, bytearray)) else Path(v)
                                         for k, v in definition.get("extra_resources", {}).items()}
        return FmuBuildSpec(**definition)
    except (KeyError, TypeError, ValueError) as exc:
        raise BuildError(f"{name}.build_definition: not a valid FMU definition: {exc}") from None


def build_spec_fmu(spec: FmuBuildSpec, out_dir: Path | str) -> Path:
    return build_fmu(
        spec.model_identifier,
        spec.slave_adapter,
        spec.core_packages,
        out_dir,
        spec.extra_resources,
        variables=spec.variables,
        model_description_html=spec.model_description_html,
        description=spec.description,
        version=spec.version,
        build_options=spec.build_options,
        default_experiment=spec.default_experiment,
        requirements=spec.requirements,
    )


def build_registered(key: str, out_dir: Path | str, **options) -> Optional[Path]:
    """Build FMU ``key`` into ``out_dir``; None if that FMU is not available yet."""
    spec = load_spec(key, **options)
    return None if spec is None else build_spec_fmu(spec, out_dir)
