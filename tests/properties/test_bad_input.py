"""Bad input at every door, through the real CLI entry point: generated bad scene files, foam
datafiles, calibration files and command-line values each give exit status 2, one line on stderr
(``... error: ...``), no traceback, and leave a pre-existing output file byte for byte as it was."""
import contextlib
import io
import json
import math
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mesofoam.cli import main
from mesofoam.lattice.params import CALIBRATION_VARIABLES

pytestmark = pytest.mark.stability
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
WORK = Path(tempfile.mkdtemp(prefix="mesofoam-bad-input-"))
PRECIOUS = b"precious bytes of an earlier result\n"

BASE = {
    "L": 8, "n_events": 300, "sigma": 0.01, "seed": 1, "series_points": 10, "event_table_every": 1,
    "effects": ["coarsening_events", "stress_bias", "elastic_interactions"],
    "material": {"G": 0.42, "sigma_y": 0.15, "c": 1.25, "lambda_mean": 0.3, "chi": 8.3, "R": 1.0},
    "elastic_interactions": {"fft_backend": "numpy"},
}


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def scene_text(d):
    lines = ["[lattice]"]
    tables = {k: v for k, v in d.items() if isinstance(v, dict)}
    lines += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in d.items() if k not in tables]
    for k, v in tables.items():
        lines.append(f"[lattice.{json.dumps(k)}]")
        lines += [f"{json.dumps(kk)} = {_toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def call(argv):
    """The CLI as a user meets it: (exit status, stderr)."""
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            rc = main([str(a) for a in argv])
        except SystemExit as exc:
            rc = exc.code
    return rc, err.getvalue()


def assert_refused(argv, out):
    out.write_bytes(PRECIOUS)
    rc, err = call(argv)
    lines = err.strip().splitlines()
    assert rc == 2, (argv, err)
    assert len(lines) == 1 and re.match(r"^mesofoam( [a-z ]+)?: error: ", lines[0]), err
    assert "Traceback" not in err
    assert out.read_bytes() == PRECIOUS


# ------------------------------------------------------------------------------------ scene files
names = st.from_regex(r"[a-z][a-z_]{0,11}", fullmatch=True)
junk = st.one_of(st.text(max_size=5), st.booleans(), st.lists(st.integers(), max_size=2),
                 st.floats(allow_nan=True), st.dictionaries(names, st.integers(), max_size=1))
not_int = st.one_of(st.text(max_size=4), st.booleans(), st.floats(allow_nan=True), st.lists(st.integers(), max_size=2))
BAD = {  # (where, key): bad values
    (None, "L"): st.one_of(st.integers(max_value=3), not_int),
    (None, "n_events"): st.one_of(st.integers(max_value=0), not_int),
    (None, "seed"): st.one_of(st.integers(max_value=-1), not_int),
    (None, "series_points"): st.one_of(st.integers(max_value=0), not_int),
    (None, "event_table_every"): st.one_of(st.integers(max_value=-1), not_int),
    (None, "sigma"): st.one_of(st.floats(min_value=0.15, allow_infinity=True), st.floats(max_value=-0.15),
                               st.just(math.nan), st.text(max_size=3), st.booleans()),
    (None, "control"): st.text(max_size=6).filter(lambda s: s not in ("stress", "strain")),
    (None, "effects"): st.one_of(
        st.lists(names, max_size=3).filter(lambda l: "coarsening_events" not in l or len(set(l)) != len(l)),
        st.just(["coarsening_events", "mean_field", "elastic_interactions"]), junk),
    (None, "calibration"): st.just("no-such-calibration.nc"),
    ("material", "G"): st.one_of(st.floats(max_value=0), st.just(math.inf), st.just(math.nan), st.text(max_size=3), st.booleans()),
    ("material", "chi"): st.one_of(st.floats(max_value=-1e-9), st.just(math.inf), st.text(max_size=3), st.booleans()),
    ("material", "lambda_law"): st.text(max_size=6).filter(lambda s: s not in ("fixed", "exponential")),
    ("material", "site_area"): st.one_of(st.floats(max_value=0), st.just(math.inf), st.booleans()),
    ("elastic_interactions", "kernel"): st.text(max_size=6).filter(lambda s: s not in ("fd", "continuum")),
    ("elastic_interactions", "precision"): st.text(max_size=6).filter(lambda s: s not in ("float32", "float64")),
    ("elastic_interactions", "flush_every"): st.one_of(st.integers(max_value=-1), not_int),
}


@st.composite
def bad_scenes(draw):
    d = json.loads(json.dumps(BASE))
    kind = draw(st.sampled_from(["unknown", "value"]))
    if kind == "unknown":
        where = draw(st.sampled_from([None, "material", "elastic_interactions"]))
        from mesofoam.core.schema import params
        from mesofoam.lattice.effects import EFFECTS
        from mesofoam.lattice.params import names as material_keys
        from mesofoam.scene import LATTICE_KEYS
        allowed = {None: set(LATTICE_KEYS), "material": set(material_keys()),
                   "elastic_interactions": set(params(EFFECTS["elastic_interactions"]))}[where]
        key = draw(names.filter(lambda k: k not in allowed))
        (d if where is None else d[where])[key] = draw(st.one_of(st.integers(), st.text(max_size=3)))
    else:
        where, key = draw(st.sampled_from(sorted(BAD, key=str)))
        (d if where is None else d[where])[key] = draw(BAD[(where, key)])
    return d


@SETTINGS
@given(bad_scenes())
def test_bad_scene_files(d):
    scene = WORK / "scene.toml"
    scene.write_text(scene_text(d))
    assert_refused(["lattice", scene, "--out", WORK / "scene-out.nc"], WORK / "scene-out.nc")


def test_the_base_scene_itself_runs_and_the_check_can_fail():
    """The generator's base is valid (the refusals above come from the mutations), and the refusal
    check fails on it: a run that goes through overwrites the output."""
    scene = WORK / "base.toml"
    scene.write_text(scene_text(BASE))
    rc, err = call(["lattice", scene, "--out", WORK / "base-out.nc"])
    assert rc == 0, err
    with pytest.raises(AssertionError):
        assert_refused(["lattice", scene, "--out", WORK / "base-out.nc"], WORK / "base-out.nc")


# ------------------------------------------------------------------------------------ foam datafiles
@pytest.fixture(scope="module")
def datafile():
    fe = WORK / "good.fe"
    assert call(["foam", "generate", "--bubbles", "16", "--seed", "2", "--out", fe])[0] == 0
    return fe.read_text()


@SETTINGS
@given(data=st.data())
def test_bad_foam_datafiles(datafile, data):
    lines = datafile.rstrip().splitlines()
    kind = data.draw(st.sampled_from(["truncated", "topology", "area"]))
    if kind == "truncated":  # lose at least the last line
        cut = data.draw(st.integers(0, len(datafile.rstrip()) - len(lines[-1]) - 1))
        text = datafile[:cut]
    elif kind == "topology":  # a face loop with a wrong edge
        faces = [i for i, l in enumerate(lines) if l.strip() == "FACES"][0]
        bodies = [i for i, l in enumerate(lines) if l.strip() == "BODIES"][0]
        i = data.draw(st.integers(faces + 1, bodies - 1).filter(lambda i: len(lines[i].split()) > 2))
        parts = lines[i].split()
        j = data.draw(st.integers(1, len(parts) - 1))
        edges = [i for i, l in enumerate(lines) if l.strip() == "EDGES"][0]
        n_edges = sum(1 for l in lines[edges + 1:faces] if l.strip() and not l.startswith("//"))
        new = data.draw(st.integers(-n_edges, n_edges).filter(lambda e: e != 0 and str(e) != parts[j]))
        parts[j] = str(new)
        lines[i] = " ".join(parts)
        text = "\n".join(lines) + "\n"
    else:  # a body area that does not fit: scaled, zero or negative
        vol = [i for i, l in enumerate(lines) if "VOLUME" in l]
        i = data.draw(st.sampled_from(vol))
        factor = data.draw(st.one_of(st.floats(1.01, 5), st.floats(0, 0.99), st.floats(-5, -0.01)))
        lines[i] = re.sub(r"VOLUME\s+(\S+)", lambda m: f"VOLUME {float(m.group(1)) * factor!r}", lines[i])
        text = "\n".join(lines) + "\n"
    fe = WORK / "bad.fe"
    fe.write_text(text)
    assert_refused(["foam", "relax", fe, "--out", WORK / "foam-out.nc"], WORK / "foam-out.nc")


# ------------------------------------------------------------------------------- calibration files
CAL = {"G": 0.42, "sigma_y": 0.15, "c": 1.25, "chi": 8.3, "R": 1.0, "lambda_mean": 0.3}


@SETTINGS
@given(data=st.data())
def test_bad_calibration_files(data):
    values = dict(CAL)
    units = {k: CALIBRATION_VARIABLES[k] for k in values}
    if data.draw(st.booleans()):  # missing variables
        for k in data.draw(st.lists(st.sampled_from(["G", "chi", "c"]), min_size=1, unique=True)):
            values.pop(k)
    else:  # wrong units on one variable
        k = data.draw(st.sampled_from(sorted(values)))
        units[k] = data.draw(st.text(max_size=8).filter(lambda u: u != CALIBRATION_VARIABLES[k]))
    xr.Dataset({k: ((), v, {"units": units[k]}) for k, v in values.items()}).to_netcdf(WORK / "cal.nc")
    d = {k: v for k, v in BASE.items() if k != "material"}
    d["calibration"] = str(WORK / "cal.nc")
    scene = WORK / "cal-scene.toml"
    scene.write_text(scene_text(d))
    assert_refused(["lattice", scene, "--out", WORK / "cal-out.nc"], WORK / "cal-out.nc")


# ------------------------------------------------------------------------------ command-line values
words = st.one_of(st.text(alphabet="abcxyz-_.", min_size=1, max_size=5), st.just("nan"), st.just("inf"),
                  st.just("-inf"), st.just(""))


@st.composite
def bad_command_lines(draw, fe, scene):
    out = WORK / "cli-out.nc"
    door = draw(st.sampled_from(["lattice-seed", "lattice-ck-every", "lattice-ck-seconds", "bubbles",
                                 "polydispersity", "relax-lc", "relax-tol", "creep-until", "creep-stress",
                                 "shear-step", "study-scale"]))
    neg = st.integers(max_value=-1).map(str)
    if door == "lattice-seed":
        return ["lattice", scene, "--out", out, "--seed", draw(st.one_of(neg, words))]
    if door == "lattice-ck-every":
        return ["lattice", scene, "--out", out, "--checkpoint", WORK / "x.ck", "--checkpoint-every",
                draw(st.one_of(st.integers(max_value=0).map(str), words, st.floats(0.1, 9).map(str)))]
    if door == "lattice-ck-seconds":
        return ["lattice", scene, "--out", out, "--checkpoint", WORK / "x.ck", "--checkpoint-seconds",
                draw(st.one_of(st.floats(max_value=0).map(str), words))]
    if door == "bubbles":
        return ["foam", "generate", "--out", out, "--bubbles",
                draw(st.one_of(st.integers(max_value=9).map(str), st.integers(min_value=1_000_001).map(str), words))]
    if door == "polydispersity":
        return ["foam", "generate", "--out", out, "--areas", "polydisperse", "--polydispersity",
                draw(st.one_of(st.floats(max_value=-1e-6).map(str), st.floats(min_value=10.001).map(str), words))]
    if door == "relax-lc":
        return ["foam", "relax", fe, "--out", out, "--lc",
                draw(st.one_of(st.floats(max_value=0).map(str), st.floats(min_value=1).map(str), words))]
    if door == "relax-tol":
        return ["foam", "relax", fe, "--out", out, "--tol",
                draw(st.one_of(st.floats(max_value=0).map(str), st.floats(min_value=1e-3).map(str), words))]
    if door == "creep-until":
        return ["foam", "creep", fe, "--stress", "0.01", "--out", out, "--until-bubbles",
                draw(st.one_of(st.integers(max_value=2).map(str), st.integers(min_value=16).map(str), words))]
    if door == "creep-stress":
        return ["foam", "creep", fe, "--until-bubbles", "8", "--out", out, "--stress", draw(words)]
    if door == "shear-step":
        return ["foam", "shear", fe, "--max-strain", "0.1", "--out", out, "--step",
                draw(st.one_of(st.floats(max_value=0).map(str), st.floats(min_value=0.1001).map(str), words))]
    return ["study", "accuracy", "--out", WORK / "study", "--scale", draw(words)]


@SETTINGS
@given(data=st.data())
def test_bad_command_line_values(datafile, data):
    fe = WORK / "good-cli.fe"
    fe.write_text(datafile)
    scene = WORK / "cli-scene.toml"
    scene.write_text(scene_text(BASE))
    argv = data.draw(bad_command_lines(fe, scene))
    assert_refused(argv, WORK / "cli-out.nc")
