"""Experiment: an impulse correction of the Gauss-Seidel coupling, on the cores.

The rotor steps first with the bearing force predicted as F + drift + dF/du du (the step
linearization); the bearing then steps on the journal's actual motion and gives F_new. The
prediction missed e = F_new - F_pred at the step end, so the rotor's trapezoidal step used a mean
force off by e/2. The correction adds c e/2 to the force the rotor gets at the next step (c = 0:
the product's coupling; c = 1: the missed impulse paid back one step late; c = 2: the same plus
the trend). Gauss-Seidel here is a plain loop over RotorCore and FloatingRingBearingCore (no FMI),
the same cores and coupling as the FMUs under orchestrator.cosim.master.

System: examples/laval_rotor_frb.toml at a fixed speed from rest, 20 ms; the error is the journal
orbit RMS difference to the same loop at H = 1.25 us (c = 0), over the orbit RMS.

    python benchmarks/coupling_impulse_correction.py [--hz 1500] [--steps 2e-5,1e-5]

Measured 2026-12-13. Laval FRB at 1500 Hz: H = 20 us: 1.687 % (c = 0), 1.307 % (c = 1),
1.007 % (c = 2); H = 10 us: 0.427 %, 0.307 %, 0.249 %. Default turbocharger at 20 000 rad/s
(--turbocharger --hz 3183.1): H = 20 us: 2.797 %, 3.139 %, 3.820 %; H = 10 us: 0.706 %,
1.010 %, 1.386 %: worse there, so the correction is not in the master.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmu_bearing.bearing_core import OUTPUT_NAMES, FloatingRingBearingCore  # noqa: E402
from fmu_rotor.rotor_core import RotorCore  # noqa: E402
from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE, load_rotor_file  # noqa: E402
from fmu_rotor.speed import RunUpProfile  # noqa: E402
from orchestrator.cosim.system_file import LINEARIZATION, load_system_file  # noqa: E402

COUPLING = ["journal.Fx", "journal.Fy"] + [bv for bv, _ in LINEARIZATION]
IDX = [OUTPUT_NAMES.index(n) for n in COUPLING]


def build(hz, turbocharger=False):
    w = 2 * math.pi * hz
    if turbocharger:   # examples/default_turbocharger.toml: default rotor, 12 modes
        d = load_system_file(ROOT / "examples" / "default_turbocharger.toml")
        rotor = RotorCore(load_rotor_file(DEFAULT_ROTOR_FILE), n_modes=12,
                          profile=RunUpProfile(w, w, 0.0, 0.0))
    else:
        d = load_system_file(ROOT / "examples" / "laval_rotor_frb.toml")
        rotor = RotorCore(load_rotor_file(ROOT / "examples" / "laval_rotor.toml"),
                          profile=RunUpProfile(w, w, 0.0, 0.0))
    bearings = {}
    for c in d.components.values():
        if c.station:
            p = dict(c.parameters, inputs_at="step_end", linearization="step")
            bearings[c.station] = FloatingRingBearingCore(p)
    return rotor, [bearings[s] for s in rotor.station_names]


def run(rotor, bearings, h, c, t_end=0.02, every_s=4e-5):
    rotor.reset(0.0)
    m = rotor.station_motion()
    for k, b in enumerate(bearings):
        b.reset(0.0, [*m[k], rotor.omega])
    corr = np.zeros((len(bearings), 2))
    every = max(1, int(round(every_s / h)))
    rec, t = [], 0.0
    for i in range(int(round(t_end / h))):
        o = np.array([b.outputs()[IDX] for b in bearings])
        zx, zv, drift = o[:, 2:6].reshape(-1, 2, 2), o[:, 6:10].reshape(-1, 2, 2), o[:, 10:12]
        m0 = rotor.station_motion()
        rotor.step(t, h, o[:, 0:2] + c * corr, zx, zv, drift=drift)
        m1 = rotor.station_motion()
        du = m1 - m0
        f_pred = (o[:, 0:2] + drift + np.einsum("sij,sj->si", zx, du[:, 0:2])
                  + np.einsum("sij,sj->si", zv, du[:, 2:4]))
        for k, b in enumerate(bearings):
            b.step(t, h, [*m1[k], rotor.omega])
        f_new = np.array([b.outputs()[IDX[:2]] for b in bearings])
        corr = 0.5 * (f_new - f_pred)
        t += h
        if (i + 1) % every == 0:
            rec.append(m1[:, 0:2].ravel().copy())
    return np.array(rec)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hz", type=float, default=1500.0)
    ap.add_argument("--steps", default="2e-5,1e-5")
    ap.add_argument("--turbocharger", action="store_true",
                    help="examples/default_turbocharger.toml instead (try --hz 3183.1)")
    args = ap.parse_args(argv)
    rotor, bearings = build(args.hz, args.turbocharger)
    ref = run(rotor, bearings, 1.25e-6, 0)
    norm = np.sqrt(np.mean(ref ** 2))
    what = "default turbocharger" if args.turbocharger else "Laval FRB"
    print(f"{what} at {args.hz:g} Hz, 20 ms from rest, error vs H = 1.25 us (c = 0)")
    for h in (float(x) for x in args.steps.split(",")):
        errs = [np.sqrt(np.mean((run(rotor, bearings, h, c) - ref) ** 2)) / norm for c in (0, 1, 2)]
        print(f"  H = {h * 1e6:g} us: c = 0 {100 * errs[0]:.3f} %, c = 1 {100 * errs[1]:.3f} %, "
              f"c = 2 {100 * errs[2]:.3f} %", flush=True)


if __name__ == "__main__":
    main()
