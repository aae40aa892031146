"""``mesofoam run [SCENE]``: the multiscale pipeline of a scene (the packaged default scene if none).

Stages: calibrate (if the scene has ``[calibrate]``) → lattice → analysis (``mesofoam.pipeline``).
The whole scene is validated before any work starts (``mesofoam.scene``): a bad key is one line on
stderr and exit status 2, and nothing is written.
"""
from __future__ import annotations

from importlib import resources


def default_scene() -> str:
    """The default scene (``runs/default.toml``, installed with the package as ``mesofoam.runs``)."""
    return str(resources.files("mesofoam.runs") / "default.toml")


def register(sub):
    p = sub.add_parser("run", help="run a scene: calibrate -> lattice -> analysis (default: runs/default.toml)",
                       description=__doc__.splitlines()[0])
    p.add_argument("scene", nargs="?", default=None, help="scene file (TOML); default: runs/default.toml")
    p.add_argument("--out", default=None, help="output folder (default: the scene's output, else out/NAME)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars on stderr")
    p.set_defaults(func=_run)


def _run(args) -> int:
    from ..core.errors import SceneError
    from ..pipeline import run
    from ..scene import load

    path = args.scene or default_scene()
    scene = load(path)
    if not scene.stages:
        study = "multiscale" if scene.multiscale is not None else "accuracy"
        raise SceneError(f"{path}: a study ([{study}]): run it with `mesofoam study {study} {path} --out DIR`")
    print(f"scene {path}: stages {' -> '.join(scene.stages)}", flush=True)
    run(scene, args.out, progress=not args.no_progress)
    return 0
