"""The sparse solves of the Newton steps: against a dense reference, and no leak in the PARDISO path."""
import resource

import numpy as np
import pytest

from mesofoam.calibrate.foam import linsolve
from mesofoam.calibrate.foam.equilibrium import EquilibriumProblem
from mesofoam.calibrate.foam.generate import voronoi_foam


def _system(n=60, seed=3):
    f = voronoi_foam(n, seed, areas="voronoi")
    prob = EquilibriumProblem(f, "stress", 0.01)
    R, J, *_ = prob.evaluate(prob.pack(), jacobian=True)
    return J, -R[prob.keep]


def test_factor_solves_like_dense_reference():
    J, b = _system()
    x = linsolve.factorize(J).solve(b)
    ref = np.linalg.solve(J.toarray(), b)
    np.testing.assert_allclose(x, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_allclose(linsolve.solve(J, b), ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())


def test_pardiso_factorisations_are_freed(monkeypatch):
    pytest.importorskip("pypardiso")
    monkeypatch.setattr(linsolve, "PARDISO_MIN_SIZE", 0)
    J, b = _system(2000, 1)
    ref = linsolve.factorize(J).solve(b)

    def peak():
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss

    for _ in range(3):  # warm up
        linsolve.factorize(J).solve(b)
    before = peak()
    for _ in range(20):
        x = linsolve.factorize(J).solve(b)
    np.testing.assert_allclose(x, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    assert peak() - before < 50_000  # KiB: 20 leaked factorisations of this size would be ~150 MiB


def test_colamd_ordering_of_large_systems_solves_like_dense_reference(monkeypatch):
    monkeypatch.setattr(linsolve, "COLAMD_MIN_SIZE", 0)
    monkeypatch.setattr(linsolve, "_pypardiso", None)
    J, b = _system()
    ref = np.linalg.solve(J.toarray(), b)
    np.testing.assert_allclose(linsolve.factorize(J).solve(b), ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())


def _nearby(scale, seed=3):
    """The Jacobian of a foam and of the same foam with its vertices moved by ``scale``."""
    f = voronoi_foam(60, seed, areas="voronoi")
    prob = EquilibriumProblem(f, "stress", 0.01)
    X = prob.pack()
    R, J0, *_ = prob.evaluate(X, jacobian=True)
    Xs = X.copy()
    Xs[: 2 * prob.V] += scale * np.random.default_rng(seed).normal(size=2 * prob.V)
    _, J1, *_ = prob.evaluate(Xs, jacobian=True)
    return J0, J1, -R[prob.keep]


def test_krylov_with_a_nearby_factorisation_solves_to_its_tolerance():
    J0, J1, b = _nearby(1e-3)
    ref = np.linalg.solve(J1.toarray(), b)
    for rtol in (1e-6, 1e-10):
        x, its = linsolve.krylov(J1, b, linsolve.factorize(J0), rtol=rtol, maxiter=40)
        assert x is not None and 1 <= its < 40
        assert np.linalg.norm(J1 @ x - b) <= 2 * rtol * np.linalg.norm(b)
        assert np.abs(x - ref).max() <= 1e3 * rtol * np.abs(ref).max()
    x, its = linsolve.krylov(J0, b, linsolve.factorize(J0), rtol=1e-10)  # its own factorisation: one step
    assert its == 1 and np.linalg.norm(J0 @ x - b) <= 1e-10 * np.linalg.norm(b)


def test_krylov_gives_up_within_its_budget_and_can_be_switched_off(monkeypatch):
    J0, J1, b = _nearby(3e-2)  # a distant matrix: the preconditioner is poor
    x, its = linsolve.krylov(J1, b, linsolve.factorize(J0), rtol=1e-12, maxiter=2)
    assert x is None and its == 2
    monkeypatch.setattr(linsolve, "KRYLOV", False)
    assert linsolve.krylov(J0, b, linsolve.factorize(J0)) == (None, 0)


def test_factor_pickles_as_its_matrix_and_solves_identically():
    import pickle

    J, b = _system()
    F = linsolve.factorize(J)
    G = pickle.loads(pickle.dumps(F))
    assert G is not F
    np.testing.assert_array_equal(G.solve(b), F.solve(b))


def test_gmres_is_the_baseline_krylov_with_fewer_operations():
    """linsolve.gmres (Givens, Gram–Schmidt twice) and the baseline's linsolve.krylov (least squares per
    iteration, modified Gram–Schmidt) preconditioned with a nearby matrix's factorisation reach the same
    solution in the same number of iterations."""
    f = voronoi_foam(80, 5, areas="voronoi")
    prob = EquilibriumProblem(f, "stress", 0.01)
    X = prob.pack()
    J0 = prob.evaluate(X, jacobian=True)[1]
    X[: 2 * prob.V] += 1e-3 * np.random.default_rng(1).standard_normal(2 * prob.V)
    R, J, *_ = prob.evaluate(X, jacobian=True)
    M = linsolve.factorize(J0)  # the preconditioner: a nearby state's factorisation
    b = -R[prob.keep]
    exact = np.linalg.solve(J.toarray(), b)
    for rtol in (1e-6, 1e-10):
        xa, na = linsolve.krylov(J, b, M, rtol=rtol)
        xb, nb = linsolve.gmres(J, b, M, rtol=rtol)
        assert na == nb > 1
        assert np.linalg.norm(J @ xb - b) <= 2 * rtol * np.linalg.norm(b)
        np.testing.assert_allclose(xb, xa, atol=10 * rtol * np.abs(exact).max())
    assert linsolve.gmres(J, b, M, rtol=1e-10, maxiter=1)[0] is None  # not converged: None


def test_compiled_csc_pattern_equals_the_numpy_reference():
    """kernels.csc_pattern (counting sort) gives equilibrium._csc_pattern's structure and slots."""
    from mesofoam.calibrate.foam import kernels
    from mesofoam.calibrate.foam.equilibrium import _csc_pattern

    rng = np.random.default_rng(4)
    n, m = 50, 2000
    rr, cc = rng.integers(-1, n, m), rng.integers(-1, n, m)  # −1: gauge entries, dropped
    keep, slot, indices, indptr, _ = _csc_pattern(rr, cc, n)
    # the kernel maps full indices through the reduced numbering itself: index 0 is the gauge (−1)
    s2, i2, p2 = kernels.csc_pattern(rr + 1, cc + 1, m, np.arange(-1, n), n)
    np.testing.assert_array_equal(i2, indices)
    np.testing.assert_array_equal(p2, indptr)
    np.testing.assert_array_equal(s2[keep], slot)
    assert (s2[~keep] == -1).all()


def _t1_jacobians():
    """Jacobians of a foam (J_a, its factorisation F) and of the same foam after a T1 on its shortest film
    swappable (J): the same unknowns, another topology."""
    from mesofoam.calibrate.foam.topology import TopologyError, t1

    f = voronoi_foam(40, 2, areas="voronoi")
    prob = EquilibriumProblem(f, "stress", 0.01)
    Ja = prob.evaluate(prob.pack(), jacobian=True)[1]
    g = f.copy()
    for e in np.argsort(np.hypot(*f.chords().T)):
        try:
            t1(g, int(e), 0.05)
            break
        except TopologyError:
            continue
    p2 = EquilibriumProblem(g, "stress", 0.01)
    R, J, *_ = p2.evaluate(p2.pack(), jacobian=True)
    return Ja, J, -R[p2.keep]


def test_woodbury_update_is_a_direct_solve_with_the_updated_matrix():
    """follow(F of J_a, J) after a T1: P = J_a + U Vᵀ equals J on the rows and columns whose pattern changed
    and J_a elsewhere, and its Woodbury solve equals a dense solve with P to round-off; its rank is at most
    2 × (4 vertices × 2 + 4 bubbles + γ)."""
    Ja, J, b = _t1_jacobians()
    F = linsolve.factorize(Ja)
    P = linsolve.follow(F, J)
    assert isinstance(P, linsolve.LowRankFactor) and P.base is F
    S = linsolve._pattern_changed(Ja.tocsc(), J.tocsc())
    assert 0 < P.rank == 2 * len(S) <= 2 * 13
    n = J.shape[0]
    inS = np.zeros(n, bool)
    inS[S] = True
    on = inS[:, None] | inS[None, :]
    Pd, Jd, Jad = P.A.toarray(), J.toarray(), Ja.toarray()
    np.testing.assert_allclose(Pd[on], Jd[on], rtol=0, atol=1e-13 * np.abs(Jd).max())
    np.testing.assert_array_equal(Pd[~on], Jad[~on])
    x = P.solve(b)
    ref = np.linalg.solve(Pd, b)
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    assert P.solve(b, verify=True) is not None
    # GMRES on J preconditioned with P: J and P differ only where the T1 moved vertices a and b without
    # changing the pattern (their neighbours' rows), so a few iterations, far fewer than with F alone
    xg, its = linsolve.gmres(J, b, P, rtol=1e-10)
    _, its_f = linsolve.gmres(J, b, F, rtol=1e-10)
    assert xg is not None and its <= 6 and its < its_f
    # the same pattern again: the preconditioner itself; another T1 on top: rebased on F
    assert linsolve.follow(P, J) is P
    assert linsolve.follow(F, Ja) is F


def test_woodbury_update_pickles_and_refuses_large_ranks(monkeypatch):
    import pickle

    Ja, J, b = _t1_jacobians()
    P = linsolve.follow(linsolve.factorize(Ja), J)
    Q = pickle.loads(pickle.dumps(P))
    np.testing.assert_array_equal(Q.solve(b), P.solve(b))
    assert linsolve.follow(Q, J) is Q
    monkeypatch.setattr(linsolve, "LOWRANK_MAX", 4)
    assert linsolve.follow(linsolve.factorize(Ja), J) is None
    assert linsolve.follow(linsolve.factorize(Ja[:-1, :-1]), J) is None  # other unknowns


@pytest.mark.parametrize("mode", ["strain", "stress"])
def test_compiled_gmres_is_the_python_gmres(mode):
    """With an LDLᵀ preconditioner linsolve.gmres runs compiled (gmres_ldl): the same iterations and
    solution to round-off as its Python loop, with and without the border (imposed stress and strain);
    not converged within maxiter, or a non-finite preconditioner, gives None as there."""
    from mesofoam.calibrate.foam.relax import relax

    f = voronoi_foam(80, 5, areas="voronoi")
    relax(f, mode, 0.01)
    prob = EquilibriumProblem(f, mode, 0.01, compiled=True)
    X = prob.pack()
    J0 = prob.evaluate(X, jacobian=True)[1]
    X[: 2 * prob.V] += 1e-3 * np.random.default_rng(1).standard_normal(2 * prob.V)
    R, J, *_ = prob.evaluate(X, jacobian=True)
    M = linsolve.factorize(J0, prob.border)
    assert M._kind == "ldl" and M.ldl_arrays() is not None
    b = -R[prob.keep]
    out = {}
    for compiled in (False, True):
        out[compiled] = [linsolve.gmres(J, b, M, rtol=r, compiled=compiled) for r in (1e-6, 1e-12)] + \
            [linsolve.gmres(J, b, M, rtol=1e-12, maxiter=2, compiled=compiled), linsolve.gmres(J, 0 * b, M, compiled=compiled)]
    for (xa, na), (xb, nb) in zip(out[False][:2], out[True][:2]):
        assert na == nb > 1
        np.testing.assert_allclose(xb, xa, rtol=0, atol=1e-12 * np.abs(xa).max())
    assert out[True][2] == (None, 2) and out[False][2] == (None, 2)
    assert out[True][3][1] == 0 and not out[True][3][0].any()
    bad = linsolve.factorize(J0, prob.border)
    Lp, Li, Lx, Dinv, *rest = bad.ldl_arrays()
    Dinv[0] = np.nan  # a spoiled factorisation: not finite
    assert linsolve.gmres(J, b, bad, rtol=1e-6, compiled=True)[0] is None
    small = linsolve.factorize(J0[:-3, :-3].tocsc(), prob.border)  # a factorisation of another size:
    with pytest.raises(Exception):  # not read as this one (the Python loop's error, as before)
        linsolve.gmres(J, b, small, rtol=1e-6, compiled=True)
