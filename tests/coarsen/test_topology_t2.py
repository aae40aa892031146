"""T2 (a 3- or 2-sided bubble vanishes): the network stays valid, side counts and areas as they must.

The small bubbles are built by the exact inverses of the two T2s (a vertex blown up into a triangle,
a lens put into a film), so a T2 must give back the foam's topology.
"""
import numpy as np
import pytest

from mesofoam.calibrate.foam.geometry import bubble_areas, von_neumann_residual
from mesofoam.calibrate.foam.invariants import check_invariants
from mesofoam.calibrate.foam.relax import relax
from mesofoam.calibrate.foam.topology import TopologyError, t1, t2


def _t2_and_check(foams, f, b):
    n_b = f.sides()[b]
    nb = foams.neighbours(f, b)
    ids = f.bubble_id[nb].copy()
    sides_nb = f.sides()[nb].copy()
    V, E, F = f.n_vertices, f.n_films, f.n_bubbles
    total = f.target_area.sum()
    share = f.target_area[nb] + f.target_area[b] / len(nb)
    gone = f.bubble_id[b]
    t2(f, b)
    assert (f.n_vertices, f.n_films, f.n_bubbles) == (V - 2, E - 3, F - 1)
    assert gone not in f.bubble_id
    idx = [int(np.flatnonzero(f.bubble_id == i)[0]) for i in ids]
    np.testing.assert_array_equal(f.sides()[idx], sides_nb - (1 if n_b == 3 else 2))
    np.testing.assert_allclose(f.target_area[idx], share, rtol=1e-14)
    assert f.target_area.sum() == pytest.approx(total, rel=1e-14)
    check_invariants(f, area_tol=None)  # the merged vertex moved: areas are off until relaxed
    relax(f, tol=1e-11)
    check_invariants(f, area_tol=1e-10)
    np.testing.assert_allclose(bubble_areas(f), f.target_area, atol=1e-10)
    assert np.abs(von_neumann_residual(f)).max() < 1e-8


def _across(f):
    """A vertex and a film on the periodic boundary (non-zero period shift)."""
    e = int(np.flatnonzero(np.abs(f.shift).sum(1) > 0)[0])
    return int(f.edges[e, 0]), e


def _sheared(foams, seed):
    f = foams.relaxed(40, seed)
    f.pos[:, 1] += 0.3 * f.pos[:, 0]
    f.box.gamma = 0.3
    relax(f, tol=1e-11)
    return f


@pytest.mark.parametrize("seed,v", [(0, 0), (1, 5), (2, 17), (3, "across"), (4, "sheared")])
def test_t2_of_a_triangle_undoes_its_insertion(foams, seed, v):
    f = _sheared(foams, seed) if v == "sheared" else foams.relaxed(40, seed)
    if isinstance(v, str):
        v = _across(f)[0]
    sides0 = np.sort(f.sides())
    g = f.copy()
    b = foams.insert_triangle(g, v, 0.1)
    check_invariants(g, area_tol=None)
    relax(g, tol=1e-11, lc=1e-3)  # no T1 near the new bubble: this test is about the T2
    assert g.sides()[b] == 3
    # an equilibrium curved triangle: each film turns by pi/3, so its area is 0.705 side^2
    assert bubble_areas(g)[b] == pytest.approx(g.target_area[b], abs=1e-12)
    _t2_and_check(foams, g, b)
    np.testing.assert_array_equal(np.sort(g.sides()), sides0)


@pytest.mark.parametrize("seed,e", [(0, 3), (1, 7), (2, 40), (3, "across"), (4, "sheared")])
def test_t2_of_a_lens_undoes_its_insertion(foams, seed, e):
    f = _sheared(foams, seed) if e == "sheared" else foams.relaxed(40, seed)
    if isinstance(e, str):
        e = _across(f)[1]
    sides0 = np.sort(f.sides())
    g = f.copy()
    b = foams.insert_lens(g, e)
    check_invariants(g, area_tol=None)
    relax(g, tol=1e-11, lc=1e-3)  # no T1 near the new bubble: this test is about the T2
    assert g.sides()[b] == 2
    # a lens is an exact equilibrium too: von Neumann's identity with n = 2
    assert np.abs(von_neumann_residual(g)).max() < 1e-8
    _t2_and_check(foams, g, b)
    np.testing.assert_array_equal(np.sort(g.sides()), sides0)


def test_t2_refuses_bubbles_of_four_sides(foams):
    f = foams.relaxed(40, 0)
    b = int(np.flatnonzero(f.sides() == 4)[0])
    with pytest.raises(TopologyError, match="2 or 3"):
        t2(f.copy(), b)
