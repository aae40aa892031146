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


def _kinds_pooled(r_true, edges, noise=0.0, seed=0):
    """Hand-made pooled runs with series kinds: 6 foams x 3 stresses, T1s at known times; each T1's step is
    its dipole strain x = c λ sin 2α / (2 G A) (α biased by σ), and the coarsening step after it takes back
    r(bin) x, plus a drift of the foam (the same at every stress) and, with ``noise``, a random one."""
    import xarray as xr

    from mesofoam.calibrate.budget import KINDS

    rng = np.random.default_rng(seed)
    c, G, A = 1.4, 0.4, 100.0
    t1 = {k: [] for k in ("t1_time", "t1_run", "lambda", "alpha", "t1_shear_modulus")}
    ser = {k: [] for k in ("time", "strain", "step_kind", "step_run")}
    runs = {k: [] for k in ("run_stress", "run_sample", "run_area")}
    r = 0
    for foam in range(6):
        drift = rng.normal(0, 1e-3, len(edges) - 1)
        for sigma in (-0.05, 0.0, 0.05):
            times = np.sort(rng.uniform(edges[0], edges[-1] - 1e-9, 40))
            lam = rng.uniform(0.3, 0.7, times.size)
            alpha = np.where(rng.random(times.size) < 0.5 + 4 * sigma, np.pi / 4, -np.pi / 4) + rng.normal(0, 0.2, times.size)
            x = c * lam * np.sin(2 * alpha) / (2 * G * A)
            k = np.clip(np.searchsorted(edges, times, side="right") - 1, 0, len(edges) - 2)
            t, g, kind = [0.0], [0.0], [KINDS.index("start")]
            for i in range(times.size):
                if i == 0 or k[i] != k[i - 1]:  # the foam's drift, once in each bin
                    t.append(times[i]); g.append(g[-1] + drift[k[i]] + noise * rng.normal()); kind.append(KINDS.index("step"))
                t += [times[i], times[i]]  # the T1 and the coarsening step after it, in its bin
                g += [g[-1] + x[i], g[-1] + x[i] - r_true[k[i]] * x[i]]
                kind += [KINDS.index("t1"), KINDS.index("step")]
            ser["time"].append(np.array(t)); ser["strain"].append(np.array(g))
            ser["step_kind"].append(np.array(kind, np.int8)); ser["step_run"].append(np.full(len(t), r))
            for name, v in (("t1_time", times), ("t1_run", np.full(times.size, r)), ("lambda", lam), ("alpha", alpha),
                            ("t1_shear_modulus", np.full(times.size, G))):
                t1[name].append(v)
            runs["run_stress"].append(sigma); runs["run_sample"].append(foam); runs["run_area"].append(A)
            r += 1
    return xr.Dataset({**{k: ("t1", np.concatenate(v)) for k, v in t1.items()},
                       **{k: ("step", np.concatenate(v)) for k, v in ser.items()},
                       **{k: ("run", np.array(v)) for k, v in runs.items()}}), c


def test_age_recovery_is_the_smooth_strain_against_sigma_per_unit_of_the_dipoles():
    """r_k per age bin: runs whose coarsening takes back exactly r_k of each T1's dipole strain give r_k
    back to 1e-10 whatever the foams' drift at rest; with a random drift, within 3 errors. Without the
    series kinds: one line naming them."""
    import xarray as xr

    from mesofoam.core.errors import InputError

    edges = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    r_true = np.array([0.3, 0.15, 0.07, 0.03])
    pooled, c = _kinds_pooled(r_true, edges)
    value, err = ageing.age_recovery(pooled, c, edges, n_boot=50)
    np.testing.assert_allclose(value, r_true, rtol=1e-10)
    noisy, c = _kinds_pooled(r_true, edges, noise=2e-3, seed=1)
    value, err = ageing.age_recovery(noisy, c, edges, n_boot=200)
    assert np.all(np.abs(value - r_true) < 3 * err) and np.all(err < 0.1), (value, err)
    with pytest.raises(InputError, match="step_kind"):
        ageing.age_recovery(xr.Dataset(dict(pooled.drop_vars("step_kind").data_vars)), c, edges)
