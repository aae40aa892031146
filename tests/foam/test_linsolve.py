"""The sparse solves of the Newton steps: against a dense reference, and no leak in the PARDISO path."""
import resource

import numpy as np
import pytest

from calibrate.foam import linsolve
from calibrate.foam.equilibrium import EquilibriumProblem
from calibrate.foam.generate import voronoi_foam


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
