"""Response surfaces, the self-organizing map and the study analysis on synthetic study tables."""
import itertools
import json

import numpy as np
import pandas as pd
import pytest

from orchestrator.study.analyze import analyze_study
from orchestrator.study.response_surface import fit_surface, predict, surface_terms
from orchestrator.study.runner import write_table
from orchestrator.study.som import map_shape, train_som


def test_quadratic_surface_recovers_known_coefficients():
    v = np.array(list(itertools.product([0.0, 0.5, 1.0], repeat=2)))
    r = 1 + 2 * v[:, 0] - v[:, 1] + 3 * v[:, 0] * v[:, 1] + 0.5 * v[:, 0] ** 2
    f = fit_surface(v, r, "quadratic")
    coef = dict(zip(f["terms"], f["coef"]))
    assert coef == pytest.approx({(): 1.0, (0,): 2.0, (1,): -1.0, (0, 0): 0.5, (0, 1): 3.0, (1, 1): 0.0}, abs=1e-10)
    assert f["r2"] == pytest.approx(1.0)
    assert predict(f, [[0.25, 0.75]])[0] == pytest.approx(1 + 0.5 - 0.75 + 3 * 0.1875 + 0.5 * 0.0625)


def test_surface_terms_follow_the_design():
    two = np.array(list(itertools.product([0.0, 1.0], repeat=3)))
    assert (0, 0) not in surface_terms(two, "quadratic")        # v^2 = v on two levels
    assert (0, 1) in surface_terms(two, "quadratic")
    assert surface_terms(two[:5], "auto") == [(), (0,), (1,), (2,)]   # too few runs for interactions


def test_leave_one_out_q2_is_below_r2_with_noise():
    rng = np.random.default_rng(2)
    v = rng.random((25, 2))
    r = v[:, 0] ** 2 + 0.3 * v[:, 1] + 0.05 * rng.normal(size=25)
    f = fit_surface(v, r)
    assert f["degree"] == "quadratic"
    assert 0.8 < f["q2"] < f["r2"] <= 1.0


def test_som_separates_two_clusters():
    rng = np.random.default_rng(0)
    a = 0.15 + 0.05 * rng.random((10, 3))
    b = 0.80 + 0.05 * rng.random((10, 3))
    som = train_som(np.vstack([a, b]), seed=1)
    wa = {som.winner(x) for x in a}
    wb = {som.winner(x) for x in b}
    assert not wa & wb
    assert map_shape(16) == (4, 5)


def _study_dir(tmp_path):
    # x in [1, 3], y in [10, 20] on a 4 x 4 factorial; R1 = x^2 (x only), R2 = y (y only), one failed run
    design = [{"x": x, "y": y} for x, y in itertools.product([1.0, 5 / 3, 7 / 3, 3.0], [10.0, 40 / 3, 50 / 3, 20.0])]
    meta = {"parameters": ["x", "y"], "numeric_parameters": ["x", "y"], "responses": ["R1", "R2"],
            "bounds": {"x": [1.0, 3.0], "y": [10.0, 20.0]}, "scales": {"x": "linear", "y": "linear"},
            "title": "synthetic"}
    from orchestrator.study.sampling import run_id

    records = {}
    for i, v in enumerate(design):
        failed = i == 5
        records[run_id(v)] = {"run_id": run_id(v), "index": i, "parameters": v,
                              "status": "failed" if failed else "completed", "error": "boom" if failed else "",
                              "responses": {} if failed else {"R1": v["x"] ** 2, "R2": v["y"]},
                              "wall_time_s": 1.0}
    write_table(tmp_path, design, records, meta)
    (tmp_path / "study.json").write_text(json.dumps(meta))
    return tmp_path


@pytest.mark.slow
def test_analyze_study_writes_all_parts(tmp_path):
    out = _study_dir(tmp_path)
    res = analyze_study(out, som_seed=3)
    assert res["errors"] == {}
    assert res["completed_runs"] == 15
    names = {p.name for p in res["files"]}
    assert {"sensitivity.json", "response_surfaces.json", "som.json", "sensitivity.png",
            "response_surface_R1.png", "response_surface_R2.png", "som_component_planes.png"} <= names
    sens = json.loads((out / "analysis" / "sensitivity.json").read_text())
    # R2 = y: all of its share is y's, exactly; R1 = x^2: almost all x's (the failed run leaves the
    # design unbalanced, so the straight line through x^2 picks up a little of y)
    assert sens["percent_by_response"]["R2"]["y"] == pytest.approx(100.0, abs=1e-9)
    assert 99.0 < sens["percent_by_response"]["R1"]["x"] < 100.0
    assert sens["n_runs"] == 15
    rs = json.loads((out / "analysis" / "response_surfaces.json").read_text())
    assert rs["surfaces"]["R1"]["r2"] == pytest.approx(1.0) and rs["surfaces"]["R2"]["r2"] == pytest.approx(1.0)
    som = json.loads((out / "analysis" / "som.json").read_text())
    plane = np.array(som["component_planes"]["x"])
    assert plane.min() >= 1.0 - 1e-9 and plane.max() <= 3.0 + 1e-9      # planes in physical values
    # a response plane follows its parameter plane: R1 = x^2 on the map too
    r1 = np.array(som["component_planes"]["R1"])
    assert np.corrcoef(plane.ravel(), r1.ravel())[0, 1] > 0.95


def test_analysis_reports_what_it_cannot_compute(tmp_path):
    out = _study_dir(tmp_path)
    df = pd.read_parquet(out / "study.parquet")
    df.loc[df.index[1:15], "status"] = "failed"       # runs 0 and 15 left: 2 runs, 2 variables
    df.to_parquet(out / "study.parquet", index=False)
    res = analyze_study(out, plots=False)
    assert "at least 3 runs" in res["errors"]["sensitivity"]
