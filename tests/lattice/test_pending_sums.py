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


# -- split tables: float32 hi, lo certified (kernels.certified_block; L = 1024 in the engine, forced here)
def _split(eng):
    from mesofoam.lattice.greens import split_table

    m = eng.model
    m.hi, m.lo = split_table(m.pairs)
    m.split, m.pairs = True, None
    return eng


def test_split_tables_are_the_table_to_2e_48():
    t = real_space_table(64, 0.7, 3.0, variant="fd", footprint=0.4)
    from mesofoam.lattice.greens import split_table

    q = quadrant_table(t)
    hi, lo = split_table(q)
    assert hi.dtype == lo.dtype == np.float32 and hi.nbytes == q.nbytes // 2
    assert np.all(np.abs(q - hi) <= 2.0 ** -24 * np.abs(q))
    assert np.all(np.abs(q - (hi.astype(np.float64) + lo)) <= 2.0 ** -48 * np.abs(q))
    assert np.abs(q - hi).max() > 2.0 ** -30 * np.abs(q).max()  # hi alone is not exact: lo matters


@pytest.mark.parametrize("control", ["stress", "strain"])
@pytest.mark.parametrize("table", [1, 7])
def test_split_tables_equal_the_per_event_references(engine_factory, control, table):
    """The split tables on the engine's path: every orientation (the strain series to 1e-12, the final
    field to 1e-10) and every recorded local stress (to 1e-10) as the per-event references; with an event
    table of every 7th event most events are decided from the float32 table alone."""
    p = LatticeParams(G=1.0, c=1.0, lambda_mean=0.4, chi=3.0, R=1.0)

    def run(model, split=False):
        eng = engine_factory(["coarsening_events", "stress_bias", model], params=p,
                             options={model: {"flush_every": 97}}, L=32, n_events=10_000, sigma=0.05,
                             control=control, seed=8, event_table_every=table)
        if split:
            _split(eng)
        return eng.run(), eng

    a, ea = run("elastic_interactions", split=True)
    b, eb = run("elastic_interactions_per_event_fft")
    assert np.array_equal(a.alpha.values, b.alpha.values)
    for v in ("local_s1", "local_s2"):
        assert np.abs(a[v].values - b[v].values).max() < 1e-10
    assert np.abs(ea.model.field - eb.model.field).max() < 1e-10
    assert np.abs(a.strain.values - b.strain.values).max() < 1e-12
    took, n = ea.model.lo_taken
    assert n == 10_000 and a.local_s2.std() > 2 * 0.05
    if table == 1:
        assert took == n  # every local stress recorded: every event exact
    else:
        assert n // table <= took < n // 2  # the recorded ones, and few others


def test_certified_block_decides_near_ties_from_the_exact_sum():
    """Where u is within 1e-11 of P, the float32 table cannot tell the orientation: the kernel takes the
    lo table for exactly those events and decides as the float64 table does; elsewhere it needs no lo."""
    from mesofoam.lattice import kernels as K
    from mesofoam.lattice.greens import split_table

    L, n = 32, 3000
    rng = np.random.default_rng(4)
    q = quadrant_table(real_space_table(L, 1.0, np.inf, variant="fd"))
    hi, lo = split_table(q)
    ix, iy = rng.integers(0, L, n), rng.integers(0, L, n)
    a0, u, amp = rng.random(n) * np.pi / 2, rng.random(n), np.full(n, 0.05)
    field = np.zeros((2, L, L))
    rule = K.make_rule(K.TWO_STATE, 3.0)

    def reference(u):
        out = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
        K.interacting_block(ix, iy, a0, u, amp, field, q, rule, np.array([0.0, 0.05]), 0.0, *out)
        return out

    e, s, sign = reference(u)
    c, sn = np.cos(2 * a0), np.sin(2 * a0)
    P = np.clip(0.5 * (1 + 3.0 * (s[:, 0] * c + s[:, 1] * sn)), 0, 1)
    near = rng.random(n) < 0.3
    near &= (P > 1e-6) & (P < 1 - 1e-6)
    u2 = np.where(near, P - sign * 1e-11, u)  # the same side of P as before, by 1e-11
    e_ref, s_ref, sign_ref = reference(u2)
    assert np.array_equal(sign_ref, sign)
    out = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    took = K.certified_block(ix, iy, a0, u2, amp, field, hi, lo, rule, np.array([0.0, 0.05]), 0.0,
                             np.zeros(n, bool), *out)
    assert np.array_equal(out[2], sign_ref)
    assert np.abs(out[0] - e_ref).max() <= 1e-15
    assert near.sum() <= took <= near.sum() + n // 100
    err = np.abs(out[1] - s_ref).max(axis=1)
    assert err.max() < 1e-7 * np.abs(s_ref).max()  # the others' local stresses: hi's error only


def test_split_tables_with_the_film_length_factor_and_yielding(engine_factory):
    """With film_length_stress the eigenstrain depends on the local stress, so every event takes hi + lo;
    with yielding, yield events are recorded too and the recorded mask still picks the coarsening events
    of the table. Against the float64 table: the same event table, strain series and field."""
    p = LatticeParams(G=1.0, c=1.0, lambda_mean=0.4, chi=3.0, R=1.0, sigma_y=0.3, lambda_alpha_coupling=0.5)

    def run(effects, split, table):
        eng = engine_factory(["coarsening_events", "stress_bias", "elastic_interactions", *effects], params=p,
                             options={"elastic_interactions": {"flush_every": 97}}, L=32, n_events=6000,
                             sigma=0.1, control="stress", seed=5, event_table_every=table)
        if split:
            _split(eng)
        return eng.run(), eng

    for effects, table in ((["film_length_stress"], 9), (["yielding"], 7)):
        a, ea = run(effects, True, table)
        b, eb = run(effects, False, table)
        assert np.array_equal(a.alpha.values, b.alpha.values) and np.array_equal(a.kind.values, b.kind.values)
        for v in ("local_s1", "local_s2", "strength"):
            assert np.abs(a[v].values - b[v].values).max() < 1e-12
        assert np.abs(a.strain.values - b.strain.values).max() < 1e-12
        assert np.abs(ea.model.field - eb.model.field).max() < 1e-12
        took, n = ea.model.lo_taken
        if effects == ["film_length_stress"]:
            assert took == n == 6000
        else:
            assert (a.kind.values == 1).sum() > 0  # yields happened and were recorded
            assert took == (a.kind.values == 0).sum() < n // 2  # the recorded coarsening events only


def test_the_engine_splits_the_tables_at_l_1024_in_float64_only(monkeypatch):
    from mesofoam.lattice import models
    from mesofoam.lattice.greens import split_table

    p = LatticeParams(G=1.0, c=1.0, lambda_mean=0.4, chi=3.0, R=1.0)
    m = models.ElasticModel(1024, p, fft_backend="numpy")
    assert m.split and m.pairs is None and m.hi.dtype == np.float32 and m.block_size == 3 * 1024
    assert not models.ElasticModel(1024, p, precision="float32", fft_backend="numpy").split
    assert not models.ElasticModel(512, p, fft_backend="numpy").split
    for cls in (models.PerEventFFTModel, models.PerEventAddModel):  # they never read the pending sums
        assert not cls(1024, p, fft_backend="numpy").split
    assert not models.TruncatedModel(1024, p, 8, fft_backend="numpy").split
    # a table float32 cannot hold relatively (subnormal entries) is not split: float64, in sub-blocks
    with pytest.raises(ValueError, match="normal range"):
        split_table(np.array([1.0, 1e-40, 0.0]))

    def refuse(q):
        raise ValueError("below float32's normal range")
    monkeypatch.setattr(models, "split_table", refuse)
    m = models.ElasticModel(1024, p, fft_backend="numpy")
    assert not m.split and m.pairs is not None and m.sub_block == 1024 and m.block_size == 3 * 1024
