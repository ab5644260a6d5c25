"""Design charts against Raimondi & Boyd, and the ``frb-cosim chart`` command."""
import json
import math
import subprocess
import sys

import pytest

from fmu_bearing.film.reference_charts import RAIMONDI_BOYD, RAIMONDI_BOYD_ATTITUDE
from fmu_bearing.film.design_chart import chart_point
from orchestrator.cli.main import main


@pytest.mark.parametrize("b_over_d,eps,s_ref,f_ref", RAIMONDI_BOYD)
def test_chart_matches_raimondi_boyd(b_over_d, eps, s_ref, f_ref):
    """Sommerfeld number and friction variable within a few percent of the published chart.

    The attitude angle is not compared: Raimondi & Boyd start the film at the position of
    maximum thickness (an oil inlet), while our 360 deg film has a free reformation
    boundary; that moves the attitude at small eps by a few degrees, not the load."""
    row = chart_point(b_over_d, eps)
    tol = 0.03 if eps <= 0.9 else 0.035
    assert row["sommerfeld"] == pytest.approx(s_ref, rel=tol)
    assert row["friction_variable"] == pytest.approx(f_ref, rel=tol)


def test_chart_sources_agree_and_limits():
    direct = chart_point(0.5, 0.6, source="direct")
    tab = chart_point(0.5, 0.6)
    for key in ("sommerfeld", "attitude_deg", "friction_variable", "p_ratio"):
        assert tab[key] == pytest.approx(direct[key], rel=2e-3)
    # Petroff: (R/C) f -> 2 pi^2 S as eps -> 0; the attitude tends to 90 deg for short bearings
    small = chart_point(0.25, 0.01)
    assert small["friction_variable"] == pytest.approx(2 * math.pi ** 2 * small["sommerfeld"], rel=1e-3)
    short = chart_point(0.25, 0.01, source="short")
    assert short["attitude_deg"] == pytest.approx(90.0, abs=1.0)


def test_chart_json_command(capsys):
    assert main(["chart", "--b-over-d", "1", "--eps", "0.2,0.4,0.6,0.8,0.9", "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["eps"] for r in rows] == [0.2, 0.4, 0.6, 0.8, 0.9]
    for r in rows:
        assert {"eps", "sommerfeld", "attitude_deg", "friction_variable"} <= set(r)
        assert r["sommerfeld"] == pytest.approx(chart_point(1.0, r["eps"])["sommerfeld"], rel=1e-12)
    # Sommerfeld number falls and the journal swings toward the load line as eps grows
    assert all(a["sommerfeld"] > b["sommerfeld"] for a, b in zip(rows, rows[1:]))
    assert all(a["attitude_deg"] > b["attitude_deg"] for a, b in zip(rows, rows[1:]))


def test_chart_table_output_and_plot(tmp_path, capsys):
    png = tmp_path / "chart.png"
    assert main(["chart", "--b-over-d", "0.5,1", "--eps", "0.3,0.7", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "(R/C)f" in out and "0.300" in out and "chart written" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_chart_bad_input_is_a_clear_error(capsys):
    assert main(["chart", "--eps", "1.2"]) == 2
    assert "eccentricity" in capsys.readouterr().err
    assert main(["chart", "--b-over-d", "9", "--eps", "0.5"]) == 2
    assert "B/D" in capsys.readouterr().err


def test_console_script_entry_point():
    res = subprocess.run([sys.executable, "-m", "orchestrator.cli.main", "chart", "--eps", "0.5",
                          "--format", "json"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)[0]["eps"] == 0.5


@pytest.mark.parametrize("b_over_d,eps,att_ref,p_ref", RAIMONDI_BOYD_ATTITUDE)
def test_attitude_and_pressure_ratio_match_raimondi_boyd(b_over_d, eps, att_ref, p_ref):
    """Attitude angle and P/pmax of the shipped table against Raimondi & Boyd's (their finite
    difference solution with the Reynolds boundary condition; ours Swift-Stieber by
    mass-conserving cavitation): within 5 deg (the largest gaps at small eps, where the attitude
    is most sensitive to the cavitation boundary) and 4 % (3.3 % at eps 0.97, 1 % elsewhere)."""
    r = chart_point(b_over_d, eps)
    assert r["attitude_deg"] == pytest.approx(att_ref, abs=5.0)
    assert r["p_ratio"] == pytest.approx(p_ref, rel=0.04)


def test_chart_figure_has_reference_markers_on_every_panel():
    """chart.png: four panels (S, attitude, friction, P/pmax), Raimondi & Boyd markers on each for
    B/D = 1, and P/pmax plotted, not only printed."""
    from fmu_bearing.film.design_chart import chart_figure

    fig = chart_figure([1.0], [0.3, 0.7])
    axes = fig.axes
    assert [a.get_ylabel() for a in axes] == ["S [-]", "attitude angle [deg]", "(R/C) f [-]", "P / p_max [-]"]
    for ax in axes:
        crosses = [ln for ln in ax.lines if ln.get_marker() == "x" and len(ln.get_xdata()) == 7]
        assert crosses, ax.get_title()
    p_line = axes[3].lines[0]
    assert max(p_line.get_ydata()) < 0.6 and min(p_line.get_ydata()) > 0.0
