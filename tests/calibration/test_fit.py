"""The fits recover the parameters a synthetic T1 table was generated with, within their own errors."""
import numpy as np
import pytest

from mesofoam.calibrate import fit
from mesofoam.calibrate.calibration import pool_runs
from mesofoam.core.errors import InputError


def pooled(synth, seed, **kw):
    return pool_runs(*synth.ensemble(seed, **kw))


def single(p):
    return (p.t1_group_size.values == 1) & (p.t1_after_t2.values == 0)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_k_recovered_within_3_sigma(synth, seed):
    p = pooled(synth, seed, samples=10, R0=0.05)
    s = single(p)
    args = p["lambda"].values[s], p.alpha.values[s], p.delta_gamma.values[s], p.sample.values[s]
    k0 = fit.slope_k(*args)
    k1 = fit.slope_k(*args, intercept=True)
    kb, _ = fit.binned_slope(*args)
    for est in (k0, k1, kb):
        assert abs(est.value - synth.TRUE["k"]) < 3 * est.err
        assert est.err < 0.1 * synth.TRUE["k"]  # an informative fit, not a huge error bar
    assert abs(k1.extra["intercept"][0]) < 3 * k1.extra["intercept"][1]
    assert k0.extra["k_R0"][0] == pytest.approx(k0.value / np.sqrt(np.pi))


def test_bootstrap_over_samples_sees_the_sample_spread(synth):
    """The per-sample spread of k (10 %) dominates: the naive per-T1 error would be far too small."""
    p = pooled(synth, 4, samples=10, R0=0.05)
    s = single(p)
    x = p["lambda"].values[s] * np.sin(2 * p.alpha.values[s])
    y = p.delta_gamma.values[s]
    a = np.sum(x * y) / np.sum(x * x)
    naive = np.sqrt(np.sum((y - a * x) ** 2) / (len(x) - 1) / np.sum(x * x))
    k0 = fit.slope_k(p["lambda"].values[s], p.alpha.values[s], y, p.sample.values[s])
    assert k0.value == pytest.approx(a, rel=1e-12)
    assert k0.err > 2 * naive


def test_uncertainties_shrink_as_one_over_sqrt_samples(synth):
    """Reported errors of k and chi fall ~1/sqrt(samples) and match the spread over replicate ensembles."""
    errs, spread = {}, {}
    for m in (6, 24):
        est = []
        for rep in range(12):
            p = pooled(synth, 100 + rep, samples=m, stresses=(-0.1, 0.1), R0=0.1)
            s = single(p)
            k = fit.slope_k(p["lambda"].values[s], p.alpha.values[s], p.delta_gamma.values[s],
                            p.sample.values[s], n_boot=200)
            chi = fit.fit_chi(p.alpha.values, p.t1_stress.values, p.sample.values, n_boot=200)[0]
            est.append((k.value, chi.value, k.err, chi.err))
        est = np.array(est)
        errs[m], spread[m] = est[:, 2:].mean(axis=0), est[:, :2].std(axis=0, ddof=1)
    for i in range(2):
        ratio = errs[6][i] / errs[24][i]
        assert 1.5 < ratio < 2.7, (i, ratio)  # sqrt(24/6) = 2
        for m in (6, 24):  # the reported error is the real scatter (12 replicates: +-30 %)
            assert 0.6 < errs[m][i] / spread[m][i] < 1.6, (i, m, errs[m][i], spread[m][i])


@pytest.mark.parametrize("law", ["halves", "two_state"])
def test_chi_and_p_plus_minus_recovered(synth, law):
    p = pooled(synth, 5, samples=10, stresses=(-0.15, -0.05, 0.05, 0.15), law=law, R0=0.05)
    chi, pm = fit.fit_chi(p.alpha.values, p.t1_stress.values, p.sample.values)
    assert abs(chi.value - synth.TRUE["chi"]) < 3 * chi.err
    assert chi.err < 0.25 * synth.TRUE["chi"]
    b, be = chi.extra["intercept"]
    assert abs(b) < 3 * be
    expected = 0.5 * (1 + synth.TRUE["chi"] * pm["stress"])
    assert np.all(np.abs(pm["p_plus"] - expected) < 3 * pm["err"])
    np.testing.assert_allclose(pm["p_plus"] + pm["p_minus"], 1)


@pytest.mark.parametrize("law", ["halves", "two_state"])
def test_alpha_law_comparison_prefers_the_true_law(synth, law):
    rng = np.random.default_rng(7)
    sig = np.repeat([-0.3, 0.3], 3000)
    a = np.concatenate([synth.alpha_law(rng, 3000, law, 2.0, s) for s in (-0.3, 0.3)])
    res = fit.compare_alpha_laws(a, sig)
    assert res["preferred"] == law and res["delta_loglik"] > 5
    assert res[law]["chi"] == pytest.approx(2.0, rel=0.1)
    # the shift inside each half: none under 'halves', towards +-pi/4 on the favoured side under 'two_state'
    sh = fit.alpha_shift(a, sig, np.arange(len(a)) % 10, n_boot=200)
    plus_at_pos = sh["plus_mean_sin2a"][1]
    if law == "halves":
        assert abs(plus_at_pos - 2 / np.pi) < 3 * sh["plus_err"][1]
    else:
        assert plus_at_pos - 2 / np.pi > 3 * sh["plus_err"][1]


def test_alpha_vs_alpha_b_handles_the_axial_wrap(synth):
    rng = np.random.default_rng(3)
    ab = rng.uniform(-np.pi / 2, np.pi / 2, 4000)  # alpha = alpha_B + noise: slope 1 exactly
    a = synth.fold(ab + 0.05 * rng.standard_normal(4000))
    smp = np.arange(4000) % 40
    est = fit.alpha_vs_alpha_b(a, ab, smp)
    assert abs(est.value - 1) < 3 * est.err and est.err < 0.01
    # a naive fit on the raw angles is pulled below 1 by the pairs across +-pi/2
    naive = np.polyfit(ab, a, 1)[0]
    assert naive < est.value - 10 * est.err


def test_ageing_fit_recovers_R0_tau_beta(synth):
    p = pooled(synth, 11, samples=10, stresses=(0.0, 0.1), R0=0.2, duration=60.0)
    r = fit.t1_rate(p.t1_time.values, p.t1_run.values, p.run_duration.values, p.run_area.values,
                    p.run_sample.values, n_boot=150)
    for key, true in (("R0", synth.TRUE["R0"] * 10), ("tau", synth.TRUE["tau"]), ("beta", synth.TRUE["beta"])):
        assert abs(r[key] - true) < 3 * r[key + "_err"], key
    assert r["R0_err"] < 0.2 * r["R0"]
    # the binned rates follow the law
    model = r["R0"] * (1 + r["centres"] / r["tau"]) ** -r["beta"]
    assert np.all(np.abs(r["rate"] - model) < 4 * r["rate_err"] + 0.05 * model)


def test_fraction_and_lambda(synth):
    p = pooled(synth, 12, samples=10, R0=0.05)
    f = fit.fraction_4_to_3(p.sides_before.values[:, 0], p.sides_after.values[:, 0], p.sample.values)
    assert abs(f.value - synth.TRUE["f43"]) < 3 * f.err
    lm, h = fit.lambda_stats(p["lambda"].values, p.sample.values)
    assert abs(lm.value - synth.TRUE["lam"]) < 3 * lm.err
    assert np.sum(h["density"] * np.diff(h["edges"])) == pytest.approx(1)


@pytest.mark.parametrize("law,first,prefactor", [("halves", 1.0, 1 / np.pi), ("two_state", 8 / np.pi**2, np.pi / 8)])
def test_eq7_first_equality_and_scaling_factor(synth, law, first, prefactor):
    """Strain per T1: the first equality is exact under 'halves' (8/pi^2 of it under 'two_state', whose
    alpha is not uniform in a half); the scaling form's O(1) factor is c/pi resp. pi c/8 (docs/design.md §6)."""
    kw = dict(samples=12, stresses=(-0.15, 0.0, 0.15), law=law, R0=0.1, corrupt=0.0)
    p = pooled(synth, 13, **kw)
    G, A = float(p.foam_G.mean()), float(p.run_area.mean())
    e = fit.eq7_check(p.alpha.values, p.delta_gamma.values, p.t1_stress.values, single(p), p.sample.values,
                      p.run_stress.values, p.run_strain.values, p.run_t1s.values, p.run_sample.values,
                      G=G, A=A, chi=synth.TRUE["chi"], lambda_mean=synth.TRUE["lam"])
    nz = e["stress"] != 0
    assert np.all(np.abs(e["ratio_first"][nz] - first) < 3 * e["ratio_first_err"][nz])
    assert np.all(e["ratio_first_err"][nz] < 0.2)
    assert np.isnan(e["ratio_first"][~nz]).all()
    c = 2 * G * A * synth.TRUE["k"]
    assert abs(e["factor"] - prefactor * c) < 3 * e["factor_err"]
    assert e["factor_err"] < 0.2 * prefactor * c


def test_fits_refuse_what_they_cannot_fit():
    with pytest.raises(InputError, match="two or more different stresses"):
        fit.fit_chi(np.array([0.1, -0.2, 0.3]), np.full(3, 0.05), np.arange(3))
    with pytest.raises(InputError, match="no T1s"):
        fit.slope_k([], [], [], [])
    with pytest.raises(InputError, match="at least 2 independent samples"):
        fit.slope_k([0.1, 0.2, 0.3, 0.4], [0.3, 0.5, -0.2, 0.6], [1e-3, 2e-3, -1e-3, 3e-3], [0, 0, 0, 0])


def test_eq7_check_with_empty_alpha_bins_gives_nan_first_equality_not_an_error(synth):
    """Few T1s (a small calibration): the first equality needs every α bin filled; where one is empty it
    is NaN, while the scaling factor (no bins) is still measured and equals the full data's estimate."""
    kw = dict(samples=4, stresses=(-0.15, 0.0, 0.15), law="halves", R0=0.1, corrupt=0.0)
    p = pooled(synth, 13, **kw)
    G, A = float(p.foam_G.mean()), float(p.run_area.mean())
    args = (p.alpha.values, p.delta_gamma.values, p.t1_stress.values, single(p), p.sample.values,
            p.run_stress.values, p.run_strain.values, p.run_t1s.values, p.run_sample.values)
    full = fit.eq7_check(*args, G=G, A=A, chi=synth.TRUE["chi"], lambda_mean=synth.TRUE["lam"], bins_per_half=2)
    many = fit.eq7_check(*args, G=G, A=A, chi=synth.TRUE["chi"], lambda_mean=synth.TRUE["lam"], bins_per_half=400)
    nz = full["stress"] != 0
    assert np.isfinite(full["ratio_first"][nz]).all()
    assert np.isnan(many["ratio_first"][nz]).all() and np.isnan(many["ratio_first_err"][nz]).all()
    assert many["factor"] == full["factor"] and np.isfinite(many["factor_err"])
    with pytest.raises(InputError, match="every alpha bin"):
        fit.mean_step_by_alpha(p.alpha.values[:3], p.delta_gamma.values[:3], bins_per_half=4)
