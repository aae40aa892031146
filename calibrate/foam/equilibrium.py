"""Exact equilibrium of a periodic 2D dry foam: Newton on vertex positions, pressures (and strain).

Unknowns: vertex positions x (2V), bubble pressures p (F) and, at imposed shear stress, the box strain
γ. Equations (T = 1):

* force balance at every vertex: the three unit tangents of its arcs sum to zero (Plateau, 120°);
* every bubble keeps its target area (exact arc areas);
* at imposed stress: σ12 (Eq. 5, exact arc integrals) equals the imposed σ.

The films are arcs of curvature Δp (Laplace), so these equations are the full equilibrium. Gauges:
the position of vertex 0 (translations) and the pressure of bubble 0 are fixed, which drops exactly
the redundant equations (Σ forces ≡ 0 and Σ areas ≡ cell area hold identically); pressures are
shifted to zero mean afterwards. The Jacobian is analytic and sparse (scipy SuperLU).

Safeguards: a backtracking line search on the residual norm that also refuses steps that make an arc
impossible (|Δp| L ≥ 2), an area non-positive or a film flip through zero length; when Newton stalls
far from equilibrium, a Levenberg–Marquardt fall-back (a damped, gradient-flow-like step on the vertex
block); :func:`is_stable` checks a minimum, not a saddle, from the inertia of the KKT matrix.
"""
from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from mesofoam.core.errors import ConvergenceError

from . import ldl, linsolve
from .arcs import ArcGeometry, arc_geometry, arc_valid
from .geometry import loop_signs
from .network import SHEAR_DERIVATIVE as _DS, Foam, shear_matrix
from .patch import Local, unknowns

_NO_INT, _NO_FLOAT = np.empty(0, np.int64), np.empty(0)  # triplet buffers of a residual-only evaluation


@dataclass
class SolveInfo:
    """What a solve did: iterations, final residual norms, whether the fall-back was used."""

    iterations: int
    residual: float
    force_residual: float
    area_residual: float
    stress_residual: float
    fallback_steps: int
    converged: bool
    shrinking: tuple = ()  # films below ``watch_length`` that shrank in the last step (early stop)
    roundoff: bool = False  # stopped within 1000 tol because no step reduced the residual further
    factor: object = field(default=None, repr=False, compare=False)  # the last factorisation used
    # the EquilibriumProblem solved (at the foam's topology; its Jacobian pattern is built once per topology)
    prob: object = field(default=None, repr=False, compare=False)


class EquilibriumProblem:
    """The equilibrium equations of ``foam`` at its topology (rebuilt after any topological change).

    mode: ``"strain"`` (box strain fixed at foam.box.gamma) or ``"stress"`` (σ12 = ``sigma``, γ unknown).
    compiled: residual and Jacobian by the numba kernels (``kernels.evaluate``: 3× faster at 400 bubbles,
    for long runs; importing numba and loading the kernels costs about 1 s once per process); False (the
    default): by the numpy reference (:meth:`evaluate_numpy`).
    """

    def __init__(self, foam: Foam, mode: str = "strain", sigma: float = 0.0, compiled: bool = False):
        if mode not in ("strain", "stress"):
            raise ValueError(f"mode must be 'strain' or 'stress', not {mode!r}")
        self.foam = foam
        self.mode = mode
        self.sigma = float(sigma)
        V, F = foam.n_vertices, foam.n_bubbles
        self.V, self.F = V, F
        self.n = 2 * V + F + (1 if mode == "stress" else 0)
        #: the reduced Jacobian is symmetric (the Hessian of the Lagrangian in x and p) but for its last
        #: ``border`` rows and columns: the σ12 row and the γ column at imposed stress
        self.border = 1 if mode == "stress" else 0
        self.eb = foam.edge_bubbles()
        self.loop_e, self.loop_s = loop_signs(foam)
        self.owner = foam.loop_owner()
        # start vertex of every loop entry
        s = foam.loops
        self.loop_start = np.where(s >= 0, foam.edges[self.loop_e, 0], foam.edges[self.loop_e, 1])
        prev = np.arange(len(s)) - 1
        prev[foam.ptr[:-1]] = foam.ptr[1:] - 1
        self.loop_prev = prev
        self.reduced = reduced_index(V, F, mode == "stress")  # the gauge dropped
        self.keep = self.reduced >= 0
        self.kept = np.flatnonzero(self.keep)  # the full index of every reduced unknown
        self.area = foam.box.area
        self.compiled = compiled
        self._pattern = None
        self._csc = None  # the compiled path's CSC structure (slot of every triplet, indices, indptr)
        self._template = None  # a Jacobian of that structure (:meth:`matrix`)
        self._vals = None  # and its buffer of triplet values
        self._known = None  # the Jacobian of the state last stored, if known (see :meth:`remember`)
        self._vertex_films = None

    def vertex_films(self):
        """(ptr, films): the films at vertex v are films[ptr[v]:ptr[v + 1]] (ascending; made once)."""
        if self._vertex_films is None:
            ends = self.foam.edges.ravel()
            order = np.argsort(ends, kind="stable")
            ptr = np.zeros(self.V + 1, np.int64)
            np.cumsum(np.bincount(ends, minlength=self.V), out=ptr[1:])
            self._vertex_films = ptr, order // 2
        return self._vertex_films

    # --- state <-> vector ---------------------------------------------------------------------
    def pack(self) -> np.ndarray:
        f = self.foam
        X = np.concatenate([f.pos.ravel(), f.pressure])
        if self.mode == "stress":
            X = np.append(X, f.box.gamma)
        return X

    def unpack(self, X: np.ndarray):
        V, F = self.V, self.F
        pos = X[: 2 * V].reshape(V, 2)
        p = X[2 * V: 2 * V + F]
        gamma = X[-1] if self.mode == "stress" else self.foam.box.gamma
        return pos, p, gamma

    def store(self, X: np.ndarray) -> None:
        pos, p, gamma = self.unpack(X)
        self.foam.pos = pos.copy()
        self.foam.pressure = p - p.mean()
        self.foam.box.gamma = float(gamma)

    def remember(self, J, c, geo) -> None:
        """J, the chords c and the arcs ``geo`` (as :meth:`evaluate` returns them) of the foam's state now,
        as just stored (:meth:`store`), for :meth:`jacobian_now`."""
        f = self.foam
        self._known = (f.pos.copy(), f.pressure.copy(), f.box.gamma, f.box.H0.copy(), f.shift.copy(), J, c, geo)

    def jacobian_now(self):
        """(J, chords, geo) at the foam's present state: the remembered ones while the foam is still in the
        state they were remembered at (the same positions, pressures, strain, cell and film shifts, compared
        by value: a checkpoint hands them on, ``coarsen.Linearisation``), else evaluated."""
        k, f = self._known, self.foam
        if k is not None and k[2] == f.box.gamma and np.array_equal(k[3], f.box.H0) and \
                np.array_equal(k[4], f.shift) and np.array_equal(k[0], f.pos) and np.array_equal(k[1], f.pressure):
            return k[5], k[6], k[7]
        _, J, c, geo, _ = self.evaluate(self.pack(), jacobian=True)
        return J, c, geo

    # --- evaluation -----------------------------------------------------------------------------
    def _chords(self, pos, gamma, films=None):
        """The chords of every film (or of ``films``) at the vertex positions ``pos`` and strain ``gamma``."""
        f = self.foam
        H = shear_matrix(gamma) @ f.box.H0
        edges, shift = (f.edges, f.shift) if films is None else (f.edges[films], f.shift[films])
        return pos[edges[:, 1]] + shift @ H.T - pos[edges[:, 0]]

    def evaluate(self, X: np.ndarray, jacobian: bool = False):
        """Residual vector (full, un-reduced), and the reduced sparse Jacobian if asked.

        Returns (R, J, chords, geo, areas); J is None unless ``jacobian``.
        """
        return self.evaluate_compiled(X, jacobian) if self.compiled else self.evaluate_numpy(X, jacobian)

    def evaluate_compiled(self, X: np.ndarray, jacobian: bool = False):
        """:meth:`evaluate` by ``kernels.evaluate`` (geo without ``phi`` and derivatives)."""
        from . import kernels  # numba, imported only by the compiled path

        f = self.foam
        pos, p, gamma = self.unpack(X)
        E, stress = f.n_films, self.mode == "stress"
        H0 = f.box.H0
        H = shear_matrix(gamma) @ H0
        R, c = np.empty(self.n), np.empty((E, 2))
        L, beta, length, seg = np.empty(E), np.empty(E), np.empty(E), np.empty(E)
        t_tail, t_head, areas = np.empty((E, 2)), np.empty((E, 2)), np.empty(self.F)
        index = jacobian and self._csc is None  # the first Jacobian at this topology: its triplets' indices too
        rows, cols, vals = _NO_INT, _NO_INT, _NO_FLOAT
        if jacobian:
            if self._vals is None:
                self._vals = np.empty(kernels.max_entries(E, len(f.loops), stress))
            vals = self._vals
            if index:  # (freed once the CSC structure is made from them)
                rows, cols = np.empty(len(vals), np.int64), np.empty(len(vals), np.int64)
        k = kernels.evaluate(np.ascontiguousarray(pos), p, H, _DS @ H0, self.n - 1, f.edges, f.shift, self.eb,
                             self.loop_e, self.loop_s, self.loop_start, f.ptr, f.target_area, self.sigma,
                             self.area, stress, jacobian, index, R, c, L, beta, length, seg, t_tail, t_head,
                             areas, rows, cols, vals)
        geo = ArcGeometry(L, None, beta, length, seg, t_tail, t_head)
        if not jacobian:
            return R, None, c, geo, areas
        nred = len(self.kept)
        if index:  # the pattern depends on the topology only: build it once
            self._csc = kernels.csc_pattern(rows, cols, k, self.reduced, nred)
        data = np.empty(len(self._csc[1]))
        kernels.scatter(self._csc[0], vals, k, data)
        return R, self.matrix(data), c, geo, areas

    def matrix(self, data: np.ndarray):
        """The reduced Jacobian of the compiled path's CSC structure (made by the first Jacobian at this
        topology) with the values ``data``: scipy's checks of the structure made once, on the first; the
        others share its structure (≈ 1 µs instead of 40), so none may change ``indices`` or ``indptr`` in
        place (``eliminate_zeros``, ``sum_duplicates``, ``prune`` would: nothing calls them on a Jacobian)."""
        if self._template is None:
            slot, indices, indptr = self._csc
            nred = len(indptr) - 1
            self._template = sp.csc_matrix((np.zeros(len(indices)), indices, indptr), shape=(nred, nred))
        J = object.__new__(type(self._template))
        J.__dict__.update(self._template.__dict__)
        J.data = data
        return J

    def evaluate_numpy(self, X: np.ndarray, jacobian: bool = False):
        """:meth:`evaluate` in numpy (the reference of the kernels, and the baseline)."""
        f = self.foam
        V, F = self.V, self.F
        pos, p, gamma = self.unpack(X)
        c = self._chords(pos, gamma)
        kappa = p[self.eb[:, 0]] - p[self.eb[:, 1]]
        geo = arc_geometry(c, kappa, derivatives=jacobian)
        R = np.zeros(self.n)
        Rf = np.zeros((V, 2))
        np.add.at(Rf, f.edges[:, 0], geo.t_tail)
        np.add.at(Rf, f.edges[:, 1], geo.t_head)
        R[: 2 * V] = Rf.ravel()
        # exact areas
        sc = np.where((f.loops >= 0)[:, None], c[self.loop_e], -c[self.loop_e])
        cs = np.cumsum(sc, axis=0)
        first = f.ptr[:-1]
        Xk = cs - sc - np.repeat(cs[first] - sc[first], np.diff(f.ptr), axis=0)
        cross = Xk[:, 0] * sc[:, 1] - Xk[:, 1] * sc[:, 0]
        areas = 0.5 * np.add.reduceat(cross, first) + np.add.reduceat(
            self.loop_s * geo.seg_area[self.loop_e], first
        )
        R[2 * V: 2 * V + F] = areas - f.target_area
        if self.mode == "stress":
            h = np.cos(geo.beta) * c[:, 0] * c[:, 1] / geo.L
            R[-1] = (h.sum() - self.area * self.sigma) / self.area
        if not jacobian:
            return R, None, c, geo, areas
        J = self._jacobian(c, kappa, geo, sc, Xk, gamma)
        return R, J, c, geo, areas

    def _jacobian(self, c, kappa, geo, sc, Xk, gamma):
        f = self.foam
        V, F = self.V, self.F
        E = f.n_films
        a, b = f.edges[:, 0], f.edges[:, 1]
        pl, pr = self.eb[:, 0], self.eb[:, 1]
        colp = 2 * V
        colg = 2 * V + F
        stress = self.mode == "stress"
        Dshift = f.shift @ (_DS @ f.box.H0).T  # dc/dγ, (E, 2)
        rows, cols, vals = [], [], []

        def film_block(row_idx, G):
            """Add per-film quantity rows row_idx (E, k) with gradient G (E, k, 3) over (c, κ)."""
            k = G.shape[1]
            for comp in range(2):  # x_a, x_b columns
                rows.append(row_idx)
                cols.append(np.repeat((2 * a + comp)[:, None], k, 1))
                vals.append(-G[:, :, comp])
                rows.append(row_idx)
                cols.append(np.repeat((2 * b + comp)[:, None], k, 1))
                vals.append(G[:, :, comp])
            rows.append(row_idx)
            cols.append(np.repeat((colp + pl)[:, None], k, 1))
            vals.append(G[:, :, 2])
            rows.append(row_idx)
            cols.append(np.repeat((colp + pr)[:, None], k, 1))
            vals.append(-G[:, :, 2])
            if stress:
                rows.append(row_idx)
                cols.append(np.full_like(row_idx, colg))
                vals.append(np.einsum("ekj,ej->ek", G[:, :, :2], Dshift))

        film_block(np.stack([2 * a, 2 * a + 1], 1), geo.d_t_tail)
        film_block(np.stack([2 * b, 2 * b + 1], 1), geo.d_t_head)
        # segment areas of loop entries
        le = self.loop_e
        sgn = self.loop_s
        Gs = (sgn[:, None] * geo.d_seg_area[le])[:, None, :]
        ra = (colp + self.owner)[:, None]
        la, lb = a[le], b[le]
        for comp in range(2):
            rows += [ra, ra]
            cols += [(2 * la + comp)[:, None], (2 * lb + comp)[:, None]]
            vals += [-Gs[:, :, comp], Gs[:, :, comp]]
        rows += [ra, ra]
        cols += [(colp + pl[le])[:, None], (colp + pr[le])[:, None]]
        vals += [Gs[:, :, 2], -Gs[:, :, 2]]
        if stress:
            rows.append(ra)
            cols.append(np.full_like(ra, colg))
            vals.append(np.einsum("ekj,ej->ek", Gs[:, :, :2], Dshift[le]))
        # polygon areas: dA/dx_k = ½ J(c_in + c_out), J(v) = (v_y, −v_x)
        w = 0.5 * (sc[self.loop_prev] + sc)
        sv = self.loop_start
        rows += [ra, ra]
        cols += [(2 * sv)[:, None], (2 * sv + 1)[:, None]]
        vals += [w[:, 1:2], -w[:, 0:1]]
        if stress:
            g = 0.5 * (-sc - 2 * Xk)
            dsc = sgn[:, None] * Dshift[le]
            rows.append(ra)
            cols.append(np.full_like(ra, colg))
            vals.append((g[:, 1] * dsc[:, 0] - g[:, 0] * dsc[:, 1])[:, None])
            # stress row: h = cos β cx cy / L, per film, divided by the cell area
            L = geo.L
            cx, cy = c[:, 0], c[:, 1]
            cb, sb = np.cos(geo.beta), np.sin(geo.beta)
            q = cx * cy / L
            dq = np.stack([cy / L - cx * cx * cy / L**3, cx / L - cx * cy * cy / L**3, np.zeros(E)], 1)
            cosb = np.cos(geo.beta)
            dbeta = np.stack([0.5 * kappa * cx / L / cosb, 0.5 * kappa * cy / L / cosb, 0.5 * L / cosb], 1)
            Gh = (cb[:, None] * dq - (sb * q)[:, None] * dbeta)[:, None, :] / self.area
            film_block(np.full((E, 1), colg), Gh)
        v = np.concatenate([np.asarray(x).ravel() for x in vals])
        if self._pattern is None:  # the sparsity pattern depends on the topology only: build it once
            r = np.concatenate([np.asarray(x).ravel() for x in rows])
            cidx = np.concatenate([np.asarray(x).ravel() for x in cols])
            self._pattern = _csc_pattern(self.reduced[r], self.reduced[cidx], int(self.keep.sum()))
        keep_entry, slot, indices, indptr, nred = self._pattern
        data = np.bincount(slot, weights=v[keep_entry], minlength=len(indices))
        return sp.csc_matrix((data, indices, indptr), shape=(nred, nred))

    def full_jacobian_dense(self, X: np.ndarray) -> np.ndarray:
        """Reduced Jacobian as a dense array (for checks and the stability test on small foams)."""
        return self.evaluate(X, jacobian=True)[1].toarray()

    # --- admissibility ------------------------------------------------------------------------
    def admissible(self, X: np.ndarray, c_ref: np.ndarray, R=None):
        """Whether a trial state is a valid foam: every arc exists (with 2 % to spare in curvature) and no
        chord turned by a right angle or more from ``c_ref``'s (compiled: ``kernels.admissible``)."""
        pos, p, gamma = self.unpack(X)
        if self.compiled:
            from . import kernels

            f = self.foam
            return kernels.admissible(np.ascontiguousarray(pos), p, shear_matrix(gamma) @ f.box.H0, f.edges,
                                      f.shift, self.eb, c_ref)
        c = self._chords(pos, gamma)
        kappa = p[self.eb[:, 0]] - p[self.eb[:, 1]]
        if not np.all(arc_valid(c, kappa * 1.02)):
            return False
        if np.any(np.einsum("ij,ij->i", c, c_ref) <= 0):
            return False
        return True


def _csc_pattern(rr: np.ndarray, cc: np.ndarray, n: int):
    """CSC structure of COO entries (rr, cc) of an n×n matrix, dropping negative (gauge) indices.

    Returns (kept entries mask, slot of each kept entry in ``data``, indices, indptr, n): duplicates
    share a slot, so ``data = bincount(slot, values)`` assembles the matrix without sorting again.
    """
    keep = (rr >= 0) & (cc >= 0)
    key = cc[keep] * n + rr[keep]
    uniq, slot = np.unique(key, return_inverse=True)
    indices = (uniq % n).astype(np.int32)
    indptr = np.searchsorted(uniq // n, np.arange(n + 1)).astype(np.int32)
    return keep, slot, indices, indptr, n


def _norms(prob: EquilibriumProblem, R: np.ndarray):
    V, F = prob.V, prob.F
    fr = np.abs(R[: 2 * V]).max() if V else 0.0
    ar = np.abs(R[2 * V: 2 * V + F]).max() if F else 0.0
    st = abs(R[-1]) if prob.mode == "stress" else 0.0
    return fr, ar, st


def _flipping(prob: EquilibriumProblem, X, step, c, L, watch_length, films=None) -> tuple:
    """Films shorter than ``watch_length`` that the step X + step drives through zero length, shortest
    first; of ``films`` only, if given (a patch step's: the others do not move)."""
    pos_t, _, g_t = prob.unpack(X + step)
    if films is None:
        cand = np.flatnonzero((np.einsum("ij,ij->i", prob._chords(pos_t, g_t), c) <= 0) & (L < watch_length))
    else:
        turned = np.einsum("ij,ij->i", prob._chords(pos_t, g_t, films), c[films]) <= 0
        cand = films[turned & (L[films] < watch_length)]
    return tuple(int(e) for e in cand[np.argsort(L[cand])])


#: Newton–Krylov: relative accuracy of the GMRES Newton step (an inexact Newton forcing term); at most
#: ``linsolve.KRYLOV_MAXITER`` GMRES iterations are tried before a fresh factorisation is made
KRYLOV_RTOL = 1e-6
#: the fast path's forcing term: GMRES to min(FORCING_MAX, max(KRYLOV_RTOL, FORCING × the largest residual))
#: — loose far from the equilibrium, where the quadratic error of the step is larger than the linear one,
#: and KRYLOV_RTOL near it (docs/benchmarks.md, issue #12, sixth round)
FORCING, FORCING_MAX = 0.01, 1e-2
#: the fast path's Newton steps on a T1's patch before the whole foam's (calibrate/foam/patch.py)
PATCH_STEPS = 8


def reduced_index(V: int, F: int, stress: bool) -> np.ndarray:
    """The index in the reduced system of every unknown (x, y of each of V vertices, the pressures of F
    bubbles, then γ at imposed ``stress``); −1 for the gauge: x, y of vertex 0 and the pressure (and area
    equation) of bubble 0."""
    n = 2 * V + F + (1 if stress else 0)
    keep = np.ones(n, dtype=bool)
    keep[[0, 1, 2 * V]] = False
    reduced = -np.ones(n, dtype=np.int64)
    reduced[keep] = np.arange(keep.sum())
    return reduced


def order_after_removal(order, V: int, F: int, dead_vertices, dead_bubble: int, stress: bool):
    """The LDLᵀ ordering ``order`` (an ``ldl.Order`` of the Jacobian's symmetric block, of a foam of V vertices
    and F bubbles) for the foam left when the vertices ``dead_vertices`` and the bubble ``dead_bubble`` are
    removed (a T2; the others keep their order, ``topology.t2``): the unknowns removed, or become the gauge,
    left out, the others renumbered in the same elimination order, the fill it is held to
    (``ldl.FILL_SLACK``) scaled with the unknowns. ``order`` itself if it is not of this foam's size."""
    old = reduced_index(V, F, stress)
    m = int((old >= 0).sum()) - (1 if stress else 0)  # the symmetric block: every reduced unknown but γ
    if len(order.perm) != m:
        return order
    keep_v = np.ones(V, bool)
    keep_v[list(dead_vertices)] = False
    keep_b = np.ones(F, bool)
    keep_b[dead_bubble] = False
    V2, F2 = int(keep_v.sum()), F - 1
    vmap = np.cumsum(keep_v) - 1  # the new index of every vertex that stays (of every bubble, bmap)
    bmap = np.cumsum(keep_b) - 1
    new = reduced_index(V2, F2, stress)
    full = np.flatnonzero(old >= 0)[:m]  # the unknown of each row of the block
    to = -np.ones(m, np.int64)
    vert = full < 2 * V
    v, c = full[vert] // 2, full[vert] % 2
    to[vert] = np.where(keep_v[v], new[2 * vmap[v] + c], -1)
    o = full[~vert] - 2 * V
    to[~vert] = np.where(keep_b[o], new[2 * V2 + bmap[o]], -1)
    perm = to[np.asarray(order.perm)]
    perm = perm[perm >= 0]
    return ldl.Order(perm, order.fill * len(perm) // m)


@dataclass(frozen=True)
class SolveOptions:
    """How a solve runs (see :class:`NewtonSolver`).

    tol: bound on the largest force, area (<A>) and stress residual; maxiter: iterations; penalty: weight
    of the area errors in the fall-back's merit; watch_length (sqrt<A>): stop early at collapsing films
    shorter than this (None: never); reuse_factor: Newton–Krylov with the last factorisation;
    raise_on_fail: :class:`ConvergenceError` when not converged (else only ``info.converged`` is False);
    fast: the fast Newton rules — GMRES to a forcing term that falls with the residual, Newton–Krylov steps
    that backtrack, reuse of a damped step's factorisation, and with ``compiled`` the patch steps first
    (:meth:`NewtonSolver.patch_steps`) (False, the default: the baseline's rules, GMRES to ``KRYLOV_RTOL`` and
    full Newton–Krylov steps only, else a fresh factorisation). Near an equilibrium both reach the same one,
    by other iterates: from a raw start the damped path, and so the T1s on the way and the local minimum
    reached, can differ, and so can the films a relaxation after a T1 collapses on its way (a cascade):
    relaxations of raw starts and of events keep the baseline's rules (the fast path's events with
    ``compiled`` and ``ldl``);
    compiled: the numba residual and Jacobian (``EquilibriumProblem(compiled=...)``), the compiled GMRES
    (:func:`linsolve.gmres`, the baseline's :func:`linsolve.krylov` iterates to round-off), and the Jacobian
    evaluated with the residual at a line search's full step;
    ldl: fresh factorisations by bordered LDLᵀ (``linsolve.Factor``'s ``border``: SuperLU's solution to
    round-off, about half its cost) on the default path too; the fast path always has it.
    """

    tol: float = 1e-12
    maxiter: int = 300
    penalty: float = 100.0
    watch_length: float | None = None
    reuse_factor: bool = True
    raise_on_fail: bool = True
    fast: bool = False
    compiled: bool = False
    ldl: bool = False


@dataclass
class _Trial:
    """A candidate iterate: state vector, full residual, chords, arc geometry, areas, reduced residual norm,
    and the reduced Jacobian there if it was evaluated with the residual (else None), or the patch's dense
    block of it (a patch step's, ``patch.Local``)."""

    X: np.ndarray
    R: np.ndarray
    c: np.ndarray
    geo: object
    areas: np.ndarray
    nrm: float
    J: object = None
    block: object = None


class NewtonSolver:
    """Newton on the equilibrium equations of ``prob`` from its foam's state (see :func:`solve`).

    Each iteration tries, in order: a Newton–Krylov step (:meth:`krylov_step`, GMRES preconditioned with
    the factorisation in hand), a Newton step with a fresh factorisation and backtracking
    (:meth:`newton_step`), and the projected gradient-flow fall-back (:meth:`fallback_step`). Every step
    returns ("ok", trial), ("flip", films: the step drives watched films through zero length) or ("fail",
    None). :meth:`run` stops at convergence, at the round-off floor, at collapsing films or when nothing
    lowers the residual.
    """

    def __init__(self, prob: EquilibriumProblem, options: SolveOptions, factor=None, upset=(), order=None,
                 rings: int | None = None):
        self.prob, self.opt = prob, options
        # the fast path's LDLᵀ ordering handed on from the topology before (``ldl.Order``), else the
        # ordering of the factorisation in hand
        self.order = order
        self.upset = upset  # bubbles where the start is least in equilibrium: the fast path relaxes their patch first
        self.rings = rings  # of that patch (None: ``patch.RINGS``)
        self.patch_taken = 0  # Newton steps made on that patch (patch_steps)
        # GMRES: the baseline's linsolve.krylov, or linsolve.gmres (the same iterates, cheaper)
        self.gmres = functools.partial(linsolve.gmres, compiled=options.compiled) if (options.fast or options.compiled) \
            else linsolve.krylov
        self.keep = prob.keep
        self.nx = 2 * prob.V - 2  # reduced vertex unknowns come first, then F − 1 pressures (then γ)
        self.npr = prob.F - 1
        self.X = prob.pack()
        self.R, self.J, self.c, self.geo, self.areas = prob.evaluate(self.X, jacobian=True)
        # the compiled path evaluates the Jacobian with the residual at a line search's full step, which
        # is nearly always taken: the next iteration needs it there (one evaluation instead of two), and at
        # the last iterate it is the Jacobian of the equilibrium (``EquilibriumProblem.remember``)
        self.speculate = prob.compiled
        self.nrm = np.linalg.norm(self.R[self.keep])
        self._M = None  # the merit of the state now, made when the fall-back compares with it (:meth:`merit`)
        if options.compiled and factor is not None:  # an earlier topology's factorisation, updated (a T1)
            factor = linsolve.follow(factor, self.J)
        self.reuse = factor if options.reuse_factor else None  # the GMRES preconditioner, if any
        self.factor = factor  # the last factorisation used (handed on in SolveInfo)
        self.tau = 0.1  # fall-back time step (length per unit force)
        self.fallbacks = 0
        self.shrinking: tuple = ()
        self.roundoff = False

    # --- helpers ------------------------------------------------------------------------------------
    def merit(self) -> float:
        """The fall-back's merit E + (penalty/2) Σ (A − A0)² (− A σ γ) of the state now (made once a state)."""
        if self._M is None:
            self._M = self._merit(self.geo, self.areas, self.X)
        return self._M

    def _merit(self, geo, areas, X) -> float:
        prob = self.prob
        m = geo.length.sum() + 0.5 * self.opt.penalty * np.sum((areas - prob.foam.target_area) ** 2)
        if prob.mode == "stress":
            m -= prob.area * prob.sigma * X[-1]
        return m

    def _full(self, red: np.ndarray) -> np.ndarray:
        step = np.zeros(self.prob.n)
        step[self.keep] = red
        return step

    def _jacobian(self):
        if self.J is None:
            self.J = self.prob.evaluate(self.X, jacobian=True)[1]
        return self.J

    def residual_max(self) -> float:
        return max(_norms(self.prob, self.R))

    def _flips(self, step: np.ndarray, films=None) -> tuple:
        w = self.opt.watch_length
        return () if w is None else _flipping(self.prob, self.X, step, self.c, self.geo.L, w, films)

    def line_search(self, dx, t_min: float, bound, rows=None, local=None):
        """Backtrack along dx from t = 1 down to t_min; accept when |R(t)| < bound(t) |R now|, the norms
        over ``rows`` of the full residual (None: every kept row). ``local`` (``patch.Local``): dx moves its
        patch alone, whose own evaluation gives the trials.

        Returns ("ok", trial, t), ("flip", films, None) or ("fail", None, None)."""
        step = self._full(dx)
        flips = self._flips(step, None if local is None else local.films)
        if flips:
            return "flip", flips, None
        now = self.nrm if rows is None else np.linalg.norm(self.R[rows])
        t = 1.0
        while t >= t_min:
            Xt = self.X + t * step
            if (self.prob if local is None else local).admissible(Xt, self.c):
                if local is None:
                    Rt, Jt, ct, geot, areast = self.prob.evaluate(Xt, jacobian=self.speculate and t == 1.0)
                    block = None
                else:
                    Rt, ct, geot, areast, block = local.evaluate(Xt, self.R, self.c, self.geo, self.areas)
                    Jt = None
                nt = np.linalg.norm(Rt[self.keep])
                nr = nt if rows is None else np.linalg.norm(Rt[rows])
                if np.isfinite(nr) and nr < bound(t) * now:
                    return "ok", _Trial(Xt, Rt, ct, geot, areast, nt, Jt, block), t
            t *= 0.5
        return "fail", None, None

    # --- the three steps --------------------------------------------------------------------------
    def krylov_step(self):
        """Newton step by GMRES preconditioned with the factorisation in hand, to ``KRYLOV_RTOL`` (the fast
        path: to the forcing term ``FORCING``, ``FORCING_MAX``). The baseline accepts only a full step that
        halves the residual; the fast path backtracks as :meth:`newton_step` does (the GMRES direction is
        the Newton direction to that accuracy, so a damped step needs no fresh factorisation either). Else
        ("fail", None) and the factorisation is not reused any more."""
        J = self._jacobian()
        rtol = KRYLOV_RTOL
        if self.opt.fast:  # the forcing term falls with the residual: Newton stays quadratic
            rtol = min(FORCING_MAX, max(KRYLOV_RTOL, FORCING * self.residual_max()))
        dx, _ = self.gmres(J, -self.R[self.keep], self.reuse, rtol=rtol, atol=0.01 * self.opt.tol)
        if dx is None:
            status, found = "fail", None
        elif self.opt.fast:
            status, found, _ = self.line_search(dx, 1.0 / 64, lambda t: 1 - 1e-4 * t)
        else:
            status, found, _ = self.line_search(dx, 1.0, lambda t: 0.5)
        if status == "fail":
            self.reuse = None
        return status, found

    def newton_step(self):
        """Newton step with a fresh factorisation, backtracking to 1/64 (sufficient decrease)."""
        J = self._jacobian()
        order = linsolve.order_of(self.factor, self.order)
        self.factor = None  # free the old factors first: one factorisation alive at a time
        # the fast path factorises the symmetric block by LDLᵀ (``linsolve.Factor``'s ``border``), by
        # supernodes when compiled, in the ordering handed on
        fast = self.opt.fast or self.opt.ldl
        self.factor = linsolve.factorize(J, self.prob.border if fast else None, fast and self.opt.compiled, order)
        dx = self.factor.solve(-self.R[self.keep])
        status, found, t = ("fail", None, None) if dx is None else \
            self.line_search(dx, 1.0 / 64, lambda t: 1 - 1e-4 * t)
        # a full step is reused from (Newton–Krylov), a damped one only on the fast path
        full = t == 1.0 or self.opt.fast
        self.reuse = self.factor if (status == "ok" and full and self.opt.reuse_factor) else None
        return status, found

    def fallback_step(self):
        """Projected gradient flow of the vertices at fixed pressures: the forces projected onto motions
        that keep the areas, plus the minimum-norm motion correcting the area errors; accepted when it
        lowers the merit E + (penalty/2) Σ (A − A0)² (− A σ γ) or halves the residual. Its time step
        adapts."""
        nx, npr = self.nx, self.npr
        Jr = self._jacobian().tocsr()
        B = Jr[nx:nx + npr, :nx]  # ∂A/∂x (reduced)
        r = self.R[self.keep]
        rx, ra = r[:nx], r[nx:nx + npr]
        try:
            lu = linsolve.splu((B @ B.T).tocsc())
        except RuntimeError:
            return "fail", None
        fperp = rx - B.T @ lu.solve(B @ rx)  # forces projected onto area-preserving motions
        corr = -B.T @ lu.solve(ra)  # minimum-norm motion correcting the areas
        nred = len(r)

        def move():
            red = np.zeros(nred)
            red[:nx] = self.tau * fperp + corr
            return self._full(red)

        flips = self._flips(move())
        if flips:
            return "flip", flips
        for _ in range(40):
            Xt = self.X + move()
            if self.prob.admissible(Xt, self.c):
                Rt, _, ct, geot, areast = self.prob.evaluate(Xt)
                Mt = self._merit(geot, areast, Xt)
                nt = np.linalg.norm(Rt[self.keep])
                if np.isfinite(Mt) and (Mt < self.merit() or nt < 0.5 * self.nrm):
                    self.fallbacks += 1
                    self.tau = min(2.0 * self.tau, 1.0)
                    return "ok", _Trial(Xt, Rt, ct, geot, areast, nt)
            self.tau *= 0.5
            corr *= 0.5
        return "fail", None

    def patch_steps(self, red: np.ndarray, maxit: int = PATCH_STEPS) -> int:
        """Newton steps on the patch unknowns ``red`` (reduced indices, ``patch.unknowns``) with the rest
        of the foam fixed (calibrate/foam/patch.py), each evaluated on the patch alone (``patch.Local``,
        compiled): a dense solve of the patch block, backtracking to 1/16 until the patch's residual norm
        falls (:meth:`line_search` on the patch's rows). Stops when the patch's largest residual is below a
        tenth of the rest's, when a step fails, would drive a watched film through zero or leaves one
        collapsing, or after ``maxit`` steps; a collapse is left to the whole foam's Newton to find (the
        patch's state is not an equilibrium). The whole foam's Jacobian there is the one before with the
        patch's entries replaced (``Local.jacobian``). Returns the steps taken."""
        kept = self.prob.kept
        rows = kept[red]  # the patch's rows (and unknowns) in the full vectors
        rest = np.ones(len(kept), bool)
        rest[red] = False
        rest = kept[rest]
        local = Local(self.prob, red)
        block = local.start(self.X, self._jacobian())
        k = 0
        while k < maxit:
            rp = self.R[rows]
            if np.abs(rp).max() <= 0.1 * np.abs(self.R[rest]).max() or self.residual_max() < self.opt.tol:
                break
            try:
                d = np.linalg.solve(block, -rp)
            except np.linalg.LinAlgError:
                break
            if not np.all(np.isfinite(d)):
                break
            dx = np.zeros(len(kept))
            dx[red] = d
            status, found, _ = self.line_search(dx, 1.0 / 16, lambda t: 1.0, rows, local)
            if status != "ok":  # no decrease, or the step drives a watched film through zero
                break
            block = found.block
            k += 1
            if self._accept(found):
                self.shrinking = ()
                break
        if k:  # the whole foam's Jacobian where the patch left it (the residual is the last step's)
            self.J = local.jacobian(self.X)
        return k

    # --- the iteration --------------------------------------------------------------------------------
    def _accept(self, trial: _Trial) -> bool:
        """Move to ``trial``; True if the solve must stop there (a watched film left collapsing)."""
        prob = self.prob
        L_old = self.geo.L
        self.X, self.R, self.c, self.geo, self.areas = trial.X, trial.R, trial.c, trial.geo, trial.areas
        self.J = trial.J
        self.nrm = np.linalg.norm(self.R[self.keep])
        self._M = None
        w = self.opt.watch_length
        if w is not None and self.residual_max() >= self.opt.tol:
            shrink = np.flatnonzero((self.geo.L < 0.1 * w) & (self.geo.L < L_old))
            if len(shrink):
                self.shrinking = tuple(int(e) for e in shrink[np.argsort(self.geo.L[shrink])])
                return True
        return False

    def iterate(self) -> bool:
        """One iteration; False when the solve stops (converged or not)."""
        status = "fail"
        if self.reuse is not None:
            status, found = self.krylov_step()
        if status == "fail":
            status, found = self.newton_step()
        if status == "fail" and self.residual_max() < 1e3 * self.opt.tol:
            self.roundoff = True  # Newton can no longer reduce the residual: the round-off floor
            return False
        if status == "fail":
            status, found = self.fallback_step()
        if status == "flip":
            self.shrinking = found
            return False
        if status == "fail":
            return False
        return not self._accept(found)

    def run(self) -> SolveInfo:
        """Iterate, store the state in the foam, and say what happened."""
        it = 0
        if self.opt.fast and self.prob.compiled and len(self.upset):  # (the patch's evaluation is compiled)
            red = unknowns(self.prob, self.upset, self.rings)
            self.patch_taken = self.patch_steps(red) if len(red) else 0
        for it in range(1, self.opt.maxiter + 1):
            if self.residual_max() < self.opt.tol:
                it -= 1
                break
            if not self.iterate():
                break
        fr, ar, st = _norms(self.prob, self.R)
        converged = bool(max(fr, ar, st) < self.opt.tol) or self.roundoff
        self.prob.store(self.X)
        if self.speculate and self.J is not None:
            self.prob.remember(self.J, self.c, self.geo)
        info = SolveInfo(it, float(self.nrm), float(fr), float(ar), float(st), self.fallbacks, converged,
                         self.shrinking, self.roundoff, factor=self.factor, prob=self.prob)
        if not converged and not self.shrinking and self.opt.raise_on_fail:
            raise ConvergenceError(
                f"equilibrium not reached after {it} iterations (force {fr:.2e}, area {ar:.2e}, "
                f"stress {st:.2e}; tolerance {self.opt.tol:.0e})")
        return info


def solve(foam: Foam, mode: str = "strain", sigma: float = 0.0, *, prob: EquilibriumProblem | None = None,
          factor: "linsolve.Factor | None" = None, options: SolveOptions | None = None, upset=(), order=None,
          rings: int | None = None, **kw) -> SolveInfo:
    """Relax ``foam`` in place to equilibrium at fixed topology (see the module docstring).

    Options (:class:`SolveOptions`) as ``options`` or as keywords (tol, maxiter, penalty, watch_length,
    reuse_factor, raise_on_fail). Newton steps are accepted when they reduce the residual norm
    (backtracking line search). When Newton stalls — far from equilibrium the KKT matrix is indefinite
    and its step useless — a projected gradient-flow fall-back step is taken (:meth:`NewtonSolver.fallback_step`).

    With ``reuse_factor`` the last factorisation is kept and the next Newton steps are solved by GMRES
    preconditioned with it (Newton–Krylov, :func:`linsolve.krylov`, to ``KRYLOV_RTOL``) as long as each
    full step halves the residual; a fresh factorisation is made when GMRES needs more than
    ``linsolve.KRYLOV_MAXITER`` iterations or the step falls short (a damped Newton step is not reused
    from). ``factor``, a factorised Jacobian of a nearby state of the same topology (e.g. from a
    linear-response solve), is tried first. ``upset``: bubbles where the start is least in equilibrium (a
    coarsening step's, where it is least linear, ``coarsen.Coarsening._dt``); the fast path first relaxes
    the ``rings`` rings around them (None: ``patch.RINGS``; :meth:`NewtonSolver.patch_steps`). A solve that
    watches films should not: its cascades then depend on the patch (``patch`` module).
    ``order``: the LDLᵀ ordering of the topology before (``ldl.Order``, the compiled fast path),
    for fresh factorisations when ``factor`` gives none.

    Raises :class:`ConvergenceError` if ``tol`` is not reached within ``maxiter`` (unless
    ``raise_on_fail`` is False). In large foams the round-off floor of the residual can sit above
    ``tol``: a solve that is within 1000 ``tol`` and where no Newton step lowers the residual any more
    counts as converged, with ``info.roundoff`` set.

    With ``watch_length`` set, the solve stops early (not converged, no error) when a step — Newton's
    or the fall-back's — would drive a film shorter than ``watch_length`` through zero length, or when
    an accepted step leaves a film below a tenth of it and still shrinking: such films collapse and
    need a T1. ``info.shrinking`` lists them, shortest first.
    """
    options = SolveOptions(**kw) if options is None else dataclasses.replace(options, **kw)
    prob = EquilibriumProblem(foam, mode, sigma, options.compiled) if prob is None else prob
    return NewtonSolver(prob, options, factor, upset, order, rings).run()


def shear_modulus(foam: Foam, compiled: bool = False) -> float:
    """Exact small-strain shear modulus G = dσ12/dγ of an equilibrium foam (units T/sqrt<A>).

    Linear response at fixed areas: with the stress-mode Jacobian [[J, b], [cᵀ, d]] (J the fixed-strain
    block, b = ∂R/∂γ, cᵀ = ∂σ12/∂(x, p), d = ∂σ12/∂γ), G = d − cᵀ J⁻¹ b. No finite differences.
    """
    prob = EquilibriumProblem(foam, "stress", 0.0, compiled)
    Js = prob.evaluate(prob.pack(), jacobian=True)[1].tocsc()
    n = Js.shape[0] - 1
    J = Js[:n, :n]
    b = Js[:n, n].toarray().ravel()
    c = Js[n, :n].toarray().ravel()
    d = Js[n, n]
    x = linsolve.solve(J.tocsc(), b)
    if x is None:
        raise ConvergenceError("singular equilibrium Jacobian in the shear modulus")
    return float(d - c @ x)


#: largest reduced system for which the dense inertia check runs (about 300 bubbles)
INERTIA_MAX_UNKNOWNS = 1500


def kkt_inertia(foam: Foam) -> tuple[int, int, int]:
    """(negative, zero, positive) eigenvalue counts of −J, the reduced fixed-strain KKT matrix.

    At a constrained minimum −J has exactly F − 1 negative eigenvalues (one per independent area
    constraint) and no zero one; a saddle has more negatives. By Sylvester's law of inertia the counts
    are read off the block-diagonal factor of a dense Bunch–Kaufman LDLᵀ (``scipy.linalg.ldl``), so only
    for systems up to ``INERTIA_MAX_UNKNOWNS`` unknowns.
    """
    import scipy.linalg as sl

    prob = EquilibriumProblem(foam, "strain")
    n = int(prob.keep.sum())
    if n > INERTIA_MAX_UNKNOWNS:
        raise ValueError(f"inertia check is dense: {n} unknowns, at most {INERTIA_MAX_UNKNOWNS} allowed")
    A = -prob.evaluate(prob.pack(), jacobian=True)[1].toarray()
    _, d, _ = sl.ldl(A)
    ev = []
    i = 0
    sub = np.diag(d, -1)
    while i < n:
        if i + 1 < n and sub[i] != 0.0:
            ev.extend(np.linalg.eigvalsh(d[i:i + 2, i:i + 2]))
            i += 2
        else:
            ev.append(d[i, i])
            i += 1
    ev = np.asarray(ev)
    zero = np.abs(ev) <= 1e-12 * np.abs(A).max()
    return int(((ev < 0) & ~zero).sum()), int(zero.sum()), int(((ev > 0) & ~zero).sum())


def is_stable(foam: Foam) -> bool:
    """True if the equilibrium is a minimum at fixed areas (not a saddle): see :func:`kkt_inertia`."""
    neg, zero, _ = kkt_inertia(foam)
    return neg == foam.n_bubbles - 1 and zero == 0
