"""The ``[calibrate]`` table of a TOML scene, validated strictly (to be folded into the general scene module).

    [calibrate]
    samples = 10                  # independent foams (Voronoi seeds), >= 2
    bubbles = 400                 # bubbles per foam
    stress_fractions = [-0.25, 0.0, 0.25]   # imposed stresses over sigma_y, in (-1, 1); >= 2 distinct
    until_bubbles = 200           # each creep run coarsens until this many bubbles remain
    seed = 1                      # entropy of the SeedSequence spawned once per sample
    areas = "voronoi"             # target areas: "voronoi" | "equal" | "polydisperse"
    polydispersity = 0.0          # std(A)/<A> with areas = "polydisperse"
    lc = 0.05                     # T1 length threshold, sqrt(A)
    t2_area = 0.001               # T2 area threshold, A
    ramp_strain = 1.0             # strain ramp for G and sigma_y
    ramp_step = 0.02
    n_boot = 400                  # bootstrap draws over samples for the uncertainties
    workers = 2                   # LocalCluster processes (ignored with a scheduler)
    scheduler = ""                # a Dask scheduler address ("" = a LocalCluster)
    figures = true                # write the PNG figures

Every key is optional (defaults above); an unknown key or a bad value is a SceneError that names the
key and says what is allowed.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

from mesofoam.core.errors import SceneError


def _num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _int(v):
    return isinstance(v, int) and not isinstance(v, bool)


@dataclass(frozen=True)
class CalibrateConfig:
    samples: int = 10
    bubbles: int = 400
    stress_fractions: tuple = (-0.25, 0.0, 0.25)
    until_bubbles: int = 200
    seed: int = 1
    areas: str = "voronoi"
    polydispersity: float = 0.0
    lc: float = 0.05
    t2_area: float = 1e-3
    ramp_strain: float = 1.0
    ramp_step: float = 0.02
    n_boot: int = 400
    workers: int = 2
    scheduler: str = ""
    figures: bool = True


#: key: (check, what is allowed)
SCHEMA = {
    "samples": (lambda v: _int(v) and 2 <= v <= 10_000, "a whole number from 2 to 10000"),
    "bubbles": (lambda v: _int(v) and 10 <= v <= 100_000, "a whole number from 10 to 100000"),
    "stress_fractions": (lambda v: isinstance(v, list) and len(set(v)) >= 2
                         and all(_num(x) and -1 < x < 1 for x in v),
                         "a list of two or more different numbers in (-1, 1) (fractions of sigma_y)"),
    "until_bubbles": (lambda v: _int(v) and v >= 3, "a whole number >= 3, below bubbles"),
    "seed": (lambda v: _int(v) and v >= 0, "a whole number >= 0"),
    "areas": (lambda v: v in ("voronoi", "equal", "polydisperse"), "'voronoi', 'equal' or 'polydisperse'"),
    "polydispersity": (lambda v: _num(v) and 0 <= v <= 2, "a number from 0 to 2"),
    "lc": (lambda v: _num(v) and 0 < v < 1, "a number in (0, 1), units sqrt(A)"),
    "t2_area": (lambda v: _num(v) and 0 < v < 0.5, "a number in (0, 0.5), units A"),
    "ramp_strain": (lambda v: _num(v) and 0 < v <= 5, "a number in (0, 5]"),
    "ramp_step": (lambda v: _num(v) and 0 < v <= 0.1, "a number in (0, 0.1]"),
    "n_boot": (lambda v: _int(v) and 50 <= v <= 100_000, "a whole number from 50 to 100000"),
    "workers": (lambda v: _int(v) and 1 <= v <= 1024, "a whole number from 1 to 1024"),
    "scheduler": (lambda v: isinstance(v, str), "a Dask scheduler address such as 'tcp://host:8786', or ''"),
    "figures": (lambda v: isinstance(v, bool), "true or false"),
}
assert set(SCHEMA) == {f.name for f in fields(CalibrateConfig)}

#: top-level keys of a calibration scene (tables of other stages are allowed and not run here)
TOP_KEYS = ("name", "output", "calibrate", "foam", "lattice")


def parse(table, where: str = "[calibrate]") -> CalibrateConfig:
    """Validate a ``[calibrate]`` table (a dict) into a CalibrateConfig."""
    if not isinstance(table, dict):
        raise SceneError(f"{where} must be a table")
    for key, value in table.items():
        if key not in SCHEMA:
            raise SceneError(f"{where} unknown key {key!r}; allowed: {', '.join(SCHEMA)}")
        ok, allowed = SCHEMA[key]
        if not ok(value):
            raise SceneError(f"{where} {key} = {value!r} is not allowed; expected {allowed}")
    values = dict(table)
    if "stress_fractions" in values:
        values["stress_fractions"] = tuple(float(x) for x in values["stress_fractions"])
    for k in ("polydispersity", "lc", "t2_area", "ramp_strain", "ramp_step"):
        if k in values:
            values[k] = float(values[k])
    cfg = CalibrateConfig(**values)
    if not cfg.until_bubbles < cfg.bubbles:
        raise SceneError(f"{where} until_bubbles = {cfg.until_bubbles} must be below bubbles = {cfg.bubbles}")
    if cfg.areas != "polydisperse" and cfg.polydispersity != 0:
        raise SceneError(f"{where} polydispersity is only allowed with areas = \"polydisperse\"")
    return cfg


def load(path) -> tuple[CalibrateConfig, dict, str]:
    """Read a scene file: (config of its [calibrate] table, the whole scene, its text)."""
    path = Path(path)
    if not path.is_file():
        raise SceneError(f"no such scene file: {path}")
    text = path.read_text()
    try:
        scene = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from None
    for key in scene:
        if key not in TOP_KEYS:
            raise SceneError(f"{path}: unknown key {key!r}; allowed: {', '.join(TOP_KEYS)}")
    if "calibrate" not in scene:
        raise SceneError(f"{path}: no [calibrate] table (keys: {', '.join(SCHEMA)})")
    return parse(scene["calibrate"], f"{path}: [calibrate]"), scene, text
