"""``mesofoam run [SCENE]``: run a scene (``runs/default.toml`` by default).

Until the full multiscale pipeline (issue #6) exists, a scene's ``[foam]`` table is run: a periodic
Voronoi foam is generated, relaxed to exact equilibrium with T1s, and its Dataset is written.
"""
from __future__ import annotations

import tomllib
from pathlib import Path

from ..errors import SceneError

DEFAULT_SCENE = Path(__file__).resolve().parents[2] / "runs" / "default.toml"

_FOAM_KEYS = {
    "bubbles": (int, lambda v: 10 <= v <= 100_000, "a whole number from 10 to 100000"),
    "seed": (int, lambda v: v >= 0, "a whole number >= 0"),
    "areas": (str, lambda v: v in ("equal", "voronoi", "polydisperse"), "'equal', 'voronoi' or 'polydisperse'"),
    "polydispersity": ((int, float), lambda v: 0 <= v <= 2, "a number from 0 to 2"),
    "lc": ((int, float), lambda v: 0 < v < 1, "a number in (0, 1), units sqrt<A>"),
}
_TOP_KEYS = {"name", "output", "foam", "lattice"}


def register(sub):
    p = sub.add_parser("run", help="run a scene (default: runs/default.toml)")
    p.add_argument("scene", nargs="?", default=str(DEFAULT_SCENE))
    p.add_argument("--out", default=None, help="output folder (default: the scene's output, else out/NAME)")
    p.set_defaults(func=_run)


def load_scene(path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise SceneError(f"no such scene file: {path}")
    try:
        scene = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from None
    unknown = set(scene) - _TOP_KEYS
    if unknown:
        raise SceneError(f"{path}: unknown key {sorted(unknown)[0]!r}; allowed: {', '.join(sorted(_TOP_KEYS))}")
    foam = scene.get("foam", {})
    if not isinstance(foam, dict):
        raise SceneError(f"{path}: [foam] must be a table")
    for k, v in foam.items():
        if k not in _FOAM_KEYS:
            raise SceneError(f"{path}: unknown key foam.{k}; allowed: {', '.join(sorted(_FOAM_KEYS))}")
        typ, ok, allowed = _FOAM_KEYS[k]
        if isinstance(v, bool) or not isinstance(v, typ) or not ok(v):
            raise SceneError(f"{path}: foam.{k} = {v!r} is not allowed; expected {allowed}")
    return scene


def _run(args) -> int:
    from calibrate.foam.dataset import foam_dataset
    from calibrate.foam.generate import voronoi_foam
    from calibrate.foam.relax import relax
    from mesofoam.io import provenance, write_dataset

    scene = load_scene(args.scene)
    name = scene.get("name", Path(args.scene).stem)
    out = Path(args.out or scene.get("output", f"out/{name}"))
    fs = {"bubbles": 100, "seed": 0, "areas": "equal", "polydispersity": 0.0, "lc": 0.05, **scene.get("foam", {})}
    print(f"scene {args.scene}: relaxing a {fs['bubbles']}-bubble Voronoi foam (seed {fs['seed']})", flush=True)
    foam = voronoi_foam(fs["bubbles"], fs["seed"], areas=fs["areas"], polydispersity=float(fs["polydispersity"]))
    res = relax(foam, lc=float(fs["lc"]))
    ds = foam_dataset(foam, **provenance(scene=Path(args.scene).read_text(), seed=fs["seed"], t1_count=len(res.t1s)))
    path = write_dataset(ds, out / "foam.nc")
    print(f"E/N = {float(ds.energy) / foam.n_bubbles:.10f} T sqrt<A>, {len(res.t1s)} T1s, "
          f"max force residual {float(ds.max_force_residual):.1e}")
    print(f"results: {path}")
    return 0
