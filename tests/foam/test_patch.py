"""The patch (calibrate/foam/patch.py): its unknowns, its dense block, and the Newton steps on it
(NewtonSolver.patch_steps), which change what a solve costs, not where it ends — tested on the states just
after events (the largest local upsets) and on coarsening steps (where the fast path uses them)."""
import numpy as np
import pytest

from mesofoam.calibrate.foam import patch
from mesofoam.calibrate.foam.equilibrium import EquilibriumProblem, NewtonSolver, SolveOptions


@pytest.fixture(scope="module")
def t1_states(foams):
    """The states just after the first three T1 events and the first two T2s of a creep run at imposed
    stress (120 bubbles, σ = 0.03): [(foam, the T1's four bubbles)], [(foam, the removed bubble's former
    neighbours)], with the run's mode and stress."""
    from mesofoam.calibrate.foam import coarsen

    c = coarsen.Coarsening(foams.relaxed(120, 4), mode="stress", sigma=0.03).start()
    got, t2s = [], []
    t1, t2 = coarsen.t1, coarsen.t2

    def spy_t1(foam, e, new_length):  # _do_t1's T1 on its trial foam
        done = t1(foam, e, new_length)
        got.append((foam.copy(), [done.L, done.R, done.P, done.Q]))
        return done

    def spy_t2(foam, b, dead):  # _do_t2's T2 on the run's foam
        neigh = t2(foam, b, dead)
        t2s.append((foam.copy(), [int(k) for k in np.flatnonzero(np.isin(foam.bubble_id, neigh))]))
        return neigh

    mp = pytest.MonkeyPatch()
    mp.setattr(coarsen, "t1", spy_t1)
    mp.setattr(coarsen, "t2", spy_t2)
    try:
        while len(got) < 3 or len(t2s) < 2:
            c.advance()
    finally:
        mp.undo()
    return c.mode, c.sigma, got[:3], t2s[:2]


def _vertex_bubbles(f):
    """Reference: the bubbles around each vertex, from the films' two sides."""
    eb = f.edge_bubbles()
    around = [set() for _ in range(f.n_vertices)]
    for k, (a, b) in enumerate(f.edges):
        around[a] |= {int(eb[k, 0]), int(eb[k, 1])}
        around[b] |= {int(eb[k, 0]), int(eb[k, 1])}
    return around


@pytest.mark.parametrize("rings", [1, 2, 3])
def test_patch_unknowns_are_the_inner_vertices_and_the_bubbles_of_the_rings(t1_states, rings):
    mode, sigma, states, _ = t1_states
    f, centre = states[0]
    prob = EquilibriumProblem(f, mode, sigma)
    inside = set(centre)
    for _ in range(rings - 1):  # reference rings: every neighbour of the last ones
        inside |= {b for v in _vertex_bubbles(f) if v & inside for b in v}
    want = [2 * v + k for v, around in enumerate(_vertex_bubbles(f)) if around <= inside for k in (0, 1)]
    want += [2 * prob.V + b for b in sorted(inside)]
    want = prob.reduced[np.array(want)]
    red = patch.unknowns(prob, centre, rings)
    assert np.array_equal(red, np.sort(want[want >= 0]))  # (less the gauge's unknowns, if in the patch)
    if rings == 1:  # the new film's two vertices (every film at them borders the four) and four pressures
        assert len(want) == 2 * 2 + 4 and len(red) == np.sum(want >= 0)
    assert len(patch.unknowns(prob, centre, 0)) == 0
    assert len(patch.unknowns(prob, [], rings)) == 0


def _moved(prob, red, seed, scale=1e-3):
    """The state of ``prob`` with the patch unknowns ``red`` moved at random (the rest as it is)."""
    X = prob.pack()
    X[prob.kept[red]] += scale * np.random.default_rng(seed).standard_normal(len(red))
    return X


@pytest.mark.parametrize("mode", ["stress", "strain"])
@pytest.mark.parametrize("rings", [1, 2, 3])
def test_local_evaluation_is_the_whole_foams(t1_states, mode, rings):
    """The patch's own evaluation after a move of its unknowns: the whole foam's residual, arcs, areas, dense
    block and Jacobian — bit for bit, but for the stress row's residual and J[γ, γ] (sums over every film,
    updated by the patch films' change: to round-off)."""
    _, sigma, states, _ = t1_states
    f, centre = states[1]
    prob = EquilibriumProblem(f.copy(), mode, sigma, compiled=True)
    R0, J0, c0, geo0, a0 = prob.evaluate(prob.pack(), jacobian=True)
    red = patch.unknowns(prob, centre, rings)
    assert len(red) and len(red) < J0.shape[0] // 4
    local = patch.Local(prob, red)
    assert np.array_equal(local.start(prob.pack(), J0), J0[red][:, red].toarray())
    assert len(local.films) < prob.foam.n_films // 2
    for seed in range(2):  # two moves from the same start: the Jacobian's update is from the start's
        X = _moved(prob, red, seed)
        R, c, geo, areas, block = local.evaluate(X, R0, c0, geo0, a0)
        Rf, Jf, cf, gf, af = prob.evaluate(X, jacobian=True)
        assert not np.array_equal(R, R0)
        last = -1 if mode == "stress" else len(R)
        assert np.array_equal(R[:last], Rf[:last]) and R[-1] == pytest.approx(Rf[-1], abs=1e-15)
        assert np.array_equal(c, cf) and np.array_equal(areas, af)
        for name in ("L", "beta", "length", "seg_area", "t_tail", "t_head"):
            assert np.array_equal(getattr(geo, name), getattr(gf, name)), name
        assert np.array_equal(block, Jf[red][:, red].toarray())
        J = local.jacobian(X)
        assert np.array_equal(J.indptr, Jf.indptr) and np.array_equal(J.indices, Jf.indices)
        d = np.abs(J.data - Jf.data)
        g = Jf.indptr[-1] - 1  # the last entry: J[γ, γ] at imposed stress
        assert (d[:g].max() if mode == "stress" else d.max()) == 0 and d.max() < 1e-14 * np.abs(Jf.data).max()
        assert local.admissible(X, c0) == prob.admissible(X, c0)
        J.check_format(full_check=True)  # a valid scipy matrix, though built without its checks


def test_local_admissibility_and_flips_are_the_whole_foams(t1_states):
    """A move that drives a short film of the patch through zero (and makes arcs impossible): found by the
    checks on the patch's films (``Local.admissible``, ``_flipping`` of its films) as by the whole foam's."""
    from mesofoam.calibrate.foam.equilibrium import _flipping

    mode, sigma, states, _ = t1_states
    f, centre = states[0]
    prob = EquilibriumProblem(f.copy(), mode, sigma, compiled=True)
    _, _, c0, geo0, _ = prob.evaluate(prob.pack(), jacobian=True)
    red = patch.unknowns(prob, centre)
    local = patch.Local(prob, red)
    X0 = prob.pack()
    for scale in (1e-3, 0.05, 0.3):
        X = _moved(prob, red, 7, scale)
        assert local.admissible(X, c0) == prob.admissible(X, c0)
        for w in (0.05, 1.0):
            assert _flipping(prob, X0, X - X0, c0, geo0.L, w, local.films) == _flipping(prob, X0, X - X0, c0, geo0.L, w)
    X = _moved(prob, red, 7, 0.3)
    assert not prob.admissible(X, c0) and len(_flipping(prob, X0, X - X0, c0, geo0.L, 1.0))


def test_compiled_index_work_against_numpy(t1_states):
    """patch_index.reach (the films, vertices and bubbles a move reaches) against sets built from the films'
    ends and sides, and triplet_map against the whole foam's triplets (rows and columns as the kernel writes
    them)."""
    from mesofoam.calibrate.foam import kernels, patch_index

    mode, sigma, states, _ = t1_states
    f, centre = states[2]
    prob = EquilibriumProblem(f.copy(), mode, sigma, compiled=True)
    red = patch.unknowns(prob, centre)
    full = prob.kept[red]
    V, F = prob.V, prob.F
    mv, mb = set(full[full < 2 * V] // 2), set(full[(full >= 2 * V) & (full < 2 * V + F)] - 2 * V)
    eb, edges = prob.eb, f.edges
    changed = [e for e in range(f.n_films) if set(edges[e]) & mv or set(eb[e]) & mb]
    verts = sorted({int(v) for e in changed for v in edges[e]})
    bubbles = sorted({int(b) for e in changed for b in eb[e]})
    films = sorted({e for e in range(f.n_films) if set(edges[e]) & set(verts) or set(eb[e]) & set(bubbles)})
    vptr, vf = prob.vertex_films()
    got = patch_index.reach(full, V, F, edges, eb, prob.loop_e, f.ptr, vptr, vf, f.n_films)
    assert [list(x) for x in got] == [films, verts, bubbles]
    # the whole foam's triplets, with their rows and columns
    E, stress = f.n_films, mode == "stress"
    n = prob.n
    out = [np.empty(n), np.empty((E, 2))] + [np.empty(E) for _ in range(4)] + [np.empty((E, 2)), np.empty((E, 2)),
                                                                                np.empty(F)]
    vals = np.empty(kernels.max_entries(E, len(f.loops), stress))
    rows, cols = np.empty(len(vals), np.int64), np.empty(len(vals), np.int64)
    pos, p, gamma = prob.unpack(prob.pack())
    from mesofoam.calibrate.foam.network import shear_matrix

    H0 = f.box.H0
    kernels.evaluate(pos.copy(), p, shear_matrix(gamma) @ H0, np.array([[0.0, 0.0], [1.0, 0.0]]) @ H0, n - 1, edges,
                     f.shift, eb, prob.loop_e, prob.loop_s, prob.loop_start, f.ptr, f.target_area, sigma, prob.area,
                     stress, True, True, *out, rows, cols, vals)
    local = patch.Local(prob, red)
    lr, lc = np.empty(len(local._vals), np.int64), np.empty(len(local._vals), np.int64)
    k = kernels.evaluate(pos.copy(), p, shear_matrix(gamma) @ H0, np.array([[0.0, 0.0], [1.0, 0.0]]) @ H0, n - 1,
                         local.edges, local.shift, local.eb, local.loop_e, local.loop_s, local.loop_start, local.ptr,
                         f.target_area[local.bubbles], sigma, prob.area, stress, True, True, *local._out, lr, lc,
                         local._vals)
    at = patch_index.triplet_map(local.films, local._entries, E, stress)
    assert len(at) == k
    lr = lr[:k].copy()
    loop_row = (lr >= 2 * V) & (lr < 2 * V + len(local.bubbles)) & (lr != (n - 1 if stress else -1))
    lr[loop_row] = 2 * V + local.bubbles[lr[loop_row] - 2 * V]
    assert np.array_equal(rows[at], lr) and np.array_equal(cols[at], lc[:k])
    assert np.array_equal(vals[at], local._vals[:k])


@pytest.mark.parametrize("k", [0, 1, 2])
@pytest.mark.parametrize("mode", ["stress", "strain"])
def test_patch_steps_move_only_the_patch_and_solve_it(t1_states, k, mode):
    """Newton on the patch with the rest fixed converges (its residual below a tenth of the rest's, which
    it raised by pulling on the rim), and nothing outside it moves (nor the strain at imposed stress)."""
    _, sigma, states, _ = t1_states
    f, centre = states[k]
    prob = EquilibriumProblem(f.copy(), mode, sigma, compiled=True)
    solver = NewtonSolver(prob, SolveOptions(tol=1e-11, fast=True, compiled=True, watch_length=0.05))
    red = patch.unknowns(prob, centre)
    X0, R0 = solver.X.copy(), solver.R.copy()
    rows = np.flatnonzero(prob.keep)[red]
    rest = np.setdiff1d(np.flatnonzero(prob.keep), rows)
    assert np.abs(R0[rows]).max() > 0.3 and np.abs(R0[rest]).max() < 1e-3  # the T1 upset its patch
    assert 0 < solver.patch_steps(red, maxit=20) < 20
    moved = np.flatnonzero(solver.X != X0)
    assert len(moved) and set(moved) <= set(rows)  # the rest of the foam, and the strain, did not move
    assert np.abs(solver.R[rows]).max() <= 0.1 * np.abs(solver.R[rest]).max()
    assert np.abs(solver.R[prob.keep]).max() < 0.2 * np.abs(R0[prob.keep]).max()


def _same_equilibrium(out) -> int:
    """``out`` {with patch: (foam, iterations)}: the same equilibrium both ways (positions and strain to
    1e-9, pressures to 1e-9 of themselves or absolutely: the solve bounds the forces, T p ℓ on a bubble's
    films of length ℓ, so a shrinking bubble's large pressure is fixed to tol/ℓ — 3.7e-9 of 23.5 in a step
    of a 120-bubble run); returns the whole-foam iterations the patch saved."""
    (a, na), (b, nb) = out[True], out[False]
    np.testing.assert_allclose(a.pos, b.pos, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.pressure, b.pressure, rtol=1e-9, atol=1e-9)
    assert a.box.gamma == pytest.approx(b.box.gamma, abs=1e-9)
    return nb - na


@pytest.mark.parametrize("event", ["t1", "t2"])
def test_relaxation_after_an_event_with_its_patch_first_is_the_same_equilibrium(t1_states, event):
    """The whole-foam Newton (watching the films, as a creep run does) from the patch-relaxed state and from
    the event's state, for each event: the same equilibrium (positions, pressures and strain to 1e-9); after
    T1s, two Newton iterations of the whole foam fewer on average."""
    mode, sigma, t1s, t2s = t1_states
    fewer = []
    for f, centre in (t1s if event == "t1" else t2s):
        out = {}
        for with_patch in (True, False):
            g = f.copy()
            prob = EquilibriumProblem(g, mode, sigma, compiled=True)
            opt = SolveOptions(tol=1e-11, fast=True, compiled=True, watch_length=0.05, raise_on_fail=False)
            solver = NewtonSolver(prob, opt, upset=centre if with_patch else ())
            info = solver.run()
            assert info.converged and not info.shrinking
            assert (solver.patch_taken > 0) == with_patch
            out[with_patch] = g, info.iterations
        fewer.append(_same_equilibrium(out))
    assert np.mean(fewer) >= (2 if event == "t1" else 0), fewer


def test_a_steps_patch_is_what_limits_the_step_and_relaxing_it_first_is_the_same_equilibrium(foams):
    """A coarsening step's patch is centred where the step is limited (the shrinking bubble that would lose
    ``max_area_change`` of itself or reach ``a_min`` first — nearly always, in these runs —, or the
    shrinking film that would pass θ lc first: its two bubbles) and on the ``patch.STEP_EXTRA`` shrinking
    bubbles that lose the largest shares, beyond ``patch.STEP_SHARE``, of their areas in the step; Newton from the step's prediction with that
    patch relaxed first reaches the same equilibrium as without (to 1e-9), with fewer whole-foam
    iterations."""
    from mesofoam.calibrate.foam.coarsen import Coarsening

    c = Coarsening(foams.relaxed(120, 4), mode="stress", sigma=0.03).start()
    fewer, many = [], []
    while len(fewer) < 12:
        resp = c.response()
        if c.t2_due(resp) is not None or c.t1_due(resp):
            c.advance()
            continue
        f, p = c.foam, c.params
        dt, centre = c._dt(resp)
        # the reference: every limit's time, the smallest one's bubbles
        limits = [(p.dt_max, [])]
        for b in np.flatnonzero(resp.area_rate < 0):
            limits.append((p.max_area_change * f.target_area[b] / -resp.area_rate[b], [b]))
            if f.sides()[b] <= 3:
                limits.append(((f.target_area[b] - p.a_min) / -resp.area_rate[b], [b]))
        for e in np.flatnonzero(resp.film_rate < 0):
            L = resp.L[e]
            goal = L - p.theta * p.lc if L > p.lc else 0.5 * L
            limits.append((goal / -resp.film_rate[e], sorted(f.edge_bubbles()[e])))
        t_ref, c_ref = min(limits, key=lambda x: x[0])
        # and the STEP_EXTRA shrinking bubbles losing the largest shares (beyond STEP_SHARE) of their areas in it
        much = [b for b in np.flatnonzero(resp.area_rate < 0)
                if -t_ref * resp.area_rate[b] > patch.STEP_SHARE * f.target_area[b]]
        much = sorted(much, key=lambda b: resp.area_rate[b] / f.target_area[b])[:patch.STEP_EXTRA]
        assert dt == pytest.approx(t_ref, rel=1e-15) and sorted(centre) == sorted(set(c_ref) | set(much))
        many.append(len(centre) - len(c_ref))
        out = {}
        for with_patch in (True, False):
            g = f.copy()
            prob = EquilibriumProblem(g, c.mode, c.sigma, compiled=True)
            g.target_area = f.target_area + dt * resp.area_rate
            prob.store(c.problem().pack() + dt * resp.dX)
            opt = SolveOptions(tol=1e-11, fast=True, compiled=True, raise_on_fail=False)
            solver = NewtonSolver(prob, opt, factor=resp.factor, upset=centre if with_patch else (),
                                  rings=patch.STEP_RINGS)
            info = solver.run()
            assert info.converged
            assert (solver.patch_taken > 0) == (with_patch and len(centre) > 0)
            out[with_patch] = g, info.iterations
        fewer.append(_same_equilibrium(out))
        c.advance()
    assert np.mean(fewer) >= 0.5 and min(fewer) >= 0, fewer
    assert max(many) > 0  # the other bubbles that shrink much are centres too


@pytest.mark.parametrize("mode", ["stress", "strain"])
def test_fast_solve_without_the_compiled_path_skips_the_patch_and_reaches_the_same_equilibrium(t1_states, mode):
    """The patch's evaluation is compiled: a fast solve on the numpy path makes no patch steps (it once
    crashed there) and reaches the compiled patch-first solve's equilibrium (to 1e-9)."""
    from mesofoam.calibrate.foam.equilibrium import solve

    _, sigma, states, _ = t1_states
    f, centre = states[0]
    out = {}
    for compiled in (True, False):
        g = f.copy()
        info = solve(g, mode, sigma, tol=1e-11, fast=True, compiled=compiled, watch_length=0.05, upset=centre,
                     raise_on_fail=False)
        assert info.converged and not info.shrinking
        out[compiled] = g, info.iterations
    assert _same_equilibrium(out) > 0  # the patch saved whole-foam iterations on the compiled path only


def test_a_steps_patch_keeps_only_the_bubbles_that_shrink_most(foams, monkeypatch):
    """Beyond what limits the step, only the ``STEP_EXTRA`` bubbles that lose the largest shares of their areas
    in it are centres — with all of them a large foam's patch outgrew ``MAX_UNKNOWNS`` and the step had none."""
    from mesofoam.calibrate.foam import coarsen
    from mesofoam.calibrate.foam.coarsen import Coarsening

    c = Coarsening(foams.relaxed(120, 4), mode="stress", sigma=0.03).start()
    resp = c.response()
    f = c.foam
    monkeypatch.setattr(coarsen, "STEP_EXTRA", 0)
    dt, limit = c._dt(resp)
    rates = resp.area_rate
    beyond = [b for b in np.flatnonzero(rates < 0) if -dt * rates[b] > patch.STEP_SHARE * f.target_area[b]]
    assert len(beyond) >= 4  # more bubbles than the cap below shrink beyond the share
    by_loss = sorted(beyond, key=lambda b: rates[b] / f.target_area[b])  # the largest share lost first
    monkeypatch.setattr(coarsen, "STEP_EXTRA", 2)
    dt2, few = c._dt(resp)
    assert dt2 == dt and sorted(few) == sorted(set(limit) | set(by_loss[:2]))
    red = patch.unknowns(c.problem(), few, patch.STEP_RINGS)
    assert 0 < len(red) < len(patch.unknowns(c.problem(), beyond, patch.STEP_RINGS))
