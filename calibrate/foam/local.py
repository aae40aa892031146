"""Local relaxation of a patch of the foam, the rest held fixed: a good start for the global Newton
solve after a T1.

A T1 leaves a local perturbation: the two vertices of the new film are put by hand (perpendicular to the
old film, length t1_factor·lc), so their forces are O(1) while the rest of the foam is at equilibrium.
Global Newton from there needs damped steps (and a factorisation each). Here the positions of the
vertices of a few bubbles and those bubbles' pressures are relaxed first, with every other unknown (and
the strain) fixed: Newton on the small dense block of the equilibrium equations of the patch (the force
balance at its vertices and the areas of its bubbles), with backtracking on the patch residual. What is
left is a small residual around the patch, which global Newton removes in a few full steps. The final
equilibrium is the one the global solve reaches; only its start changes. Units: T = 1, lengths sqrt<A>.
"""
from __future__ import annotations

import numpy as np

from .equilibrium import EquilibriumProblem


def patch_unknowns(prob: EquilibriumProblem, bubbles) -> np.ndarray:
    """Reduced indices of the positions of every vertex of ``bubbles`` and of their pressures (gauges
    dropped): the unknowns, and the equations, of the patch."""
    f = prob.foam
    verts = set()
    for b in bubbles:
        seg = f.loops[f.ptr[b]:f.ptr[b + 1]]
        e = np.where(seg >= 0, seg, ~seg)
        verts.update(f.edges[e].ravel().tolist())
    full = [2 * v + k for v in sorted(verts) for k in (0, 1)] + [2 * prob.V + int(b) for b in sorted(set(bubbles))]
    red = prob.reduced[np.asarray(full, dtype=np.int64)]
    return red[red >= 0]


def relax_patch(foam, bubbles, mode: str = "strain", sigma: float = 0.0, tol: float = 1e-9,
                maxiter: int = 20) -> int:
    """Relax the vertices and pressures of ``bubbles`` in place (the rest fixed) until the patch's
    largest residual is below ``tol`` or no step lowers it; returns the iterations taken."""
    prob = EquilibriumProblem(foam, mode, sigma)
    S = patch_unknowns(prob, bubbles)
    keep = np.flatnonzero(prob.keep)
    X = prob.pack()
    R, J, c, _, _ = prob.evaluate(X, jacobian=True)
    r = R[keep][S]
    nrm = np.linalg.norm(r)
    it = 0
    for it in range(1, maxiter + 1):
        if np.abs(r).max() < tol:
            it -= 1
            break
        JS = J[S][:, S].toarray()
        try:
            d = np.linalg.solve(JS, -r)
        except np.linalg.LinAlgError:
            break
        step = np.zeros(prob.n)
        step[keep[S]] = d
        t, moved = 1.0, False
        while t >= 1.0 / 64:
            Xt = X + t * step
            if prob.admissible(Xt, c):
                Rt = prob.evaluate(Xt)[0]
                rt = Rt[keep][S]
                nt = np.linalg.norm(rt)
                if np.isfinite(nt) and nt < (1 - 1e-4 * t) * nrm:
                    X, r, nrm, moved = Xt, rt, nt, True
                    break
            t *= 0.5
        if not moved:
            break
        R, J, c, _, _ = prob.evaluate(X, jacobian=True)
    prob.store(X)
    return it
