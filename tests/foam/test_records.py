"""The T1 table keeps a T1 whose swap survived its event and counts one swapped back (records.t1_records)."""
from types import SimpleNamespace

import numpy as np

from mesofoam.calibrate.foam.generate import voronoi_foam
from mesofoam.calibrate.foam.records import Event, Records, t1_records
from mesofoam.calibrate.foam.relax import relax
from mesofoam.calibrate.foam.topology import t1


def _foam_and_film():
    f = voronoi_foam(40, 3, areas="voronoi")
    relax(f, tol=1e-10)
    eb, n = f.edge_bubbles(), f.sides()
    ok = np.flatnonzero((n[eb[:, 0]] > 4) & (n[eb[:, 1]] > 4))
    return f, int(ok[0])


def _run(f):
    return SimpleNamespace(foam=f, strain=0.0, time=0.0, records=Records())


def test_a_surviving_t1_is_recorded_with_its_four_bubbles():
    f, e = _foam_and_film()
    pre = f.copy()
    res = t1(f, e, 0.075)
    run = _run(f)
    recs = t1_records(run, Event("t1", pre, [res], 0.0, 0.02, 0, False), 0.4)
    assert len(recs) == 1 and run.records.reverted == 0
    r = recs[0]
    ids = [int(f.bubble_id[k]) for k in (res.L, res.R, res.P, res.Q)]
    assert set(r.bubble_ids[:2]) == set(ids[:2]) and r.bubble_ids[2:] == tuple(ids[2:])
    areas = pre.target_area[[int(np.flatnonzero(pre.bubble_id == i)[0]) for i in r.bubble_ids[:2]]]
    assert areas[0] <= areas[1]  # the small bubble first
    assert r.group_size == 1 and r.shear_modulus == 0.4 and r.stress == 0.02
    assert abs(r.length - 0.075) < 0.03  # the new film, as placed (not relaxed)


def test_a_t1_swapped_back_in_its_event_is_counted_not_recorded():
    f, e = _foam_and_film()
    pre = f.copy()
    first = t1(f, e, 0.075)
    back = t1(f, e, 0.075)  # the same film swapped again: the neighbours of before
    assert {frozenset(p) for p in f.edge_bubbles().tolist()} == {frozenset(p) for p in pre.edge_bubbles().tolist()}
    run = _run(f)
    assert t1_records(run, Event("t1", pre, [first, back], 0.0, 0.0, 0, False), 0.4) == []
    assert run.records.reverted == 2


def test_local_geometry_is_the_whole_foams_of_those_bubbles():
    """A set of bubbles' areas, shear shares and own ∫ t t dl from their films alone are the whole foam's
    (``bubble_areas``, ``bubble_shear_shares``, ``bubble_film_stress``) to round-off — in a sheared cell,
    with films across its sides and curved films."""
    from mesofoam.calibrate.foam.geometry import (bubble_areas, bubble_film_stress, bubble_shear_shares,
                                                  local_geometry)

    f = voronoi_foam(60, 5, areas="voronoi")
    relax(f, tol=1e-10)
    f.box.gamma = 0.3  # sheared, not relaxed: every film curved by the pressures, chords across the sides
    f.pressure = f.pressure + np.random.default_rng(1).normal(0, 0.2, f.n_bubbles)
    whole = bubble_areas(f), bubble_shear_shares(f)
    rng = np.random.default_rng(2)
    for b in (np.arange(f.n_bubbles), rng.permutation(f.n_bubbles)[:7], np.array([3])):
        area, share, own = local_geometry(f, b)
        np.testing.assert_allclose(area, whole[0][b], rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(share, whole[1][b], rtol=1e-13, atol=1e-15)
        for k, i in enumerate(b):
            np.testing.assert_allclose(own[k] / f.box.area, bubble_film_stress(f, int(i)), rtol=1e-13, atol=1e-15)


def test_a_t1s_neighbourhood_is_the_whole_foams():
    """A T1 record's σ12 and area of its four bubbles and of their ring, and its small bubble's elongation
    angle, are those of the whole foam's geometry just before (computed from every film)."""
    from mesofoam.calibrate.foam.geometry import bubble_areas, bubble_film_stress, bubble_shear_shares
    from mesofoam.calibrate.foam.records import fold_angle

    f, e = _foam_and_film()
    pre = f.copy()
    res = t1(f, e, 0.075)
    r = t1_records(_run(f), Event("t1", pre, [res], 0.0, 0.02, 0, False), 0.4)[0]
    idx = [int(np.flatnonzero(pre.bubble_id == i)[0]) for i in r.bubble_ids]
    eb = pre.edge_bubbles()
    ring = np.setdiff1d(np.unique(eb[np.isin(eb, idx).any(axis=1)]), idx)
    area, share = bubble_areas(pre), bubble_shear_shares(pre)
    assert area[idx[0]] <= area[idx[1]]
    assert abs(r.area_core - area[idx].sum()) < 1e-13
    assert abs(r.area_ring - area[ring].sum()) < 1e-13 and len(ring) >= 8
    assert abs(r.stress_core - share[idx].sum() / area[idx].sum()) < 1e-13
    assert abs(r.stress_ring - share[ring].sum() / area[ring].sum()) < 1e-13
    _, v = np.linalg.eigh(bubble_film_stress(pre, idx[0]))
    assert abs(r.alpha_b - fold_angle(np.arctan2(v[1, -1], v[0, -1]))) < 1e-12
