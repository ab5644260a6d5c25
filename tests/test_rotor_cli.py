"""`frb-cosim modal` / `frb-cosim campbell` through the project's CLI dispatcher."""
import json
import math
from pathlib import Path

import pytest

from orchestrator.cli.main import main
from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE

ROOT = Path(__file__).resolve().parents[1]


def test_modal_json_keys_and_order(capsys):
    rc = main(["modal", DEFAULT_ROTOR_FILE, "--speeds", "0,5000,20000", "--format", "json"])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert [e["speed_rad_s"] for e in data] == [0.0, 5000.0, 20000.0]
    for entry in data:
        assert set(entry) == {"speed_rad_s", "modes"}
        assert len(entry["modes"]) == 6
        freqs = [m["frequency_hz"] for m in entry["modes"]]
        assert freqs == sorted(freqs) and freqs[0] > 0
        for m in entry["modes"]:
            assert set(m) == {"frequency_hz", "whirl", "log_dec"}
            assert m["whirl"] in ("forward", "backward")
            assert math.isfinite(m["log_dec"])
    # at rest the x/y pairs are degenerate and labelled backward, forward (documented rule)
    rest = data[0]["modes"]
    assert [m["whirl"] for m in rest[:4]] == ["backward", "forward", "backward", "forward"]
    assert rest[0]["frequency_hz"] == pytest.approx(rest[1]["frequency_hz"], rel=1e-6)
    # at speed the gyroscopic effect splits them: the first mode is a backward one
    assert data[2]["modes"][0]["whirl"] == "backward"
    assert data[2]["modes"][0]["frequency_hz"] < rest[0]["frequency_hz"]


def test_modal_table_and_modes_option(capsys):
    rc = main(["modal", str(ROOT / "examples" / "laval_rotor.toml"), "--speeds", "0", "--modes", "2"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "frequency_hz" in out and out.count("ward") == 2


@pytest.mark.parametrize("args, msg", [
    (["modal", DEFAULT_ROTOR_FILE, "--speeds", "0,fast"], "'fast' is not a number"),
    (["modal", DEFAULT_ROTOR_FILE, "--modes", "0"], "--modes must be a positive integer"),
    (["modal", "no_such_rotor.toml"], "rotor file not found"),
    (["campbell", DEFAULT_ROTOR_FILE, "--plot", "out.txt"], "must end in .png"),
])
def test_errors_exit_2_with_message(args, msg, capsys):
    assert main(args) == 2
    assert msg in capsys.readouterr().err


def test_bad_rotor_file_names_field(tmp_path, capsys):
    text = Path(DEFAULT_ROTOR_FILE).read_text().replace("mass = 0.014", "mas = 0.014")
    p = tmp_path / "bad.toml"
    p.write_text(text)
    assert main(["modal", str(p)]) == 2
    assert "unknown key 'mas' in [[disk]] #1" in capsys.readouterr().err


def test_campbell_plot_written(tmp_path, capsys):
    out = tmp_path / "campbell.png"
    rc = main(["campbell", DEFAULT_ROTOR_FILE, "--plot", str(out), "--max-speed", "30000", "--points", "5"])
    assert rc == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    pdf = tmp_path / "campbell.pdf"
    assert main(["campbell", DEFAULT_ROTOR_FILE, "--plot", str(pdf), "--points", "3"]) == 0
    assert pdf.read_bytes()[:4] == b"%PDF"
