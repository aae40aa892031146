"""Bubble-scale effects, composed as a list from a scene's ``[calibrate] effects``, and the creep run
they build (the task the calibration ensemble runs for one sample at one stress).

    coarsening       gas diffusion (von Neumann's law) with T1s and T2s; without it the foam is only
                     brought to equilibrium at the imposed stress or strain (no time evolution)
    imposed_stress   σ12 held at the run's stress, the box strain follows (creep)   } exactly one
    imposed_strain   the box strain held fixed (stress relaxation)                   }
    t1_records       the T1 table (λ, α, δγ, α_B, side counts, …) of every T1; without it T1s are
                     only counted: the per-T1 geometry (arcs, neighbour sets, the small bubble's
                     stress tensor) is never computed and no record is built

The calibration fits creep runs T1 by T1, so it needs all of ``coarsening``, ``imposed_stress`` and
``t1_records`` (the default); :func:`check_for_calibration` says so when one is missing.
Units: T = 1, ⟨A⟩_0 = 1, stress T/√⟨A⟩, time 1/(κT).
"""
from __future__ import annotations

import time

from ..core.errors import SceneError


class BubbleEffect:
    """An effect at the bubble scale: ``name``, ``needs`` (what it makes the run build)."""

    name = ""
    needs: frozenset = frozenset()

    def __repr__(self):
        return self.name


class Coarsening(BubbleEffect):
    """Gas diffusion through the films (dA_i/dt = (π/3) κ T (n_i − 6)), with T1s and T2s."""

    name = "coarsening"
    needs = frozenset({"time_stepping"})


class ImposedStress(BubbleEffect):
    """σ12 = σ at every equilibrium: the box strain is an unknown (creep)."""

    name = "imposed_stress"
    needs = frozenset({"control"})


class ImposedStrain(BubbleEffect):
    """The box strain is fixed: the stress relaxes."""

    name = "imposed_strain"
    needs = frozenset({"control"})


class T1Records(BubbleEffect):
    """One record per T1: the table the calibration fits (λ, α, δγ, α_B, sides before/after)."""

    name = "t1_records"
    needs = frozenset({"t1_table"})


EFFECTS = {c.name: c for c in (Coarsening, ImposedStress, ImposedStrain, T1Records)}
DEFAULT = ("coarsening", "imposed_stress", "t1_records")


def build_effects(names, where: str = "[calibrate] effects") -> list[BubbleEffect]:
    """Effect objects for ``names``: unknown, repeated or conflicting names are SceneErrors."""
    if not (isinstance(names, (list, tuple)) and all(isinstance(n, str) for n in names)):
        raise SceneError(f"{where} must be a list of effect names; allowed: {', '.join(EFFECTS)}")
    out = []
    for n in names:
        if n not in EFFECTS:
            raise SceneError(f"{where}: unknown bubble-scale effect {n!r}; allowed: {', '.join(EFFECTS)}")
        if n in [e.name for e in out]:
            raise SceneError(f"{where}: effect {n!r} named twice")
        out.append(EFFECTS[n]())
    controls = [e.name for e in out if "control" in e.needs]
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


def _counting_coarsening():
    """A Coarsening that counts T1s and records none (built only when ``t1_records`` is absent)."""
    from mesofoam.calibrate.foam.coarsen import Coarsening as Base

    class CountingCoarsening(Base):
        t1_count = 0
        records_t1s = False

        def _record_t1s(self, pre, results, g0, s0, group, after_t2, modulus=None):
            self.t1_count += len(results)

    return CountingCoarsening


class CreepTask:
    """``CreepTask(names)(spec) -> creep Dataset``: one run with the named effects (picklable for Dask).

    ``spec`` is a sample spec of ``mesofoam.calibrate.ensemble`` (bubbles, seed, areas, polydispersity, lc,
    t2_area, until_bubbles, sigma, sample, fraction). With the default effects this is exactly
    ``mesofoam.calibrate.creep.creep`` + ``creep_dataset``.
    """

    def __init__(self, names=DEFAULT):
        self.names = tuple(names)
        self.effects = build_effects(list(self.names))

    def __call__(self, spec: dict):
        from mesofoam.calibrate.creep import creep_dataset, load
        from mesofoam.calibrate.ensemble import make_foam
        from mesofoam.calibrate.foam.coarsen import Coarsening as Base
        from mesofoam.calibrate.foam.equilibrium import shear_modulus
        from mesofoam.calibrate.foam.relax import relax

        t0 = time.perf_counter()
        names = set(self.names)
        mode = "stress" if "imposed_stress" in names else "strain"
        sigma = float(spec["sigma"]) if mode == "stress" else 0.0
        foam = make_foam(spec)
        relax(foam, "strain", lc=spec["lc"], tol=1e-11)
        G = shear_modulus(foam)
        if mode == "stress":
            load(foam, sigma, lc=spec["lc"], tol=1e-11)
        cls = Base if "t1_records" in names else _counting_coarsening()
        run = cls(foam, mode, sigma, lc=spec["lc"], a_min=spec["t2_area"], tol=1e-11, shear_modulus=G)
        run.start()
        if "coarsening" in names:
            if not 3 <= spec["until_bubbles"] < foam.n_bubbles:
                raise ValueError(f"until_bubbles must be between 3 and {foam.n_bubbles - 1}")
            run.run(spec["until_bubbles"])
        t1_count = len(run.t1s) if "t1_records" in names else run.t1_count
        return creep_dataset(run, sample=spec.get("sample", 0), stress_fraction=spec.get("fraction", 0.0),
                             wall_time=time.perf_counter() - t0, effects=", ".join(self.names),
                             t1_count=t1_count)
