"""Sensitivity of a set of responses to the study's variables: redundancy analysis ([Koutsovasilis] App. A.1).

With p runs, m variables and n responses:

* eq. (3): each response column R_i (p values) is regressed on the normalized variables,
  R_i = V b_i + eps_i, where V = [1 | v] is the p x (m+1) matrix of a column of ones and the
  normalized variables v (each in [0, 1] over its range);
* eq. (4): b_i = (V^T V)^-1 V^T R_i, and B = [b_1 ... b_n] collects them; B's rows are one per
  variable (the intercept row b_0 is not a variable's row: eq. (5) has m entries);
* eq. (5): G_j = || b~_j ||, the Euclidean norm of row j of B (variable j's coefficients in all
  responses); the sensitivity of variable j is 100 G_j / sum_k G_k percent.

The norm adds coefficients of different responses, so the responses must share a scale; the paper
shows normalized data but does not state the scaling. Here each response is scaled to [0, 1] over
the runs by default (``response_scaling = "range"``); ``"std"`` (zero mean, unit variance) and
``"none"`` (raw values, only meaningful for responses in one unit) are the alternatives. The
paper's next step, a PCA of the fitted matrix V B, does not enter G and is not done.
"""
from __future__ import annotations

import math

import numpy as np

SCALINGS = ("range", "std", "none")


def regression_matrix(v: np.ndarray) -> np.ndarray:
    """V of eq. (3): a column of ones, then the (normalized) variables, p x (m + 1)."""
    v = np.asarray(v, dtype=float)
    if v.ndim != 2:
        raise ValueError(f"variables must be a p x m matrix, got shape {v.shape}")
    return np.hstack([np.ones((v.shape[0], 1)), v])


def regression_coefficients(v: np.ndarray, r: np.ndarray) -> np.ndarray:
    """[b_1 ... b_n] of eq. (4) with the intercept row on top, (m + 1) x n: the least-squares
    solution b_i = (V^T V)^-1 V^T R_i, computed by an orthogonal factorization (lstsq) rather than
    by inverting V^T V (the same numbers when V has full column rank, which is checked)."""
    V = regression_matrix(v)
    r = np.asarray(r, dtype=float)
    if r.ndim == 1:
        r = r[:, None]
    p, m1 = V.shape
    if r.shape[0] != p:
        raise ValueError(f"{r.shape[0]} response rows for {p} runs")
    if not (np.all(np.isfinite(V)) and np.all(np.isfinite(r))):
        raise ValueError("variables and responses must be finite (drop runs with missing responses first)")
    if p < m1:
        raise ValueError(f"{p} runs cannot determine {m1} regression coefficients (intercept + {m1 - 1} "
                         f"variables): eq. (4) needs at least {m1} runs")
    rank = np.linalg.matrix_rank(V)
    if rank < m1:
        raise ValueError(f"the variables of the design are linearly dependent (rank {rank} of {m1}): V^T V in "
                         f"eq. (4) is singular; a variable that does not vary, or two that vary together, "
                         f"cannot be separated")
    coef, *_ = np.linalg.lstsq(V, r, rcond=None)
    return coef


def scale_responses(r: np.ndarray, scaling: str = "range") -> tuple[np.ndarray, np.ndarray]:
    """(scaled responses, mask of the columns kept): ``range`` -> [0, 1] over the runs, ``std`` ->
    zero mean and unit standard deviation, ``none`` -> as they are. A constant column has no
    scale and is dropped by ``range`` and ``std``."""
    if scaling not in SCALINGS:
        raise ValueError(f"response_scaling must be one of {', '.join(SCALINGS)}, got {scaling!r}")
    r = np.asarray(r, dtype=float)
    if scaling == "none":
        return r, np.ones(r.shape[1], dtype=bool)
    if scaling == "range":
        lo, span = r.min(axis=0), np.ptp(r, axis=0)
    else:
        lo, span = r.mean(axis=0), r.std(axis=0)
    keep = span > 1e-12 * np.maximum(np.abs(lo), 1e-300)
    keep &= span > 0
    return (r[:, keep] - lo[keep]) / span[keep], keep


def redundancy_sensitivity(v: np.ndarray, r: np.ndarray, variables=None, responses=None,
                           response_scaling: str = "range") -> dict:
    """[Koutsovasilis] App. A.1 on normalized variables ``v`` (p x m) and responses ``r`` (p x n).

    Returns a dict: ``variables``, ``responses`` (kept), ``dropped_responses`` (constant ones),
    ``percent`` {variable: 100 G_j / sum G}, ``G`` {variable: G_j} (eq. 5), ``B`` {variable:
    {response: b_ij}} (eq. 4, scaled responses), ``intercept`` {response: b_0i},
    ``percent_by_response`` {response: {variable: 100 |b_ij| / sum_k |b_ik|}} (eq. 5 applied to one
    response) and ``r2`` {response: R^2 of its linear model (3)}."""
    v = np.asarray(v, dtype=float)
    r = np.asarray(r, dtype=float)
    if r.ndim == 1:
        r = r[:, None]
    p, m = v.shape
    variables = list(variables) if variables is not None else [f"v{j + 1}" for j in range(m)]
    responses = list(responses) if responses is not None else [f"R{i + 1}" for i in range(r.shape[1])]
    if len(variables) != m or len(responses) != r.shape[1]:
        raise ValueError("names do not match the matrix shapes")
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(r))):
        raise ValueError("variables and responses must be finite (drop runs with missing responses first)")
    rs, keep = scale_responses(r, response_scaling)
    kept = [n for n, k in zip(responses, keep) if k]
    dropped = [n for n, k in zip(responses, keep) if not k]
    if not kept:
        raise ValueError("every response is constant over the runs: nothing to be sensitive to")
    coef = regression_coefficients(v, rs)              # eq. (4), (m + 1) x n
    B = coef[1:]                                       # rows of the variables
    G = np.linalg.norm(B, axis=1)                      # eq. (5)
    total = G.sum()
    percent = 100.0 * G / total if total > 0 else np.zeros(m)
    fitted = regression_matrix(v) @ coef
    ss_res = ((rs - fitted) ** 2).sum(axis=0)
    ss_tot = ((rs - rs.mean(axis=0)) ** 2).sum(axis=0)
    r2 = np.where(ss_tot > 0, 1 - ss_res / np.where(ss_tot > 0, ss_tot, 1), math.nan)
    absB = np.abs(B)
    col = absB.sum(axis=0)
    by_resp = {resp: {var: float(100 * absB[j, i] / col[i]) if col[i] > 0 else 0.0 for j, var in enumerate(variables)}
               for i, resp in enumerate(kept)}
    return {
        "method": "redundancy analysis, [Koutsovasilis] App. A.1 eq. (3)-(5)",
        "response_scaling": response_scaling,
        "n_runs": int(p),
        "variables": variables,
        "responses": kept,
        "dropped_responses": dropped,
        "percent": {var: float(x) for var, x in zip(variables, percent)},
        "G": {var: float(x) for var, x in zip(variables, G)},
        "B": {var: {resp: float(B[j, i]) for i, resp in enumerate(kept)} for j, var in enumerate(variables)},
        "intercept": {resp: float(coef[0, i]) for i, resp in enumerate(kept)},
        "percent_by_response": by_resp,
        "r2": {resp: float(x) for resp, x in zip(kept, r2)},
    }


# ------------------------------------------------------------------------------ on a study table

def study_matrices(df, meta, responses=None):
    """(normalized variables p x m, responses p x n, variable names, response names, run ids) from a
    study table: completed runs only, numeric parameters normalized over their study bounds (log
    space for scale = "log") and kept if they vary over those runs, responses missing (NaN) in
    any of those runs left out."""
    responses = list(responses) if responses is not None else list(meta["responses"])
    unknown = [r for r in responses if r not in df.columns]
    if unknown:
        raise ValueError(f"response(s) {', '.join(unknown)} are not columns of the study table "
                         f"(its responses: {', '.join(meta['responses'])})")
    names = [p for p in meta["parameters"] if p in meta.get("numeric_parameters", meta["parameters"])]
    if not names:
        raise ValueError("the study has no numeric parameter to regress on")
    ok = df[df["status"] == "completed"]
    if len(ok) == 0:
        raise ValueError("the study has no completed run")
    # a response missing in some run (e.g. the onset speed of a range that did not occur there)
    # cannot be regressed over all runs: it is left out
    resp = [r for r in responses if ok[r].notna().all()]
    if not resp:
        raise ValueError(f"every response is missing in some completed run: {', '.join(responses)}")
    cols = []
    for n in names:
        lo, hi = meta["bounds"][n]
        x = ok[n].astype(float).to_numpy()
        if meta.get("scales", {}).get(n) == "log":
            lo, hi, x = math.log(lo), math.log(hi), np.log(x)
        cols.append((x - lo) / (hi - lo) if hi > lo else np.zeros_like(x))
    v = np.column_stack(cols)
    varies = np.ptp(v, axis=0) > 0        # a variable constant over these runs has no effect to measure
    v, names = v[:, varies], [n for n, k in zip(names, varies) if k]
    if not names:
        raise ValueError("no parameter varies over the completed runs")
    r = ok[resp].astype(float).to_numpy()
    return v, r, names, resp, list(ok["run_id"])


def study_sensitivity(df, meta, responses=None, response_scaling: str = "range") -> dict:
    """:func:`redundancy_sensitivity` of a study table (see :func:`study_matrices`)."""
    v, r, names, resp, ids = study_matrices(df, meta, responses)
    out = redundancy_sensitivity(v, r, names, resp, response_scaling)
    out["runs"] = ids
    missing = [x for x in (responses or meta["responses"]) if x not in resp]
    if missing:
        out["missing_responses"] = missing
    return out
