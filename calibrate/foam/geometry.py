"""Exact circular-arc geometry of a whole foam: areas, energy, forces, stress (Eq. 5), von Neumann; and of a
few of its bubbles from their own films (:func:`local_geometry`).

All functions take a :class:`~mesofoam.calibrate.foam.network.Foam` at its current positions, box strain and
pressures (films are arcs of curvature Δp/T, T = 1). Units: lengths sqrt<A>, stress T/sqrt<A>.
"""
from __future__ import annotations

import numpy as np

from .arcs import ArcGeometry, arc_geometry, stress_integrals
from .network import Foam, polygon_areas, shoelace


def film_curvatures(foam: Foam, eb: np.ndarray | None = None) -> np.ndarray:
    """Signed curvature κ_e = (p_left − p_right)/T of every film (Laplace), or of the films whose (left,
    right) bubbles are the rows of ``eb`` (e.g. some rows of ``foam.edge_bubbles()``)."""
    eb = foam.edge_bubbles() if eb is None else eb
    return foam.pressure[eb[:, 0]] - foam.pressure[eb[:, 1]]


def foam_arcs(foam: Foam, derivatives: bool = False) -> ArcGeometry:
    return arc_geometry(foam.chords(), film_curvatures(foam), derivatives)


def loop_signs(foam: Foam) -> tuple[np.ndarray, np.ndarray]:
    """(film index, ±1) of every loop entry."""
    s = foam.loops
    return np.where(s >= 0, s, ~s), np.where(s >= 0, 1.0, -1.0)


def bubble_areas(foam: Foam, geo: ArcGeometry | None = None) -> np.ndarray:
    """Exact area of each bubble: its chord polygon plus the signed circular segments of its films."""
    geo = foam_arcs(foam) if geo is None else geo
    e, sign = loop_signs(foam)
    seg = np.add.reduceat(sign * geo.seg_area[e], foam.ptr[:-1]) if foam.n_bubbles else np.zeros(0)
    return polygon_areas(foam) + seg


def film_lengths(foam: Foam) -> np.ndarray:
    return foam_arcs(foam).length


def energy(foam: Foam) -> float:
    """Total film length (T = 1): the foam's interfacial energy."""
    return float(foam_arcs(foam).length.sum())


def vertex_forces(foam: Foam, geo: ArcGeometry | None = None) -> np.ndarray:
    """(V, 2) sum of the three unit tangents leaving each vertex (T = 1): zero at equilibrium."""
    geo = foam_arcs(foam) if geo is None else geo
    F = np.zeros((foam.n_vertices, 2))
    np.add.at(F, foam.edges[:, 0], geo.t_tail)
    np.add.at(F, foam.edges[:, 1], geo.t_head)
    return F


def stress_tensor(foam: Foam, geo: ArcGeometry | None = None, pressure_term: bool = True) -> np.ndarray:
    """Eq. 5 plus the isotropic pressure term: σ = (T/A) Σ ∫ t t dl − (Σ_b p_b A_b / A) I.

    Exact arc integrals. Returns a (2, 2) array in units of T/sqrt<A>.
    """
    geo = foam_arcs(foam) if geo is None else geo
    A = foam.box.area
    sig = stress_integrals(geo).sum(axis=0) / A
    if pressure_term:
        sig -= np.eye(2) * float(np.dot(foam.pressure, bubble_areas(foam, geo))) / A
    return sig


def bubble_film_stress(foam: Foam, b: int, geo: ArcGeometry | None = None, tt: np.ndarray | None = None) -> np.ndarray:
    """One bubble's own contribution to Eq. 5: (T/A) Σ over its films of ∫ t t dl (2×2); ``tt``: the films'
    ``stress_integrals`` if already computed."""
    e, _ = loop_signs(foam)
    films = e[foam.ptr[b]:foam.ptr[b + 1]]
    if tt is None:
        tt = stress_integrals(foam_arcs(foam) if geo is None else geo)
    return tt[films].sum(axis=0) / foam.box.area


def bubble_shear_shares(foam: Foam, geo: ArcGeometry | None = None, tt: np.ndarray | None = None) -> np.ndarray:
    """The share of the foam's shear stress σ12 each bubble carries (T = 1, units sqrt<A>): half of
    ∫ t1 t2 dl over each of its films (a film is shared by two bubbles). Summed over all bubbles and
    divided by the box area it is σ12 of Eq. 5 (the pressure term is isotropic: no σ12); summed over a
    set of bubbles and divided by their area, the shear stress that set carries. ``tt``: the films'
    ``stress_integrals`` if already computed."""
    if tt is None:
        tt = stress_integrals(foam_arcs(foam) if geo is None else geo)
    e, _ = loop_signs(foam)
    return 0.5 * np.add.reduceat(tt[e, 0, 1], foam.ptr[:-1])


def local_geometry(foam: Foam, bubbles, eb: np.ndarray | None = None):
    """(area, shear share, own ∫ t t dl) of the bubbles ``bubbles`` (indices) alone, from their own films (with
    ``eb`` given, at their cost, not the foam's). The area (<A>) as :func:`bubble_areas`, the share (sqrt<A>) as
    :func:`bubble_shear_shares`, the (2, 2) sum of ∫ t t dl over the bubble's films (sqrt<A>; over the box
    area, :func:`bubble_film_stress`); the same formulas, to round-off (the shoelace here is unwrapped
    over each loop alone). ``eb``: ``foam.edge_bubbles()`` if known."""
    b = np.asarray(bubbles, np.int64)
    ptr = foam.ptr
    n = ptr[b + 1] - ptr[b]
    first = np.cumsum(n) - n  # each bubble's first entry in the gathered loops
    s = foam.loops[np.repeat(ptr[b] - first, n) + np.arange(n.sum())]
    e = np.where(s >= 0, s, ~s)
    eb = foam.edge_bubbles() if eb is None else eb
    c = foam.chords(films=e)
    geo = arc_geometry(c, film_curvatures(foam, eb[e]))
    tt = stress_integrals(geo)
    sign = np.where(s >= 0, 1.0, -1.0)
    area = shoelace(sign[:, None] * c, first, n) + np.add.reduceat(sign * geo.seg_area, first)
    return area, 0.5 * np.add.reduceat(tt[:, 0, 1], first), np.add.reduceat(tt, first, axis=0)


def von_neumann_residual(foam: Foam, geo: ArcGeometry | None = None) -> np.ndarray:
    """Σ_j (p_i − p_j) l_ij − (π/3)(6 − n_i) for every bubble: zero at equilibrium with arcs."""
    geo = foam_arcs(foam) if geo is None else geo
    eb = foam.edge_bubbles()
    dp_l = (foam.pressure[eb[:, 0]] - foam.pressure[eb[:, 1]]) * geo.length
    e, sign = loop_signs(foam)
    s = np.add.reduceat(sign * dp_l[e], foam.ptr[:-1])
    return s - np.pi / 3 * (6 - foam.sides())


def area_rates(foam: Foam, kappa_gas: float = 1.0, geo: ArcGeometry | None = None) -> np.ndarray:
    """Gas diffusion dA_i/dt = −κ Σ_j (p_i − p_j) l_ij (units <A> per unit time)."""
    geo = foam_arcs(foam) if geo is None else geo
    eb = foam.edge_bubbles()
    dp_l = (foam.pressure[eb[:, 0]] - foam.pressure[eb[:, 1]]) * geo.length
    e, sign = loop_signs(foam)
    return -kappa_gas * np.add.reduceat(sign * dp_l[e], foam.ptr[:-1])
