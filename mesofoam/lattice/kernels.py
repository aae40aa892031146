"""Numba kernels of the lattice: plain functions on arrays with explicit outputs (``cache=True``).

Each has a numpy reference ``*_ref`` with the same signature, used by the tests as the oracle.
Orchestration (which kernel runs when) lives in ``mesofoam.lattice.engine``.

Shared conventions: sites ``(ix, iy)`` are ints in [0, L); fields are ``(2, L, L)`` arrays of the
zero-mean stress (s1, s2) indexed ``[component, y, x]``; the real-space table is ``(L, L, 4)``
(s1←e1, s1←e2, s2←e1, s2←e2), see :func:`mesofoam.lattice.greens.real_space_table` (on the staggered
grid the s2, e2 of site (x, y) sit at its corner (x + ½, y + ½)). The pending-event sums
(:func:`interacting_block`, :func:`pair_sum`, :func:`banded_sum`) read the same kernel folded onto one
quadrant of offsets (:func:`mesofoam.lattice.greens.quadrant_table`); their references read the full
table, so that the tests check the layout as well as the sums.

The orientation rule of one event (``law`` 0 = two-state, 1 = halves; docs/design.md §6): with a0 uniform
in [0, π/2) the event takes α = a0 with probability P and α = a0 − π/2 otherwise, where

    two-state: P = ½ [1 + χ̃ (s1 cos 2a0 + s2 sin 2a0)],   halves: P = ½ [1 + χ s2]   (clipped to [0, 1]),

s the local stress. Its eigenstrain is e = sign · amp · f · (cos 2a0, sin 2a0), sign = ±1, with the
film-length factor f = max(0, 1 + κ · sign · (s1 cos 2a0 + s2 sin 2a0)) (the stress resolved on the
chosen orientation; κ = β/σ_y of the ``film_length_stress`` effect, 0 without it). The three numbers
travel as one array ``rule`` = (law code, χ̃ or χ, κ), float64 (:func:`make_rule`).
The uniform part of the stress, ``smean`` (2,), is updated in place by ``−decay · e`` per event
(``decay`` = 2G/N at imposed strain, 0 at imposed stress).
"""
from __future__ import annotations

import numba as nb
import numpy as np

TWO_STATE, HALVES = 0, 1


def make_rule(law: int, chi: float, kappa: float = 0.0) -> np.ndarray:
    """The orientation rule the kernels read: (law code, χ coefficient, κ (T/√A)⁻¹) as float64 (3,)."""
    return np.array([float(law), float(chi), float(kappa)])


@nb.njit(cache=True, inline="always")
def _probability(rule, s1, s2, c, s):
    """(P, |∂P/∂s1|, |∂P/∂s2|): the probability of the orientation a0 at local stress (s1, s2) (module
    docstring; c, s = cos 2a0, sin 2a0) and how much an error in each component moves it."""
    if rule[0] == TWO_STATE:
        return 0.5 * (1.0 + rule[1] * (s1 * c + s2 * s)), 0.5 * abs(rule[1] * c), 0.5 * abs(rule[1] * s)
    return 0.5 * (1.0 + rule[1] * s2), 0.0, 0.5 * abs(rule[1])


@nb.njit(cache=True, inline="always")
def _choose(rule, s1, s2, a0, u):
    """(sign, f cos 2a0, f sin 2a0) of one event: orientation and film-length factor (module docstring)."""
    c = np.cos(2.0 * a0)
    s = np.sin(2.0 * a0)
    res = s1 * c + s2 * s
    p = _probability(rule, s1, s2, c, s)[0]
    sign = 1.0 if u < p else -1.0
    f = 1.0 + rule[2] * sign * res
    f = f if f > 0.0 else 0.0
    return sign, f * c, f * s


@nb.njit(cache=True)
def mean_field_block(a0, u, amp, rule, smean, decay, out_e, out_s, out_sign):
    """Events whose local stress is the uniform stress ``smean``; fills out_e (n,2), out_s (n,2),
    out_sign (n,) and updates ``smean``."""
    m1 = smean[0]
    m2 = smean[1]
    for i in range(a0.size):
        sign, c, s = _choose(rule, m1, m2, a0[i], u[i])
        e1 = sign * amp[i] * c
        e2 = sign * amp[i] * s
        out_s[i, 0] = m1
        out_s[i, 1] = m2
        out_e[i, 0] = e1
        out_e[i, 1] = e2
        out_sign[i] = sign
        m1 -= decay * e1
        m2 -= decay * e2
    smean[0] = m1
    smean[1] = m2


@nb.njit(cache=True, inline="always")
def _fold(L, H, dx, dy):
    """The periodic offset (dx, dy), |dx|, |dy| < L, folded onto the quadrant: (a, b, o12, o21) with
    a = |dx|, b = |dy| of the nearer periodic image and o12, o21 the offsets of G12 and G21 in a
    quadrant entry (P, Q, R or S by the side; :func:`mesofoam.lattice.greens.quadrant_table`).
    Branch-free (selects), unsigned offsets."""
    nx = dx < 0
    a = -dx if nx else dx
    fx = a > H  # the periodic image on the other side is nearer
    a = L - a if fx else a
    nx = nx != fx
    ny = dy < 0
    b = -dy if ny else dy
    fy = b > H
    b = L - b if fy else b
    ny = ny != fy
    o12 = np.uint64(2 + 2 * (nx != ny) + nx)
    return a, b, o12, o12 ^ np.uint64(1)


@nb.njit(cache=True, inline="always")
def _entry(L, H, dx, dy):
    """Where the quadrant table (:func:`mesofoam.lattice.greens.quadrant_table`) holds the kernel at the
    periodic offset (dx, dy), |dx|, |dy| < L: (k, o12, o21), the entry's first index and the offsets of
    its G12 and G21 there (:func:`_fold`). Unsigned indices."""
    a, b, o12, o21 = _fold(L, H, dx, dy)
    return np.uint64((b * (H + 1) + a) * 6), o12, o21  # unsigned: no negative-index wraparound code


@nb.njit(cache=True, fastmath=True)
def pair_sum(q, L, xt, yt, xs, ys, e1, e2, p0, p1):
    """Σ_{p0 <= p < p1} G(xt − xs[p], yt − ys[p]) · (e1[p], e2[p]) → (s1, s2), G read from the quadrant
    table ``q`` (:func:`mesofoam.lattice.greens.quadrant_table`; offsets periodic). Branch-free and
    vectorised (gathers); the partial sums are reassociated (``fastmath``): round-off only."""
    H = L // 2
    s1 = 0.0
    s2 = 0.0
    xs, ys, e1, e2 = xs[p0:p1], ys[p0:p1], e1[p0:p1], e2[p0:p1]  # a loop from 0 vectorises better
    for p in range(xs.size):
        k, o12, o21 = _entry(L, H, xt - xs[p], yt - ys[p])
        s1 += q[k] * e1[p] + q[k + o12] * e2[p]
        s2 += q[k + o21] * e1[p] + q[k + np.uint64(1)] * e2[p]
    return s1, s2


@nb.njit(cache=True)
def sort_by_row(ix, iy, e1, e2, n, rows, xs, ys, e1s, e2s):
    """Events [0, n) sorted by y (stable counting sort) into xs, ys, e1s, e2s; ``rows`` (L + 1,) gets
    the row starts: the events of row y are [rows[y], rows[y + 1])."""
    L = rows.size - 1
    rows[:] = 0
    for j in range(n):
        rows[iy[j] + 1] += 1
    for y in range(L):
        rows[y + 1] += rows[y]
    fill = rows[:L].copy()
    for j in range(n):
        p = fill[iy[j]]
        fill[iy[j]] = p + 1
        xs[p] = ix[j]
        ys[p] = iy[j]
        e1s[p] = e1[j]
        e2s[p] = e2[j]


@nb.njit(cache=True, inline="always")
def _rows_sum(q, L, xt, yt, rows, xs, ys, e1s, e2s, lo, hi):
    """pair_sum over the row-sorted sources in the cyclic rows lo..hi (lo <= hi < lo + L)."""
    lo %= L
    hi %= L
    if lo <= hi:
        return pair_sum(q, L, xt, yt, xs, ys, e1s, e2s, rows[lo], rows[hi + 1])
    a, b = pair_sum(q, L, xt, yt, xs, ys, e1s, e2s, rows[lo], rows[L])
    c, d = pair_sum(q, L, xt, yt, xs, ys, e1s, e2s, rows[0], rows[hi + 1])
    return a + c, b + d


@nb.njit(cache=True)
def banded_sum(ix, iy, t0, t1, q, L, rows, xs, ys, e1s, e2s, band, acc):
    """acc[t − t0] += Σ_p G(r_t − r_p) e_p for targets t0 <= t < t1 over all row-sorted sources p
    (:func:`sort_by_row`), in bands of ``band`` rows of the quadrant table ``q`` (row = |dy|): every
    target takes its sources in one band (the source rows yt ∓ |dy|) before the next band is read, so
    the table is read once per call, a band at a time, rather than at random (a band of ≲ 1.5 MiB
    stays in L2); the targets go by row, so that consecutive ones read the same sources."""
    H = L // 2
    order = t0 + np.argsort(iy[t0:t1])  # targets by row: consecutive ones share their sources
    up = (L - 1) // 2  # rows above the target: |dy| <= up (for even L, dy = L/2 is one row, below)
    for b0 in range(0, H + 1, band):
        b1 = min(b0 + band, H + 1)  # |dy| in [b0, b1)
        for t in order:
            xt = ix[t]
            yt = iy[t]
            a, b = _rows_sum(q, L, xt, yt, rows, xs, ys, e1s, e2s, yt - (b1 - 1), yt - b0)
            lo = max(b0, 1)
            hi = min(b1 - 1, up)
            if lo <= hi:
                c, d = _rows_sum(q, L, xt, yt, rows, xs, ys, e1s, e2s, yt + lo, yt + hi)
                a += c
                b += d
            acc[t - t0, 0] += a
            acc[t - t0, 1] += b


@nb.njit(cache=True, inline="always")
def _decide(i, s1, s2, a0, u, amp, rule, out_e, out_s, out_sign):
    """Event i at local stress (s1, s2): its orientation (_choose) and eigenstrain, written to the
    outputs; returns (e1, e2)."""
    sign, c, s = _choose(rule, s1, s2, a0[i], u[i])
    out_s[i, 0] = s1
    out_s[i, 1] = s2
    out_e[i, 0] = sign * amp[i] * c
    out_e[i, 1] = sign * amp[i] * s
    out_sign[i] = sign
    return out_e[i, 0], out_e[i, 1]


@nb.njit(cache=True)
def interacting_block(ix, iy, a0, u, amp, field, q, rule, smean, decay, out_e, out_s,
                      out_sign, sub=0, band=1):
    """Events with elastic interactions: local stress = ``field`` at the last flush + ``smean`` + the
    exact sum over the events of this block so far through the quadrant table ``q``
    (:func:`mesofoam.lattice.greens.quadrant_table`). Fills out_e, out_s, out_sign.

    ``sub`` > 0: the block is taken in sub-blocks of ``sub`` events; the events of earlier sub-blocks
    reach a sub-block's events through :func:`banded_sum` (table read band by band), those of the
    same sub-block through :func:`pair_sum` in event order. ``sub`` = 0 (or >= the block): all pairs
    in event order. The same pair terms either way, summed in another order (equal to round-off)."""
    n = a0.size
    L = field.shape[1]
    sub = n if sub <= 0 or sub > n else sub
    e1 = np.empty(n)  # this block's eigenstrains, one array per component (vector loads)
    e2 = np.empty(n)
    rows = np.zeros(L + 1, np.int64)
    m = n if sub < n else 0
    xs, ys, e1s, e2s = np.empty(m, np.int64), np.empty(m, np.int64), np.empty(m), np.empty(m)
    acc = np.zeros((sub, 2))
    m1 = smean[0]
    m2 = smean[1]
    for t0 in range(0, n, sub):
        if t0 > 0:
            acc[:] = 0.0
            sort_by_row(ix, iy, e1, e2, t0, rows, xs, ys, e1s, e2s)
            banded_sum(ix, iy, t0, min(t0 + sub, n), q, L, rows, xs, ys, e1s, e2s, band, acc)
        for i in range(t0, min(t0 + sub, n)):
            p1, p2 = pair_sum(q, L, ix[i], iy[i], ix, iy, e1, e2, t0, i)
            s1 = np.float64(field[0, iy[i], ix[i]]) + m1 + acc[i - t0, 0] + p1
            s2 = np.float64(field[1, iy[i], ix[i]]) + m2 + acc[i - t0, 1] + p2
            e1[i], e2[i] = _decide(i, s1, s2, a0, u, amp, rule, out_e, out_s, out_sign)
            m1 -= decay * e1[i]
            m2 -= decay * e2[i]
    smean[0] = m1
    smean[1] = m2


@nb.njit(cache=True, fastmath=True)
def pair_sum_bounded(T, nc, shift, near, L, xt, yt, xs, ys, e1, e2, p0, p1):
    """:func:`pair_sum` through the bounded table ``T`` (:func:`mesofoam.lattice.greens.bounded_table`, of
    ``nc`` coarse cells a row of 2^``shift`` offsets and own cells below ``near``): (s1, s2, E) with E =
    Σ bound · (|e1| + |e2|), which bounds |s − the exact sum| (round-off aside). Branch-free (selects)."""
    H = L // 2
    base = near * near
    s1 = 0.0
    s2 = 0.0
    E = 0.0
    xs, ys, e1, e2 = xs[p0:p1], ys[p0:p1], e1[p0:p1], e2[p0:p1]
    for p in range(xs.size):
        a, b, o12, o21 = _fold(L, H, xt - xs[p], yt - ys[p])
        own = (a < near) & (b < near)
        # cells of greens.CELL_FIELDS = 8 numbers, the bound at 6 (tests/lattice/test_pending_sums.py)
        k = np.uint64((b * near + a) if own else (base + (b >> shift) * nc + (a >> shift))) * np.uint64(8)
        x1 = e1[p]
        x2 = e2[p]
        s1 += np.float64(T[k]) * x1 + np.float64(T[k + o12]) * x2
        s2 += np.float64(T[k + o21]) * x1 + np.float64(T[k + np.uint64(1)]) * x2
        E += np.float64(T[k + np.uint64(6)]) * (abs(x1) + abs(x2))
    return s1, s2, E


EPS = 2.3e-16  # a little over float64's unit round-off 2^-53 (1.1e-16), twice


@nb.njit(cache=True)
def certified_block(ix, iy, a0, u, amp, field, q, T, nc, shift, near, gmax, rule, smean, decay, exact,
                    out_e, out_s, out_sign):
    """:func:`interacting_block` (all pairs in event order), each event decided, where that is certain,
    from the bounded table ``T`` (:func:`mesofoam.lattice.greens.bounded_table`: the quadrant table ``q``
    coarse-grained to cells that fit in the cache, with per-cell error bounds), else from ``q``.

    An event's pending sum goes through T (:func:`pair_sum_bounded`) with E, the bound on its error; where
    |u − P| exceeds (|∂P/∂s1| + |∂P/∂s2|)(E + both sums' float64 round-off) plus the round-off of forming s
    and P, the event's orientation is the one the sum through q gives, and it is decided from T. Every other
    event, every event with ``exact[i]`` (its local stress is recorded) takes the sum through q
    (:func:`pair_sum`); so every orientation and eigenstrain, and every recorded local stress, is that of
    :func:`interacting_block`; the other events' out_s carry T's error (≤ E). ``gmax`` = max |q| (for the
    round-off bound). Only for κ = rule[2] = 0 (with the film-length factor the eigenstrain depends on the
    stress itself: :func:`interacting_block`). Returns how many events took the sum through q."""
    n = a0.size
    L = field.shape[1]
    e1 = np.empty(n)
    e2 = np.empty(n)
    m1 = smean[0]
    m2 = smean[1]
    chi = abs(rule[1])
    took = 0
    S = 0.0  # Σ (|e1| + |e2|) over the events so far: gmax S + E bounds the sum of the terms' magnitudes
    for i in range(n):
        f1 = np.float64(field[0, iy[i], ix[i]]) + m1
        f2 = np.float64(field[1, iy[i], ix[i]]) + m2
        sure = False
        if not exact[i]:
            p1, p2, E = pair_sum_bounded(T, nc, shift, near, L, ix[i], iy[i], ix, iy, e1, e2, 0, i)
            s1 = f1 + p1
            s2 = f2 + p2
            p, w1, w2 = _probability(rule, s1, s2, np.cos(2.0 * a0[i]), np.sin(2.0 * a0[i]))
            # E's own round-off (1.001), and both sums' float64 round-off (i terms each, reassociated)
            r = 2.0 * (i + 8) * EPS * (gmax * S + E)
            slack = 2e-15 * (1.0 + chi * (abs(f1) + abs(f2) + abs(p1) + abs(p2) + 2.0 * E))  # forming s and P
            sure = abs(u[i] - p) > (w1 + w2) * (1.001 * E + r) + slack
        if not sure:
            p1, p2 = pair_sum(q, L, ix[i], iy[i], ix, iy, e1, e2, 0, i)
            s1 = f1 + p1
            s2 = f2 + p2
            took += 1
        e1[i], e2[i] = _decide(i, s1, s2, a0, u, amp, rule, out_e, out_s, out_sign)
        S += abs(e1[i]) + abs(e2[i])
        m1 -= decay * e1[i]
        m2 -= decay * e2[i]
    smean[0] = m1
    smean[1] = m2
    return took


@nb.njit(cache=True)
def event_order_block(ix, iy, a0, u, amp, field, table, rule, smean, decay, out_e, out_s,
                      out_sign):
    """The original scheme, kept as the baseline of the benchmarks: as :func:`interacting_block`
    with every pair looked up in event order in the full (L, L, 4) table, one at a time, offsets
    wrapped with branches."""
    L = table.shape[0]
    m1 = smean[0]
    m2 = smean[1]
    for i in range(a0.size):
        s1 = np.float64(field[0, iy[i], ix[i]]) + m1
        s2 = np.float64(field[1, iy[i], ix[i]]) + m2
        for j in range(i):
            dx = ix[i] - ix[j]
            if dx < 0:
                dx += L
            dy = iy[i] - iy[j]
            if dy < 0:
                dy += L
            s1 += table[dy, dx, 0] * out_e[j, 0] + table[dy, dx, 1] * out_e[j, 1]
            s2 += table[dy, dx, 2] * out_e[j, 0] + table[dy, dx, 3] * out_e[j, 1]
        e1, e2 = _decide(i, s1, s2, a0, u, amp, rule, out_e, out_s, out_sign)
        m1 -= decay * e1
        m2 -= decay * e2
    smean[0] = m1
    smean[1] = m2


BANDED_ABOVE = 4 << 20  # bytes of float64 quadrant table above which the exact sums go by sub-blocks (L >= 590)
BAND_BYTES = 3 << 19  # a band of the quadrant table: 1.5 MiB, within the 2 MiB L2 of a core
SUB_MAX = 2048  # sub-block size cap: the in-sub-block pairs are random look-ups
EVENT_ORDER_F32_MAX = 8 << 20  # bytes of float32 quadrant table up to which exact sums stay in event order
CELL_SHIFT, NEAR = 4, 64  # bounded tables: cells of 16 × 16 offsets beyond 64 (docs/lattice.md)
CERTIFIED_ABOVE = 2 << 20  # bytes of float64 quadrant table above which the pending sums are certified


def certified(L: int) -> bool:
    """Whether the pending sums are certified through a bounded table (:func:`certified_block`): where the
    float64 quadrant table (48 (L//2 + 1)² bytes) is larger than ``CERTIFIED_ABOVE``, so that its random
    look-ups leave the core's cache (L >= 512 of the powers of two: 1.13× at 512, 0.92× at 256, where the
    table is 0.8 MB; docs/lattice.md)."""
    return 48 * (L // 2 + 1) ** 2 > CERTIFIED_ABOVE


def blocking(L: int, float32_table: bool = False) -> tuple[int, int, int]:
    """(flush_every, sub, band) for an L×L lattice, chosen from costs measured per L (docs/lattice.md,
    "The exact fast update"): flush every 3L events, 4L up to L = 64 (with FFTW's measured plans, the best
    of 2L, 3L, 4L: CPU µs an event at L = 64 1.37–1.44, 1.16, 1.12–1.14; at 256 3.4, 3.4, 3.8–4.0). The
    exact pending sums (:func:`interacting_block`: with the film-length factor, or where the sums are not
    certified) in event order while the quadrant table (12 L² bytes) is at most ``BANDED_ABOVE`` (L < 590)
    or, for a float32 table (``float32_table``, 6 L² bytes), at most ``EVENT_ORDER_F32_MAX`` (L = 1024: 15
    against 21 µs an event with the sub-blocks); beyond, in sub-blocks of min(L, ``SUB_MAX``) events read
    in bands of ``BAND_BYTES`` of table (rows of 48 (L//2 + 1) bytes)."""
    row = 48 * (L // 2 + 1)
    band = max(1, BAND_BYTES // row)
    flush = (4 if L <= 64 else 3) * L
    if row * (L // 2 + 1) <= BANDED_ABOVE or (float32_table and 24 * (L // 2 + 1) ** 2 <= EVENT_ORDER_F32_MAX):
        return flush, 0, band
    return flush, min(L, SUB_MAX), band


@nb.njit(cache=True)
def scatter_add(ix, iy, e, out):
    """out[0, iy, ix] += e[:, 0]; out[1, iy, ix] += e[:, 1] (repeated sites accumulate)."""
    for i in range(ix.size):
        out[0, iy[i], ix[i]] += e[i, 0]
        out[1, iy[i], ix[i]] += e[i, 1]


@nb.njit(cache=True)
def apply_kernel(spec, m11, m12, m21, m22):
    """In place on a (2, L, L//2+1) spectrum of (e1, e2): becomes (s1, s2) = M (e1, e2)."""
    ny, nx = m11.shape
    for y in range(ny):
        for x in range(nx):
            a = spec[0, y, x]
            b = spec[1, y, x]
            spec[0, y, x] = m11[y, x] * a + m12[y, x] * b
            spec[1, y, x] = m21[y, x] * a + m22[y, x] * b


@nb.njit(cache=True)
def add_into(field, real):
    """field += real, for (2, L, L) arrays (serial: numba threads would fight FFTW's for 2 cores)."""
    n, ny, nx = field.shape
    for y in range(ny):
        for k in range(n):
            for x in range(nx):
                field[k, y, x] += real[k, y, x]


# ---------------------------------------------------------------------------------- references
def _choose_ref(rule, s1, s2, a0, u):
    law, chi, kappa = rule
    c, s = np.cos(2 * a0), np.sin(2 * a0)
    p = 0.5 * (1 + chi * (s1 * c + s2 * s)) if law == TWO_STATE else 0.5 * (1 + chi * s2)
    sign = 1.0 if u < p else -1.0
    f = max(0.0, 1 + kappa * sign * (s1 * c + s2 * s))
    return sign, f * c, f * s


def mean_field_block_ref(a0, u, amp, rule, smean, decay, out_e, out_s, out_sign):
    """numpy reference of :func:`mean_field_block`."""
    for i in range(a0.size):
        sign, c, s = _choose_ref(rule, smean[0], smean[1], a0[i], u[i])
        out_s[i] = smean
        out_e[i] = sign * amp[i] * np.array([c, s])
        out_sign[i] = sign
        smean -= decay * out_e[i]


def interacting_block_ref(ix, iy, a0, u, amp, field, table, rule, smean, decay, out_e, out_s,
                          out_sign):
    """numpy reference of :func:`interacting_block` and :func:`event_order_block` (the full (L, L, 4)
    table; vectorised over earlier events, in event order)."""
    L = table.shape[0]
    for i in range(a0.size):
        g = table[(iy[i] - iy[:i]) % L, (ix[i] - ix[:i]) % L].astype(np.float64)
        e = out_e[:i]
        s1 = field[0, iy[i], ix[i]] + smean[0] + np.sum(g[:, 0] * e[:, 0] + g[:, 1] * e[:, 1])
        s2 = field[1, iy[i], ix[i]] + smean[1] + np.sum(g[:, 2] * e[:, 0] + g[:, 3] * e[:, 1])
        sign, c, s = _choose_ref(rule, s1, s2, a0[i], u[i])
        out_s[i] = (s1, s2)
        out_e[i] = sign * amp[i] * np.array([c, s])
        out_sign[i] = sign
        smean -= decay * out_e[i]


def pair_sum_ref(table, xt, yt, xs, ys, e1, e2, p0, p1):
    """numpy reference of :func:`pair_sum`, on the full (L, L, 4) table."""
    L = table.shape[0]
    g = table[(yt - ys[p0:p1]) % L, (xt - xs[p0:p1]) % L].reshape(-1, 2, 2)
    s = np.einsum("pij,jp->i", g, np.stack([e1[p0:p1], e2[p0:p1]]))
    return float(s[0]), float(s[1])


def sort_by_row_ref(ix, iy, e1, e2, n, rows, xs, ys, e1s, e2s):
    order = np.argsort(iy[:n], kind="stable")
    rows[:] = np.searchsorted(iy[:n][order], np.arange(rows.size), side="left")
    xs[:n], ys[:n], e1s[:n], e2s[:n] = ix[:n][order], iy[:n][order], e1[:n][order], e2[:n][order]


def banded_sum_ref(ix, iy, t0, t1, table, rows, xs, ys, e1s, e2s, acc):
    """numpy reference of :func:`banded_sum` (full table, all sources at once)."""
    for t in range(t0, t1):
        acc[t - t0] += pair_sum_ref(table, ix[t], iy[t], xs, ys, e1s, e2s, 0, rows[-1])


def scatter_add_ref(ix, iy, e, out):
    np.add.at(out[0], (iy, ix), e[:, 0])
    np.add.at(out[1], (iy, ix), e[:, 1])


def apply_kernel_ref(spec, m11, m12, m21, m22):
    a, b = spec[0].copy(), spec[1].copy()
    spec[0] = m11 * a + m12 * b
    spec[1] = m21 * a + m22 * b


def add_into_ref(field, real):
    field += real


@nb.njit(cache=True)
def add_shifted(field, table, x0, y0, e1, e2):
    """field += the real-space field of one eigenstrain (e1, e2) at site (x0, y0): the O(N) per-event
    full-field update (the slow reference the fast update is measured against)."""
    L = table.shape[0]
    for y in range(L):
        dy = y - y0
        if dy < 0:
            dy += L
        for x in range(L):
            dx = x - x0
            if dx < 0:
                dx += L
            field[0, y, x] += table[dy, dx, 0] * e1 + table[dy, dx, 1] * e2
            field[1, y, x] += table[dy, dx, 2] * e1 + table[dy, dx, 3] * e2


@nb.njit(cache=True)
def find_unstable(field, m1, m2, threshold, out_ix, out_iy):
    """Sites where |s| = √(s1² + s2²) of field + (m1, m2) exceeds ``threshold`` (s1 at the site, s2 at
    its corner on the staggered grid); fills out_ix,
    out_iy (capacity = their size) and returns how many there are (may exceed the capacity)."""
    _, ny, nx = field.shape
    t2 = threshold * threshold
    n = 0
    for y in range(ny):
        for x in range(nx):
            a = field[0, y, x] + m1
            b = field[1, y, x] + m2
            if a * a + b * b > t2:
                if n < out_ix.size:
                    out_ix[n] = x
                    out_iy[n] = y
                n += 1
    return n


def add_shifted_ref(field, table, x0, y0, e1, e2):
    t = np.roll(table, (y0, x0), axis=(0, 1))
    field[0] += t[..., 0] * e1 + t[..., 1] * e2
    field[1] += t[..., 2] * e1 + t[..., 3] * e2


def find_unstable_ref(field, m1, m2, threshold, out_ix, out_iy):
    mask = (field[0] + m1) ** 2 + (field[1] + m2) ** 2 > threshold**2
    iy, ix = np.nonzero(mask)
    n = min(ix.size, out_ix.size)
    out_ix[:n], out_iy[:n] = ix[:n], iy[:n]
    return ix.size


# ------------------------------------------------------------------ approximate variants (accuracy study)
def compact_table(table: np.ndarray, rc: int) -> np.ndarray:
    """The real-space table cut to the disc |r| <= rc, as a (2rc+1, 2rc+1, 4) array indexed
    ``[dy + rc, dx + rc]`` (zero outside the disc). Small enough to stay in cache."""
    L = table.shape[0]
    d = np.arange(-rc, rc + 1)
    out = table[np.ix_(d % L, d % L)].copy()
    outside = (d[:, None] ** 2 + d[None, :] ** 2) > rc * rc
    out[outside] = 0
    # keep the sum rule Σ_r G(r) = 0 of the full kernel (an event changes no mean stress: q = 0 is the
    # control mode): spread what the cut removed evenly over the disc
    out[~outside] -= out[~outside].mean(axis=0)
    return out


@nb.njit(cache=True, inline="always")
def _nearest(d, L, half):
    """The periodic offset d of an L-periodic lattice folded into [−half, half)."""
    if d >= half:
        return d - L
    if d < -half:
        return d + L
    return d


@nb.njit(cache=True)
def truncated_block(ix, iy, a0, u, amp, field, ctable, L, rule, smean, decay, out_e, out_s,
                    out_sign):
    """As :func:`interacting_block`, but the events of this block act on each other only within the
    cut-off radius rc of ``ctable`` (see :func:`compact_table`); the flush adds the full field later.
    Approximate: the stress of pending events farther than rc is missed until the next flush."""
    rc = (ctable.shape[0] - 1) // 2
    half = L // 2
    m1 = smean[0]
    m2 = smean[1]
    for i in range(a0.size):
        xi = ix[i]
        yi = iy[i]
        s1 = np.float64(field[0, yi, xi]) + m1
        s2 = np.float64(field[1, yi, xi]) + m2
        for j in range(i):
            dx = _nearest(xi - ix[j], L, half)
            if dx > rc or dx < -rc:
                continue
            dy = _nearest(yi - iy[j], L, half)
            if dy > rc or dy < -rc:
                continue
            e1 = out_e[j, 0]
            e2 = out_e[j, 1]
            s1 += ctable[dy + rc, dx + rc, 0] * e1 + ctable[dy + rc, dx + rc, 1] * e2
            s2 += ctable[dy + rc, dx + rc, 2] * e1 + ctable[dy + rc, dx + rc, 3] * e2
        e1, e2 = _decide(i, s1, s2, a0, u, amp, rule, out_e, out_s, out_sign)
        m1 -= decay * e1
        m2 -= decay * e2
    smean[0] = m1
    smean[1] = m2


def truncated_block_ref(ix, iy, a0, u, amp, field, ctable, L, rule, smean, decay, out_e, out_s,
                        out_sign):
    rc = (ctable.shape[0] - 1) // 2
    for i in range(a0.size):
        s = np.array([field[0, iy[i], ix[i]], field[1, iy[i], ix[i]]], float) + smean
        for j in range(i):
            dx = (ix[i] - ix[j] + L // 2) % L - L // 2
            dy = (iy[i] - iy[j] + L // 2) % L - L // 2
            if abs(dx) <= rc and abs(dy) <= rc:
                t = ctable[dy + rc, dx + rc]
                s = s + np.array([t[0] * out_e[j, 0] + t[1] * out_e[j, 1],
                                  t[2] * out_e[j, 0] + t[3] * out_e[j, 1]])
        sign, c, sn = _choose_ref(rule, s[0], s[1], a0[i], u[i])
        out_s[i] = s
        out_e[i] = sign * amp[i] * np.array([c, sn])
        out_sign[i] = sign
        smean -= decay * out_e[i]


def binned_choice(s, a0, u, amp, rule, out_e, out_sign):
    """Fixed time steps: every event of a step sees the stress ``s`` (n, 2) of the step's start (no
    interaction within the step). Vectorised; fills out_e (n, 2) and out_sign (n,)."""
    law, chi, kappa = rule
    c, sn = np.cos(2.0 * a0), np.sin(2.0 * a0)
    res = s[:, 0] * c + s[:, 1] * sn
    p = 0.5 * (1.0 + chi * res) if law == TWO_STATE else 0.5 * (1.0 + chi * s[:, 1])
    out_sign[:] = np.where(u < p, 1.0, -1.0)
    f = np.maximum(0.0, 1.0 + kappa * out_sign * res)
    out_e[:, 0] = out_sign * amp * f * c
    out_e[:, 1] = out_sign * amp * f * sn
