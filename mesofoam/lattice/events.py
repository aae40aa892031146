"""Coarsening-driven events: a space–time Poisson process, and the random streams of a run.

Coarsening makes rearrangements happen regardless of stress, at rate R(t) per area, so positions
(uniform over the sites) and times are a Poisson process that kinetic Monte Carlo draws exactly: with
Λ(t) = A ∫₀ᵗ R the expected count in a box of area A, the n-th event is at Λ⁻¹(E₁ + … + Eₙ), Eᵢ unit
exponentials. Only the orientation depends on stress (the laws: ``mesofoam.core.contract``; the rule in
``mesofoam.lattice.kernels``).

Random streams come from one ``numpy.random.SeedSequence`` spawned into independent children for
times, sites, orientations and lengths, so turning an output on (e.g. the event table, which needs
sites in mean field) never changes the dynamics.
"""
from __future__ import annotations

import numpy as np

from ..core.errors import InputError

STREAMS = ("times", "sites", "orientations", "lengths")


def streams(seed) -> dict[str, np.random.Generator]:
    """Independent generators (PCG64) named by :data:`STREAMS`, from ``SeedSequence(seed)``."""
    children = np.random.SeedSequence(seed).spawn(len(STREAMS))
    return {name: np.random.Generator(np.random.PCG64(s)) for name, s in zip(STREAMS, children)}


class ConstantRate:
    """R(t) = R per area per time; Λ(t) = A R t."""

    def __init__(self, R: float, area: float):
        self.total = R * area  # events per time in the box

    def cumulative(self, t):
        """Λ(t) = A R t, the expected number of events by time t."""
        return self.total * np.asarray(t, dtype=float)

    def inverse(self, lam):
        """The time at which Λ reaches ``lam``."""
        return np.asarray(lam, dtype=float) / self.total


class AgeingRate:
    """R(t) = R (1 + t/τ)^(−β): the rate of a coarsening foam that slows as bubbles grow."""

    def __init__(self, R: float, area: float, tau: float, beta: float):
        self.total, self.tau, self.beta = R * area, tau, beta

    def cumulative(self, t):
        """Λ(t) = A ∫₀ᵗ R(s) ds."""
        x = 1.0 + np.asarray(t, dtype=float) / self.tau
        if self.beta == 1.0:
            return self.total * self.tau * np.log(x)
        return self.total * self.tau * (x ** (1.0 - self.beta) - 1.0) / (1.0 - self.beta)

    def inverse(self, lam):
        lam = np.asarray(lam, dtype=float)
        y = lam / (self.total * self.tau)
        if self.beta == 1.0:
            return self.tau * np.expm1(y)
        base = 1.0 + (1.0 - self.beta) * y
        if np.any(base <= 0):
            nmax = self.total * self.tau / (self.beta - 1.0)
            raise InputError(f"ageing exponent {self.beta} > 1 allows about {nmax:.3g} events in all; "
                             "ask for fewer events or a smaller exponent")
        return self.tau * (base ** (1.0 / (1.0 - self.beta)) - 1.0)
