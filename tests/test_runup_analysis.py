"""Run-up classification (orchestrator.analysis.runup) on synthetic results with known content.

The synthetic runs are written with orchestrator.cosim.results.ResultWriter in the layout of the
master (metadata 'bearings' and 'components'): a linear run-up, a forward 1x (unbalance)
component at the shaft angle, and sub-synchronous forward whirl components switched on and off
at known times, at known fractions of 0.5 (omega_J + omega_R) or 0.5 omega_R, with the two
bearings in anti-phase (conical) or in phase (translational).  The analysis must find each
component's onset and end within a quarter window, its frequency ratio within 1 % and its
amplitude within 4 %.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from orchestrator.cosim.results import ResultWriter
from orchestrator.analysis import runup as ra
from orchestrator.analysis.run_data import AnalysisError
from orchestrator.analysis.spectra import auto_window

FS = 20000.0          # sample rate [Hz] (output interval 50 us, as in the examples)
C_I, C_O = 10e-6, 30e-6


def write_synthetic(out_dir, t, channels: dict, *, bearings=("left", "right"), fixed=False,
                    status="completed", title="synthetic run-up", rotor_file=""):
    """Write a results.h5 with the given channels (name -> array) and master-like metadata."""
    meta = {
        "title": title,
        "bearings": {b: {"rotor": "rotor", "station": f"{b}_bearing"} for b in bearings},
        "components": {"rotor": {"model_identifier": "FlexibleRotor",
                                 "parameters": {"rotor_file": rotor_file}}},
        "simulation": {"start_time": float(t[0]), "stop_time": float(t[-1])},
    }
    for b in bearings:
        meta["components"][b] = {"model_identifier": "FloatingRingBearing",
                                 "parameters": {"inner.C": C_I, "outer.C": C_O, "ring.fixed": fixed}}
    names = list(channels)
    units = {n: ("rad/s" if "omega" in n else "1" if n.endswith(("eps", "ratio")) else
                 "W" if n.endswith("power_loss") else "m") for n in names}
    data = np.column_stack([channels[n] for n in names])
    with ResultWriter(out_dir, [(n, units[n]) for n in names], meta, chunk_rows=8192) as w:
        for k in range(len(t)):
            w.append(float(t[k]), data[k])
        if status != "completed":
            w.close(status, "synthetic stop")
    return out_dir


def _gate(t, t_on, t_off):
    return ((t >= t_on) & (t < t_off)).astype(float)


def runup(duration=2.0, f0=100.0, rate=1000.0):
    t = np.arange(0.0, duration + 0.5 / FS, 1.0 / FS)
    f_j = f0 + rate * t
    phi = 2 * np.pi * (f0 * t + 0.5 * rate * t ** 2)
    return t, f_j, phi


def base_channels(t, f_j, phi, ring_ratio=0.3, a1=1.0e-6, bearings=("left", "right")):
    ch = {"rotor.omega": 2 * np.pi * f_j}
    for b in bearings:
        z = a1 * np.exp(1j * phi)
        ch[f"rotor.{b}_bearing.x"] = z.real
        ch[f"rotor.{b}_bearing.y"] = z.imag
        ch[f"{b}.ring.omega"] = 2 * np.pi * ring_ratio * f_j
        ch[f"{b}.ring.speed_ratio"] = np.full_like(t, ring_ratio)
        ch[f"{b}.inner.eps"] = np.full_like(t, 0.3)
        ch[f"{b}.outer.eps"] = np.full_like(t, 0.2)
        ch[f"{b}.inner.h_min"] = C_I * (1 - ch[f"{b}.inner.eps"])
        ch[f"{b}.outer.h_min"] = C_O * (1 - ch[f"{b}.outer.eps"])
        ch[f"{b}.power_loss"] = 1e-3 * f_j
    return ch


def add_whirl(ch, b, t, ratio_of_fj, f0, rate, amp, t_on, t_off, phase=0.0):
    """Forward whirl at ratio_of_fj x shaft speed (a chirp that follows the run-up)."""
    psi = 2 * np.pi * ratio_of_fj * (f0 * t + 0.5 * rate * t ** 2) + phase
    z = amp * _gate(t, t_on, t_off) * np.exp(1j * psi)
    ch[f"rotor.{b}_bearing.x"] = ch[f"rotor.{b}_bearing.x"] + z.real
    ch[f"rotor.{b}_bearing.y"] = ch[f"rotor.{b}_bearing.y"] + z.imag


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    """1x everywhere; inner whirl conical (Sub1) 0.40-0.80 s, inner whirl translational (Sub2)
    at a lower ratio 0.95-1.30 s, outer whirl (Sub3) 1.45-1.85 s, plus a weak 2 f_w - f_J
    combination tone during Sub1 and broadband noise."""
    t, f_j, phi = runup()
    rho = 0.3
    ch = base_channels(t, f_j, phi, rho)
    k_in = 0.5 * (1 + rho)            # nominal inner whirl ratio 0.65
    r1, r2, r3 = 0.95 * k_in, 0.85 * k_in, 0.9 * 0.5 * rho
    add_whirl(ch, "left", t, r1, 100.0, 1000.0, 3.0e-6, 0.40, 0.80)
    add_whirl(ch, "right", t, r1, 100.0, 1000.0, 2.5e-6, 0.40, 0.80, phase=np.pi * 0.9)   # anti-phase
    add_whirl(ch, "left", t, 2 * r1 - 1, 100.0, 1000.0, 0.3e-6, 0.40, 0.80)             # combination
    add_whirl(ch, "left", t, r2, 100.0, 1000.0, 2.0e-6, 0.95, 1.30)
    add_whirl(ch, "right", t, r2, 100.0, 1000.0, 2.2e-6, 0.95, 1.30, phase=0.3)           # in phase
    add_whirl(ch, "left", t, r3, 100.0, 1000.0, 1.5e-6, 1.45, 1.85)
    add_whirl(ch, "right", t, r3, 100.0, 1000.0, 1.8e-6, 1.45, 1.85, phase=2.0)
    rng = np.random.default_rng(1)
    for b in ("left", "right"):
        for q in ("x", "y"):
            ch[f"rotor.{b}_bearing.{q}"] += 2e-9 * rng.standard_normal(t.size)
    out = write_synthetic(tmp_path_factory.mktemp("seq"), t, ch)
    res, run, cl, notes = ra.run_analysis(out)
    return dict(out=out, res=res, cl=cl, notes=notes, ratios=(r1, r2, r3), f_j=f_j, t=t)


def _only(res, kind):
    rs = [r for r in res["ranges"] if r["kind"] == kind]
    assert len(rs) == 1, f"expected one {kind} range, got {rs}\n{ra.format_table(res)}"
    return rs[0]


@pytest.mark.parametrize("kind, t_on, t_off, ratio_idx, amp", [
    ("Sub1", 0.40, 0.80, 0, 3.0e-6),
    ("Sub2", 0.95, 1.30, 1, 2.2e-6),
    ("Sub3", 1.45, 1.85, 2, 1.8e-6),
])
def test_sub_ranges_onset_end_frequency_amplitude(sequence, kind, t_on, t_off, ratio_idx, amp):
    res, cl = sequence["res"], sequence["cl"]
    T = cl.windows.T
    r = _only(res, kind)
    assert abs(r["onset_time_s"] - t_on) <= 0.25 * T, ra.format_table(res)
    assert abs(r["end_time_s"] - t_off) <= 0.25 * T, ra.format_table(res)
    # shaft speed at onset/end: the run-up is f_J = 100 + 1000 t Hz
    assert r["onset_speed_hz"] == pytest.approx(100 + 1000 * r["onset_time_s"], rel=1e-6)
    assert abs(r["onset_speed_hz"] - (100 + 1000 * t_on)) <= 0.25 * T * 1000
    ratio = sequence["ratios"][ratio_idx]
    assert r["frequency_ratio"] == pytest.approx(ratio, rel=0.01)
    f_mid = ratio * (100 + 1000 * 0.5 * (t_on + t_off))
    assert r["frequency_hz"] == pytest.approx(f_mid, rel=0.02)
    assert r["amplitude_m"] == pytest.approx(amp, rel=0.04)


def test_synchronous_ranges_fill_the_rest(sequence):
    res = sequence["res"]
    kinds = [r["kind"] for r in res["ranges"]]
    assert kinds == ["synchronous", "Sub1", "synchronous", "Sub2", "synchronous", "Sub3", "synchronous"], \
        ra.format_table(res)
    sync = [r for r in res["ranges"] if r["kind"] == "synchronous"]
    for r in sync:
        assert r["frequency_ratio"] == 1.0
        assert r["amplitude_m"] == pytest.approx(1.0e-6, rel=0.03)
    assert res["responses"]["synchronous.amplitude_m"] == pytest.approx(1.0e-6, rel=0.03)
    # ranges are in time order and do not overlap here
    ends = [(r["onset_time_s"], r["end_time_s"]) for r in res["ranges"]]
    assert all(a <= b for a, b in ends)
    assert all(ends[i][1] <= ends[i + 1][0] + 1e-9 for i in range(len(ends) - 1))


def test_responses_and_contract(sequence):
    res = sequence["res"]
    assert res["format"] == "frb-cosim analysis 1"
    assert res["status"] == "completed"
    assert res["shaft_speed_channel"] == "rotor.omega"
    assert res["speed_range_hz"] == pytest.approx([100.0, 2100.0])
    rsp = res["responses"]
    s1 = _only(res, "Sub1")
    assert rsp["Sub1.amplitude_m"] == s1["amplitude_m"]
    assert rsp["Sub1.duration_s"] == pytest.approx(s1["end_time_s"] - s1["onset_time_s"])
    assert rsp["Sub1.onset_speed_hz"] == s1["onset_speed_hz"]
    assert rsp["TotalInstability.amplitude_m"] == 0.0
    assert rsp["TotalInstability.duration_s"] == 0.0
    assert rsp["TotalInstability.onset_speed_hz"] is None
    assert rsp["eps_max.left.inner"] == pytest.approx(0.3)
    assert rsp["eps_max"] == pytest.approx(0.3)
    assert rsp["h_min_m"] == pytest.approx(C_I * 0.7)
    assert rsp["h_min_m.right.outer"] == pytest.approx(C_O * 0.8)
    assert rsp["ring_speed_ratio.left"] == pytest.approx(0.3)
    # power loss 1e-3 f_J per bearing: max 2.1 W each, time mean 1.1 W each
    assert rsp["power_loss_max_W.left"] == pytest.approx(2.1)
    assert rsp["power_loss_mean_W.left"] == pytest.approx(1.1, rel=1e-6)
    assert rsp["power_loss_max_W"] == pytest.approx(4.2)
    assert rsp["power_loss_mean_W"] == pytest.approx(2.2, rel=1e-6)
    for r in res["ranges"]:
        assert set(r) == {"kind", "onset_time_s", "end_time_s", "onset_speed_hz", "end_speed_hz",
                          "frequency_hz", "frequency_ratio", "amplitude_m", "channel", "bearing"}
        assert r["channel"] == f"rotor.{r['bearing']}_bearing.x+iy"
    path = ra.write_analysis(sequence["out"])
    assert path.name == "analysis.json"
    back = json.loads(path.read_text())
    assert back["ranges"] == json.loads(json.dumps(res["ranges"]))


def test_hysteresis_keeps_a_fading_whirl_in_one_range(tmp_path):
    """A whirl whose amplitude dips below the threshold (but above hysteresis x threshold) for a
    while stays one range; one that vanishes for longer than max_gap windows gives two."""
    t, f_j, phi = runup(1.5)
    ch = base_channels(t, f_j, phi)
    k = 0.95 * 0.65
    thr = max(0.2 * 1.0e-6, 0.02 * C_I)       # default threshold: 0.2 x 1x, floor 0.02 C_i
    for b, ph in (("left", 0.0), ("right", np.pi)):
        add_whirl(ch, b, t, k, 100.0, 1000.0, 1.0e-6, 0.3, 0.6, ph)
        add_whirl(ch, b, t, k, 100.0, 1000.0, 0.8 * thr, 0.6, 0.75, ph)     # dip: 0.8 x threshold
        add_whirl(ch, b, t, k, 100.0, 1000.0, 1.0e-6, 0.75, 0.95, ph)
        add_whirl(ch, b, t, k, 100.0, 1000.0, 1.0e-6, 1.15, 1.35, ph)      # after a 0.2 s gap
    res = ra.analyze(write_synthetic(tmp_path, t, ch))
    sub1 = [r for r in res["ranges"] if r["kind"] == "Sub1"]
    assert len(sub1) == 2, ra.format_table(res)
    assert sub1[0]["onset_time_s"] == pytest.approx(0.3, abs=0.01)
    assert sub1[0]["end_time_s"] == pytest.approx(0.95, abs=0.01)
    assert sub1[1]["onset_time_s"] == pytest.approx(1.15, abs=0.01)
    assert res["responses"]["Sub1.duration_s"] == pytest.approx(0.65 + 0.2, abs=0.03)
    assert res["responses"]["Sub1.onset_speed_hz"] == pytest.approx(400.0, abs=10.0)   # first onset
    assert res["responses"]["Sub1.end_speed_hz"] == pytest.approx(1450.0, abs=10.0)    # last end


def test_below_threshold_and_backward_whirl_are_synchronous(tmp_path):
    """A forward sub-synchronous tone below rel_threshold x 1x, and a strong backward one, are
    not classified; the whole run is one synchronous range."""
    t, f_j, phi = runup(1.0)
    ch = base_channels(t, f_j, phi, a1=2.0e-6)
    for b in ("left", "right"):
        add_whirl(ch, b, t, 0.6, 100.0, 1000.0, 0.15 * 2.0e-6, 0.2, 0.8)    # 0.15 x 1x < 0.2
        add_whirl(ch, b, t, -0.6, 100.0, 1000.0, 3.0e-6, 0.2, 0.8)          # backward
    res = ra.analyze(write_synthetic(tmp_path, t, ch))
    assert [r["kind"] for r in res["ranges"]] == ["synchronous"], ra.format_table(res)
    assert res["ranges"][0]["onset_time_s"] == 0.0 and res["ranges"][0]["end_time_s"] == pytest.approx(1.0)
    # the same forward tone above the threshold is found
    res2 = ra.analyze(sequence_dir := write_synthetic(tmp_path / "b", t, ch), rel_threshold=0.1)
    assert [r["kind"] for r in res2["ranges"] if r["kind"] != "synchronous"] == ["Sub2"], sequence_dir


@pytest.mark.slow
def test_total_instability(tmp_path):
    """Outer whirl (Sub3) first; then inner and outer films whirl together at one frequency
    (390 Hz, between the nominal inner and outer whirl frequencies) with both eccentricities
    near 1: Total Instability ([Schweizer] App. C.2.2)."""
    t, f_j, phi = runup(2.0, f0=500.0, rate=1000.0)
    rho = 0.25
    ch = base_channels(t, f_j, phi, rho)
    t_ti = 1.2
    gate = _gate(t, t_ti, 10.0)
    for b, ph in (("left", 0.0), ("right", 0.2)):
        # outer whirl 0.5-1.2 s at 0.9 x 0.5 f_R: ring and journal move together
        psi3 = 2 * np.pi * 0.9 * 0.5 * rho * (500.0 * t + 500.0 * t ** 2) + ph
        g3 = _gate(t, 0.5, t_ti)
        ring = 6e-6 * g3 * np.exp(1j * psi3)
        journal = 7e-6 * g3 * np.exp(1j * psi3)
        # Total Instability: one frequency, inner film (journal - ring) and outer film (ring) whirl
        psi = 2 * np.pi * 390.0 * t + ph
        ring = ring + 0.95 * C_O * gate * np.exp(1j * psi)
        journal = journal + (0.95 * C_O + 0.93 * C_I) * gate * np.exp(1j * psi)
        ch[f"rotor.{b}_bearing.x"] += journal.real
        ch[f"rotor.{b}_bearing.y"] += journal.imag
        ch[f"{b}.ring.x"] = ring.real
        ch[f"{b}.ring.y"] = ring.imag
        ch[f"{b}.inner.eps"] = np.where(gate > 0, 0.93, 0.3)
        ch[f"{b}.outer.eps"] = np.where(gate > 0, 0.95, np.where(g3 > 0, 0.6, 0.2))
    res = ra.analyze(write_synthetic(tmp_path, t, ch))
    kinds = [r["kind"] for r in res["ranges"]]
    assert kinds == ["synchronous", "Sub3", "TotalInstability"], ra.format_table(res)
    ti = _only(res, "TotalInstability")
    T = auto_window(t, f_j)
    s3 = _only(res, "Sub3")     # ends where TI starts: no sidelobe of the TI line counts as whirl
    assert abs(s3["onset_time_s"] - 0.5) <= 0.25 * T and abs(s3["end_time_s"] - t_ti) <= 0.25 * T
    assert s3["frequency_ratio"] == pytest.approx(0.9 * 0.5 * rho, rel=0.01)
    assert abs(ti["onset_time_s"] - t_ti) <= 0.25 * T
    assert ti["onset_speed_hz"] == pytest.approx(500 + 1000 * t_ti, abs=0.25 * T * 1000)
    assert ti["frequency_hz"] == pytest.approx(390.0, rel=0.005)
    assert ti["amplitude_m"] == pytest.approx(0.95 * C_O + 0.93 * C_I, rel=0.04)
    assert res["responses"]["TotalInstability.onset_speed_hz"] == ti["onset_speed_hz"]
    assert res["responses"]["eps_max"] == pytest.approx(0.95)
    # without the ring position recorded, the eccentricities alone decide (docs/analysis.md)
    no_ring = {k: v for k, v in ch.items() if not k.endswith((".ring.x", ".ring.y"))}
    res1 = ra.analyze(write_synthetic(tmp_path / "noring", t, no_ring))
    assert [r["kind"] for r in res1["ranges"]][-1] == "TotalInstability", ra.format_table(res1)
    # the same motion with the eccentricities kept low is not Total Instability
    for b in ("left", "right"):
        ch[f"{b}.inner.eps"] = np.full_like(t, 0.5)
        ch[f"{b}.outer.eps"] = np.full_like(t, 0.5)
    res2 = ra.analyze(write_synthetic(tmp_path / "low", t, ch))
    assert "TotalInstability" not in [r["kind"] for r in res2["ranges"]], ra.format_table(res2)


def test_fixed_ring_oil_whirl(tmp_path):
    """Plain bearings (ring.fixed, ring speed 0): oil whirl near 0.5 omega_J ([Schweizer] App. C.1)
    is inner-film whirl; the fixed ring's outer film is left out of the responses."""
    t, f_j, phi = runup(1.0)
    ch = base_channels(t, f_j, phi, ring_ratio=0.0)
    for b in ("left", "right"):
        del ch[f"{b}.ring.omega"]
        add_whirl(ch, b, t, 0.47, 100.0, 1000.0, 4e-6, 0.3, 0.7, 0.1)
    res = ra.analyze(write_synthetic(tmp_path, t, ch, fixed=True))
    sub2 = _only(res, "Sub2")
    assert sub2["frequency_ratio"] == pytest.approx(0.47, rel=0.01)
    assert "eps_max.left.outer" not in res["responses"]
    assert "h_min_m.left.outer" not in res["responses"]
    assert res["responses"]["ring_speed_ratio.left"] == pytest.approx(0.0)


def test_failed_short_run_and_bad_input(tmp_path):
    # a failed run of 10 ms: windows of a quarter of the record hold < 4 revolutions at 100 Hz,
    # so nothing can be classified as sub-synchronous; the 1x range and the responses remain
    t, f_j, phi = runup(0.01)
    ch = base_channels(t, f_j, phi)
    out = write_synthetic(tmp_path / "short", t, ch, status="failed")
    res, run, cl, notes = ra.run_analysis(out)
    assert res["status"] == "failed"
    assert [r["kind"] for r in res["ranges"]] == ["synchronous"]
    assert any("revolutions" in n for n in notes) and any("failed" in n for n in notes), notes
    assert res["responses"]["eps_max"] == pytest.approx(0.3)
    assert res["responses"]["Sub1.onset_speed_hz"] is None
    json.dumps(res, allow_nan=False)
    # 10 rows: no window at all
    out = write_synthetic(tmp_path / "rows", t[:10], {k: v[:10] for k, v in ch.items()}, status="failed")
    res, run, cl, notes = ra.run_analysis(out)
    assert res["ranges"] == [] and any("too short" in n for n in notes), notes
    assert res["responses"]["eps_max"] == pytest.approx(0.3)
    json.dumps(res, allow_nan=False)
    with pytest.raises(FileNotFoundError, match="no results file"):
        ra.analyze(tmp_path / "missing")
    # no shaft speed channel
    del ch["rotor.omega"]
    with pytest.raises(AnalysisError, match="rotor.omega"):
        ra.analyze(write_synthetic(tmp_path / "nospeed", t, ch))
    bogus = tmp_path / "bogus"
    bogus.mkdir()
    (bogus / "results.h5").write_text("not an HDF5 file")
    with pytest.raises(AnalysisError, match="cannot read .* as frb-cosim results"):
        ra.analyze(bogus)
    with pytest.raises(ValueError, match="unknown analysis option"):
        ra.analyze(out, threshold=0.3)
    with pytest.raises(ValueError, match="overlap"):
        ra.analyze(out, overlap=1.5)


def test_inner_and_outer_whirl_at_two_frequencies_is_not_total_instability(tmp_path):
    """[Schweizer] Remark 1: inner and outer films unstable at once but at different frequencies
    (Sub2 and Sub3 together) is not Total Instability, even at high eccentricities."""
    t, f_j, phi = runup(1.0, f0=1000.0, rate=1000.0)
    rho = 0.25
    ch = base_channels(t, f_j, phi, rho)
    g = _gate(t, 0.3, 0.8)
    for b in ("left", "right"):
        psi_o = 2 * np.pi * 0.9 * 0.5 * rho * (1000.0 * t + 500.0 * t ** 2)
        psi_i = 2 * np.pi * 0.95 * 0.5 * (1 + rho) * (1000.0 * t + 500.0 * t ** 2)
        ring = 20e-6 * g * np.exp(1j * psi_o)
        journal = ring + 8e-6 * g * np.exp(1j * psi_i)
        ch[f"rotor.{b}_bearing.x"] += journal.real
        ch[f"rotor.{b}_bearing.y"] += journal.imag
        ch[f"{b}.ring.x"], ch[f"{b}.ring.y"] = ring.real, ring.imag
        ch[f"{b}.inner.eps"] = np.where(g > 0, 0.9, 0.3)
        ch[f"{b}.outer.eps"] = np.where(g > 0, 0.9, 0.2)
    res = ra.analyze(write_synthetic(tmp_path, t, ch))
    subs = sorted(r["kind"] for r in res["ranges"] if r["kind"] != "synchronous")
    assert subs == ["Sub2", "Sub3"], ra.format_table(res)
    for r in res["ranges"]:
        if r["kind"] != "synchronous":
            assert r["onset_time_s"] == pytest.approx(0.3, abs=0.01) and r["end_time_s"] == pytest.approx(0.8, abs=0.01)
    assert _only(res, "Sub2")["amplitude_m"] == pytest.approx(8e-6, rel=0.04)
    assert _only(res, "Sub3")["amplitude_m"] == pytest.approx(20e-6, rel=0.04)


def test_sub1_to_sub2_bifurcation_is_a_frequency_jump(tmp_path):
    """[Schweizer] sec. 1 (III): the inner whirl jumps from the conical mode (bearings in anti-phase)
    to the translational mode (in phase) at a higher frequency: one Sub1 range, then one Sub2
    range, split at the jump.  A whirl whose bearing phase drifts through 90 deg on one continuous
    frequency track (the mode's node crossing a bearing) keeps its label."""
    t, f_j, phi = runup(1.6)
    ch = base_channels(t, f_j, phi)
    t_jump = 0.9
    for b, ph in (("left", 0.0), ("right", np.pi)):
        add_whirl(ch, b, t, 0.55, 100.0, 1000.0, 3e-6, 0.3, t_jump, ph)
    for b in ("left", "right"):
        add_whirl(ch, b, t, 0.62, 100.0, 1000.0, 3e-6, t_jump, 1.4, 0.2)
    res = ra.analyze(write_synthetic(tmp_path / "jump", t, ch))
    T = auto_window(t, f_j)
    s1, s2 = _only(res, "Sub1"), _only(res, "Sub2")
    assert abs(s1["onset_time_s"] - 0.3) <= 0.25 * T and abs(s2["end_time_s"] - 1.4) <= 0.25 * T
    assert abs(s1["end_time_s"] - t_jump) <= 0.5 * T and s2["onset_time_s"] == pytest.approx(s1["end_time_s"])
    assert s1["frequency_ratio"] == pytest.approx(0.55, rel=0.01)
    assert s2["frequency_ratio"] == pytest.approx(0.62, rel=0.01)
    # phase drift without a jump: right bearing amplitude goes 1 -> -0.6 of the left one
    t, f_j, phi = runup(1.2)
    ch = base_channels(t, f_j, phi)
    add_whirl(ch, "left", t, 0.6, 100.0, 1000.0, 3e-6, 0.2, 1.0)
    g = _gate(t, 0.2, 1.0)
    s = np.clip((t - 0.2) / 0.8, 0, 1)
    psi = 2 * np.pi * 0.6 * (100.0 * t + 500.0 * t ** 2)
    z = 3e-6 * g * (1 - 1.6 * s) * np.exp(1j * psi)
    ch["rotor.right_bearing.x"] += z.real
    ch["rotor.right_bearing.y"] += z.imag
    res = ra.analyze(write_synthetic(tmp_path / "drift", t, ch))
    subs = [r["kind"] for r in res["ranges"] if r["kind"] != "synchronous"]
    assert subs == ["Sub2"], ra.format_table(res)


def test_outer_whirl_handing_over_to_total_instability_at_a_close_frequency(tmp_path):
    """At constant speed an outer whirl at 300 Hz turns into Total Instability at 320 Hz (within
    the 6-bin energy window of each other): the Sub3 range ends and the TI range starts at the
    hand-over, instead of the Sub3 range running on through the TI component."""
    t = np.arange(0.0, 1.0 + 0.5 / FS, 1.0 / FS)
    f_j = np.full_like(t, 2000.0)
    phi = 2 * np.pi * 2000.0 * t
    ch = base_channels(t, f_j, phi, ring_ratio=0.25)
    g3, gt = _gate(t, 0.2, 0.5), _gate(t, 0.5, 10.0)
    for b in ("left", "right"):
        ring = 15e-6 * g3 * np.exp(2j * np.pi * 300.0 * t) + 0.95 * C_O * gt * np.exp(2j * np.pi * 320.0 * t)
        journal = ring + 0.93 * C_I * gt * np.exp(2j * np.pi * 320.0 * t) + 3e-6 * g3 * np.exp(2j * np.pi * 300.0 * t)
        ch[f"rotor.{b}_bearing.x"] += journal.real
        ch[f"rotor.{b}_bearing.y"] += journal.imag
        ch[f"{b}.ring.x"], ch[f"{b}.ring.y"] = ring.real, ring.imag
        ch[f"{b}.inner.eps"] = np.where(gt > 0, 0.93, 0.3)
        ch[f"{b}.outer.eps"] = np.where(gt > 0, 0.95, np.where(g3 > 0, 0.6, 0.2))
    res = ra.analyze(write_synthetic(tmp_path, t, ch))
    T = auto_window(t, f_j)
    s3, ti = _only(res, "Sub3"), _only(res, "TotalInstability")
    assert abs(s3["onset_time_s"] - 0.2) <= 0.25 * T, ra.format_table(res)
    assert abs(s3["end_time_s"] - 0.5) <= 0.5 * T and abs(ti["onset_time_s"] - 0.5) <= 0.5 * T, ra.format_table(res)
    assert s3["frequency_hz"] == pytest.approx(300.0, rel=0.01) and ti["frequency_hz"] == pytest.approx(320.0, rel=0.01)
    assert res["responses"]["TotalInstability.onset_speed_hz"] == pytest.approx(2000.0)
