"""Settings of the studies (``[accuracy]``, ``[multiscale]``, ``[paper]`` of a scene), as typed configurations
(``mesofoam.core.schema``).

The accuracy study (``mesofoam study accuracy``, ``mesofoam.study.accuracy``) runs every accuracy knob
of both scales at several settings, everything else at the base setting; its defaults are the study
of docs/accuracy-vs-time.md (``runs/accuracy.toml`` repeats them).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..core.errors import SceneError
from ..calibrate.effects import FilmFollowupOptions
from ..core.schema import Choice, Int, Num, Seq, param, table
from ..prediction_models import MODELS

_pos = Num(0, lo_open=True)


@dataclass(frozen=True)
class BubbleBase:
    tol: float = param(1e-11, _pos, "1", "Newton residual tolerance of the base setting")
    lc: float = param(0.05, _pos, "sqrt(A)", "T1 length of the base setting")
    theta: float = param(0.5, Num(0, 1, lo_open=True, hi_open=True), "1", "coarsening step of the base setting")


@dataclass(frozen=True)
class AccuracyBubble:
    bubbles: int = param(40, Int(10), "bubbles", "base foam: a Voronoi-area foam of this many bubbles")
    until_fraction: float = param(0.5, Num(0, 1, lo_open=True, hi_open=True), "1",
                                  "coarsened at imposed stress to this fraction of its bubbles")
    sigma: float = param(0.05, Num(), "T/sqrt(A)", "imposed shear stress")
    seed: int = param(1, Int(0), "", "Voronoi seed of the base foam")
    base: BubbleBase = table(BubbleBase, "the base setting of the knobs")
    tol: tuple = param((1e-6, 1e-8, 1e-10, 1e-11, 1e-13), Seq(_pos, 1), "1", "Newton residual tolerances")
    lc: tuple = param((0.2, 0.1, 0.05, 0.025, 0.0125), Seq(_pos, 1), "sqrt(A)", "T1 lengths")
    theta: tuple = param((0.9, 0.7, 0.5, 0.3, 0.1), Seq(Num(0, 1, lo_open=True, hi_open=True), 1), "1",
                         "coarsening steps: no film passes below theta lc in a step (0.9 finest)")
    bubbles_list: tuple = param((20, 40, 80, 160), Seq(Int(10), 1), "bubbles",
                                "error bars of k, P+ - P- against N (one sample)")
    samples: tuple = param((1, 2, 4, 8), Seq(Int(1), 1), "foams", "... against the number of samples")


@dataclass(frozen=True)
class AccuracyMaterial:
    G: float = param(0.42, _pos, "T/sqrt(A)", "shear modulus")
    sigma_y: float = param(0.15, _pos, "T/sqrt(A)", "yield stress")
    c: float = param(1.25, _pos, "1", "dipole strength")
    lambda_mean: float = param(0.3, _pos, "sqrt(A)", "mean new-film length")
    chi: float = param(8.3, Num(0), "sqrt(A)/T", "susceptibility")
    R: float = param(1.0, _pos, "1/(A time)", "event rate per area")


@dataclass(frozen=True)
class AccuracyLattice:
    L: int = param(64, Int(4), "sites", "lattice of the base setting (1 site per bubble)")
    n_events: int = param(200_000, Int(1), "events", "events per run")
    sigma: float = param(0.02, Num(), "T/sqrt(A)", "imposed shear stress")
    seed: int = param(1, Int(0), "", "lattice seed (common random numbers across a knob's settings)")
    material: AccuracyMaterial = table(AccuracyMaterial, "material of the study")
    sites_per_bubble: tuple = param((0.25, 1.0, 4.0, 16.0, 64.0), Seq(_pos, 1), "1",
                                    "1/site_area at fixed box area")
    kernel: tuple = param(("continuum", "fd"), Seq(Choice("continuum", "fd"), 1), "", "Fourier kernels")
    precision: tuple = param(("float32", "float64"), Seq(Choice("float32", "float64"), 1), "", "field precisions")
    flush_every: tuple = param((16, 64, 128, 512, 2048), Seq(Int(1), 1), "events", "flush intervals (exact)")
    cutoff: tuple = param((4, 8, 16, 0), Seq(Int(0), 1), "lattice spacing",
                          "truncated interactions of pending events (0 = exact)")
    cutoff_flush_every: int = param(16384, Int(1), "events", "flush interval used with a cutoff")
    cutoff_L: int = param(1024, Int(4), "sites", "the cutoff knob runs on this lattice (where the flush costs)")
    events_per_step: tuple = param((65536, 4096, 256, 16, 0), Seq(Int(0), 1), "events",
                                   "fixed time steps dt = n / (R A); 0 = kinetic Monte Carlo")


@dataclass(frozen=True)
class AccuracyConfig:
    """The ``[accuracy]`` table: ``[accuracy.bubble]`` and ``[accuracy.lattice]``."""

    bubble: AccuracyBubble = table(AccuracyBubble, "the bubble-scale knobs")
    lattice: AccuracyLattice = table(AccuracyLattice, "the lattice knobs")


#: the reference setting of each knob (the most accurate one)
REFERENCE = {"tol": 1e-13, "lc": 0.0125, "theta": 0.9, "sites_per_bubble": 64.0, "kernel": "fd",
             "precision": "float64", "flush_every": 128, "cutoff": 0, "events_per_step": 0}


@dataclass(frozen=True)
class MultiscaleConfig:
    """The ``[multiscale]`` table: calibrate on small foams, predict larger ones, simulate them directly
    (``mesofoam study multiscale``, docs/multiscale.md)."""

    bubbles: int = param(100, Int(10), "bubbles", "N_cal: bubbles of the calibration's foams")
    samples: int = param(10, Int(2), "foams", "calibration samples (independent foams)")
    calibration_stresses: tuple = param((-0.25, -0.125, 0.0, 0.125, 0.25, 0.4),
                                        Seq(Num(-1, 1, lo_open=True, hi_open=True), 2, True), "sigma_y",
                                        "imposed stresses of the calibration, over its sigma_y")
    sizes: tuple = param((1, 4, 16), Seq(Int(1), 1, True), "N_cal", "foam sizes predicted and simulated, in N_cal")
    direct_samples: tuple = param((16, 8, 4), Seq(Int(2), 1), "foams",
                                  "direct bubble-scale samples per size (one number per size)")
    stresses: tuple = param((-0.25, -0.125, 0.125, 0.25, 0.4), Seq(Num(-1, 1, lo_open=True, hi_open=True), 1, True),
                            "sigma_y", "imposed stresses of the predictions and direct runs, over sigma_y")
    until_fraction: float = param(0.5, Num(0, 1, lo_open=True, hi_open=True), "1",
                                  "every run coarsens until this fraction of its bubbles remains")
    lattice_samples: int = param(48, Int(2), "samples", "lattice samples per prediction")
    resolutions: tuple = param((0.25, 1.0, 4.0), Seq(Num(0, lo_open=True), 1, True), "sites per bubble",
                               "lattice resolutions compared (at the largest size and the largest |stress| <= 0.25)")
    models: tuple = param(("mean_field", "mean_field_constant_length", "elastic_interactions"),
                          Seq(Choice(*MODELS), 1, True), "", "lattice models compared")
    seed: int = param(13, Int(0), "", "entropy: the calibration's foams, the direct foams (other seeds), the lattice",
                      shown_default="the top-level seed")
    workers: int = param(2, Int(1, 1024), "processes", "LocalCluster processes for the bubble-scale runs")
    n_boot: int = param(200, Int(50), "draws", "bootstrap draws of the calibration")
    age_bins: int = param(5, Int(2, 100), "bins", "age bins of the calibration's ageing laws")
    jackknife_models: tuple = param((), Seq(Choice(*MODELS), 0, True), "",
                                    "models whose predictions also carry the calibration's own error: the "
                                    "calibration made again without each of its foams, two more predictions "
                                    "per foam and point, two lattice seed sets (calibrate.jackknife); each one of models")
    replicate_seeds: tuple = param((), Seq(Int(0), 0, True), "",
                                   "seeds of independent calibrations (other foams, the same settings) whose "
                                   "predictions by the jackknife_models are held against the same direct runs")

    def __post_init__(self):
        if len(self.direct_samples) != len(self.sizes):
            raise SceneError(f"direct_samples gives {len(self.direct_samples)} numbers for {len(self.sizes)} sizes")
        if set(self.jackknife_models) - set(self.models):
            extra = ", ".join(sorted(set(self.jackknife_models) - set(self.models)))
            raise SceneError(f"jackknife_models must be among models; not in models: {extra}")
        if self.replicate_seeds and not self.jackknife_models:
            raise SceneError("replicate_seeds needs jackknife_models: the models whose predictions are replicated")
        if self.seed in self.replicate_seeds:
            raise SceneError(f"replicate_seeds must differ from the study's seed {self.seed}: other foams")


@dataclass(frozen=True)
class PaperProtocol:
    """How the seed paper's numbers are measured: the foams and their T1 threshold (which runs), and
    the choices of the analysis (which T1s, which unit, which λ, which count). The defaults are the
    calibration's own protocol (docs/calibration.md); ``runs/paper-protocol.toml`` states the paper's."""

    lc: float = param(0.05, Num(0, 1, lo_open=True, hi_open=True), "sqrt(A)", "T1 length threshold of the runs")
    areas: str = param("voronoi", Choice("voronoi", "equal", "polydisperse"), "", "target bubble areas of the foams")
    polydispersity: float = param(0.0, Num(0, 2), "1", "std(A)/<A> of the lognormal areas (areas = polydisperse)")
    first_bubbles: int = param(0, Int(0), "bubbles",
                               "only T1s while at least this many bubbles remain (0: every T1 of the run)")
    radius: str = param("sqrt_mean_area", Choice("sqrt_mean_area", "mean_radius"), "",
                        "the unit R0 of lambda: sqrt(<A>_0/pi) or the mean radius <sqrt(A/pi)>_0 of the start")
    reading: str = param("relaxed", Choice("relaxed", "next", "delayed"), "",
                         "when lambda is read: just after the T1's relaxation, at the next event within a bubble "
                         "diameter, or a fixed coarsening time later (delay)")
    delay: float = param(0.05, Num(0, lo_open=True), "1/(kappa T)",
                         "the delay of reading = delayed (one of the film_followup delays)")
    count: str = param("small", Choice("small", "either", "single_small", "single_either"), "",
                       "4 -> 3 counted on the smaller losing bubble, on either losing bubble (any of the four: "
                       "the gaining two gain sides), or the same among single coarsening-driven T1s only")

    def __post_init__(self):
        if self.areas != "polydisperse" and self.polydispersity != 0:
            raise SceneError("polydispersity is only allowed with areas = \"polydisperse\"")


@dataclass(frozen=True)
class PaperConfig:
    """The ``[paper]`` table: the seed paper's numbers measured under the default protocol and under
    ``[paper.protocol]``, with the scans that explain the differences (``mesofoam study paper``,
    docs/calibration.md "The seed paper's numbers")."""

    bubbles: int = param(400, Int(10), "bubbles", "bubbles per foam (the paper's 400)")
    samples: int = param(5, Int(2), "foams", "independent foams per scan point (bootstrap over them)")
    until_bubbles: int = param(200, Int(3, extra=", below bubbles"), "bubbles", "every run coarsens to this many")
    stress_fractions: tuple = param((-0.25, 0.0, 0.25), Seq(Num(-1, 1, lo_open=True, hi_open=True), 2, True),
                                    "sigma_y", "imposed stresses of the two protocol points (must include 0)")
    lc: tuple = param((0.1, 0.05, 0.025, 0.0125), Seq(Num(0, 1, lo_open=True, hi_open=True), 2, True), "sqrt(A)",
                      "T1 thresholds of the l_c scan (at sigma = 0), extrapolated to l_c -> 0")
    areas: tuple = param(("voronoi", "equal", "polydisperse"), Seq(Choice("voronoi", "equal", "polydisperse"), 1, True),
                         "", "area laws scanned at sigma = 0 (at the default l_c)")
    polydispersity: float = param(0.5, Num(0, 2, lo_open=True), "1",
                                  "std(A)/<A> of the lognormal areas of the area-law scan")
    small_bubbles: int = param(100, Int(0), "bubbles",
                               "a point of foams this small (coarsened to half, sigma = 0) for the N dependence (0: none)")
    intervals: tuple = param((350, 300), Seq(Int(3), 1, True), "bubbles",
                             "k and the 4 -> 3 share from the T1s while at least this many bubbles remain")
    protocol: PaperProtocol = table(PaperProtocol, "the protocol of the third column (the paper's)")
    seed: int = param(2006, Int(0), "", "entropy of the foams: point p's foams spawned from SeedSequence([seed, crc32(p)])",
                      shown_default="the top-level seed")
    workers: int = param(2, Int(1, 1024), "processes", "LocalCluster processes for the runs")
    n_boot: int = param(400, Int(50), "draws", "bootstrap draws over foams")

    def __post_init__(self):
        if not self.until_bubbles < self.bubbles:
            raise SceneError(f"until_bubbles = {self.until_bubbles} must be below bubbles = {self.bubbles}")
        if 0.0 not in self.stress_fractions:
            raise SceneError("stress_fractions must include 0 (P+ = P- at sigma = 0 is one of the paper's numbers)")
        if self.protocol.first_bubbles and not self.until_bubbles < self.protocol.first_bubbles <= self.bubbles:
            raise SceneError(f"protocol.first_bubbles = {self.protocol.first_bubbles} must be between until_bubbles "
                             f"and bubbles ({self.until_bubbles}, {self.bubbles}], or 0")
        delays = FilmFollowupOptions().delays
        if self.protocol.reading == "delayed" and self.protocol.delay not in delays:
            raise SceneError(f"protocol.delay = {self.protocol.delay:g} must be one of the film_followup delays "
                             f"{', '.join(f'{d:g}' for d in delays)}")
