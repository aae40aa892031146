"""Starting foams: periodic Voronoi tessellations and the honeycomb (topology, areas, analytic shear)."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import minimize
from scipy.spatial import ConvexHull, Voronoi

from mesofoam.calibrate.foam import generate
from mesofoam.calibrate.foam.generate import honeycomb, periodic_voronoi, voronoi_foam
from mesofoam.calibrate.foam.geometry import bubble_areas
from mesofoam.calibrate.foam.invariants import check_invariants
from mesofoam.calibrate.foam.network import polygon_areas

E_HEX = np.sqrt(2 * np.sqrt(3))  # E/N of the unit-area honeycomb, T sqrt(A)


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(4, 200),
    seed=st.integers(0, 2**32 - 1),
    mode=st.sampled_from(["equal", "voronoi", "polydisperse"]),
    pd=st.floats(0.0, 1.0),
    aspect=st.floats(0.5, 2.0),
)
def test_voronoi_invariants(n, seed, mode, pd, aspect):
    f = voronoi_foam(n, seed, areas=mode, polydispersity=pd if mode == "polydisperse" else 0.0, aspect=aspect)
    assert f.n_bubbles == n
    assert f.n_vertices - f.n_films + f.n_bubbles == 0
    assert f.n_vertices == 2 * n  # three films per vertex on a torus
    check_invariants(f, area_tol=1e-12)  # exact arc areas (straight films at equal pressure)
    np.testing.assert_allclose(bubble_areas(f), polygon_areas(f), rtol=0, atol=1e-13)
    assert f.box.area == pytest.approx(n, rel=1e-14)
    assert f.box.H0[0, 0] / f.box.H0[1, 1] == pytest.approx(aspect, rel=1e-12)
    assert abs(f.target_area.sum() - f.box.area) <= 1e-12 * f.box.area
    assert np.all(f.target_area > 0)
    assert np.all(f.sides() >= 3)
    assert np.all(f.pressure == 0) and f.box.gamma == 0
    assert np.all(np.abs(f.shift) <= 1)


def test_deterministic_in_the_seed():
    a = voronoi_foam(50, 7, areas="polydisperse", polydispersity=0.3)
    b = voronoi_foam(50, 7, areas="polydisperse", polydispersity=0.3)
    c = voronoi_foam(50, 8, areas="polydisperse", polydispersity=0.3)
    for name in ("pos", "edges", "shift", "ptr", "loops", "target_area"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.allclose(a.target_area, c.target_area)


def _scipy_cell_areas(points, Lx, Ly):
    """Voronoi cell areas of the central points from scipy.spatial.Voronoi of the 3x3 images."""
    off = np.array([(i, j) for i in (0, -1, 1) for j in (0, -1, 1)]) * [Lx, Ly]
    vor = Voronoi((points[None] + off[:, None]).reshape(-1, 2))
    return np.array([ConvexHull(vor.vertices[vor.regions[vor.point_region[i]]]).volume for i in range(len(points))])


@pytest.mark.parametrize("n, seed, aspect", [(30, 1, 1.0), (200, 2, 1.0), (120, 3, 1.7)])
def test_voronoi_areas_are_the_cell_areas(n, seed, aspect):
    f = voronoi_foam(n, seed, areas="voronoi", aspect=aspect)
    Lx, Ly = np.sqrt(n * aspect), np.sqrt(n / aspect)
    points = np.random.default_rng(seed).random((n, 2)) * [Lx, Ly]  # the same draw as voronoi_foam
    np.testing.assert_allclose(f.target_area, _scipy_cell_areas(points, Lx, Ly), rtol=1e-10)
    np.testing.assert_allclose(polygon_areas(f), f.target_area, rtol=1e-12)


def test_equal_and_polydisperse_targets():
    f = voronoi_foam(100, 4)
    np.testing.assert_allclose(f.target_area, 1.0, rtol=1e-14)
    p = voronoi_foam(4000, 5, areas="polydisperse", polydispersity=0.5)
    assert p.target_area.mean() == pytest.approx(1.0, rel=1e-12)
    assert p.target_area.std() / p.target_area.mean() == pytest.approx(0.5, rel=0.1)
    assert p.target_area.min() > 0


def test_degenerate_vertices_are_resolved():
    # a square lattice: every Voronoi vertex is 4-fold
    k = np.arange(6) + 0.5
    pts = np.array([(x, y) for x in k for y in k], dtype=float)
    with pytest.raises(generate._Degenerate):
        periodic_voronoi(pts, 6.0, 6.0)
    f = generate._voronoi_resolving(pts, 6.0, 6.0, np.random.default_rng(0))
    check_invariants(f, area_tol=1e-12)
    lengths = np.linalg.norm(f.chords(), axis=1)
    assert lengths.min() < 1e-5  # each 4-fold vertex became two 3-fold ones joined by a tiny film
    assert np.sum(lengths < 1e-5) == 36
    np.testing.assert_allclose(polygon_areas(f), 1.0, atol=1e-5)


@pytest.mark.parametrize("bad", [dict(n=1), dict(areas="lognormal"), dict(polydispersity=0.2),
                                 dict(areas="polydisperse", polydispersity=-1.0), dict(aspect=0.0)])
def test_voronoi_bad_arguments(bad):
    kw = dict(n=10, seed=0) | bad
    with pytest.raises(ValueError):
        voronoi_foam(kw.pop("n"), kw.pop("seed"), **kw)


@pytest.mark.parametrize("row_axis, nx, ny", [(2, 4, 6), (2, 6, 3), (1, 3, 4)])
@pytest.mark.parametrize("area", [1.0, 2.5])
def test_honeycomb_is_regular(row_axis, nx, ny, area):
    f = honeycomb(nx, ny, area, row_axis=row_axis)
    check_invariants(f, area_tol=1e-12)
    assert f.n_bubbles == nx * ny and np.all(f.sides() == 6)
    l = np.sqrt(2 * area / (3 * np.sqrt(3)))
    np.testing.assert_allclose(np.linalg.norm(f.chords(), axis=1), l, rtol=1e-12)
    np.testing.assert_allclose(polygon_areas(f), area, rtol=1e-12)
    np.testing.assert_allclose(f.target_area, area, rtol=1e-14)
    assert np.linalg.norm(f.chords(), axis=1).sum() / f.n_bubbles == pytest.approx(E_HEX * np.sqrt(area), rel=1e-12)
    angles = np.round(np.degrees(np.arctan2(*f.chords()[:, ::-1].T)) % 180, 6) % 180
    expected = {0.0, 60.0, 120.0} if row_axis == 2 else {30.0, 90.0, 150.0}
    assert set(angles.tolist()) == expected


def test_honeycomb_needs_even_rows():
    with pytest.raises(ValueError, match="even"):
        honeycomb(3, 4)  # row_axis=2: nx rows
    with pytest.raises(ValueError, match="even"):
        honeycomb(4, 3, row_axis=1)


def _relaxed_honeycomb(f, gamma):
    """E/N of the honeycomb at strain γ with straight films, minimised over the one free internal mode
    (a rigid shift of one vertex sublattice against the other), and the shortest film."""
    f = f.copy()
    # sublattice: the three films leave an A vertex at angles θ0 + {0, 120, 240}°, a B vertex at θ0 + 60° + ...
    vf = f.vertex_films()[:, 0]
    c = np.where((vf >= 0)[:, None], f.chords()[np.where(vf >= 0, vf, ~vf)], -f.chords()[np.where(vf >= 0, vf, ~vf)])
    a = np.degrees(np.arctan2(c[:, 1], c[:, 0])) % 120
    sub = np.abs((a - a[0] + 60) % 120 - 60) < 30
    f.box.gamma = gamma
    f.pos = f.pos @ np.array([[1.0, 0.0], [gamma, 1.0]]).T  # affine start
    base = f.pos.copy()

    def e_per_bubble(delta):
        f.pos = base + np.where(sub[:, None], delta, 0.0)
        return np.linalg.norm(f.chords(), axis=1).sum() / f.n_bubbles

    affine = e_per_bubble(np.zeros(2))
    res = minimize(e_per_bubble, np.zeros(2), method="BFGS", options=dict(gtol=1e-13))
    e_per_bubble(res.x)
    return affine, res.fun, np.linalg.norm(f.chords(), axis=1).min()


@pytest.mark.parametrize("row_axis", [2, 1])
def test_sheared_honeycomb_energy_formula(row_axis):
    """E/N = sqrt(2 sqrt3) sqrt(1 + γ²/4) under U2 = γ x1 once the vertices relax (not affinely)."""
    f = honeycomb(4, 4, row_axis=row_axis)
    for gamma in (0.3, 0.7, 1.1):
        affine, relaxed, shortest = _relaxed_honeycomb(f, gamma)
        assert relaxed == pytest.approx(E_HEX * np.sqrt(1 + gamma**2 / 4), rel=1e-10)
        assert affine > relaxed * (1 + 1e-3)
    _, _, short = _relaxed_honeycomb(f, 1.15)
    if row_axis == 2:  # sheared along its rows: a film vanishes at γ = 2/sqrt(3) (the T1)
        assert short < 3e-3
    else:
        assert short > 0.3


def test_band_of_images_gives_the_full_tessellation():
    """Triangulating only the images near the cell (the fast path) builds the same network as all 8."""
    L = np.sqrt(3000)
    pts = np.random.default_rng(5).random((3000, 2)) * L
    fast, full = generate._periodic_voronoi(pts, L, L, 4.0), generate._periodic_voronoi(pts, L, L, np.inf)
    for name in ("edges", "shift", "ptr", "loops"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(full, name))
    np.testing.assert_allclose(fast.pos, full.pos, rtol=0, atol=1e-12)
    with pytest.raises(generate._BandTooNarrow):
        generate._periodic_voronoi(pts, L, L, 0.5)
