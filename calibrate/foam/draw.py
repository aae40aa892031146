"""Pictures of a foam: every film as its exact circular arc, bubbles as filled closed outlines built from
their films' arcs, the sheared periodic cell outlined, periodic images, colours by sides, pressure or area.

An arc is drawn as points that lie on the film's circle (to round-off): a film of chord c (length L,
angle φ) and signed half turning angle β (sin β = κ L / 2, κ = Δp/T) has the points

    x(u) = x_tail + L sin(β u)/sin(β) (cos(φ − β + β u), sin(φ − β + β u)),   u = 0 … 1,

at most ``MAX_TURN`` of tangent turning apart (at least ``MIN_SEGMENTS`` segments per film, so a curved
film is never drawn as its chord). Each bubble is drawn once, at the periodic image that puts the mean of
its corners inside the cell; all bubbles go into one ``PathCollection`` per image (a 10 000-bubble foam
draws in about a second). Units: lengths sqrt<A>, pressure T/sqrt<A>, area <A>.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.collections import PathCollection
from matplotlib.colors import BoundaryNorm, ListedColormap, Normalize
from matplotlib.path import Path as MPath
from matplotlib.transforms import Affine2D

from mesofoam.core.drawing import PICTURE_FORMATS, check_suffix, new_figure, save_figure
from mesofoam.core.errors import InputError

from .arcs import arc_geometry
from .geometry import bubble_areas, film_curvatures
from .network import Foam
from .state import as_foam

#: largest turning of the tangent between two drawn points of an arc (rad)
MAX_TURN = 0.06
#: fewest segments per film
MIN_SEGMENTS = 2
#: colour keys: (label of the colour bar, colour map)
COLOR_KEYS = {
    "sides": ("number of sides", "RdYlBu"),
    "pressure": (r"pressure $p$ [$T/\sqrt{\langle A\rangle}$]", "coolwarm"),
    "area": (r"area [$\langle A\rangle$]", "viridis"),
}


@dataclass
class Outlines:
    """The drawn outline of every bubble, at its home image.

    ``points`` (P, 2): the samples of every loop entry's arc in loop order, each from its start corner, its
    end corner left out (it is the next entry's start); entry k's samples are
    ``points[entry_ptr[k]:entry_ptr[k + 1]]`` and bubble b's entries are ``ptr[b]:ptr[b + 1]``.
    ``offset`` (F, 2): the period translation applied to each bubble (home image).
    """

    points: np.ndarray
    entry_ptr: np.ndarray
    ptr: np.ndarray
    offset: np.ndarray

    def bubble(self, b: int) -> np.ndarray:
        """The closed outline of bubble b (its points, first not repeated)."""
        return self.points[self.entry_ptr[self.ptr[b]]:self.entry_ptr[self.ptr[b + 1]]]

    def arc(self, k: int) -> np.ndarray:
        """Loop entry k's arc as drawn, both end corners included."""
        b = int(np.searchsorted(self.ptr, k, side="right") - 1)
        nxt = k + 1 if k + 1 < self.ptr[b + 1] else self.ptr[b]
        return np.vstack([self.points[self.entry_ptr[k]:self.entry_ptr[k + 1]], self.points[self.entry_ptr[nxt]]])

    def paths(self) -> list:
        """One closed ``matplotlib.path.Path`` per bubble."""
        starts = self.entry_ptr[self.ptr]
        return [MPath(np.vstack([self.points[a:b], self.points[a]]), closed=True)
                for a, b in zip(starts[:-1], starts[1:])]


def _ratio(beta: np.ndarray, u: np.ndarray) -> np.ndarray:
    """sin(β u) / sin(β), with its series where β is tiny (straight films)."""
    small = np.abs(beta) < 1e-4
    b = np.where(small, 1.0, beta)
    return np.where(small, u * (1.0 + beta * beta * (1.0 - u * u) / 6.0), np.sin(b * u) / np.sin(b))


def outlines(foam: Foam, max_turn: float = MAX_TURN, min_segments: int = MIN_SEGMENTS) -> Outlines:
    """Sample every bubble's outline from its films' exact arcs (vectorised over all loop entries)."""
    chords = foam.chords()
    geo = arc_geometry(chords, film_curvatures(foam))
    s = foam.loops
    e = np.where(s >= 0, s, ~s)
    sign = np.where(s >= 0, 1.0, -1.0)
    walk = sign[:, None] * chords[e]  # chord in the bubble's walking direction
    beta = sign * geo.beta[e]  # curvature, and so β, changes sign with the direction
    L = geo.L[e]
    phi = np.arctan2(walk[:, 1], walk[:, 0])
    # corners, unwrapped along each loop from its first vertex, then moved to the bubble's home image
    first = np.where(s >= 0, foam.edges[e, 0], foam.edges[e, 1])
    sides = foam.sides()
    owner = np.repeat(np.arange(foam.n_bubbles), sides)
    cs = np.cumsum(walk, axis=0)
    corner = cs - walk - np.repeat(cs[foam.ptr[:-1]] - walk[foam.ptr[:-1]], sides, axis=0)
    corner += foam.pos[first[foam.ptr[:-1]]][owner]
    mean = np.add.reduceat(corner, foam.ptr[:-1], axis=0) / sides[:, None] if foam.n_bubbles else np.zeros((0, 2))
    H = foam.box.H
    offset = -np.floor(np.linalg.solve(H, mean.T).T) @ H.T
    corner += offset[owner]
    # samples u = j / n_k, j = 0 … n_k − 1 of every entry
    n = np.clip(np.ceil(2 * np.abs(geo.beta) / max_turn), min_segments, 512).astype(np.int64)[e]
    entry_ptr = np.concatenate([[0], np.cumsum(n)])
    idx = np.repeat(np.arange(len(s)), n)
    u = (np.arange(entry_ptr[-1]) - entry_ptr[idx]) / n[idx]
    b, ang = beta[idx], phi[idx] - beta[idx] + beta[idx] * u
    r = L[idx] * _ratio(b, u)
    points = corner[idx] + r[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return Outlines(points, entry_ptr, foam.ptr.copy(), offset)


def bubble_values(foam: Foam, key: str) -> np.ndarray:
    """The per-bubble quantity a colour key names (sides, pressure T/sqrt<A>, area <A>)."""
    check_color(key)
    if key == "sides":
        return foam.sides()
    if key == "pressure":
        return foam.pressure
    return bubble_areas(foam)


def check_color(key: str) -> str:
    if key not in COLOR_KEYS:
        raise InputError(f"unknown colour key {key!r}; allowed: {', '.join(COLOR_KEYS)}")
    return key


def colour_scale(key: str, values: np.ndarray):
    """(colour map, norm, colour-bar label, ticks) for ``values`` of colour key ``key``.

    Sides: one colour per whole number, 6 in the middle of the map; pressure: symmetric about 0; area:
    from 0. ``values`` may pool several foams (frames of a movie) so they share one scale.
    """
    label, name = COLOR_KEYS[check_color(key)]
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    if key == "sides":  # whole numbers lo … hi, at least 4 … 8; 6 has the map's middle colour
        lo = int(min(4, values.min())) if values.size else 4
        hi = int(max(8, values.max())) if values.size else 8
        k = max(6 - lo, hi - 6)
        colours = matplotlib.colormaps[name].resampled(2 * k + 1)(np.arange(2 * k + 1))[lo - 6 + k: hi - 6 + k + 1]
        n = hi - lo + 1
        return ListedColormap(colours), BoundaryNorm(np.arange(lo, hi + 2) - 0.5, n), label, np.arange(lo, hi + 1)
    cmap = matplotlib.colormaps[name]
    if key == "pressure":
        m = float(np.abs(values).max()) if values.size else 0.0
        return cmap, Normalize(-m or -1.0, m or 1.0), label, None
    return cmap, Normalize(0.0, float(values.max()) if values.size and values.max() > 0 else 1.0), label, None


def image_shifts(foam: Foam, tile: int) -> np.ndarray:
    """Translations of the ``tile`` × ``tile`` periodic images drawn (the cell itself in the middle)."""
    if not (isinstance(tile, (int, np.integer)) and 1 <= tile <= 9):
        raise InputError(f"--tile must be a whole number from 1 to 9 (images per direction), got {tile}")
    r = np.arange(tile) - (tile - 1) // 2
    ij = np.stack(np.meshgrid(r, r, indexing="ij"), axis=-1).reshape(-1, 2)
    return ij @ foam.box.H.T


def cell_corners(foam: Foam) -> np.ndarray:
    """(5, 2) the cell's outline 0, a1, a1 + a2, a2, 0."""
    H = foam.box.H
    return np.array([[0, 0], H[:, 0], H[:, 0] + H[:, 1], H[:, 1], [0, 0]], float)


@dataclass
class FoamArtists:
    """What :func:`plot_foam` drew: one bubble ``PathCollection`` per periodic image, and what made it."""

    collections: list
    cell: object
    colorbar: object
    outlines: Outlines
    values: np.ndarray
    shifts: np.ndarray


def plot_foam(foam: Foam, ax, *, color: str = "sides", tile: int = 1, cell: bool = True, colorbar: bool = True,
              scale=None, linewidth: float | None = None, outline: Outlines | None = None) -> FoamArtists:
    """Draw ``foam`` into matplotlib Axes ``ax``: bubbles filled by ``color`` (sides, pressure or area), films
    as exact arcs, ``tile`` × ``tile`` periodic images, the cell outlined, a colour bar, equal aspect.

    ``scale``: a ``colour_scale`` result to use instead of the foam's own (frames sharing one scale).
    """
    values = bubble_values(foam, color)
    cmap, norm, label, ticks = scale if scale is not None else colour_scale(color, values)
    shifts = image_shifts(foam, tile)
    out = outlines(foam) if outline is None else outline
    paths = out.paths()
    lo = out.points.min(axis=0) + shifts.min(axis=0) if len(out.points) else np.zeros(2)
    hi = out.points.max(axis=0) + shifts.max(axis=0) if len(out.points) else np.ones(2)
    corners = cell_corners(foam)
    lo, hi = np.minimum(lo, corners.min(axis=0)), np.maximum(hi, corners.max(axis=0))
    if linewidth is None:  # about 4 % of a bubble's diameter on the page, in points
        bbox = ax.get_position()
        fig_w, fig_h = ax.figure.get_size_inches()
        pt_per_unit = 72 * min(bbox.width * fig_w / (hi[0] - lo[0]), bbox.height * fig_h / (hi[1] - lo[1]))
        linewidth = float(np.clip(0.04 * np.sqrt(foam.box.area / max(foam.n_bubbles, 1)) * pt_per_unit, 0.1, 1.2))
    collections = []
    for d in shifts:
        pc = PathCollection(paths, array=values, cmap=cmap, norm=norm, edgecolors="k", linewidths=linewidth,
                            transform=Affine2D().translate(*d) + ax.transData)
        ax.add_collection(pc, autolim=False)
        collections.append(pc)
    cell_line = ax.plot(corners[:, 0], corners[:, 1], color="0.2", lw=max(linewidth, 0.6), ls="--", zorder=3)[0] \
        if cell else None
    pad = 0.02 * (hi - lo).max()
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel(r"$x_1$ [$\sqrt{\langle A\rangle}$]")
    ax.set_ylabel(r"$x_2$ [$\sqrt{\langle A\rangle}$]")
    cb = None
    if colorbar and collections:
        cb = ax.figure.colorbar(collections[0], ax=ax, label=label, ticks=ticks, shrink=0.85)
    return FoamArtists(collections, cell_line, cb, out, values, shifts)


def figure_size(foam: Foam, tile: int = 1, width: float = 7.0, extra_height: float = 0.0) -> tuple[float, float]:
    """Inches for a picture of the foam ``width`` wide (colour bar included) with its cell's aspect."""
    c = cell_corners(foam)
    span = np.ptp(c, axis=0)
    return width, float(np.clip(0.82 * width * span[1] / span[0], 2.5, 2 * width)) + extra_height


def draw_foam(source, path, *, color: str = "sides", tile: int = 1, frame: int | None = None, dpi: float = 150,
              title: str | None = None) -> Path:
    """Write a picture (.png, .svg or .pdf) of a Foam, a foam Dataset, or a foam file (.fe, .dmp, .nc).

    ``frame``: which frame of a trajectory (default the last). Returns the path written. Bad input (not a
    foam, an unknown colour key or format) raises a one-line InputError before anything is written.
    """
    check_suffix(path, PICTURE_FORMATS)
    check_color(color)
    foam = as_foam(source, frame)
    image_shifts(foam, tile)
    fig = new_figure(*figure_size(foam, tile), dpi=dpi)
    ax = fig.add_subplot()
    plot_foam(foam, ax, color=color, tile=tile)
    ax.set_title(title or f"{foam.n_bubbles} bubbles, box strain γ = {foam.box.gamma:+.4f}", fontsize=10)
    return save_figure(fig, path, dpi=dpi)
