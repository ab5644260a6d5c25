"""The figures of a run (orchestrator.analysis.figures) and the Python API (orchestrator.api),
checked by inspecting the returned Figures on a synthetic run-up whose content is known: axis
labels with units, the lines and order lines drawn, the 1x ridge at the shaft speed, the 1x
amplitude and phase lag of a known response, the sub-synchronous amplitude of a known whirl;
the report in engineering units without absolute paths; the plotting modules leave the
process's matplotlib backend alone; the example notebook runs."""
from __future__ import annotations

import io
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orchestrator import api
from orchestrator.analysis import units as U

from test_runup_analysis import C_I, add_whirl, base_channels, runup, write_synthetic

REPO = Path(__file__).resolve().parents[1]
A1 = 1.0e-6            # 1x amplitude of base_channels: z = A1 e^{i phi}, so y = A1 sin(phi)
W_AMP = 3.0e-6         # the whirl added in 0.4 ... 0.8 s
W_RATIO = 0.6
LAG_DEG = 90.0         # y = A1 sin(phi) = A1 cos(phi - 90 deg)


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """1.2 s run-up 100 -> 1300 Hz; forward whirl 0.6 x shaft speed, 3 um, 0.4 ... 0.8 s on both
    bearings; a static drift of the journals (run-up trend) that only detrending removes."""
    t, f_j, phi = runup(1.2)
    ch = base_channels(t, f_j, phi)
    for b in ("left", "right"):
        add_whirl(ch, b, t, W_RATIO, 100.0, 1000.0, W_AMP, 0.4, 0.8)
        ch[f"rotor.{b}_bearing.y"] = ch[f"rotor.{b}_bearing.y"] - 4e-6 * t / t[-1]
        ch[f"{b}.journal.Fx"] = 5.0 * np.cos(phi) + 1.0
        ch[f"{b}.inner.omega_eff"] = 2 * np.pi * 1.3 * f_j
        ch[f"{b}.outer.omega_eff"] = 2 * np.pi * 0.3 * f_j
    return write_synthetic(tmp_path_factory.mktemp("figures"), t, ch)


@pytest.fixture(scope="module")
def run(synthetic):
    return api.load(synthetic)


def _labels(ax):
    return ax.get_xlabel(), ax.get_ylabel()


def test_units_conversions_and_labels():
    assert U.speed_from_rad_s(2 * math.pi * 1000.0, "rpm") == pytest.approx(60000.0)
    assert U.speed_from_hz(1000.0, "hz") == pytest.approx(1000.0)
    assert U.hz_from_speed(U.speed_from_hz(123.4, "rpm"), "rpm") == pytest.approx(123.4)
    assert U.speed_label("rpm") == "shaft speed [rpm]" and U.speed_label("HZ") == "shaft speed [Hz]"
    with pytest.raises(ValueError, match="speed unit must be one of rpm, hz"):
        U.check_speed_unit("cpm")
    name, v, u = U.response_display("h_min_m.left.inner", 5.584e-06)
    assert (name, u) == ("minimum film thickness (left, inner)", "\u00b5m") and v == pytest.approx(5.584)
    assert U.response_display("Sub1.onset_speed_hz", 1000.0)[1:] == (pytest.approx(60000.0), "rpm")
    assert U.response_display("power_loss_max_W.left", 12.0)[2] == "W"
    assert U.response_display("eps_max", 0.3)[1:] == (0.3, "-")


def test_waterfall_axes_order_lines_and_1x_ridge(run):
    fig = run.waterfall()
    fig.savefig(io.BytesIO(), format="png")           # the 3-D axes project their polygons when drawn
    ax3, top = fig.axes[0], fig.axes[1]
    assert ax3.name == "3d" and len(ax3.collections[0].get_paths()) >= 20      # one spectrum per speed slice
    assert ax3.get_xlabel() == "frequency [Hz]" and ax3.get_ylabel() == "shaft speed [rpm]"
    assert ax3.get_zlabel() == "y [\u00b5m]"
    assert _labels(top) == ("frequency [Hz]", "shaft speed [rpm]")
    labels = [ln.get_label() for ln in top.lines]
    for name in ("1x", "0.5x", "0.5 (omega_J + omega_R) left", "0.5 omega_R left", "0.5 omega_R right"):
        assert name in labels, labels
    # 0.5 omega_R: ring at 0.3 x shaft speed -> 0.15 x in Hz against rpm / 60
    ln = top.lines[labels.index("0.5 omega_R left")]
    assert np.allclose(ln.get_xdata(), 0.15 * np.asarray(ln.get_ydata()) / 60.0, rtol=1e-3)
    # the 1x ridge of the top view: each row's maximum at the row's shaft speed / 60
    mesh = top.collections[0]
    db = np.asarray(mesh.get_array())                          # (speed rows, frequency columns) [dB]
    edges = np.asarray(mesh.get_coordinates())                 # cell corners (rows + 1, columns + 1, 2)
    f_cols = 0.5 * (edges[0, 1:, 0] + edges[0, :-1, 0])
    sp_rows = 0.5 * (edges[1:, 0, 1] + edges[:-1, 0, 1]) / 60.0
    assert db.shape == (sp_rows.size, f_cols.size)
    df = float(np.median(np.diff(f_cols)))
    outside = [k for k in range(db.shape[0]) if not 0.35 < (sp_rows[k] - 100) / 1000 < 0.85]  # away from the whirl
    assert len(outside) > 20
    for k in outside[2::5]:
        assert abs(f_cols[np.argmax(db[k])] - sp_rows[k]) < 0.02 * sp_rows[k] + 3 * df
    # the x range ends just past the top 1x frequency (no empty third)
    assert top.get_xlim()[1] == pytest.approx(1.1 * top.get_ylim()[1] / 60.0, rel=0.02)
    leg = top.get_legend()
    from matplotlib.colors import to_rgb

    assert leg is not None and all(to_rgb(t.get_color()) == (0.0, 0.0, 0.0) for t in leg.get_texts())


def test_waterfall_in_hz_and_detrended_low_band(run):
    fig = run.waterfall(speed_unit="hz")
    assert fig.axes[1].get_ylabel() == "shaft speed [Hz]"
    # the journals drift by 4 um over the run: after the per-window detrend the lowest bins hold
    # far less than the 1 um 1x line (mean removal alone leaves the drift's ramp there)
    from orchestrator.analysis.spectra import amplitude_spectrogram

    d = run.data
    _, sp, fr, amp = amplitude_spectrogram(d.t, d.results["rotor.left_bearing.y"], d.speed_hz)
    low = (fr > 0) & (fr < 20.0)
    late = sp > 1000.0
    assert float(np.max(amp[np.ix_(late, low)])) < 0.02 * A1


def test_whirl_waterfall_two_sided_with_classified_marks(run):
    fig = run.whirl_waterfall("left")
    top = fig.axes[1]
    assert top.get_xlim()[0] < 0 and "backward whirl" in top.get_xlabel()
    marks = [ln for ln in top.lines if ln.get_label() == "classified Sub2"]
    assert marks and np.allclose(marks[0].get_xdata() / (np.asarray(marks[0].get_ydata()) / 60), W_RATIO, atol=0.01)


def test_bode_amplitude_and_phase_of_a_known_response(run):
    fig = run.bode()
    ax_a, ax_p = fig.axes[0], fig.axes[1]
    assert ax_a.get_ylabel() == "1x amplitude [\u00b5m]" and ax_p.get_ylabel() == "1x phase lag [deg]"
    assert ax_p.get_xlabel() == "shaft speed [rpm]"
    labels = [ln.get_label() for ln in ax_a.lines]
    assert "left journal y (rel. housing)" in labels and "right journal y (rel. housing)" in labels
    ln = ax_a.lines[labels.index("left journal y (rel. housing)")]
    sp, amp = np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata())
    outside = np.isfinite(amp) & ((sp < 60 * 450) | (sp > 60 * 950))   # away from the whirl's gates
    assert outside.sum() > 10
    assert np.allclose(amp[outside], 1e6 * A1, rtol=0.03)
    lag = np.asarray(ax_p.lines[labels.index("left journal y (rel. housing)")].get_ydata())
    assert np.allclose(lag[outside], LAG_DEG, atol=2.0)


def test_amplitudes_sub_synchronous_where_the_whirl_is(run):
    fig = run.amplitudes()
    ax = fig.axes[0]
    assert _labels(ax) == ("shaft speed [rpm]", "whirl amplitude [\u00b5m]")
    by = {ln.get_label(): ln for ln in ax.lines}
    sub = by[[k for k in by if k.startswith("sub-synchronous")][0]]
    sp, a = np.asarray(sub.get_xdata()) / 60.0, np.asarray(sub.get_ydata())
    inside = (sp > 100 + 1000 * 0.45) & (sp < 100 + 1000 * 0.75)
    outside = np.isfinite(a) & ((sp < 100 + 1000 * 0.35) | (sp > 100 + 1000 * 0.85))
    assert np.allclose(a[inside], 1e6 * W_AMP, rtol=0.1)
    assert np.max(a[outside]) < 0.1 * 1e6 * W_AMP
    one = np.asarray(by["1x forward"].get_ydata())
    assert np.nanmedian(one) == pytest.approx(1e6 * A1, rel=0.05)


def test_orbits_small_multiples_at_chosen_speeds(run):
    speeds = [20000.0, 40000.0, 70000.0]
    fig = run.orbits(speeds=speeds)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 2 * len(speeds)                   # rows bearings, columns speeds
    assert axes[0].get_title().endswith("rpm") and axes[0].get_title().startswith("20")
    assert "y [\u00b5m]" in axes[0].get_ylabel() and axes[-1].get_xlabel() == "x [\u00b5m]"
    z = axes[0].lines[0].get_xdata() + 1j * axes[0].lines[0].get_ydata()
    # 10 revolutions of the 1 um synchronous orbit (the drift moves the centre by < 0.4 um)
    r = np.abs(z - z.mean())
    assert np.median(r) == pytest.approx(1e6 * A1, rel=0.1)
    assert np.ptp(z.real) < 3.0                                 # one orbit, not a run-up filled disc
    with pytest.raises(ValueError, match="speed unit"):
        run.orbits(speed_unit="cpm")


def test_film_figures_have_units_and_lines(run):
    fig = run.eccentricities()
    assert len(fig.axes) == 2 and _labels(fig.axes[0]) == ("shaft speed [rpm]", "eccentricity ratio [-]")
    assert [ln.get_label() for ln in fig.axes[0].lines] == ["inner film", "outer film"]
    fig = run.ring_speed_ratio()
    ax = fig.axes[0]
    assert _labels(ax) == ("shaft speed [rpm]", "ring speed / journal speed [-]")
    assert np.allclose(ax.lines[0].get_ydata(), 0.3)
    fig = run.omega_eff()
    y = np.asarray(fig.axes[0].lines[0].get_ydata())
    assert np.allclose(y, 1.3) and "omega_eff / omega_J" in fig.axes[0].get_ylabel()
    fig = run.force_spectra()
    assert "N" in fig.axes[1].get_ylabel() or any("[N]" in a.get_ylabel() or "N [dB]" in a.get_ylabel()
                                                   for a in fig.axes)
    leg = fig.axes[0].get_legend()
    assert leg.get_frame().get_facecolor()[:3] == (1.0, 1.0, 1.0)      # no white text on grey


def test_campbell_returns_a_figure_in_rpm(run):
    fig = run.campbell(n_speeds=3)
    ax = fig.axes[0]
    assert _labels(ax) == ("shaft speed [rpm]", "frequency [Hz]")
    labels = [ln.get_label() for ln in ax.lines]
    assert "1x" in labels and "measured Sub2" in labels


def test_analysis_and_whirl_summary(run):
    a = run.analysis()
    assert [r["kind"] for r in a["ranges"] if r["kind"] != "synchronous"] == ["Sub2"]  # in phase: translational
    s = run.whirl_summary()
    assert s.startswith("yes: Sub2") and "rpm" in s and "0.60 x" in s
    assert run.results["rotor.omega"].dtype == float


def test_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no results file"):
        api.load(tmp_path / "nothing")
    with pytest.raises(ValueError, match="unknown override"):
        api.execute(None, tmp_path / "x", stop_tim=0.1)
    with pytest.raises(ValueError, match="stop_time must be a positive"):
        api.execute(None, tmp_path / "x", stop_time=-1.0)


def test_report_engineering_units_and_no_absolute_paths(synthetic, tmp_path):
    from orchestrator.analysis.report import _strip_paths, build_html
    from orchestrator.analysis.runup import run_analysis

    result, rd, cl, notes = run_analysis(synthetic)
    page = build_html(result, rd.info, rd, notes, [], tmp_path)
    assert str(synthetic.resolve()) not in page and str(synthetic) not in page
    assert "results.h5" in page                                   # the results named, not where they lie
    assert str(synthetic) not in _strip_paths(f"see {synthetic.resolve()}/results.h5", synthetic)
    body = page.split("<h2>Responses</h2>")[1]
    assert "h_min_m" not in body.replace("title='h_min_m", "")     # raw keys only as hover titles
    h_um = 1e6 * C_I * (1 - 0.3)
    assert f"<td>{h_um:.4g}</td><td class='l'>\u00b5m</td>" in body
    assert "minimum film thickness (left, inner)" in body and "onset [rpm]" in page
    assert "sub-synchronous whirl" in page and "yes: Sub2" in page


def test_plot_modules_leave_the_backend_alone(synthetic, tmp_path):
    """Importing the plotting modules and drawing every standard plot keeps the backend the
    process chose (here svg, picked by MPLBACKEND)."""
    code = (
        "import matplotlib, sys\n"
        "before = matplotlib.get_backend()\n"
        "import orchestrator.analysis.figures, orchestrator.analysis.analysis_plots\n"
        "import orchestrator.analysis.run_plots, orchestrator.analysis.report, orchestrator.api\n"
        "assert matplotlib.get_backend() == before, (before, matplotlib.get_backend())\n"
        "from orchestrator.analysis.run_plots import standard_plots\n"
        f"files = standard_plots({str(synthetic)!r})\n"
        "assert matplotlib.get_backend() == before, (before, matplotlib.get_backend())\n"
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'\n"
        "print(before, len(files))\n")
    env = dict(os.environ, MPLBACKEND="svg")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    backend, n = out.stdout.split()
    assert backend == "svg" and int(n) == 6
    names = sorted(p.name for p in synthetic.glob("*.png"))
    assert names == sorted(f"{s}.png" for s in ("waterfall", "bode", "amplitudes", "orbits", "eccentricities",
                                                  "ring_speed_ratios"))


def test_example_notebook_runs(synthetic, tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(REPO / "examples" / "api_tour.ipynb", as_version=4)
    os.environ["FRB_API_TOUR_RESULTS"] = str(synthetic)
    try:
        nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                resources={"metadata": {"path": str(tmp_path)}}).execute()
    finally:
        os.environ.pop("FRB_API_TOUR_RESULTS", None)
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    pngs = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(pngs) >= 6                              # waterfall, bode, orbits, eccentricities, ring, campbell
    assert any("whirl: yes: Sub2" in o.get("text", "") for o in outputs)
    assert (tmp_path / "campbell_api_tour.png").is_file()
    json.dumps(nb)                                     # the executed notebook is plain data


@pytest.mark.slow
def test_report_command_end_to_end_in_hz(synthetic, tmp_path, capsys):
    """``frb-cosim report --speed-unit hz``: the page and its figures in Hz, no absolute path of the
    results anywhere in the page, the responses in engineering units."""
    from orchestrator.cli.main import main

    page = tmp_path / "report.html"
    assert main(["report", str(synthetic), "--out", str(page), "--speed-unit", "hz"]) == 0
    text = page.read_text()
    assert str(synthetic.resolve()) not in text and str(synthetic) not in text
    assert "onset [Hz]" in text and "minimum film thickness" in text and "\u00b5m" in text
    for stem in ("waterfall_rotor.left_bearing.y", "bode", "amplitudes", "orbits", "eccentricities",
                 "ring_speed_ratios", "omega_eff", "force_spectra", "campbell"):
        assert f"alt='{stem}'" in text, stem
    assert (synthetic / "analysis" / "bode.pdf").is_file()
