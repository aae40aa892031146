"""The calibration's settings: the ``[calibrate]`` table of a scene (validated by ``mesofoam.scene``).

    [calibrate]
    effects = ["coarsening", "imposed_stress", "t1_records"]   # bubble-scale effects of the creep runs
    samples = 10                  # independent foams (Voronoi seeds), >= 2
    bubbles = 400                 # bubbles per foam
    stress_fractions = [-0.25, 0.0, 0.25]   # imposed stresses over sigma_y, in (-1, 1); >= 2 distinct
    until_bubbles = 200           # each creep run coarsens until this many bubbles remain
    seed = 0                      # entropy of the SeedSequence spawned once per sample (the top-level seed)
    ...
    [calibrate.frames]            # options of a named effect (mesofoam.calibrate.effects)
    every = 0.5

Every key is optional (defaults below, units in their docs); an unknown key or a bad value is a
SceneError that names the key and says what is allowed. ``options`` holds the ``[calibrate.EFFECT]``
tables, typed (``effects.parse_options``); the options that differ from their defaults enter the key.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field

from ..core.errors import SceneError
from ..core.schema import Bool, Choice, Int, Num, Seq, Text, param
from . import effects as bubble

def run_bytes(bubbles: int) -> float:
    """Memory of one creep run of a foam of ``bubbles`` at its peak (measured: 125 MiB at 400 bubbles,
    710 MiB at 10 000: about 70 KiB per bubble above the interpreter's 100 MiB)."""
    return 100e6 + 72e3 * bubbles


#: settings that do not change a calibration's numbers (left out of its key)
NOT_IN_KEY = ("workers", "scheduler", "figures")
#: settings of the fits alone: in the key of calibration files (:meth:`CalibrateConfig.fitted_key`), not of runs
FIT_ONLY = ("age_bins",)
#: revision of the fits (calibrate.calibration) in the key of calibration files. 2: the smooth recovery per
#: age bin (age_smooth_recovery) from the series' point kinds
FIT_REVISION = 2


@dataclass(frozen=True)
class CalibrateConfig:
    effects: tuple = param(bubble.DEFAULT, Seq(Text(), allowed="a list of effect names: " + ", ".join(bubble.EFFECTS)),
                           "",
                           "bubble-scale effects of the creep runs; the calibration needs all of the default")
    samples: int = param(10, Int(2, 10_000), "foams", "independent foams (Voronoi seeds spawned from seed)")
    bubbles: int = param(400, Int(10, 100_000), "bubbles", "bubbles per foam")
    stress_fractions: tuple = param((-0.25, 0.0, 0.25), Seq(Num(-1, 1, lo_open=True, hi_open=True), 2, True,
                                    "a list of two or more different numbers in (-1, 1) (fractions of sigma_y)"),
                                    "sigma_y", "imposed stresses, as fractions of the ensemble's sigma_y")
    until_bubbles: int = param(200, Int(3, extra=", below bubbles"), "bubbles",
                               "each creep run coarsens until this many bubbles remain")
    seed: int = param(0, Int(0), "", "entropy of the SeedSequence spawned once per sample",
                      shown_default="the top-level seed")
    areas: str = param("voronoi", Choice("voronoi", "equal", "polydisperse"), "", "target bubble areas")
    polydispersity: float = param(0.0, Num(0, 2), "1", "std(A)/<A> with areas = polydisperse")
    lc: float = param(0.05, Num(0, 1, lo_open=True, hi_open=True), "sqrt(A)", "T1 length threshold")
    t2_area: float = param(1e-3, Num(0, 0.5, lo_open=True, hi_open=True), "A", "T2 area threshold")
    ramp_strain: float = param(1.0, Num(0, 5, lo_open=True), "1", "strain of the ramp that measures G and sigma_y")
    ramp_step: float = param(0.02, Num(0, 0.1, lo_open=True), "1", "strain step of that ramp")
    n_boot: int = param(400, Int(50, 100_000), "draws", "bootstrap draws over samples for the uncertainties")
    age_bins: int = param(5, Int(2, 100), "bins", "equal age bins of the ageing laws (a fit setting: the same "
                          "runs; docs/multiscale.md)")
    workers: int = param(2, Int(1, 1024), "processes", "LocalCluster processes (ignored with a scheduler)")
    scheduler: str = param("", Text(allowed="a Dask scheduler address such as 'tcp://host:8786', or ''"), "",
                           "a Dask scheduler address ('' = a LocalCluster)")
    figures: bool = param(True, Bool(), "", "write the calibration's PNG figures")
    options: tuple = field(default=(), metadata={})  # ((effect name, its Options), ...): [calibrate.EFFECT]

    def __post_init__(self):
        effects = bubble.build_effects(list(self.effects), self.options, "effects")
        bubble.check_for_calibration(effects, "effects")
        if not self.until_bubbles < self.bubbles:
            raise SceneError(f"until_bubbles = {self.until_bubbles} must be below bubbles = {self.bubbles}")
        if self.areas != "polydisperse" and self.polydispersity != 0:
            raise SceneError("polydispersity is only allowed with areas = \"polydisperse\"")

    def run_bytes(self) -> float:
        return run_bytes(self.bubbles)

    def key(self) -> str:
        """The calibration's identity: a hash of every setting that changes its numbers (not workers,
        scheduler or figures). Runs and calibrations are resumed only under the same key."""
        table = {k: v for k, v in dataclasses.asdict(self).items() if k not in NOT_IN_KEY + FIT_ONLY + ("options",)}
        changed = {n: {k: v for k, v in dataclasses.asdict(o).items() if v != getattr(type(o)(), k)}
                   for n, o in self.options}
        if any(changed.values()):
            table["effect_options"] = {n: c for n, c in changed.items() if c}
        blob = json.dumps(table, sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def fitted_key(self) -> str:
        """The key of a calibration file: :meth:`key` and the fits' revision (:data:`FIT_REVISION`). A file
        of other fits is fitted again from the same runs (the runs are resumed under :meth:`key`); the fit
        settings (:data:`FIT_ONLY`) in it where they are not their defaults."""
        default = {f.name: f.default for f in dataclasses.fields(self)}
        extra = "".join(f"-{k}{getattr(self, k)}" for k in FIT_ONLY if getattr(self, k) != default[k])
        return f"{self.key()}-fit{FIT_REVISION}{extra}"
