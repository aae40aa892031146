"""The patch of a coarsening step, or of an event: the bubbles around it whose equilibrium it upsets most.

A coarsening step is answered least linearly where it is limited: the bubble that limits it (the shrinking
bubble that loses ``max_area_change`` of itself in the step, nearly always) or the film (the one that would
pass θ lc first), and the first-order prediction's largest residual sits there. So the fast solver first
makes Newton steps on the patch of :data:`STEP_RINGS` rings around it alone, with everything outside it held
fixed (:meth:`~mesofoam.calibrate.foam.equilibrium.NewtonSolver.patch_steps`), on a dense block of about a
hundred unknowns, each step evaluated on the patch alone (:class:`Local`): the whole foam's Newton
iterations a step fall from 3.6 to 2.6 at 400 bubbles (docs/benchmarks.md, issue #12, thirteenth round).
The prediction's error grows as the square of a bubble's area change, so the :data:`STEP_EXTRA` bubbles that
lose the largest shares of themselves in the step, beyond :data:`STEP_SHARE`, are centres too (≈ 2.7 more at
400 bubbles): 2.6 → 2.1 (fourteenth round). The whole-foam Newton still decides the equilibrium, to the
same tolerance; a step watches no film, so the path there does not matter.

After a T1 or a T2 the patch would pay too (a T1 is a local event: its new film short, the films at its two
vertices far from 120°, the largest residual on a few films; the whole foam's Newton iterations after it
fell from 5.6 to 3.3 at 400 bubbles with the T1's patch of :data:`RINGS` rings relaxed first, seventh round),
but there the relaxation watches the films, and which ones collapse on the way (a cascade T1) depends on
the path the iterates take: with the patch first, four of eight 1 600 → 800 runs at −0.125 and −0.25 σ_y
made other cascades than the baseline's and became other runs (tests/coarsen/test_cascade_paths.py;
fifteenth round). Events are relaxed without it (``relax.relax_topology``).

The patch of ``rings`` rings: the centre's bubbles (ring 1), their neighbours (ring 2), and so on. Its
unknowns are the positions of the vertices whose films all lie between two patch bubbles, and the pressures
of the patch bubbles. Its equations are the force rows of those vertices and the area rows of those
bubbles. The vertices on the patch's rim stay fixed, and the films from the rim to the outside keep their
ends. A patch bubble's pressure still moves the curvature of its films to the outside, so the patch's
total area is free and the block is regular.
"""
from __future__ import annotations

import numpy as np

from .arcs import ArcGeometry
from .network import SHEAR_DERIVATIVE as _DS, shear_matrix

#: rings of bubbles of a patch by default (3 around a T1's four: ≈ 30 bubbles and ≈ 110 unknowns at 400
#: bubbles) and the largest patch solved densely
RINGS = 3
MAX_UNKNOWNS = 800
#: rings around what limits a coarsening step (a shrinking film's two bubbles, or a shrinking bubble):
#: there the prediction of the step is least linear (docs/benchmarks.md, issue #12, thirteenth round)
STEP_RINGS = 2
#: and around the STEP_EXTRA bubbles that lose the largest shares of their areas in the step, beyond
#: STEP_SHARE (the prediction's error grows as the square of the change; whole-foam iterations a step 2.6 → 2.1
#: at 400 bubbles, docs/benchmarks.md, issue #12, fourteenth round). At most STEP_EXTRA: with all of them (71
#: in a step of 5 000 bubbles) the patch outgrew MAX_UNKNOWNS and the step had none
STEP_SHARE, STEP_EXTRA = 0.1, 8


def unknowns(prob, centre, rings: int | None = None) -> np.ndarray:
    """Reduced indices (ascending) of the unknowns of the patch of ``rings`` rings around the bubbles
    ``centre`` (ring 1) in ``prob`` (an ``EquilibriumProblem`` at the topology after the event); empty if
    there is no patch to solve. ``rings`` None: :data:`RINGS` (0: no patch). At the patch's cost, not the
    foam's (``patch_index.rings``)."""
    from . import patch_index

    rings = RINGS if rings is None else rings
    if len(centre) == 0 or rings < 1:
        return np.zeros(0, np.int64)
    f = prob.foam
    vptr, vfilms = prob.vertex_films()
    full = patch_index.rings(np.asarray(centre, np.int64), rings, prob.eb, prob.loop_e, f.ptr, f.edges,
                                vptr, vfilms, prob.V)
    red = prob.reduced[full]
    red = np.sort(red[red >= 0])
    if len(red) > MAX_UNKNOWNS or len(red) == len(prob.kept) - prob.border:
        return np.zeros(0, np.int64)  # too large to solve densely, or the whole foam (but γ)
    return red


class Local:
    """The patch's own evaluation (compiled): the residual, arcs, areas, dense Jacobian block and the
    Jacobian itself after a move of the patch unknowns ``red`` alone, from the films and loops that move
    can change, by ``kernels.evaluate`` on them — the same kernel, formulas and summation order as the
    whole foam's, on a few hundred films instead of all of them; its set-up costs the patch's size too.

    The films that change are those at a patch vertex or on a patch bubble's loop; the rows they touch are
    the forces at their vertices, the areas of their bubbles and, at imposed stress, the stress row. Every
    film at those vertices and on those bubbles' loops is evaluated, so those rows are summed as the whole
    foam sums them: bit for bit, but for the stress row's residual and its γ entry, sums over every film,
    which are updated by the patch films' change (to round-off)."""

    def __init__(self, prob, red: np.ndarray):
        from . import kernels, patch_index

        f = prob.foam
        V, F = prob.V, prob.F
        self.prob, self.red, self.full = prob, red, prob.kept[red]
        vptr, vfilms = prob.vertex_films()
        self.films, self.verts, self.bubbles = patch_index.reach(self.full, V, F, f.edges, prob.eb, prob.loop_e,
                                                                 f.ptr, vptr, vfilms, f.n_films)
        self._entries, self.loop_e, self.loop_s, self.loop_start, self.ptr = patch_index.sub_loops(
            self.bubbles, self.films, f.ptr, prob.loop_e, prob.loop_s, prob.loop_start)
        self.edges, self.shift, self.eb = f.edges[self.films], f.shift[self.films], prob.eb[self.films]
        # the kernel writes the force rows of the films' vertices in place, the k-th loop's area at 2V + k
        self.rows_out = np.concatenate([2 * self.verts, 2 * self.verts + 1, 2 * V + self.bubbles])
        self.rows_in = np.concatenate([2 * self.verts, 2 * self.verts + 1, 2 * V + np.arange(len(self.bubbles))])
        self.stress = prob.mode == "stress"
        Es = len(self.films)
        self._out = (np.empty(prob.n), np.empty((Es, 2)), np.empty(Es), np.empty(Es), np.empty(Es), np.empty(Es),
                     np.empty((Es, 2)), np.empty((Es, 2)), np.empty(len(self.bubbles)))  # the kernel's, reused
        self._vals = np.empty(kernels.max_entries(Es, len(self.loop_e), self.stress))
        self._target = f.target_area[self.bubbles]
        self._indexed = False

    def _run(self, X: np.ndarray):
        """The kernel on the patch's films and loops at X: (R, c, L, beta, length, seg, t_tail, t_head,
        areas) of them (R of length n, meaningful at ``rows_in``; buffers reused by the next run), and the
        triplets' values in ``_vals``."""
        from . import kernels, patch_index

        prob = self.prob
        pos, p, gamma = prob.unpack(X)
        H0 = prob.foam.box.H0
        index = not self._indexed
        rows, cols = (np.empty(len(self._vals), np.int64), np.empty(len(self._vals), np.int64)) if index else \
            (np.empty(0, np.int64),) * 2
        k = kernels.evaluate(np.ascontiguousarray(pos), p, shear_matrix(gamma) @ H0, _DS @ H0, prob.n - 1,
                             self.edges, self.shift, self.eb, self.loop_e, self.loop_s, self.loop_start, self.ptr,
                             self._target, prob.sigma, prob.area, self.stress, True, index, *self._out,
                             rows, cols, self._vals)
        if index:  # where each triplet goes: the dense block, the Jacobian's data, J[γ, γ]
            jslot = prob._csc[0][patch_index.triplet_map(self.films, self._entries, prob.foam.n_films,
                                                         self.stress)]
            self._jslot = jslot
            self._flat, self._in_block, self._mine, self._gamma = patch_index.classify(
                rows, cols, k, prob.V, prob.n, self.stress, self.bubbles, self.full, self.rows_out, jslot)
            self._indexed = True
        return self._out

    def evaluate(self, X: np.ndarray, R0, c0, geo0, areas0):
        """(R, c, geo, areas, block) at X, which differs from the state of (R0, c0, geo0, areas0) — a full
        evaluation's — in the patch unknowns only; the block is the reduced Jacobian's J[red][:, red]."""
        from . import patch_index

        prob = self.prob
        out = self._run(X)
        block = patch_index.dense_block(self._flat, self._in_block, self._vals, len(self.red))
        R, c, L, beta, length, seg, tt, th, areas = patch_index.assemble(
            self.films, self.bubbles, self.rows_out, self.rows_in, R0, c0, geo0.L, geo0.beta, geo0.length,
            geo0.seg_area, geo0.t_tail, geo0.t_head, areas0, *out, self.stress, prob.sigma, prob.area)
        return R, c, ArcGeometry(L, None, beta, length, seg, tt, th), areas, block

    def start(self, X: np.ndarray, J0) -> np.ndarray:
        """The block at the patch's first state X, where the whole foam's Jacobian is J0 (the base of
        :meth:`jacobian`)."""
        from . import patch_index

        self._run(X)
        self._J0, self._gg0 = J0, self._gamma_part(self._vals)
        return patch_index.dense_block(self._flat, self._in_block, self._vals, len(self.red))

    def jacobian(self, X: np.ndarray):
        """The reduced Jacobian at X, which differs from the state of :meth:`start` in the patch unknowns
        only: the entries the patch can change replaced by its own sums at X (J[γ, γ] by their change)."""
        from . import patch_index

        self._run(X)
        data = self._J0.data.copy()
        patch_index.replace_slots(data, self._jslot, self._mine, self._vals)
        if self.stress and len(self._gamma):
            data[self._jslot[self._gamma[0]]] += self._gamma_part(self._vals) - self._gg0
        return self.prob.matrix(data)

    def _gamma_part(self, vals) -> float:
        return float(vals[self._gamma].sum())

    def admissible(self, X: np.ndarray, c_ref: np.ndarray) -> bool:
        """``EquilibriumProblem.admissible`` on the films a patch move can change."""
        from . import kernels

        pos, p, gamma = self.prob.unpack(X)
        return kernels.admissible(np.ascontiguousarray(pos), p, shear_matrix(gamma) @ self.prob.foam.box.H0,
                                  self.edges, self.shift, self.eb, c_ref[self.films])

