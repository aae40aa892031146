"""Argument types and options the subcommands share (one place, so every command says the same)."""
from __future__ import annotations

import argparse
import math
import os
import sys

from ..core.errors import InputError


def whole(lo: int | None = None, hi: int | None = None, name: str = "value"):
    """An argparse type: a whole number in [lo, hi]."""
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            rng = f"from {lo} to {hi}" if lo is not None and hi is not None else (f">= {lo}" if lo is not None
                                                                                 else f"<= {hi}")
            raise argparse.ArgumentTypeError(f"{name} must be a whole number {rng}, got {v}")
        return v
    return parse


def finite(text):
    """An argparse type: a finite number."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def positive(text):
    """An argparse type: a finite number > 0."""
    v = finite(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return v


def add_checkpoint_options(p, unit: str):
    """--checkpoint FILE, --checkpoint-every N (``unit``), --checkpoint-seconds S."""
    p.add_argument("--checkpoint", default=None, metavar="FILE",
                   help="checkpoint file: resumed from if it exists, rewritten atomically at the cadence")
    p.add_argument("--checkpoint-every", type=whole(1, name="--checkpoint-every"), default=0, metavar="N",
                   help=f"checkpoint every N {unit}")
    p.add_argument("--checkpoint-seconds", type=positive, default=0.0, metavar="S",
                   help="checkpoint every S seconds of wall time")


def scene_command(sub, name: str, help: str, doc: str, scene_help: str, func, **parser):
    """A subcommand that reads a scene: its parser with the positional ``scene``, ``--no-progress`` and
    ``func`` (the caller adds the rest); ``doc`` is the command module's docstring (its first line
    becomes the description)."""
    p = sub.add_parser(name, help=help, description=doc.splitlines()[0], **parser)
    p.add_argument("scene", help=scene_help)
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=func)
    return p


def add_workers_options(p, what: str):
    p.add_argument("--workers", type=whole(1, 1024, "--workers"), default=None,
                   help=f"LocalCluster processes (default: {what})")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address (default: a LocalCluster)")


def make_control(args, kind: str, fingerprint: str, types=(), expect=None):
    """The RunControl of a command's checkpoint options (``types``: the classes its state may hold;
    ``expect``: its check of a loaded state)."""
    from ..core.checkpoint import RunControl

    if args.checkpoint is None and (args.checkpoint_every or args.checkpoint_seconds):
        raise InputError("--checkpoint-every/--checkpoint-seconds need --checkpoint FILE")
    if args.checkpoint is not None and os.path.abspath(args.checkpoint) == os.path.abspath(args.out):
        raise InputError("--checkpoint must be another file than --out")
    return RunControl(args.checkpoint, args.checkpoint_every, args.checkpoint_seconds, kind=kind,
                      fingerprint=fingerprint, types=types, expect=expect)


def interrupted_message(what: str, out: str, control) -> None:
    tail = f"; resume with --checkpoint {control.path}" if control.path is not None else ""
    sys.stderr.write(f"mesofoam: interrupted after {what}: partial result (complete = 0) written to "
                     f"{out}{tail}\n")


def scene_with(path, table: str, hint: str):
    """The scene of ``path`` (``mesofoam.scene.load``), which must have the table ``table``."""
    from ..core.errors import SceneError
    from ..scene import load

    scene = load(path)
    if getattr(scene, table) is None:
        raise SceneError(f"{path}: no [{table}] table; {hint}")
    return scene


def out_folder(path) -> "os.PathLike":
    """An output folder that may not exist yet but must not be a file."""
    from pathlib import Path

    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder")
    return out
