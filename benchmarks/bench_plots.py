"""Benchmark of the run-up figures (orchestrator.analysis.figures): build and save time of each
standard plot of ``frb-cosim run`` and of the analysis figures, on a results directory.

    python benchmarks/bench_plots.py RESULTS_DIR          # e.g. results/default_turbocharger
    python benchmarks/bench_plots.py RESULTS_DIR --all    # also the analyze --plots set

Prints one line per figure (build, save as PNG at 110 dpi) and the totals; the figures are written
to a temporary directory.  Compare figures as ratios measured in one sitting (the machine's load
changes them).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results_dir")
    ap.add_argument("--all", action="store_true", help="also the analysis figures (analyze --plots)")
    args = ap.parse_args()
    from orchestrator.analysis.analysis_plots import analysis_figures
    from orchestrator.analysis.run_plots import standard_figures
    from orchestrator.analysis.runup import run_analysis

    t0 = time.perf_counter()
    result, run, cl, _ = run_analysis(args.results_dir)
    print(f"load + classification: {time.perf_counter() - t0:6.2f} s ({len(run.t)} rows)")
    sets = [("standard", standard_figures(run))]
    if args.all:
        sets.append(("analysis", analysis_figures(run, result=result, classified=cl)))
    with tempfile.TemporaryDirectory() as tmp:
        for name, figs in sets:
            total = 0.0
            while True:
                a = time.perf_counter()
                try:
                    stem, fig = next(figs)
                except StopIteration:
                    break
                b = time.perf_counter()
                if fig is not None:
                    fig.savefig(Path(tmp) / f"{stem}.png", dpi=110)
                c = time.perf_counter()
                total += c - a
                print(f"  {name:8s} {stem:40s} build {b - a:6.2f} s  save {c - b:6.2f} s")
            print(f"{name} figures: {total:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
