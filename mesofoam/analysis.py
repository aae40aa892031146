"""Analysis of lattice Datasets: creep rate with its error, creep compliance J(t), event statistics, Eq. 7.

All functions take the Dataset a lattice run writes (``mesofoam lattice``, ``mesofoam run``: variables
``time``, ``strain``, ``stress`` over ``sample``; the event table over ``event``; material parameters in
the ``param_*`` attributes). Units: time in the calibration's 1/(κT), stress T/√⟨A⟩, strain 1, rates
1/time, compliance √⟨A⟩/T.

    >>> import xarray as xr
    >>> from mesofoam import analysis
    >>> ds = xr.open_dataset("out/default/lattice.nc")          # doctest: +SKIP
    >>> rate = analysis.creep_rate(ds)                           # doctest: +SKIP
    >>> rate.value, rate.err                                     # doctest: +SKIP
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import xarray as xr

from .core.contract import chi_coefficient, mean_sin2alpha
from . import estimators as est
from .core.errors import InputError


@dataclass(frozen=True)
class Rate:
    """A creep rate (1/time) with its standard error and the window [t0, t1] it was fitted over."""

    value: float
    err: float
    t0: float
    t1: float
    batches: int

    def __str__(self):
        return f"{self.value:.5g} ± {self.err:.2g} per unit time (t in [{self.t0:.4g}, {self.t1:.4g}])"


def _series(ds):
    for v in ("time", "strain"):
        if v not in ds:
            raise InputError(f"not a lattice Dataset: no variable {v!r}")
    return np.asarray(ds.time.values, float), np.asarray(ds.strain.values, float)


def creep_rate(ds: xr.Dataset, start: float = 0.5, batches: int = 10) -> Rate:
    """γ̇ over t ≥ ``start`` × (run duration): the strain gained over the window divided by its length;
    error by batch means (the window cut into ``batches`` equal spans of samples: the standard
    deviation of their rates over √batches, valid when a span is longer than the correlations).
    """
    t, g = _series(ds)
    if not 0 <= start < 1:
        raise InputError(f"start = {start} must be in [0, 1)")
    m = np.flatnonzero(t >= start * t[-1])
    if m.size < batches + 1:
        raise InputError(f"creep rate: only {m.size} samples after t = {start * t[-1]:.4g}; "
                         f"need more than batches = {batches} (raise lattice.series_points)")
    t, g = t[m], g[m]
    value = (g[-1] - g[0]) / (t[-1] - t[0])
    edges = np.linspace(0, t.size - 1, batches + 1).round().astype(int)
    r = (g[edges[1:]] - g[edges[:-1]]) / (t[edges[1:]] - t[edges[:-1]])
    # weights: the spans differ slightly in duration; the unweighted spread is the standard choice
    err = float(np.std(r, ddof=1) / math.sqrt(batches))
    return Rate(float(value), err, float(t[0]), float(t[-1]), batches)


def compliance(ds: xr.Dataset) -> xr.DataArray:
    """Creep compliance J(t) = γ(t)/σ (√⟨A⟩/T); J(0) = 1/G, the elastic response (stress control)."""
    t, g = _series(ds)
    sigma = float(ds.attrs.get("run_sigma", np.nan))
    if not np.isfinite(sigma) or sigma == 0:
        raise InputError("compliance needs a non-zero imposed stress (attribute run_sigma)")
    return xr.DataArray(g / sigma, dims="sample", coords={"time": ("sample", t)}, name="compliance",
                        attrs={"units": "sqrt(A)/T", "long_name": "creep compliance J(t) = gamma(t)/sigma"})


def eq7(ds_or_attrs) -> dict:
    """Eq. 7 for the run's parameters: the exact mean-field rate (first equality, with the orientation
    law in use) and the scaling form σ R χ T ⟨λ⟩ / G, both in 1/time, and their ratio."""
    a = ds_or_attrs.attrs if hasattr(ds_or_attrs, "attrs") else ds_or_attrs
    G, c, T, lam, R, chi = (float(a[f"param_{k}"]) for k in ("G", "c", "T", "lambda_mean", "R", "chi"))
    sigma, law = float(a["run_sigma"]), str(a["param_alpha_law"])
    biased = "stress_bias" in str(a.get("effects", "stress_bias"))
    s2 = mean_sin2alpha(law, chi_coefficient(law, chi) if biased else 0.0, 0.0, sigma)
    exact = R * c * T * lam * s2 / (2 * G)
    scaling = sigma * R * chi * T * lam / G
    return {"exact": exact, "scaling": scaling, "factor": exact / scaling if scaling else float("nan"),
            "alpha_law": law, "mean_sin2alpha": s2}


def event_statistics(ds: xr.Dataset, window: int = 100, start: float = 0.5) -> dict:
    """Statistics of the event table over its last (1 − ``start``) events (past the transient):

    counts (coarsening, yield), P+ with its binomial error, ⟨sin 2α⟩, the spread of the local stress
    s2 at events (T/√⟨A⟩), the same-site memory (centred correlation of sin 2α of successive events at
    one site: ``estimators.memory``), and the quadrupolar correlation Q(r) over ``window`` earlier events
    (``estimators.quadrupole``; 0: skipped).
    """
    if "alpha" not in ds:
        raise InputError("event statistics need the event table (lattice.event_table_every > 0)")
    n = ds.sizes["event"]
    out = {"events": int(n), "yield_events": int((ds.kind.values == 1).sum()) if "kind" in ds else 0}
    if n < 4:
        raise InputError(f"event statistics: only {n} events in the table")
    sel = slice(int(start * n), None)
    a = ds.alpha.values[sel]
    plus = float(np.mean(a > 0))
    out.update(p_plus=plus, p_plus_err=math.sqrt(max(plus * (1 - plus), 1e-300) / a.size),
               mean_sin2alpha=float(np.mean(np.sin(2 * a))),
               mean_sin2alpha_err=float(np.std(np.sin(2 * a), ddof=1) / math.sqrt(a.size)),
               local_s2_sd=float(np.std(ds.local_s2.values[sel])),
               mean_strength=float(np.mean(ds.strength.values[sel])))
    ev = est.from_lattice(ds)  # positions in lattice spacings
    out["same_site_memory"], out["same_site_pairs"] = est.memory(ev.after(start), radius=0.5)
    if window:
        r, q, qerr = est.quadrupole(ev, window=min(window, max(1, n // 4)), start=start)
        out.update(Q_r=r, Q=q, Q_err=qerr)
    return out


def summary_dataset(ds: xr.Dataset, start: float = 0.5, batches: int = 10, window: int = 100) -> xr.Dataset:
    """The analysis stage's results as a small Dataset (scalars with units, Q over ``r``)."""
    rate = creep_rate(ds, start, batches)
    e7 = eq7(ds)
    out = {
        "creep_rate": ((), rate.value, {"units": "1/time", "long_name": "creep rate from the strain series"}),
        "creep_rate_err": ((), rate.err, {"units": "1/time", "long_name": "batch-means standard error"}),
        "eq7_exact": ((), e7["exact"], {"units": "1/time",
                                        "long_name": "Eq. 7 first equality (mean field, orientation law in use)"}),
        "eq7_scaling": ((), e7["scaling"], {"units": "1/time", "long_name": "Eq. 7 scaling sigma R chi T <lambda>/G"}),
        "rate_over_eq7": ((), rate.value / e7["exact"] if e7["exact"] else np.nan,
                          {"units": "1", "long_name": "measured creep rate over Eq. 7 (exact)"}),
        "compliance_time": ("sample", ds.time.values, {"units": "time", "long_name": "time of J(t)"}),
    }
    J = compliance(ds)
    out["compliance"] = ("sample", J.values, dict(J.attrs))
    ds_out = xr.Dataset(out)
    if "alpha" in ds:
        st = event_statistics(ds, window=window, start=start)
        units = {"events": "1", "yield_events": "1", "p_plus": "1", "p_plus_err": "1", "mean_sin2alpha": "1",
                 "mean_sin2alpha_err": "1", "local_s2_sd": "T/sqrt(A)", "mean_strength": "T sqrt(A)",
                 "same_site_memory": "1", "same_site_pairs": "1"}
        for k, u in units.items():
            ds_out[k] = ((), st[k], {"units": u, "long_name": k.replace("_", " ")})
        if "Q" in st:
            ds_out = ds_out.assign_coords(r=("r", st["Q_r"], {"units": "lattice spacing",
                                                            "long_name": "pair distance bin centre"}))
            ds_out["Q"] = ("r", st["Q"], {"units": "1", "long_name": "quadrupolar correlation Q(r)"})
            ds_out["Q_err"] = ("r", st["Q_err"], {"units": "1", "long_name": "standard error of Q(r)"})
    ds_out.attrs.update(fit_start=start, fit_t0=rate.t0, fit_t1=rate.t1, batches=batches,
                        alpha_law=e7["alpha_law"], eq7_factor=e7["factor"])
    return ds_out
