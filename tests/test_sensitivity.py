"""Redundancy-analysis sensitivity ([Koutsovasilis] App. A.1 eq. 3-5) on synthetic cases with known coefficients."""
import itertools
import math

import numpy as np
import pandas as pd
import pytest

from orchestrator.study.sensitivity import (redundancy_sensitivity, regression_coefficients, regression_matrix,
                                            study_sensitivity)


def _factorial(levels, m):
    return np.array(list(itertools.product(levels, repeat=m)), dtype=float)


def _responses(v):
    # R1 = 1 + 2 v1 + 0.5 v3,   R2 = 3 - 4 v2 + v3  (exact linear: the regression recovers them)
    return np.column_stack([1 + 2 * v[:, 0] + 0.5 * v[:, 2], 3 - 4 * v[:, 1] + v[:, 2]])


def test_percentages_unscaled_match_hand_computation():
    v = _factorial([0.0, 0.5, 1.0], 3)
    s = redundancy_sensitivity(v, _responses(v), ["a", "b", "c"], ["R1", "R2"], response_scaling="none")
    # rows of B: a (2, 0), b (0, -4), c (0.5, 1) -> G = 2, 4, sqrt(1.25)
    G = [2.0, 4.0, math.sqrt(0.5 ** 2 + 1.0 ** 2)]
    for name, g in zip("abc", G):
        assert s["G"][name] == pytest.approx(g, abs=1e-12)
        assert s["percent"][name] == pytest.approx(100 * g / sum(G), abs=1e-9)
    assert s["percent"]["a"] == pytest.approx(28.0977, abs=1e-4)
    assert s["percent"]["b"] == pytest.approx(56.1953, abs=1e-4)
    assert s["percent"]["c"] == pytest.approx(15.7070, abs=1e-4)
    assert sum(s["percent"].values()) == pytest.approx(100.0)
    assert s["intercept"] == pytest.approx({"R1": 1.0, "R2": 3.0})
    assert s["r2"]["R1"] == pytest.approx(1.0) and s["r2"]["R2"] == pytest.approx(1.0)
    # eq. 5 for one response: R1 depends on a (2) and c (0.5) only
    assert s["percent_by_response"]["R1"] == pytest.approx({"a": 80.0, "b": 0.0, "c": 20.0}, abs=1e-9)


def test_percentages_range_scaled_match_hand_computation():
    v = _factorial([0.0, 0.5, 1.0], 3)
    s = redundancy_sensitivity(v, _responses(v), ["a", "b", "c"], ["R1", "R2"])  # default: range
    # R1 spans 1 ... 3.5 (2.5): b = (0.8, 0, 0.2); R2 spans -1 ... 4 (5): b = (0, -0.8, 0.2)
    G = [0.8, 0.8, math.sqrt(0.2 ** 2 + 0.2 ** 2)]
    for name, g in zip("abc", G):
        assert s["G"][name] == pytest.approx(g, abs=1e-12)
        assert s["percent"][name] == pytest.approx(100 * g / sum(G), abs=1e-9)
    assert s["percent"]["a"] == pytest.approx(42.4889, abs=1e-4)
    assert s["percent"]["c"] == pytest.approx(15.0221, abs=1e-4)


def test_coefficients_are_the_normal_equation_solution_of_eq4():
    rng = np.random.default_rng(3)
    v = rng.random((30, 4))
    r = rng.normal(size=(30, 3)) + v @ rng.normal(size=(4, 3))
    V = regression_matrix(v)
    closed = np.linalg.inv(V.T @ V) @ V.T @ r          # b_i = (V^T V)^-1 V^T R_i, eq. (4)
    np.testing.assert_allclose(regression_coefficients(v, r), closed, rtol=1e-10, atol=1e-12)
    s = redundancy_sensitivity(v, r, response_scaling="none")
    np.testing.assert_allclose([s["G"][f"v{j + 1}"] for j in range(4)], np.linalg.norm(closed[1:], axis=1),
                               rtol=1e-10)


def test_noise_does_not_change_a_clear_ranking():
    rng = np.random.default_rng(7)
    v = rng.random((60, 3))
    r = (5 * v[:, 0] + 1 * v[:, 1] + 0 * v[:, 2] + 0.05 * rng.normal(size=60))[:, None]
    s = redundancy_sensitivity(v, r, ["big", "small", "none"], ["R"], response_scaling="none")
    assert s["percent"]["big"] == pytest.approx(100 * 5 / 6, abs=1.0)
    assert s["percent"]["none"] < 1.0


def test_constant_response_is_dropped_and_bad_designs_raise():
    v = _factorial([0.0, 1.0], 2)
    r = np.column_stack([v[:, 0] + 2 * v[:, 1], np.full(4, 7.0)])
    s = redundancy_sensitivity(v, r, ["a", "b"], ["R", "const"])
    assert s["dropped_responses"] == ["const"] and s["responses"] == ["R"]
    with pytest.raises(ValueError, match="at least 3 runs"):
        redundancy_sensitivity(v[:2], r[:2, :1])
    collinear = np.column_stack([v[:, 0], 2 * v[:, 0]])
    with pytest.raises(ValueError, match="linearly dependent"):
        redundancy_sensitivity(collinear, r[:, :1])
    with pytest.raises(ValueError, match="response_scaling"):
        redundancy_sensitivity(v, r, response_scaling="zscore")
    with pytest.raises(ValueError, match="finite"):
        redundancy_sensitivity(v, np.array([[1.0], [np.nan], [2.0], [3.0]]))


def test_study_table_normalizes_by_the_study_bounds_and_skips_failed_runs():
    # x in [10, 20] (linear), y in [1e-6, 1e-4] (log); R = 5 + 0.3 x + 2 log10(y)
    rows = []
    for i, (x, y) in enumerate(itertools.product([10.0, 15.0, 20.0], [1e-6, 1e-5, 1e-4])):
        rows.append({"run_id": f"r{i}", "status": "completed", "x": x, "y": y,
                     "R": 5 + 0.3 * x + 2 * math.log10(y)})
    rows.append({"run_id": "bad", "status": "failed", "x": 12.0, "y": 1e-5, "R": float("nan")})
    df = pd.DataFrame(rows)
    meta = {"parameters": ["x", "y"], "numeric_parameters": ["x", "y"], "responses": ["R"],
            "bounds": {"x": [10.0, 20.0], "y": [1e-6, 1e-4]}, "scales": {"x": "linear", "y": "log"}}
    s = study_sensitivity(df, meta, response_scaling="none")
    assert s["n_runs"] == 9 and "bad" not in s["runs"]
    # per unit of the normalized variable: x spans 10 -> 3; log10 y spans 2 decades -> 4
    assert s["B"]["x"]["R"] == pytest.approx(3.0, abs=1e-10)
    assert s["B"]["y"]["R"] == pytest.approx(4.0, abs=1e-10)
    assert s["percent"]["x"] == pytest.approx(100 * 3 / 7, abs=1e-8)
