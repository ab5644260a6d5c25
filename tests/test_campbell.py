"""Campbell diagrams and mode tracking (orchestrator.analysis.campbell, fmu_rotor.mode_tracking):

* MAC tracking keeps each mode's identity through a frequency crossing (two uncoupled
  oscillators along fixed, non-axis directions; the exact answer is known), where sorting by
  frequency swaps them;
* a rigid rotor (two 1 kg point masses on a massless rigid shaft) on two identical linear
  bearings: the closed-form damped frequency sqrt(k/m - (c/2m)^2);
* the same rotor in two floating ring bearings: at each speed the tracked modes are the
  eigenvalues of the 1 kg journal + ring on the inner and outer film coefficients, written
  out here as an 8 x 8 first-order system (a Jeffcott-type model solved independently);
* the default rotor: no tracked branch ends inside the speed range (the forward branch that
  stopped near 130 000 rpm when each speed kept its first n modes by frequency);
* the figures carry their axes, units, order lines, critical-speed markers;
* gravity: stability reads the system's own gravity; a system without gravity uses none;
  rotor and rings disagreeing is a clear error.
"""
import math
from pathlib import Path

import numpy as np
import pytest

from fmu_bearing.static.coefficients import bearing_coefficients
from fmu_bearing.static.equilibrium import FilmModel, bearing_equilibrium
from fmu_rotor.mode_tracking import mac_matrix, track_modes
from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE, load_rotor_file, load_rotor_text
from orchestrator.analysis.campbell import campbell_frb, campbell_linear
from orchestrator.analysis.campbell_plots import campbell_figure, mode_shapes_figure
from test_stability_map import RIGID_ROTOR

ROOT = Path(__file__).resolve().parents[1]
G = 9.80665


def test_mac_tracking_keeps_identity_through_a_crossing():
    # two oscillators along fixed directions at 30 deg: K = R diag(k1(s), k2) R^T, M = I.
    # k1 rises with s, so the two frequencies cross at s = 1.25; the eigenvectors never change.
    th = math.radians(30.0)
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    s = np.linspace(0.0, 2.5, 26)
    w1 = 2 * math.pi * 100.0 * (1.0 + s)
    w2 = np.full_like(s, 2 * math.pi * 225.0)
    vecs, lams = [], []
    for a, b in zip(w1, w2):
        K = R @ np.diag([a * a, b * b]) @ R.T
        ev, V = np.linalg.eigh(K)          # sorted by frequency: the columns swap at the crossing
        lams.append(1j * np.sqrt(ev))
        vecs.append(V.astype(complex) * np.exp(1j * 0.7))   # an arbitrary phase
    idx, q = track_modes(vecs, lams, 2)
    f_track = np.array([[lams[i][idx[i, k]].imag for k in range(2)] for i in range(len(s))])
    assert np.allclose(f_track[:, 0], w1, rtol=1e-12) and np.allclose(f_track[:, 1], w2, rtol=1e-12)
    # sorting alone would have swapped them (the test is not vacuous)
    assert np.any(idx[:, 0] == 1) and np.any(idx[:, 0] == 0)
    for i in range(len(s)):
        m = mac_matrix(R, vecs[i][:, idx[i]])
        assert np.allclose(np.diag(m), 1.0, atol=1e-12)
    assert np.allclose(q, 1.0, atol=1e-12)
    with pytest.raises(ValueError, match="positive integer"):
        track_modes(vecs, lams, 0)


def test_rigid_rotor_on_linear_bearings_matches_closed_form():
    k, c, m = 4.0e6, 150.0, 1.0
    text = RIGID_ROTOR.replace('name = "a"\nnode = 0', f'name = "a"\nnode = 0\nkxx = {k}\nkyy = {k}\ncxx = {c}\ncyy = {c}')
    text = text.replace('name = "b"\nnode = 1', f'name = "b"\nnode = 1\nkxx = {k}\nkyy = {k}\ncxx = {c}\ncyy = {c}')
    d = load_rotor_text(text)
    cb = campbell_linear(d, np.linspace(0.0, 3000.0, 4), n_modes=4)
    wd = math.sqrt(k / m - (c / (2 * m)) ** 2)
    # translation and tilt of this rotor have the same frequency (point masses at the bearings)
    assert np.allclose(cb.frequency_hz, wd / (2 * math.pi), rtol=1e-6)
    zeta = c / (2 * math.sqrt(k * m))
    assert np.allclose(cb.log_dec, 2 * math.pi * zeta / math.sqrt(1 - zeta ** 2), rtol=1e-5)


def _hand_frb(params, w):
    """Eigenvalues of a 1 kg journal on the inner film, ring on inner + outer film (x, y)."""
    fm = FilmModel(dict(params, gravity=G))
    eq = bearing_equilibrium(fm, w, (0.0, -1.0 * G), ring_gravity=(0.0, -G))
    bc = bearing_coefficients(fm, eq)
    Ki, Ci, Ko, Co, mr = bc.inner.K, bc.inner.C, bc.outer.K, bc.outer.C, fm.m_ring
    M = np.diag([1.0, 1.0, mr, mr])
    K = np.block([[Ki, -Ki], [-Ki, Ki + Ko]])
    C = np.block([[Ci, -Ci], [-Ci, Ci + Co]])
    A = np.block([[np.zeros((4, 4)), np.eye(4)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    lam = np.linalg.eigvals(A)
    return lam[lam.imag > 0]


def test_campbell_with_floating_ring_bearings_matches_hand_model():
    params = {"film_model": "short"}
    d = load_rotor_text(RIGID_ROTOR)
    speeds = np.array([2000.0, 6000.0, 12000.0])
    cb = campbell_frb(d, {"a": params, "b": params}, speeds, gravity=G, n_modes=4)
    assert cb.bearing_model == "frb" and cb.gravity == G
    for i, w in enumerate(speeds):
        ref = _hand_frb(params, w)
        for k in range(4):
            lam = complex(-cb.log_dec[i, k] / (2 * math.pi) * 2 * math.pi * cb.frequency_hz[i, k],
                          2 * math.pi * cb.frequency_hz[i, k])
            # the shaft is rigid to 1e-7 of the film stiffness: agreement to ~1e-6
            assert np.min(np.abs(ref - lam)) < 1e-5 * abs(lam), (w, lam, ref)
    # the ring moves in these modes (the ring is a DOF, not reduced away)
    assert np.all(np.isfinite(cb.ring_shapes)) and np.abs(cb.ring_shapes).max() > 0.01


def test_default_rotor_branches_run_through_the_range_and_figures():
    d = load_rotor_file(DEFAULT_ROTOR_FILE)
    speeds = np.linspace(0.0, 31416.0, 33)
    cb = campbell_linear(d, speeds, n_modes=8)
    assert np.all(np.isfinite(cb.frequency_hz))          # no branch ends inside the range
    # MAC 0.5 on the step from rest (any combination of a degenerate pair), near 1 after it
    assert np.nanmin(cb.mac[1]) > 0.49 and np.nanmin(cb.mac[2:]) > 0.9
    # the fourth forward branch (4038 Hz at rest) keeps rising to the top speed
    k = int(np.argmin(np.abs(cb.frequency_hz[0] - 4038.0) + 1e9 * ~cb.forward[1]))
    assert cb.forward[1:, k].all() and np.all(np.diff(cb.frequency_hz[1:, k]) > 0)
    assert cb.frequency_hz[-1, k] > 7000.0
    # before: each speed kept its first 8 modes by frequency, which drops this branch above
    # ~140 000 rpm where a falling backward mode and the next one overtake it
    from fmu_rotor.modal import modal_analysis
    assert cb.frequency_hz[-1, k] > max(m.frequency_hz for m in modal_analysis(d, speeds[-1], 8))
    crit = cb.critical_speeds(1.0)
    assert [c["mode"] for c in crit] and all(c["speed_rpm"] > 0 for c in crit)
    for c in crit:   # on the 1x line, between the neighbouring grid frequencies of its mode
        assert c["frequency_hz"] == pytest.approx(c["speed_rad_s"] / (2 * math.pi))
    fig = campbell_figure(cb)
    ax, bx = fig.axes
    assert ax.get_ylabel() == "damped natural frequency [Hz]" and bx.get_xlabel() == "shaft speed [rpm]"
    assert bx.get_ylabel() == "log decrement [-]"
    labels = [line.get_label() for line in ax.get_lines()]
    assert "1x" in labels and "0.5x" in labels
    assert sum(lb.startswith("critical speed") for lb in labels) == len(crit)
    assert sum(lb.startswith("mode ") for lb in labels) == 8
    one_x = next(line for line in ax.get_lines() if line.get_label() == "1x")
    assert one_x.get_xdata()[-1] == pytest.approx(31416.0 * 30 / math.pi)
    assert one_x.get_ydata()[-1] == pytest.approx(31416.0 / (2 * math.pi))
    fig_hz = campbell_figure(cb, speed_unit="hz", log_dec_panel=False)
    ax = fig_hz.axes[0]
    assert ax.get_xlabel() == "shaft speed [Hz]"
    one_x = next(line for line in ax.get_lines() if line.get_label() == "1x")
    assert np.allclose(one_x.get_xdata(), one_x.get_ydata())
    shapes = mode_shapes_figure(cb, 20000.0, n_modes=4)
    vis = [a for a in shapes.axes if a.get_visible()]
    assert len(vis) == 4 and all(a.get_title().startswith("mode ") and " Hz" in a.get_title() for a in vis)
    assert vis[-1].get_xlabel() == "axial position z [mm]"
    with pytest.raises(ValueError, match="speed_unit"):
        campbell_figure(cb, speed_unit="cpm")
    # measured tracks (e.g. a run-up's sub-synchronous whirl) drawn over the model, in rpm
    fig = campbell_figure(cb, measured=[("Sub1", [1000.0, 2000.0], [100.0, 200.0])])
    line = next(ln for ln in fig.axes[0].get_lines() if ln.get_label() == "measured: Sub1")
    assert np.allclose(line.get_xdata(), np.array([1000.0, 2000.0]) * 30 / math.pi)


def test_system_gravity_is_the_runs_gravity(tmp_path):
    from orchestrator.analysis.stability_map import system_gravity
    from orchestrator.cosim.system_file import load_system_file

    assert system_gravity(load_system_file(ROOT / "examples" / "laval_rotor_c21_frb.toml")) == 9.81
    assert system_gravity(load_system_file(ROOT / "examples" / "laval_rotor_frb.toml")) == 0.0
    text = (ROOT / "examples" / "laval_rotor_c21_frb.toml").read_text()
    rotor = str(ROOT / "examples" / "laval_rotor_c21.toml")
    text = text.replace('"laval_rotor_c21.toml"', repr(rotor).replace("'", '"'))
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("gravity = 9.81", "gravity = 0.0", 1))
    with pytest.raises(ValueError, match=r"gravity differs .*rotor file \[gravity\]\) = 9\.81.* = 0"):
        system_gravity(load_system_file(bad))
    from orchestrator.cli.main import main
    assert main(["stability", str(bad), "--speeds", "2000", "--no-plot", "--out", str(tmp_path / "s")]) == 2
    # the default case has no gravity, in the run and in the stability map
    from orchestrator.cosim.system_file import DEFAULT_SYSTEM_FILE
    assert system_gravity(load_system_file(DEFAULT_SYSTEM_FILE)) == 0.0


def test_campbell_cli_system_and_rotor_files(tmp_path):
    import json

    from orchestrator.cli.main import main

    png = tmp_path / "c.png"
    assert main(["campbell", str(ROOT / "examples" / "default_turbocharger.toml"), "--plot", str(png),
                 "--points", "3", "--modes", "4", "--speed-unit", "hz"]) == 0
    doc = json.loads((tmp_path / "c.json").read_text())
    assert doc["bearing_model"] == "frb" and doc["gravity_m_s2"] == 0.0 and len(doc["speeds_rpm"]) == 3
    assert png.stat().st_size > 10000 and (tmp_path / "c_mode_shapes.png").stat().st_size > 10000
    assert main(["campbell", DEFAULT_ROTOR_FILE, "--bearings", "frb", "--plot", str(png)]) == 2
    assert main(["campbell", DEFAULT_ROTOR_FILE, "--plot", str(png), "--points", "3"]) == 0
    assert json.loads((tmp_path / "c.json").read_text())["bearing_model"] == "linear"


def test_whirl_summary_lists_the_ranges():
    from orchestrator.analysis.runup import whirl_summary

    sync = {"kind": "synchronous", "onset_speed_hz": 0.0, "end_speed_hz": 3333.3, "frequency_ratio": 1.0,
            "bearing": "b", "amplitude_m": 1e-5}
    res = {"speed_range_hz": [0.0, 3333.3], "ranges": [sync]}
    assert whirl_summary(res).startswith("none: synchronous response only, 0 .. 199,998 rpm")
    sub = dict(sync, kind="Sub1", onset_speed_hz=390.0, end_speed_hz=1300.0, frequency_ratio=0.637,
               amplitude_m=5.5e-6)
    res["ranges"].append(sub)
    assert whirl_summary(res) == "Sub1 0.637x from 23,400 to 78,000 rpm (b, 5.5 um)"
