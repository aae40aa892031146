"""An ensemble of creep samples on Dask distributed: strain ramps (G, σ_y), then creep at fractions of σ_y.

Sample i is the foam ``voronoi_foam(bubbles, SeedSequence(seed).spawn(samples)[i])`` (relaxed); its
strain ramp and all its creep runs start from that same foam, and nothing else is random, so results do
not depend on the number of workers or the order tasks finish in. Stresses are fractions of the
ensemble's mean σ_y (one stress scale for all samples, so the T1s fall on a few stress levels).

A ``LocalCluster`` of ``workers`` single-threaded processes by default, a scheduler address, or a client
given by the caller (``mesofoam.core.parallel``: also ``SerialClient``, everything in this process). Each
finished creep run is written to ``runs_dir`` (if given) and found there again on a re-run (resume).
Task functions are parameters: ``shear_fn(spec) -> {"G", "sigma_y", "sigma_y_err"}`` and
``creep_fn(spec) -> creep Dataset`` (``mesofoam.calibrate.creep.creep_dataset``), so the orchestration can be
tested with stand-ins.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ..core import parallel
from ..core.io import read_dataset, write_dataset
from .calibration import pool_runs
from .config import CalibrateConfig
from .creep import creep, creep_dataset
from .effects import DEFAULT, build_effects
from .foam.generate import voronoi_foam
from .foam.relax import relax
from .shear import strain_ramp


def sample_seeds(cfg: CalibrateConfig):
    """One SeedSequence per sample, spawned from SeedSequence(cfg.seed)."""
    return np.random.SeedSequence(cfg.seed).spawn(cfg.samples)


def make_foam(spec: dict):
    """The relaxed starting foam of a sample (deterministic in ``spec['seed']``, a SeedSequence)."""
    foam = voronoi_foam(spec["bubbles"], spec["seed"], areas=spec["areas"], polydispersity=spec["polydispersity"])
    relax(foam, "strain", lc=spec["lc"], tol=1e-11)
    return foam


def shear_task(spec: dict) -> dict:
    """Strain ramp of the sample's foam: G and σ_y (T/sqrt(A))."""
    res = strain_ramp(make_foam(spec), spec["ramp_strain"], spec["ramp_step"], lc=spec["lc"])
    return {"G": res.G, "sigma_y": res.sigma_y, "sigma_y_err": res.sigma_y_err}


class CreepTask:
    """``CreepTask(names, options)(spec) -> creep Dataset``: one run with the named effects and their
    options (``effects.parse_options``: ((name, Options), ...); picklable for Dask).

    ``spec`` is a sample spec (bubbles, seed, areas, polydispersity, lc, t2_area, until_bubbles, sigma,
    sample, fraction); the foam is :func:`make_foam`'s. Every run gets new effects (they hold its
    state); their attrs and data variables are in the Dataset (``mesofoam.calibrate.creep.creep_dataset``).
    """

    def __init__(self, names=DEFAULT, options=()):
        self.names = tuple(names)
        self.options = tuple(options)
        build_effects(list(self.names), self.options)  # checked now, not in a worker

    def __call__(self, spec: dict):
        return self.on(make_foam(spec), spec)

    def on(self, foam, spec: dict):
        """The run of ``spec`` from the relaxed ``foam`` (edited in place): its creep Dataset."""
        t0 = time.perf_counter()
        run = creep(foam, float(spec["sigma"]), spec["until_bubbles"], lc=spec["lc"],
                    a_min=spec["t2_area"], effects=build_effects(list(self.names), self.options))
        return creep_dataset(run, sample=spec.get("sample", 0), stress_fraction=spec.get("fraction", 0.0),
                             wall_time=time.perf_counter() - t0, effects=", ".join(self.names))


def _specs(cfg: CalibrateConfig):
    base = {k: getattr(cfg, k) for k in ("bubbles", "areas", "polydispersity", "lc", "t2_area", "ramp_strain",
                                         "ramp_step", "until_bubbles")}
    return [{**base, "sample": i, "seed": s} for i, s in enumerate(sample_seeds(cfg))]


def spec_key(spec) -> str:
    """A stable text of everything that determines a task's result (seeds as their entropy and key)."""
    def plain(v):
        if isinstance(v, np.random.SeedSequence):
            return {"entropy": str(v.entropy), "spawn_key": list(v.spawn_key)}
        if isinstance(v, (np.floating, np.integer)):
            return v.item()
        return v

    return json.dumps({k: plain(v) for k, v in sorted(spec.items())}, sort_keys=True, default=str)


def _save_ramps(runs_dir, ramps, specs):
    import xarray as xr

    ds = xr.Dataset({k: ("foam", np.array([r[k] for r in ramps], float), {"units": "T/sqrt(A)"})
                     for k in ("G", "sigma_y", "sigma_y_err")},
                    attrs={"task_specs": "\n".join(spec_key(sp) for sp in specs)})
    write_dataset(ds, runs_dir / "ramps.nc")


def _load_ramps(runs_dir, cfg, specs):
    if runs_dir is None or not (runs_dir / "ramps.nc").is_file():
        return None
    ds = read_dataset(runs_dir / "ramps.nc")
    if ds.sizes["foam"] != cfg.samples or ds.attrs.get("task_specs") != "\n".join(spec_key(sp) for sp in specs):
        return None  # made for another configuration: redo
    return [{k: float(ds[k][i]) for k in ("G", "sigma_y", "sigma_y_err")} for i in range(cfg.samples)]


def run_ensemble(cfg: CalibrateConfig, *, client=None, address: str | None = None, shear_fn=shear_task,
                 creep_fn=None, runs_dir=None, progress=print):
    """Run the ensemble; returns (pooled Dataset for ``build_calibration``, info dict for provenance).

    ``client``: a Dask client, or a ``mesofoam.core.parallel.SerialClient`` to run everything here;
    ``creep_fn``: the creep task (default ``CreepTask()``, the default effects)."""
    t0 = time.perf_counter()
    creep_fn = CreepTask() if creep_fn is None else creep_fn
    with parallel.client(cfg.workers, address or cfg.scheduler, given=client) as cl:
        specs = _specs(cfg)
        runs_dir = Path(runs_dir) if runs_dir else None
        ramps = _load_ramps(runs_dir, cfg, specs)
        if ramps is None:
            ramps = cl.gather(cl.map(shear_fn, specs, pure=False))
            if runs_dir is not None:
                _save_ramps(runs_dir, ramps, specs)
        G = np.array([r["G"] for r in ramps])
        sy = np.array([r["sigma_y"] for r in ramps])
        sye = np.array([r["sigma_y_err"] for r in ramps])
        sigma_y = float(sy.mean())
        progress(f"strain ramps: G = {G.mean():.4g} +- {G.std(ddof=1):.2g}, sigma_y = {sigma_y:.4g} "
                 f"+- {sy.std(ddof=1):.2g} T/sqrt(A) ({len(specs)} samples, {time.perf_counter() - t0:.0f} s)")
        tasks = [{**sp, "fraction": f, "sigma": f * sigma_y} for sp in specs for f in cfg.stress_fractions]
        results = [None] * len(tasks)
        names = [f"sample{t['sample']:03d}_stress{j:02d}.nc" for t in tasks
                 for j in [cfg.stress_fractions.index(t["fraction"])]]
        todo = []
        for i, t in enumerate(tasks):
            path = runs_dir / names[i] if runs_dir else None
            if path is not None and path.is_file():
                ds = read_dataset(path)
                # resume only a run made for exactly this task (sample, seed, sizes, lengths, stress)
                if ds.attrs.get("task_spec") == spec_key(t):
                    results[i] = ds
                    continue
            todo.append(i)
        if len(todo) < len(tasks):
            progress(f"resuming: {len(tasks) - len(todo)} of {len(tasks)} creep runs found in {runs_dir}")
        futures = {cl.submit(creep_fn, tasks[i], pure=False): i for i in todo}
        done = 0
        for fut in parallel.as_completed(futures, cl):
            i = futures[fut]
            results[i] = ds = fut.result()
            ds.attrs["task_spec"] = spec_key(tasks[i])
            done += 1
            if runs_dir is not None:
                write_dataset(ds, runs_dir / names[i])
            progress(f"creep {done}/{len(todo)}: sample {tasks[i]['sample']}, sigma = "
                     f"{tasks[i]['fraction']:+.3g} sigma_y: {ds.sizes.get('t1', 0)} T1s "
                     f"[{time.perf_counter() - t0:.0f} s]")
    pooled = pool_runs(results, [t["sample"] for t in tasks], [t["fraction"] for t in tasks], G, sy, sye)
    seeds = sample_seeds(cfg)
    info = {"seed_entropy": str(cfg.seed), "sample_spawn_keys": str([list(s.spawn_key) for s in seeds]),
            "ensemble_sigma_y": sigma_y, "ensemble_wall_time_s": time.perf_counter() - t0}
    return pooled, info
