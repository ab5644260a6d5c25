"""The run's progress bar (orchestrator.cosim.progress): it names the phase before the stepping
and its remaining-time estimate comes from the stepping alone, not from a first macro step that
compiled the kernels (which made the first estimates hundreds of hours).  A fake clock drives
both the bar's throttle and tqdm, so nothing here depends on how fast the machine is."""
from __future__ import annotations

import io

import pytest

pytest.importorskip("tqdm")

from orchestrator.cosim import progress  # noqa: E402


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_eta_from_the_stepping_only(monkeypatch):
    clock = Clock()
    monkeypatch.setattr(progress, "_pc", clock)
    bar = progress.ProgressBar(True, 0.0, 1.0)
    bar.bar.fp = io.StringIO()
    bar.bar._time = clock
    bar.bar.start_t = bar.bar.last_print_t = clock.now
    assert bar.bar.desc == progress.SETUP_DESC
    clock.now = 5.0                    # setup done
    bar.start()
    assert bar.bar.desc == progress.FIRST_DESC
    clock.now = 28.0                   # the first step compiled the kernels: 23 s
    t = 1e-5
    bar.update(t)
    assert bar.bar.desc == progress.STEP_DESC and bar.bar.initial == pytest.approx(t)
    for _ in range(40):                # then 0.01 s of simulated time per 0.5 s of wall time
        clock.now += 0.5
        t += 0.01
        bar.update(t)
    d = bar.bar.format_dict
    rate = (d["n"] - d["initial"]) / d["elapsed"]
    assert d["elapsed"] == pytest.approx(20.0)           # counted from the end of the first step
    assert rate == pytest.approx(0.02, rel=1e-6)
    if d.get("rate") is not None:                        # tqdm's smoothed rate, which the bar shows
        assert d["rate"] == pytest.approx(0.02, rel=1e-3)
    remaining = (d["total"] - d["n"]) / rate
    assert remaining == pytest.approx((1.0 - t) / 0.02, rel=1e-6)   # 30 s, not hours
    bar.close(1.0)


def test_disabled_bar_is_silent():
    bar = progress.ProgressBar(False, 0.0, 1.0)
    bar.start()
    bar.update(0.5)
    bar.set(0.6)
    bar.close(1.0)
    assert bar.bar is None
