"""Benchmark: one FlexibleRotor macro step at H = 10 us through fmpy's low-level fmi2 calls.

One macro step = fmi2SetReal of all inputs (2 stations x 10 force/linearization inputs +
omega_in), fmi2DoStep, fmi2GetReal of all outputs, with preallocated ctypes arrays, on the
default 20-element turbocharger rotor (full FE model and Craig-Bampton). For comparison it also
times the bare pythonfmu round trip of a trivial FMU (4 inputs, 4 outputs, y = u).

    python benchmarks/bench_fmu_rotor_step.py [--steps N] [--fmu PATH]

Prints the median microseconds per macro step. Target: <= 40 us.
"""
from __future__ import annotations

import argparse
import ctypes
import statistics
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import fmpy
from fmpy.fmi2 import FMU2Slave

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

H = 1e-5


def _instantiate(fmu_path, name, strings=None, integers=None, reals=None):
    md = fmpy.read_model_description(fmu_path)
    unzip = fmpy.extract(fmu_path)
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    for k, v in (strings or {}).items():
        s.setString([vr[k]], [v])
    for k, v in (integers or {}).items():
        s.setInteger([vr[k]], [v])
    for k, v in (reals or {}).items():
        s.setReal([vr[k]], [v])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s, md, vr


def time_loop(s, in_vrs, in_vals, out_vrs, steps, warmup=200):
    n_in, n_out = len(in_vrs), len(out_vrs)
    vin = (ctypes.c_uint * n_in)(*in_vrs)
    xin = (ctypes.c_double * n_in)(*in_vals)
    vout = (ctypes.c_uint * n_out)(*out_vrs)
    xout = (ctypes.c_double * n_out)()
    c = s.component
    set_real, do_step, get_real = s.fmi2SetReal, s.fmi2DoStep, s.fmi2GetReal
    t = 0.0
    per = []
    for k in range(warmup + steps):
        t0 = time.perf_counter()
        set_real(c, vin, n_in, xin)
        do_step(c, t, H, 1)
        get_real(c, vout, n_out, xout)
        t1 = time.perf_counter()
        t += H
        if k >= warmup:
            per.append(t1 - t0)
    return statistics.median(per) * 1e6, xout


def rotor_case(fmu_path, n_modes, steps):
    s, md, vr = _instantiate(fmu_path, f"bench{n_modes}", integers={"n_modes": n_modes})
    ins = [v for v in md.modelVariables if v.causality == "input"]
    outs = [v for v in md.modelVariables if v.causality == "output"]
    vals = []
    for v in ins:  # a plausible linear bearing: k = 3e6 N/m, c = 200 N s/m on the diagonal
        vals.append(-3e6 if v.name.endswith(("dFx_dx", "dFy_dy")) else
                    -200.0 if v.name.endswith(("dFx_dvx", "dFy_dvy")) else 0.0)
    med, _ = time_loop(s, [v.valueReference for v in ins], vals, [v.valueReference for v in outs], steps)
    s.terminate()
    s.freeInstance()
    return med, len(ins), len(outs)


TRIVIAL = textwrap.dedent('''
    from pythonfmu import Fmi2Slave, Fmi2Causality, Real
    from pythonfmu.enums import Fmi2Initial

    class BenchTrivial(Fmi2Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            for i in range(4):
                setattr(self, f"u{i}", 0.0)
                setattr(self, f"y{i}", 0.0)
                self.register_variable(Real(f"u{i}", causality=Fmi2Causality.input))
            for i in range(4):
                self.register_variable(Real(f"y{i}", causality=Fmi2Causality.output, initial=Fmi2Initial.exact))

        def do_step(self, t, h):
            self.y0, self.y1, self.y2, self.y3 = self.u0, self.u1, self.u2, self.u3
            return True
''')


def trivial_case(steps):
    from pythonfmu import FmuBuilder

    with tempfile.TemporaryDirectory() as d:
        script = Path(d) / "bench_trivial_slave.py"
        script.write_text(TRIVIAL)
        fmu = FmuBuilder.build_FMU(script, dest=d)
        s, md, vr = _instantiate(str(fmu), "trivial")
        med, _ = time_loop(s, [vr[f"u{i}"] for i in range(4)], [1.0, 2.0, 3.0, 4.0],
                           [vr[f"y{i}"] for i in range(4)], steps)
        s.terminate()
        s.freeInstance()
    return med


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--fmu", default=None, help="FlexibleRotor.fmu to time (default: build one)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        fmu = args.fmu
        if fmu is None:
            from orchestrator.fmi import build_registered
            fmu = str(build_registered("rotor", d))
        for n_modes, label in ((0, "full FE model"), (8, "Craig-Bampton, 8 modes")):
            med, n_in, n_out = rotor_case(fmu, n_modes, args.steps)
            print(f"FlexibleRotor ({label}), H = 10 us, {n_in} inputs / {n_out} outputs: "
                  f"median {med:.1f} us per macro step (setReal + doStep + getReal; target <= 40 us)")
    med = trivial_case(args.steps)
    print(f"bare pythonfmu round trip (trivial FMU, 4 in / 4 out): median {med:.1f} us per macro step")


if __name__ == "__main__":
    main()
