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


# -- certified decisions through a bounded table (kernels.certified_block; L >= 512 in the engine, forced
# here with cells of 4 x 4 offsets beyond 4, so that the coarse cells, their bounds and the fall-back all run)
def _bounded(eng, shift=2, near=4):
    from mesofoam.lattice.greens import bounded_table

    m = eng.model
    T, nc, near = bounded_table(m.pairs, m.L, shift, near)
    m.certify, m.bounded = True, (T, nc, shift, near, float(np.abs(m.pairs).max()))
    return eng


@pytest.mark.parametrize("L, shift, near", [(64, 2, 8), (33, 3, 4), (1024, 4, 64)])
def test_bounded_table_bounds_every_offset(L, shift, near):
    """Every offset's cell holds the six numbers within the cell's bound (the bound is not loose: the
    largest error is within 2⁻²⁰ of it); own cells are float32(q); coarse cells are shared."""
    from mesofoam.lattice.greens import CELL_FIELDS, bounded_table

    q = quadrant_table(real_space_table(L, 0.7, 3.0, variant="fd", footprint=0.4))
    T, nc, nr = bounded_table(q, L, shift, near)
    H = L // 2
    Q = q.reshape(H + 1, H + 1, 6)
    b, a = np.meshgrid(np.arange(H + 1), np.arange(H + 1), indexing="ij")
    own = (a < nr) & (b < nr)
    k = np.where(own, b * nr + a, nr * nr + (b >> shift) * nc + (a >> shift))
    cells = T.reshape(-1, CELL_FIELDS)[k]
    err = np.abs(Q - cells[..., :6].astype(np.float64)).max(axis=-1)
    bound = cells[..., 6].astype(np.float64)
    assert T.dtype == np.float32 and nr == min(near, H + 1) and np.all(err <= bound)
    assert np.all(cells[own][:, :6] == Q[own].astype(np.float32))
    assert np.all(bound[own] <= 2.0 ** -24 * np.abs(Q[own]).max(axis=-1) * 1.0001)
    # a coarse cell's bound is the largest error over all its offsets (own ones too), to float32 rounding up
    kc = nr * nr + (b >> shift) * nc + (a >> shift)
    err_c = np.abs(Q - T.reshape(-1, CELL_FIELDS)[kc][..., :6].astype(np.float64)).max(axis=-1)
    worst = np.zeros(len(T) // CELL_FIELDS)
    np.maximum.at(worst, kc, err_c)
    used = np.unique(k[~own])
    assert np.all(T.reshape(-1, CELL_FIELDS)[used, 6] <= worst[used] * (1 + 2.0 ** -20) + 1e-300)
    assert len(T) // CELL_FIELDS < (H + 1) ** 2 / 2 ** (2 * shift) + nr * nr + 2 * (H + 1)


@pytest.mark.parametrize("control, law", [("stress", "two_state"), ("strain", "two_state"), ("stress", "halves")])
@pytest.mark.parametrize("table", [1, 7])
def test_certified_sums_equal_the_per_event_references(engine_factory, control, law, table):
    """The certified decisions on the engine's path: every orientation (the strain series to 1e-12, the
    final field to 1e-10) and every recorded local stress (to 1e-10) as the per-event references, for both
    orientation laws; with an event table of every 7th event most events are decided from the bounded
    table alone; with every event recorded the blocks go through interacting_block (EXACT_SHARE_MAX)."""
    p = LatticeParams(G=1.0, c=1.0, lambda_mean=0.4, chi=3.0, R=1.0, alpha_law=law)

    def run(model, bounded=False):
        eng = engine_factory(["coarsening_events", "stress_bias", model], params=p,
                             options={model: {"flush_every": 97}}, L=32, n_events=10_000, sigma=0.05,
                             control=control, seed=8, event_table_every=table)
        if bounded:
            _bounded(eng)
        return eng.run(), eng

    a, ea = run("elastic_interactions", bounded=True)
    b, eb = run("elastic_interactions_per_event_fft")
    assert np.array_equal(a.alpha.values, b.alpha.values)
    for v in ("local_s1", "local_s2"):
        assert np.abs(a[v].values - b[v].values).max() < 1e-10
    assert np.abs(ea.model.field - eb.model.field).max() < 1e-10
    assert np.abs(a.strain.values - b.strain.values).max() < 1e-12
    took, n = ea.model.exact_taken
    assert a.local_s2.std() > 2 * 0.05
    if table == 1:
        assert took == n == 0  # every local stress recorded: interacting_block for every block
    else:
        assert n == 10_000 and n // table <= took < n // 2  # the recorded ones, and few others


def _margin_case(law, L=64, n=400, seed=3):
    """A block whose events but the last are recorded (exact), and the last one's pending sum through the
    bounded table (cells of 4 × 4 beyond 8), its E computed here with numpy from the cells' bounds."""
    from mesofoam.lattice import kernels as K
    from mesofoam.lattice.greens import CELL_FIELDS, bounded_table

    rng = np.random.default_rng(seed)
    q = quadrant_table(real_space_table(L, 1.0, np.inf, variant="fd"))
    T, nc, nr = bounded_table(q, L, 2, 8)
    ix, iy = rng.integers(0, L, n), rng.integers(0, L, n)
    a0, u, amp = rng.random(n) * np.pi / 2, rng.random(n), np.full(n, 0.05)
    rule = K.make_rule(law, 3.0)
    args = (ix, iy, a0, u, amp, np.zeros((2, L, L)), q, T, nc, 2, nr, float(np.abs(q).max()), rule)
    out = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    K.certified_block(*args, np.array([0.0, 0.05]), 0.0, np.ones(n, bool), *out)
    e = out[0]
    dx, dy = np.abs(ix[-1] - ix[:-1]), np.abs(iy[-1] - iy[:-1])
    a, b = np.minimum(dx, L - dx), np.minimum(dy, L - dy)
    k = np.where((a < nr) & (b < nr), b * nr + a, nr * nr + (b >> 2) * nc + (a >> 2))
    E = np.sum(T.reshape(-1, CELL_FIELDS)[k, 6].astype(np.float64) * (np.abs(e[:-1, 0]) + np.abs(e[:-1, 1])))
    s1, s2, E_kernel = K.pair_sum_bounded(T, nc, 2, nr, L, ix[-1], iy[-1], ix, iy, e[:, 0], e[:, 1], 0, n - 1)
    c, sn = np.cos(2 * a0[-1]), np.sin(2 * a0[-1])
    s1, s2 = s1, s2 + 0.05
    if law == K.TWO_STATE:
        P, w = 0.5 * (1 + 3.0 * (s1 * c + s2 * sn)), 0.5 * 3.0 * (abs(c) + abs(sn))
    else:
        P, w = 0.5 * (1 + 3.0 * s2), 0.5 * 3.0
    return args, out, E, E_kernel, P, w


@pytest.mark.parametrize("law", [0, 1])
def test_certified_margin_is_the_bound_it_states(law):
    """The bound E of a pending sum is Σ bound · (|e1| + |e2|) over the cells read (numpy, from the table),
    and an event is decided from the bounded table exactly when |u − P| exceeds (|∂P/∂s1| + |∂P/∂s2|) E
    (to 1 %: the round-off terms are far smaller here): u at 0.99 of that margin takes the quadrant
    table, at 1.01 it does not; both laws."""
    from mesofoam.lattice import kernels as K

    args, out, E, E_kernel, P, w = _margin_case(law)
    assert E > 0 and abs(E_kernel - E) <= 1e-12 * E
    n = args[0].size
    assert 1e-3 < w * E < 0.1 and 0.1 < P < 0.9  # a margin to place u in, within (0, 1)
    for factor, exact_last in ((0.99, True), (1.01, False)):
        for side in (-1.0, 1.0):
            u = args[3].copy()
            u[-1] = P + side * factor * w * E
            mask = np.ones(n, bool)
            mask[-1] = False
            o = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
            took = K.certified_block(*args[:3], u, *args[4:], np.array([0.0, 0.05]), 0.0, mask, *o)
            assert took == n - 1 + exact_last
            assert o[2][-1] == (1.0 if side > 0 else -1.0) * -1.0  # u above P: the other orientation


def test_certified_block_decides_near_ties_from_the_exact_sum():
    """Where u is within 1e-11 of P, the bounded table cannot tell the orientation: the kernel takes the
    quadrant table for exactly those events (and few others) and decides as it does."""
    from mesofoam.lattice import kernels as K
    from mesofoam.lattice.greens import bounded_table

    L, n = 128, 1000
    rng = np.random.default_rng(4)
    q = quadrant_table(real_space_table(L, 1.0, np.inf, variant="fd"))
    T, nc, nr = bounded_table(q, L, 2, 16)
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
    took = K.certified_block(ix, iy, a0, u2, amp, field, q, T, nc, 2, nr, float(np.abs(q).max()), rule,
                             np.array([0.0, 0.05]), 0.0, np.zeros(n, bool), *out)
    assert np.array_equal(out[2], sign_ref)
    assert np.abs(out[0] - e_ref).max() <= 1e-15
    assert near.sum() <= took <= near.sum() + n // 50
    err = np.abs(out[1] - s_ref).max(axis=1)
    assert 1e-9 < err.max() < 1e-2 * np.abs(s_ref).max()  # the others' local stresses: the cells' error
    # ties with E = 0 (every pair in own cells of a float32 table: exact): u = P exactly is decided as the
    # quadrant table decides it, from it (the round-off slack alone sends it there)
    q32 = q.astype(np.float32)
    T32, nc32, nr32 = bounded_table(q32, L, 2, L // 2 + 1)
    assert nr32 == L // 2 + 1 and np.all(T32.reshape(-1, 8)[: nr32 * nr32, 6] == 0)  # own cells only
    o32 = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    K.interacting_block(ix, iy, a0, u, amp, field, q32, rule, np.array([0.0, 0.05]), 0.0, *o32)
    P32 = 0.5 * (1 + 3.0 * (o32[1][:, 0] * c + o32[1][:, 1] * sn))
    tie = near & (o32[2] < 0)  # u = P decides −1 (u < P fails), as these events did: the same sequence
    u3 = np.where(tie, P32, u)
    ref3 = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    K.interacting_block(ix, iy, a0, u3, amp, field, q32, rule, np.array([0.0, 0.05]), 0.0, *ref3)
    o3 = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    took = K.certified_block(ix, iy, a0, u3, amp, field, q32, T32, nc32, 2, nr32, float(np.abs(q32).max()), rule,
                             np.array([0.0, 0.05]), 0.0, np.zeros(n, bool), *o3)
    assert np.array_equal(ref3[2], o32[2]) and np.array_equal(o3[2], ref3[2])
    assert tie.sum() > 50 and took >= tie.sum()  # every tie (and maybe others) from the quadrant table


def test_certified_sums_with_the_film_length_factor_and_yielding(engine_factory):
    """With film_length_stress the eigenstrain depends on the local stress, so no event is certified (every
    one takes the exact sums); with yielding, yield events are recorded too and the recorded mask still
    picks the coarsening events of the table. Against the plain quadrant table: the same event table,
    strain series and field."""
    p = LatticeParams(G=1.0, c=1.0, lambda_mean=0.4, chi=3.0, R=1.0, sigma_y=0.3, lambda_alpha_coupling=0.5)

    def run(effects, bounded, table):
        eng = engine_factory(["coarsening_events", "stress_bias", "elastic_interactions", *effects], params=p,
                             options={"elastic_interactions": {"flush_every": 97}}, L=32, n_events=6000,
                             sigma=0.1, control="stress", seed=5, event_table_every=table)
        if bounded:
            _bounded(eng)
        return eng.run(), eng

    for effects, table in ((["film_length_stress"], 9), (["yielding"], 7)):
        a, ea = run(effects, True, table)
        b, eb = run(effects, False, table)
        assert np.array_equal(a.alpha.values, b.alpha.values) and np.array_equal(a.kind.values, b.kind.values)
        for v in ("local_s1", "local_s2", "strength"):
            assert np.abs(a[v].values - b[v].values).max() < 1e-12
        assert np.abs(a.strain.values - b.strain.values).max() < 1e-12
        assert np.abs(ea.model.field - eb.model.field).max() < 1e-12
        took, n = ea.model.exact_taken
        assert ea.model.certify and (ea.model.bounded is not None)
        if effects == ["film_length_stress"]:
            assert took == n == 0  # interacting_block for every block
        else:
            assert (a.kind.values == 1).sum() > 0  # yields happened and were recorded
            assert (a.kind.values == 0).sum() <= took < n // 2  # the recorded coarsening events, few others


def test_the_engine_certifies_from_l_512():
    from mesofoam.lattice import models

    p = LatticeParams(G=1.0, c=1.0, lambda_mean=0.4, chi=3.0, R=1.0)
    from mesofoam.lattice import kernels as K
    from mesofoam.lattice.models import Block

    rule = K.make_rule(K.TWO_STATE, 3.0)
    for precision in ("float64", "float32"):
        m = models.ElasticModel(1024, p, precision=precision, fft_backend="numpy")
        assert m.certify and m.bounded is None and m.block_size == 3 * 1024  # made at the first block
        rng = np.random.default_rng(1)
        n = 50
        ev = Block(t=np.zeros(n), a0=rng.random(n), u=rng.random(n), strength=np.ones(n), amp=np.full(n, 0.01))
        ev.ix, ev.iy = rng.integers(0, 1024, n), rng.integers(0, 1024, n)
        ev.recorded = np.zeros(n, bool)
        out = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
        m.process(ev, rule, np.zeros(2), 0.0, *out)
        T, nc, shift, near, gmax = m.bounded
        assert (shift, near) == (4, 64) and T.dtype == np.float32 and T.nbytes < 0.02 * m.pairs.size * 8
        assert gmax == np.abs(m.pairs).max() and m.exact_taken[1] == n
    assert models.ElasticModel(512, p, fft_backend="numpy").certify
    assert not models.ElasticModel(256, p, fft_backend="numpy").certify
    for cls in (models.PerEventFFTModel, models.PerEventAddModel):  # they never read the pending sums
        assert not cls(1024, p, fft_backend="numpy").certify
    assert not models.TruncatedModel(1024, p, 8, fft_backend="numpy").certify
