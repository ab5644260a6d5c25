"""Analysis plots (orchestrator.analysis.analysis_plots): spectra scaled right, every plot written as PNG
and PDF, plots of channels that were not recorded skipped, bad channel names rejected."""
from __future__ import annotations

import math

import numpy as np
import pytest

from orchestrator.analysis import analysis_plots as ap
from orchestrator.analysis.spectra import amplitude_spectrogram
from orchestrator.analysis import runup as ra

from test_runup_analysis import add_whirl, base_channels, runup, write_synthetic


def test_spectrogram_amplitudes_and_whirl_direction():
    """A real tone A cos shows A (one-sided); a complex forward whirl A e^{+i w t} shows A at +f and
    a backward one at -f (two-sided)."""
    fs, f0 = 20000.0, 437.0
    t = np.arange(0.0, 0.5, 1 / fs)
    speed = np.full_like(t, 1000.0)
    _, _, fr, amp = amplitude_spectrogram(t, 3.0 * np.cos(2 * np.pi * f0 * t), speed, window_s=0.05)
    k = np.argmax(amp[3])
    assert fr[k] == pytest.approx(f0, abs=fs / 4096)
    assert amp[3, k] == pytest.approx(3.0, rel=0.16)            # Hann scalloping <= 1.42 dB
    z = 2.0 * np.exp(2j * np.pi * f0 * t) + 0.5 * np.exp(-2j * np.pi * 2 * f0 * t)
    _, _, fr, amp = amplitude_spectrogram(t, z, speed, window_s=0.05)
    pos, neg = fr > 0, fr < 0
    assert fr[pos][np.argmax(amp[3][pos])] == pytest.approx(f0, abs=10)
    assert fr[neg][np.argmax(amp[3][neg])] == pytest.approx(-2 * f0, abs=10)
    assert amp[3][pos].max() == pytest.approx(2.0, rel=0.16)
    assert amp[3][neg].max() == pytest.approx(0.5, rel=0.16)
    assert amplitude_spectrogram(t[:10], z[:10], speed[:10], window_s=0.05) is None


def test_decimate_keeps_the_envelope():
    x = np.linspace(0, 1, 100001)
    y = np.sin(2 * np.pi * 3000 * x) * x
    xd, yd = ap.decimate(x, y, 500)
    assert len(xd) <= 1000
    assert yd.max() == pytest.approx(y.max(), rel=1e-3) and yd.min() == pytest.approx(y.min(), rel=1e-3)


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    t, f_j, phi = runup(0.6)
    ch = base_channels(t, f_j, phi)
    for b, ph in (("left", 0.0), ("right", math.pi)):
        add_whirl(ch, b, t, 0.6, 100.0, 1000.0, 3e-6, 0.2, 0.45, ph)
        ch[f"{b}.journal.Fx"] = 5.0 * np.cos(phi) + 1.0
        ch[f"{b}.inner.omega_eff"] = 2 * np.pi * 1.3 * f_j
        ch[f"{b}.outer.omega_eff"] = 2 * np.pi * 0.3 * f_j
    out = write_synthetic(tmp_path_factory.mktemp("plots"), t, ch)
    return out


@pytest.mark.slow
def test_all_plots_written_png_and_pdf(synthetic, tmp_path):
    files = ap.analysis_plots(synthetic, tmp_path / "figs", channels=["left.journal.Fx"], campbell_speeds=3)
    names = {f.name for f in files}
    stems = ["waterfall_rotor.left_bearing.y", "waterfall_left_whirl", "waterfall_right_whirl",
             "waterfall_left.journal.Fx", "eccentricities", "ring_speed_ratios", "omega_eff", "orbits",
             "force_spectra", "campbell"]
    for s in stems:
        for ext in ("png", "pdf"):
            assert f"{s}.{ext}" in names, (s, sorted(names))
    for f in files:
        assert f.parent == tmp_path / "figs"
        data = f.read_bytes()
        assert len(data) > 5000, f
        assert data[:4] == (b"%PDF" if f.suffix == ".pdf" else b"\x89PNG"), f


def test_orbits_at_chosen_times_and_default_times(synthetic, tmp_path):
    res, run, cl, _ = ra.run_analysis(synthetic)
    times = ap.default_orbit_times(res, run)
    sub = [r for r in res["ranges"] if r["kind"] == "Sub1"][0]
    assert any(sub["onset_time_s"] < tt < sub["end_time_s"] for tt in times)
    files = ap.plot_orbits(run, tmp_path / "orb", [0.1, 0.3], formats=("png",))
    assert [f.name for f in files] == ["orb.png"] and files[0].stat().st_size > 5000


def test_campbell_of_the_default_rotor_with_tracks(synthetic, tmp_path):
    res, run, cl, _ = ra.run_analysis(synthetic)
    definition, path = ap.rotor_definition(run)          # rotor_file "" -> the default rotor
    from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE

    assert path == DEFAULT_ROTOR_FILE and definition.station_names
    tracks = ap.measured_tracks(cl)
    assert tracks and {k for k, _, _ in tracks} == {"Sub1"}
    # the tracks are the classified detections: 0.6 x shaft speed, inside the Sub1 range
    assert all(abs(f / w - 0.6) < 0.01 for _, w, f in tracks)
    in_range = ap.measured_tracks(cl, res)
    s1 = [r for r in res["ranges"] if r["kind"] == "Sub1"][0]
    assert in_range and all(s1["onset_speed_hz"] - 1 <= w <= s1["end_speed_hz"] + 1 for _, w, _ in in_range)
    files = ap.plot_campbell_tracks(run, tmp_path / "c", classified=cl, n_speeds=3, formats=("pdf",))
    assert files[0].read_bytes()[:4] == b"%PDF"


def test_missing_channels_skip_plots_and_unknown_channel_is_an_error(tmp_path):
    t, f_j, phi = runup(0.3)
    ch = {k: v for k, v in base_channels(t, f_j, phi).items()
          if not k.endswith((".eps", ".speed_ratio", ".h_min", "power_loss"))}
    out = write_synthetic(tmp_path / "r", t, ch)
    files = ap.analysis_plots(out, formats=("png",), campbell_speeds=2)
    names = {f.name for f in files}
    assert "eccentricities.png" not in names and "ring_speed_ratios.png" not in names
    assert "force_spectra.png" not in names           # no journal.Fx recorded
    assert "waterfall_left_whirl.png" in names and (out / "analysis" / "campbell.png").is_file()
    with pytest.raises(KeyError, match="left.journal.Fy was not recorded"):
        ap.analysis_plots(out, channels=["left.journal.Fy"], formats=("png",), campbell_speeds=2)


def test_pool_columns_keeps_peak_heights():
    f = np.linspace(0, 1000, 4001)
    a = np.zeros((2, f.size))
    a[0, 1234] = 7.0
    fp, ap_ = ap.pool_columns(f, a, 900)
    assert fp.size <= 900 and ap_.shape == (2, fp.size)
    assert ap_[0].max() == 7.0 and abs(fp[np.argmax(ap_[0])] - f[1234]) < 1.0
