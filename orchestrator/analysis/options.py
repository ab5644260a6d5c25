"""Options of the run-up analysis and the kinds of speed range it reports (docs/analysis.md)."""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

KINDS = ("synchronous", "Sub1", "Sub2", "Sub3", "TotalInstability")
SUB_KINDS = KINDS[1:]


@dataclass(frozen=True)
class AnalysisOptions:
    """Settings of the classification; every one can be passed to :func:`analyze` by name."""

    window_s: float | None = None      # short-time window [s]; None: 1/sqrt(shaft acceleration [Hz/s])
    overlap: float = 0.75              # window overlap fraction, 0 <= overlap < 1
    rel_threshold: float = 0.2         # sub-synchronous amplitude / 1x amplitude to count
    floor_clearance: float = 0.02      # absolute floor: fraction of the bearing's inner clearance
    floor_m: float = 1.0e-7            # absolute floor [m] when the clearance is not known
    prominence: float = 4.0            # peak / median spectral level of the sub-synchronous band
    band: tuple = (0.03, 0.92)         # sub-synchronous search band, fraction of shaft speed
    inner_tol: tuple = (0.4, 1.2)      # accepted f / (0.5 (f_J + f_R)) for inner-film whirl
    outer_tol: tuple = (0.5, 1.5)      # accepted f / (0.5 f_R) for outer-film whirl
    ti_eps: float = 0.85               # Total Instability: inner and outer eps (window mean) above
    sync_bins: float = 2.0             # Total Instability: inner/outer film peaks within these bins
    hysteresis: float = 0.7            # a range continues down to this fraction of the threshold
    min_windows: int = 3               # shortest range, in windows above threshold
    max_gap: int = 2                   # windows below threshold bridged inside a range
    min_revolutions: float = 4.0       # windows with fewer shaft revolutions are not classified
    jump_rel: float = 0.04             # inner whirl: a frequency jump above this fraction (and one
                                       # bin) between windows is a bifurcation (Sub1 <-> Sub2)

    def check(self) -> "AnalysisOptions":
        def bad(name, why):
            raise ValueError(f"analysis option {name} = {getattr(self, name)!r}: {why}")

        if self.window_s is not None and not (isinstance(self.window_s, (int, float))
                                              and math.isfinite(self.window_s) and self.window_s > 0):
            bad("window_s", "must be a positive number of seconds (or None for automatic)")
        if not 0.0 <= self.overlap < 1.0:
            bad("overlap", "must be in [0, 1)")
        for name in ("rel_threshold", "floor_clearance", "floor_m", "prominence", "ti_eps", "sync_bins",
                     "min_revolutions", "jump_rel"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                bad(name, "must be a finite number >= 0")
        if not 0.0 < self.hysteresis <= 1.0:
            bad("hysteresis", "must be in (0, 1]")
        for name in ("band", "inner_tol", "outer_tol"):
            v = tuple(getattr(self, name))
            if len(v) != 2 or not (0 <= v[0] < v[1]) or not all(math.isfinite(x) for x in v):
                bad(name, "must be two numbers lo < hi, lo >= 0")
        if self.band[1] >= 1.0:
            bad("band", "upper end must be below 1 (the 1x line)")
        for name in ("min_windows", "max_gap"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (1 if name == "min_windows" else 0):
                bad(name, "must be an integer >= 1" if name == "min_windows" else "must be an integer >= 0")
        return self


def options_from(**kw) -> AnalysisOptions:
    names = {f.name for f in fields(AnalysisOptions)}
    unknown = sorted(set(kw) - names)
    if unknown:
        raise ValueError(f"unknown analysis option(s) {', '.join(unknown)} (allowed: {', '.join(sorted(names))})")
    return replace(AnalysisOptions(), **kw).check()


# ----------------------------------------------------------------------------------- run data
