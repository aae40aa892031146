"""The lattice engine: a loop over blocks of events that calls the hooks of the effects it was given.

``Engine(config, params, effects).run()`` returns an xarray Dataset. Each block: the source effect draws
events and has the stress model give them their local stress and orientation; the engine keeps the
uniform (q = 0) mode and records the block; the stress model flushes it into the field; every effect's
``after_block`` hook runs (``mesofoam.lattice.effects``). The engine knows no effect by name.

**Modes.** The fluctuating stress (q ≠ 0) lives in the stress model (an L×L field with interactions;
nothing in mean field). The uniform mode q = 0 is two scalars here: ``smean`` = (s̄1, s̄2), the mean
deviatoric stress, and ``gamma`` = 2 ε̄_xy, the box shear strain. At imposed stress (``control =
"stress"``, creep) s̄ stays at (0, σ) and each event of eigenstrain (e1, e2) on one of the N = L² sites
adds 2 e2/N to γ: Eq. 3, γ − σ/G = (p1 − p2) ρ ⟨sin 2α⟩/(2G). At imposed strain (``"strain"``) γ stays
at σ/G and s̄ drops by 2G e/N per event (stress relaxation).

Units: stress in T/√⟨A⟩ (absolute, as G), time in the calibration's coarsening unit, positions in
lattice spacings; the box area is L² · site_area ⟨A⟩.
"""
from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import xarray as xr

from ..core.checkpoint import fingerprint
from ..core.contract import law_code
from ..core.errors import InputError
from ..core.resources import check_memory
from .ageing import State
from .config import RunConfig, check_creep_stress
from .events import ConstantRate, streams
from .greens import kappa_prime
from .memory import estimate_bytes
from .kernels import make_rule
from .models import Block
from .params import LatticeParams

_S = "T/sqrt(A)"
VARIABLES = {  # name: (CF units, long_name) of every variable a run writes
    "time": ("time", "coarsening time (calibration unit 1/(kappa T))"),
    "strain": ("1", "box shear strain gamma = 2 mean(eps_xy)"),
    "stress": (_S, "mean shear stress sigma_xy (q = 0 mode)"),
    "events": ("1", "events so far (coarsening and yield)"),
    "p_plus": ("1", "fraction of events with alpha in (0, pi/2) since the previous sample"),
    "event_time": ("time", "event time"),
    "event_x": ("lattice spacing", "event site x"),
    "event_y": ("lattice spacing", "event site y"),
    "alpha": ("rad", "dipole angle alpha from the x1 axis, in (-pi/2, pi/2]"),
    "strength": ("T sqrt(A)", "dipole strength p1 - p2"),
    "local_s1": (_S, "local stress (sxx - syy)/2 before the event"),
    "local_s2": (_S, "local stress sxy before the event (at the site's corner on the staggered grid)"),
    "kind": ("1", "event kind: 0 coarsening, 1 yield"),
    "snapshot_time": ("time", "snapshot time"),
    "snapshot_events": ("1", "events before the snapshot"),
    "field_s1": (_S, "stress (sxx - syy)/2"),
    "field_s2": (_S, "stress sxy"),
    "x": ("lattice spacing", "site x"),
    "y": ("lattice spacing", "site y"),
    "mean_area": ("A", "mean bubble area <A>(t) of the ageing material"),
    "bubbles": ("1", "expected number of bubbles in the box, box area / <A>(t)"),
    "modulus": (_S, "shear modulus G(t) of the ageing material"),
}



# ---------------------------------------------------------------------------------------- recorder
class Recorder:
    """Time series every ``series_every`` events and a decimated event table; memory O(rows)."""

    def __init__(self, series_every: int, table_every: int, sites_rng, L: int, t0_row):
        self.every, self.table_every, self.rng, self.L = series_every, table_every, sites_rng, L
        self.count = 0
        self.plus_at_row, self.plus = 0, 0
        self.count_at_row = 0
        self.series = {k: [np.atleast_1d(v)] for k, v in t0_row.items()}
        self.series["p_plus"] = [np.array([np.nan])]
        self.table = {k: [] for k in ("event_time", "x", "y", "alpha", "strength", "local_s1",
                                      "local_s2", "kind")}

    def table_mask(self, n: int) -> np.ndarray:
        """Which of the next ``n`` events the event table will hold (bool)."""
        if not self.table_every:
            return np.zeros(n, bool)
        return (self.count + 1 + np.arange(n)) % self.table_every == 0

    def final_row(self, t, gamma, sbar2):
        """A last sample at the end of the run, unless the last event already made one."""
        if self.count == self.count_at_row:
            return
        for k, v in (("time", t), ("strain", gamma), ("stress", sbar2), ("events", self.count)):
            self.series[k].append(np.array([v]))
        self.series["p_plus"].append(np.array([(self.plus - self.plus_at_row)
                                               / (self.count - self.count_at_row)]))
        self.count_at_row, self.plus_at_row = self.count, self.plus

    def add(self, t, gamma, sbar2, a0, sign, strength, s_local, ix, iy, kind):
        n = t.size
        if n == 0:
            return
        idx = self.count + 1 + np.arange(n)
        plus = np.cumsum(sign > 0) + self.plus
        rows = np.flatnonzero(idx % self.every == 0)
        if rows.size:
            cnt = np.concatenate(([self.count_at_row], idx[rows]))
            pl = np.concatenate(([self.plus_at_row], plus[rows]))
            self.series["time"].append(t[rows])
            self.series["strain"].append(gamma[rows])
            self.series["stress"].append(sbar2[rows])
            self.series["events"].append(idx[rows])
            self.series["p_plus"].append(np.diff(pl) / np.diff(cnt))
            self.count_at_row, self.plus_at_row = int(idx[rows[-1]]), int(pl[-1])
        if self.table_every:
            r = np.flatnonzero(idx % self.table_every == 0)
            if r.size:
                if ix is None:  # mean field: sites only for the recorded rows (own stream)
                    ix, iy = np.zeros(n, np.int64), np.zeros(n, np.int64)
                    xy = self.rng.integers(0, self.L, (r.size, 2))
                    ix[r], iy[r] = xy[:, 0], xy[:, 1]
                tb = self.table
                tb["event_time"].append(t[r])
                tb["x"].append(ix[r].astype(np.int32))
                tb["y"].append(iy[r].astype(np.int32))
                tb["alpha"].append(np.where(sign[r] > 0, a0[r], a0[r] - np.pi / 2))
                tb["strength"].append(strength[r])
                tb["local_s1"].append(s_local[r, 0])
                tb["local_s2"].append(s_local[r, 1])
                tb["kind"].append(np.full(r.size, kind, np.int8))
        self.count += n
        self.plus = int(plus[-1])

    def arrays(self):
        ser = {k: np.concatenate(v) for k, v in self.series.items()}
        tab = {k: (np.concatenate(v) if v else np.zeros(0)) for k, v in self.table.items()}
        return ser, tab



# ------------------------------------------------------------------------------------------ engine
def run_fingerprint(config: RunConfig, params: LatticeParams, effects) -> str:
    """A hash of everything that defines a run (config, parameters, effects): a checkpoint's identity."""
    return fingerprint(config, sorted(params.as_attrs().items()), params.lambda_samples,
                       [e.describe() for e in effects], params.ageing)


class Engine:
    """Runs a lattice: ``Engine(config, params, effects).run()`` returns an xarray Dataset.

    ``effects``: the list :func:`mesofoam.lattice.effects.build_effects` makes (one source, one stress
    model, any others); the engine works on its own copies, so one list can serve several engines."""

    def __init__(self, config: RunConfig, params: LatticeParams, effects: list):
        self.cfg, self.p = config, params
        check_creep_stress(config.sigma, params.sigma_y, config.control)
        check_memory(estimate_bytes(config, effects), f"a lattice of L = {config.L} with {config.n_events} events")
        self.effects = [copy.copy(e) for e in effects]
        L = config.L
        self.N = L * L
        self.area = self.N * params.site_area
        # the material: constant (the parameters), or a law in time an effect gives (lattice.ageing)
        self.ageing = next((m for e in self.effects if (m := e.material(params)) is not None), None)
        self.state = self._state_at(0.0)
        rate = ConstantRate(params.R, self.area)
        for e in self.effects:
            rate = e.rate(rate, self)
        self.rate = rate
        self.law = law_code(params.alpha_law)
        self.rule = self._rule()
        self.model = next(m for e in self.effects if (m := e.stress_model(L, params)) is not None)
        self.source = next(e for e in self.effects if e.role == "source")
        self.decay = 2 * params.G / self.N if config.control == "strain" else 0.0
        self.smean = np.array([0.0, float(config.sigma)])
        # the box strain: gamma = sigma / G(0) + plastic, plastic = the strains the events made (Eq. 3, each
        # with the current G(t)). No sigma (1/G(t) - 1/G(0)) on top: the calibrated dipole strength is the
        # strain step a T1 makes under load, and those steps already carry the foam's compliance growth
        # (docs/multiscale.md, "Softening is in the steps")
        self.elastic = config.sigma / self.state.G
        self.recorder = None  # the run's Recorder, while it runs (which events it records: draw)
        self.kept = self._kept()
        self.plastic = 0.0
        self.gamma = self.elastic
        self.rng = streams(config.seed)
        self._lambda_samples = np.asarray(params.lambda_samples, dtype=float)
        self.t = 0.0
        self.lam = 0.0
        self.done = self.done_before = 0  # coarsening events so far / before the current block
        for e in self.effects:
            e.start(self)

    # -- the material
    def _state_at(self, t: float):
        p = self.p
        if self.ageing is None:
            return State(G=p.G, c=p.c, lambda_mean=p.lambda_mean, chi=p.chi, mean_area=1.0)
        return self.ageing.state(t)

    def _kept(self) -> float:
        """The part of each event's box strain that stays (1 − the effects' recovery at the material)."""
        return 1.0 - sum(e.strain_recovery(self.p, self.state) for e in self.effects)

    def _rule(self):
        """The kernels' rule at the current material (kernels.make_rule): the orientation law, the
        effects' orientation bias (χ coefficient) and film-length coupling κ (1/(T/√A))."""
        p, m = self.p, self.state
        return make_rule(self.law, sum(e.orientation_bias(p, m) for e in self.effects),
                         sum(e.length_coupling(p, m) for e in self.effects))

    def _age(self) -> None:
        """Between blocks: the material at the current time; the field's stress follows the modulus
        (the eigenstrains of past events are frozen, their stress is G(t) times theirs)."""
        old = self.state
        self.state = self._state_at(self.t)
        self.rule = self._rule()
        self.kept = self._kept()
        if self.model.field is not None and self.state.G != old.G:
            self.model.field *= self.state.G / old.G

    # -- what the effects use
    def draw(self, n: int, t=None) -> Block:
        """``n`` coarsening events: times (kinetic Monte Carlo, unless ``t`` is given), orientations
        a0 and uniform draws u of the two-state choice, strengths and their eigenstrain amplitudes, sites."""
        g = self.rng
        if t is None:
            lam = self.lam + np.cumsum(g["times"].exponential(size=n))
            self.lam = float(lam[-1])
            t = self.rate.inverse(lam)
        # interleaved draws: the streams do not depend on how the run is cut into blocks
        au = g["orientations"].random((n, 2))
        a0, u = au[:, 0] * (np.pi / 2), au[:, 1].copy()
        m, p = self.state, self.p
        if p.lambda_law == "fixed":
            strength = np.full(n, m.c * p.T * m.lambda_mean)
        elif p.lambda_law == "exponential":
            strength = m.c * p.T * g["lengths"].exponential(m.lambda_mean, n)
        else:  # empirical: resample the measured lengths (scaled to the mean of the moment)
            scale = m.lambda_mean / self._lambda_samples.mean()
            strength = m.c * p.T * scale * g["lengths"].choice(self._lambda_samples, n)
        # amplitudes in the kernels' units, (p1 - p2)/(4 G_ref a^2) with G_ref = params.G: the stress of the
        # event as it is made; its eigenstrain (strain) is that times G_ref/G(t) (``account``)
        ev = Block(t=t, a0=a0, u=u, strength=strength, amp=p.eigenstrain(strength))
        if self.model.field is not None:
            xy = g["sites"].integers(0, self.cfg.L, (n, 2))
            ev.ix, ev.iy = xy[:, 0].copy(), xy[:, 1].copy()
        if self.recorder is not None:
            ev.recorded = self.recorder.table_mask(n)
        return ev

    def account(self, e, s2_start):
        """Box strain and mean stress after each event of a block, from its eigenstrains (q = 0 mode)."""
        if self.cfg.control == "stress":
            plastic = self.plastic + np.cumsum(e[:, 1]) * ((2.0 / self.N) * (self.p.G / self.state.G) * self.kept)
            gamma = self.elastic + plastic
            sbar2 = np.full(e.shape[0], s2_start)
            self.plastic, self.gamma = float(plastic[-1]), float(gamma[-1])
        else:
            gamma = np.full(e.shape[0], self.gamma)
            sbar2 = s2_start - self.decay * np.cumsum(e[:, 1])
        return gamma, sbar2

    # -- checkpoints
    def fingerprint(self) -> str:
        """A hash of everything that defines the run (config, parameters, effects)."""
        return run_fingerprint(self.cfg, self.p, self.effects)

    def _state(self, rec) -> dict:
        """The full state at a block boundary (pending list empty: everything is in the field), as plain
        data (numbers, strings, arrays, lists, tuples, dicts: ``core.statefile``)."""
        r = {k: v for k, v in rec.__dict__.items() if k not in ("rng", "series", "table")}
        # the record lists compacted to one array each (not thousands of small members in the file)
        r["series"] = {k: [np.concatenate(v)] for k, v in rec.series.items()}
        r["table"] = {k: ([np.concatenate(v)] if v else []) for k, v in rec.table.items()}
        return {"done": self.done, "t": self.t, "lam": self.lam, "smean": self.smean.copy(),
                "gamma": self.gamma, "plastic": self.plastic, "state": dataclasses.asdict(self.state),
                "rng": {k: g.bit_generator.state for k, g in self.rng.items()},
                "field": None if self.model.field is None else self.model.field.copy(),
                "recorder": r, "effects": [e.state() for e in self.effects]}

    def _restore(self, st, rec) -> None:
        """Continue from a checkpoint's state (``_state``'s layout; one that does not fit: InputError)."""
        try:
            self._check_state(st, rec)
            self.t, self.lam, self.gamma, self.done = st["t"], st["lam"], st["gamma"], int(st["done"])
            self.plastic, self.state = st["plastic"], State(**st["state"])
            self.rule = self._rule()
            self.kept = self._kept()
            self.smean[:] = st["smean"]
            for k, g in self.rng.items():
                g.bit_generator.state = st["rng"][k]
            if self.model.field is not None:
                self.model.field[...] = st["field"]
            rec.__dict__.update(st["recorder"])
            for e, es in zip(self.effects, st["effects"], strict=True):
                e.restore(es)
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
            raise InputError(f"the checkpoint's state does not fit this lattice run ({type(exc).__name__}: "
                             f"{' '.join(str(exc).split())[:100]}); delete it to start afresh") from None

    def _check_state(self, st, rec) -> None:
        """The layout of ``_state``: its keys, the field's shape and type, the recorder's lists of arrays."""
        want = self._state(rec)
        if set(st) != set(want) or set(st["recorder"]) != set(want["recorder"]):
            raise ValueError("other keys")
        f, g = st["field"], want["field"]
        if (f is None) != (g is None) or (g is not None and not (type(f) is np.ndarray and f.shape == g.shape
                                                                   and f.dtype == g.dtype)):
            raise ValueError("its stress field does not fit this lattice")
        for part in ("series", "table"):
            if set(st["recorder"][part]) != set(want["recorder"][part]) or not all(
                    type(v) is list and all(type(a) is np.ndarray and a.ndim == 1 for a in v)
                    for v in st["recorder"][part].values()):
                raise ValueError(f"its recorder's {part} is not lists of arrays")

    # -- the run
    def run(self, control=None, progress=None) -> xr.Dataset:
        """Run to ``n_events``. ``control`` (a :class:`mesofoam.core.checkpoint.RunControl`): resume from
        its checkpoint if there is one, checkpoint at its cadence (at block boundaries), and stop early
        when it asks (Ctrl-C): the Dataset then has ``complete = 0`` in its attributes. ``progress(done)``
        is called after every block with the coarsening events done."""
        cfg = self.cfg
        every = max(1, math.ceil(cfg.n_events / cfg.series_points))
        rec = Recorder(every, cfg.event_table_every, self.rng["sites"], cfg.L,
                       {"time": 0.0, "strain": self.gamma, "stress": self.smean[1], "events": 0})
        if control is not None:
            st = control.load()
            if st is not None:
                self._restore(st, rec)
        self.recorder = rec
        try:
            self._blocks(rec, control, progress)
        finally:
            self.recorder = None
        rec.final_row(self.t, self.gamma, self.smean[1])
        ds = self._dataset(rec)
        if control is not None:
            ds.attrs.update(complete=int(self.done >= cfg.n_events), events_done=self.done)
        return ds

    def _blocks(self, rec, control, progress) -> None:
        """The blocks of events of :meth:`run`, until ``n_events`` or until ``control`` stops the run."""
        cfg = self.cfg
        while self.done < cfg.n_events:
            if self.ageing is not None:
                self._age()
            limit = cfg.n_events - self.done
            for e in self.effects:
                lim = e.block_limit(self.done)
                if lim is not None:
                    limit = min(limit, lim)
            ev, out_e, out_s, sign, s2_start = self.source.next_block(self, limit)
            n = ev.a0.size
            if n == 0:  # a fixed time step without events
                continue
            if self.rule[2] != 0.0:  # film_length_stress: the strength each event was made with
                ev.strength = ev.strength * (np.hypot(out_e[:, 0], out_e[:, 1]) / ev.amp)
            gamma, sbar2 = self.account(out_e, s2_start)
            self.done_before, self.done = self.done, self.done + n
            self.t = float(ev.t[-1])
            rec.add(ev.t, gamma, sbar2, ev.a0, sign, ev.strength, out_s, ev.ix, ev.iy, kind=0)
            if ev.ix is not None:
                self.model.flush(ev.ix, ev.iy, out_e)
            for e in self.effects:
                e.after_block(self, rec)
            if progress is not None:
                progress(self.done)
            if control is not None and control.step(self.done, lambda: self._state(rec)):
                break

    def _dataset(self, rec) -> xr.Dataset:
        ser, tab = rec.arrays()
        ds = xr.Dataset({k: ("sample", ser[k]) for k in ("time", "strain", "stress", "events", "p_plus")})
        ds["events"] = ds["events"].astype(np.int64)
        if self.cfg.event_table_every:
            for name, key in (("event_time", "event_time"), ("event_x", "x"), ("event_y", "y"),
                              ("alpha", "alpha"), ("strength", "strength"), ("local_s1", "local_s1"),
                              ("local_s2", "local_s2"), ("kind", "kind")):
                ds[name] = ("event", tab[key])
            ds["event_x"] = ds["event_x"].astype(np.int32)
            ds["event_y"] = ds["event_y"].astype(np.int32)
            ds["kind"] = ds["kind"].astype(np.int8)
        p = self.p
        ds.attrs.update(p.as_attrs())
        ds.attrs.update({f"run_{k}": v for k, v in self.cfg.__dict__.items()})
        ds.attrs.update({
            "effects": "; ".join(e.describe() for e in self.effects),
            "units_note": "stress in T/sqrt(A) (absolute), lengths on the lattice in lattice spacings, "
                          f"site area {p.site_area} A (A = initial mean bubble area)",
            "kappa_prime": kappa_prime(p.G, p.bulk_modulus),
            "yield_events": 0,
            **{k: v for k, v in p.source.items()},
        })
        for e in self.effects:
            e.dataset(ds)
        for name in list(ds.data_vars) + list(ds.coords):
            units, long_name = VARIABLES[name]
            ds[name].attrs.update(units=units, long_name=long_name)
        return ds
