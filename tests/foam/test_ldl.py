"""The bordered LDLᵀ of the equilibrium Jacobian: why it applies (the leading block is symmetric, the
Hessian of the foam's Lagrangian, at any state), that it solves like a dense reference, that it refuses
what it cannot do, and that reusing a pattern's solver changes nothing."""
import pickle

import numpy as np
import pytest
import scipy.sparse as sp

from mesofoam.calibrate.foam import ldl, linsolve
from mesofoam.calibrate.foam.equilibrium import EquilibriumProblem
from mesofoam.calibrate.foam.generate import voronoi_foam


def _jacobian(mode, compiled, moved=0.0, n=60, seed=3):
    """The reduced Jacobian of a raw Voronoi foam (far from equilibrium), its vertices moved by ``moved``."""
    f = voronoi_foam(n, seed, areas="voronoi")
    f.box.gamma = 0.07
    prob = EquilibriumProblem(f, mode, 0.02, compiled)
    X = prob.pack()
    rng = np.random.default_rng(seed)
    X[: 2 * prob.V] += moved * rng.normal(size=2 * prob.V)
    X[2 * prob.V: 2 * prob.V + prob.F] += 0.3 * rng.normal(size=prob.F)  # curved films
    R, J, *_ = prob.evaluate(X, jacobian=True)
    return prob, J.tocsc(), -R[prob.keep]


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("mode", ["strain", "stress"])
def test_jacobian_is_symmetric_but_for_its_border(mode, compiled):
    prob, J, _ = _jacobian(mode, compiled, moved=0.01)
    m = J.shape[0] - prob.border
    K = J[:m, :m].toarray()
    scale = np.abs(K).max()
    assert np.abs(K - K.T).max() <= 1e-13 * scale
    if prob.border:  # the σ12 row is not the γ column's mirror: the border is needed
        assert np.abs(J[m, :m].toarray().ravel() - J[:m, m].toarray().ravel()).max() > 1e-3 * scale


@pytest.mark.parametrize("mode", ["strain", "stress"])
def test_bordered_ldl_solves_like_a_dense_reference(mode):
    prob, J, b = _jacobian(mode, True, moved=0.01)
    ref = np.linalg.solve(J.toarray(), b)
    F = linsolve.factorize(J, prob.border)
    assert F._kind == "ldl"
    x = F.solve(b)
    np.testing.assert_allclose(x, ref, rtol=1e-9, atol=1e-11 * np.abs(ref).max())
    raw = F.solve(b, verify=False)  # unrefined, as GMRES uses it
    assert np.abs(J @ raw - b).max() <= 1e-8 * np.abs(b).max()
    assert F._kind == "ldl"  # the verified solve did not need the SuperLU fall-back
    np.testing.assert_allclose(ldl.BorderedLDL(J, prob.border).solve(b), ref, rtol=1e-7,
                               atol=1e-9 * np.abs(ref).max())


def test_asymmetric_or_zero_pivot_matrices_fall_back_to_superlu():
    prob, J, b = _jacobian("stress", True)
    with pytest.raises(ValueError, match="not symmetric"):
        ldl.BorderedLDL(J, 0)  # the stress row counted in the symmetric block
    F = linsolve.factorize(J, 0)
    assert F._kind == "superlu_fast"
    np.testing.assert_allclose(F.solve(b), np.linalg.solve(J.toarray(), b), rtol=1e-9,
                               atol=1e-11 * np.abs(b).max())
    # non-singular, but its first pivot is zero: LDLᵀ without pivoting cannot, SuperLU can
    swap = sp.csc_matrix((np.array([0.0, 1.0, 1.0, 0.0]), np.array([0, 1, 0, 1]), np.array([0, 2, 4])),
                         shape=(2, 2))
    with pytest.raises(ValueError):
        ldl.BorderedLDL(swap, 0)
    F = linsolve.factorize(swap, 0)
    assert F._kind.startswith("superlu")
    np.testing.assert_allclose(F.solve(np.array([1.0, 2.0])), [2.0, 1.0])
    # an entry below the diagonal whose mirror is absent from the pattern: not symmetric
    lower = sp.csc_matrix(np.array([[4.0, 0.0, 0.0], [1.0, 4.0, 0.0], [0.0, 0.0, 4.0]]))
    with pytest.raises(ValueError, match="not symmetric"):
        ldl.BorderedLDL(lower, 0)


def test_a_patterns_spare_solver_gives_the_same_bits_as_a_fresh_one(monkeypatch):
    monkeypatch.setattr(ldl, "_PATTERNS", {})  # no spares left by other tests
    prob, J, b = _jacobian("stress", True, moved=0.01)
    _, J2, _ = _jacobian("stress", True, moved=0.02)  # same topology, other values
    assert np.array_equal(J.indices, J2.indices)
    fresh = ldl.BorderedLDL(J2, 1).solve(b)
    first = ldl.BorderedLDL(J, 1)
    first.release()
    p = ldl.pattern(J, 1)
    assert len(p.spare) >= 1
    spare = p.spare[-1]
    again = ldl.BorderedLDL(J2, 1)
    assert again._solver is spare  # refactorised numerically, its ordering kept
    assert np.array_equal(again.solve(b), fresh)
    other = ldl.BorderedLDL(J2, 1)  # a second live factorisation of the pattern gets its own solver
    assert other._solver is not again._solver
    assert np.array_equal(other.solve(b), fresh)


def test_a_pickled_factor_is_factorised_again_the_same_way():
    prob, J, b = _jacobian("stress", True, moved=0.01)
    F = linsolve.factorize(J, prob.border)
    G = pickle.loads(pickle.dumps(F))
    assert G._kind == "ldl" and G.border == 1
    assert np.array_equal(G.solve(b, verify=False), F.solve(b, verify=False))
    F._ldl.release()  # as after a failed verification: the fall-back is what is restored
    F._ldl = None
    F._safe()
    H = pickle.loads(pickle.dumps(F))
    assert H._kind == "superlu_safe"
    assert np.array_equal(H.solve(b, verify=False), F.solve(b, verify=False))


@pytest.mark.parametrize("mode", ["strain", "stress"])
def test_relax_with_ldl_is_the_superlu_relaxation(mode, monkeypatch):
    """relax() factorises by LDLᵀ by default: from the same raw Voronoi start (areas far from their
    targets, T1s on the way) it reaches SuperLU's state — the same T1s, the same energy and pressures to
    round-off — and it really took the LDLᵀ path."""
    from mesofoam.calibrate.foam.geometry import energy
    from mesofoam.calibrate.foam.relax import relax

    real = linsolve.Factor.__init__
    out = {}
    for flag in (False, True):
        made = []

        def spy(self, A, border=None, *args):
            made.append(border)
            real(self, A, border, *args)

        monkeypatch.setattr(linsolve.Factor, "__init__", spy)
        f = voronoi_foam(80, 11, areas="equal")
        r = relax(f, mode, 0.03 if mode == "stress" else 0.0, ldl=flag)
        assert made and all((b is not None) == flag for b in made)
        out[flag] = (len(r.t1s), energy(f), f.pressure.copy(), f.box.gamma)
    assert out[True][0] == out[False][0] > 0
    assert out[True][1] == pytest.approx(out[False][1], rel=1e-12)
    np.testing.assert_allclose(out[True][2], out[False][2], atol=1e-9)
    assert out[True][3] == pytest.approx(out[False][3], abs=1e-9)


def test_a_failed_ldl_solve_is_rescued_by_gmres_on_its_factors(monkeypatch):
    """LDLᵀ does not pivot, and on the raw state of the 400-bubble Evolver foam one Newton solve is off
    (residual 45 after the solve, 0.1 after refinement): GMRES preconditioned with the same factors
    recovers it, and SuperLU (scipy.sparse.linalg, 50 ms to import) is not needed. The relaxation is the
    one the SuperLU fall-back gives: the same T1s, energy and pressures to round-off."""
    from pathlib import Path

    from mesofoam.calibrate.foam.evolver_io import read_datafile
    from mesofoam.calibrate.foam.geometry import energy
    from mesofoam.calibrate.foam.relax import relax

    path = Path(__file__).resolve().parents[1] / "data" / "evolver" / "voronoi_N400_s777.fe"
    out = {}
    for rescue in (True, False):
        if rescue:
            def no_superlu(*args, **kw):
                raise AssertionError("SuperLU was needed")
            monkeypatch.setattr(linsolve, "splu", no_superlu)  # every SuperLU factorisation goes through it
        else:
            monkeypatch.undo()
            monkeypatch.setattr(linsolve, "RESCUE_MAXITER", 0)  # straight to SuperLU, as before
        before = linsolve.stats()
        f = read_datafile(path)
        r = relax(f)
        after = linsolve.stats()
        out[rescue] = (len(r.t1s), energy(f), f.pressure.copy(),
                       after["ldl_gmres"] - before["ldl_gmres"], after["superlu_safe"] - before["superlu_safe"])
    assert out[True][3] >= 1 and out[True][4] == 0  # rescued, and the rescue is what this foam needs
    assert out[False][3] == 0 and out[False][4] >= 1
    assert out[True][0] == out[False][0] > 0
    assert out[True][1] == pytest.approx(out[False][1], rel=1e-12)
    np.testing.assert_allclose(out[True][2], out[False][2], atol=1e-9)


@pytest.mark.parametrize("mode", ["strain", "stress"])
def test_pattern_mirrors_are_those_of_a_key_search(mode, monkeypatch):
    """ldl.Pattern finds the mirror (j, i) of every off-diagonal entry of K by transposing K's numbered
    pattern; that is the binary search of the keys for the Jacobian's symmetric pattern and, through the
    search it falls back on, for a pattern that lost one entry (its mirror then absent: −1)."""
    prob, J, _ = _jacobian(mode, True, moved=0.01)
    col3 = J.indices[J.indptr[3]:J.indptr[4]]
    r = int(col3[col3 != 3][0])  # an off-diagonal entry (r, 3) of K
    C = J.tocoo()
    keep = ~((C.col == 3) & (C.row == r))
    D = sp.csc_matrix((C.data[keep], (C.row[keep], C.col[keep])), shape=J.shape)
    D.sort_indices()
    for A, absent in ((J, 0), (D, 1)):
        if absent:
            p = ldl.Pattern(A, prob.border)
        else:  # the symmetric pattern by the transpose alone: no key search
            with monkeypatch.context() as m:
                m.setattr(np, "searchsorted", lambda *a, **k: pytest.fail("searched a symmetric pattern"))
                p = ldl.Pattern(A, prob.border)
        n = A.shape[0]
        col = np.repeat(np.arange(n), np.diff(A.indptr))
        row = A.indices.astype(np.int64)
        key = col * n + row
        want = row[p.offdiag] * n + col[p.offdiag]
        at = np.minimum(np.searchsorted(key, want), len(key) - 1)
        np.testing.assert_array_equal(p.mirror, np.where(key[at] == want, at, -1))
        assert (p.mirror < 0).sum() == absent


def test_compiled_ldl_solve_equals_a_dense_solve_for_every_column_length():
    """gmres_ldl.ldl_solve (the backward solve's dot products in four partial sums, with a remainder loop)
    solves K x = q as a dense solve does, for columns of L of every length from 0 to beyond 8, with and
    without the border of one row and column."""
    from mesofoam.calibrate.foam.gmres_ldl import ldl_solve

    rng = np.random.default_rng(3)
    m = 40
    K = np.diag(rng.uniform(2.0, 3.0, m) * rng.choice([-1.0, 1.0], m))
    for j in range(m):  # column j of K below the diagonal: j % 10 entries, so L's columns take every length
        rows = rng.choice(np.arange(j + 1, m), size=min(j % 10, m - j - 1), replace=False) if j < m - 1 else []
        for i in rows:
            K[i, j] = K[j, i] = 0.1 * rng.standard_normal()
    Ks = sp.csc_matrix(K)
    F = ldl.BorderedLDL(Ks, 0)
    Lp, Li, Lx, Dinv, P, w, c, s = F.arrays()
    assert set(np.diff(Lp.astype(np.int64))) >= set(range(9))
    q = rng.standard_normal(m)
    x, out = np.empty(m), np.empty(m)
    ldl_solve(Lp, Li, Lx, Dinv, P, w, c, s, q, x, out)
    np.testing.assert_allclose(out, np.linalg.solve(K, q), rtol=0, atol=1e-12 * np.abs(out).max())
    B = np.zeros((m + 1, m + 1))  # with a border: [[K, b], [cᵀ, d]]
    B[:m, :m] = K
    B[:m, m], B[m, :m], B[m, m] = rng.standard_normal(m), rng.standard_normal(m), 5.0
    Fb = ldl.BorderedLDL(sp.csc_matrix(B), 1)
    qb = rng.standard_normal(m + 1)
    outb = np.empty(m + 1)
    ldl_solve(*Fb.arrays(), qb, np.empty(m), outb)
    np.testing.assert_allclose(outb, np.linalg.solve(B, qb), rtol=0, atol=1e-12 * np.abs(outb).max())


def test_compiled_dot_in_partial_sums_is_the_sum_for_every_length():
    """gmres_ldl._dot (four partial sums and a remainder) is the dot product for lengths 0 to 9, and a NaN or
    an inf anywhere comes out as one."""
    import numba as nb

    from mesofoam.calibrate.foam.gmres_ldl import _dot

    dot = nb.njit(lambda a, b: _dot(a, b))
    rng = np.random.default_rng(5)
    for n in range(10):
        a, b = rng.standard_normal(n), rng.standard_normal(n)
        assert dot(a, b) == pytest.approx(float(np.dot(a, b)), rel=1e-14, abs=1e-15)
        for i in range(n):
            c = a.copy()
            c[i] = np.nan
            assert np.isnan(dot(c, b))
            c[i] = np.inf
            assert not np.isfinite(dot(c, b))
    assert dot(np.zeros(0), np.zeros(0)) == 0.0


@pytest.mark.parametrize("mode", ["strain", "stress"])
def test_compiled_pattern_maps_and_symmetry_check_are_the_numpy_ones(mode):
    """``pattern_maps`` (the compiled path's ``ldl.Pattern`` and symmetry check) gives the numpy maps, array
    for array and dtype for dtype: for the Jacobian, for its pattern with entries dropped (mirrors absent:
    −1) and for a random unsymmetric pattern, with borders of 0, 1 and 3; and the same largest asymmetry,
    which the LDLᵀ refuses above ``SYMMETRY_TOL`` on either path."""
    from mesofoam.calibrate.foam import pattern_maps

    prob, J, _ = _jacobian(mode, True, moved=0.01)
    C = J.tocoo()
    keep = np.ones(J.nnz, bool)
    keep[::37] = False
    D = sp.csc_matrix((C.data[keep], (C.row[keep], C.col[keep])), shape=J.shape)
    rng = np.random.default_rng(5)
    R = (sp.random(150, 150, 0.05, random_state=rng, format="csc") + sp.eye(150)).tocsc()
    names = ("upper", "k_indptr", "k_indices", "offdiag", "mirror", "border_at", "border_row", "border_col")
    absent = 0
    for A in (J, D, R):
        A.sort_indices()
        for border in (0, 1, 3):
            a, b = ldl.Pattern(A, border), ldl.Pattern(A, border, compiled=True)
            for k in names:
                x, y = getattr(a, k), getattr(b, k)
                assert x.dtype == y.dtype, k
                np.testing.assert_array_equal(x, y, err_msg=k)
            absent += int((b.mirror < 0).sum())
            d = A.data
            want = np.abs(d[a.offdiag] - np.where(a.mirror >= 0, d[np.maximum(a.mirror, 0)], 0.0))
            assert pattern_maps.asymmetry(d, b.offdiag, b.mirror) == (want.max() if len(want) else 0.0)
    assert absent > 0  # the dropped entries' mirrors were found absent
    off = ldl.Pattern(J, prob.border).offdiag
    Jb = J.copy()
    Jb.data[off[np.argmax(np.abs(J.data[off]))]] *= 1.001  # the largest off-diagonal entry off its mirror
    for compiled in (False, True):
        ldl.BorderedLDL(J, prob.border, compiled=compiled)
        with pytest.raises(ValueError, match="not symmetric"):
            ldl.BorderedLDL(Jb, prob.border, compiled=compiled)
