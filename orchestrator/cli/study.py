"""``frb-cosim study`` and ``frb-cosim study-analyze``: parameter studies (docs/study_file.md).

``frb-cosim study STUDY_FILE [--scheduler ADDRESS | --workers N] [--out DIR] [--fmu-dir DIR]
[--retry-failed] [--dry-run] [--no-analysis] [--no-progress]`` runs every run of the study's
design that has no record in ``DIR`` yet (default ``results/studies/<study file name>``), one
co-simulation per dask task, on a LocalCluster of N worker processes (default: the machine's
cores) or on the existing cluster whose scheduler is at ADDRESS (docs/cluster.md); writes
``DIR/study.parquet`` and, unless ``--no-analysis``, the analysis of ``study-analyze``.
Exit code 0 when every run completed, 1 when some failed (they are recorded), 130 interrupted.

``frb-cosim study-analyze STUDY_OUT [--responses R ...] [--response-scaling range|std|none]
[--degree auto|linear|quadratic] [--no-plots]`` (re)computes the sensitivity ([Koutsovasilis] App.
A.1), response surfaces and self-organizing map of a study directory into ``STUDY_OUT/analysis/``.
"""
from __future__ import annotations

import sys
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "study", help="run a parameter study (design of experiments) on dask.distributed",
        description="Run the co-simulations of a study file (docs/study_file.md) as dask tasks, one fresh "
                    "process per run; resumable (finished runs are skipped); writes OUT/study.parquet and "
                    "the study analysis.")
    p.add_argument("study_file", help="study file (TOML, docs/study_file.md)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of an existing dask scheduler, e.g. tcp://10.0.0.5:8786 (docs/cluster.md); "
                        "default: a LocalCluster on this machine")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of the LocalCluster (default: the number of cores)")
    p.add_argument("--out", default=None, metavar="DIR", help="study output directory "
                   "(default: results/studies/<study file name>)")
    p.add_argument("--fmu-dir", default=None, metavar="DIR", help="build cache for the built-in FMUs "
                   "(must be shared with the workers of a remote cluster)")
    p.add_argument("--retry-failed", action="store_true", help="run failed runs again (default: skip them too)")
    p.add_argument("--dry-run", action="store_true", help="print the design (run ids and values) and exit")
    p.add_argument("--no-analysis", action="store_true", help="do not analyze the study after the runs")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_study)

    a = subparsers.add_parser(
        "study-analyze", help="sensitivity, response surfaces and SOM of a study directory",
        description="Redundancy-analysis sensitivity ([Koutsovasilis] App. A.1), quadratic response surfaces and a "
                    "self-organizing map ([Koutsovasilis] App. A.2) of the completed runs of a study; JSON and PNG "
                    "files in STUDY_OUT/analysis/.")
    a.add_argument("study_out", help="study output directory (with study.parquet)")
    a.add_argument("--responses", nargs="+", default=None, metavar="R",
                   help="responses to analyze (default: the study file's responses)")
    a.add_argument("--response-scaling", choices=("range", "std", "none"), default="range",
                   help="scaling of each response before the sensitivity regression (default: range, to [0, 1])")
    a.add_argument("--degree", choices=("auto", "linear", "quadratic"), default="auto",
                   help="response-surface polynomial (default auto: quadratic when there are enough runs)")
    a.add_argument("--no-plots", action="store_true", help="JSON only")
    a.set_defaults(func=cmd_study_analyze)


def cmd_study(args) -> int:
    from orchestrator.study.runner import run_study
    from orchestrator.study.sampling import run_id
    from orchestrator.study.study_file import load_study_file

    path = Path(args.study_file)
    study = load_study_file(path)
    design = study.design()
    if args.dry_run:
        names = study.parameter_names
        print(f"{study.title}: {len(design)} runs ({study.sampling.method}); system {study.system_path}")
        print("run_id         " + "  ".join(names))
        for values in design:
            print(f"{run_id(values)}  " + "  ".join(f"{_fmt(values[n]):>{max(len(n), 10)}}" for n in names))
        return 0
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    out = Path(args.out) if args.out else Path("results") / "studies" / path.stem
    print(f"frb-cosim study: {path} -> {out} ({len(design)} runs)", file=sys.stderr)
    result = run_study(study, out, scheduler=args.scheduler, workers=args.workers, progress=not args.no_progress,
                       retry_failed=args.retry_failed, fmu_dir=args.fmu_dir)
    print(result.format())
    if not args.no_analysis:
        _analyze(out)
    return 0 if result.n_failed == 0 else 1


def cmd_study_analyze(args) -> int:
    return _analyze(Path(args.study_out), responses=args.responses, response_scaling=args.response_scaling,
                    degree=args.degree, plots=not args.no_plots)


def _analyze(out: Path, **kw) -> int:
    from orchestrator.study.analyze import analyze_study, format_sensitivity

    res = analyze_study(out, **kw)
    print(f"analysis of {res['completed_runs']} completed runs of {res['runs']}:")
    if res["sensitivity"] is not None:
        print(format_sensitivity(res["sensitivity"]))
    for part, msg in res["errors"].items():
        print(f"  {part}: not computed: {msg}")
    if res["files"]:
        print("files:      " + ", ".join(str(Path(f).relative_to(out)) for f in res["files"]))
    return 0


def _fmt(v) -> str:
    return f"{v:.6g}" if isinstance(v, float) else repr(v)
