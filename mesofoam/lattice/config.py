"""What a lattice run is asked to do: size, length, control mode, seed, output cadences (``[lattice]``)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..core.errors import YieldError
from ..core.schema import Choice, Int, Num, param

CONTROLS = ("stress", "strain")


@dataclass(frozen=True)
class RunConfig:
    """The scalar keys of ``[lattice]`` (units in their docs)."""

    L: int = param(64, Int(4), "sites", "sites per side of the periodic lattice")
    n_events: int = param(10000, Int(1), "events", "coarsening events to draw")
    sigma: float = param(0.0, Num(), "T/sqrt(A)",
                         "imposed shear stress sigma_xy (control = stress) or initial stress (strain)")
    control: str = param("stress", Choice(*CONTROLS), "",
                         "the q = 0 mode: stress (creep, box strain grows) | strain (relaxation)")
    seed: int = param(0, Int(0), "", "SeedSequence entropy of the run", shown_default="the top-level seed")
    series_points: int = param(200, Int(1), "rows", "rows of the time series")
    event_table_every: int = param(1, Int(0), "events", "record every n-th event in the event table (0: none)")


def check_creep_stress(sigma: float, sigma_y: float, control: str = "stress", where: str = "",
                       key: str = "lattice.sigma") -> None:
    """Creep needs |σ| < σ_y (no quasistatic state above it): a one-line YieldError naming ``key``."""
    if control == "stress" and abs(sigma) >= sigma_y:
        raise YieldError(f"{where + ': ' if where else ''}{key} = {sigma!r} is not allowed; creep needs "
                         f"|sigma| < sigma_y = {sigma_y:g} T/sqrt(A) (no quasistatic state; lower sigma)")


def events_for(events_per_site: float, L: int) -> int:
    """n_events for a number of events per site."""
    return int(math.ceil(events_per_site * L * L))
