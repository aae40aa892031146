"""The index maps of a bordered LDLᵀ's sparsity pattern and its symmetry check, compiled (numba,
``cache=True``): ``ldl.Pattern`` and ``ldl.BorderedLDL`` on the compiled path (the runs that load numba
anyway), the same arrays as their numpy reference in ``ldl`` (tests/foam/test_ldl.py), in one pass over
the pattern instead of a dozen numpy ones (a new topology's pattern at 1 600 bubbles: ≈ 2.4 → 0.3 ms).
"""
from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def maps(indptr, indices, n, border):
    """For an n×n CSC pattern (sorted indices) with a border of ``border`` rows and columns (K its leading
    m×m block, m = n − border): (upper: positions of K's upper triangle, diagonal included; k_indptr,
    k_indices: K's upper triangle as CSC (int32); offdiag: positions of K's off-diagonal entries; mirror:
    the position of each one's mirror (j, i), −1 if the pattern has none; border_at: positions outside K;
    border_row, border_col: their rows and columns). Positions index A's entries (``A.data``)."""
    m = n - border
    n_up = 0
    n_off = 0
    n_in = 0  # entries of K
    for j in range(m):
        for p in range(indptr[j], indptr[j + 1]):
            i = indices[p]
            if i < m:
                n_in += 1
                if i <= j:
                    n_up += 1
                if i != j:
                    n_off += 1
    n_border = indptr[n] - n_in
    upper = np.empty(n_up, np.int64)
    k_indptr = np.zeros(m + 1, np.int32)
    k_indices = np.empty(n_up, np.int32)
    offdiag = np.empty(n_off, np.int64)
    mirror = np.empty(n_off, np.int64)
    border_at = np.empty(n_border, np.int64)
    border_row = np.empty(n_border, np.int64)
    border_col = np.empty(n_border, np.int64)
    # the mirror (j, i) of (i, j) is in column i at row j; the columns j in increasing order ask each column
    # i for increasing rows j, so one pointer per column, moving forward only, finds them all: O(nnz)
    nxt = np.empty(max(m, 1), np.int64)
    for i in range(m):
        nxt[i] = indptr[i]
    u = 0
    o = 0
    b = 0
    for j in range(n):
        for p in range(indptr[j], indptr[j + 1]):
            i = indices[p]
            if i < m and j < m:
                if i <= j:
                    upper[u] = p
                    k_indices[u] = i
                    u += 1
                if i != j:
                    offdiag[o] = p
                    q, end = nxt[i], indptr[i + 1]
                    while q < end and indices[q] < j:
                        q += 1
                    nxt[i] = q
                    mirror[o] = q if q < end and indices[q] == j else -1
                    o += 1
            else:
                border_at[b] = p
                border_row[b] = i
                border_col[b] = j
                b += 1
        if j < m:
            k_indptr[j + 1] = u
    return upper, k_indptr, k_indices, offdiag, mirror, border_at, border_row, border_col


@nb.njit(cache=True)
def asymmetry(d, offdiag, mirror):
    """max |d[k] − d[mirror[k]]| over the off-diagonal entries k of K (0 for an absent mirror, as if
    stored as zero); 0.0 if there are none."""
    worst = 0.0
    for q in range(offdiag.shape[0]):
        r = mirror[q]
        a = abs(d[offdiag[q]] - (d[r] if r >= 0 else 0.0))
        if a > worst or a != a:  # a NaN stays (as numpy's max)
            worst = a
    return worst
