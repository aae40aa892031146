"""Topological changes of the film network: T1 (neighbour swap) and T2 (a small bubble vanishes).

Every function edits a :class:`~mesofoam.calibrate.foam.network.Foam` in place and keeps it a valid network
(three films per vertex, V − E + F = 0, closed loops, total target area = cell area). Film and vertex
indices may be renumbered by a T2; a T1 keeps every index (the swapped film keeps its number).

T1 on film e = (a → b), with L on its left and R on its right, P the third bubble at a and Q the
third bubble at b: afterwards L and R no longer touch, P and Q do. The new film keeps e's midpoint,
is perpendicular to it, has length ``new_length`` and runs from a (on L's side) to b (on R's side), so Q
is on its left and P on its right. The film at a that borders R moves to b, the film at b that
borders L moves to a.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .network import Foam


class TopologyError(ValueError):
    """A requested topological change that the local network does not allow."""


def rebase_vertex(foam: Foam, v: int, m: np.ndarray) -> None:
    """Store vertex v at its periodic image shifted by H m, keeping every chord unchanged."""
    m = np.asarray(m, dtype=np.int64)
    if not m.any():
        return
    foam.pos[v] = foam.pos[v] + foam.box.H @ m
    foam.shift[foam.edges[:, 0] == v] += m
    foam.shift[foam.edges[:, 1] == v] -= m


def _films_at(foam: Foam, v: int) -> np.ndarray:
    return np.flatnonzero((foam.edges[:, 0] == v) | (foam.edges[:, 1] == v))


def _loop_positions(foam: Foam, b: int, films) -> list[int]:
    """Positions (absolute, in ``loops``) of the entries of bubble b that are the given films."""
    seg = foam.loops[foam.ptr[b]:foam.ptr[b + 1]]
    e = np.where(seg >= 0, seg, ~seg)
    out = []
    for f in films:
        hit = np.flatnonzero(e == f)
        if len(hit) != 1:
            raise TopologyError(f"film {f} appears {len(hit)} times in bubble {b}")
        out.append(int(foam.ptr[b] + hit[0]))
    return out


def _delete_entries(foam: Foam, positions) -> None:
    positions = np.sort(np.asarray(positions, dtype=np.int64))
    owner = foam.loop_owner()[positions]
    foam.loops = np.delete(foam.loops, positions)
    foam.ptr = foam.ptr - np.concatenate([[0], np.cumsum(np.bincount(owner, minlength=foam.n_bubbles))])


@dataclass
class T1Result:
    """The bubbles of a T1: L, R lose the film between them, P, Q gain one."""

    film: int
    L: int
    R: int
    P: int
    Q: int


def _neighbours_in_loop(foam: Foam, entry: int):
    """(bubble, position, previous entry, next entry) of the loop entry equal to ``entry``."""
    pos = np.flatnonzero(foam.loops == entry)
    if len(pos) != 1:
        raise TopologyError(f"loop entry {entry} appears {len(pos)} times")
    i = int(pos[0])
    b = int(np.searchsorted(foam.ptr, i, side="right") - 1)
    start, end = foam.ptr[b], foam.ptr[b + 1]
    prev = foam.loops[start + (i - start - 1) % (end - start)]
    nxt = foam.loops[start + (i - start + 1) % (end - start)]
    return b, i, int(prev), int(nxt)


def t1_bubbles(foam: Foam, e: int, eb: np.ndarray | None = None):
    """(L, R, P, Q, f_PR, f_LP, g_QL, g_RQ) as signed loop entries for a T1 on film e.

    Read from the loops, so it also holds in small periodic foams where a bubble meets itself:
    in L's loop ``f_LP, e, g_QL`` are consecutive, in R's loop ``g_RQ, ~e, f_PR``; P owns the reverse of
    ``f_PR`` and Q the reverse of ``g_QL``. Raises TopologyError where a T1 makes no sense.
    """
    a, b = foam.edges[e]
    if a == b:
        raise TopologyError(f"film {e} is a loop")
    L, _, f_LP, g_QL = _neighbours_in_loop(foam, e)
    R, _, g_RQ, f_PR = _neighbours_in_loop(foam, ~e)
    P = _neighbours_in_loop(foam, ~f_PR)[0]
    Q = _neighbours_in_loop(foam, ~g_QL)[0]
    films = {x if x >= 0 else ~x for x in (f_PR, f_LP, g_QL, g_RQ)}
    if len(films) != 4 or e in films:
        raise TopologyError(f"film {e}: its four neighbouring films are not distinct")
    if L == R or P == Q:
        raise TopologyError(f"film {e}: a T1 would make a bubble its own neighbour")
    return L, R, P, Q, f_PR, f_LP, g_QL, g_RQ


def t1(foam: Foam, e: int, new_length: float) -> T1Result:
    """Swap the neighbours across film e (see the module docstring). Pressures are kept."""
    L, R, P, Q, f_PR, f_LP, g_QL, g_RQ = t1_bubbles(foam, e)
    sides = foam.sides()
    if sides[L] <= 3 or sides[R] <= 3:
        raise TopologyError(f"film {e}: a T1 would leave a bubble with fewer than 3 sides (use a T2)")
    a, b = (int(x) for x in foam.edges[e])
    rebase_vertex(foam, b, foam.shift[e])  # b now in a's frame: film e has zero shift
    c = foam.pos[b] - foam.pos[a]
    Lc = np.hypot(*c)
    u = c / Lc if Lc > 0 else np.array([1.0, 0.0])
    n = np.array([-u[1], u[0]])  # towards L
    mid = foam.pos[a] + 0.5 * c
    foam.pos[a] = mid + 0.5 * new_length * n
    foam.pos[b] = mid - 0.5 * new_length * n
    # loops: P walks ~f_PR then ~f_LP through a → insert ~e (b → a) between; Q walks ~g_QL, ~g_RQ
    # through b → insert e (a → b) between; L and R lose e.
    _delete_entries(foam, [int(np.flatnonzero(foam.loops == e)[0]), int(np.flatnonzero(foam.loops == ~e)[0])])
    _insert_after(foam, ~f_PR, ~e)
    _insert_after(foam, ~g_QL, e)
    # endpoints: f_PR moves from a to b, g_QL from b to a (a, b share one frame, shifts kept)
    for f, old, new in ((f_PR, a, b), (g_QL, b, a)):
        f = f if f >= 0 else ~f
        end = 0 if foam.edges[f, 0] == old else 1
        foam.edges[f, end] = new
    foam.edges[e] = (a, b)
    foam.shift[e] = 0
    return T1Result(int(e), L, R, P, Q)


def _insert_after(foam: Foam, entry: int, value: int) -> None:
    """Insert loop entry ``value`` right after the (unique) loop entry ``entry``."""
    b, i, _, _ = _neighbours_in_loop(foam, entry)
    foam.loops = np.insert(foam.loops, i + 1, value)
    foam.ptr = foam.ptr.copy()
    foam.ptr[b + 1:] += 1


def _compact(foam: Foam, dead_v, dead_f, dead_b) -> None:
    """Remove vertices, films and bubbles, renumbering the rest (no references to them may remain)."""
    keep_v = np.ones(foam.n_vertices, bool)
    keep_v[list(dead_v)] = False
    keep_f = np.ones(foam.n_films, bool)
    keep_f[list(dead_f)] = False
    keep_b = np.ones(foam.n_bubbles, bool)
    keep_b[list(dead_b)] = False
    vmap = -np.ones(foam.n_vertices, np.int64)
    vmap[keep_v] = np.arange(keep_v.sum())
    fmap = -np.ones(foam.n_films, np.int64)
    fmap[keep_f] = np.arange(keep_f.sum())
    owner = foam.loop_owner()
    keep_entry = keep_b[owner]
    loops = foam.loops[keep_entry]
    e = np.where(loops >= 0, loops, ~loops)
    if np.any(fmap[e] < 0):
        raise TopologyError("a removed film is still in a bubble loop")
    loops = np.where(loops >= 0, fmap[e], ~fmap[e])
    counts = np.diff(foam.ptr)[keep_b]
    edges = foam.edges[keep_f]
    if np.any(vmap[edges] < 0):
        raise TopologyError("a removed vertex is still the end of a film")
    foam.pos = foam.pos[keep_v]
    foam.edges = vmap[edges]
    foam.shift = foam.shift[keep_f]
    foam.loops = loops
    foam.ptr = np.concatenate([[0], np.cumsum(counts)])
    foam.target_area = foam.target_area[keep_b]
    foam.pressure = foam.pressure[keep_b]
    foam.bubble_id = foam.bubble_id[keep_b]


def _give_area(foam: Foam, b: int, neighbours) -> None:
    """Share the remaining target area of a vanishing bubble equally among its neighbours."""
    nb = np.unique(np.asarray(neighbours))
    foam.target_area[nb] += foam.target_area[b] / len(nb)
    foam.target_area[b] = 0.0


def t2(foam: Foam, b: int, removed: list | None = None) -> list[int]:
    """Remove bubble b (3 or 2 sides): its vertices merge into one. Returns its former neighbours'
    bubble ids (``bubble_id`` labels, stable under renumbering); ``removed``, if given, is extended with the
    indices (before the T2) of the vertices removed (the others, and the bubbles, keep their order)."""
    n = foam.ptr[b + 1] - foam.ptr[b]
    eb = foam.edge_bubbles()
    loop = foam.loop(b).copy()
    films = np.where(loop >= 0, loop, ~loop)
    neigh = [int(eb[f, 1] if eb[f, 0] == b else eb[f, 0]) for f in films]
    if len(set(neigh)) != n or b in neigh:
        raise TopologyError(f"bubble {b}: its neighbours are not distinct")
    if n in (2, 3):
        # a triangle's neighbours lose one side each, a lens's two neighbours lose two each; none may
        # drop below two (with distinct neighbours this cannot happen, but say so rather than corrupt)
        lost = 1 if n == 3 else 2
        left = foam.sides()[neigh] - lost
        if np.any(left < 2):
            k = neigh[int(np.argmin(left))]
            raise TopologyError(f"bubble {b}: a T2 would leave its neighbour {k} with {int(left.min())} side(s)")
    labels = [int(foam.bubble_id[k]) for k in neigh]
    _give_area(foam, b, neigh)
    if n == 3:
        dead = _t2_triangle(foam, b, loop, films, neigh)
    elif n == 2:
        dead = _t2_lens(foam, b, loop, films, neigh)
    else:
        raise TopologyError(f"bubble {b} has {n} sides; a T2 needs 2 or 3")
    if removed is not None:
        removed.extend(int(v) for v in dead)
    return labels


def _walk_vertices(foam: Foam, loop):
    """Start vertex of each entry of a loop, and each unwrapped relative to the first (period offsets)."""
    verts, offs = [], []
    off = np.zeros(2, np.int64)
    for s in loop:
        e = s if s >= 0 else ~s
        t, h = foam.edges[e]
        if s >= 0:
            verts.append(int(t))
            offs.append(off.copy())
            off = off + foam.shift[e]
        else:
            verts.append(int(h))
            offs.append(off.copy())
            off = off - foam.shift[e]
    return verts, offs


def _t2_triangle(foam: Foam, b, loop, films, neigh):
    verts, offs = _walk_vertices(foam, loop)
    for v, m in zip(verts[1:], offs[1:]):
        rebase_vertex(foam, v, m)  # all three in the frame of verts[0]
    keep = verts[0]
    foam.pos[keep] = foam.pos[verts].mean(axis=0)
    # remove the triangle's films from the neighbours' loops
    dead_entries = []
    for f, nb in zip(films, neigh):
        dead_entries += _loop_positions(foam, nb, [f])
    # the outer film at each vertex now ends at `keep`
    for v in verts:
        for f in _films_at(foam, v):
            if f in films:
                continue
            end = 0 if foam.edges[f, 0] == v else 1
            foam.edges[f, end] = keep
    _delete_entries(foam, dead_entries)
    _compact(foam, verts[1:], films, [b])
    return verts[1:]


def _t2_lens(foam: Foam, b, loop, films, neigh):
    verts, offs = _walk_vertices(foam, loop)
    v1, v2 = verts
    rebase_vertex(foam, v2, offs[1])
    o1 = [f for f in _films_at(foam, v1) if f not in films]
    o2 = [f for f in _films_at(foam, v2) if f not in films]
    if len(o1) != 1 or len(o2) != 1 or o1[0] == o2[0]:
        raise TopologyError(f"bubble {b}: a lens whose outer films are not distinct")
    o1, o2 = o1[0], o2[0]
    # orient o1 to end at v1 and o2 to start at v2, then join o1 + o2 into o1 (u1 -> u2)
    if foam.edges[o1, 1] != v1:
        _reverse_film(foam, o1)
    if foam.edges[o2, 0] != v2:
        _reverse_film(foam, o2)
    u2 = foam.edges[o2, 1]
    # chord of o1 + lens + o2: v1 and v2 share a frame, so the join's shift is the sum of shifts
    foam.shift[o1] = foam.shift[o1] + foam.shift[o2]
    foam.edges[o1, 1] = u2
    dead_entries = []
    for f, nb in zip(films, neigh):
        dead_entries += _loop_positions(foam, nb, [f])
        dead_entries += _loop_positions(foam, nb, [o2])
    _delete_entries(foam, dead_entries)
    _compact(foam, [v1, v2], list(films) + [o2], [b])
    return [v1, v2]


def _reverse_film(foam: Foam, e: int) -> None:
    """Flip a film's direction (tail ↔ head), updating the loops that use it."""
    foam.edges[e] = foam.edges[e][::-1].copy()
    foam.shift[e] = -foam.shift[e]
    hit = (foam.loops == e) | (foam.loops == ~e)
    foam.loops = np.where(hit, ~foam.loops, foam.loops)
