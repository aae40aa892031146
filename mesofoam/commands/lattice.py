"""``mesofoam lattice SCENE --out OUT.nc``: run the mesoscale lattice of a scene's ``[lattice]`` table."""
from __future__ import annotations

import time

from ..errors import InputError


def register(subparsers):
    p = subparsers.add_parser("lattice", help="run the mesoscale force-dipole lattice of a scene",
                              description=__doc__.splitlines()[0])
    p.add_argument("scene", help="TOML scene file with a [lattice] table")
    p.add_argument("--out", required=True, help="output netCDF file (written atomically)")
    p.add_argument("--seed", type=int, default=None, help="override the scene's seed")
    p.set_defaults(func=run)


def run(args) -> int:
    import dataclasses

    from ..io import provenance, write_dataset
    from ..lattice.scene import load

    scene = load(args.scene)
    if args.seed is not None:
        if args.seed < 0:
            raise InputError(f"--seed must be >= 0, got {args.seed}")
        scene.config = dataclasses.replace(scene.config, seed=args.seed)
    t0 = time.perf_counter()
    ds = scene.engine().run()
    wall = time.perf_counter() - t0
    ds.attrs.update(provenance(scene_file=scene.path, scene=scene.text, seed=scene.config.seed,
                               wall_time_s=round(wall, 3)))
    write_dataset(ds, args.out)
    n = int(ds["events"].values[-1])
    print(f"lattice: {n} events in {wall:.2f} s ({n / wall:.3g} events/s) -> {args.out}")
    return 0
