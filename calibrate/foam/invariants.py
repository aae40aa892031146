"""The invariants every foam network keeps (topology, loops, closure, areas): one check the tests and the
coarsening's ``check`` mode call after every event."""
from __future__ import annotations

import numpy as np

from .geometry import bubble_areas
from .network import Foam, signed_chords


def check_invariants(foam: Foam, area_tol: float | None = 1e-9, areas: np.ndarray | None = None) -> None:
    """Raise AssertionError naming the first broken invariant of the network.

    Checks: three films per vertex; V − E + F = 0 (torus); every film has one bubble on each side;
    consecutive films of a loop share their vertex and every loop's chords close; all areas positive;
    sum of areas = cell area (to ``area_tol`` relative, if given). ``areas`` defaults to the exact
    circular-arc areas at the current pressures.
    """
    V, E, F = foam.n_vertices, foam.n_films, foam.n_bubbles
    assert V - E + F == 0, f"Euler characteristic V - E + F = {V - E + F}, not 0"
    try:
        foam.vertex_films()
    except ValueError as exc:
        raise AssertionError(str(exc)) from None
    eb = foam.edge_bubbles()
    assert np.all(eb >= 0), f"films {np.flatnonzero((eb < 0).any(1))[:5].tolist()} miss a bubble"
    cnt = np.bincount(np.where(foam.loops >= 0, foam.loops, ~foam.loops), minlength=E)
    assert np.all(cnt == 2), f"films {np.flatnonzero(cnt != 2)[:5].tolist()} not in exactly two loops"
    s = foam.loops
    e = np.where(s >= 0, s, ~s)
    first = np.where(s >= 0, foam.edges[e, 0], foam.edges[e, 1])
    last = np.where(s >= 0, foam.edges[e, 1], foam.edges[e, 0])
    nxt = np.arange(len(s)) + 1
    ends = foam.ptr[1:] - 1
    nxt[ends] = foam.ptr[:-1]
    assert np.all(last == first[nxt]), "consecutive films of a loop do not share a vertex"
    sc = signed_chords(foam)
    closure = np.add.reduceat(sc, foam.ptr[:-1], axis=0)
    scale = np.sqrt(foam.box.area)
    assert np.all(np.abs(closure) < 1e-9 * scale), "a bubble's chords do not close (bad period shifts)"
    if areas is None:
        areas = bubble_areas(foam)
    assert np.all(areas > 0), f"bubbles {np.flatnonzero(areas <= 0)[:5].tolist()} have area <= 0"
    if area_tol is not None:
        err = abs(areas.sum() - foam.box.area) / foam.box.area
        assert err < area_tol, f"sum of areas differs from the cell area by {err:.2e} (relative)"
