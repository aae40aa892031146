"""Lattice effects: small objects composed in a list; each declares its parameters and what it needs.

The engine builds only the union of the needs of the effects it is given (docs/design.md §7: HOOMD'soperation lists, OpenMM's reporters). Needs:

    ``stress_model``   exactly one of :class:`MeanField` (local stress = the uniform stress; no field,
                       no FFT plan, nothing of size L²) or :class:`ElasticInteractions` (needs
                       ``field``, ``fft_plan``, ``kernel_table``: the FFT Green's function)
    ``field``          the L×L stress field (also needed by :class:`FieldSnapshots`; yielding uses it
                       when there is one)

Effects: ``coarsening_events`` (the Poisson source: required), ``stress_bias`` (orientation biased by
the local stress with χ; without it α is unbiased), ``mean_field`` | ``elastic_interactions``,
``ageing`` (R(t) = R (1 + t/τ)^(−β)), ``yielding`` (sites with |s| > σ_y rearrange too),
``field_snapshots`` (stress field every n events).
"""
from __future__ import annotations

from ..core.errors import SceneError
from . import fft as fftmod
from .greens import VARIANTS


def _check(effect, key, value, ok, allowed):
    if not ok(value):
        raise SceneError(f"[lattice.{effect}] {key} = {value!r} is not allowed; allowed: {allowed}")
    return value


class Effect:
    """Base: ``name``, ``needs`` (set of strings), ``options`` {key: (default, check, allowed text)}."""

    name = ""
    needs: frozenset = frozenset()
    options: dict = {}

    def __init__(self, **kw):
        for key in kw:
            if key not in self.options:
                allowed = ", ".join(self.options) or "no keys"
                raise SceneError(f"[lattice.{self.name}] unknown key {key!r}; allowed: {allowed}")
        for key, (default, ok, allowed) in self.options.items():
            setattr(self, key, _check(self.name, key, kw.get(key, default), ok, allowed))

    #: options left out of :meth:`describe` at their default (added later; older files did not list them)
    quiet: tuple = ()

    def describe(self) -> str:
        opts = ", ".join(f"{k}={getattr(self, k)!r}" for k, (d, *_) in self.options.items()
                         if not (k in self.quiet and getattr(self, k) == d))
        return f"{self.name}({opts})"

    def __repr__(self):
        return self.describe()


_pos_int = (lambda v: isinstance(v, int) and not isinstance(v, bool) and v > 0)
_nonneg_int = (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0)


class CoarseningEvents(Effect):
    """The event source: rearrangements at rate R per area, uniform over sites (a Poisson process)."""

    name = "coarsening_events"
    needs = frozenset({"event_source"})
    quiet = ("dt",)
    options = {"dt": (0.0, lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)
                      and v >= 0 and v < float("inf"),
                      "a finite number >= 0: 0 = exact kinetic Monte Carlo; > 0 = fixed time steps "
                      "of dt (Poisson-binned: each step's events see the stress at its start)")}


class StressBias(Effect):
    """Orientation biased by the local deviatoric stress with the calibrated χ (law: params.alpha_law)."""

    name = "stress_bias"


class MeanField(Effect):
    """Local stress = the uniform (imposed or relaxing) stress. Allocates nothing of size L²."""

    name = "mean_field"
    needs = frozenset({"stress_model"})
    options = {"block": (65536, _pos_int, "an int > 0 (events per vectorised block)")}


class ElasticInteractions(Effect):
    """Local stress from the FFT Green's function of every earlier event, by the exact fast update."""

    name = "elastic_interactions"
    needs = frozenset({"stress_model", "field", "fft_plan", "kernel_table"})
    quiet = ("cutoff",)
    options = {
        "kernel": ("fd", lambda v: v in VARIANTS, " | ".join(VARIANTS)),
        "precision": ("float64", lambda v: v in ("float64", "float32"), "float64 | float32"),
        "fft_backend": ("auto", lambda v: v == "auto" or v in fftmod.BACKENDS,
                        "auto | " + " | ".join(fftmod.BACKENDS) + " (auto: pyfftw if it imports, else numpy)"),
        "fft_threads": (0, _nonneg_int, "an int >= 0 (0 = 1 thread)"),
        "fft_effort": ("measure", lambda v: v in fftmod.PyFFTWPlan.EFFORTS,
                       " | ".join(fftmod.PyFFTWPlan.EFFORTS)),
        "flush_every": (0, _nonneg_int, "an int >= 0 (0 = automatic, 2 L)"),
        "cutoff": (0, _nonneg_int, "an int >= 0: 0 = exact; > 0 = events pending a flush act on each "
                   "other only within this radius (lattice spacings; approximate, faster)"),
        "footprint": ("bubble", lambda v: v in ("bubble", "site"),
                      "bubble | site: an event spread over one bubble's area (a Gaussian, when a bubble "
                      "covers more than a site) or a point eigenstrain on one site"),
        "update": ("fast", lambda v: v in ("fast", "per_event_fft", "per_event_add"),
                   "fast | per_event_fft | per_event_add (the last two are slow references)"),
    }


class Ageing(Effect):
    """R(t) = R (1 + t/τ)^(−β) with τ = params.R_age_time, β = params.R_age_exponent."""

    name = "ageing"


class Yielding(Effect):
    """A site whose deviatoric stress |s| exceeds σ_y rearranges at once (checked after each flush)."""

    name = "yielding"
    options = {"max_avalanche": (0, _nonneg_int,
                                 "an int >= 0: yield events per avalanche before the run is declared "
                                 "flowing (0 = 10 L²)")}


class FieldSnapshots(Effect):
    """Stress field (s1, s2) every ``every`` events (float32)."""

    name = "field_snapshots"
    needs = frozenset({"field"})
    options = {"every": (None, _pos_int, "an int > 0 (events between snapshots)")}

    def __init__(self, **kw):
        if "every" not in kw:
            raise SceneError("[lattice.field_snapshots] needs every = N (events between snapshots)")
        super().__init__(**kw)


EFFECTS = {cls.name: cls for cls in (CoarseningEvents, StressBias, MeanField, ElasticInteractions,
                                     Ageing, Yielding, FieldSnapshots)}


def build_effects(names, tables: dict | None = None) -> list[Effect]:
    """Effect objects for ``names`` with their option tables {name: {key: value}}."""
    tables = tables or {}
    for t in tables:
        if t not in names:
            raise SceneError(f"[lattice.{t}] configures an effect that is not in effects "
                             f"({', '.join(names) or 'none'})")
    out = []
    for n in names:
        if n not in EFFECTS:
            raise SceneError(f"unknown lattice effect {n!r}; allowed: {', '.join(EFFECTS)}")
        if n in [e.name for e in out]:
            raise SceneError(f"lattice effect {n!r} named twice")
        out.append(EFFECTS[n](**tables.get(n, {})))
    models = [e.name for e in out if "stress_model" in e.needs]
    if len(models) != 1:
        raise SceneError("name exactly one of mean_field, elastic_interactions in effects; got "
                         f"{', '.join(models) or 'neither'}")
    if "coarsening_events" not in names:
        raise SceneError("effects must include coarsening_events (the only event source)")
    if "field_snapshots" in names and "mean_field" in names:
        raise SceneError("field_snapshots needs a stress field: use elastic_interactions, not mean_field")
    return out
