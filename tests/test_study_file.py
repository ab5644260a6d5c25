"""The study file: parsing, errors that name the key, sampling plans, run ids, rotor-file edits."""
import math
from pathlib import Path

import numpy as np
import pytest

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE, load_rotor_file
from orchestrator.cosim.toml_writer import dump_toml
from orchestrator.study.sampling import run_id
from orchestrator.study.study_file import apply_values, load_study_file, load_study_text

ROOT = Path(__file__).resolve().parents[1]

BASE = """
title = "t"
responses = ["Sub1.amplitude_m", "ring_speed_ratio.<b>", "eps_max"]
[parameters."compressor_bearing.inner.C"]
range = [6e-6, 10e-6]
[parameters.outer_C]
levels = [25e-6, 30e-6, 35e-6]
targets = ["compressor_bearing.outer.C", "turbine_bearing.outer.C"]
"""


def study(extra: str, base: str = BASE):
    return load_study_text(base + extra)


def test_full_factorial_order_levels_and_targets(tmp_path):
    s = study('[sampling]\nmethod = "full_factorial"\nlevels = 2\n')
    d = s.design()
    assert len(d) == 6
    assert [x["compressor_bearing.inner.C"] for x in d] == [6e-6] * 3 + [10e-6] * 3
    assert [x["outer_C"] for x in d[:3]] == [25e-6, 30e-6, 35e-6]       # last parameter fastest
    assert s.responses == ("Sub1.amplitude_m", "ring_speed_ratio.compressor_bearing",
                           "ring_speed_ratio.turbine_bearing", "eps_max")
    definition, written = apply_values(s, d[4], tmp_path)
    assert written == {}
    assert definition.components["compressor_bearing"].parameters == {"inner.C": 10e-6, "outer.C": 30e-6}
    assert definition.components["turbine_bearing"].parameters == {"outer.C": 30e-6}
    assert s.system.components["turbine_bearing"].parameters == {}          # the base system is untouched
    # the study's default output interval: 1e-4 s (coarser than the default system's 5e-5 s)
    assert definition.simulation.output_interval == pytest.approx(1e-4)
    assert definition.simulation.stop_time == s.system.simulation.stop_time


def test_latin_hypercube_is_seeded_and_stratified():
    text = '[sampling]\nmethod = "latin_hypercube"\nn_samples = 12\nseed = 5\n'
    a, b = study(text).design(), study(text).design()
    assert a == b
    c = study(text.replace("seed = 5", "seed = 6")).design()
    assert a != c
    x = np.array([p["compressor_bearing.inner.C"] for p in a])
    u = (x - 6e-6) / 4e-6
    # Latin hypercube: exactly one point in each of the 12 equal strata of the range
    assert sorted(np.floor(u * 12).astype(int)) == list(range(12))
    # levels: index floor(u n): each of the 3 levels gets 4 of the 12 points
    lv = [p["outer_C"] for p in a]
    assert sorted(lv.count(v) for v in (25e-6, 30e-6, 35e-6)) == [4, 4, 4]


def test_monte_carlo_log_scale_stays_in_range_and_is_log_uniform():
    s = load_study_text("""
[parameters."compressor_bearing.inner.C"]
range = [1e-6, 1e-4]
scale = "log"
[sampling]
method = "monte_carlo"
n_samples = 2000
seed = 1
""")
    x = np.array([p["compressor_bearing.inner.C"] for p in s.design()])
    assert x.min() >= 1e-6 and x.max() <= 1e-4
    # log-uniform over two decades: about half the points below 1e-5
    assert abs(np.mean(x < 1e-5) - 0.5) < 0.05
    p = s.parameters[0]
    assert p.normalize([1e-6, 1e-5, 1e-4]) == pytest.approx([0.0, 0.5, 1.0])


def test_run_id_is_stable_and_depends_on_values_only():
    assert run_id({"a": 1.0, "b": 2}) == run_id({"b": 2, "a": 1.0})
    assert run_id({"a": 1.0}) != run_id({"a": 1.0000000001})
    assert run_id({"a": 0.1 + 0.2}) == run_id({"a": 0.30000000000000004})
    assert run_id({"a": 1.0}).startswith("r") and len(run_id({"a": 1.0})) == 13


@pytest.mark.parametrize("extra, match", [
    ('[sampling]\nmethod = "sobol"\n', r"method in \[sampling\] must be one of"),
    ('[sampling]\nmethod = "full_factorial"\n', r"has a range: a full factorial needs n_levels"),
    ('[sampling]\nmethod = "latin_hypercube"\nseed = 1\n', r"n_samples in \[sampling\] is required"),
    ('[sampling]\nmethod = "monte_carlo"\nn_samples = 3\n', r"seed in \[sampling\] is required"),
    ('[sampling]\nmethod = "monte_carlo"\nn_samples = 3\nseed = 1\nlevls = 2\n', r"unknown key 'levls' in \[sampling\]"),
    ('[sampling]\nmethod = "full_factorial"\nlevels = 2\n[simulation]\nstop_tme = 1\n',
     r"unknown key 'stop_tme' in \[simulation\]"),
    ('[sampling]\nmethod = "full_factorial"\nlevels = 2\n[simulation]\nmacro_step = 1e-3\noutput_interval = 1e-4\n',
     r"output_interval in \[simulation\].*must not be smaller than macro_step"),
    ('[sampling]\nmethod = "full_factorial"\nlevels = 2\n[run]\ntimeout_s = -1\n', r"timeout_s in \[run\]"),
    ('[sampling]\nmethod = "full_factorial"\nlevels = 2\n[analysis]\nwindow = 1\n',
     r"\[analysis\]: unknown analysis option"),
    ('[sampling]\nmethod = "full_factorial"\nlevels = 2\n[fixed]\n"compressor_bearing.inner.C" = 1e-6\n',
     r"\[fixed\] entry 'compressor_bearing.inner.C' is also varied"),
])
def test_errors_name_the_key(extra, match):
    with pytest.raises(ValueError, match=match):
        study(extra)


@pytest.mark.parametrize("param, match", [
    ('[parameters."bearing9.inner.C"]\nrange = [1, 2]\n', r"unknown component 'bearing9'"),
    ('[parameters.x]\nrange = [2, 1]\n', r"range in \[parameters.\"x\"\] must have lo < hi"),
    ('[parameters.x]\nrange = [1, 2]\nlevels = [1]\n', r"exactly one of range"),
    ('[parameters.x]\nrange = [1, 2]\ntargets = ["rotor.unbalance_scale"]\nsteps = 3\n',
     r"unknown key 'steps' in \[parameters.\"x\"\]"),
    ('[parameters.x]\nlevels = [1, 1]\ntargets = ["rotor.unbalance_scale"]\n', r"repeat a value"),
    ('[parameters.x]\nrange = [0, 2]\nscale = "log"\ntargets = ["rotor.unbalance_scale"]\n', r"needs lo > 0"),
    ('[parameters.x]\nlevels = [1]\ntargets = ["rotor.rotor_file:unbalance[7].magnitude"]\n',
     r"unbalance\[7\] does not exist \(unbalance has 2 entries\)"),
    ('[parameters.x]\nlevels = [1]\ntargets = ["rotor.rotor_file:unbalance[0].mass"]\n',
     r"unbalance\[0\].mass does not exist \(keys there: node, magnitude, phase\)"),
    ('[parameters.x]\nlevels = [1]\ntargets = ["rotor.rotor_file:title"]\n', r"not a number"),
    ('[parameters.x]\nlevels = [1]\ntargets = ["rotor.n_modes:shaft"]\n', r"only a file parameter"),
    ('[parameters.x]\nlevels = ["a"]\ntargets = ["rotor.rotor_file:unbalance[0].magnitude"]\n', r"takes numbers"),
])
def test_parameter_errors_name_the_parameter(param, match):
    with pytest.raises(ValueError, match=match):
        load_study_text(param + '[sampling]\nmethod = "full_factorial"\n')


def test_top_level_and_response_errors():
    with pytest.raises(ValueError, match=r"unknown key 'parameter' in the study file \(top level\)"):
        load_study_text('[parameter.x]\nrange = [1, 2]\n')
    with pytest.raises(ValueError, match=r"\[parameters\] is missing"):
        load_study_text('[sampling]\nmethod = "full_factorial"\n')
    with pytest.raises(ValueError, match=r"response 'Sub4.amplitude_m' in responses is not a response"):
        load_study_text('responses = ["Sub4.amplitude_m"]\n[parameters."rotor.unbalance_scale"]\nlevels = [1.0]\n'
                        '[sampling]\nmethod = "full_factorial"\n')
    with pytest.raises(ValueError, match=r"system = 'nope.toml' in the study file: file .* not found"):
        load_study_text('system = "nope.toml"\n[parameters.x]\nlevels = [1.0]\n[sampling]\nmethod = "full_factorial"\n')
    with pytest.raises(FileNotFoundError):
        load_study_file("/nonexistent/study.toml")


def test_dump_toml_round_trips_every_rotor_file():
    files = [Path(DEFAULT_ROTOR_FILE)] + sorted(ROOT.glob("examples/laval_rotor*.toml"))
    assert len(files) >= 2
    for f in files:
        doc = tomllib.loads(f.read_text())
        assert tomllib.loads(dump_toml(doc)) == doc, f


def test_rotor_file_edit_changes_only_the_target(tmp_path):
    s = load_study_text("""
[parameters.cu]
levels = [0.05, 0.4]
targets = ["rotor.rotor_file:unbalance[0].magnitude"]
[parameters.tu]
levels = [0.1]
targets = ["rotor.rotor_file:unbalance[1].magnitude"]
[fixed]
"rotor.rotor_file:disk[0].mass" = 0.02
"compressor_bearing.viscosity_model" = "vogel"
[sampling]
method = "full_factorial"
""")
    values = s.design()[1]
    assert values == {"cu": 0.4, "tu": 0.1}
    definition, written = apply_values(s, values, tmp_path)
    path = Path(definition.components["rotor"].parameters["rotor_file"])
    assert path.parent == tmp_path.resolve() and str(path) in written
    edited, base = load_rotor_file(path), load_rotor_file(DEFAULT_ROTOR_FILE)
    assert [u.magnitude for u in edited.unbalances] == [0.4, 0.1]
    assert [u.phase for u in edited.unbalances] == [u.phase for u in base.unbalances]
    assert edited.disks[0].mass == 0.02 and edited.disks[1].mass == base.disks[1].mass
    assert edited.station_names == base.station_names and edited.probe_names == base.probe_names
    assert definition.components["compressor_bearing"].parameters["viscosity_model"] == "vogel"


def test_fingerprint_ignores_sampling_and_responses_but_not_the_system():
    a = study('[sampling]\nmethod = "full_factorial"\nlevels = 2\n')
    b = study('[sampling]\nmethod = "full_factorial"\nlevels = 3\n', BASE.replace('"eps_max"', '"h_min_m"'))
    c = study('[sampling]\nmethod = "full_factorial"\nlevels = 2\n[simulation]\nstop_time = 0.5\n')
    assert a.fingerprint() == b.fingerprint() != c.fingerprint()
    # a grown factorial keeps the ids of the shared points
    ids_a = {run_id(v) for v in a.design()}
    ids_b = {run_id(v) for v in b.design()}
    assert ids_a <= ids_b


def test_example_studies_load():
    u = load_study_file(ROOT / "examples/studies/seed003_unbalance.toml")
    d = u.design()
    assert len(d) == 16
    levels = [0.05, 0.1, 0.2, 0.4]                           # [Bin] Table 4, g mm
    assert sorted({x["compressor_unbalance_gmm"] for x in d}) == levels
    assert sorted({x["turbine_unbalance_gmm"] for x in d}) == levels
    doe = load_study_file(ROOT / "examples/studies/seed001_bearing_doe.toml")
    assert len(doe.design()) == 45 and len(doe.parameters) == 9
    assert all(math.isfinite(v) for x in doe.design() for v in x.values())


def test_cli_dry_run_prints_the_plan_and_bad_files_exit_2(tmp_path, capsys):
    from orchestrator.cli.main import main

    assert main(["study", str(ROOT / "examples/studies/seed003_unbalance.toml"), "--dry-run"]) == 0
    out = capsys.readouterr().out
    import re

    assert "16 runs (full_factorial)" in out and len(re.findall(r"^r[0-9a-f]{12} ", out, re.M)) == 16
    bad = tmp_path / "bad.toml"
    bad.write_text('[parameters."rotor.unbalance_scale"]\nrange = [1, 2]\n[sampling]\nmethod = "grid"\n')
    assert main(["study", str(bad)]) == 2
    assert "method in [sampling] must be one of" in capsys.readouterr().err
    assert main(["study-analyze", str(tmp_path)]) == 2
    assert "is not a study output directory" in capsys.readouterr().err
