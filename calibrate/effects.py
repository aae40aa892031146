"""Bubble-scale effects, composed as a list from a scene's ``[calibrate] effects``, and the creep run
they build (the task the calibration ensemble runs for one sample at one stress).

    coarsening       gas diffusion (von Neumann's law) with T1s and T2s; without it the foam is only
                     brought to equilibrium at the imposed stress or strain (no time evolution)
    imposed_stress   σ12 held at the run's stress, the box strain follows (creep)   } exactly one
    imposed_strain   the box strain held fixed (stress relaxation)                   }
    t1_records       the T1 table (λ, α, δγ, α_B, side counts, G, …) of every T1; without it T1s are
                     only counted: the per-T1 geometry (arcs, neighbour sets, the small bubble's
                     stress tensor) and the tangent modulus are never computed and no record is built

An effect is an object with typed options (``Options``, a frozen dataclass of
``mesofoam.core.schema.param`` fields: ``imposed_stress.increments``; empty for the others) and hooks; :func:`mesofoam.calibrate.creep.creep` (the engine's
driver) and :class:`~mesofoam.calibrate.foam.coarsen.Coarsening` (the engine) call every hook of every
effect they were given, in order, and do nothing else effect-specific. The hooks, all no-ops on
:class:`BubbleEffect`:

    control(sigma)            -> (mode, sigma) or None: the control of the run ("stress" or "strain" and
                                 the imposed stress); exactly one effect answers
    prepare(foam, sigma, lc, tol)   bring the relaxed foam to the control's state (imposed_stress:
                                 load it to σ in its option ``increments`` of stress steps)
    evolve(run, until_bubbles, progress)   advance the run in time (coarsening: until that many bubbles)
    before_event(run, kind)   just before a T1 or T2 event (t1_records: the tangent modulus G)
    after_event(run, event)   just after it (t1_records: the T1 records; ``records.Event``)
    attrs(run) -> dict        attributes of the run's Dataset (t1_records: ``t1_count``, the recorded T1s)

The calibration fits creep runs T1 by T1, so it needs all of ``coarsening``, ``imposed_stress`` and
``t1_records`` (the default); :func:`check_for_calibration` says so when one is missing.
Units: T = 1, ⟨A⟩_0 = 1, stress T/√⟨A⟩, time 1/(κT).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

from ..core.errors import SceneError
from ..core.schema import Int, param, pick

from .foam.records import T1Recorder


@dataclass(frozen=True)
class NoOptions:
    """An effect without options."""


class BubbleEffect:
    """An effect at the bubble scale: ``name``, ``Options`` (typed), ``options``, and the hooks of the
    module docstring (no-ops here)."""

    name = ""
    Options = NoOptions

    def __init__(self, options=None):
        self.options = self.Options() if options is None else options

    def __repr__(self):
        return self.name

    def control(self, sigma: float):
        return None

    def prepare(self, foam, sigma: float, lc: float, tol: float) -> None:
        pass

    def evolve(self, run, until_bubbles: int, progress=None) -> None:
        pass

    def before_event(self, run, kind: str) -> None:
        pass

    def after_event(self, run, event) -> None:
        pass

    def attrs(self, run) -> dict:
        return {}


class Coarsening(BubbleEffect):
    """Gas diffusion through the films (dA_i/dt = (π/3) κ T (n_i − 6)), with T1s and T2s: the run is
    advanced in time until ``until_bubbles`` remain."""

    name = "coarsening"

    def evolve(self, run, until_bubbles, progress=None):
        if not 3 <= until_bubbles < run.foam.n_bubbles:
            raise ValueError(f"until_bubbles must be between 3 and {run.foam.n_bubbles - 1}, got {until_bubbles}")
        run.run(until_bubbles, progress=progress)


@dataclass(frozen=True)
class ImposedStressOptions:
    increments: int = param(8, Int(1, 1000), "", "stress increments of the loading from 0 to the imposed stress")


class ImposedStress(BubbleEffect):
    """σ12 = σ at every equilibrium: the box strain is an unknown (creep); the foam is loaded to σ first,
    in ``options.increments`` equilibria at imposed stress."""

    name = "imposed_stress"
    Options = ImposedStressOptions

    def control(self, sigma):
        return "stress", float(sigma)

    def prepare(self, foam, sigma, lc, tol):
        from mesofoam.calibrate import creep

        creep.load(foam, sigma, self.options.increments, lc=lc, tol=tol)


class ImposedStrain(BubbleEffect):
    """The box strain is fixed: the stress relaxes."""

    name = "imposed_strain"

    def control(self, sigma):
        return "strain", 0.0


class T1Records(T1Recorder, BubbleEffect):
    """One record per T1: the table the calibration fits (λ, α, δγ, α_B, sides before/after, G);
    its event hooks are :class:`~mesofoam.calibrate.foam.records.T1Recorder`'s."""

    name = "t1_records"

    def attrs(self, run):
        return {"t1_count": len(run.t1s)}


EFFECTS = {c.name: c for c in (Coarsening, ImposedStress, ImposedStrain, T1Records)}
DEFAULT = ("coarsening", "imposed_stress", "t1_records")


def build_effects(names, where: str = "[calibrate] effects") -> list[BubbleEffect]:
    """Effect objects for ``names``: unknown, repeated or conflicting names are SceneErrors."""
    out = [EFFECTS[n]() for n in pick(names, EFFECTS, where, "bubble-scale effect")]
    controls = [e.name for e in out if e.control(0.0) is not None]
    if len(controls) != 1:
        raise SceneError(f"{where}: name exactly one of imposed_stress, imposed_strain; got "
                         f"{', '.join(controls) or 'neither'}")
    return out


def check_for_calibration(effects, where: str = "[calibrate] effects") -> None:
    """The calibration fits creep T1 by T1: it needs coarsening, imposed_stress and t1_records."""
    names = {e.name for e in effects}
    missing = [n for n in DEFAULT if n not in names]
    if missing:
        raise SceneError(f"{where}: the calibration fits creep runs T1 by T1 and needs "
                         f"{', '.join(DEFAULT)}; missing: {', '.join(missing)}")


class CreepTask:
    """``CreepTask(names)(spec) -> creep Dataset``: one run with the named effects (picklable for Dask).

    ``spec`` is a sample spec of ``mesofoam.calibrate.ensemble`` (bubbles, seed, areas, polydispersity, lc,
    t2_area, until_bubbles, sigma, sample, fraction). With the default effects this is exactly
    ``mesofoam.calibrate.creep.creep`` + ``creep_dataset`` (``ensemble.creep_task``).
    """

    def __init__(self, names=DEFAULT):
        self.names = tuple(names)
        self.effects = build_effects(list(self.names))

    def __call__(self, spec: dict):
        from mesofoam.calibrate.creep import creep, creep_dataset
        from mesofoam.calibrate.ensemble import make_foam

        t0 = time.perf_counter()
        run = creep(make_foam(spec), float(spec["sigma"]), spec["until_bubbles"], lc=spec["lc"],
                    a_min=spec["t2_area"], effects=self.effects)
        attrs = {"t1_count": run.state.t1_count}
        for e in self.effects:
            attrs.update(e.attrs(run))
        return creep_dataset(run, sample=spec.get("sample", 0), stress_fraction=spec.get("fraction", 0.0),
                             wall_time=time.perf_counter() - t0, effects=", ".join(self.names), **attrs)
