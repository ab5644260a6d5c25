"""The plot files of ``frb-cosim analyze --plots`` and the report (each written as PNG and PDF).

The figures themselves are built by :mod:`.figures` (matplotlib Figures, no pyplot, the
process's backend untouched); this module only chooses which figures a run gets and writes
them.  :func:`analysis_plots` writes them all for a results directory (default
RESULTS_DIR/analysis/): the waterfall of the first probe, the full-spectrum waterfall of each
bearing's journal whirl with the classified peaks, Bode plot, total and sub-synchronous
amplitudes, eccentricities, ring speed ratios, effective angular velocities, orbits at chosen
speeds, bearing force spectra and the Campbell diagram.  Plots whose channels were not
recorded are skipped.  Units: docs/plots.md.
"""
from __future__ import annotations

from pathlib import Path

from orchestrator.analysis import figures as F
from orchestrator.analysis import units as U
from orchestrator.analysis.figures import (KIND_COLORS, decimate, measured_tracks, pool_columns,  # noqa: F401
                                           rotor_definition, waterfall_channel)

FORMATS = ("png", "pdf")


def save(fig, stem: Path, formats=FORMATS, dpi=110) -> list[Path]:
    """Write ``fig`` (a Figure, or None: nothing) as stem.png, stem.pdf; returns the files."""
    if fig is None:
        return []
    out = []
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    for ext in formats:
        p = stem.parent / f"{stem.name}.{ext}"        # channel names contain dots
        fig.savefig(p, dpi=dpi)
        out.append(p)
    return out


def default_orbit_times(result, run, n_max=6) -> list[float]:
    """Times of the orbit windows: where the shaft reaches :func:`.figures.default_orbit_speeds_hz`
    (the middle of every classified range, filled up with evenly spaced speeds)."""
    return [F.time_at_speed(run, s) for s in F.default_orbit_speeds_hz(run, result, n_max)]


def plot_orbits(run, stem, times, *, revolutions=10.0, speed_unit=U.DEFAULT_SPEED_UNIT, formats=FORMATS,
                **kw) -> list[Path]:
    return save(F.orbits(run, times=times, revolutions=revolutions, speed_unit=speed_unit, **kw), stem, formats)


def plot_film_channels(run, stem, quantity, *, result=None, speed_unit=U.DEFAULT_SPEED_UNIT,
                       formats=FORMATS) -> list[Path]:
    """Per bearing, inner and outer film ``quantity`` ("eps" or "omega_eff") against shaft speed."""
    fn = F.eccentricities if quantity == "eps" else F.omega_eff
    return save(fn(run, result=result, speed_unit=speed_unit), stem, formats)


def plot_ring_speed_ratios(run, stem, *, result=None, speed_unit=U.DEFAULT_SPEED_UNIT, formats=FORMATS):
    return save(F.ring_speed_ratio(run, result=result, speed_unit=speed_unit), stem, formats)


def plot_force_spectra(run, stem, *, window_s=None, speed_unit=U.DEFAULT_SPEED_UNIT, formats=FORMATS):
    return save(F.force_spectra(run, window_s=window_s, speed_unit=speed_unit), stem, formats)


def plot_campbell_tracks(run, stem, *, classified=None, result=None, n_modes=8, n_speeds=13,
                         speed_unit=U.DEFAULT_SPEED_UNIT, formats=FORMATS) -> list[Path]:
    return save(F.campbell(run, classified=classified, result=result, n_modes=n_modes, n_speeds=n_speeds,
                           speed_unit=speed_unit), stem, formats)


def analysis_figures(run, *, result=None, classified=None, times=None, speeds_hz=None, channels=None,
                     speed_unit=U.DEFAULT_SPEED_UNIT, campbell_speeds=13):
    """(file stem, Figure or None) of every analysis figure of a run, in the report's order."""
    for ch in channels or ():
        if ch not in run.channels:
            raise KeyError(f"channel {ch} was not recorded (channels: {', '.join(sorted(run.channels))})")
    if len(run.t) < 2:
        return
    win = classified.windows.T if classified is not None else None
    tracks = measured_tracks(classified, result)
    main = waterfall_channel(run)
    su = dict(speed_unit=speed_unit)
    if main:
        yield f"waterfall_{main}", F.waterfall(run, channel=main, window_s=win, **su)
    for b in run.bearings:
        yield f"waterfall_{b.name}_whirl", F.waterfall(
            run, b.z, channel=b.channel, label="whirl amplitude", window_s=win, tracks=tracks,
            title=f"{b.name}: full spectrum of the journal whirl x + i y relative to the housing, classified peaks",
            **su)
    for ch in channels or ():
        yield f"waterfall_{ch}", F.waterfall(run, channel=ch, label=ch, scale=1.0,
                                             unit=run.info["units"].get(ch, "") or "-", window_s=win, **su)
    yield "bode", F.bode(run, window_s=win, result=result, **su)
    yield "amplitudes", F.amplitudes(run, window_s=win, result=result, **su)
    yield "eccentricities", F.eccentricities(run, result=result, **su)
    yield "ring_speed_ratios", F.ring_speed_ratio(run, result=result, **su)
    yield "omega_eff", F.omega_eff(run, result=result, **su)
    yield "orbits", F.orbits(run, speeds_hz, times=times, result=result, **su)
    yield "force_spectra", F.force_spectra(run, window_s=win, **su)
    yield "campbell", F.campbell(run, classified=classified, result=result, n_speeds=campbell_speeds, **su)


def analysis_plots(results_dir, out_dir=None, *, result=None, run=None, classified=None, times=None,
                   channels=None, formats=FORMATS, campbell_speeds=13, speed_unit=U.DEFAULT_SPEED_UNIT,
                   **options) -> list[Path]:
    """Write every analysis plot of a run into ``out_dir`` (default RESULTS_DIR/analysis/);
    ``channels``: extra channels to draw waterfalls of; ``times``: orbit windows [s] (default:
    the middle of each classified range and evenly spaced speeds); ``campbell_speeds``: speeds
    of the Campbell grid (each is one eigenvalue problem of the full FE rotor).  Returns the files."""
    from orchestrator.analysis.runup import run_analysis
    from orchestrator.cosim.results import results_path

    src = results_path(results_dir)
    U.check_speed_unit(speed_unit)
    if run is None or result is None:
        result, run, classified, _ = run_analysis(src, **options)
    out = Path(out_dir) if out_dir else src.parent / "analysis"
    files = []
    for stem, fig in analysis_figures(run, result=result, classified=classified, times=times, channels=channels,
                                      speed_unit=speed_unit, campbell_speeds=campbell_speeds):
        files += save(fig, out / stem, formats)
    return files
