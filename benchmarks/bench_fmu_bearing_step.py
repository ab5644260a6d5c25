"""Benchmark: one FloatingRingBearing macro step at H = 10 us through fmpy's low-level fmi2 calls.

One macro step = fmi2SetReal of the 9 journal and housing inputs, fmi2DoStep, fmi2GetReal of
all Real outputs (30), with preallocated ctypes arrays, default parameters (finite film table),
the journal on an eccentric whirl orbit (radius 0.4 of the inner clearance, whirl 0.45 of the
shaft speed) at 16000 rad/s after a settling run. For comparison, in the same run:

* the FMU with inputs_at = "step_end" and linearization = "step", as the Gauss-Seidel master
  runs it (the step linearization costs about 10 more film evaluations per step);
* the slave object called directly from Python (set_real, do_step, get_real): the adapter plus
  the core, without pythonfmu's C++/ctypes round trip;
* the bare core, ``FloatingRingBearingCore.step_packed`` on the same inputs;
* the bare pythonfmu round trip of a trivial FMU (4 in, 4 out; from bench_fmu_rotor_step).

    python benchmarks/bench_fmu_bearing_step.py [--steps N] [--fmu PATH] [--no-trivial]

Prints medians in microseconds per macro step and the shares. Target: <= 40 us.
Timings are noisy on a shared machine: compare the numbers of one run.
"""
from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import statistics
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

import fmpy  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
# import the installed pythonfmu before any FMU runs in this process: a pythonfmu FMU puts its
# own copy (resources/pythonfmu, without the binaries the builder needs) on sys.path
import pythonfmu.builder  # noqa: E402,F401

H = 1e-5
W = 16000.0
INPUTS = ("journal.x", "journal.y", "journal.vx", "journal.vy", "journal.omega",
          "housing.x", "housing.y", "housing.vx", "housing.vy")


def orbit(n, k0=0, radius=0.4 * 8e-6, whirl=0.45 * W):
    """Inputs (n x 9) at the step starts t_k = (k0 + k) H: journal on a circular whirl orbit."""
    t = (k0 + np.arange(n)) * H
    c, s = np.cos(whirl * t), np.sin(whirl * t)
    z = np.zeros(n)
    return np.column_stack((radius * c, radius * s, -radius * whirl * s, radius * whirl * c,
                            np.full(n, W), z, z, z, z))


def _median_us(samples):
    return statistics.median(samples) * 1e6


def _p10_us(samples):
    """10th percentile: less sensitive to other processes on the machine than the median."""
    return float(np.percentile(samples, 10)) * 1e6


class FmuSubject:
    """An FMU instance stepped through the raw fmi2 functions with preallocated ctypes arrays."""

    def __init__(self, fmu_path, name, inputs, outputs=None, strings=None, unzip=None):
        self.md = md = fmpy.read_model_description(fmu_path)
        self.unzip = unzip or fmpy.extract(fmu_path)
        s = FMU2Slave(guid=md.guid, unzipDirectory=self.unzip,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        vrs = {v.name: v.valueReference for v in md.modelVariables}
        for key, value in (strings or {}).items():
            s.setString([vrs[key]], [value])
        s.enterInitializationMode()
        s.exitInitializationMode()
        self.s = s
        vr = {v.name: v.valueReference for v in md.modelVariables}
        outs = outputs or [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.n_in, self.n_out = len(inputs), len(outs)
        self.vin = (ctypes.c_uint * self.n_in)(*[vr[n] for n in inputs])
        self.xin = (ctypes.c_double * self.n_in)()
        self.vout = (ctypes.c_uint * self.n_out)(*[vr[n] for n in outs])
        self.xout = (ctypes.c_double * self.n_out)()
        self.times = ([], [], [])

    def step(self, k, row, record):
        s, comp = self.s, self.s.component
        self.xin[:] = row
        perf = time.perf_counter
        t0 = perf()
        s.fmi2SetReal(comp, self.vin, self.n_in, self.xin)
        t1 = perf()
        st = s.fmi2DoStep(comp, k * H, H, 1)
        t2 = perf()
        s.fmi2GetReal(comp, self.vout, self.n_out, self.xout)
        t3 = perf()
        if st != 0:
            raise SystemExit(f"fmi2DoStep returned status {st} at step {k}")
        if record:
            for lst, dt in zip(self.times, (t1 - t0, t2 - t1, t3 - t2)):
                lst.append(dt)

    def close(self):
        self.s.terminate()
        self.s.freeInstance()


class DirectSubject:
    """The FMU's slave class (imported by an FMU instance) called without pythonfmu's C++."""

    def __init__(self, unzip, info):
        module = sys.modules[info["slave_module"]]
        cls = getattr(module, info["model_identifier"])
        s = cls(instance_name="direct", resources=os.path.join(unzip, "resources"), visible=False)
        s.setup_experiment(0.0, None, None)
        s.enter_initialization_mode()
        s.exit_initialization_mode()
        if s.fmu_error is not None:
            raise SystemExit(s.fmu_error)
        self.s = s
        self.in_vrs = [s.refs[n] for n in INPUTS]
        self.out_vrs = [s.refs[v.name] for v in s.declaration if v.causality == "output" and v.type == "Real"]
        self.times = ([], [], [])

    def step(self, k, row, record):
        s = self.s
        perf = time.perf_counter
        t0 = perf()
        s.set_real(self.in_vrs, row)
        t1 = perf()
        ok = s.do_step(k * H, H)
        t2 = perf()
        s.get_real(self.out_vrs)
        t3 = perf()
        if not ok:
            raise SystemExit(s.fmu_error)
        if record:
            for lst, dt in zip(self.times, (t1 - t0, t2 - t1, t3 - t2)):
                lst.append(dt)


class CoreSubject:
    """FloatingRingBearingCore.step_packed; with ``kernel_only`` the numba kernel
    (ring.kernels.advance_kernel, what step_packed calls) is called and timed alone, which gives
    the share of the core's Python bookkeeping."""

    def __init__(self, kernel_only=False):
        from fmu_bearing.ring import kernels as rk
        from fmu_bearing.bearing_core import GATHER, FloatingRingBearingCore

        self.core = core = FloatingRingBearingCore()
        u0 = orbit(1)[0]
        core.reset(0.0, u0[:5], u0[5:])
        self.j, self.h = np.zeros(5), np.zeros(4)
        self.times = []
        self.kernel_only = kernel_only
        c = core
        self._kernel = rk.advance_kernel
        self._args = (c.model, c.params, c._coef_i, c._coef_o, c.inputs, self.j, self.h, H, c.y,
                      c.active, c.jac, c.ws, c._scratch, c._iscratch, c._results, GATHER,
                      c._outputs, c._backup)

    def step(self, k, row, record):
        self.j[:] = row[:5]
        self.h[:] = row[5:]
        perf = time.perf_counter
        if self.kernel_only:
            t0 = perf()
            st = self._kernel(*self._args)
            t1 = perf()
            self.core.time = (k + 1) * H
            if st != 0:
                raise RuntimeError(f"bearing kernel status {st}")
        else:
            t0 = perf()
            self.core.step_packed(k * H, H, self.j, self.h)
            t1 = perf()
        if record:
            self.times.append(t1 - t0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--warmup", type=int, default=500, help="settling steps not timed")
    ap.add_argument("--fmu", default=None, help="FloatingRingBearing.fmu to time (default: build one)")
    ap.add_argument("--no-trivial", action="store_true", help="skip the trivial pythonfmu FMU")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        fmu = args.fmu
        if fmu is None:
            from orchestrator.fmi import build_registered
            fmu = str(build_registered("bearing", d))
        with zipfile.ZipFile(fmu) as z:
            info = json.loads(z.read("resources/frb_build_info.json"))
        subjects = {"fmu": FmuSubject(fmu, "bench", INPUTS)}
        # as the Gauss-Seidel master runs it: inputs at the step end, the step linearization
        subjects["fmu_gs"] = FmuSubject(fmu, "bench_gs", INPUTS, unzip=subjects["fmu"].unzip,
                                        strings={"inputs_at": "step_end", "linearization": "step"})
        subjects["direct"] = DirectSubject(subjects["fmu"].unzip, info)
        subjects["core"] = CoreSubject()
        subjects["kernel"] = CoreSubject(kernel_only=True)
        if not args.no_trivial:
            from bench_fmu_rotor_step import TRIVIAL  # the trivial FMU of the rotor benchmark
            from pythonfmu import FmuBuilder

            script = Path(d) / "bench_trivial_slave.py"
            script.write_text(TRIVIAL)
            trivial_fmu = FmuBuilder.build_FMU(script, dest=d)
            subjects["trivial"] = FmuSubject(str(trivial_fmu), "trivial", [f"u{i}" for i in range(4)],
                                             [f"y{i}" for i in range(4)])
        # all subjects are stepped interleaved, so that they see the same machine load
        u = orbit(args.warmup + args.steps).tolist()
        for k, row in enumerate(u):
            record = k >= args.warmup
            for name, sub in subjects.items():
                sub.step(k, row if name != "trivial" else row[:4], record)
        fmu_out = list(subjects["fmu"].xout)
        for name in ("fmu", "fmu_gs", "trivial"):
            if name in subjects:
                subjects[name].close()
    if not all(math.isfinite(x) for x in fmu_out):
        raise SystemExit("non-finite FMU output")
    f = subjects["fmu"]
    f_set, f_step, f_get = (_median_us(x) for x in f.times)
    f_all = _median_us([a + b + c for a, b, c in zip(*f.times)])
    dr = subjects["direct"]
    d_set, d_step, d_get = (_median_us(x) for x in dr.times)
    d_all = _median_us([a + b + c for a, b, c in zip(*dr.times)])
    core = _median_us(subjects["core"].times)
    kernel = _median_us(subjects["kernel"].times)
    p10 = {"fmu": _p10_us([a + b + c for a, b, c in zip(*f.times)]),
           "direct": _p10_us([a + b + c for a, b, c in zip(*dr.times)]),
           "core": _p10_us(subjects["core"].times), "kernel": _p10_us(subjects["kernel"].times)}
    print(f"FloatingRingBearing, H = 10 us, whirl orbit at {W:.0f} rad/s, {f.n_in} inputs / "
          f"{f.n_out} Real outputs, medians of {args.steps} steps (all cases interleaved):")
    print(f"  FMU: fmi2SetReal + fmi2DoStep + fmi2GetReal : {f_all:6.1f} us per macro step (target <= 40 us)")
    print(f"       fmi2SetReal {f_set:.1f}, fmi2DoStep {f_step:.1f}, fmi2GetReal {f_get:.1f} us")
    g = subjects["fmu_gs"]
    g_all = _median_us([a + b + c for a, b, c in zip(*g.times)])
    print(f"  FMU as the Gauss-Seidel master runs it (inputs_at = step_end, linearization = step): "
          f"{g_all:6.1f} us ({g_all / f_all:.2f} x the above)")
    print(f"  slave called directly (no C++/ctypes)      : {d_all:6.1f} us "
          f"(set_real {d_set:.1f}, do_step {d_step:.1f}, get_real {d_get:.1f})")
    print(f"  bare core step_packed                      : {core:6.1f} us (numba advance_kernel call {kernel:.1f} us)")
    if "trivial" in subjects:
        t = subjects["trivial"]
        print(f"  trivial pythonfmu FMU round trip           : {_median_us([a + b + c for a, b, c in zip(*t.times)]):6.1f} us "
              f"(4 in / 4 out)")
    print(f"  shares of the FMU step: numba kernel {kernel / f_all:.0%}, core Python wrapper "
          f"{(core - kernel) / f_all:.0%}, adapter (direct - core) {(d_all - core) / f_all:.0%}, "
          f"pythonfmu C++/ctypes (FMU - direct) {(f_all - d_all) / f_all:.0%}")
    print(f"  FMU / bare core = {f_all / core:.2f}")
    line = ", ".join(f"{k} {v:.1f}" for k, v in p10.items())
    if "trivial" in subjects:
        line += f", trivial {_p10_us([a + b + c for a, b, c in zip(*subjects['trivial'].times)]):.1f}"
    print(f"  10th percentiles (us): {line}")


if __name__ == "__main__":
    main()
