"""Relaxation with T1s: equilibrium of a foam whose topology may have to change on the way.

``relax`` alternates the Newton solver (``equilibrium.solve``) with T1s: a film shorter than ``lc``
that keeps shrinking under the solver's steps is swapped (the new film, perpendicular, of length
``t1_factor * lc``), then the solve resumes. Ping-pong guard: a film swapped back to the pair of bubbles
it separated a moment before is re-created longer each time (×1.5, up to ``max_flips`` times for the
same four bubbles), after which the T1 is refused and the solve must settle with the short film.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mesofoam.errors import ConvergenceError, YieldError

from .equilibrium import SolveInfo, solve
from .topology import T1Result, TopologyError, t1


@dataclass
class RelaxResult:
    info: SolveInfo
    t1s: list[T1Result] = field(default_factory=list)
    rounds: int = 0


def relax(
    foam,
    mode: str = "strain",
    sigma: float = 0.0,
    lc: float = 0.05,
    tol: float = 1e-12,
    t1_factor: float = 1.5,
    max_t1: int | None = None,
    max_flips: int = 4,
    maxiter: int = 200,
    max_strain_change: float = 2.0,
) -> RelaxResult:
    """Relax ``foam`` in place to equilibrium, with T1s on collapsing films (units: lc in sqrt<A>).

    At imposed stress, a strain that runs away by more than ``max_strain_change`` from where it started
    means the foam flows: no quasistatic state holds that stress, and :class:`YieldError` is raised.
    """
    gamma0 = foam.box.gamma
    max_t1 = 10 * foam.n_films if max_t1 is None else max_t1
    flips: dict[frozenset, int] = {}
    refused: set[frozenset] = set()
    t1s: list[T1Result] = []
    rounds = 0
    while True:
        rounds += 1
        info = solve(foam, mode, sigma, tol=tol, maxiter=maxiter, raise_on_fail=False, watch_length=lc)
        if mode == "stress" and abs(foam.box.gamma - gamma0) > max_strain_change:
            raise YieldError(
                f"imposed shear stress {sigma:g} T/sqrt<A> is more than the foam can hold: the strain ran "
                f"past {gamma0:+.3f} {'+' if foam.box.gamma > gamma0 else '-'} {max_strain_change:g} with "
                f"{len(t1s)} T1s (the stress must stay below the yield stress)"
            )
        if info.converged:
            return RelaxResult(info, t1s, rounds)
        if not info.shrinking:
            # stalled without a collapsing film in sight: look for films that have collapsed
            L = np.hypot(*foam.chords().T)
            cand = tuple(int(e) for e in np.argsort(L)[:3] if L[e] < lc)
        else:
            cand = info.shrinking
        done = False
        touched: set[int] = set()
        for e in cand:
            try:
                L_, R_, P_, Q_, *_ = _bubbles(foam, e)
            except TopologyError:
                continue
            quad = frozenset((L_, R_, P_, Q_))
            if quad & touched:  # one T1 per neighbourhood per round
                continue
            if quad in refused:
                continue
            n = flips.get(quad, 0)
            if n >= max_flips:
                refused.add(quad)
                continue
            try:
                res = t1(foam, e, t1_factor * lc * 1.5**n)
            except TopologyError:
                continue
            flips[quad] = n + 1
            t1s.append(res)
            touched |= quad
            done = True
        if not done:
            # nothing to swap: let the solver finish without watching (raises if it cannot)
            info = solve(foam, mode, sigma, tol=tol, maxiter=maxiter, raise_on_fail=True)
            return RelaxResult(info, t1s, rounds)
        if len(t1s) > max_t1:
            raise ConvergenceError(f"relaxation needed more than {max_t1} T1s; the foam does not settle")


def _bubbles(foam, e):
    from .topology import t1_bubbles

    return t1_bubbles(foam, e)
