"""Builders for coarsening tests: small relaxed foams with triangles, lenses, tiny bubbles."""
import numpy as np
from calibrate.foam.generate import voronoi_foam
from calibrate.foam.network import Foam
from calibrate.foam.relax import relax
from calibrate.foam.topology import t1, t1_bubbles


def relaxed(n: int, seed: int, areas: str = "voronoi") -> Foam:
    f = voronoi_foam(n, seed, areas=areas)
    relax(f, tol=1e-11)
    return f


def neighbours(f: Foam, b: int) -> list[int]:
    eb = f.edge_bubbles()
    loop = f.loop(b)
    films = np.where(loop >= 0, loop, ~loop)
    return [int(eb[k, 1] if eb[k, 0] == b else eb[k, 0]) for k in films]


def films_of(f: Foam, b: int) -> np.ndarray:
    loop = f.loop(b)
    return np.where(loop >= 0, loop, ~loop)


def reduce_sides(f: Foam, b: int, avoid=()) -> bool:
    """T1 one film of bubble b (shortest first, not touching ``avoid``) so that b loses a side, then
    relax; keeps the result (True) only if b lost exactly one side and ``avoid`` kept theirs."""
    n0 = f.sides()
    eb = f.edge_bubbles()
    films = films_of(f, b)
    L = np.hypot(*f.chords()[films].T)
    for e in films[np.argsort(L)]:
        g = f.copy()
        try:
            Lb, Rb, P, Q, *_ = t1_bubbles(g, int(e))
            if set(avoid) & {Lb, Rb, P, Q}:
                continue
            t1(g, int(e), 0.1)
            relax(g, tol=1e-11, lc=0.02)
        except Exception:
            continue
        s = g.sides()
        if g.n_bubbles == f.n_bubbles and s[b] == n0[b] - 1 and all(s[k] == n0[k] for k in avoid):
            f.__dict__.update(g.__dict__)
            return True
    return False


def shrink_to(f: Foam, b: int, sides: int, factor: float = 0.8, max_rounds: int = 60) -> bool:
    """Shrink bubble b's target area (the rest of the foam takes up the difference in proportion)
    and relax with T1s, until b has at most ``sides`` sides. True on success (f edited in place)."""
    bid = f.bubble_id[b]
    for _ in range(max_rounds):
        b = int(np.flatnonzero(f.bubble_id == bid)[0])
        if f.sides()[b] <= sides:
            return True
        a = f.target_area[b]
        rest = np.ones(f.n_bubbles, bool)
        rest[b] = False
        f.target_area[rest] *= 1 + a * (1 - factor) / f.target_area[rest].sum()
        f.target_area[b] = a * factor
        relax(f, tol=1e-11, lc=0.05)
    return False


def make_triangle(f: Foam, avoid=()) -> int:
    """Turn a 4-sided bubble (not in ``avoid``) into a triangle by shrinking it; returns its index."""
    for b in np.flatnonzero(f.sides() == 4):
        if int(b) in avoid:
            continue
        g = f.copy()
        if shrink_to(g, int(b), 3) and g.sides()[b] == 3:
            f.__dict__.update(g.__dict__)
            return int(b)
    raise RuntimeError("no 4-sided bubble could be made 3-sided")


def _insert_before(f: Foam, entry: int, value: int) -> None:
    i = int(np.flatnonzero(f.loops == entry)[0])
    b = int(np.searchsorted(f.ptr, i, side="right") - 1)
    f.loops = np.insert(f.loops, i, value)
    f.ptr = f.ptr.copy()
    f.ptr[b + 1:] += 1


def _add_bubble(f: Foam, loop, area, pressure, donors) -> None:
    f.loops = np.concatenate([f.loops, np.asarray(loop, np.int64)])
    f.ptr = np.append(f.ptr, f.ptr[-1] + len(loop))
    donors = np.unique(donors)
    f.target_area[donors] -= area / len(donors)
    f.target_area = np.append(f.target_area, area)
    f.pressure = np.append(f.pressure, pressure)
    f.bubble_id = np.append(f.bubble_id, f.bubble_id.max() + 1)


def insert_triangle(f: Foam, v: int, side: float) -> int:
    """Blow vertex v up into a small 3-sided bubble of film chords ``side`` (the inverse of a T2).

    Its target area is that of the equilibrium curved triangle, 0.705 side², taken from its three
    neighbours. Returns the new bubble's index; the foam needs a relax.
    """
    vf = f.vertex_films()[v]
    c = f.chords()
    films = np.where(vf >= 0, vf, ~vf)
    d = np.where((vf >= 0)[:, None], c[films], -c[films])  # directions leaving v
    order = np.argsort(np.arctan2(d[:, 1], d[:, 0]))
    vf, films, d = vf[order], films[order], d[order]
    eb = f.edge_bubbles()
    V, E = f.n_vertices, f.n_films
    r = side / np.sqrt(3.0)
    w = f.pos[v] + r * d / np.linalg.norm(d, axis=1)[:, None]
    f.pos = np.vstack([f.pos, w])
    W = [V, V + 1, V + 2]
    for i in range(3):  # film i now ends at w_i (same frame as v: shifts unchanged)
        end = 0 if vf[i] >= 0 else 1
        f.edges[films[i], end] = W[i]
    tri = [[W[i], W[(i + 1) % 3]] for i in range(3)]
    f.edges = np.vstack([f.edges, tri])
    f.shift = np.vstack([f.shift, np.zeros((3, 2), np.int64)])
    nb = []
    for i in range(3):  # bubble in the wedge from d_i to d_{i+1} walks ~t_i before leaving along film i
        leave = int(vf[i])
        owner = eb[films[i], 0] if vf[i] >= 0 else eb[films[i], 1]
        nb.append(int(owner))
        _insert_before(f, leave, ~(E + i))
    # relabel the remaining end of v: v is now unused; move w_0 into v's slot to keep V - E + F = 0
    f.pressure = f.pressure.copy()
    p = f.pressure[nb].mean() + 1.0 / side
    _add_bubble(f, [E, E + 1, E + 2], 0.705 * side**2, p, nb)
    _drop_vertex(f, v)
    return f.n_bubbles - 1


def _drop_vertex(f: Foam, v: int) -> None:
    """Remove an unused vertex (moving the last one into its slot)."""
    last = f.n_vertices - 1
    assert not np.any(f.edges == v)
    if v != last:
        f.pos[v] = f.pos[last]
        f.edges[f.edges == last] = v
    f.pos = f.pos[:-1]


def insert_lens(f: Foam, e: int, frac: float = 1 / 3) -> int:
    """Put a 2-sided bubble in the middle of film e (the inverse of a lens T2); returns its index.

    The film is cut into a → v1, v1 ⇉ v2 (two arcs, the lens between them), v2 → b; the lens's chord is
    ``frac`` of the film's and its target area is that of the equilibrium lens, 0.409 chord².
    """
    a, b = (int(x) for x in f.edges[e])
    X, Y = (int(k) for k in f.edge_bubbles()[e])
    c = f.chords()[e]
    V, E = f.n_vertices, f.n_films
    p1 = f.pos[a] + (0.5 - frac / 2) * c
    p2 = f.pos[a] + (0.5 + frac / 2) * c
    f.pos = np.vstack([f.pos, p1, p2])
    v1, v2 = V, V + 1
    up, dn, o2 = E, E + 1, E + 2
    shift_e = f.shift[e].copy()
    f.edges[e] = (a, v1)
    f.shift[e] = 0
    f.edges = np.vstack([f.edges, [[v1, v2], [v1, v2], [v2, b]]])
    f.shift = np.vstack([f.shift, [0, 0], [0, 0], shift_e])
    # X (left of e) walks e, up, o2; Y (right) walks ~o2, ~dn, ~e
    i = int(np.flatnonzero(f.loops == e)[0])
    bx = int(np.searchsorted(f.ptr, i, side="right") - 1)
    f.loops = np.insert(f.loops, i + 1, [up, o2])
    f.ptr = f.ptr.copy()
    f.ptr[bx + 1:] += 2
    for val in (~o2, ~dn):
        _insert_before(f, ~e, val)
    chord = frac * np.linalg.norm(c)
    p = 0.5 * (f.pressure[X] + f.pressure[Y]) + np.sqrt(3.0) / chord
    f.pressure = f.pressure.copy()
    _add_bubble(f, [dn, ~up], 0.409 * chord**2, p, [X, Y])
    return f.n_bubbles - 1
