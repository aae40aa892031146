"""Fits of the calibration: pure functions on the arrays of a pooled T1 table (the seed paper's analysis).

Units (docs/design.md §3): T = 1, ⟨A⟩_0 = 1 (lengths in √⟨A⟩_0 = "sqrt(A)"; the paper's R0 = √(⟨A⟩_0/π), so
λ/R0 = λ √π), stress in T/√⟨A⟩_0, time in 1/(κT). Angles α, α_B in (−π/2, π/2] from x1 (axial: α and
α + π are the same direction).

Uncertainties are bootstrap standard deviations over *samples* (independent foams, the ``sample`` index
of every T1): the T1s of one foam are correlated (same structure, same G), so resampling T1s would
understate the error. Every fit that cannot be made from its data (no T1s, one stress only, one sample)
raises :class:`~mesofoam.core.errors.InputError` with a one-line message instead of returning a bad number.

Conventions of the strain statistics: δγ of a T1 that shares its relaxation with others (``group_size``
> 1, or after a T2) is the strain jump of the whole event, so the δγ fits use the *single* T1s only
(``single`` mask); rates and λ use all T1s.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from ..core.errors import InputError
from ..core.stats import bootstrap, bootstrap_draws, fold_angle, line

#: λ in units of the paper's mean bubble radius R0 = √(⟨A⟩_0/π): λ/R0 = λ · LAMBDA_TO_R0
LAMBDA_TO_R0 = float(np.sqrt(np.pi))
ALPHA_LAWS = ("halves", "two_state")


@dataclass(frozen=True)
class Estimate:
    """A fitted value with its bootstrap-over-samples standard deviation ``err``."""

    value: float
    err: float
    n: int  # data points (T1s) used
    n_samples: int  # independent foams they came from
    extra: dict = field(default_factory=dict)  # secondary fitted quantities (name -> (value, err))


# ---------------------------------------------------------------- helpers


def _arrays(*arrays):
    out = [np.asarray(a, float) for a in arrays]
    n = len(out[0])
    if any(len(a) != n for a in out):
        raise InputError(f"calibration arrays differ in length: {[len(a) for a in out]}")
    return out


def _need(n, what, minimum=3):
    if n < minimum:
        raise InputError(f"calibration: {what}: need at least {minimum} T1s, got {n}"
                         + (" (no T1s: run longer or with more bubbles)" if n == 0 else ""))


# ---------------------------------------------------------------- Eq. 6: δγ = k λ sin 2α


def slope_k(lam, alpha, delta_gamma, sample, *, intercept: bool = False, n_boot: int = 400, seed=0) -> Estimate:
    """Slope k of δγ against λ sin 2α (Eq. 6), through the origin or with an intercept.

    λ in sqrt(A) → k in 1/sqrt(A) (multiply by 1/LAMBDA_TO_R0 for λ in R0, the paper's 0.0021).
    ``extra``: ``intercept`` (1) when fitted, ``k_R0`` (the slope with λ in R0).
    """
    lam, alpha, dg = _arrays(lam, alpha, delta_gamma)
    _need(len(lam), "slope of delta_gamma vs lambda sin 2 alpha")
    x = lam * np.sin(2 * alpha)

    def stat(idx):
        if np.ptp(x[idx]) == 0:
            return np.full(2, np.nan)
        return np.array(line(x[idx], dg[idx], intercept=intercept))

    a, b = stat(np.arange(len(x)))
    err, m = bootstrap(stat, sample, n_boot, seed)
    extra = {"k_R0": (a / LAMBDA_TO_R0, err[0] / LAMBDA_TO_R0)}
    if intercept:
        extra["intercept"] = (b, err[1])
    return Estimate(float(a), float(err[0]), len(x), m, extra)


def dipole_strength(G, A, k, T=1.0):
    """c = 2 G A k / T (1): p1 − p2 = c T λ from δγ = k λ sin 2α on a box of area A (Eq. 3)."""
    return 2.0 * G * A * k / T


def binned_slope(lam, alpha, delta_gamma, sample, *, bins: int = 8, min_sin: float = 0.3, n_boot: int = 400,
                 seed=0) -> tuple[Estimate, dict]:
    """Slope of the binned δγ / sin 2α against λ (the paper's Fig. 3b), with an intercept.

    T1s with |sin 2α| < ``min_sin`` are left out (dividing by a small sine amplifies noise). λ is binned
    in equal-count bins (edges fixed from all the data); the line is fitted to the bin means weighted by
    their counts. Returns the slope (1/sqrt(A)) and the bins (centres, means, standard errors, counts);
    ``extra``: ``k_R0``, ``intercept`` (1) and ``lambda0`` = −intercept/slope, the λ where the line crosses
    zero (the unit of λ).
    """
    lam, alpha, dg = _arrays(lam, alpha, delta_gamma)
    s2a = np.sin(2 * alpha)
    keep = np.abs(s2a) >= min_sin
    _need(int(keep.sum()), f"binned delta_gamma/sin 2alpha (|sin 2alpha| >= {min_sin})", minimum=2 * bins)
    lam, y, sample = lam[keep], dg[keep] / s2a[keep], np.asarray(sample)[keep]
    edges = np.quantile(lam, np.linspace(0, 1, bins + 1))
    edges[-1] = np.nextafter(edges[-1], np.inf)
    which = np.clip(np.searchsorted(edges, lam, side="right") - 1, 0, bins - 1)

    def means(idx):
        cnt = np.bincount(which[idx], minlength=bins)
        with np.errstate(all="ignore"):
            xm = np.bincount(which[idx], lam[idx], bins) / cnt
            ym = np.bincount(which[idx], y[idx], bins) / cnt
        return xm, ym, cnt

    def stat(idx):
        xm, ym, cnt = means(idx)
        ok = cnt > 0
        if ok.sum() < 2:
            return np.full(3, np.nan)
        a, b = line(xm[ok], ym[ok], cnt[ok])
        return np.array([a, b, -b / a if a else np.nan])

    all_idx = np.arange(len(lam))
    xm, ym, cnt = means(all_idx)
    ysq = np.bincount(which, y**2, bins) / cnt
    sem = np.sqrt(np.maximum(ysq - ym**2, 0) / np.maximum(cnt - 1, 1))
    a, b, l0 = stat(all_idx)
    err, m = bootstrap(stat, sample, n_boot, seed)
    est = Estimate(float(a), float(err[0]), len(lam), m,
                   {"k_R0": (a / LAMBDA_TO_R0, float(err[0]) / LAMBDA_TO_R0), "intercept": (float(b), float(err[1])),
                    "lambda0": (float(l0), float(err[2]))})
    return est, {"lambda": xm, "mean": ym, "sem": sem, "count": cnt}


# ---------------------------------------------------------------- orientation: α, P±, χ, α_B


def stresses_of(stress, tol: float = 1e-9):
    """The distinct imposed stresses (sorted) and the index of each row's stress level."""
    stress = np.asarray(stress, float)
    levels = np.unique(np.round(stress / tol) * tol) if len(stress) else np.array([])
    which = np.argmin(np.abs(stress[:, None] - levels[None, :]), axis=1) if len(stress) else np.array([], int)
    return levels, which


def p_plus_minus(alpha, stress, sample, *, n_boot: int = 400, seed=0) -> dict:
    """P+ (α ∈ (0, π/2)) and P− = 1 − P+ at each imposed stress, with bootstrap-over-samples errors.

    Returns arrays over the stress levels: ``stress``, ``p_plus``, ``p_minus``, ``err`` (of P+; P− has
    the same), ``count``.
    """
    alpha, stress = _arrays(alpha, stress)
    _need(len(alpha), "P+ and P-", minimum=1)
    levels, which = stresses_of(stress)
    L = len(levels)
    plus = (alpha > 0).astype(float)

    def stat(idx):
        cnt = np.bincount(which[idx], minlength=L)
        with np.errstate(all="ignore"):
            return np.bincount(which[idx], plus[idx], L) / cnt

    cnt = np.bincount(which, minlength=L)
    p = stat(np.arange(len(alpha)))
    if (cnt == 0).any():
        raise InputError("calibration: a stress level without T1s")
    err, _ = bootstrap(stat, sample, n_boot, seed)
    return {"stress": levels, "p_plus": p, "p_minus": 1 - p, "err": err, "count": cnt}


def fit_chi(alpha, stress, sample, *, n_boot: int = 400, seed=0) -> tuple[Estimate, dict]:
    """Susceptibility χ (sqrt(A)/T) from P+ − P− = χ σ (+ b): a linear fit weighted by 1/err² of each level.

    Needs at least two distinct stresses. The error is the bootstrap over samples of the whole fit
    (weights re-estimated by binomial variance inside each draw). ``extra['intercept']``: b (should be 0).
    """
    alpha, stress = _arrays(alpha, stress)
    _need(len(alpha), "susceptibility chi", minimum=1)
    levels, which = stresses_of(stress)
    if len(levels) < 2:
        raise InputError(f"calibration: chi needs T1s at two or more different stresses; all T1s are at "
                         f"sigma = {levels[0]:.6g} T/sqrt(A)")
    pm = p_plus_minus(alpha, stress, sample, n_boot=n_boot, seed=seed)
    L = len(levels)
    plus = (alpha > 0).astype(float)

    def fit(idx):
        cnt = np.bincount(which[idx], minlength=L)
        ok = cnt > 0
        if ok.sum() < 2:
            return np.full(2, np.nan)
        p = np.bincount(which[idx], plus[idx], L)[ok] / cnt[ok]
        var = np.maximum(p * (1 - p), 0.25 / cnt[ok]) / cnt[ok]  # binomial, floored away from p = 0, 1
        return np.array(line(levels[ok], 2 * p - 1, 1 / (4 * var)))

    a, b = fit(np.arange(len(alpha)))
    err, m = bootstrap(fit, sample, n_boot, seed)
    return Estimate(float(a), float(err[0]), len(alpha), m, {"intercept": (float(b), float(err[1]))}), pm


def alpha_histogram(alpha, stress, bins: int = 12) -> dict:
    """Density of α (1/rad) at each stress level over ``bins`` equal bins of (−π/2, π/2]."""
    alpha, stress = _arrays(alpha, stress)
    levels, which = stresses_of(stress)
    edges = np.linspace(-np.pi / 2, np.pi / 2, bins + 1)
    dens = np.array([np.histogram(alpha[which == i], edges, density=True)[0] for i in range(len(levels))])
    return {"stress": levels, "edges": edges, "centres": 0.5 * (edges[1:] + edges[:-1]), "density": dens}


def alpha_shift(alpha, stress, sample, *, n_boot: int = 400, seed=0) -> dict:
    """How α moves with stress inside each half: ⟨sin 2α | α > 0⟩ and ⟨−sin 2α | α < 0⟩ per stress.

    Under the 'halves' law α is uniform in each half whatever σ, so both stay 2/π; under 'two_state' the
    favoured half concentrates near ±π/4 (its mean rises) and the other flattens. Errors: bootstrap.
    """
    alpha, stress = _arrays(alpha, stress)
    levels, which = stresses_of(stress)
    L = len(levels)
    s = np.sin(2 * alpha)
    pos = alpha > 0

    def stat(idx):
        w = which[idx]
        p, q = pos[idx], ~pos[idx]
        with np.errstate(all="ignore"):
            mp = np.bincount(w[p], s[idx][p], L) / np.bincount(w[p], minlength=L)
            mn = -np.bincount(w[q], s[idx][q], L) / np.bincount(w[q], minlength=L)
        return np.concatenate([mp, mn])

    v = stat(np.arange(len(alpha)))
    err, _ = bootstrap(stat, sample, n_boot, seed)
    return {"stress": levels, "plus_mean_sin2a": v[:L], "plus_err": err[:L], "minus_mean_sin2a": v[L:],
            "minus_err": err[L:]}


def alpha_vs_alpha_b(alpha, alpha_b, sample, *, n_boot: int = 400, seed=0) -> Estimate:
    """Slope of α against α_B (the paper's Fig. 4a), with an intercept.

    Angles are axial: α is unwrapped to the branch nearest α_B, α_u = α_B + fold(α − α_B), so a pair
    (89°, −89°) counts as 2° apart, not 178°. ``extra``: ``intercept`` (rad), ``cos2`` = ⟨cos 2(α − α_B)⟩.
    """
    alpha, ab = _arrays(alpha, alpha_b)
    _need(len(alpha), "alpha vs alpha_B")
    au = ab + fold_angle(alpha - ab)
    c2 = np.cos(2 * (alpha - ab))

    def stat(idx):
        if np.ptp(ab[idx]) == 0:
            return np.full(3, np.nan)
        return np.array([*line(ab[idx], au[idx]), c2[idx].mean()])

    a, b, c = stat(np.arange(len(alpha)))
    err, m = bootstrap(stat, sample, n_boot, seed)
    return Estimate(float(a), float(err[0]), len(alpha), m, {"intercept": (float(b), float(err[1])),
                                                            "cos2": (float(c), float(err[2]))})


def fraction_4_to_3(sides_before_small, sides_after_small, sample, *, n_boot: int = 400, seed=0) -> Estimate:
    """Fraction of T1s whose smaller losing bubble goes from 4 to 3 sides (paper: 85 %)."""
    sb, sa = _arrays(sides_before_small, sides_after_small)
    _need(len(sb), "fraction of 4->3 T1s", minimum=1)
    hit = ((sb == 4) & (sa == 3)).astype(float)
    err, m = bootstrap(lambda i: hit[i].mean(), sample, n_boot, seed)
    return Estimate(float(hit.mean()), float(err), len(sb), m)


def lambda_stats(lam, sample, *, bins: int = 20, n_boot: int = 400, seed=0) -> tuple[Estimate, dict]:
    """⟨λ⟩ (sqrt(A)) with its bootstrap error, and the density of λ (1/sqrt(A)) on ``bins`` bins."""
    (lam,) = _arrays(lam)
    _need(len(lam), "mean lambda", minimum=1)
    err, m = bootstrap(lambda i: lam[i].mean(), sample, n_boot, seed)
    dens, edges = np.histogram(lam, bins=bins, range=(0, lam.max()), density=True)
    return Estimate(float(lam.mean()), float(err), len(lam), m), {"edges": edges, "density": dens}


def footprints(area_core, area_ring, sample, *, n_boot: int = 400, seed=0) -> tuple[Estimate, Estimate]:
    """Where a T1 acts and where its orientation is decided, as second moments per axis (A) about it.

    The *source*: its four bubbles, taken as a disk of their area A_core: A_core/(4π). The *reading*:
    the ring of their neighbours (the stress their orientation answers to, docs/multiscale.md), taken
    as the annulus between the disks of A_core and A_core + A_ring: (2 A_core + A_ring)/(4π). Means over
    the T1s (areas just before each, in ⟨A⟩₀) with bootstrap errors over samples."""
    core, ring = _arrays(area_core, area_ring)
    sample = np.asarray(sample)
    _need(len(core), "footprints", minimum=1)
    src, read = core / (4 * np.pi), (2 * core + ring) / (4 * np.pi)
    (e_src, e_read), m = bootstrap(lambda i: np.array([src[i].mean(), read[i].mean()]), sample, n_boot, seed)
    return (Estimate(float(src.mean()), float(e_src), len(src), m),
            Estimate(float(read.mean()), float(e_read), len(read), m))


# ---------------------------------------------------------------- T1 rate and ageing


def _age_integral(t, tau, beta):
    """∫_0^t (1 + s/τ)^−β ds."""
    if abs(beta) < 1e-12:
        return np.asarray(t, float) + 0.0
    if abs(beta - 1) < 1e-9:
        return tau * np.log1p(t / tau)
    return tau * ((1 + t / tau) ** (1 - beta) - 1) / (1 - beta)


def _ageing_mle(times, durations, areas, start=None):
    """Maximum-likelihood R0, τ, β of a Poisson process of intensity A_r R0 (1 + t/τ)^−β on [0, T_r].

    R0 is profiled out; (log τ, β) by bounded L-BFGS-B from a few starts (or from ``start``), with
    β ∈ [0, 10] (a rate that does not decay gives β = 0) and τ ∈ [1e-3, 1e3] × the longest run.
    """
    times = np.asarray(times, float)
    n = len(times)
    tmax = float(np.max(durations))
    bounds = [(np.log(1e-3 * tmax), np.log(1e3 * tmax)), (0.0, 10.0)]

    def nll(p):
        tau, beta = np.exp(p[0]), p[1]
        expo = np.sum(areas * _age_integral(durations, tau, beta))
        r0 = n / expo  # profiled out
        return -(n * np.log(r0) - beta * np.sum(np.log1p(times / tau)) - n)

    best = None
    starts = [(np.log(t0 * tmax), b0) for t0 in (0.03, 0.3, 3.0) for b0 in (0.5, 1.5, 3.0)]
    for x0 in starts if start is None else [start]:
        res = optimize.minimize(nll, x0, method="L-BFGS-B", bounds=bounds)
        if best is None or res.fun < best.fun:
            best = res
    tau, beta = float(np.exp(best.x[0])), float(best.x[1])
    r0 = n / float(np.sum(areas * _age_integral(durations, tau, beta)))
    return np.array([r0, tau, beta])


def t1_rate(t1_time, t1_run, run_duration, run_area, run_sample, *, bins: int = 10, n_boot: int = 200,
            seed=0) -> dict:
    """T1 rate per area R(t) (1/(A time)) against foam age, and the ageing fit R(t) = R0 (1 + t/τ)^−β.

    ``t1_run`` indexes the runs (each a foam coarsening from age 0 for ``run_duration`` over a cell of
    ``run_area``); ``run_sample`` is each run's sample. The fit is the exact maximum likelihood of the
    pooled T1 times as an inhomogeneous Poisson process; errors by bootstrap over samples. Also returns
    the binned R(t) with Poisson errors, and R over the whole runs (count / exposure).
    """
    t = np.asarray(t1_time, float)
    run = np.asarray(t1_run, int)
    dur, area, rs = (np.asarray(a) for a in (run_duration, run_area, run_sample))
    dur, area = dur.astype(float), area.astype(float)
    _need(len(t), "T1 rate and its ageing", minimum=10)
    edges = np.linspace(0, dur.max(), bins + 1)
    exposure = np.array([np.sum(area * np.clip(np.minimum(dur, hi) - lo, 0, None))
                         for lo, hi in zip(edges[:-1], edges[1:])])
    counts = np.histogram(t, edges)[0]
    with np.errstate(all="ignore"):
        rate, rate_err = counts / exposure, np.sqrt(counts) / exposure
    p = _ageing_mle(t, dur, area)
    start = (np.log(p[1]), p[2])
    # bootstrap over samples: draw samples, take all their runs
    labels = np.unique(rs)

    def stat(pick):
        runs = np.concatenate([np.flatnonzero(rs == labels[i]) for i in pick])
        tt = np.concatenate([t[run == r] for r in runs])
        if len(tt) < 10:
            raise InputError("too few T1s in a bootstrap draw")
        return _ageing_mle(tt, dur[runs], area[runs], start)

    draws = bootstrap_draws(stat, len(labels), n_boot, seed) if len(labels) >= 2 else []
    if len(labels) < 2 or len(draws) < 0.95 * n_boot:
        raise InputError(f"calibration: the ageing fit needs at least 2 samples with T1s, got {len(labels)}")
    perr = np.std(np.array(draws), axis=0, ddof=1)
    total = len(t) / float(np.sum(area * dur))
    return {"edges": edges, "centres": 0.5 * (edges[1:] + edges[:-1]), "rate": rate, "rate_err": rate_err,
            "count": counts, "R0": p[0], "R0_err": perr[0], "tau": p[1], "tau_err": perr[1], "beta": p[2],
            "beta_err": perr[2], "R_mean": total}


def rate_per_bubble(t1_time, series_time, series_bubbles, *, bins: int = 10, tmax=None) -> dict:
    """T1 rate per bubble (1/time) in age bins: T1 count / ∫ N(t) dt, pooled over runs.

    ``series_time``, ``series_bubbles``: lists (one per run) of the run's time series (N piecewise
    constant between points).
    """
    t = np.asarray(t1_time, float)
    tmax = max(float(np.max(s)) for s in series_time) if tmax is None else tmax
    edges = np.linspace(0, tmax, bins + 1)
    expo = np.zeros(bins)
    for ts, ns in zip(series_time, series_bubbles):
        ts, ns = np.asarray(ts, float), np.asarray(ns, float)
        for j, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
            a, b = np.clip(ts[:-1], lo, hi), np.clip(ts[1:], lo, hi)
            expo[j] += np.sum(ns[:-1] * (b - a))
    counts = np.histogram(t, edges)[0]
    with np.errstate(all="ignore"):
        return {"edges": edges, "centres": 0.5 * (edges[1:] + edges[:-1]), "rate": counts / expo,
                "rate_err": np.sqrt(counts) / expo, "count": counts}


# ---------------------------------------------------------------- Eq. 7


def mean_step_by_alpha(alpha, delta_gamma, *, bins_per_half: int = 6, strict: bool = True) -> dict:
    """⟨δγ(α)⟩ on equal α bins in each half, and its integrals over each half (rad).

    An empty bin raises :class:`InputError` (``strict``) or makes its mean and its half's integral NaN."""
    alpha, dg = _arrays(alpha, delta_gamma)
    edges = np.linspace(-np.pi / 2, np.pi / 2, 2 * bins_per_half + 1)
    which = np.clip(np.searchsorted(edges, alpha, side="right") - 1, 0, 2 * bins_per_half - 1)
    cnt = np.bincount(which, minlength=2 * bins_per_half)
    if strict and (cnt == 0).any():
        raise InputError(f"calibration: Eq. 7 needs T1s in every alpha bin ({2 * bins_per_half} bins); "
                         f"{int((cnt == 0).sum())} are empty: fewer bins or more T1s")
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.bincount(which, dg, 2 * bins_per_half) / np.where(cnt > 0, cnt, np.nan)
    w = edges[1] - edges[0]
    return {"edges": edges, "mean": mean, "count": cnt, "int_minus": float(mean[:bins_per_half].sum() * w),
            "int_plus": float(mean[bins_per_half:].sum() * w)}


def eq7_check(alpha, delta_gamma, stress, single, sample, run_stress, run_strain, run_t1s, run_sample, *, G, A,
              chi, lambda_mean, T=1.0, bins_per_half: int = 4, n_boot: int = 200, seed=0) -> dict:
    """The bubble-scale check of Eq. 7, as strain per T1 (so the rate R cancels; γ̇ = R A × this).

    Measured: s(σ) = Σ Δγ / Σ N_T1 over the runs at σ (all strain: T1s, T2s and smooth coarsening).
    First equality: s₁(σ) = (2/π)(P− ∫_{−π/2}^0 ⟨δγ(α)⟩ dα + P+ ∫_0^{π/2} ⟨δγ(α)⟩ dα) with P± and
    ⟨δγ(α)⟩ (single T1s, ``bins_per_half`` α bins per half) at that σ; it assumes α uniform in each half
    (exact under 'halves'; 8/π² of the truth under 'two_state'). Scaling form: s₂(σ) = σ χ T ⟨λ⟩ / (G A);
    the O(1) factor is the slope of s against σ over χ T ⟨λ⟩ / (G A) (halves: c/π, two-state: π c / 8).
    Errors of ``ratio_first`` (s₁/s at σ ≠ 0) and ``factor`` (at fixed χ, ⟨λ⟩, G): bootstrap over samples.
    The first equality needs single T1s in every α bin at that stress: where a bin is empty (small
    calibrations) it is NaN, and so is its error when fewer than half the bootstrap draws have every
    bin; the factor does not need the bins.
    """
    alpha, dg, stress = _arrays(alpha, delta_gamma, stress)
    single, sample = np.asarray(single, bool), np.asarray(sample)
    levels, which = stresses_of(stress)
    rlev = np.argmin(np.abs(np.asarray(run_stress, float)[:, None] - levels[None, :]), axis=1)
    run_strain, run_t1s, run_sample = (np.asarray(a) for a in (run_strain, run_t1s, run_sample))
    nz = levels != 0
    norm = chi * T * lambda_mean / (G * A)

    def stat(t1_idx, run_idx):
        meas, first = np.zeros(len(levels)), np.zeros(len(levels))
        w, rl = which[t1_idx], rlev[run_idx]
        for i in range(len(levels)):
            at = t1_idx[w == i]
            sel = at[single[at]]
            pp = float(np.mean(alpha[at] > 0))
            st = mean_step_by_alpha(alpha[sel], dg[sel], bins_per_half=bins_per_half, strict=False)
            first[i] = (2 / np.pi) * ((1 - pp) * st["int_minus"] + pp * st["int_plus"])
            meas[i] = run_strain[run_idx[rl == i]].sum() / run_t1s[run_idx[rl == i]].sum()
        return meas, first, line(levels, meas)[0] / norm

    meas, first, factor = stat(np.arange(len(alpha)), np.arange(len(run_strain)))
    labels = np.unique(sample)

    def draw(pick):
        ti = np.concatenate([np.flatnonzero(sample == labels[i]) for i in pick])
        ri = np.concatenate([np.flatnonzero(run_sample == labels[i]) for i in pick])
        m, f, fa = stat(ti, ri)
        return np.concatenate([f[nz] / m[nz], [fa]])

    draws = bootstrap_draws(draw, len(labels), n_boot, seed) if len(labels) >= 2 else []
    if len(labels) < 2 or len(draws) < 0.9 * n_boot:
        raise InputError("calibration: the Eq. 7 check needs at least 2 samples with T1s")
    draws = np.array(draws)
    ok = np.isfinite(draws)
    err = np.full(draws.shape[1], np.nan)
    enough = ok.sum(axis=0) >= 0.5 * n_boot
    err[enough] = np.nanstd(np.where(ok, draws, np.nan)[:, enough], axis=0, ddof=1)
    ratio = np.full(len(levels), np.nan)
    ratio_err = np.full(len(levels), np.nan)
    ratio[nz], ratio_err[nz] = first[nz] / meas[nz], err[:-1]
    return {"stress": levels, "measured": meas, "first_equality": first, "scaling": levels * norm,
            "ratio_first": ratio, "ratio_first_err": ratio_err, "factor": float(factor), "factor_err": float(err[-1])}


# ---------------------------------------------------------------- which α law


def alpha_law_loglik(alpha, stress, law: str, chi: float) -> float:
    """Log-likelihood of the observed α (density on (−π/2, π/2]) under one α law with susceptibility χ.

    'halves': p(α) = (1 ± χσ)/π on α ≷ 0 (uniform in each half, only P± biased).
    'two_state': p(α) = (1 + χ̃ σ sin 2α)/π with χ̃ = πχ/2 (α0 uniform, biased choice between α0 and
    α0 − π/2), so that P+ − P− = χσ in both laws. Returns −inf if a density would be negative.
    """
    alpha, stress = _arrays(alpha, stress)
    if law == "halves":
        p = 1 + np.sign(alpha) * chi * stress
    elif law == "two_state":
        p = 1 + (np.pi * chi / 2) * stress * np.sin(2 * alpha)
    else:
        raise InputError(f"alpha law {law!r} unknown; allowed: {', '.join(ALPHA_LAWS)}")
    if np.any(p <= 0):
        return -np.inf
    return float(np.sum(np.log(p / np.pi)))


def compare_alpha_laws(alpha, stress) -> dict:
    """Fit χ by maximum likelihood under each α law and compare (same number of parameters: 1).

    Uses the T1s at σ ≠ 0 (at σ = 0 both laws are the uniform density). Returns per law the χ and the
    maximum log-likelihood, and ``preferred`` with ``delta_loglik`` = logL(preferred) − logL(other)
    (> 0; a likelihood ratio of e^delta; more than ~2 is strong evidence).
    """
    alpha, stress = _arrays(alpha, stress)
    nz = np.abs(stress) > 0
    _need(int(nz.sum()), "alpha law comparison (T1s at nonzero stress)", minimum=10)
    a, s = alpha[nz], stress[nz]
    out = {}
    smax = np.abs(s).max()
    for law in ALPHA_LAWS:
        lim = (1 if law == "halves" else 2 / np.pi) / smax * (1 - 1e-9)
        res = optimize.minimize_scalar(lambda x: -alpha_law_loglik(a, s, law, x), bounds=(-lim, lim),
                                       method="bounded", options={"xatol": 1e-10 * lim})
        out[law] = {"chi": float(res.x), "loglik": float(-res.fun)}
    best = max(ALPHA_LAWS, key=lambda k: out[k]["loglik"])
    other = [k for k in ALPHA_LAWS if k != best][0]
    out["preferred"] = best
    out["delta_loglik"] = out[best]["loglik"] - out[other]["loglik"]
    out["n"] = int(nz.sum())
    return out
