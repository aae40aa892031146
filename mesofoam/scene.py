"""One scene format, one loader: a TOML file (``runs/*.toml``) validated into typed configurations.

    name = "default"              # the scene's name (letters, digits, - _ .)
    output = "out/default"        # output folder (relative to the working directory)
    seed = 1                      # THE seed: every stage that does not set its own uses it

    [calibrate]                   # bubble-scale creep ensemble → calibration.nc   (mesofoam.calibrate.config)
    [calibrate.EFFECT]            #   options of a named bubble-scale effect (mesofoam.calibrate.effects)
    [lattice]                     # the mesoscale lattice: run keys, effects, material (mesofoam.lattice)
    [lattice.material]            #   material values (override the calibration's)
    [lattice.EFFECT]              #   options of a named effect
    [analysis]                    # creep rate, Eq. 7, compliance, event statistics, figures
    [sweep]                       # a grid of (calibrate →) lattice runs on Dask   (mesofoam.sweep)
    [sweep.grid]
    "lattice.L" = [32, 64]
    [accuracy]                    # the accuracy study (mesofoam study accuracy)   (mesofoam.study.settings)
    [multiscale]                  # the multiscale validation (mesofoam study multiscale)
    [paper]                       # the seed paper's numbers, two protocols and the scans (mesofoam study paper)

Every table is checked before any work starts, with one parameter type (``mesofoam.core.schema``):
an unknown key, a wrong type, a value out of range, an unknown effect, an unreadable calibration file
is a :class:`~mesofoam.core.errors.SceneError` of one line that names the key and says what is allowed.
``python -m mesofoam.scene`` prints the reference of every key (``docs/scenes.md``).

**Seeds, in one place.** The top-level ``seed`` (default 0) is the seed of every stage that does not
set its own: ``calibrate.seed`` (the SeedSequence spawned once per foam) and ``lattice.seed`` (the
lattice's SeedSequence). A sweep spawns the lattice seed of each task from it. Every command reads a
scene through :func:`load`, so one file gives one seed to ``mesofoam run``, ``calibrate``, ``lattice``
and ``sweep`` alike.
"""
from __future__ import annotations

import dataclasses
import itertools
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .calibrate import effects as bubble
from .calibrate.config import CalibrateConfig
from .core import schema as S
from .core.errors import InputError, MesofoamError, SceneError
from .core.io import write_text
from .core.schema import Bool, Choice, Int, Num, Text, param
from .lattice.config import RunConfig, check_creep_stress, events_for
from .lattice.effects import EFFECTS, build_effects, with_stress_model
from .lattice.params import Calibration, LatticeParams
from .study.settings import AccuracyConfig, MultiscaleConfig, PaperConfig

DEFAULT_CALIBRATION = "calibration.nc"


# ---------------------------------------------------------------------------------------- tables
@dataclass(frozen=True)
class Top:
    """The top-level keys."""

    name: str = param("scene", Text(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", "a name of letters, digits, '-', '_', '.'"),
                      "", "name of the scene", shown_default="the file's stem")
    output: str = param("", Text(allowed="a folder path", nonempty=True), "",
                        "output folder, relative to the working directory", shown_default="out/NAME")
    seed: int = param(0, Int(0), "", "the seed of every stage that does not set its own (calibrate.seed, "
                      "lattice.seed); a sweep's SeedSequence entropy")


@dataclass(frozen=True)
class AnalysisConfig:
    """The ``[analysis]`` table: what the analysis stage computes from the lattice Dataset."""

    start: float = param(0.5, Num(0, 1, hi_open=True), "1",
                         "the creep rate is fitted over t >= start * (duration of the run)")
    batches: int = param(10, Int(2, 1000), "1", "batches of the batch-means standard error of the creep rate")
    correlation_window: int = param(100, Int(0, 10_000), "events", "earlier events paired with each event in "
                                    "the quadrupolar correlation Q(r); 0 = skip")
    figures: bool = param(True, Bool(), "", "write PNG figures")


@dataclass(frozen=True)
class SweepConfig:
    """The ``[sweep]`` table (its ``[sweep.grid]`` is parsed by :func:`_parse_grid`)."""

    seeds: int = param(1, Int(1, 100_000), "1",
                       "replicas per grid point (dimension seed), each seeded from SeedSequence(seed).spawn")
    workers: int = param(2, Int(1, 1024), "processes", "LocalCluster worker processes (one thread each)")
    scheduler: str = param("", Text(allowed="a Dask scheduler address such as 'tcp://host:8786', or ''"), "",
                           "run on this scheduler instead of a LocalCluster")
    grid: tuple = field(default=(), metadata={})  # ((dotted key, (values...)), ...) in scene order


#: keys a sweep may set besides real scene keys: (allowed, meaning)
SWEEP_PSEUDO = {
    "lattice.stress_model": ("mean_field | elastic_interactions",
                             "replaces the stress model in lattice.effects (dimension model)"),
    "lattice.events_per_site": ("a number > 0", "sets lattice.n_events = ceil(value * L^2)"),
}
#: [calibrate] keys a sweep may vary: the scalars that change the calibration
SWEEP_CALIBRATE = ("samples", "bubbles", "until_bubbles", "seed", "areas", "polydispersity", "lc", "t2_area",
                   "ramp_strain", "ramp_step", "n_boot")
_NOT_SWEPT = {
    "effects": "a list, fixed by the [calibrate] table", "stress_fractions": "a list, fixed by the [calibrate] table",
    "workers": "a sweep's calibrations run on the sweep's Dask cluster (sweep.workers)",
    "scheduler": "a sweep's calibrations run on the sweep's Dask cluster (sweep.scheduler)",
    "figures": "set it in the [calibrate] table",
}
#: dimension names of a sweep's combined Dataset for well-known keys
DIMS = {"lattice.L": "size", "lattice.sigma": "stress", "lattice.stress_model": "model"}


def dim_name(key: str) -> str:
    """Dimension of a dotted sweep key: size, stress, model, else the key without ``lattice.`` with dots
    as underscores (``lattice.material.chi``: material_chi, ``calibrate.bubbles``: calibrate_bubbles)."""
    return DIMS.get(key, key.removeprefix("lattice.").replace(".", "_"))


# ----------------------------------------------------------------------------------- calibrate
def _parse_calibrate(table: dict, where: str, seed: int) -> CalibrateConfig:
    """The ``[calibrate]`` table and its ``[calibrate.EFFECT]`` option tables."""
    S.check_keys(table, S.keys(CalibrateConfig) + list(bubble.EFFECTS), f"{where}[calibrate]")
    tables = {k: v for k, v in table.items() if k in bubble.EFFECTS}
    cfg = S.parse(CalibrateConfig, {k: v for k, v in table.items() if k not in tables}, f"{where}[calibrate]",
                  seed=seed)
    if not tables:
        return cfg
    return S.build(CalibrateConfig, {**{f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)},
                                     "options": bubble.parse_options(tables, cfg.effects, f"{where}[calibrate]")},
                   f"{where}[calibrate]")


# ------------------------------------------------------------------------------------- lattice
@dataclass(frozen=True)
class LatticeSetup:
    """A validated ``[lattice]`` table: run keys, effects, material overrides and the calibration it reads.

    ``calibration`` is the file the table names (checked when loaded), or None: then the material is
    the table's alone, or (with a ``[calibrate]`` table) the calibration the pipeline makes, given to
    :meth:`params` at run time."""

    run: RunConfig
    effects: tuple
    material: dict
    calibration: Calibration | None = None

    def params(self, calibration: Calibration | None = None) -> LatticeParams:
        return LatticeParams.resolve(self.material, calibration if calibration is not None else self.calibration)

    def engine(self, calibration: Calibration | None = None):
        """The lattice Engine of this table (numba kernels and FFT plans are built here, not at load)."""
        from .lattice.engine import Engine

        return Engine(self.run, self.params(calibration), list(self.effects))

    def replace(self, key: str, value, where: str = "") -> "LatticeSetup":
        """This table with one dotted key (as a sweep names it, without ``lattice.``) set, checked."""
        head, _, rest = key.partition(".")
        if key == "stress_model":
            return dataclasses.replace(self, effects=tuple(with_stress_model(list(self.effects), value)))
        if key == "events_per_site":
            return dataclasses.replace(self, run=dataclasses.replace(self.run, n_events=events_for(value, self.run.L)))
        if head == "material" and rest:
            return dataclasses.replace(self, material={**self.material, **LatticeParams.overrides(
                {rest: value}, where.replace("[lattice]", "[lattice.material]"))})
        if head in EFFECTS and rest:
            named = [e for e in self.effects if e.name == head]
            if not named:
                raise SceneError(f"{where} {key}: the effect {head} is not in lattice.effects")
            new = S.replace(named[0], rest, value, where.replace("[lattice]", f"[lattice.{head}]"))
            return dataclasses.replace(self, effects=tuple(new if e is named[0] else e for e in self.effects))
        return dataclasses.replace(self, run=S.replace(self.run, key, value, where))


LATTICE_KEYS = S.keys(RunConfig) + ["effects", "calibration", "material"] + list(EFFECTS)


def _parse_lattice(table: dict, where: str, base: Path, seed: int, with_calibrate: bool) -> LatticeSetup:
    S.check_keys(table, LATTICE_KEYS, f"{where}[lattice]")
    run = S.parse(RunConfig, {k: v for k, v in table.items() if k in S.params(RunConfig)}, f"{where}[lattice]",
                  seed=seed)
    if "effects" not in table:
        raise SceneError(f"{where}[lattice] needs effects = [...]; allowed: {', '.join(EFFECTS)}")
    tables = {k: v for k, v in table.items() if k in EFFECTS}
    for k, v in tables.items():
        if not isinstance(v, dict):
            raise SceneError(f"{where}[lattice] {k} must be a table [lattice.{k}] of its options")
    effects = tuple(build_effects(table["effects"], tables, f"{where}[lattice]"))
    material = LatticeParams.overrides(table.get("material"), f"{where}[lattice.material]")
    cal = None
    if "calibration" in table:
        if with_calibrate:
            raise SceneError(f"{where}lattice.calibration is not allowed with a [calibrate] table: the lattice "
                             "reads the calibration.nc the pipeline writes")
        name = table["calibration"]
        if not isinstance(name, str):
            raise SceneError(f"{where}lattice.calibration = {name!r} is not allowed; expected a file path")
        f = Path(name) if Path(name).is_absolute() else base / name
        if not f.is_file():
            raise SceneError(f"{where}lattice.calibration = {name!r}: no such file ({f}); run `mesofoam calibrate` "
                             "first or add a [calibrate] table")
        try:
            cal = Calibration.read(f.resolve())
        except InputError as exc:
            raise SceneError(f"{where}lattice.calibration: {exc}") from None
    setup = LatticeSetup(run, effects, material, cal)
    _check_material(setup, where, known=not with_calibrate)
    return setup


def _check_material(setup: LatticeSetup, where: str, known: bool) -> None:
    """When the material is known now (no [calibrate] table), it resolves and creep stays below σ_y."""
    if known:
        check_creep_stress(setup.run.sigma, setup.params().sigma_y, setup.run.control, where.rstrip(": "))


# --------------------------------------------------------------------------------------- the scene
@dataclass(frozen=True)
class Scene:
    """A validated scene: typed configurations of its tables (None where a table is absent)."""

    name: str
    output: Path
    seed: int
    path: str = ""
    text: str = ""
    base: Path = Path(".")
    calibrate: CalibrateConfig | None = None
    lattice: LatticeSetup | None = None
    analysis: AnalysisConfig = AnalysisConfig()
    sweep: SweepConfig | None = None
    accuracy: AccuracyConfig | None = None
    multiscale: MultiscaleConfig | None = None
    paper: PaperConfig | None = None

    @property
    def stages(self) -> list[str]:
        """The pipeline's stages for this scene (the accuracy study runs with ``mesofoam study``)."""
        return [s for s, on in (("calibrate", self.calibrate is not None), ("lattice", self.lattice is not None),
                                ("analysis", self.lattice is not None)) if on]

    def at(self, point: dict, where: str = "") -> "Scene":
        """The scene at a sweep grid point {dotted key: value}: each key set in its typed configuration,
        checked as if written in the file (``events_per_site`` after ``L``)."""
        cal, lat = self.calibrate, self.lattice
        order = sorted(point, key=lambda k: k == "lattice.events_per_site")
        for key in order:
            head, _, name = key.partition(".")
            if head == "calibrate":
                cal = S.replace(cal, name, point[key], f"{where} [calibrate]".strip())
            else:
                lat = lat.replace(name, point[key], f"{where} [lattice]".strip())
        return dataclasses.replace(self, calibrate=cal, lattice=lat)

    def grid_points(self) -> list[dict]:
        """Every grid point of the sweep as {dotted key: value}, in the scene's order (last key fastest)."""
        keys = [k for k, _ in self.sweep.grid]
        return [dict(zip(keys, combo)) for combo in itertools.product(*(v for _, v in self.sweep.grid))]


def _where(path) -> str:
    return f"{path}: " if path else ""


def _one_line(msg: str) -> str:
    return " ".join(str(msg).split())


def _parse_grid(table, where: str, scene: Scene) -> tuple:
    if not isinstance(table, dict) or not table:
        raise SceneError(f"{where}[sweep] needs a [sweep.grid] table of dotted scene keys, each a list of values "
                         "(e.g. \"lattice.L\" = [32, 64])")
    grid = []
    for key, values in _flatten(table, ""):
        head, _, name = key.partition(".")
        if head not in ("lattice", "calibrate") or not name:
            raise SceneError(f"{where}[sweep].grid key {key!r} is not allowed; sweeps vary [lattice] and [calibrate] "
                             "keys (e.g. lattice.L, lattice.sigma, lattice.material.chi, lattice.stress_model, "
                             "calibrate.bubbles)")
        if head == "calibrate":
            if scene.calibrate is None:
                raise SceneError(f"{where}[sweep].grid key {key!r} needs a [calibrate] table: each grid point runs "
                                 "the calibration of its [calibrate] table, then the lattice that reads it")
            if name not in SWEEP_CALIBRATE:
                why = _NOT_SWEPT.get(name, f"[calibrate] has no key {name!r}")
                raise SceneError(f"{where}[sweep].grid key {key!r} is not allowed ({why}); calibrate keys a sweep "
                                 f"can vary: {', '.join(SWEEP_CALIBRATE)}")
        if key == "lattice.seed":
            raise SceneError(f"{where}[sweep].grid lattice.seed is not allowed: seeds come from sweep.seeds (one "
                             "SeedSequence spawned per task)")
        if not (isinstance(values, list) and values):
            raise SceneError(f"{where}[sweep].grid {key} = {values!r} is not allowed; expected a non-empty list of "
                             "values")
        if any(isinstance(v, (list, dict)) for v in values) or len(set(map(repr, values))) != len(values):
            raise SceneError(f"{where}[sweep].grid {key}: values must be distinct scalars, got {values!r}")
        if key == "lattice.stress_model" and not set(values) <= {"mean_field", "elastic_interactions"}:
            raise SceneError(f"{where}[sweep].grid {key} = {values!r} is not allowed; expected values from "
                             "mean_field, elastic_interactions")
        if key == "lattice.events_per_site" and not all(Num(0, lo_open=True).check(v) for v in values):
            raise SceneError(f"{where}[sweep].grid {key} = {values!r} is not allowed; expected numbers > 0")
        grid.append((key, tuple(values)))
    keys = [k for k, _ in grid]
    if "lattice.events_per_site" in keys and "lattice.n_events" in keys:
        raise SceneError(f"{where}[sweep].grid: give lattice.events_per_site or lattice.n_events, not both")
    return tuple(grid)


def _flatten(table, prefix):
    for k, v in table.items():
        if isinstance(v, dict):
            yield from _flatten(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def parse(doc: dict, path: str | Path = "", text: str = "", base: Path | None = None) -> Scene:
    """Validate a scene given as a dict (the parsed TOML)."""
    where = _where(path)
    base = Path(base) if base is not None else (Path(path).parent if path else Path("."))
    tables = ("calibrate", "lattice", "analysis", "sweep", "accuracy", "multiscale", "paper")
    S.check_keys(doc, S.keys(Top) + list(tables), where.rstrip(": "))
    for t in tables:
        if t in doc and not isinstance(doc[t], dict):
            raise SceneError(f"{where}{t} must be a table [{t}]")
    top = S.parse(Top, {k: v for k, v in doc.items() if k not in tables}, where.rstrip(": "),
                  name=Path(path).stem if path else "scene")
    scene = Scene(name=top.name, output=Path(top.output or f"out/{top.name}"), seed=top.seed, path=str(path),
                  text=text, base=base)
    cal = lat = sweep = acc = ms = paper = None
    analysis = AnalysisConfig()
    if "calibrate" in doc:
        cal = _parse_calibrate(doc["calibrate"], where, top.seed)
    if "lattice" in doc:
        lat = _parse_lattice(doc["lattice"], where, base, top.seed, with_calibrate=cal is not None)
    if "analysis" in doc:
        if lat is None:
            raise SceneError(f"{where}[analysis] needs a [lattice] table (it analyses the lattice run)")
        analysis = S.parse(AnalysisConfig, doc["analysis"], f"{where}[analysis]")
    if "accuracy" in doc:
        acc = S.parse(AccuracyConfig, doc["accuracy"], f"{where}[accuracy]")
    if "multiscale" in doc:
        ms = S.parse(MultiscaleConfig, doc["multiscale"], f"{where}[multiscale]", seed=top.seed)
    if "paper" in doc:
        paper = S.parse(PaperConfig, doc["paper"], f"{where}[paper]", seed=top.seed)
    scene = dataclasses.replace(scene, calibrate=cal, lattice=lat, analysis=analysis, accuracy=acc, multiscale=ms,
                                paper=paper)
    if "sweep" in doc:
        if lat is None:
            raise SceneError(f"{where}[sweep] needs a [lattice] table to sweep over")
        t = dict(doc["sweep"])
        grid = t.pop("grid", None)
        sweep = S.parse(SweepConfig, t, f"{where}[sweep]")
        scene = dataclasses.replace(scene, sweep=dataclasses.replace(sweep, grid=_parse_grid(grid, where, scene)))
        for point in scene.grid_points():  # every grid point is a valid scene, checked before any work
            label = f"{where}[sweep].grid point " + ", ".join(f"{k}={v!r}" for k, v in point.items()) + ":"
            try:
                p = scene.at(point, label)
                _check_material(p.lattice, label, known=cal is None)
            except MesofoamError as exc:
                raise SceneError(_one_line(str(exc) if str(exc).startswith(label) else f"{label} {exc}")) from None
    if cal is None and lat is None and acc is None and ms is None and paper is None:
        raise SceneError(f"{where}nothing to run: give a [calibrate] or a [lattice] table")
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
    except MesofoamError as exc:
        raise SceneError(_one_line(str(exc))) from None


# --------------------------------------------------------------------------------- the reference
def reference_rows() -> list[tuple[str, str, str, str, str]]:
    """(key, unit, default, allowed, meaning) of every scene key, from the schemas themselves."""
    rows = S.rows(Top, "")
    rows += S.rows(CalibrateConfig, "calibrate.")
    for name, cls in bubble.EFFECTS.items():
        rows += [(k, u, d, a, m or f"option of the {name} effect") for k, u, d, a, m in
                 S.rows(cls.Options, f"calibrate.{name}.")]
    rows += S.rows(RunConfig, "lattice.")
    rows.append(("lattice.effects", "", "(required)", ", ".join(EFFECTS),
                 "one source (coarsening_events or its fixed-step variant) and one stress model (mean_field or an "
                 "elastic_interactions variant), and any others"))
    rows.append(("lattice.calibration", "", "none", "a file path",
                 "calibration.nc to read (relative to the scene file); not with [calibrate]"))
    rows += [(k, u, d, a, m + " (overrides the calibration)") for k, u, d, a, m in
             S.rows(LatticeParams, "lattice.material.")]
    for name, cls in EFFECTS.items():
        rows += [(k, u, d, a, m or f"option of the {name} effect") for k, u, d, a, m in
                 S.rows(cls, f"lattice.{name}.")]
    rows += S.rows(AnalysisConfig, "analysis.")
    rows += S.rows(SweepConfig, "sweep.")
    rows.append(("sweep.grid", "", "(required)", "a table of dotted scene keys, each a list of values",
                 "the grid: e.g. \"lattice.L\" = [32, 64], \"calibrate.bubbles\" = [100, 200]; dimensions size "
                 "(lattice.L), stress (lattice.sigma), model (lattice.stress_model), others by key "
                 "(lattice.material.chi: material_chi, calibrate.bubbles: calibrate_bubbles)"))
    for k, (allowed, desc) in SWEEP_PSEUDO.items():
        rows.append((f"sweep.grid.\"{k}\"", "", "", allowed, desc))
    rows.append(("sweep.grid.\"calibrate.KEY\"", "", "", "KEY one of " + ", ".join(SWEEP_CALIBRATE)
                 + " (values as allowed for calibrate.KEY)",
                 "needs [calibrate]: one calibration per distinct [calibrate] table, in OUT/calibrations/KEY/ "
                 "(shared and reused), read by its lattice tasks; dimension calibrate_KEY"))
    rows += S.rows(AccuracyConfig, "accuracy.")
    rows += S.rows(MultiscaleConfig, "multiscale.")
    rows += S.rows(PaperConfig, "paper.")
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
    write_text(path, f"{head}{BEGIN}\n{reference_markdown()}{END}{tail}")


if __name__ == "__main__":
    import sys

    if sys.argv[1:2] == ["--write"]:
        write_reference(sys.argv[2])
    else:
        print(reference_markdown(), end="")
