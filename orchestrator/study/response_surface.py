"""Quadratic least-squares response surfaces over the normalized study variables ([Koutsovasilis] §2.1,
response surface methodology).

For each response r and normalized variables v in [0, 1]^m the model is

    r ~ c_0 + sum_j c_j v_j + sum_{j<=k} c_jk v_j v_k,

fitted by least squares. A square v_j^2 is left out when variable j takes fewer than three
distinct values (with two levels v^2 = v, the term would duplicate v_j), and the interactions and
squares are dropped when there are not enough runs to fit them and still leave residual freedom
(``degree = "auto"``: quadratic if p >= terms + 2, else linear). The fit reports R^2, adjusted
R^2 and the leave-one-out prediction R^2 (Q^2, from PRESS residuals e_i / (1 - h_ii)), which
says how well the surface predicts a run it was not fitted to.
"""
from __future__ import annotations

import itertools
import math

import numpy as np

DEGREES = ("auto", "linear", "quadratic")


def surface_terms(v: np.ndarray, degree: str = "auto") -> list[tuple]:
    """Terms as tuples of variable indices: () the constant, (j,) linear, (j, k) with j <= k
    products; see the module docstring for which are kept."""
    if degree not in DEGREES:
        raise ValueError(f"degree must be one of {', '.join(DEGREES)}, got {degree!r}")
    p, m = v.shape
    linear = [()] + [(j,) for j in range(m)]
    if degree == "linear":
        return linear
    distinct = [len(np.unique(np.round(v[:, j], 12))) for j in range(m)]
    quad = [(j, k) for j, k in itertools.combinations_with_replacement(range(m), 2)
            if j != k or distinct[j] >= 3]
    terms = linear + quad
    if degree == "auto" and p < len(terms) + 2:
        return linear
    return terms


def term_matrix(v: np.ndarray, terms) -> np.ndarray:
    v = np.atleast_2d(np.asarray(v, dtype=float))
    cols = [np.prod(v[:, list(t)], axis=1) if t else np.ones(v.shape[0]) for t in terms]
    return np.column_stack(cols)


def term_name(t: tuple, names) -> str:
    if not t:
        return "1"
    if len(t) == 2 and t[0] == t[1]:
        return f"{names[t[0]]}^2"
    return "*".join(names[j] for j in t)


def fit_surface(v: np.ndarray, r: np.ndarray, degree: str = "auto") -> dict:
    """Fit one response ``r`` (p values) on normalized variables ``v`` (p x m)."""
    v = np.asarray(v, dtype=float)
    r = np.asarray(r, dtype=float)
    terms = surface_terms(v, degree)
    X = term_matrix(v, terms)
    p, q = X.shape
    if p < q:
        raise ValueError(f"{p} runs cannot determine {q} response-surface coefficients")
    rank = np.linalg.matrix_rank(X)
    if rank < q:
        raise ValueError(f"the response-surface terms are linearly dependent on this design (rank {rank} of {q})")
    coef, *_ = np.linalg.lstsq(X, r, rcond=None)
    fitted = X @ coef
    res = r - fitted
    ss_res = float(res @ res)
    ss_tot = float(((r - r.mean()) ** 2).sum())
    r2 = 1 - ss_res / ss_tot if ss_tot > 0 else math.nan
    r2_adj = 1 - (1 - r2) * (p - 1) / (p - q) if ss_tot > 0 and p > q else math.nan
    # leave-one-out residuals from the hat matrix H = X (X^T X)^-1 X^T
    Q, _ = np.linalg.qr(X)
    h = (Q ** 2).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        press_res = np.where(h < 1 - 1e-10, res / (1 - h), np.nan)
    q2 = 1 - float(np.sum(press_res ** 2)) / ss_tot if ss_tot > 0 and np.all(np.isfinite(press_res)) else math.nan
    return {"terms": terms, "coef": coef, "r2": r2, "r2_adj": r2_adj, "q2": q2, "degree":
            "linear" if all(len(t) < 2 for t in terms) else "quadratic", "n_runs": p}


def predict(fit: dict, v) -> np.ndarray:
    return term_matrix(v, fit["terms"]) @ fit["coef"]


def study_surfaces(df, meta, responses=None, degree: str = "auto") -> dict:
    """Response surfaces of a study table: {response: fit} for every response with a finite value in
    enough completed runs, plus the normalized matrices (key ``"_data"``) the plots use."""
    from orchestrator.study.sensitivity import study_matrices

    v, r, names, resp, ids = study_matrices(df, meta, responses)
    fits = {}
    for i, name in enumerate(resp):
        if np.ptp(r[:, i]) == 0:
            fits[name] = {"error": "constant over the runs"}
            continue
        try:
            fits[name] = fit_surface(v, r[:, i], degree)
        except ValueError as exc:
            fits[name] = {"error": str(exc)}
    fits["_data"] = {"v": v, "r": r, "variables": names, "responses": resp, "runs": ids}
    return fits


def surfaces_json(fits: dict) -> dict:
    """The fits as JSON-ready dicts (term names, coefficients in normalized variables, R^2, Q^2)."""
    names = fits["_data"]["variables"]
    out = {}
    for resp, f in fits.items():
        if resp == "_data":
            continue
        if "error" in f:
            out[resp] = {"error": f["error"]}
            continue
        out[resp] = {"degree": f["degree"], "n_runs": f["n_runs"],
                     "r2": _finite(f["r2"]), "r2_adj": _finite(f["r2_adj"]), "q2": _finite(f["q2"]),
                     "coefficients": {term_name(t, names): float(c) for t, c in zip(f["terms"], f["coef"])}}
    return {"model": "least-squares polynomial in the variables normalized to [0, 1] over their study bounds",
            "variables": names, "surfaces": out}


def _finite(x):
    return float(x) if x is not None and math.isfinite(x) else None
