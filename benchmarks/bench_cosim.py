"""Benchmark of the co-simulation master: the 10 s run-up of [Schweizer] App. C.2.1.

Laval rotor in two floating ring bearings (examples/laval_rotor_frb.toml), 0 -> 4000 Hz in 10 s,
Gauss-Seidel at a 10 us macro step: 1 000 000 macro steps of three FMUs. Prints the wall time
(target <= 150 s here), the time per macro step, the master overhead per step (time outside the
FMUs' fmi2SetReal/DoStep/GetReal calls) and the peak memory (ru_maxrss; the results are
streamed to disk, so it must not grow with the run length).

    python benchmarks/bench_cosim.py                    # the full 10 s run-up
    python benchmarks/bench_cosim.py --stop-time 1      # the first 1 s, extrapolated to 10 s
    python benchmarks/bench_cosim.py --short-film       # bearings with film_model = "short"
    python benchmarks/bench_cosim.py --short-film --end-hz 2000   # 0 -> 2000 Hz in 10 s

The FMUs are built (once) and the numba cores compiled (once) before the timed run; the figures
are for the macro-step loop and for the whole run_system call.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orchestrator.cosim.master import resolve_fmu_paths, run_system  # noqa: E402
from orchestrator.cosim.system_file import load_system_file  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop-time", type=float, default=None, help="simulate only [0, T] and extrapolate to 10 s")
    ap.add_argument("--macro-step", type=float, default=1e-5)
    ap.add_argument("--short-film", action="store_true", help="bearings with film_model = 'short'")
    ap.add_argument("--end-hz", type=float, default=4000.0, help="end speed of the 10 s run-up [Hz]")
    ap.add_argument("--system", default=str(REPO / "examples" / "laval_rotor_frb.toml"))
    ap.add_argument("--out", default=None, help="results directory (default: a temp dir)")
    ap.add_argument("--progress", action="store_true")
    args = ap.parse_args(argv)

    d = load_system_file(args.system)
    comps = dict(d.components)
    for name, c in comps.items():
        params = dict(c.parameters)
        if c.fmu == "FlexibleRotor":
            params.update({"speed.start_speed": 0.0, "speed.end_speed": 2 * math.pi * args.end_hz,
                           "speed.ramp_time": 10.0, "speed.start_time": 0.0})
        if c.station is not None and args.short_film:
            params["film_model"] = "short"
        comps[name] = dataclasses.replace(c, parameters=params)
    d = dataclasses.replace(d, components=comps, simulation=dataclasses.replace(d.simulation, stop_time=10.0))
    full = 10.0
    stop = args.stop_time or full

    t0 = time.perf_counter()
    paths = resolve_fmu_paths(d)
    t_build = time.perf_counter() - t0
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_cosim_"))
    # warm-up: loads the FMUs once so that the numba caches exist (not timed)
    t0 = time.perf_counter()
    run_system(d, out / "warmup", stop_time=2e-4, macro_step=args.macro_step, progress=False, paths=paths)
    t_warm = time.perf_counter() - t0

    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    s = run_system(d, out / "run", stop_time=stop, macro_step=args.macro_step, progress=args.progress,
                   paths=paths)
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    film = "short" if args.short_film else "finite"
    print(f"system: {args.system} ({film} film), 0 -> {args.end_hz:g} Hz in 10 s, macro step "
          f"{args.macro_step * 1e6:g} us, Gauss-Seidel")
    print(f"build/find FMUs {t_build:.1f} s, warm-up run {t_warm:.1f} s (not timed below)")
    print(s.format())
    print(f"status {s.status}; simulated {s.sim_time:g} s in {s.steps} macro steps")
    n_full = int(round(full / args.macro_step))
    per_step = s.loop_time / max(s.steps, 1)
    if stop < full:
        print(f"extrapolated to 10 s ({n_full} steps): loop {per_step * n_full:.0f} s, "
              f"run {s.setup_time + per_step * n_full:.0f} s (target <= 150 s)")
    else:
        print(f"10 s run-up: wall time {s.wall_time:.1f} s (loop {s.loop_time:.1f} s; target <= 150 s)")
    print(f"per macro step: {s.us_per_step:.1f} us, of which master {s.master_us_per_step:.1f} us "
          f"(outside the FMUs' fmi2 calls)")
    print(f"peak memory (ru_maxrss): {rss1 / 1024:.0f} MiB (before the run {rss0 / 1024:.0f} MiB); "
          f"results file {os.path.getsize(s.results_path) / 2**20:.1f} MiB")
    return 0 if s.status == "completed" else 1


if __name__ == "__main__":
    sys.exit(main())
