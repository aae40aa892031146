"""Hard cases of coarsening: each runs to completion without NaN and with the invariants after every event."""
import numpy as np
import pytest

from mesofoam.calibrate.creep import creep
from mesofoam.calibrate.foam.coarsen import Coarsening
from mesofoam.calibrate.foam.geometry import bubble_areas, energy, stress_tensor, vertex_forces
from mesofoam.calibrate.foam.invariants import check_invariants
from mesofoam.calibrate.foam.relax import relax
from mesofoam.calibrate.foam.remap import remap_box
from mesofoam.calibrate.foam.topology import rebase_vertex
from mesofoam.calibrate.shear import strain_ramp
from mesofoam.core.errors import YieldError


def _finite(f):
    return np.all(np.isfinite(f.pos)) and np.all(np.isfinite(f.pressure)) and np.isfinite(f.box.gamma)


def _advance_checked(c, n_events=None, until=None):
    kinds = []
    while (n_events is None or sum(k != "step" for k in kinds) < n_events) and \
            (until is None or c.foam.n_bubbles > until):
        kinds.append(c.advance())
        assert _finite(c.foam)
        check_invariants(c.foam, area_tol=1e-9)
    return kinds


def test_film_of_exactly_zero_length(foams):
    """A 4-fold vertex (a film of length exactly 0) is swapped before any solve, then the run goes on."""
    f = foams.relaxed(40, 5)
    e = int(np.argmax(np.hypot(*f.chords().T) < 1))  # any film
    a, b = f.edges[e]
    rebase_vertex(f, b, f.shift[e])
    mid = 0.5 * (f.pos[a] + f.pos[b])
    f.pos[a] = f.pos[b] = mid
    assert np.hypot(*f.chords()[e]) == 0.0
    c = Coarsening(f, mode="stress", sigma=0.0, check=True).start()
    assert np.hypot(*f.chords().T).min() > 0
    _advance_checked(c, n_events=10)


def test_step_that_would_land_a_film_at_exactly_zero(foams):
    """theta close to 0: the linear prediction puts a film at (almost) zero length; the step falls back."""
    f = foams.relaxed(40, 6)
    c = Coarsening(f, mode="stress", sigma=0.0, theta=1e-9, check=True).start()
    _advance_checked(c, n_events=10)
    assert len(c.t1s) > 0


def test_two_t1s_on_adjacent_films_at_once(foams):
    """With a large lc many short films are due together, some sharing a vertex: they are done one per
    event at the same time, each with its own strain jump."""
    f = foams.relaxed(40, 7)
    c = Coarsening(f, mode="stress", sigma=0.0, lc=0.25, check=True).start()
    found = 0
    for _ in range(200):
        cand = c.t1_due(c.response())
        if len(cand) >= 2:
            ends = [set(f.edges[e].tolist()) for e in cand]
            if any(ends[i] & ends[j] for i in range(len(ends)) for j in range(i + 1, len(ends))):
                found += 1
                t0 = c.time
                assert c.advance() == "t1" and c.time == t0
                check_invariants(f, area_tol=1e-9)
                # the other film, if the first T1 left it due, is swapped next, at the same time
                if c.t1_due(c.response()):
                    assert c.advance() != "step" and c.time == t0
        c.advance()
        assert _finite(f)
        check_invariants(f, area_tol=1e-9)
        if found >= 3:
            break
    assert found >= 1


def test_triangle_vanishing_next_to_a_t1(foams):
    """A tiny triangle at the end of a short, shrinking film: the triangle goes by T2, the film by T1,
    and no T1 ever takes a side from the triangle."""
    f = foams.relaxed(60, 8)
    c0 = Coarsening(f, mode="stress", sigma=0.0).start()
    while not c0.t1_due(c0.response()):  # coarsen until a film is due for a T1
        c0.advance()
    e = c0.t1_due(c0.response())[0]
    lc = c0.params.lc
    assert np.hypot(*f.chords()[e]) < lc
    tri = foams.insert_triangle(f, int(f.edges[e, 0]), 0.8 * lc)
    relax(f, tol=1e-11, lc=1e-3)
    tri_id = f.bubble_id[tri]
    near = set(f.bubble_id[foams.neighbours(f, tri)].tolist())
    assert f.sides()[tri] == 3
    c = Coarsening(f, mode="stress", sigma=0.0, lc=lc, check=True).start()
    kinds = _advance_checked(c, n_events=6)
    assert any(r.bubble_id == tri_id for r in c.t2s)
    assert all(min(r.sides_before[:2]) >= 4 for r in c.t1s)
    assert any(set(r.bubble_ids) & near for r in c.t1s)
    assert "t1" in kinds and "t2" in kinds


def test_two_sided_bubble_coarsens_away(foams):
    f = foams.relaxed(40, 9)
    lens = foams.insert_lens(f, 11, frac=0.5)
    relax(f, tol=1e-11, lc=0.02)
    assert f.sides()[lens] == 2
    lens_id = f.bubble_id[lens]
    c = Coarsening(f, mode="stress", sigma=0.0, check=True).start()
    # a lens loses area at (π/3)(2 − 6) = −4π/3 per unit time
    t0, a0 = c.time, f.target_area[lens]
    while lens_id in f.bubble_id:
        c.advance()
        assert _finite(f)
        check_invariants(f, area_tol=1e-9)
        k = np.flatnonzero(f.bubble_id == lens_id)
        if len(k) and f.sides()[k[0]] == 2 and c.time > t0:
            assert bubble_areas(f)[k[0]] == pytest.approx(a0 - 4 * np.pi / 3 * (c.time - t0), abs=1e-9)
    rec = [r for r in c.t2s if r.bubble_id == lens_id]
    assert len(rec) == 1 and rec[0].sides == 2
    _advance_checked(c, n_events=5)


def test_very_polydisperse_foam(foams):
    f = foams.polydisperse(60, 1e3, 10)
    A = bubble_areas(f)
    assert A.max() / A.min() == pytest.approx(1e3, rel=1e-6)
    c = Coarsening(f, mode="stress", sigma=0.0, check=True).start()
    _advance_checked(c, until=45)
    assert len(c.t2s) == 15
    assert np.abs(vertex_forces(f)).max() < 1e-9


def test_remap_keeps_the_foam(foams):
    f = foams.relaxed(40, 11)
    f.pos[:, 1] += 0.8 * f.pos[:, 0]
    f.box.gamma = 0.8
    relax(f, tol=1e-12)
    before = (energy(f), bubble_areas(f), stress_tensor(f), f.chords())
    d = remap_box(f)
    assert d == pytest.approx(1.0) and f.box.gamma == pytest.approx(-0.2)
    assert energy(f) == pytest.approx(before[0], rel=1e-13)
    np.testing.assert_allclose(bubble_areas(f), before[1], atol=1e-12)
    np.testing.assert_allclose(stress_tensor(f), before[2], atol=1e-12)
    np.testing.assert_allclose(f.chords(), before[3], atol=1e-12)
    check_invariants(f, area_tol=1e-12)
    assert remap_box(f) == 0.0


def test_strain_beyond_one_with_remapping(foams):
    f = foams.relaxed(30, 12)
    r = strain_ramp(f, 1.6, 0.02)
    assert r.strain[-1] == pytest.approx(1.6, abs=1e-9)
    assert abs(f.box.gamma) <= 0.5 + 1e-12  # re-mapped twice
    assert np.all(np.isfinite(r.stress)) and r.t1s.sum() > 5
    check_invariants(f, area_tol=1e-9)
    # the stress keeps the plateau level after each re-map (no jump from the re-map itself)
    assert np.abs(np.diff(r.stress)).max() < 0.5 * r.stress.max()


@pytest.fixture(scope="module")
def foam40(foams):
    f = foams.relaxed(40, 1)
    r = strain_ramp(f.copy(), 1.0, 0.02)
    return f, r.sigma_y


def test_stress_just_below_yield_creeps(foam40):
    f, sy = foam40
    run = creep(f.copy(), 0.85 * sy, 30, check=True)
    assert run.foam.n_bubbles == 30
    np.testing.assert_allclose([p.stress for p in run.series], 0.85 * sy, atol=1e-9)
    assert run.strain > 0


@pytest.mark.parametrize("frac", [1.05, 1.5])
def test_stress_above_yield_is_detected(foam40, frac):
    f, sy = foam40
    with pytest.raises(YieldError, match="yield stress"):
        creep(f.copy(), frac * sy, 30)


def test_stress_at_95_percent_of_yield_creeps_or_yields_cleanly(foam40):
    """Close to σ_y a coarsening-driven T1 can set off flow: the run either completes with the stress
    held and the invariants after every event (check=True), or stops with a YieldError — never NaN,
    never another error, never an endless loop."""
    f, sy = foam40
    try:
        run = creep(f.copy(), 0.95 * sy, 30, check=True)
    except YieldError as exc:
        assert "yield" in str(exc)
    else:
        assert run.foam.n_bubbles == 30
        np.testing.assert_allclose([p.stress for p in run.series], 0.95 * sy, atol=1e-9)
        assert np.isfinite(run.strain)
