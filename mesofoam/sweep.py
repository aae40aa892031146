"""Sweeps: a grid of runs over scene keys — ``[lattice]`` keys (size, stress, stress model, …) and
``[calibrate]`` keys (bubbles, samples, …) — × seeds, run on Dask distributed (a ``LocalCluster`` by
default, or a scheduler address).

**Points.** A grid point sets its keys in the scene's typed configurations (``Scene.at``), checked as if
written in the file; the scene was checked at every point when it was loaded.

**Calibrations.** With a ``[calibrate]` table, the lattice of every task reads the calibration of its
grid point's ``[calibrate]`` configuration. Tasks with the same configuration share one calibration,
named by its key (``CalibrateConfig.key``: every setting but workers, scheduler and figures):
``OUT/calibrations/<key>/calibration.nc``, its creep runs in ``OUT/calibrations/<key>/runs/`` (an
interrupted calibration resumes from them), written atomically and reused by a re-run. The calibrations
the missing tasks need run first (their creep runs spread over the sweep's workers), then the lattice
tasks, each given the contents of its calibration (scattered once to the workers: no shared disk).

**Seeds.** Task i (grid points in the scene's order, last key fastest, then the replica) runs with the
lattice seed ``SeedSequence(scene.seed).spawn(n_tasks)[i].generate_state(1)[0]``: a task's numbers depend
on the scene alone, never on the number of workers or on the order tasks finish in.

**Results.** Each task returns a small Dataset (creep rate ± error, Eq. 7, event statistics, Q(r), the
time series, and with a calibration its parameters as ``calibration_<name>``); the client writes it
atomically to ``OUT/tasks/<key>.nc`` as soon as it finishes. A re-run finds those files and runs only
what is missing; a failed task (or calibration) is reported in one line and the others are kept.
:func:`combine` stacks the tasks into one Dataset over (size, stress, …, calibrate_bubbles, …, seed) with
NaN where a task is missing, written to ``OUT/sweep.nc`` (``xarray.open_dataset`` reads it back as is).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from . import analysis as an
from .calibrate.calibration import read_calibration
from .core import parallel
from .core import progress as P
from .core import schema as S
from .core.contract import CALIBRATION_VARIABLES
from .core.errors import InputError, SceneError
from .core.io import provenance, read_dataset, write_dataset
from .core.lock import lock
from .core.resources import check_memory
from .lattice.memory import estimate_bytes
from .lattice.params import Calibration
from .pipeline import run_calibration, run_lattice
from .scene import dim_name


@dataclass(frozen=True)
class Task:
    index: int
    point: dict      # dotted key -> value
    replica: int     # index along the seed dimension
    seed: int        # the lattice seed (from the spawned SeedSequence)
    key: str         # file name stem of the result
    calibration: str = ""   # key of the task's calibration (OUT/calibrations/<key>/); "" without [calibrate]


def calibrations(scene) -> dict:
    """{key: (CalibrateConfig, {calibrate.* key: value})} of every calibration of the sweep, in grid order."""
    out = {}
    if scene.calibrate is None:
        return out
    for point in scene.grid_points():
        cpoint = {k: v for k, v in point.items() if k.startswith("calibrate.")}
        cfg = scene.at(cpoint).calibrate
        out.setdefault(cfg.key(), (cfg, cpoint))
    return out


def tasks(scene) -> list[Task]:
    """Every task of the scene's sweep, with its spawned seed and result key."""
    sw = scene.sweep
    if sw is None:
        raise SceneError(f"{scene.path}: no [sweep] table (a sweep needs [sweep] with a grid)")
    points = scene.grid_points()
    n = len(points) * sw.seeds
    children = np.random.SeedSequence(scene.seed).spawn(n)
    out = []
    for i in range(n):
        point, rep = points[i // sw.seeds], i % sw.seeds
        seed = int(children[i].generate_state(1)[0])
        at = scene.at(point)
        ckey = at.calibrate.key() if at.calibrate is not None else ""
        spec = {"lattice": S.to_table(dataclasses.replace(at.lattice.run, seed=seed)),
                "effects": [e.describe() for e in at.lattice.effects], "material": at.lattice.material,
                "analysis": S.to_table(scene.analysis), "calibration": ckey}
        blob = json.dumps(spec, sort_keys=True, default=str)
        out.append(Task(i, point, rep, seed, hashlib.sha256(blob.encode()).hexdigest()[:20], ckey))
    return out


def load_calibration(path) -> tuple[Calibration, xr.Dataset]:
    """A calibration file, checked, as a task needs it: what the lattice reads, and the scalars (with their
    errors) a task reports."""
    ds = read_calibration(path)
    names = [v for name in CALIBRATION_VARIABLES for v in (name, f"{name}_err") if v in ds]
    return Calibration.read(Path(path).resolve(), dataset=ds), ds[names]


def _label_point(cpoint: dict) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in cpoint.items()) or "the scene's [calibrate] table"


def run_calibrations(scene, keys, folder: Path, client, *, say=print, progress: bool = False,
                     counts: dict | None = None):
    """The calibrations ``keys`` of the sweep in ``folder/<key>/``: found there, else run (their creep runs
    on ``client``) and written. Returns ({key: (Calibration, scalars)}, failure lines); a failed one is
    reported in one line on stderr (``counts[key]``: its tasks, which are not run) and the others go on."""
    known = calibrations(scene)
    found, failures = {}, []
    for key in keys:
        cfg, cpoint = known[key]
        where = Path(folder) / key
        f = where / "calibration.nc"
        if f.is_file():
            try:
                found[key] = load_calibration(f)
                say(f"sweep: calibration {key} ({_label_point(cpoint)}) found in {f}")
                continue
            except InputError:
                pass  # unreadable or not a calibration: made again
        t0 = time.perf_counter()
        try:
            run_calibration(cfg, where, runs_dir=where / "runs", scene=scene, client=client, progress=progress,
                            quiet=True, command="sweep")
            found[key] = load_calibration(f)
        except Exception as exc:  # reported; the tasks of the other calibrations go on
            n = (counts or {}).get(key)
            line = (f"sweep: calibration {key} ({_label_point(cpoint)}) failed: {type(exc).__name__}: "
                    + " ".join(str(exc).split()) + (f"; its {n} tasks are not run" if n else ""))
            failures.append(line)
            sys.stderr.write(line + "\n")
            continue
        d = found[key][0].values
        say(f"sweep: calibration {key} ({_label_point(cpoint)}): "
            + ", ".join(f"{v} = {d[v]:.4g}" for v in ("G", "sigma_y", "c", "chi", "R", "lambda_mean") if v in d)
            + f" [{time.perf_counter() - t0:.0f} s] -> {f}")
    return found, failures


def run_task(scene, point: dict, seed: int, calibration=None) -> xr.Dataset:
    """One lattice run of the grid (reading ``calibration`` = (Calibration, scalars) if given) and its
    analysis, as a small Dataset (runs on a worker)."""
    at = scene.at(point)
    setup = dataclasses.replace(at.lattice, run=dataclasses.replace(at.lattice.run, seed=seed))
    cal, scalars = calibration if calibration is not None else (None, None)
    ds, wall = run_lattice(setup, cal)
    a = scene.analysis
    summ = an.summary_dataset(ds, start=a.start, batches=a.batches,
                              window=a.correlation_window if "alpha" in ds else 0)
    out = summ.drop_vars(["compliance", "compliance_time"])
    out["time"] = ("sample", ds.time.values, dict(ds.time.attrs))
    out["strain"] = ("sample", ds.strain.values, dict(ds.strain.attrs))
    out["n_events"] = ((), int(ds.events.values[-1]), {"units": "1", "long_name": "events in the run"})
    out["duration"] = ((), float(ds.time.values[-1]), {"units": "time", "long_name": "duration of the run"})
    out["task_seed"] = ((), np.int64(seed), {"units": "1", "long_name": "lattice seed of the task"})
    out["wall_time"] = ((), wall, {"units": "s", "long_name": "wall time of the lattice run"})
    out.attrs = {"effects": ds.attrs["effects"], "point": json.dumps(point)}
    if scalars is not None:  # what the calibration of the task gave the lattice
        for v, var in scalars.data_vars.items():
            out[f"calibration_{v}"] = ((), float(var.values), {
                "units": var.attrs.get("units", ""),
                "long_name": f"calibration of the task: {var.attrs.get('long_name', v)}"})
    return out


def run_sweep(scene, out: str | Path | None = None, *, scheduler: str | None = None, workers: int | None = None,
              client=None, progress: bool = True, quiet: bool = False):
    """Run the missing tasks of the sweep; returns (combined Dataset, list of failure lines)."""
    out = Path(out if out is not None else scene.output)
    with lock(out):
        return _run_sweep(scene, out, scheduler, workers, client, progress, quiet)


def _run_sweep(scene, out, scheduler, workers, client, progress, quiet):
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
    say(f"sweep: {len(all_tasks)} tasks ({' x '.join(f'{len(v)} {dim_name(k)}' for k, v in scene.sweep.grid)}"
        f" x {scene.sweep.seeds} seeds); {len(all_tasks) - len(todo)} already in {folder}, {len(todo)} to run")
    failures = []
    if todo:
        n_workers = workers or scene.sweep.workers
        biggest = max(todo, key=lambda t: estimate_bytes(scene.at(t.point).lattice.run, scene.at(t.point).lattice.effects))
        lat = scene.at(biggest.point).lattice
        check_memory(estimate_bytes(lat.run, lat.effects), f"the sweep's largest task ({_label(biggest)})",
                     copies=min(n_workers, len(todo)))
        t0 = time.perf_counter()
        address = scheduler if scheduler is not None else scene.sweep.scheduler
        with parallel.client(workers or scene.sweep.workers, address, given=client) as cl:
            need = list(dict.fromkeys(t.calibration for t in todo if t.calibration))
            cals = {}
            if need:
                counts = {k: sum(t.calibration == k for t in todo) for k in need}
                say(f"sweep: {len(need)} calibrations needed by the tasks to run")
                cals, failures = run_calibrations(scene, need, out / "calibrations", cl, say=say,
                                                  progress=progress, counts=counts)
            todo = [t for t in todo if not t.calibration or t.calibration in cals]
            shared = {k: cl.scatter(c, hash=False) for k, c in cals.items()}  # shipped once per worker
            todo.sort(key=lambda t: -_cost(scene, t))  # the longest first: no straggler at the end
            futs = {cl.submit(run_task, scene, t.point, t.seed, shared.get(t.calibration),
                              key=f"mesofoam-sweep-{t.key}", pure=False): t for t in todo}
            with P.bar("sweep", len(todo), "tasks", enabled=progress) as bar:
                for fut in parallel.as_completed(futs, cl):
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
        n_ok = sum(t.index in results for t in todo)
        say(f"sweep: ran {n_ok} tasks in {time.perf_counter() - t0:.0f} s"
            + (f", {len(failures)} failed (kept the others; a re-run retries them)" if failures else ""))
    combined = combine(scene, all_tasks, results)
    path = write_dataset(combined, out / "sweep.nc")
    say(f"sweep: {len(results)} of {len(all_tasks)} tasks in {path}")
    return combined, failures


def _cost(scene, t: Task) -> float:
    """A rough relative cost of a task (events × L for interactions), to submit the longest first."""
    lat = scene.at(t.point).lattice
    interacting = any("field" in e.provides for e in lat.effects)
    return lat.run.n_events * (lat.run.L if interacting else 0.01)


def _label(t: Task) -> str:
    return ", ".join(f"{dim_name(k)}={v}" for k, v in t.point.items()) + f", seed={t.replica}"


def run_serial(scene, out: str | Path | None = None) -> xr.Dataset:
    """The same tasks one by one in this process (no Dask): the reference a sweep must reproduce.

    Calibrations (a scene with [calibrate]) are made in ``out/calibrations/`` (found there if present),
    or in a temporary folder that is removed; a failed one is an InputError."""
    all_tasks = tasks(scene)
    need = list(dict.fromkeys(t.calibration for t in all_tasks if t.calibration))
    with tempfile.TemporaryDirectory(prefix="mesofoam-serial-") as tmp:
        cals = {}
        if need:
            cals, failures = run_calibrations(scene, need, Path(out if out is not None else tmp) / "calibrations",
                                              parallel.SerialClient(), say=lambda m: None)
            if failures:
                raise InputError(failures[0].removeprefix("sweep: "))
        res = {t.index: run_task(scene, t.point, t.seed, cals.get(t.calibration)) for t in all_tasks}
    return combine(scene, all_tasks, res)


def combine(scene, all_tasks: list[Task], results: dict) -> xr.Dataset:
    """One Dataset over the grid's dimensions and ``seed``; missing tasks are NaN (``done`` = 0)."""
    sw = scene.sweep
    keys = [k for k, _ in sw.grid]
    values = dict(sw.grid)
    dims = [dim_name(k) for k in keys] + ["seed"]
    shape = [len(values[k]) for k in keys] + [sw.seeds]
    coords = {dim_name(k): (dim_name(k), list(values[k]), {"long_name": f"scene key {k}"}) for k in keys}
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
    ds.attrs.update(provenance(scene=scene.text, scene_file=scene.path, seed_entropy=scene.seed,
                               seeds_note="task i uses SeedSequence(seed_entropy).spawn(n_tasks)[i]"))
    if scene.calibrate is not None:
        ds.attrs["calibrations"] = json.dumps({k: {"folder": f"calibrations/{k}", **cp}
                                               for k, (_, cp) in calibrations(scene).items()})
    return ds
