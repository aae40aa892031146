"""The lattice engine: draws events in blocks, asks the stress model for their local stress and
orientation, keeps the uniform (q = 0) mode, runs the hooks, and records the results.

**Modes.** The fluctuating stress (q ≠ 0) lives in the stress model (an L×L field with
``elastic_interactions``; nothing in mean field). The uniform mode q = 0 is two scalars here:
``smean`` = (s̄1, s̄2), the mean deviatoric stress, and ``gamma`` = 2 ε̄_xy, the box shear strain.
At imposed stress (``control = "stress"``, creep) s̄ stays at (0, σ) and each event of eigenstrain
(e1, e2) on one of the N = L² sites adds 2 e2/N to γ: Eq. 3, γ − σ/G = (p1 − p2) ρ ⟨sin 2α⟩/(2G).
At imposed strain (``"strain"``) γ stays at σ/G and s̄ drops by 2G e/N per event (stress relaxation).

**Exact fast update** (``update = "fast"``). The field is kept as of the last flush; an event's local
stress is the field there plus the exact sum over the events since, through the real-space kernel
table; every ``flush_every`` events their eigenstrains go into the field with one FFT. This gives
the same numbers as updating the whole field after every event (``per_event_fft``, ``per_event_add``,
kept as slow references) to round-off. Cost per event ≈ F/k + c k/2 (F the flush, c ≈ 7 ns per pair),
smallest at k ≈ √(2F/c) ≈ 2L.

Units: stress in T/√⟨A⟩ (absolute, as G), time in the calibration's coarsening unit, positions in
lattice spacings; the box area is L² · site_area ⟨A⟩.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import xarray as xr

from ..core.errors import SceneError, YieldError
from . import fft as fftmod
from . import kernels as K
from .events import AgeingRate, ConstantRate, law_code, streams
from .greens import footprint_variance, fourier_kernel, kappa_prime, real_space_table
from .params import LatticeParams

CONTROLS = ("stress", "strain")
COUNTERS = {"field_allocations": 0}  # L×L arrays made by stress models (tests check mean field makes none)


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
}


@dataclass(frozen=True)
class RunConfig:
    """What to run: lattice size, length, control mode, seed and output cadences."""

    L: int = 64                   # sites per side
    n_events: int = 10000         # coarsening events to draw
    sigma: float = 0.0            # imposed σ_xy (stress control) or initial σ_xy (strain), T/sqrt(A)
    control: str = "stress"       # "stress" (creep) or "strain" (relaxation), the q = 0 mode
    seed: int = 0                 # numpy SeedSequence entropy
    series_points: int = 200      # rows of the time series
    event_table_every: int = 1    # record every n-th event (0: no event table)

    def __post_init__(self):
        def pos_int(name, v, zero=False):
            if not (isinstance(v, int) and not isinstance(v, bool) and (v >= 0 if zero else v > 0)):
                raise SceneError(f"[lattice] {name} must be an int {'>= 0' if zero else '> 0'}, got {v!r}")
        pos_int("L", self.L)
        if self.L < 4:
            raise SceneError(f"[lattice] L must be >= 4, got {self.L}")
        pos_int("n_events", self.n_events)
        pos_int("series_points", self.series_points)
        pos_int("event_table_every", self.event_table_every, zero=True)
        pos_int("seed", self.seed, zero=True)
        if not (isinstance(self.sigma, (int, float)) and not isinstance(self.sigma, bool)
                and math.isfinite(self.sigma)):
            raise SceneError(f"[lattice] sigma must be a finite number, got {self.sigma!r}")
        if self.control not in CONTROLS:
            raise SceneError(f"[lattice] control {self.control!r} unknown; allowed: {', '.join(CONTROLS)}")


@dataclass
class Block:
    """One block of coarsening events (arrays of length n). ix, iy are None in mean field."""

    t: np.ndarray
    a0: np.ndarray
    u: np.ndarray
    strength: np.ndarray
    amp: np.ndarray
    ix: np.ndarray | None = None
    iy: np.ndarray | None = None


# ------------------------------------------------------------------------------------ stress models
class MeanFieldModel:
    """Local stress = uniform stress. Holds no field."""

    field = None

    def __init__(self, block: int):
        self.block_size = block

    def process(self, ev: Block, law, chi, smean, decay, out_e, out_s, out_sign):
        K.mean_field_block(ev.a0, ev.u, ev.amp, law, chi, smean, decay, out_e, out_s, out_sign)

    def flush(self, ix, iy, e):
        pass

    def local(self, ix, iy, smean):
        return np.broadcast_to(smean, (ix.size if ix is not None else 0, 2))


class ElasticModel:
    """The fast update: field at last flush + pending events through the real-space table."""

    def __init__(self, L, params: LatticeParams, kernel="fd", precision="float64",
                 fft_backend="auto", fft_threads=0, fft_effort="measure", flush_every=0, cutoff=0,
                 footprint="bubble"):
        dtype = np.dtype(precision)
        self.L, self.dtype = L, dtype
        self.block_size = flush_every or 2 * L
        # the event footprint (greens module docstring): one bubble's area, or a point on one site
        self.footprint = footprint_variance(params.site_area) if footprint == "bubble" else 0.0
        self.fk = fourier_kernel(L, params.G, params.bulk_modulus, kernel, dtype=dtype,
                                 deviatoric_only=True, footprint=self.footprint)
        self.table = real_space_table(L, params.G, params.bulk_modulus, kernel, dtype=dtype,
                                      footprint=self.footprint)
        # a second FFTW thread helps only on an idle machine (and never below L = 1024): see docs
        threads = fft_threads or 1
        if fft_backend == "auto":
            fft_backend = "pyfftw" if "pyfftw" in fftmod.available() else "numpy"
        self.plan = fftmod.make_plan(fft_backend, 2, L, dtype, threads, fft_effort)
        self.field = np.zeros((2, L, L), dtype=dtype)
        COUNTERS["field_allocations"] += 1
        # truncated kernel (approximate): pending events interact only within ``cutoff`` sites
        self.ctable = K.compact_table(self.table, min(cutoff, L // 2)) if cutoff else None

    def process(self, ev: Block, law, chi, smean, decay, out_e, out_s, out_sign):
        if self.ctable is not None:
            K.truncated_block(ev.ix, ev.iy, ev.a0, ev.u, ev.amp, self.field, self.ctable, self.L, law,
                              chi, smean, decay, out_e, out_s, out_sign)
            return
        K.interacting_block(ev.ix, ev.iy, ev.a0, ev.u, ev.amp, self.field, self.table, law, chi,
                            smean, decay, out_e, out_s, out_sign)

    def local(self, ix, iy, smean):
        """Stress (n, 2) at the sites as of the last flush (fixed time steps)."""
        return np.stack([self.field[0, iy, ix], self.field[1, iy, ix]], axis=1).astype(np.float64) + smean

    def flush(self, ix, iy, e):
        """Add the fields of eigenstrains ``e`` (n, 2) at (ix, iy) into the field: one FFT pair."""
        if ix.size == 0:
            return
        p = self.plan
        p.real[...] = 0
        K.scatter_add(ix, iy, e, p.real)
        p.forward()
        K.apply_kernel(p.spec, self.fk.m11, self.fk.m12, self.fk.m21, self.fk.m22)
        p.inverse()
        K.add_into(self.field, p.real)

    def apply_now(self, ix, iy, e):
        """Put events into the field at once (used for yield events)."""
        ElasticModel.flush(self, ix, iy, e)


class PerEventFFTModel(ElasticModel):
    """Slow reference: the whole field is updated by one FFT after every event."""

    def process(self, ev, law, chi, smean, decay, out_e, out_s, out_sign):
        loc = np.empty(2)
        for i in range(ev.a0.size):
            loc[0] = self.field[0, ev.iy[i], ev.ix[i]] + smean[0]
            loc[1] = self.field[1, ev.iy[i], ev.ix[i]] + smean[1]
            out_s[i] = loc
            K.mean_field_block(ev.a0[i:i + 1], ev.u[i:i + 1], ev.amp[i:i + 1], law, chi, loc.copy(),
                               0.0, out_e[i:i + 1], out_s[i:i + 1].copy(), out_sign[i:i + 1])
            smean -= decay * out_e[i]
            self._apply(ev.ix[i:i + 1], ev.iy[i:i + 1], out_e[i:i + 1])

    def _apply(self, ix, iy, e):
        ElasticModel.flush(self, ix, iy, e)

    def flush(self, ix, iy, e):
        pass  # already in the field

    def apply_now(self, ix, iy, e):
        for i in range(ix.size):
            self._apply(ix[i:i + 1], iy[i:i + 1], e[i:i + 1])


class PerEventAddModel(PerEventFFTModel):
    """Slow reference: the real-space kernel is added over the whole field after every event (O(N))."""

    def _apply(self, ix, iy, e):
        K.add_shifted(self.field, self.table, int(ix[0]), int(iy[0]), float(e[0, 0]), float(e[0, 1]))


MODELS = {"fast": ElasticModel, "per_event_fft": PerEventFFTModel, "per_event_add": PerEventAddModel}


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
class Engine:
    """Runs a lattice: ``Engine(config, params, effects).run()`` returns an xarray Dataset."""

    def __init__(self, config: RunConfig, params: LatticeParams, effects: list):
        self.cfg, self.p = config, params
        self.effects = {e.name: e for e in effects}
        self.needs = frozenset().union(*(e.needs for e in effects))
        L = config.L
        self.N = L * L
        self.area = self.N * params.site_area
        if config.control == "stress" and abs(config.sigma) >= params.sigma_y:
            raise YieldError(f"creep needs |sigma| < sigma_y: |{config.sigma}| >= {params.sigma_y} "
                             "(no quasistatic state; lower sigma)")
        self.rate = (AgeingRate(params.R, self.area, params.R_age_time, params.R_age_exponent)
                     if "ageing" in self.effects else ConstantRate(params.R, self.area))
        self.law = law_code(params.alpha_law)
        self.chi = params.chi_law if "stress_bias" in self.effects else 0.0
        self.decay = 2 * params.G / self.N if config.control == "strain" else 0.0
        self.smean = np.array([0.0, float(config.sigma)])
        self.gamma = config.sigma / params.G
        self.rng = streams(config.seed)
        self._lambda_samples = np.asarray(params.lambda_samples, dtype=float)
        self.t = 0.0
        self.lam = 0.0
        if "elastic_interactions" in self.effects:
            e = self.effects["elastic_interactions"]
            if e.cutoff and e.update != "fast":
                raise SceneError("[lattice.elastic_interactions] cutoff needs update = \"fast\"")
            self.model = MODELS[e.update](L, params, e.kernel, e.precision, e.fft_backend,
                                          e.fft_threads, e.fft_effort, e.flush_every, e.cutoff,
                                          e.footprint)
        else:
            self.model = MeanFieldModel(self.effects["mean_field"].block)
        self.snapshots = []
        self.snap_every = self.effects["field_snapshots"].every if "field_snapshots" in self.effects else 0
        self.n_yield = 0
        self.dt = float(self.effects["coarsening_events"].dt)  # 0: kinetic Monte Carlo (exact)

    # -- drawing
    def _draw_step(self, limit: int) -> Block:
        """Fixed time steps: the events of one step of ``dt`` (Poisson number, at most ``limit``),
        all at the step's end. Advances ``self.t``."""
        t0, t1 = self.t, self.t + self.dt
        mu = float(self.rate.cumulative(t1) - self.rate.cumulative(t0))
        n = min(int(self.rng["times"].poisson(mu)), limit)
        self.t = t1
        return self._draw(n, np.full(n, t1))

    def _draw(self, n: int, t=None) -> Block:
        g = self.rng
        if t is None:
            lam = self.lam + np.cumsum(g["times"].exponential(size=n))
            self.lam = float(lam[-1])
            t = self.rate.inverse(lam)
        # interleaved draws: the streams do not depend on how the run is cut into blocks
        au = g["orientations"].random((n, 2))
        a0, u = au[:, 0] * (np.pi / 2), au[:, 1].copy()
        if self.p.lambda_law == "fixed":
            strength = np.full(n, self.p.strength)
        elif self.p.lambda_law == "exponential":
            strength = self.p.c * self.p.T * g["lengths"].exponential(self.p.lambda_mean, n)
        else:  # empirical: resample the measured lengths
            strength = self.p.c * self.p.T * g["lengths"].choice(self._lambda_samples, n)
        ev = Block(t=t, a0=a0, u=u, strength=strength, amp=self.p.eigenstrain(strength))
        if self.model.field is not None:
            xy = g["sites"].integers(0, self.cfg.L, (n, 2))
            ev.ix, ev.iy = xy[:, 0].copy(), xy[:, 1].copy()
        return ev

    def _account(self, e, s2_start):
        """Box strain and mean stress after each event of a block, from its eigenstrains."""
        if self.cfg.control == "stress":
            gamma = self.gamma + np.cumsum(e[:, 1]) * (2.0 / self.N)
            sbar2 = np.full(e.shape[0], s2_start)
            self.gamma = float(gamma[-1])
        else:
            gamma = np.full(e.shape[0], self.gamma)
            sbar2 = s2_start - self.decay * np.cumsum(e[:, 1])
        return gamma, sbar2

    # -- hooks
    def _yield(self, rec):
        """Sites with |s| > σ_y rearrange at once (relaxing their stress), until none is left."""
        sy = self.p.sigma_y
        if self.model.field is None:
            if math.hypot(*self.smean) >= sy:
                raise YieldError(f"mean stress |s| = {math.hypot(*self.smean):.4g} reached sigma_y = "
                                 f"{sy}: every site yields, the foam flows")
            return
        cap = self.effects["yielding"].max_avalanche or 10 * self.N
        bx, by = np.empty(65536, np.int64), np.empty(65536, np.int64)
        total = 0
        while True:
            n = K.find_unstable(self.model.field, self.smean[0], self.smean[1], sy, bx, by)
            if n == 0:
                return
            n = min(n, bx.size)
            ix, iy = bx[:n].copy(), by[:n].copy()
            s = np.stack([self.model.field[0, iy, ix] + self.smean[0],
                          self.model.field[1, iy, ix] + self.smean[1]], axis=1).astype(np.float64)
            alpha = 0.5 * np.arctan2(s[:, 1], s[:, 0])  # the eigenstrain along s relaxes it
            strength = np.full(n, self.p.strength)
            amp = self.p.eigenstrain(strength)
            e = amp[:, None] * np.stack([np.cos(2 * alpha), np.sin(2 * alpha)], axis=1)
            s2_start = self.smean[1]
            self.smean -= self.decay * e.sum(axis=0)
            gamma, sbar2 = self._account(e, s2_start)
            sign = np.where(alpha > 0, 1.0, -1.0)
            a0 = np.where(alpha > 0, alpha, alpha + np.pi / 2)
            rec.add(np.full(n, self.t), gamma, sbar2, a0, sign, strength, s, ix, iy, kind=1)
            self.model.apply_now(ix, iy, e)
            total += n
            self.n_yield += n
            if total > cap:
                raise YieldError(f"an avalanche of more than {cap} yield events at t = {self.t:.4g}: "
                                 "the lattice flows (sigma too close to sigma_y)")

    # -- checkpoints
    def fingerprint(self) -> str:
        """A hash of everything that defines the run (config, parameters, effects)."""
        from ..core.checkpoint import fingerprint

        return fingerprint(self.cfg, sorted(self.p.as_attrs().items()), self.p.lambda_samples,
                           [e.describe() for e in self.effects.values()])

    def _state(self, rec, done) -> dict:
        """The full state at a block boundary (pending list empty: everything is in the field)."""
        r = {k: v for k, v in rec.__dict__.items() if k not in ("rng", "series", "table")}
        # the record lists compacted to one array each (pickling thousands of small arrays is slow)
        r["series"] = {k: [np.concatenate(v)] for k, v in rec.series.items()}
        r["table"] = {k: ([np.concatenate(v)] if v else []) for k, v in rec.table.items()}
        return {"done": done, "t": self.t, "lam": self.lam, "smean": self.smean.copy(),
                "gamma": self.gamma, "n_yield": self.n_yield,
                "rng": {k: g.bit_generator.state for k, g in self.rng.items()},
                "field": None if self.model.field is None else self.model.field.copy(),
                "recorder": r, "snapshots": list(self.snapshots)}

    def _restore(self, st, rec) -> int:
        self.t, self.lam, self.gamma, self.n_yield = st["t"], st["lam"], st["gamma"], st["n_yield"]
        self.smean[:] = st["smean"]
        for k, g in self.rng.items():
            g.bit_generator.state = st["rng"][k]
        if self.model.field is not None:
            self.model.field[...] = st["field"]
        rec.__dict__.update(st["recorder"])
        self.snapshots = list(st["snapshots"])
        return int(st["done"])

    # -- the run
    def run(self, control=None) -> xr.Dataset:
        """Run to ``n_events``. ``control`` (a :class:`mesofoam.core.checkpoint.RunControl`): resume from
        its checkpoint if there is one, checkpoint at its cadence (at block boundaries), and stop early
        when it asks (Ctrl-C): the Dataset then has ``complete = 0`` in its attributes."""
        cfg = self.cfg
        every = max(1, math.ceil(cfg.n_events / cfg.series_points))
        rec = Recorder(every, cfg.event_table_every, self.rng["sites"], cfg.L,
                       {"time": 0.0, "strain": self.gamma, "stress": self.smean[1], "events": 0})
        done = 0
        if control is not None:
            st = control.load()
            if st is not None:
                done = self._restore(st, rec)
        while done < cfg.n_events:
            before = done
            if self.dt:  # fixed time steps: one step per block, no interaction within it
                ev = self._draw_step(cfg.n_events - done)
                n = ev.a0.size
                if n == 0:
                    continue
                out_e, sign = np.empty((n, 2)), np.empty(n)
                out_s = np.array(self.model.local(ev.ix, ev.iy, self.smean) if ev.ix is not None
                                 else np.broadcast_to(self.smean, (n, 2)), dtype=np.float64)
                K.binned_choice(out_s, ev.a0, ev.u, ev.amp, self.law, self.chi, out_e, sign)
                s2_start = self.smean[1]
                self.smean -= self.decay * out_e.sum(axis=0)
            else:
                n = min(self.model.block_size, cfg.n_events - done)
                if self.snap_every:
                    n = min(n, self.snap_every - done % self.snap_every)
                ev = self._draw(n)
                out_e, out_s, sign = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
                s2_start = self.smean[1]
                self.model.process(ev, self.law, self.chi, self.smean, self.decay, out_e, out_s, sign)
            gamma, sbar2 = self._account(out_e, s2_start)
            done += n
            self.t = float(ev.t[-1])
            rec.add(ev.t, gamma, sbar2, ev.a0, sign, ev.strength, out_s, ev.ix, ev.iy, kind=0)
            if ev.ix is not None:
                self.model.flush(ev.ix, ev.iy, out_e)
            if "yielding" in self.effects:
                self._yield(rec)
            if self.snap_every and done // self.snap_every > before // self.snap_every:
                f = self.model.field
                self.snapshots.append((self.t, rec.count, (f[0] + self.smean[0]).astype(np.float32),
                                       (f[1] + self.smean[1]).astype(np.float32)))
            if control is not None and control.step(done, lambda: self._state(rec, done)):
                break
        rec.final_row(self.t, self.gamma, self.smean[1])
        ds = self._dataset(rec)
        if control is not None:
            ds.attrs.update(complete=int(done >= cfg.n_events), events_done=done)
        return ds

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
        if self.snapshots:
            snaps = list(zip(*self.snapshots))
            ds["snapshot_time"] = ("snapshot", np.array(snaps[0]))
            ds["snapshot_events"] = ("snapshot", np.array(snaps[1], np.int64))
            ds["field_s1"] = (("snapshot", "y", "x"), np.stack(snaps[2]))
            ds["field_s2"] = (("snapshot", "y", "x"), np.stack(snaps[3]))
            ds = ds.assign_coords(x=("x", np.arange(self.cfg.L)), y=("y", np.arange(self.cfg.L)))
        for name in list(ds.data_vars) + list(ds.coords):
            units, long_name = VARIABLES[name]
            ds[name].attrs.update(units=units, long_name=long_name)
        p = self.p
        ds.attrs.update(p.as_attrs())
        ds.attrs.update({f"run_{k}": v for k, v in self.cfg.__dict__.items()})
        ds.attrs.update({
            "effects": "; ".join(e.describe() for e in self.effects.values()),
            "units_note": "stress in T/sqrt(A) (absolute), lengths on the lattice in lattice spacings, "
                          f"site area {p.site_area} A (A = initial mean bubble area)",
            "kappa_prime": kappa_prime(p.G, p.bulk_modulus),
            "yield_events": self.n_yield,
            **{k: v for k, v in p.source.items()},
        })
        return ds
