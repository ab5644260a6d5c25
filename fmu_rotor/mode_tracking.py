"""Mode tracking across speeds by the modal assurance criterion (MAC).

``MAC(a, b) = |a^H b|^2 / ((a^H a) (b^H b))`` (Allemang & Brown 1982) is 1 for parallel
(complex) eigenvectors and 0 for orthogonal ones; it does not depend on their scaling or phase.

:func:`track_modes` follows ``n_track`` physical modes over a speed grid: at the first speed
the first ``n_track`` candidates (the caller's order, e.g. rising |lambda|) start the tracks;
at each next speed every track is assigned one candidate by the Hungarian algorithm
(:func:`scipy.optimize.linear_sum_assignment`) minimizing ``sum (1 - MAC)`` between the track's
eigenvector at the previous speed and the candidates, plus the relative eigenvalue distance
``|lambda_c - lambda_prev| / |lambda_prev|`` (weight :data:`EIGENVALUE_WEIGHT`).  The MAC alone
is not enough in a rotor on floating ring bearings: an inner-film and an outer-film mode can
share the rotor's deflection shape (MAC 0.95 between a 114 Hz and a 452 Hz mode of the default
turbocharger) while the two outer-film modes mix from one speed to the next (MAC 0.01 of a mode
with itself 2500 rpm on); without the eigenvalue term such a track jumped to a 2 kHz overdamped
mode.  The eigenvalue term also decides between the members of a degenerate pair at rest,
whose eigenvectors are any combination.
Candidates may outnumber the tracks: a branch that rises above others is then followed
instead of being dropped when sorting would push it out of the first ``n_track``.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

#: Weight of the relative eigenvalue distance against (1 - MAC) in the assignment cost.
EIGENVALUE_WEIGHT = 1.0


def mac_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """MAC between the columns of ``a`` (n, p) and of ``b`` (n, q): (p, q) in [0, 1]."""
    a = np.asarray(a)
    b = np.asarray(b)
    if a.ndim != 2 or b.ndim != 2 or a.shape[0] != b.shape[0]:
        raise ValueError(f"MAC needs two (n, p) and (n, q) arrays of eigenvectors, got {a.shape} and {b.shape}")
    num = np.abs(a.conj().T @ b) ** 2
    na = np.real(np.sum(a.conj() * a, axis=0))
    nb = np.real(np.sum(b.conj() * b, axis=0))
    den = np.outer(na, nb)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
    return np.clip(out, 0.0, 1.0)


def track_modes(vectors: list, eigenvalues: list, n_track: int):
    """Follow ``n_track`` modes over a sequence of speeds.

    ``vectors[i]``: (n, m_i) eigenvectors at speed i (same DOFs at every speed), ``eigenvalues[i]``:
    (m_i,) complex.  Returns ``(index, mac)``: ``index`` (n_speeds, n_track) int, the candidate
    column of each track at each speed (-1 where a speed has fewer candidates than tracks), and
    ``mac`` (n_speeds, n_track) the MAC of each assignment with the previous speed (1 at the
    first speed; NaN where unassigned) -- a low value flags a doubtful step (grid too coarse)."""
    if isinstance(n_track, bool) or not isinstance(n_track, (int, np.integer)) or n_track < 1:
        raise ValueError(f"number of tracked modes must be a positive integer, got {n_track!r}")
    if len(vectors) != len(eigenvalues) or not vectors:
        raise ValueError("track_modes needs one eigenvector array and one eigenvalue array per speed")
    ns = len(vectors)
    index = np.full((ns, n_track), -1, dtype=int)
    quality = np.full((ns, n_track), np.nan)
    m0 = np.asarray(vectors[0]).shape[1]
    k0 = min(n_track, m0)
    index[0, :k0] = np.arange(k0)
    quality[0, :k0] = 1.0
    ref_vec = [np.asarray(vectors[0])[:, k] if k < k0 else None for k in range(n_track)]
    ref_lam = [complex(eigenvalues[0][k]) if k < k0 else None for k in range(n_track)]
    for i in range(1, ns):
        V = np.asarray(vectors[i])
        lam = np.asarray(eigenvalues[i])
        live = [k for k in range(n_track) if ref_vec[k] is not None]
        if not live or V.shape[1] == 0:
            continue
        R = np.column_stack([ref_vec[k] for k in live])
        mac = mac_matrix(R, V)
        rl = np.array([ref_lam[k] for k in live])
        dist = np.abs(rl[:, None] - lam[None, :]) / np.maximum(np.abs(rl)[:, None], 1e-300)
        # exact ties (a degenerate pair at zero speed) keep the order of the previous speed
        rank = np.abs(np.array(live)[:, None] - np.arange(V.shape[1])[None, :])
        cost = (1.0 - mac) + EIGENVALUE_WEIGHT * dist + 1e-9 * rank
        rows, cols = linear_sum_assignment(cost)
        for r, c in zip(rows, cols):
            k = live[r]
            index[i, k] = c
            quality[i, k] = mac[r, c]
            ref_vec[k] = V[:, c]
            ref_lam[k] = complex(lam[c])
    return index, quality


__all__ = ["mac_matrix", "track_modes", "EIGENVALUE_WEIGHT"]
