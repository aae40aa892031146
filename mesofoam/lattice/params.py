"""Material parameters of the lattice, from a scene's ``[lattice.material]`` and/or a calibration file.

Units (absolute, the bubble scale's): line tension T; lengths in √⟨A⟩ (⟨A⟩ the initial mean bubble
area); stress in T/√⟨A⟩; time in the calibration's coarsening time unit 1/(κT). The lattice spacing
a is set by ``site_area`` = a² in ⟨A⟩ (bubble area per site); the lattice itself counts lengths in
lattice spacings.

**Calibration file** (``calibration.nc``, written by the calibration stage): the scalar variables of
:data:`mesofoam.core.contract.CALIBRATION_VARIABLES`, each with its ``units``: G, sigma_y, c (or k and
A_cal: c = 2 G A_cal k / T), chi, R, R_age_time, R_age_exponent, lambda_mean, T, lambda_alpha_coupling; optionally
the measurements of :data:`~mesofoam.core.contract.MEASURED_VARIABLES` (footprints, smooth recovery; when
finite), the 1-D
``lambda_samples`` (measured λ of the T1s: λ is then resampled from them, ``lambda_law = "empirical"``)
and the global attribute ``alpha_law``. Values given in ``[lattice.material]`` override the file's.
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..core import schema as S
from ..core.contract import ALPHA_LAWS, CALIBRATION_VARIABLES, MEASURED_VARIABLES, check_variable, chi_coefficient
from ..core.errors import InputError, SceneError
from ..core.io import read_dataset
from ..core.schema import Choice, Num, Seq, param
from .ageing import AgeingLaw

LAMBDA_LAWS = ("fixed", "exponential", "empirical")
_pos = Num(0, lo_open=True)


@dataclass(frozen=True)
class LatticeParams:
    """Material parameters (units in the module docstring); every field is a ``[lattice.material]`` key."""

    G: float = param(1.0, _pos, "T/sqrt(A)", "shear modulus")
    c: float = param(1.0, _pos, "1", "dipole strength p1 - p2 = c T lambda")
    lambda_mean: float = param(0.5, _pos, "sqrt(A)", "mean length <lambda> of the new film")
    chi: float = param(0.0, Num(0), "sqrt(A)/T", "susceptibility, P+ - P- = chi sigma (used with stress_bias)")
    R: float = param(1.0, _pos, "1/(A time)", "T1 rate per area")
    site_area: float = param(1.0, _pos, "A", "bubble area per lattice site")
    T: float = param(1.0, _pos, "T", "line tension")
    sigma_y: float = param(math.inf, Num(0, lo_open=True, inf=True), "T/sqrt(A)", "yield stress (inf: none given)")
    bulk_modulus: float = param(math.inf, Num(0, lo_open=True, inf=True), "T/sqrt(A)",
                                "2D bulk modulus (inf: incompressible)")
    alpha_law: str = param("two_state", Choice(*ALPHA_LAWS), "", "orientation law (docs/design.md §6)")
    lambda_law: str = param("fixed", Choice(*LAMBDA_LAWS), "",
                            "lambda law: fixed (lambda = <lambda>), exponential (mean <lambda>), empirical")
    lambda_alpha_coupling: float = param(0.0, Num(), "1", "beta of film_length_stress: lambda -> lambda "
                                         "(1 + beta s_alpha / sigma_y), s_alpha the stress on the film")
    R_age_time: float = param(1.0, _pos, "time", "ageing time tau of R(t) = R (1 + t/tau)^-beta (with ageing)")
    R_age_exponent: float = param(1.0, Num(0), "1", "ageing exponent beta (with ageing)")
    footprint_source: float = param(0.0, Num(0), "A", "second moment per axis of a T1's four bubbles (where its "
                                    "eigenstrain acts; elastic_interactions footprint = measured; 0: not measured)")
    footprint_reading: float = param(0.0, Num(0), "A", "second moment per axis of the ring of their neighbours "
                                     "(where the stress its orientation answers to is read; 0: not measured)")
    smooth_recovery: float = param(0.0, Num(-1, 1, lo_open=True, hi_open=True), "1",
                                   "r: the part of the events' strain the coarsening between events takes back "
                                   "(smooth_recovery effect; the calibration's; 0: not measured)")
    lambda_samples: tuple = param((), Seq(_pos, allowed="a list of lengths > 0"), "sqrt(A)",
                                  "measured lambdas, resampled with lambda_law = empirical", shown_default="()")
    source: dict = field(default_factory=dict, compare=False)  # provenance of the values (not a scene key)
    #: the ageing laws of the calibration (``lattice.ageing.AgeingLaw``), or why there are none (a str)
    ageing: object = field(default="no calibration file read", compare=False)

    def __post_init__(self):
        for name, p in S.params(type(self)).items():  # also when built in code, not from a scene
            p.validate(getattr(self, name), name, "lattice parameter")
        if self.lambda_law == "empirical":
            lam = self.lambda_samples
            if not lam:
                raise SceneError("lambda_law = \"empirical\" needs lambda_samples: a non-empty list of "
                                 "lengths > 0 (from the calibration's lambda_samples or the scene)")
            if abs(self.lambda_mean - math.fsum(lam) / len(lam)) > 1e-12 * self.lambda_mean:
                raise SceneError(f"lambda_mean = {self.lambda_mean} is not the mean of lambda_samples "
                                 f"({math.fsum(lam) / len(lam)}); leave lambda_mean out to take it")

    @property
    def strength(self) -> float:
        """Mean dipole strength p1 − p2 = c T ⟨λ⟩, in T sqrt(A)."""
        return self.c * self.T * self.lambda_mean

    @property
    def chi_law(self) -> float:
        """The coefficient the orientation law in use multiplies the stress by (χ̃ = πχ/2 or χ)."""
        return chi_coefficient(self.alpha_law, self.chi)

    def eigenstrain(self, strength):
        """Eigenstrain amplitude of one event on one site: (p1 − p2) / (4 G a²) (dimensionless)."""
        return strength / (4.0 * self.G * self.site_area)

    def as_attrs(self) -> dict:
        out = {f"param_{k}": getattr(self, k) for k in S.params(type(self)) if k != "lambda_samples"}
        out["param_lambda_samples_count"] = len(self.lambda_samples)
        return out

    @staticmethod
    def overrides(table: dict | None, where: str = "[lattice.material]") -> dict:
        """The validated values of a ``[lattice.material]`` table (only the keys it gives)."""
        table = {} if table is None else table
        ps = S.params(LatticeParams)
        S.check_keys(table, list(ps), where)
        out = {k: ps[k].validate(v, k, where) for k, v in table.items()}
        if out.get("lambda_samples") and "lambda_mean" not in out:
            out["lambda_mean"] = math.fsum(out["lambda_samples"]) / len(out["lambda_samples"])
        return out

    @classmethod
    def resolve(cls, overrides: dict, calibration: "Calibration | None" = None) -> "LatticeParams":
        """The parameters: the calibration's values (if any), then ``overrides`` (validated by
        :meth:`overrides`); provenance records the calibration file only when its values were read."""
        values = dict(calibration.values) if calibration is not None else {}
        values.update(overrides)
        source = calibration.source if calibration is not None else {}
        ageing = calibration.ageing if calibration is not None else "no calibration file read"
        return S.build(cls, {**values, "source": source, "ageing": ageing}, "[lattice.material]")

    @classmethod
    def from_calibration(cls, path, overrides: dict | None = None) -> "LatticeParams":
        """The parameters a calibration file gives (checked), with ``overrides`` ({key: value}) on top."""
        return cls.resolve(cls.overrides(overrides), Calibration.read(path))


@dataclass(frozen=True, eq=False)
class Calibration:
    """What the lattice reads of a calibration file: its checked values, and where they came from."""

    values: dict
    path: str
    sha256: str
    ageing: object = None  # lattice.ageing.AgeingLaw, or the one line saying what the file lacks for it

    @property
    def source(self) -> dict:
        return {"calibration_file": self.path, "calibration_sha256": self.sha256}

    @classmethod
    def read(cls, path, *, dataset=None, sha256: str | None = None) -> "Calibration":
        """Open ``path`` (or use ``dataset``, its contents already in memory, with the file's ``sha256``)
        and check it: every variable the lattice reads has its units and a finite value, and G, chi and
        c (or k with A_cal) are there. A one-line InputError otherwise."""
        path = Path(path)
        ds = dataset if dataset is not None else read_dataset(path)
        values = {name: check_variable(ds, name, str(path), unit)
                  for name, unit in CALIBRATION_VARIABLES.items() if name in ds}
        missing = [n for n in ("G", "chi") if n not in values]
        if "c" not in values and "k" not in values:
            missing.append("c (or k with A_cal)")
        if missing:
            raise InputError(f"{path}: calibration variable(s) missing: {', '.join(missing)}; a calibration "
                             "needs G, chi and c (or k and A_cal), with units (see mesofoam.lattice.params)")
        if "c" not in values:
            if "A_cal" not in values:
                raise InputError(f"{path}: k given without A_cal: cannot form c = 2 G A_cal k / T")
            values["c"] = 2 * values["G"] * values["A_cal"] * values["k"] / values.get("T", 1.0)
        values.pop("k", None)
        values.pop("A_cal", None)
        for name, unit in MEASURED_VARIABLES.items():  # only in calibrations whose runs recorded them
            if name in ds and math.isfinite(float(ds[name])):
                values[name] = check_variable(ds, name, str(path), unit)
        if "lambda_samples" in ds:
            var = ds["lambda_samples"]
            if var.ndim != 1 or var.attrs.get("units") != "sqrt(A)":
                raise InputError(f"{path}: lambda_samples must be 1-D with units 'sqrt(A)'")
            lam = tuple(float(x) for x in var.values)
            if not (lam and all(math.isfinite(x) and x > 0 for x in lam)):
                raise InputError(f"{path}: lambda_samples must be finite lengths > 0")
            values.update(lambda_samples=lam, lambda_law="empirical", lambda_mean=math.fsum(lam) / len(lam))
        if "alpha_law" in ds.attrs:
            law = str(ds.attrs["alpha_law"])
            if law not in ALPHA_LAWS:
                raise InputError(f"{path}: alpha_law {law!r} unknown; allowed: {', '.join(ALPHA_LAWS)}")
            values["alpha_law"] = law
        digest = sha256 if sha256 is not None else hashlib.sha256(path.read_bytes()).hexdigest()
        try:
            ageing = AgeingLaw.from_calibration(ds, str(path))
        except InputError as exc:
            ageing = str(exc)
        return cls(values, str(path), digest, ageing)


def names() -> list[str]:
    """The ``[lattice.material]`` keys."""
    return list(S.params(LatticeParams))
