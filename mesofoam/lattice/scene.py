"""The ``[lattice]`` table of a TOML scene, validated (to be folded into the general scene module, #6).

    [lattice]
    L = 256                   # sites per side
    n_events = 100000         # coarsening events
    sigma = 0.01              # imposed σ_xy (control = "stress") or initial σ_xy (control = "strain"), T/sqrt(A)
    control = "stress"        # "stress" (creep) | "strain" (relaxation): the q = 0 mode
    seed = 1                  # SeedSequence entropy
    series_points = 200       # rows of the time series
    event_table_every = 1     # keep every n-th event in the table (0: none); decimate long runs
    effects = ["coarsening_events", "stress_bias", "elastic_interactions"]
    calibration = "calibration.nc"   # optional, relative to the scene file

    [lattice.material]        # LatticeParams fields; override the calibration file
    G = 0.42
    ...

    [lattice.elastic_interactions]   # options of a named effect (see mesofoam.lattice.effects)
    kernel = "fd"

Every key is checked; an unknown key is an error that names it and lists what is allowed.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

from ..core.errors import InputError, SceneError
from .effects import EFFECTS, Effect, build_effects
from .engine import Engine, RunConfig
from .params import LatticeParams

RUN_KEYS = [f.name for f in fields(RunConfig)]
TABLE_KEYS = RUN_KEYS + ["effects", "calibration", "material"] + list(EFFECTS)


@dataclass
class LatticeScene:
    config: RunConfig
    params: LatticeParams
    effects: list[Effect]
    text: str = ""
    path: str = ""

    def engine(self) -> Engine:
        return Engine(self.config, self.params, self.effects)


def parse(table: dict, base: Path | None = None, text: str = "", path: str = "") -> LatticeScene:
    """Validate a ``[lattice]`` table (a dict) into config, parameters and effect objects."""
    if not isinstance(table, dict):
        raise SceneError("[lattice] must be a table")
    for key in table:
        if key not in TABLE_KEYS:
            raise SceneError(f"[lattice] unknown key {key!r}; allowed: {', '.join(TABLE_KEYS)}")
    names = table.get("effects")
    if not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
        raise SceneError("[lattice] effects must be a list of effect names; allowed: "
                         + ", ".join(EFFECTS))
    effect_tables = {k: v for k, v in table.items() if k in EFFECTS}
    for k, v in effect_tables.items():
        if not isinstance(v, dict):
            raise SceneError(f"[lattice] {k} must be a table [lattice.{k}] of its options")
    effects = build_effects(names, effect_tables)
    try:
        config = RunConfig(**{k: table[k] for k in RUN_KEYS if k in table})
    except TypeError as exc:
        raise SceneError(f"[lattice] {exc}") from None
    material = table.get("material", {})
    if not isinstance(material, dict):
        raise SceneError("[lattice] material must be a table [lattice.material]")
    allowed = LatticeParams.names()
    for key in material:
        if key not in allowed:
            raise SceneError(f"[lattice.material] unknown key {key!r}; allowed: {', '.join(allowed)}")
    material = LatticeParams.clean(material)
    if "calibration" in table:
        cal = Path(table["calibration"])
        if base is not None and not cal.is_absolute():
            cal = base / cal
        params = LatticeParams.from_calibration(cal, material)
    else:
        params = LatticeParams(**material)
    return LatticeScene(config, params, effects, text=text, path=path)


def load(path) -> LatticeScene:
    """Read a TOML scene file and validate its ``[lattice]`` table."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such scene file: {path}")
    text = path.read_text()
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from None
    if "lattice" not in doc:
        raise SceneError(f"{path}: no [lattice] table")
    return parse(doc["lattice"], base=path.parent, text=text, path=str(path))
