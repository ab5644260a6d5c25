"""``frb-cosim analyze`` / ``frb-cosim report`` end to end on one short real co-simulation.

The run: the Laval rotor of [Schweizer] App. C.2.1 in its two floating ring bearings, run up fast,
0 -> 2000 Hz in 0.1 s (10 000 macro steps).  Its inner films become unstable during the run.
The classification finds that from the journal whirl spectrum alone; the test checks the
measured whirl frequency against a quantity the classifier does not use, the inner film's
effective angular velocity omega_J + omega_R - 2 d(delta)/dt that the bearing FMU computes from
the film kinematics ([Schweizer] eq. A.9).  The bearings of the symmetric rotor whirl in phase,
i.e. in the translational mode: Sub2.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fmpy")
pytest.importorskip("h5py")

from orchestrator.cli.main import main  # noqa: E402
from orchestrator.cosim.results import load_results  # noqa: E402
from orchestrator.analysis import runup as ra  # noqa: E402

from test_runup_analysis import base_channels, runup, write_synthetic  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
LAVAL = REPO / "examples" / "laval_rotor_frb.toml"


@pytest.fixture(scope="module")
def fast_run(env, tmp_path_factory):
    d = tmp_path_factory.mktemp("fast_runup")
    text = LAVAL.read_text().replace(
        'parameters.rotor_file = "laval_rotor.toml"',
        f'parameters.rotor_file = "{LAVAL.parent / "laval_rotor.toml"}"\n'
        f'parameters."speed.end_speed" = {2 * math.pi * 2000.0}\nparameters."speed.ramp_time" = 0.1')
    text = text.replace("stop_time = 10.0", "stop_time = 0.1")
    assert "speed.ramp_time" in text and "stop_time = 0.1" in text
    (d / "fast.toml").write_text(text)
    out = d / "out"
    assert main(["run", str(d / "fast.toml"), "--out", str(out), "--no-progress", "--no-plots"]) == 0
    return out


@pytest.mark.slow
def test_cli_analyze_on_a_real_run(fast_run, capsys):
    assert main(["analyze", str(fast_run)]) == 0
    text = capsys.readouterr().out
    assert "Sub2" in text and "synchronous" in text and "analysis:" in text
    res = json.loads((fast_run / "analysis.json").read_text())
    assert res == json.loads(json.dumps(ra.analyze(fast_run)))
    assert res["format"] == "frb-cosim analysis 1" and res["status"] == "completed"
    assert res["speed_range_hz"][1] == pytest.approx(2000.0, rel=1e-3)
    sub = [r for r in res["ranges"] if r["kind"] != "synchronous"]
    assert [r["kind"] for r in sub] == ["Sub2"], ra.format_table(res)
    s2 = sub[0]
    assert 500.0 < s2["onset_speed_hz"] < 1900.0
    assert s2["amplitude_m"] > 1e-6
    # independent check against the bearing's own kinematics ([Schweizer] eq. A.9): with the inner
    # film orbit dominated by a forward whirl at f_w, d(delta)/dt ~ 2 pi f_w, so the recorded
    # omega_eff = omega_J + omega_R - 2 d(delta)/dt ~ omega_J + omega_R - 4 pi f_w; a synchronous
    # orbit would give omega_R - omega_J instead (about -0.7 (omega_J + omega_R) here)
    r = load_results(fast_run)
    t = r["time"]
    inside = (t > s2["onset_time_s"]) & (t < s2["end_time_s"])
    wj = r["rotor.omega"][inside]
    for b in ("left", "right"):
        wr = r[f"{b}.ring.omega"][inside]
        measured = np.mean(r[f"{b}.inner.omega_eff"][inside]) / np.mean(wj + wr)
        predicted = np.mean(wj + wr - 2 * s2["frequency_ratio"] * wj) / np.mean(wj + wr)
        assert measured == pytest.approx(predicted, abs=0.08), (b, measured, predicted)
        assert abs(measured - np.mean(wr - wj) / np.mean(wj + wr)) > 0.5
    # responses from the recorded channels
    rsp = res["responses"]
    assert rsp["eps_max"] == pytest.approx(max(np.max(r[f"{b}.{f}.eps"]) for b in ("left", "right")
                                               for f in ("inner", "outer")))
    assert rsp["ring_speed_ratio.left"] == pytest.approx(np.mean(r["left.ring.speed_ratio"][t >= 0.09]), rel=1e-6)
    assert rsp["Sub2.onset_speed_hz"] == s2["onset_speed_hz"]


@pytest.mark.slow
def test_cli_report_and_plots(fast_run, tmp_path, capsys):
    out = tmp_path / "rep" / "page.html"
    assert main(["report", str(fast_run), "--out", str(out), "--orbit-time", "0.05",
                 "--channel", "left.journal.Fy"]) == 0
    assert "report:" in capsys.readouterr().out
    page = out.read_text()
    assert page.startswith("<!DOCTYPE html>") and "Laval rotor" in page
    assert "<td class='l kind'>Sub2</td>" in page and "Sub2.onset_speed_hz" in page
    assert page.count("data:image/png;base64,") >= 9
    assert "waterfall_left.journal.Fy" in page
    figs = fast_run / "analysis"
    for stem in ("campbell", "eccentricities", "omega_eff", "orbits", "force_spectra", "waterfall_left_whirl"):
        assert (figs / f"{stem}.png").stat().st_size > 5000
        assert (figs / f"{stem}.pdf").read_bytes()[:4] == b"%PDF"
    assert "../../" in page or str(figs) in page or "analysis/" in page     # PDF links
    assert main(["analyze", str(fast_run), "--json", str(tmp_path / "a.json"), "--window", "0.01"]) == 0
    assert json.loads((tmp_path / "a.json").read_text())["format"] == "frb-cosim analysis 1"


def test_cli_bad_input_is_a_clear_error(tmp_path, capsys):
    assert main(["analyze", str(tmp_path / "missing")]) == 2
    assert "no results file" in capsys.readouterr().err
    t, f_j, phi = runup(0.05)
    ch = base_channels(t, f_j, phi)
    del ch["rotor.omega"]
    out = write_synthetic(tmp_path / "nospeed", t, ch)
    assert main(["analyze", str(out)]) == 2
    assert "shaft speed channel rotor.omega was not recorded" in capsys.readouterr().err
    assert main(["report", str(out)]) == 2
    capsys.readouterr()
    ch["rotor.omega"] = 2 * np.pi * f_j
    out = write_synthetic(tmp_path / "ok", t, ch, status="interrupted")
    assert main(["analyze", str(out), "--window", "-1"]) == 2
    assert "window_s" in capsys.readouterr().err
    assert main(["analyze", str(out), "--channel", "nope.x", "--plots"]) == 2
    assert "nope.x was not recorded" in capsys.readouterr().err
    assert main(["analyze", str(out)]) == 0
    captured = capsys.readouterr()
    assert "[interrupted]" in captured.out and "run status is interrupted" in captured.err


def test_campbell_of_a_real_run_has_the_floating_ring_bearings(fast_run):
    """api / report / analyze --plots: the Campbell diagram of the run's system with its floating
    ring bearings linearized at each speed, the run's measured whirl on it (not the rotor file's
    linear bearings, which the fallback would say in its title)."""
    from orchestrator import api

    fig = api.load(fast_run).campbell()
    ax = fig.axes[0]
    assert "floating ring bearings, linearized" in ax.get_title()
    labels = [ln.get_label() for ln in ax.lines]
    assert "1x" in labels and any(lb.startswith("measured: Sub2") for lb in labels), labels
