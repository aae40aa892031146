"""The patch of an event (calibrate/foam/patch.py): its unknowns, its dense block, and the Newton steps on
it (NewtonSolver.patch_steps), which change what the relaxation after a T1 costs, not where it ends."""
import numpy as np
import pytest

from mesofoam.calibrate.foam import patch
from mesofoam.calibrate.foam.equilibrium import EquilibriumProblem, NewtonSolver, SolveOptions


@pytest.fixture(scope="module")
def t1_states(foams):
    """The states just after the first three T1 events and the first two T2s of a creep run at imposed
    stress (120 bubbles, σ = 0.03): [(foam, the T1's four bubbles)], [(foam, the removed bubble's former
    neighbours)], with the run's mode and stress."""
    from mesofoam.calibrate.foam.coarsen import Coarsening

    c = Coarsening(foams.relaxed(120, 4), mode="stress", sigma=0.03).start()
    got, t2s = [], []
    real = c._relax

    def spy(foam=None, factor=None, upset=()):
        if foam is not None and len(upset) == 4:  # _do_t1's relaxation of its trial foam
            got.append((foam.copy(), list(upset)))
        elif foam is None and len(upset):  # _do_t2's, of the run's foam
            t2s.append((c.foam.copy(), list(upset)))
        return real(foam, factor, upset)

    c._relax = spy
    while len(got) < 3 or len(t2s) < 2:
        c.advance()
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


def test_patch_block_is_the_jacobian_block(t1_states):
    mode, sigma, states, _ = t1_states
    f, centre = states[0]
    prob = EquilibriumProblem(f, mode, sigma, compiled=True)
    J = prob.evaluate(prob.pack(), jacobian=True)[1]
    red = patch.unknowns(prob, centre)
    assert 50 < len(red) < J.shape[0] // 4
    assert np.array_equal(patch.Block(J, red)(J), J[red][:, red].toarray())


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
        (a, na), (b, nb) = out[True], out[False]
        np.testing.assert_allclose(a.pos, b.pos, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.pressure, b.pressure, rtol=0, atol=1e-9)
        assert a.box.gamma == pytest.approx(b.box.gamma, abs=1e-9)
        fewer.append(nb - na)
    assert np.mean(fewer) >= (2 if event == "t1" else 0), fewer
