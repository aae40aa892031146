"""Surface Evolver interop: the reference datafiles and dumps, round trips, Evolver itself, bad files."""
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from mesofoam.calibrate.foam.arcs import arc_geometry
from mesofoam.calibrate.foam.evolver_io import read_datafile, read_dump, read_evolver, write_datafile
from mesofoam.calibrate.foam.generate import voronoi_foam
from mesofoam.calibrate.foam.geometry import bubble_areas, energy, film_curvatures
from mesofoam.calibrate.foam.invariants import check_invariants
from mesofoam.calibrate.foam.network import polygon_areas
from mesofoam.core.errors import InputError

REPO = Path(__file__).resolve().parents[2]
REF = REPO / "tests" / "data" / "evolver"  # tests/data/evolver/README.md: how they were made
FOAMS = {"voronoi_N100_s424242": (100, 182.31060986233), "voronoi_N400_s777": (400, 738.983222933804)}
EVOLVER = shutil.which("evolver-nox-d")


def _bodies(path):
    """(id, VOLUME) of every BODIES line of a datafile, read independently of the reader."""
    text = path.read_text()
    rows = re.findall(r"^\s*(\d+)\s+\d+\s+VOLUME\s+(\S+)", text[text.index("BODIES"):], flags=re.M)
    return np.array([int(r[0]) for r in rows]), np.array([float(r[1]) for r in rows])


def _relaxed_txt(name):
    rows = [ln.split() for ln in (REF / f"{name}.relaxed.txt").read_text().splitlines() if ln.startswith("BODY")]
    return np.array([int(r[1]) for r in rows]), np.array([[float(r[2]), float(r[3])] for r in rows])


@pytest.mark.parametrize("name", FOAMS)
def test_reference_datafile(name):
    n, _ = FOAMS[name]
    ef = read_evolver(REF / f"{name}.fe")
    f = ef.foam
    ids, vol = _bodies(REF / f"{name}.fe")
    assert f.n_bubbles == n and f.n_vertices == 2 * n and f.n_films == 3 * n
    np.testing.assert_array_equal(f.bubble_id, ids)  # body order kept
    np.testing.assert_array_equal(f.target_area, vol)
    L = np.sqrt(n)
    np.testing.assert_array_equal(f.box.H, np.diag([L, L]))
    assert abs(f.target_area.sum() - f.box.area) < 1e-12 * f.box.area
    # the start is the Voronoi tessellation: each face's chord polygon is its body's VOLUME, which pins
    # the wrap-sign direction (head image = head + w1 a1 + w2 a2) and the face orientation
    np.testing.assert_allclose(polygon_areas(f), vol, rtol=1e-12)
    check_invariants(f, area_tol=1e-12)
    assert ef.arcs and ef.parameters == {"shear": 0.0} and ef.midpoint is None


@pytest.mark.parametrize("name", FOAMS)
def test_reference_dump(name):
    n, e_ref = FOAMS[name]
    ef = read_evolver(REF / f"{name}.relaxed.dmp")
    f = ef.foam
    ids, (area_pressure) = _relaxed_txt(name)
    assert f.n_bubbles == n and f.n_vertices == 2 * n  # the 3n midpoint vertices are dropped
    np.testing.assert_array_equal(f.bubble_id, ids)
    np.testing.assert_allclose(f.pressure, area_pressure[:, 1], rtol=0, atol=1e-12)
    # the arcs through Evolver's midpoints have Evolver's areas ...
    kappa_mid = _curvature_through(f.chords(), ef.midpoint)
    geo = arc_geometry(f.chords(), kappa_mid)
    np.testing.assert_allclose(bubble_areas(f, geo), area_pressure[:, 0], rtol=0, atol=1e-12)
    assert geo.length.sum() == pytest.approx(e_ref, rel=1e-13)
    # ... and their curvature is the pressure jump with our sign: bulging into the low-pressure bubble
    np.testing.assert_allclose(kappa_mid, film_curvatures(f), rtol=0, atol=1e-7)
    # arcs from the pressures alone agree to Evolver's convergence
    np.testing.assert_allclose(bubble_areas(f), area_pressure[:, 0], rtol=0, atol=1e-8)
    assert energy(f) == pytest.approx(e_ref, rel=1e-10)
    np.testing.assert_allclose(f.target_area, area_pressure[:, 0], atol=1e-12)
    check_invariants(f, area_tol=1e-12)
    assert read_dump(REF / f"{name}.relaxed.dmp").n_films == 3 * n


def _curvature_through(chords, mid):
    """Signed curvature (> 0: bulging to the right) of the circle through 0, ``mid`` and ``chords``."""
    cross = mid[:, 0] * chords[:, 1] - mid[:, 1] * chords[:, 0]
    return 2 * cross / (np.linalg.norm(mid, axis=1) * np.linalg.norm(chords - mid, axis=1)
                        * np.linalg.norm(chords, axis=1))


def _assert_same(a, b, exact=True):
    for name in ("edges", "shift", "ptr", "loops", "bubble_id"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("pos", "target_area", "pressure"):
        if exact:
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        else:
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-14, atol=1e-14, err_msg=name)


def test_round_trip_generated(tmp_path):
    f = voronoi_foam(60, 11, areas="polydisperse", polydispersity=0.4, aspect=1.3)
    f.box.gamma = 0.37
    f.bubble_id = 3 * np.arange(f.n_bubbles) + 2
    p = write_datafile(f, tmp_path / "foam.fe")
    assert not list(tmp_path.glob(".*.tmp"))  # the temporary file was renamed away
    g = read_datafile(p)
    _assert_same(f, g)
    assert g.box.gamma == pytest.approx(0.37, rel=1e-15)
    np.testing.assert_allclose(g.box.H0, f.box.H0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(g.box.H, f.box.H, rtol=0, atol=1e-14)


@pytest.mark.parametrize("name", FOAMS)
def test_round_trip_curved(tmp_path, name):
    ef = read_evolver(REF / f"{name}.relaxed.dmp")
    write_datafile(ef.foam, tmp_path / "d.fe")
    eg = read_evolver(tmp_path / "d.fe")
    _assert_same(ef.foam, eg.foam)
    # QUADRATIC with the exact arcs' midpoints, which Evolver's own midpoints match to its convergence
    np.testing.assert_allclose(eg.midpoint, ef.midpoint, rtol=0, atol=1e-8)
    np.testing.assert_allclose(_curvature_through(eg.foam.chords(), eg.midpoint), film_curvatures(eg.foam),
                               rtol=1e-9, atol=1e-12)


def test_write_wraps_far_vertices(tmp_path):
    f = voronoi_foam(20, 3)
    g = f.copy()
    g.pos[0] += 2 * g.box.H[:, 0] - 3 * g.box.H[:, 1]  # vertex 0 moved by a period vector
    g.shift[g.edges[:, 0] == 0] += [2, -3]
    g.shift[g.edges[:, 1] == 0] -= [2, -3]
    np.testing.assert_allclose(g.chords(), f.chords(), atol=1e-12)
    h = read_datafile(write_datafile(g, tmp_path / "w.fe"))
    np.testing.assert_allclose(h.chords(), f.chords(), atol=1e-12)
    assert np.abs(h.shift).max() <= 1


def test_orientation_and_comments(tmp_path):
    """Clockwise faces, a negatively listed face, comments and a continuation read the same foam."""
    src = (REF / "voronoi_N100_s424242.fe").read_text()
    head, faces = src.split("FACES\n")
    faces, bodies = faces.split("BODIES\n")
    rows = []
    for ln in faces.strip().splitlines():
        k, *loop = ln.split()
        rows.append(f"{k} " + " ".join(str(-int(e)) for e in reversed(loop)))  # clockwise
    rows[3] = rows[3].replace(" ", " \\\n  ", 2)  # a continuation line
    bodies = bodies.replace("\n5 5 VOLUME", "\n5 -5 VOLUME")
    body5 = faces.strip().splitlines()[4].split()
    rows[4] = f"5 " + " ".join(body5[1:])  # listed counter-clockwise but used as -5 by body 5 (clockwise)
    text = head.replace("VERTICES\n", "VERTICES /* a block\n comment */\n// a line comment\n") + \
        "FACES\n" + "\n".join(rows) + "\nBODIES\n" + bodies
    (tmp_path / "cw.fe").write_text(text)
    a, b = read_datafile(REF / "voronoi_N100_s424242.fe"), read_datafile(tmp_path / "cw.fe")
    _assert_same(a, b)


@pytest.mark.parametrize("periods, gamma, H0", [
    ("10 0\nshear 10", 0.0, [[10, 0.2], [0, 10]]),  # a2 sheared, as in the reference files
    ("10 shear\n0 10", 0.02, [[10, 0], [0, 10]]),  # a1 sheared: the strain U2 = γ x1
])
def test_periods_with_a_parameter(tmp_path, periods, gamma, H0):
    src = (REF / "voronoi_N100_s424242.fe").read_text()
    src = src.replace("parameter shear = 0", "parameter shear = 0.2").replace("10 0\nshear 10", periods)
    (tmp_path / "s.fe").write_text(src)
    f = read_datafile(tmp_path / "s.fe")
    assert f.box.gamma == pytest.approx(gamma, rel=1e-14, abs=0)
    np.testing.assert_allclose(f.box.H0, H0, atol=1e-14)
    check_invariants(f, area_tol=1e-12)


# --- Evolver itself ---------------------------------------------------------------------------------
def _evolver(path):
    """Run evolver-nox-d on a datafile: body count, total body area, energy and each body's area."""
    cmds = ['printf "COUNT %d AREA %.17g ENERGY %.17g\\n", body_count, sum(body, volume), total_energy',
            'foreach body bb do printf "BODY %d %.17g\\n", bb.original, bb.volume', "q", "q"]
    out = subprocess.run([EVOLVER, "-x", str(path)], input="\n".join(cmds) + "\n", capture_output=True,
                         text=True, timeout=60).stdout
    m = re.search(r"COUNT (\d+) AREA (\S+) ENERGY (\S+)", out)
    assert m, out[-2000:]
    body = np.array([[float(x) for x in ln.split()[1:]] for ln in out.splitlines() if ln.startswith("BODY")])
    return int(m.group(1)), float(m.group(2)), float(m.group(3)), body


@pytest.mark.evolver
@pytest.mark.skipif(EVOLVER is None, reason="evolver-nox-d (Debian package evolver-nox) not installed")
@pytest.mark.parametrize("which", ["straight", "curved"])
def test_evolver_reads_written_datafile(tmp_path, which):
    if which == "straight":
        f = voronoi_foam(40, 5, areas="voronoi")
        f.box.gamma = 0.1
        f.bubble_id = np.arange(f.n_bubbles) + 101
    else:
        f = read_dump(REF / "voronoi_N100_s424242.relaxed.dmp")
    count, area, e, body = _evolver(write_datafile(f, tmp_path / "e.fe"))
    assert count == f.n_bubbles
    assert area == pytest.approx(f.box.area, rel=1e-12)
    assert e == pytest.approx(energy(f), rel=1e-12)  # Evolver's arcs through our midpoints are our arcs
    np.testing.assert_array_equal(body[:, 0], f.bubble_id)
    np.testing.assert_allclose(body[:, 1], bubble_areas(f), rtol=0, atol=1e-11)


# --- bad files --------------------------------------------------------------------------------------
def _edit(text, old, new, count=1):
    assert old in text, old
    return text.replace(old, new, count)


_SRC = (REF / "voronoi_N100_s424242.fe").read_text() if REF.is_dir() else ""
BAD = {
    "truncated": (lambda s: s[: len(s) // 2], r"no FACES section.*truncated"),
    "truncated line": (lambda s: s[: s.index("\n", s.index("EDGES") + 40) - 2], r":218: edge 3 wrap signs \*;"),
    "missing vertex": (lambda s: _edit(s, "\n1 152 171 * *", "\n1 152 999 * *"),
                       r":216: an edge refers to vertex 999, which is not defined"),
    "unknown section": (lambda s: _edit(s, "\nFACES\n", "\nFACETTES\n"), r"unknown section 'FACETTES'"),
    "unknown keyword": (lambda s: _edit(s, "TORUS_FILLED", "TORUS_FILLED\nCONSTRAINT 1"),
                        r"unknown keyword 'CONSTRAINT'"),
    "open face": (lambda s: _edit(s, "\n1 1 2 3 4 5\n", "\n1 1 3 2 4 5\n"), r":518: face 1 does not close"),
    "area mismatch": (lambda s: _edit(s, "1 1 VOLUME 1.09082332660358", "1 1 VOLUME 1.2"),
                      r"VOLUMEs add up to 100.109.*not the cell area 100"),
    "vertex degree": (lambda s: _edit(s, "\nEDGES\n", "\n999 1.0 1.0\n\nEDGES\n"),
                      r"vertex 999 has 0 films.*exactly 3"),
    "bad wrap": (lambda s: _edit(s, "\n1 152 171 * *", "\n1 152 171 * x"), r":216: edge 1 wrap signs \* x"),
    "wrong wrap": (lambda s: _edit(s, "\n1 152 171 * *", "\n1 152 171 + *"), r"face .* wraps"),
    "3D": (lambda s: _edit(s, "SPACE_DIMENSION 2", "SPACE_DIMENSION 3"), r":3: SPACE_DIMENSION 3"),
    "duplicate vertex": (lambda s: _edit(s, "\n2 8.99948235792296", "\n1 8.99948235792296"), r"vertex 1 defined twice"),
    "missing face": (lambda s: _edit(s, "100 100 VOLUME", "100 101 VOLUME"), r"refers to face 101"),
    "comment": (lambda s: _edit(s, "VERTICES", "VERTICES /* no end"), r"unterminated /\* comment"),
    "no volume": (lambda s: _edit(s, "1 1 VOLUME 1.09082332660358", "1 1"), r"body 1 has no VOLUME"),
    "unknown parameter": (lambda s: _edit(s, "shear 10", "sheer 10"), r"PERIODS entry: unknown parameter 'sheer'"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_files_raise_one_line_input_errors(tmp_path, case):
    mutate, pattern = BAD[case]
    path = tmp_path / "bad.fe"
    path.write_text(mutate(_SRC))
    with pytest.raises(InputError) as err:
        read_datafile(path)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(str(path)) and "expected" in msg, msg
    assert re.search(pattern, msg), msg


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_datafile(tmp_path / "nope.fe")


def test_non_finite_values(tmp_path):
    path = tmp_path / "nan.fe"
    path.write_text(_edit(_SRC, "\n2 8.99948235792296", "\n2 nan"))
    with pytest.raises(InputError, match=r":15: vertex 2 has coordinates \[nan, .*expected finite numbers"):
        read_datafile(path)
