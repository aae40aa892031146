"""The seed paper's numbers at the bubble scale, under the default protocol and under the paper's, with
the scans that explain where they differ (issue #14).

    mesofoam study paper runs/paper-protocol.toml --out DIR      # docs/calibration.md "The seed paper's numbers"

Points. A point is a set of foams made one way — bubbles, area law, T1 threshold l_c, end of the run —
and its runs at some stresses. Its ``samples`` foams are spawned from ``SeedSequence([seed, crc32(key)])``
(``key`` names the way), so every point has its own foams and no result depends on the number of
workers or the order tasks finish in. The points:

* ``default``: the calibration's protocol (``PaperProtocol()``: l_c = 0.05, Voronoi areas) at every
  ``stress_fractions`` × the point's σ_y (strain ramps of its foams);
* ``paper``: the foams of ``[paper.protocol]`` at the same stresses (the same point as ``default`` when
  the protocol changes only the analysis);
* the l_c scan (``lc``), the area-law scan (``areas``) and a small-foam point (``small_bubbles``), at σ = 0.

A point used by several scans is run once. Every run is one file ``OUT/runs/<key>/s<sample>_f<stress>.nc``
(the strain ramps ``ramps.nc``) holding its task spec (``mesofoam.calibrate.ensemble.spec_key``): a re-run
reads what is there and does only what is missing or changed. The runs record every T1
(``t1_records``) and read each new film again later (``film_followup``, ``mesofoam.calibrate.effects``).

Analysis (:func:`analyse`; units: T = 1, ⟨A⟩₀ = 1, λ per R0): per point the Eq. 6 slope k (through the
origin, single T1s), the binned slope of δγ / sin 2α against λ with its intercept λ0 (where the line
crosses zero, √⟨A⟩₀), the 4 → 3 share counted four ways, α against α_B, and at the protocol points P±,
χ σ_y, c and c_tangent; errors are bootstraps over foams (``mesofoam.calibrate.fit``). The l_c scan is
extrapolated to l_c → 0 by a weighted line. Written: ``OUT/paper.nc``, ``OUT/paper.md``, ``OUT/figures/``.
"""
from __future__ import annotations

import dataclasses
import json
import math
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from ..calibrate import fit
from ..calibrate.config import CalibrateConfig
from ..calibrate.effects import FilmFollowupOptions
from ..calibrate.ensemble import CreepTask, make_foam, shear_task, spec_key
from ..core import parallel
from ..core.io import provenance, read_dataset, save_figure, write_dataset, write_text
from ..core.lock import lock
from ..core.errors import InputError
from ..core.stats import bootstrap
from .settings import PaperConfig, PaperProtocol

EFFECTS = ("coarsening", "imposed_stress", "t1_records", "film_followup")
#: the paper's numbers (Figs 3a, 3b, 4a, 4b and the text): value, error (NaN: none given)
PAPER = {"k_R0": (0.0021, 2e-5), "k_binned_R0": (0.0022, 6e-5), "alpha_b_slope": (0.994, 0.003),
         "share_4_to_3": (0.85, math.nan), "chi_sigma_y": (1.25, 0.06), "pm_at_zero": (0.0, math.nan)}


@dataclass(frozen=True)
class Point:
    """Foams made one way (bubbles, area law, l_c, end of the run) and the stresses (over σ_y) they run at."""

    bubbles: int
    areas: str
    polydispersity: float
    lc: float
    until_bubbles: int
    fractions: tuple = (0.0,)

    @property
    def key(self) -> str:
        poly = f"{self.polydispersity:g}" if self.areas == "polydisperse" else ""
        return f"N{self.bubbles}_{self.areas}{poly}_lc{self.lc:g}_to{self.until_bubbles}"

    def seeds(self, seed: int, samples: int):
        return np.random.SeedSequence([seed, zlib.crc32(self.key.encode())]).spawn(samples)


def effects_text() -> str:
    """The effects of every run and the follow-up's options (part of every task spec)."""
    o = FilmFollowupOptions()
    return (", ".join(EFFECTS) + f"; film_followup radius {o.radius:g}, delays "
            + " ".join(f"{d:g}" for d in o.delays))


def points(cfg: PaperConfig) -> dict:
    """{role: Point} for every role (``default``, ``paper``, ``lc=…``, ``areas=…``, ``small``); roles that
    name the same foams share one Point, run at the union of their stresses."""
    d = PaperProtocol()
    roles = {"default": (cfg.bubbles, d.areas, d.polydispersity, d.lc, cfg.until_bubbles, cfg.stress_fractions),
             "paper": (cfg.bubbles, cfg.protocol.areas, cfg.protocol.polydispersity, cfg.protocol.lc,
                       cfg.until_bubbles, cfg.stress_fractions)}
    for lc in cfg.lc:
        roles[f"lc={lc:g}"] = (cfg.bubbles, d.areas, d.polydispersity, lc, cfg.until_bubbles, (0.0,))
    for a in cfg.areas:
        roles[f"areas={a}"] = (cfg.bubbles, a, cfg.polydispersity if a == "polydisperse" else 0.0, d.lc,
                               cfg.until_bubbles, (0.0,))
    if cfg.small_bubbles:
        roles["small"] = (cfg.small_bubbles, d.areas, d.polydispersity, d.lc, max(3, cfg.small_bubbles // 2), (0.0,))
    by_key = {}
    for role, (*foam, fr) in roles.items():
        p = Point(*foam)
        by_key.setdefault(p.key, set()).update(fr)
    return {role: Point(*foam, tuple(sorted(by_key[Point(*foam).key])))
            for role, (*foam, _) in roles.items()}


def _unique(pts: dict) -> dict:
    """{key: Point} of the distinct points."""
    return {p.key: p for p in pts.values()}


def run_specs(cfg: PaperConfig, p: Point, sigma_y: float | None) -> list[dict]:
    """The creep task specs of point ``p`` (σ = fraction × ``sigma_y``; σ = 0 runs need none)."""
    cal = CalibrateConfig()
    out = []
    for f in p.fractions:
        if f != 0.0 and sigma_y is None:
            continue
        for i, s in enumerate(p.seeds(cfg.seed, cfg.samples)):
            out.append({"point": p.key, "bubbles": p.bubbles, "seed": s, "areas": p.areas,
                        "polydispersity": p.polydispersity, "lc": p.lc, "t2_area": cal.t2_area,
                        "until_bubbles": p.until_bubbles, "sigma": float(f * sigma_y) if f else 0.0, "sample": i,
                        "fraction": float(f), "effects": effects_text()})
    return out


def ramp_specs(cfg: PaperConfig, p: Point) -> list[dict]:
    cal = CalibrateConfig()
    return [{"point": p.key, "bubbles": p.bubbles, "seed": s, "areas": p.areas, "polydispersity": p.polydispersity,
             "lc": p.lc, "ramp_strain": cal.ramp_strain, "ramp_step": cal.ramp_step, "sample": i}
            for i, s in enumerate(p.seeds(cfg.seed, cfg.samples))]


def paper_task(spec: dict) -> xr.Dataset:
    """One creep run of a point (the effects of :data:`EFFECTS`), with the start's radius units as
    attributes: ``start_mean_radius`` ⟨√(A/π)⟩₀ and ``start_sqrt_mean_area`` √(⟨A⟩₀/π) (√⟨A⟩₀ units)."""
    foam = make_foam(spec)
    a = np.asarray(foam.target_area, float)
    ds = CreepTask(EFFECTS).on(foam, spec)
    ds.attrs.update(start_mean_radius=float(np.mean(np.sqrt(a / np.pi))),
                    start_sqrt_mean_area=float(np.sqrt(np.mean(a) / np.pi)))
    return ds


def run_file(out: Path, spec: dict) -> Path:
    return out / "runs" / spec["point"] / f"s{spec['sample']:02d}_f{spec['fraction']:+.3f}.nc"


def _found(path: Path, spec: dict):
    if path.is_file():
        ds = read_dataset(path)
        if ds.attrs.get("task_spec") == spec_key(spec):
            return ds
    return None


class _Done:
    """The futures of a SerialClient (all finished when submitted) in submission order, with ``add``
    (the interface of dask's ``as_completed`` that :func:`run_points` uses)."""

    def __init__(self, futures):
        self.queue = list(futures)

    def add(self, fut):
        self.queue.append(fut)

    def __iter__(self):
        while self.queue:
            yield self.queue.pop(0)


def run_points(cfg: PaperConfig, out, client, log=print) -> dict:
    """Every run of every point (resumed from ``out``): {point key: {"runs": [Dataset], "ramps": Dataset
    or None}}. The strain ramps and the σ = 0 runs are submitted at once, a point's stressed runs as soon
    as its ramps are in; every result is written the moment it arrives."""
    out = Path(out)
    pts = _unique(points(cfg))
    t0 = time.perf_counter()
    results = {k: {"runs": {}, "ramps": None} for k in pts}
    pending = {}  # future -> ("run", spec) or ("ramp", (point key, index))
    queue = []  # the as_completed iterator, once made
    ramp_rows = {}
    counts = {"todo": 0, "done": 0}

    def submit(specs):
        todo = []
        for sp in specs:
            ds = _found(run_file(out, sp), sp)
            if ds is not None:
                results[sp["point"]]["runs"][run_file(out, sp).name] = ds
            else:
                todo.append(sp)
        todo.sort(key=lambda sp: (-sp["bubbles"], sp["lc"]))  # the longest first
        for sp in todo:
            add(client.submit(paper_task, sp, pure=False), ("run", sp))
        counts["todo"] += len(todo)

    def add(fut, what):
        pending[fut] = what
        if queue:
            queue[0].add(fut)

    def ramps_path(k):
        return out / "runs" / k / "ramps.nc"

    def ramps_key(p):
        return "\n".join(spec_key(s) for s in ramp_specs(cfg, p))

    def stressed(k, ramps):
        results[k]["ramps"] = ramps
        sy = float(ramps.sigma_y.mean())
        log(f"paper: {k}: sigma_y = {sy:.4g} T/sqrt(A) over {ramps.sizes['foam']} strain ramps "
            f"[{time.perf_counter() - t0:.0f} s]")
        submit([sp for sp in run_specs(cfg, pts[k], sy) if sp["fraction"] != 0.0])

    for k, p in pts.items():
        submit([sp for sp in run_specs(cfg, p, None)])  # the sigma = 0 runs
    for k, p in pts.items():
        if not any(f != 0 for f in p.fractions):
            continue
        path = ramps_path(k)
        if path.is_file() and read_dataset(path).attrs.get("task_specs") == ramps_key(p):
            stressed(k, read_dataset(path))
            continue
        ramp_rows[k] = [None] * cfg.samples
        for i, sp in enumerate(ramp_specs(cfg, p)):
            add(client.submit(shear_task, sp, pure=False), ("ramp", (k, i)))
    total = sum(len(run_specs(cfg, p, 1.0)) for p in pts.values())
    found = sum(len(v["runs"]) for v in results.values())
    log(f"paper: {total} runs: {found} found in {out / 'runs'}, {counts['todo']} to do now, "
        f"{total - found - counts['todo']} after their strain ramps")
    queue.append(_Done(pending) if isinstance(client, parallel.SerialClient)
                 else parallel.as_completed(list(pending), client))
    for fut in queue[0]:
        kind, what = pending.pop(fut)
        if kind == "ramp":
            k, i = what
            ramp_rows[k][i] = fut.result()
            if all(r is not None for r in ramp_rows[k]):
                rows = ramp_rows.pop(k)
                ds = xr.Dataset({v: ("foam", np.array([r[v] for r in rows], float), {"units": "T/sqrt(A)"})
                                 for v in ("G", "sigma_y", "sigma_y_err")}, attrs={"task_specs": ramps_key(pts[k])})
                write_dataset(ds, ramps_path(k))
                stressed(k, ds)
            continue
        sp = what
        ds = fut.result()
        ds.attrs["task_spec"] = spec_key(sp)
        write_dataset(ds, run_file(out, sp))
        results[sp["point"]]["runs"][run_file(out, sp).name] = ds
        counts["done"] += 1
        log(f"  run {counts['done']}/{counts['todo']}: {sp['point']} sample {sp['sample']} sigma "
            f"{sp['fraction']:+.3f} sigma_y: {ds.sizes.get('t1', 0)} T1s, {ds.attrs['wall_time']:.0f} s "
            f"[{time.perf_counter() - t0:.0f} s]")
    log(f"paper: {counts['done']} runs done, {total} in all [{time.perf_counter() - t0:.0f} s]")
    return {k: {"runs": [v["runs"][name] for name in sorted(v["runs"])], "ramps": v["ramps"]}
            for k, v in results.items()}


# ------------------------------------------------------------------------------------------ analysis
def pool(runs) -> dict:
    """The T1s of a point's runs as flat arrays (λ in √⟨A⟩₀): the T1 table, its foam (``sample``), the
    run's stress, the bubbles just before each T1 (``N``), the start's radius units per T1, the
    follow-up readings."""
    cols = {k: [] for k in ("lam", "alpha", "dg", "ab", "sb", "sa", "single", "sample", "fraction", "sigma", "N",
                            "G_t1", "lam_next", "lam_delayed", "delay_time", "next_time", "time", "r_mean",
                            "r_sqrt", "G0")}
    delays = None
    for ds in runs:
        n = ds.sizes.get("t1", 0)
        t = ds.time.values
        before = np.clip(np.searchsorted(t, ds.t1_time.values, side="left") - 1, 0, None)
        delays = ds.followup_delay.values if "followup_delay" in ds else delays
        add = {"lam": ds["lambda"].values, "alpha": ds.alpha.values, "dg": ds.delta_gamma.values,
               "ab": ds.alpha_b.values, "sb": ds.sides_before.values.reshape(n, 4),
               "sa": ds.sides_after.values.reshape(n, 4),
               "single": (ds.t1_group_size.values == 1) & (ds.t1_after_t2.values == 0),
               "sample": np.full(n, int(ds.attrs["sample"])), "fraction": np.full(n, float(ds.attrs["stress_fraction"])),
               "sigma": np.full(n, float(ds.imposed_stress)), "N": ds.bubbles.values[before],
               "G_t1": ds.t1_shear_modulus.values, "lam_next": ds.lambda_next.values,
               "lam_delayed": ds.lambda_delayed.values.reshape(n, -1),
               "delay_time": ds.lambda_delayed_time.values.reshape(n, -1) - ds.t1_time.values[:, None],
               "next_time": ds.lambda_next_time.values - ds.t1_time.values, "time": ds.t1_time.values - t[0],
               "r_mean": np.full(n, float(ds.attrs["start_mean_radius"])),
               "r_sqrt": np.full(n, float(ds.attrs["start_sqrt_mean_area"])), "G0": np.full(n, float(ds.shear_modulus))}
        for k, v in add.items():
            cols[k].append(v)
    out = {k: np.concatenate(v) if v else np.array([]) for k, v in cols.items()}
    out["delays"] = np.asarray(delays if delays is not None else [], float)
    out["cell_area"] = float(runs[0].mean_area.values[0] * runs[0].bubbles.values[0]) if runs else math.nan
    return out


def _sub(t: dict, keep) -> dict:
    return {k: (v[keep] if isinstance(v, np.ndarray) and v.shape[:1] == keep.shape else v) for k, v in t.items()}


def shares(t: dict, n_boot: int, seed=0) -> dict:
    """The 4 → 3 share counted four ways, each (value, bootstrap error over foams): on the smaller losing
    bubble (``small``), on either losing bubble (``either``; on any of the four is the same, since the
    gaining two gain sides: ``any4`` checks it), and both among single coarsening-driven T1s only."""
    hit_small = (t["sb"][:, 0] == 4) & (t["sa"][:, 0] == 3)
    hit_either = ((t["sb"][:, :2] == 4) & (t["sa"][:, :2] == 3)).any(axis=1)
    hit_any4 = ((t["sb"] == 4) & (t["sa"] == 3)).any(axis=1)
    out = {}
    for name, hit, sel in (("small", hit_small, None), ("either", hit_either, None), ("any4", hit_any4, None),
                           ("single_small", hit_small, t["single"]), ("single_either", hit_either, t["single"])):
        keep = np.ones(len(hit), bool) if sel is None else sel
        h, s = hit[keep].astype(float), t["sample"][keep]
        out[name] = _boot_mean(h, s, n_boot, seed)
    return out


def _boot_mean(x, sample, n_boot, seed=0):
    if len(x) == 0:
        return (math.nan, math.nan)
    try:
        err, _ = bootstrap(lambda i: x[i].mean(), sample, n_boot, seed)
    except InputError:  # one foam: no error over foams
        return (float(np.mean(x)), math.nan)
    return (float(np.mean(x)), float(err))


def lambda_read(t: dict, reading: str, delay: float) -> np.ndarray:
    """λ (√⟨A⟩₀) as read under ``reading``: ``relaxed`` (the T1 table's), ``next`` or ``delayed``."""
    if reading == "relaxed":
        return t["lam"]
    if reading == "next":
        return t["lam_next"]
    j = int(np.argmin(np.abs(t["delays"] - delay)))
    return t["lam_delayed"][:, j]


def slopes(t: dict, n_boot: int, *, radius: str = "sqrt_mean_area", reading: str = "relaxed", delay: float = 0.05,
           seed=0) -> dict:
    """Eq. 6 on the single T1s of ``t``: k per R0 through the origin, the binned slope per R0, its
    intercept λ0 (√⟨A⟩₀), c = 2 G A k / T and c_tangent (each T1's own G), ⟨λ⟩/R0; T1s whose λ reading
    is missing are left out (``n``: those used)."""
    lam = lambda_read(t, reading, delay)
    R0 = t["r_sqrt"] if radius == "sqrt_mean_area" else t["r_mean"]
    keep = t["single"] & np.isfinite(lam)
    s = _sub(t, keep)
    x = lam[keep] / R0[keep]
    kw = {"n_boot": n_boot, "seed": seed}
    nan = (math.nan, math.nan)
    out = {"n": int(keep.sum()), "foams": int(len(np.unique(s["sample"]))), "k_R0": nan, "k_binned_R0": nan,
           "lambda0": nan, "lambda_mean_R0": nan, "c": nan, "c_tangent": nan, "G_t1": nan, "G0": nan, "bins": None}
    try:
        k = fit.slope_k(x, s["alpha"], s["dg"], s["sample"], **kw)
        kb, bins = fit.binned_slope(x, s["alpha"], s["dg"], s["sample"], **kw)
    except InputError:  # too few T1s or foams for this selection
        return out
    l0 = kb.extra["lambda0"]
    r0 = float(np.mean(R0[keep]))
    xs = x * np.sin(2 * s["alpha"])
    res = s["dg"] - k.value * xs
    out["k_ls_err"] = float(np.sqrt(np.sum(res**2) / (len(xs) - 1) / np.sum(xs**2)))  # per-T1 least squares
    out.update(k_R0=(k.value, k.err), k_binned_R0=(kb.value, kb.err), lambda0=(l0[0] * r0, l0[1] * r0),
               lambda_mean_R0=_boot_mean(x, s["sample"], n_boot, seed), bins=bins)
    G, A = float(np.mean(s["G0"])), t["cell_area"]
    k1 = fit.slope_k(lam[keep], s["alpha"], s["dg"], s["sample"], **kw)
    kt = fit.slope_k(lam[keep], s["alpha"], s["dg"] * s["G_t1"] / G, s["sample"], **kw)
    out.update(c=(fit.dipole_strength(G, A, k1.value), fit.dipole_strength(G, A, k1.err)),
               c_tangent=(fit.dipole_strength(G, A, kt.value), fit.dipole_strength(G, A, kt.err)),
               G_t1=(float(np.mean(s["G_t1"])), math.nan), G0=(G, math.nan))
    return out


def orientation(t: dict, sigma_y: float, n_boot: int, seed=0) -> dict:
    """α against α_B (all T1s), P+ − P− at σ = 0, and χ σ_y (P+ − P− = χ σ, weighted line) when ``t``
    has T1s at two or more stresses."""
    kw = {"n_boot": n_boot, "seed": seed}
    out = {}
    if len(t["alpha"]) >= 20:
        a = fit.alpha_vs_alpha_b(t["alpha"], t["ab"], t["sample"], **kw)
        out["alpha_b_slope"] = (a.value, a.err)
    zero = t["fraction"] == 0
    if zero.any():
        out["pm_at_zero"] = _boot_mean(np.where(t["alpha"][zero] > 0, 1.0, -1.0), t["sample"][zero], n_boot, seed)
    if len(np.unique(t["sigma"])) >= 2:
        chi, pm = fit.fit_chi(t["alpha"], t["sigma"], t["sample"], **kw)
        out["chi_sigma_y"] = (chi.value * sigma_y, chi.err * sigma_y)
        out["chi_intercept"] = chi.extra["intercept"]
        out["p_plus"] = pm
    return out


def by_bubbles(t: dict, edges, n_boot: int, seed=0) -> list[dict]:
    """The start-up transient: per bin of bubbles remaining (``edges`` descending), the T1s, the 4 → 3
    share (small, either) and k per R0."""
    rows = []
    for hi, lo in zip(edges[:-1], edges[1:]):
        keep = (t["N"] <= hi) & (t["N"] > lo)
        s = _sub(t, keep)
        sh = shares(s, n_boot, seed) if keep.any() else {}
        sl = slopes(s, n_boot, seed=seed)
        rows.append({"hi": int(hi), "lo": int(lo), "t1s": int(keep.sum()), "small": sh.get("small", (math.nan,) * 2),
                     "either": sh.get("either", (math.nan,) * 2), "k_R0": sl.get("k_R0", (math.nan,) * 2)})
    return rows


def extrapolate(x, y, err) -> dict:
    """Weighted line y = a + b x (weights 1/err²; independent points): a = y(x → 0), b, with their
    standard errors, and χ² per degree of freedom."""
    x, y, err = (np.asarray(v, float) for v in (x, y, err))
    ok = np.isfinite(y) & np.isfinite(err) & (err > 0)
    if ok.sum() < 2 or np.ptp(x[ok]) == 0:
        return {k: math.nan for k in ("a", "a_err", "b", "b_err", "chi2_dof")}
    x, y, w = x[ok], y[ok], 1 / err[ok] ** 2
    X = np.column_stack([np.ones_like(x), x])
    cov = np.linalg.inv(X.T @ (X * w[:, None]))
    a, b = cov @ X.T @ (w * y)
    chi2 = float(np.sum(w * (y - a - b * x) ** 2) / max(len(x) - 2, 1))
    return {"a": float(a), "a_err": float(np.sqrt(cov[0, 0])), "b": float(b), "b_err": float(np.sqrt(cov[1, 1])),
            "chi2_dof": chi2}


def _protocol_view(t: dict, proto: PaperProtocol) -> dict:
    return _sub(t, t["N"] >= proto.first_bubbles) if proto.first_bubbles else t


def protocol_numbers(t: dict, sigma_y: float, proto: PaperProtocol, n_boot: int) -> dict:
    """Every number of the paper under ``proto`` on the pooled T1s ``t`` of a protocol point."""
    v = _protocol_view(t, proto)
    sl = slopes(v, n_boot, radius=proto.radius, reading=proto.reading, delay=proto.delay)
    ori = orientation(v, sigma_y, n_boot)
    sh = shares(v, n_boot)
    return {"k_R0": sl.get("k_R0"), "k_binned_R0": sl.get("k_binned_R0"), "alpha_b_slope": ori.get("alpha_b_slope"),
            "share_4_to_3": sh[proto.count], "chi_sigma_y": ori.get("chi_sigma_y"), "pm_at_zero": ori.get("pm_at_zero"),
            "lambda0": sl.get("lambda0"), "c": sl.get("c"), "c_tangent": sl.get("c_tangent"), "t1s": len(v["lam"]),
            "single": sl.get("n"), "chi_intercept": ori.get("chi_intercept"), "p_plus": ori.get("p_plus")}


def gap(ours, paper) -> float:
    """(ours − paper) in combined standard errors (the paper's error 0 where it gives none)."""
    (v, e), (p, pe) = ours, paper
    comb = math.hypot(e, 0.0 if math.isnan(pe) else pe)
    return (v - p) / comb if comb > 0 else math.nan


def analyse(cfg: PaperConfig, results: dict) -> dict:
    """Every table of the study from the runs (``run_points``): a dict of plain numbers and lists."""
    pts = points(cfg)
    nb = cfg.n_boot
    pooled = {k: pool(v["runs"]) for k, v in results.items()}
    sigma_y = {k: float(v["ramps"].sigma_y.mean()) if v["ramps"] is not None else math.nan for k, v in results.items()}
    zero = {k: _sub(t, t["fraction"] == 0) for k, t in pooled.items()}
    dkey, pkey = pts["default"].key, pts["paper"].key
    default = protocol_numbers(pooled[dkey], sigma_y[dkey], PaperProtocol(), nb)
    paper = protocol_numbers(pooled[pkey], sigma_y[pkey], cfg.protocol, nb)
    # the l_c scan (sigma = 0 runs, the default analysis)
    lc_rows = []
    for lc in cfg.lc:
        t = zero[pts[f"lc={lc:g}"].key]
        sl, sh = slopes(t, nb), shares(t, nb)
        lc_rows.append({"lc": lc, "t1s": len(t["lam"]), "k_R0": sl["k_R0"], "k_binned_R0": sl["k_binned_R0"],
                        "lambda0": sl["lambda0"], "small": sh["small"], "either": sh["either"],
                        "lambda_mean_R0": sl["lambda_mean_R0"]})
    lcs = [r["lc"] for r in lc_rows]
    ext = {q: extrapolate(lcs, [r[q][0] for r in lc_rows], [r[q][1] for r in lc_rows])
           for q in ("k_R0", "k_binned_R0", "lambda0", "small", "either")}
    # the coarsening interval, at the default point (all its stresses)
    td = pooled[dkey]
    intervals = []
    for first in (*cfg.intervals, 0):
        v = _sub(td, td["N"] >= first) if first else td
        sl, sh = slopes(v, nb), shares(v, nb)
        intervals.append({"first_bubbles": first or cfg.until_bubbles, "t1s": len(v["lam"]), "k_R0": sl["k_R0"],
                          "single": sl["n"], "k_ls_err": sl.get("k_ls_err", math.nan),
                          "k_binned_R0": sl["k_binned_R0"], "c": sl["c"], "c_tangent": sl["c_tangent"],
                          "G_t1": sl["G_t1"][0], "small": sh["small"], "either": sh["either"],
                          "lambda_mean_R0": sl["lambda_mean_R0"]})
    edges = [b for b in np.round(cfg.bubbles * np.array([1, 15 / 16, 7 / 8, 3 / 4, 5 / 8, 1 / 2, 1 / 4, 1 / 8]))
             if b >= cfg.until_bubbles]
    transient = by_bubbles(td, edges if edges[-1] == cfg.until_bubbles else edges + [cfg.until_bubbles], nb)
    # units and readings, at the default point
    units = {r: slopes(td, nb, radius=r) for r in ("sqrt_mean_area", "mean_radius")}
    ratio = float(np.mean(td["r_mean"] / td["r_sqrt"]))
    readings = [{"reading": "relaxed", "delay": 0.0, **_reading_row(td, "relaxed", 0.0, nb)},
                {"reading": "next", "delay": math.nan, **_reading_row(td, "next", 0.0, nb)}]
    readings += [{"reading": "delayed", "delay": float(d), **_reading_row(td, "delayed", float(d), nb)}
                 for d in td["delays"]]
    counting = {"default": shares(td, nb), **{f"areas={a}": shares(zero[pts[f"areas={a}"].key], nb) for a in cfg.areas}}
    if cfg.small_bubbles:
        counting["small"] = shares(zero[pts["small"].key], nb)
    area_slopes = {a: slopes(zero[pts[f"areas={a}"].key], nb) for a in cfg.areas}
    return {"default": default, "paper": paper, "lc": lc_rows, "lc_extrapolation": ext, "intervals": intervals,
            "transient": transient, "units": units, "radius_ratio": ratio, "readings": readings,
            "counting": counting, "area_slopes": area_slopes, "sigma_y": sigma_y, "points": {k: p.key for k, p in pts.items()},
            "runs": {k: len(v["runs"]) for k, v in results.items()}}


def _reading_row(t, reading, delay, nb) -> dict:
    lam = lambda_read(t, reading, delay)
    sl = slopes(t, nb, reading=reading, delay=delay)
    ok = t["single"] & np.isfinite(lam)
    grown = lam[ok] / t["lam"][ok]
    same = slopes(_sub(t, np.isfinite(lam)), nb)  # λ just after the relaxation, on the T1s read
    when = (t["next_time"] if reading == "next" else
            t["delay_time"][:, int(np.argmin(np.abs(t["delays"] - delay)))] if reading == "delayed" else np.zeros(len(ok)))
    return {"k_R0": sl.get("k_R0", (math.nan,) * 2), "k_binned_R0": sl.get("k_binned_R0", (math.nan,) * 2),
            "k_R0_same": same.get("k_R0", (math.nan,) * 2), "used": int(ok.sum()), "of": int(t["single"].sum()),
            "growth": _boot_mean(grown, t["sample"][ok], nb) if ok.any() else (math.nan,) * 2,
            "median_delay": float(np.median(when[ok])) if ok.any() else math.nan}


# ------------------------------------------------------------------------------------------ output
ROWS = (("k_R0", "Eq. 6 slope k (δγ = k λ sin 2α, λ in R0; Fig. 3a)", "{:.5f}", "{:.1e}"),
        ("k_binned_R0", "binned δγ / sin 2α against λ, slope per R0 (Fig. 3b)", "{:.5f}", "{:.1e}"),
        ("alpha_b_slope", "α against α_B, slope (Fig. 4a)", "{:.4f}", "{:.4f}"),
        ("share_4_to_3", "T1s turning a 4-sided bubble into a 3-sided one", "{:.3f}", "{:.3f}"),
        ("chi_sigma_y", "χ σ_y (P+ − P− = χ σ; Fig. 4b's slope 125 ± 6 in % per σ_y)", "{:.3f}", "{:.3f}"),
        ("pm_at_zero", "P+ − P− at σ = 0 (Fig. 2b: P+ = P−)", "{:+.3f}", "{:.3f}"))


def _pm(v, f="{:.4g}", fe="{:.2g}"):
    if v is None or not np.isfinite(v[0]):
        return "—"
    return f.format(v[0]) + ("" if not np.isfinite(v[1]) else " ± " + fe.format(v[1]))


def _g(x):
    return "—" if x is None or not np.isfinite(x) else f"{x:+.1f}"


def markdown(cfg: PaperConfig, a: dict) -> str:
    """The study's tables (``OUT/paper.md``; docs/calibration.md quotes them)."""
    p = cfg.protocol
    L = [f"# The seed paper's numbers: {cfg.samples} foams of {cfg.bubbles} bubbles per point, {cfg.bubbles} → "
         f"{cfg.until_bubbles}; errors: bootstrap over foams ({cfg.n_boot} draws)", "",
         f"Default protocol: l_c = {PaperProtocol().lc:g} √⟨A⟩₀, Voronoi areas, every T1 of the runs, "
         "R0 = √(⟨A⟩₀/π), λ just after the T1's relaxation, 4 → 3 on the smaller losing bubble.",
         f"Paper protocol: l_c = {p.lc:g} √⟨A⟩₀, areas {p.areas}, "
         + (f"T1s while N ≥ {p.first_bubbles}" if p.first_bubbles else "every T1") + f", R0 = {p.radius}, "
         f"λ {p.reading}" + (f" (delay {p.delay:g})" if p.reading == "delayed" else "") + f", 4 → 3 counted: {p.count}.",
         "", "| quantity | paper | ours, default protocol | gap (s.e.) | ours, paper protocol | gap (s.e.) |",
         "| --- | ---: | ---: | ---: | ---: | ---: |"]
    for key, label, f, fe in ROWS:
        pv = PAPER[key]
        d, q = a["default"][key], a["paper"][key]
        L.append(f"| {label} | {_pm(pv, f, fe)} | {_pm(d, f, fe)} | {_g(gap(d, pv) if d else None)} | "
                 f"{_pm(q, f, fe)} | {_g(gap(q, pv) if q else None)} |")
    for col in ("default", "paper"):
        c = a[col]
        L.append(f"\n{col}: {c['t1s']} T1s ({c['single']} single), c = {_pm(c['c'])}, c_tangent = {_pm(c['c_tangent'])}, "
                 f"λ0 = {_pm(c['lambda0'])} √⟨A⟩₀, χ fit intercept {_pm(c['chi_intercept'])}")
    L += ["", "## T1 threshold (σ = 0; default analysis)", "",
          "| l_c (√⟨A⟩₀) | T1s | k per R0 | binned per R0 | λ0 (√⟨A⟩₀) | λ0 / l_c | 4 → 3 small | 4 → 3 either | ⟨λ⟩/R0 |",
          "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in a["lc"]:
        L.append(f"| {r['lc']:g} | {r['t1s']} | {_pm(r['k_R0'], '{:.5f}')} | {_pm(r['k_binned_R0'], '{:.5f}')} | "
                 f"{_pm(r['lambda0'], '{:.4f}')} | {r['lambda0'][0] / r['lc']:.2f} | {_pm(r['small'], '{:.3f}')} | "
                 f"{_pm(r['either'], '{:.3f}')} | {_pm(r['lambda_mean_R0'], '{:.4f}')} |")
    e = a["lc_extrapolation"]
    L += ["", "Weighted lines y = a + b l_c (a: l_c → 0):", "", "| quantity | a (l_c → 0) | b (per √⟨A⟩₀) | χ²/dof |",
          "| --- | ---: | ---: | ---: |"]
    for q, v in e.items():
        L.append(f"| {q} | {_pm((v['a'], v['a_err']), '{:.5g}')} | {_pm((v['b'], v['b_err']), '{:.4g}')} | "
                 f"{v['chi2_dof']:.2f} |")
    L += ["", "## Coarsening interval (default point, every stress)", "",
          "| T1s while N ≥ | T1s | k per R0 | binned per R0 | c | c_tangent | ⟨G⟩ at the T1s | 4 → 3 small | 4 → 3 either | "
          "⟨λ⟩/R0 | per-T1 least-squares error of k | single T1s for the paper's ± 2e-5 |",
          "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in a["intervals"]:
        L.append(f"| {r['first_bubbles']} | {r['t1s']} | {_pm(r['k_R0'], '{:.5f}')} | {_pm(r['k_binned_R0'], '{:.5f}')} | "
                 f"{_pm(r['c'], '{:.3f}')} | {_pm(r['c_tangent'], '{:.3f}')} | {r['G_t1']:.4f} | "
                 f"{_pm(r['small'], '{:.3f}')} | {_pm(r['either'], '{:.3f}')} | {_pm(r['lambda_mean_R0'], '{:.4f}')} | "
                 f"{r['k_ls_err']:.2g} | {r['single'] * (r['k_ls_err'] / PAPER['k_R0'][1]) ** 2:.0f} |")
    L += ["", "Start-up transient (default point): T1s by the bubbles N remaining just before them", "",
          "| N in | T1s | 4 → 3 small | 4 → 3 either | k per R0 |", "| --- | ---: | ---: | ---: | ---: |"]
    for r in a["transient"]:
        L.append(f"| ({r['lo']}, {r['hi']}] | {r['t1s']} | {_pm(r['small'], '{:.3f}')} | {_pm(r['either'], '{:.3f}')} | "
                 f"{_pm(r['k_R0'], '{:.5f}')} |")
    u = a["units"]
    L += ["", "## Units (default point, every T1)", "",
          f"⟨√(A/π)⟩₀ / √(⟨A⟩₀/π) = {a['radius_ratio']:.4f} (mean over the runs' starting foams).", "",
          "| R0 | k per R0 | binned per R0 | ⟨λ⟩/R0 |", "| --- | ---: | ---: | ---: |"]
    for r, v in u.items():
        L.append(f"| {r} | {_pm(v['k_R0'], '{:.5f}')} | {_pm(v['k_binned_R0'], '{:.5f}')} | "
                 f"{_pm(v['lambda_mean_R0'], '{:.4f}')} |")
    L += ["", "## Counting the 4 → 3 share", "",
          "| point | small | either | any of the four | single, small | single, either |",
          "| --- | ---: | ---: | ---: | ---: | ---: |"]
    for name, sh in a["counting"].items():
        L.append(f"| {name} ({a['points'].get(name, a['points']['default'])}) | "
                 + " | ".join(_pm(sh[c], "{:.3f}") for c in ("small", "either", "any4", "single_small", "single_either"))
                 + " |")
    L += ["", "Area laws (σ = 0):", "", "| areas | k per R0 | binned per R0 | λ0 (√⟨A⟩₀) |", "| --- | ---: | ---: | ---: |"]
    for name, v in a["area_slopes"].items():
        L.append(f"| {name} | {_pm(v['k_R0'], '{:.5f}')} | {_pm(v['k_binned_R0'], '{:.5f}')} | {_pm(v['lambda0'], '{:.4f}')} |")
    L += ["", "## When λ is read (default point, single T1s)", "",
          "| λ read | median delay (1/(κT)) | T1s read / single | λ_read / λ | k per R0 | binned per R0 | "
          "k per R0, λ after the relaxation, same T1s |",
          "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in a["readings"]:
        what = {"relaxed": "after the relaxation", "next": "next event within a diameter"}.get(
            r["reading"], f"delay {r['delay']:g}")
        L.append(f"| {what} | {r['median_delay']:.4f} | {r['used']} / {r['of']} | {_pm(r['growth'], '{:.4f}')} | "
                 f"{_pm(r['k_R0'], '{:.5f}')} | {_pm(r['k_binned_R0'], '{:.5f}')} | {_pm(r['k_R0_same'], '{:.5f}')} |")
    L += ["", "Runs per point: " + ", ".join(f"{k}: {v}" for k, v in a["runs"].items())
          + "; σ_y: " + ", ".join(f"{k}: {v:.4g}" for k, v in a["sigma_y"].items() if np.isfinite(v))]
    return "\n".join(L) + "\n"


def dataset(cfg: PaperConfig, a: dict) -> xr.Dataset:
    """The study's numbers as a Dataset (``OUT/paper.nc``): the paper's table over ``quantity``, the l_c scan
    over ``lc`` with its extrapolation, the interval scan, the readings, the transient, the counts."""
    def two(rows, key):
        return np.array([r[key][0] for r in rows], float), np.array([r[key][1] for r in rows], float)

    data, keys = {}, [k for k, *_ in ROWS]
    for col in ("default", "paper"):
        v = np.array([a[col][k][0] if a[col][k] else np.nan for k in keys])
        e = np.array([a[col][k][1] if a[col][k] else np.nan for k in keys])
        name = "ours_default" if col == "default" else "ours_paper_protocol"
        data[name] = ("quantity", v, {"units": "1", "long_name": f"our value, {col} protocol"})
        data[name + "_err"] = ("quantity", e, {"units": "1", "long_name": "bootstrap error over foams"})
        data["gap_" + col] = ("quantity", [gap((vi, ei), PAPER[k]) for vi, ei, k in zip(v, e, keys)],
                              {"units": "standard errors", "long_name": f"(ours, {col} - paper) / combined error"})
    data["paper"] = ("quantity", [PAPER[k][0] for k in keys], {"units": "1", "long_name": "the seed paper's value"})
    data["paper_err"] = ("quantity", [PAPER[k][1] for k in keys], {"units": "1", "long_name": "its error (NaN: none)"})
    for q in ("k_R0", "k_binned_R0", "lambda0", "small", "either"):
        v, e = two(a["lc"], q)
        data[f"lc_{q}"], data[f"lc_{q}_err"] = ("lc", v), ("lc", e)
        x = a["lc_extrapolation"][q]
        data[f"lc0_{q}"], data[f"lc0_{q}_err"] = ((), x["a"]), ((), x["a_err"])
        data[f"lc_slope_{q}"], data[f"lc_slope_{q}_err"] = ((), x["b"]), ((), x["b_err"])
    for q in ("k_R0", "k_binned_R0", "c", "c_tangent", "small", "either"):
        v, e = two(a["intervals"], q)
        data[f"interval_{q}"], data[f"interval_{q}_err"] = ("interval", v), ("interval", e)
    data["interval_G_t1"] = ("interval", [r["G_t1"] for r in a["intervals"]], {"units": "T/sqrt(A)"})
    for q in ("k_R0", "k_binned_R0", "growth", "k_R0_same"):
        v, e = two(a["readings"], q)
        data[f"reading_{q}"], data[f"reading_{q}_err"] = ("reading", v), ("reading", e)
    data["reading_median_delay"] = ("reading", [r["median_delay"] for r in a["readings"]], {"units": "1/(kappa T)"})
    for q in ("small", "either", "k_R0"):
        v, e = two(a["transient"], q)
        data[f"transient_{q}"], data[f"transient_{q}_err"] = ("bubble_bin", v), ("bubble_bin", e)
    counts = list(a["counting"])
    ways = ("small", "either", "any4", "single_small", "single_either")
    data["share"] = (("count_point", "count"), [[a["counting"][p][w][0] for w in ways] for p in counts])
    data["share_err"] = (("count_point", "count"), [[a["counting"][p][w][1] for w in ways] for p in counts])
    coords = {"quantity": keys, "lc": list(cfg.lc), "interval": [r["first_bubbles"] for r in a["intervals"]],
              "reading": [r["reading"] + ("" if r["reading"] != "delayed" else f" {r['delay']:g}") for r in a["readings"]],
              "bubble_bin": [f"({r['lo']}, {r['hi']}]" for r in a["transient"]], "count_point": counts, "count": list(ways)}
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update(radius_ratio=a["radius_ratio"], settings=json.dumps(dataclasses.asdict(cfg), default=str))
    return ds


def figures(cfg: PaperConfig, a: dict, folder) -> list[Path]:
    """``lc_scan.png`` (k and the 4 → 3 share against l_c, the extrapolations, the paper's values) and
    ``protocol.png`` (k against the interval and the λ reading; the 4 → 3 share through the run)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    lc = np.array([r["lc"] for r in a["lc"]])
    grid = np.linspace(0, lc.max() * 1.05, 50)
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    for q, lab, col in (("k_R0", "k (through the origin)", "C0"), ("k_binned_R0", "binned slope", "C1")):
        v = np.array([r[q] for r in a["lc"]])
        ax[0].errorbar(lc, v[:, 0], v[:, 1], fmt="o", color=col, label=lab, capsize=3)
        x = a["lc_extrapolation"][q]
        ax[0].plot(grid, x["a"] + x["b"] * grid, "--", color=col, lw=1)
        ax[0].errorbar([0], [x["a"]], [x["a_err"]], fmt="s", color=col, mfc="none", capsize=3)
        ax[0].axhline(PAPER[q][0], color=col, lw=0.8, ls=":")
    ax[0].set_xlabel(r"T1 threshold $l_c$ [$\sqrt{\langle A\rangle_0}$]")
    ax[0].set_ylabel(r"slope per $R_0$")
    ax[0].set_title("Eq. 6 slopes (dotted: the paper; open: $l_c \\to 0$)", fontsize=8)
    ax[0].legend(fontsize=7)
    for q, lab, col in (("small", "smaller losing bubble", "C2"), ("either", "either losing bubble", "C3")):
        v = np.array([r[q] for r in a["lc"]])
        ax[1].errorbar(lc, 100 * v[:, 0], 100 * v[:, 1], fmt="o", color=col, label=lab, capsize=3)
        x = a["lc_extrapolation"][q]
        ax[1].plot(grid, 100 * (x["a"] + x["b"] * grid), "--", color=col, lw=1)
        ax[1].errorbar([0], [100 * x["a"]], [100 * x["a_err"]], fmt="s", color=col, mfc="none", capsize=3)
    ax[1].axhline(85, color="k", lw=0.8, ls=":")
    ax[1].set_xlabel(r"T1 threshold $l_c$ [$\sqrt{\langle A\rangle_0}$]")
    ax[1].set_ylabel("T1s 4 → 3 [%]")
    ax[1].set_title("4 → 3 share (dotted: the paper's 85 %)", fontsize=8)
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    paths = [save_figure(fig, folder / "lc_scan.png")]
    plt.close(fig)

    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    iv = a["intervals"]
    xs = [r["first_bubbles"] for r in iv]
    for q, col, lab in (("k_R0", "C0", "k"), ("k_binned_R0", "C1", "binned")):
        v = np.array([r[q] for r in iv])
        ax[0].errorbar(xs, v[:, 0], v[:, 1], fmt="o-", color=col, capsize=3, label=f"{lab}, T1s while N ≥ x")
        ax[0].axhline(PAPER[q][0], color=col, lw=0.8, ls=":")
    rd = [r for r in a["readings"] if r["reading"] == "delayed"]
    if rd:
        ax2 = ax[0].twiny()
        v = np.array([r["k_R0"] for r in rd])
        ax2.errorbar([r["delay"] for r in rd], v[:, 0], v[:, 1], fmt="^--", color="C4", capsize=3,
                     label="k, λ read a delay later (top axis)")
        ax2.set_xlabel(r"delay of the λ reading [$1/(\kappa T)$]", fontsize=8)
        ax2.legend(fontsize=7, loc="lower right")
    ax[0].invert_xaxis()
    ax[0].set_xlabel("bubbles N: the interval 400 → N")
    ax[0].set_ylabel(r"slope per $R_0$")
    ax[0].legend(fontsize=7, loc="upper left")
    tr = a["transient"]
    mids = [0.5 * (r["hi"] + r["lo"]) for r in tr]
    for q, col in (("small", "C2"), ("either", "C3")):
        v = np.array([r[q] for r in tr])
        ax[1].errorbar(mids, 100 * v[:, 0], 100 * v[:, 1], fmt="o-", color=col, capsize=3, label=q)
    ax[1].axhline(85, color="k", lw=0.8, ls=":")
    ax[1].invert_xaxis()
    ax[1].set_xlabel("bubbles N remaining at the T1 (bin centres)")
    ax[1].set_ylabel("T1s 4 → 3 [%]")
    ax[1].legend(fontsize=7)
    ax[1].set_title("4 → 3 share through the run (start-up transient)", fontsize=8)
    fig.tight_layout()
    paths.append(save_figure(fig, folder / "protocol.png"))
    plt.close(fig)
    return paths


def run_study(cfg: PaperConfig, out, *, client=None, log=print, scene_text: str = "") -> dict:
    """The whole study into ``out`` (resumed from what is there): runs, analysis, ``paper.nc``,
    ``paper.md``, ``figures/``. Returns the analysis (:func:`analyse`)."""
    out = Path(out)
    t0 = time.perf_counter()
    with lock(out):
        with parallel.client(cfg.workers, "", given=client) as cl:
            results = run_points(cfg, out, cl, log)
        a = analyse(cfg, results)
        ds = dataset(cfg, a)
        ds.attrs.update(provenance(scene=scene_text, wall_time_s=round(time.perf_counter() - t0, 1)))
        write_dataset(ds, out / "paper.nc")
        write_text(out / "paper.md", markdown(cfg, a))
        figures(cfg, a, out / "figures")
    return a
