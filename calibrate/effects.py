"""Bubble-scale effects, composed as a list from a scene's ``[calibrate] effects``, and the creep run
they build (the task the calibration ensemble runs for one sample at one stress).

    coarsening       gas diffusion (von Neumann's law) with T1s and T2s; without it the foam is only
                     brought to equilibrium at the imposed stress or strain (no time evolution)
    imposed_stress   σ12 held at the run's stress, the box strain follows (creep)   } exactly one
    imposed_strain   the box strain held fixed (stress relaxation)                   }
    t1_records       the T1 table (λ, α, δγ, α_B, side counts, G, …) of every T1; without it T1s are
                     only counted: the per-T1 geometry (arcs, neighbour sets, the small bubble's
                     stress tensor) and the tangent modulus are never computed and no record is built
    film_followup    observer (needs t1_records, named after it): follows each T1's new film by the pair
                     of bubbles it separates and reads its length again later — at the next event
                     within ``radius`` mean bubble diameters, and at the first event ``delays`` after
                     the T1; never built unless named (it costs one arc geometry per event)
    frames           observer: the whole foam (``mesofoam.calibrate.foam.state``'s layout) after the
                     run's first step or event, then at the first step or event at or after each
                     multiple of ``every`` (1/(κT); inf: the first only), and the final state
                     (:class:`~mesofoam.calibrate.frames.FrameRecorder`'s rule), for ``foam animate``

An effect is an object with typed options (``Options``, a frozen dataclass of
``mesofoam.core.schema.param`` fields: ``imposed_stress.increments``, ``film_followup.radius`` and
``delays``, ``frames.every``; empty for the others; a scene sets them in ``[calibrate.EFFECT]`` tables,
:func:`parse_options`) and hooks; :func:`mesofoam.calibrate.creep.creep` (the engine's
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
    after_step(run)           after every coarsening step or event (frames: a frame when one is due)
    attrs(run) -> dict        attributes of the run's Dataset (t1_records: ``t1_count``, the recorded T1s)
    data_vars(run) -> dict    variables of the run's Dataset (film_followup: the later lengths, over
                              ``t1``; frames: the frames, over ``frame`` and the ragged state dimensions)

``mesofoam.calibrate.creep.creep_dataset`` adds every effect's attrs and variables to the run's Dataset.

The calibration fits creep runs T1 by T1, so it needs all of ``coarsening``, ``imposed_stress`` and
``t1_records`` (the default); :func:`check_for_calibration` says so when one is missing.
Units: T = 1, ⟨A⟩_0 = 1, stress T/√⟨A⟩, time 1/(κT).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..core.errors import SceneError
from ..core.schema import Int, Num, Seq, param, parse, pick

from .foam.geometry import foam_arcs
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

    def after_step(self, run) -> None:
        pass

    def attrs(self, run) -> dict:
        return {}

    def data_vars(self, run) -> dict:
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
        from .foam.relax import load_to_stress

        load_to_stress(foam, sigma, self.options.increments, lc=lc, tol=tol)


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


@dataclass(frozen=True)
class FilmFollowupOptions:
    radius: float = param(1.0, Num(0, lo_open=True), "mean bubble diameters",
                          "an event is nearby when within this many current mean bubble diameters "
                          "2 sqrt(<A>(t)/pi) of the film's midpoint (minimum image)")
    delays: tuple = param((0.02, 0.05, 0.1, 0.2), Seq(Num(0, lo_open=True), 1, True), "1/(kappa T)",
                          "coarsening times after the T1 at which the film is read again (at the first "
                          "event at or after T1 time + delay)")


class FilmFollowup(BubbleEffect):
    """When is λ read? Each T1 record's new film (the film between its two gaining bubbles, followed by
    that pair of bubble ids) is read again, in the equilibrium just before a later event (``Event.pre``):

    * ``next``: the first later event within ``options.radius`` current mean bubble diameters of the
      film's midpoint (minimum image; the event's place: its T1 records' new films, or the T2's bubble);
    * ``delay j``: the first event at or after the T1's time + ``options.delays[j]``.

    A reading is NaN when the pair no longer shares a film then (lost: a T1 of the film itself, or a
    T2 of one of its bubbles; ``*_lost`` = 1) or the run ended first. Lengths are arc lengths
    (√⟨A⟩_0), times 1/(κT). Needs ``t1_records`` before it in the list (it reads the records the event
    just made). Only reads the foam: the run is the same with it or without it.
    """

    name = "film_followup"
    Options = FilmFollowupOptions

    def __init__(self, options=None):
        super().__init__(options)
        self.pending: dict = {}  # record index -> (pair, x, y, time, open readings)
        self.seen = 0  # T1 records already followed
        self.table: dict = {}  # record index -> {reading: (length, time, lost)}

    def after_event(self, run, event):
        recs = run.records.t1s
        nd = len(self.options.delays)
        if self.pending:
            self._read(run, event, recs[self.seen:])
        for i in range(self.seen, len(recs)):
            r = recs[i]
            self.pending[i] = (frozenset(r.bubble_ids[2:]), r.x, r.y, r.time, ["next"] + list(range(nd)))
            self.table[i] = {}
        self.seen = len(recs)

    def _read(self, run, event, new_recs) -> None:
        pre = event.pre
        if new_recs:
            places = np.array([[r.x, r.y] for r in new_recs])
        elif event.kind == "t2" and run.records.t2s:
            places = np.array([[run.records.t2s[-1].x, run.records.t2s[-1].y]])
        else:
            places = np.empty((0, 2))
        length = foam_arcs(pre).length
        eb = pre.bubble_id[pre.edge_bubbles()]
        film_of = {frozenset(p): e for e, p in enumerate(eb.tolist())}
        mid = pre.pos[pre.edges[:, 0]] + 0.5 * pre.chords()
        H = pre.box.H
        diameter = 2.0 * np.sqrt(pre.box.area / pre.n_bubbles / np.pi)
        now = run.time
        delays = self.options.delays
        for i in list(self.pending):
            pair, x, y, t0, open_ = self.pending[i]
            e = film_of.get(pair)
            due = [j for j in open_ if j != "next" and now >= t0 + delays[j] - 1e-12]
            if "next" in open_ and len(places):
                ref = mid[e] if e is not None else np.array([x, y])
                d = places - ref
                f = np.linalg.solve(H, d.T).T
                d = (f - np.round(f)) @ H.T
                if np.min(np.hypot(d[:, 0], d[:, 1])) <= self.options.radius * diameter:
                    due.append("next")
            for j in due:
                self.table[i][j] = (float(length[e]) if e is not None else np.nan, now, int(e is None))
                open_.remove(j)
            if not open_:
                del self.pending[i]

    def data_vars(self, run):
        n = len(run.records.t1s)
        nd = len(self.options.delays)

        def col(key, k):
            return np.array([self.table.get(i, {}).get(key, (np.nan, np.nan, 0))[k] for i in range(n)], float)

        out = {
            "lambda_next": ("t1", col("next", 0), {"units": "sqrt(<A>_0)", "long_name": "length of the new film "
                            f"at the next event within {self.options.radius:g} mean bubble diameters (NaN: lost "
                            "or never)"}),
            "lambda_next_time": ("t1", col("next", 1), {"units": "1/(kappa T)", "long_name": "time of that reading"}),
            "lambda_next_lost": ("t1", col("next", 2).astype(np.int8),
                                 {"units": "1", "long_name": "1 if the film was gone at that event"}),
            "lambda_delayed": (("t1", "followup_delay"), np.array([col(j, 0) for j in range(nd)]).T.reshape(n, nd),
                               {"units": "sqrt(<A>_0)", "long_name": "length of the new film at the first event "
                                "at or after the T1 time + delay (NaN: lost or run ended)"}),
            "lambda_delayed_time": (("t1", "followup_delay"),
                                    np.array([col(j, 1) for j in range(nd)]).T.reshape(n, nd),
                                    {"units": "1/(kappa T)", "long_name": "time of that reading"}),
            "lambda_delayed_lost": (("t1", "followup_delay"),
                                    np.array([col(j, 2) for j in range(nd)]).T.reshape(n, nd).astype(np.int8),
                                    {"units": "1", "long_name": "1 if the film was gone then"}),
        }
        coords = {"followup_delay": ("followup_delay", np.array(self.options.delays, float),
                                     {"units": "1/(kappa T)", "long_name": "delay after the T1 of the later reading"})}
        return {**out, **coords}


@dataclass(frozen=True)
class FramesOptions:
    every: float = param(0.1, Num(0, lo_open=True, inf=True), "1/(kappa T)",
                         "a frame after the first step or event, then at the first one at or after each "
                         "multiple of every (inf: the first only), and the final state")


class Frames(BubbleEffect):
    """The foam along the run, for pictures and movies (``mesofoam foam animate``): a
    :class:`~mesofoam.calibrate.frames.FrameRecorder` of ``options.every`` called after every step or
    event, the final state added by :meth:`data_vars`. Variables (``FrameRecorder.dataset``): the state
    layout of ``mesofoam.calibrate.foam.state`` ragged over ``frame`` (``vertex_position``, ``film_*``,
    ``loop_film``, ``sides``, ``pressure``, ``target_area``, ``bubble_id``, ``box_H0``, ``box_gamma`` and
    the counts ``frame_vertices``, ``frame_films``, ``frame_bubbles``, ``frame_loop_entries``) and
    ``frame_time`` (1/(κT)), ``frame_strain``, ``frame_step`` (index along ``step``), ``frame_t1``,
    ``frame_t2`` (records before the frame); attribute ``frames_every``. Only reads the foam."""

    name = "frames"
    Options = FramesOptions

    def __init__(self, options=None):
        super().__init__(options)
        self.recorder = None  # built at the first step: xarray loads with a run, not with a scene

    def _recorder(self):
        if self.recorder is None:
            from .frames import FrameRecorder

            self.recorder = FrameRecorder(self.options.every)
        return self.recorder

    def after_step(self, run):
        self._recorder()(run)

    def attrs(self, run):
        return {"frames_every": self.options.every}

    def data_vars(self, run):
        rec = self._recorder()
        rec.finish(run)
        ds = rec.dataset()
        return {k: ds[k] for k in ds.data_vars}  # with their coordinates (i, j)


EFFECTS = {c.name: c for c in (Coarsening, ImposedStress, ImposedStrain, T1Records, FilmFollowup, Frames)}
DEFAULT = ("coarsening", "imposed_stress", "t1_records")


def parse_options(tables: dict, names, where: str = "[calibrate]") -> tuple:
    """The ``[calibrate.EFFECT]`` option tables {name: {key: value}} of the effects ``names`` as typed
    ``Options``: ((name, options), ...) in the order of ``names``; a table of an effect not named, an
    unknown key or a bad value is a SceneError of one line."""
    head = where.rstrip("]")
    for n, t in tables.items():
        if n not in names:
            raise SceneError(f"{head}.{n}] configures an effect that is not in effects ({', '.join(names)})")
        if not isinstance(t, dict):
            raise SceneError(f"{where} {n} must be a table {head}.{n}] of its options")
    return tuple((n, parse(EFFECTS[n].Options, tables[n], f"{head}.{n}]")) for n in names if n in tables)


def build_effects(names, options=(), where: str = "[calibrate] effects") -> list[BubbleEffect]:
    """Effect objects for ``names``, with ``options`` ((name, Options), ...) from :func:`parse_options`
    (default options for the others): unknown, repeated or conflicting names are SceneErrors."""
    given = dict(options)
    out = [EFFECTS[n](given.get(n)) for n in pick(names, EFFECTS, where, "bubble-scale effect")]
    for n, o in given.items():
        if n not in names:
            raise SceneError(f"{where}: options given for {n}, which is not in effects ({', '.join(names)})")
        if type(o) is not EFFECTS[n].Options:
            raise TypeError(f"the options of {n} are a {EFFECTS[n].Options.__name__}, not {type(o).__name__}")
    names_ = [e.name for e in out]
    if "film_followup" in names_ and ("t1_records" not in names_
                                      or names_.index("t1_records") > names_.index("film_followup")):
        raise SceneError(f"{where}: film_followup reads the T1 records: name t1_records before it")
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
