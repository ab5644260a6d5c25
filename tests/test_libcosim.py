"""The rotor and both bearings under libcosim (libcosimpy, the Open Simulation Platform's master)
against our master.

libcosim's fixed-step algorithm steps every FMU from the values transferred at the end of the
previous step (Jacobi, plain value transfer, no extrapolation), so the reference is our master
with ``[master] algorithm = "jacobi"``, ``extrapolation = 0``; the bearings' ``journal.dF..``
linearization outputs are connected to the rotor's ``<station>.dF..`` inputs as ordinary
connections in both (``linear_implicit = true``). System: the default turbocharger rotor (12
Craig-Bampton modes) in two floating ring bearings (FMU defaults, [Bin] Table 1), run-up to
15 000 rad/s in 2 ms, H = 10 us, 5 ms (500 macro steps).

Tolerances (max |difference| / max |signal| of each compared signal):

* start speed 2000 rad/s: 1e-9 (measured 3e-11). 2000 rad/s is the shipped rotor file's start
  speed and so the start value of the rotor FMU's ``omega`` output: every output's start value
  equals its value after initialization, both masters give the FMUs the same inputs at every
  step, and what is left is rounding (libcosim passes times as integer nanoseconds).
* start speed 0: 1e-6 from the first step on (measured 5e-8). libcosim exchanges values in
  initialization mode, where
  PythonFMU outputs still hold their start values: the bearings are initialized with
  ``journal.omega`` = 2000 rad/s (the rotor's ``omega`` start value) instead of 0, and their
  linearization at t = 0, which enters the rotor's first step, differs slightly
  (d(Fx)/dx -3.6 N/m instead of 0). After that both run the same Jacobi iteration.
* libcosim loading our exported SSP (``CosimExecution.from_ssp_file``: parameters from the .ssv
  bindings, step from the OSP annotation) gives bitwise the same result as libcosim set up
  through its API.

libcosim runs the FMUs in a subprocess (the PythonFMU FMUs then live in that process's
interpreter; a crash there fails the test instead of ending pytest). Skipped when libcosimpy or
its native library cannot be loaded.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

libcosimpy = pytest.importorskip("libcosimpy")
try:
    from libcosimpy._internal import libcosimc

    libcosimc()
except (OSError, ImportError) as _exc:  # pragma: no cover - depends on the machine
    pytest.skip(f"libcosimpy cannot load its native library: {_exc}", allow_module_level=True)

from libcosim_runner import run_libcosim  # noqa: E402
from orchestrator.cosim.master import resolve_fmu_paths, run_system  # noqa: E402
from orchestrator.cosim.results import load_results  # noqa: E402
from orchestrator.interop.ssp import export_ssp, exported_parameters  # noqa: E402
from orchestrator.cosim.system_file import load_system_text  # noqa: E402

pytestmark = pytest.mark.slow  # every test here takes more than 5 s

H, N = 1e-5, 500
SYSTEM = f"""
title = "default turbocharger under libcosim"
[components.rotor]
fmu = "FlexibleRotor"
[components.rotor.parameters]
n_modes = 12
speed.start_speed = {{w0}}
speed.end_speed = 15000.0
speed.ramp_time = 0.002
speed.start_time = 0.0
[components.compressor_bearing]
fmu = "FloatingRingBearing"
station = "compressor_bearing"
[components.turbine_bearing]
fmu = "FloatingRingBearing"
station = "turbine_bearing"
[simulation]
stop_time = {N * H!r}
macro_step = {H!r}
output_interval = {H!r}
[master]
algorithm = "jacobi"
extrapolation = 0
linear_implicit = true
[output]
channels = {{channels}}
"""
SIGNALS = ("rotor.compressor_bearing.x", "rotor.compressor_bearing.vy", "rotor.turbine_bearing.y",
           "rotor.compressor_nose.x", "compressor_bearing.journal.Fx", "turbine_bearing.journal.Fy",
           "compressor_bearing.journal.dFx_dvx", "compressor_bearing.ring.omega", "turbine_bearing.inner.eps",
           "compressor_bearing.inner.eps", "compressor_bearing.outer.eps", "turbine_bearing.power_loss")



def _libcosim(tmp, mode, d, paths=None, ssp=None):
    spec = {"mode": mode, "n": N, "h_ns": int(round(H * 1e9)), "signals": list(SIGNALS),
            "out": str(tmp / f"libcosim_{mode}.npz")}
    if mode == "api":
        spec.update(fmus={n: str(p) for n, p in paths.items()},
                    parameters={n: exported_parameters(d, n) for n in d.components},
                    connections=[[c.src_component, c.src_variable, c.dst_component, c.dst_variable]
                                 for c in d.connections])
    else:
        spec["ssp"] = str(ssp)
    return run_libcosim(tmp, spec, timeout=300)


def _case(tmp, w0):
    d = load_system_text(SYSTEM.format(w0=w0, channels=json.dumps(list(SIGNALS))))
    paths = resolve_fmu_paths(d)
    s = run_system(d, tmp / "master", progress=False, paths=paths)
    assert s.status == "completed", s.message
    return d, paths, load_results(tmp / "master")


def _errors(lc, ref, first=0):
    """libcosim's time series start with the values after initialization (step 0, t = 0), as
    our results do: row k is t = k H in both. Rows from ``first`` on are compared."""
    assert len(lc["time"]) == N
    np.testing.assert_allclose(lc["time"], ref["time"][:N], rtol=0, atol=1e-15)
    out = {}
    for s in SIGNALS:
        scale = np.max(np.abs(ref[s][:N]))
        assert scale > 0, s
        out[s] = float(np.max(np.abs(lc[s][first:] - ref[s][first:N])) / scale)
    return out


def test_libcosim_equals_master_jacobi_with_consistent_start_values(env, tmp_path):
    d, paths, ref = _case(tmp_path, 2000.0)
    lc = _libcosim(tmp_path, "api", d, paths)
    err = _errors(lc, ref)
    assert max(err.values()) < 1e-9, err
    assert np.max(np.abs(ref["compressor_bearing.inner.eps"])) > 0.05  # the films are loaded
    print(f"libcosim: {1e6 * lc['wall']:.0f} us per macro step; max rel. difference {max(err.values()):.1e}")


def test_libcosim_from_api_and_from_our_ssp_vs_master_from_rest(env, tmp_path):
    d, paths, ref = _case(tmp_path, 0.0)
    api = _libcosim(tmp_path, "api", d, paths)
    # t = 0 itself differs: libcosim's bearings were initialized at 2000 rad/s (e.g. their
    # power_loss there is 2 % of its maximum over the run); compare from the first step on
    assert abs(api["turbine_bearing.power_loss"][0] - ref["turbine_bearing.power_loss"][0]) > 0
    err = _errors(api, ref, first=1)
    print(f"libcosim from rest: max rel. difference {max(err.values()):.1e} (from the first step on)")
    assert max(err.values()) < 1e-6, err
    assert max(err.values()) > 1e-12  # the initialization-mode exchange does show (see above)
    ssp = export_ssp(d, tmp_path / "system.ssp", paths=paths)
    from_ssp = _libcosim(tmp_path, "ssp", d, ssp=ssp)
    for s in SIGNALS:
        np.testing.assert_array_equal(from_ssp[s], api[s], err_msg=s)
