"""The exact fast update with the pending sums in sub-blocks and row bands of the table (the layout
the engine uses at large L) against both per-event full-field references, on a lattice small enough
for seconds: sub-blocks and bands are set small so that every path (several sub-blocks per block,
several bands, cyclic row ranges) runs."""
import numpy as np
import pytest

from mesofoam.lattice.greens import quadrant_table, real_space_table, unfold_quadrant_ref
from mesofoam.lattice.params import LatticeParams


@pytest.mark.parametrize("L", [4, 5, 16, 25, 64])
@pytest.mark.parametrize("variant", ["fd", "continuum"])
@pytest.mark.parametrize("footprint, bulk", [(0.0, np.inf), (0.4, 3.0)])
def test_quadrant_table_holds_the_full_table(L, variant, footprint, bulk):
    """The quadrant layout against its numpy reference: unfolded by the mirror rule of its docstring
    it is the full table at every offset, to round-off (the symmetries are exact), for both kernels,
    even and odd L, with a footprint and at finite bulk modulus; and it is ~2.7x smaller."""
    t = real_space_table(L, 0.7, bulk, variant=variant, footprint=footprint)
    q = quadrant_table(t)
    assert q.dtype == np.float64 and q.size == 6 * (L // 2 + 1) ** 2
    assert np.abs(unfold_quadrant_ref(q, L) - t).max() < 1e-15 * np.abs(t).max()
    if L == 64:
        assert t.nbytes / q.nbytes > 2.5


def _run(engine_factory, model, control, sub=None, band=None, **opts):
    p = LatticeParams(G=1.0, c=1.0, lambda_mean=0.4, chi=3.0, R=1.0)
    eng = engine_factory(["coarsening_events", "stress_bias", model], params=p, options={model: opts},
                         L=32, n_events=10_000, sigma=0.05, control=control, seed=8)
    if sub is not None:
        eng.model.sub_block, eng.model.band = sub, band
    return eng.run(), eng


@pytest.mark.parametrize("control", ["stress", "strain"])
@pytest.mark.parametrize("sub, band", [(13, 5), (40, 1), (0, 1)])
def test_banded_fast_update_equals_per_event_references(engine_factory, control, sub, band):
    """1e4 events, flush every 97: same orientations, local stresses to 1e-10, final field to 1e-10
    as the per-event FFT and per-event O(N) add references, whatever the sub-blocks and bands."""
    a, ea = _run(engine_factory, "elastic_interactions", control, sub, band, flush_every=97)
    assert ea.model.sub_block == sub  # the layout under test is the one that ran
    for reference in ("per_event_fft", "per_event_add"):
        b, eb = _run(engine_factory, f"elastic_interactions_{reference}", control, flush_every=97)
        assert np.array_equal(a.alpha.values, b.alpha.values)
        for v in ("local_s1", "local_s2"):
            assert np.abs(a[v].values - b[v].values).max() < 1e-10
        assert np.abs(ea.model.field - eb.model.field).max() < 1e-10
        assert np.abs(a.strain.values - b.strain.values).max() < 1e-12
    assert a.local_s2.std() > 2 * 0.05  # interactions steer the orientations here


def test_default_blocking_equals_event_order(engine_factory):
    """The engine's own choice (kernels.blocking, flush every few L) against event order at flush 97."""
    a, ea = _run(engine_factory, "elastic_interactions", "stress")
    b, _ = _run(engine_factory, "elastic_interactions", "stress", 0, 1, flush_every=97)
    assert ea.model.block_size != 97
    assert np.array_equal(a.alpha.values, b.alpha.values)
    assert np.abs(a.local_s2.values - b.local_s2.values).max() < 1e-10
