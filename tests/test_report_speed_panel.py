"""The report's speed-and-friction panel helpers against closed forms: a sinusoid on a quadratic
trend (the speed ripple of a torque-driven shaft) gives back its amplitude and frequency."""
import numpy as np
import pytest

from orchestrator.analysis.report import line_amplitude, speed_ripple


@pytest.mark.parametrize("f", [100.0, 137.3])
def test_speed_ripple_closed_form(f):
    t = np.arange(0.0, 0.05 + 1e-12, 5e-4)               # the engine example's 0.5 ms rows, 50 ms
    w = 10000.0 + 40.0 * t - 900.0 * t ** 2 + 2.0 * np.sin(2 * np.pi * f * t + 0.4)
    mean, amp, freq = speed_ripple(t, w)
    assert mean == pytest.approx(np.mean(w), rel=1e-15)
    assert freq == pytest.approx(f, rel=2e-3)
    assert amp == pytest.approx(2.0, rel=1e-2)
    assert line_amplitude(t, w, f) == pytest.approx(2.0, rel=1e-9)


def test_speed_ripple_short_record():
    mean, amp, freq = speed_ripple(np.arange(5.0), np.ones(5))
    assert (mean, amp, freq) == (1.0, None, None)
