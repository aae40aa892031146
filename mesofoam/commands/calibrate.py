"""``mesofoam calibrate SCENE --out DIR``: bubble-scale creep ensemble → ``DIR/calibration.nc`` (+ figures).

The scene's ``[calibrate]`` table sets the ensemble (samples × stress fractions of σ_y, on Dask); the
calibration is the one ``mesofoam run`` makes of the same scene (``mesofoam.pipeline.run_calibration``):
same seed, same numbers. Creep runs are kept in ``DIR/calibrate_runs/KEY/``, so an interrupted
calibration resumes where it stopped (also with other ``--workers``). With ``--jackknife`` also the
calibration made again without each of its foams (``DIR/jackknife/``, ``mesofoam.calibrate.jackknife``):
what ``mesofoam predict --calibration-error`` needs.
"""
from __future__ import annotations

import dataclasses

from ._args import add_workers_options, out_folder, scene_command, scene_with


def register(sub):
    p = scene_command(sub, "calibrate", "calibrate the lattice from bubble-scale creep runs (writes calibration.nc)",
                      __doc__, "scene file (TOML) with a [calibrate] table", _calibrate)
    p.add_argument("--out", required=True, help="output folder: calibration.nc, figures/, calibrate_runs/")
    p.add_argument("--jackknife", action="store_true",
                   help="also the calibration made again without each of its foams (DIR/jackknife/), for "
                        "mesofoam predict --calibration-error")
    add_workers_options(p, "calibrate.workers")


def _calibrate(args) -> int:
    from ..pipeline import run_calibration

    scene = scene_with(args.scene, "calibrate", "add one (docs/scenes.md) to calibrate")
    cfg = scene.calibrate
    if args.workers is not None:
        cfg = dataclasses.replace(cfg, workers=args.workers)
    if args.scheduler is not None:
        cfg = dataclasses.replace(cfg, scheduler=args.scheduler)
    from ..core.lock import lock

    out = out_folder(args.out)
    with lock(out):
        run_calibration(cfg, out, scene=scene, progress=not args.no_progress, command="calibrate")
        if args.jackknife:
            from ..calibrate import jackknife
            from ..pipeline import calibration_runs_dir

            paths = jackknife.left_out_calibrations(calibration_runs_dir(out, cfg), out / "jackknife", key=cfg.fitted_key(),
                                                    n_boot=cfg.n_boot, seed=cfg.seed, log=print,
                                                    age_bins=cfg.age_bins)
            print(f"calibrate: {len(paths)} calibrations with one foam left out in {out / 'jackknife'}")
    return 0
