"""The progress bar of a run: a tqdm bar of the simulated time on stderr (none without tqdm).

It says what the run is doing before the stepping starts ("initializing FMUs": the FMUs' setup and,
on a cold cache, numba compiling their kernels) and estimates the remaining time from the stepping
alone: :meth:`ProgressBar.start` restarts tqdm's clock when the first macro step begins, so the
setup time does not enter the rate (it made the first estimates hundreds of hours).  Building the
FMUs happens before the bar exists; ``frb-cosim run`` says "building FMUs" then.
"""
from __future__ import annotations

import sys
from time import perf_counter as _pc

SETUP_DESC = "initializing FMUs"
STEP_DESC = "simulated time"


class ProgressBar:
    """Redrawn at most every 0.25 s; ``update(t)``/``set(t)`` take the simulated time [s]."""

    __slots__ = ("bar", "t0", "shown", "last")

    def __init__(self, enabled: bool, t0: float, t_end: float):
        self.bar = None
        self.t0 = self.shown = t0
        self.last = _pc()
        if not enabled:
            return
        try:
            from tqdm import tqdm

            self.bar = tqdm(total=round(t_end - t0, 12), unit="s", unit_scale=False, desc=SETUP_DESC,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.4g}/{total:.4g} s "
                                       "[{elapsed}<{remaining}, {rate_fmt}]", file=sys.stderr, dynamic_ncols=True,
                            smoothing=0.1)
        except Exception:  # noqa: BLE001
            self.bar = None

    def start(self):
        """The stepping begins: the elapsed time and the rate count from here."""
        self.last = _pc()
        if self.bar is not None:
            self.bar.set_description_str(STEP_DESC, refresh=False)
            self.bar.reset(total=self.bar.total)
            self.bar.n = self.shown - self.t0
            self.bar.refresh()

    def update(self, t: float):
        if self.bar is None:
            return
        now = _pc()
        if now - self.last > 0.25:
            self.bar.update(t - self.shown)
            self.shown, self.last = t, now

    def set(self, t: float):
        if self.bar is not None:
            self.bar.n = t - self.t0
            self.bar.refresh()

    def close(self, t: float | None):
        """Close the bar, first advancing it to ``t`` unless ``t`` is None."""
        if self.bar is not None:
            if t is not None:
                self.bar.update(max(0.0, t - self.shown))
            self.bar.close()
