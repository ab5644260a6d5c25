"""Cost per simulated second: Turbocharger.fmu against the three-FMU co-simulation (frb-cosim run).

The same system both ways (default: the default turbocharger system file over a window of
``--window`` s starting at 150 000 rpm, i.e. its rotor and bearings and its h = 10 us):

* ``frb-cosim run`` (run_system): the master stepping FlexibleRotor + 2 FloatingRingBearing
  FMUs at h; the figure is its macro-step loop time (no build, no initialization);
* Turbocharger.fmu (``frb-cosim export-fmu``) stepped through fmpy's FMU2Slave (setReal of
  the 8 housing inputs, doStep, getReal of the probe outputs per host step) at host steps H =
  10 us, 100 us and 1 ms; the FMU sub-steps at h, so its accuracy is that of the run: the
  script prints the orbit RMS difference to the run (equal accuracy) next to the time.

Measured interleaved (run, FMU at each H, run, ...) over ``--rounds`` rounds in one process;
printed: the median cost per simulated second of each, the ratio FMU / run, and the load
average (``os.getloadavg``) before and after.

    python benchmarks/bench_turbocharger_fmu.py [--window 0.02] [--rounds 3] [SYSTEM_FILE]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orchestrator.cosim.fmu_export import export_fmu  # noqa: E402
from orchestrator.cosim.master import resolve_fmu_paths, run_system  # noqa: E402
from orchestrator.cosim.results import load_results  # noqa: E402
from orchestrator.cosim.system_file import DEFAULT_SYSTEM_FILE, load_system_file  # noqa: E402

PROBE = ("compressor_nose.x", "compressor_nose.y")


def _system(path, window, rpm):
    d = load_system_file(path)
    comps = dict(d.components)
    w = rpm * 2 * np.pi / 60
    for n, c in comps.items():
        if c.fmu == "FlexibleRotor":
            p = dict(c.parameters, **{"speed.start_speed": w, "speed.end_speed": w * 1.01,
                                      "speed.ramp_time": window, "speed.start_time": 0.0})
            comps[n] = dataclasses.replace(c, parameters=p)
    sim = dataclasses.replace(d.simulation, start_time=0.0, stop_time=window,
                              output_interval=max(d.simulation.macro_step, 1e-4))
    return dataclasses.replace(d, components=comps, simulation=sim)


def _run(d, paths, tmp):
    out = Path(tempfile.mkdtemp(dir=tmp))
    s = run_system(d, out, progress=False, paths=paths)
    assert s.status == "completed", s.message
    r = load_results(out)
    rotor = next(n for n, c in d.components.items() if c.fmu == "FlexibleRotor")
    return s.loop_time, r["time"], r[f"{rotor}.{PROBE[0]}"], r[f"{rotor}.{PROBE[1]}"]


def _fmu(fmu, unzipped, md, T, H):
    from fmpy.fmi2 import FMU2Slave

    vr = {v.name: v.valueReference for v in md.modelVariables}
    ins = [v.valueReference for v in md.modelVariables if v.causality == "input" and ".housing." in v.name]
    outs = [vr[p] for p in PROBE]
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="tc")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    n = int(round(T / H))
    zeros = [0.0] * len(ins)
    rows = []
    a = time.perf_counter()
    for k in range(n):
        s.setReal(ins, zeros)
        s.doStep(k * H, (k + 1) * H - k * H)
        rows.append([(k + 1) * H, *s.getReal(outs)])
    wall = time.perf_counter() - a
    s.terminate()
    s.freeInstance()
    return wall, np.array(rows)


def _err(t, x, y, rows):
    k = np.round(t / 1e-5).astype(np.int64)
    kf = np.round(rows[:, 0] / 1e-5).astype(np.int64)
    _c, i, j = np.intersect1d(k, kf, return_indices=True)
    d2 = (x[i] - rows[j, 1]) ** 2 + (y[i] - rows[j, 2]) ** 2
    return float(np.sqrt(np.mean(d2)) / np.sqrt(np.mean(x[i] ** 2 + y[i] ** 2)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("system_file", nargs="?", default=str(DEFAULT_SYSTEM_FILE))
    ap.add_argument("--window", type=float, default=0.02, help="simulated time per run [s]")
    ap.add_argument("--rpm", type=float, default=150000.0, help="shaft speed of the window [rpm]")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--host-steps", default="1e-5,1e-4,1e-3")
    args = ap.parse_args(argv)
    import fmpy

    load0 = os.getloadavg()
    d = _system(args.system_file, args.window, args.rpm)
    steps = [float(x) for x in args.host_steps.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        paths = resolve_fmu_paths(d)
        fmu = export_fmu(d, Path(tmp) / "Turbocharger.fmu")
        unzipped = Path(tmp) / "tc"
        with zipfile.ZipFile(fmu) as z:
            z.extractall(unzipped)
        md = fmpy.read_model_description(str(fmu))
        _run(dataclasses.replace(d, simulation=dataclasses.replace(d.simulation, stop_time=10 * d.simulation.macro_step)),
             paths, tmp)  # warm-up: numba caches of the three FMUs
        _fmu(fmu, str(unzipped), md, 1e-3, 1e-3)  # warm-up of the Turbocharger's vendored cores
        cost = {"run": []}
        cost.update({H: [] for H in steps})
        errs = {}
        for _ in range(args.rounds):
            loop, t, x, y = _run(d, paths, tmp)
            cost["run"].append(loop / args.window)
            for H in steps:
                wall, rows = _fmu(fmu, str(unzipped), md, args.window, H)
                cost[H].append(wall / args.window)
                errs[H] = _err(t, x, y, rows)
    load1 = os.getloadavg()
    run = statistics.median(cost["run"])
    print(f"system {args.system_file}: h = {d.simulation.macro_step:g} s, window {args.window:g} s at "
          f"{args.rpm:g} rpm, {args.rounds} interleaved rounds (medians)")
    print(f"  frb-cosim run (3 FMUs at h)     : {run:8.2f} s per simulated second")
    for H in steps:
        c = statistics.median(cost[H])
        print(f"  Turbocharger.fmu, host H = {H:g} s: {c:8.2f} s per simulated second = {c / run:.2f} x the run; "
              f"orbit RMS difference to the run {errs[H]:.1e}")
    print(f"  load average before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, after {load1[0]:.2f} "
          f"{load1[1]:.2f} {load1[2]:.2f} (2 cores)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
