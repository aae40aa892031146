"""Sparse linear solves for the equilibrium Newton steps, with a verified fall-back.

The KKT matrix is symmetric indefinite with a foam's sparsity. SuperLU with the symmetric ordering
``MMD_AT_PLUS_A`` and weak diagonal pivoting (``diag_pivot_thresh=0.01``, SymmetricMode) fills in 2–4×
less than the default COLAMD (measured: 5.9 against 20 ms for 400 bubbles, 60 against 114 ms for 2000).
Every solution is checked (relative residual); if the weak pivoting lost accuracy the system is
refactorised with COLAMD and full partial pivoting. For large systems (above ``PARDISO_MIN_SIZE``) MKL
PARDISO (the optional ``pypardiso`` package, extra ``fast``) is used when installed: one factorisation
0.4 s against 1.2 s with SuperLU for 10 000 bubbles. Above ``COLAMD_MIN_SIZE`` unknowns SuperLU orders with COLAMD instead, whose
factorisation is faster there (10 000 bubbles: 1.2 s against 3.2 s, the same fill within 5 %).

The creep runs' solver (``SolveOptions.fast``) knows more: the Jacobian is symmetric but for its stress
row and strain column, so it is factorised by LDLᵀ with that border eliminated (:mod:`ldl`, QDLDL; its
costs there), SuperLU where that fails (``Factor(A, border)``).

Factorisations are the cost of a solve, and consecutive Newton iterates and coarsening steps have nearby
Jacobians: :func:`krylov` solves with GMRES preconditioned by an earlier factorisation (Newton–Krylov,
used by ``equilibrium.solve`` and ``coarsen.linear_response``). :func:`follow` carries a factorisation
across a change of topology that keeps the unknowns (a T1) by an exact low-rank correction on the rows and
columns that changed (:class:`LowRankFactor`, the Woodbury identity).
"""
from __future__ import annotations

import math
import os

import numpy as np
import scipy.sparse as sp

from .ldl import BorderedLDL, u32

#: systems with more unknowns than this use PARDISO when it is installed. With Newton–Krylov most solves
#: are triangular solves, where SuperLU is quicker: a 5 000-bubble creep run (25 000 unknowns, 30 T1s)
#: took 78 s with SuperLU against 137 s with PARDISO, a 10 000-bubble one 269 s against 212 s
PARDISO_MIN_SIZE = 35_000
#: SuperLU orders systems with more unknowns than this with COLAMD (below: MMD on AᵀA + A)
COLAMD_MIN_SIZE = 30_000


def splu(A: sp.csc_matrix, **options):
    """SuperLU of A (``scipy.sparse.linalg.splu``). scipy.sparse.linalg is imported here, at the first
    SuperLU factorisation, not with this module: with scipy.linalg it is ≈ 50 ms of a command's start,
    and the equilibrium solves factorise by LDLᵀ unless that fails (tests/test_startup.py)."""
    from scipy.sparse.linalg import splu as _splu

    return _splu(A, **options)


def _order(n: int) -> str:
    return "COLAMD" if n > COLAMD_MIN_SIZE else "MMD_AT_PLUS_A"

try:  # optional; MESOFOAM_NO_PARDISO=1 runs without it (benchmarks of the default install)
    import pypardiso as _pypardiso
    if os.environ.get("MESOFOAM_NO_PARDISO") == "1":
        _pypardiso = None
except Exception:  # pragma: no cover - depends on the installation
    _pypardiso = None

#: Newton–Krylov on (see :func:`krylov`); False: every Newton step and linear response factorises afresh
#: (the baseline of benchmarks/bench_creep.py)
KRYLOV = True
#: GMRES iterations tried before factorising afresh. Measured (5 000 bubbles, PARDISO, 8 T1s: 58.5 / 52.7 /
#: 48.9 / 51.4 s for 8 / 16 / 30 / 50; 2 000 bubbles, SuperLU: 14.9 s at 24, 14.7 s at 50): 30 for both.
#: A constant, not a timing, so runs stay reproducible.
KRYLOV_MAXITER = 30

def _pardiso_solver():
    """A new PyPardisoSolver. pypardiso looks for the MKL library on every construction (a recursive glob
    over the environment: 0.2 s, more than a factorisation of 5 000 bubbles); the path found by the first
    one is handed to the later ones. (MKL's threads: ``MKL_NUM_THREADS``, 1 unless set, see the package.)"""
    s = _pypardiso.PyPardisoSolver()
    os.environ.setdefault("PYPARDISO_MKL_RT", s.libmkl._name)
    return s

#: GMRES on a failed LDLᵀ solve before refactorising by SuperLU (:meth:`Factor.solve`): relative residual
#: sought and iterations allowed
RESCUE_RTOL = 1e-12
RESCUE_MAXITER = 10

_STATS = {"ldl": 0, "ldl_gmres": 0, "superlu_fast": 0, "superlu_safe": 0, "pardiso": 0}


class Factor:
    """A factorised matrix: ``solve(b)`` (verified against A on request, refactorised safely if the
    fast path lost accuracy). Reusable for several right-hand sides (and, in a simplified Newton
    iteration, for nearby matrices: then unverified).

    ``border``: A is symmetric but for its last ``border`` rows and columns (the equilibrium Jacobian:
    ``EquilibriumProblem.border``); then it is factorised as :class:`ldl.BorderedLDL` (see there),
    SuperLU where that fails. None: a general matrix (SuperLU, or PARDISO above ``PARDISO_MIN_SIZE``),
    the baseline's path. ``compiled``, ``order``: the LDLᵀ by supernodes, in an ordering handed on
    (``ldl.BorderedLDL``; ``self.order`` the one used, None for SuperLU)."""

    def __init__(self, A: sp.spmatrix, border: int | None = None, compiled: bool = False, order=None):
        self.A = A.tocsc()
        self.border = border
        self.compiled = compiled
        self.order = None  # the LDLᵀ's ordering (compiled), to hand on to the next topology's
        self._lu = None
        self._kind = None
        self._pardiso = None
        self._ldl = None
        n = A.shape[0]
        if border is not None:
            if not self.A.has_sorted_indices:
                self.A = self.A.sorted_indices()  # a copy: the caller's matrix is left as it is
            try:
                self._ldl = BorderedLDL(self.A, border, compiled, order)
                self._kind = "ldl"
                self.order = self._ldl.order
            except ValueError:
                self._ldl = None
        if self._kind is None and _pypardiso is not None and n >= PARDISO_MIN_SIZE:
            try:
                self._pardiso = _pardiso_solver()
                self._Acsr = A.tocsr()
                self._pardiso.factorize(self._Acsr)
                self._kind = "pardiso"
            except Exception:
                self._pardiso = None
        if self._kind is None:
            try:
                self._lu = splu(self.A, permc_spec=_order(n), diag_pivot_thresh=0.01,
                                options=dict(SymmetricMode=True))
                self._kind = "superlu_fast"
            except RuntimeError:
                self._safe()

    def __getstate__(self):
        """Pickled as its matrix, kind and ordering: factorised again the same way on loading
        (deterministically the same factors, also after a fall-back)."""
        return {"A": self.A, "border": self.border, "kind": self._kind, "compiled": self.compiled,
                "order": self.order}

    def __setstate__(self, state):
        kind = state.get("kind")
        self.__init__(state["A"], state.get("border") if kind in (None, "ldl") else None,
                      state.get("compiled", False), state.get("order"))
        self.border = state.get("border")
        if kind == "superlu_safe" and self._kind != kind:
            self._lu = None
            self._safe()

    def __del__(self):
        if getattr(self, "_ldl", None) is not None:  # its solver back to its pattern's spares
            self._ldl.release()
        # MKL PARDISO keeps its factorisation until told: free it with the object (else it leaks)
        if getattr(self, "_pardiso", None) is not None:
            try:
                self._pardiso.free_memory(everything=True)
            except Exception:
                pass

    def _safe(self) -> None:
        try:
            self._lu = splu(self.A)
            self._kind = "superlu_safe"
        except RuntimeError:
            self._lu, self._kind = None, None

    def ldl_arrays(self):
        """The LDLᵀ factors as arrays for the compiled GMRES (``ldl.BorderedLDL.arrays``), or None if this
        factorisation is not an LDLᵀ one."""
        return self._ldl.arrays() if self._kind == "ldl" else None

    def unverified(self):
        """The fastest x = A⁻¹ b, unverified and not checked for finiteness (GMRES's preconditioner): the
        LDLᵀ solve itself, else :meth:`solve` with ``verify=False`` (None if singular)."""
        if self._kind == "ldl":
            return self._ldl.solve
        return lambda b: self.solve(b, verify=False)

    def solve(self, b: np.ndarray, verify: bool = True, check: float = 1e-8) -> np.ndarray | None:
        """x with A x = b, or None if A is singular."""
        if self._kind is None:
            return None
        if self._kind == "pardiso":
            x = self._pardiso.solve(self._Acsr, b)
        elif self._kind == "ldl":
            x = self._ldl.solve(b)
            if verify and np.all(np.isfinite(x)):  # one step of iterative refinement (no pivoting)
                x = x + self._ldl.solve(b - self.A @ x)
        else:
            x = self._lu.solve(b)
        if not verify:
            return x if np.all(np.isfinite(x)) else None
        if _ok(self.A, x, b, check):
            _STATS[self._kind] += 1
            return x
        if self._kind == "ldl" and np.all(np.isfinite(x)):
            # LDLᵀ does not pivot: a small pivot spoils the solution along a few directions, which GMRES
            # preconditioned with the same factors recovers in a few iterations (the 400-bubble Evolver
            # foam's raw state: residual 45 after the solve, 0.1 after refinement, 1e-14 in 3 GMRES steps)
            y, _ = gmres(self.A, b, self, rtol=RESCUE_RTOL, maxiter=RESCUE_MAXITER)
            if y is not None and _ok(self.A, y, b, check):
                _STATS["ldl_gmres"] += 1
                return y
        if self._kind == "ldl":
            self._ldl.release()
            self._ldl = None
        if self._kind != "superlu_safe":
            if self._pardiso is not None:
                self._pardiso.free_memory(everything=True)
                self._pardiso = None
            self._safe()
            return self.solve(b, verify, check)
        return x if np.all(np.isfinite(x)) else None


def order_of(factor, default=None):
    """The LDLᵀ ordering ``factor`` was made in (``Factor.order``: an ``ldl.Order``, to hand on), else
    ``default`` (no factor, a SuperLU one, a low-rank update)."""
    return getattr(factor, "order", None) or default


def factorize(A: sp.spmatrix, border: int | None = None, compiled: bool = False, order=None) -> Factor:
    """A :class:`Factor` of A (``border``, ``compiled``, ``order``: see there)."""
    return Factor(A, border, compiled, order)


#: largest rank of the correction :func:`follow` puts on a factorisation (beyond it: factorise afresh).
#: A T1 changes the rows and columns of its 4 vertices, 4 bubbles and γ (rank ≤ 2 × 13): about 3 T1s
LOWRANK_MAX = 96


def _pattern_changed(A: sp.csc_matrix, B: sp.csc_matrix) -> np.ndarray:
    """Indices i whose row or column has a different sparsity pattern in A and B (same shape)."""
    a = sp.csc_matrix((np.ones(A.nnz), A.indices, A.indptr), shape=A.shape)
    b = sp.csc_matrix((np.ones(B.nnz), B.indices, B.indptr), shape=B.shape)
    d = (a - b).tocoo()
    hit = d.data != 0
    return np.unique(np.concatenate([d.row[hit], d.col[hit]])).astype(np.int64)


class LowRankFactor:
    """The exact inverse of P = J_a + D_S by the Woodbury identity, with ``base`` the factorisation of J_a
    (a :class:`Factor`), D = J − J_a and D_S its rows and columns S (D elsewhere ignored): P equals J on
    those rows and columns and J_a on the rest. Written D_S = U Vᵀ with U = [E_S, D[T, S]] (T the other
    indices), Vᵀ = [D[S, :]; E_Sᵀ] (rank k ≤ 2|S|): P⁻¹ = F⁻¹ − F⁻¹U (I + Vᵀ F⁻¹ U)⁻¹ Vᵀ F⁻¹, so forming it
    costs k solves with F and a dense k×k LU, and each :meth:`solve` one solve with F and O(n k).

    Made by :func:`follow` when the topology changed but not the number of unknowns (a T1): J_a is the
    anchor's Jacobian at the old topology, S the rows and columns whose pattern changed. ``A`` is P (what
    GMRES is preconditioned with), ``rank`` is k."""

    def __init__(self, base: Factor, J: sp.spmatrix, S: np.ndarray):
        import scipy.linalg as sl

        self.base = base
        J = J.tocsc()
        n = J.shape[0]
        S = np.asarray(S, dtype=np.int64)
        self.S = S
        D = (J - base.A).tocsr()
        DS_rows = D[S, :]  # |S| × n
        inS = np.zeros(n, bool)
        inS[S] = True
        Dc = D.tocsc()[:, S].tocoo()  # n × |S|, rows outside S only
        keep = ~inS[Dc.row]
        DcT = sp.csc_matrix((Dc.data[keep], (Dc.row[keep], Dc.col[keep])), shape=(n, len(S)))
        m = len(S)
        U = np.zeros((n, 2 * m))
        U[S, np.arange(m)] = 1.0
        U[:, m:] = DcT.toarray()
        self._Vt_rows = DS_rows.tocsr()  # the first m rows of Vᵀ (sparse); the last m are E_Sᵀ
        W = np.empty((2 * m, n))
        for j in range(2 * m):
            w = base.solve(U[:, j], verify=False)
            if w is None:
                raise np.linalg.LinAlgError("singular anchor in the low-rank update")
            W[j] = w
        self._W = W  # (F⁻¹ U)ᵀ, k × n
        C = np.eye(2 * m) + self._vt(W.T)
        self._C = sl.lu_factor(C)
        # P itself (so GMRES and the shape checks see the matrix it preconditions with)
        E = sp.csc_matrix((np.ones(m), (S, np.arange(m))), shape=(n, m))
        self.A = (base.A + E @ DS_rows.tocsc() + DcT @ E.T).tocsc()
        self.rank = 2 * m
        self.J = J  # the matrix it was made for (its pattern keeps J's explicit zeros, P's does not)
        self.pattern = (J.indptr, J.indices)

    def _vt(self, Z: np.ndarray) -> np.ndarray:
        """Vᵀ Z for Z (n,) or (n, c)."""
        return np.concatenate([self._Vt_rows @ Z, Z[self.S]])

    def __getstate__(self):
        """Pickled as its base factorisation, J and S: rebuilt the same on loading."""
        return {"base": self.base, "J": self.J, "S": self.S}

    def __setstate__(self, state):
        self.__init__(state["base"], state["J"], state["S"])

    def unverified(self):
        """x = P⁻¹ b unverified (GMRES's preconditioner), as :meth:`Factor.unverified`."""
        return self.solve

    def solve(self, b: np.ndarray, verify: bool = False, check: float = 1e-8) -> np.ndarray | None:
        """x = P⁻¹ b (Woodbury); ``verify``: checked against P as :meth:`Factor.solve` does."""
        import scipy.linalg as sl

        z = self.base.solve(b, verify=False)
        if z is None:
            return None
        x = z - sl.lu_solve(self._C, self._vt(z)) @ self._W
        if not np.all(np.isfinite(x)):
            return None
        if verify and not _ok(self.A, x, b, check):
            return None
        return x


def follow(factor, J: sp.spmatrix):
    """A preconditioner for J from ``factor`` (a :class:`Factor` or :class:`LowRankFactor`) of an earlier
    Jacobian with the same unknowns: ``factor`` itself if the sparsity pattern is the same, else a
    :class:`LowRankFactor` on its base that is exact on the rows and columns whose pattern changed (the
    topology changed there, e.g. a T1); None if the shapes differ, the base is singular or the rank would
    exceed ``LOWRANK_MAX`` (then factorise J)."""
    if factor is None or factor.A.shape != J.shape:
        return None
    J = J.tocsc()
    indptr, indices = factor.pattern if isinstance(factor, LowRankFactor) else (factor.A.indptr, factor.A.indices)
    if len(indices) == J.nnz and np.array_equal(indptr, J.indptr) and np.array_equal(indices, J.indices):
        return factor
    base = factor.base if isinstance(factor, LowRankFactor) else factor
    S = _pattern_changed(base.A, J)
    if 2 * len(S) > LOWRANK_MAX:
        return None
    if len(S) == 0:
        return base
    try:
        return LowRankFactor(base, J, S)
    except np.linalg.LinAlgError:
        return None


def solve(A: sp.spmatrix, b: np.ndarray, check: float = 1e-8) -> np.ndarray | None:
    """Solve A x = b; None if A is singular. ``check`` bounds |A x − b| / (|A| |x| + |b|)."""
    n = A.shape[0]
    if _pypardiso is not None and n >= PARDISO_MIN_SIZE:
        try:
            s = _pardiso_solver()
            try:
                x = s.solve(A.tocsr(), b)
            finally:
                s.free_memory(everything=True)
            if _ok(A, x, b, check):
                _STATS["pardiso"] += 1
                return x
        except Exception:
            pass
    A = A.tocsc()
    try:
        x = splu(A, permc_spec=_order(n), diag_pivot_thresh=0.01,
                 options=dict(SymmetricMode=True)).solve(b)
        if _ok(A, x, b, check):
            _STATS["superlu_fast"] += 1
            return x
    except RuntimeError:
        pass
    try:
        x = splu(A).solve(b)
    except RuntimeError:
        return None
    _STATS["superlu_safe"] += 1
    return x


def _ok(A, x, b, check) -> bool:
    if not np.all(np.isfinite(x)):
        return False
    r = np.abs(A @ x - b).max()
    scale = abs(A).max() * np.abs(x).max() + np.abs(b).max()
    return r <= check * max(scale, 1e-300)


def stats() -> dict:
    """How many solves each path took (for benchmarks)."""
    return dict(_STATS)


def krylov(A: sp.spmatrix, b: np.ndarray, factor: Factor, rtol: float = 1e-6, atol: float = 0.0,
           maxiter: int = KRYLOV_MAXITER) -> tuple[np.ndarray | None, int]:
    """x with |A x − b| ≤ rtol |b| + atol by GMRES right-preconditioned with ``factor``, the factorisation
    of a nearby matrix of the same structure (an earlier Newton iterate, or the state before a small
    step): each iteration costs one triangular solve and one product with A instead of a factorisation.

    Returns (x, iterations), or (None, iterations) if not converged within ``maxiter`` (then factorise
    A). Deterministic (modified Gram–Schmidt, no restarts).
    """
    if not KRYLOV:
        return None, 0
    bn = float(np.linalg.norm(b))
    if bn == 0.0:
        return np.zeros_like(b), 0
    goal = rtol * bn + atol
    Q = [b / bn]
    Z = []
    H = np.zeros((maxiter + 1, maxiter))
    for k in range(maxiter):
        z = factor.solve(Q[k], verify=False)
        if z is None:
            return None, k
        Z.append(z)
        w = A @ z
        for i in range(k + 1):  # modified Gram–Schmidt
            H[i, k] = w @ Q[i]
            w = w - H[i, k] * Q[i]
        H[k + 1, k] = np.linalg.norm(w)
        e1 = np.zeros(k + 2)
        e1[0] = bn
        y = np.linalg.lstsq(H[:k + 2, :k + 1], e1, rcond=None)[0]
        est = np.linalg.norm(H[:k + 2, :k + 1] @ y - e1)
        if est <= goal or H[k + 1, k] <= 1e-14 * bn:
            x = np.column_stack(Z) @ y
            if np.all(np.isfinite(x)) and np.linalg.norm(A @ x - b) <= 2 * goal:
                return x, k + 1
            return None, k + 1
        Q.append(w / H[k + 1, k])
    return None, maxiter


def gmres(A: sp.spmatrix, b: np.ndarray, factor: Factor, rtol: float = 1e-6, atol: float = 0.0,
          maxiter: int = KRYLOV_MAXITER, compiled: bool = False) -> tuple[np.ndarray | None, int]:
    """x with |A x − b| ≤ rtol |b| + atol by GMRES right-preconditioned with ``factor`` (as :func:`krylov`,
    whose numbers it gives to round-off): Arnoldi by classical Gram–Schmidt twice
    on a preallocated basis (matrix products), the least squares by Givens rotations updated each
    iteration (on Python floats), so an iteration costs one triangular solve (``factor.unverified``),
    one product with A and O(k n) flops. ``compiled`` (the runs that load numba anyway), with an LDLᵀ
    ``factor`` and A in CSC: all of it in one compiled call (:mod:`gmres_ldl`: the same iterates, 1.3–1.5×
    faster at 400 bubbles). Returns (x, iterations) or (None, iterations) if not converged or not
    finite. Deterministic."""
    if not KRYLOV:
        return None, 0
    n = len(b)
    bn = float(np.linalg.norm(b))
    if bn == 0.0:
        return np.zeros_like(b), 0
    goal = rtol * bn + atol
    arrays = factor.ldl_arrays() if (compiled and isinstance(factor, Factor) and sp.isspmatrix_csc(A)
                                     and A.shape == factor.A.shape == (n, n)) else None
    if arrays is not None:
        from . import gmres_ldl  # numba: only the fast path gets here

        x = np.empty(n)
        k = gmres_ldl.gmres(u32(A.indptr), u32(A.indices), np.ascontiguousarray(A.data, float),
                            np.ascontiguousarray(b, float), *arrays, float(goal), int(maxiter), x)
        return (x, k) if k > 0 else (None, -k)
    apply = factor.unverified()
    Q = np.empty((maxiter + 1, n))
    Z = np.empty((maxiter, n))
    R = np.zeros((maxiter, maxiter))  # the rotated Hessenberg matrix (upper triangular)
    cs, sn = [0.0] * maxiter, [0.0] * maxiter
    g = [0.0] * (maxiter + 1)
    g[0] = bn
    np.multiply(b, 1.0 / bn, out=Q[0])
    k = 0
    converged = False
    while k < maxiter:
        z = apply(Q[k])
        if z is None:
            return None, k
        Z[k] = z
        w = A @ z
        Qk = Q[:k + 1]
        h = Qk @ w
        v = w - h @ Qk
        h2 = Qk @ v
        v -= h2 @ Qk
        h += h2
        hn = math.sqrt(float(v @ v))
        if not math.isfinite(hn):  # a non-finite preconditioned vector
            return None, k + 1
        h = h.tolist()
        for i in range(k):  # the earlier rotations
            h[i], h[i + 1] = cs[i] * h[i] + sn[i] * h[i + 1], -sn[i] * h[i] + cs[i] * h[i + 1]
        r = math.hypot(h[k], hn)
        cs[k], sn[k] = (1.0, 0.0) if r == 0.0 else (h[k] / r, hn / r)
        h[k] = r
        R[:k + 1, k] = h
        g[k + 1] = -sn[k] * g[k]
        g[k] = cs[k] * g[k]
        k += 1
        if abs(g[k]) <= goal or hn <= 1e-14 * bn:
            converged = True
            break
        np.multiply(v, 1.0 / hn, out=Q[k])
    if not converged:
        return None, k
    y = np.linalg.solve(R[:k, :k], np.array(g[:k]))
    x = y @ Z[:k]
    if np.all(np.isfinite(x)) and np.linalg.norm(A @ x - b) <= 2 * goal:
        return x, k
    return None, k
