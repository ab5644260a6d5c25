"""Building the film database with the direct solver, on all cores.

One task solves all squeeze angles of one (B/D, eps) pair, marching around the circle
with the previous field as the starting guess.  Results are independent of that guess to
within the solver tolerance (the complementarity problem has a unique solution).
"""
from __future__ import annotations

import datetime as _dt
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from .table import FIELDS, FilmTable, alpha_nodes, eps_nodes
from .reynolds_grid import GridSpec
from .reynolds_solver import DEFAULT_OMEGA_SOR, DEFAULT_TOL, solve_film

#: Code version written into the table metadata.
CODE_VERSION = "0.1.0"


@dataclass(frozen=True)
class TableSpec:
    """Axes and solver settings of a database build."""

    b_over_d: tuple = tuple(np.round(np.geomspace(0.1, 2.0, 17), 12))
    n_eps: int = 49
    eps_max: float = 0.99
    n_alpha: int = 72
    grid: GridSpec = field(default_factory=GridSpec)
    tol: float = DEFAULT_TOL
    omega_sor: float = DEFAULT_OMEGA_SOR

    def metadata(self) -> dict:
        return {"grid": self.grid.as_dict(), "tolerance": self.tol,
                "sor_relaxation": self.omega_sor, "eps_max": self.eps_max,
                "eps_spacing": "uniform in u = -ln(1 - eps)", "alpha_spacing": "uniform, periodic",
                "cavitation": "Swift-Stieber (complementarity P >= 0), cavitation at ambient",
                "code_version": CODE_VERSION, "solver": "projected SOR, nested iteration",
                "reserved_axes": ["tilt_gamma", "tilt_delta"],
                "reserved_fields": ["moment_r", "moment_t"]}


def solution_fields(sol) -> np.ndarray:
    """The stored fields of one solution, in FIELDS order."""
    return np.array([sol.force_r, sol.force_t, sol.p_max, np.cos(sol.phi_peak),
                     np.sin(sol.phi_peak), sol.film_fraction])


def solve_row(b_over_d: float, eps: float, alphas, grid: GridSpec, tol: float,
              omega_sor: float) -> np.ndarray:
    """All fields for one (B/D, eps) over the given squeeze angles: (n_alpha, n_fields)."""
    out = np.empty((len(alphas), len(FIELDS)))
    prev = None
    for k, a in enumerate(alphas):
        sol = solve_film(b_over_d, eps, float(a), grid, tol=tol, omega=omega_sor, initial=prev)
        prev = sol.pressure
        out[k] = solution_fields(sol)
    return out


def _row_task(args):
    i, j, b, e, alphas, grid, tol, om = args
    return i, j, solve_row(b, e, alphas, grid, tol, om)


def build_table(spec: TableSpec = TableSpec(), workers: int | None = None,
                progress: bool = True) -> FilmTable:
    """Solve every node of ``spec`` and return the table (not yet saved)."""
    bd = np.asarray(spec.b_over_d, dtype=float)
    eps = eps_nodes(spec.n_eps, spec.eps_max)
    alpha = alpha_nodes(spec.n_alpha)
    values = np.empty((len(bd), len(eps), len(alpha), len(FIELDS)))
    tasks = [(i, j, float(b), float(e), alpha, spec.grid, spec.tol, spec.omega_sor)
             for i, b in enumerate(bd) for j, e in enumerate(eps)]
    workers = workers or os.cpu_count() or 1
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(tasks), desc="film table", unit="row")
    try:
        if workers == 1:
            results = map(_row_task, tasks)
            for i, j, row in results:
                values[i, j] = row
                if bar:
                    bar.update()
        else:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                for i, j, row in pool.map(_row_task, tasks, chunksize=4):
                    values[i, j] = row
                    if bar:
                        bar.update()
    finally:
        if bar:
            bar.close()
    meta = spec.metadata()
    meta["built"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    return FilmTable(bd, eps, alpha, values, meta)
