"""FloatingRingBearing.fmu (coupling_point = "shaft") under ordinary masters with an independent
rotor: accuracy against the monolithic reference and cost per macro step (issue 14).

The rotor is tests/independent_rotor/laval_disc_rotor.py (pythonfmu, RK4 at 1 us, forces held),
the disc of [Schweizer] App. C.2.1; the masters are the plain fmpy loop of
tests/independent_rotor/plain_master.py (Jacobi; Gauss-Seidel rotor first and bearing first)
and, with --libcosim, libcosim. Prints one row per master and macro step: completed or the
failure, relative orbit RMS error of the disc and of the left journal against
``frb-cosim run examples/laval_rotor_c21_frb.toml --reference`` over the window, wall time
and microseconds per macro step (the whole loop: rotor + two bearings + transfers), and the
load average.

    python benchmarks/bench_third_party_hosts.py --stop-time 0.5 --steps 1e-5,2e-5,5e-5,1e-4
    python benchmarks/bench_third_party_hosts.py --speed 1500 --stop-time 0.05 --steps 2e-5 --host-mass 0,0.05
"""
from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "independent_rotor"))
sys.path.insert(0, str(ROOT / "tests"))

from plain_master import PlainMaster  # noqa: E402

BEARING = {"inner.D": 6.0e-3, "inner.B": 3.6e-3, "inner.C": 11.4e-6, "inner.eta": 0.010,
           "outer.D": 9.5e-3, "outer.B": 6.15e-3, "outer.C": 31.825e-6, "outer.eta": 0.015,
           "ring.m": 2.047e-3, "ring.J": 3.237e-8, "gravity": 9.81,
           "coupling_point": "shaft", "shaft.journal_m": 0.000799, "shaft.k": 1.5e6}
MASTERS = {
    "jacobi": ("jacobi", ["rotor", "left", "right"], {}),
    "gs_rotor_first": ("gauss-seidel", ["rotor", "left", "right"], {"inputs_at": "step_end"}),
    "gs_bearing_first": ("gauss-seidel", ["left", "right", "rotor"], {"shaft.force_over": "this_step"}),
}


def reference(out, speed_hz, stop):
    from orchestrator.cosim.results import load_results
    from orchestrator.cosim.system_file import load_system_text
    from orchestrator.reference.monolithic import run_reference

    if (out / "results.h5").is_file():
        return load_results(out)
    rotor = (ROOT / "examples" / "laval_rotor_c21.toml").read_text()
    if speed_hz is not None:
        w = 2 * math.pi * speed_hz
        rotor = rotor.replace("start_speed = 0.0 ", f"start_speed = {w!r} ")
        rotor = rotor.replace("end_speed = 25132.741228718345", f"end_speed = {w!r}")
    tmp = Path(tempfile.mkdtemp())
    (tmp / "laval_rotor_c21.toml").write_text(rotor)
    d = load_system_text((ROOT / "examples" / "laval_rotor_c21_frb.toml").read_text(), base_dir=tmp)
    t0 = time.perf_counter()
    s = run_reference(d, out, stop_time=stop)
    print(f"reference: {s.status}, {time.perf_counter() - t0:.0f} s")
    return load_results(out)


def errors(rows, ref):
    common, i_r, i_o = np.intersect1d(np.round(ref["time"], 9), np.round(rows[:, 0], 9), return_indices=True)
    keep = common > 0
    i_r, i_o = i_r[keep], i_o[keep]
    out = []
    for cols, key in (((1, 2), "rotor.disk_centre"), ((3, 4), "rotor.left_bearing")):
        rx, ry = ref[key + ".x"][i_r], ref[key + ".y"][i_r]
        out.append(math.sqrt(np.mean((rows[i_o, cols[0]] - rx) ** 2 + (rows[i_o, cols[1]] - ry) ** 2)
                             / np.mean(rx ** 2 + ry ** 2)))
    return out


def plain(bearing_fmu, rotor_fmu, h, stop, master, rotor_params, extra):
    algorithm, order, needs = MASTERS[master]
    m = PlainMaster(h)
    m.add("rotor", rotor_fmu, rotor_params)
    for b in ("left", "right"):
        m.add(b, bearing_fmu, dict(BEARING, **needs, **extra))
        for q in ("x", "y", "vx", "vy"):
            m.connect("rotor", f"disc.{q}", b, f"shaft.{q}")
        m.connect("rotor", "omega", b, "journal.omega")
        m.connect(b, "shaft.Fx", "rotor", f"{b}.Fx")
        m.connect(b, "shaft.Fy", "rotor", f"{b}.Fy")
    t0 = time.perf_counter()
    rows, failure = m.run(stop, order, algorithm, every=1,
                          record={"rotor": ["disc.x", "disc.y"], "left": ["shaft.journal_x", "shaft.journal_y"]})
    wall = time.perf_counter() - t0
    msgs = [x[2] for x in m.messages if x[1] >= 2]
    m.close()
    return rows, failure, wall, msgs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=0.05)
    ap.add_argument("--steps", default="1e-5,2e-5,5e-5")
    ap.add_argument("--masters", default=",".join(MASTERS))
    ap.add_argument("--speed", type=float, default=None, help="constant shaft speed [Hz] instead of the run-up")
    ap.add_argument("--host-mass", default="0", help="shaft.host_mass values [kg], comma separated")
    ap.add_argument("--work", default=str(Path(tempfile.gettempdir()) / "frb_bench_third_party"))
    args = ap.parse_args(argv)
    from orchestrator.fmi.registry import build_registered

    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    bearing_fmu = work / "FloatingRingBearing.fmu"
    if not bearing_fmu.is_file():
        build_registered("bearing", work)
    rotor_fmu = work / "LavalDiscRotor.fmu"
    if not rotor_fmu.is_file():
        subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f",
                        str(ROOT / "tests" / "independent_rotor" / "laval_disc_rotor.py"), "-d", str(work)],
                       check=True, capture_output=True)
    tag = "runup" if args.speed is None else f"{args.speed:g}Hz"
    ref = reference(work / f"ref_{tag}_{args.stop_time:g}", args.speed, args.stop_time)
    rotor_params = {} if args.speed is None else {"omega0": 2 * math.pi * args.speed, "alpha": 0.0}
    # warm-up: the first instantiation compiles or loads the vendored kernels; not timed
    plain(str(bearing_fmu), str(rotor_fmu), 1e-5, 2e-4, "jacobi", rotor_params, {})
    print(f"{'master':18s} {'H [us]':>7s} {'host_mass':>9s} {'disc %':>9s} {'journal %':>9s} {'wall s':>7s} "
          f"{'us/step':>8s}  (window {args.stop_time} s, {tag})")
    for master in args.masters.split(","):
        for h in (float(x) for x in args.steps.split(",")):
            for hm in (float(x) for x in args.host_mass.split(",")):
                rows, failure, wall, msgs = plain(str(bearing_fmu), str(rotor_fmu), h, args.stop_time, master,
                                                  rotor_params, {"shaft.host_mass": hm})
                n = max(len(rows) - 1, 1)
                if failure:
                    print(f"{master:18s} {h * 1e6:7.1f} {hm:9.3g}  fails at t = {failure[0] * 1e3:.3f} ms "
                          f"({failure[1]}): {msgs[-1][:150] if msgs else ''}")
                    continue
                e = errors(rows, ref)
                print(f"{master:18s} {h * 1e6:7.1f} {hm:9.3g} {100 * e[0]:9.4f} {100 * e[1]:9.4f} {wall:7.1f} "
                      f"{1e6 * wall / n:8.0f}")
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}; "
          f"{time.strftime('%Y-%m-%d')}")


if __name__ == "__main__":
    main()
