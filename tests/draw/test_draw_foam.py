"""Foam pictures: one closed outline per bubble (and per periodic image), every drawn arc on its film's
circle, each bubble's inside painted its colour, the home image in the cell, the formats on disk."""
import numpy as np
import pytest

from mesofoam.calibrate.foam.draw import colour_scale, outlines, plot_foam
from mesofoam.core.drawing import new_figure


def _drawn(foam, **kw):
    fig = new_figure(6.0, 5.0, dpi=100)
    ax = fig.add_subplot()
    art = plot_foam(foam, ax, **kw)
    return fig, ax, art


def closed_outlines(ax) -> int:
    """Paths drawn in the Axes' collections that are one closed outline (one MOVETO, ends CLOSEPOLY)."""
    from matplotlib.path import Path

    n = 0
    for coll in ax.collections:
        for p in coll.get_paths():
            codes = p.codes
            n += int(codes is not None and codes[-1] == Path.CLOSEPOLY and np.sum(codes == Path.MOVETO) == 1)
    return n


@pytest.mark.parametrize("tile", [1, 2, 3])
def test_one_closed_outline_per_bubble_and_image(sheared_foam, tile):
    _, ax, art = _drawn(sheared_foam, tile=tile)
    assert closed_outlines(ax) == sheared_foam.n_bubbles * tile**2
    # the images are lattice translations of the cell
    H = sheared_foam.box.H
    frac = np.linalg.solve(H, art.shifts.T).T
    np.testing.assert_allclose(frac, np.round(frac), atol=1e-12)
    assert len({tuple(np.round(f).astype(int)) for f in frac}) == tile**2


def _circle_distance(points, a, b, kappa):
    """Distance of points from the circle of signed curvature ``kappa`` through a -> b, whose arc bulges
    to the right of a -> b for kappa > 0 (centre on the left); the straight line for kappa = 0."""
    c = b - a
    L = np.hypot(*c)
    left = np.array([-c[1], c[0]]) / L
    if abs(kappa) < 1e-7:
        return np.abs((points - a) @ left) - L * L * abs(kappa) / 8
    R = 1.0 / abs(kappa)
    centre = a + c / 2 + np.sign(kappa) * left * np.sqrt(R * R - L * L / 4)
    return np.abs(np.hypot(*(points - centre).T) - R)


def test_every_drawn_arc_lies_on_its_films_circle(sheared_foam):
    """Independent of the drawing code: walk each drawn outline from its first point by the foam's chords,
    find the corners among the drawn points, and check every point between two corners against the
    circle of curvature p_bubble − p_neighbour (Laplace) through them."""
    foam = sheared_foam
    _, ax, art = _drawn(foam)
    chords = foam.chords()
    eb = foam.edge_bubbles()
    paths = art.collections[0].get_paths()
    checked = curved = 0
    for b, path in enumerate(paths):
        pts = path.vertices[:-1]  # the closing vertex is not drawn
        loop = foam.loop(b)
        films = np.where(loop >= 0, loop, ~loop)
        walk = np.where((loop >= 0)[:, None], chords[films], -chords[films])
        corners = pts[0] + np.concatenate([[np.zeros(2)], np.cumsum(walk, axis=0)])
        np.testing.assert_allclose(corners[-1], corners[0], atol=1e-9)
        at = [int(np.argmin(np.hypot(*(pts - c).T))) for c in corners[:-1]] + [len(pts)]
        assert at[0] == 0 and np.all(np.diff(at) >= 2), "each arc needs a point between its corners"
        ring = np.vstack([pts, pts[:1]])
        for k, e in enumerate(films):
            assert np.hypot(*(ring[at[k]] - corners[k])) < 1e-9
            other = eb[e, 1] if eb[e, 0] == b else eb[e, 0]
            kappa = foam.pressure[b] - foam.pressure[other]
            seg = ring[at[k]:at[k + 1] + 1]
            d = _circle_distance(seg, corners[k], corners[k + 1], kappa)
            assert d.max() < 1e-9, (b, k, d.max())
            checked += len(seg)
            if abs(kappa) * np.hypot(*walk[k]) > 0.05:  # visibly curved: the drawing is not the chord
                c = walk[k] / np.hypot(*walk[k])
                off = (seg - corners[k]) @ np.array([-c[1], c[0]])
                assert np.abs(off).max() > 1e-3 * np.hypot(*walk[k])
                curved += 1
    assert checked > 10 * foam.n_films and curved > foam.n_films // 4


def _interior_point(poly, avoid, px_per_unit):
    """The grid point inside ``poly`` farthest from every line in ``avoid`` (its distance in pixels)."""
    from matplotlib.path import Path

    lo, hi = poly.min(axis=0), poly.max(axis=0)
    g = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], 40), np.linspace(lo[1], hi[1], 40)), -1).reshape(-1, 2)
    g = g[Path(poly).contains_points(g)]
    dist = np.full(len(g), np.inf)
    for line in avoid:
        a, b = line[:-1], line[1:]
        ab = b - a
        t = np.clip(np.einsum("pkj,kj->pk", g[:, None] - a[None], ab) / np.maximum((ab**2).sum(1), 1e-300), 0, 1)
        near = a[None] + t[..., None] * ab[None]
        dist = np.minimum(dist, np.hypot(*(g[:, None] - near).transpose(2, 0, 1)).min(axis=1))
    i = int(np.argmax(dist))
    return g[i], dist[i] * px_per_unit


@pytest.mark.parametrize("color", ["sides", "pressure", "area"])
def test_the_pixel_inside_each_bubble_has_its_colour(sheared_foam, color):
    fig, ax, art = _drawn(sheared_foam, color=color)
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())
    height = image.shape[0]
    cmap, norm, _, _ = colour_scale(color, art.values)
    out, cell = art.outlines, np.asarray(art.cell.get_xydata())
    px_per_unit = abs(ax.transData.transform([1, 0])[0] - ax.transData.transform([0, 0])[0])
    expected = {}
    for b in range(sheared_foam.n_bubbles):
        poly = out.bubble(b)
        x, margin = _interior_point(poly, [np.vstack([poly, poly[:1]]), cell], px_per_unit)
        assert margin > 4, f"bubble {b}: no point 4 px inside it"
        col, row = ax.transData.transform(x)
        got = image[height - 1 - int(row), int(col), :3].astype(int)
        want = np.round(255 * np.array(cmap(norm(art.values[b]))[:3])).astype(int)
        assert np.abs(got - want).max() <= 2, (b, got, want)
        expected[b] = tuple(want)
    assert len(set(expected.values())) > 2  # the colours tell bubbles apart


def test_each_bubble_is_drawn_at_the_image_that_puts_its_corners_mean_in_the_cell(sheared_foam):
    out = outlines(sheared_foam)
    H = sheared_foam.box.H
    for b in range(sheared_foam.n_bubbles):
        starts = out.entry_ptr[out.ptr[b]:out.ptr[b + 1]]
        frac = np.linalg.solve(H, out.points[starts].mean(axis=0))
        assert np.all((frac >= -1e-12) & (frac < 1 + 1e-12)), (b, frac)


@pytest.mark.parametrize("suffix,magic", [(".png", b"\x89PNG"), (".svg", b"<?xml"), (".pdf", b"%PDF")])
def test_draw_writes_each_format(sheared_foam, tmp_path, suffix, magic):
    from mesofoam.calibrate.foam.draw import draw_foam

    path = draw_foam(sheared_foam, tmp_path / f"foam{suffix}", tile=2, color="pressure")
    assert path.read_bytes()[:5].startswith(magic)
    assert [p.name for p in tmp_path.iterdir()] == [f"foam{suffix}"]  # no temporary file left
