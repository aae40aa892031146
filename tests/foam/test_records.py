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
