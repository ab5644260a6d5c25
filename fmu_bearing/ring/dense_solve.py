"""Small dense linear systems of the ring kernels: LU factorization with partial pivoting,
P A = L U (unit lower L), in place, and the solve L U x = P b.  For the n x n Newton and
linearization matrices (n <= N_STATE) of integrate and linearization; no allocation.
"""
from __future__ import annotations

import numba as nb


@nb.njit(cache=True, _nrt=False)
def lu_factor(a, piv, n):
    """In-place LU with partial pivoting of the leading n x n block of ``a``: L below the
    diagonal, U on and above it, the row swapped into row k in ``piv[k]``.  Returns False for a
    singular matrix (a zero pivot)."""
    for k in range(n):
        m = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                m = i
        piv[k] = m
        if big == 0.0:
            return False
        if m != k:
            for j in range(n):
                t = a[k, j]
                a[k, j] = a[m, j]
                a[m, j] = t
        for i in range(k + 1, n):
            a[i, k] /= a[k, k]
            f = a[i, k]
            for j in range(k + 1, n):
                a[i, j] -= f * a[k, j]
    return True


@nb.njit(cache=True, _nrt=False)
def lu_solve(a, piv, b, n):
    """b <- A^-1 b from the factors of :func:`lu_factor` (row swaps, then L y = P b, U x = y)."""
    for k in range(n):
        m = piv[k]
        if m != k:
            t = b[k]
            b[k] = b[m]
            b[m] = t
    for i in range(n):
        for j in range(i):
            b[i] -= a[i, j] * b[j]
    for i in range(n - 1, -1, -1):
        for j in range(i + 1, n):
            b[i] -= a[i, j] * b[j]
        b[i] /= a[i, i]
