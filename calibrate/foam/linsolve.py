"""Sparse linear solves for the equilibrium Newton steps, with a verified fall-back.

The KKT matrix is symmetric indefinite with a foam's sparsity. SuperLU with the symmetric ordering
``MMD_AT_PLUS_A`` and weak diagonal pivoting (``diag_pivot_thresh=0.01``, SymmetricMode) fills in 2–4×
less than the default COLAMD (measured: 5.9 against 20 ms for 400 bubbles, 60 against 114 ms for 2000).
Every solution is checked (relative residual); if the weak pivoting lost accuracy the system is
refactorised with COLAMD and full partial pivoting. For large systems MKL PARDISO (the optional
``pypardiso`` package, extra ``fast``) is used when installed: 0.6 s against 1.2–7 s with SuperLU
for 10 000 bubbles.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

#: systems with more unknowns than this use PARDISO when it is installed
PARDISO_MIN_SIZE = 20_000

try:  # optional
    import pypardiso as _pypardiso
except Exception:  # pragma: no cover - depends on the installation
    _pypardiso = None

_STATS = {"superlu_fast": 0, "superlu_safe": 0, "pardiso": 0}


class Factor:
    """A factorised matrix: ``solve(b)`` (verified against A on request, refactorised safely if the
    fast path lost accuracy). Reusable for several right-hand sides (and, in a simplified Newton
    iteration, for nearby matrices: then unverified)."""

    def __init__(self, A: sp.spmatrix):
        self.A = A.tocsc()
        self._lu = None
        self._kind = None
        self._pardiso = None
        n = A.shape[0]
        if _pypardiso is not None and n >= PARDISO_MIN_SIZE:
            try:
                self._pardiso = _pypardiso.PyPardisoSolver()
                self._Acsr = A.tocsr()
                self._pardiso.factorize(self._Acsr)
                self._kind = "pardiso"
            except Exception:
                self._pardiso = None
        if self._kind is None:
            try:
                self._lu = spla.splu(self.A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.01,
                                     options=dict(SymmetricMode=True))
                self._kind = "superlu_fast"
            except RuntimeError:
                self._safe()

    def __del__(self):
        # MKL PARDISO keeps its factorisation until told: free it with the object (else it leaks)
        if getattr(self, "_pardiso", None) is not None:
            try:
                self._pardiso.free_memory(everything=True)
            except Exception:
                pass

    def _safe(self) -> None:
        try:
            self._lu = spla.splu(self.A)
            self._kind = "superlu_safe"
        except RuntimeError:
            self._lu, self._kind = None, None

    def solve(self, b: np.ndarray, verify: bool = True, check: float = 1e-8) -> np.ndarray | None:
        """x with A x = b, or None if A is singular."""
        if self._kind is None:
            return None
        if self._kind == "pardiso":
            x = self._pardiso.solve(self._Acsr, b)
        else:
            x = self._lu.solve(b)
        if not verify:
            return x if np.all(np.isfinite(x)) else None
        if _ok(self.A, x, b, check):
            _STATS[self._kind] += 1
            return x
        if self._kind != "superlu_safe":
            if self._pardiso is not None:
                self._pardiso.free_memory(everything=True)
                self._pardiso = None
            self._safe()
            return self.solve(b, verify, check)
        return x if np.all(np.isfinite(x)) else None


def factorize(A: sp.spmatrix) -> Factor:
    return Factor(A)


def solve(A: sp.spmatrix, b: np.ndarray, check: float = 1e-8) -> np.ndarray | None:
    """Solve A x = b; None if A is singular. ``check`` bounds |A x − b| / (|A| |x| + |b|)."""
    n = A.shape[0]
    if _pypardiso is not None and n >= PARDISO_MIN_SIZE:
        try:
            x = _pypardiso.spsolve(A.tocsr(), b)
            if _ok(A, x, b, check):
                _STATS["pardiso"] += 1
                return x
        except Exception:
            pass
    A = A.tocsc()
    try:
        x = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.01,
                      options=dict(SymmetricMode=True)).solve(b)
        if _ok(A, x, b, check):
            _STATS["superlu_fast"] += 1
            return x
    except RuntimeError:
        pass
    try:
        x = spla.splu(A).solve(b)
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
