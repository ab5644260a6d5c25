"""Speed-up of a parameter study from 1 to 2 dask workers on this machine, measured in one run.

The same small study (default turbocharger, ``--runs`` levels of the compressor bearing's inner
clearance, ``--stop-time`` simulated seconds each) is run into two fresh output directories,
first on a LocalCluster of 1 worker process, then of 2 (``--workers 1 2``, any list). Printed per
cluster size: the study's wall time (cluster start and FMU check included), the sum of the runs'
wall times (each run is a fresh process: start-up + co-simulation + analysis), and the speed-up
against the first size. The load average is printed too: on a shared machine it bounds what
a second worker can gain.

    python benchmarks/bench_study.py [--runs 4] [--stop-time 0.1] [--workers 1 2]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path


def study_text(runs: int, stop_time: float) -> str:
    levels = ", ".join(f"{7e-6 + i * 0.5e-6:.3e}" for i in range(runs))
    return f"""
title = "bench_study"
responses = ["eps_max", "h_min_m", "power_loss_max_W"]
[simulation]
stop_time = {stop_time}
[parameters."compressor_bearing.inner.C"]
levels = [{levels}]
[sampling]
method = "full_factorial"
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--stop-time", type=float, default=0.1, help="simulated time per run [s]")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args(argv)

    from orchestrator.study.runner import load_study_table, run_study
    from orchestrator.study.study_file import load_study_text

    study = load_study_text(study_text(args.runs, args.stop_time))
    print(f"study: {args.runs} runs of the default turbocharger, {args.stop_time:g} s simulated each "
          f"({round(args.stop_time / study.system.simulation.macro_step)} macro steps); "
          f"{os.cpu_count()} cores; load average before: {os.getloadavg()[0]:.2f}")
    base = None
    with tempfile.TemporaryDirectory(prefix="bench_study_") as tmp:
        for n in args.workers:
            out = Path(tmp) / f"w{n}"
            t0 = time.perf_counter()
            res = run_study(study, out, workers=n, progress=False)
            wall = time.perf_counter() - t0
            df, _ = load_study_table(out)
            if res.n_failed:
                print(f"  {n} workers: {res.n_failed} runs failed: {df['error'].tolist()}", file=sys.stderr)
                return 1
            base = base or wall
            print(f"  {n} worker(s): study wall {wall:6.1f} s, sum of run wall times {df['wall_time_s'].sum():6.1f} s "
                  f"(per run {df['wall_time_s'].mean():.1f} s, simulation {df['sim_wall_time_s'].mean():.1f} s), "
                  f"speed-up {base / wall:.2f}, load average {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
