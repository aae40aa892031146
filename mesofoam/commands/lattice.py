"""``mesofoam lattice SCENE --out OUT.nc``: run the mesoscale lattice of a scene's ``[lattice]`` table.

The scene is read by the one loader (``mesofoam.scene``): the same seed and material as ``mesofoam run``.
A scene whose lattice reads the calibration its ``[calibrate]`` table makes needs ``--calibration FILE``
(the ``calibration.nc`` of ``mesofoam calibrate`` or ``mesofoam run``).
"""
from __future__ import annotations

import time

from ._args import add_checkpoint_options, interrupted_message, make_control, scene_command, scene_with, whole


def register(subparsers):
    p = scene_command(subparsers, "lattice", "run the mesoscale force-dipole lattice of a scene", __doc__,
                      "TOML scene file with a [lattice] table", run,
                      epilog="Also: mesofoam lattice draw OUT.nc --out field.png [--animate] (mesofoam lattice draw --help)")
    p.add_argument("--out", required=True, help="output netCDF file (written atomically)")
    p.add_argument("--seed", type=whole(0, name="--seed"), default=None, help="override the scene's seed")
    p.add_argument("--calibration", default=None, metavar="FILE",
                   help="calibration.nc to read (for a scene whose [lattice] reads its [calibrate] stage)")
    add_checkpoint_options(p, "events (at the next block boundary)")
    register_draw(p)


def run(args) -> int:
    import dataclasses

    from ..core.errors import InputError
    from ..lattice.params import Calibration

    scene = scene_with(args.scene, "lattice", "add one (docs/scenes.md) to run the lattice")
    setup = scene.lattice
    cal = None
    if args.calibration is not None:
        if setup.calibration is not None:
            raise InputError(f"--calibration: {args.scene} already names lattice.calibration")
        cal = Calibration.read(args.calibration)
    elif scene.calibrate is not None:
        raise InputError(f"{args.scene}: its [lattice] reads the calibration of its [calibrate] table: give "
                         "--calibration FILE (from `mesofoam calibrate`) or run the whole scene with `mesofoam run`")
    if args.seed is not None:
        setup = dataclasses.replace(setup, run=dataclasses.replace(setup.run, seed=args.seed))
    c = setup.run
    print(f"lattice {args.scene}: L = {c.L}, {c.n_events} events, sigma = {c.sigma:g} T/sqrt(A) ({c.control} "
          f"control), effects {', '.join(e.name for e in setup.effects)}, seed {c.seed}", flush=True)
    from ..core.checkpoint import interrupts
    from ..core.io import provenance, write_dataset
    from ..lattice.engine import run_fingerprint
    from ..pipeline import run_lattice
    control = make_control(args, "lattice", run_fingerprint(setup.run, setup.params(cal), setup.effects))
    t0 = time.perf_counter()
    with interrupts(control):
        ds, _ = run_lattice(setup, cal, control=control, progress=not args.no_progress)
    wall = time.perf_counter() - t0
    ds.attrs.update(provenance(scene_file=scene.path, scene=scene.text, seed=setup.run.seed,
                               wall_time_s=round(wall, 3)))
    if control.resumed_from is not None:
        ds.attrs["resumed_from_events"] = control.resumed_from
    write_dataset(ds, args.out)
    n = int(ds["events"].values[-1])
    if not ds.attrs["complete"]:
        interrupted_message(f"{n} of {setup.run.n_events} events", args.out, control)
        return 130
    print(f"lattice: {n} events in {wall:.2f} s ({n / max(wall, 1e-9):.3g} events/s) -> {args.out}")
    return 0


# ------------------------------------------------------------------------------- lattice draw (#16)
def register_draw(p):
    """``mesofoam lattice draw OUT.nc --out PIC``: a first word ``draw`` goes to its own parser, any other
    is the scene of a run (so ``mesofoam lattice SCENE --out X`` is unchanged)."""
    d = type(p)(prog=f"{p.prog} draw", description="maps of a lattice run's stored stress field (sigma_xy "
                "and (sxx - syy)/2) with the events of the last window marked; --animate: a movie over the "
                "snapshots")
    d.add_argument("file", help="lattice Dataset with field snapshots (effect field_snapshots)")
    d.add_argument("--out", required=True, help="picture (.png, .svg, .pdf) or, with --animate, movie (.mp4, .gif)")
    d.add_argument("--snapshot", type=int, default=None, help="which snapshot (default the last)")
    d.add_argument("--animate", action="store_true", help="a movie over all snapshots instead")
    d.add_argument("--events", type=int, default=400, metavar="N",
                   help="mark at most the last N events of each window (default 400)")
    d.add_argument("--fps", type=float, default=4, help="movie frames per second (default 4)")
    d.add_argument("--dpi", type=float, default=None, help="resolution (default 120, movies 80)")
    d.set_defaults(func=draw)
    scene_parser = type(p)

    class LatticeParser(scene_parser):
        def parse_known_args(self, args=None, namespace=None):
            if args and args[0] == "draw":
                return d.parse_known_args(args[1:], namespace)
            return super().parse_known_args(args, namespace)

    p.__class__ = LatticeParser


def draw(args) -> int:
    from ..core.errors import InputError

    if args.snapshot is not None and args.animate:
        raise InputError("--snapshot draws one snapshot; --animate shows them all: give one of the two")
    if args.events < 0:
        raise InputError(f"--events must be >= 0, got {args.events}")
    dpi = args.dpi or (80 if args.animate else 120)
    if not 10 <= dpi <= 1200 or not 0.1 <= args.fps <= 120:
        raise InputError(f"--dpi must be in [10, 1200] and --fps in [0.1, 120], got {dpi:g} and {args.fps:g}")
    print(f"lattice draw {args.file} -> {args.out}", flush=True)
    from ..lattice.draw import animate_field, draw_field

    if args.animate:
        from ..core.drawing import movie_note

        print(movie_note(args.out, *animate_field(args.file, args.out, max_events=args.events, fps=args.fps,
                                                  dpi=dpi)))
    else:
        path = draw_field(args.file, args.out, snapshot=args.snapshot, max_events=args.events, dpi=dpi)
        print(f"wrote {path}")
    return 0
