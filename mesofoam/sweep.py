"""Sweeps: a grid of runs over scene keys — ``[lattice]`` keys (size, stress, stress model, …) and
``[calibrate]`` keys (bubbles, samples, …) — × seeds, run on Dask distributed (a ``LocalCluster`` by
default, or a scheduler address).

**Calibrations.** With a ``[calibrate]`` table, the lattice of every task reads the calibration of its
grid point's [calibrate] table (the scene's, with the point's ``calibrate.*`` keys set; the same table for
all tasks when only lattice keys vary). Tasks with the same table share one calibration, keyed by a hash
of the table with its seed and the bubble-scale effects (not workers, scheduler or figures, which do not
change it): ``OUT/calibrations/<key>/calibration.nc``, its creep runs in ``OUT/calibrations/<key>/runs/``
(an interrupted calibration resumes from them), written atomically and reused by a re-run. The
calibrations the missing tasks need run first (their strain ramps and creep runs spread over the sweep's
workers; ``calibrate.workers`` and ``calibrate.scheduler`` are not used), then the lattice tasks, each
given the contents of its calibration (scattered once to the workers: no shared file system needed). The
calibration's seed is its table's ``calibrate.seed`` (default: the scene's seed), the same for every grid
point unless ``calibrate.seed`` is itself a sweep key: it depends on the scene alone.

**Seeds.** Task i (grid points in the scene's order, last key fastest, then the replica) runs with the
lattice seed ``SeedSequence(scene.seed).spawn(n_tasks)[i].generate_state(1)[0]``: a task's numbers depend
on the scene alone, never on the number of workers or on the order tasks finish in.

**Results.** Each task returns a small Dataset (creep rate ± error, Eq. 7, event statistics, Q(r), the
time series, and with a calibration its parameters as ``calibration_<name>``: G, sigma_y, k, c, chi, R,
…); the client writes it atomically to ``OUT/tasks/<key>.nc`` as soon as it finishes, the key a hash of
the task's lattice table, seed and calibration key. A re-run finds those files and runs only what is
missing; a failed task (or calibration) is reported in one line and the others are kept. :func:`combine`
stacks the tasks into one Dataset over (size, stress, …, calibrate_bubbles, …, seed) with NaN where a
task is missing, written to ``OUT/sweep.nc`` (``xarray.open_dataset`` reads it back as is).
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

from .core.errors import InputError, SceneError
from .scene import DIMS, AnalysisConfig, apply_overrides, calibrate_overrides, grid_points


@dataclass(frozen=True)
class Task:
    index: int
    point: dict      # dotted key -> value
    replica: int     # index along the seed dimension
    seed: int        # the lattice seed (from the spawned SeedSequence)
    key: str         # file name stem of the result
    calibration: str = ""   # key of the task's calibration (OUT/calibrations/<key>/); "" without [calibrate]


@dataclass(frozen=True, eq=False)
class Calibration:
    """What a lattice task needs of a calibration: its key, its file (named in the lattice's provenance),
    the file's SHA-256 and the variables the lattice reads (``mesofoam.lattice.params``), in memory."""

    key: str
    path: str
    sha256: str
    data: xr.Dataset


#: [calibrate] fields that do not change a calibration's numbers (left out of its key)
_NOT_IN_KEY = ("workers", "scheduler", "figures")


def dim_name(key: str) -> str:
    """Dimension of a dotted sweep key: size, stress, model, else the key without ``lattice.`` with
    dots as underscores (``lattice.material.chi``: material_chi, ``calibrate.bubbles``: calibrate_bubbles)."""
    return DIMS.get(key, key.removeprefix("lattice.").replace(".", "_"))


def calibration_key(cfg, bubble_effects) -> str:
    """The key of a calibration: a hash of its [calibrate] table (with the seed) and bubble-scale effects."""
    table = {k: v for k, v in dataclasses.asdict(cfg).items() if k not in _NOT_IN_KEY}
    blob = json.dumps({"calibrate": table, "effects": list(bubble_effects)}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def calibrations(scene) -> dict:
    """{key: (CalibrateConfig, {calibrate.* key: value})} of every calibration of the sweep, in grid order
    (empty without a [calibrate] table)."""
    out = {}
    if scene.calibrate is None:
        return out
    for point in grid_points(scene.sweep):
        cpoint = {k: v for k, v in point.items() if k.startswith("calibrate.")}
        cfg = calibrate_overrides(scene.calibrate, cpoint)
        out.setdefault(calibration_key(cfg, scene.bubble_effects), (cfg, cpoint))
    return out


def tasks(scene) -> list[Task]:
    """Every task of the scene's sweep, with its spawned seed and result key."""
    sw = scene.sweep
    if sw is None:
        raise SceneError(f"{scene.path}: no [sweep] table (a sweep needs [sweep] with a grid)")
    points = grid_points(sw)
    cal_keys = [""] * len(points)
    if scene.calibrate is not None:
        cal_keys = [calibration_key(calibrate_overrides(scene.calibrate, p), scene.bubble_effects) for p in points]
    n = len(points) * sw.seeds
    children = np.random.SeedSequence(scene.seed).spawn(n)
    out = []
    for i in range(n):
        point, rep, ckey = points[i // sw.seeds], i % sw.seeds, cal_keys[i // sw.seeds]
        seed = int(children[i].generate_state(1)[0])
        table = apply_overrides(scene.lattice_table, point, seed)
        spec = {"lattice": table, "analysis": scene.analysis.__dict__}
        if ckey:
            spec["calibration"] = ckey
        blob = json.dumps(spec, sort_keys=True, default=str)
        out.append(Task(i, point, rep, seed, hashlib.sha256(blob.encode()).hexdigest()[:20], ckey))
    return out


def load_calibration(key: str, path) -> Calibration:
    """A calibration file (checked by ``mesofoam.calibrate.calibration.read_calibration``) as a task needs it."""
    from mesofoam.calibrate.calibration import read_calibration

    from .lattice.params import CALIBRATION_VARIABLES

    path = Path(path)
    ds = read_calibration(path)
    names = [v for name in CALIBRATION_VARIABLES for v in (name, f"{name}_err") if v in ds]
    data = ds[names + (["lambda_samples"] if "lambda_samples" in ds else [])]
    data.attrs = {k: ds.attrs[k] for k in ("alpha_law",) if k in ds.attrs}
    return Calibration(key, str(path.resolve()), hashlib.sha256(path.read_bytes()).hexdigest(), data)


def _label_point(cpoint: dict) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in cpoint.items()) or "the scene's [calibrate] table"


def run_calibrations(scene, keys, folder: Path, client, *, say=print, progress: bool = False,
                     counts: dict | None = None):
    """The calibrations ``keys`` of the sweep in ``folder/<key>/``: found there, else run (their creep runs on
    ``client``) and written. Returns ({key: Calibration}, failure lines); a failed one is reported in one
    line on stderr (``counts[key]``: its tasks, which are not run) and the others go on."""
    from .pipeline import run_calibration

    known = calibrations(scene)
    found, failures = {}, []
    for key in keys:
        cfg, cpoint = known[key]
        where = Path(folder) / key
        f = where / "calibration.nc"
        if f.is_file():
            try:
                found[key] = load_calibration(key, f)
                say(f"sweep: calibration {key} ({_label_point(cpoint)}) found in {f}")
                continue
            except InputError:
                pass  # unreadable or not a calibration: made again
        t0 = time.perf_counter()
        try:
            run_calibration(cfg, scene.bubble_effects, where, runs_dir=where / "runs", scene=scene, client=client,
                            progress=progress, quiet=True, command="sweep")
            found[key] = cal = load_calibration(key, f)
        except Exception as exc:  # reported; the tasks of the other calibrations go on
            n = (counts or {}).get(key)
            line = (f"sweep: calibration {key} ({_label_point(cpoint)}) failed: {type(exc).__name__}: "
                    + " ".join(str(exc).split()) + (f"; its {n} tasks are not run" if n else ""))
            failures.append(line)
            sys.stderr.write(line + "\n")
            continue
        d = cal.data
        say(f"sweep: calibration {key} ({_label_point(cpoint)}): "
            + ", ".join(f"{v} = {float(d[v]):.4g}" for v in ("G", "sigma_y", "k", "c", "chi", "R", "lambda_mean")
                        if v in d)
            + f" [{time.perf_counter() - t0:.0f} s] -> {f}")
    return found, failures


def _lattice_scene(table: dict, base: str, calibration: Calibration | None):
    """The LatticeScene of a task's table, its parameters from ``calibration`` (then the table's
    [lattice.material]) when given; creep at or above the calibrated sigma_y is a SceneError."""
    from .lattice import scene as lscene
    from .lattice.params import LatticeParams

    sc = lscene.parse(table, base=Path(base))
    if calibration is not None:
        sc.params = LatticeParams.from_calibration(calibration.path, LatticeParams.clean(table.get("material", {})),
                                                   dataset=calibration.data, sha256=calibration.sha256)
        c = sc.config
        if c.control == "stress" and abs(c.sigma) >= sc.params.sigma_y:
            raise SceneError(f"lattice.sigma = {c.sigma!r} is not allowed with calibration {calibration.key}: "
                             f"creep needs |sigma| < sigma_y = {sc.params.sigma_y:g} T/sqrt(A)")
    return sc


def run_task(lattice_table: dict, base: str, point: dict, seed: int, analysis: AnalysisConfig,
             calibration: Calibration | None = None) -> xr.Dataset:
    """One lattice run of the grid (reading ``calibration`` if given) and its analysis, as a small
    Dataset (runs on a worker)."""
    from . import analysis as an
    from .pipeline import run_lattice

    t = apply_overrides(lattice_table, point, seed)
    sc = _lattice_scene(t, base, calibration)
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
    if calibration is not None:  # what the calibration of the task gave the lattice
        from .lattice.params import CALIBRATION_VARIABLES

        for v in (v for name in CALIBRATION_VARIABLES for v in (name, f"{name}_err")):
            if v in calibration.data:
                var = calibration.data[v]
                out[f"calibration_{v}"] = ((), float(var.values), {
                    "units": var.attrs.get("units", ""),
                    "long_name": f"calibration of the task: {var.attrs.get('long_name', v)}"})
        out.attrs["calibration"] = calibration.key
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
    from .core.io import read_dataset, write_dataset
    from .core.progress import Progress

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
        try:
            need = list(dict.fromkeys(t.calibration for t in todo if t.calibration))
            cals = {}
            if need:
                counts = {k: sum(t.calibration == k for t in todo) for k in need}
                say(f"sweep: {len(need)} calibrations needed by the tasks to run")
                cals, failures = run_calibrations(scene, need, out / "calibrations", cl, say=say,
                                                  progress=progress, counts=counts)
            todo = [t for t in todo if not t.calibration or t.calibration in cals]
            shared = {k: cl.scatter(c, hash=False) for k, c in cals.items()}  # shipped once per worker
            todo.sort(key=lambda t: -_cost(scene.lattice_table, t))  # the longest first: no straggler at the end
            futs = {cl.submit(run_task, scene.lattice_table, str(scene.base), t.point, t.seed, scene.analysis,
                              shared.get(t.calibration), key=f"mesofoam-sweep-{t.key}", pure=False): t
                    for t in todo}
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
        n_ok = sum(t.index in results for t in todo)
        say(f"sweep: ran {n_ok} tasks in {time.perf_counter() - t0:.0f} s"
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


def run_serial(scene, out: str | Path | None = None) -> xr.Dataset:
    """The same tasks one by one in this process (no Dask): the reference a sweep must reproduce.

    Calibrations (a scene with [calibrate]) are made in ``out/calibrations/`` (found there if present),
    or in a temporary folder that is removed; a failed one is an InputError."""
    all_tasks = tasks(scene)
    need = list(dict.fromkeys(t.calibration for t in all_tasks if t.calibration))
    with tempfile.TemporaryDirectory(prefix="mesofoam-serial-") as tmp:
        cals = {}
        if need:
            from mesofoam.calibrate.ensemble import SerialClient

            cals, failures = run_calibrations(scene, need, Path(out if out is not None else tmp) / "calibrations",
                                              SerialClient(), say=lambda m: None)
            if failures:
                raise InputError(failures[0].removeprefix("sweep: "))
        res = {t.index: run_task(scene.lattice_table, str(scene.base), t.point, t.seed, scene.analysis,
                                 cals.get(t.calibration)) for t in all_tasks}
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
    from .core.io import provenance

    ds.attrs.update(provenance(scene=scene.text, scene_file=scene.path, seed_entropy=scene.seed,
                               seeds_note="task i uses SeedSequence(seed_entropy).spawn(n_tasks)[i]"))
    if scene.calibrate is not None:
        ds.attrs["calibrations"] = json.dumps({k: {"folder": f"calibrations/{k}", **cp}
                                               for k, (_, cp) in calibrations(scene).items()})
    return ds
