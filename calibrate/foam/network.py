"""The film network of a periodic 2D dry foam: vertices, films and bubbles on a sheared torus.

Conventions (see docs/physics.md and docs/design.md §3):

* Line tension T = 1; lengths in units of sqrt(<A>) of the foam as built.
* The periodic cell has columns ``a1, a2`` of ``Box.H`` (2×2). The simple shear γ of the box is
  ``U2 = γ x1``: ``H = S(γ) H0`` with ``S = [[1, 0], [γ, 1]]``; for ``H0 = diag(Lx, Ly)`` this gives
  ``a1 = (Lx, γ Lx)``, ``a2 = (0, Ly)``. ``H0`` may itself be sheared (Evolver datafiles shear ``a2``).
* A film ``e`` runs from vertex ``edges[e, 0]`` (tail) to ``edges[e, 1]`` (head); the head seen from
  the tail sits at ``pos[head] + H @ shift[e]`` (``shift`` an integer period offset). Its chord is
  ``c_e = pos[head] + H @ shift[e] - pos[tail]``.
* Bubble ``b`` owns the signed film loop ``loops[ptr[b]:ptr[b+1]]``, counter-clockwise: a value
  ``e >= 0`` is film ``e`` traversed tail→head (the bubble is on the film's left), ``~e`` (i.e. ``-e-1``)
  is film ``e`` traversed head→tail (the bubble is on the film's right).
* ``edge_bubbles[e] = (left, right)``. A film is an exact circular arc whose signed curvature is
  ``(p_left − p_right)/T``: it bulges into the lower-pressure bubble.

The structure is plain numpy arrays, so numba kernels can take it apart; all topology edits go through
``mesofoam.calibrate.foam.topology`` and keep it consistent (``mesofoam.calibrate.foam.invariants.check_invariants``).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np


def shear_matrix(gamma: float) -> np.ndarray:
    """S(γ) for the simple shear U2 = γ x1 (the paper's δγ in the x2 direction)."""
    return np.array([[1.0, 0.0], [gamma, 1.0]])


#: dS/dγ of :func:`shear_matrix`
SHEAR_DERIVATIVE = np.array([[0.0, 0.0], [1.0, 0.0]])


@dataclass
class Box:
    """Periodic cell ``H = S(gamma) @ H0`` (columns are the period vectors a1, a2)."""

    H0: np.ndarray
    gamma: float = 0.0

    @property
    def H(self) -> np.ndarray:
        return shear_matrix(self.gamma) @ self.H0

    @property
    def area(self) -> float:
        """Cell area (shear does not change it)."""
        return float(abs(np.linalg.det(self.H0)))

    def copy(self) -> "Box":
        return Box(self.H0.copy(), float(self.gamma))


@dataclass
class Foam:
    """A periodic 2D dry foam: the film network, the bubbles' target areas and pressures.

    Attributes (V vertices, E films, F bubbles):
        box: the periodic cell.
        pos: (V, 2) vertex positions, any periodic image.
        edges: (E, 2) int64 tail, head vertex of each film.
        shift: (E, 2) int64 period offset of the head as seen from the tail.
        ptr, loops: CSR of each bubble's counter-clockwise signed film loop (see module doc).
        target_area: (F,) the area each bubble must keep, units <A>.
        pressure: (F,) bubble pressures (units T/sqrt<A>), defined up to a constant; mean 0 after a solve.
        bubble_id: (F,) labels carried through T2s and file round trips (e.g. Evolver body numbers).
    """

    box: Box
    pos: np.ndarray
    edges: np.ndarray
    shift: np.ndarray
    ptr: np.ndarray
    loops: np.ndarray
    target_area: np.ndarray
    pressure: np.ndarray
    bubble_id: np.ndarray = field(default=None)

    def __post_init__(self):
        self.pos = np.ascontiguousarray(self.pos, dtype=np.float64)
        self.edges = np.ascontiguousarray(self.edges, dtype=np.int64)
        self.shift = np.ascontiguousarray(self.shift, dtype=np.int64)
        self.ptr = np.ascontiguousarray(self.ptr, dtype=np.int64)
        self.loops = np.ascontiguousarray(self.loops, dtype=np.int64)
        self.target_area = np.ascontiguousarray(self.target_area, dtype=np.float64)
        self.pressure = np.ascontiguousarray(self.pressure, dtype=np.float64)
        if self.bubble_id is None:
            self.bubble_id = np.arange(self.n_bubbles, dtype=np.int64)
        self.bubble_id = np.ascontiguousarray(self.bubble_id, dtype=np.int64)

    # --- sizes -------------------------------------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return self.pos.shape[0]

    @property
    def n_films(self) -> int:
        return self.edges.shape[0]

    @property
    def n_bubbles(self) -> int:
        return self.ptr.shape[0] - 1

    # --- derived topology ----------------------------------------------------------------------
    def sides(self) -> np.ndarray:
        """Number of films of each bubble."""
        return np.diff(self.ptr)

    def loop(self, b: int) -> np.ndarray:
        return self.loops[self.ptr[b]:self.ptr[b + 1]]

    def loop_owner(self) -> np.ndarray:
        """Bubble index of every entry of ``loops``."""
        return np.repeat(np.arange(self.n_bubbles), np.diff(self.ptr))

    def edge_bubbles(self) -> np.ndarray:
        """(E, 2) the bubble on the left and on the right of each film (−1 if none: broken network)."""
        eb = np.full((self.n_films, 2), -1, dtype=np.int64)
        owner = self.loop_owner()
        fwd = self.loops >= 0
        eb[self.loops[fwd], 0] = owner[fwd]
        eb[~self.loops[~fwd], 1] = owner[~fwd]
        return eb

    def vertex_films(self) -> np.ndarray:
        """(V, 3) signed films at each vertex: e if the vertex is the film's tail, ~e if its head.

        Raises ValueError if a vertex does not have exactly three film ends.
        """
        ends = np.concatenate([self.edges[:, 0], self.edges[:, 1]])
        signed = np.concatenate([np.arange(self.n_films), ~np.arange(self.n_films)])
        order = np.argsort(ends, kind="stable")
        counts = np.bincount(ends, minlength=self.n_vertices)
        if np.any(counts != 3):
            bad = np.flatnonzero(counts != 3)
            raise ValueError(f"vertices {bad[:5].tolist()} have {counts[bad[:5]].tolist()} films, not 3")
        return signed[order].reshape(self.n_vertices, 3)

    # --- geometry of chords -------------------------------------------------------------------
    def chords(self, H: np.ndarray | None = None, films: np.ndarray | None = None) -> np.ndarray:
        """(E, 2) chord vector of each film (or of ``films``, indices), tail → head image."""
        H = self.box.H if H is None else H
        edges, shift = (self.edges, self.shift) if films is None else (self.edges[films], self.shift[films])
        return self.pos[edges[:, 1]] + shift @ H.T - self.pos[edges[:, 0]]

    def copy(self) -> "Foam":
        return replace(
            self,
            box=self.box.copy(),
            pos=self.pos.copy(),
            edges=self.edges.copy(),
            shift=self.shift.copy(),
            ptr=self.ptr.copy(),
            loops=self.loops.copy(),
            target_area=self.target_area.copy(),
            pressure=self.pressure.copy(),
            bubble_id=self.bubble_id.copy(),
        )


def signed_chords(foam: Foam, chords: np.ndarray | None = None) -> np.ndarray:
    """Chord of every loop entry in the direction the bubble walks it: (len(loops), 2)."""
    c = foam.chords() if chords is None else chords
    s = foam.loops
    e = np.where(s >= 0, s, ~s)
    return np.where((s >= 0)[:, None], c[e], -c[e])


def polygon_areas(foam: Foam, chords: np.ndarray | None = None) -> np.ndarray:
    """Signed area of each bubble's chord polygon (shoelace on the unwrapped loop)."""
    if not foam.n_bubbles:
        return np.zeros(0)
    return shoelace(signed_chords(foam, chords), foam.ptr[:-1], np.diff(foam.ptr))


def shoelace(sc: np.ndarray, first: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Signed areas of closed loops walked by the chords ``sc`` (stacked loops: loop k is ``n[k]`` chords from
    ``first[k]``, in order), each unwrapped from its first vertex."""
    cs = np.cumsum(sc, axis=0)
    xk = cs - sc - np.repeat(cs[first] - sc[first], n, axis=0)  # positions from each loop's first vertex
    cross = xk[:, 0] * sc[:, 1] - xk[:, 1] * sc[:, 0]
    return 0.5 * np.add.reduceat(cross, first)
