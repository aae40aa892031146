"""The calibration file's contract, once: what ``calibration.nc`` holds for the lattice, and the
orientation (α) laws both scales speak of (docs/design.md §5, §6).

The bubble scale writes these scalar variables (``mesofoam.calibrate.calibration``) and the lattice
reads them (``mesofoam.lattice.params``); each carries a ``units`` attribute equal to the one listed.
``A`` is the initial mean bubble area ⟨A⟩₀ and ``time`` the coarsening unit 1/(κT).

Orientation laws (P+ − P− = χσ under a pure shear stress σ in both):

* ``two_state``: α0 uniform in [0, π/2); the event takes α0 with probability
  P = ½[1 + χ̃ (s1 cos 2α0 + s2 sin 2α0)], else α0 − π/2, with χ̃ = πχ/2;
* ``halves``: α uniform in the half chosen with P+ = ½(1 + χ s2) (only P± biased, the paper's form).
"""
from __future__ import annotations

import functools
import math

import numpy as np

from .errors import InputError

#: what the lattice reads: name -> units
CALIBRATION_VARIABLES = {
    "G": "T/sqrt(A)", "sigma_y": "T/sqrt(A)", "k": "1/sqrt(A)", "A_cal": "A", "c": "1", "chi": "sqrt(A)/T",
    "R": "1/(A time)", "R_age_time": "time", "R_age_exponent": "1", "lambda_mean": "sqrt(A)", "T": "T",
    "lambda_alpha_coupling": "1",
}
#: the laws of an ageing foam (over the dimension ``age``; coordinate ``age``, bin centres in time), read by
#: the lattice's ageing_material effect: name -> (units, meaning)
AGEING_VARIABLES = {
    "age_mean_area": ("A", "mean bubble area <A>(t) over the age bin"),
    "age_t1_rate_per_bubble": ("1/time", "T1s per bubble per unit time in the age bin"),
    "age_G": ("T/sqrt(A)", "tangent shear modulus at the T1s of the age bin"),
    "age_lambda_mean": ("sqrt(A)", "mean length of the new films of the age bin"),
    "age_chi": ("sqrt(A)/T", "susceptibility P+ - P- = chi sigma fitted in the age bin"),
}
#: a law over the same age bins that only smooth_recovery with law = "age" reads: name -> (units, long name)
AGEING_OPTIONAL = {
    "age_smooth_recovery": ("1", "r in the age bin: the part of its T1 steps' dipole strain its coarsening "
                                 "steps take back (smooth = -r dipoles + b over the runs)"),
}
#: scalars the ageing_material effect reads besides the laws: name -> units
AGEING_SCALARS = {"c_plastic": "1"}
#: measurements the lattice reads when a calibration has them (finite): name -> units. The T1's footprints
#: (second moments per axis, in A: length^2 in units of sqrt(<A>_0)), read by elastic_interactions with
#: footprint = "measured"; the smooth recovery r, read by the smooth_recovery effect
MEASURED_VARIABLES = {"footprint_source": "A", "footprint_reading": "A", "smooth_recovery": "1"}
#: the orientation laws; the index is the code the lattice kernels use
ALPHA_LAWS = ("two_state", "halves")


def law_code(alpha_law: str) -> int:
    """The kernels' code of an orientation law (0 two_state, 1 halves)."""
    if alpha_law not in ALPHA_LAWS:
        raise InputError(f"alpha law {alpha_law!r} unknown; allowed: {', '.join(ALPHA_LAWS)}")
    return ALPHA_LAWS.index(alpha_law)


def chi_coefficient(alpha_law: str, chi: float) -> float:
    """The coefficient the law multiplies the local stress by: χ̃ = πχ/2 (two_state) or χ (halves)."""
    law_code(alpha_law)
    return math.pi * chi / 2 if alpha_law == "two_state" else chi


@functools.lru_cache(maxsize=1)
def _nodes(n: int = 400):
    return np.polynomial.legendre.leggauss(n)


def mean_sin2alpha(alpha_law: str, chi_law: float, s1: float, s2: float) -> float:
    """⟨sin 2α⟩ of the law at a fixed local stress (s1, s2), exactly (clipping of P included).

    two_state: ⟨(2P − 1) sin 2α0⟩ over α0 (= χ̃ s2/2 unclipped; Gauss–Legendre, 400 nodes);
    halves: (2/π)(2P+ − 1). ``chi_law`` is :func:`chi_coefficient`."""
    if law_code(alpha_law) == 1:
        p = min(max(0.5 * (1 + chi_law * s2), 0.0), 1.0)
        return (2 / math.pi) * (2 * p - 1)
    a0, w, p = _two_state(chi_law, s1, s2)
    return float(np.sum(w * (2 * p - 1) * np.sin(2 * a0)) / 2)


def _two_state(chi_law: float, s1: float, s2: float):
    """The two-state law on the Gauss–Legendre nodes of α0 ∈ [0, π/2): (α0, weights, clipped P)."""
    x, w = _nodes()
    a0 = (x + 1) * math.pi / 4
    return a0, w, np.clip(0.5 * (1 + chi_law * (s1 * np.cos(2 * a0) + s2 * np.sin(2 * a0))), 0, 1)


def p_plus_minus(alpha_law: str, chi_law: float, s1: float, s2: float) -> float:
    """P+ − P− (the mean of sign sin 2α) of the law at a fixed local stress (s1, s2), clipping included:
    two_state ⟨2P − 1⟩ over α0 (= 2χ̃ s2/π = χ s2 unclipped), halves 2P+ − 1."""
    if law_code(alpha_law) == 1:
        return 2 * min(max(0.5 * (1 + chi_law * s2), 0.0), 1.0) - 1
    _, w, p = _two_state(chi_law, s1, s2)
    return float(np.sum(w * (2 * p - 1)) / 2)


def check_variable(ds, name: str, where: str, unit: str | None = None) -> float:
    """The finite scalar ``name`` of a calibration Dataset, its units checked; a one-line InputError
    naming the file and the problem otherwise."""
    unit = CALIBRATION_VARIABLES[name] if unit is None else unit
    var = ds[name]
    if var.size != 1:
        raise InputError(f"{where}: calibration variable {name} must be a scalar, has shape {var.shape}")
    got = var.attrs.get("units")
    if got != unit:
        raise InputError(f"{where}: calibration variable {name} has units {got!r}, expected {unit!r}")
    v = float(var.values)
    if not math.isfinite(v):
        raise InputError(f"{where}: calibration variable {name} = {v} is not finite")
    return v
