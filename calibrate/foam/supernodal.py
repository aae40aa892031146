"""LDLᵀ of a sparse symmetric matrix by supernodes, compiled (numba, ``cache=True``): the fast path's
factorisation of the equilibrium Jacobian's symmetric block (``ldl.BorderedLDL(compiled=True)``).

The same ordering as QDLDL's — SuiteSparse's AMD, called in the ``qdldl`` package's own library — made
a postorder of its elimination tree (an equivalent ordering: the same fill), and the same factors L, D to
round-off, but computed by supernodes: runs of columns of L with one row structure (column j − 1's is
j ∪ column j's), each eliminated as a dense front (multifrontal: the front assembled from K's entries and
the children's update matrices, its pivots eliminated without pivoting in blocks of ``PANEL_BLOCK``
columns, each block updating the later ones by one dense product, its Schur complement passed up by one
more). At 1 600 bubbles 1.7× QDLDL's numerical factorisation, at 5 000 2× (dense products instead of one
sparse row at a time; docs/benchmarks.md, "Issue #12, eleventh round"), the blocks 1.2× and 1.4× more
(fourteenth round). L is
handed out column by column (CSC, strictly lower, in the permuted numbering) for the triangular solves of
``gmres_ldl.ldl_solve``.

No pivoting, as QDLDL: a zero or non-finite pivot fails the factorisation (:func:`factor` returns None)
and the caller factorises otherwise. The symbolic part (:class:`Symbolic`: the ordering, the elimination
tree, the supernodes and their row structures, where each entry of K goes) depends on the sparsity
pattern only and is kept per pattern by the caller, which may also give the ordering (``ldl.Order``: one
handed on from the topology before a T1).
"""
from __future__ import annotations

import ctypes
import math

import numba as nb
import numpy as np


def _amd_order():
    """SuiteSparse's ``amd_l_order`` in the qdldl package's library (QDLDL orders with it)."""
    import qdldl

    f = ctypes.CDLL(qdldl.__file__).amd_l_order
    f.restype = ctypes.c_int64
    i64 = np.ctypeslib.ndpointer(np.int64, flags="C_CONTIGUOUS")
    f.argtypes = [ctypes.c_int64, i64, i64, i64, ctypes.c_void_p, ctypes.c_void_p]
    return f


_AMD = None


def amd(indptr: np.ndarray, indices: np.ndarray, m: int) -> np.ndarray:
    """AMD ordering (new → old) of the m×m pattern (CSC; its symmetric part is ordered), as QDLDL's."""
    global _AMD
    if _AMD is None:
        _AMD = _amd_order()
    perm = np.empty(m, np.int64)
    status = _AMD(m, np.ascontiguousarray(indptr, np.int64), np.ascontiguousarray(indices, np.int64), perm,
                  None, None)
    if status < 0:
        raise ValueError(f"AMD ordering failed (status {status})")
    return perm


@nb.njit(cache=True)
def _permuted(m, Kp, Ki, perm, upper):
    """K's entries (upper CSC Kp, Ki) permuted (new = iperm[old]), by column: the upper triangle (``upper``:
    column max, row min) or the lower (column min, row max). Returns (ptr, rows, source entry)."""
    iperm = np.empty(m, np.int64)
    for i in range(m):
        iperm[perm[i]] = i
    nnz = Kp[m]
    count = np.zeros(m + 1, np.int64)
    for j in range(m):
        for p in range(Kp[j], Kp[j + 1]):
            a, b = iperm[Ki[p]], iperm[j]
            col = max(a, b) if upper else min(a, b)
            count[col + 1] += 1
    for j in range(m):
        count[j + 1] += count[j]
    fill = count[:m].copy()
    rows = np.empty(nnz, np.int64)
    src = np.empty(nnz, np.int64)
    for j in range(m):
        for p in range(Kp[j], Kp[j + 1]):
            a, b = iperm[Ki[p]], iperm[j]
            col, row = (max(a, b), min(a, b)) if upper else (min(a, b), max(a, b))
            q = fill[col]
            rows[q] = row
            src[q] = p
            fill[col] += 1
    return count, rows, src


@nb.njit(cache=True)
def _etree(m, Up, Ui):
    """Elimination tree and off-diagonal column counts of L from the upper pattern (QDLDL_etree)."""
    parent = -np.ones(m, np.int64)
    cnt = np.zeros(m, np.int64)
    mark = -np.ones(m, np.int64)
    for j in range(m):
        mark[j] = j
        for p in range(Up[j], Up[j + 1]):
            i = Ui[p]
            if i >= j:
                continue
            while mark[i] != j:
                if parent[i] == -1:
                    parent[i] = j
                cnt[i] += 1
                mark[i] = j
                i = parent[i]
    return parent, cnt


@nb.njit(cache=True)
def _postorder(parent):
    """A depth-first postorder of the forest ``parent`` (children in increasing order)."""
    m = parent.shape[0]
    head = -np.ones(m, np.int64)
    nxt = -np.ones(m, np.int64)
    for j in range(m - 1, -1, -1):
        p = parent[j]
        if p >= 0:
            nxt[j] = head[p]
            head[p] = j
    post = np.empty(m, np.int64)
    stack = np.empty(m, np.int64)
    k = 0
    for r in range(m):
        if parent[r] != -1:
            continue
        top = 0
        stack[0] = r
        while top >= 0:
            p = stack[top]
            i = head[p]
            if i == -1:
                top -= 1
                post[k] = p
                k += 1
            else:
                head[p] = nxt[i]
                top += 1
                stack[top] = i
    return post


@nb.njit(cache=True)
def _supernodes(parent, cnt):
    """First column of each supernode (and m): column j joins j − 1's when j is its parent and column
    j − 1's structure is j's and j (a postordered tree: supernodes are runs of columns)."""
    m = parent.shape[0]
    start = np.empty(m + 1, np.int64)
    start[0] = 0
    ns = 1
    for j in range(1, m):
        if parent[j - 1] == j and cnt[j - 1] == cnt[j] + 1:
            continue
        start[ns] = j
        ns += 1
    start[ns] = m
    return start[: ns + 1].copy()


@nb.njit(cache=True, inline="always")
def _gather(src, a, b, last, s, mark, tmp, k):
    """Append to tmp[k:] the rows src[a:b] below ``last`` not yet marked with s (marking them); the new k."""
    for q in range(a, b):
        i = src[q]
        if i > last and mark[i] != s:
            mark[i] = s
            tmp[k] = i
            k += 1
    return k


@nb.njit(cache=True)
def _structure(m, start, Lp_, Li_):
    """Rows of each supernode below its columns (sorted): its columns' entries of K below them and its
    children's rows (rowptr, rows); the parent supernode of each (−1: a root)."""
    ns = start.shape[0] - 1
    snode = np.empty(m, np.int64)
    for s in range(ns):
        for j in range(start[s], start[s + 1]):
            snode[j] = s
    mark = -np.ones(m, np.int64)
    sparent = -np.ones(ns, np.int64)
    rowptr = np.zeros(ns + 1, np.int64)
    cap = 8 * m + 16
    rows = np.empty(cap, np.int64)
    tmp = np.empty(m, np.int64)
    chead = -np.ones(ns, np.int64)
    cnext = -np.ones(ns, np.int64)
    for s in range(ns):
        last = start[s + 1] - 1
        k = 0
        for j in range(start[s], last + 1):
            k = _gather(Li_, Lp_[j], Lp_[j + 1], last, s, mark, tmp, k)
        c = chead[s]
        while c != -1:
            k = _gather(rows, rowptr[c], rowptr[c + 1], last, s, mark, tmp, k)
            c = cnext[c]
        if k <= 32:  # a few rows: an insertion sort in place
            for a in range(1, k):
                r = tmp[a]
                q = a - 1
                while q >= 0 and tmp[q] > r:
                    tmp[q + 1] = tmp[q]
                    q -= 1
                tmp[q + 1] = r
        else:
            tmp[:k] = np.sort(tmp[:k])
        if rowptr[s] + k > cap:
            cap = max(2 * cap, rowptr[s] + k)
            grown = np.empty(cap, np.int64)
            grown[: rowptr[s]] = rows[: rowptr[s]]
            rows = grown
        rows[rowptr[s]: rowptr[s] + k] = tmp[:k]
        rowptr[s + 1] = rowptr[s] + k
        if k:
            par = snode[tmp[0]]
            sparent[s] = par
            cnext[s] = chead[par]
            chead[par] = s
    return sparent, rowptr, rows[: rowptr[ns]].copy()


@nb.njit(cache=True)
def _maps(m, start, sparent, rowptr, rows, Lp_, Li_):
    """For every supernode's rows below, its place in the parent's front (``rel``); for every entry of K
    (lower, permuted), its row in its front (``pos``); L's CSC structure (Lp, Li, strictly lower); the
    children of each supernode; the largest front; the update-matrix stack needed."""
    ns = start.shape[0] - 1
    rel = np.empty(rowptr[ns], np.int64)
    where = np.empty(m, np.int64)
    pos = np.empty(Lp_[m], np.int64)
    Lp = np.zeros(m + 1, np.int64)
    nchild = np.zeros(ns, np.int64)
    for s in range(ns):
        f, last = start[s], start[s + 1] - 1
        nc = last - f + 1
        nbw = rowptr[s + 1] - rowptr[s]
        for k in range(nc):
            Lp[f + k + 1] = Lp[f + k] + (nc - k - 1) + nbw
        if sparent[s] >= 0:
            nchild[sparent[s]] += 1
    Li = np.empty(Lp[m], np.int64)
    maxfront = 0
    for s in range(ns):
        f, last = start[s], start[s + 1] - 1
        nc = last - f + 1
        r0, nbw = rowptr[s], rowptr[s + 1] - rowptr[s]
        maxfront = max(maxfront, nc + nbw)
        for a in range(nbw):
            where[rows[r0 + a]] = nc + a
        for j in range(f, last + 1):
            for p in range(Lp_[j], Lp_[j + 1]):
                i = Li_[p]
                pos[p] = i - f if i <= last else where[i]
        for k in range(nc):
            q = Lp[f + k]
            for i in range(f + k + 1, last + 1):
                Li[q] = i
                q += 1
            for a in range(nbw):
                Li[q] = rows[r0 + a]
                q += 1
        par = sparent[s]
        if par >= 0:
            fp, lp = start[par], start[par + 1] - 1
            q = rowptr[par]
            for a in range(r0, r0 + nbw):
                i = rows[a]
                if i <= lp:
                    rel[a] = i - fp
                else:
                    while rows[q] != i:
                        q += 1
                    rel[a] = (lp - fp + 1) + q - rowptr[par]
    # the update matrices waiting for their parent, in a postorder: a stack
    depth, top, peak = 0, 0, 0
    sizes = np.empty(ns, np.int64)
    for s in range(ns):
        for _ in range(nchild[s]):
            depth -= 1
            top -= sizes[depth]
        nbw = rowptr[s + 1] - rowptr[s]
        if sparent[s] >= 0:
            sizes[depth] = nbw * nbw
            depth += 1
            top += nbw * nbw
            peak = max(peak, top)
    return rel, pos, Lp, Li, nchild, maxfront, peak


@nb.njit(cache=True)
def _relabel(parent, cnt, post):
    """The elimination tree and column counts in the postorder ``post`` (new k = old post[k])."""
    m = parent.shape[0]
    inv = np.empty(m, np.int64)
    for k in range(m):
        inv[post[k]] = k
    parent2 = np.empty(m, np.int64)
    cnt2 = np.empty(m, np.int64)
    for k in range(m):
        j = post[k]
        parent2[k] = -1 if parent[j] < 0 else inv[parent[j]]
        cnt2[k] = cnt[j]
    return parent2, cnt2


class Symbolic:
    """The symbolic factorisation of an m×m symmetric pattern, given as its upper triangle (CSC ``indptr``,
    ``indices``, diagonal included), in the ordering ``perm`` (new → old; None: AMD's): ``perm`` (that
    ordering postordered), the supernodes, L's CSC structure ``Lp``, ``Li`` (strictly lower, permuted
    numbering; ``nnz`` entries) and the maps of :func:`factor`."""

    def __init__(self, indptr: np.ndarray, indices: np.ndarray, m: int, perm: np.ndarray | None = None):
        Kp = np.ascontiguousarray(indptr, np.int64)
        Ki = np.ascontiguousarray(indices, np.int64)
        self._analyse(Kp, Ki, m, amd(Kp, Ki, m) if perm is None else perm)

    def _analyse(self, Kp, Ki, m, perm):
        (self.perm, self.Ap, self.src, self.start, self.sparent, self.rowptr, self.rel, self.pos, self.Lp,
         self.Li, self.nchild, self.maxfront, self.stack) = _analysis(m, Kp, Ki, np.ascontiguousarray(perm, np.int64))
        self.m = m
        self.nnz = int(self.Lp[-1])


@nb.njit(cache=True)
def _analysis(m, Kp, Ki, perm):
    """The steps of :class:`Symbolic` in one compiled call; L's structure as int32 (``gmres_ldl``'s uint32
    views)."""
    Up, Ui, _ = _permuted(m, Kp, Ki, perm, True)
    parent, cnt = _etree(m, Up, Ui)
    post = _postorder(parent)
    perm = perm[post]  # the same fill; supernodes become runs of columns
    parent, cnt = _relabel(parent, cnt, post)
    Ap, Ai, src = _permuted(m, Kp, Ki, perm, False)
    start = _supernodes(parent, cnt)
    sparent, rowptr, rows = _structure(m, start, Ap, Ai)
    rel, pos, Lp, Li, nchild, maxfront, stack = _maps(m, start, sparent, rowptr, rows, Ap, Ai)
    return (perm, Ap, src, start, sparent, rowptr, rel, pos, Lp.astype(np.int32), Li.astype(np.int32), nchild,
            maxfront, stack)


#: columns of a supernode eliminated one at a time before they update its later columns in one dense
#: product (a blocked right-looking LDLᵀ of the front's panel: the numerical factorisation 58 → 41 ms at
#: 5 000 bubbles, 10.1 → 8.5 ms at 1 600; the same factors to round-off; docs/benchmarks.md, issue #12,
#: fourteenth round)
PANEL_BLOCK = 32


@nb.njit(cache=True)
def _numeric(start, rowptr, rel, sparent, nchild, Ap, pos, src, Kx, maxfront, stack_size, Lp, Lx, D):
    """The multifrontal LDLᵀ: L's values Lx (CSC, Lp) and D. Returns −1, or the column of a zero or
    non-finite pivot."""
    ns = start.shape[0] - 1
    front = np.empty(maxfront * maxfront)
    stack = np.empty(max(stack_size, 1))
    offs = np.empty(ns, np.int64)
    who = np.empty(ns, np.int64)
    depth, top = 0, 0
    for s in range(ns):
        f, last = start[s], start[s + 1] - 1
        nc = last - f + 1
        nbw = rowptr[s + 1] - rowptr[s]
        nr = nc + nbw
        Ft = front[: nr * nr].reshape(nr, nr)  # Ft[k, i] = F[i, k], i ≥ k: the front's lower triangle
        for j in range(nr):
            for i in range(j, nr):
                Ft[j, i] = 0.0
        for j in range(f, last + 1):
            for p in range(Ap[j], Ap[j + 1]):
                Ft[j - f, pos[p]] = Kx[src[p]]
        for _ in range(nchild[s]):  # extend-add the children's update matrices (on top of the stack)
            depth -= 1
            c = who[depth]
            nbc = rowptr[c + 1] - rowptr[c]
            o = offs[depth]
            r0 = rowptr[c]
            for b in range(nbc):
                rb = rel[r0 + b]
                ob = o + b * nbc
                for a in range(b, nbc):
                    Ft[rb, rel[r0 + a]] += stack[ob + a]
            top = o
        k0 = 0
        while k0 < nc:  # the pivots, in blocks of PANEL_BLOCK columns
            k1 = min(k0 + PANEL_BLOCK, nc)
            for k in range(k0, k1):
                d = Ft[k, k]
                if d == 0.0 or not math.isfinite(d):
                    return f + k
                D[f + k] = d
                inv = 1.0 / d
                for i in range(k + 1, nr):
                    Ft[k, i] *= inv
                for j in range(k + 1, k1):  # the block's own later columns
                    t = Ft[k, j] * d
                    for i in range(j, nr):
                        Ft[j, i] -= t * Ft[k, i]
                q = Lp[f + k]
                for i in range(k + 1, nr):
                    Lx[q] = Ft[k, i]
                    q += 1
            if k1 < nc:  # the panel's later columns, updated by the block in one product
                b, w, c = k1 - k0, nr - k1, nc - k1
                Lb = np.empty((b, w))
                LbD = np.empty((b, c))
                for kk in range(b):
                    dk = D[f + k0 + kk]
                    for i in range(w):
                        Lb[kk, i] = Ft[k0 + kk, k1 + i]
                    for j in range(c):
                        LbD[kk, j] = Lb[kk, j] * dk
                G = np.dot(LbD.T, Lb)  # G[j, i] = Σ_k L[j, k] d_k L[i, k] over the block's k
                for j in range(c):
                    for i in range(j, w):
                        Ft[k1 + j, k1 + i] -= G[j, i]
            k0 = k1
        if sparent[s] >= 0 and nbw > 0:  # the update matrix U = F22 − L21 D L21ᵀ, pushed
            U = stack[top: top + nbw * nbw].reshape(nbw, nbw)  # U[b, a], a ≥ b
            if nbw * nc >= 256:
                W = np.empty((nc, nbw))
                WD = np.empty((nc, nbw))
                for k in range(nc):
                    dk = D[f + k]
                    for a in range(nbw):
                        W[k, a] = Ft[k, nc + a]
                        WD[k, a] = Ft[k, nc + a] * dk
                G = np.dot(WD.T, W)
                for b in range(nbw):
                    for a in range(b, nbw):
                        U[b, a] = Ft[nc + b, nc + a] - G[b, a]
            else:
                for b in range(nbw):
                    for a in range(b, nbw):
                        U[b, a] = Ft[nc + b, nc + a]
                for k in range(nc):
                    dk = D[f + k]
                    for b in range(nbw):
                        t = Ft[k, nc + b] * dk
                        for a in range(b, nbw):
                            U[b, a] -= t * Ft[k, nc + a]
            offs[depth] = top
            who[depth] = s
            depth += 1
            top += nbw * nbw
    return -1


def factor(sym: Symbolic, Kx: np.ndarray):
    """L's values (CSC ``sym.Lp``, ``sym.Li``) and D of K = Pᵀ L D Lᵀ P (P: ``sym.perm``) from the values
    ``Kx`` of K's upper triangle (the pattern of ``sym``); None at a zero or non-finite pivot."""
    Lx = np.empty(int(sym.Lp[-1]))
    D = np.empty(sym.m)
    bad = _numeric(sym.start, sym.rowptr, sym.rel, sym.sparent, sym.nchild, sym.Ap, sym.pos, sym.src,
                   np.ascontiguousarray(Kx, float), sym.maxfront, sym.stack, sym.Lp, Lx, D)
    return None if bad >= 0 else (Lx, D)
