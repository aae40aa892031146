"""Material parameters of the lattice, validated on construction, from a scene or a calibration file.

Units (absolute, the bubble scale's): line tension T; lengths in √⟨A⟩ (⟨A⟩ the initial mean bubble
area); stress in T/√⟨A⟩; time in the calibration's coarsening time unit 1/(κT). The lattice spacing
a is set by ``site_area`` = a² in ⟨A⟩ (bubble area per site); the lattice itself counts lengths in
lattice spacings.

**Calibration Dataset** (``calibration.nc``, written by the calibration stage). The lattice reads these
scalar variables; each must carry a ``units`` attribute equal to the one listed (others are ignored):

    G             T/sqrt(A)          shear modulus
    sigma_y       T/sqrt(A)          yield stress
    k             1/sqrt(A)          slope of δγ = k λ sin 2α on the calibration box
    A_cal         A                  area of the calibration box (needed with k when c is absent)
    c             1                  dipole strength p1 − p2 = c T λ (= 2 G A_cal k / T if absent)
    chi           sqrt(A)/T          susceptibility, P+ − P− = χ σ
    R             1/(A time)         T1 rate per area (at foam age 0 when ageing)
    R_age_time    time               ageing: R(t) = R (1 + t/τ)^(−β), τ (optional)
    R_age_exponent 1                 ageing exponent β (optional)
    lambda_mean   sqrt(A)            mean length ⟨λ⟩ of the new film
    T             T                  line tension (optional, default 1)
    lambda_samples sqrt(A)           optional 1-D variable: measured λ of the T1s; with it the
                                     lattice resamples λ from it (``lambda_law = "empirical"``)

and the global attribute ``alpha_law`` ("two_state" or "halves"), the orientation law the bubble-scale
data support, if the calibration says.

``A`` means ⟨A⟩ and ``time`` the coarsening time unit. Values given in the scene override the file.
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..core.errors import InputError, SceneError

ALPHA_LAWS = ("two_state", "halves")
LAMBDA_LAWS = ("fixed", "exponential", "empirical")

CALIBRATION_VARIABLES = {
    "G": "T/sqrt(A)", "sigma_y": "T/sqrt(A)", "k": "1/sqrt(A)", "A_cal": "A", "c": "1",
    "chi": "sqrt(A)/T", "R": "1/(A time)", "R_age_time": "time", "R_age_exponent": "1",
    "lambda_mean": "sqrt(A)", "T": "T",
}


@dataclass(frozen=True)
class LatticeParams:
    """Material parameters (units in the module docstring). Validated on construction."""

    G: float = 1.0                      # shear modulus, T/sqrt(A)
    c: float = 1.0                      # p1 − p2 = c T λ
    lambda_mean: float = 0.5            # ⟨λ⟩, sqrt(A)
    chi: float = 0.0                    # P+ − P− = χ σ, sqrt(A)/T (used only with stress_bias)
    R: float = 1.0                      # events per area per time
    site_area: float = 1.0              # bubble area per lattice site, A
    T: float = 1.0                      # line tension
    sigma_y: float = math.inf           # yield stress, T/sqrt(A) (inf = none given)
    bulk_modulus: float = math.inf      # 2D bulk modulus, T/sqrt(A) (inf = incompressible)
    alpha_law: str = "two_state"        # "two_state" or "halves" (docs/design.md §6)
    lambda_law: str = "fixed"           # "fixed" (λ = ⟨λ⟩), "exponential" (mean ⟨λ⟩), "empirical"
    R_age_time: float = 1.0             # ageing τ, time (used only with ageing)
    R_age_exponent: float = 1.0         # ageing β (used only with ageing)
    lambda_samples: tuple = ()          # measured λ, sqrt(A) (for "empirical": resampled)
    source: dict = field(default_factory=dict, compare=False)  # provenance of the values

    def __post_init__(self):
        for name in ("G", "c", "lambda_mean", "R", "site_area", "T", "sigma_y", "bulk_modulus",
                     "R_age_time"):
            v = getattr(self, name)
            may_be_inf = name in ("sigma_y", "bulk_modulus")  # inf = none given / incompressible
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0
                    and (may_be_inf or math.isfinite(v))):
                raise SceneError(f"lattice parameter {name} must be a number > 0"
                                 f"{'' if may_be_inf else ' and finite'}, got {v!r}")
        for name in ("chi", "R_age_exponent"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0):
                raise SceneError(f"lattice parameter {name} must be a finite number >= 0, got {v!r}")
        if self.alpha_law not in ALPHA_LAWS:
            raise SceneError(f"alpha_law {self.alpha_law!r} unknown; allowed: {', '.join(ALPHA_LAWS)}")
        if self.lambda_law not in LAMBDA_LAWS:
            raise SceneError(f"lambda_law {self.lambda_law!r} unknown; allowed: {', '.join(LAMBDA_LAWS)}")
        if self.lambda_law == "empirical":
            lam = self.lambda_samples
            if not (len(lam) > 0 and all(isinstance(x, float) and math.isfinite(x) and x > 0 for x in lam)):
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
    def chi_tilde(self) -> float:
        """Coefficient of the two-state rule, χ̃ = π χ / 2 (so that P+ − P− = χ σ under pure σ12)."""
        return math.pi * self.chi / 2

    @property
    def chi_law(self) -> float:
        """The coefficient the orientation law in use multiplies the stress by."""
        return self.chi_tilde if self.alpha_law == "two_state" else self.chi

    def eigenstrain(self, strength):
        """Eigenstrain amplitude of one event on one site: (p1 − p2) / (4 G a²) (dimensionless)."""
        return strength / (4.0 * self.G * self.site_area)

    def as_attrs(self) -> dict:
        out = {f"param_{f.name}": getattr(self, f.name) for f in dataclasses.fields(self)
               if f.name not in ("source", "lambda_samples")}
        out["param_lambda_samples_count"] = len(self.lambda_samples)
        return out

    @classmethod
    def names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls) if f.name != "source"]

    @staticmethod
    def clean(values: dict) -> dict:
        """Scene values as the dataclass wants them: ints as floats, lists of lengths as tuples."""
        out = {}
        for k, v in values.items():
            if isinstance(v, list):
                v = tuple(float(x) if isinstance(x, int) and not isinstance(x, bool) else x for x in v)
            elif isinstance(v, int) and not isinstance(v, bool):
                v = float(v)
            out[k] = v
        if out.get("lambda_samples") and "lambda_mean" not in out:
            lam = out["lambda_samples"]
            if all(isinstance(x, float) for x in lam):
                out["lambda_mean"] = math.fsum(lam) / len(lam)
        return out

    @classmethod
    def from_calibration(cls, path, overrides: dict | None = None, *, dataset=None,
                         sha256: str | None = None) -> "LatticeParams":
        """Read the variables listed in the module doc from ``path``; ``overrides`` win.

        ``dataset`` (with ``sha256``, the file's digest): the file's contents already in memory (a sweep's
        task on a worker that may not see the file); ``path`` then only names it in messages and provenance.
        """
        from ..core.io import read_dataset

        path = Path(path)
        ds = dataset if dataset is not None else read_dataset(path)
        values = {}
        for name, unit in CALIBRATION_VARIABLES.items():
            if name not in ds:
                continue
            var = ds[name]
            if var.size != 1:
                raise InputError(f"{path}: calibration variable {name} must be a scalar, has shape {var.shape}")
            got = var.attrs.get("units")
            if got != unit:
                raise InputError(f"{path}: calibration variable {name} has units {got!r}, expected {unit!r}")
            values[name] = float(var.values)
        given = set(values) | set(overrides or {})
        missing = [n for n in ("G", "chi") if n not in given]
        if "c" not in given and "k" not in given:
            missing.append("c (or k with A_cal)")
        if missing:
            raise InputError(f"{path}: calibration variable(s) missing: {', '.join(missing)}; a calibration "
                             "needs G, chi and c (or k and A_cal), with units (see mesofoam.lattice.params)")
        if "c" not in values and "k" in values:
            if "A_cal" not in values or "G" not in values:
                raise InputError(f"{path}: k given without A_cal and G: cannot form c = 2 G A_cal k / T")
            values["c"] = 2 * values["G"] * values["A_cal"] * values["k"] / values.get("T", 1.0)
        values.pop("k", None)
        values.pop("A_cal", None)
        if "lambda_samples" in ds:
            var = ds["lambda_samples"]
            if var.ndim != 1 or var.attrs.get("units") != "sqrt(A)":
                raise InputError(f"{path}: lambda_samples must be 1-D with units 'sqrt(A)'")
            values["lambda_samples"] = tuple(float(x) for x in var.values)
            values["lambda_law"] = "empirical"
            values["lambda_mean"] = math.fsum(values["lambda_samples"]) / var.size
        if "alpha_law" in ds.attrs:
            values["alpha_law"] = str(ds.attrs["alpha_law"])
        digest = sha256 if sha256 is not None else hashlib.sha256(path.read_bytes()).hexdigest()
        values.update(overrides or {})
        return cls(**values, source={"calibration_file": str(path), "calibration_sha256": digest})
