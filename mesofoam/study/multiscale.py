"""The multiscale validation: calibrate on N_cal-bubble foams, predict the creep of foams of N_cal, 4 N_cal,
16 N_cal bubbles with the lattice, simulate those foams directly at the bubble scale, and compare.

    mesofoam study multiscale runs/multiscale.toml --out out/multiscale      # docs/multiscale.md

Everything is a file in ``OUT`` and is resumed from there: the calibration (``OUT/calibration/``: its
creep runs by key), each direct bubble-scale run (``OUT/direct/N<N>_f<stress>_s<sample>.nc``, made again
only if its task changed), each lattice prediction (``OUT/predict/…``). The direct foams are not the
calibration's: their Voronoi seeds are spawned from ``SeedSequence([seed, 1, N])``.

The comparison (``OUT/multiscale.nc``, ``OUT/multiscale.md``, ``OUT/figures/``), per size N, stress σ and
lattice model, at the time t_c all direct runs of (N, σ) reach (the earliest of their end times): the
creep strain γ(t_c) − γ(0) (mean ± standard error over samples), its sample-to-sample spread, P+ − P−, the
strain steps per event, the memory of successive events at one place and Q(r) — the last three through
``mesofoam.estimators`` for both scales alike, positions in √⟨A⟩₀. The verdict per row: the lattice
agrees when |lattice − direct| ≤ max(10 % of direct, 2 combined standard errors). For the models of
``jackknife_models`` a second verdict adds the calibration's own error to the lattice's: the calibration
made again without each of its foams (``calibrate.jackknife``, cached in ``OUT/calibration/jackknife/``),
each one predicting again (``OUT/predict/jackknife/``). With ``replicate_seeds`` the calibration is made
again on other foams (``OUT/calibration-seed<S>/``) and its predictions by those models are held against
the same direct runs (:func:`replication`, ``OUT/replication.nc``). Beside it: the creep
response odd in σ (:func:`odd_part`, paired over the shared foams and seeds), the lattice's resolution,
the local stress at the events (:func:`local_stress`: the response of the orientation to the imposed and
the local stress at both scales, and P+ − P− against the ring stress beside the rule, :func:`rule_shape`),
the calibration's ageing laws and each size's strain budget (``calibrate.budget``, with the dipole law's
share of the T1 steps).
"""
from __future__ import annotations

import dataclasses
import json
import math
import time
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from .. import estimators as est
from ..calibrate import jackknife
from ..calibrate.budget import DIPOLE_PARTS, PARTS, budget_table
from ..calibrate.config import CalibrateConfig
from ..calibrate.ensemble import CreepTask, spec_key
from ..core import parallel
from ..core.contract import chi_coefficient, p_plus_minus
from ..core.io import provenance, read_dataset, save_figure, write_dataset, write_text
from ..core.lock import lock
from ..core.stats import sd_relative_error
from ..lattice.ageing import AgeingLaw
from ..lattice.params import Calibration
from ..pipeline import calibration_runs_dir, run_calibration
from ..predict import predict
from ..prediction_models import REVISION, effect_names, effect_options

MEMORY_RADIUS = 0.5  # √⟨A⟩₀: "the same place" (half a bubble's size; on the lattice, the same site)
STEP_EDGES = np.linspace(-0.02, 0.02, 41)  # strain steps of events, per unit strain, in N_cal boxes


def calibration_config(cfg) -> CalibrateConfig:
    return CalibrateConfig(samples=cfg.samples, bubbles=cfg.bubbles, stress_fractions=cfg.calibration_stresses,
                           until_bubbles=max(3, round(cfg.bubbles * cfg.until_fraction)), seed=cfg.seed,
                           n_boot=cfg.n_boot, workers=cfg.workers, figures=True, age_bins=cfg.age_bins)


def direct_specs(cfg, sigma_y: float) -> list[dict]:
    """Every direct bubble-scale run: size, sample, stress (the calibration's foam settings)."""
    cal = calibration_config(cfg)
    specs = []
    for size, n in zip(cfg.sizes, cfg.direct_samples):
        N = size * cfg.bubbles
        seeds = np.random.SeedSequence([cfg.seed, 1, N]).spawn(n)
        for f in cfg.stresses:
            for j, s in enumerate(seeds):
                specs.append({"bubbles": N, "seed": s, "areas": cal.areas, "polydispersity": cal.polydispersity,
                              "lc": cal.lc, "t2_area": cal.t2_area, "until_bubbles": max(3, round(N * cfg.until_fraction)),
                              "sigma": f * sigma_y, "sample": j, "fraction": f})
    return specs


def _direct_name(spec) -> str:
    return f"N{spec['bubbles']}_f{spec['fraction']:+.3f}_s{spec['sample']:02d}.nc"


def run_direct(specs, folder: Path, client, log) -> dict:
    """The direct runs (resumed from ``folder``), largest foams first and, within a size, sample by sample
    over every stress (an interrupted study has all its stresses at fewer samples) on ``client``:
    {file name: Dataset}."""
    folder = Path(folder)
    done, todo = {}, []
    for sp in specs:
        f = folder / _direct_name(sp)
        if f.is_file():
            ds = read_dataset(f)
            if ds.attrs.get("task_spec") == spec_key(sp):
                done[f.name] = ds
                continue
        todo.append(sp)
    if todo:
        log(f"multiscale: {len(todo)} direct bubble-scale runs to do ({len(done)} found in {folder})")
    todo.sort(key=lambda sp: (-sp["bubbles"], sp["sample"]))
    task = CreepTask()
    futures = {client.submit(task, sp, pure=False): sp for sp in todo}
    t0 = time.perf_counter()
    for k, fut in enumerate(parallel.as_completed(futures, client), 1):
        sp = futures[fut]
        ds = fut.result()
        ds.attrs["task_spec"] = spec_key(sp)
        write_dataset(ds, folder / _direct_name(sp))
        done[_direct_name(sp)] = ds
        log(f"  direct {k}/{len(todo)}: {sp['bubbles']} bubbles, sigma {sp['fraction']:+.3f} sigma_y, sample "
            f"{sp['sample']}: {ds.sizes.get('t1', 0)} T1s [{time.perf_counter() - t0:.0f} s]")
    return done


def _prediction(cal, cfg, N, f, sigma_y, model, folder: Path, sites_per_bubble: float = 1.0, events: bool = True,
                seed: int | None = None, t_end: float | None = None):
    """A lattice prediction and (with ``events``) the statistics of its events (cached in ``folder``);
    ``seed``: the lattice's (default: the study's); ``t_end``: its end time (default: the calibrated law's)."""
    seed = cfg.seed if seed is None else seed
    name = f"N{N}_f{f:+.3f}_{model}" + ("" if sites_per_bubble == 1.0 else f"_spb{sites_per_bubble:g}") + ".nc"
    path = folder / name
    key = {"cal": cal.sha256, "N": N, "f": f, "model": model, "effects": effect_names(model), "revision": REVISION,
           "samples": cfg.lattice_samples, "seed": seed, "until": cfg.until_fraction, "spb": sites_per_bubble}
    if effect_options(model):  # (only then: the keys of the other models' cached predictions stay)
        key["options"] = effect_options(model)
    if not events:
        key["events"] = False
    if t_end is not None:
        key["t_end"] = t_end
    key = json.dumps(key)
    if path.is_file():
        ds = read_dataset(path)
        if ds.attrs.get("task") == key and ("step_sums" in ds or not events):  # (made before the step sums: again)
            return ds
    pred = predict(cal, bubbles=N, stress=f * sigma_y, until_bubbles=max(1, round(N * cfg.until_fraction)),
                   samples=cfg.lattice_samples, model=model, seed=seed, events=events,
                   sites_per_bubble=sites_per_bubble, t_end=t_end)
    if events:
        pred, tables = pred
        pred = pred.assign(**_event_statistics(tables, "sample", f * sigma_y))
    pred.attrs["task"] = key
    write_dataset(pred, path)
    return pred


def _event_statistics(tables, dim, sigma: float) -> dict:
    """P+ − P−, memory, Q(r), the step density, the step sums (``estimators.step_sums``) and the local-stress
    sums (``estimators.stress_sums``, the imposed stress ``sigma``) of a list of Events (one per sample):
    per-sample values over ``dim`` for P+ − P−, memory and the sums, pooled for Q and the steps."""
    pm = np.array([2 * est.p_plus(ev)[0] - 1 for ev in tables])
    mem = np.array([est.memory(ev, MEMORY_RADIUS)[0] for ev in tables])
    q = [est.quadrupole(ev, window=50) for ev in tables]
    r = q[0][0]
    with warnings.catch_warnings():  # a bin no sample has a pair in stays NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        Q = np.nanmean(np.array([x[1] for x in q]), axis=0)
    steps = est.Events(*(np.concatenate([getattr(ev, a) for ev in tables]) for a in ("time", "x", "y", "alpha", "step")),
                       tables[0].box)
    return {"p_plus_minus": (dim, pm, {"units": "1", "long_name": "P+ - P- of the sample's events"}),
            "memory": (dim, mem, {"units": "1", "long_name": "correlation of sin 2alpha of successive events "
                                                            f"within {MEMORY_RADIUS} sqrt(A) of each other"}),
            "Q": ("r", Q, {"units": "1", "long_name": "quadrupolar correlation Q(r) (mean over samples)"}),
            "r": ("r", r, {"units": "sqrt(A)", "long_name": "pair distance bin centre"}),
            "step_density": ("step_bin", est.step_histogram(steps, STEP_EDGES),
                             {"units": "1", "long_name": "density of the strain steps of events"}),
            "step_sums": ((dim, "step_sum"), np.array([est.step_sums(ev) for ev in tables]),
                          {"units": "1", "long_name": "[n, sum s, sum s^2, sum s of the first half] of the strain "
                           "steps s of the sample's events (estimators.step_sums)"}),
            "stress_sums": ((dim, "stress_sum"), np.array([est.stress_sums(ev.alpha, ev.stress, sigma) for ev in tables]),
                            {"units": "mixed", "long_name": "[n, sum d, sum d^2, sum y, sum y d] of the events with "
                             "a local stress s, d = s - sigma, y = sign(sin 2alpha) (estimators.stress_sums)"})}


def _direct_stats(runs, t_c, sigma: float):
    """Creep strain at t_c per run, and the event statistics of the runs (their T1s up to t_c)."""
    strain = np.array([np.interp(t_c, ds.time.values, ds.strain.values) - float(ds.strain.values[0]) for ds in runs])
    tables = []
    for ds in runs:
        ev = est.from_bubble(ds)
        tables.append(ev.select(ev.time <= t_c))
    return strain, _event_statistics(tables, "direct_sample", sigma)


def _runs_of(direct: dict, N: int, f: float) -> tuple[list, float]:
    """The direct runs of N bubbles at stress f (σ_y), in name order, and t_c: the earliest of their ends."""
    runs = [ds for name, ds in sorted(direct.items()) if name.startswith(f"N{N}_f{f:+.3f}_")]
    return runs, min(float(ds.time.values[-1]) for ds in runs)


def _nan_se(values) -> float:
    """Standard error of the mean of the finite values (NaN below 2)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return float(v.std(ddof=1) / math.sqrt(v.size)) if v.size >= 2 else math.nan


def _mean_se(values) -> tuple[float, float]:
    """Mean and standard error of the mean (ddof 1) of ``values``."""
    v = np.asarray(values, float)
    return v.mean(), v.std(ddof=1) / math.sqrt(v.size)


def _odd_lattice(plus: xr.Dataset, minus: xr.Dataset, t: float) -> np.ndarray:
    """(γ(+σ) − γ(−σ)) / 2 of each lattice sample at time t, from the predictions at +σ and −σ (same seeds)."""
    return (_creep_at(plus, t) - _creep_at(minus, t)) / 2


def verdict(direct: float, direct_err: float, lattice: float, lattice_err: float) -> tuple[float, bool]:
    """The combined standard error, and whether the lattice agrees: |lattice − direct| ≤ max(10 % of
    direct, 2 combined standard errors)."""
    comb = math.hypot(direct_err, lattice_err)
    return comb, abs(lattice - direct) <= max(0.1 * abs(direct), 2 * comb)


def _creep_at(pred: xr.Dataset, t: float) -> np.ndarray:
    """The creep strain γ(t) − γ(0) of each lattice sample of a prediction."""
    return np.array([np.interp(t, pred.time.values, s) - s[0] for s in pred.sample_strain.values])


def _left_out(cfg, left_out: list, N, f, sigma_y, model, folder: Path, t_end: float) -> tuple[list, list]:
    """The prediction of (N, f, model) from each left-out calibration (``calibrate.jackknife``) to the
    full calibration's ``t_end`` (the same times), twice: with the study's lattice seeds and with
    independent ones (their cross product takes the lattice's own noise out of the jackknife,
    ``jackknife.standard_error``)."""
    other = jackknife.repeat_seed(cfg.seed)
    return tuple([_prediction(c, cfg, N, f, sigma_y, model, folder / "jackknife" / f"seed{s}" / f"without-{j:03d}",
                              events=False, seed=s, t_end=t_end) for j, c in enumerate(left_out)]
                 for s in (cfg.seed, other))


def compare(cfg, cal: Calibration, sigma_y: float, direct: dict, folder: Path, log, left_out=()) -> xr.Dataset:
    """The comparison Dataset over (size, stress, model) — see the module docstring. ``left_out``: the
    calibrations without each of its foams (``calibrate.jackknife``), for the models of
    ``cfg.jackknife_models``: their rows carry the calibration's own error too."""
    rows = []
    curves = {}
    for size in cfg.sizes:
        N = size * cfg.bubbles
        for f in cfg.stresses:
            runs, t_c = _runs_of(direct, N, f)
            d_strain, d_stats = _direct_stats(runs, t_c, f * sigma_y)
            disp_d = est.step_dispersion(d_stats["step_sums"][1])
            grid = np.linspace(0, t_c, 100)
            d_curves = np.array([np.interp(grid, ds.time.values, ds.strain.values) - float(ds.strain.values[0])
                                 for ds in runs])
            curves[(N, f, "direct")] = (grid, d_curves.mean(0), d_curves.std(0, ddof=1) / math.sqrt(len(runs)))
            for model in cfg.models:
                pred = _prediction(cal, cfg, N, f, sigma_y, model, folder)
                l_strain = _creep_at(pred, t_c)
                curves[(N, f, model)] = (pred.time.values, pred.creep_strain.values, pred.strain_err.values)
                dm, dse = _mean_se(d_strain)
                lm, lse = _mean_se(l_strain)
                comb, ok = verdict(dm, dse, lm, lse)
                cal_err, total, ok_total = math.nan, math.nan, -1
                if model in cfg.jackknife_models and left_out:
                    cal_err = jackknife.standard_error(*([_creep_at(p, t_c).mean() for p in preds]
                                                         for preds in _left_out(cfg, left_out, N, f, sigma_y, model, folder,
                                                                                float(pred.attrs["t_end"]))))
                    comb_total, ok_total = verdict(dm, dse, lm, math.hypot(lse, cal_err))
                    total, ok_total = (lm - dm) / comb_total, int(ok_total)
                spread = l_strain.std(ddof=1) / d_strain.std(ddof=1)
                disp_l = est.step_dispersion(pred.step_sums.values)
                # the standard error of a ratio of two sample sds (normal samples): each sd to 1/sqrt(2(n-1))
                spread_err = spread * math.hypot(sd_relative_error(len(l_strain)), sd_relative_error(len(d_strain)))
                rows.append({"size": N, "stress": f, "model": model, "t_c": t_c, "direct": dm, "direct_err": dse,
                             "direct_sd": d_strain.std(ddof=1), "direct_runs": len(runs), "lattice": lm,
                             "lattice_err": lse, "lattice_sd": l_strain.std(ddof=1), "ratio": lm / dm,
                             "sigmas": (lm - dm) / comb, "agrees": ok, "calibration_err": cal_err,
                             "sigmas_total": total, "agrees_total": ok_total, "spread_ratio": spread,
                             "spread_ratio_err": spread_err,
                             "spread_ok": abs(spread - 1) <= 0.3,
                             "pm_direct": float(np.mean(d_stats["p_plus_minus"][1])),
                             "pm_direct_err": float(np.std(d_stats["p_plus_minus"][1], ddof=1) / math.sqrt(len(runs))),
                             "pm_lattice": float(np.mean(pred.p_plus_minus.values)),
                             "pm_lattice_err": float(np.std(pred.p_plus_minus.values, ddof=1)
                                                     / math.sqrt(pred.sizes["sample"])),
                             "memory_direct": float(np.nanmean(d_stats["memory"][1])),
                             "memory_direct_err": _nan_se(d_stats["memory"][1]),
                             "memory_lattice": float(np.nanmean(pred.memory.values)),
                             "memory_lattice_err": _nan_se(pred.memory.values),
                             "Q1_direct": float(d_stats["Q"][1][0]), "Q1_lattice": float(pred.Q.values[0]),
                             **{f"steps_{k}_{scale}": disp[k] for scale, disp in (("direct", disp_d), ("lattice", disp_l))
                                for k in ("ratio", "ratio_err", "halves", "halves_err")},
                             "step_density_direct": d_stats["step_density"][1],
                             "step_density_lattice": pred.step_density.values})
            log(f"multiscale: N = {N}, sigma = {f:+.3f} sigma_y: direct {dm:+.4f} +- {dse:.2g}; "
                + ", ".join(f"{r['model']} {r['lattice']:+.4f} ({r['sigmas']:+.1f} s.e.)"
                            for r in rows[-len(cfg.models):]))
    return _dataset(cfg, rows), curves


def _dataset(cfg, rows) -> xr.Dataset:
    sizes = [s * cfg.bubbles for s in cfg.sizes]
    shape = (len(sizes), len(cfg.stresses), len(cfg.models))
    index = {(r["size"], r["stress"], r["model"]): r for r in rows}

    def grid(key, dtype=float):
        a = np.empty(shape, dtype)
        for i, N in enumerate(sizes):
            for j, f in enumerate(cfg.stresses):
                for k, m in enumerate(cfg.models):
                    a[i, j, k] = index[(N, f, m)][key]
        return a

    dims = ("size", "stress", "model")
    spec = {"t_c": ("time", "time of the comparison: the earliest end of the direct runs"),
            "direct": ("1", "creep strain gamma(t_c) - gamma(0), direct bubble-scale runs (mean)"),
            "direct_err": ("1", "its standard error over samples"), "direct_sd": ("1", "sample-to-sample sd"),
            "lattice": ("1", "creep strain at t_c, lattice prediction (mean over lattice samples)"),
            "lattice_err": ("1", "its standard error"), "lattice_sd": ("1", "sample-to-sample sd of the lattice"),
            "ratio": ("1", "lattice / direct"), "sigmas": ("1", "(lattice - direct) / combined standard error"),
            "calibration_err": ("1", "standard error of the lattice's creep strain from the calibration's own "
                                "sampling (delete-one jackknife over its foams; NaN: not computed)"),
            "sigmas_total": ("1", "(lattice - direct) / the standard error combined with calibration_err"),
            "spread_ratio": ("1", "lattice sd / direct sd"),
            "spread_ratio_err": ("1", "its standard error (normal samples: each sd to 1/sqrt(2(n-1)))"),
            "pm_direct": ("1", "P+ - P- of the direct runs' T1s"), "pm_direct_err": ("1", "its standard error"),
            "pm_lattice": ("1", "P+ - P- of the lattice events"), "pm_lattice_err": ("1", "its standard error"),
            "memory_direct": ("1", "memory of successive T1s at one place"),
            "memory_lattice": ("1", "memory of successive events at one site"),
            "memory_direct_err": ("1", "standard error of memory_direct over the runs"),
            "memory_lattice_err": ("1", "standard error of memory_lattice over the lattice samples"),
            "Q1_direct": ("1", "Q(r) in the first distance bin, direct"), "Q1_lattice": ("1", "same, lattice"),
            **{f"steps_{q}_{scale}": ("1", f"{text}, {scale} (estimators.step_dispersion)")
               for q, text in (("ratio", "sd of the sum of a run's strain steps over what independent steps give"),
                               ("ratio_err", "its standard error for independent steps, 1/sqrt(2(runs - 1))"),
                               ("halves", "correlation over runs of the steps of a run's first and second half"),
                               ("halves_err", "its standard error for independent steps, 1/sqrt(runs - 3)"))
               for scale in ("direct", "lattice")}}
    data = {k: (dims, grid(k), {"units": u, "long_name": ln}) for k, (u, ln) in spec.items()}
    data["agrees"] = (dims, grid("agrees", np.int8), {"units": "1", "long_name": "1 if within max(10 %, 2 s.e.)"})
    data["agrees_total"] = (dims, grid("agrees_total", np.int8),
                            {"units": "1", "long_name": "1 if within max(10 %, 2 s.e.) with calibration_err in the "
                             "s.e., 0 if not, -1 not computed"})
    data["spread_ok"] = (dims, grid("spread_ok", np.int8), {"units": "1", "long_name": "1 if spread within 30 %"})
    data["direct_runs"] = (dims, grid("direct_runs", np.int32), {"units": "1", "long_name": "direct samples"})
    sd = np.empty(shape + (len(STEP_EDGES) - 1,))
    sl = np.empty_like(sd)
    for i, N in enumerate(sizes):
        for j, f in enumerate(cfg.stresses):
            for k, m in enumerate(cfg.models):
                sd[i, j, k] = index[(N, f, m)]["step_density_direct"]
                sl[i, j, k] = index[(N, f, m)]["step_density_lattice"]
    data["step_density_direct"] = (dims + ("step_bin",), sd, {"units": "1", "long_name": "density of T1 strain steps"})
    data["step_density_lattice"] = (dims + ("step_bin",), sl, {"units": "1", "long_name": "density of event strain steps"})
    coords = {"size": ("size", sizes, {"long_name": "bubbles at the start"}),
              "stress": ("stress", list(cfg.stresses), {"units": "sigma_y", "long_name": "imposed stress over sigma_y"}),
              "model": ("model", list(cfg.models)),
              "step_bin": ("step_bin", 0.5 * (STEP_EDGES[1:] + STEP_EDGES[:-1]), {"units": "1"})}
    return xr.Dataset(data, coords=coords)


def _calibrated(cal_cfg: CalibrateConfig, folder: Path, client) -> Path:
    """``folder/calibration.nc`` of ``cal_cfg``: made (resumed from its runs) unless the file there is it."""
    path = folder / "calibration.nc"
    if not (path.is_file() and read_dataset(path).attrs.get("calibration_key") == cal_cfg.fitted_key()):
        run_calibration(cal_cfg, folder, client=client, progress=False, quiet=True, command="study multiscale")
    return path


def replica_calibrations(cfg, out: Path, client, log) -> list[tuple[int, Calibration]]:
    """The calibrations of ``cfg.replicate_seeds``: the study's calibration settings with another seed,
    i.e. other foams (``OUT/calibration-seed<S>/``, resumed like the study's own)."""
    cals = []
    for s in cfg.replicate_seeds:
        path = _calibrated(dataclasses.replace(calibration_config(cfg), seed=s), out / f"calibration-seed{s}", client)
        cals.append((s, Calibration.read(path)))
        log(f"multiscale: replica calibration, seed {s}: sigma_y = {cals[-1][1].values['sigma_y']:.4g}")
    return cals


def replication(cfg, ds: xr.Dataset, replicas, sigma_y: float, folder: Path) -> xr.Dataset:
    """Each replica calibration's prediction (models of ``jackknife_models``) of every (size, stress) of
    the comparison ``ds``, at its t_c and stresses (σ in the study's σ_y), against the same direct runs;
    and the replica's departure from the study's own prediction over √(2 s_J² + both sampling errors²):
    two calibrations of the same design on other foams differ by √2 s_J if the jackknife error s_J
    (``calibration_err``) is right. Over (seed, size, stress, model)."""
    models = [m for m in ds.model.values if m in cfg.jackknife_models]
    shape = (len(replicas), ds.sizes["size"], ds.sizes["stress"], len(models))
    out = {k: np.full(shape, np.nan) for k in ("lattice", "lattice_err", "sigmas", "sigmas_total", "departure")}
    agrees, agrees_total = np.zeros(shape, np.int8), np.zeros(shape, np.int8)
    for a, (seed, rcal) in enumerate(replicas):
        for i, N in enumerate(ds["size"].values):
            for j, f in enumerate(ds.stress.values):
                for k, m in enumerate(models):
                    d = ds.sel(size=N, stress=f, model=m)
                    pred = _prediction(rcal, cfg, int(N), float(f), sigma_y, m, folder / f"seed{seed}", events=False)
                    lat = _creep_at(pred, float(d.t_c))
                    lm, lse = _mean_se(lat)
                    dm, dse, cal_err = float(d.direct), float(d.direct_err), float(d.calibration_err)
                    comb, ok = verdict(dm, dse, lm, lse)
                    comb_t, ok_t = verdict(dm, dse, lm, math.hypot(lse, cal_err))
                    spread = math.sqrt(2 * cal_err ** 2 + lse ** 2 + float(d.lattice_err) ** 2)
                    for key, v in (("lattice", lm), ("lattice_err", lse), ("sigmas", (lm - dm) / comb),
                                   ("sigmas_total", (lm - dm) / comb_t), ("departure", (lm - float(d.lattice)) / spread)):
                        out[key][a, i, j, k] = v
                    agrees[a, i, j, k], agrees_total[a, i, j, k] = ok, ok_t
    dims = ("seed", "size", "stress", "model")
    spec = {"lattice": "creep strain at t_c predicted from the replica calibration (mean over lattice samples)",
            "lattice_err": "its standard error", "sigmas": "(lattice - direct) / combined standard error",
            "sigmas_total": "(lattice - direct) / the standard error with the study's calibration_err added",
            "departure": "(replica - the study's prediction) / sqrt(2 calibration_err^2 + both sampling errors^2)"}
    data = {k: (dims, out[k], {"units": "1", "long_name": ln}) for k, ln in spec.items()}
    data["agrees"] = (dims, agrees, {"units": "1", "long_name": "1 if within max(10 %, 2 s.e.) of the direct runs"})
    data["agrees_total"] = (dims, agrees_total, {"units": "1", "long_name": "the same with calibration_err in the s.e."})
    # the spread of all the calibrations' predictions (the study's and the replicas'), its lattice sampling
    # noise taken out, against the jackknife's s_J: 1 if s_J is the calibration's sampling error
    main = ds.sel(model=models)
    allp = np.concatenate([main.lattice.values[None], out["lattice"]])
    noise = np.concatenate([main.lattice_err.values[None], out["lattice_err"]]) ** 2
    sd = np.sqrt(np.clip(allp.var(axis=0, ddof=1) - noise.mean(axis=0), 0.0, None))
    data["calibration_sd"] = (dims[1:], sd, {"units": "1", "long_name": "sd of the creep strain at t_c over the "
                              "study's and the replica calibrations, their lattice sampling noise taken out"})
    data["calibration_sd_ratio"] = (dims[1:], sd / main.calibration_err.values,
                                    {"units": "1", "long_name": "calibration_sd / the jackknife's calibration_err"})
    data["mean_prediction"] = (dims[1:], allp.mean(axis=0), {"units": "1", "long_name": "creep strain at t_c, "
                               "mean of the study's and the replica calibrations' predictions"})
    data["mean_prediction_err"] = (dims[1:], allp.std(axis=0, ddof=1) / math.sqrt(len(allp)),
                                   {"units": "1", "long_name": "its standard error over the calibrations"})
    data["sigma_y"] = (("seed",), [r.values["sigma_y"] for _, r in replicas],
                       {"units": "T/sqrt(A)", "long_name": "the replica calibration's yield stress"})
    coords = {"seed": ("seed", [s for s, _ in replicas]), "size": ds["size"], "stress": ds.stress,
              "model": ("model", models)}
    return xr.Dataset(data, coords=coords)


def replication_markdown(rep: xr.Dataset, ds: xr.Dataset) -> str:
    """The replica rows beside the study's own prediction and the direct runs; a markdown table."""
    lines = ["| seed | bubbles | σ/σ_y | model | direct | study's calibration | replica | replica/direct | s.e. apart | "
             "with calibration s.e. | agrees with it | replica − study, in √2 s_J |",
             "| ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: |"]
    for seed in rep.seed.values:
        for N in rep["size"].values:
            for f in rep.stress.values:
                for m in rep.model.values:
                    r, d = rep.sel(seed=seed, size=N, stress=f, model=m), ds.sel(size=N, stress=f, model=m)
                    lines.append(f"| {seed} | {N} | {f:+.3g} | {m} | {float(d.direct):+.4f} ± {float(d.direct_err):.4f} | "
                                 f"{float(d.lattice):+.4f} | {float(r.lattice):+.4f} ± {float(r.lattice_err):.4f} | "
                                 f"{float(r.lattice) / float(d.direct):.3f} | {float(r.sigmas):+.1f} | "
                                 f"{float(r.sigmas_total):+.1f} | {'yes' if int(r.agrees_total) else 'no'} | "
                                 f"{float(r.departure):+.1f} |")
    lines += ["", f"Over the {rep.sizes['seed'] + 1} calibrations (the study's and {rep.sizes['seed']} more): the sd of "
              "their predictions, lattice sampling noise taken out, against the jackknife's s_J.", "",
              "| bubbles | σ/σ_y | model | s_J | sd over the calibrations | sd / s_J |", "| ---: | ---: | --- | ---: | ---: | ---: |"]
    for N in rep["size"].values:
        for f in rep.stress.values:
            for m in rep.model.values:
                r, d = rep.sel(size=N, stress=f, model=m), ds.sel(size=N, stress=f, model=m)
                lines.append(f"| {N} | {f:+.3g} | {m} | {float(d.calibration_err):.4f} | {float(r.calibration_sd):.4f} | "
                             f"{float(r.calibration_sd_ratio):.2f} |")
    return "\n".join(lines)


EARLY_WINDOWS = (0.0, 0.2, 0.4, 0.7)  # 1/(κT): the age windows of :func:`early_times` (the last runs to t_c)


def early_times(cfg, cal_ds: xr.Dataset, direct: dict) -> str:
    """The start of the runs, per size and the largest |σ| ≤ 0.25 σ_y of each sign: the direct foams' T1s
    per bubble by the end of each age window against the lattice's expected events (the calibrated rate
    law, ``lattice.ageing``), and P+ − P− of the direct T1s in the window (mean ± s.e. over runs). A
    markdown table."""
    law = AgeingLaw.from_calibration(cal_ds, "the calibration")
    lines = ["| bubbles | σ/σ_y | ages | T1s per bubble by its end, direct | lattice | P+ − P−, direct |",
             "| ---: | ---: | --- | ---: | ---: | ---: |"]
    inside = [f for f in cfg.stresses if abs(f) <= 0.25]
    picks = sorted({max((f for f in inside if f < 0), key=abs, default=None),
                    max((f for f in inside if f > 0), key=abs, default=None)} - {None})
    for size in cfg.sizes:
        N = size * cfg.bubbles
        for f in picks:
            runs, t_c = _runs_of(direct, N, f)
            edges = [t for t in EARLY_WINDOWS if t < t_c] + [t_c]
            events = [est.from_bubble(ds) for ds in runs]
            for lo, hi in zip(edges[:-1], edges[1:]):
                count = np.mean([(ev.time < hi).sum() for ev in events]) / N
                window = [ev.select((ev.time >= lo) & (ev.time < hi)) for ev in events]
                pm = [2 * est.p_plus(w)[0] - 1 for w in window if len(w)]
                pm_se = np.std(pm, ddof=1) / math.sqrt(len(pm)) if len(pm) > 1 else math.nan
                lines.append(f"| {N} | {f:+.3g} | {lo:.2g}–{hi:.3g} | {count:.3f} | {law.events_by(N, hi) / N:.3f} | "
                             f"{np.mean(pm):+.3f} ± {pm_se:.3f} |")
    return "\n".join(lines)


def ageing_markdown(cal_ds: xr.Dataset) -> str:
    """The calibration's ageing laws per age bin (``calibrate.ageing.age_table``) and the combinations a
    self-similar coarsening keeps constant: G √⟨A⟩, ⟨λ⟩/√⟨A⟩, r ⟨A⟩ (r: T1s per bubble per unit time)."""
    d = cal_ds
    lines = ["| age (1/(κT)) | ⟨A⟩ | T1s per bubble per time r | G | ⟨λ⟩ | χ | G √⟨A⟩ | ⟨λ⟩/√⟨A⟩ | r ⟨A⟩ |",
             "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for i, t in enumerate(d.age.values):
        a, r, g, lam, chi = (float(d[f"age_{n}"][i]) for n in ("mean_area", "t1_rate_per_bubble", "G", "lambda_mean",
                                                             "chi"))
        e = {n: float(d[f"age_{n}_err"][i]) for n in ("mean_area", "t1_rate_per_bubble", "G", "lambda_mean", "chi")}
        lines.append(f"| {t:.3f} | {a:.4f} ± {e['mean_area']:.4f} | {r:.3f} ± {e['t1_rate_per_bubble']:.3f} | "
                     f"{g:.4f} ± {e['G']:.4f} | {lam:.3f} ± {e['lambda_mean']:.3f} | {chi:.2f} ± {e['chi']:.2f} | "
                     f"{g * math.sqrt(a):.4f} | {lam / math.sqrt(a):.3f} | {r * a:.3f} |")
    return "\n".join(lines)


def _pairs(direct: dict, N: int, f: float) -> tuple[list, float]:
    """The direct runs of N bubbles at +f and −f σ_y on the same foams, [(run at +f, run at −f)] in sample
    order, and the earliest end of them all."""
    pair = {sgn: {int(ds.attrs.get("sample", 0)): ds for name, ds in direct.items()
                  if name.startswith(f"N{N}_f{sgn * f:+.3f}_")} for sgn in (1, -1)}
    pairs = [(pair[1][j], pair[-1][j]) for j in sorted(set(pair[1]) & set(pair[-1]))]
    return pairs, min(float(ds.time.values[-1]) for sgn in (1, -1) for ds in pair[sgn].values())


def _odd_direct(pairs, t: float) -> np.ndarray:
    """(γ(+σ) − γ(−σ)) / 2 of each foam's pair of runs at time t (creep strains from each run's start)."""
    def at(ds):
        return np.interp(t, ds.time.values, ds.strain.values) - float(ds.strain.values[0])

    return np.array([(at(p) - at(m)) / 2 for p, m in pairs])


EARLY_TIMES = (0.2, 0.3, 0.5, 0.8)  # 1/(κT): the times of :func:`early_odd`


def early_odd(cfg, cal, sigma_y, direct: dict, folder: Path) -> str:
    """The odd creep response (:func:`odd_part`) at the times :data:`EARLY_TIMES` before t_c and at t_c,
    per size and |σ| ≤ 0.25 σ_y: the direct foams' (mean ± s.e. of the paired halves) and, for the models
    of ``cfg.jackknife_models`` (all models without them), lattice/direct and how many combined standard
    errors (direct and lattice sampling) apart. A markdown table."""
    models = list(cfg.jackknife_models) or list(cfg.models)
    lines = ["| bubbles | σ/σ_y | t | direct odd creep | " + " | ".join(f"{m}: lattice/direct (s.e. apart)" for m in models)
             + " |", "| ---: | ---: | ---: | ---: |" + " ---: |" * len(models)]
    for size in cfg.sizes:
        N = size * cfg.bubbles
        for f in sorted(x for x in cfg.stresses if 0 < x <= 0.25 and -x in cfg.stresses):
            pairs, t_c = _pairs(direct, N, f)
            preds = {m: [_prediction(cal, cfg, N, sgn * f, sigma_y, m, folder) for sgn in (1, -1)] for m in models}
            for t in [x for x in EARLY_TIMES if x < t_c] + [t_c]:
                d = _odd_direct(pairs, t)
                dm, dse = _mean_se(d)
                cells = []
                for m in models:
                    lat = _odd_lattice(*preds[m], t)
                    lm, lse = _mean_se(lat)
                    cells.append(f"{lm / dm:.2f} ({(lm - dm) / math.hypot(dse, lse):+.1f})")
                lines.append(f"| {N} | ±{f:.3g} | {t:.3g} | {dm:+.4f} ± {dse:.4f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def odd_part(cfg, cal, sigma_y, direct: dict, folder: Path, left_out=()) -> str:
    """The creep response, odd in σ: (γ(+σ) − γ(−σ)) / 2 per sample, at the earliest end of the direct
    runs at ±σ. The direct runs use the same foams at every stress and the lattice the same seeds, so the
    part of each sample's strain that does not change sign with σ (a foam's own drift at rest, the
    lattice's unbiased noise) cancels; the standard errors are those of the paired differences. For the
    models of ``cfg.jackknife_models``, also the calibration's own error (``left_out``, as in
    :func:`compare`). A markdown table (size, |σ|, model)."""
    lines = ["| bubbles | σ/σ_y | model | t | direct odd creep | lattice odd creep | lattice/direct | s.e. apart "
             "| agrees | calibration s.e. | s.e. apart with it | agrees with it |",
             "| ---: | ---: | --- | ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: | --- |"]
    for size in cfg.sizes:
        N = size * cfg.bubbles
        for f in sorted(x for x in cfg.stresses if x > 0 and -x in cfg.stresses):
            pairs, t = _pairs(direct, N, f)
            d = _odd_direct(pairs, t)
            dm, dse = _mean_se(d)
            for model in cfg.models:
                pp, pm = (_prediction(cal, cfg, N, sgn * f, sigma_y, model, folder) for sgn in (1, -1))
                lat = _odd_lattice(pp, pm, t)
                lm, lse = _mean_se(lat)
                comb, ok = verdict(dm, dse, lm, lse)
                extra = "— | — | —"
                if model in cfg.jackknife_models and left_out:
                    plus, minus = (_left_out(cfg, left_out, N, sgn * f, sigma_y, model, folder, float(q.attrs["t_end"]))
                                   for sgn, q in ((1, pp), (-1, pm)))
                    cal_err = jackknife.standard_error(*([(_creep_at(a, t).mean() - _creep_at(b, t).mean()) / 2
                                                          for a, b in zip(p, q)] for p, q in zip(plus, minus)))
                    comb_total, ok_total = verdict(dm, dse, lm, math.hypot(lse, cal_err))
                    extra = f"{cal_err:.4f} | {(lm - dm) / comb_total:+.1f} | {'yes' if ok_total else 'no'}"
                lines.append(f"| {N} | ±{f:.3g} | {model} | {t:.3g} | {dm:+.4f} ± {dse:.4f} | {lm:+.4f} ± {lse:.4f} | "
                             f"{lm / dm:.3f} | {(lm - dm) / comb:+.1f} | {'yes' if ok else 'no'} | {extra} |")
    return "\n".join(lines)


def own_foams(cfg, cal, sigma_y, runs_dir: Path, folder: Path) -> str:
    """The lattice against the very foams it was calibrated on (the calibration's own creep runs, at the
    stresses it shares with the predictions): no sampling of other foams between the two, so what is
    left is the model's. Per stress, then odd in σ (paired over the foams), at the earliest end of the
    runs compared. A markdown table."""
    runs = {}
    for path in sorted(Path(runs_dir).glob("sample*_stress*.nc")):
        ds = read_dataset(path)
        runs.setdefault(round(float(ds.attrs["stress_fraction"]), 6), {})[int(path.name[6:9])] = ds
    lines = ["| σ/σ_y | model | t | calibration foams | lattice | lattice/foams | s.e. apart | agrees |",
             "| ---: | --- | ---: | ---: | ---: | ---: | ---: | --- |"]
    N = cfg.bubbles

    def at(ds, t):
        return np.interp(t, ds.time.values, ds.strain.values) - float(ds.strain.values[0])

    shared = [f for f in cfg.stresses if round(f, 6) in runs]
    cases = [((f,), f"{f:+.3g}") for f in shared] + [((f, -f), f"±{f:.3g} (odd)") for f in shared
                                                      if f > 0 and -f in shared]
    for fs, label in cases:
        foams = sorted(set.intersection(*(set(runs[round(f, 6)]) for f in fs)))
        t = min(float(runs[round(f, 6)][j].time.values[-1]) for f in fs for j in foams)
        per = [[at(runs[round(f, 6)][j], t) for j in foams] for f in fs]
        d = np.array(per[0]) if len(fs) == 1 else (np.array(per[0]) - np.array(per[1])) / 2
        dm, dse = _mean_se(d)
        for model in cfg.models:
            preds = [_prediction(cal, cfg, N, f, sigma_y, model, folder) for f in fs]
            lat = _creep_at(preds[0], t) if len(fs) == 1 else _odd_lattice(*preds, t)
            lm, lse = _mean_se(lat)
            comb, ok = verdict(dm, dse, lm, lse)
            lines.append(f"| {label} | {model} | {t:.3g} | {dm:+.4f} ± {dse:.4f} | {lm:+.4f} ± {lse:.4f} | "
                         f"{lm / dm:.3f} | {(lm - dm) / comb:+.1f} | {'yes' if ok else 'no'} |")
    return "\n".join(lines)


def resolution(cfg, cal, sigma_y, direct: dict, folder: Path) -> str:
    """The prediction against the lattice's resolution (sites per bubble) at the largest size and the
    largest stress within 0.25 σ_y, at the comparison time t_c, each model: a markdown table."""
    N = max(cfg.sizes) * cfg.bubbles
    f = max((x for x in cfg.stresses if abs(x) <= 0.25), key=abs, default=cfg.stresses[0])
    _, t_c = _runs_of(direct, N, f)
    lines = [f"Creep strain at t_c = {t_c:.4g} of {N} bubbles at {f:+.3g} σ_y against the lattice's resolution "
             f"({cfg.lattice_samples} lattice samples each):", "",
             "| model | sites per bubble | lattice creep strain |", "| --- | ---: | ---: |"]
    for model in cfg.models:
        for spb in cfg.resolutions:
            pred = _prediction(cal, cfg, N, f, sigma_y, model, folder, sites_per_bubble=spb)
            m, se = _mean_se(_creep_at(pred, t_c))
            lines.append(f"| {model} | {spb:g} | {m:+.4f} ± {se:.4f} |")
    return "\n".join(lines)


def local_stress(cfg, cal, cal_ds: xr.Dataset, sigma_y: float, direct: dict, folder: Path) -> str:
    """How the orientation answers to the stress at both scales (``estimators.stress_response``): the
    spread of the local stress s − σ at the events, the susceptibility to it and to the imposed σ; the
    bubble scale's s is the stress the ring of neighbours of a T1's four bubbles carries (the calibration's
    runs and the direct runs that recorded it), the lattice's the stress its rule read. A markdown table."""
    lines = ["| scale | bubbles | runs | events | sd(s − σ)/σ_y | χ to s − σ (√A/T) | χ to σ (√A/T) |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]

    def row(name, N, sums, sig):
        sums = np.asarray(sums, float).reshape(-1, 5)
        if not sums[:, 0].sum():
            return
        r = est.stress_response(sums, sig, seed=cfg.seed)

        def pm(k, scale=1.0, digits=2):
            v, e = r[k] / scale, r[f"{k}_err"] / scale
            return "—" if not math.isfinite(v) else f"{v:.{digits}f}" + (f" ± {e:.{digits}f}" if e > 0 else "")

        lines.append(f"| {name} | {N} | {len(sums)} | {int(sums[:, 0].sum())} | {pm('local_sd', sigma_y, 3)} | "
                     f"{pm('chi_local')} | {pm('chi_global')} |")

    if "t1_stress_ring" in cal_ds:
        run = cal_ds.t1_run.values
        sums = [est.stress_sums(cal_ds.alpha.values[run == k], cal_ds.t1_stress_ring.values[run == k], sig)
                for k, sig in enumerate(cal_ds.run_stress.values)]
        row("bubble (calibration runs)", cfg.bubbles, sums, cal_ds.run_stress.values)
        shape = rule_shape(cal_ds, cal, sigma_y) + "\n\n" + bias_shapes(cal_ds, sigma_y)
    for size in cfg.sizes:
        N = size * cfg.bubbles
        sums, sig = [], []
        for f in cfg.stresses:
            for name, ds in sorted(direct.items()):
                if name.startswith(f"N{N}_f{f:+.3f}_") and "t1_stress_ring" in ds:
                    ev = est.from_bubble(ds)
                    sums.append(est.stress_sums(ev.alpha, ev.stress, f * sigma_y))
                    sig.append(f * sigma_y)
        row("bubble (direct runs)", N, sums, sig)
        for model in cfg.models:
            preds = [(_prediction(cal, cfg, N, f, sigma_y, model, folder), f) for f in cfg.stresses]
            row(f"lattice `{model}`", N, np.concatenate([p.stress_sums.values for p, _ in preds]),
                np.concatenate([np.full(p.sizes["sample"], f * sigma_y) for p, f in preds]))
    return "\n".join(lines) + ("\n\n" + shape if "t1_stress_ring" in cal_ds else "")


def rule_shape(cal_ds: xr.Dataset, cal, sigma_y: float, bins: int = 8) -> str:
    """P+ − P− of the calibration's T1s in bins (equal counts) of the ring stress s they answered to,
    beside the lattice's rule at the bin's mean s (``contract.p_plus_minus``, the calibrated χ and law,
    s1 = 0): a markdown table."""
    s_ring, y = cal_ds.t1_stress_ring.values, np.sign(np.sin(2 * cal_ds.alpha.values))
    ok = np.isfinite(s_ring)
    s_ring, y = s_ring[ok], y[ok]
    law, chi = cal.values.get("alpha_law", "two_state"), cal.values["chi"]
    edges = np.quantile(s_ring, np.linspace(0, 1, bins + 1))
    lines = ["| s/σ_y (bin) | T1s | mean s/σ_y | P+ − P− | the rule at the mean s | apart (s.e.) |",
             "| --- | ---: | ---: | ---: | ---: | ---: |"]
    for k, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        m = (s_ring >= a) & ((s_ring < b) if k < bins - 1 else (s_ring <= b))
        pm, se = y[m].mean(), math.sqrt(max(1 - y[m].mean() ** 2, 1e-12) / m.sum())
        rule = p_plus_minus(law, chi_coefficient(law, chi), 0.0, float(s_ring[m].mean()))
        lines.append(f"| {a / sigma_y:+.2f} to {b / sigma_y:+.2f} | {int(m.sum())} | {s_ring[m].mean() / sigma_y:+.3f} | "
                     f"{pm:+.3f} ± {se:.3f} | {rule:+.3f} | {(pm - rule) / se:+.1f} |")
    return "\n".join(lines)


def bias_shapes(cal_ds: xr.Dataset, sigma_y: float) -> str:
    """The linear two-state rule against a saturating one (tanh, the same slope at zero), each fitted by
    maximum likelihood to the calibration's T1s (``estimators.bias_shape``) against the imposed stress of
    their run and against the ring stress: a markdown table with what each says at 0.25 and 0.4 σ_y."""
    alpha = cal_ds.alpha.values
    stresses = {"imposed σ": cal_ds.run_stress.values[cal_ds.t1_run.values.astype(int)],
                "ring s": cal_ds.t1_stress_ring.values}
    lines = ["| stress | shape | χ (√A/T) | log-likelihood − the linear's | P+ − P− at 0.25 σ_y | at 0.4 σ_y |",
             "| --- | --- | ---: | ---: | ---: | ---: |"]
    for name, stress in stresses.items():
        fits = est.bias_shape(alpha, stress)
        for shape, r in fits.items():
            at = [float(est.bias_curve(shape, r["chi"] * f * sigma_y)) for f in (0.25, 0.4)]
            lines.append(f"| {name} | {shape} | {r['chi']:.2f} ± {r['chi_err']:.2f} | "
                         f"{r['loglik'] - fits['linear']['loglik']:+.2f} | {at[0]:+.3f} | {at[1]:+.3f} |")
    return "\n".join(lines)


def figure(cfg, curves, sigma_y, path):
    """J(t) = (γ(t) − γ(0))/σ of both scales with bands of one standard error: a panel per lattice model
    (rows) and size (columns), the direct runs (solid) beside that model (dashed), one colour per stress."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows, cols = len(cfg.models), len(cfg.sizes)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False, sharex="col",
                             sharey="col")
    cmap = plt.get_cmap("viridis")
    for i, model in enumerate(cfg.models):
        for ax, size in zip(axes[i], cfg.sizes):
            N = size * cfg.bubbles
            for j, f in enumerate(cfg.stresses):
                col = cmap(j / max(1, len(cfg.stresses) - 1))
                s = f * sigma_y
                for key, style, alpha in (("direct", "-", 0.3), (model, "--", 0.2)):
                    t, m, e = curves[(N, f, key)]
                    ax.fill_between(t, (m - e) / s, (m + e) / s, color=col, alpha=alpha, lw=0)
                    ax.plot(t, m / s, style, color=col, lw=1.3 if key == "direct" else 1.0,
                            label=f"{f:+.3g} σ_y" if key == "direct" else None)
            ax.set_title(f"{N} bubbles: direct (solid) and {model} (dashed)", fontsize=8)
            if i == rows - 1:
                ax.set_xlabel(r"time [$1/(\kappa T)$]")
        axes[i][0].set_ylabel(r"$(\gamma(t)-\gamma(0))/\sigma$ [$\sqrt{A}/T$]")
    axes[0][0].legend(fontsize=6)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def _rows(ds: xr.Dataset, columns: list[str], cells) -> str:
    """A markdown table with a row per (size, stress, model): bubbles, σ/σ_y, model, then ``cells(d)``."""
    lines = ["| bubbles | σ/σ_y | model | " + " | ".join(columns) + " |",
             "| ---: | ---: | --- | " + " | ".join("---:" for _ in columns) + " |"]
    for N in ds["size"].values:
        for f in ds.stress.values:
            for m in ds.model.values:
                lines.append(f"| {N} | {f:+.3g} | {m} | " + " | ".join(cells(ds.sel(size=N, stress=f, model=m))) + " |")
    return "\n".join(lines)


def table(ds: xr.Dataset) -> str:
    """The comparison: creep strain at t_c of both scales, how far apart, spread, P+ − P−."""
    def total(d):
        if int(d.agrees_total) < 0:
            return ["—", "—", "—"]
        return [f"{float(d.calibration_err):.4f}", f"{float(d.sigmas_total):+.1f}", "yes" if int(d.agrees_total) else "no"]

    return _rows(ds, ["direct creep strain", "lattice", "lattice/direct", "s.e. apart", "agrees", "calibration s.e.",
                      "s.e. apart with it", "agrees with it", "spread ratio", "P+−P− direct", "P+−P− lattice"], lambda d: [
        f"{float(d.direct):+.4f} ± {float(d.direct_err):.4f}", f"{float(d.lattice):+.4f} ± {float(d.lattice_err):.4f}",
        f"{float(d.ratio):.3f}", f"{float(d.sigmas):+.1f}", "yes" if int(d.agrees) else "no", *total(d),
        f"{float(d.spread_ratio):.2f} ± {float(d.spread_ratio_err):.2f}",
        f"{float(d.pm_direct):+.3f} ± {float(d.pm_direct_err):.3f}", f"{float(d.pm_lattice):+.3f} ± {float(d.pm_lattice_err):.3f}"])


def step_moments(density) -> tuple[float, float]:
    """Mean and sd of a strain-step density over :data:`STEP_EDGES` (events outside the range not counted)."""
    x, w = 0.5 * (STEP_EDGES[1:] + STEP_EDGES[:-1]), np.asarray(density, float) * np.diff(STEP_EDGES)
    if not np.nansum(w) > 0:
        return math.nan, math.nan
    m = float(np.nansum(w * x) / np.nansum(w))
    return m, float(np.sqrt(np.nansum(w * (x - m) ** 2) / np.nansum(w)))


def events_table(ds: xr.Dataset) -> str:
    """The events of both scales through the one estimator set (``mesofoam.estimators``): memory of
    successive events at one place, Q(r) nearest bin, strain steps (mean and sd, per unit strain), and how a run's
    steps add up (``estimators.step_dispersion``: the sd of their sum over what independent steps give; the
    correlation of its halves)."""
    def cells(d):
        (md, sd), (ml, sl) = step_moments(d.step_density_direct.values), step_moments(d.step_density_lattice.values)
        return [f"{float(d.memory_direct):+.3f}", f"{float(d.memory_lattice):+.3f}", f"{float(d.Q1_direct):+.3f}",
                f"{float(d.Q1_lattice):+.3f}", f"{md:+.2e}", f"{ml:+.2e}", f"{sd:.2e}", f"{sl:.2e}",
                *(pm(d, q, k, fmt) for q, fmt in (("ratio", "{:.2f}"), ("halves", "{:+.2f}"))
                  for k in ("direct", "lattice"))]

    def pm(d, q, scale, fmt):  # "value ± error" of steps_{q}_{scale}; "—" in a Dataset made before them
        if f"steps_{q}_{scale}" not in d:
            return "—"
        return f"{fmt.format(float(d[f'steps_{q}_{scale}']))} ± {float(d[f'steps_{q}_err_{scale}']):.2f}"

    return _rows(ds, ["memory direct", "memory lattice", "Q(r₁) direct", "Q(r₁) lattice", "step mean direct",
                      "step mean lattice", "step sd direct", "step sd lattice", "steps' sum / independent, direct",
                      "steps' sum / independent, lattice", "halves' correlation, direct",
                      "halves' correlation, lattice"], cells)


def budget_markdown(runs, samples, c: float) -> str:
    """The strain budget per stress (``calibrate.budget``, with the calibration's dipole strength ``c``)."""
    tab = budget_table(runs, samples, c)
    parts = PARTS + DIPOLE_PARTS
    lines = ["| σ (T/√A) | runs | T1s per run | " + " | ".join(parts) + " |",
             "| ---: | ---: | ---: | " + " | ".join("---:" for _ in parts) + " |"]
    for s, e in tab.items():
        lines.append(f"| {s:+.4f} | {e['runs']} | {e['t1s']:.0f} | "
                     + " | ".join(f"{e[p]:+.4f} ± {e[p + '_err']:.4f}" for p in parts) + " |")
    return "\n".join(lines)


def run_study(cfg, out, *, client=None, log=print, scene_text: str = "") -> xr.Dataset:
    """The whole study into ``out`` (resumed from what is there); returns the comparison Dataset."""
    out = Path(out)
    with lock(out):
        return _run_study(cfg, out, client, log, scene_text)


def _run_study(cfg, out, client, log, scene_text):
    t0 = time.perf_counter()
    with parallel.client(cfg.workers, "", given=client) as cl:
        cal_cfg = calibration_config(cfg)
        cal_path = _calibrated(cal_cfg, out / "calibration", cl)
        cal, cal_ds = Calibration.read(cal_path), read_dataset(cal_path)
        sigma_y = cal.values["sigma_y"]
        c_plastic = float(cal_ds.c_plastic)
        log(f"multiscale: calibration on {cfg.samples} x {cfg.bubbles} bubbles: sigma_y = {sigma_y:.4g}, "
            f"c_plastic = {c_plastic:.4g} [{time.perf_counter() - t0:.0f} s]")
        direct = run_direct(direct_specs(cfg, sigma_y), out / "direct", cl, log)
        replicas = replica_calibrations(cfg, out, cl, log)
    left_out = []
    if cfg.jackknife_models:
        paths = jackknife.left_out_calibrations(calibration_runs_dir(out / "calibration", cal_cfg),
                                                out / "calibration" / "jackknife", key=cal_cfg.fitted_key(),
                                                n_boot=cal_cfg.n_boot, seed=cal_cfg.seed, log=log,
                                                age_bins=cal_cfg.age_bins)
        left_out = [Calibration.read(p) for p in paths]
        log(f"multiscale: {len(left_out)} calibrations with one foam left out [{time.perf_counter() - t0:.0f} s]")
    ds, curves = compare(cfg, cal, sigma_y, direct, out / "predict", log, left_out)
    rep_text = ""
    if replicas:
        rep = replication(cfg, ds, replicas, sigma_y, out / "predict" / "replica")
        write_dataset(rep, out / "replication.nc")
        rep_text = "\n\n## Independent calibrations\n\n" + replication_markdown(rep, ds)
    ds.attrs.update(provenance(scene=scene_text, calibration_file=str(cal_path), calibration_sha256=cal.sha256,
                               sigma_y=sigma_y, settings=json.dumps(dataclasses.asdict(cfg), default=str),
                               wall_time_s=round(time.perf_counter() - t0, 1)))
    write_dataset(ds, out / "multiscale.nc")
    figure(cfg, curves, sigma_y, out / "figures" / "compliance.png")
    text = ("# Multiscale validation\n\n" + table(ds) + "\n\n## The creep response, odd in σ\n\n"
            + odd_part(cfg, cal, sigma_y, direct, out / "predict", left_out)
            + "\n\n## The lattice against its own calibration foams\n\n"
            + own_foams(cfg, cal, sigma_y, calibration_runs_dir(out / "calibration", cal_cfg), out / "predict") + "\n\n## Events, one estimator for both scales\n\n"
            + events_table(ds) + "\n\n## Resolution of the lattice\n\n"
            + resolution(cfg, cal, sigma_y, direct, out / "predict") + "\n\n## The local stress at the events\n\n"
            + local_stress(cfg, cal, cal_ds, sigma_y, direct, out / "predict")
            + "\n\n## The calibration's ageing laws\n\n"
            + ageing_markdown(cal_ds) + "\n\n## Early times\n\n"
            + early_times(cfg, cal_ds, direct) + "\n\nThe odd creep response at early times:\n\n"
            + early_odd(cfg, cal, sigma_y, direct, out / "predict")
            + rep_text + "\n\n## Where the direct runs' creep comes from\n")
    for size in cfg.sizes:
        runs = [ds_ for name, ds_ in sorted(direct.items()) if name.startswith(f"N{size * cfg.bubbles}_")]
        text += (f"\n{size * cfg.bubbles} bubbles:\n\n"
                 + budget_markdown(runs, [int(r.attrs.get("sample", 0)) for r in runs], c_plastic) + "\n")
    write_text(out / "multiscale.md", text)
    return ds
