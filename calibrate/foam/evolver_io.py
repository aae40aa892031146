"""Surface Evolver interop: the 2D ``STRING`` / ``TORUS_FILLED`` datafile subset and Evolver dumps.

Evolver conventions, as checked against the reference foams in ``tests/data/evolver``:

* ``PERIODS`` lists the period vectors as rows: the first row is a1, the second a2 (``H`` has them
  as columns). Entries are expressions of the ``parameter``s (e.g. ``shear 10``).
* An edge ``id tail head w1 w2`` with wrap signs ``*`` (0), ``+`` (+1), ``-`` (−1): the head seen from
  the tail is at ``head + w1 a1 + w2 a2``, i.e. ``Foam.shift = (w1, w2)``. (With the opposite sign the
  faces' chord polygons would not tile the cell; they do, and match the bodies' VOLUMEs.)
* Faces are signed edge loops, consistently oriented (every edge once ``+``, once ``-``); the
  reference files list them counter-clockwise, but either orientation is accepted and normalised to
  counter-clockwise (positive chord-polygon area; with dump midpoints, the polygon through them).
* A body's ``lagrange_multiplier`` is its pressure with the physical sign (small bubbles positive):
  a film bulges into the lower-pressure bubble with curvature Δp / T, as in ``network``.
* Dumps (``QUADRATIC``) give every edge a midpoint vertex (``/*midpt*/ k``, the third number of the
  edge line); midpoints are not network vertices and are dropped (kept in ``EvolverFoam.midpoint``).

Bubble order is body order; ``Foam.bubble_id`` holds the Evolver body numbers. Every error on a bad
file is a one-line :class:`mesofoam.core.errors.InputError` naming the file, the line, the problem and what
is expected.
"""
from __future__ import annotations

import ast
import math
import operator
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...core.errors import InputError
from ...core.io import write_text

from .geometry import foam_arcs
from .network import Box, Foam, polygon_areas

#: relative tolerance on sum(body VOLUMEs) and sum(face areas) against the cell area
AREA_RTOL = 1e-8

_WRAP = {"*": 0, "+": 1, "-": -1}
_SECTION_OF = {"vertex": "VERTICES", "edge": "EDGES", "face": "FACES", "body": "BODIES"}
_SECTIONS = {"vertices": "vertices", "edges": "edges", "faces": "faces", "facets": "faces", "bodies": "bodies"}
# header keywords that do not change the 2D foam model (display, counters, solver state)
_IGNORED = {
    "quadratic", "linear", "scale", "total_time", "integral_order", "integral_order_1d",
    "integral_order_2d", "vertices_predicted", "edges_predicted", "facets_predicted",
    "facetedges_predicted", "bodies_predicted", "quantities_predicted", "method_instances_predicted",
    "slice_coeff", "clip_coeff", "view_matrix", "conj_grad", "keep_macros", "suppress_warning",
    "circular_arc_draw", "autochop", "autopop", "hessian_special_normal", "scale_limit",
}
# attributes whose presence changes the physics this reader assumes (free films of tension 1)
_REFUSED_ATTRS = {"fixed", "constraint", "constraints", "boundary", "bare", "pressure"}


@dataclass
class EvolverFoam:
    """A foam read from an Evolver file and what the file adds to it.

    Attributes:
        foam: the network (pressures from ``lagrange_multiplier``, else 0).
        vertex_id: (V,) Evolver vertex number of each network vertex.
        film_id: (E,) Evolver edge number of each film.
        face_id: (F,) Evolver facet number of each bubble (bubble_id holds the body numbers).
        midpoint: (E, 2) midpoint of each film relative to its tail (the image nearest the chord's
            middle), or None if the file has no midpoints.
        parameters: the file's ``parameter`` values.
        arcs: True if the file declares the circular-arc length and area methods.
    """

    foam: Foam
    vertex_id: np.ndarray
    film_id: np.ndarray
    face_id: np.ndarray
    midpoint: np.ndarray | None
    parameters: dict = field(default_factory=dict)
    arcs: bool = False


def read_datafile(path: str | os.PathLike) -> Foam:
    """Read a 2D ``STRING`` / ``TORUS_FILLED`` Evolver datafile into a :class:`Foam`."""
    return read_evolver(path).foam


def read_dump(path: str | os.PathLike) -> Foam:
    """Read an Evolver dump (midpoints dropped, pressures from ``lagrange_multiplier``)."""
    return read_evolver(path).foam


def read_evolver(path: str | os.PathLike) -> EvolverFoam:
    """Read an Evolver datafile or dump (the same grammar) with its ids, midpoints and parameters."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InputError(f"no such file: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {path} as an Evolver text file: {exc}") from None
    return _Parser(path, text).parse()


# ---------------------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------------------
def _logical_lines(path: Path, text: str) -> list[tuple[int, list[str]]]:
    """Strip ``/* */`` and ``//`` comments, join ``\\`` continuations; (line number, tokens) per line."""

    def blank(m: re.Match) -> str:
        return "\n" * m.group(0).count("\n") + " "

    text = re.sub(r"/\*.*?\*/", blank, text, flags=re.S)
    if "/*" in text:
        line = text[: text.index("/*")].count("\n") + 1
        raise InputError(f"{path}:{line}: unterminated /* comment; expected a closing */ (truncated file?)")
    out: list[tuple[int, list[str]]] = []
    pending: list[str] = []
    start = 0
    for k, raw in enumerate(text.split("\n"), start=1):
        raw = raw.split("//", 1)[0]
        cont = raw.rstrip().endswith("\\")
        toks = raw.rstrip().rstrip("\\").split()
        if not pending:
            start = k
        pending += toks
        if not cont and pending:
            out.append((start, pending))
            pending = []
    if pending:
        out.append((start, pending))
    return out


_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
           ast.Pow: operator.pow}
_FUNCS = {"sqrt": math.sqrt, "sin": math.sin, "cos": math.cos, "tan": math.tan, "exp": math.exp,
          "log": math.log, "abs": abs}


def _evaluate(expr: str, params: dict) -> float:
    """Value of an arithmetic expression of numbers, parameters, + - * / ^ and a few functions."""
    try:
        return float(expr)
    except ValueError:
        pass
    try:
        tree = ast.parse(expr.replace("^", "**"), mode="eval").body
    except SyntaxError:
        raise ValueError(f"cannot parse {expr!r}") from None

    def ev(node):
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
            return float(node.value)
        if isinstance(node, ast.Name):
            key = node.id.lower()
            if key == "pi":
                return math.pi
            if key in params:
                return params[key]
            raise ValueError(f"unknown parameter {node.id!r}")
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            v = ev(node.operand)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            return _BINOPS[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id.lower() in _FUNCS:
            return _FUNCS[node.func.id.lower()](*[ev(a) for a in node.args])
        raise ValueError(f"cannot evaluate {expr!r}")

    return float(ev(tree))


def _is_int(tok: str) -> bool:
    return tok.lstrip("+-").isdigit()


class _Parser:
    def __init__(self, path: Path, text: str):
        self.path = path
        self.lines = _logical_lines(path, text)
        self.params: dict[str, float] = {}
        self.flags: set[str] = set()
        self.methods: dict[str, str] = {}
        self.periods: list[list[float]] | None = None
        self.dim = None
        self.vertices: list[tuple[int, int, list[float]]] = []  # (line, id, coords)
        self.edges: list[tuple[int, int, int, int, int | None, tuple[int, int]]] = []
        self.faces: list[tuple[int, int, list[int]]] = []
        self.bodies: list[tuple[int, int, list[int], float | None, float | None]] = []

    def fail(self, line: int | None, problem: str, expected: str):
        where = f"{self.path}:{line}" if line else f"{self.path}"
        raise InputError(f"{where}: {problem}; expected {expected}")

    # -- grammar -----------------------------------------------------------------------------------
    def parse(self) -> EvolverFoam:
        section = None
        it = iter(self.lines)
        for line, toks in it:
            key = toks[0].lower().rstrip(":")
            if _is_int(toks[0]):
                if section is None:
                    self.fail(line, f"unexpected number {toks[0]!r} in the header", "a keyword")
                getattr(self, "_" + section)(line, toks)
                continue
            if key == "read":
                break  # commands follow
            if key in _SECTIONS:
                section = _SECTIONS[key]
                if getattr(self, section):
                    self.fail(line, f"a second {toks[0]} section", "each section once")
                continue
            if section is not None:
                self.fail(line, f"unknown section {toks[0]!r}",
                          "VERTICES, EDGES, FACES, BODIES or read, each followed by numbered lines")
            self._header(line, toks, it)
        return self._build()

    def _header(self, line, toks, it):
        key = toks[0].lower().rstrip(":")
        if key == "string":
            self.flags.add("string")
        elif key in ("torus_filled", "torus"):
            self.flags.add("torus")
        elif key == "quadratic":
            self.flags.add("quadratic")
        elif key == "space_dimension":
            if len(toks) < 2 or toks[1] != "2":
                self.fail(line, f"SPACE_DIMENSION {' '.join(toks[1:])}", "SPACE_DIMENSION 2 (a 2D foam)")
            self.dim = 2
        elif key == "soapfilm":
            self.fail(line, "a SOAPFILM (surface) model", "a 2D STRING model")
        elif key in ("length_method_name", "area_method_name"):
            if len(toks) < 2:
                self.fail(line, f"{toks[0]} without a method", f'{toks[0]} "method name"')
            self.methods[key] = toks[1].strip('"')
        elif key == "parameter":
            body = " ".join(toks[1:])
            name, eq, expr = body.partition("=")
            name = name.strip()
            if not eq or not re.fullmatch(r"[A-Za-z_]\w*", name):
                self.fail(line, f"bad parameter line {' '.join(toks)!r}", "parameter NAME = value")
            try:
                try:
                    value = _evaluate(expr.strip(), self.params)
                except ValueError:
                    value = _evaluate((expr.split() or [""])[0], self.params)
                self.params[name.lower()] = value
            except (ValueError, ZeroDivisionError, TypeError) as exc:
                self.fail(line, f"parameter {name}: {exc}", "a number or an expression of earlier parameters")
        elif key == "periods":
            rows = []
            for _ in range(2):
                nxt = next(it, None)
                if nxt is None:
                    self.fail(line, "PERIODS block cut short", "two rows of two entries (truncated file?)")
                pl, ptoks = nxt
                if len(ptoks) != 2:
                    self.fail(pl, f"PERIODS row {' '.join(ptoks)!r}", "two entries (numbers or parameters)")
                try:
                    rows.append([_evaluate(t, self.params) for t in ptoks])
                except (ValueError, ZeroDivisionError, TypeError) as exc:
                    self.fail(pl, f"PERIODS entry: {exc}", "numbers or parameters defined before PERIODS")
            self.periods = rows
        elif key == "view_matrix":
            for _ in range(3):
                next(it, None)
        elif key in _IGNORED or key.endswith("_predicted"):
            pass
        else:
            self.fail(line, f"unknown keyword {toks[0]!r} in the header",
                      "the 2D STRING/TORUS_FILLED subset (STRING, SPACE_DIMENSION 2, TORUS_FILLED, "
                      "parameter, PERIODS, length/area_method_name, then VERTICES, EDGES, FACES, BODIES)")

    def _refuse_attrs(self, line, what, toks):
        for t in toks:
            if t.lower() in _REFUSED_ATTRS:
                self.fail(line, f"{what} has attribute {t!r}", "free films and fixed-area bodies only")

    def _vertices(self, line, toks):
        if len(toks) < 3:
            self.fail(line, f"vertex {toks[0]} has {len(toks) - 1} coordinate(s)", "id x y (truncated file?)")
        try:
            xy = [_evaluate(t, self.params) for t in toks[1:3]]
        except (ValueError, ZeroDivisionError, TypeError) as exc:
            self.fail(line, f"vertex {toks[0]}: {exc}", "two numeric coordinates")
        self._refuse_attrs(line, f"vertex {toks[0]}", toks[3:])
        self.vertices.append((line, int(toks[0]), xy))

    def _edges(self, line, toks):
        if len(toks) < 3 or not (_is_int(toks[1]) and _is_int(toks[2])):
            self.fail(line, f"edge line {' '.join(toks)!r}", "id tail head [midpoint] w1 w2 (truncated file?)")
        k = 3
        mid = None
        if k < len(toks) and _is_int(toks[k]):
            mid = int(toks[k])
            k += 1
        wraps = toks[k:k + 2]
        if len(wraps) != 2 or any(w not in _WRAP for w in wraps):
            self.fail(line, f"edge {toks[0]} wrap signs {' '.join(wraps) or 'missing'}",
                      "two wrap signs, each *, + or - (TORUS_FILLED)")
        rest = toks[k + 2:]
        self._refuse_attrs(line, f"edge {toks[0]}", rest)
        for a, b in zip(rest, rest[1:]):
            if a.lower() in ("density", "tension"):
                try:
                    ok = _evaluate(b, self.params) == 1.0
                except (ValueError, ZeroDivisionError, TypeError):
                    ok = False
                if not ok:
                    self.fail(line, f"edge {toks[0]} has {a} {b}", "line tension 1 on every film")
        self.edges.append((line, int(toks[0]), int(toks[1]), int(toks[2]), mid,
                           (_WRAP[wraps[0]], _WRAP[wraps[1]])))

    def _faces(self, line, toks):
        loop = []
        for t in toks[1:]:
            if not _is_int(t):
                break
            loop.append(int(t))
        self._refuse_attrs(line, f"face {toks[0]}", toks[1 + len(loop):])
        if not loop:
            self.fail(line, f"face {toks[0]} has no edges", "id followed by a signed edge loop")
        if 0 in loop:
            self.fail(line, f"face {toks[0]} lists edge 0", "signed edge numbers (never 0)")
        self.faces.append((line, int(toks[0]), loop))

    def _bodies(self, line, toks):
        faces = []
        for t in toks[1:]:
            if not _is_int(t):
                break
            faces.append(int(t))
        rest = toks[1 + len(faces):]
        self._refuse_attrs(line, f"body {toks[0]}", rest)
        vals = {}
        for a, b in zip(rest, rest[1:]):
            if a.lower() in ("volume", "lagrange_multiplier"):
                try:
                    vals[a.lower()] = _evaluate(b, self.params)
                except (ValueError, ZeroDivisionError, TypeError) as exc:
                    self.fail(line, f"body {toks[0]} {a}: {exc}", "a number")
        if len(faces) != 1:
            self.fail(line, f"body {toks[0]} has {len(faces)} faces", "one face per body (a 2D bubble)")
        if "volume" not in vals:
            self.fail(line, f"body {toks[0]} has no VOLUME", "id face VOLUME area")
        self.bodies.append((line, int(toks[0]), faces, vals["volume"], vals.get("lagrange_multiplier")))

    # -- assembly ----------------------------------------------------------------------------------
    def _ids(self, rows, what):
        ids = np.array([r[1] for r in rows], dtype=np.int64)
        lines = np.array([r[0] for r in rows], dtype=np.int64)
        if ids.size and ids.min() < 1:
            k = int(np.argmin(ids))
            self.fail(int(lines[k]), f"{what} number {ids[k]}", f"{what} numbers >= 1")
        u, first, counts = np.unique(ids, return_index=True, return_counts=True)
        if np.any(counts > 1):
            dup = u[counts > 1][0]
            k = np.flatnonzero(ids == dup)[1]
            self.fail(int(lines[k]), f"{what} {dup} defined twice", f"unique {what} numbers")
        lookup = np.full(int(ids.max()) + 2 if ids.size else 1, -1, dtype=np.int64)
        lookup[ids] = np.arange(len(ids))
        return ids, lines, lookup

    def _find(self, lookup, ref, lines_of_ref, what, ref_what):
        """Indices of the referenced ``what`` numbers; fail on the first missing one."""
        ref = np.asarray(ref, dtype=np.int64)
        idx = np.where((ref >= 1) & (ref < len(lookup)), lookup[np.clip(ref, 0, len(lookup) - 1)], -1)
        if np.any(idx < 0):
            k = int(np.flatnonzero(idx < 0)[0])
            self.fail(int(lines_of_ref[k]), f"{ref_what} refers to {what} {ref[k]}, which is not defined",
                      f"{what} numbers from the {_SECTION_OF[what]} section")
        return idx

    def _build(self) -> EvolverFoam:
        for sect in ("vertices", "edges", "faces", "bodies"):
            if not getattr(self, sect):
                self.fail(None, f"no {sect.upper()} section (or it is empty)",
                          "VERTICES, EDGES, FACES and BODIES sections (truncated file?)")
        if "string" not in self.flags:
            self.fail(None, "no STRING keyword", "a 2D STRING model datafile")
        if "torus" not in self.flags or self.periods is None:
            self.fail(None, "no TORUS_FILLED with a PERIODS block", "a periodic TORUS_FILLED foam")
        H = np.array(self.periods, dtype=np.float64).T  # rows of PERIODS are a1, a2
        det = float(np.linalg.det(H))
        if not np.isfinite(det) or abs(det) < 1e-300:
            self.fail(None, f"PERIODS {self.periods} span no area", "two independent period vectors")

        vid, vlines, vlook = self._ids(self.vertices, "vertex")
        coords = np.array([r[2] for r in self.vertices], dtype=np.float64)
        if not np.all(np.isfinite(coords)):
            k = int(np.flatnonzero(~np.isfinite(coords).all(axis=1))[0])
            self.fail(int(vlines[k]), f"vertex {vid[k]} has coordinates {coords[k].tolist()}", "finite numbers")
        eid, elines, elook = self._ids(self.edges, "edge")
        ends = np.array([[r[2], r[3]] for r in self.edges], dtype=np.int64)
        tv = self._find(vlook, ends[:, 0], elines, "vertex", "an edge")
        hv = self._find(vlook, ends[:, 1], elines, "vertex", "an edge")
        mids = np.array([(-1 if r[4] is None else r[4]) for r in self.edges], dtype=np.int64)
        has_mid = mids >= 0
        if np.any(has_mid) and not np.all(has_mid):
            k = int(np.flatnonzero(~has_mid)[0])
            self.fail(int(elines[k]), f"edge {eid[k]} has no midpoint while others do", "all or no midpoints")
        mv = self._find(vlook, mids, elines, "vertex", "an edge midpoint") if has_mid.all() else None
        shift = np.array([r[5] for r in self.edges], dtype=np.int64)

        # network vertices: the edges' ends; midpoints must be nothing else
        degree = np.bincount(np.concatenate([tv, hv]), minlength=len(vid))
        if mv is not None:
            both = np.flatnonzero(degree[mv] > 0)
            if both.size:
                k = int(both[0])
                self.fail(int(elines[k]), f"midpoint {vid[mv[k]]} of edge {eid[k]} is also an edge's end",
                          "midpoint vertices used by one edge only")
        is_mid = np.zeros(len(vid), dtype=bool)
        if mv is not None:
            is_mid[mv] = True
        bad = np.flatnonzero((degree != 3) & ~is_mid)
        if bad.size:
            k = int(bad[0])
            self.fail(int(vlines[k]), f"vertex {vid[k]} has {degree[k]} films",
                      "every vertex to join exactly 3 films (a dry foam)")
        net = np.flatnonzero(~is_mid)
        renum = np.full(len(vid), -1, dtype=np.int64)
        renum[net] = np.arange(len(net))
        edges = np.column_stack([renum[tv], renum[hv]])
        pos = coords[net]

        # faces -> signed film loops
        fid, flines, flook = self._ids(self.faces, "face")
        flen = np.array([len(r[2]) for r in self.faces], dtype=np.int64)
        fptr = np.r_[0, np.cumsum(flen)]
        raw = np.concatenate([np.array(r[2], dtype=np.int64) for r in self.faces])
        line_of_entry = np.repeat(flines, flen)
        film = self._find(elook, np.abs(raw), line_of_entry, "edge", "a face")
        signed = np.where(raw > 0, film, ~film)

        # bodies -> bubbles, in body order
        bid, blines, _ = self._ids(self.bodies, "body")
        bface = np.array([r[2][0] for r in self.bodies], dtype=np.int64)
        bf = self._find(flook, np.abs(bface), blines, "face", "a body")
        uses = np.bincount(bf, minlength=len(fid))
        if np.any(uses > 1):
            f = int(np.flatnonzero(uses > 1)[0])
            self.fail(int(blines[np.flatnonzero(bf == f)[1]]), f"face {fid[f]} belongs to two bodies",
                      "one body per face")
        if np.any(uses == 0):
            f = int(np.flatnonzero(uses == 0)[0])
            self.fail(int(flines[f]), f"face {fid[f]} belongs to no body",
                      "every face to be a body (TORUS_FILLED; truncated BODIES section?)")
        target = np.array([r[3] for r in self.bodies], dtype=np.float64)
        lm = [r[4] for r in self.bodies]
        pressure = np.array([0.0 if p is None else p for p in lm], dtype=np.float64)

        # bubble loops in body order, reversed where the body lists its face negatively
        counts = flen[bf]
        ptr = np.r_[0, np.cumsum(counts)]
        src = np.repeat(fptr[bf] - ptr[:-1], counts) + np.arange(ptr[-1])
        owner = np.repeat(np.arange(len(bf)), counts)
        loops = self._reverse(signed[src], ptr, np.flatnonzero(bface < 0))
        blines_e = np.repeat(flines[bf], counts)
        self._check_closed(loops, ptr, edges, shift, owner, blines_e, fid[bf])

        foam = Foam(Box(*_split_box(H)), pos, edges, shift, ptr, loops, target, pressure, bubble_id=bid)
        midpoint = None
        if mv is not None:
            c = foam.chords()
            rel = coords[mv] - pos[edges[:, 0]]
            n = np.round(np.linalg.solve(foam.box.H, (rel - 0.5 * c).T).T)
            midpoint = rel - n @ foam.box.H.T
        # orientation: counter-clockwise = positive area (through the midpoints when known)
        area = polygon_areas(foam) + (self._mid_correction(foam, midpoint) if midpoint is not None else 0.0)
        flip = np.flatnonzero(area < 0)
        if flip.size:
            foam.loops = self._reverse(foam.loops, ptr, flip)
            area[flip] *= -1
        fwd = foam.loops >= 0
        e_of = np.where(fwd, foam.loops, ~foam.loops)
        n_fwd = np.bincount(e_of[fwd], minlength=len(edges))
        n_bwd = np.bincount(e_of[~fwd], minlength=len(edges))
        badE = np.flatnonzero((n_fwd != 1) | (n_bwd != 1))
        if badE.size:
            k = int(badE[0])
            self.fail(int(elines[k]), f"edge {eid[k]} is used {n_fwd[k]}x forwards and {n_bwd[k]}x backwards "
                      "by counter-clockwise bubbles", "every edge between two bubbles, once each way")
        V, E, F = len(net), len(edges), len(bid)
        if V - E + F != 0:
            self.fail(None, f"V - E + F = {V} - {E} + {F} = {V - E + F}", "0 for a foam on a torus")
        box_area = abs(det)
        if abs(area.sum() - box_area) > AREA_RTOL * box_area:
            self.fail(None, f"the faces cover an area {area.sum():.12g}, not the cell's {box_area:.12g}",
                      "faces that tile the periodic cell once (check the wrap signs)")
        if not np.all(target > 0):  # also catches nan
            k = int(np.flatnonzero(~(target > 0))[0])
            self.fail(int(blines[k]), f"body {bid[k]} VOLUME {target[k]}", "a positive area")
        if abs(target.sum() - box_area) > AREA_RTOL * box_area:
            self.fail(None, f"the bodies' VOLUMEs add up to {target.sum():.12g}, not the cell area "
                      f"{box_area:.12g}", "VOLUMEs that fill the TORUS_FILLED cell")
        arcs = (self.methods.get("length_method_name") == "circular_arc_length"
                and self.methods.get("area_method_name") == "circular_arc_area")
        return EvolverFoam(foam, vid[net], eid, fid[bf], midpoint, dict(self.params), arcs)

    @staticmethod
    def _reverse(loops, ptr, which):
        """Reverse the loops of bubbles ``which``: order reversed and every film's sign flipped."""
        loops = loops.copy()
        counts = np.diff(ptr)[which]
        start = np.repeat(ptr[which], counts)
        k = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        idx = start + k
        mirror = start + np.repeat(counts, counts) - 1 - k
        loops[idx] = ~loops[mirror]
        return loops

    def _check_closed(self, loops, ptr, edges, shift, owner, lines, face_ids):
        fwd = loops >= 0
        e = np.where(fwd, loops, ~loops)
        first = np.where(fwd, edges[e, 0], edges[e, 1])
        last = np.where(fwd, edges[e, 1], edges[e, 0])
        nxt = np.arange(len(loops)) + 1
        nxt[ptr[1:] - 1] = ptr[:-1]
        gap = np.flatnonzero(last != first[nxt])
        if gap.size:
            k = int(gap[0])
            self.fail(int(lines[k]), f"face {face_ids[owner[k]]} does not close: an edge ends where the next "
                      "does not start", "a loop of edges, each starting where the previous one ends")
        s = np.where(fwd[:, None], shift[e], -shift[e])
        net = np.add.reduceat(s, ptr[:-1], axis=0)
        openb = np.flatnonzero(np.any(net != 0, axis=1))
        if openb.size:
            b = int(openb[0])
            self.fail(int(lines[ptr[b]]), f"face {face_ids[b]} wraps {net[b].tolist()} periods around",
                      "wrap signs that add up to zero around every face")

    @staticmethod
    def _mid_correction(foam: Foam, midpoint: np.ndarray) -> np.ndarray:
        """Area of the loop through the midpoints minus the chord polygon's (triangles on each chord)."""
        c = foam.chords()
        tri = 0.5 * (c[:, 0] * midpoint[:, 1] - c[:, 1] * midpoint[:, 0])  # signed area (tail, head, mid)
        e = np.where(foam.loops >= 0, foam.loops, ~foam.loops)
        sign = np.where(foam.loops >= 0, 1.0, -1.0)
        return -np.add.reduceat(sign * tri[e], foam.ptr[:-1])


def _split_box(H: np.ndarray) -> tuple[np.ndarray, float]:
    """H = S(γ) H0 with H0 upper triangular (γ = H21 / H11): a1 = (Lx, γ Lx) reads as a strain γ."""
    if H[0, 0] == 0.0:
        return H.copy(), 0.0
    gamma = H[1, 0] / H[0, 0]
    H0 = np.array([[H[0, 0], H[0, 1]], [0.0, H[1, 1] - gamma * H[0, 1]]])
    return H0, float(gamma)


# ---------------------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------------------
def write_datafile(foam: Foam, path: str | os.PathLike, *, arcs: bool = True) -> Path:
    """Write ``foam`` as an Evolver 2.70 datafile (``STRING``, ``TORUS_FILLED``), atomically.

    PERIODS hold the current cell ``H``; when ``H0`` is diagonal, a1 reads ``Lx shear`` with
    ``parameter shear = γ Lx`` (so an Evolver script can change the strain U2 = γ x1 by setting
    ``shear``). BODIES carry the target areas as VOLUME (and the pressures as LAGRANGE_MULTIPLIER
    unless all are 0) in bubble order, numbered by ``bubble_id`` when those are distinct positive
    numbers (Evolver renumbers them 1..F and keeps the file's number as ``original``). With ``arcs``, the circular-arc length and area methods
    are declared; if the films are curved (pressures differ), the file is QUADRATIC and each edge gets
    the midpoint of its exact arc, so Evolver starts from the same curved films.
    """
    path = Path(path)
    H = foam.box.H
    pos, shift = foam.pos, foam.shift
    if np.abs(shift).max(initial=0) > 1:
        frac = np.floor(np.linalg.solve(H, pos.T).T)
        pos = pos - frac @ H.T
        shift = shift + frac[foam.edges[:, 1]].astype(np.int64) - frac[foam.edges[:, 0]].astype(np.int64)
        if np.abs(shift).max() > 1:
            e = int(np.flatnonzero(np.abs(shift).max(axis=1) > 1)[0])
            raise ValueError(f"film {e} spans {shift[e].tolist()} periods; Evolver wraps at most one per period")
    V, E, F = foam.n_vertices, foam.n_films, foam.n_bubbles
    ids = foam.bubble_id
    if not (len(np.unique(ids)) == F and ids.min(initial=1) >= 1):
        ids = np.arange(1, F + 1)
    curved = arcs and F and np.ptp(foam.pressure) > 0
    mid = None
    if curved:
        geo = foam_arcs(foam)
        c = foam.chords()
        sag = 0.5 * geo.L * np.tan(0.5 * geo.beta)  # > 0: bulge to the right of the chord
        right = np.column_stack([np.sin(geo.phi), -np.cos(geo.phi)])
        mid = pos[foam.edges[:, 0]] + 0.5 * c + sag[:, None] * right

    g = repr
    out = [f"// mesofoam foam: {F} bubbles, {E} films, {V} vertices; strain gamma = {g(float(foam.box.gamma))}",
           "// (simple shear U2 = gamma x1; T = 1; lengths in sqrt(<A>))",
           "STRING", "SPACE_DIMENSION 2"]
    if arcs:
        out += ['length_method_name "circular_arc_length"', 'area_method_name "circular_arc_area"']
    out += ["TORUS_FILLED"]
    if curved:
        out += ["QUADRATIC"]
    out += [""]
    H0 = foam.box.H0
    if H0[0, 1] == 0.0 and H0[1, 0] == 0.0:
        out += [f"parameter shear = {g(float(H[1, 0]))}", "PERIODS",
                f"{g(float(H[0, 0]))} shear", f"{g(float(H[0, 1]))} {g(float(H[1, 1]))}"]
    else:
        out += ["PERIODS", f"{g(float(H[0, 0]))} {g(float(H[1, 0]))}", f"{g(float(H[0, 1]))} {g(float(H[1, 1]))}"]
    out += ["", "VERTICES"]
    out += [f"{i + 1} {g(float(x))} {g(float(y))}" for i, (x, y) in enumerate(pos)]
    if mid is not None:
        out += [f"{V + e + 1} {g(float(x))} {g(float(y))}" for e, (x, y) in enumerate(mid)]
    out += ["", "EDGES"]
    w = np.array(["-", "*", "+"])[shift + 1]
    t, h = foam.edges[:, 0] + 1, foam.edges[:, 1] + 1
    if mid is None:
        out += [f"{e + 1} {t[e]} {h[e]} {w[e, 0]} {w[e, 1]}" for e in range(E)]
    else:
        out += [f"{e + 1} {t[e]} {h[e]} {V + e + 1} {w[e, 0]} {w[e, 1]}" for e in range(E)]
    out += ["", "FACES"]
    ev = np.where(foam.loops >= 0, foam.loops + 1, -(~foam.loops + 1))
    for b in range(F):
        lp = ev[foam.ptr[b]:foam.ptr[b + 1]].tolist()
        rows = [" ".join(map(str, lp[k:k + 16])) for k in range(0, len(lp), 16)]
        out.append(f"{b + 1} " + " \\\n    ".join(rows))
    out += ["", "BODIES"]
    if np.any(foam.pressure != 0):
        out += [f"{ids[b]} {b + 1} VOLUME {g(float(a))} LAGRANGE_MULTIPLIER {g(float(p))}"
                for b, (a, p) in enumerate(zip(foam.target_area, foam.pressure))]
    else:
        out += [f"{ids[b]} {b + 1} VOLUME {g(float(a))}" for b, a in enumerate(foam.target_area)]
    out += [""]
    write_text(path, "\n".join(out))
    return path
