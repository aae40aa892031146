"""Shared test factories (HOOMD-style fixtures): small relaxed foams with triangles, lenses and tiny
bubbles (``foams``), and synthetic creep runs with known parameters shaped like
``mesofoam.calibrate.creep.creep_dataset`` (``synth``)."""
import types

import mesofoam  # noqa: F401  (first: it sets one BLAS thread before numpy loads, as in every run)
import numpy as np
import pytest
import xarray as xr

from mesofoam.calibrate.foam.generate import voronoi_foam
from mesofoam.calibrate.foam.network import Foam
from mesofoam.calibrate.foam.relax import relax
from mesofoam.calibrate.foam.topology import t1, t1_bubbles

# ------------------------------------------------------------------------------------- foam builders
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


def polydisperse(n, ratio, seed):
    """Relaxed foam with log-uniform target areas spanning ``ratio`` (reached by area continuation)."""
    f = relaxed(n, seed)
    rng = np.random.default_rng(seed)
    target = np.exp(rng.uniform(0, np.log(ratio), n))
    target[np.argmin(target)], target[np.argmax(target)] = 1.0, ratio  # the full ratio exactly
    target *= f.box.area / target.sum()
    start = f.target_area.copy()
    for s in np.linspace(0, 1, 21)[1:]:
        A = start ** (1 - s) * target**s
        f.target_area = A * f.box.area / A.sum()
        relax(f, tol=1e-11)
    return f


# ------------------------------------------------------------------------------ synthetic creep runs
# Per sample s a foam-to-foam spread of the dipole slope, k_s = k (1 + spread ε_s), so T1s of one sample
# are correlated (the reason the fits bootstrap over samples). T1 times: a Poisson process of rate per
# area R0 (1 + t/τ)^−β on a cell of area ``n0``; λ gamma-distributed; α from one of the two α laws;
# δγ = k_s λ sin 2α + noise; α_B = α + noise (folded); the small bubble 4 → 3 with probability f43.
TRUE = dict(k=0.004, chi=2.0, R0=0.02, tau=5.0, beta=1.5, lam=0.3, G=0.41, f43=0.85)


def alpha_law(rng, n, law, chi, sigma):
    if law == "halves":
        plus = rng.random(n) < 0.5 * (1 + chi * sigma)
        mag = rng.random(n) * np.pi / 2
        return np.where(plus, mag, -mag)
    a0 = rng.random(n) * np.pi / 2
    keep = rng.random(n) < 0.5 * (1 + (np.pi * chi / 2) * sigma * np.sin(2 * a0))
    return np.where(keep, a0, a0 - np.pi / 2)


def fold(a):
    return np.pi / 2 - np.mod(np.pi / 2 - a, np.pi)


def creep_run(rng, sigma, *, law="halves", n0=100, duration=40.0, k=TRUE["k"], chi=TRUE["chi"], R0=TRUE["R0"],
              tau=TRUE["tau"], beta=TRUE["beta"], lam=TRUE["lam"], G=TRUE["G"], f43=TRUE["f43"], noise=2e-4,
              corrupt=0.1, ab_noise=0.05, g_decay=0.0, coupling=0.0, sigma_y=0.24, softening=0.0):
    """One synthetic creep Dataset at imposed stress ``sigma`` with slope ``k`` (already per sample).

    ``g_decay`` > 0: the foam's modulus falls as G(t) = G (1 + g_decay t)^(−1/2) (bubbles growing as t)
    and each step is δγ = k (G / G(t)) λ sin 2α (the dipole strength fixed, the modulus softer).
    ``coupling`` β: λ scaled by 1 + β σ sin 2α / σ_y (longer films in the favoured orientation);
    ``softening``: every step gains σ · softening (the elastic strain of a softening event, no dipole)."""
    area = float(n0)
    big = area * R0 * tau * ((1 + duration / tau) ** (1 - beta) - 1) / (1 - beta)
    n = rng.poisson(big)
    u = np.sort(rng.random(n)) * big
    t = tau * ((1 + u * (1 - beta) / (area * R0 * tau)) ** (1 / (1 - beta)) - 1)
    lamv = rng.gamma(3.0, lam / 3.0, n)
    alpha = alpha_law(rng, n, law, chi, sigma)
    lamv = lamv * (1 + coupling * sigma * np.sin(2 * alpha) / sigma_y)
    Gt = G * (1 + g_decay * t) ** -0.5
    dg = k * (G / Gt) * lamv * np.sin(2 * alpha) + sigma * softening + noise * rng.standard_normal(n)
    bad = rng.random(n) < corrupt  # T1s after a T2: their δγ is the event's, not theirs
    dg[bad] *= 3.0
    ab = fold(alpha + ab_noise * rng.standard_normal(n))
    sb = np.full((n, 4), 5, np.int32)
    sb[:, 0] = np.where(rng.random(n) < f43, 4, 5)
    sa = sb + np.array([-1, -1, 1, 1], np.int32)
    time = np.concatenate([[0.0], t, [duration]])
    strain = np.concatenate([[0.0], np.cumsum(dg), [dg.sum()]])
    bubbles = np.round(np.linspace(n0, n0 // 2, len(time))).astype(np.int32)

    def v(dim, x, units):
        return (dim, x, {"units": units, "long_name": "synthetic"})

    return xr.Dataset({
        "time": v("step", time, "1/(kappa T)"), "strain": v("step", strain, "1"),
        "bubbles": v("step", bubbles, "1"), "mean_area": v("step", area / bubbles, "<A>_0"),
        "stress": v("step", np.full(len(time), sigma), "T/sqrt(<A>_0)"),
        "t1_time": v("t1", t, "1/(kappa T)"), "t1_x": v("t1", rng.random(n) * 10, "sqrt(<A>_0)"),
        "t1_y": v("t1", rng.random(n) * 10, "sqrt(<A>_0)"), "lambda": v("t1", lamv, "sqrt(<A>_0)"),
        "alpha": v("t1", alpha, "rad"), "delta_gamma": v("t1", dg, "1"), "alpha_b": v("t1", ab, "rad"),
        "sides_before": (("t1", "t1_bubble"), sb, {"units": "1"}),
        "sides_after": (("t1", "t1_bubble"), sa, {"units": "1"}),
        "t1_stress": v("t1", np.full(n, sigma), "T/sqrt(<A>_0)"),
        "t1_group": v("t1", np.arange(n, dtype=np.int32), "1"),
        "t1_group_size": v("t1", np.ones(n, np.int32), "1"),
        "t1_after_t2": v("t1", bad.astype(np.int8), "1"),
        "t1_shear_modulus": v("t1", Gt, "T/sqrt(<A>_0)"),
        "imposed_stress": ((), float(sigma), {"units": "T/sqrt(<A>_0)"}),
        "shear_modulus": ((), float(G), {"units": "T/sqrt(<A>_0)"}),
    }, coords={"t1_bubble": ("t1_bubble", ["small", "other", "gain_a", "gain_b"])})


def ensemble(seed, samples=8, stresses=(-0.1, 0.0, 0.1), law="halves", spread=0.1, sigma_y=0.24, **kw):
    """Creep Datasets of ``samples`` foams × ``stresses``, and the per-sample G, σ_y: pool_runs arguments."""
    kw.setdefault("sigma_y", sigma_y)
    rng = np.random.default_rng(seed)
    k = kw.pop("k", TRUE["k"])
    G = kw.pop("G", TRUE["G"])
    dss, smp, frac = [], [], []
    Gs = G * (1 + 0.01 * rng.standard_normal(samples))
    for s in range(samples):
        ks = k * (1 + spread * rng.standard_normal())
        for sig in stresses:
            dss.append(creep_run(rng, sig, law=law, k=ks, G=Gs[s], **kw))
            smp.append(s)
            frac.append(sig / sigma_y)
    sy = sigma_y * (1 + 0.02 * rng.standard_normal(samples))
    return dss, smp, frac, Gs, sy, np.full(samples, 0.005)


@pytest.fixture(scope="session")
def foams():
    """Foam builders: relaxed(n, seed), neighbours, films_of, reduce_sides, shrink_to, make_triangle,
    insert_triangle, insert_lens, polydisperse."""
    return types.SimpleNamespace(relaxed=relaxed, neighbours=neighbours, films_of=films_of,
                                 reduce_sides=reduce_sides, shrink_to=shrink_to, make_triangle=make_triangle,
                                 insert_triangle=insert_triangle, insert_lens=insert_lens,
                                 polydisperse=polydisperse)


@pytest.fixture(scope="session")
def synth():
    """Synthetic creep runs with known parameters: TRUE, alpha_law, fold, creep_run, ensemble."""
    return types.SimpleNamespace(TRUE=TRUE, alpha_law=alpha_law, fold=fold, creep_run=creep_run, ensemble=ensemble)
