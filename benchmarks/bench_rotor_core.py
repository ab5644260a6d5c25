"""Time one RotorCore step at h = 10 us for the default 20-element turbocharger rotor.

Usage:  python benchmarks/bench_rotor_core.py [--steps N] [--max-substeps 2.5e-6,0]

Prints the median (and 90th percentile) wall time of one step, full FE model vs
Craig-Bampton models, during the file's run-up (refactorizations on speed change
included in the mean), with a linearized isotropic film supplied at every step as the FMU
does: ``RotorCore.step`` (arrays per station) with, separately, the time of reading the
outputs, and ``RotorCore.step_packed`` (the packed inputs the FMU passes; outputs included).
Each ``max_substep`` of ``--max-substeps`` is one row per model (the default 2.5 us: four
Newmark sub-steps per 10 us step; 0: one).
The FMI round trip of the FMU (see docs/rotor_model.md) is not part of these numbers.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fmu_rotor.rotor_core import RotorCore  # noqa: E402
from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE, load_rotor_file  # noqa: E402


def bench(definition, n_modes, steps, h=1e-5, max_substep=None):
    core = RotorCore(definition, n_modes=n_modes, max_substep=max_substep)  # the file's run-up: 2000 -> 31416 rad/s in 5 s
    k, c = 3e6, 200.0
    dFdx = np.zeros((2, 2, 2))
    dFdv = np.zeros((2, 2, 2))
    dFdx[:, 0, 0] = dFdx[:, 1, 1] = -k
    dFdv[:, 0, 0] = dFdv[:, 1, 1] = -c
    F = np.zeros((2, 2))
    for _ in range(200):  # JIT warm-up
        core.step(core.time, h, F, dFdx, dFdv)
    t_step, t_out = [], []
    perf = time.perf_counter
    for _ in range(steps):
        t0 = perf()
        sm = core.station_motion()
        core.probe_displacements()
        t1 = perf()
        F = -k * sm[:, :2] - c * sm[:, 2:]
        t2 = perf()
        core.step(core.time, h, F, dFdx, dFdv)
        t3 = perf()
        t_out.append(t1 - t0)
        t_step.append(t3 - t2)
    # the FMU's path: packed inputs (F, dF/dx, dF/dv, drift per station), outputs written
    b = np.zeros((2, 12))
    b[:, 2] = b[:, 5] = -k
    b[:, 6] = b[:, 9] = -c
    packed = b.reshape(-1)
    out = np.zeros(core.n_outputs)
    t_packed = []
    for _ in range(steps):
        packed[0::12] = -k * out[0:8:4] - c * out[2:8:4]
        packed[1::12] = -k * out[1:8:4] - c * out[3:8:4]
        t0 = perf()
        core.step_packed(core.time, h, packed, None, out)
        t_packed.append(perf() - t0)
    q90 = sorted(t_step)[int(0.9 * len(t_step))]
    return (core.ndof, statistics.median(t_step) * 1e6, statistics.fmean(t_step) * 1e6, q90 * 1e6,
            statistics.median(t_out) * 1e6, statistics.median(t_packed) * 1e6)


def main():
    from fmu_rotor.newmark import DEFAULT_MAX_SUBSTEP

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--max-substeps", default=f"{DEFAULT_MAX_SUBSTEP:g},0",
                    help="comma-separated max_substep values [s] (0 = one Newmark step per step)")
    args = ap.parse_args()
    d = load_rotor_file(DEFAULT_ROTOR_FILE)
    print(f"default rotor: {d.shaft.n_elements} elements, h = 10 us, {args.steps} steps during a run-up")
    print(f"{'model':>22} {'DOF':>4} {'max_substep':>11} {'step median':>12} {'mean':>9} {'p90':>9}"
          f" {'outputs':>9} {'step_packed':>12}")
    for nm in (None, 8, 12, 16):
        for ms in (float(x) for x in args.max_substeps.split(",")):
            ndof, med, mean, p90, out, packed = bench(d, nm, args.steps, max_substep=ms)
            name = "full FE" if nm is None else f"Craig-Bampton {nm} modes"
            print(f"{name:>22} {ndof:4d} {ms * 1e6:8.3g} us {med:9.2f} us {mean:6.2f} us "
                  f"{p90:6.2f} us {out:6.2f} us {packed:9.2f} us", flush=True)


if __name__ == "__main__":
    main()
