"""How the lattice finds an event's local stress: stress models, each built by one lattice effect.

* :class:`MeanFieldModel` — the uniform stress; holds no field and nothing of size L².
* :class:`ElasticModel` — the exact fast update: the field as of the last flush plus the exact sum over
  the events pending since, through the real-space kernel table; every ``flush_every`` events their
  eigenstrains go into the field with one FFT pair. Same numbers as updating the whole field after
  every event (:class:`PerEventFFTModel`, :class:`PerEventAddModel`: the slow references) to
  round-off. Cost per event ≈ F/k + c k/2 (F the flush, c the cost of a pending pair: 2–6 ns through
  the quadrant table; from L = 512, where that table leaves the core's cache, ≈ 5 ns through a bounded table
  of 16 × 16-offset cells with certified decisions, kernels.certified_block); k, sub-blocks and bands
  from kernels.blocking.
* :class:`TruncatedModel` — approximate: pending events act on each other only within ``cutoff``.

Interface: ``block_size``; ``field`` ((2, L, L) zero-mean stress, or None); ``process(block, rule,
smean, decay, out_e, out_s, out_sign)`` (local stress, orientation and eigenstrain of each event of a
block, in order); ``local(ix, iy, smean)`` (stress as of the last flush, for fixed time steps);
``flush(ix, iy, e)`` (the block's eigenstrains into the field); ``apply_now(ix, iy, e)`` (events put
into the field at once: yield events). Stress in T/√⟨A⟩, positions in lattice spacings.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError
from . import fft as fftmod
from . import kernels as K
from .greens import footprint_variance, fourier_kernel, bounded_table, quadrant_table, real_space_table
from .params import LatticeParams

COUNTERS = {"field_allocations": 0}  # L×L arrays made by stress models (tests check mean field makes none)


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
    #: the events whose local stress is written out (the event table's rows, bool): a model may give the
    #: others' local stress less exactly, never their orientation or eigenstrain; None: every event's
    recorded: np.ndarray | None = None


class MeanFieldModel:
    """Local stress = uniform stress. Holds no field."""

    field = None

    def __init__(self, block: int):
        self.block_size = block

    def process(self, ev: Block, rule, smean, decay, out_e, out_s, out_sign):
        K.mean_field_block(ev.a0, ev.u, ev.amp, rule, smean, decay, out_e, out_s, out_sign)

    def flush(self, ix, iy, e):
        pass

    def local(self, ix, iy, smean):
        return np.broadcast_to(smean, (ix.size if ix is not None else 0, 2))


def measured_footprint(params: LatticeParams) -> float:
    """The kernel's footprint variance (sites², ``greens.fourier_kernel``) of the measured footprints: the
    source (second moment w_s, A) and the reading (w_r) as Gaussians, exp(−(w_s + w_r) q²/2), less the
    site's own 1/12 per side. A one-line error if the parameters hold no measurement."""
    ws, wr = params.footprint_source, params.footprint_reading
    if not (ws > 0 and wr > 0):
        raise InputError("elastic_interactions footprint = \"measured\" needs footprint_source and "
                         "footprint_reading > 0 (a calibration whose creep runs recorded the T1 neighbourhoods, "
                         "or [lattice.material]); got "
                         f"{ws:g} and {wr:g}")
    return max(0.0, 0.5 * (ws + wr) / params.site_area - 1.0 / 12.0)


#: largest share of recorded events (exact local stresses) in a block for which the pending sums are
#: certified; beyond it every sum goes through interacting_block (at L = 4096, CPU µs an event: every
#: event recorded 260–264 certified against 173–200; every 4th 141–152 against 159–176)
EXACT_SHARE_MAX = 0.4


class ElasticModel:
    """The exact fast update: field at last flush + pending events through the real-space table."""

    reads_pairs = True  # the pending sums read the quadrant table (False: a subclass that does not)

    def __init__(self, L, params: LatticeParams, kernel="fd", precision="float64", fft_backend="auto",
                 fft_threads=0, fft_effort="wisdom", flush_every=0, footprint="bubble"):
        dtype = np.dtype(precision)
        self.L, self.dtype = L, dtype
        # the event footprint (greens module docstring): one bubble's area, a point on one site, or measured
        if footprint == "measured":
            self.footprint = measured_footprint(params)
        else:
            self.footprint = footprint_variance(params.site_area) if footprint == "bubble" else 0.0
        self.fk = fourier_kernel(L, params.G, params.bulk_modulus, kernel, dtype=dtype,
                                 deviatoric_only=True, footprint=self.footprint)
        self.table = real_space_table(L, params.G, params.bulk_modulus, kernel, dtype=dtype,
                                      footprint=self.footprint)
        self.pairs = quadrant_table(self.table)  # what the pending sums read (2.7x smaller)
        # from L = 512: the pending sums certified through a bounded table (kernels.certified_block), made
        # at the first block that can use it (not with the film-length factor)
        self.certify = self.reads_pairs and K.certified(L)
        self.bounded = None
        # flush interval, and the exact pending sums' sub-blocks and table bands
        default_flush, self.sub_block, self.band = K.blocking(L, float32_table=dtype == np.float32)
        self.block_size = flush_every or default_flush
        self.exact_taken = [0, 0]  # events whose pending sum read the quadrant table, events (certified)
        # a second FFTW thread helps only on an idle machine (and never below L = 1024): see docs
        threads = fft_threads or 1
        if fft_backend == "auto":
            fft_backend = "pyfftw" if "pyfftw" in fftmod.available() else "numpy"
        self.plan = fftmod.make_plan(fft_backend, 2, L, dtype, threads, fft_effort)
        self.field = np.zeros((2, L, L), dtype=dtype)
        COUNTERS["field_allocations"] += 1

    def process(self, ev: Block, rule, smean, decay, out_e, out_s, out_sign):
        if self.certify and rule[2] == 0.0 and self._recorded_share(ev) <= EXACT_SHARE_MAX:
            if self.bounded is None:
                T, nc, near = bounded_table(self.pairs, self.L, K.CELL_SHIFT, K.NEAR)
                # the table, its cells a row, their size, own cells; max |q| (the round-off bound; no temporary)
                self.bounded = (T, nc, K.CELL_SHIFT, near, float(max(self.pairs.max(), -self.pairs.min())))
            T, nc, shift, near, gmax = self.bounded
            self.exact_taken[0] += K.certified_block(ev.ix, ev.iy, ev.a0, ev.u, ev.amp, self.field, self.pairs,
                                                     T, nc, shift, near, gmax, rule, smean, decay,
                                                     ev.recorded, out_e, out_s, out_sign)
            self.exact_taken[1] += ev.a0.size
            return
        K.interacting_block(ev.ix, ev.iy, ev.a0, ev.u, ev.amp, self.field, self.pairs, rule,
                            smean, decay, out_e, out_s, out_sign, self.sub_block, self.band)

    def _recorded_share(self, ev: Block) -> float:
        """The share of the block's events whose local stress is recorded (1 if not known: then every
        sum is exact, through interacting_block)."""
        return 1.0 if ev.recorded is None else float(np.count_nonzero(ev.recorded)) / max(1, ev.recorded.size)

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


class TruncatedModel(ElasticModel):
    """Approximate: events pending a flush act on each other only within ``cutoff`` lattice spacings."""

    reads_pairs = False

    def __init__(self, L, params: LatticeParams, cutoff: int, **options):
        super().__init__(L, params, **options)
        self.block_size = options.get("flush_every") or 2 * L  # its accuracy was studied at 2L
        self.ctable = K.compact_table(self.table, min(cutoff, L // 2))

    def process(self, ev: Block, rule, smean, decay, out_e, out_s, out_sign):
        K.truncated_block(ev.ix, ev.iy, ev.a0, ev.u, ev.amp, self.field, self.ctable, self.L, rule,
                          smean, decay, out_e, out_s, out_sign)


class PerEventFFTModel(ElasticModel):
    """Slow reference: the whole field is updated by one FFT after every event."""

    reads_pairs = False

    def process(self, ev, rule, smean, decay, out_e, out_s, out_sign):
        loc = np.empty(2)
        for i in range(ev.a0.size):
            loc[0] = self.field[0, ev.iy[i], ev.ix[i]] + smean[0]
            loc[1] = self.field[1, ev.iy[i], ev.ix[i]] + smean[1]
            out_s[i] = loc
            K.mean_field_block(ev.a0[i:i + 1], ev.u[i:i + 1], ev.amp[i:i + 1], rule, loc.copy(),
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
