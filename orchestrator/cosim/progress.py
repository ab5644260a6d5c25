"""The progress bar of a run: a tqdm bar of the simulated time on stderr (none without tqdm).

It says what the run is doing before the stepping proper ("initializing FMUs": their setup;
"first macro step": where, on a cold cache, numba compiles the FMUs' step kernels, tens of
seconds) and estimates the remaining time from the stepping alone: tqdm's clock and its rate
start again once the first recorded step is done, so neither the setup nor the compile enters
the rate (they made the first estimates hundreds of hours).  Building the FMUs happens before
the bar exists; ``frb-cosim run`` says "building FMUs" then.
"""
from __future__ import annotations

import sys
from time import perf_counter as _pc

SETUP_DESC = "initializing FMUs"
FIRST_DESC = "first macro step"
STEP_DESC = "simulated time"


class ProgressBar:
    """Redrawn at most every 0.25 s; ``update(t)``/``set(t)`` take the simulated time [s]."""

    __slots__ = ("bar", "t0", "shown", "last", "stepping")

    def __init__(self, enabled: bool, t0: float, t_end: float):
        self.bar = None
        self.t0 = self.shown = t0
        self.last = _pc()
        self.stepping = False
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
        """The macro steps begin (the first one may compile the kernels)."""
        self.last = _pc()
        if self.bar is not None:
            self.bar.set_description_str(FIRST_DESC, refresh=True)

    def _restart(self, t: float):
        """The first recorded step is done: elapsed time and rate count from here, from ``t`` on."""
        self.stepping = True
        self.bar.set_description_str(STEP_DESC, refresh=False)
        self.bar.reset(total=self.bar.total)
        self.bar.initial = self.bar.n = t - self.t0
        self.shown, self.last = t, _pc()
        self.bar.refresh()

    def update(self, t: float):
        if self.bar is None:
            return
        if not self.stepping:
            self._restart(t)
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
