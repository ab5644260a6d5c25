"""The shipped film database: accuracy against direct solves, rebuild, errors, smoothness."""
import math

import numba as nb
import numpy as np
import pytest

from fmu_bearing.film.table import (FIELDS, FORMAT_VERSION, FilmTable, default_table,
                                    default_table_path, eval_slice)
from fmu_bearing.film.reynolds_solver import solve_film
from fmu_bearing.film.table_build import TableSpec, solve_row


@pytest.fixture(scope="module")
def table():
    return default_table()


def test_metadata_and_axes(table):
    meta = table.metadata
    assert meta["format"] == "frb-film-table" and meta["format_version"] == FORMAT_VERSION
    assert meta["grid"]["n_phi"] >= 120 and meta["grid"]["n_z_full"] >= 40
    assert meta["tolerance"] <= 1e-8 and meta["code_version"]
    assert "tilt_gamma" in meta["reserved_axes"]
    assert table.b_over_d[0] <= 0.2 and table.b_over_d[-1] >= 1.5
    assert table.eps[0] == 0.0 and table.eps_max == pytest.approx(0.99)
    # clustered toward 1: the last interval is much finer than the first
    assert np.diff(table.eps)[-1] < 0.05 * np.diff(table.eps)[0]
    assert table.alpha[0] == 0.0 and table.alpha[-1] < 2 * math.pi


@pytest.mark.slow
def test_table_against_direct_solve_at_random_off_grid_states(table):
    rng = np.random.default_rng(20261213)
    worst_low, worst_high = 0.0, 0.0
    n = 240
    for k in range(n):
        b = float(np.exp(rng.uniform(math.log(0.2), math.log(1.5))))
        # half uniform in eps, half clustered toward 1
        eps = float(rng.uniform(0.0, 0.99)) if k % 2 else float(1 - np.exp(rng.uniform(math.log(0.01), 0)))
        alpha = float(rng.uniform(0.0, 2 * math.pi))
        sol = solve_film(b, eps, alpha)
        out = table.slice(b).evaluate(eps, alpha)
        err = math.hypot(out[0, 0] - sol.force_r, out[1, 0] - sol.force_t) / \
            math.hypot(sol.force_r, sol.force_t)
        if eps <= 0.95:
            worst_low = max(worst_low, err)
        else:
            worst_high = max(worst_high, err)
    assert worst_low < 0.005, worst_low
    assert worst_high < 0.02, worst_high


def test_rebuilding_sample_entries_reproduces_shipped_file(table):
    spec = TableSpec()
    assert tuple(table.b_over_d) == pytest.approx(spec.b_over_d)
    rng = np.random.default_rng(7)
    picks = [(int(rng.integers(len(table.b_over_d))), int(rng.integers(len(table.eps))))
             for _ in range(4)] + [(0, len(table.eps) - 1), (len(table.b_over_d) - 1, 0)]
    alpha_idx = np.arange(0, len(table.alpha), 9)
    for i, j in picks:
        row = solve_row(table.b_over_d[i], table.eps[j], table.alpha[alpha_idx],
                        spec.grid, spec.tol, spec.omega_sor)
        shipped = table.values[i, j, alpha_idx]
        scale = np.abs(shipped[:, :2]).max()
        np.testing.assert_allclose(row[:, :2], shipped[:, :2], rtol=0, atol=1e-5 * scale)
        np.testing.assert_allclose(row[:, 2], shipped[:, 2], rtol=1e-4)


def test_out_of_range_states_raise_clear_errors(table):
    s = table.slice(0.6)
    for eps in (1.0, 0.995, -1e-3, float("nan")):
        with pytest.raises(ValueError, match="eps"):
            s.evaluate(eps, 0.3)
    with pytest.raises(ValueError, match="alpha"):
        s.evaluate(0.5, float("nan"))
    for b in (0.05, 3.0, float("nan")):
        with pytest.raises(ValueError, match="B/D"):
            table.slice(b)


def test_derivatives_match_finite_differences_and_are_continuous(table):
    s = table.slice(0.55)
    for eps, alpha in [(0.3, 1.0), (0.8, 4.0), (0.97, 2.0)]:
        out = s.evaluate(eps, alpha)
        h = 1e-6
        d_eps = (s.evaluate(eps + h, alpha)[:, 0] - s.evaluate(eps - h, alpha)[:, 0]) / (2 * h)
        d_alpha = (s.evaluate(eps, alpha + h)[:, 0] - s.evaluate(eps, alpha - h)[:, 0]) / (2 * h)
        np.testing.assert_allclose(out[:, 1], d_eps, rtol=1e-5, atol=1e-6 * np.abs(out[:, 0]).max())
        np.testing.assert_allclose(out[:, 2], d_alpha, rtol=1e-5, atol=1e-6 * np.abs(out[:, 0]).max())
    # across an eps node and an alpha node the value and both derivatives are continuous
    e_node, a_node = float(table.eps[30]), float(table.alpha[17])
    for de, da in [(1e-10, 0.0), (0.0, 1e-10)]:
        left = s.evaluate(e_node - de, a_node - da)
        right = s.evaluate(e_node + de, a_node + da)
        np.testing.assert_allclose(left, right, rtol=1e-6, atol=1e-6 * np.abs(left).max())


def test_callable_from_numba(table):
    s = table.slice(0.6)

    @nb.njit
    def total_force(coef, du, dalpha, eps_max, eps):
        out = np.empty((coef.shape[0], 3))
        acc = 0.0
        for k in range(eps.shape[0]):
            if eval_slice(coef, du, dalpha, eps_max, eps[k], 1.0, out) != 0:
                return -1.0
            acc += math.hypot(out[0, 0], out[1, 0])
        return acc

    eps = np.linspace(0.1, 0.9, 5)
    expect = sum(math.hypot(*s.evaluate(e, 1.0)[:2, 0]) for e in eps)
    assert total_force(s.coef, s.du, s.dalpha, s.eps_max, eps) == pytest.approx(expect, rel=1e-12)
    assert total_force(s.coef, s.du, s.dalpha, s.eps_max, np.array([1.0])) == -1.0


def test_save_load_roundtrip_and_format_checks(tmp_path, table):
    small = FilmTable(table.b_over_d, table.eps, table.alpha, table.values,
                      dict(table.metadata, note="copy"))
    path = tmp_path / "t.npz"
    small.save(path)
    again = FilmTable.load(path)
    np.testing.assert_array_equal(again.values, table.values)
    assert again.metadata["note"] == "copy"
    bad = FilmTable(table.b_over_d, table.eps, table.alpha, table.values * np.nan, {})
    bad.save(tmp_path / "nan.npz")
    with pytest.raises(ValueError, match="finite"):
        FilmTable.load(tmp_path / "nan.npz")
    with pytest.raises(FileNotFoundError):
        FilmTable.load(tmp_path / "missing.npz")
    assert default_table_path().is_file()
    assert len(FIELDS) == table.values.shape[-1]


def test_tables_build_command_writes_a_loadable_table(tmp_path, capsys):
    from orchestrator.cli.main import main

    out = tmp_path / "small.npz"
    assert main(["tables", "build", "--out", str(out), "--workers", "2", "--n-eps", "4",
                 "--n-alpha", "8", "--b-over-d", "0.3,0.6,1.0,1.4", "--no-progress"]) == 0
    assert "wrote" in capsys.readouterr().out
    small = FilmTable.load(out)
    assert small.values.shape == (4, 4, 8, len(FIELDS))
    sol = solve_film(0.6, float(small.eps[2]), float(small.alpha[3]))
    assert small.values[1, 2, 3, 0] == pytest.approx(sol.force_r, rel=1e-6)
    assert small.metadata["build_seconds"] >= 0 and small.metadata["built"]
    assert main(["tables", "build", "--out", str(out), "--n-eps", "2"]) == 2
