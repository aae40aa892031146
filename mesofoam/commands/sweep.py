"""``mesofoam sweep SCENE [--scheduler ADDRESS] [--workers N]``: a grid of (calibrate →) lattice runs on Dask.

The scene's ``[sweep]`` table gives the grid (``[sweep.grid]``, dotted ``lattice.*`` and ``calibrate.*``
keys) and the number of seeds; with a ``[calibrate]`` table the calibrations run first
(``OUT/calibrations/<key>/``, shared by the tasks with the same [calibrate] configuration). Results go to
``OUT/tasks/`` (one file per finished task, kept across re-runs) and ``OUT/sweep.nc`` (one Dataset over
size, stress, …, calibrate_bubbles, …, seed). Exit status 1 if a task or a calibration failed.
"""
from __future__ import annotations

from ._args import add_workers_options, scene_command, scene_with


def register(sub):
    p = scene_command(sub, "sweep", "run a scene's [sweep] grid of (calibrate ->) lattice runs on Dask", __doc__,
                      "scene file (TOML) with [lattice] and [sweep] tables (and [calibrate])", _sweep)
    p.add_argument("--out", default=None, help="output folder (default: the scene's output)")
    add_workers_options(p, "sweep.workers")


def _sweep(args) -> int:
    scene = scene_with(args.scene, "sweep", "add [sweep] with a [sweep.grid] of lattice or calibrate keys")
    print(f"sweep {args.scene}: {len(scene.grid_points())} grid points x {scene.sweep.seeds} seeds", flush=True)
    from ..sweep import run_sweep

    _, failures = run_sweep(scene, args.out, scheduler=args.scheduler, workers=args.workers,
                            progress=not args.no_progress)
    return 1 if failures else 0
