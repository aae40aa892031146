"""The supernodal LDLᵀ of the compiled path (calibrate/foam/supernodal.py): QDLDL's ordering and factors to
round-off, an ordering handed on across a T1 kept while its fill stays close to AMD's, failures as QDLDL's,
and factorisations that pickle and come back the same."""
import pickle

import numpy as np
import pytest
import scipy.sparse as sp

from mesofoam.calibrate.foam import ldl, linsolve
from mesofoam.calibrate.foam.equilibrium import EquilibriumProblem
from mesofoam.calibrate.foam.generate import voronoi_foam
from mesofoam.calibrate.foam.relax import relax
from mesofoam.calibrate.foam.topology import t1

supernodal = pytest.importorskip("mesofoam.calibrate.foam.supernodal")


def _jacobian(foam, mode="stress"):
    prob = EquilibriumProblem(foam, mode, 0.01, compiled=True)
    R, J, *_ = prob.evaluate(prob.pack(), jacobian=True)
    return prob, J.tocsc(), -R[prob.keep]


def _upper(J, border):
    p = ldl.pattern(J, border)
    return p, sp.csc_matrix((J.data[p.upper], p.k_indices, p.k_indptr), shape=(p.m, p.m))


@pytest.mark.parametrize("mode", ["strain", "stress"])
def test_supernodal_factors_are_qdldls(mode):
    """AMD as QDLDL orders (called in its library), postordered: the same fill; D and the solution of the
    symmetric block to round-off of QDLDL's."""
    import qdldl

    f = voronoi_foam(120, 4, areas="voronoi")
    relax(f, mode, 0.01)
    prob, J, _ = _jacobian(f, mode)
    _, K = _upper(J, prob.border)
    m = K.shape[0]
    q = qdldl.Solver(K, upper=True)
    L, D, P = q.factors()
    assert np.array_equal(supernodal.amd(K.indptr, K.indices, m), P)
    sym = supernodal.Symbolic(K.indptr, K.indices, m)
    assert sym.nnz == L.nnz and sorted(sym.perm) == list(range(m))
    Lx, Ds = supernodal.factor(sym, K.data)
    np.testing.assert_allclose(np.sort(Ds), np.sort(D), rtol=1e-9)
    b = np.random.default_rng(2).standard_normal(m)
    Kd = (K + sp.triu(K, 1).T).toarray()
    F = ldl.BorderedLDL(sp.csc_matrix(Kd), 0, compiled=True)
    np.testing.assert_allclose(F.solve(b), q.solve(b), rtol=0, atol=1e-11 * np.abs(q.solve(b)).max())
    np.testing.assert_allclose(Kd @ F.solve(b), b, rtol=0, atol=1e-10 * np.abs(b).max())


def test_a_wide_supernode_is_eliminated_in_blocks_to_the_dense_ldlt():
    """A supernode wider than ``PANEL_BLOCK`` columns (its pivots in blocks, each updating the later columns
    by one product) gives the dense LDLᵀ without pivoting of the permuted matrix, to round-off: a dense
    indefinite block of 150 unknowns coupled to a sparse chain of 300."""
    rng = np.random.default_rng(3)
    nd, nc = 150, 300
    A = rng.standard_normal((nd, nd))
    dense = A + A.T + np.diag(np.where(rng.random(nd) < 0.5, -1.0, 1.0) * 40.0)  # indefinite
    chain = sp.diags([np.full(nc - 1, -1.0), np.full(nc, 3.0), np.full(nc - 1, -1.0)], [-1, 0, 1])
    K = sp.block_diag([sp.csc_matrix(dense), chain]).tolil()
    for i, j in ((0, nd + 5), (17, nd + 100), (140, nd + 299)):
        K[i, j] = K[j, i] = 0.5
    K = sp.csc_matrix(K)
    U = sp.triu(K).tocsc()
    U.sort_indices()
    m = K.shape[0]
    sym = supernodal.Symbolic(U.indptr, U.indices, m)
    assert np.diff(sym.start).max() > 2 * supernodal.PANEL_BLOCK
    Lx, D = supernodal.factor(sym, U.data)
    Kp = K.toarray()[np.ix_(sym.perm, sym.perm)]
    Lref, Dref = np.eye(m), np.zeros(m)  # right-looking dense LDLᵀ, no pivoting
    S = Kp.copy()
    for k in range(m):
        Dref[k] = S[k, k]
        Lref[k + 1:, k] = S[k + 1:, k] / Dref[k]
        S[k + 1:, k + 1:] -= np.outer(Lref[k + 1:, k], S[k, k + 1:])
    L = sp.csc_matrix((Lx, sym.Li, sym.Lp), shape=(m, m)).toarray() + np.eye(m)
    np.testing.assert_allclose(D, Dref, rtol=1e-11)
    np.testing.assert_allclose(L, Lref, rtol=0, atol=1e-11 * np.abs(Lref).max())


def test_an_ordering_is_handed_on_across_a_t1_and_replaced_when_it_fills():
    """After a T1 (the same unknowns, another pattern) the ordering before serves: the same fill within
    FILL_SLACK, the ordering object kept, the bordered solve exact; a scrambled ordering fills far more
    and is replaced by AMD's."""
    f = voronoi_foam(120, 4, areas="voronoi")
    relax(f, "stress", 0.01)
    prob, J, b = _jacobian(f)
    before = linsolve.factorize(J, prob.border, compiled=True)
    assert before._kind == "ldl" and before.order is not None
    L = np.hypot(*f.chords().T)
    g = f.copy()
    for e in np.argsort(L):
        try:
            t1(g, int(e), 0.05)
            break
        except Exception:
            continue
    prob2, J2, b2 = _jacobian(g)
    assert J2.shape == J.shape and not np.array_equal(J2.indices, J.indices)
    after = linsolve.factorize(J2, prob2.border, compiled=True, order=before.order)
    assert after._kind == "ldl" and after.order is before.order
    x = after.solve(b2, verify=False)
    np.testing.assert_allclose(J2 @ x, b2, rtol=0, atol=1e-9 * np.abs(b2).max())
    fresh = linsolve.factorize(J2, prob2.border, compiled=True)
    assert fresh.order is not before.order
    np.testing.assert_allclose(x, fresh.solve(b2, verify=False), rtol=0, atol=1e-9 * np.abs(x).max())
    m = J.shape[0] - prob.border
    scrambled = ldl.Order(np.random.default_rng(0).permutation(m), before.order.fill)
    other = linsolve.factorize(J2, prob2.border, compiled=True, order=scrambled)
    assert other.order is not scrambled and other.order.fill <= ldl.FILL_SLACK * before.order.fill
    wrong_size = ldl.Order(np.arange(m - 3), before.order.fill)  # another topology's unknowns: ignored
    assert linsolve.factorize(J2, prob2.border, compiled=True, order=wrong_size).order is not wrong_size
    twice = np.arange(m)
    twice[5] = 6  # not a permutation (a crafted checkpoint): ignored, never indexed with
    bad = ldl.Order(twice, before.order.fill)
    assert linsolve.factorize(J2, prob2.border, compiled=True, order=bad).order is not bad
    for perm in (np.arange(m) + 1, -np.arange(m), np.arange(m).astype(float)):
        assert not ldl._is_permutation(perm, m)
    assert ldl._is_permutation(np.random.default_rng(1).permutation(m), m)


def test_a_zero_pivot_fails_and_falls_back_to_superlu():
    """No pivoting: a zero pivot in the ordering fails the supernodal factorisation as QDLDL's (ValueError),
    and linsolve.Factor then factorises by SuperLU."""
    A = sp.csc_matrix(np.array([[0.0, 1.0], [1.0, 0.0]]))
    with pytest.raises(ValueError, match="pivot"):
        ldl.BorderedLDL(A, 0, compiled=True)
    F = linsolve.factorize(A, 0, compiled=True)
    assert F._kind.startswith("superlu") and F.order is None
    np.testing.assert_allclose(F.solve(np.array([1.0, 2.0])), [2.0, 1.0])


def test_a_pickled_supernodal_factor_comes_back_in_its_ordering():
    """Pickled with its ordering (handed on, not AMD's own), a factorisation is made again in it: the same
    solution bit for bit (a resumed run repeats the uninterrupted one)."""
    f = voronoi_foam(100, 5, areas="voronoi")
    relax(f, "stress", 0.01)
    prob, J, b = _jacobian(f)
    amd_order = linsolve.factorize(J, prob.border, compiled=True).order
    m = J.shape[0] - prob.border
    rng = np.random.default_rng(1)
    perm = amd_order.perm.copy()
    i = 2 * rng.choice((m - 1) // 2, 20, replace=False)  # disjoint neighbouring pairs, swapped:
    perm[i], perm[i + 1] = perm[i + 1], perm[i].copy()  # a slightly other ordering, within the fill slack
    handed = ldl.Order(perm, amd_order.fill * 2)
    F = linsolve.factorize(J, prob.border, compiled=True, order=handed)
    assert F.order is handed
    G = pickle.loads(pickle.dumps(F))
    assert np.array_equal(G.order.perm, perm) and G.compiled
    assert np.array_equal(G.solve(b, verify=False), F.solve(b, verify=False))


def _labels(V, F, stress):
    """The unknowns of the Jacobian's symmetric block in order, as labels (("x", vertex, component),
    ("p", bubble)): the reference numbering ``order_after_removal`` must agree with."""
    from mesofoam.calibrate.foam.equilibrium import reduced_index

    red = reduced_index(V, F, stress)
    full = [("x", v, c) for v in range(V) for c in range(2)] + [("p", o) for o in range(F)] + (
        [("g",)] if stress else [])
    return [lab for lab, r in zip(full, red) if r >= 0 and lab[0] != "g"]


@pytest.mark.parametrize("dead_v, dead_b", [([3, 7], 2), ([0, 4], 0), ([1, 9], 5), ([5], 1)])
def test_an_ordering_after_a_t2_is_the_same_elimination_order_of_the_unknowns_that_remain(dead_v, dead_b):
    """``equilibrium.order_after_removal`` (as coarsen calls it) against labels: the vertices and bubble removed (vertex 0 or bubble 0
    among them: their successors become the gauge and leave too) are left out, the others keep their
    relative elimination order under their new numbers, every new unknown once, the fill scaled."""
    from mesofoam.calibrate.foam.coarsen import order_after_removal

    V, F = 12, 6
    old = _labels(V, F, True)
    perm = np.random.default_rng(len(dead_v) + dead_b).permutation(len(old))
    got = order_after_removal(ldl.Order(perm, 1000), V, F, dead_v, dead_b, True)
    vmap = {v: i for i, v in enumerate(u for u in range(V) if u not in dead_v)}
    bmap = {o: i for i, o in enumerate(u for u in range(F) if u != dead_b)}
    new = {lab: k for k, lab in enumerate(_labels(V - len(dead_v), F - 1, True))}

    def relabel(lab):
        if lab[0] == "x":
            return ("x", vmap[lab[1]], lab[2]) if lab[1] in vmap else None
        return ("p", bmap[lab[1]]) if lab[1] in bmap else None

    want = [new[r] for r in (relabel(old[k]) for k in perm) if r in new]
    assert list(got.perm) == want and ldl._is_permutation(got.perm, len(new))
    assert got.fill == 1000 * len(new) // len(old)
    same = order_after_removal(ldl.Order(perm[:-1], 1000), V, F, dead_v, dead_b, True)
    assert same.perm is not got.perm and len(same.perm) == len(old) - 1  # not this foam's: unchanged


def test_a_runs_ordering_is_handed_on_across_its_t2s():
    """In a creep run the ordering before a T2, mapped to the unknowns that remain, orders the relaxation
    after it (kept: AMD is not called) and solves exactly; AMD orders afresh only when the fill passes
    FILL_SLACK."""
    from mesofoam.calibrate.foam import coarsen

    f = voronoi_foam(120, 4, areas="voronoi")
    relax(f)
    c = coarsen.Coarsening(f, "stress", 0.03).start()
    mapped = []
    real = coarsen.order_after_removal

    def spy(*a):
        mapped.append(real(*a))
        return mapped[-1]

    coarsen.order_after_removal = spy
    try:
        kept = 0
        for _ in range(300):
            n = len(mapped)
            kind = c.advance()
            if kind == "t2" and len(mapped) > n:
                kept += c.lin.order is mapped[-1] or c.lin.anchor.order is mapped[-1]
            if kept >= 3:
                break
    finally:
        coarsen.order_after_removal = real
    assert kept >= 3
    prob, J, b = _jacobian(c.foam)
    F = linsolve.factorize(J, prob.border, compiled=True, order=c.lin.order)
    np.testing.assert_allclose(J @ F.solve(b, verify=False), b, rtol=0, atol=1e-9 * np.abs(b).max())
