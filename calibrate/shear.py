"""Quasistatic simple-shear strain ramp without coarsening: stress–strain curve, G and σ_y.

The strain γ (U2 = γ x1) is raised in steps ``dgamma``: each step shears the vertices affinely with the
box, then relaxes to equilibrium at the new strain, with T1s (``relax``). The cell is re-mapped when
|γ| passes 1/2 (``remap_box``), so ramps go past γ = 1. Units: stress T/sqrt<A>, T = 1.

* G: the exact linear shear modulus of the starting equilibrium (``shear_modulus``).
* σ_y: the mean shear stress σ12 on the plateau, the strains ≥ ``plateau_from`` (default: the second
  half of the ramp), with its standard error over the plateau points (correlated: a rough error bar).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from mesofoam.calibrate.foam.equilibrium import shear_modulus
from mesofoam.calibrate.foam.geometry import energy, stress_tensor
from mesofoam.calibrate.foam.network import Foam
from mesofoam.calibrate.foam.relax import relax
from mesofoam.calibrate.foam.remap import remap_box
from mesofoam.core.errors import ConvergenceError


@dataclass
class ShearResult:
    strain: np.ndarray  # accumulated γ at each point
    stress: np.ndarray  # σ12 (T/sqrt<A>)
    energy: np.ndarray  # total film length (T sqrt<A>)
    t1s: np.ndarray  # T1s during the relaxation that reached each point
    G: float  # linear shear modulus at the start (T/sqrt<A>)
    sigma_y: float  # mean plateau stress (T/sqrt<A>)
    sigma_y_err: float
    plateau_from: float
    n_bubbles: int


def strain_ramp(
    foam: Foam,
    max_strain: float,
    dgamma: float = 0.01,
    *,
    lc: float = 0.05,
    tol: float = 1e-10,
    plateau_from: float | None = None,
    progress=None,
) -> ShearResult:
    """Shear ``foam`` (edited in place) quasistatically from its strain by ``max_strain`` (sign = direction)."""
    if not (np.isfinite(max_strain) and max_strain != 0):
        raise ValueError(f"max_strain must be a finite non-zero number, got {max_strain}")
    if not (np.isfinite(dgamma) and 0 < dgamma <= 0.1):
        raise ValueError(f"dgamma must be in (0, 0.1], got {dgamma}")
    relax(foam, "strain", lc=lc, tol=tol)
    G = shear_modulus(foam)
    n = int(np.ceil(abs(max_strain) / dgamma))
    step = max_strain / n
    offset = remap_box(foam)
    gamma0 = offset + foam.box.gamma
    strain, stress, en, nt1 = [gamma0], [stress_tensor(foam)[0, 1]], [energy(foam)], [0]
    for i in range(n):
        t1s = _shear_step(foam, step, lc, tol)
        offset += remap_box(foam)
        strain.append(offset + foam.box.gamma)
        stress.append(stress_tensor(foam)[0, 1])
        en.append(energy(foam))
        nt1.append(t1s)
        if progress is not None:
            progress(i + 1, n)
    strain, stress = np.array(strain), np.array(stress)
    pf = gamma0 + 0.5 * max_strain if plateau_from is None else plateau_from
    sel = (strain - pf) * np.sign(max_strain) >= 0
    plateau = stress[sel]
    sy = float(plateau.mean())
    err = float(plateau.std(ddof=1) / np.sqrt(len(plateau))) if len(plateau) > 1 else float("nan")
    return ShearResult(strain, stress, np.array(en), np.array(nt1), float(G), sy, err, float(pf), foam.n_bubbles)


def _shear_step(foam: Foam, step: float, lc: float, tol: float, depth: int = 0) -> int:
    """Shear by ``step`` (an affine shear of the vertices with the box, x2 += δγ x1, then relax): the T1s
    it took. Where the relaxation fails (a step that crosses an avalanche), the step is made again from
    the state before in two halves, down to a 64th of it."""
    before = foam.copy()
    foam.pos[:, 1] += step * foam.pos[:, 0]
    foam.box.gamma += step
    try:
        return len(relax(foam, "strain", lc=lc, tol=tol).t1s)
    except ConvergenceError:
        if depth >= 6:
            raise
        _adopt(foam, before)
        return _shear_step(foam, step / 2, lc, tol, depth + 1) + _shear_step(foam, step / 2, lc, tol, depth + 1)


def _adopt(foam: Foam, other: Foam) -> None:
    """Make ``foam`` (in place) the state of ``other``."""
    for k, v in vars(other).items():
        setattr(foam, k, v)


def shear_dataset(res: ShearResult, **attrs) -> xr.Dataset:
    """The ramp as a Dataset over ``point`` with G and σ_y (units and long names on all)."""
    return xr.Dataset(
        {
            "strain": ("point", res.strain, {"units": "1", "long_name": "accumulated simple-shear strain gamma (U2 = gamma x1)"}),
            "stress": ("point", res.stress, {"units": "T/sqrt(<A>)", "long_name": "shear stress sigma12 (Eq. 5 plus pressure term)"}),
            "energy": ("point", res.energy, {"units": "T sqrt(<A>)", "long_name": "total film length"}),
            "t1_count": ("point", res.t1s.astype(np.int32), {"units": "1", "long_name": "T1s in the relaxation that reached the point"}),
            "shear_modulus": ((), res.G, {"units": "T/sqrt(<A>)", "long_name": "linear shear modulus G at the start (exact linear response)"}),
            "yield_stress": ((), res.sigma_y, {"units": "T/sqrt(<A>)", "long_name": "yield stress sigma_y: mean plateau shear stress"}),
            "yield_stress_error": ((), res.sigma_y_err, {"units": "T/sqrt(<A>)", "long_name": "standard error of the plateau mean (correlated points: rough)"}),
            "plateau_from": ((), res.plateau_from, {"units": "1", "long_name": "strain from which the plateau is averaged"}),
        },
        attrs={"n_bubbles": res.n_bubbles, **attrs},
    )
