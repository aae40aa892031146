"""Lattice effects: small parts composed in a list; each has typed options and the hooks the engine calls.

An effect is a dataclass whose fields are its options (``mesofoam.core.schema.param``: type,
unit, default, doc — the ``[lattice.NAME]`` table of a scene). The engine (``engine.Engine``) calls
every hook of every effect it was given and never asks for an effect by name; a hook an effect does
not override does nothing. Hooks:

    ``rate(rate, engine)``          the event rate law R(t) (a ``events.ConstantRate`` to start with)
    ``material(params)``            a law of the material in time (``lattice.ageing.AgeingLaw``), or None
    ``orientation_bias(params, m)`` added to the coefficient the orientation law multiplies stress by
                                    (``m``: the material now, a ``lattice.ageing.State``)
    ``stress_model(L, params)``     the model that gives each event its local stress (``models``)
    ``next_block(engine, limit)``   the next events, their local stresses and orientations (the source)
    ``block_limit(done)``           the most events the next block may hold (a cadence)
    ``after_block(engine, rec)``    after a block is in the field, in the order of the effects list
                                    (yield events, snapshots)
    ``dataset(ds)``                 variables and attributes the effect adds to the run's Dataset
    ``state()`` / ``restore(st)``   what a checkpoint keeps of the effect's per-run records

Roles: exactly one *source* (``coarsening_events`` or its fixed-step variant) and exactly one *stress
model* (``mean_field`` or one of the ``elastic_interactions`` variants) are required; ``requires`` must
be met by what the others ``provide`` (``field_snapshots`` needs a stress field). Reference and
approximate implementations are variants with their own names, not flags inside one effect:

    elastic_interactions              the exact fast update (default choice)
    elastic_interactions_truncated    approximate: pending events interact only within ``cutoff``
    elastic_interactions_per_event_fft / _per_event_add    slow exact references (tests, benchmarks)
    coarsening_events_fixed_step      approximate: Poisson-binned fixed time steps of ``dt``

Adding an effect = one class here (and its test); docs/design.md §7 shows a worked example.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..core import schema as S
from ..core.contract import chi_coefficient
from ..core.errors import SceneError, YieldError
from ..core.schema import REQUIRED, Choice, Int, Num, param
from . import fft as fftmod
from .events import AgeingRate
from .greens import VARIANTS


def _models():
    """The stress models (``lattice.models``, numba kernels and FFT plans): loaded when a run is built,
    not when a scene is read (docs/design.md §2)."""
    from . import models

    return models


def _kernels():
    from . import kernels

    return kernels


@dataclass(kw_only=True)
class Effect:
    """Base of lattice effects (see the module docstring)."""

    name: ClassVar[str] = ""
    role: ClassVar[str] = ""  # "source", "stress_model" or "" (everything else)
    provides: ClassVar[frozenset] = frozenset()
    requires: ClassVar[frozenset] = frozenset()

    # -- hooks (defaults: nothing)
    def rate(self, rate, engine):
        return rate

    def material(self, params):
        return None

    def orientation_bias(self, params, state) -> float:
        return 0.0

    def length_coupling(self, params, state) -> float:
        return 0.0

    def strain_recovery(self, params, state) -> float:
        """The part of the events' box strain taken back between events at the material ``state``
        (summed over the effects)."""
        return 0.0

    def stress_model(self, L: int, params):
        return None

    def block_limit(self, done: int) -> int | None:
        return None

    def start(self, engine) -> None:
        """Set up the per-run records (the engine calls it on its own copy of the effect)."""

    def after_block(self, engine, rec) -> None:
        pass

    def dataset(self, ds) -> None:
        pass

    def state(self):
        return None

    def restore(self, st) -> None:
        pass

    # -- description
    def options(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if "param" in f.metadata}

    def describe(self) -> str:
        return f"{self.name}({', '.join(f'{k}={v!r}' for k, v in self.options().items())})"

    def __repr__(self):
        return self.describe()


# ------------------------------------------------------------------------------------------ sources
@dataclass(kw_only=True)
class CoarseningEvents(Effect):
    """The event source: rearrangements at rate R per area, uniform over sites (a Poisson process,
    drawn exactly by kinetic Monte Carlo); each block's local stresses come from the stress model."""

    name: ClassVar[str] = "coarsening_events"
    role: ClassVar[str] = "source"

    def next_block(self, engine, limit: int):
        """(block, eigenstrains (n, 2), local stresses (n, 2), signs (n,), s̄2 before the block)."""
        n = min(engine.model.block_size, limit)
        ev = engine.draw(n)
        out_e, out_s, sign = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
        s2_start = engine.smean[1]
        engine.model.process(ev, engine.rule, engine.smean, engine.decay, out_e, out_s, sign)
        return ev, out_e, out_s, sign, s2_start


@dataclass(kw_only=True)
class CoarseningEventsFixedStep(CoarseningEvents):
    """Approximate source: fixed time steps of ``dt``, a Poisson number of events per step, all at the
    step's end, each seeing the stress of the step's start (no interaction within a step)."""

    name: ClassVar[str] = "coarsening_events_fixed_step"
    dt: float = param(REQUIRED, Num(0, lo_open=True), "time", "time step (Poisson-binned events)")

    def next_block(self, engine, limit: int):
        t0, t1 = engine.t, engine.t + self.dt
        mu = float(engine.rate.cumulative(t1) - engine.rate.cumulative(t0))
        n = min(int(engine.rng["times"].poisson(mu)), limit)
        engine.t = t1
        ev = engine.draw(n, np.full(n, t1))
        out_e, sign = np.empty((n, 2)), np.empty(n)
        out_s = np.array(engine.model.local(ev.ix, ev.iy, engine.smean) if ev.ix is not None
                         else np.broadcast_to(engine.smean, (n, 2)), dtype=np.float64)
        _kernels().binned_choice(out_s, ev.a0, ev.u, ev.amp, engine.rule, out_e, sign)
        s2_start = engine.smean[1]
        engine.smean -= engine.decay * out_e.sum(axis=0)
        return ev, out_e, out_s, sign, s2_start


# -------------------------------------------------------------------------------- rate and bias
@dataclass(kw_only=True)
class StressBias(Effect):
    """Orientation biased by the local deviatoric stress with the calibrated χ (law: params.alpha_law);
    without it the two orientations are equally likely."""

    name: ClassVar[str] = "stress_bias"

    def orientation_bias(self, params, state) -> float:
        return chi_coefficient(params.alpha_law, state.chi)


@dataclass(kw_only=True)
class FilmLengthStress(Effect):
    """The new film is longer when the stress resolved on its orientation favours it: λ → λ · max(0, 1 +
    β s_α/σ_y), s_α = s1 cos 2α + s2 sin 2α the local stress on the event's orientation α, β =
    params.lambda_alpha_coupling (the bubble scale's λ–α coupling, read from the calibration), σ_y =
    params.sigma_y. The dipole strength follows λ; the orientation law is unchanged."""

    name: ClassVar[str] = "film_length_stress"

    def length_coupling(self, params, state) -> float:
        if not math.isfinite(params.sigma_y):
            raise SceneError("film_length_stress needs a finite sigma_y (from the calibration or "
                             "[lattice.material] sigma_y)")
        return params.lambda_alpha_coupling / params.sigma_y


@dataclass(kw_only=True)
class SmoothRecovery(Effect):
    """The coarsening between events takes back the part r of the box strain the events make (the bubble
    scale's smooth strain, against σ: docs/multiscale.md): ``law = "constant"`` r = params.smooth_recovery
    (the calibration's, over whole runs), ``"age"`` r(t) of the ageing laws (the calibration's
    age_smooth_recovery, per age bin; needs ageing_material), updated with the material. Applied to the box
    strain at each event (the strain at a time is the same; the field and the steps are the events' own)."""

    name: ClassVar[str] = "smooth_recovery"
    law: str = param("constant", Choice("constant", "age"), "", "r constant or the ageing law r(t)")

    def strain_recovery(self, params, state) -> float:
        if self.law == "age":
            if not math.isfinite(state.smooth_recovery):
                raise SceneError("smooth_recovery with law = \"age\" needs ageing_material and a calibration with "
                                 "age_smooth_recovery (mesofoam calibrate again refits it from the saved runs); "
                                 "or law = \"constant\"")
            return state.smooth_recovery
        if params.smooth_recovery == 0:
            raise SceneError("smooth_recovery needs the calibration's smooth_recovery (a calibration whose runs "
                             "were pooled with their smooth strain) or [lattice.material] smooth_recovery")
        return params.smooth_recovery


@dataclass(kw_only=True)
class Ageing(Effect):
    """R(t) = R (1 + t/τ)^(−β) with τ = params.R_age_time, β = params.R_age_exponent."""

    name: ClassVar[str] = "ageing"

    def rate(self, rate, engine):
        p = engine.p
        return AgeingRate(p.R, engine.area, p.R_age_time, p.R_age_exponent)


@dataclass(kw_only=True)
class AgeingMaterial(Effect):
    """The calibrated laws of the coarsening foam (``lattice.ageing``): the event rate r(t)/⟨A⟩(t), the
    modulus G(t) (in the strain of each event and the stress of the field; the elastic strain stays σ/G(0),
    since the calibrated steps carry the compliance growth: docs/multiscale.md), the
    film length ⟨λ⟩(t), the plastic dipole strength and χ(t). Needs a calibration with those laws, and
    creep (control = "stress"). The material is updated ``updates`` times over the run (between blocks)."""

    name: ClassVar[str] = "ageing_material"
    updates: int = param(1000, Int(1), "1", "material updates over the run (the laws are applied between blocks)")

    def material(self, params):
        if isinstance(params.ageing, str):  # why the calibration gave no laws
            raise SceneError(f"ageing_material: {params.ageing}")
        return params.ageing

    def start(self, engine):
        if engine.cfg.control != "stress":
            raise SceneError("ageing_material runs creep only: lattice.control must be \"stress\"")
        self.per_block = max(1, math.ceil(engine.cfg.n_events / self.updates))
        self.law, self.box_area = engine.p.ageing, engine.area

    def block_limit(self, done):
        return self.per_block

    def rate(self, rate, engine):
        return engine.p.ageing.rate(engine.area, engine.cfg.n_events)

    def dataset(self, ds):
        t = ds.time.values
        area = self.law.mean_area_at(t)
        ds["mean_area"] = ("sample", area)
        ds["bubbles"] = ("sample", self.box_area / area)
        ds["modulus"] = ("sample", np.array([self.law.state(x).G for x in t]))


# --------------------------------------------------------------------------------- stress models
@dataclass(kw_only=True)
class MeanField(Effect):
    """Local stress = the uniform (imposed or relaxing) stress. Allocates nothing of size L²."""

    name: ClassVar[str] = "mean_field"
    role: ClassVar[str] = "stress_model"
    block: int = param(65536, Int(1), "events", "events per vectorised block")

    def stress_model(self, L, params):
        return _models().MeanFieldModel(self.block)


_BACKENDS = ("auto",) + tuple(fftmod.BACKENDS)


@dataclass(kw_only=True)
class ElasticInteractions(Effect):
    """Local stress from the FFT Green's function of every earlier event, by the exact fast update."""

    name: ClassVar[str] = "elastic_interactions"
    role: ClassVar[str] = "stress_model"
    provides: ClassVar[frozenset] = frozenset({"field"})
    model: ClassVar[str] = "ElasticModel"  # the class in lattice.models

    kernel: str = param("fd", Choice(*VARIANTS), "", "Fourier symbol of the Green's function")
    precision: str = param("float64", Choice("float64", "float32"), "", "floating point type of the field")
    fft_backend: str = param("auto", Choice(*_BACKENDS), "", "FFT library (auto: pyfftw if it imports, else numpy)")
    fft_threads: int = param(0, Int(0), "threads", "FFT threads (0 = 1 thread)")
    fft_effort: str = param("wisdom", Choice(*fftmod.PyFFTWPlan.EFFORTS), "",
                            "FFTW planning: wisdom (plans measured for these transforms and shipped with "
                            "mesofoam, FFTW's estimate for others: the same plan in every process, same seed, "
                            "same bits; 1.5x faster FFTs than estimate at L = 1024) | estimate (FFTW's estimate "
                            "alone) | measure, patient (plans timed in the process; separate runs may then "
                            "differ in the last bits)")
    flush_every: int = param(0, Int(0), "events", "events between flushes (0 = automatic: 3 L, 4 L up to L = 64; 2 L for the truncated kernel)")
    footprint: str = param("bubble", Choice("bubble", "site", "measured"), "",
                           "bubble: an event spread over one bubble's area (a Gaussian, when a bubble covers "
                           "more than a site); site: a point eigenstrain on one site; measured: spread over the "
                           "T1's four bubbles and read over the ring of their neighbours, the calibration's "
                           "footprint_source and footprint_reading (Gaussians of those second moments)")

    def _model_options(self) -> dict:
        return {k: getattr(self, k) for k in ("kernel", "precision", "fft_backend", "fft_threads", "fft_effort",
                                              "flush_every", "footprint")}

    def stress_model(self, L, params):
        return getattr(_models(), self.model)(L, params, **self._model_options())


@dataclass(kw_only=True)
class ElasticInteractionsTruncated(ElasticInteractions):
    """Approximate, faster at large L: events pending a flush act on each other only within ``cutoff``."""

    name: ClassVar[str] = "elastic_interactions_truncated"
    cutoff: int = param(REQUIRED, Int(1), "lattice spacing", "interaction radius of pending events")

    def stress_model(self, L, params):
        return _models().TruncatedModel(L, params, self.cutoff, **self._model_options())


@dataclass(kw_only=True)
class ElasticInteractionsPerEventFFT(ElasticInteractions):
    """Slow exact reference: the whole field updated by one FFT pair after every event."""

    name: ClassVar[str] = "elastic_interactions_per_event_fft"
    model: ClassVar[str] = "PerEventFFTModel"


@dataclass(kw_only=True)
class ElasticInteractionsPerEventAdd(ElasticInteractions):
    """Slow exact reference: the real-space kernel added over the whole field after every event (O(N))."""

    name: ClassVar[str] = "elastic_interactions_per_event_add"
    model: ClassVar[str] = "PerEventAddModel"


# ------------------------------------------------------------------------------------ observers
@dataclass(kw_only=True)
class Yielding(Effect):
    """A site whose deviatoric stress |s| exceeds σ_y rearranges at once (checked after each block)."""

    name: ClassVar[str] = "yielding"
    max_avalanche: int = param(0, Int(0), "events",
                               "yield events per avalanche before the run is declared flowing (0 = 10 L^2)")

    def start(self, engine):
        self.n_yield = 0

    def after_block(self, engine, rec):
        sy = engine.p.sigma_y
        field = engine.model.field
        if field is None:
            s = math.hypot(*engine.smean)
            if s >= sy:
                raise YieldError(f"mean stress |s| = {s:.4g} reached sigma_y = {sy}: every site yields, the "
                                 "foam flows")
            return
        K = _kernels()
        cap = self.max_avalanche or 10 * engine.N
        bx, by = np.empty(65536, np.int64), np.empty(65536, np.int64)
        total = 0
        while True:
            n = K.find_unstable(field, engine.smean[0], engine.smean[1], sy, bx, by)
            if n == 0:
                return
            n = min(n, bx.size)
            ix, iy = bx[:n].copy(), by[:n].copy()
            s = np.stack([field[0, iy, ix] + engine.smean[0], field[1, iy, ix] + engine.smean[1]],
                         axis=1).astype(np.float64)
            alpha = 0.5 * np.arctan2(s[:, 1], s[:, 0])  # the eigenstrain along s relaxes it
            strength = np.full(n, engine.p.strength)
            amp = engine.p.eigenstrain(strength)
            e = amp[:, None] * np.stack([np.cos(2 * alpha), np.sin(2 * alpha)], axis=1)
            s2_start = engine.smean[1]
            engine.smean -= engine.decay * e.sum(axis=0)
            gamma, sbar2 = engine.account(e, s2_start)
            sign = np.where(alpha > 0, 1.0, -1.0)
            a0 = np.where(alpha > 0, alpha, alpha + np.pi / 2)
            rec.add(np.full(n, engine.t), gamma, sbar2, a0, sign, strength, s, ix, iy, kind=1)
            engine.model.apply_now(ix, iy, e)
            total += n
            self.n_yield += n
            if total > cap:
                raise YieldError(f"an avalanche of more than {cap} yield events at t = {engine.t:.4g}: "
                                 "the lattice flows (sigma too close to sigma_y)")

    def dataset(self, ds):
        ds.attrs["yield_events"] = self.n_yield

    def state(self):
        return {"n_yield": self.n_yield}

    def restore(self, st):
        self.n_yield = int(st["n_yield"])


@dataclass(kw_only=True)
class FieldSnapshots(Effect):
    """The stress field (s1, s2), float32, every ``every`` events."""

    name: ClassVar[str] = "field_snapshots"
    requires: ClassVar[frozenset] = frozenset({"field"})
    every: int = param(REQUIRED, Int(1), "events", "events between snapshots")

    def start(self, engine):
        self.snapshots = []

    def block_limit(self, done):
        return self.every - done % self.every

    def after_block(self, engine, rec):
        if engine.done // self.every > engine.done_before // self.every:  # a multiple of every reached
            f = engine.model.field
            self.snapshots.append((engine.t, rec.count, (f[0] + engine.smean[0]).astype(np.float32),
                                   (f[1] + engine.smean[1]).astype(np.float32)))

    def dataset(self, ds):
        if not self.snapshots:
            return
        snaps = list(zip(*self.snapshots))
        ds["snapshot_time"] = ("snapshot", np.array(snaps[0]))
        ds["snapshot_events"] = ("snapshot", np.array(snaps[1], np.int64))
        ds["field_s1"] = (("snapshot", "y", "x"), np.stack(snaps[2]))
        ds["field_s2"] = (("snapshot", "y", "x"), np.stack(snaps[3]))
        L = ds["field_s1"].shape[-1]
        ds.coords["x"] = ("x", np.arange(L))
        ds.coords["y"] = ("y", np.arange(L))

    def state(self):
        return list(self.snapshots)

    def restore(self, st):
        self.snapshots = list(st)


EFFECTS = {cls.name: cls for cls in (
    CoarseningEvents, CoarseningEventsFixedStep, StressBias, FilmLengthStress, SmoothRecovery, Ageing, AgeingMaterial,
    MeanField, ElasticInteractions,
    ElasticInteractionsTruncated, ElasticInteractionsPerEventFFT, ElasticInteractionsPerEventAdd, Yielding,
    FieldSnapshots)}


def build_effects(names, tables: dict | None = None, where: str = "[lattice]") -> list[Effect]:
    """Effect objects for ``names`` with their option tables {name: {key: value}}, checked: known
    names, none twice, one source, one stress model, every requirement provided."""
    tables = tables or {}
    names = S.pick(names, EFFECTS, f"{where} effects", "lattice effect")
    for t in tables:
        if t not in names:
            raise SceneError(f"[lattice.{t}] configures an effect that is not in effects "
                             f"({', '.join(names) or 'none'})")
    out = [S.parse(EFFECTS[n], tables.get(n, {}), f"[lattice.{n}]") for n in names]
    for role, what in (("source", "coarsening_events (or coarsening_events_fixed_step)"),
                       ("stress_model", "mean_field or an elastic_interactions variant")):
        have = [e.name for e in out if e.role == role]
        if len(have) != 1:
            raise SceneError(f"name exactly one {role.replace('_', ' ')} in effects: {what}; got "
                             f"{', '.join(have) or 'none'}")
    provided = frozenset().union(*(e.provides for e in out))
    for e in out:
        missing = e.requires - provided
        if missing:
            raise SceneError(f"{e.name} needs a stress {', '.join(sorted(missing))}: use an elastic_interactions "
                             "variant, not mean_field")
    return out


def with_stress_model(effects: list[Effect], name: str) -> list[Effect]:
    """``effects`` with its stress model replaced by the effect ``name`` (default options); effects that
    need what the new model does not provide (``field_snapshots`` in mean field) are dropped."""
    model = S.parse(EFFECTS[name], {}, f"[lattice.{name}]")
    out = [model if e.role == "stress_model" else e for e in effects]
    return [e for e in out if e.requires <= model.provides or e.role == "stress_model"]
