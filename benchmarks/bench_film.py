"""Film physics benchmark: prints the figures of the film's performance targets.

    python benchmarks/bench_film.py            # direct solve, table evaluation, build estimate
    python benchmarks/bench_film.py --full-build   # also times a complete table build (2 cores)

Targets: direct solve on the default grid <= 5 ms; building the default table on 2 cores
<= 10 min; one interpolated evaluation of all table quantities from numba <= 1 us.
Timings are medians; compare them as ratios within one run (the machines are noisy).
"""
from __future__ import annotations

import argparse
import math
import os
import tempfile
import time

import numba as nb
import numpy as np

from fmu_bearing.film.table import FIELDS, default_table, eval_slice
from fmu_bearing.film.reynolds_grid import GridSpec
from fmu_bearing.film.reynolds_solver import solve_film
from fmu_bearing.film.table_build import TableSpec, build_table, solve_row


@nb.njit(cache=True)
def _eval_loop(coef, du, dalpha, eps_max, eps, alpha, out):
    acc = 0.0
    for k in range(eps.shape[0]):
        eval_slice(coef, du, dalpha, eps_max, eps[k], alpha[k], out)
        acc += out[0, 0] + out[1, 1]
    return acc


def bench_direct(n_states: int = 60) -> None:
    rng = np.random.default_rng(0)
    states = [(float(np.exp(rng.uniform(np.log(0.2), np.log(1.5)))), float(rng.uniform(0, 0.99)),
               float(rng.uniform(0, 2 * np.pi))) for _ in range(n_states)]
    solve_film(*states[0])  # compile
    times = []
    for s in states:
        t = time.perf_counter()
        solve_film(*s)
        times.append(time.perf_counter() - t)
    g = GridSpec()
    print(f"direct solve, default grid {g.n_phi} x {2 * g.n_z_half + 1} (cold start, nested iteration): "
          f"median {1e3 * np.median(times):.2f} ms, max {1e3 * np.max(times):.2f} ms "
          f"over {n_states} random states   [target <= 5 ms]")


def bench_eval(n: int = 1_000_000) -> None:
    s = default_table().slice(0.6)
    rng = np.random.default_rng(1)
    eps = rng.uniform(0, 0.99, n)
    alpha = rng.uniform(0, 2 * np.pi, n)
    out = np.empty((len(FIELDS), 3))
    _eval_loop(s.coef, s.du, s.dalpha, s.eps_max, eps[:10], alpha[:10], out)
    best = math.inf
    for _ in range(5):
        t = time.perf_counter()
        _eval_loop(s.coef, s.du, s.dalpha, s.eps_max, eps, alpha, out)
        best = min(best, (time.perf_counter() - t) / n)
    print(f"table evaluation from numba (all {len(FIELDS)} fields + d/deps + d/dalpha): "
          f"{1e9 * best:.0f} ns per call   [target <= 1 us]")


def bench_build_estimate() -> None:
    spec = TableSpec()
    from fmu_bearing.film.table import alpha_nodes, eps_nodes
    alphas = alpha_nodes(spec.n_alpha)
    eps = eps_nodes(spec.n_eps, spec.eps_max)
    sample = [(b, e) for b in spec.b_over_d[::4] for e in eps[::8]]
    solve_row(0.6, 0.5, alphas[:2], spec.grid, spec.tol, spec.omega_sor)
    t = time.perf_counter()
    for b, e in sample:
        solve_row(b, e, alphas, spec.grid, spec.tol, spec.omega_sor)
    per_row = (time.perf_counter() - t) / len(sample)
    rows = len(spec.b_over_d) * spec.n_eps
    print(f"table build estimate: {1e3 * per_row:.0f} ms per row of {spec.n_alpha} angles, "
          f"{rows} rows -> {rows * per_row / 2 / 60:.1f} min on 2 cores (serial sample, /2)   "
          f"[target <= 10 min]")
    meta = default_table().metadata
    if "build_seconds" in meta:
        print(f"shipped table: built in {meta['build_seconds']} s ({meta.get('built', '?')})")


def bench_full_build() -> None:
    t = time.perf_counter()
    table = build_table(TableSpec(), workers=2, progress=False)
    dt = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as d:
        table.save(os.path.join(d, "t.npz"))
    print(f"full table build on 2 workers: {dt / 60:.2f} min   [target <= 10 min]")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--full-build", action="store_true")
    args = ap.parse_args()
    bench_direct()
    bench_eval()
    bench_build_estimate()
    if args.full_build:
        bench_full_build()
