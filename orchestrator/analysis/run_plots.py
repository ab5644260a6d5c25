"""The standard plots of a run, written next to results.h5 by ``frb-cosim run`` (PNG).

* ``waterfall.png``: cascade and top view of the first probe's y displacement (else the first
  bearing station's), order lines 1x, 0.5x, 0.5 (omega_J + omega_R), 0.5 omega_R;
* ``bode.png``: 1x amplitude and phase against shaft speed;
* ``amplitudes.png``: overall, 1x and sub-synchronous whirl amplitude of each bearing;
* ``orbits.png``: journal orbits relative to the housing at six shaft speeds (small multiples);
* ``eccentricities.png``: inner and outer film eccentricity ratios against shaft speed;
* ``ring_speed_ratios.png``: ring speed / journal speed against shaft speed.

The figures are those of :mod:`.figures` (one code path with ``analyze --plots``, the report and
:mod:`orchestrator.api`); a plot whose channels were not recorded is skipped.  Units: docs/plots.md.
"""
from __future__ import annotations

from pathlib import Path

from orchestrator.analysis import figures as F
from orchestrator.analysis import units as U

STANDARD = ("waterfall", "bode", "amplitudes", "orbits", "eccentricities", "ring_speed_ratios")


def standard_figures(run, speed_unit=U.DEFAULT_SPEED_UNIT):
    """(file stem, Figure or None) of the standard plots of a run."""
    main = F.waterfall_channel(run)
    su = dict(speed_unit=speed_unit)
    yield "waterfall", (F.waterfall(run, channel=main, **su) if main else None)
    yield "bode", F.bode(run, **su)
    yield "amplitudes", F.amplitudes(run, **su)
    yield "orbits", F.orbits(run, **su)
    yield "eccentricities", F.eccentricities(run, **su)
    yield "ring_speed_ratios", F.ring_speed_ratio(run, **su)


def standard_plots(results_dir, speed_unit: str = U.DEFAULT_SPEED_UNIT) -> list[Path]:
    """Write the standard plots into the results directory; returns the files written."""
    from orchestrator.analysis.analysis_plots import save
    from orchestrator.analysis.run_data import load_run

    U.check_speed_unit(speed_unit)
    run = load_run(results_dir)
    if len(run.t) < 2:
        return []
    out_dir = run.path.parent
    written = []
    for stem, fig in standard_figures(run, speed_unit):
        written += save(fig, out_dir / stem, ("png",))
    return written
