"""Design charts against Raimondi & Boyd, and the ``frb-cosim chart`` command."""
import json
import math
import subprocess
import sys

import pytest

from fmu_bearing.film.reference_charts import RAIMONDI_BOYD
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
