"""The calibration Dataset (``calibration.nc``): bubble-scale creep runs → parameters of the lattice.

:func:`pool_runs` puts the creep Datasets of an ensemble (``mesofoam.calibrate.creep.creep_dataset``) into one
Dataset: the T1 table over ``t1`` (with the ``sample`` and ``t1_run`` of each T1), one row per run over
``run``, the time series over ``step`` (``step_run``), and per sample (``foam``) G and σ_y.
:func:`build_calibration` fits it (``mesofoam.calibrate.fit``) and adds every parameter as a scalar with
``units``, ``long_name`` and an uncertainty ``<name>_err`` (bootstrap over samples), the binned curves
of the figures, and the orientation law the data prefer (global attribute ``alpha_law``). The lattice
reads the scalars listed in ``mesofoam.lattice.params`` (names and unit strings are those).

Units: T = 1, ⟨A⟩_0 = 1 ("A"), lengths "sqrt(A)", stress "T/sqrt(A)", time "time" = 1/(κT).
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from ..core.contract import AGEING_OPTIONAL, AGEING_SCALARS, AGEING_VARIABLES, CALIBRATION_VARIABLES, MEASURED_VARIABLES
from ..core.errors import InputError
from ..core.io import read_dataset, write_dataset
from . import ageing, fit
from .budget import budget

#: further fitted scalars of the file (name: units)
OTHER_VARIABLES = {
    "k_R0": "1", "k_with_intercept": "1/sqrt(A)", "k_intercept": "1", "k_binned": "1/sqrt(A)",
    "k_binned_R0": "1", "chi_intercept": "1", "chi_sigma_y": "1", "chi_halves_mle": "sqrt(A)/T",
    "chi_two_state_mle": "sqrt(A)/T", "alpha_b_slope": "1", "alpha_b_intercept": "rad", "alpha_b_cos2": "1",
    "fraction_4_to_3": "1", "R_mean": "1/(A time)", "eq7_factor": "1", "loglik_halves": "1",
    "loglik_two_state": "1", "c_tangent": "1", "G_t1_mean": "T/sqrt(A)",
}
_RUN_KEYS = ("time", "strain", "bubbles", "mean_area", "stress")


def _var(dims, data, units, long_name):
    return (dims, data, {"units": units, "long_name": long_name})


def pool_runs(datasets, samples, stress_fractions, foam_G, foam_sigma_y, foam_sigma_y_err) -> xr.Dataset:
    """One Dataset from the creep runs of an ensemble.

    ``datasets[i]`` is a creep Dataset of sample ``samples[i]`` (an integer label) at the imposed stress
    ``stress_fractions[i]`` σ_y; ``foam_*`` are per sample (indexed by the labels 0..m−1): G and σ_y
    (T/sqrt(A)) from its strain ramp.
    """
    if len(datasets) == 0:
        raise InputError("calibration: no creep runs to pool")
    # the T1 variables every run has (runs written before a variable was added lack it)
    t1_vars = [v for v in datasets[0].data_vars if datasets[0][v].dims[:1] == ("t1",)
               and all(v in ds for ds in datasets)]
    kinds = all("point_kind" in ds for ds in datasets)  # (runs written before the kinds were: none)
    parts, run_rows, series = [], [], {k: [] for k in _RUN_KEYS + ("step_run", "step_kind")}
    for r, (ds, s, f) in enumerate(zip(datasets, samples, stress_fractions)):
        t = ds[t1_vars]
        n = t.sizes.get("t1", 0)
        t = t.assign(sample=("t1", np.full(n, s, np.int32)), t1_run=("t1", np.full(n, r, np.int32)))
        t = t.assign(t1_time=t.t1_time - float(ds.time[0]))
        parts.append(t)
        time = ds.time.values - float(ds.time[0])
        acct = budget(ds, 1.0) if "t1_shear_modulus" in ds and "point_kind" in ds else {}
        run_rows.append(dict(
            sample=int(s), fraction=float(f), stress=float(ds.imposed_stress), G=float(ds.shear_modulus),
            area=float(ds.mean_area[0] * ds.bubbles[0]), duration=float(time[-1]),
            strain=float(ds.strain[-1] - ds.strain[0]), t1s=int(n), start=int(ds.bubbles[0]),
            end=int(ds.bubbles[-1]), smooth=acct.get("smooth", np.nan), dipole_sum=acct.get("dipoles", np.nan)))
        for k in _RUN_KEYS:
            series[k].append(time if k == "time" else ds[k].values)
        series["step_run"].append(np.full(ds.sizes["step"], r, np.int32))
        if kinds:
            series["step_kind"].append(ds.point_kind.values.astype(np.int8))
    t1 = xr.concat(parts, dim="t1", data_vars="all", coords="minimal", compat="override", join="override")
    t1["sample"].attrs = {"units": "1", "long_name": "sample (independent foam) of the T1"}
    t1["t1_run"].attrs = {"units": "1", "long_name": "run (index along run) of the T1"}
    t1["t1_time"].attrs = {**datasets[0]["t1_time"].attrs, "long_name": "time of the T1 since the run's start"}

    def col(key, dtype=float):
        return np.array([row[key] for row in run_rows], dtype)

    m = len(foam_G)
    out = xr.Dataset({
        "run_sample": _var("run", col("sample", np.int32), "1", "sample of the run"),
        "run_stress_fraction": _var("run", col("fraction"), "1", "imposed stress over the ensemble's sigma_y"),
        "run_stress": _var("run", col("stress"), "T/sqrt(A)", "imposed shear stress sigma12"),
        "run_G": _var("run", col("G"), "T/sqrt(A)", "shear modulus of the run's foam at the start"),
        "run_area": _var("run", col("area"), "A", "cell area"),
        "run_duration": _var("run", col("duration"), "time", "coarsening time of the run"),
        "run_strain": _var("run", col("strain"), "1", "creep strain accumulated while coarsening"),
        "run_t1s": _var("run", col("t1s", np.int32), "1", "T1s in the run"),
        "run_smooth": _var("run", col("smooth"), "1", "strain made between events, at the coarsening steps "
                           "(calibrate.budget)"),
        "run_dipole_sum": _var("run", col("dipole_sum"), "1", "sum over the run's T1s of lambda sin 2alpha / (2 G A) "
                               "(G each T1's tangent modulus): the dipole law's strain per unit of c"),
        "run_bubbles_start": _var("run", col("start", np.int32), "1", "bubbles at the start"),
        "run_bubbles_end": _var("run", col("end", np.int32), "1", "bubbles at the end"),
        "time": _var("step", np.concatenate(series["time"]), "time", "coarsening time since the run's start"),
        "strain": _var("step", np.concatenate(series["strain"]), "1", "accumulated box shear strain"),
        "bubbles": _var("step", np.concatenate(series["bubbles"]).astype(np.int32), "1", "number of bubbles"),
        "mean_area": _var("step", np.concatenate(series["mean_area"]), "A", "mean bubble area"),
        "stress": _var("step", np.concatenate(series["stress"]), "T/sqrt(A)", "measured shear stress sigma12"),
        "step_run": _var("step", np.concatenate(series["step_run"]), "1", "run of the series point"),
        "foam_G": _var("foam", np.asarray(foam_G, float), "T/sqrt(A)", "shear modulus of the sample's foam"),
        "foam_sigma_y": _var("foam", np.asarray(foam_sigma_y, float), "T/sqrt(A)",
                             "yield stress of the sample (mean plateau stress of a strain ramp)"),
        "foam_sigma_y_err": _var("foam", np.asarray(foam_sigma_y_err, float), "T/sqrt(A)",
                                 "standard error of the plateau mean"),
    })
    if kinds:
        out["step_kind"] = _var("step", np.concatenate(series["step_kind"]), "1",
                                "what ended at the series point (calibrate.budget.KINDS: start, step, t1, t2)")
    if set(col("sample", int)) - set(range(m)):
        raise InputError(f"calibration: sample labels must be 0..{m - 1}")
    return xr.merge([out, t1], combine_attrs="override")


def pool_directory(runs_dir, leave_out: int | None = None) -> xr.Dataset:
    """Pool the saved creep runs of a (possibly unfinished) ensemble: the samples with every stress done.

    Reads ``sample###_stress##.nc`` (``mesofoam.calibrate.ensemble``) and ``ramps.nc`` if present; without it
    σ_y of each sample is the ensemble's (imposed stress / fraction, error 0) and G the runs' own.
    ``leave_out``: the index (among the complete samples) of one foam left out, e.g. for a jackknife; the
    others are labelled 0..m−2 in their order.
    """
    from pathlib import Path

    runs_dir = Path(runs_dir)
    files = sorted(runs_dir.glob("sample*_stress*.nc"))
    if not files:
        raise InputError(f"no creep runs (sample###_stress##.nc) in {runs_dir}")
    by = {}
    for f in files:
        s, j = int(f.name[6:9]), int(f.name[16:18])
        by.setdefault(s, {})[j] = f
    nstress = max(len(v) for v in by.values())
    complete = sorted(s for s, v in by.items() if len(v) == nstress)
    if leave_out is not None:
        if not 0 <= leave_out < len(complete):
            raise InputError(f"leave_out must be 0..{len(complete) - 1} (the complete samples), got {leave_out}")
        complete.pop(leave_out)
    dss, smp, frac = [], [], []
    for new, s in enumerate(complete):
        for j in sorted(by[s]):
            ds = read_dataset(by[s][j])
            dss.append(ds)
            smp.append(new)
            frac.append(float(ds.attrs["stress_fraction"]))
    ramps = runs_dir / "ramps.nc"
    if ramps.is_file():
        r = read_dataset(ramps).isel(foam=complete)
        G, sy, sye = r.G.values, r.sigma_y.values, r.sigma_y_err.values
    else:
        nz = [d for d, f in zip(dss, frac) if f != 0]
        sig_y = float(nz[0].imposed_stress) / float(nz[0].attrs["stress_fraction"])
        G = np.array([float(dss[i * nstress].shear_modulus) for i in range(len(complete))])
        sy, sye = np.full(len(complete), sig_y), np.zeros(len(complete))
    return pool_runs(dss, smp, frac, G, sy, sye)


def convergence(pooled: xr.Dataset, counts, n_boot: int = 400, seed: int = 0) -> list[dict]:
    """k and χ with their errors fitted on the first m samples, for each m in ``counts``."""
    rows = []
    for m in counts:
        keep = pooled.sample.values < m
        sub = pooled.isel(t1=keep)
        single = _single(sub)
        a = [sub[v].values[single] for v in ("lambda", "alpha", "delta_gamma", "sample")]
        k = fit.slope_k(*a, n_boot=n_boot, seed=seed)
        chi, _ = fit.fit_chi(sub.alpha.values, sub.t1_stress.values, sub.sample.values, n_boot=n_boot, seed=seed)
        rows.append({"samples": int(m), "t1s": int(keep.sum()), "k": k.value, "k_err": k.err,
                     "k_R0": k.extra["k_R0"][0], "k_R0_err": k.extra["k_R0"][1], "chi": chi.value,
                     "chi_err": chi.err})
    return rows


def _single(ds):
    return (ds.t1_group_size.values == 1) & (ds.t1_after_t2.values == 0)


def build_calibration(pooled: xr.Dataset, *, n_boot: int = 400, seed: int = 0, attrs: dict | None = None,
                      age_bins: int = 5) -> xr.Dataset:
    """Fit the pooled runs and return the calibration Dataset (pooled data + parameters + curves); the
    ageing laws on ``age_bins`` equal bins of foam age."""
    nt1 = pooled.sizes.get("t1", 0)
    nrun = pooled.sizes.get("run", 0)
    if nt1 == 0:
        raise InputError(f"calibration: the {nrun} creep runs produced no T1s; coarsen longer (fewer "
                         "until_bubbles) or use more bubbles")
    levels = np.unique(pooled.run_stress.values)
    if len(levels) < 2:
        raise InputError(f"calibration: chi needs creep runs at two or more stresses; all runs are at "
                         f"sigma = {levels[0]:.6g} T/sqrt(A) (give two or more stress_fractions)")
    m = pooled.sizes["foam"]
    if m < 2:
        raise InputError(f"calibration: uncertainties need two or more samples (independent foams), got {m}")
    kw = {"n_boot": n_boot, "seed": seed}
    sample = pooled.sample.values
    lam, alpha, dg, ab = (pooled[v].values for v in ("lambda", "alpha", "delta_gamma", "alpha_b"))
    stress = pooled.t1_stress.values
    single = _single(pooled)
    if single.sum() < 3:
        raise InputError(f"calibration: only {int(single.sum())} of {nt1} T1s are alone in their event; "
                         "the strain step per T1 cannot be fitted")
    s1 = single

    G = float(pooled.foam_G.mean())
    G_err = float(pooled.foam_G.std(ddof=1) / np.sqrt(m))
    sy = float(pooled.foam_sigma_y.mean())
    sy_err = float(pooled.foam_sigma_y.std(ddof=1) / np.sqrt(m))
    A = float(pooled.run_area.mean())
    k0 = fit.slope_k(lam[s1], alpha[s1], dg[s1], sample[s1], **kw)
    k1 = fit.slope_k(lam[s1], alpha[s1], dg[s1], sample[s1], intercept=True, **kw)
    kb, kbins = fit.binned_slope(lam[s1], alpha[s1], dg[s1], sample[s1], **kw)
    c = fit.dipole_strength(G, A, k0.value)
    c_err = abs(c) * np.hypot(k0.err / k0.value, G_err / G)
    # the same with the G each T1 answers to: δγ = c T λ sin 2α / (2 G(t) A) and G falls as bubbles grow
    Gt = pooled.t1_shear_modulus.values if "t1_shear_modulus" in pooled else np.full(nt1, np.nan)
    if np.all(np.isfinite(Gt[s1])):
        kt = fit.slope_k(lam[s1], alpha[s1], dg[s1] * Gt[s1] / G, sample[s1], **kw)
        c_t = fit.dipole_strength(G, A, kt.value)
        c_t_err = abs(c_t) * np.hypot(kt.err / kt.value, G_err / G)
        g_t1 = (float(np.mean(Gt[s1])), float(np.std(Gt[s1], ddof=1) / np.sqrt(s1.sum())))
    else:
        c_t, c_t_err, g_t1 = np.nan, np.nan, (np.nan, np.nan)
    chi, pm = fit.fit_chi(alpha, stress, sample, **kw)
    shift = fit.alpha_shift(alpha, stress, sample, **kw)
    hist = fit.alpha_histogram(alpha, stress)
    aab = fit.alpha_vs_alpha_b(alpha, ab, sample, **kw)
    f43 = fit.fraction_4_to_3(pooled.sides_before.values[:, 0], pooled.sides_after.values[:, 0], sample, **kw)
    lmean, lhist = fit.lambda_stats(lam, sample, **kw)
    rate = fit.t1_rate(pooled.t1_time.values, pooled.t1_run.values, pooled.run_duration.values,
                       pooled.run_area.values, pooled.run_sample.values, n_boot=min(n_boot, 200), seed=seed)
    runs_series = [np.flatnonzero(pooled.step_run.values == r) for r in range(nrun)]
    perb = fit.rate_per_bubble(pooled.t1_time.values, [pooled.time.values[i] for i in runs_series],
                               [pooled.bubbles.values[i] for i in runs_series])
    eq7 = fit.eq7_check(alpha, dg, stress, single, sample, pooled.run_stress.values, pooled.run_strain.values,
                        pooled.run_t1s.values, pooled.run_sample.values, G=G, A=A, chi=chi.value,
                        lambda_mean=lmean.value, n_boot=min(n_boot, 200), seed=seed)
    laws = fit.compare_alpha_laws(alpha, stress)
    with_moduli = np.all(np.isfinite(Gt))
    age = ageing.age_table(pooled, bins=age_bins, n_boot=min(n_boot, 200), seed=seed) if with_moduli else None
    cp = ageing.plastic_dipole(pooled, n_boot=min(n_boot, 200), seed=seed) if with_moduli else None
    beta = ageing.lambda_alpha_coupling(pooled, n_boot=min(n_boot, 200), seed=seed)
    nan = fit.Estimate(np.nan, np.nan, 0, 0)
    rec = (ageing.smooth_recovery(pooled, cp.value, n_boot=min(n_boot, 200), seed=seed)
           if cp is not None and np.all(np.isfinite(pooled.run_smooth.values)) else nan)
    if age is not None and cp is not None and "step_kind" in pooled:  # r per age bin (smooth_recovery law = "age")
        age["smooth_recovery"], age["smooth_recovery_err"] = ageing.age_recovery(
            pooled, cp.value, age["edges"], n_boot=min(n_boot, 200), seed=seed)
    # runs recorded before the T1 neighbourhoods were: no footprints (the lattice's "measured" one refuses)
    src, read = (fit.footprints(pooled.t1_area_core.values, pooled.t1_area_ring.values, sample,
                                n_boot=min(n_boot, 200), seed=seed)
                 if {"t1_area_core", "t1_area_ring"} <= set(pooled.data_vars) else (nan, nan))

    scalars = {
        "G": (G, G_err, "shear modulus (mean over the samples' starting foams)"),
        "sigma_y": (sy, sy_err, "yield stress (mean plateau stress of strain ramps)"),
        "k": (k0.value, k0.err, "slope of delta_gamma = k lambda sin 2alpha through the origin (single T1s)"),
        "k_R0": (*k0.extra["k_R0"], "same slope with lambda in the mean bubble radius R0 = sqrt(<A>_0/pi)"),
        "k_with_intercept": (k1.value, k1.err, "slope of delta_gamma vs lambda sin 2alpha fitted with an intercept"),
        "k_intercept": (*k1.extra["intercept"], "intercept of that fit"),
        "k_binned": (kb.value, kb.err, "slope of binned delta_gamma / sin 2alpha against lambda"),
        "k_binned_R0": (*kb.extra["k_R0"], "same slope with lambda in R0"),
        "A_cal": (A, 0.0, "area of the calibration cell"),
        "c": (c, c_err, "dipole strength p1 - p2 = c T lambda, c = 2 G A_cal k / T"),
        "c_tangent": (c_t, c_t_err, "dipole strength with each T1's own G: slope of 2 G(t) A_cal delta_gamma / T "
                                    "against lambda sin 2alpha (G(t) the tangent modulus just before)"),
        "G_t1_mean": (*g_t1, "mean tangent shear modulus of the foams at their single T1s"),
        "chi": (chi.value, chi.err, "susceptibility: P+ - P- = chi sigma (weighted linear fit)"),
        "chi_intercept": (*chi.extra["intercept"], "intercept of the P+ - P- fit (0 if isotropic at rest)"),
        "chi_sigma_y": (chi.value * sy, chi.err * sy, "chi sigma_y: P+ - P- per unit sigma/sigma_y"),
        "chi_halves_mle": (laws["halves"]["chi"], chi.err, "chi by maximum likelihood of alpha, 'halves' law"),
        "chi_two_state_mle": (laws["two_state"]["chi"], chi.err,
                              "chi by maximum likelihood of alpha, 'two_state' law"),
        "loglik_halves": (laws["halves"]["loglik"], 0.0, "log-likelihood of alpha (sigma != 0), 'halves' law"),
        "loglik_two_state": (laws["two_state"]["loglik"], 0.0,
                             "log-likelihood of alpha (sigma != 0), 'two_state' law"),
        "alpha_b_slope": (aab.value, aab.err, "slope of alpha (unwrapped to alpha_B) against alpha_B"),
        "alpha_b_intercept": (*aab.extra["intercept"], "intercept of alpha against alpha_B"),
        "alpha_b_cos2": (*aab.extra["cos2"], "mean cos 2(alpha - alpha_B)"),
        "fraction_4_to_3": (f43.value, f43.err, "fraction of T1s turning a 4-sided bubble into a 3-sided one"),
        "lambda_mean": (lmean.value, lmean.err, "mean length of the new film of a T1"),
        "R": (rate["R0"], rate["R0_err"], "T1 rate per area at foam age 0 (ageing fit R0 (1 + t/tau)^-beta)"),
        "R_age_time": (rate["tau"], rate["tau_err"], "ageing time tau of the T1 rate"),
        "R_age_exponent": (rate["beta"], rate["beta_err"], "ageing exponent beta of the T1 rate"),
        "R_mean": (rate["R_mean"], np.nan, "T1 rate per area averaged over the runs"),
        "T": (1.0, 0.0, "line tension"),
        "eq7_factor": (eq7["factor"], eq7["factor_err"], "creep strain per T1 over sigma chi T <lambda> / (G A): the O(1) "
                                              "factor of Eq. 7's scaling form"),
        "c_plastic": (cp.value if cp else np.nan, cp.err if cp else np.nan,
                      "plastic dipole strength: slope of 2 G(t) A_cal delta_gamma / T against lambda sin 2alpha "
                      "with an intercept per stress level (the softening strain of the event)"),
        "lambda_alpha_coupling": (beta.value, beta.err, "beta: lambda / <lambda>(t) = 1 + beta sigma sin 2alpha / "
                                                        "sigma_y (longer films in the favoured orientation)"),
        "smooth_recovery": (rec.value, rec.err, "r: the strain made between events per unit of the T1 steps' "
                                                "dipole strain, with the opposite sign (smooth = -r dipoles + b)"),
        "footprint_source": (src.value, src.err, "second moment per axis of a T1's four bubbles about it (a disk of "
                                                 "their area): where its eigenstrain acts"),
        "footprint_reading": (read.value, read.err, "second moment per axis of the ring of their neighbours (an "
                                                    "annulus): where the stress its orientation answers to is read"),
    }
    units = {**CALIBRATION_VARIABLES, **AGEING_SCALARS, **MEASURED_VARIABLES, **OTHER_VARIABLES}
    data = {}
    for name, (v, e, ln) in scalars.items():
        data[name] = ((), float(v), {"units": units[name], "long_name": ln})
        data[f"{name}_err"] = ((), float(e), {"units": units[name], "long_name": f"uncertainty of {name} "
                                              "(bootstrap std over samples)"})
    data.update({
        "lambda_samples": _var("lambda_sample", lam.astype(float), "sqrt(A)", "measured lambda of every T1"),
        "p_plus": _var("stress_level", pm["p_plus"], "1", "P+: fraction of T1s with alpha in (0, pi/2)"),
        "p_minus": _var("stress_level", pm["p_minus"], "1", "P-: fraction of T1s with alpha in (-pi/2, 0)"),
        "p_err": _var("stress_level", pm["err"], "1", "bootstrap uncertainty of P+ and P-"),
        "level_t1s": _var("stress_level", pm["count"].astype(np.int32), "1", "T1s at the stress"),
        "plus_mean_sin2a": _var("stress_level", shift["plus_mean_sin2a"], "1", "<sin 2alpha | alpha > 0>"),
        "plus_mean_sin2a_err": _var("stress_level", shift["plus_err"], "1", "its bootstrap uncertainty"),
        "minus_mean_sin2a": _var("stress_level", shift["minus_mean_sin2a"], "1", "<-sin 2alpha | alpha < 0>"),
        "minus_mean_sin2a_err": _var("stress_level", shift["minus_err"], "1", "its bootstrap uncertainty"),
        "alpha_density": _var(("stress_level", "alpha_bin"), hist["density"], "1/rad", "density of alpha"),
        "eq7_measured": _var("stress_level", eq7["measured"], "1", "measured creep strain per T1"),
        "eq7_first_equality": _var("stress_level", eq7["first_equality"], "1",
                                   "strain per T1 from Eq. 7's first equality (P+-, <delta_gamma(alpha)>)"),
        "eq7_ratio_first": _var("stress_level", eq7["ratio_first"], "1",
                                "first equality over measured (NaN at sigma = 0)"),
        "eq7_ratio_first_err": _var("stress_level", eq7["ratio_first_err"], "1", "its bootstrap uncertainty"),
        "eq7_scaling": _var("stress_level", eq7["scaling"], "1", "sigma chi T <lambda> / (G A)"),
        "binned_mean": _var("lambda_bin", kbins["mean"], "1", "binned mean of delta_gamma / sin 2alpha"),
        "binned_sem": _var("lambda_bin", kbins["sem"], "1", "standard error of the bin mean"),
        "binned_count": _var("lambda_bin", kbins["count"].astype(np.int32), "1", "T1s in the bin"),
        "lambda_density": _var("lambda_hist", lhist["density"], "1/sqrt(A)", "density of lambda"),
        "age_rate": _var("age_bin", rate["rate"], "1/(A time)", "T1 rate per area in the age bin"),
        "age_rate_err": _var("age_bin", rate["rate_err"], "1/(A time)", "Poisson uncertainty"),
        "age_rate_per_bubble": _var("age_bin", perb["rate"], "1/time", "T1 rate per bubble in the age bin"),
        "age_rate_per_bubble_err": _var("age_bin", perb["rate_err"], "1/time", "Poisson uncertainty"),
    })
    if age is not None:
        described = {**AGEING_VARIABLES, **AGEING_OPTIONAL}
        for name in [c for c in ageing.COLUMNS + ("smooth_recovery",) if c in age]:
            unit, long_name = described[f"age_{name}"]
            data[f"age_{name}"] = _var("age", age[name], unit, long_name)
            data[f"age_{name}_err"] = _var("age", age[f"{name}_err"], unit, "its bootstrap uncertainty")
    coords = {
        "stress_level": _var("stress_level", pm["stress"], "T/sqrt(A)", "imposed shear stress"),
        "alpha_bin": _var("alpha_bin", hist["centres"], "rad", "alpha bin centre"),
        "lambda_bin": _var("lambda_bin", kbins["lambda"], "sqrt(A)", "mean lambda of the bin"),
        "lambda_hist": _var("lambda_hist", 0.5 * (lhist["edges"][1:] + lhist["edges"][:-1]), "sqrt(A)",
                            "lambda bin centre"),
        "age_bin": _var("age_bin", rate["centres"], "time", "foam age bin centre"),
    }
    if age is not None:
        coords["age"] = _var("age", age["centres"], "time", "foam age: centre of the bin of the ageing laws")
        coords["age_edge"] = _var("age_edge", age["edges"], "time", "edges of the age bins")
    fits = xr.Dataset(data, coords=coords)
    out = xr.merge([pooled, fits], combine_attrs="override")
    out.attrs = {**(attrs or {}), "alpha_law": laws["preferred"],
                 "alpha_law_delta_loglik": float(laws["delta_loglik"]), "n_t1": int(nt1), "n_runs": int(nrun),
                 "n_samples": int(m), "n_boot": int(n_boot), "bootstrap_seed": int(seed),
                 "delta_gamma_fits_use": "T1s alone in their event (t1_group_size == 1, not after a T2)"}
    return out


def write_calibration(ds: xr.Dataset, path):
    """Write atomically (``mesofoam.core.io.write_dataset``) after checking the Dataset."""
    check(ds, str(path))
    return write_dataset(ds, path)


def check(ds: xr.Dataset, where: str = "calibration") -> None:
    """Every parameter present as a finite-or-NaN scalar with its units and its ``_err``; else InputError."""
    for name, unit in {**CALIBRATION_VARIABLES, **AGEING_SCALARS, **MEASURED_VARIABLES, **OTHER_VARIABLES}.items():
        for v in (name, f"{name}_err"):
            if v not in ds:
                raise InputError(f"{where}: calibration variable {v} is missing")
            if ds[v].ndim != 0:
                raise InputError(f"{where}: calibration variable {v} must be a scalar, has shape {ds[v].shape}")
            got = ds[v].attrs.get("units")
            if got != unit:
                raise InputError(f"{where}: calibration variable {v} has units {got!r}, expected {unit!r}")
    if "lambda_samples" not in ds or ds.lambda_samples.attrs.get("units") != "sqrt(A)":
        raise InputError(f"{where}: calibration variable lambda_samples (units 'sqrt(A)') is missing")
    if ds.attrs.get("alpha_law") not in fit.ALPHA_LAWS:
        raise InputError(f"{where}: global attribute alpha_law must be one of {', '.join(fit.ALPHA_LAWS)}, "
                         f"got {ds.attrs.get('alpha_law')!r}")


def read_calibration(path) -> xr.Dataset:
    """Read ``calibration.nc`` back, validated (missing variables or wrong units → InputError)."""
    ds = read_dataset(path)
    check(ds, str(path))
    return ds


def summary(ds: xr.Dataset) -> str:
    """A few lines: the main parameters with their uncertainties."""
    def pm(name, fmt=".4g"):
        return f"{name} = {float(ds[name]):{fmt}} ± {float(ds[name + '_err']):.2g} {ds[name].attrs['units']}"
    lines = [pm("G"), pm("sigma_y"), pm("k"), pm("k_R0"), pm("k_binned_R0"), pm("c"),
             *([pm("c_tangent")] if "c_tangent" in ds and np.isfinite(float(ds.c_tangent)) else []), pm("chi"), pm("chi_sigma_y"),
             pm("alpha_b_slope"), pm("fraction_4_to_3"), pm("lambda_mean"), pm("R"), pm("R_age_time"),
             pm("R_age_exponent"), f"eq7_factor = {float(ds.eq7_factor):.4g}",
             f"alpha_law = {ds.attrs['alpha_law']} (delta loglik {ds.attrs['alpha_law_delta_loglik']:.3g})",
             f"{ds.attrs['n_t1']} T1s in {ds.attrs['n_runs']} runs of {ds.attrs['n_samples']} samples"]
    return "\n".join(lines)
