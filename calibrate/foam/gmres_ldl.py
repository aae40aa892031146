"""GMRES right-preconditioned with a bordered LDLᵀ factorisation, compiled (numba, ``cache=True``).

``linsolve.gmres``'s iteration — Arnoldi by classical Gram–Schmidt twice, the least squares by Givens
rotations updated each iteration — in one compiled call, with the preconditioner (the triangular solves
with QDLDL's factors, ``ldl.BorderedLDL.arrays``, and the border's Schur complement) and the product with
A (CSC) inside it: no Python between iterations. The same iterates as ``linsolve.gmres`` to round-off
(tests/foam/test_linsolve.py). Index arrays are unsigned (views of the int32 ones): numba then needs no
negative-index wrap-around, and the triangular solves run as fast as QDLDL's own; the backward solve's
dot products are summed in four partial sums (one sum is bound by the latency of its additions: 0.30 →
0.20 ms at 1 600 bubbles, 1.23 → 0.90 ms at 5 000; the same solution to round-off, not the same bits).
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True, inline="always")
def ldl_solve(Lp, Li, Lx, Dinv, P, w, c, s, q, x, out):
    """out = A⁻¹ q for A = [[K, B], [C, D]] with K = Pᵀ L D Lᵀ P (QDLDL's factors: L unit lower, CSC,
    without its diagonal; x[i] = q[P[i]]) and a border of 0 or 1 row and column (``ldl.BorderedLDL``):
    z = K⁻¹ q₁, y = s (q₂ − c·z), out = (z − y w, y), w = K⁻¹ B, c = C, s = 1/(D − C w). ``x``: (m,) work."""
    m = P.shape[0]
    for i in range(m):
        x[i] = q[P[i]]
    for j in range(m):
        xj = x[j]
        for p in range(Lp[j], Lp[j + 1]):
            x[Li[p]] -= Lx[p] * xj
    for j in range(m - 1, -1, -1):  # Lᵀ x = D⁻¹ x: a dot product per column, in four partial sums
        t0 = t1 = t2 = t3 = 0.0
        p, end = Lp[j], Lp[j + 1]
        while p + 3 < end:
            t0 += Lx[p] * x[Li[p]]
            t1 += Lx[p + 1] * x[Li[p + 1]]
            t2 += Lx[p + 2] * x[Li[p + 2]]
            t3 += Lx[p + 3] * x[Li[p + 3]]
            p += 4
        while p < end:
            t0 += Lx[p] * x[Li[p]]
            p += 1
        x[j] = x[j] * Dinv[j] - ((t0 + t1) + (t2 + t3))
    for i in range(m):
        out[P[i]] = x[i]
    if q.shape[0] > m:
        acc = 0.0
        for i in range(m):
            acc += c[i] * out[i]
        y = s * (q[m] - acc)
        for i in range(m):
            out[i] -= y * w[i]
        out[m] = y


@nb.njit(cache=True, inline="always")
def _dot(a, b):
    """a · b in four partial sums (one sum is bound by the latency of its additions)."""
    n = a.shape[0]
    t0 = t1 = t2 = t3 = 0.0
    j = 0
    while j + 3 < n:
        t0 += a[j] * b[j]
        t1 += a[j + 1] * b[j + 1]
        t2 += a[j + 2] * b[j + 2]
        t3 += a[j + 3] * b[j + 3]
        j += 4
    while j < n:
        t0 += a[j] * b[j]
        j += 1
    return (t0 + t1) + (t2 + t3)


@nb.njit(cache=True, inline="always")
def _csc_matvec(Ap, Ai, Ax, z, out):
    out[:] = 0.0
    for j in range(z.shape[0]):
        zj = z[j]
        for p in range(Ap[j], Ap[j + 1]):
            out[Ai[p]] += Ax[p] * zj


@nb.njit(cache=True)
def gmres(Ap, Ai, Ax, b, Lp, Li, Lx, Dinv, P, w, c, s, goal, maxiter, x):
    """x with |A x − b| ≤ ``goal`` (A in CSC: Ap, Ai, Ax) by GMRES right-preconditioned with the LDLᵀ
    solve :func:`ldl_solve`, at most ``maxiter`` iterations. Returns the iterations k if converged with
    |A x − b| ≤ 2 goal, −k if not (not converged, not finite, or the check failed); x is written only
    on success."""
    n = b.shape[0]
    m = P.shape[0]
    bn = math.sqrt(_dot(b, b))
    Q = np.empty((maxiter + 1, n))
    Z = np.empty((maxiter, n))
    R = np.zeros((maxiter, maxiter))
    g = np.zeros(maxiter + 1)
    cs = np.zeros(maxiter)
    sn = np.zeros(maxiter)
    h = np.empty(maxiter + 1)
    h2 = np.empty(maxiter + 1)
    v = np.empty(n)
    work = np.empty(m)
    for i in range(n):
        Q[0, i] = b[i] / bn
    g[0] = bn
    k = 0
    while k < maxiter:
        ldl_solve(Lp, Li, Lx, Dinv, P, w, c, s, Q[k], work, Z[k])
        _csc_matvec(Ap, Ai, Ax, Z[k], v)
        for rep in range(2):  # classical Gram–Schmidt, twice
            for i in range(k + 1):
                h2[i] = _dot(Q[i], v)
            for i in range(k + 1):
                hi = h2[i]
                for j in range(n):
                    v[j] -= hi * Q[i, j]
            for i in range(k + 1):
                h[i] = h2[i] if rep == 0 else h[i] + h2[i]
        hn = math.sqrt(_dot(v, v))
        if not math.isfinite(hn):
            return -(k + 1)
        for i in range(k):  # the earlier rotations
            a0, a1 = h[i], h[i + 1]
            h[i] = cs[i] * a0 + sn[i] * a1
            h[i + 1] = -sn[i] * a0 + cs[i] * a1
        r = math.hypot(h[k], hn)
        if r == 0.0:
            cs[k], sn[k] = 1.0, 0.0
        else:
            cs[k], sn[k] = h[k] / r, hn / r
        h[k] = r
        for i in range(k + 1):
            R[i, k] = h[i]
        g[k + 1] = -sn[k] * g[k]
        g[k] = cs[k] * g[k]
        k += 1
        if abs(g[k]) <= goal or hn <= 1e-14 * bn:
            y = np.empty(k)  # R y = g by back substitution
            for i in range(k - 1, -1, -1):
                if R[i, i] == 0.0:  # a singular least-squares system (A z = 0): no solution
                    return -k
                acc = g[i]
                for j in range(i + 1, k):
                    acc -= R[i, j] * y[j]
                y[i] = acc / R[i, i]
            xt = np.zeros(n)
            for i in range(k):
                yi = y[i]
                for j in range(n):
                    xt[j] += yi * Z[i, j]
            _csc_matvec(Ap, Ai, Ax, xt, v)
            res = 0.0
            finite = True
            for j in range(n):
                if not math.isfinite(xt[j]):
                    finite = False
                d = v[j] - b[j]
                res += d * d
            if finite and math.sqrt(res) <= 2 * goal:
                x[:] = xt
                return k
            return -k
        for j in range(n):
            Q[k, j] = v[j] / hn
    return -k
