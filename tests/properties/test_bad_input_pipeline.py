"""Bad [calibrate] tables at the pipeline's doors (`mesofoam calibrate`, `mesofoam run`): generated
unknown keys and out-of-schema values each give one clear line, exit status 2, and the output folder
keeps exactly what it had (validation happens before any work)."""
import contextlib
import io
import json
import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from mesofoam.calibrate.config import CalibrateConfig
from mesofoam.core.schema import params
from mesofoam.cli import main

pytestmark = pytest.mark.stability
SCHEMA = params(CalibrateConfig)
WORK = Path(tempfile.mkdtemp(prefix="mesofoam-bad-calibrate-"))
PRECIOUS = b"an earlier result\n"
BASE = {"samples": 3, "bubbles": 80, "stress_fractions": [-0.25, 0.0, 0.25], "until_bubbles": 40, "seed": 7}

names = st.from_regex(r"[a-z][a-z_]{0,11}", fullmatch=True)
values = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True), st.booleans(), st.text(max_size=6),
                   st.lists(st.floats(-2, 2), max_size=3))


def _toml(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, (int, str)):
        return json.dumps(v)
    return "[" + ", ".join(_toml(x) for x in v) + "]"


def _bad(key, v) -> bool:
    try:
        return not SCHEMA[key].kind.check(v)
    except Exception:
        return True


@st.composite
def bad_tables(draw):
    d = dict(BASE)
    if draw(st.booleans()):
        d[draw(names.filter(lambda k: k not in SCHEMA))] = draw(values)
    else:
        key = draw(st.sampled_from(sorted(SCHEMA)))
        d[key] = draw(values.filter(lambda v: _bad(key, v)))
    return d


def call(argv):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main([str(a) for a in argv])
        except SystemExit as exc:
            rc = exc.code
    return rc, err.getvalue()


@settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))
@given(d=bad_tables(), command=st.sampled_from(["calibrate", "run"]))
def test_bad_calibrate_tables_are_refused_before_any_work(d, command):
    scene = WORK / "scene.toml"
    scene.write_text("[calibrate]\n" + "".join(f"{json.dumps(k)} = {_toml(v)}\n" for k, v in d.items()))
    out = WORK / "out"
    out.mkdir(exist_ok=True)
    (out / "keep.nc").write_bytes(PRECIOUS)
    before = sorted(p.name for p in out.rglob("*"))
    rc, err = call([command, scene, "--out", out])
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("mesofoam") and "error: " in lines[0], err
    assert "Traceback" not in err
    assert sorted(p.name for p in out.rglob("*")) == before
    assert (out / "keep.nc").read_bytes() == PRECIOUS
