"""Hard cases of the bubble scale: finite results and the invariants (three films per vertex,
V − E + F = 0, areas summing to the box, positive areas, closed loops) after every step and event."""
import numpy as np
import pytest

from mesofoam.calibrate.creep import creep
from mesofoam.calibrate.foam.coarsen import Coarsening
from mesofoam.calibrate.foam.geometry import bubble_areas, vertex_forces
from mesofoam.calibrate.foam.invariants import check_invariants
from mesofoam.calibrate.foam.relax import relax
from mesofoam.calibrate.shear import strain_ramp
from mesofoam.core.errors import YieldError

pytestmark = pytest.mark.stability


def _finite(f):
    return bool(np.all(np.isfinite(f.pos)) and np.all(np.isfinite(f.pressure)) and np.isfinite(f.box.gamma))


def _advance(c, events=None, until=None, max_calls=400):
    kinds = []
    for _ in range(max_calls):
        if (events is not None and sum(k != "step" for k in kinds) >= events) or \
                (until is not None and c.foam.n_bubbles <= until):
            break
        kinds.append(c.advance())
        assert _finite(c.foam)
        check_invariants(c.foam, area_tol=1e-9)
        assert np.all(bubble_areas(c.foam) > 0)
    return kinds


def test_vanishing_triangle_and_lens_together(foams):
    """A tiny triangle and a lens in one foam both vanish by T2; the run goes on, areas conserved."""
    f = foams.relaxed(30, 21)
    tri = foams.insert_triangle(f, 5, side=0.05)
    lens = foams.insert_lens(f, 40, frac=0.5)
    relax(f, tol=1e-11, lc=0.01)
    ids = {int(f.bubble_id[tri]), int(f.bubble_id[lens])}
    area = f.box.area
    c = Coarsening(f, mode="stress", sigma=0.0, check=True).start()
    _advance(c, events=8)
    assert not ids & set(f.bubble_id.tolist())
    assert {r.sides for r in c.t2s if r.bubble_id in ids} <= {2, 3}
    assert bubble_areas(f).sum() == pytest.approx(area, rel=1e-12)


def test_extreme_polydispersity_area_ratio_1e3(foams):
    f = foams.polydisperse(40, 1e3, 3)
    A = bubble_areas(f)
    assert A.max() / A.min() == pytest.approx(1e3, rel=1e-6)
    c = Coarsening(f, mode="stress", sigma=0.02, check=True).start()
    _advance(c, until=34)
    assert f.n_bubbles == 34 and np.abs(vertex_forces(f)).max() < 1e-9


def test_large_strain_ramp_three(foams):
    """A strain ramp to γ = 3 (five re-maps): stress stays finite and bounded, invariants hold."""
    f = foams.relaxed(20, 22)
    r = strain_ramp(f, 3.0, 0.05)
    assert r.strain[-1] == pytest.approx(3.0, abs=1e-9) and abs(f.box.gamma) <= 0.5 + 1e-12
    assert np.all(np.isfinite(r.stress)) and np.abs(r.stress).max() < 1.0
    check_invariants(f, area_tol=1e-9)


@pytest.fixture(scope="module")
def foam20(foams):
    f = foams.relaxed(20, 23)
    return f, strain_ramp(f.copy(), 1.0, 0.02).sigma_y


@pytest.mark.parametrize("frac", [0.0, -0.5, 0.5, 0.8])
def test_creep_at_zero_negative_and_near_yield_stress(foam20, frac):
    """σ = 0, −0.5 σ_y, 0.5 σ_y, 0.8 σ_y: the stress is held at every point, the strain is finite and
    follows the sign of σ."""
    f, sy = foam20
    run = creep(f.copy(), frac * sy, 14, check=True)
    assert run.foam.n_bubbles == 14 and _finite(run.foam)
    np.testing.assert_allclose([p.stress for p in run.series], frac * sy, atol=1e-9)
    if frac:
        assert np.sign(run.strain - run.series[0].strain) == np.sign(frac)


def test_creep_above_yield_is_an_error_not_a_loop(foam20):
    f, sy = foam20
    with pytest.raises(YieldError):
        creep(f.copy(), 1.3 * sy, 14)
