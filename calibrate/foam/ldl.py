"""LDLᵀ of a bordered symmetric matrix: the equilibrium Jacobian's symmetric block by QDLDL, its border by
a Schur complement.

The equilibrium Jacobian is the Hessian of the foam's Lagrangian (films' length − Σ p (A − A₀)) in the
vertex positions and pressures, so its leading block K is symmetric (to round-off) for any state; at
imposed stress the last row (σ12) and column (∂/∂γ) are not its mirror images. Written
A = [[K, B], [C, D]] with a border of k rows and columns (k = 0 at imposed strain, 1 at imposed stress),
A x = f is solved as z = K⁻¹ f₁, y = S⁻¹ (f₂ − C z), x₁ = z − W y, with W = K⁻¹ B and S = D − C W made
once per factorisation: one LDLᵀ solve per solve.

K = L D Lᵀ by QDLDL (the ``qdldl`` package: AMD ordering, no pivoting). That needs no zero pivot in the
AMD order, which holds for the foams measured (a 400-bubble Jacobian: factorised in 4.2 ms against
SuperLU's 9.8 ms, solved in 0.12 against 0.30 ms, relative residual 2e-10); where it fails or loses
accuracy the caller falls back to SuperLU (``linsolve.Factor``). The ordering and elimination tree depend
on the sparsity pattern only: a QDLDL solver whose factorisation is no longer in use is kept per pattern
and refactorised numerically (``update``: 2.0 ms at 400 bubbles, bit-identical to a fresh solver), so a
run that keeps its topology pays the ordering once.

On the compiled path (``compiled=True``: runs that load numba anyway) K is factorised by supernodes
instead (``supernodal.py``: QDLDL's AMD ordering, the same factors to round-off, 1.6× faster at 1 600
bubbles, 2× at 5 000), its analysis kept per pattern, in an ordering that may be handed on from the
topology before (:class:`Order`): a T1 keeps the unknowns and a T2 removes a few
(``equilibrium.order_after_removal``), so AMD is not paid again while the fill stays within ``FILL_SLACK`` of
the fill AMD gave; a new pattern's index maps and every factorisation's symmetry check are compiled too
(``pattern_maps.py``).
"""
from __future__ import annotations

import threading

import numpy as np
import qdldl as _qdldl
import scipy.sparse as sp

#: largest asymmetry |K_ij − K_ji| accepted, relative to max |K| (the Jacobian's is ≈ 1e-16)
SYMMETRY_TOL = 1e-10
#: sparsity patterns whose index maps (and spare solvers) are kept, and spare solvers kept per pattern. One
#: of each: a run refactorises at its present topology only (the relaxation of a 1 600-bubble Voronoi start:
#: 19 fresh factorisations and 12 refactorisations with 4 and 2 or with 1 and 1), and each spare holds a
#: whole factor (≈ 19 MiB at 5 000 bubbles: the relaxation's peak 352 → 247 MiB; docs/benchmarks.md)
PATTERNS_KEPT = 1
SPARES_KEPT = 1


#: an ordering handed on is kept while its fill stays within this factor of the fill AMD gave it (scaled
#: with the unknowns when a T2 removes some, ``equilibrium.order_after_removal``). Tight: handed on across T2s
#: as well as T1s, an ordering may serve a whole run, and a looser bound lets the fill drift (a 400 → 200
#: run: 28 AMD orderings instead of 201, its factorisations' mean nnz(L) 0.4 % above the run's that ordered
#: afresh at every T2 (1.01: 57 and 0.2 % below); with 1.1 and the fill not scaled 7 orderings, but 7.6 %
#: more fill, and slower; docs/benchmarks.md, twelfth round)
FILL_SLACK = 1.03


class Order:
    """An elimination ordering of m unknowns handed from one factorisation to the next (the compiled path):
    ``perm`` (new → old) and ``fill``, nnz(L) where AMD made it. A T1 changes the Jacobian's pattern near
    two vertices but not its unknowns, so the ordering of the topology before serves the one after with
    about the same fill, and AMD is not paid again (a T2 removes a few unknowns: the ordering of the others
    serves, ``equilibrium.order_after_removal``); beyond ``FILL_SLACK`` times its fill AMD orders afresh.
    An ordering travels with its run (its factorisations, its checkpoints), so that a run's round-off never
    depends on what else its process ran."""

    __slots__ = ("perm", "fill")

    def __init__(self, perm: np.ndarray, fill: int):
        self.perm, self.fill = perm, int(fill)

    def __getstate__(self):
        return {"perm": self.perm, "fill": self.fill}

    def __setstate__(self, state):
        self.perm, self.fill = state["perm"], state["fill"]


class Pattern:
    """Index maps of one sparsity pattern (CSC, sorted indices) with a border of ``border`` rows/columns:
    the entries of K's upper triangle (``upper``, with K's own ``k_indptr``, ``k_indices``); every
    off-diagonal entry of K (``offdiag``) with the position of its mirror (``mirror``, −1 where the pattern
    has none), for the symmetry check; the border's entries (``border_at``) and their places in
    B | C | D (``border_row``, ``border_col``); spare QDLDL solvers of this pattern in ``spare``. ``compiled``:
    the same maps by ``pattern_maps.maps`` (numba)."""

    def __init__(self, A: sp.csc_matrix, border: int, compiled: bool = False):
        n = A.shape[0]
        m = n - border
        self.m, self.border = m, border
        self.spare: list = []
        self._analysis = None  # the compiled path's (ordering asked for, supernodal analysis, Order used)
        if compiled:
            from . import pattern_maps  # numba: the compiled path only

            (self.upper, self.k_indptr, self.k_indices, self.offdiag, self.mirror, self.border_at,
             self.border_row, self.border_col) = pattern_maps.maps(A.indptr, A.indices, n, border)
            return
        col = np.repeat(np.arange(n, dtype=np.int64), np.diff(A.indptr))
        row = A.indices.astype(np.int64)
        inside = (row < m) & (col < m)
        up = (row <= col) & (col < m)
        self.upper = np.flatnonzero(up)
        counts = np.bincount(col[up], minlength=m)
        self.k_indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        self.k_indices = A.indices[up].astype(np.int32)
        self.offdiag = np.flatnonzero(inside & (row != col))
        self.mirror = _mirror(A, inside, row, col, m, self.offdiag)
        self.border_at = np.flatnonzero(~inside)
        self.border_row, self.border_col = row[self.border_at], col[self.border_at]

    def analysis(self, order: Order | None = None):
        """The supernodal analysis of K (``supernodal.Symbolic``), its :class:`Order` and the index arrays of
        the compiled solves (L's Lp, Li and the permutation as uint32): in ``order`` if it is a permutation of
        these unknowns that fills within ``FILL_SLACK`` of its fill, else in AMD's (a new Order); kept for
        the last ordering asked for (one attribute, set at once: threads see one or the other)."""
        from . import supernodal  # numba: the compiled path only

        cached = self._analysis
        if cached is None or cached[0] is not order:
            sym, used = None, None
            if order is not None and _is_permutation(order.perm, self.m):
                sym = supernodal.Symbolic(self.k_indptr, self.k_indices, self.m, order.perm)
                used = order if sym.nnz <= FILL_SLACK * order.fill else None
            if used is None:
                sym = supernodal.Symbolic(self.k_indptr, self.k_indices, self.m)
                used = Order(sym.perm, sym.nnz)
            cached = self._analysis = (order, sym, used, (u32(sym.Lp), u32(sym.Li), u32(sym.perm)))
        return cached[1:]


def _is_permutation(perm, m: int) -> bool:
    """Whether ``perm`` holds each of 0 … m − 1 once (an ordering from a checkpoint is checked before the
    compiled analysis indexes with it)."""
    perm = np.asarray(perm)
    return (perm.ndim == 1 and len(perm) == m and perm.dtype.kind in "iu" and
            (m == 0 or (perm.min() >= 0 and perm.max() < m and np.all(np.bincount(perm, minlength=m) == 1))))


def _mirror(A: sp.csc_matrix, inside: np.ndarray, row: np.ndarray, col: np.ndarray, m: int,
            offdiag: np.ndarray) -> np.ndarray:
    """The position in A of the mirror (j, i) of each entry (i, j) at ``offdiag`` (−1 if none). K's entries
    (``inside``) are numbered by their positions in A and transposed (scipy's CSR → CSC, O(nnz)): where
    K's pattern is symmetric, as the Jacobian's is, the transpose's numbers in K's own order are the
    mirrors. Else by binary search of the keys."""
    at = np.flatnonzero(inside)
    k_indptr = np.concatenate([[0], np.cumsum(np.bincount(col[inside], minlength=m))])
    k_indices = A.indices[inside]
    T = sp.csr_matrix((at, k_indices, k_indptr), shape=(m, m)).tocsc()  # T[i, j] = position of (j, i)
    T.sort_indices()
    if np.array_equal(T.indptr, k_indptr) and np.array_equal(T.indices, k_indices):
        where = np.empty(len(A.indices), np.int64)
        where[at] = T.data
        return where[offdiag]
    n = A.shape[0]
    key = col * n + row  # increasing: CSC with sorted indices
    mirror = row[offdiag] * n + col[offdiag]  # the key of (j, i) for each (i, j)
    pos = np.minimum(np.searchsorted(key, mirror), len(key) - 1)
    return np.where(key[pos] == mirror, pos, -1)


def u32(a: np.ndarray) -> np.ndarray:
    """Non-negative indices as uint32 (a view of int32 ones, copied to int32 first if they are not): the
    compiled solves' index arrays (``gmres_ldl``)."""
    return np.ascontiguousarray(a, np.int32).view(np.uint32)


_EMPTY = np.zeros(0)
_PATTERNS: dict = {}
_LOCK = threading.Lock()


def pattern(A: sp.csc_matrix, border: int, compiled: bool = False) -> Pattern:
    """The cached :class:`Pattern` of A (the last ``PATTERNS_KEPT`` patterns are kept); made ``compiled`` if
    asked (the same maps)."""
    key = (A.shape[0], border, A.nnz, hash(A.indptr.tobytes()), hash(A.indices.tobytes()))
    with _LOCK:
        p = _PATTERNS.pop(key, None)
        if p is None:
            p = Pattern(A, border, compiled)
            while len(_PATTERNS) >= PATTERNS_KEPT:
                _PATTERNS.pop(next(iter(_PATTERNS)))
        _PATTERNS[key] = p  # most recent last
    return p


class BorderedLDL:
    """A x = f for A (CSC, sorted indices) symmetric but for its last ``border`` rows and columns; see the
    module docstring. Raises ``ValueError`` if A is not symmetric there or K has a zero pivot (then
    factorise otherwise). ``solve(f)`` returns x (unverified).

    ``compiled`` (the runs that load numba anyway): K factorised by supernodes (``supernodal.py``: the
    same ordering as QDLDL's, the same factors to round-off, 1.6× faster at 1 600 bubbles, 2× at 5 000), in
    ``order`` (an :class:`Order` handed on from the topology before, e.g. across a T1; None: AMD's);
    ``self.order`` is the ordering used, to hand on."""

    def __init__(self, A: sp.csc_matrix, border: int, compiled: bool = False, order=None):
        if not 0 <= border < A.shape[0] or not A.has_sorted_indices:
            raise ValueError("a border outside the matrix, or unsorted indices")
        p = pattern(A, border, compiled)
        d = A.data
        scale = float(np.abs(d).max()) if len(d) else 0.0
        if compiled:
            from . import pattern_maps

            asym = pattern_maps.asymmetry(d, p.offdiag, p.mirror)
        else:
            asym = np.abs(d[p.offdiag] - np.where(p.mirror >= 0, d[np.maximum(p.mirror, 0)], 0.0))
            asym = asym.max() if len(asym) else 0.0
        if asym > SYMMETRY_TOL * scale:
            raise ValueError("the matrix is not symmetric outside its border")
        m = p.m
        self._p, self._solver, self._arrays, self.order = p, None, None, None
        self.m = m
        self.border = border
        if compiled:
            from . import gmres_ldl, supernodal

            sym, self.order, (Lp, Li, P) = p.analysis(order)
            res = supernodal.factor(sym, d[p.upper])
            if res is None:
                raise ValueError("LDLᵀ failed: a zero or non-finite pivot")
            self._factors = (Lp, Li, res[0], 1.0 / res[1], P)  # the compiled solves' L, D⁻¹, P
            self._work = np.empty(m)
            self._ldl_solve = gmres_ldl.ldl_solve
        else:
            K = sp.csc_matrix((d[p.upper], p.k_indices, p.k_indptr), shape=(m, m))
            try:
                solver = p.spare.pop()  # atomic: never handed to two factorisations
            except IndexError:
                solver = None
            try:
                if solver is None:
                    solver = _qdldl.Solver(K, upper=True)
                else:
                    solver.update(K, upper=True)
            except Exception as exc:  # a zero pivot in the AMD order
                raise ValueError(f"LDLᵀ failed: {exc}") from None
            self._solver = solver
        if border:
            full = np.zeros((A.shape[0], border))  # the last border columns, and the last rows below
            rows = np.zeros((border, m))
            bc = p.border_col >= m
            full[p.border_row[bc], p.border_col[bc] - m] = d[p.border_at[bc]]
            rows[p.border_row[~bc] - m, p.border_col[~bc]] = d[p.border_at[~bc]]
            B, C, D = full[:m], rows, full[m:]
            W = np.column_stack([self._k_solve(np.ascontiguousarray(B[:, j])) for j in range(border)])
            S = D - C @ W
            size = np.abs(D).max() + np.abs(C).max() * np.abs(W).max() if np.all(np.isfinite(W)) else np.inf
            # (a 1×1 S, the creep runs' border, has condition number 1 unless zero, which the last test catches)
            if not (np.isfinite(size) and np.all(np.isfinite(S))) or (border > 1 and np.linalg.cond(S) > 1e12) or \
                    np.abs(S).max() <= 1e-14 * size:
                self.release()
                raise ValueError("singular border (Schur complement)")
            self._W, self._C, self._Sinv = W, C, np.linalg.inv(S)
            if border == 1:  # the creep runs' border (σ12 row, γ column): scalars and vectors
                self._w, self._c, self._s = W[:, 0].copy(), C[0].copy(), float(self._Sinv[0, 0])
        if compiled and border <= 1:
            self._arrays = self._factors + ((self._w, self._c, self._s) if border else (_EMPTY, _EMPTY, 0.0))

    def _k_solve(self, f: np.ndarray) -> np.ndarray:
        """K⁻¹ f (f of length m)."""
        if self._solver is not None:
            return self._solver.solve(f)
        out = np.empty(self.m)
        self._ldl_solve(*self._factors, _EMPTY, _EMPTY, 0.0, np.ascontiguousarray(f, float), self._work, out)
        return out

    def solve(self, f: np.ndarray) -> np.ndarray:
        """x with A x = f (unverified; f of length n)."""
        m = self.m
        z = self._k_solve(np.ascontiguousarray(f[:m]))
        if m == len(f):
            return z
        if len(f) == m + 1:
            y = self._s * (f[m] - self._c @ z)
            x = np.empty(m + 1)
            np.multiply(self._w, -y, out=x[:m])
            x[:m] += z
            x[m] = y
            return x
        y = self._Sinv @ (f[m:] - self._C @ z)
        return np.concatenate([z - self._W @ y, y])

    def arrays(self):
        """The factors for the compiled solves (``gmres_ldl``): (Lp, Li as uint32 views, Lx, 1/D, P as
        uint32, w, c, s of the border, ``gmres_ldl.ldl_solve``); None for a border wider than 1. The
        supernodal factors as made; QDLDL's copied out once, on first use (its solver may be refactorised
        for another matrix after ``release``)."""
        if self.border > 1:
            return None
        if self._arrays is None:
            L, D, P = self._solver.factors()
            L = L.tocsc()
            w, c, s = (self._w, self._c, self._s) if self.border else (_EMPTY, _EMPTY, 0.0)
            self._arrays = (u32(L.indptr), u32(L.indices), np.ascontiguousarray(L.data), 1.0 / D, u32(P), w, c, s)
        return self._arrays

    def release(self) -> None:
        """Give the QDLDL solver back to its pattern (its factorisation is not used any more)."""
        s, self._solver = getattr(self, "_solver", None), None
        if s is not None and len(self._p.spare) < SPARES_KEPT:
            self._p.spare.append(s)
