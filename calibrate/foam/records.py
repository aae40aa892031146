"""What a coarsening run records: the series of points, the T2 table and, by the T1 recorder, the T1 table.

Units: time <A>_0/(κT), lengths sqrt<A>_0, angles rad in (−π/2, π/2], stress and shear modulus
T/sqrt<A>_0.

:class:`T1Recorder` is an event observer of :class:`~mesofoam.calibrate.foam.coarsen.Coarsening` (the hooks
``before_event(run, kind)``, ``after_event(run, event)`` and ``after_step(run)``, see that module): before an event it takes
the tangent shear modulus and nothing else; after it, it builds one :class:`T1Record` per T1 whose net
effect survived the relaxation. A run without it computes no per-T1 geometry and no modulus.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .arcs import arc_geometry
from .geometry import film_curvatures, local_geometry
from .network import Foam
from .remap import wrap_points


def fold_angle(a: np.ndarray) -> np.ndarray:
    """An undirected angle folded into (−π/2, π/2]."""
    a = np.asarray(a, dtype=float)
    return np.pi / 2 - np.mod(np.pi / 2 - a, np.pi)


@dataclass
class T1Record:
    """One T1 (units: time <A>_0/(κT), lengths sqrt<A>_0, angles rad in (−π/2, π/2])."""

    time: float
    x: float
    y: float
    length: float  # λ, arc length of the new film after relaxation
    alpha: float  # angle of the new film's chord from x1
    delta_gamma: float  # strain jump of the event (group) at imposed stress
    alpha_b: float  # elongation angle of the small bubble just before
    sides_before: tuple  # (small, other, gain_a, gain_b): the two bubbles losing the film, then the two gaining it
    sides_after: tuple
    stress: float  # σ12 just before (the imposed stress in stress mode)
    group: int  # event index: T1s of one group happened together (simultaneous, cascade or after a T2)
    group_size: int
    after_t2: bool  # part of the relaxation after a T2
    bubble_ids: tuple  # bubble_id of (small, other, gain_a, gain_b)
    shear_modulus: float = float("nan")  # tangent G of the foam just before the event, T/sqrt<A>_0
    stress_core: float = float("nan")  # σ12 carried by the four bubbles just before, T/sqrt<A>_0
    stress_ring: float = float("nan")  # σ12 carried by their neighbours (the four left out) just before
    area_core: float = float("nan")  # area of the four bubbles just before, <A>_0
    area_ring: float = float("nan")  # area of their neighbours (the four left out) just before, <A>_0


@dataclass
class T2Record:
    """One T2 (a 2- or 3-sided bubble vanished)."""

    time: float
    x: float
    y: float
    area: float  # target area it had (shared among its neighbours)
    sides: int
    bubble_id: int
    delta_gamma: float  # strain jump of the event (with its T1 cascade) at imposed stress
    n_t1: int  # T1s in the relaxation that followed
    stress: float
    group: int


@dataclass
class SeriesPoint:
    time: float
    strain: float
    bubbles: int
    mean_area: float
    stress: float
    kind: str  # "start", "step", "t1" or "t2"


@dataclass
class Records:
    """The tables of a run: T1s (filled by a :class:`T1Recorder`), T2s, the series of points, and the T1s
    that a relaxation swapped back (not recorded)."""

    t1s: list = field(default_factory=list)
    t2s: list = field(default_factory=list)
    series: list = field(default_factory=list)
    reverted: int = 0


@dataclass
class Event:
    """A finished event, as the observers see it: ``kind`` ("t1" or "t2"), the foam just before
    (``pre``), the T1s done (``t1s``: topology.T1Result, the first one's and its relaxation's), the
    accumulated strain and the stress just before, its group index, whether it followed a T2."""

    kind: str
    pre: Foam
    t1s: list
    strain_before: float
    stress_before: float
    group: int
    after_t2: bool


class T1Recorder:
    """Event observer: one :class:`T1Record` per surviving T1 in ``run.records.t1s``, with the tangent
    shear modulus G of the foam just before its event: before a T1 by ``run.modulus()`` (with the
    factorisation in hand); a T2 is rarely followed by T1s, so its G is computed only then, afresh from
    the foam before it (``run.modulus_of(event.pre)``, the same number)."""

    _modulus = None

    def before_event(self, run, kind: str) -> None:
        self._modulus = run.modulus() if kind == "t1" else None  # the G this event's δγ answers to

    def after_event(self, run, event: Event) -> None:
        if event.t1s:
            g = self._modulus if self._modulus is not None else run.modulus_of(event.pre)
            run.records.t1s.extend(t1_records(run, event, g))
        self._modulus = None

    def after_step(self, run) -> None:
        pass


def t1_records(run, ev: Event, modulus: float) -> list[T1Record]:
    """Records of the T1s of one event whose net effect survived the relaxation (not swapped back);
    the swapped-back ones are counted in ``run.records.reverted``."""
    f, pre = run.foam, ev.pre
    dgamma = run.strain - ev.strain_before
    chords = f.chords()
    sides = f.sides()
    pre_eb, post_eb = pre.edge_bubbles(), f.edge_bubbles()
    pre_ids, post_ids = pre.bubble_id[pre_eb], f.bubble_id[post_eb]
    pre_sides = pre.sides()
    recs, seen = [], set()
    for r in ev.t1s:
        ids = [int(f.bubble_id[k]) for k in (r.L, r.R, r.P, r.Q)]  # T1s keep bubble indices
        lose, gain = frozenset(ids[:2]), frozenset(ids[2:])
        pre_index = _index(pre.bubble_id, ids)  # (a T2 before renumbers the bubbles)
        if -1 in pre_index.values() or (lose | gain) in seen:
            continue
        if not (_between(pre_ids, *ids[:2]).any() and not _between(pre_ids, *ids[2:]).any()
                and _between(post_ids, *ids[2:]).any() and not _between(post_ids, *ids[:2]).any()):
            run.records.reverted += 1
            continue
        seen.add(lose | gain)
        hood, area, own = neighbourhood([pre_index[i] for i in ids], pre_eb, pre)  # just before, of L, R, P, Q
        small, other = (0, 1) if area[0] <= area[1] else (1, 0)
        order = [ids[small], ids[other], ids[2], ids[3]]
        _, v = np.linalg.eigh(own[small] / pre.box.area)  # the small bubble's own film stress
        alpha_b = float(fold_angle(np.arctan2(v[1, -1], v[0, -1])))
        now_index = _index(f.bubble_id, ids)
        film = _film_between(post_eb, now_index[ids[2]], now_index[ids[3]], r.film)
        c = chords[film]
        xw = wrap_points(f, f.pos[f.edges[film, 0]] + 0.5 * c)[0]
        length = arc_geometry(chords[film:film + 1], film_curvatures(f, post_eb[film:film + 1])).length[0]  # this film's arc only
        recs.append(T1Record(
            time=run.time, x=float(xw[0]), y=float(xw[1]), length=float(length),
            alpha=float(fold_angle(np.arctan2(c[1], c[0]))), delta_gamma=float(dgamma),
            alpha_b=alpha_b, sides_before=tuple(int(pre_sides[pre_index[i]]) for i in order),
            sides_after=tuple(int(sides[now_index[i]]) for i in order),
            stress=float(ev.stress_before), group=ev.group, group_size=0, after_t2=ev.after_t2,
            bubble_ids=tuple(order), shear_modulus=float(modulus), **hood))
    for rec in recs:
        rec.group_size = len(recs)
    return recs


def neighbourhood(core, edge_bubbles: np.ndarray, foam: Foam) -> tuple[dict, np.ndarray, np.ndarray]:
    """The bubbles ``core`` (indices) and the ring of their neighbours (bubbles sharing a film with one of
    them, ``core`` left out): the σ12 each set carries (T/sqrt<A>_0, from each bubble's share of the
    shear stress, ``geometry.bubble_shear_shares``) and its area (<A>_0), as ``stress_core``,
    ``stress_ring``, ``area_core``, ``area_ring``; and the core bubbles' own areas and ∫ t t dl over their
    films (``geometry.local_geometry``: at the cost of these bubbles, not of the foam)."""
    core = np.asarray(core, np.int64)
    touch = np.isin(edge_bubbles, core).any(axis=1)
    ring = np.setdiff1d(np.unique(edge_bubbles[touch]), core)
    area, share, own = local_geometry(foam, np.concatenate([core, ring]), edge_bubbles)
    k = len(core)
    a_core, a_ring = float(area[:k].sum()), float(area[k:].sum())
    hood = {"stress_core": float(share[:k].sum()) / a_core,
            "stress_ring": float(share[k:].sum()) / a_ring if len(ring) else float("nan"),
            "area_core": a_core, "area_ring": a_ring}
    return hood, area[:k], own[:k]


def _index(bubble_id: np.ndarray, ids) -> dict:
    """{id: its bubble index, −1 if none} for a few bubble ids (a scan of ``bubble_id`` each)."""
    out = {}
    for i in ids:
        k = np.flatnonzero(bubble_id == i)
        out[i] = int(k[0]) if len(k) else -1
    return out


def _between(pairs: np.ndarray, a: int, b: int) -> np.ndarray:
    """Which films lie between bubbles a and b (``pairs``: the two bubbles of every film, (E, 2), as
    indices or as ids, like a and b)."""
    x, y = pairs[:, 0], pairs[:, 1]
    return ((x == a) & (y == b)) | ((x == b) & (y == a))


def _film_between(edge_bubbles: np.ndarray, a: int, b: int, hint: int) -> int:
    """A film between bubbles (indices) a and b (``hint`` if it is one)."""
    if {int(edge_bubbles[hint, 0]), int(edge_bubbles[hint, 1])} == {a, b}:
        return int(hint)
    return int(np.flatnonzero(_between(edge_bubbles, a, b))[0])
