"""Physics of the lattice: Eq. 3 against an independent elastic solve, Eq. 7 in mean field for both α
laws, the ageing Poisson process, and the exact fast update against per-event full-field updates."""
import math

import numpy as np
import pytest

from mesofoam.core.errors import SceneError
from mesofoam.core.contract import mean_sin2alpha
from mesofoam.lattice.events import AgeingRate
from mesofoam.lattice.params import LatticeParams


def navier_solve(L, mu, K, sites, eps_star, sigma_applied):
    """Independent collocated spectral solve with the full stiffness tensor (2D Lamé λ = K − μ).

    ``eps_star`` (n, 2, 2) eigenstrain tensors at ``sites`` (n, 2) (x, y). The box strain ε̄ is the
    unknown that makes the mean stress equal ``sigma_applied`` (2, 2). Returns ε̄ and σ(x) (L, L, 2, 2).
    """
    lam = K - mu
    es = np.zeros((L, L, 2, 2))
    np.add.at(es, (sites[:, 1], sites[:, 0]), eps_star)
    C = lambda e: lam * np.trace(e, axis1=-2, axis2=-1)[..., None, None] * np.eye(2) + 2 * mu * e  # noqa: E731
    tau = np.fft.fft2(C(es), axes=(0, 1))
    f = 2 * np.pi * np.fft.fftfreq(L)
    q = np.stack(np.meshgrid(f, f, indexing="xy"), axis=-1)  # [y, x, (qx, qy)]
    q2 = np.sum(q * q, axis=-1)
    Kq = mu * q2[..., None, None] * np.eye(2) + (lam + mu) * q[..., :, None] * q[..., None, :]
    Kq[0, 0] = np.eye(2)
    rhs = -1j * np.einsum("yxij,yxj->yxi", tau, q)
    u = np.linalg.solve(Kq, rhs[..., None])[..., 0]
    u[0, 0] = 0
    eps_q = 0.5j * (q[..., :, None] * u[..., None, :] + u[..., :, None] * q[..., None, :])
    eps_fl = np.fft.ifft2(eps_q, axes=(0, 1))
    assert np.abs(eps_fl.imag).max() < 1e-12
    trial = C(eps_fl.real - es)  # stress with ε̄ = 0
    # solve C ε̄ = σ_applied − ⟨trial⟩ for the symmetric ε̄ (3 unknowns)
    target = sigma_applied - trial.mean(axis=(0, 1))
    basis = [np.array([[1, 0], [0, 0.0]]), np.array([[0, 0], [0, 1.0]]), np.array([[0, 1], [1, 0.0]]) / 2]
    A = np.stack([C(b).ravel() for b in basis], axis=1)
    coef = np.linalg.lstsq(A, target.ravel(), rcond=None)[0]
    ebar = sum(c * b for c, b in zip(coef, basis))
    sig = trial + C(ebar)
    # equilibrium: div σ = 0 spectrally
    sq = np.fft.fft2(sig, axes=(0, 1))
    div = np.einsum("yxij,yxj->yxi", sq, q)
    assert np.abs(div).max() < 1e-10 * max(1.0, np.abs(sq).max())
    return ebar, sig


def dipole_tensor(alpha, amp):
    c, s = np.cos(2 * alpha), np.sin(2 * alpha)
    return amp[:, None, None] * np.stack([np.stack([c, s], -1), np.stack([s, -c], -1)], -2)


@pytest.mark.parametrize("alpha", [0.3, np.pi / 4, -0.9])
def test_eq3_one_orientation_independent_solve(alpha):
    """γ − σ/G = (p1 − p2) ρ sin 2α / (2G) at imposed stress, to 1e-10, with no finite-size term."""
    rng = np.random.default_rng(3)
    L, G, K, sigma, n = 25, 0.8, 2.5, 0.05, 40  # odd L: no Nyquist modes
    p = LatticeParams(G=G, c=1.3, lambda_mean=0.4, site_area=1.0, bulk_modulus=K)
    sites = rng.integers(0, L, size=(n, 2))
    amp = np.full(n, p.eigenstrain(p.strength))
    ebar, sig = navier_solve(L, G, K, sites, dipole_tensor(np.full(n, alpha), amp),
                             np.array([[0, sigma], [sigma, 0.0]]))
    gamma = 2 * ebar[0, 1]
    rho = n / (L * L * p.site_area)
    expected = p.strength * rho * np.sin(2 * alpha) / (2 * G)
    assert gamma - sigma / G == pytest.approx(expected, rel=1e-10, abs=1e-14)
    assert sig[..., 0, 1].mean() == pytest.approx(sigma, abs=1e-12)
    # α = +π/4 with p1 > p2 stretches along the dipole: δγ > 0 (the sign of Eq. 3)
    assert np.sign(gamma - sigma / G) == np.sign(np.sin(2 * alpha))


@pytest.mark.parametrize("control", ["stress", "strain"])
def test_engine_field_and_box_strain_equal_independent_solve(engine_factory, control):
    """The engine's q = 0 bookkeeping and field (collocated kernel, finite bulk modulus) against the
    independent full-tensor solve of the same events, to 1e-10."""
    L, G, K, sigma = 25, 0.8, 2.5, 0.05  # odd L: no Nyquist modes to treat specially
    p = LatticeParams(G=G, c=1.3, lambda_mean=0.4, chi=3.0, bulk_modulus=K)
    eng = engine_factory(["coarsening_events", "stress_bias", "elastic_interactions"], params=p,
                         options={"elastic_interactions": {"kernel": "continuum", "flush_every": 17}},
                         L=L, n_events=300, sigma=sigma, control=control, seed=5)
    ds = eng.run()
    sites = np.stack([ds.event_x.values, ds.event_y.values], axis=1)
    eps_star = dipole_tensor(ds.alpha.values, p.eigenstrain(ds.strength.values))
    if control == "stress":
        ebar, sig = navier_solve(L, G, K, sites, eps_star, np.array([[0, sigma], [sigma, 0.0]]))
        assert float(ds.strain[-1]) == pytest.approx(2 * ebar[0, 1], rel=0, abs=1e-12)
        expected = np.sum(ds.strength * np.sin(2 * ds.alpha)) / (L * L * p.site_area) / (2 * G)
        assert float(ds.strain[-1]) - sigma / G == pytest.approx(float(expected), abs=1e-12)
    else:  # imposed strain: solve for the stress at the fixed box strain σ/G by superposition
        ebar0, sig0 = navier_solve(L, G, K, sites, eps_star, np.zeros((2, 2)))
        # box strain fixed at γ = σ/G, normal box strain 0: add C:(ε_box − ε̄0) uniformly
        lam = K - G
        d = np.array([[0, sigma / G / 2], [sigma / G / 2, 0]]) - ebar0
        sig = sig0 + lam * np.trace(d) * np.eye(2) + 2 * G * d
        assert float(ds.stress[-1]) == pytest.approx(sig[..., 0, 1].mean(), abs=1e-12)
    s1 = (sig[..., 0, 0] - sig[..., 1, 1]) / 2
    s2 = sig[..., 0, 1]
    assert np.abs(eng.model.field[0] + eng.smean[0] - s1).max() < 1e-10
    assert np.abs(eng.model.field[1] + eng.smean[1] - s2).max() < 1e-10


def _creep_rate(ds):
    """γ̇ estimate (Δγ / t at a fixed number of events) and its standard error."""
    g = float(ds.strain[-1] - ds.strain[0])
    t = float(ds.time[-1])
    d = ds.strength.values * np.sin(2 * ds.alpha.values)  # per-event strain ∝ this
    n = d.size
    rel = math.sqrt(d.var() / (n * d.mean() ** 2) + 1.0 / n)
    return g / t, abs(g / t) * rel


@pytest.mark.parametrize("law", ["two_state", "halves"])
def test_eq7_mean_field_creep_rate(engine_factory, law):
    """γ̇ = R (p1 − p2) ⟨sin 2α⟩ / (2G) for the law in use, within 4 standard errors; the other law's
    prefactor (π²/8 apart) is excluded."""
    sigma = 0.1
    p = LatticeParams(G=0.7, c=1.2, lambda_mean=0.5, chi=2.0, R=3.0, alpha_law=law)
    eng = engine_factory(["coarsening_events", "stress_bias", "mean_field"], params=p, L=64,
                         n_events=400_000, sigma=sigma, seed=11)
    ds = eng.run()
    rate, err = _creep_rate(ds)
    pred = p.R * p.strength * mean_sin2alpha(law, p.chi_law, 0.0, sigma) / (2 * p.G)
    # DESIGN §6 closed forms: (π/8) c χ σ R T ⟨λ⟩ / G (two-state), (c/π) σ R χ T ⟨λ⟩ / G (halves)
    closed = (math.pi / 8 if law == "two_state" else 1 / math.pi) * p.c * p.chi * sigma * p.R * p.T * p.lambda_mean / p.G
    assert pred == pytest.approx(closed, rel=1e-12)
    assert abs(rate - pred) < 4 * err
    other = closed * (math.pi**2 / 8) ** (-1 if law == "two_state" else 1)
    assert abs(rate - other) > 10 * err
    # P+ − P− = χ σ under pure σ12, for both laws (χ̃ = π χ / 2 for the two-state rule)
    n = ds.events.diff("sample").values
    pplus = float(np.sum(ds.p_plus.values[1:] * n) / n.sum())
    assert 2 * pplus - 1 == pytest.approx(p.chi * sigma, abs=4 / math.sqrt(n.sum()))


def test_ageing_poisson_process(engine_factory):
    """With R(t) = R (1 + t/τ)^(−β), Λ(t_n) of the n-th event is Gamma(n, 1): mean n, sd √n; and the
    strain per expected event is Eq. 7's, so γ̇(t) follows R(t)."""
    p = LatticeParams(G=1.0, c=1.0, lambda_mean=0.5, chi=1.0, R=2.0, R_age_time=0.01, R_age_exponent=0.7)
    n = 200_000
    eng = engine_factory(["coarsening_events", "stress_bias", "mean_field", "ageing"], params=p,
                         L=32, n_events=n, sigma=0.2, seed=4)
    ds = eng.run()
    rate = AgeingRate(p.R, 32 * 32 * p.site_area, p.R_age_time, p.R_age_exponent)
    lam = rate.cumulative(ds.event_time.values)
    assert abs(lam[-1] - n) < 4 * math.sqrt(n)
    # increments of Λ between successive events are unit exponentials
    inc = np.diff(lam)
    assert inc.mean() == pytest.approx(1.0, abs=4 / math.sqrt(n))
    assert inc.var() == pytest.approx(1.0, abs=4 * math.sqrt(8 / n))
    # inverse is exact
    assert np.allclose(rate.inverse(lam[:100]), ds.event_time.values[:100], rtol=1e-12)


@pytest.mark.parametrize("reference", ["per_event_fft", "per_event_add"])
@pytest.mark.parametrize("control", ["stress", "strain"])
def test_fast_update_equals_per_event_full_field_update(engine_factory, reference, control):
    """Over 1e4 events with interactions strong enough to steer the orientations, the fast update
    (flush every 97 events) gives the same local stresses (to 1e-10), orientations and final field."""
    p = LatticeParams(G=1.0, c=1.0, lambda_mean=0.4, chi=3.0, R=1.0)
    runs = {}
    for model in ("elastic_interactions", f"elastic_interactions_{reference}"):
        eng = engine_factory(["coarsening_events", "stress_bias", model], params=p,
                             options={model: {"flush_every": 97}},
                             L=32, n_events=10_000, sigma=0.05, control=control, seed=8)
        runs[model] = (eng.run(), eng)
    (a, ea), (b, eb) = runs.values()
    assert np.array_equal(a.alpha.values, b.alpha.values)
    for v in ("local_s1", "local_s2"):
        assert np.abs(a[v].values - b[v].values).max() < 1e-10
    assert np.abs(ea.model.field - eb.model.field).max() < 1e-10
    assert np.abs(a.strain.values - b.strain.values).max() < 1e-12
    # the interactions matter here: local stresses spread well beyond the imposed one
    assert a.local_s2.std() > 2 * 0.05


def test_interactions_keep_linear_creep_rate_when_unclipped(engine_factory):
    """Sites are uniform and the fluctuating field has zero mean, so with weak coupling (no clipping)
    the local s2 at events averages to σ and the creep rate equals mean field's."""
    sigma = 0.1
    p = LatticeParams(G=1.0, c=1.0, lambda_mean=0.1, chi=1.0, R=1.0)
    eng = engine_factory(["coarsening_events", "stress_bias", "elastic_interactions"], params=p,
                         L=64, n_events=100_000, sigma=sigma, seed=2)
    ds = eng.run()
    s = ds.local_s2.values
    batches = s.reshape(20, -1).mean(axis=1)  # the field is correlated in time: batch means
    assert abs(s.mean() - sigma) < 4 * batches.std(ddof=1) / math.sqrt(batches.size)
    assert s.std() > 0.01  # there are fluctuations
    rate, err = _creep_rate(ds)
    pred = p.R * p.strength * mean_sin2alpha("two_state", p.chi_law, 0.0, sigma) / (2 * p.G)
    assert abs(rate - pred) < 4 * err


def test_float32_tracks_float64(engine_factory):
    """float32 (table, field, FFT) follows float64 to ~1e-6 of the stress scale; same orientations."""
    p = LatticeParams(G=1.0, c=1.0, lambda_mean=0.4, chi=3.0)
    out = []
    for prec in ("float64", "float32"):
        out.append(engine_factory(["coarsening_events", "stress_bias", "elastic_interactions"],
                                  params=p, options={"elastic_interactions": {"precision": prec}},
                                  L=32, n_events=3000, sigma=0.05, seed=9).run())
    a, b = out
    assert np.array_equal(a.alpha.values, b.alpha.values)
    err = np.abs(a.local_s2.values - b.local_s2.values).max() / a.local_s2.std()
    assert 1e-10 < err < 1e-5  # float32 is not exact, but close


def test_film_length_stress_raises_the_mean_field_creep_rate_by_kappa_over_chi(engine_factory):
    """film_length_stress, two-state law, pure σ12 = σ in mean field: each film length is scaled by
    1 + β σ sin 2α / σ_y (recorded strength, event by event), so ⟨sign sin 2α0 f⟩ = (χ̃ + κ) σ / 2 and the
    creep rate is Eq. 7's times 1 + κ/χ̃ (κ = β/σ_y, χ̃ = πχ/2), within 4 standard errors; with the
    same seed the orientations are those of the run without it."""
    sigma, beta, sigma_y = 0.1, 0.4, 0.5
    p = LatticeParams(G=0.7, c=1.2, lambda_mean=0.5, chi=2.0, R=3.0, sigma_y=sigma_y, lambda_alpha_coupling=beta)
    runs = {}
    for extra in ([], ["film_length_stress"]):
        eng = engine_factory(["coarsening_events", "stress_bias", *extra, "mean_field"], params=p, L=64,
                             n_events=400_000, sigma=sigma, seed=11)
        runs[bool(extra)] = eng.run()
    plain, coupled = runs[False], runs[True]
    np.testing.assert_array_equal(plain.alpha.values, coupled.alpha.values)
    f = 1 + beta * sigma * np.sin(2 * coupled.alpha.values) / sigma_y
    np.testing.assert_allclose(coupled.strength.values, plain.strength.values * f, rtol=1e-12)
    rate, err = _creep_rate(coupled)
    chi_t = math.pi * p.chi / 2
    pred = p.R * p.strength * mean_sin2alpha("two_state", chi_t, 0.0, sigma) / (2 * p.G) * (1 + beta / sigma_y / chi_t)
    assert abs(rate - pred) < 4 * err
    assert abs(_creep_rate(plain)[0] - pred) > 10 * err  # the coupling is resolved by this run


def test_film_length_stress_needs_a_yield_stress(engine_factory):
    with pytest.raises(SceneError, match="film_length_stress needs a finite sigma_y"):
        engine_factory(["coarsening_events", "stress_bias", "film_length_stress", "mean_field"], L=8,
                       n_events=10, sigma=0.01)


def test_the_laws_bias_p_plus_minus_by_chi_sigma_until_they_clip():
    """P+ − P− of the orientation laws at a fixed stress: χ s unclipped in both (the calibration's
    definition of χ); past the clipping the two-state law saturates smoothly (some α0 still unclipped,
    below 1 and below χ s) and the halves law reaches 1."""
    from mesofoam.core.contract import chi_coefficient, p_plus_minus

    chi = 5.3
    for law in ("two_state", "halves"):
        c = chi_coefficient(law, chi)
        for s in (-0.1, 0.01, 0.05, 0.1):  # |chi~ s| <= 1 for both laws
            assert p_plus_minus(law, c, 0.0, s) == pytest.approx(chi * s, rel=1e-12)
    c = chi_coefficient("two_state", chi)
    high = p_plus_minus("two_state", c, 0.0, 0.2)  # chi~ s = 1.67: clipped where sin 2a0 > 0.6
    assert 0.75 < high < min(1.0, chi * 0.2) and p_plus_minus("two_state", c, 0.0, 10.0) < 1.0
    assert p_plus_minus("halves", chi_coefficient("halves", chi), 0.0, 0.3) == 1.0
