"""Analysis of a finished (or partly finished) study directory: sensitivity, response surfaces, SOM.

:func:`analyze_study` reads ``STUDY_OUT/study.parquet`` and ``study.json`` and writes into
``STUDY_OUT/analysis/``: ``sensitivity.json`` ([Koutsovasilis] App. A.1, orchestrator.study.sensitivity),
``response_surfaces.json`` (orchestrator.study.response_surface), ``som.json`` ([Koutsovasilis] App. A.2,
orchestrator.study.som) and the plots of orchestrator.study.plots. A part that cannot be computed
(too few completed runs for the number of variables, ...) is reported in the returned ``errors``
and the others are still written.
"""
from __future__ import annotations

import json
from pathlib import Path

ANALYSIS_DIR = "analysis"


def analyze_study(study_out, *, responses=None, response_scaling: str = "range", degree: str = "auto",
                  som_seed: int = 0, plots: bool = True) -> dict:
    from orchestrator.study.response_surface import study_surfaces, surfaces_json
    from orchestrator.study.runner import load_study_table
    from orchestrator.study.sensitivity import study_sensitivity
    from orchestrator.study.som import som_json, study_som

    out = Path(study_out)
    df, meta = load_study_table(out)
    dst = out / ANALYSIS_DIR
    dst.mkdir(exist_ok=True)
    files, errors = [], {}
    n_done = int((df["status"] == "completed").sum())
    title = meta.get("title", "")
    sens = fits = som = None
    try:
        sens = study_sensitivity(df, meta, responses, response_scaling)
        files.append(_write_json(dst / "sensitivity.json", sens))
    except ValueError as exc:
        errors["sensitivity"] = str(exc)
    try:
        fits = study_surfaces(df, meta, responses, degree)
        files.append(_write_json(dst / "response_surfaces.json", surfaces_json(fits)))
    except ValueError as exc:
        errors["response_surfaces"] = str(exc)
    try:
        som = study_som(df, meta, responses, seed=som_seed)
        files.append(_write_json(dst / "som.json", som_json(som)))
    except ValueError as exc:
        errors["som"] = str(exc)
    if plots:
        from orchestrator.study import plots as P

        if sens is not None:
            files.append(P.sensitivity_plot(sens, dst / "sensitivity.png", title))
        if fits is not None:
            files += P.response_surface_plots(fits, sens, meta, dst)
        if som is not None:
            files.append(P.som_plot(som, dst / "som_component_planes.png", title))
    return {"completed_runs": n_done, "runs": int(len(df)), "files": files, "errors": errors,
            "sensitivity": sens}


def _write_json(path: Path, obj) -> Path:
    path.write_text(json.dumps(_clean(obj), indent=1, allow_nan=False), encoding="utf-8")
    return path


def _clean(obj):
    import math

    import numpy as np

    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def format_sensitivity(sens: dict) -> str:
    """The percentages as a small table, largest first."""
    rows = sorted(sens["percent"].items(), key=lambda kv: -kv[1])
    w = max(len(k) for k, _ in rows)
    lines = [f"sensitivity ([Koutsovasilis] App. A.1, {sens['n_runs']} runs, responses scaled by "
             f"{sens['response_scaling']}):"]
    lines += [f"  {k:<{w}}  {v:5.1f} %" for k, v in rows]
    if sens.get("dropped_responses"):
        lines.append("  constant over the runs (left out): " + ", ".join(sens["dropped_responses"]))
    if sens.get("missing_responses"):
        lines.append("  missing in some completed run (left out): " + ", ".join(sens["missing_responses"]))
    return "\n".join(lines)
