"""The patch of a T1 or T2: the bubbles around it whose equilibrium the event upsets most.

A T1 is a local event: just after it the new film is short, the films at its two vertices meet far from
120°, and the largest residual (0.4–1.0) sits on a few films. The rest of the foam answers as an
elastic medium, with a displacement falling off as 1/r. Newton on the whole foam from such a start
takes 5–7 iterations (5.6 on average at 400 bubbles); most of that is the patch's nonlinear response.
So the fast solver first makes Newton steps on the patch alone, with everything outside it held fixed
(:meth:`~mesofoam.calibrate.foam.equilibrium.NewtonSolver.patch_steps`), on a dense block of about a
hundred unknowns, each step costing one evaluation of the foam. The whole foam then needs about 3
Newton iterations (3.3 on average at 400 bubbles; docs/benchmarks.md, issue #12, seventh round). The
whole-foam Newton still decides the equilibrium, to the same tolerance; only where a film collapses on
the way (a cascade T1, which depends on the path the iterates take) can the relaxation end elsewhere:
about once in 1 600 T1 events of the paper-scale calibration's runs at imposed stress.

The patch of ``rings`` rings: the T1's four bubbles (ring 1), their neighbours (ring 2), and so on;
after a T2, the removed bubble's former neighbours are ring 1. Its unknowns are the positions of the
vertices whose films all lie between two patch bubbles, and the pressures of the patch bubbles. Its
equations are the force rows of those vertices and the area rows of those bubbles. The vertices on the
patch's rim stay fixed, and the films from the rim to the outside keep their ends. A patch bubble's
pressure still moves the curvature of its films to the outside, so the patch's total area is free and
the block is regular.
"""
from __future__ import annotations

import numpy as np

#: rings of bubbles around a T1 relaxed first (3: ≈ 30 bubbles and ≈ 110 unknowns at 400 bubbles; the
#: whole foam's Newton iterations after a T1 fall from 5.6 to 3.3 there, docs/benchmarks.md) and the
#: largest patch solved densely
RINGS = 3
MAX_UNKNOWNS = 800


def bubbles_of(t1s) -> list[int]:
    """The four bubbles of each T1 (``topology.T1Result``): the centre of its patch."""
    return [b for r in t1s for b in (r.L, r.R, r.P, r.Q)]


def unknowns(prob, centre, rings: int | None = None) -> np.ndarray:
    """Reduced indices (ascending) of the unknowns of the patch of ``rings`` rings around the bubbles
    ``centre`` (ring 1) in ``prob`` (an ``EquilibriumProblem`` at the topology after the event); empty if
    there is no patch to solve. ``rings`` None: :data:`RINGS` (0: no patch)."""
    rings = RINGS if rings is None else rings
    if len(centre) == 0 or rings < 1:
        return np.zeros(0, np.int64)
    eb = prob.eb
    inside = np.zeros(prob.F, bool)
    inside[np.asarray(centre, np.int64)] = True
    for _ in range(rings - 1):
        touch = inside[eb[:, 0]] | inside[eb[:, 1]]
        inside[eb[touch].ravel()] = True
    edges = prob.foam.edges
    free = np.ones(prob.V, bool)
    rim = ~(inside[eb[:, 0]] & inside[eb[:, 1]])
    free[edges[rim, 0]] = False
    free[edges[rim, 1]] = False
    v = np.flatnonzero(free)
    full = np.concatenate([2 * v, 2 * v + 1, 2 * prob.V + np.flatnonzero(inside)])
    red = prob.reduced[full]
    red = np.sort(red[red >= 0])
    if len(red) > MAX_UNKNOWNS or len(red) == int(prob.keep.sum()) - prob.border:
        return np.zeros(0, np.int64)  # too large to solve densely, or the whole foam (but γ)
    return red


class Block:
    """The dense patch block J[red][:, red] of Jacobians with one CSC pattern (``indptr``, ``indices``),
    from precomputed positions: ``block(J)`` costs the block's entries only."""

    def __init__(self, J, red: np.ndarray):
        at = -np.ones(J.shape[0], np.int64)
        at[red] = np.arange(len(red))
        cols = np.repeat(np.arange(J.shape[1]), np.diff(J.indptr))
        rows = J.indices
        self.slots = np.flatnonzero((at[rows] >= 0) & (at[cols] >= 0))
        self.r, self.c = at[rows[self.slots]], at[cols[self.slots]]
        self.n = len(red)

    def __call__(self, J) -> np.ndarray:
        out = np.zeros((self.n, self.n))
        out[self.r, self.c] = J.data[self.slots]  # CSC entries are unique: no sums
        return out
