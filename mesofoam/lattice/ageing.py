"""An ageing material: the laws of a coarsening foam, measured at the bubble scale
(``mesofoam.calibrate.ageing``) and applied on the lattice by the ``ageing_material`` effect.

The calibration gives, per age bin (centres t_k, time 1/(κT), A = ⟨A⟩₀): the mean bubble area ⟨A⟩_k,
the T1s per bubble per unit time r_k, the tangent shear modulus G_k, the mean new-film length ⟨λ⟩_k,
the susceptibility χ_k; and the plastic dipole strength c_plastic; where the calibration measured it, the
smooth recovery r_k (the part of the bin's T1 strain its coarsening takes back, ``smooth_recovery`` with
law = "age"). Between bin centres the laws are
interpolated linearly in t; before the first centre they hold the first bin's value; beyond the last,
the foam is taken as self-similar: ⟨A⟩ grows at the last bins' rate, and G ∝ ⟨A⟩^−1/2,
⟨λ⟩ ∝ ⟨A⟩^1/2, r ∝ 1/⟨A⟩, χ constant (the hypotheses docs/multiscale.md tests), the recovery at its last
value.

The lattice's event rate per area is R(t) = r(t)/⟨A⟩(t) (events per bubble per time, over the area of a
bubble); it is integrated exactly on a fine grid of piecewise-constant steps (:class:`TabulatedRate`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.contract import AGEING_OPTIONAL, AGEING_SCALARS, AGEING_VARIABLES
from ..core.errors import InputError


@dataclass(frozen=True)
class State:
    """The material at one moment: modulus (T/√A), dipole strength (1), mean λ (√A), χ (√A/T), ⟨A⟩ (A),
    smooth recovery r (1; NaN where not measured)."""

    G: float
    c: float
    lambda_mean: float
    chi: float
    mean_area: float
    smooth_recovery: float = math.nan


@dataclass(frozen=True)
class AgeingLaw:
    """The laws of ageing over the age bins (arrays over the bins; units in the module docstring)."""

    time: tuple
    mean_area: tuple
    t1_rate_per_bubble: tuple
    G: tuple
    lambda_mean: tuple
    chi: tuple
    c_plastic: float
    smooth_recovery: tuple | None = None  # r_k; None: not measured

    def __post_init__(self):
        n = len(self.time)
        arrays = (self.mean_area, self.t1_rate_per_bubble, self.G, self.lambda_mean, self.chi) + (
            () if self.smooth_recovery is None else (self.smooth_recovery,))
        if n < 2 or any(len(a) != n for a in arrays):
            raise InputError("ageing laws need two or more age bins, every law on the same bins")
        if not all(math.isfinite(x) for a in (self.time,) + arrays for x in a):
            raise InputError("ageing laws must be finite in every age bin (a bin without T1s at some stress "
                             "gives no chi: use fewer age bins or more samples)")
        if not (np.all(np.diff(self.time) > 0) and min(self.mean_area) > 0 and min(self.G) > 0
                and min(self.t1_rate_per_bubble) > 0 and min(self.lambda_mean) > 0):
            raise InputError("ageing laws: times must increase; <A>, r, G, <lambda> must be > 0")

    @classmethod
    def from_calibration(cls, ds, where: str) -> "AgeingLaw":
        """The laws of a calibration Dataset; a one-line InputError naming what is missing."""
        missing = [n for n in list(AGEING_VARIABLES) + list(AGEING_SCALARS) if n not in ds]
        if missing:
            raise InputError(f"{where}: the ageing_material effect needs the calibration variables "
                             f"{', '.join(missing)} (a calibration made with the T1 moduli recorded, "
                             "mesofoam calibrate)")
        laws = {**AGEING_VARIABLES, **{n: v for n, v in AGEING_OPTIONAL.items() if n in ds}}
        for name, (unit, _) in laws.items():
            if ds[name].attrs.get("units") != unit or ds[name].dims != ("age",):
                raise InputError(f"{where}: {name} must be over the dimension age with units {unit!r}")
        for name, unit in AGEING_SCALARS.items():
            if ds[name].attrs.get("units") != unit:
                raise InputError(f"{where}: {name} must have units {unit!r}")
        col = {n: tuple(float(x) for x in ds[n].values) for n in laws}
        return cls(time=tuple(float(x) for x in ds["age"].values), mean_area=col["age_mean_area"],
                   t1_rate_per_bubble=col["age_t1_rate_per_bubble"], G=col["age_G"],
                   lambda_mean=col["age_lambda_mean"], chi=col["age_chi"], c_plastic=float(ds["c_plastic"]),
                   smooth_recovery=col.get("age_smooth_recovery"))

    # -- the laws at any time
    def _area_slope(self) -> float:
        t, a = np.asarray(self.time), np.asarray(self.mean_area)
        return float((a[-1] - a[-2]) / (t[-1] - t[-2]))

    def mean_area_at(self, t):
        """⟨A⟩(t) (A): through ⟨A⟩(0) = ⟨A⟩₀ = 1 (the unit) and the bins' values, linear beyond the last."""
        t = np.asarray(t, float)
        tt, a = np.asarray(self.time), np.asarray(self.mean_area)
        if tt[0] > 0:
            tt, a = np.concatenate([[0.0], tt]), np.concatenate([[1.0], a])
        inside = np.interp(t, tt, a)
        return np.where(t > tt[-1], a[-1] + self._area_slope() * (t - tt[-1]), inside)

    def _law(self, values, t, power):
        """A law interpolated in t, continued beyond the last bin as (⟨A⟩/⟨A⟩_last)^power."""
        t = np.asarray(t, float)
        tt, v = np.asarray(self.time), np.asarray(values)
        scale = (self.mean_area_at(t) / self.mean_area[-1]) ** power
        return np.where(t > tt[-1], v[-1] * scale, np.interp(t, tt, v))

    def state(self, t: float) -> State:
        r = math.nan if self.smooth_recovery is None else float(self._law(self.smooth_recovery, t, 0.0))
        return State(G=float(self._law(self.G, t, -0.5)), c=self.c_plastic,
                     lambda_mean=float(self._law(self.lambda_mean, t, 0.5)), chi=float(self._law(self.chi, t, 0.0)),
                     mean_area=float(self.mean_area_at(t)), smooth_recovery=r)

    def rate_per_area(self, t):
        """R(t) = r(t)/⟨A⟩(t), events per area per time."""
        return self._law(self.t1_rate_per_bubble, t, -1.0) / self.mean_area_at(t)

    def events_by(self, area: float, t: float) -> float:
        """The expected number of events in a box of ``area`` by time ``t``."""
        return float(TabulatedRate(self, area, t).cumulative(t))

    def total_events(self, area: float) -> float:
        """All the events a box of ``area`` ever makes: A ∫₀^∞ R (finite: beyond the last bin R ∝ ⟨A⟩^−2
        and ⟨A⟩ grows linearly — the bubbles coarsen away)."""
        t_last = self.time[-1]
        head = self.events_by(area, t_last)
        return float(head + area * self.rate_per_area(t_last) * self.mean_area[-1] / self._area_slope())

    def rate(self, area: float, events: int) -> "TabulatedRate":
        """The rate law of a box of ``area``, tabulated past the time of its ``events``-th event."""
        total = self.total_events(area)
        if events >= total:
            raise InputError(f"an ageing foam of {area:g} bubble areas makes about {total:.4g} coarsening events "
                             f"in all (its bubbles coarsen away); {events} were asked for: ask for fewer")
        t_max = 2 * self.time[-1]
        while float(TabulatedRate(self, area, t_max).cumulative(t_max)) < events:
            t_max *= 2
        return TabulatedRate(self, area, t_max)


class TabulatedRate:
    """Λ(t) = A ∫₀ᵗ R, with R constant on each of ``steps`` equal steps of [0, t_max] (its value at the
    step's middle) and beyond t_max at its value there; exact inverse (piecewise linear)."""

    def __init__(self, law: AgeingLaw, area: float, t_max: float, steps: int = 8192):
        self.edges = np.linspace(0.0, t_max, steps + 1)
        mid = 0.5 * (self.edges[1:] + self.edges[:-1])
        self.r = area * law.rate_per_area(mid)
        self.cum = np.concatenate([[0.0], np.cumsum(self.r * np.diff(self.edges))])
        self.tail = float(area * law.rate_per_area(t_max))

    def cumulative(self, t):
        t = np.asarray(t, float)
        inside = np.interp(t, self.edges, self.cum)
        return np.where(t > self.edges[-1], self.cum[-1] + self.tail * (t - self.edges[-1]), inside)

    def inverse(self, lam):
        lam = np.asarray(lam, float)
        inside = np.interp(lam, self.cum, self.edges)
        return np.where(lam > self.cum[-1], self.edges[-1] + (lam - self.cum[-1]) / self.tail, inside)
