"""Run-up analysis: classification of the speed ranges and scalar responses of a run.

``analyze(results_dir, **options) -> dict`` reads ``results.h5`` (orchestrator.cosim.results) and
returns the object of the public contract "frb-cosim analysis 1" (docs/analysis.md);
``write_analysis`` writes it as ``analysis.json``. The spectra are in :mod:`.spectra`, the
classification method in :mod:`.classification`.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from orchestrator.analysis.classification import Classified, build_ranges, classify_windows, finite_or_none, sync_track
from orchestrator.analysis.options import SUB_KINDS, options_from
from orchestrator.analysis.run_data import RunData, _param, load_run
from orchestrator.cosim.results import results_path

FORMAT = "frb-cosim analysis 1"
ANALYSIS_FILE = "analysis.json"


def responses(run: RunData, ranges, cl: Classified | None) -> dict:
    out = {}
    for kind in SUB_KINDS:
        rs = [r for r in ranges if r["kind"] == kind]
        out[f"{kind}.amplitude_m"] = float(max((r["amplitude_m"] for r in rs), default=0.0))
        out[f"{kind}.duration_s"] = float(sum(r["end_time_s"] - r["onset_time_s"] for r in rs))
        out[f"{kind}.onset_speed_hz"] = rs[0]["onset_speed_hz"] if rs else None
        out[f"{kind}.end_speed_hz"] = max(rs, key=lambda r: r["end_time_s"])["end_speed_hz"] if rs else None
    if cl is not None and cl.sync_amp:
        out["synchronous.amplitude_m"] = float(np.nanmax(sync_track(cl, ranges)[0]))
    r = run.results
    names = run.channels
    meta_b = (run.info.get("metadata", {}) or {}).get("bearings", {}) or {}
    comps = (run.info.get("metadata", {}) or {}).get("components", {}) or {}
    eps_all, h_all = [], []
    for b in meta_b:
        fixed = bool(_param(comps, b, "ring.fixed"))
        for film in ("inner", "outer"):
            if film == "outer" and fixed:
                continue          # a fixed ring has no outer film
            if f"{b}.{film}.eps" in names:
                v = float(np.max(r[f"{b}.{film}.eps"]))
                out[f"eps_max.{b}.{film}"] = v
                eps_all.append(v)
            if f"{b}.{film}.h_min" in names:
                v = float(np.min(r[f"{b}.{film}.h_min"]))
                out[f"h_min_m.{b}.{film}"] = v
                h_all.append(v)
    if eps_all:
        out["eps_max"] = max(eps_all)
    if h_all:
        out["h_min_m"] = min(h_all)
    t = run.t
    last = t >= t[0] + 0.9 * (t[-1] - t[0])
    for b in meta_b:
        fixed = bool(_param(comps, b, "ring.fixed"))
        if f"{b}.ring.speed_ratio" in names:
            out[f"ring_speed_ratio.{b}"] = float(np.mean(r[f"{b}.ring.speed_ratio"][last]))
        elif fixed:
            out[f"ring_speed_ratio.{b}"] = 0.0
        elif f"{b}.ring.omega" in names:
            om = run.omega[last]
            ok = np.abs(om) > 0
            if ok.any():
                out[f"ring_speed_ratio.{b}"] = float(np.mean(r[f"{b}.ring.omega"][last][ok] / om[ok]))
    pl = [b for b in meta_b if f"{b}.power_loss" in names]
    if pl:
        tot = np.zeros(len(r))
        for b in pl:
            p = np.asarray(r[f"{b}.power_loss"], dtype=float)
            out[f"power_loss_max_W.{b}"] = float(np.max(p))
            out[f"power_loss_mean_W.{b}"] = _time_mean(t, p)
            tot += p
        out["power_loss_max_W"] = float(np.max(tot))
        out["power_loss_mean_W"] = _time_mean(t, tot)
    return {k: (finite_or_none(v) if isinstance(v, float) else v) for k, v in out.items()}


def _time_mean(t, x) -> float:
    if len(t) < 2 or t[-1] <= t[0]:
        return float(np.mean(x))
    return float(np.trapezoid(x, t) / (t[-1] - t[0])) if hasattr(np, "trapezoid") else \
        float(np.trapz(x, t) / (t[-1] - t[0]))


# ----------------------------------------------------------------------------------- public API

def run_analysis(results_dir, **options):
    """Full analysis: (contract dict, RunData, Classified or None, notes)."""
    opt = options_from(**options)
    run = load_run(results_dir)
    notes = list(run.notes)
    if run.info["status"] != "completed":
        notes.append(f"run status is {run.info['status']}"
                     + (f" ({run.info['message']})" if run.info.get("message") else "")
                     + ": analysed up to its last recorded row")
    cl = classify_windows(run, opt)
    if cl is None:
        if run.bearings:
            notes.append(f"record too short for one analysis window ({len(run.t)} rows, "
                         f"{run.t[-1] - run.t[0]:.3g} s): no speed ranges")
        ranges = []
    else:
        ranges = build_ranges(run, cl, opt)
        w = cl.windows
        n_ok = int(np.sum(w.f_shaft * w.T >= opt.min_revolutions))
        if n_ok < len(w.starts):
            notes.append(f"{len(w.starts) - n_ok} of {len(w.starts)} windows ({w.T * 1e3:.3g} ms) hold fewer "
                         f"than {opt.min_revolutions:g} shaft revolutions (below "
                         f"{opt.min_revolutions / w.T:.0f} Hz) and were not searched for "
                         "sub-synchronous whirl")
    md = run.info.get("metadata", {}) or {}
    sp = run.speed_hz
    result = {
        "format": FORMAT,
        "results": str(run.path.resolve()),
        "title": md.get("title") or "",
        "status": run.info["status"],
        "shaft_speed_channel": run.speed_channel,
        "speed_range_hz": [float(np.min(sp)), float(np.max(sp))],
        "ranges": ranges,
        "responses": responses(run, ranges, cl),
    }
    return result, run, cl, notes


def analyze(results_dir, **options) -> dict:
    """The analysis of a run (contract "frb-cosim analysis 1", docs/analysis.md)."""
    return run_analysis(results_dir, **options)[0]


def write_analysis(results_dir, json_path=None, **options) -> Path:
    """Analyse and write RESULTS_DIR/analysis.json (or ``json_path``); returns the path."""
    result = analyze(results_dir, **options)
    path = Path(json_path) if json_path else results_path(results_dir).parent / ANALYSIS_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
    return path


def format_table(result: dict) -> str:
    """A short text table of the ranges."""
    lines = [f"{result['title'] or '(untitled)'}  [{result['status']}]  shaft speed "
             f"{result['speed_range_hz'][0]:.0f} ... {result['speed_range_hz'][1]:.0f} Hz"]
    hdr = f"{'kind':<17}{'t on [s]':>9}{'t end [s]':>10}{'on [Hz]':>9}{'end [Hz]':>9}" \
          f"{'f [Hz]':>9}{'f/fJ':>7}{'amp [um]':>10}  bearing"
    lines.append(hdr)
    for r in result["ranges"]:
        lines.append(f"{r['kind']:<17}{r['onset_time_s']:>9.3f}{r['end_time_s']:>10.3f}"
                     f"{r['onset_speed_hz']:>9.0f}{r['end_speed_hz']:>9.0f}{r['frequency_hz']:>9.1f}"
                     f"{r['frequency_ratio']:>7.3f}{1e6 * r['amplitude_m']:>10.3f}  {r['bearing']}")
    if not result["ranges"]:
        lines.append("(no speed ranges)")
    return "\n".join(lines)


def whirl_summary(result: dict) -> str:
    """One line for a run summary: which sub-synchronous (whirl) ranges the classification
    found, with their speed range [rpm], frequency ratio and bearing; or that there were none."""
    sub = [r for r in result["ranges"] if r["kind"] != "synchronous"]
    lo, hi = (60.0 * v for v in result["speed_range_hz"])
    if not sub:
        return f"none: synchronous response only, {lo:,.0f} .. {hi:,.0f} rpm"
    parts = []
    for r in sub:
        parts.append(f"{r['kind']} {r['frequency_ratio']:.3f}x from {60 * r['onset_speed_hz']:,.0f} to "
                     f"{60 * r['end_speed_hz']:,.0f} rpm ({r['bearing']}, {1e6 * r['amplitude_m']:.2g} um)")
    return "; ".join(parts)

