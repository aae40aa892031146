"""Statistics shared by both scales: axial angles, least-squares lines, the bootstrap over samples.

Angles are axial (a film or a dipole has no head): :func:`fold_angle` maps any angle to (−π/2, π/2].
Uncertainties are bootstrapped over *samples* (independent foams or lattice seeds), never over events:
events of one sample are correlated. Units are the caller's.
"""
from __future__ import annotations

import numpy as np

from .errors import InputError


def sd_relative_error(k: int) -> float:
    """Relative standard error of the sample sd (ddof 1) of ``k`` independent normal values, 1/√(2(k − 1))
    (NaN below 2)."""
    return 1.0 / np.sqrt(2.0 * (k - 1)) if k >= 2 else float("nan")


def fold_angle(a):
    """An undirected angle (rad) folded into (−π/2, π/2]."""
    a = np.asarray(a, dtype=float)
    return np.pi / 2 - np.mod(np.pi / 2 - a, np.pi)


def line(x, y, w=None, intercept: bool = True) -> tuple[float, float]:
    """Weighted least squares y = a x (+ b): (a, b), b = 0 without intercept."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    w = np.ones_like(x) if w is None else np.asarray(w, float)
    X = np.column_stack([x, np.ones_like(x)]) if intercept else x[:, None]
    sw = np.sqrt(w)
    coef, *_ = np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)
    return float(coef[0]), (float(coef[1]) if intercept else 0.0)


def linfit(x, y) -> tuple[float, float, float, float]:
    """Least-squares y = a x + b: (a, standard error of a, b, Pearson r); NaNs below 3 points."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    n = len(x)
    if n < 3 or np.ptp(x) == 0:
        return np.nan, np.nan, np.nan, np.nan
    xm, ym = x.mean(), y.mean()
    sxx = np.sum((x - xm) ** 2)
    a = np.sum((x - xm) * (y - ym)) / sxx
    b = ym - a * xm
    res = y - a * x - b
    err = np.sqrt(np.sum(res**2) / (n - 2) / sxx)
    r = np.corrcoef(x, y)[0, 1]
    return float(a), float(err), float(b), float(r)


def groups(sample) -> tuple[np.ndarray, list[np.ndarray]]:
    """The distinct sample labels and, for each, the row indices that carry it (in row order)."""
    sample = np.asarray(sample)
    labels, inv = np.unique(sample, return_inverse=True)
    order = np.argsort(inv, kind="stable")
    bounds = np.searchsorted(inv[order], np.arange(len(labels) + 1))
    return labels, [order[bounds[i]:bounds[i + 1]] for i in range(len(labels))]


def bootstrap_draws(stat, m: int, n_boot: int = 400, seed=0) -> list:
    """``stat(pick)`` for ``n_boot`` resamplings of ``m`` samples with replacement (``pick``: indices of
    the drawn samples, repeats allowed). A draw whose ``stat`` raises InputError is skipped; the
    values of the others are returned (the caller decides how many it needs)."""
    if m < 2:
        raise InputError(f"an uncertainty over samples needs at least 2 independent samples, got {m}")
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_boot):
        pick = rng.integers(0, m, m)
        with np.errstate(all="ignore"):
            try:
                out.append(stat(pick))
            except InputError:
                continue
    return out


def bootstrap(stat, sample, n_boot: int = 400, seed=0, min_ok: float = 0.95):
    """Bootstrap over samples of a statistic of table rows: (std with ddof=1 of ``stat(idx)``, samples).

    ``stat(idx)`` returns a float or a 1-D array for the rows ``idx``; ``sample`` is each row's sample
    label. Draws whose statistic is not finite are dropped; more than ``1 − min_ok`` of them is an
    InputError (the statistic is too fragile to quote with so few samples)."""
    labels, rows = groups(sample)
    m = len(labels)
    draws = bootstrap_draws(lambda pick: np.asarray(stat(np.concatenate([rows[i] for i in pick])), float),
                            m, n_boot, seed)
    vals = [v for v in draws if np.all(np.isfinite(v))]
    if len(vals) < min_ok * n_boot:
        raise InputError(f"the statistic failed on {n_boot - len(vals)} of {n_boot} bootstrap draws over {m} "
                         "samples: too few samples for an uncertainty")
    return np.std(np.array(vals), axis=0, ddof=1), m
