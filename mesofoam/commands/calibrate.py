"""``mesofoam calibrate SCENE --out DIR``: bubble-scale creep ensemble → ``DIR/calibration.nc`` (+ figures).

The scene's ``[calibrate]`` table (``mesofoam.calibrate.scene``) sets the ensemble: samples × stress fractions of
σ_y, run on Dask (a LocalCluster by default, or ``--scheduler``). Each creep run is kept in
``DIR/runs/`` so an interrupted calibration resumes where it stopped.
"""
from __future__ import annotations

import time
from pathlib import Path

from ..core.errors import InputError


def register(sub):
    p = sub.add_parser("calibrate", help="calibrate the lattice from bubble-scale creep runs (writes calibration.nc)")
    p.add_argument("scene", help="scene file (TOML) with a [calibrate] table")
    p.add_argument("--out", required=True, help="output folder: calibration.nc, figures/, runs/")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster processes (overrides the scene)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address (overrides the scene)")
    p.set_defaults(func=_calibrate)


def _calibrate(args) -> int:
    import dataclasses

    from mesofoam.calibrate import scene as cscene
    from mesofoam.calibrate.calibration import build_calibration, summary, write_calibration
    from mesofoam.calibrate.ensemble import run_ensemble
    from mesofoam.core.io import provenance

    cfg, _, text = cscene.load(args.scene)
    if args.workers is not None:
        if not 1 <= args.workers <= 1024:
            raise InputError(f"--workers must be from 1 to 1024, got {args.workers}")
        cfg = dataclasses.replace(cfg, workers=args.workers)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder")
    t0 = time.perf_counter()
    print(f"calibration: {cfg.samples} samples of {cfg.bubbles} bubbles x {len(cfg.stress_fractions)} stresses "
          f"(until {cfg.until_bubbles} bubbles)", flush=True)
    pooled, info = run_ensemble(cfg, address=args.scheduler, runs_dir=out / "runs",
                                progress=lambda s: print(s, flush=True))
    attrs = provenance(scene=text, scene_file=str(args.scene), command="calibrate", **info,
                       **{f"config_{k}": (str(v) if isinstance(v, (tuple, bool)) else v)
                          for k, v in dataclasses.asdict(cfg).items()})
    ds = build_calibration(pooled, n_boot=cfg.n_boot, seed=cfg.seed, attrs=attrs)
    ds.attrs["calibration_wall_time_s"] = time.perf_counter() - t0
    path = write_calibration(ds, out / "calibration.nc")
    if cfg.figures:
        from mesofoam.calibrate.figures import write_figures

        figs = write_figures(ds, out / "figures")
        print(f"figures: {len(figs)} PNG files in {out / 'figures'}")
    print(summary(ds))
    print(f"wrote {path} [{time.perf_counter() - t0:.0f} s]")
    return 0
