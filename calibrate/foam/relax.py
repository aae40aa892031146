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

from mesofoam.core.errors import ConvergenceError, YieldError

from . import linsolve
from .equilibrium import INERTIA_MAX_UNKNOWNS, SolveInfo, is_stable, solve
from .geometry import bubble_areas, stress_tensor
from .topology import T1Result, TopologyError, t1, t1_bubbles


@dataclass
class RelaxResult:
    info: SolveInfo
    t1s: list[T1Result] = field(default_factory=list)
    rounds: int = 0
    stable: bool | None = None  # inertia check result (None: not checked, e.g. a large foam)
    saddle_escapes: int = 0


def relax(
    foam,
    mode: str = "strain",
    sigma: float = 0.0,
    lc: float = 0.05,
    tol: float = 1e-12,
    continuation: bool = True,
    max_area_step: float = 0.1,
    check_saddle: bool = True,
    ldl: bool = True,
    **kw,
) -> RelaxResult:
    """Relax ``foam`` in place to equilibrium with T1s (see :func:`relax_topology` for the options).

    Far from equilibrium a single solve can stall, so two continuations are used when ``continuation``:

    * areas: when the bubbles' areas are more than ``max_area_step`` (relative) from their targets (a raw
      Voronoi start with equal or drawn areas), the foam is first relaxed at its present areas, then the
      targets are moved to the requested ones geometrically, A(s) = A_start^(1−s) A_target^s, in steps
      that halve when a stage fails;
    * stress: at imposed stress, if the direct solve fails the stress is ramped from the present σ12
      in steps that halve on failure; a stress no step size reaches raises :class:`YieldError`.

    With ``check_saddle`` (imposed strain, foams small enough for the dense check, and only where it
    matters: a film shorter than 2 ``lc`` is left, i.e. near a T1) the result is checked to be a minimum, not a saddle (``equilibrium.is_stable``); a saddle is left by a tiny
    seeded nudge of the vertices and a new relaxation (``res.saddle_escapes`` counts them).

    ``ldl``: factorise by bordered LDLᵀ (``SolveOptions.ldl``; the same relaxation to round-off, 1.2–1.3×
    faster at 100–400 bubbles). ``relax_topology``'s own default stays SuperLU: the creep baseline.
    """
    kw["ldl"] = ldl
    t1s: list[T1Result] = []
    if continuation:
        A_now = bubble_areas(foam)
        target = foam.target_area.copy()
        if np.any(A_now <= 0):
            raise ConvergenceError("a bubble has a non-positive area: the foam is not a valid start")
        if np.abs(A_now / target - 1).max() > max_area_step:
            start = A_now * (target.sum() / A_now.sum())
            foam.target_area = start
            t1s += relax_topology(foam, "strain", 0.0, lc, tol, **kw).t1s
            _ramp(foam, lambda f, s: _set_targets(f, start, target, s),
                  lambda f: relax_topology(f, "strain", 0.0, lc, tol, **kw), t1s, "area")
            foam.target_area = target
    if mode == "stress" and continuation:
        trial = foam.copy()
        try:
            res = relax_topology(trial, mode, sigma, lc, tol, **kw)
            _adopt(foam, trial)
            res.t1s = t1s + res.t1s
            return res
        except (ConvergenceError, YieldError):
            pass
        s0 = float(stress_tensor(foam)[0, 1])
        _ramp(foam, lambda f, s: None, lambda f, s=None: None, t1s, "stress",
              stress=(s0, sigma, lambda f, sg: relax_topology(f, "stress", sg, lc, tol, **kw)))
    res = relax_topology(foam, mode, sigma, lc, tol, **kw)
    res.t1s = t1s + res.t1s
    if check_saddle and mode == "strain" and np.hypot(*foam.chords().T).min() < 2 * lc:
        _escape_saddles(foam, res, lambda f: relax_topology(f, mode, sigma, lc, tol, **kw))
    return res


def _escape_saddles(foam, res, rerun, tries: int = 3, amplitude: float = 1e-3) -> None:
    """If the equilibrium is a saddle, nudge the vertices (seeded, tiny) and relax again."""
    if 2 * foam.n_vertices + foam.n_bubbles > INERTIA_MAX_UNKNOWNS:
        return
    rng = np.random.default_rng(12345)
    for k in range(tries + 1):
        res.stable = is_stable(foam)
        if res.stable or k == tries:
            return
        foam.pos += amplitude * rng.standard_normal(foam.pos.shape)
        more = rerun(foam)
        res.t1s += more.t1s
        res.info = more.info
        res.saddle_escapes += 1


def _set_targets(foam, start, target, s):
    A = start ** (1 - s) * target**s
    foam.target_area = A * (target.sum() / A.sum())


def _adopt(foam, other) -> None:
    """Make ``foam`` (in place) the state of ``other``."""
    for k, v in vars(other).items():
        setattr(foam, k, v)


def _ramp(foam, set_stage, run_stage, t1s, what, stress=None, min_step=1.0 / 1024):
    """Advance a continuation parameter s from 0 to 1 in steps that halve on failure (and grow on success)."""
    s, ds = 0.0, 0.25
    while s < 1.0:
        s_new = min(1.0, s + ds)
        res = None  # drop the last stage's result (and its factorisation) before the next one
        trial = foam.copy()
        try:
            if stress is None:
                set_stage(trial, s_new)
                res = run_stage(trial)
            else:
                s0, s1, run = stress
                res = run(trial, s0 + (s1 - s0) * s_new)
        except (ConvergenceError, YieldError) as exc:
            ds /= 2
            if ds < min_step:
                if stress is not None:
                    raise YieldError(
                        f"imposed shear stress {stress[1]:g} T/sqrt<A> cannot be reached quasistatically "
                        f"(continuation stopped at {stress[0] + (stress[1] - stress[0]) * s:.4g}): "
                        "it is above what the foam can hold (its yield stress)"
                    ) from None
                raise ConvergenceError(f"{what} continuation stalled at s = {s:.4f}: {exc}") from None
            continue
        _adopt(foam, trial)
        t1s += res.t1s
        s = s_new
        ds = min(2 * ds, 0.5)


def relax_topology(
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
    on_t1=None,
    compiled: bool = False,
    factor=None,
    ldl: bool = False,
    order=None,
) -> RelaxResult:
    """Relax ``foam`` in place to equilibrium, with T1s on collapsing films (units: lc in sqrt<A>).

    ``on_t1(foam, T1Result)``, if given, is called right after every T1 (e.g. to check invariants).
    ``compiled``, ``ldl``: the numba residual and Jacobian with the compiled GMRES, LDLᵀ factorisations
    (``SolveOptions``).
    ``factor``: a factorisation of an earlier Jacobian with the same unknowns (e.g. from before a T1), the
    first solve's preconditioner; then each round's last one preconditions the next, across the round's
    T1s (on the fast path ``linsolve.follow`` updates it where the topology changed).
    ``order``: the LDLᵀ ordering of the topology before (``ldl.Order``), handed from round to round as the
    last factorisation's. Every solve here takes the baseline's Newton rules (``SolveOptions.fast`` False;
    the coarsening's fast path with ``compiled`` and ``ldl``) and no patch steps: which films collapse on the
    way depends on the iterates' path, and with the T1's patch relaxed first (fifteenth round) or by the fast
    rules (sixteenth round) some cascades were not the baseline's (docs/benchmarks.md, issue #12).

    At imposed stress, a strain that runs away by more than ``max_strain_change`` from where it started
    means the foam flows: no quasistatic state holds that stress, and :class:`YieldError` is raised.
    """
    gamma0 = foam.box.gamma
    max_t1 = 10 * foam.n_films if max_t1 is None else max_t1
    flips: dict[frozenset, int] = {}
    refused: set[frozenset] = set()
    t1s: list[T1Result] = []
    rounds = 0
    info = None
    while True:
        rounds += 1
        if info is not None and factor is not None:
            factor = info.factor  # carried across the round's T1s (updated to them by the solve)
        info = None  # the last round's factorisation is not kept while the next one is made
        info = solve(foam, mode, sigma, tol=tol, maxiter=maxiter, raise_on_fail=False, watch_length=lc,
                     compiled=compiled, factor=factor, ldl=ldl, order=order)
        order = linsolve.order_of(info.factor, order)  # handed to the next round's solve
        if mode == "stress" and abs(foam.box.gamma - gamma0) > max_strain_change:
            raise YieldError(
                f"imposed shear stress {sigma:g} T/sqrt<A> is more than what the foam can hold: the strain ran "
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
            if on_t1 is not None:
                on_t1(foam, res)
            touched |= quad
            done = True
        if not done:
            # nothing to swap: let the solver finish without watching (raises if it cannot)
            info = solve(foam, mode, sigma, tol=tol, maxiter=maxiter, raise_on_fail=True, compiled=compiled,
                         factor=None if factor is None else info.factor, ldl=ldl, order=order)
            return RelaxResult(info, t1s, rounds)
        if len(t1s) > max_t1:
            raise ConvergenceError(f"relaxation needed more than {max_t1} T1s; the foam does not settle")


def _bubbles(foam, e):
    return t1_bubbles(foam, e)


def load_to_stress(foam: Foam, sigma: float, increments: int = 8, lc: float = 0.05, tol: float = 1e-11,
         max_strain_change: float = 0.5) -> None:
    """Bring ``foam`` (in place) to equilibrium at σ12 = ``sigma`` through ``increments`` stress steps.

    Raises YieldError when a step makes the strain run away (no quasistatic state: σ ≥ σ_y).
    """
    for s in np.linspace(0.0, sigma, increments + 1)[1:] if sigma else [0.0]:
        try:
            relax(foam, "stress", float(s), lc=lc, tol=tol, max_strain_change=max_strain_change)
        except YieldError as exc:
            raise YieldError(f"imposed shear stress {sigma:g} T/sqrt<A> is above the yield stress: loading "
                             f"stopped at {s:.4g} ({exc})") from None
