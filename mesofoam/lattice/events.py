"""Coarsening-driven events: a space–time Poisson process and the two-state orientation rule.

Coarsening makes rearrangements happen regardless of stress, at rate R(t) per area, so positions
(uniform over the sites) and times are a Poisson process that kinetic Monte Carlo draws exactly: with
Λ(t) = A ∫₀ᵗ R the expected count in a box of area A, the n-th event is at Λ⁻¹(E₁ + … + Eₙ), Eᵢ unit
exponentials. Only the orientation depends on stress (rule in ``mesofoam.lattice.kernels``).

Random streams come from one ``numpy.random.SeedSequence`` spawned into independent children for
times, sites, orientations and lengths, so turning an output on (e.g. the event table, which needs
sites in mean field) never changes the dynamics.
"""
from __future__ import annotations

import math

import numpy as np

from ..core.errors import InputError
from .kernels import HALVES, TWO_STATE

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


def law_code(alpha_law: str) -> int:
    """Kernel code of an orientation law name."""
    return {"two_state": TWO_STATE, "halves": HALVES}[alpha_law]


def mean_sin2alpha(alpha_law: str, chi_law: float, s1: float, s2: float) -> float:
    """⟨sin 2α⟩ of the orientation law at a fixed local stress (s1, s2), exactly (incl. clipping).

    two-state: α0 uniform in [0, π/2), ⟨sin 2α⟩ = ⟨(2P − 1) sin 2α0⟩ = χ̃ s2 / 2 when P is not clipped;
    halves: α uniform in the half chosen with P+ = ½(1 + χ s2): ⟨sin 2α⟩ = (2/π)(2P+ − 1).
    """
    if alpha_law == "halves":
        p = min(max(0.5 * (1 + chi_law * s2), 0.0), 1.0)
        return (2 / math.pi) * (2 * p - 1)
    # two-state: integrate (2 P(a0) − 1) sin 2a0 over a0 in [0, π/2) (Gauss–Legendre, P clipped)
    x, w = np.polynomial.legendre.leggauss(400)
    a0 = (x + 1) * math.pi / 4
    p = np.clip(0.5 * (1 + chi_law * (s1 * np.cos(2 * a0) + s2 * np.sin(2 * a0))), 0, 1)
    return float(np.sum(w * (2 * p - 1) * np.sin(2 * a0)) / 2)
