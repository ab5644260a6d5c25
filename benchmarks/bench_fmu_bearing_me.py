"""Benchmark: FloatingRingBearingME.fmu (FMI 3.0 Model Exchange) in a host's integrator.

1. Cost of one evaluation through FMI, the unit an ME host pays per right-hand side: the raw
   fmi3SetTime, fmi3SetFloat64 of the 5 journal inputs, fmi3SetContinuousStates (9),
   fmi3GetContinuousStateDerivatives and fmi3GetFloat64 of journal.Fx, journal.Fy, with
   preallocated ctypes arrays (tests/me_host_laval.MeBearing), on random states and inputs near
   an orbit at 0.4 C; against the bare core (FloatingRingBearingCore.derivatives) in the same run.
   Also: the same evaluation reading all 29 Real outputs (a second kernel call,
   evaluate_outputs).
2. The coupled run of tests/me_host_laval.py: the Laval rotor of C.2.1 with two instances, one
   ODE under scipy's BDF (rtol 1e-6, finite-difference Jacobian with the coupling's sparsity),
   the first ``--stop-time`` seconds of the run-up: wall time per simulated second, solver
   counters, FMU evaluations.

    python benchmarks/bench_fmu_bearing_me.py [--evals N] [--stop-time T] [--fmu PATH]

Prints medians in microseconds and the load average. Timings are noisy on a shared machine:
compare the numbers of one run (ratios).
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parent / "tests"))

import fmpy  # noqa: E402
from fmpy.fmi3 import FMU3Model  # noqa: E402

import me_host_laval  # noqa: E402
from fmu_bearing.bearing_core import FloatingRingBearingCore  # noqa: E402
from fmu_bearing.bearing_params import OUTPUTS, PARAMETER_DEFAULTS as P0  # noqa: E402


def _cases(n, rng):
    c = P0["inner.C"]
    out = []
    for k in range(n):
        a = 2 * math.pi * rng.random()
        journal = (0.4 * c * math.cos(a), 0.4 * c * math.sin(a), -0.02 * math.sin(a), 0.02 * math.cos(a), 16000.0)
        x = np.zeros(9)
        x[0:2] = 0.1 * P0["outer.C"] * rng.standard_normal(2)
        x[2:4] = 1e-3 * rng.standard_normal(2)
        x[4] = 5000.0
        out.append((1e-6 * k, journal, x))
    return out


def _median_us(fn, cases, repeat=5):
    per = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for case in cases:
            fn(*case)
        per.append((time.perf_counter() - t0) / len(cases) * 1e6)
    return statistics.median(per)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--evals", type=int, default=2000, help="evaluations per timing repeat")
    ap.add_argument("--stop-time", type=float, default=0.1, help="simulated time of the coupled run [s]")
    ap.add_argument("--fmu", default=None, help="a built FloatingRingBearingME.fmu (default: build one)")
    args = ap.parse_args(argv)
    print(f"load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    fmu = args.fmu
    if fmu is None:
        from orchestrator.fmi.builder_fmi3 import build_me

        fmu = str(build_me("bearing", tempfile.mkdtemp(prefix="bench_me_")))
    md = fmpy.read_model_description(fmu)
    unzipped = fmpy.extract(fmu)
    msgs = []
    b = me_host_laval.MeBearing(FMU3Model, md, unzipped, "bench", {}, msgs)
    cases = _cases(args.evals, np.random.default_rng(1))
    for case in cases[:50]:  # warm-up (numba kernels loaded, caches filled)
        b.evaluate(*case)
    fmi = _median_us(b.evaluate, cases)

    import ctypes

    vr_all = [b.vr[s.name] for s in OUTPUTS if s.type == "Real"]
    vr_arr = (ctypes.c_uint32 * len(vr_all))(*vr_all)
    out = (ctypes.c_double * len(vr_all))()

    def evaluate_all(t, journal, x):
        b.evaluate(t, journal, x)
        b.m.fmi3GetFloat64(b.m.component, vr_arr, len(vr_all), out, len(vr_all))

    fmi_all = _median_us(evaluate_all, cases)
    core = FloatingRingBearingCore({})
    housing = (0.0, 0.0, 0.0, 0.0)
    bare = _median_us(lambda t, j, x: core.derivatives(x, j, housing), cases)
    bare_out = _median_us(lambda t, j, x: (core.derivatives(x, j, housing), core.evaluate_outputs(x, j, housing)),
                          cases)
    b.free()
    print(f"one evaluation through FMI (set time, 5 inputs, 9 states; get 9 derivatives, Fx, Fy): {fmi:8.1f} us")
    print(f"  the same, reading all {len(vr_all)} Real outputs:                                   {fmi_all:8.1f} us")
    print(f"  bare core.derivatives:                                                    {bare:8.1f} us"
          f"  (FMI / bare = {fmi / bare:.1f})")
    print(f"  bare core.derivatives + evaluate_outputs:                                 {bare_out:8.1f} us"
          f"  (FMI / bare = {fmi_all / bare_out:.1f})")
    print(f"load average after the evaluations: {os.getloadavg()[0]:.2f}")

    t0 = time.perf_counter()
    t, x, y, info = me_host_laval.simulate(fmu, args.stop_time, 5e-5, method="BDF", rtol=1e-6)
    wall = time.perf_counter() - t0
    per_eval = wall / max(info["fmu_evaluations"], 1) * 1e6
    print(f"coupled Laval rotor + 2 ME bearings, BDF rtol 1e-6, 0 -> {args.stop_time} s of the C.2.1 run-up: "
          f"{wall:.1f} s wall = {wall / args.stop_time:.1f} s per simulated second "
          f"(status {info['status']}; {info['nfev']} right-hand sides, {info['njev']} Jacobians, "
          f"{info['nlu']} LU; {info['fmu_evaluations']} FMU evaluations, {per_eval:.0f} us wall each incl. the "
          f"solver and the FMUs' instantiation)")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
