"""The laws of ageing (mesofoam.calibrate.ageing) recovered from synthetic creep runs with known laws:
the modulus falling as G (1 + g t)^-1/2, the T1 rate per area R0 (1 + t/tau)^-beta, a constant chi, the
plastic dipole strength with a softening intercept, and the lambda-alpha coupling."""
import numpy as np
import pytest

from mesofoam.calibrate import ageing
from mesofoam.calibrate.calibration import pool_runs


@pytest.fixture(scope="module")
def pooled(synth):
    return pool_runs(*synth.ensemble(31, samples=10, stresses=(-0.1, 0.0, 0.1), R0=0.08, g_decay=0.2,
                                     coupling=0.5, softening=0.004, corrupt=0.0))


def test_age_table_recovers_the_known_laws(pooled, synth):
    T = synth.TRUE
    tab = ageing.age_table(pooled, bins=4, n_boot=100)
    t = tab["centres"]
    # the modulus of the T1s follows G (1 + g t)^(-1/2): each bin's mean over its T1 times (1 % for the
    # samples' own G, which scatter by 1 %)
    t1 = pooled.t1_time.values
    which = np.clip(np.searchsorted(tab["edges"], t1, side="right") - 1, 0, len(t) - 1)
    expect = np.array([np.mean(T["G"] * (1 + 0.2 * t1[which == j]) ** -0.5) for j in range(len(t))])
    assert np.all(np.abs(tab["G"] - expect) < 3 * tab["G_err"] + 0.01 * expect), (tab["G"], expect)
    assert tab["G"][-1] < 0.85 * tab["G"][0]  # it falls
    # T1 rate per bubble / <A> is the rate per area R0 (1 + t/tau)^-beta (ratio of bin means, 10 %)
    R = tab["t1_rate_per_bubble"] / tab["mean_area"]
    expect = 0.08 * (1 + t / T["tau"]) ** -T["beta"]
    assert np.all(np.abs(R / expect - 1) < 3 * tab["t1_rate_per_bubble_err"] / tab["t1_rate_per_bubble"] + 0.1)
    # chi is constant here: every bin within 3 errors of the true value
    assert np.all(np.abs(tab["chi"] - T["chi"]) < 3 * tab["chi_err"]), (tab["chi"], tab["chi_err"])
    # <A> of the series (area / bubbles), averaged over each bin
    assert np.all(np.diff(tab["mean_area"]) > 0) and tab["mean_area"][0] > 1.0


def test_plastic_dipole_strength_without_the_softening_steps(pooled, synth):
    """δγ = k (G/G(t)) λ sin 2α + σ s: c_plastic = 2 G A k whatever the softening s; the fit through the
    origin without per-stress intercepts is biased by it."""
    T = synth.TRUE
    A = float(pooled.run_area.mean())
    est = ageing.plastic_dipole(pooled, n_boot=100)
    c_true = 2 * float(pooled.foam_G.mean()) * A * T["k"]
    assert abs(est.value - c_true) < 3 * est.err + 0.02 * c_true, (est.value, c_true, est.err)


def test_lambda_alpha_coupling(pooled):
    est = ageing.lambda_alpha_coupling(pooled, n_boot=100)
    assert abs(est.value - 0.5) < 3 * est.err and est.err < 0.2, (est.value, est.err)


def test_no_coupling_gives_zero(synth):
    p = pool_runs(*synth.ensemble(32, samples=8, R0=0.08, corrupt=0.0))
    est = ageing.lambda_alpha_coupling(p, n_boot=100)
    assert abs(est.value) < 3 * est.err


def test_smooth_recovery_is_the_slope_of_the_smooth_strain_on_the_dipoles(pooled):
    """r: smooth = −r · c Σ λ sin 2α/(2 G A) + b over the runs. Runs whose smooth strain is set to exactly
    −0.06 of their dipole strain plus a drift give back r = 0.06; with noise r within 3 errors."""
    c = 1.4
    # (the synthetic runs have no series kinds: their dipole sums stand in as their strain over c)
    pooled = pooled.assign(run_dipole_sum=("run", pooled.run_strain.values / c))
    dip = c * pooled.run_dipole_sum.values
    assert np.all(np.isfinite(dip)) and np.ptp(dip) > 0
    exact = pooled.assign(run_smooth=("run", -0.06 * dip + 0.003))
    est = ageing.smooth_recovery(exact, c, n_boot=50)
    assert est.value == pytest.approx(0.06, rel=1e-10) and est.err < 1e-10
    rng = np.random.default_rng(2)
    noisy = pooled.assign(run_smooth=("run", -0.06 * dip + rng.normal(0, 0.002, dip.size)))
    est = ageing.smooth_recovery(noisy, c, n_boot=200)
    assert abs(est.value - 0.06) < 3 * est.err and est.err < 0.03
