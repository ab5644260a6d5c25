"""``frb-cosim analyze`` and ``frb-cosim report``.

``frb-cosim analyze RESULTS_DIR [--json FILE] [--plots] [--channel CH ...] [--orbit-time T ...]
[--window S] [--rel-threshold X] [--ti-eps E] [--speed-unit rpm|hz]`` classifies the run-up (orchestrator.analysis.runup), writes
RESULTS_DIR/analysis.json (contract "frb-cosim analysis 1", docs/analysis.md) and prints the
table of speed ranges; ``--plots`` also writes the analysis plots (orchestrator.analysis.analysis_plots)
into RESULTS_DIR/analysis/.

``frb-cosim report RESULTS_DIR [--out FILE] [same options]`` analyses the run, writes analysis.json and the
plots, and a one-page HTML report (default RESULTS_DIR/report.html).
"""
from __future__ import annotations

import sys
from pathlib import Path

from orchestrator.analysis.units import DEFAULT_SPEED_UNIT, SPEED_UNITS


def _add_options(p) -> None:
    p.add_argument("--channel", action="append", default=[], metavar="CH",
                   help="also draw the waterfall of this channel (repeatable), e.g. left.journal.Fx")
    p.add_argument("--orbit-time", action="append", type=float, default=[], metavar="T",
                   help="draw the orbits around this time [s] (repeatable; default: the middle of each range)")
    p.add_argument("--window", type=float, default=None, metavar="S",
                   help="short-time window [s] (default: 1/sqrt(shaft acceleration in Hz/s))")
    p.add_argument("--rel-threshold", type=float, default=None, metavar="X",
                   help="sub-synchronous amplitude / 1x amplitude that counts (default 0.2)")
    p.add_argument("--speed-unit", choices=SPEED_UNITS, default=DEFAULT_SPEED_UNIT,
                   help="shaft speed unit on the plot axes and in the report (default rpm; docs/plots.md)")
    p.add_argument("--ti-eps", type=float, default=None, metavar="E",
                   help="Total Instability: inner and outer eccentricity above E (default 0.85)")


def _options(args) -> dict:
    out = {}
    if args.window is not None:
        out["window_s"] = args.window
    if args.rel_threshold is not None:
        out["rel_threshold"] = args.rel_threshold
    if args.ti_eps is not None:
        out["ti_eps"] = args.ti_eps
    return out


def register(subparsers) -> None:
    a = subparsers.add_parser(
        "analyze", help="classify a run-up: speed ranges of sub-synchronous whirl, responses (JSON)",
        description="Split the run-up in RESULTS_DIR into synchronous, Sub1, Sub2, Sub3 and Total "
                    "Instability ranges (onset/end speed, frequency, amplitude), compute the scalar "
                    "responses, write analysis.json and print a table (docs/analysis.md).")
    a.add_argument("results_dir", help="directory with results.h5 (or the file itself)")
    a.add_argument("--json", default=None, metavar="FILE", help="output file (default: RESULTS_DIR/analysis.json)")
    a.add_argument("--plots", action="store_true", help="also write the analysis plots (RESULTS_DIR/analysis/)")
    _add_options(a)
    a.set_defaults(func=cmd_analyze)

    r = subparsers.add_parser(
        "report", help="write a one-page HTML report of a run (figures + classification)",
        description="Analyse RESULTS_DIR, write analysis.json, the analysis plots and report.html.")
    r.add_argument("results_dir", help="directory with results.h5 (or the file itself)")
    r.add_argument("--out", default=None, metavar="FILE", help="HTML file (default: RESULTS_DIR/report.html)")
    _add_options(r)
    r.set_defaults(func=cmd_report)


def _write_json(result, path: Path) -> Path:
    import json

    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
    return path


def cmd_analyze(args) -> int:
    from orchestrator.cosim.results import results_path
    from orchestrator.analysis.runup import ANALYSIS_FILE, format_table, run_analysis

    src = results_path(args.results_dir)
    result, run, cl, notes = run_analysis(src, **_options(args))
    dst = _write_json(result, Path(args.json) if args.json else src.parent / ANALYSIS_FILE)
    print(format_table(result))
    for n in notes:
        print(f"note: {n}", file=sys.stderr)
    if args.plots:
        from orchestrator.analysis.analysis_plots import analysis_plots

        files = analysis_plots(src, result=result, run=run, classified=cl, channels=args.channel,
                               times=args.orbit_time or None, speed_unit=args.speed_unit)
        print(f"plots:    {len(files)} files in {files[0].parent}" if files else "plots:    none")
    print(f"analysis: {dst}")
    return 0


def cmd_report(args) -> int:
    from orchestrator.analysis.report import write_report

    path = write_report(args.results_dir, out=args.out, channels=args.channel, times=args.orbit_time or None,
                        speed_unit=args.speed_unit, **_options(args))
    print(f"report:   {path}")
    return 0
