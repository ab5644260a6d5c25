"""Multi-rate master: the error of slowed components against the single-rate run, and the cost.

System: the default turbocharger rotor (speed_source = "torque", from 10 000 rad/s) in its two
floating ring bearings, and an engine-side pythonfmu FMU written here (built into a temporary
folder): turbine torque T0 (1 + 0.3 sin(2 pi f t)) with T0 = 0.02 N m and f = 100 Hz (the
second order of a four-stroke four-cylinder engine at 3000 rpm), compressor torque c Omega^2 of
the speed it reads (c = 1e-10 N m s^2), and a housing motion of both bearings on a circle of
amplitude A = 2 um at f (the engine block's vibration, automatic housing wiring); it takes the
housing forces back. System macro step H = 10 us; each variant slows one component (or the two
bearings) to r H with the given rate_coupling and is compared with the single-rate run over the
same window, on the rows of every run (every max(r) H):

* omega: max |Omega - Omega_ref| / (max - min of Omega_ref over the run);
* orbit: RMS of (x - x_ref) / RMS of x_ref over x and y of the probe and both journals;
* loop: the macro-step loop's wall time relative to the single-rate run's (same sitting);
* master: the loop's time outside the FMUs' fmi2 calls per system step [us] (the multi-rate
  bookkeeping shows here; the engine FMU is cheap, so slowing it saves little FMU time).

    python benchmarks/bench_multirate.py                  # 20 ms, r = 2, 5, 10, 50
    python benchmarks/bench_multirate.py --stop-time 0.005
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orchestrator.cosim.master import resolve_fmu_paths, run_system  # noqa: E402
from orchestrator.cosim.results import load_results  # noqa: E402
from orchestrator.cosim.system_file import load_system_text  # noqa: E402

ENGINE = '''
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

BEARINGS = ("compressor_bearing", "turbine_bearing")


class BenchEngineSide(Fmi2Slave):
    """Turbine torque T0 (1 + 0.3 sin(2 pi f t)), compressor torque c omega^2, housing circles."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.T0, self.c, self.f, self.A = 0.02, 1e-10, 100.0, 2e-6
        self.omega = 0.0
        self.turbine_torque, self.compressor_torque = self.T0, 0.0
        self.s = {}
        for n in ("T0", "c", "f", "A"):
            self.register_variable(Real(n, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
        self.register_variable(Real("omega", causality=Fmi2Causality.input))
        self.register_variable(Real("turbine_torque", causality=Fmi2Causality.output))
        self.register_variable(Real("compressor_torque", causality=Fmi2Causality.output))
        for b in BEARINGS:
            for k in ("x", "y", "vx", "vy", "Fx", "Fy"):
                self.s[f"{b}.{k}"] = 0.0
            for k in ("x", "y", "vx", "vy"):
                self.register_variable(Real(f"{b}.{k}", causality=Fmi2Causality.output,
                                            getter=lambda n=f"{b}.{k}": self.s[n]))
            for k in ("Fx", "Fy"):
                self.register_variable(Real(f"{b}.{k}", causality=Fmi2Causality.input,
                                            getter=lambda n=f"{b}.{k}": self.s[n],
                                            setter=lambda v, n=f"{b}.{k}": self.s.__setitem__(n, v)))
        self._housing(0.0)

    def _housing(self, t):
        w = 2 * math.pi * self.f
        for b in BEARINGS:
            self.s[b + ".x"], self.s[b + ".y"] = self.A * math.sin(w * t), self.A * (math.cos(w * t) - 1.0)
            self.s[b + ".vx"], self.s[b + ".vy"] = self.A * w * math.cos(w * t), -self.A * w * math.sin(w * t)

    def do_step(self, current_time, step_size):
        t = current_time + step_size
        self.turbine_torque = self.T0 * (1.0 + 0.3 * math.sin(2 * math.pi * self.f * t))
        self.compressor_torque = self.c * self.omega ** 2
        self._housing(t)
        return True
'''

SYSTEM = '''
[components.rotor]
fmu = "FlexibleRotor"
{rotor}
[components.rotor.parameters]
n_modes = 12
speed_source = "torque"
speed.start_speed = 10000.0

[components.compressor_bearing]
fmu = "FloatingRingBearing"
station = "compressor_bearing"
housing = "engine"
{bearing}

[components.turbine_bearing]
fmu = "FloatingRingBearing"
station = "turbine_bearing"
housing = "engine"
{bearing}

[components.engine]
fmu = "{fmu}"
{engine}

[[connection]]
from = "engine.turbine_torque"
to = "rotor.turbine.torque"
[[connection]]
from = "engine.compressor_torque"
to = "rotor.compressor.torque"
[[connection]]
from = "rotor.omega"
to = "engine.omega"

[simulation]
stop_time = {stop!r}
macro_step = {h!r}
output_interval = {out!r}

[output]
channels = ["rotor.omega", "rotor.*.x", "rotor.*.y", "rotor.bearing_friction.torque"]
'''

PROBES = ("rotor.compressor_nose", "rotor.compressor_bearing", "rotor.turbine_bearing")


def build_engine(folder: Path) -> Path:
    script = folder / "bench_engine_side.py"
    script.write_text(ENGINE)
    proc = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(folder)],
                          capture_output=True, text=True, cwd=folder)
    if proc.returncode:
        raise SystemExit(proc.stderr)
    return next(folder.glob("*.fmu"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop-time", type=float, default=0.02)
    ap.add_argument("--macro-step", type=float, default=1e-5)
    ap.add_argument("--ratios", type=int, nargs="+", default=[2, 5, 10, 50])
    a = ap.parse_args(argv)
    h = a.macro_step
    out_iv = max(a.ratios) * h  # every run records on this grid (a multiple of every r H)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fmu = build_engine(tmp)

        def definition(who=None, r=1, coupling="interpolate"):
            keys = {"rotor": "", "bearing": "", "engine": ""}
            if who is not None:
                keys[who] = f'macro_step = {r * h!r}\nrate_coupling = "{coupling}"'
            text = SYSTEM.format(fmu=fmu, stop=a.stop_time, h=h, out=out_iv, **keys)
            return load_system_text(text)

        paths = resolve_fmu_paths(definition())
        ref_dir = tmp / "ref"
        s = run_system(definition(), ref_dir, progress=False, paths=paths)  # warm-up (numba caches)
        s = run_system(definition(), ref_dir, progress=False, paths=paths)
        assert s.status == "completed", s.message
        ref = load_results(ref_dir)
        ref_loop = s.loop_time
        ref_master = (s.loop_time - s.fmi_time) / s.steps * 1e6
        print(f"single-rate reference: H = {h * 1e6:g} us, {a.stop_time * 1e3:g} ms, {s.steps} steps, "
              f"loop {ref_loop:.2f} s; omega {ref['rotor.omega'][0]:.1f} -> {ref['rotor.omega'][-1]:.1f} rad/s "
              f"(range {np.ptp(ref['rotor.omega']):.3g}), bearing friction "
              f"{np.mean(ref['rotor.bearing_friction.torque'][1:]):.3g} N m; rows every {out_iv * 1e6:g} us compared")
        print(f"single-rate master overhead {ref_master:.1f} us per step")
        print(f"{'slowed':<16}{'r':>4}  {'coupling':<12}{'omega err %':>12}{'(rad/s)':>10}{'orbit err %':>13}"
              f"{'loop':>7}{'master us':>11}")
        variants = [("engine", r, "interpolate") for r in a.ratios] + \
                   [("engine", r, "hold") for r in a.ratios if r >= 5] + \
                   [("bearing", 2, "interpolate"), ("rotor", 2, "interpolate")]
        for who, r, coupling in variants:
            d = definition(who, r, coupling)
            out = tmp / f"{who}{r}{coupling}"
            s = run_system(d, out, progress=False, paths=paths)
            label = {"bearing": "both bearings"}.get(who, who)
            if s.status != "completed":
                print(f"{label:<16}{r:>4}  {coupling:<12}   {s.status}: {s.message[:60]}")
                continue
            res = load_results(out)
            t = res["time"]
            k = np.searchsorted(ref["time"], t - 1e-12)
            rom = ref["rotor.omega"][k]
            e_abs = np.max(np.abs(res["rotor.omega"] - rom))
            e_om = e_abs / np.ptp(ref["rotor.omega"])
            num = den = 0.0
            for p in PROBES:
                for c in ("x", "y"):
                    num += np.sum((res[f"{p}.{c}"] - ref[f"{p}.{c}"][k]) ** 2)
                    den += np.sum(ref[f"{p}.{c}"][k] ** 2)
            e_orb = np.sqrt(num / den)
            print(f"{label:<16}{r:>4}  {coupling:<12}{100 * e_om:>12.3g}{e_abs:>10.3g}{100 * e_orb:>13.3g}"
                  f"{s.loop_time / ref_loop:>7.2f}{(s.loop_time - s.fmi_time) / s.steps * 1e6:>11.1f}")
    print(f"load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
