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

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from mesofoam.core.errors import ConvergenceError

from . import linsolve
from .arcs import arc_geometry, arc_valid
from .geometry import loop_signs
from .network import Foam, shear_matrix, signed_chords

_DS = np.array([[0.0, 0.0], [1.0, 0.0]])  # dS/dγ for S(γ) = [[1, 0], [γ, 1]]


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


class EquilibriumProblem:
    """The equilibrium equations of ``foam`` at its topology (rebuilt after any topological change).

    mode: ``"strain"`` (box strain fixed at foam.box.gamma) or ``"stress"`` (σ12 = ``sigma``, γ unknown).
    """

    def __init__(self, foam: Foam, mode: str = "strain", sigma: float = 0.0):
        if mode not in ("strain", "stress"):
            raise ValueError(f"mode must be 'strain' or 'stress', not {mode!r}")
        self.foam = foam
        self.mode = mode
        self.sigma = float(sigma)
        V, F = foam.n_vertices, foam.n_bubbles
        self.V, self.F = V, F
        self.n = 2 * V + F + (1 if mode == "stress" else 0)
        self.eb = foam.edge_bubbles()
        self.loop_e, self.loop_s = loop_signs(foam)
        self.owner = foam.loop_owner()
        # start vertex of every loop entry
        s = foam.loops
        self.loop_start = np.where(s >= 0, foam.edges[self.loop_e, 0], foam.edges[self.loop_e, 1])
        prev = np.arange(len(s)) - 1
        prev[foam.ptr[:-1]] = foam.ptr[1:] - 1
        self.loop_prev = prev
        # gauge: drop x, y of vertex 0 and the pressure / area equation of bubble 0
        keep = np.ones(self.n, dtype=bool)
        keep[[0, 1, 2 * V]] = False
        self.keep = keep
        self.reduced = -np.ones(self.n, dtype=np.int64)
        self.reduced[keep] = np.arange(keep.sum())
        self.area = foam.box.area
        self._pattern = None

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

    # --- evaluation -----------------------------------------------------------------------------
    def _chords(self, pos, gamma):
        f = self.foam
        H = shear_matrix(gamma) @ f.box.H0
        return pos[f.edges[:, 1]] + f.shift @ H.T - pos[f.edges[:, 0]]

    def evaluate(self, X: np.ndarray, jacobian: bool = False):
        """Residual vector (full, un-reduced), and the reduced sparse Jacobian if asked.

        Returns (R, J, chords, geo); J is None unless ``jacobian``.
        """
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
        """Whether a trial state is a valid foam: arcs exist, areas positive, no film flipped."""
        pos, p, gamma = self.unpack(X)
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


def _flipping(prob: EquilibriumProblem, X, step, c, L, watch_length) -> tuple:
    """Films shorter than ``watch_length`` that the step X + step drives through zero length."""
    pos_t, _, g_t = prob.unpack(X + step)
    flip = (np.einsum("ij,ij->i", prob._chords(pos_t, g_t), c) <= 0) & (L < watch_length)
    cand = np.flatnonzero(flip)
    return tuple(int(e) for e in cand[np.argsort(L[cand])])


#: Newton–Krylov: relative accuracy of the GMRES Newton step (an inexact Newton forcing term); at most
#: ``linsolve.KRYLOV_MAXITER`` GMRES iterations are tried before a fresh factorisation is made
KRYLOV_RTOL = 1e-6


def solve(
    foam: Foam,
    mode: str = "strain",
    sigma: float = 0.0,
    tol: float = 1e-12,
    maxiter: int = 300,
    prob: EquilibriumProblem | None = None,
    raise_on_fail: bool = True,
    penalty: float = 100.0,
    watch_length: float | None = None,
    reuse_factor: bool = True,
    factor: "linsolve.Factor | None" = None,
) -> SolveInfo:
    """Relax ``foam`` in place to equilibrium at fixed topology (see the module docstring).

    Newton steps are accepted when they reduce the residual norm (backtracking line search). When
    Newton stalls — far from equilibrium the KKT matrix is indefinite and its step useless — a
    fall-back step is taken: a projected gradient flow of the vertices (the forces projected onto
    motions that keep the areas, plus the minimum-norm motion that corrects the area errors), at fixed
    pressures, accepted when it lowers the merit E + (penalty/2) Σ (A − A0)² (− A σ γ at imposed
    stress); its time step adapts.

    With ``reuse_factor`` the last factorisation is kept and the next Newton steps are solved by GMRES
    preconditioned with it (Newton–Krylov, :func:`linsolve.krylov`, to ``KRYLOV_RTOL``) as long as each
    full step halves the residual; a fresh factorisation is made when GMRES needs more than
    ``linsolve.KRYLOV_MAXITER`` iterations or the step falls short (a damped Newton step is not reused from). ``factor``, a
    factorised Jacobian of a nearby state of the same topology (e.g. from a linear-response solve), is
    tried first.

    ``tol`` bounds the largest force, area and stress residual. Raises :class:`ConvergenceError` if
    not reached within ``maxiter`` (unless ``raise_on_fail`` is False). In large foams the round-off
    floor of the residual can sit above ``tol``: a solve that is within 1000 ``tol`` and where no
    Newton step lowers the residual any more counts as converged, with ``info.roundoff`` set.

    With ``watch_length`` set, the solve stops early (not converged, no error) when a step — Newton's
    or the fall-back's — would drive a film shorter than ``watch_length`` through zero length, or when
    an accepted step leaves a film below a tenth of it and still shrinking: such films collapse and
    need a T1. ``info.shrinking`` lists them, shortest first.
    """
    prob = EquilibriumProblem(foam, mode, sigma) if prob is None else prob
    X = prob.pack()
    R, J, c, geo, areas = prob.evaluate(X, jacobian=True)
    keep = prob.keep
    nred = int(keep.sum())
    nx = 2 * prob.V - 2  # reduced vertex unknowns come first, then F − 1 pressures (then γ)
    npr = prob.F - 1

    def merit(geo_, areas_, X_):
        m = geo_.length.sum() + 0.5 * penalty * np.sum((areas_ - foam.target_area) ** 2)
        if prob.mode == "stress":
            m -= prob.area * prob.sigma * X_[-1]
        return m

    def full(red):
        step = np.zeros(prob.n)
        step[keep] = red
        return step

    def line_search(dx, t_min, bound):
        """Backtrack along the step dx from t = 1 down to t_min; accept when |R| < bound(t) |R_now|.

        Returns ("ok", (Xt, Rt, geo_t, areas_t, |Rt|, t)), ("flip", films) or ("fail", None).
        """
        step = full(dx)
        if watch_length is not None:
            flips = _flipping(prob, X, step, c, geo.L, watch_length)
            if flips:
                return "flip", flips
        t = 1.0
        while t >= t_min:
            Xt_ = X + t * step
            if prob.admissible(Xt_, c):
                Rt_, _, _, geot_, areast_ = prob.evaluate(Xt_)
                nt_ = np.linalg.norm(Rt_[keep])
                if np.isfinite(nt_) and nt_ < bound(t) * nrm:
                    return "ok", (Xt_, Rt_, geot_, areast_, nt_, t)
            t *= 0.5
        return "fail", None

    tau = 0.1  # fall-back time step (length per unit force)
    fallback = 0
    it = 0
    shrinking: tuple = ()
    roundoff = False
    nrm = np.linalg.norm(R[keep])
    M = merit(geo, areas, X)
    reuse = factor if reuse_factor else None  # an earlier factorisation: the GMRES preconditioner
    last_factor = factor
    reused = 0
    for it in range(1, maxiter + 1):
        if max(_norms(prob, R)) < tol:
            it -= 1
            break
        accepted = False
        # --- Newton–Krylov: the Newton step by GMRES preconditioned with an earlier factorisation ---
        if reuse is not None:
            if J is None:
                J = prob.evaluate(X, jacobian=True)[1]
            dx, _ = linsolve.krylov(J, -R[keep], reuse, rtol=KRYLOV_RTOL, atol=0.01 * tol)
            # full steps only, each halving the residual at least: else Newton proper takes over
            status, found = ("fail", None) if dx is None else line_search(dx, 1.0, lambda t: 0.5)
            if status == "flip":
                shrinking = found
                break
            accepted = status == "ok"
            if accepted:
                reused += 1
            else:
                reuse = None
        # --- Newton, with backtracking ---
        if not accepted:
            if J is None:
                J = prob.evaluate(X, jacobian=True)[1]
            factor = last_factor = None  # free the old factors first: one factorisation alive at a time
            factor = last_factor = linsolve.factorize(J)
            dx = factor.solve(-R[keep])
            status, found = ("fail", None) if dx is None else line_search(dx, 1.0 / 64, lambda t: 1 - 1e-4 * t)
            if status == "flip":
                shrinking = found
                break
            accepted = status == "ok"
            reuse = factor if (accepted and found[-1] == 1.0 and reuse_factor) else None
        if accepted:
            Xt, Rt, geot, areast, nt, _ = found
        if not accepted and max(_norms(prob, R)) < 1e3 * tol:
            roundoff = True  # Newton can no longer reduce the residual: the round-off floor
            break
        # --- fall-back: projected gradient flow at fixed pressures ---
        if not accepted:
            if J is None:
                J = prob.evaluate(X, jacobian=True)[1]
            Jr = J.tocsr()
            B = Jr[nx:nx + npr, :nx]  # ∂A/∂x (reduced)
            rx = R[keep][:nx]
            ra = R[keep][nx:nx + npr]
            try:
                lu = spla.splu((B @ B.T).tocsc())
            except RuntimeError:
                break
            fperp = rx - B.T @ lu.solve(B @ rx)  # forces projected onto area-preserving motions
            corr = -B.T @ lu.solve(ra)  # minimum-norm motion correcting the areas
            if watch_length is not None:
                red = np.zeros(nred)
                red[:nx] = tau * fperp + corr
                shrinking = _flipping(prob, X, full(red), c, geo.L, watch_length)
                if shrinking:
                    break
            for _ in range(40):
                red = np.zeros(nred)
                red[:nx] = tau * fperp + corr
                Xt = X + full(red)
                if prob.admissible(Xt, c):
                    Rt, _, _, geot, areast = prob.evaluate(Xt)
                    Mt = merit(geot, areast, Xt)
                    nt = np.linalg.norm(Rt[keep])
                    if np.isfinite(Mt) and (Mt < M or nt < 0.5 * nrm):
                        accepted = True
                        break
                tau *= 0.5
                corr *= 0.5
            if not accepted:
                break
            fallback += 1
            tau = min(2.0 * tau, 1.0)
        X = Xt
        L_old = geo.L
        R, geo, areas = Rt, geot, areast
        c = prob._chords(*prob.unpack(X)[::2])
        J = None
        nrm = np.linalg.norm(R[keep])
        M = merit(geo, areas, X)
        if watch_length is not None and max(_norms(prob, R)) >= tol:
            shrink = np.flatnonzero((geo.L < 0.1 * watch_length) & (geo.L < L_old))
            if len(shrink):
                shrinking = tuple(int(e) for e in shrink[np.argsort(geo.L[shrink])])
                break
    fr, ar, st = _norms(prob, R)
    converged = bool(max(fr, ar, st) < tol) or roundoff
    prob.store(X)
    info = SolveInfo(it, float(nrm), float(fr), float(ar), float(st), fallback, converged, shrinking, roundoff,
                     factor=last_factor)
    if shrinking:
        return info
    if not converged and raise_on_fail:
        raise ConvergenceError(
            f"equilibrium not reached after {it} iterations (force {fr:.2e}, area {ar:.2e}, "
            f"stress {st:.2e}; tolerance {tol:.0e})"
        )
    return info


def _xblock_identity(prob: EquilibriumProblem):
    d = np.zeros(prob.n)
    d[: 2 * prob.V] = 1.0
    return sp.diags(d[prob.keep]).tocsc()


def shear_modulus(foam: Foam) -> float:
    """Exact small-strain shear modulus G = dσ12/dγ of an equilibrium foam (units T/sqrt<A>).

    Linear response at fixed areas: with the stress-mode Jacobian [[J, b], [cᵀ, d]] (J the fixed-strain
    block, b = ∂R/∂γ, cᵀ = ∂σ12/∂(x, p), d = ∂σ12/∂γ), G = d − cᵀ J⁻¹ b. No finite differences.
    """
    prob = EquilibriumProblem(foam, "stress", 0.0)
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
