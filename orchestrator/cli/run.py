"""``frb-cosim run`` and ``frb-cosim export``: run a system file, export its results.

``frb-cosim run [SYSTEM_FILE] [--stop-time T] [--macro-step H] [--out DIR] [--reference]
[--no-plots] [--fmu-dir DIR] [--no-progress] [--overwrite]`` builds the built-in FMUs the system needs into a
content-keyed build cache (reused across runs; ``--fmu-dir``, else ``$FRB_COSIM_BUILD_CACHE``,
else ``~/.cache/frb-cosim/fmus``), runs the co-simulation (or, with ``--reference``, the
monolithic reference of orchestrator.reference.monolithic), writes ``OUT/results.h5`` and the standard
plots, and prints a summary (with the sub-synchronous whirl ranges that the run-up
classification of orchestrator.analysis finds, or that there were none). Without SYSTEM_FILE it
runs the default turbocharger run-up (orchestrator/data/default_turbocharger.toml). Exit code 0
completed, 1 failed, 130 interrupted, 2 for bad input, also for an OUT that another run is using
(its lock, OUT/.frb-cosim.lock) or that holds an earlier run's results (replace them with ``--overwrite``).

``frb-cosim export RESULTS_DIR [--csv FILE]`` writes the results as CSV (default
RESULTS_DIR/results.csv).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "run", help="co-simulate a system file (default: the turbocharger run-up)",
        description="Build the FMUs if needed, run the co-simulation, write OUT/results.h5 and the "
                    "standard plots, print a summary.")
    p.add_argument("system_file", nargs="?", default=None,
                   help="system file (TOML, docs/system_file.md); default: the embedded default "
                        "turbocharger run-up")
    p.add_argument("--stop-time", type=float, default=None, metavar="T", help="override [simulation] stop_time [s]")
    p.add_argument("--macro-step", type=float, default=None, metavar="H",
                   help="override [simulation] macro_step [s]")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output directory (default: results/<system file name>)")
    p.add_argument("--reference", action="store_true",
                   help="run the monolithic reference (one ODE, scipy) instead of the co-simulation")
    p.add_argument("--no-plots", action="store_true", help="do not write the standard plots")
    p.add_argument("--fmu-dir", default=None, metavar="DIR", help="build cache for the built-in FMUs")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the results of an earlier run in OUT (results.h5, analysis.json, "
                        "results.csv, report.html, plots); without it such a directory is refused")
    p.set_defaults(func=cmd_run)

    e = subparsers.add_parser("export", help="export a results directory to CSV",
                              description="Write OUT/results.h5 as CSV (one header row of channel names).")
    e.add_argument("results_dir", help="directory with results.h5 (or the file itself)")
    e.add_argument("--csv", default=None, metavar="FILE", help="CSV file (default: RESULTS_DIR/results.csv)")
    e.set_defaults(func=cmd_export)


def cmd_run(args) -> int:
    from orchestrator.cosim.system_file import DEFAULT_SYSTEM_FILE, load_system_file

    from orchestrator.cosim.results import prepare_output, release_output

    path = Path(args.system_file) if args.system_file else DEFAULT_SYSTEM_FILE
    definition = load_system_file(path)
    out = Path(args.out) if args.out else Path("results") / path.stem
    # the lock of OUT before anything in it is created or truncated (a second run into it is
    # refused, the first one's files are never touched), held until the plots are written
    token = prepare_output(out, getattr(args, "overwrite", False))
    try:
        return _run(args, path, definition, out)
    finally:
        release_output(token)


def _run(args, path, definition, out) -> int:
    t0 = time.perf_counter()
    if args.reference:
        try:
            from orchestrator.reference.monolithic import run_reference
        except ModuleNotFoundError as exc:
            if exc.name in ("orchestrator.reference.monolithic",):
                raise ValueError("--reference needs the monolithic reference (orchestrator/reference/monolithic.py), "
                                 "which this installation does not have") from None
            raise
        summary = run_reference(definition, out, stop_time=args.stop_time, macro_step=args.macro_step,
                                progress=not args.no_progress)
        print(summary)
        status = summary.status
    else:
        from orchestrator.cosim.master import run_system

        print(f"frb-cosim run: {path} -> {out}", file=sys.stderr)
        summary = run_system(definition, out, stop_time=args.stop_time, macro_step=args.macro_step,
                             progress=not args.no_progress, fmu_dir=args.fmu_dir)
        status = summary.status
    if not args.no_plots and status != "interrupted":
        try:
            from orchestrator.analysis.run_plots import standard_plots

            files = standard_plots(out)
        except Exception as exc:  # noqa: BLE001 - a plot must not hide the run's result
            print(f"frb-cosim run: plots failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        else:
            if files:
                print("plots:           " + ", ".join(f.name for f in files))
    whirl = None
    if status in ("completed", "failed"):
        try:
            from orchestrator.analysis.runup import analyze, whirl_summary

            whirl = whirl_summary(analyze(out))
        except Exception as exc:  # noqa: BLE001 - the classification must not hide the run's result
            whirl = f"not classified ({type(exc).__name__}: {exc})"
    if not args.reference:
        print(summary.format())
    if whirl is not None:
        print(f"whirl ranges:    {whirl}  (frb-cosim analyze {out} for the table)")
    print(f"total wall time: {time.perf_counter() - t0:.1f} s")
    return {"completed": 0, "interrupted": 130}.get(status, 1)


def cmd_export(args) -> int:
    from orchestrator.cosim.results import export_csv, results_path

    src = results_path(args.results_dir)
    dst = Path(args.csv) if args.csv else src.parent / "results.csv"
    try:
        export_csv(src, dst)
    except OSError as exc:
        raise ValueError(f"{src}: cannot be exported: {' '.join(str(exc).split())}") from None
    print(dst)
    return 0
