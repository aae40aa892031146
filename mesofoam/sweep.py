"""Sweeps: a grid of lattice runs over any ``[lattice]`` keys (size, stress, stress model, …) × seeds,
run on Dask distributed (a ``LocalCluster`` by default, or a scheduler address).

**Seeds.** Task i (grid points in the scene's order, last key fastest, then the replica) runs with the
seed ``SeedSequence(scene.seed).spawn(n_tasks)[i].generate_state(1)[0]``: a task's numbers depend on
the scene alone, never on the number of workers or on the order tasks finish in.

**Results.** Each task returns a small Dataset (creep rate ± error, Eq. 7, event statistics, Q(r), the
time series); the client writes it atomically to ``OUT/tasks/<key>.nc`` as soon as it finishes, the
key a hash of the task's lattice table and seed. A re-run finds those files and runs only what is
missing; a failed task is reported in one line and the others are kept. :func:`combine` stacks the
tasks into one Dataset over (size, stress, …, seed) with NaN where a task is missing, written to
``OUT/sweep.nc`` (``xarray.open_dataset`` reads it back as is).
"""
from __future__ import annotations

import hashlib
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from .errors import InputError, SceneError
from .scene import DIMS, AnalysisConfig, apply_overrides, grid_points


@dataclass(frozen=True)
class Task:
    index: int
    point: dict      # dotted key -> value
    replica: int     # index along the seed dimension
    seed: int        # the lattice seed (from the spawned SeedSequence)
    key: str         # file name stem of the result


def dim_name(key: str) -> str:
    """Dimension of a dotted sweep key: size, stress, model, else the key without ``lattice.``."""
    return DIMS.get(key, key.removeprefix("lattice.").replace(".", "_"))


def tasks(scene) -> list[Task]:
    """Every task of the scene's sweep, with its spawned seed and result key."""
    sw = scene.sweep
    if sw is None:
        raise SceneError(f"{scene.path}: no [sweep] table (a sweep needs [sweep] with a grid)")
    points = grid_points(sw)
    n = len(points) * sw.seeds
    children = np.random.SeedSequence(scene.seed).spawn(n)
    out = []
    for i in range(n):
        point, rep = points[i // sw.seeds], i % sw.seeds
        seed = int(children[i].generate_state(1)[0])
        table = apply_overrides(scene.lattice_table, point, seed)
        blob = json.dumps({"lattice": table, "analysis": scene.analysis.__dict__}, sort_keys=True, default=str)
        out.append(Task(i, point, rep, seed, hashlib.sha256(blob.encode()).hexdigest()[:20]))
    return out


def run_task(lattice_table: dict, base: str, point: dict, seed: int, analysis: AnalysisConfig) -> xr.Dataset:
    """One lattice run of the grid and its analysis, as a small Dataset (runs on a worker)."""
    from . import analysis as an
    from .lattice import scene as lscene
    from .pipeline import run_lattice

    t = apply_overrides(lattice_table, point, seed)
    sc = lscene.parse(t, base=Path(base))
    ds, wall = run_lattice(sc, progress=False)
    summ = an.summary_dataset(ds, start=analysis.start, batches=analysis.batches,
                              window=analysis.correlation_window if "alpha" in ds else 0)
    out = summ.drop_vars(["compliance", "compliance_time"])
    out["time"] = ("sample", ds.time.values, dict(ds.time.attrs))
    out["strain"] = ("sample", ds.strain.values, dict(ds.strain.attrs))
    out["n_events"] = ((), int(ds.events.values[-1]), {"units": "1", "long_name": "events in the run"})
    out["duration"] = ((), float(ds.time.values[-1]), {"units": "time", "long_name": "duration of the run"})
    out["task_seed"] = ((), np.int64(seed), {"units": "1", "long_name": "lattice seed of the task"})
    out["wall_time"] = ((), wall, {"units": "s", "long_name": "wall time of the lattice run"})
    out.attrs = {"effects": ds.attrs["effects"], "point": json.dumps(point)}
    return out


CONNECT_TIMEOUT = "20s"  # to reach a --scheduler address


def _client(scene, scheduler, workers):
    from dask.distributed import Client, LocalCluster

    address = scheduler if scheduler is not None else scene.sweep.scheduler
    if address:
        try:
            return Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False), None
        except OSError as exc:
            raise InputError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    n = workers or scene.sweep.workers
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0")
    return Client(cluster, set_as_default=False), cluster


def run_sweep(scene, out: str | Path | None = None, *, scheduler: str | None = None, workers: int | None = None,
              client=None, progress: bool = True, quiet: bool = False):
    """Run the missing tasks of the sweep; returns (combined Dataset, list of failure lines)."""
    from .io import read_dataset, write_dataset
    from .progress import Progress

    out = Path(out if out is not None else scene.output)
    folder = out / "tasks"
    todo, results = [], {}
    all_tasks = tasks(scene)
    for t in all_tasks:
        f = folder / f"{t.key}.nc"
        if f.is_file():
            try:
                results[t.index] = read_dataset(f)
                continue
            except InputError:
                pass  # unreadable (e.g. a foreign file): run it again
        todo.append(t)
    say = (lambda m: None) if quiet else (lambda m: print(m, flush=True))
    say(f"sweep: {len(all_tasks)} tasks ({' x '.join(f'{len(v)} {dim_name(k)}' for k, v in scene.sweep.grid.items())}"
        f" x {scene.sweep.seeds} seeds); {len(all_tasks) - len(todo)} already in {folder}, {len(todo)} to run")
    failures = []
    if todo:
        from dask.distributed import as_completed

        cl, cluster = (client, None) if client is not None else _client(scene, scheduler, workers)
        t0 = time.perf_counter()
        todo.sort(key=lambda t: -_cost(scene.lattice_table, t))  # the longest first: no straggler at the end
        try:
            futs = {cl.submit(run_task, scene.lattice_table, str(scene.base), t.point, t.seed, scene.analysis,
                              key=f"mesofoam-sweep-{t.key}", pure=False): t for t in todo}
            with Progress("sweep", len(todo), " tasks", enabled=progress) as bar:
                for fut in as_completed(futs, loop=cl.loop):
                    t = futs[fut]
                    try:
                        ds = fut.result()
                    except Exception as exc:  # a task's failure is reported, the others go on
                        line = (f"sweep: task {t.index} ({_label(t)}) failed: {type(exc).__name__}: "
                                + " ".join(str(exc).split()))
                        failures.append(line)
                        sys.stderr.write(line + "\n")
                    else:
                        write_dataset(ds, folder / f"{t.key}.nc")
                        results[t.index] = ds
                    bar.update(1)
        finally:
            if cluster is not None:
                cl.close()
                cluster.close()
        say(f"sweep: ran {len(todo) - len(failures)} tasks in {time.perf_counter() - t0:.0f} s"
            + (f", {len(failures)} failed (kept the others; a re-run retries them)" if failures else ""))
    combined = combine(scene, all_tasks, results)
    path = write_dataset(combined, out / "sweep.nc")
    say(f"sweep: {len(results)} of {len(all_tasks)} tasks in {path}")
    return combined, failures


def _cost(table: dict, t: Task) -> float:
    """A rough relative cost of a task (events × L for interactions), to submit the longest first."""
    tab = apply_overrides(table, t.point)
    n, L = tab.get("n_events", 10000), tab.get("L", 64)
    return n * (L if "elastic_interactions" in tab.get("effects", []) else 0.01)


def _label(t: Task) -> str:
    return ", ".join(f"{dim_name(k)}={v}" for k, v in t.point.items()) + f", seed={t.replica}"


def run_serial(scene) -> xr.Dataset:
    """The same tasks one by one in this process (no Dask): the reference a sweep must reproduce."""
    all_tasks = tasks(scene)
    res = {t.index: run_task(scene.lattice_table, str(scene.base), t.point, t.seed, scene.analysis)
           for t in all_tasks}
    return combine(scene, all_tasks, res)


def combine(scene, all_tasks: list[Task], results: dict) -> xr.Dataset:
    """One Dataset over the grid's dimensions and ``seed``; missing tasks are NaN (``done`` = 0)."""
    sw = scene.sweep
    keys = list(sw.grid)
    dims = [dim_name(k) for k in keys] + ["seed"]
    shape = [len(sw.grid[k]) for k in keys] + [sw.seeds]
    coords = {dim_name(k): (dim_name(k), list(sw.grid[k]), {"long_name": f"scene key {k}"}) for k in keys}
    coords["seed"] = ("seed", np.arange(sw.seeds), {"long_name": "replica (its seed is task_seed)"})
    done = np.zeros(shape, np.int8)
    seeds = np.zeros(shape, np.int64)
    for t in all_tasks:
        idx = np.unravel_index(t.index, shape)
        seeds[idx] = t.seed
        done[idx] = t.index in results
    data = {"done": (dims, done, {"units": "1", "long_name": "1 if the task finished"}),
            "seed_of_task": (dims, seeds, {"units": "1", "long_name": "lattice seed (spawned SeedSequence)"})}
    if results:
        first = next(iter(results.values()))
        extra_coords = {c: first[c] for c in first.coords}
        for name, var in first.data_vars.items():
            if name == "task_seed":
                continue
            inner = {d: max(r[name].sizes[d] for r in results.values()) for d in var.dims}
            arr = np.full(shape + [inner[d] for d in var.dims], np.nan)
            for t in all_tasks:
                if t.index in results:
                    v = np.asarray(results[t.index][name].values, float)
                    sl = tuple(slice(0, s) for s in v.shape)
                    arr[np.unravel_index(t.index, shape) + sl] = v
            data[name] = (dims + list(var.dims), arr, dict(var.attrs))
        for c, v in extra_coords.items():
            coords[c] = (v.dims, v.values, dict(v.attrs))
    ds = xr.Dataset(data, coords=coords)
    from .io import provenance

    ds.attrs.update(provenance(scene=scene.text, scene_file=scene.path, seed_entropy=scene.seed,
                               seeds_note="task i uses SeedSequence(seed_entropy).spawn(n_tasks)[i]"))
    return ds
