"""Each numba kernel against its numpy reference, on random data."""
import numpy as np
import pytest

from mesofoam.lattice import kernels as K
from mesofoam.lattice.fft import available, make_plan
from mesofoam.lattice.greens import fourier_kernel, quadrant_table, real_space_table


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.mark.parametrize("law", [K.TWO_STATE, K.HALVES])
@pytest.mark.parametrize("decay", [0.0, 2.0 / 16**2])
@pytest.mark.parametrize("sub, band", [(None, 0), (0, 1), (1, 1), (37, 3), (64, 9), (300, 5), (500, 2)])
@pytest.mark.parametrize("kappa", [0.0, 2.5])
def test_interacting_block_matches_reference(rng, law, decay, sub, band, kappa):
    """The original scheme (sub None: event_order_block on the full table) and the quadrant-table
    kernel in event order (sub = 0), in sub-blocks with banded sums of earlier sub-blocks (bands of 1
    to all 9 quadrant rows, sub-blocks not dividing the block) or in one sub-block: all equal the
    event-order numpy reference."""
    L, n = 16, 300
    table = real_space_table(L, variant="fd")
    q = quadrant_table(table)
    field = rng.normal(scale=0.3, size=(2, L, L))
    ix, iy = rng.integers(0, L, n), rng.integers(0, L, n)
    a0, u, amp = rng.random(n) * np.pi / 2, rng.random(n), rng.uniform(0.05, 0.2, n)
    outs = []
    for fn in ("new", K.interacting_block_ref):
        sm = np.array([0.05, 0.1])
        e, s, g = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
        args = (ix, iy, a0, u, amp, field)
        if fn != "new":
            fn(*args, table, K.make_rule(law, 2.0, kappa), sm, decay, e, s, g)
        elif sub is None:
            K.event_order_block(*args, table, K.make_rule(law, 2.0, kappa), sm, decay, e, s, g)
        else:
            K.interacting_block(*args, q, K.make_rule(law, 2.0, kappa), sm, decay, e, s, g, sub, band)
        outs.append((e, s, g, sm))
    for a, b in zip(*outs):
        assert np.allclose(a, b, rtol=0, atol=1e-12)
    assert 0.1 < np.mean(outs[0][2] > 0) < 0.9  # both outcomes occur: the test can see a wrong rule


@pytest.mark.parametrize("L", [24, 25])
@pytest.mark.parametrize("variant", ["fd", "continuum"])
def test_pair_sum_sort_by_row_and_banded_sum_match_references(rng, L, variant):
    """The pending-sum kernels against numpy (even and odd L, bands that do not divide the quadrant's
    rows; sources on every side of the targets, so that the cyclic row ranges split)."""
    ns, nt = 400, 50
    table = real_space_table(L, 0.7, variant=variant, footprint=0.3)
    q = quadrant_table(table)
    ix, iy = rng.integers(0, L, ns + nt), rng.integers(0, L, ns + nt)
    e1, e2 = rng.normal(size=ns + nt), rng.normal(size=ns + nt)
    for p0, p1 in [(0, ns), (5, 6), (7, 7), (3, 200)]:
        a = K.pair_sum(q, L, ix[-1], iy[-1], ix, iy, e1, e2, p0, p1)
        b = K.pair_sum_ref(table, ix[-1], iy[-1], ix, iy, e1, e2, p0, p1)
        assert np.allclose(a, b, rtol=1e-13, atol=1e-15)
    srt, ref = [], []
    for fn, out in ((K.sort_by_row, srt), (K.sort_by_row_ref, ref)):
        rows = np.zeros(L + 1, np.int64)
        xs, ys, e1s, e2s = np.empty(ns, np.int64), np.empty(ns, np.int64), np.empty(ns), np.empty(ns)
        fn(ix, iy, e1, e2, ns, rows, xs, ys, e1s, e2s)
        out.extend((rows, xs, ys, e1s, e2s))
    for a, b in zip(srt, ref):
        assert np.array_equal(a, b)
    rows, xs, ys, e1s, e2s = srt
    assert np.all(np.diff(ys) >= 0) and rows[-1] == ns
    want = np.zeros((nt, 2))
    K.banded_sum_ref(ix, iy, ns, ns + nt, table, rows, xs, ys, e1s, e2s, want)
    assert np.abs(want).max() > 0.1
    for band in (1, 5, 7, L // 2 + 1, 100):
        acc = np.zeros((nt, 2))
        K.banded_sum(ix, iy, ns, ns + nt, q, L, rows, xs, ys, e1s, e2s, band, acc)
        assert np.allclose(acc, want, rtol=0, atol=1e-13)


@pytest.mark.parametrize("L", [4, 16, 64, 512, 1024, 4096])
def test_blocking_bands_fit_in_l2_and_sub_blocks_only_for_large_tables(L):
    flush, sub, band = K.blocking(L)
    row = 48 * (L // 2 + 1)
    assert K.certified(L) == (L >= 512)  # where the float64 quadrant table passes 2 MiB
    assert flush == (4 if L <= 64 else 3) * L and 1 <= band and band * row <= max(K.BAND_BYTES, row)
    assert (sub == 0) == (L <= 512) and sub <= min(L, K.SUB_MAX)
    assert (K.blocking(L, float32_table=True)[1] == 0) == (L <= 1024)  # 6.3 MB of float32 in event order


@pytest.mark.parametrize("L, shift, near", [(16, 1, 2), (33, 2, 4), (64, 3, 8)])
def test_bounded_pair_sums_are_within_their_bound_of_the_reference(rng, L, shift, near):
    """pair_sum_bounded is within E (its own bound, round-off aside) of the full table's sum, and it is
    not the sum itself (the cells are coarse)."""
    from mesofoam.lattice.greens import bounded_table

    table = real_space_table(L, 0.7, 2.0, variant="fd", footprint=0.3)
    T, nc, nr = bounded_table(quadrant_table(table), L, shift, near)
    n = 500
    ix, iy = rng.integers(0, L, n), rng.integers(0, L, n)
    e1, e2 = rng.normal(size=n), rng.normal(size=n)
    for p0, p1 in [(0, n - 1), (5, 6), (7, 7)]:
        ref = np.array(K.pair_sum_ref(table, ix[-1], iy[-1], ix, iy, e1, e2, p0, p1))
        s1, s2, E = K.pair_sum_bounded(T, nc, shift, nr, L, ix[-1], iy[-1], ix, iy, e1, e2, p0, p1)
        assert np.all(np.abs(np.array([s1, s2]) - ref) <= 1.001 * E + 1e-13)
        if p1 - p0 > 100:
            assert np.abs(np.array([s1, s2]) - ref).max() > 1e-6 * E > 0  # coarse: not the sum


def test_mean_field_block_matches_reference(rng):
    n = 1000
    a0, u, amp = rng.random(n) * np.pi / 2, rng.random(n), np.full(n, 0.1)
    outs = []
    for fn in (K.mean_field_block, K.mean_field_block_ref):
        sm = np.array([0.0, 0.3])
        e, s, g = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
        fn(a0, u, amp, K.make_rule(K.TWO_STATE, 1.5, 2.0), sm, 0.01, e, s, g)
        outs.append((e, s, g, sm))
    for a, b in zip(*outs):
        assert np.allclose(a, b, rtol=0, atol=1e-12)


def test_film_length_factor_follows_the_resolved_stress(rng):
    """κ ≠ 0: |e| = amp · max(0, 1 + κ · sign · (s1 cos 2a0 + s2 sin 2a0)) event by event (clipped at 0
    where the stress opposes the film strongly), the orientation choice unchanged by κ."""
    n = 2000
    a0, u, amp = rng.random(n) * np.pi / 2, rng.random(n), rng.uniform(0.05, 0.2, n)
    out = {}
    for kappa in (0.0, 4.0):
        sm = np.array([0.1, 0.3])
        e, s, g = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
        K.mean_field_block(a0, u, amp, K.make_rule(K.TWO_STATE, 1.5, kappa), sm, 0.0, e, s, g)
        out[kappa] = e, g
    e0, g0 = out[0.0]
    e4, g4 = out[4.0]
    assert np.array_equal(g0, g4)
    res = 0.1 * np.cos(2 * a0) + 0.3 * np.sin(2 * a0)
    f = np.maximum(0.0, 1 + 4.0 * g4 * res)
    np.testing.assert_allclose(np.hypot(e4[:, 0], e4[:, 1]), amp * f, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(np.hypot(e0[:, 0], e0[:, 1]), amp, rtol=1e-13)
    assert (f == 0).any() and (f > 1.5).any()  # both the clip and the growth are exercised


def test_scatter_apply_add_shifted_and_unstable_match_references(rng):
    L = 16
    ix, iy = rng.integers(0, L, 50), rng.integers(0, L, 50)
    ix[:5], iy[:5] = 3, 4  # repeated sites must accumulate
    e = rng.normal(size=(50, 2))
    a, b = np.zeros((2, L, L)), np.zeros((2, L, L))
    K.scatter_add(ix, iy, e, a)
    K.scatter_add_ref(ix, iy, e, b)
    assert np.array_equal(a, b)

    k = fourier_kernel(L, variant="fd", deviatoric_only=True)
    spec = np.fft.rfft2(a)
    s2 = spec.copy()
    K.apply_kernel(spec, k.m11, k.m12, k.m21, k.m22)
    K.apply_kernel_ref(s2, k.m11, k.m12, k.m21, k.m22)
    assert np.allclose(spec, s2, atol=1e-13)

    t = real_space_table(L, variant="fd")
    f1, f2 = rng.normal(size=(2, 2, L, L))
    f0, f2c = f1.copy(), f1.copy()
    K.add_shifted(f1, t, 5, 11, 0.3, -0.7)
    K.add_shifted_ref(f2c, t, 5, 11, 0.3, -0.7)
    assert np.allclose(f1, f2c, atol=1e-14)
    # and the shifted real-space kernel is the FFT field of the same source
    src = np.zeros((2, L, L))
    src[0, 11, 5], src[1, 11, 5] = 0.3, -0.7
    sp = np.fft.rfft2(src)
    K.apply_kernel(sp, k.m11, k.m12, k.m21, k.m22)
    assert np.allclose(f1 - f0, np.fft.irfft2(sp, s=(L, L)), atol=1e-14)

    f3 = f1.copy()
    K.add_into(f1, f2)
    assert np.array_equal(f1, f3 + f2)

    bx, by, cx, cy = (np.empty(L * L, np.int64) for _ in range(4))
    n1 = K.find_unstable(f2, 0.1, -0.2, 1.0, bx, by)
    n2 = K.find_unstable_ref(f2, 0.1, -0.2, 1.0, cx, cy)
    assert n1 == n2 > 0 and np.array_equal(bx[:n1], cx[:n2]) and np.array_equal(by[:n1], cy[:n2])


@pytest.mark.parametrize("backend", available())
@pytest.mark.parametrize("dtype, tol", [(np.float64, 1e-12), (np.float32, 1e-5)])
def test_fft_backends_agree_with_numpy(rng, backend, dtype, tol):
    L = 32
    p = make_plan(backend, 2, L, dtype, threads=2)
    x = rng.normal(size=(2, L, L))
    p.real[...] = x
    spec = p.forward().copy()
    assert np.allclose(spec, np.fft.rfft2(x), atol=tol * L * L)
    p.inverse()
    assert np.allclose(p.real, x, atol=tol * 10)
