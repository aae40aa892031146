"""What accuracy costs in time: every accuracy knob of both scales against a converged reference.

For each knob, runs at several settings (everything else at the base setting) give the quantities users
care about, their error against the knob's reference setting, and the wall time:

* bubble scale (a creep run of a small Voronoi foam at imposed stress, ``mesofoam.calibrate.creep``): the slope
  k of δγ = k λ sin 2α (1/sqrt<A>_0), the accumulated creep strain Δγ and P+ − P−. Knobs: Newton
  tolerance ``tol``, T1 length ``lc`` (sqrt<A>_0), the coarsening step (``theta``: no shrinking film
  may pass below θ l_c in one step, so θ → 1 is the finest stepping near a T1); the statistical knobs ``bubbles`` and ``samples`` (seeds)
  give the error *bars* of k and of P+ − P− (standard errors) instead of a distance to a reference;
* lattice (``mesofoam.lattice``): the creep rate γ̇ (1/time) and P+ − P−. Knobs: ``sites_per_bubble``
  (1/site_area at fixed box area), ``kernel`` (fd / continuum), ``precision`` (float64 / float32),
  ``flush_every`` (exact: the error must be round-off and the orientations identical), ``cutoff``
  (truncated interactions of the pending events; approximate), ``dt`` (fixed Poisson-binned time steps
  against exact kinetic Monte Carlo; given as events per step).

Errors are relative, |q − q_ref| / |q_ref|. All runs of one knob share the seed (common random
numbers), so an error is what the knob changes, not sampling noise, except where the knob changes the
random stream itself (lattice size, the bubble-scale trajectory after a different T1).

The result is a Dataset over ``run`` (coordinates ``scale``, ``knob``, ``setting``, ``is_reference``),
written with a markdown table and a log–log plot of error against wall time, one curve per knob.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import xarray as xr

from ..calibrate.creep import creep, creep_dataset, t1_statistics
from ..calibrate.foam.generate import voronoi_foam
from ..core.io import save_figure
from ..core.stats import linfit
from ..lattice.config import RunConfig
from ..lattice.effects import build_effects
from ..lattice.engine import Engine
from ..lattice.params import LatticeParams
from .settings import REFERENCE

# ------------------------------------------------------------------------------------ bubble scale
def _creep_run(n, seed, sigma, until_fraction, tol, lc, theta):
    foam = voronoi_foam(int(n), int(seed), areas="voronoi")
    t0 = time.perf_counter()
    run = creep(foam, sigma, max(3, int(round(n * until_fraction))), lc=lc, tol=tol, theta=theta)
    wall = time.perf_counter() - t0
    ds = creep_dataset(run)
    st = t1_statistics(ds)
    alpha = ds["alpha"].values
    return {"k": st["slope"], "k_err": st["slope_err"], "strain": float(ds.strain[-1] - ds.strain[0]),
            "dp": float(np.mean(np.sign(alpha))) if alpha.size else np.nan, "n_t1": int(alpha.size),
            "alpha": alpha, "x": ds["lambda"].values * np.sin(2 * alpha), "dg": ds["delta_gamma"].values,
            "sel": (ds["t1_group_size"].values == 1) & (ds["t1_after_t2"].values == 0), "wall": wall}


def _pooled(runs):
    """k ± err from the pooled T1 tables and P+ − P− ± its binomial error, over runs."""
    x = np.concatenate([r["x"][r["sel"]] for r in runs])
    y = np.concatenate([r["dg"][r["sel"]] for r in runs])
    a = np.concatenate([r["alpha"] for r in runs])
    k, k_err, _, _ = linfit(x, y)
    p = float(np.mean(a > 0)) if a.size else np.nan
    return k, k_err, 2 * p - 1, 2 * math.sqrt(p * (1 - p) / max(a.size, 1)), int(a.size)


def bubble_rows(cfg, log=print):
    c = cfg.bubble
    base = dataclasses.asdict(c.base)
    rows = []
    for knob in ("tol", "lc", "theta"):
        res = {}
        for v in getattr(c, knob):
            kw = {**base, knob: float(v)}
            res[v] = _creep_run(c.bubbles, c.seed, c.sigma, c.until_fraction, **kw)
            log(f"bubble {knob} = {v}: k = {res[v]['k']:.5g}, strain = {res[v]['strain']:.5g}, "
                f"{res[v]['wall']:.1f} s")
        ref = res.get(REFERENCE[knob], res[getattr(c, knob)[-1]])
        for v, r in res.items():
            rows.append(dict(scale="bubble", knob=knob, setting=str(v), is_reference=r is ref, wall=r["wall"],
                             q1=r["k"], q1_err=r["k_err"], q2=r["strain"], q3=r["dp"], n=r["n_t1"],
                             e1=_rel(r["k"], ref["k"]), e2=_rel(r["strain"], ref["strain"]),
                             e3=abs(r["dp"] - ref["dp"])))
    # statistical knobs: error bars (standard errors), not distances to a reference
    for n in c.bubbles_list:
        r = _creep_run(n, c.seed, c.sigma, c.until_fraction, **base)
        k, ke, dp, dpe, nt = _pooled([r])
        log(f"bubble bubbles = {n}: k = {k:.5g} +- {ke:.2g}, {r['wall']:.1f} s")
        rows.append(dict(scale="bubble", knob="bubbles", setting=str(n), is_reference=False, wall=r["wall"],
                         q1=k, q1_err=ke, q2=r["strain"], q3=dp, n=nt, e1=ke / abs(k), e2=np.nan, e3=dpe))
    runs, wall = [], 0.0
    for s in range(1, max(c.samples) + 1):
        runs.append(_creep_run(c.bubbles, c.seed + 100 * s, c.sigma, c.until_fraction, **base))
        wall += runs[-1]["wall"]
        if s in c.samples:
            k, ke, dp, dpe, nt = _pooled(runs)
            log(f"bubble samples = {s}: k = {k:.5g} +- {ke:.2g}, P+-P- = {dp:.3f} +- {dpe:.3f}, {wall:.1f} s")
            rows.append(dict(scale="bubble", knob="samples", setting=str(s), is_reference=False, wall=wall,
                             q1=k, q1_err=ke, q2=np.nan, q3=dp, n=nt, e1=ke / abs(k), e2=np.nan, e3=dpe))
    return rows


# ----------------------------------------------------------------------------------------- lattice
def _lattice_run(c, sites_per_bubble=1.0, kernel="fd", precision="float64", flush_every=0, cutoff=0,
                 events_per_step=0):
    area = c.L ** 2  # box area in <A>, fixed
    site_area = 1.0 / sites_per_bubble
    L = int(round(math.sqrt(area / site_area)))
    params = LatticeParams(**dataclasses.asdict(c.material), site_area=site_area)
    source = "coarsening_events_fixed_step" if events_per_step else "coarsening_events"
    model = "elastic_interactions_truncated" if cutoff else "elastic_interactions"
    options = {"kernel": kernel, "precision": precision, "flush_every": int(flush_every), "fft_threads": 1}
    tables = {model: {**options, **({"cutoff": int(cutoff)} if cutoff else {})}}
    if events_per_step:
        tables[source] = {"dt": events_per_step / (params.R * area)}
    eff = build_effects([source, "stress_bias", model], tables)
    eng = Engine(RunConfig(L=L, n_events=c.n_events, sigma=float(c.sigma), seed=c.seed, series_points=100,
                           event_table_every=1), params, eff)
    t0 = time.perf_counter()
    ds = eng.run()
    wall = time.perf_counter() - t0
    rate = float((ds.strain[-1] - ds.strain[0]) / ds.time[-1])
    dp = float(np.mean(np.sign(ds.alpha.values)))
    return {"rate": rate, "dp": dp, "wall": wall, "alpha": ds.alpha.values, "s": ds.local_s2.values,
            "n": int(ds.sizes["event"])}


def lattice_rows(cfg, log=print):
    c = cfg.lattice
    warm = dataclasses.replace(c, L=16, n_events=600)  # compile every numba variant outside the timings
    for kw in ({}, {"precision": "float32"}, {"cutoff": 2, "flush_every": 64}, {"events_per_step": 64},
               {"precision": "float32", "cutoff": 2}, {"kernel": "continuum"}):
        _lattice_run(warm, **kw)
    rows = []
    for knob in ("sites_per_bubble", "kernel", "precision", "flush_every", "cutoff", "events_per_step"):
        res = {}
        for v in getattr(c, knob):
            kw = {knob: v}
            cc = c
            if knob == "cutoff":  # on a larger lattice, where the flush costs and the table is big
                cc = dataclasses.replace(c, L=c.cutoff_L)
                if v:
                    kw["flush_every"] = c.cutoff_flush_every
            res[v] = _lattice_run(cc, **kw)
            log(f"lattice {knob} = {v}: rate = {res[v]['rate']:.6g}, P+-P- = {res[v]['dp']:.4f}, "
                f"{res[v]['wall']:.2f} s")
        ref = res[REFERENCE[knob]] if REFERENCE[knob] in res else res[getattr(c, knob)[-1]]
        for v, r in res.items():
            same = r["n"] == ref["n"]
            rows.append(dict(
                scale="lattice", knob=knob, setting=str(v), is_reference=r is ref, wall=r["wall"],
                q1=r["rate"], q1_err=np.nan, q2=np.nan, q3=r["dp"], n=r["n"],
                e1=_rel(r["rate"], ref["rate"]),
                e2=float(np.max(np.abs(r["s"] - ref["s"]))) if same else np.nan,
                e3=float(np.mean(r["alpha"] != ref["alpha"])) if same else np.nan))
    return rows


def _rel(a, b):
    return abs(a - b) / abs(b) if b else abs(a - b)


# --------------------------------------------------------------------------------- the study
QUANTITIES = {  # row key: (bubble name, lattice name, units bubble, units lattice)
    "q1": ("k", "creep_rate", "1/sqrt(<A>_0)", "1/time"),
    "q2": ("creep_strain", "", "1", ""),
    "q3": ("p_plus_minus_p_minus", "p_plus_minus_p_minus", "1", "1"),
}


def run_study(cfg, scales=("bubble", "lattice"), log=print) -> xr.Dataset:
    rows = []
    if "bubble" in scales:
        rows += bubble_rows(cfg, log)
    if "lattice" in scales:
        rows += lattice_rows(cfg, log)
    col = lambda k, dt=float: np.array([r[k] for r in rows], dtype=dt)  # noqa: E731
    ds = xr.Dataset(
        {
            "wall_time": ("run", col("wall"), {"units": "s", "long_name": "wall time of the run (for samples: cumulative)"}),
            "value": ("run", col("q1"), {"units": "1/sqrt(<A>_0) (bubble) or 1/time (lattice)",
                                         "long_name": "main quantity: k (bubble scale) or creep rate (lattice)"}),
            "value_err": ("run", col("q1_err"), {"units": "as value", "long_name": "standard error of value (bubble scale)"}),
            "creep_strain": ("run", col("q2"), {"units": "1", "long_name": "accumulated creep strain (bubble scale)"}),
            "p_diff": ("run", col("q3"), {"units": "1", "long_name": "P+ - P- of the T1s / events"}),
            "count": ("run", col("n", np.int64), {"units": "1", "long_name": "T1s (bubble) or recorded events (lattice)"}),
            "error": ("run", col("e1"), {"units": "1", "long_name":
                                         "relative error of value against the knob's reference; for bubbles/samples: relative standard error of k"}),
            "error_2": ("run", col("e2"), {"units": "1 (bubble) or T/sqrt(A) (lattice)", "long_name":
                                           "bubble: relative error of the creep strain; lattice: max |local s2 - reference| over events"}),
            "error_3": ("run", col("e3"), {"units": "1", "long_name":
                                           "bubble: |P+-P- - reference| (bubbles/samples: its standard error); lattice: fraction of events with another orientation"}),
        },
        coords={"scale": ("run", col("scale", object).astype(str)), "knob": ("run", col("knob", object).astype(str)),
                "setting": ("run", col("setting", object).astype(str)),
                "is_reference": ("run", col("is_reference", np.int8))},
        attrs={"study": "accuracy", "config": repr(cfg)},
    )
    return apply_references(ds)


def apply_references(ds: xr.Dataset) -> xr.Dataset:
    """Errors of the deterministic bubble-scale knobs against the setting REFERENCE names (from the
    stored values: k, creep strain, P+ − P−)."""
    ds = ds.copy(deep=True)
    for knob in ("tol", "lc", "theta"):
        idx = np.flatnonzero((ds.scale.values == "bubble") & (ds.knob.values == knob))
        if not idx.size:
            continue
        settings = [float(x) for x in ds.setting.values[idx]]
        r = idx[settings.index(REFERENCE[knob])] if REFERENCE[knob] in settings else idx[-1]
        ds["is_reference"].values[idx] = (idx == r).astype(np.int8)
        ds["error"].values[idx] = [_rel(ds.value.values[i], ds.value.values[r]) for i in idx]
        ds["error_2"].values[idx] = [_rel(ds.creep_strain.values[i], ds.creep_strain.values[r]) for i in idx]
        ds["error_3"].values[idx] = np.abs(ds.p_diff.values[idx] - ds.p_diff.values[r])
    return ds


def table(ds: xr.Dataset) -> str:
    """Markdown tables, one per scale."""
    out = []
    for scale, head, fmt in (
            ("bubble", "| knob | setting | wall time (s) | k (1/√⟨A⟩) ± se | error of k | creep strain | error of strain | P+ − P− | its error | T1s |",
             lambda r: f"| {r['knob']} | {r['setting']}{' (ref)' if r['is_reference'] else ''} | {r['wall_time']:.2f} | "
                       f"{r['value']:.4g} ± {r['value_err']:.2g} | {_f(r['error'])} | {_f(r['creep_strain'], 4)} | "
                       f"{_f(r['error_2'])} | {_f(r['p_diff'], 3)} | {_f(r['error_3'])} | {int(r['count'])} |"),
            ("lattice", "| knob | setting | wall time (s) | creep rate (1/time) | relative error | max \\|Δ local s2\\| | orientations changed | P+ − P− |",
             lambda r: f"| {r['knob']} | {r['setting']}{' (ref)' if r['is_reference'] else ''} | {r['wall_time']:.2f} | "
                       f"{r['value']:.5g} | {_f(r['error'])} | {_f(r['error_2'])} | {_f(r['error_3'])} | {_f(r['p_diff'], 4)} |")):
        sel = ds.where(ds.scale == scale, drop=True) if (ds.scale == scale).any() else None
        if sel is None:
            continue
        out += [f"### {scale}", "", head, _sep(head)]
        for i in range(sel.sizes["run"]):
            r = {k: sel[k].values[i] for k in list(sel.data_vars) + ["knob", "setting", "is_reference"]}
            out.append(fmt(r))
        out.append("")
    return "\n".join(out)


def _sep(head):
    return "|" + " --- |" * (head.count(" | ") + 1)


def _f(x, digits=2):
    x = float(x)
    if not math.isfinite(x):
        return "—"
    if x == 0:
        return "0"
    return f"{x:.{digits}g}" if digits != 2 else f"{x:.2g}"


def plot(ds: xr.Dataset, path) -> None:
    """Error against wall time, log–log, one curve per knob (one panel per scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scales = [s for s in ("bubble", "lattice") if (ds.scale == s).any()]
    fig, axes = plt.subplots(1, len(scales), figsize=(6 * len(scales), 4.5), squeeze=False)
    for ax, scale in zip(axes[0], scales):
        sub = ds.where(ds.scale == scale, drop=True)
        for knob in dict.fromkeys(sub.knob.values.tolist()):
            k = sub.where(sub.knob == knob, drop=True)
            keep = (k.is_reference.values == 0) & np.isfinite(k.error.values)
            err = np.maximum(k.error.values[keep], 1e-16)  # exact settings sit on the round-off floor
            ax.loglog(k.wall_time.values[keep], err, "o-", label=knob)
            for t, e, s in zip(k.wall_time.values[keep], err, k.setting.values[keep]):
                ax.annotate(str(s), (t, e), fontsize=6, xytext=(2, 2), textcoords="offset points")
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel("relative error of k" if scale == "bubble" else "relative error of the creep rate")
        ax.set_title(f"{scale} scale" + (" (bubbles, samples: relative standard error)" if scale == "bubble" else ""),
                     fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)
