"""``mesofoam run [SCENE]``: the multiscale pipeline of a scene (``runs/default.toml`` by default).

Stages: calibrate (if the scene has ``[calibrate]``) → lattice → analysis (``mesofoam.pipeline``).
The whole scene is validated before any work starts (``mesofoam.scene``): a bad key is one line on
stderr and exit status 2, and nothing is written.
"""
from __future__ import annotations

from pathlib import Path

DEFAULT_SCENE = Path(__file__).resolve().parents[2] / "runs" / "default.toml"


def register(sub):
    p = sub.add_parser("run", help="run a scene: calibrate -> lattice -> analysis (default: runs/default.toml)",
                       description=__doc__.splitlines()[0])
    p.add_argument("scene", nargs="?", default=str(DEFAULT_SCENE), help="scene file (TOML)")
    p.add_argument("--out", default=None, help="output folder (default: the scene's output, else out/NAME)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars on stderr")
    p.set_defaults(func=_run)


def _run(args) -> int:
    from ..pipeline import run
    from ..scene import load

    from ..core.errors import SceneError

    scene = load(args.scene)
    if not scene.stages:
        raise SceneError(f"{args.scene}: an [accuracy] study: run it with `mesofoam study accuracy {args.scene}`")
    print(f"scene {args.scene}: stages {' -> '.join(scene.stages)}", flush=True)
    run(scene, args.out, progress=not args.no_progress)
    return 0
