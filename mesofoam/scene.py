"""One scene format for every stage: a TOML file (``runs/*.toml``), validated on load.

    name = "default"              # the scene's name (letters, digits, - _ .)
    output = "out/default"        # output folder (relative to the working directory)
    seed = 1                      # default seed of the stages; entropy of a sweep's SeedSequence

    [calibrate]                   # bubble-scale creep ensemble → calibration.nc (calibrate/scene.py)
    effects = ["coarsening", "imposed_stress", "t1_records"]   # bubble-scale effects (mesofoam.bubble)
    ...
    [lattice]                     # the mesoscale lattice (mesofoam/lattice/scene.py)
    ...
    [analysis]                    # creep rate, Eq. 7, compliance, event statistics, figures
    ...
    [sweep]                       # a grid of (calibrate →) lattice runs on Dask (mesofoam.sweep)
    seeds = 3
    [sweep.grid]
    "lattice.L" = [32, 64]
    "calibrate.bubbles" = [100, 200]   # with a [calibrate] table: one calibration per distinct table

Every table is checked before any work starts: an unknown key, a wrong type, a value out of range,
an unknown effect or a missing calibration file is a :class:`~mesofoam.core.errors.SceneError` of one line
that names the key and says what is allowed (exit status 2). The ``[calibrate]`` and ``[lattice]``
tables are validated by their own modules (``mesofoam.calibrate.scene``, ``mesofoam.lattice.scene``); this
module adds the top-level keys, ``[analysis]``, ``[sweep]``, the bubble-scale ``effects`` list and the
links between stages (with a ``[calibrate]`` table the lattice reads the calibration the pipeline
writes). ``python -m mesofoam.scene`` prints the reference of every key (``docs/scenes.md``).
"""
from __future__ import annotations

import copy
import dataclasses
import itertools
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .core.errors import InputError, MesofoamError, SceneError

# ------------------------------------------------------------------------------ small validators


def _int(v):
    return isinstance(v, int) and not isinstance(v, bool)


def _num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")

#: top-level keys: (check, allowed, unit, default, description)
TOP = {
    "name": (lambda v: isinstance(v, str) and bool(_NAME.match(v)),
             "a name of letters, digits, '-', '_', '.'", "", "the file's stem", "name of the scene"),
    "output": (lambda v: isinstance(v, str) and v.strip() != "", "a folder path", "", "out/NAME",
               "output folder, relative to the working directory"),
    "seed": (lambda v: _int(v) and v >= 0, "a whole number >= 0", "", 0,
             "default seed of the stages (lattice.seed, calibrate.seed when absent); a sweep's SeedSequence entropy"),
}
TABLES = ("calibrate", "lattice", "analysis", "sweep", "accuracy")


@dataclass(frozen=True)
class AnalysisConfig:
    """The ``[analysis]`` table: what the analysis stage computes from the lattice Dataset."""

    start: float = 0.5              # fraction of the run's duration before the creep-rate fit starts
    batches: int = 10               # batches of the batch-means error of the creep rate
    correlation_window: int = 100   # earlier events paired with each event in Q(r) (0: no Q(r))
    figures: bool = True            # write PNG figures


ANALYSIS = {  # key: (check, allowed, unit, description)
    "start": (lambda v: _num(v) and 0 <= v < 1, "a number in [0, 1)", "1",
              "the creep rate is fitted over t >= start * (duration of the run)"),
    "batches": (lambda v: _int(v) and 2 <= v <= 1000, "a whole number from 2 to 1000", "1",
                "batches of the batch-means standard error of the creep rate"),
    "correlation_window": (lambda v: _int(v) and 0 <= v <= 10_000, "a whole number from 0 to 10000", "events",
                           "earlier events paired with each event in the quadrupolar correlation Q(r); 0 = skip"),
    "figures": (lambda v: isinstance(v, bool), "true or false", "", "write PNG figures"),
}


@dataclass(frozen=True)
class SweepConfig:
    """The ``[sweep]`` table: a grid of lattice runs (``mesofoam.sweep``)."""

    grid: dict = field(default_factory=dict)   # dotted key -> list of values (in scene order)
    seeds: int = 1                             # replicas per grid point, each its own spawned seed
    workers: int = 2                           # LocalCluster worker processes
    scheduler: str = ""                        # Dask scheduler address ("" = a LocalCluster)


SWEEP = {  # key: (check, allowed, unit, description)
    "seeds": (lambda v: _int(v) and 1 <= v <= 100_000, "a whole number from 1 to 100000", "1",
              "replicas per grid point (dimension seed), each seeded from SeedSequence(seed).spawn"),
    "workers": (lambda v: _int(v) and 1 <= v <= 1024, "a whole number from 1 to 1024", "1",
                "LocalCluster worker processes (one thread each)"),
    "scheduler": (lambda v: isinstance(v, str), "a Dask scheduler address such as 'tcp://host:8786', or ''", "",
                  "run on this scheduler instead of a LocalCluster"),
    "grid": (lambda v: isinstance(v, dict) and len(v) > 0, "a table of dotted scene keys, each a list of values",
             "", "the grid: e.g. \"lattice.L\" = [32, 64], \"calibrate.bubbles\" = [100, 200]; dimensions size "
             "(lattice.L), stress (lattice.sigma), model (lattice.stress_model), others by key (lattice.material.chi: "
             "material_chi, calibrate.bubbles: calibrate_bubbles)"),
}

#: keys a sweep may set besides real [lattice] keys
SWEEP_PSEUDO = {
    "lattice.stress_model": ("mean_field | elastic_interactions",
                             "replaces the stress model in lattice.effects (dimension model)"),
    "lattice.events_per_site": ("a number > 0", "sets lattice.n_events = ceil(value * L^2)"),
}
#: [calibrate] keys a sweep may vary: the scalars that change the calibration. Not these: effects and
#: stress_fractions (lists: fixed by the [calibrate] table), workers and scheduler (a sweep's calibrations
#: run on the sweep's Dask cluster), figures (set it in [calibrate])
SWEEP_CALIBRATE = ("samples", "bubbles", "until_bubbles", "seed", "areas", "polydispersity", "lc", "t2_area",
                   "ramp_strain", "ramp_step", "n_boot")
_NOT_SWEPT = {
    "effects": "a list, fixed by the [calibrate] table", "stress_fractions": "a list, fixed by the [calibrate] table",
    "workers": "a sweep's calibrations run on the sweep's Dask cluster (sweep.workers)",
    "scheduler": "a sweep's calibrations run on the sweep's Dask cluster (sweep.scheduler)",
    "figures": "set it in the [calibrate] table",
}
#: dimension names of the combined Dataset for well-known keys
DIMS = {"lattice.L": "size", "lattice.sigma": "stress", "lattice.stress_model": "model"}
DEFAULT_CALIBRATION = "calibration.nc"


@dataclass
class Scene:
    """A validated scene. ``lattice_table`` is the raw (checked) table, re-read by :meth:`lattice_scene`."""

    name: str
    output: Path
    seed: int
    path: str = ""
    text: str = ""
    base: Path = Path(".")
    calibrate: object = None              # mesofoam.calibrate.scene.CalibrateConfig, or None
    bubble_effects: tuple = ()            # names (mesofoam.bubble) of the calibration's creep runs
    lattice_table: dict | None = None
    lattice: object = None                # mesofoam.lattice.scene.LatticeScene (validation result)
    analysis: AnalysisConfig = AnalysisConfig()
    sweep: SweepConfig | None = None
    accuracy: dict | None = None          # the [accuracy] study's settings (mesofoam.study.accuracy)

    @property
    def stages(self) -> list[str]:
        """The pipeline's stages for this scene (the accuracy study runs with ``mesofoam study``)."""
        return [s for s, on in (("calibrate", self.calibrate is not None),
                                ("lattice", self.lattice_table is not None),
                                ("analysis", self.lattice_table is not None)) if on]

    def lattice_scene(self, calibration: str | Path | None = None, table: dict | None = None):
        """The LatticeScene, reading ``calibration`` (the pipeline's calibration.nc) when given."""
        from .lattice import scene as lscene

        t = copy.deepcopy(table if table is not None else self.lattice_table)
        if calibration is not None:
            t["calibration"] = str(Path(calibration).resolve())
        return _lattice_parse(lscene, t, self.base, self.text, self.path)


def _where(path, key):
    return f"{path}: {key}" if path else key


def _lattice_parse(lscene, table, base, text, path, check_yield=True):
    try:
        ls = lscene.parse(table, base=base, text=text, path=str(path))
    except MesofoamError as exc:
        raise type(exc)(_one_line(f"{path}: {exc}" if path else str(exc))) from None
    c, p = ls.config, ls.params
    if check_yield and c.control == "stress" and abs(c.sigma) >= p.sigma_y:
        raise SceneError(f"{path + ': ' if path else ''}lattice.sigma = {c.sigma!r} is not allowed; creep needs "
                         f"|sigma| < sigma_y = {p.sigma_y:g} T/sqrt(A)")
    return ls


def _one_line(msg: str) -> str:
    return " ".join(str(msg).split())


def _check_table(table, schema, where):
    if not isinstance(table, dict):
        raise SceneError(f"{where} must be a table")
    for key, value in table.items():
        if key not in schema:
            raise SceneError(f"{where} unknown key {key!r}; allowed: {', '.join(schema)}")
        ok, allowed = schema[key][0], schema[key][1]
        if not ok(value):
            raise SceneError(f"{where} {key} = {value!r} is not allowed; expected {allowed}")


def _calibrate_module():
    try:
        from mesofoam.calibrate import scene as cscene
    except ImportError:
        return None
    return cscene if hasattr(cscene, "parse") else None


def _parse_calibrate(table, where, seed):
    from .calibrate import effects as bubble

    if not isinstance(table, dict):
        raise SceneError(f"{where} must be a table")
    table = dict(table)
    names = table.pop("effects", list(bubble.DEFAULT))
    effects = bubble.build_effects(names, f"{where} effects")
    bubble.check_for_calibration(effects, f"{where} effects")
    cscene = _calibrate_module()
    if cscene is None:
        raise SceneError(f"{where}: the calibration stage (mesofoam.calibrate.scene) is not installed")
    table.setdefault("seed", seed)
    try:
        return cscene.parse(table, where), tuple(names)
    except SceneError as exc:  # the effects key is ours: list it among the allowed keys
        msg = str(exc)
        raise SceneError(msg + ", effects" if "unknown key" in msg and "allowed:" in msg else msg) from None


def _parse_sweep(table, where, lattice_table, path, base, text, calibrate=None):
    from .lattice import scene as lscene
    from .lattice.engine import RunConfig

    _check_table(table, SWEEP, where)
    if lattice_table is None:
        raise SceneError(f"{where} needs a [lattice] table to sweep over")
    grid = _flatten(table.get("grid"), "")
    if not grid:
        raise SceneError(f"{where} grid = {{}} is not allowed; expected {SWEEP['grid'][1]}")
    for key, values in grid.items():
        head, _, name = key.partition(".")
        if head not in ("lattice", "calibrate") or not name:
            raise SceneError(f"{where}.grid key {key!r} is not allowed; sweeps vary [lattice] and [calibrate] keys "
                             "(e.g. lattice.L, lattice.sigma, lattice.material.chi, lattice.stress_model, "
                             "calibrate.bubbles)")
        if head == "calibrate":
            if calibrate is None:
                raise SceneError(f"{where}.grid key {key!r} needs a [calibrate] table: each grid point runs the "
                                 "calibration of its [calibrate] table, then the lattice that reads it")
            if name not in SWEEP_CALIBRATE:
                why = _NOT_SWEPT.get(name, f"[calibrate] has no key {name!r}")
                raise SceneError(f"{where}.grid key {key!r} is not allowed ({why}); calibrate keys a sweep can "
                                 f"vary: {', '.join(SWEEP_CALIBRATE)}")
        if not (isinstance(values, list) and values):
            raise SceneError(f"{where}.grid {key} = {values!r} is not allowed; expected a non-empty list of values")
        if any(isinstance(v, (list, dict)) for v in values) or len(set(map(repr, values))) != len(values):
            raise SceneError(f"{where}.grid {key}: values must be distinct scalars, got {values!r}")
        if key == "lattice.stress_model" and not set(values) <= {"mean_field", "elastic_interactions"}:
            raise SceneError(f"{where}.grid {key} = {values!r} is not allowed; expected values from "
                             "mean_field, elastic_interactions")
        if key == "lattice.events_per_site" and not all(_num(v) and v > 0 for v in values):
            raise SceneError(f"{where}.grid {key} = {values!r} is not allowed; expected numbers > 0")
        if key == "lattice.seed":
            raise SceneError(f"{where}.grid lattice.seed is not allowed: seeds come from sweep.seeds "
                             "(one SeedSequence spawned per task)")
    if "lattice.events_per_site" in grid and "lattice.n_events" in grid:
        raise SceneError(f"{where}.grid: give lattice.events_per_site or lattice.n_events, not both")
    cfg = SweepConfig(grid=grid, **{k: v for k, v in table.items() if k != "grid"})
    # every grid point must be a valid [lattice] table, and [calibrate] table (checked now, before any work)
    cache, cal_cache = {}, set()
    for point in grid_points(cfg):
        lpoint = {k: v for k, v in point.items() if k.startswith("lattice.")}
        cpoint = {k: v for k, v in point.items() if k.startswith("calibrate.")}
        label = f"{where}.grid point " + ", ".join(f"{k}={v!r}" for k, v in point.items())
        if cpoint and repr(cpoint) not in cal_cache:
            cal_cache.add(repr(cpoint))
            calibrate_overrides(calibrate, cpoint, f"{label}: [calibrate]")
        t = apply_overrides(lattice_table, lpoint, seed=0)
        key = repr(sorted((k, repr(v)) for k, v in t.items()))
        if key not in cache:
            try:
                RunConfig(**{k: t[k] for k in (f.name for f in dataclasses.fields(RunConfig)) if k in t})
            except TypeError as exc:
                raise SceneError(f"{path}: {where}.grid: {exc}") from None
            except MesofoamError as exc:
                raise SceneError(_one_line(f"{label}: {exc}")) from None
            cache[key] = _lattice_parse(lscene, t, base, text, label)  # label: names the file already
    return cfg


def calibrate_overrides(cfg, point: dict, where: str = "[calibrate]"):
    """The CalibrateConfig of a grid point: ``cfg`` with the point's ``calibrate.*`` keys set, validated
    (a SceneError naming the key otherwise); ``cfg`` itself when the point sets none."""
    values = {k.split(".", 1)[1]: v for k, v in point.items() if k.startswith("calibrate.")}
    if cfg is None or not values:
        return cfg
    table = dataclasses.asdict(cfg)
    table["stress_fractions"] = list(table["stress_fractions"])
    table.update(values)
    cscene = _calibrate_module()
    return cscene.parse(table, where)


def _flatten(table, prefix):
    if not isinstance(table, dict):
        return {}
    out = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def grid_points(cfg: SweepConfig) -> list[dict]:
    """Every grid point as {dotted key: value}, in the scene's order (last key fastest)."""
    keys = list(cfg.grid)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(cfg.grid[k] for k in keys))]


def apply_overrides(lattice_table: dict, point: dict, seed: int | None = None) -> dict:
    """A copy of ``lattice_table`` with the dotted ``lattice.*`` keys of ``point`` set (and the seed);
    the point's ``calibrate.*`` keys are not the lattice's (:func:`calibrate_overrides`)."""
    t = copy.deepcopy(lattice_table)
    eps = None
    for key, value in point.items():
        if not key.startswith("lattice."):
            continue
        parts = key.split(".")[1:]
        if parts == ["stress_model"]:
            t["effects"] = [value if e in ("mean_field", "elastic_interactions") else e for e in t["effects"]]
            if value == "mean_field":
                for name in ("elastic_interactions", "field_snapshots"):
                    t.pop(name, None)
                t["effects"] = [e for e in t["effects"] if e != "field_snapshots"]
            continue
        if parts == ["events_per_site"]:
            eps = value
            continue
        node = t
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise SceneError(f"sweep key {key}: {p} is not a table")
        node[parts[-1]] = value
    if eps is not None:
        t["n_events"] = int(math.ceil(eps * t.get("L", 64) ** 2))
    if seed is not None:
        t["seed"] = seed
    return t


# ------------------------------------------------------------------------------------------- load
def parse(doc: dict, path: str | Path = "", text: str = "", base: Path | None = None) -> Scene:
    """Validate a scene given as a dict (the parsed TOML)."""
    where = str(path)
    p = f"{where}: " if where else ""
    base = Path(base) if base is not None else (Path(where).parent if where else Path("."))
    allowed = list(TOP) + list(TABLES)
    for key, value in doc.items():
        if key not in allowed:
            raise SceneError(f"{p}unknown key {key!r}; allowed: {', '.join(allowed)}")
        if key in TOP:
            ok, what = TOP[key][0], TOP[key][1]
            if not ok(value):
                raise SceneError(f"{p}{key} = {value!r} is not allowed; expected {what}")
        elif not isinstance(value, dict):
            raise SceneError(f"{p}{key} must be a table [{key}]")
    name = doc.get("name", Path(where).stem if where else "scene")
    seed = doc.get("seed", 0)
    scene = Scene(name=name, output=Path(doc.get("output", f"out/{name}")), seed=seed, path=where,
                  text=text, base=base)
    if "calibrate" in doc:
        try:
            scene.calibrate, scene.bubble_effects = _parse_calibrate(doc["calibrate"], f"{p}[calibrate]", seed)
        except MesofoamError as exc:
            raise SceneError(_one_line(str(exc))) from None
    if "lattice" in doc:
        from .lattice import scene as lscene

        table = copy.deepcopy(doc["lattice"])
        if not isinstance(table, dict):
            raise SceneError(f"{p}[lattice] must be a table")
        table.setdefault("seed", seed)
        if "calibration" in table:
            if scene.calibrate is not None:
                raise SceneError(f"{p}lattice.calibration is not allowed with a [calibrate] table: the "
                                 "lattice reads the calibration.nc the pipeline writes")
            cal = table["calibration"]
            if not isinstance(cal, str):
                raise SceneError(f"{p}lattice.calibration = {cal!r} is not allowed; expected a file path")
            f = Path(cal) if Path(cal).is_absolute() else base / cal
            if not f.is_file():
                raise SceneError(f"{p}lattice.calibration = {cal!r}: no such file ({f}); run "
                                 "`mesofoam calibrate` first or add a [calibrate] table")
            table["calibration"] = str(f.resolve())
        scene.lattice_table = table
        # with [calibrate], validated now with the material alone (sigma_y unknown), re-read at run time
        scene.lattice = _lattice_parse(lscene, table, base, text, where, check_yield=scene.calibrate is None)
    if "analysis" in doc:
        _check_table(doc["analysis"], ANALYSIS, f"{p}[analysis]")
        a = dict(doc["analysis"])
        if "start" in a:
            a["start"] = float(a["start"])
        scene.analysis = AnalysisConfig(**a)
        if scene.lattice_table is None:
            raise SceneError(f"{p}[analysis] needs a [lattice] table (it analyses the lattice run)")
    if "sweep" in doc:
        scene.sweep = _parse_sweep(doc["sweep"], f"{p}[sweep]", scene.lattice_table, where, base, text,
                                   calibrate=scene.calibrate)
    if "accuracy" in doc:  # the accuracy study validates its own table (mesofoam study accuracy)
        try:
            from .study.accuracy import load_config
        except ImportError:
            raise SceneError(f"{p}[accuracy] needs the accuracy study (mesofoam.study), not installed") from None
        if not where:
            raise SceneError("[accuracy] is validated from a scene file")
        scene.accuracy = load_config(where)
    if not (scene.calibrate is not None or scene.lattice_table is not None or scene.accuracy is not None):
        raise SceneError(f"{p}nothing to run: give a [calibrate] or a [lattice] table")
    return scene


def load(path) -> Scene:
    """Read and validate a scene file (a SceneError of one line if anything is wrong)."""
    path = Path(path)
    if not path.is_file():
        raise SceneError(f"no such scene file: {path}")
    try:
        text = path.read_text()
        doc = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SceneError(_one_line(f"{path}: not valid TOML: {exc}")) from None
    try:
        return parse(doc, path=str(path), text=text, base=path.parent)
    except InputError as exc:
        raise SceneError(_one_line(str(exc))) from None


# --------------------------------------------------------------------------------- the reference
LATTICE_UNITS = {  # units and descriptions of the [lattice] keys (RunConfig, tables, material)
    "L": ("sites", "sites per side of the periodic lattice (>= 4)"),
    "n_events": ("events", "coarsening events to draw"),
    "sigma": ("T/sqrt(A)", "imposed shear stress sigma_xy (control = stress) or initial stress (strain)"),
    "control": ("", "the q = 0 mode: stress (creep, box strain grows) | strain (relaxation)"),
    "seed": ("", "SeedSequence entropy of the run (default: the top-level seed)"),
    "series_points": ("rows", "rows of the time series"),
    "event_table_every": ("events", "record every n-th event in the event table (0: no table)"),
    "effects": ("", "lattice effects, composed as a list (see below)"),
    "calibration": ("", "calibration.nc to read (relative to the scene file); not with [calibrate]"),
    "G": ("T/sqrt(A)", "shear modulus"), "c": ("1", "dipole strength p1 - p2 = c T lambda"),
    "lambda_mean": ("sqrt(A)", "mean length <lambda> of the new film"),
    "chi": ("sqrt(A)/T", "susceptibility, P+ - P- = chi sigma"), "R": ("1/(A time)", "T1 rate per area"),
    "site_area": ("A", "bubble area per lattice site"), "T": ("T", "line tension"),
    "sigma_y": ("T/sqrt(A)", "yield stress"), "bulk_modulus": ("T/sqrt(A)", "2D bulk modulus (inf: incompressible)"),
    "alpha_law": ("", "orientation law: two_state | halves"),
    "lambda_law": ("", "lambda law: fixed | exponential | empirical"),
    "R_age_time": ("time", "ageing time tau of R(t) = R (1 + t/tau)^-beta"),
    "R_age_exponent": ("1", "ageing exponent beta"), "lambda_samples": ("sqrt(A)", "measured lambdas (empirical)"),
}
CALIBRATE_DOC = {
    "samples": "independent foams (Voronoi seeds spawned from calibrate.seed)",
    "bubbles": "bubbles per foam", "stress_fractions": "imposed stresses, as fractions of the ensemble's sigma_y",
    "until_bubbles": "each creep run coarsens until this many bubbles remain",
    "seed": "entropy of the SeedSequence spawned once per sample", "areas": "target bubble areas",
    "polydispersity": "std(A)/<A> with areas = polydisperse", "lc": "T1 length threshold",
    "t2_area": "T2 area threshold", "ramp_strain": "strain of the ramp that measures G and sigma_y",
    "ramp_step": "strain step of that ramp", "n_boot": "bootstrap draws over samples for the uncertainties",
    "workers": "LocalCluster processes (ignored with a scheduler)", "scheduler": "a Dask scheduler address",
    "figures": "write the calibration's PNG figures",
}
EFFECT_UNITS = {"dt": "time", "cutoff": "lattice spacing", "every": "events", "flush_every": "events",
                "block": "events", "max_avalanche": "events", "fft_threads": "threads"}
CALIBRATE_UNITS = {"lc": "sqrt(A)", "t2_area": "A", "ramp_strain": "1", "ramp_step": "1", "bubbles": "bubbles",
                   "samples": "foams", "until_bubbles": "bubbles", "stress_fractions": "sigma_y",
                   "polydispersity": "1", "n_boot": "draws", "workers": "processes"}


def _fmt_default(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"' if v else '""'
    if isinstance(v, tuple):
        return "[" + ", ".join(_fmt_default(x) for x in v) + "]"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return repr(v)


def reference_rows() -> list[tuple[str, str, str, str, str]]:
    """(key, unit, default, allowed, description) for every scene key, from the schemas themselves."""
    from .calibrate import effects as bubble
    from .lattice.effects import EFFECTS
    from .lattice.engine import RunConfig
    from .lattice.params import ALPHA_LAWS, LAMBDA_LAWS, LatticeParams

    rows = [(k, v[2], _fmt_default(v[3]) if not isinstance(v[3], str) or k == "output" else v[3], v[1], v[4])
            for k, v in TOP.items()]
    cscene = _calibrate_module()
    rows.append(("calibrate.effects", "", _fmt_default(bubble.DEFAULT), ", ".join(bubble.EFFECTS),
                 "bubble-scale effects of the creep runs; the calibration needs all of the default"))
    if cscene is not None:
        defaults = {f.name: f.default for f in dataclasses.fields(cscene.CalibrateConfig)}
        for k, (_, allowed) in cscene.SCHEMA.items():
            d = "the top-level seed" if k == "seed" else _fmt_default(defaults[k])
            rows.append((f"calibrate.{k}", CALIBRATE_UNITS.get(k, ""), d, allowed, CALIBRATE_DOC.get(k, "")))
    for f in dataclasses.fields(RunConfig):
        d = "the top-level seed" if f.name == "seed" else _fmt_default(f.default)
        unit, desc = LATTICE_UNITS[f.name]
        allowed = {"control": "stress | strain", "L": "a whole number >= 4", "sigma": "a finite number",
                   "seed": "a whole number >= 0", "event_table_every": "a whole number >= 0"}.get(
                       f.name, "a whole number > 0")
        rows.append((f"lattice.{f.name}", unit, d, allowed, desc))
    rows.append(("lattice.effects", "", "(required)", ", ".join(EFFECTS),
                 "coarsening_events and exactly one of mean_field, elastic_interactions are required"))
    rows.append(("lattice.calibration", "", "none", "a file path", LATTICE_UNITS["calibration"][1]))
    for f in dataclasses.fields(LatticeParams):
        if f.name == "source":
            continue
        unit, desc = LATTICE_UNITS[f.name]
        allowed = {"alpha_law": " | ".join(ALPHA_LAWS), "lambda_law": " | ".join(LAMBDA_LAWS),
                   "chi": "a number >= 0", "R_age_exponent": "a number >= 0",
                   "lambda_samples": "a list of lengths > 0"}.get(f.name, "a number > 0")
        d = "()" if f.name == "lambda_samples" else _fmt_default(f.default)
        rows.append((f"lattice.material.{f.name}", unit, d, allowed, desc + " (overrides the calibration)"))
    for name, cls in EFFECTS.items():
        for k, (default, _, allowed) in cls.options.items():
            rows.append((f"lattice.{name}.{k}", EFFECT_UNITS.get(k, ""), "(required)" if default is None else _fmt_default(default),
                         allowed, f"option of the {name} effect"))
    for k, v in ANALYSIS.items():
        rows.append((f"analysis.{k}", v[2], _fmt_default(getattr(AnalysisConfig(), k)), v[1], v[3]))
    for k, v in SWEEP.items():
        d = "(required)" if k == "grid" else _fmt_default(getattr(SweepConfig(), k))
        rows.append((f"sweep.{k}", v[2], d, v[1], v[3]))
    for k, (allowed, desc) in SWEEP_PSEUDO.items():
        rows.append((f"sweep.grid.\"{k}\"", "", "", allowed, desc))
    rows.append(("sweep.grid.\"calibrate.KEY\"", "", "", "KEY one of " + ", ".join(SWEEP_CALIBRATE)
                 + " (values as allowed for calibrate.KEY)",
                 "needs [calibrate]: one calibration per distinct [calibrate] table, in OUT/calibrations/HASH/ "
                 "(shared and reused), read by its lattice tasks; dimension calibrate_KEY"))
    return rows


def reference_markdown() -> str:
    """The table of every key (``docs/scenes.md`` embeds it between markers)."""
    lines = ["| key | unit | default | allowed | meaning |", "| --- | --- | --- | --- | --- |"]
    for key, unit, default, allowed, desc in reference_rows():
        cells = [f"`{key}`", unit, default, allowed, desc]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines) + "\n"


BEGIN, END = "<!-- keys:begin (python -m mesofoam.scene --write docs/scenes.md) -->", "<!-- keys:end -->"


def write_reference(path) -> None:
    """Replace the table between the markers of ``path`` (docs/scenes.md) by :func:`reference_markdown`."""
    path = Path(path)
    text = path.read_text()
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    path.write_text(f"{head}{BEGIN}\n{reference_markdown()}{END}{tail}")


if __name__ == "__main__":
    import sys

    if sys.argv[1:2] == ["--write"]:
        write_reference(sys.argv[2])
    else:
        print(reference_markdown(), end="")
