"""The Python API: run a system, load its results, analyse them and draw the figures (docs/api.md).

    from orchestrator import api
    run = api.run(stop_time=0.2)                 # the default turbocharger run-up, shortened
    run = api.load("results/default_turbocharger")
    run.results["rotor.omega"]                   # the structured array of load_results
    run.analysis()["ranges"]                     # the classification (docs/analysis.md)
    fig = run.waterfall()                        # a matplotlib Figure; fig.savefig("w.png")

The plot methods return :class:`matplotlib.figure.Figure` objects built without pyplot, so the
process's backend is never changed (in a notebook, a Figure as the last expression of a cell is
shown).  ``frb-cosim run``, ``analyze --plots`` and ``report`` draw through the same functions
(orchestrator.analysis.figures).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from orchestrator.analysis import figures as F
from orchestrator.analysis import units as U

__all__ = ["Run", "run", "load", "execute"]


@dataclass
class Run:
    """One run's results directory, read lazily.  ``speed_unit``: "rpm" (default) or "hz", the
    shaft speed axis of every figure (docs/plots.md); ``options``: analysis options
    (orchestrator.analysis.options.AnalysisOptions names, e.g. window_s)."""

    path: Path
    speed_unit: str = U.DEFAULT_SPEED_UNIT
    summary: object = None                     # the RunSummary when the run was made by api.run
    options: dict = field(default_factory=dict)
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        from orchestrator.cosim.results import results_path

        self.path = results_path(self.path)
        self.speed_unit = U.check_speed_unit(self.speed_unit)

    # ------------------------------------------------------------------ data
    @property
    def results(self):
        """The structured array of :func:`orchestrator.cosim.results.load_results` (SI units)."""
        return self.data.results

    @property
    def info(self) -> dict:
        return self.data.info

    @property
    def data(self):
        """The :class:`~orchestrator.analysis.run_data.RunData` the figures read."""
        if "run" not in self._cache:
            from orchestrator.analysis.run_data import load_run

            self._cache["run"] = load_run(self.path)
        return self._cache["run"]

    def _analysed(self):
        if "analysis" not in self._cache:
            from orchestrator.analysis.runup import run_analysis

            result, run, cl, notes = run_analysis(self.path, **self.options)
            self._cache["run"] = run
            self._cache["analysis"] = (result, cl, notes)
        return self._cache["analysis"]

    def analysis(self) -> dict:
        """The classification of the run-up and its responses (contract "frb-cosim analysis 1")."""
        return self._analysed()[0]

    def whirl_summary(self) -> str:
        """One line: which sub-synchronous ranges the classification found, at which speeds."""
        from orchestrator.analysis.runup import whirl_summary

        return whirl_summary(self.analysis(), self.speed_unit)

    def _unit(self, speed_unit):
        return U.check_speed_unit(speed_unit or self.speed_unit)

    # ------------------------------------------------------------------ figures
    def waterfall(self, channel=None, *, speed_unit=None, **kw):
        """Cascade and top view of ``channel`` (default: the first probe's y displacement), order
        lines 1x, 0.5x, 0.5 (omega_J + omega_R), 0.5 omega_R."""
        run = self.data
        return F.waterfall(run, channel=channel or F.waterfall_channel(run), speed_unit=self._unit(speed_unit), **kw)

    def whirl_waterfall(self, bearing=None, *, speed_unit=None, **kw):
        """Full-spectrum waterfall of a bearing's journal whirl x + i y with the classified peaks."""
        result, cl, _ = self._analysed()
        b = self._bearing(bearing)
        return F.waterfall(self.data, b.z, channel=b.channel, label="whirl amplitude",
                           tracks=F.measured_tracks(cl, result), speed_unit=self._unit(speed_unit),
                           title=f"{b.name}: full spectrum of the journal whirl", **kw)

    def bode(self, channels=None, *, speed_unit=None, **kw):
        """1x amplitude and phase lag against shaft speed."""
        return F.bode(self.data, channels, speed_unit=self._unit(speed_unit), **kw)

    def amplitudes(self, *, speed_unit=None, **kw):
        """Overall, 1x and sub-synchronous whirl amplitude of each bearing against shaft speed."""
        return F.amplitudes(self.data, speed_unit=self._unit(speed_unit), **kw)

    def orbits(self, speeds=None, *, speed_unit=None, **kw):
        """Journal orbits at the shaft ``speeds`` (in the speed unit; default: the middle of each
        classified range and evenly spaced speeds)."""
        unit = self._unit(speed_unit)
        speeds_hz = None if speeds is None else [float(U.hz_from_speed(s, unit)) for s in speeds]
        result = self.analysis() if speeds is None else None
        return F.orbits(self.data, speeds_hz, speed_unit=unit, result=result, **kw)

    def eccentricities(self, *, speed_unit=None, **kw):
        return F.eccentricities(self.data, speed_unit=self._unit(speed_unit), result=self.analysis(), **kw)

    def ring_speed_ratio(self, *, speed_unit=None, **kw):
        return F.ring_speed_ratio(self.data, speed_unit=self._unit(speed_unit), result=self.analysis(), **kw)

    def omega_eff(self, *, speed_unit=None, **kw):
        return F.omega_eff(self.data, speed_unit=self._unit(speed_unit), result=self.analysis(), **kw)

    def force_spectra(self, *, speed_unit=None, **kw):
        return F.force_spectra(self.data, speed_unit=self._unit(speed_unit), **kw)

    def campbell(self, *, speed_unit=None, **kw):
        """Campbell diagram of the run's rotor with the measured sub-synchronous tracks."""
        result, cl, _ = self._analysed()
        return F.campbell(self.data, classified=cl, result=result, speed_unit=self._unit(speed_unit), **kw)

    def _bearing(self, name):
        bs = self.data.bearings
        if not bs:
            raise ValueError(f"{self.path}: the run has no bearings")
        if name is None:
            return bs[0]
        for b in bs:
            if b.name == name:
                return b
        raise KeyError(f"no bearing {name!r} in the run (bearings: {', '.join(b.name for b in bs)})")

    def __repr__(self):
        return f"Run({str(self.path.parent)!r}, speed_unit={self.speed_unit!r})"


def load(results_dir, *, speed_unit: str = U.DEFAULT_SPEED_UNIT, **options) -> Run:
    """The run in ``results_dir`` (a directory with results.h5, or the file itself)."""
    from orchestrator.cosim.results import results_path

    path = results_path(results_dir)
    if not Path(path).is_file():
        raise FileNotFoundError(f"no results file {path}")
    return Run(path, speed_unit=speed_unit, options=options)


def execute(system_file=None, out=None, *, overwrite=False, progress=False, fmu_dir=None, reference=False,
            plots=True, speed_unit=U.DEFAULT_SPEED_UNIT, log=None, **overrides):
    """Run a system file (default: the embedded turbocharger run-up) into ``out`` (default
    results/<system file name>), write the standard plots; returns (summary, plot files, out).
    The code path of ``frb-cosim run``.  ``overrides``: stop_time, macro_step."""
    from orchestrator.cosim.results import prepare_output, release_output
    from orchestrator.cosim.system_file import DEFAULT_SYSTEM_FILE, load_system_file

    unknown = sorted(set(overrides) - {"stop_time", "macro_step"})
    if unknown:
        raise ValueError(f"unknown override(s) {', '.join(unknown)} (allowed: stop_time, macro_step)")
    for k, v in overrides.items():
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{k} must be a positive number of seconds, got {v!r}")
    U.check_speed_unit(speed_unit)
    path = Path(system_file) if system_file else DEFAULT_SYSTEM_FILE
    definition = load_system_file(path)
    out = Path(out) if out else Path("results") / path.stem
    token = prepare_output(out, overwrite)
    try:
        if reference:
            from orchestrator.reference.monolithic import run_reference

            summary = run_reference(definition, out, progress=progress, **overrides)
        else:
            from orchestrator.cosim.master import resolve_fmu_paths, run_system

            if log:
                log(f"building FMUs (or taking them from the build cache) for {path.name} ...")
            paths = resolve_fmu_paths(definition, fmu_dir)
            summary = run_system(definition, out, progress=progress, fmu_dir=fmu_dir, paths=paths, **overrides)
        files = []
        if plots and summary.status != "interrupted":
            from orchestrator.analysis.run_plots import standard_plots

            try:
                files = standard_plots(out, speed_unit)
            except Exception as exc:  # noqa: BLE001 - a plot must not hide the run's result
                if log:
                    log(f"plots failed: {type(exc).__name__}: {exc}")
        return summary, files, out
    finally:
        release_output(token)


def run(system_file=None, out=None, *, overwrite=False, progress=False, plots=False,
        speed_unit: str = U.DEFAULT_SPEED_UNIT, **overrides) -> Run:
    """Co-simulate ``system_file`` (default: the embedded turbocharger run-up) into ``out``
    (default results/<system file name>) and return its :class:`Run`.  ``overrides``: stop_time,
    macro_step [s].  A directory holding an earlier run is refused unless ``overwrite``.  A run
    that failed still returns its Run (``run.summary.status``, partial results)."""
    summary, _, out_dir = execute(system_file, out, overwrite=overwrite, progress=progress, plots=plots,
                                  speed_unit=speed_unit, **overrides)
    r = load(out_dir, speed_unit=speed_unit)
    r.summary = summary
    return r
