"""The design of a study: the sampled parameter values of each run and the run's stable id."""
from __future__ import annotations

import hashlib
import itertools
import json
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from orchestrator.study.study_file import Sampling


def sample(parameters, sampling: Sampling) -> list[dict]:
    """The plan, one dict per run. Full factorial: every combination of the levels, the last
    parameter varying fastest. Latin hypercube (scipy.stats.qmc.LatinHypercube, seeded) and Monte
    Carlo (numpy default_rng, seeded): points of the unit hypercube mapped onto each range (log
    spaced for scale = "log") or onto the levels (index floor(u n))."""
    import numpy as np

    params = list(parameters)
    if sampling.method == "full_factorial":
        grid = itertools.product(*[p.factorial_levels() for p in params])
        return [{p.name: v for p, v in zip(params, combo)} for combo in grid]
    d = len(params)
    if sampling.method == "latin_hypercube":
        from scipy.stats import qmc

        u = qmc.LatinHypercube(d=d, seed=sampling.seed).random(sampling.n_samples)
    elif sampling.method == "monte_carlo":
        u = np.random.default_rng(sampling.seed).random((sampling.n_samples, d))
    else:  # pragma: no cover - checked when parsing
        raise ValueError(f"unknown sampling method {sampling.method!r}")
    return [{p.name: p.from_unit(float(u[i, j])) for j, p in enumerate(params)} for i in range(u.shape[0])]


def run_id(values: dict) -> str:
    """Stable id of a run from its parameter values (names and values, order-free): the same point
    of a design gets the same id in every session, so a study can resume."""
    canon = json.dumps({k: _canon(v) for k, v in sorted(values.items())}, sort_keys=True)
    return "r" + hashlib.sha256(canon.encode()).hexdigest()[:12]


def _canon(v):
    if isinstance(v, float):
        return repr(float(v))
    return v
