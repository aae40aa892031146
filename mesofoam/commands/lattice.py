"""``mesofoam lattice SCENE --out OUT.nc``: run the mesoscale lattice of a scene's ``[lattice]`` table."""
from __future__ import annotations

import sys
import time

from ..core.errors import InputError


def _count(text):
    import argparse

    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"expected a whole number > 0, got {v}")
    return v


def _seconds(text):
    import argparse
    import math

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a finite number of seconds > 0, got {text!r}")
    return v


def add_checkpoint_options(p, unit: str):
    """--checkpoint FILE, --checkpoint-every N (``unit``), --checkpoint-seconds S."""
    p.add_argument("--checkpoint", default=None, metavar="FILE",
                   help="checkpoint file: resumed from if it exists, rewritten atomically at the cadence")
    p.add_argument("--checkpoint-every", type=_count, default=0, metavar="N",
                   help=f"checkpoint every N {unit}")
    p.add_argument("--checkpoint-seconds", type=_seconds, default=0.0, metavar="S",
                   help="checkpoint every S seconds of wall time")


def make_control(args, kind: str, fingerprint: str):
    from ..core.checkpoint import RunControl

    if args.checkpoint is None and (args.checkpoint_every or args.checkpoint_seconds):
        raise InputError("--checkpoint-every/--checkpoint-seconds need --checkpoint FILE")
    if args.checkpoint is not None:
        import os

        if os.path.abspath(args.checkpoint) == os.path.abspath(args.out):
            raise InputError("--checkpoint must be another file than --out")
    return RunControl(args.checkpoint, args.checkpoint_every, args.checkpoint_seconds, kind=kind,
                      fingerprint=fingerprint)


def interrupted_message(what: str, out: str, control) -> None:
    tail = f"; resume with --checkpoint {control.path}" if control.path is not None else ""
    sys.stderr.write(f"mesofoam: interrupted after {what}: partial result (complete = 0) written to "
                     f"{out}{tail}\n")


def register(subparsers):
    p = subparsers.add_parser("lattice", help="run the mesoscale force-dipole lattice of a scene",
                              description=__doc__.splitlines()[0],
                              epilog="Also: mesofoam lattice draw OUT.nc --out field.png [--animate] "
                                     "(mesofoam lattice draw --help)")
    p.add_argument("scene", help="TOML scene file with a [lattice] table")
    p.add_argument("--out", required=True, help="output netCDF file (written atomically)")
    p.add_argument("--seed", type=int, default=None, help="override the scene's seed")
    add_checkpoint_options(p, "events (at the next block boundary)")
    p.set_defaults(func=run)
    register_draw(p)


def run(args) -> int:
    import dataclasses

    from ..core.checkpoint import interrupts
    from ..core.io import provenance, write_dataset
    from ..lattice.scene import load

    scene = load(args.scene)
    if args.seed is not None:
        if args.seed < 0:
            raise InputError(f"--seed must be >= 0, got {args.seed}")
        scene.config = dataclasses.replace(scene.config, seed=args.seed)
    engine = scene.engine()
    control = make_control(args, "lattice", engine.fingerprint())
    t0 = time.perf_counter()
    with interrupts(control):
        ds = engine.run(control)
    wall = time.perf_counter() - t0
    ds.attrs.update(provenance(scene_file=scene.path, scene=scene.text, seed=scene.config.seed,
                               wall_time_s=round(wall, 3)))
    if control.resumed_from is not None:
        ds.attrs["resumed_from_events"] = control.resumed_from
    write_dataset(ds, args.out)
    n = int(ds["events"].values[-1])
    if not ds.attrs["complete"]:
        interrupted_message(f"{n} of {scene.config.n_events} events", args.out, control)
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
    from ..lattice.draw import animate_field, draw_field

    if args.snapshot is not None and args.animate:
        raise InputError("--snapshot draws one snapshot; --animate shows them all: give one of the two")
    if args.events < 0:
        raise InputError(f"--events must be >= 0, got {args.events}")
    dpi = args.dpi or (80 if args.animate else 120)
    if not 10 <= dpi <= 1200 or not 0.1 <= args.fps <= 120:
        raise InputError(f"--dpi must be in [10, 1200] and --fps in [0.1, 120], got {dpi:g} and {args.fps:g}")
    if args.animate:
        path, writer, n = animate_field(args.file, args.out, max_events=args.events, fps=args.fps, dpi=dpi)
        how = "ffmpeg" if writer == "ffmpeg" else "Pillow, as GIF" + (
            "" if str(args.out).lower().endswith(".gif") else ": ffmpeg is not installed")
        print(f"wrote {path}: {n} frames with {how}")
    else:
        path = draw_field(args.file, args.out, snapshot=args.snapshot, max_events=args.events, dpi=dpi)
        print(f"wrote {path}")
    return 0
