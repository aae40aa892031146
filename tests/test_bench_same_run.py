"""The benchmarks' check that two creep runs from one start are the same run (benchmarks/bench_creep.py:
same_run): what it accepts and what it refuses, on runs built by hand."""
from types import SimpleNamespace as NS

import pytest

from benchmarks.bench_creep import same_run


def _run(points, t1s=((1, 2, 3, 4), 0.5), t2s=((7, 0.75),)):
    """points: (time, strain, kind); t1s: (bubble ids, time) pairs or one; t2s: (bubble id, time) pairs."""
    t1s = [t1s] if isinstance(t1s[1], float) else list(t1s)
    return NS(series=[NS(time=t, strain=g) for t, g, _ in points], kinds=[k for _, _, k in points],
              t1s=[NS(bubble_ids=b, time=t) for b, t in t1s], t2s=[NS(bubble_id=b, time=t) for b, t in t2s])


BASE = [(0.0, 0.0, "start"), (0.25, 0.001, "step"), (0.5, 0.004, "t1"), (0.75, 0.005, "t2")]


def test_the_same_run_is_the_same_run():
    r = same_run(_run(BASE), _run(BASE))
    assert r["same_run"] and r["same_events"] and r["max_strain_diff"] == 0.0


def test_two_t1s_of_one_instant_made_as_two_events_are_the_same_run_split_otherwise():
    two = [((1, 2, 3, 4), 0.5), ((2, 3, 5, 6), 0.5)]
    one = _run(BASE, two)
    split = _run(BASE[:2] + [(0.5, 0.002, "t1")] + BASE[2:], two)  # the first T1's jump alone, then both
    r = same_run(split, one)
    assert r["same_run"] and not r["same_events"]


def test_cascade_t1s_of_one_instant_found_in_another_order_are_the_same_run():
    two = [((1, 2, 3, 4), 0.5), ((2, 3, 5, 6), 0.5)]
    r = same_run(_run(BASE, two), _run(BASE, two[::-1]))
    assert r["same_run"] and not r["same_events"]


@pytest.mark.parametrize("change", ["strain", "time", "t1 bubbles", "t1 time", "t2", "t2 time", "instant"])
def test_a_different_run_is_refused(change):
    pts, t1s, t2s = list(BASE), ((1, 2, 3, 4), 0.5), ((7, 0.75),)
    if change == "strain":
        pts[2] = (0.5, 0.004 + 2e-8, "t1")
    elif change == "time":
        pts[1] = (0.25 * (1 + 1e-7), 0.001, "step")
    elif change == "t1 bubbles":
        t1s = ((1, 2, 3, 5), 0.5)
    elif change == "t1 time":
        t1s = ((1, 2, 3, 4), 0.5 + 1e-6)
    elif change == "t2":
        t2s = ((8, 0.75),)
    elif change == "t2 time":  # (a T2 at another instant of the same run: the strain alone would not tell)
        t2s = ((7, 0.25),)
    else:  # a point at an instant the other run does not have
        pts.insert(2, (0.4, 0.003, "step"))
    r = same_run(_run(BASE), _run(pts, t1s, t2s))
    assert not r["same_run"]


def test_the_benchmarks_runs_of_both_solvers_from_one_start_are_the_same_run():
    """bench_creep's own path (``_coarsen``: a copy of one started run, counting its factorisations) on a
    small foam: the fast solver and the baseline make the same run, each with its factorisations counted."""
    from benchmarks.bench_creep import _coarsen
    from mesofoam.calibrate.foam.coarsen import Coarsening
    from mesofoam.calibrate.foam.generate import voronoi_foam
    from mesofoam.calibrate.foam.relax import relax

    f = voronoi_foam(60, 3, areas="voronoi")
    relax(f, "stress", 0.0)
    c0 = Coarsening(f, "stress", 0.0).start()
    (a, sa), (b, sb) = _coarsen(c0, 0.5, 4, "fast"), _coarsen(c0, 0.5, 4, "baseline")
    assert sa["t1"] == sb["t1"] == 4 and sa["factorisations"] > 0 and sb["factorisations"] > 0
    assert same_run(a, b)["same_run"]
