"""One set of estimators for the events of both scales: the T1 table of a bubble-scale creep run and
the event table of a lattice run, read into the same :class:`Events` and measured by the same code.

Positions are in one length unit the caller chooses (√⟨A⟩₀ to compare the scales; lattice spacings for
the lattice's own analysis), on a periodic rectangular box ``Lx × Ly`` (the bubble box's shear is left
out: it changes distances of a few cells only near L/2, beyond the ranges measured here). Angles α are
the dipoles' (the new film's) in (−π/2, π/2]; ``step`` is each event's strain step (bubble scale: δγ of
the T1; lattice: 2 e2 / N, its share of Eq. 3).

* :func:`p_plus` — P+ (α ∈ (0, π/2)) with its binomial error;
* :func:`memory` — the centred correlation of sin 2α between an event and the *next* event within
  ``radius`` of it (on the lattice with radius < one spacing: the next event at the same site);
  negative = the place alternates (an event relaxes the stress that biased it);
* :func:`quadrupole` — Q(r) = cov(sin 2α_i, sin(2α_j − 4θ_ij)) over pairs j < i ≤ j + ``window`` at
  distance r: > 0 means later events follow the quadrupolar field of earlier ones;
* :func:`step_histogram` — the distribution of strain steps;
* :func:`step_dispersion` — how the steps of a run add up: the spread over runs of their sum against
  what independent steps would give (each run summed by :func:`step_sums`), and the correlation of the
  sums of a run's first and second half (a property a run keeps shows as a positive one);
* :func:`bias_shape` — the shape of the orientation's answer to a stress: maximum-likelihood fits of the
  linear two-state rule and of a saturating one (tanh) with the same slope at zero;
* :func:`stress_response` — how the orientation answers to the stress, global and local: the linear fit
  of sign(sin 2α) (whose mean is P+ − P−) to the imposed stress σ and to the local stress's departure from
  it, s − σ, over the events of many runs (each run summed by :func:`stress_sums`, so cached runs keep
  five numbers), with errors by resampling runs; and the spread of s − σ.

``stress`` is the local shear stress each event's orientation answered to (T/√⟨A⟩₀): on the lattice the
stress its rule read at the site (``local_s2``), at the bubble scale the stress the ring of neighbours
of the T1's four bubbles carried just before it (``t1_stress_ring``); NaN where a table has none.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .core.errors import InputError
from .core.stats import bootstrap_draws, sd_relative_error


@dataclass(frozen=True)
class Events:
    """The events of one run, in time order (arrays of equal length)."""

    time: np.ndarray
    x: np.ndarray
    y: np.ndarray
    alpha: np.ndarray
    step: np.ndarray
    box: tuple  # (Lx, Ly), same unit as x, y
    stress: np.ndarray | None = None  # local shear stress each event answered to (None: NaN)

    def __post_init__(self):
        n = len(self.time)
        if self.stress is None:
            object.__setattr__(self, "stress", np.full(n, np.nan))
        if any(len(a) != n for a in (self.x, self.y, self.alpha, self.step, self.stress)):
            raise InputError("event arrays differ in length")

    def __len__(self):
        return len(self.time)

    def after(self, start: float) -> "Events":
        """The events after the first fraction ``start`` of them."""
        return self.select(slice(int(start * len(self)), None))

    def select(self, which) -> "Events":
        """The events ``which`` (a slice, mask or indices), in their order."""
        return Events(self.time[which], self.x[which], self.y[which], self.alpha[which], self.step[which],
                      self.box, self.stress[which])


def from_lattice(ds, unit: str = "lattice") -> Events:
    """The event table of a lattice Dataset; positions in lattice spacings (``unit="lattice"``) or in
    √⟨A⟩₀ (``"physical"``: spacing √site_area)."""
    if "alpha" not in ds:
        raise InputError("event statistics need the event table (lattice.event_table_every > 0)")
    L = int(ds.attrs["run_L"])
    a = math.sqrt(float(ds.attrs["param_site_area"])) if unit == "physical" else 1.0
    N = L * L
    G = float(ds.attrs["param_G"])
    if "modulus" in ds:  # an ageing material: each event's eigenstrain answers to G at its time
        G = np.interp(ds.event_time.values, ds.time.values, ds.modulus.values)
    amp = ds.strength.values / (4.0 * G * float(ds.attrs["param_site_area"]))  # eigenstrain amplitude
    step = 2.0 * amp * np.sin(2 * ds.alpha.values) / N
    return Events(ds.event_time.values, ds.event_x.values * a, ds.event_y.values * a, ds.alpha.values, step,
                  (L * a, L * a), ds.local_s2.values if "local_s2" in ds else None)


def from_bubble(ds) -> Events:
    """The T1 table of a bubble-scale creep Dataset (``mesofoam.calibrate.creep.creep_dataset``);
    positions in √⟨A⟩₀ on the square box of the run's area."""
    side = math.sqrt(float(ds.mean_area[0]) * float(ds.bubbles[0]))
    return Events(ds.t1_time.values, ds.t1_x.values, ds.t1_y.values, ds.alpha.values, ds.delta_gamma.values,
                  (side, side), ds.t1_stress_ring.values if "t1_stress_ring" in ds else None)


def p_plus(ev: Events) -> tuple[float, float]:
    """P+ and its binomial standard error."""
    if len(ev) == 0:
        return math.nan, math.nan
    p = float(np.mean(ev.alpha > 0))
    return p, math.sqrt(max(p * (1 - p), 1e-300) / len(ev))


def _periodic(d, L):
    return (d + L / 2) % L - L / 2


def memory(ev: Events, radius: float) -> tuple[float, int]:
    """Centred correlation of sin 2α between each event and the next event within ``radius`` of it,
    and the number of such pairs (NaN below 3 pairs)."""
    from scipy.spatial import cKDTree

    n = len(ev)
    if n < 2:
        return math.nan, 0
    Lx, Ly = ev.box
    pts = np.column_stack([np.mod(ev.x, Lx), np.mod(ev.y, Ly)])
    pairs = cKDTree(pts, boxsize=[Lx, Ly]).query_pairs(radius, output_type="ndarray")
    if len(pairs) == 0:
        return math.nan, 0
    first, later = pairs.min(axis=1), pairs.max(axis=1)
    nxt = np.full(n, n, np.int64)
    np.minimum.at(nxt, first, later)  # the next event (in table order = time order) near each one
    j = np.flatnonzero(nxt < n)
    if j.size < 3:
        return math.nan, int(j.size)
    s = np.sin(2 * ev.alpha)
    return correlation(s[j], s[nxt[j]]), int(j.size)


def correlation(a, b) -> float:
    """Pearson's correlation coefficient by plain sums (no BLAS: the same bits whatever the threads)."""
    a, b = np.asarray(a, float) - np.mean(a), np.asarray(b, float) - np.mean(b)
    return float(np.sum(a * b) / math.sqrt(np.sum(a * a) * np.sum(b * b)))


R_BINS = (0.5, 1.5, 2.5, 4.5, 8.5, 16.5)


def quadrupole(ev: Events, window: int = 100, bins=R_BINS, start: float = 0.0):
    """Q(r) = cov(sin 2α_i, sin(2α_j − 4θ_ij)) over pairs j < i ≤ j + ``window`` whose distance falls in
    each bin, for the events i after the first fraction ``start`` (their partners j may be earlier):
    (bin centres, Q, standard error). Centred (the product of the means is subtracted): at small r on a
    lattice θ takes few values, and an uncentred Q would show the mean bias ⟨sin 2α⟩² there."""
    x, y, a = ev.x.astype(float), ev.y.astype(float), ev.alpha
    Lx, Ly = ev.box
    n = a.size
    first = max(int(start * n), 1)
    nb = len(bins) - 1
    sums = np.zeros((5, nb))  # count, sum s_i, sum q, sum s_i q, sum (s_i q)^2
    s2a = np.sin(2 * a)
    for lag in range(1, window + 1):
        i = np.arange(max(first, lag), n)
        j = i - lag
        dx, dy = _periodic(x[i] - x[j], Lx), _periodic(y[i] - y[j], Ly)
        k = np.digitize(np.hypot(dx, dy), bins) - 1
        ok = (k >= 0) & (k < nb)
        k, i, j, dx, dy = k[ok], i[ok], j[ok], dx[ok], dy[ok]
        q = np.sin(2 * a[j] - 4 * np.arctan2(dy, dx))
        si = s2a[i]
        for row, w in enumerate((None, si, q, si * q, (si * q) ** 2)):
            sums[row] += np.bincount(k, weights=w, minlength=nb)
    c = np.maximum(sums[0], 1)
    mean_sq = sums[3] / c
    cov = mean_sq - (sums[1] / c) * (sums[2] / c)
    err = np.sqrt(np.maximum(sums[4] / c - mean_sq**2, 0) / c)
    centres = 0.5 * (np.array(bins[1:]) + np.array(bins[:-1]))
    cov[sums[0] == 0] = np.nan
    return centres, cov, err


def stress_sums(alpha, stress, sigma: float) -> np.ndarray:
    """The sums one run gives to :func:`stress_fit`: [n, Σd, Σd², Σy, Σyd] over its events (angles
    ``alpha``, local stresses ``stress``, NaN = none) with a local stress, y = sign(sin 2α), d = s − σ
    (``sigma`` the run's imposed stress)."""
    d = np.asarray(stress, float) - float(sigma)
    ok = np.isfinite(d)
    d, y = d[ok], np.sign(np.sin(2 * np.asarray(alpha, float)[ok]))
    return np.array([d.size, d.sum(), (d * d).sum(), y.sum(), (y * d).sum()], float)


def stress_fit(sums, sigmas) -> np.ndarray:
    """Least squares of y = a + b σ + c (s − σ) over the events of the runs whose :func:`stress_sums` are
    the rows of ``sums``: [b, c, a, sd of s − σ]. With one imposed stress only, b is NaN and y = a + c d;
    with no local departure (mean field: s = σ), c is NaN and y = a + b σ."""
    S, g = np.asarray(sums, float).reshape(-1, 5), np.asarray(sigmas, float)
    n, sd, sd2, sy, syd = S.sum(axis=0)
    if n < 4:
        return np.full(4, np.nan)
    spread = math.sqrt(max(sd2 / n - (sd / n) ** 2, 0.0))
    has_g, has_d = np.ptp(g[S[:, 0] > 0]) > 0, spread > 0
    ng, sgd = (S[:, 0] * g).sum(), (g * S[:, 1]).sum()
    full = (np.array([[n, ng, sd], [ng, (S[:, 0] * g * g).sum(), sgd], [sd, sgd, sd2]]),
            np.array([sy, (g * S[:, 3]).sum(), syd]))
    keep = [0] + [1] * int(has_g) + [2] * int(has_d)  # the columns (1, σ, s − σ) that vary
    A, b = full[0][np.ix_(keep, keep)], full[1][keep]
    if len(keep) == 1 or abs(np.linalg.det(A)) < 1e-300:
        return np.array([np.nan, np.nan, sy / n, spread])
    coef = dict(zip(keep, np.linalg.solve(A, b)))
    return np.array([coef.get(1, np.nan), coef.get(2, np.nan), coef[0], spread])


def stress_response(sums, sigmas, *, n_boot: int = 400, seed: int = 0) -> dict:
    """:func:`stress_fit` of runs (rows of ``sums``, imposed stresses ``sigmas``) with errors: standard
    deviations over ``n_boot`` resamplings of whole runs. {"chi_global", "chi_local", "intercept",
    "local_sd"} and each with "_err" (T/√⟨A⟩₀ for local_sd, √⟨A⟩₀/T for the χs)."""
    keys = ("chi_global", "chi_local", "intercept", "local_sd")
    S, g = np.asarray(sums, float).reshape(-1, 5), np.asarray(sigmas, float)
    best = stress_fit(S, g)
    draws = (np.array(bootstrap_draws(lambda pick: stress_fit(S[pick], g[pick]), len(S), n_boot, seed))
             if len(S) > 1 else np.full((1, 4), np.nan))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        err = np.nanstd(draws, axis=0, ddof=1)
    return {k: float(v) for k, v in zip(keys, best)} | {f"{k}_err": float(e) for k, e in zip(keys, err)}


BIAS_SHAPES = ("linear", "tanh")


def bias_curve(shape: str, m):
    """P+ − P− of a shape at χ s = ``m``, vectorised: clip(m, ±1), or tanh(m). "linear" is
    ``contract.p_plus_minus`` of the halves law everywhere and of the two-state law where it does not clip
    (that one, a scalar quadrature, is too slow for a likelihood over thousands of events)."""
    return np.clip(m, -1.0, 1.0) if shape == "linear" else np.tanh(m)


def _bias_loglik(shape: str, chi: float, y, s) -> float:
    """log-likelihood of orientations y = ±1 at stresses s when P(y) = (1 + y · P+−P−) / 2 (a probability
    the rule makes 0, where it clips against an event, counts as 1e-12)."""
    return float(np.log(np.maximum((1 + y * bias_curve(shape, chi * s)) / 2, 1e-12)).sum())


def bias_shape(alpha, stress, *, chi_max: float = 40.0) -> dict:
    """Which shape of P+ − P− against the stress an orientation answered to the events support:
    maximum-likelihood fits of P+ − P− = clip(χ s, ±1) (the lattice's two-state rule, s1 = 0) and of the
    saturating tanh(χ s), which has the same slope χ at s = 0 and turns over before it reaches 1 (events:
    angles ``alpha``, stresses ``stress`` in T/√⟨A⟩₀, NaN = none, skipped). {shape: {"chi", "chi_err",
    "loglik"}} for both shapes (χ in √⟨A⟩₀/T, its error from the log-likelihood's curvature; one
    parameter each, so the log-likelihoods compare directly: a difference of 2 is odds of e² ≈ 7.4)."""
    from scipy.optimize import minimize_scalar

    s = np.asarray(stress, float)
    ok = np.isfinite(s)
    s, y = s[ok], np.sign(np.sin(2 * np.asarray(alpha, float)[ok]))
    out, grid = {}, np.linspace(-chi_max, chi_max, 161)
    for shape in BIAS_SHAPES:
        k = int(np.argmax([_bias_loglik(shape, c, y, s) for c in grid]))
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
        r = minimize_scalar(lambda c: -_bias_loglik(shape, c, y, s), bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-7})
        chi, best = float(r.x), -float(r.fun)
        h = 1e-3 * max(abs(chi), 1.0)
        curv = (2 * best - _bias_loglik(shape, chi + h, y, s) - _bias_loglik(shape, chi - h, y, s)) / h**2
        out[shape] = {"chi": chi, "chi_err": 1 / math.sqrt(curv) if curv > 0 else math.nan, "loglik": best}
    return out


def step_histogram(ev: Events, edges) -> np.ndarray:
    """Density of the strain steps on ``edges`` (per unit strain step)."""
    return np.histogram(ev.step, bins=edges, density=True)[0] if len(ev) else np.full(len(edges) - 1, np.nan)


def step_sums(ev: Events) -> np.ndarray:
    """The sums one run gives to :func:`step_dispersion`: [n, Σs, Σs², Σs of the first ⌊n/2⌋ events] of
    its strain steps s (dimensionless, in time order)."""
    s = np.asarray(ev.step, float)
    return np.array([s.size, s.sum(), (s * s).sum(), s[: s.size // 2].sum()], float)


def step_dispersion(sums) -> dict:
    """How the strain steps of runs add up (rows of ``sums``: :func:`step_sums` of each run).

    ``ratio`` (at least 3 runs) = sd over runs of Σs / its value for independent, identically distributed
    steps with the runs' counts, √(n̄ Var s + Var n · s̄²) (s̄ and Var s pooled over every step, ddof 0;
    Var n over runs, ddof 1; the count taken independent of the steps): 1 for independent steps, above 1
    when a run's steps are correlated with each other (a bias it keeps, bursts), below when they
    alternate. ``halves`` (at least 4 runs) = the correlation over runs of the sums of s − s̄ over each
    run's first and second half: 0 for independent steps whatever the counts, positive for a property a
    run keeps. The errors are those the two would have for independent steps, the yardsticks for
    testing 1 and 0: ``ratio_err`` = 1/√(2(K − 1)) for K runs (a sample sd's, normal sums) and
    ``halves_err`` = 1/√(K − 3) (Fisher's; for a correlation far from 0 its own error is smaller).
    NaN where not defined."""
    S = np.asarray(sums, float).reshape(-1, 4)
    K = len(S)
    out = {k: math.nan for k in ("ratio", "ratio_err", "halves", "halves_err")}
    if K < 3 or S[:, 0].sum() < 2:
        return out
    n, total = S[:, 0], S[:, 1]
    N = n.sum()
    mean = total.sum() / N
    var = max(S[:, 2].sum() / N - mean * mean, 0.0)
    expected = math.sqrt(n.mean() * var + n.var(ddof=1) * mean * mean)
    if expected > 0:
        out["ratio"], out["ratio_err"] = float(total.std(ddof=1) / expected), float(sd_relative_error(K))
    half = np.floor(n / 2)
    first = S[:, 3] - half * mean  # about the pooled mean: the halves do not share the run's count
    second = total - S[:, 3] - (n - half) * mean
    if K > 3 and np.ptp(first) > 0 and np.ptp(second) > 0:
        out["halves"], out["halves_err"] = correlation(first, second), 1 / math.sqrt(K - 3)
    return out
