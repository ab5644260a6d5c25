"""Short versions of the paper cases; the full run-ups are
validation/run_validation.py and validation/REPORT.md.

A full run-up takes minutes, so each test holds the shaft at one constant speed taken from the
full run (the speed profile parameters of the rotor FMU) for 0.1 ... 0.25 s of simulated time,
starting from the static state. The start transient is the perturbation: where the run-up shows
whirl, it grows to the limit cycle within a few tens of ms; where it does not, it decays. Each
test measures the limit cycle with the block spectra of validation/spectra.py over the last part
of the run and checks a physical signature of the paper against an independent number:

* [Schweizer] App. C.1 (plain bearings, d_ex = 90 N s/m): inside the whirl range the sub-synchronous
  component dominates and its frequency lies below both 0.5 x shaft speed (the fluid-film whirl
  bound) and sqrt(c_shaft/m) (the natural frequency on rigid supports, which the film in series
  can only lower); above the range the rotor has passed through and runs synchronously;
* [Schweizer] App. C.2.1 (floating ring bearings): inner whirl at 0.5 (omega_J + omega_R) with the
  ring speed the run itself measures, carried by the inner film; outer whirl at 0.5 omega_R,
  carried by the outer film, at a higher speed;
* [Schweizer] App. C.2.2: above the Total Instability onset the whirl frequency is near
  sqrt(c/m) = 390 Hz with both films near eps = 1;
* [Bin] on the default turbocharger: at a speed where the small unbalance (0.05 g mm) whirls,
  the large one (0.4 g mm) suppresses the sub-synchronous component.
"""
from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

h5py = pytest.importorskip("h5py")
pytest.importorskip("fmpy")

from orchestrator.cosim.master import run_system  # noqa: E402
from orchestrator.cosim.results import load_results  # noqa: E402
from orchestrator.cosim.system_file import load_system_file  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
sys.path.insert(0, str(REPO / "validation"))
import spectra  # noqa: E402  (validation/spectra.py)

pytestmark = pytest.mark.slow  # every test here takes more than 5 s


def run_at_speed(example: str, speed_hz: float, stop_time: float, out: Path, channels=None, **rotor):
    """Run an example system at a constant shaft speed; returns the results array."""
    d = load_system_file(EXAMPLES / example)
    rot = d.components["rotor"]
    w = 2.0 * math.pi * speed_hz
    params = dict(rot.parameters, **{"speed.start_speed": w, "speed.end_speed": w, "speed.ramp_time": 0.0},
                  **rotor)
    comps = dict(d.components, rotor=dataclasses.replace(rot, parameters=params))
    kw = {"components": comps}
    if channels is not None:
        kw.update(channels=list(channels), channels_default=False)
    d = dataclasses.replace(d, **kw)
    s = run_system(d, out, stop_time=stop_time, progress=False)
    assert s.status == "completed", s.message
    return load_results(out)


def tail_spectrum(r, channel, t0):
    return spectra.amplitude_spectrum(r["time"], r[channel], t0=t0)


def peak(f, a, lo, hi):
    """(frequency, amplitude) of the largest spectral line in (lo, hi) Hz."""
    band = (f > lo) & (f < hi)
    i = int(np.argmax(np.where(band, a, -1.0)))
    return float(f[i]), float(a[i])


def line_amp(f, a, f0, tol_hz):
    near = np.abs(f - f0) <= tol_hz
    return float(a[near].max())


# ---------------------------------------------------------------- [Schweizer] App. C.1

C1_CHANNELS = ["rotor.omega", "rotor.disk_centre.x", "rotor.disk_centre.y", "left.inner.eps"]
C1_F_RIGID = math.sqrt(2.0e6 / 0.1) / (2.0 * math.pi)   # sqrt(c_shaft/m) = 711.8 Hz


def test_c1_plain_bearing_oil_whirl_then_passed_through(env, tmp_path):
    """Whirl range of the full run: 1290 ... 2530 Hz (validation/REPORT.md). At 1400 Hz the
    oil whirl/whip limit cycle dominates; at 3000 Hz the external damper has brought the rotor
    back to unbalance vibration about its equilibrium (paper: stable again after 5.9 s)."""
    r = run_at_speed("laval_rotor_plain_bearings.toml", 1400.0, 0.1, tmp_path / "in", C1_CHANNELS)
    f, a = tail_spectrum(r, "rotor.disk_centre.x", 0.05)
    fs, asub = peak(f, a, 50.0, 0.9 * 1400.0)
    a1 = line_amp(f, a, 1400.0, 30.0)
    assert asub > 2.0 * a1                       # sub-synchronous whirl dominates the unbalance response
    assert 0.3 * 1400.0 < fs < 0.5 * 1400.0      # below the film's whirl bound 0.5 x
    assert fs < C1_F_RIGID                       # locked below the rigid-support natural frequency (whip)
    assert r["left.inner.eps"][r["time"] > 0.05].max() > 0.4

    r = run_at_speed("laval_rotor_plain_bearings.toml", 3000.0, 0.1, tmp_path / "above", C1_CHANNELS)
    f, a = tail_spectrum(r, "rotor.disk_centre.x", 0.05)
    _, asub = peak(f, a, 50.0, 0.9 * 3000.0)
    a1 = line_amp(f, a, 3000.0, 30.0)
    assert asub < 0.05 * a1                      # synchronous only: the whirl has been passed through
    assert r["left.inner.eps"][r["time"] > 0.05].max() < 0.15


# ---------------------------------------------------------------- [Schweizer] App. C.2.1

C21_CHANNELS = ["rotor.omega", "rotor.disk_centre.x", "left.inner.eps", "left.outer.eps", "left.ring.omega"]


def test_c21_inner_whirl_at_half_journal_plus_ring_speed(env, tmp_path):
    """Inner whirl range of the full run: 740 ... 1880 Hz. At 1200 Hz the whirl frequency is
    near 0.5 (omega_J + omega_R) ([Schweizer] App. A.2) with the ring speed of this run, clearly
    apart from the outer film's 0.5 omega_R, and the inner film carries it (large inner eps)."""
    n = 1200.0
    r = run_at_speed("laval_rotor_c21_frb.toml", n, 0.1, tmp_path / "inner", C21_CHANNELS)
    late = r["time"] > 0.05
    f_ring = float(np.mean(r["left.ring.omega"][late])) / (2 * math.pi)
    f, a = tail_spectrum(r, "rotor.disk_centre.x", 0.05)
    fs, asub = peak(f, a, 20.0, 0.9 * n)
    assert asub > 2.0 * line_amp(f, a, n, 30.0)
    nominal = 0.5 * (n + f_ring)
    assert 0.8 * nominal < fs < 1.05 * nominal
    assert fs > 3.0 * (0.5 * f_ring)             # not the outer-film whirl
    assert r["left.inner.eps"][late].max() > 0.45
    assert r["left.inner.eps"][late].max() > 2.0 * r["left.outer.eps"][late].max()


def test_c21_outer_whirl_at_half_ring_speed_after_inner_passed(env, tmp_path):
    """Outer whirl of the full run from 2720 Hz on (after the inner whirl has been passed through
    at 1880 Hz): at 3800 Hz the whirl is at 0.5 omega_R and the outer film carries it while the
    inner film stays near its equilibrium."""
    n = 3800.0
    r = run_at_speed("laval_rotor_c21_frb.toml", n, 0.2, tmp_path / "outer", C21_CHANNELS)
    late = r["time"] > 0.12
    f_ring = float(np.mean(r["left.ring.omega"][late])) / (2 * math.pi)
    f, a = tail_spectrum(r, "rotor.disk_centre.x", 0.12)
    fs, asub = peak(f, a, 20.0, 0.9 * n)
    assert asub > 2.0 * line_amp(f, a, n, 30.0)
    assert 0.8 * (0.5 * f_ring) < fs < 1.2 * (0.5 * f_ring)
    assert r["left.outer.eps"][late].max() > 0.3
    assert r["left.inner.eps"][late].max() < 0.2


# ---------------------------------------------------------------- [Schweizer] App. C.2.2

C22_CHANNELS = ["rotor.omega", "rotor.disk_centre.x", "left.inner.eps", "left.outer.eps", "left.ring.omega"]
C22_F_EIG = math.sqrt(1.2e7 / 2.0) / (2.0 * math.pi)   # sqrt(c_shaft/m) = 389.9 Hz


def test_c22_total_instability_whirls_at_the_rotor_natural_frequency(env, tmp_path):
    """Above its Total Instability onset (2946 Hz in the run-up of validation/REPORT.md) the rotor
    whirls at sqrt(c_shaft/m) = 390 Hz ([Schweizer] App. C.2.2): the frequency has left both film
    whirls, above the outer film's 0.5 omega_R and far below the inner film's
    0.5 (omega_J + omega_R), and both films run near eps = 1 (the films are stiff, so the rotor
    mode is that of the shaft on rigid supports)."""
    n = 5000.0
    r = run_at_speed("laval_total_instability.toml", n, 0.2, tmp_path / "ti", C22_CHANNELS)
    late = r["time"] > 0.1
    f_ring = float(np.mean(r["left.ring.omega"][late])) / (2 * math.pi)
    f, a = tail_spectrum(r, "rotor.disk_centre.x", 0.1)
    fs, asub = peak(f, a, 20.0, 0.9 * n)
    assert asub > 10.0 * line_amp(f, a, n, 30.0)
    assert fs == pytest.approx(C22_F_EIG, rel=0.08)
    assert fs > 1.25 * (0.5 * f_ring) and fs < 0.3 * (0.5 * (n + f_ring))
    assert np.mean(r["left.inner.eps"][late]) > 0.8
    assert np.mean(r["left.outer.eps"][late]) > 0.9


# ---------------------------------------------------------------- [Bin], default turbocharger

S3_CHANNELS = ["rotor.omega", "rotor.compressor_nose.x", "turbine_bearing.inner.eps", "turbine_bearing.ring.omega"]


def test_seed003_large_unbalance_suppresses_the_subsynchronous_whirl(env, tmp_path):
    """Full run-ups (validation/REPORT.md): with 0.05 g mm per wheel the inner-film whirl (Sub1,
    conical) is there from 24 000 to 88 000 rpm, with 0.2 and 0.4 g mm it is not ([Bin]
    Sec. 4: larger unbalance suppresses the sub-synchronous components). At 39 000 rpm the same
    rotor with 0.05 g mm whirls near 0.5 (omega_J + omega_R) with a sub-synchronous amplitude
    above its 1x, while with 0.4 g mm the sub-synchronous part is below 2 % of the 1x, which
    grows in proportion to the unbalance (8x)."""
    n = 650.0
    out = {}
    for level, scale in (("0.05", 0.25), ("0.4", 2.0)):
        r = run_at_speed("seed003_unbalance_0p2.toml", n, 0.12, tmp_path / level, S3_CHANNELS,
                         unbalance_scale=scale)
        f, a = tail_spectrum(r, "rotor.compressor_nose.x", 0.07)
        fs, asub = peak(f, a, 20.0, 0.85 * n)
        late = r["time"] > 0.07
        f_ring = float(np.mean(r["turbine_bearing.ring.omega"][late])) / (2 * math.pi)
        out[level] = (fs, asub, line_amp(f, a, n, 30.0), r["turbine_bearing.inner.eps"][late].max(), f_ring)
    fs, asub, a1, eps, f_ring = out["0.05"]
    assert asub > a1 and eps > 0.4
    assert 0.8 * 0.5 * (n + f_ring) < fs < 1.05 * 0.5 * (n + f_ring)   # inner-film whirl
    fs4, asub4, a14, eps4, _ = out["0.4"]
    assert asub4 < 0.02 * a14
    assert a14 == pytest.approx(8.0 * a1, rel=0.35)
    assert asub4 < 0.05 * asub
