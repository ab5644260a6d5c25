"""One-page HTML report of a run: run information, the classification of the run-up, the scalar
responses and the analysis figures (PNG embedded, so the page is one self-contained file; the
PDFs are linked).

``write_report(results_dir, out=None, **options)`` analyses the run (orchestrator.analysis.runup),
writes RESULTS_DIR/analysis.json and the plots (orchestrator.analysis.analysis_plots, RESULTS_DIR/analysis/)
and the page (default RESULTS_DIR/report.html).
"""
from __future__ import annotations

import base64
import datetime as _dt
import html
import json
import os
from pathlib import Path

import numpy as np

from orchestrator.analysis import units as U
from orchestrator.analysis.runup import whirl_summary
from orchestrator.cosim.results import results_path

_CSS = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1300px; color: #222; }
h1 { font-size: 1.5em; margin-bottom: 0.2em; } h2 { font-size: 1.15em; margin-top: 1.4em;
border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; font-size: 0.88em; margin: 0.4em 0; }
td, th { border: 1px solid #ccc; padding: 2px 8px; text-align: right; }
th { background: #f0f0f0; } td.l, th.l { text-align: left; }
.note { color: #8a4b00; font-size: 0.9em; } figure { margin: 0.8em 0; }
figure img { max-width: 100%; border: 1px solid #ddd; } figcaption { font-size: 0.85em; color: #555; }
.kind { font-weight: bold; } .cols { display: flex; gap: 2em; flex-wrap: wrap; }
"""

_FIGURES = (
    ("waterfall_", "Waterfall (cascade and top view) with the order lines 1x, 0.5x, 0.5 (omega_J + omega_R) "
                   "and 0.5 omega_R"),
    ("bode", "1x amplitude and phase lag against shaft speed (Bode plot)"),
    ("amplitudes", "Overall, 1x and sub-synchronous whirl amplitude against shaft speed"),
    ("eccentricities", "Film eccentricities against shaft speed (classified ranges shaded)"),
    ("ring_speed_ratios", "Ring speed ratios"),
    ("omega_eff", "Effective hydrodynamic angular velocities of the films over the shaft angular velocity "
                  "([Schweizer] eq. A.9)"),
    ("orbits", "Journal orbits relative to the housing at the middle of each range and at evenly spaced speeds"),
    ("force_spectra", "Bearing force spectra ([RotorNoise] Fig. 5)"),
    ("campbell", "Campbell diagram of the system with the floating ring bearings linearized at each speed "
     "(the rotor file's linear bearings if the system cannot be rebuilt) with the measured "
                 "sub-synchronous tracks"),
)


def _e(x) -> str:
    return html.escape(str(x))


def _fmt(v, unit_scale=1.0, digits=4) -> str:
    if v is None:
        return "&ndash;"
    if isinstance(v, float):
        return f"{v * unit_scale:.{digits}g}"
    return _e(v)


def _ranges_table(result, unit) -> str:
    su = U.speed_unit_name(unit)
    rows = ["<tr><th class='l'>kind</th><th>onset [s]</th><th>end [s]</th>"
            f"<th>onset [{su}]</th><th>end [{su}]</th><th>frequency [Hz]</th><th>f / f<sub>J</sub></th>"
            "<th>amplitude [&micro;m]</th><th class='l'>bearing</th><th class='l'>channel</th></tr>"]
    for r in result["ranges"]:
        rows.append(
            f"<tr><td class='l kind'>{_e(r['kind'])}</td><td>{r['onset_time_s']:.3f}</td>"
            f"<td>{r['end_time_s']:.3f}</td><td>{float(U.speed_from_hz(r['onset_speed_hz'], unit)):.0f}</td>"
            f"<td>{float(U.speed_from_hz(r['end_speed_hz'], unit)):.0f}</td>"
            f"<td>{r['frequency_hz']:.1f}</td><td>{r['frequency_ratio']:.3f}</td>"
            f"<td>{U.UM_PER_M * r['amplitude_m']:.3f}</td><td class='l'>{_e(r['bearing'])}</td>"
            f"<td class='l'>{_e(r['channel'])}</td></tr>")
    if not result["ranges"]:
        rows.append("<tr><td class='l' colspan='10'>no speed ranges (see the notes)</td></tr>")
    return "<table>" + "".join(rows) + "</table>"


def _responses_table(resp, unit) -> str:
    """The responses in engineering units (um, the speed unit, W), with readable names."""
    rows = ["<tr><th class='l'>response</th><th>value</th><th class='l'>unit</th></tr>"]
    for k, v in resp.items():
        name, value, u = U.response_display(k, v, unit)
        rows.append(f"<tr><td class='l' title='{_e(k)}'>{_e(name)}</td><td>{_fmt(value)}</td>"
                    f"<td class='l'>{_e(u)}</td></tr>")
    return "<table>" + "".join(rows) + "</table>"


def _short_path(p) -> str:
    """A path as the report shows it: relative to the working directory when inside it, else its
    last two parts (no absolute machine paths in a page that is passed around)."""
    if not p:
        return ""
    p = Path(str(p))
    try:
        return str(p.resolve().relative_to(Path.cwd().resolve()))
    except (ValueError, OSError):
        return str(Path(*p.parts[-2:])) if len(p.parts) >= 2 else p.name


def _info_table(result, info, run, unit) -> str:
    md = info.get("metadata", {}) or {}
    sim = md.get("simulation", {}) or {}
    master = md.get("master", {}) or {}
    t = run.t
    lo, hi = result["speed_range_hz"]
    items = [
        ("results", _short_path(result["results"])),
        ("system file", _short_path(md.get("system_path")) or "(embedded default)"),
        ("status", result["status"] + (f" &ndash; {_e(info['message'])}" if info.get("message") else "")),
        ("rows", f"{info['rows']} (t = {t[0]:.4g} ... {t[-1]:.4g} s)"),
        ("macro step / output interval", f"{_us(sim.get('macro_step'))} / {_us(sim.get('output_interval'))}"),
        ("master", f"{master.get('algorithm', '?')}, extrapolation {master.get('extrapolation', '?')}"),
        ("shaft speed", f"{U.format_speed(lo, unit)} ... {U.format_speed(hi, unit)} ({result['shaft_speed_channel']})"),
        ("sub-synchronous whirl", whirl_summary(result, unit)),
        ("bearings", ", ".join(f"{b.name} ({'fixed ring' if b.fixed else 'floating ring'}) on {b.rotor}.{b.station}"
                               for b in run.bearings) or "none"),
        ("versions", ", ".join(f"{k} {v}" for k, v in (info.get("versions") or {}).items())),
    ]
    return "<table>" + "".join(f"<tr><th class='l'>{_e(k)}</th><td class='l'>{v if k == 'status' else _e(v)}</td></tr>"
                               for k, v in items) + "</table>"


def _us(v) -> str:
    return f"{1e6 * v:.4g} \u00b5s" if isinstance(v, (int, float)) else "?"


def speed_ripple(t, w):
    """(mean [rad/s], amplitude [rad/s], frequency [Hz]) of the strongest line of the speed after
    removing a quadratic trend (Hann-windowed spectrum, zero-padded 8x); amplitude/frequency None
    for fewer than 16 rows."""
    t, w = np.asarray(t, float), np.asarray(w, float)
    if t.size < 16 or not np.ptp(t) > 0:
        return float(np.mean(w)), None, None
    u = (t - t[0]) / np.ptp(t)
    r = w - np.polyval(np.polyfit(u, w, 2), u)
    win = np.hanning(t.size)
    n = 8 * t.size
    spec = np.abs(np.fft.rfft(r * win, n)) * 2.0 / win.sum()
    f = np.fft.rfftfreq(n, np.median(np.diff(t)))
    i = int(np.argmax(spec[1:]) + 1)
    fi = float(f[i])
    if 1 <= i < spec.size - 1 and spec[i - 1] > 0 and spec[i + 1] > 0:  # parabola through the log spectrum
        lm, l0, lp = np.log(spec[i - 1:i + 2])
        den = lm - 2 * l0 + lp
        if den < 0:
            fi += 0.5 * (lm - lp) / den * (f[1] - f[0])
    return float(np.mean(w)), line_amplitude(t, w, fi), fi


def line_amplitude(t, y, f) -> float:
    """Amplitude of the f [Hz] line of y (least squares with a quadratic trend)."""
    t = np.asarray(t, float)
    u = (t - t[0]) / max(np.ptp(t), 1e-300)
    M = np.column_stack([np.ones_like(u), u, u * u, np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)])
    c, *_ = np.linalg.lstsq(M, np.asarray(y, float), rcond=None)
    return float(np.hypot(c[3], c[4]))


def _speed_table(run) -> str:
    """Speed, its ripple, the bearing friction power, and the response to a housing excitation
    (recorded ``*.housing.x/y`` channels): engine couplings (docs/engine_coupling.md)."""
    res, names = run.results, set(run.results.dtype.names)
    t = run.t
    mean, amp, freq = speed_ripple(t, run.omega)
    rows = [("shaft speed mean", f"{mean:.6g} rad/s ({mean * 30.0 / np.pi:.6g} rpm)")]
    if amp is not None:
        rows.append(("speed ripple (strongest line, trend removed)", f"{amp:.4g} rad/s at {freq:.4g} Hz"))
    for ch in sorted(n for n in names if n.endswith("bearing_friction.power")):
        v = np.asarray(res[ch][1:], float)
        if v.size:
            rows.append((f"{ch} mean / min / max", f"{v.mean():.4g} / {v.min():.4g} / {v.max():.4g} W"))
    housing = [n for n in sorted(names) if n.endswith((".housing.x", ".housing.y"))
               and np.ptp(np.asarray(res[n], float)) > 0]
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    notes = []
    if housing and t.size >= 16:
        _m, a_h, f_h = speed_ripple(t, res[housing[0]])
        if f_h:
            a_h = max(line_amplitude(t, res[n], f_h) for n in housing)
            rows.append(("housing excitation", f"{a_h * 1e6:.4g} um at {f_h:.4g} Hz ({', '.join(housing)})"))
            rotor = run.speed_channel.rsplit(".", 1)[0] + "."
            pts = sorted(n[:-2] for n in names if n.startswith(rotor) and n.endswith(".x") and f"{n[:-2]}.y" in names
                         and not any(k in n for k in (".housing.", ".ring.", ".mount.")))
            for pt in pts:
                ax, ay = (line_amplitude(t, res[f"{pt}.{c}"], f_h) for c in "xy")
                rows.append((f"{pt} response at {f_h:.4g} Hz (x, y)",
                             f"{ax * 1e6:.4g}, {ay * 1e6:.4g} um ({max(ax, ay) / a_h:.3g} x the housing)"))
    if dt > 0 and mean / (2 * np.pi) > 0.25 / dt:
        notes.append(f"rows every {dt * 1e6:.4g} us sample the shaft speed {mean / (2 * np.pi):.4g} Hz fewer than "
                     f"4 times a revolution: the orbit spectra, the classification of the sub-synchronous "
                     f"response and the whirl amplitudes below are aliased; record a run at an output_interval "
                     f"of at most {0.25 / (mean / (2 * np.pi)) * 1e6:.3g} us for them (docs/engine_coupling.md)")
    return ("<table>" + "".join(f"<tr><th class='l'>{_e(k)}</th><td class='l'>{_e(v)}</td></tr>"
                                for k, v in rows) + "</table>"
            + "".join(f"<p class='note'>note: {_e(n)}</p>" for n in notes))


def _figure_html(png: Path, html_dir: Path, caption: str) -> str:
    data = base64.b64encode(png.read_bytes()).decode("ascii")
    pdf = png.with_suffix(".pdf")
    link = ""
    if pdf.is_file():
        rel = os.path.relpath(pdf, html_dir)
        link = f' &middot; <a href="{_e(rel)}">PDF</a>'
    return (f"<figure><img alt='{_e(png.stem)}' src='data:image/png;base64,{data}'>"
            f"<figcaption>{_e(png.stem)}: {_e(caption)}{link}</figcaption></figure>")


def build_html(result, info, run, notes, pngs, html_dir, speed_unit=U.DEFAULT_SPEED_UNIT) -> str:
    figs = []
    for prefix, caption in _FIGURES:
        for p in [q for q in pngs if q.name.startswith(prefix)]:       # in the order written
            figs.append(_figure_html(p, html_dir, caption))
    note_html = "".join(f"<p class='note'>note: {_e(n)}</p>" for n in notes)
    title = result["title"] or "(untitled run)"
    now = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{_e(title)} &ndash; frb-cosim report</title>
<style>{_CSS}</style></head><body>
<h1>{_e(title)}</h1>
<p>frb-cosim run-up report, written {now}. Classification method and kinds: docs/analysis.md
(synchronous; Sub1/Sub2 inner-film whirl exciting the conical/translational forward mode near
0.5 (&omega;<sub>J</sub> + &omega;<sub>R</sub>); Sub3 outer-film whirl near 0.5 &omega;<sub>R</sub>;
Total Instability: inner and outer whirl at one frequency with eccentricities near 1, [Schweizer] &sect;3).</p>
<h2>Run</h2>{_info_table(result, info, run, speed_unit)}{note_html}
<h2>Speed and friction</h2>{_speed_table(run)}
<h2>Classification of the run-up</h2>{_ranges_table(result, speed_unit)}
<h2>Responses</h2><div class="cols">{_responses_table(result["responses"], speed_unit)}</div>
<h2>Figures</h2>{''.join(figs) or '<p>no figures</p>'}
</body></html>
"""


def _strip_paths(text: str, results_dir: Path) -> str:
    """A note without the absolute path of the results directory."""
    for p in {str(results_dir.resolve()), str(results_dir)}:
        text = text.replace(p + os.sep, "").replace(p, ".")
    return text


def write_report(results_dir, out=None, *, channels=(), times=None, speed_unit=U.DEFAULT_SPEED_UNIT,
                 **options) -> Path:
    """Analyse the run, write analysis.json, the plots (extra waterfalls of ``channels``, orbits
    at ``times`` [s]) and the HTML page; returns the page."""
    from orchestrator.analysis.analysis_plots import analysis_plots
    from orchestrator.analysis.runup import ANALYSIS_FILE, run_analysis

    src = results_path(results_dir)
    result, run, cl, notes = run_analysis(src, **options)
    for ch in channels or ():
        if ch not in run.channels:
            raise KeyError(f"channel {ch} was not recorded")
    (src.parent / ANALYSIS_FILE).write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
    out = Path(out) if out else src.parent / "report.html"
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        files = analysis_plots(src, result=result, run=run, classified=cl, channels=channels, times=times,
                               speed_unit=speed_unit)
    except Exception as exc:  # noqa: BLE001 - the page still shows the classification
        files = []
        notes = notes + [f"plots failed: {type(exc).__name__}: {exc}"]
    pngs = [f for f in files if f.suffix == ".png"]
    notes = [_strip_paths(n, src.parent) for n in notes]
    out.write_text(build_html(result, run.info, run, notes, pngs, out.parent.resolve(), speed_unit))
    return out
