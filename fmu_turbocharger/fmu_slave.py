"""Turbocharger FMU adapter: the FMI side of :class:`.coupled_core.TurbochargerCore`.

A mixin of ``fmu_*`` hooks on top of ``orchestrator.fmi``'s safe pythonfmu slave base (see
fmu_rotor/fmu_slave.py). The system it couples is resources/system.json; the rotor and bearing
core packages are the copies vendored beside this package (their names are in the build info).
"""
import importlib
import json
import math
import os

import numpy as np

from . import coupled_core, fmu_interface


class TurbochargerSlave:
    """FMI 2.0 co-simulation adapter of the coupled turbocharger (see documentation/index.html)."""

    description = "Turbocharger rotor in floating ring bearings, coupled inside one FMU (frb-cosim)"

    def fmu_declare(self):
        info = self.build_info
        opts = info["options"]
        with open(os.path.join(self.resources, opts["system_resource"]), "r", encoding="utf-8") as f:
            self._system = json.load(f)
        pk = info["source_packages"]
        self._rotor_pkg = importlib.import_module(pk["fmu_rotor"])
        self._bearing_pkg = importlib.import_module(pk["fmu_bearing"])
        bp = importlib.import_module(pk["fmu_bearing"] + ".bearing_params")
        decl = fmu_interface.variables(self._system, fmu_interface.bearing_specs_of(bp), opts.get("starts"))
        names = [v["name"] for v in decl]
        bearings = [b["component"] for b in self._system["bearings"]]
        src = [n for n, *_ in self._speed_inputs()]
        self._speed_vr = [names.index(n) for n in src]
        self._housing_vr = [[names.index(f"{B}.{q}") for q in coupled_core.HOUSING_INPUTS] for B in bearings]
        self._oil_vr = names.index("oil.T")
        self._out0 = names.index("omega")
        flags = [i for i, v in enumerate(decl) if v["causality"] == "output" and v["type"] == "Boolean"]
        self._out1 = flags[0] if flags else len(names)
        self._flag0, self._flag1 = self._out1, len(names)
        self._h = float(self._system["macro_step"])
        self._h_max = float(opts["max_host_step"])
        self.core = None
        self._core_key = None
        return decl

    def _speed_inputs(self):
        from .speed_sources import speed_source
        return speed_source(self._system["rotor"]["parameters"]["speed_source"]).inputs

    def _inputs(self):
        v = self.values
        speeds = [v[i] for i in self._speed_vr]
        housing = np.array([[v[i] for i in row] for row in self._housing_vr], dtype=float).reshape(-1, 4)
        return speeds, housing, v[self._oil_vr]

    def _build_core(self, key):
        try:
            self.core = coupled_core.TurbochargerCore(
                self._system, os.path.join(self.resources, self.build_info["options"]["rotor_resource"]),
                self._rotor_pkg, self._bearing_pkg, housing_mode=key)
        except ValueError as exc:
            raise self.FmuError(str(exc)) from None
        self._core_key = key

    def _write_outputs(self):
        c = self.core
        friction = c.friction_outputs() if c.torque_mode else ()
        out = np.concatenate(((c.omega, c.phi), c.probe_displacements().ravel(), friction,
                              c.bearing_outputs().ravel()))
        if not math.isfinite(out.dot(out)):
            raise self.FmuError("the turbocharger state became non-finite; outputs keep their last values")
        self.values[self._out0:self._out1] = out.tolist()
        self.values[self._flag0:self._flag1] = c.bearing_flags().ravel().tolist()

    def fmu_initialize(self):
        self._build_core(self.value("housing_inputs_at"))
        speeds, housing, oil_T = self._inputs()
        try:
            self.core.reset(self.fmu_start_time, speeds, housing, oil_T)
        except ValueError as exc:
            raise self.FmuError(str(exc)) from None
        self._write_outputs()

    def fmu_step(self, current_time, step_size):
        h = self._h
        if step_size < h * (1.0 - 1e-9):
            raise self.FmuError(f"host step {step_size!r} s is below the system's macro step {h!r} s: "
                                f"step this FMU at {h!r} s or more (it sub-steps at {h!r} s)")
        if step_size > self._h_max * (1.0 + 1e-9):
            raise self.FmuError(f"host step {step_size!r} s is above the largest host step "
                                f"{self._h_max!r} s of this FMU")
        speeds, housing, oil_T = self._inputs()
        try:
            self.core.step(current_time, step_size, speeds, housing, oil_T)
        except ValueError as exc:
            raise self.FmuError(f"{exc} (housing inputs {housing.tolist()}, speed inputs {speeds}, "
                                f"oil.T {oil_T!r})") from None
        self._write_outputs()

    def fmu_get_hidden_state(self):
        if self.core is None:
            return {"key": None, "core": None}
        return {"key": self._core_key, "core": self.core.get_state()}

    def fmu_set_hidden_state(self, state):
        key = state["key"]
        if key is None:
            self.core, self._core_key = None, None
            return
        if self.core is None or self._core_key != key:
            self._build_core(key)
        self.core.set_state(state["core"])
