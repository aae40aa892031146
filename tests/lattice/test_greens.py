"""Green's function kernels: reference values, sum rules, an independent Navier solve, the far field."""
import numpy as np
import pytest

from mesofoam.lattice.greens import far_field, fourier_kernel, kappa_prime, real_space_table


@pytest.mark.parametrize("variant, g0", [("continuum", -(np.pi - 2) / 2), ("fd", -2 / np.pi)])
def test_self_stress_matches_reference(variant, g0):
    # reference/README.md: G(r = 0) of the s2←e2 kernel in units of 2μ at L = 256
    t = real_space_table(256, mu=1.0, variant=variant)
    assert t[0, 0, 3] / 2 == pytest.approx(g0, abs=5e-5)   # finite-L error here is O(1/L²) ≈ 2e-5
    # the s1←e1 kernel is its 45° rotation: together they sum to −2μ (1 − 1/N) at r = 0
    assert t[0, 0, 0] + t[0, 0, 3] == pytest.approx(-2 * (1 - 1 / 256**2), abs=1e-12)
    assert abs(t[0, 0, 1]) < 1e-14 and abs(t[0, 0, 2]) < 1e-14


@pytest.mark.parametrize("variant", ["continuum", "fd"])
def test_sum_rules_and_symmetry(variant):
    L = 64
    t = real_space_table(L, variant=variant)
    # q = 0 removed: a dipole leaves the mean stress unchanged
    assert np.abs(t.sum(axis=(0, 1))).max() < 1e-12
    # x ↔ y swap: s1←e1 and s2←e2 even; the mixed entries odd (s1 = (xx − yy)/2 changes sign)
    assert np.allclose(t[..., 0], t[..., 0].T, atol=1e-14)
    assert np.allclose(t[..., 3], t[..., 3].T, atol=1e-14)
    if variant == "continuum":  # collocated: one mixed kernel, odd under x ↔ y
        assert np.allclose(t[..., 1], t[..., 2], atol=1e-15)
        assert np.allclose(t[..., 1], -t[..., 1].T, atol=1e-14)
    else:  # staggered: s2←e1 at offset d is s1←e2 at d + (1, 1) (both are G12 at d ± (½, ½))
        assert np.allclose(t[..., 2], np.roll(t[..., 1], (-1, -1), axis=(0, 1)), atol=1e-15)
        # G12(d − h) is odd under the swap about the half-shifted origin: (x, y) → (y, x)
        assert np.allclose(t[..., 1], -t[..., 1].T, atol=1e-14)
    # Parseval: Σ_r G(r)² = (1/N) Σ_q |G(q)|²
    k = fourier_kernel(L, variant=variant, half=False)
    assert np.sum(t[..., 3] ** 2) == pytest.approx(np.sum(k.m22**2) / L**2, rel=1e-12)
    assert np.sum(t[..., 1] ** 2) == pytest.approx(np.sum(np.abs(k.m12) ** 2) / L**2, rel=1e-12)


def test_staggered_kernel_has_no_zone_boundary_tail():
    """Collocated odd kernels jump at q = ±π and leave a (−1)^y/y tail along the axes; the staggered
    FD kernel does not: along x = 1 it decays at least as 1/r² and keeps one sign."""
    L = 512
    t = real_space_table(L, variant="fd")
    y = np.arange(20, 200)
    col = t[y, 1, 1]
    assert np.all(col > 0)
    assert np.all(col * y**2 < 0.1)  # the far field there is 2 sin4θ/(πr²) ≈ 8/(πr³)·r² → 0
    tc = real_space_table(L, variant="continuum")
    assert np.all(np.sign(tc[y, 1, 1]) != np.sign(tc[y + 1, 1, 1]))  # the alternation it avoids


def test_closed_form_equals_direct_navier_solve():
    """M(q) from DESIGN §6 against a numerical solve of Navier's equation at finite bulk modulus."""
    L, mu, K = 16, 0.7, 1.9
    lam = K - mu  # 2D Lamé λ
    k = fourier_kernel(L, mu, K, variant="continuum", half=False)
    qx = 2 * np.pi * np.fft.fftfreq(L)[None, :] * np.ones((L, 1))
    qy = 2 * np.pi * np.fft.fftfreq(L)[:, None] * np.ones((1, L))
    C = lambda e: lam * np.trace(e) * np.eye(2) + 2 * mu * e  # noqa: E731
    basis = {"e1": np.array([[1, 0], [0, -1.0]]), "e2": np.array([[0, 1], [1, 0.0]]),
             "e0": np.eye(2)}
    for name, eps_star in basis.items():
        # (Nyquist row/column excluded: there q ≡ −q and the odd entries are zeroed on purpose)
        for iy, ix in [(1, 0), (3, 5), (7, 2), (9, 9), (5, 13), (0, 3), (15, 1)]:
            q = np.array([qx[iy, ix], qy[iy, ix]])
            Kq = mu * q @ q * np.eye(2) + (lam + mu) * np.outer(q, q)
            tau = C(eps_star)
            u = np.linalg.solve(Kq, -1j * tau @ q)
            eps = 0.5j * (np.outer(q, u) + np.outer(u, q))
            sig = C(eps) - tau
            s = np.array([(sig[0, 0] - sig[1, 1]) / 2, sig[0, 1], (sig[0, 0] + sig[1, 1]) / 2])
            col = {"e1": (k.m11, k.m21, k.m10), "e2": (k.m12, k.m22, k.m02),
                   "e0": (k.m10, k.m20, k.m00)}[name]
            expect = np.array([m[iy, ix] for m in col])
            assert np.allclose(s.real, expect, atol=1e-12), (name, iy, ix, s, expect)
            assert np.abs(s.imag).max() < 1e-12


def test_incompressible_is_the_limit():
    a = fourier_kernel(32, 1.0, np.inf).m22
    b = fourier_kernel(32, 1.0, 1e9).m22
    assert np.abs(a - b).max() < 3e-9
    assert kappa_prime(1.0, 1.0) == 0.5


@pytest.mark.parametrize("alpha", [0.0, 0.3, np.pi / 4, -1.1])
def test_one_dipole_far_field_is_a_rotated_quadrupole(alpha):
    """Lattice field of one dipole against s2 = 2μe sin(2α − 4θ)/(πr²), s1 = −2μe cos(2α − 4θ)/(πr²).

    FD (staggered) kernel, L = 512, rings 10 ≤ r ≤ 32 = L/16, each component at its own position (s1
    at centres, s2 at corners, e2 at the source's corner). The reference README gives ≤ 3% for the FD
    kernel at r ≥ 10; periodic images add ≲ 1.5% at L/16 (×1.06 at L/8, scaling as r²): 5% bounds both."""
    L = 512
    t = real_space_table(L, variant="fd")
    e1, e2 = np.cos(2 * alpha), np.sin(2 * alpha)
    y, x = np.mgrid[-40:41, -40:41]
    ring = (np.hypot(x, y) >= 10) & (np.hypot(x, y) <= 32)
    x, y = x[ring], y[ring]
    g = t[y % L, x % L]
    h = 0.5
    s1 = g[:, 0] * e1 + g[:, 1] * e2
    s2 = g[:, 2] * e1 + g[:, 3] * e2
    a1 = far_field(x, y, 0.0, amplitude=e1)[0] + far_field(x - h, y - h, np.pi / 4, amplitude=e2)[0]
    a2 = far_field(x + h, y + h, 0.0, amplitude=e1)[1] + far_field(x, y, np.pi / 4, amplitude=e2)[1]
    scale = 2 / (np.pi * (x**2 + y**2))  # |s| of the far field, independent of angle
    err = np.hypot(s1 - a1, s2 - a2) / scale
    assert err.max() < 0.05
    # the law is sin(2α − 4θ), not sin 2α cos 4θ: the latter misses by O(1) for α ≠ 0, ±π/4
    if alpha not in (0.0, np.pi / 4):
        wrong = 2 * np.sin(2 * alpha) * np.cos(4 * np.arctan2(y, x)) / (np.pi * (x**2 + y**2))
        assert (np.abs(s2 - wrong) / scale).max() > 0.3
    # the continuum kernel rings ±14% along the axes (reference README); the FD one does not
    tc = real_space_table(L, variant="continuum")
    ratio_c = [tc[0, ix, 3] / (2 / (np.pi * ix**2)) for ix in (10, 11, 12, 13)]
    ratio_f = [t[0, ix, 3] / (2 / (np.pi * ix**2)) for ix in (10, 11, 12, 13)]
    assert np.ptp(ratio_c) > 0.2 and np.ptp(ratio_f) < 0.03
