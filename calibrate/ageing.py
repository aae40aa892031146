"""How a coarsening foam ages, measured from the creep runs of a calibration: the laws the lattice's
``ageing_material`` effect applies, with their uncertainties (bootstrap over samples).

Per age bin (equal bins of foam age t, in 1/(κT), from 0 to the shortest run's duration), over the runs:

* ⟨A⟩(t) — the mean bubble area (A = ⟨A⟩₀): the coarsening law, ⟨A⟩ linear in t once the foam is
  past the start-up transient of a fresh Voronoi foam (T2s begin only when bubbles have shrunk away);
* r(t) — T1s per bubble per unit time (count / ∫ N dt); the lattice's event rate per area is r/⟨A⟩;
* G(t) — the tangent shear modulus at the T1s (``t1_shear_modulus``), T/√A;
* ⟨λ⟩(t) — the mean length of the new films, √A;
* χ(t) — the susceptibility P+ − P− = χ σ fitted in the bin (weighted over the stress levels), √A/T.

Self-similar coarsening predicts G √⟨A⟩, ⟨λ⟩/√⟨A⟩, r ⟨A⟩ constant (and χ/√⟨A⟩, if the bias answers to
σ/σ_y with σ_y ∝ T/√⟨A⟩); :func:`age_table` gives the numbers to test that (docs/multiscale.md).

Two couplings per T1, fitted on the single T1s:

* the plastic dipole strength: δγ = c T λ sin 2α / (2 G A) + b(σ), with each T1's own G and a
  separate intercept b per stress level — the intercepts take the elastic strain σ Δ(1/G) of the
  foam softening at the event, which is not a dipole; c_plastic is what is left;
* the λ–α coupling: under stress the favoured orientation makes longer films,
  λ / ⟨λ⟩(t) = 1 + β σ sin 2α / σ_y (the stress resolved on the new film's orientation, over σ_y).
"""
from __future__ import annotations

import numpy as np

from ..core.errors import InputError
from ..core.stats import bootstrap, bootstrap_draws, groups, line
from . import fit
from .budget import KINDS


def _run_series(pooled):
    """Per run: (time, bubbles, mean area) arrays of its series."""
    sr = pooled.step_run.values
    return [(pooled.time.values[sr == r], pooled.bubbles.values[sr == r].astype(float),
             pooled.mean_area.values[sr == r]) for r in range(pooled.sizes["run"])]


def area_at_t1s(pooled) -> np.ndarray:
    """⟨A⟩ (A) of the T1's foam at the T1 time, from its run's series."""
    series = _run_series(pooled)
    out = np.empty(pooled.sizes["t1"])
    for r, (t, _, a) in enumerate(series):
        m = pooled.t1_run.values == r
        out[m] = np.interp(pooled.t1_time.values[m], t, a)
    return out


def _bin_of(edges, t) -> tuple[np.ndarray, np.ndarray]:
    """The bin of ``edges`` each time of ``t`` falls in (clipped to the bins) and whether it is inside them."""
    t = np.asarray(t)
    which = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, len(edges) - 2)
    return which, (t >= edges[0]) & (t < edges[-1])


def _bin_stats(t1, runs, edges, series, t1_time, t1_run, G, lam, alpha, stress):
    """The age table's columns for the T1 rows ``t1`` and the runs ``runs`` (see the module docstring)."""
    nb = len(edges) - 1
    area, expo = np.zeros(nb), np.zeros(nb)
    for r in runs:
        t, N, a = series[r]
        for j, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
            tt = np.clip(t, lo, hi)
            w = np.diff(tt)
            expo[j] += np.sum(N[:-1] * w)       # ∫ N dt (N piecewise constant between points)
            area[j] += np.sum(a[:-1] * w)       # ∫ <A> dt
    span = (edges[1:] - edges[:-1]) * len(runs)
    which, inside = _bin_of(edges, t1_time[t1])
    which, rows = which[inside], t1[inside]
    cnt = np.bincount(which, minlength=nb).astype(float)
    with np.errstate(all="ignore"):
        rate = cnt / expo
        Gm = np.bincount(which, G[rows], nb) / cnt
        lm = np.bincount(which, lam[rows], nb) / cnt
    chi = np.full(nb, np.nan)
    for j in range(nb):
        sel = rows[which == j]
        levels = np.unique(stress[sel])
        if len(levels) >= 2:
            p = np.array([np.mean(alpha[sel][stress[sel] == s] > 0) for s in levels])
            n = np.array([np.sum(stress[sel] == s) for s in levels])
            var = np.maximum(p * (1 - p), 0.25 / n) / n
            chi[j] = line(levels, 2 * p - 1, 1 / (4 * var))[0]
    return np.stack([area / span, rate, Gm, lm, chi])


COLUMNS = ("mean_area", "t1_rate_per_bubble", "G", "lambda_mean", "chi")


def age_table(pooled, bins: int = 5, n_boot: int = 200, seed=0) -> dict:
    """The laws of ageing per age bin, with bootstrap-over-samples errors: {"edges", "centres", and for
    each of :data:`COLUMNS` its values and ``<name>_err``}. Needs T1 moduli (``t1_shear_modulus``)."""
    if "t1_shear_modulus" not in pooled or not np.all(np.isfinite(pooled.t1_shear_modulus.values)):
        raise InputError("calibration: the ageing laws need the tangent modulus of every T1 (t1_shear_modulus)")
    series = _run_series(pooled)
    tmax = min(float(t[-1]) for t, _, _ in series)
    edges = np.linspace(0.0, tmax, bins + 1)
    args = (edges, series, pooled.t1_time.values, pooled.t1_run.values, pooled.t1_shear_modulus.values,
            pooled["lambda"].values, pooled.alpha.values, pooled.t1_stress.values)
    run_sample = pooled.run_sample.values
    labels, t1_rows = groups(pooled.sample.values)
    run_rows = [np.flatnonzero(run_sample == s) for s in labels]
    value = _bin_stats(np.arange(pooled.sizes["t1"]), np.arange(pooled.sizes["run"]), *args)

    def draw(pick):
        t1 = np.concatenate([t1_rows[i] for i in pick])
        runs = np.concatenate([run_rows[i] for i in pick])
        return _bin_stats(t1, runs, *args)

    draws = np.array(bootstrap_draws(draw, len(labels), n_boot, seed))
    with np.errstate(all="ignore"):
        err = np.nanstd(draws, axis=0, ddof=1)
    out = {"edges": edges, "centres": 0.5 * (edges[1:] + edges[:-1])}
    for k, name in enumerate(COLUMNS):
        out[name], out[f"{name}_err"] = value[k], err[k]
    return out


def _single(pooled):
    return (pooled.t1_group_size.values == 1) & (pooled.t1_after_t2.values == 0)


def plastic_dipole(pooled, n_boot: int = 200, seed=0) -> fit.Estimate:
    """c_plastic (1): δγ = c T λ sin 2α / (2 G A) + b(σ) over the single T1s, each with its own G, with a
    separate intercept b per stress level (the elastic strain of the event's softening)."""
    s1 = _single(pooled)
    G, A = pooled.t1_shear_modulus.values[s1], float(pooled.run_area.mean())
    y = 2 * G * A * pooled.delta_gamma.values[s1]  # c T λ sin 2α + 2 G A b(σ), T = 1
    x = pooled["lambda"].values[s1] * np.sin(2 * pooled.alpha.values[s1])
    levels, which = fit.stresses_of(pooled.t1_stress.values[s1])

    def stat(idx):
        X = np.column_stack([x[idx]] + [(which[idx] == j).astype(float) for j in range(len(levels))])
        coef, *_ = np.linalg.lstsq(X, y[idx], rcond=None)
        return coef[0]

    value = stat(np.arange(len(x)))
    err, m = bootstrap(stat, pooled.sample.values[s1], n_boot, seed)
    return fit.Estimate(float(value), float(err), len(x), m)


def smooth_recovery(pooled, c: float, n_boot: int = 200, seed=0) -> fit.Estimate:
    """r (1): the strain made between events, smooth = −r · dipoles + b over the runs, dipoles = c Σ λ sin 2α
    /(2 G A) of each run's T1s (``calibrate.budget``), b one offset (the drift at rest): the part of the
    T1 steps' strain the coarsening between events takes back."""
    smooth, dip = pooled.run_smooth.values, c * pooled.run_dipole_sum.values
    run_sample = pooled.run_sample.values

    def stat(idx):
        coef, *_ = np.linalg.lstsq(np.column_stack([dip[idx], np.ones(len(idx))]), smooth[idx], rcond=None)
        return -coef[0]

    value = stat(np.arange(len(smooth)))
    err, m = bootstrap(stat, run_sample, n_boot, seed)
    return fit.Estimate(float(value), float(err), len(smooth), m)


def _recovery_parts(pooled, c: float, edges):
    """Per run and age bin: (smooth, dipoles) — the strain of the run's coarsening steps ending in the bin
    (``step_kind``, calibrate.budget.KINDS) and c Σ λ sin 2α / (2 G A) of its T1s in the bin; (runs, bins)."""
    nb, nrun = len(edges) - 1, pooled.sizes["run"]
    sr, t, kind = pooled.step_run.values, pooled.time.values, pooled.step_kind.values
    dg = np.diff(pooled.strain.values)
    step = (kind[1:] == KINDS.index("step")) & (sr[1:] == sr[:-1])  # increments within a run
    smooth = np.zeros((nrun, nb))
    j, inside = _bin_of(edges, t[1:])
    inside &= step
    np.add.at(smooth, (sr[1:][inside], j[inside]), dg[inside])
    tr, tt = pooled.t1_run.values, pooled.t1_time.values
    x = c * pooled["lambda"].values * np.sin(2 * pooled.alpha.values) / (
        2 * pooled.t1_shear_modulus.values * pooled.run_area.values[tr])
    dip = np.zeros((nrun, nb))
    k, ok = _bin_of(edges, tt)
    np.add.at(dip, (tr[ok], k[ok]), x[ok])
    return smooth, dip


def age_recovery(pooled, c: float, edges, n_boot: int = 200, seed=0) -> tuple[np.ndarray, np.ndarray]:
    """r_k (1) per age bin of ``edges`` (time): the smooth strain the imposed stress makes in the bin per
    unit of the dipole strain it makes there, r_k = −cov(smooth_k, σ) / cov(dipoles_k, σ) over the runs
    (the two from each run's coarsening steps and T1s in the bin, :func:`_recovery_parts`), with bootstrap-
    over-samples errors; NaN where the dipoles do not answer to σ. Against σ and not run by run as
    :func:`smooth_recovery`: within one stress a short bin's dipole sum varies by its few T1s' orientations,
    noise the smooth strain does not follow, which would bias a run-by-run slope towards 0. Needs the
    series' ``step_kind``."""
    if "step_kind" not in pooled:
        raise InputError("calibration: the age-resolved recovery needs the kinds of the series points "
                         "(step_kind: runs recorded with their point_kind)")
    smooth, dip = _recovery_parts(pooled, c, np.asarray(edges, float))
    sigma, run_sample = pooled.run_stress.values, pooled.run_sample.values

    def stat(idx):
        s = sigma[idx] - sigma[idx].mean()
        num, den = s @ smooth[idx], s @ dip[idx]
        with np.errstate(all="ignore"):
            return np.where(den != 0, -num / den, np.nan)

    value = stat(np.arange(len(run_sample)))
    labels, rows = groups(run_sample)
    draws = np.array(bootstrap_draws(lambda pick: stat(np.concatenate([rows[i] for i in pick])), len(labels),
                                     n_boot, seed))
    with np.errstate(all="ignore"):
        err = np.nanstd(draws, axis=0, ddof=1)
    return value, err


def lambda_alpha_coupling(pooled, area=None, n_boot: int = 200, seed=0) -> fit.Estimate:
    """β (1): λ / (l √⟨A⟩) = 1 + β σ sin 2α / σ_y over all T1s, l = ⟨λ/√⟨A⟩⟩ (the film length in units
    of the current bubble size, against the stress resolved on the film's orientation)."""
    area = area_at_t1s(pooled) if area is None else area
    u = pooled["lambda"].values / np.sqrt(area)
    sy = float(pooled.foam_sigma_y.mean())
    x = pooled.t1_stress.values * np.sin(2 * pooled.alpha.values) / sy

    def stat(idx):
        a, b = line(x[idx], u[idx])
        return a / b

    value = stat(np.arange(len(x)))
    err, m = bootstrap(stat, pooled.sample.values, n_boot, seed)
    return fit.Estimate(float(value), float(err), len(x), m)
