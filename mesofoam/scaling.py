"""The system-size study's tables and figures, from a sweep over ``size`` × ``model`` × ``seed``
(``runs/scaling.toml``):

    .venv/bin/mesofoam sweep runs/scaling.toml              # out/scaling/sweep.nc
    .venv/bin/python -m mesofoam.scaling out/scaling/sweep.nc docs/scaling    # tables (stdout) + PNGs

Per size and model: the creep rate over its seeds (mean ± standard error) and over Eq. 7, its
sample-to-sample spread (standard deviation over seeds, relative to the mean) beside the mean error of
one run (batch means), the spread's power law in L, the local-stress spread, the same-site memory and
the quadrupolar correlation Q(r). Units: rates 1/time (coarsening time), stress T/√A.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import xarray as xr

from .core.io import save_figure


def _squeeze(ds):
    return ds.squeeze(drop=True) if "events_per_site" in ds.dims and ds.sizes["events_per_site"] == 1 else ds


def table(ds: xr.Dataset) -> str:
    ds = _squeeze(ds)
    n = ds.sizes["seed"]
    rows = ["| model | L | events | rate (mean ± s.e.) | rate / Eq. 7 | spread over seeds (sd/mean) | "
            "one run's error / mean | sd of local s2 / σ | same-site memory | Q(r≈1) | Q(r≈2) | wall s |",
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    sigma = float(ds.attrs.get("sigma", np.nan))
    for model in ds.model.values:
        for L in ds["size"].values:
            d = ds.sel(model=model, size=L)
            r = d.creep_rate.values
            m, sd = np.nanmean(r), np.nanstd(r, ddof=1)
            e7 = float(np.nanmean(d.eq7_exact.values))
            s2 = np.nanmean(d.local_s2_sd.values) / sigma if np.isfinite(sigma) else np.nan
            q = d.Q.values
            rows.append(
                f"| {model} | {L} | {int(np.nanmean(d.n_events.values)):,} | {m:.4g} ± {sd / math.sqrt(n):.2g} | "
                f"{m / e7:.3f} ± {sd / math.sqrt(n) / e7:.3f} | {sd / m:.3f} | "
                f"{np.nanmean(d.creep_rate_err.values) / m:.3f} | {s2:.2f} | "
                f"{np.nanmean(d.same_site_memory.values):+.3f} | {np.nanmean(q[:, 0]):+.4f} | "
                f"{np.nanmean(q[:, 1]):+.4f} | {np.nanmean(d.wall_time.values):.1f} |")
    return "\n".join(rows)


def spread_exponents(ds: xr.Dataset) -> dict:
    """Slope of log(sd over seeds / mean) against log L, per model (−1: self-averaging like 1/√N)."""
    ds = _squeeze(ds)
    out = {}
    for model in ds.model.values:
        d = ds.sel(model=model)
        rel = (d.creep_rate.std("seed", ddof=1) / d.creep_rate.mean("seed")).values
        L = d["size"].values.astype(float)
        ok = np.isfinite(rel) & (rel > 0)
        out[str(model)] = float(np.polyfit(np.log(L[ok]), np.log(rel[ok]), 1)[0])
    return out


def figures(ds: xr.Dataset, folder) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ds = _squeeze(ds)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    n = ds.sizes["seed"]
    L = ds["size"].values
    paths = []

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for model, mk in zip(ds.model.values, "os"):
        d = ds.sel(model=model)
        ratio = d.creep_rate / d.eq7_exact
        a1.errorbar(L, ratio.mean("seed"), ratio.std("seed", ddof=1) / math.sqrt(n), fmt=mk + "-", label=str(model),
                    capsize=3)
        rel = d.creep_rate.std("seed", ddof=1) / d.creep_rate.mean("seed")
        a2.loglog(L, rel, mk + "-", label=f"{model}: sd over seeds / mean")
        a2.loglog(L, (d.creep_rate_err / d.creep_rate).mean("seed"), mk + ":", alpha=0.6,
                  label=f"{model}: one run's batch-means error / rate")
    a1.axhline(1, color="k", lw=0.8)
    a1.set_xscale("log", base=2)
    a1.set_xlabel("L [sites]")
    a1.set_ylabel(r"$\dot\gamma$ / Eq. 7 (first equality)")
    a1.legend()
    ref = L.astype(float)
    rel0 = float((ds.sel(model=ds.model.values[0]).creep_rate.std("seed", ddof=1)
                  / ds.sel(model=ds.model.values[0]).creep_rate.mean("seed")).values[0])
    a2.loglog(ref, rel0 * ref[0] / ref, "k--", lw=0.8, label=r"$\propto 1/L$")
    a2.set_xscale("log", base=2)
    a2.set_xlabel("L [sites]")
    a2.set_ylabel("relative spread of the creep rate")
    a2.legend(fontsize=7)
    fig.suptitle(f"creep rate against size, {n} seeds per point, same duration for every L")
    fig.tight_layout()
    p = folder / "scaling_rate.png"
    save_figure(fig, p)
    plt.close(fig)
    paths.append(p)

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    d = ds.sel(model="elastic_interactions")
    cmap = plt.get_cmap("viridis")
    for i, Li in enumerate(L):
        q = d.Q.sel(size=Li)
        a1.errorbar(ds.r.values * (1 + 0.02 * i), q.mean("seed"), q.std("seed", ddof=1) / math.sqrt(n), fmt="o-",
                    color=cmap(i / max(1, len(L) - 1)), label=f"L = {Li}", ms=3, capsize=2)
    qm = ds.sel(model="mean_field").Q.mean(("seed", "size"))
    a1.plot(ds.r.values, qm, "k:", label="mean field (all L)")
    a1.axhline(0, color="k", lw=0.8)
    a1.set_xscale("log")
    a1.set_xlabel("r [lattice spacings]")
    a1.set_ylabel(r"$Q(r)$ = cov(sin 2$\alpha_i$, sin(2$\alpha_j$ − 4$\theta_{ij}$))")
    a1.legend(fontsize=7)
    for model, mk in zip(ds.model.values, "os"):
        dd = ds.sel(model=model)
        a2.errorbar(L, dd.same_site_memory.mean("seed"), dd.same_site_memory.std("seed", ddof=1) / math.sqrt(n),
                    fmt=mk + "-", label=f"{model}: same-site memory", capsize=3)
    a2.axhline(0, color="k", lw=0.8)
    a2.set_xscale("log", base=2)
    a2.set_xlabel("L [sites]")
    a2.set_ylabel("same-site correlation of sin 2α")
    a2.legend(fontsize=8)
    fig.tight_layout()
    p = folder / "scaling_correlations.png"
    save_figure(fig, p)
    plt.close(fig)
    paths.append(p)
    return paths


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    ds = xr.open_dataset(argv[0] if argv else "out/scaling/sweep.nc")
    if "sigma" not in ds.attrs:
        import tomllib

        ds.attrs["sigma"] = tomllib.loads(ds.attrs["scene"])["lattice"]["sigma"]
    print(table(ds))
    print("\nspread exponents (d log(sd/mean) / d log L):", spread_exponents(ds))
    if len(argv) > 1:
        for p in figures(ds, argv[1]):
            print("figure:", p)


if __name__ == "__main__":
    main()
