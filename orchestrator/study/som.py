"""Self-organizing map of a study ([Koutsovasilis] App. A.2), trained with MiniSom.

Each run is one input vector x of its normalized parameters and responses (each in [0, 1]: the
parameters over their study bounds, the responses over the runs), so that no unit dominates the
distances. As in App. A.2, the map's weight vectors m_i are initialized at random (here: random
input vectors, MiniSom ``random_weights_init``), then trained sequentially: at every step a
random input x is drawn, its best matching unit c is the unit with the smallest Euclidean
distance ||x - m_c|| (eq. 6), and every unit moves toward x by m_i += alpha(t) h_ci(t) (x - m_i)
(eq. 7) with a Gaussian neighbourhood h_ci = exp(-d_ci^2 / (2 sigma_t^2)) (eq. 8) and a learning
rate and radius that decrease with t (MiniSom's asymptotic decay, a / (1 + t / (T/2))).

The component plane of a variable is its weight over the map, scaled back to its physical values:
cells where a response is low show which parameter values go with it ([Koutsovasilis] Fig. 6).
"""
from __future__ import annotations

import math

import numpy as np


def map_shape(n_samples: int) -> tuple[int, int]:
    """Rows x columns of about 5 sqrt(n) units (the SOM toolbox's default map size), at least 2 x 2,
    one side about 1.3 times the other."""
    units = max(4, int(round(5 * math.sqrt(max(n_samples, 1)))))
    rows = max(2, int(round(math.sqrt(units / 1.3))))
    cols = max(2, int(math.ceil(units / rows)))
    return rows, cols


def train_som(data: np.ndarray, *, shape=None, sigma=None, learning_rate: float = 0.5, n_iter=None,
              seed: int = 0):
    """A trained ``minisom.MiniSom`` on ``data`` (n x d, normalized)."""
    from minisom import MiniSom

    data = np.asarray(data, dtype=float)
    if data.ndim != 2 or data.shape[0] < 2:
        raise ValueError(f"a self-organizing map needs at least 2 runs, got data of shape {data.shape}")
    if not np.all(np.isfinite(data)):
        raise ValueError("SOM input must be finite (drop runs with missing responses first)")
    rows, cols = shape if shape is not None else map_shape(data.shape[0])
    sigma = sigma if sigma is not None else max(rows, cols) / 2.0
    n_iter = n_iter if n_iter is not None else 500 * rows * cols
    som = MiniSom(rows, cols, data.shape[1], sigma=sigma, learning_rate=learning_rate,
                  neighborhood_function="gaussian", topology="rectangular", activation_distance="euclidean",
                  random_seed=seed)
    som.random_weights_init(data)
    som.train(data, n_iter, random_order=True)
    return som


def study_som(df, meta, responses=None, *, seed: int = 0, shape=None, n_iter=None) -> dict:
    """Train the map on a study table's completed runs; returns the planes in physical values."""
    from orchestrator.study.sensitivity import study_matrices

    v, r, names, resp, ids = study_matrices(df, meta, responses)
    lo, span = r.min(axis=0), np.ptp(r, axis=0)
    keep = span > 0
    rn = (r[:, keep] - lo[keep]) / span[keep]
    resp_k = [x for x, k in zip(resp, keep) if k]
    data = np.hstack([v, rn])
    som = train_som(data, shape=shape, seed=seed, n_iter=n_iter)
    w = som.get_weights()                         # rows x cols x d, normalized
    planes = {}
    for j, n in enumerate(names):
        blo, bhi = meta["bounds"][n]
        if meta.get("scales", {}).get(n) == "log":
            planes[n] = np.exp(math.log(blo) + w[:, :, j] * (math.log(bhi) - math.log(blo)))
        else:
            planes[n] = blo + w[:, :, j] * (bhi - blo)
    for i, n in enumerate(resp_k):
        planes[n] = lo[keep][i] + w[:, :, len(names) + i] * span[keep][i]
    bmus = [tuple(int(c) for c in som.winner(x)) for x in data]
    return {"shape": w.shape[:2], "parameters": names, "responses": resp_k, "planes": planes,
            "u_matrix": som.distance_map(), "bmus": dict(zip(ids, bmus)),
            "quantization_error": float(som.quantization_error(data)),
            "topographic_error": float(som.topographic_error(data)) if min(w.shape[:2]) > 1 else None,
            "n_runs": int(data.shape[0]), "seed": seed}


def som_json(result: dict) -> dict:
    return {"method": "self-organizing map, [Koutsovasilis] App. A.2 eq. (6)-(8) (MiniSom, sequential training, "
                      "Gaussian neighbourhood)",
            "shape": list(result["shape"]), "parameters": result["parameters"], "responses": result["responses"],
            "quantization_error": result["quantization_error"], "topographic_error": result["topographic_error"],
            "n_runs": result["n_runs"], "seed": result["seed"],
            "best_matching_units": {k: list(v) for k, v in result["bmus"].items()},
            "component_planes": {k: np.asarray(v).tolist() for k, v in result["planes"].items()}}
