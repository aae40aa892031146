"""Starting foams: periodic Voronoi tessellations of random points and the regular honeycomb.

Every foam is built in an unsheared rectangular cell ``H0 = diag(Lx, Ly)`` (γ = 0) with straight films
and zero pressures; lengths are in units of sqrt(<A>) (mean target area 1 unless asked otherwise).

The periodic Voronoi tessellation is the dual of the periodic Delaunay triangulation, built from
``scipy.spatial.Delaunay`` of the points plus their 8 periodic images. scipy always triangulates
(qhull option ``Qt``), so every Voronoi vertex is a circumcentre of one triangle and has exactly three
films: a 4-fold vertex (4 co-circular points) comes out as two 3-fold vertices joined by a film of zero
length. Such exact degeneracies (and any inconsistency between periodic images that round-off could
cause) are detected and resolved by jittering the points deterministically (1e-7 of the spacing, drawn
from the same generator) and building again.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay

from .network import Box, Foam, polygon_areas

#: film length (units sqrt(<A>)) below which a Voronoi vertex counts as degenerate (4-fold)
DEGENERATE_LENGTH = 1e-9

_OFFSETS = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [1, -1], [-1, 1], [-1, -1]])


class _Degenerate(Exception):
    """The tessellation has a (near-)4-fold vertex or inconsistent periodic images."""


def voronoi_foam(
    n: int,
    seed,
    *,
    areas: str = "equal",
    polydispersity: float = 0.0,
    aspect: float = 1.0,
) -> Foam:
    """Periodic Voronoi foam of ``n`` uniform random points in a cell of area ``n`` (<A> = 1).

    Args:
        n: number of bubbles (>= 2).
        seed: anything ``numpy.random.default_rng`` takes; the foam is a deterministic function of it.
        areas: target areas: ``"equal"`` (1 each), ``"voronoi"`` (the Voronoi cell areas, so the
            start is at its target areas), or ``"polydisperse"`` (lognormal with relative standard
            deviation ``polydispersity``, drawn after the points, independent of the cells).
        polydispersity: relative standard deviation std(A)/<A> of the lognormal (``"polydisperse"`` only).
        aspect: Lx / Ly of the cell; Lx = sqrt(n aspect), Ly = sqrt(n / aspect).

    Target areas are rescaled to sum to the cell area exactly. Pressures are zero; films are straight.
    """
    n = int(n)
    if n < 2:
        raise ValueError(f"voronoi_foam needs n >= 2 bubbles, got {n}")
    if areas not in ("equal", "voronoi", "polydisperse"):
        raise ValueError(f"areas must be 'equal', 'voronoi' or 'polydisperse', got {areas!r}")
    if not (polydispersity >= 0.0 and np.isfinite(polydispersity)):
        raise ValueError(f"polydispersity must be a finite number >= 0, got {polydispersity}")
    if areas != "polydisperse" and polydispersity != 0.0:
        raise ValueError("polydispersity is only used with areas='polydisperse'")
    if not (aspect > 0.0 and np.isfinite(aspect)):
        raise ValueError(f"aspect must be a finite number > 0, got {aspect}")
    rng = np.random.default_rng(seed)
    Lx, Ly = np.sqrt(n * aspect), np.sqrt(n / aspect)
    points = rng.random((n, 2)) * [Lx, Ly]
    foam = _voronoi_resolving(points, Lx, Ly, rng)
    box_area = foam.box.area
    if areas == "equal":
        target = np.full(n, box_area / n)
    elif areas == "voronoi":
        target = polygon_areas(foam)
    else:
        s2 = np.log1p(polydispersity**2)
        target = rng.lognormal(-0.5 * s2, np.sqrt(s2), n)
    foam.target_area = target * (box_area / target.sum())
    return foam


def honeycomb(nx: int, ny: int, area: float = 1.0, *, row_axis: int = 2) -> Foam:
    """The regular hexagonal honeycomb of ``nx × ny`` bubbles of area ``area`` in a rectangular cell.

    ``row_axis`` is the direction of the rows of touching bubbles (nearest-neighbour lattice vector):

    * ``row_axis=2`` (default): bubble rows (columns) along x2, hexagons with two films along x1;
      ``nx`` must be even. The simple shear U2 = γ x1 of ``Box`` slides the rows along themselves
      ("shear along a row"): relaxed, E/N = sqrt(2 sqrt 3 A) sqrt(1 + γ²/4) until a film vanishes
      at γ = 2/sqrt(3) ≈ 1.1547 (T1).
    * ``row_axis=1``: rows along x1, hexagons with two films along x2; ``ny`` must be even. The same
      E/N formula holds under U2 = γ x1 (it holds for any orientation while no film vanishes), but
      the first film vanishes only at γ = 2.

    Cell side d between bubble centres: (sqrt3/2) d² = area; film length l = d/sqrt3.
    """
    nx, ny = int(nx), int(ny)
    if nx < 1 or ny < 1:
        raise ValueError(f"honeycomb needs nx, ny >= 1, got {nx}, {ny}")
    if row_axis not in (1, 2):
        raise ValueError(f"row_axis must be 1 or 2, got {row_axis}")
    if not (area > 0.0 and np.isfinite(area)):
        raise ValueError(f"area must be a finite number > 0, got {area}")
    d = np.sqrt(2.0 * area / np.sqrt(3.0))
    h = 0.5 * np.sqrt(3.0) * d
    # rows of touching bubbles along the "row" axis (spacing d), rows stacked at spacing h,
    # every other row offset by d/2; the 1/4 offsets keep vertices off the cell boundary
    n_along, n_across = (ny, nx) if row_axis == 2 else (nx, ny)
    if n_across % 2:
        raise ValueError(
            f"honeycomb with row_axis={row_axis} needs an even number of rows "
            f"({'nx' if row_axis == 2 else 'ny'} = {n_across})"
        )
    k_across, k_along = np.meshgrid(np.arange(n_across), np.arange(n_along), indexing="ij")
    along = (k_along + 0.25 + 0.5 * (k_across % 2)) * d
    across = (k_across + 0.5) * h
    if row_axis == 2:
        points = np.column_stack([across.ravel(), along.ravel()])
        Lx, Ly = nx * h, ny * d
    else:
        points = np.column_stack([along.ravel(), across.ravel()])
        Lx, Ly = nx * d, ny * h
    foam = periodic_voronoi(points, Lx, Ly)
    foam.target_area = np.full(foam.n_bubbles, foam.box.area / foam.n_bubbles)
    return foam


def _voronoi_resolving(points: np.ndarray, Lx: float, Ly: float, rng, attempts: int = 10) -> Foam:
    """``periodic_voronoi``, jittering the points (1e-7 of the spacing) until no vertex is degenerate."""
    spacing = np.sqrt(Lx * Ly / len(points))
    for _ in range(attempts):
        try:
            return periodic_voronoi(points, Lx, Ly)
        except _Degenerate:
            points = (points + 1e-7 * spacing * rng.standard_normal(points.shape)) % [Lx, Ly]
    raise RuntimeError(f"could not resolve a degenerate Voronoi tessellation in {attempts} attempts")


def periodic_voronoi(points: np.ndarray, Lx: float, Ly: float) -> Foam:
    """Periodic Voronoi foam of ``points`` (bubble i = point i) in the cell [0, Lx) × [0, Ly).

    Straight films, zero pressures, target areas = the cell areas. Raises ``_Degenerate`` when a film
    is shorter than ``DEGENERATE_LENGTH`` sqrt(<A>) (a 4-fold vertex) or the periodic images disagree.

    Only the images within a band of 4 mean spacings around the cell enter the triangulation (8× fewer
    points than all 8 images for 10 000 bubbles); the band is enough when every kept triangle's
    circumradius is smaller than it (its circle then holds no image outside the band). Otherwise, or on
    any inconsistency, the tessellation is built again from all 8 images.
    """
    points = np.asarray(points, dtype=np.float64) % [Lx, Ly]
    band = 4.0 * np.sqrt(Lx * Ly / len(points))
    if band < 0.5 * min(Lx, Ly):
        try:
            return _periodic_voronoi(points, Lx, Ly, band)
        except (_Degenerate, _BandTooNarrow):
            pass
    return _periodic_voronoi(points, Lx, Ly, np.inf)


class _BandTooNarrow(Exception):
    """A kept triangle's circle reaches beyond the band of images."""


def _periodic_voronoi(points: np.ndarray, Lx: float, Ly: float, band: float) -> Foam:
    n = len(points)
    L = np.array([Lx, Ly])
    ext = (points[None, :, :] + (_OFFSETS * L)[:, None, :]).reshape(-1, 2)  # image k = point k % n
    keep = np.flatnonzero(np.all((ext > -band) & (ext < L + band), axis=1))
    tri = keep[Delaunay(ext[keep]).simplices].astype(np.int64)  # indices into the 9n images

    # orient every triangle counter-clockwise and compute its circumcentre
    p = ext[tri]
    cw = _cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]) < 0
    tri[cw] = tri[cw][:, [0, 2, 1]]
    cc = _circumcentres(ext[tri])

    # candidates: triangles whose circumcentre is in (or within round-off of) the central cell; all of
    # them are triangles of the periodic Delaunay triangulation (3×3 images suffice, see _proof below)
    outside = np.maximum(0.0, np.maximum(-cc, cc - L)).sum(axis=1)
    cand = np.flatnonzero(outside < 1e-9 * (Lx + Ly))
    tri, cc, outside = tri[cand], cc[cand], outside[cand]
    if np.isfinite(band) and np.linalg.norm(ext[tri[:, 0]] - cc, axis=1).max() >= band:
        raise _BandTooNarrow
    base, off = tri % n, _OFFSETS[tri // n]  # (T, 3), (T, 3, 2)

    # class of a triangle modulo translations: corners as (base, offset) sorted, offsets relative
    order = _corner_order(base, off)
    b_s = np.take_along_axis(base, order, 1)
    o_s = np.take_along_axis(off, order[:, :, None], 1)
    key = np.column_stack([b_s, (o_s[:, 1:] - o_s[:, :1]).reshape(-1, 4)])
    cls = np.unique(key, axis=0, return_inverse=True)[1].ravel()
    # representative of each class: the translate whose circumcentre is (most) inside the cell
    pick = np.lexsort((outside, cls))
    rep = pick[np.r_[True, cls[pick][1:] != cls[pick][:-1]]]
    V = len(rep)
    tri, cc, base, off = tri[rep], cc[rep], base[rep], off[rep]

    # Delaunay edges of the representatives: local edge k joins corners k and k+1 (counter-clockwise)
    ca, cb = np.arange(3), (np.arange(3) + 1) % 3
    eb = np.stack([base[:, ca], base[:, cb]], axis=2).reshape(-1, 2)  # (3V, 2) bases
    eo = np.stack([off[:, ca], off[:, cb]], axis=2).reshape(-1, 2, 2)  # (3V, 2, 2) offsets
    swap = (eb[:, 0] > eb[:, 1]) | (
        (eb[:, 0] == eb[:, 1])
        & ((eo[:, 0, 0] > eo[:, 1, 0]) | ((eo[:, 0, 0] == eo[:, 1, 0]) & (eo[:, 0, 1] > eo[:, 1, 1])))
    )
    eb = np.where(swap[:, None], eb[:, ::-1], eb)
    eo = np.where(swap[:, None, None], eo[:, ::-1], eo)
    ekey = np.column_stack([eb, eo[:, 1] - eo[:, 0]])
    ukeys, einv, ecount = np.unique(ekey, axis=0, return_inverse=True, return_counts=True)
    einv = einv.ravel()
    if np.any(ecount != 2) or 3 * V != 2 * len(ukeys):
        raise _Degenerate("periodic images of the Delaunay triangulation disagree")
    E = len(ukeys)
    ent = np.argsort(einv, kind="stable").reshape(E, 2)  # the two entries (3V index) of each film
    tail_ent, head_ent = ent[:, 0], ent[:, 1]
    edges = np.column_stack([tail_ent // 3, head_ent // 3])
    # head image next to the tail: the shared Delaunay edge sits at offset eo[.,0] in both
    shift = eo[tail_ent, 0] - eo[head_ent, 0]
    if V - E + n != 0:
        raise _Degenerate(f"Euler characteristic V - E + F = {V - E + n}")

    # loops: corner j of triangle t leaves t along the film dual to its edge (j-1, j)
    entry = np.arange(3 * V)
    t_of, j_of = entry // 3, entry % 3
    film_entry = 3 * t_of + (j_of + 2) % 3
    film = einv[film_entry]
    is_tail = tail_ent[film] == film_entry
    signed = np.where(is_tail, film, ~film)
    bubble = base[t_of, j_of]
    rel = cc[t_of] - (points[bubble] + off[t_of, j_of] * L)
    angle = np.arctan2(rel[:, 1], rel[:, 0])
    order = np.lexsort((angle, bubble))
    loops = signed[order]
    ptr = np.r_[0, np.cumsum(np.bincount(bubble, minlength=n))]

    foam = Foam(
        box=Box(np.diag(L)),
        pos=cc,
        edges=edges,
        shift=shift,
        ptr=ptr,
        loops=loops,
        target_area=np.zeros(n),
        pressure=np.zeros(n),
    )
    lengths = np.linalg.norm(foam.chords(), axis=1)
    if lengths.min() < DEGENERATE_LENGTH * np.sqrt(Lx * Ly / n):
        raise _Degenerate(f"film of length {lengths.min():.1e}: a 4-fold vertex")
    # consecutive loop entries must share their vertex (the angular order is the cyclic order)
    fwd = loops >= 0
    ends = edges[np.where(fwd, loops, ~loops)]
    first_v = np.where(fwd, ends[:, 0], ends[:, 1])
    last_v = np.where(fwd, ends[:, 1], ends[:, 0])
    nxt = np.arange(len(loops)) + 1
    nxt[ptr[1:] - 1] = ptr[:-1]
    if np.any(last_v != first_v[nxt]):
        raise _Degenerate("a Voronoi cell's vertices are not in angular order")
    a = polygon_areas(foam)
    foam.target_area = a
    if np.any(a <= 0) or abs(a.sum() - Lx * Ly) > 1e-9 * Lx * Ly:
        raise _Degenerate("cell areas do not tile the box")
    return foam


def _corner_order(base: np.ndarray, off: np.ndarray) -> np.ndarray:
    """Per row, the order of the 3 corners sorted by (base, offset x, offset y)."""
    k = (base * 9 + (off[:, :, 0] + 1) * 3 + (off[:, :, 1] + 1)).astype(np.int64)
    return np.argsort(k, axis=1, kind="stable")


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _circumcentres(p: np.ndarray) -> np.ndarray:
    """Circumcentres of triangles ``p`` (T, 3, 2), computed relative to the first corner."""
    u, w = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d = 2.0 * _cross(u, w)
    uu, ww = (u * u).sum(1), (w * w).sum(1)
    cx = (w[:, 1] * uu - u[:, 1] * ww) / d
    cy = (u[:, 0] * ww - w[:, 0] * uu) / d
    return p[:, 0] + np.column_stack([cx, cy])


# _proof: a triangle of the Delaunay triangulation of the 3×3 images whose circumcentre c lies in the
# central cell is a triangle of the periodic one. If its circle held a periodic image q outside the
# 3×3 block, then |q_x - c_x| > Lx (or the same in y), and shifting q by one period towards c keeps it
# inside the circle; repeating, an image inside the 3×3 block lies inside the circle, which the
# Delaunay property of the 3×3 set forbids. Conversely every periodic triangle has a translate with
# its circumcentre in the central cell, and that translate is a Delaunay triangle of the 3×3 images.
