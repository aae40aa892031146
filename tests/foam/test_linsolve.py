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
