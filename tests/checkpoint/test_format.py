"""Checkpoints hold data only (``mesofoam.core.statefile``): states round-trip exactly; a hostile pickle
(bare, or dressed as the old checkpoint format, or hidden in a .npy member) is refused in one line and
never runs; a truncated, bit-flipped, foreign or other-version checkpoint is refused in one line saying
what to do; a class a run does not allow is never rebuilt."""
import hashlib
import io
import json
import pickle
import textwrap
import zipfile

import numpy as np
import pytest
import scipy.sparse as sp

from mesofoam.cli import main
from mesofoam.core import statefile
from mesofoam.core.checkpoint import RunControl
from mesofoam.core.errors import InputError

LATTICE = """
[lattice]
L = 16
n_events = 3000
sigma = 0.05
seed = 2
series_points = 40
event_table_every = 20
effects = ["coarsening_events", "stress_bias", "elastic_interactions", "yielding", "field_snapshots"]
[lattice.material]
G = 0.42
sigma_y = 0.2
c = 1.25
lambda_mean = 0.3
chi = 8.0
[lattice.elastic_interactions]
fft_backend = "numpy"
[lattice.field_snapshots]
every = 1000
"""


class Hostile:
    """Unpickled, it creates ``marker`` (``open(marker, "a")``): what a pickle can do on loading."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "a"))


def _unpickle_creates(data: bytes, marker) -> bool:
    """The control: unpickle ``data`` here (it is ours) and say whether ``marker`` appeared."""
    assert not marker.exists()
    obj = pickle.loads(data)
    for f in _files(obj):
        f.close()
    return marker.exists()


def _files(obj):
    if isinstance(obj, io.IOBase):
        yield obj
    elif isinstance(obj, dict):
        for v in obj.values():
            yield from _files(v)
    elif isinstance(obj, (list, tuple)):
        for v in obj:
            yield from _files(v)


def _one_line(capsys) -> str:
    err = [ln for ln in capsys.readouterr().err.replace("\r", "\n").splitlines()
           if ln.strip() and not ln.startswith("lattice:")]
    assert len(err) == 1 and err[0].startswith("mesofoam: error: ") and "Traceback" not in err[0], err
    return err[0]


def _zip(members: dict, header_changes=None) -> bytes:
    """A checkpoint made by hand from the documented layout (members, then the header with their SHA-256)."""
    sums = {n: hashlib.sha256(b).hexdigest() for n, b in members.items()}
    head = {"format": "mesofoam-checkpoint", "version": 2, "kind": "lattice", "fingerprint": "f", "count": 1,
            "mesofoam_version": "0", "sha256": sums, **(header_changes or {})}
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as zf:
        for n, b in members.items():
            zf.writestr(n, b)
        zf.writestr("header.json", json.dumps(head))
    return out.getvalue()


@pytest.fixture(scope="module")
def lattice_ck(tmp_path_factory):
    """A scene and a real lattice checkpoint of it (its bytes)."""
    d = tmp_path_factory.mktemp("fmt")
    scene = d / "s.toml"
    scene.write_text(textwrap.dedent(LATTICE))
    ck = d / "run.ck"
    assert main(["lattice", str(scene), "--out", str(d / "o.nc"), "--checkpoint", str(ck),
                 "--checkpoint-every", "1000", "--no-progress"]) == 0
    return scene, ck.read_bytes()


def _lattice_args(scene, tmp_path):
    ck = tmp_path / "run.ck"
    return ck, ["lattice", str(scene), "--out", str(tmp_path / "o.nc"), "--checkpoint", str(ck),
                "--checkpoint-every", "1000", "--no-progress"]


# ------------------------------------------------------------------------------------------- hostile
@pytest.mark.parametrize("protocol", [0, 2, pickle.HIGHEST_PROTOCOL])
@pytest.mark.parametrize("dress", ["bare", "old-format"])
def test_a_hostile_pickle_is_refused_in_one_line_and_never_runs(lattice_ck, tmp_path, capsys, protocol, dress):
    scene, _ = lattice_ck
    marker = tmp_path / "MARKER"
    payload = Hostile(marker)
    if dress == "old-format":  # what a checkpoint of format 1 looked like, its state replaced
        payload = {"magic": "mesofoam-checkpoint", "version": 1, "kind": "lattice", "fingerprint": "x",
                   "count": 1000, "state": payload}
    data = pickle.dumps(payload, protocol=protocol)
    ck, args = _lattice_args(scene, tmp_path)
    ck.write_bytes(data)
    assert main(args) == 2
    line = _one_line(capsys)
    assert f"cannot read checkpoint {ck}" in line and "delete it" in line
    if protocol >= 2:  # a pickle says so in its first byte
        assert "never loaded because a pickle can run code" in line
        assert ("old pickle format" in line) == (dress == "old-format")
    assert not marker.exists() and not (tmp_path / "o.nc").exists()
    assert ck.read_bytes() == data  # left as it was, for its owner to look at
    assert _unpickle_creates(data, marker)  # and it was hostile indeed


def test_a_pickle_inside_an_npy_member_is_never_unpickled(tmp_path):
    marker = tmp_path / "MARKER"
    buf = io.BytesIO()
    np.save(buf, np.array([Hostile(marker)], dtype=object), allow_pickle=True)  # .npy of an object array
    state = json.dumps({"types": [], "tree": {"x": {"$array": 0}}}).encode()
    ck = tmp_path / "run.ck"
    ck.write_bytes(_zip({"state.json": state, "arrays/0.npy": buf.getvalue()}))
    with pytest.raises(InputError, match="inconsistent content .*allow_pickle=False.*delete it"):
        RunControl(ck, every=1, kind="lattice", fingerprint="f").load()
    assert not marker.exists()
    np.load(io.BytesIO(buf.getvalue()), allow_pickle=True)[0].close()  # the control: it was hostile
    assert marker.exists()


@pytest.mark.parametrize("name", ["builtins.open", "os.system", "subprocess.Popen",
                                  "mesofoam.calibrate.foam.coarsen.Coarsening"])
def test_a_class_the_run_does_not_allow_is_never_rebuilt(tmp_path, name):
    """Class names are looked up in the run's list only: a lattice checkpoint allows none, not even
    a class of the bubble scale."""
    tree = {"$obj": 0, "$id": 0, "state": {"args": ["touch", str(tmp_path / "MARKER")]}}
    ck = tmp_path / "run.ck"
    ck.write_bytes(_zip({"state.json": json.dumps({"types": [name], "tree": tree}).encode()}))
    with pytest.raises(InputError, match=f"holds an object of class '{name}', which a checkpoint of this run "
                                         "may not hold; delete it"):
        RunControl(ck, every=1, kind="lattice", fingerprint="f").load()
    assert not (tmp_path / "MARKER").exists()


# ------------------------------------------------------------------------------- damaged and foreign
@pytest.mark.parametrize("keep", [0.0, 0.3, 0.9, 0.999])
def test_a_truncated_checkpoint_is_refused_with_what_to_do(lattice_ck, tmp_path, capsys, keep):
    scene, data = lattice_ck
    ck, args = _lattice_args(scene, tmp_path)
    ck.write_bytes(data[:int(keep * len(data))] if keep else b"")
    assert main(args) == 2
    line = _one_line(capsys)
    assert f"cannot read checkpoint {ck}" in line
    assert ("damaged or truncated" in line or "not a zip archive" in line) and "delete it" in line
    assert not (tmp_path / "o.nc").exists()


def test_every_bit_flip_is_refused_or_harmless(lattice_ck, tmp_path):
    """A bit flipped at any of 600 places: refused in one line, or (in zip bookkeeping nothing reads,
    e.g. a time stamp) the state read is the very state written. Every flip inside a member is refused."""
    _, data = lattice_ck
    ck = tmp_path / "run.ck"
    ck.write_bytes(data)
    control = RunControl(ck, every=1, kind="lattice", fingerprint=json.loads(_member(data, "header.json"))["fingerprint"])
    ref = statefile.dumps({"kind": "lattice", "fingerprint": control.fingerprint, "count": 0}, control.load())
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        inside = [(i.header_offset + 30 + len(i.filename), i.file_size) for i in zf.infolist()]
    rng = np.random.default_rng(0)
    places = np.unique(np.concatenate([rng.integers(0, len(data), 500),
                                       [o + rng.integers(0, n) for o, n in inside for _ in range(8)]]))
    refused = 0
    for k in places:
        bad = bytearray(data)
        bad[k] ^= 1 << int(rng.integers(0, 8))
        ck.write_bytes(bytes(bad))
        try:
            st = control.load()
        except InputError as exc:
            msg = str(exc)
            assert "\n" not in msg and "delete it" in msg and str(ck) in msg, msg
            refused += 1
            continue
        assert not any(o <= k < o + n for o, n in inside), f"a flip at byte {k}, inside a member, was read"
        assert statefile.dumps({"kind": "lattice", "fingerprint": control.fingerprint, "count": 0}, st) == ref
    assert refused > 0.8 * len(places)


def _member(data: bytes, name: str) -> bytes:
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        return zf.read(name)


def _rewrite(data: bytes, **header) -> bytes:
    """The checkpoint ``data`` with header fields changed (a sound zip: only the values differ)."""
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(data)) as src, zipfile.ZipFile(out, "w") as dst:
        for i in src.infolist():
            blob = src.read(i)
            if i.filename == "header.json":
                blob = json.dumps({**json.loads(blob), **header}).encode()
            dst.writestr(i.filename, blob)
    return out.getvalue()


@pytest.mark.parametrize("version", [1, 3, "2"])
def test_a_checkpoint_of_another_format_version_is_refused_with_what_to_do(lattice_ck, tmp_path, capsys, version):
    scene, data = lattice_ck
    ck, args = _lattice_args(scene, tmp_path)
    ck.write_bytes(_rewrite(data, version=version, mesofoam_version="9.9"))
    assert main(args) == 2
    line = _one_line(capsys)
    assert f"checkpoint format version {version!r} (mesofoam 9.9)" in line
    assert "this mesofoam reads version 2: resume with mesofoam 9.9, or delete it" in line


def test_a_payload_that_does_not_match_its_checksum_is_refused(lattice_ck, tmp_path, capsys):
    """A sound zip whose state was changed after the header was written (zip CRCs right, SHA-256 not)."""
    scene, data = lattice_ck
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(data)) as src, zipfile.ZipFile(out, "w") as dst:
        for i in src.infolist():
            blob = src.read(i)
            if i.filename == "state.json":  # the run set back by 1000 events
                doc = json.loads(blob)
                doc["tree"]["done"] -= 1000
                blob = json.dumps(doc).encode()
            dst.writestr(i.filename, blob)
    ck, args = _lattice_args(scene, tmp_path)
    ck.write_bytes(out.getvalue())
    assert main(args) == 2
    assert "damaged (state.json does not match its SHA-256 checksum); delete it" in _one_line(capsys)


def _restate(data: bytes, change) -> bytes:
    """The checkpoint ``data`` with its state.json changed by ``change(doc)`` and its checksum made right:
    a well-formed checkpoint crafted by hand."""
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(data)) as src, zipfile.ZipFile(out, "w") as dst:
        doc = json.loads(src.read("state.json"))
        change(doc)
        blob = json.dumps(doc).encode()
        head = json.loads(src.read("header.json"))
        head["sha256"]["state.json"] = hashlib.sha256(blob).hexdigest()
        for i in src.infolist():
            dst.writestr(i.filename, {"state.json": blob, "header.json": json.dumps(head).encode()}.get(
                i.filename, src.read(i)))
    return out.getvalue()


@pytest.mark.parametrize("change", [
    lambda d: d["tree"].pop("field"),
    lambda d: d["tree"].update(field=0.0),  # would broadcast over the field
    lambda d: d["tree"]["recorder"]["series"].update(time=[1.0]),
    lambda d: d["tree"]["effects"].pop(),
    lambda d: d.update(tree=[1, 2]),
], ids=["no-field", "scalar-field", "series-not-arrays", "an-effect-short", "not-a-dict"])
def test_a_crafted_lattice_state_that_does_not_fit_is_one_line(lattice_ck, tmp_path, capsys, change):
    scene, data = lattice_ck
    ck, args = _lattice_args(scene, tmp_path)
    ck.write_bytes(_restate(data, change))
    assert main(args) == 2
    assert "state does not fit this lattice run" in _one_line(capsys) and not (tmp_path / "o.nc").exists()


def test_a_crafted_creep_state_that_does_not_fit_is_one_line(tmp_path, capsys):
    fe, out, ck = tmp_path / "f.fe", tmp_path / "o.nc", tmp_path / "run.ck"
    assert main(["foam", "generate", "--bubbles", "20", "--seed", "3", "--out", str(fe)]) == 0
    args = ["foam", "creep", str(fe), "--stress", "0.02", "--until-bubbles", "17", "--out", str(out),
            "--checkpoint", str(ck), "--checkpoint-every", "2"]
    assert main(args) == 0
    good = ck.read_bytes()
    capsys.readouterr()
    for change in (lambda d: d["tree"].update(run=1), lambda d: d["tree"].update(frames="x"),
                   lambda d: d["tree"]["run"]["state"].update(records=None)):
        ck.write_bytes(_restate(good, change))
        assert main(args) == 2
        line = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("mesofoam:")]
        assert len(line) == 1 and "its state does not fit this foam creep run" in line[0], line


def test_a_checkpoint_of_another_kind_or_a_foreign_zip_is_refused(lattice_ck, tmp_path, capsys):
    scene, data = lattice_ck
    ck, args = _lattice_args(scene, tmp_path)
    ck.write_bytes(_rewrite(data, kind="foam creep"))
    assert main(args) == 2
    assert "is of a 'foam creep' run, not of this 'lattice' run; delete it" in _one_line(capsys)
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as zf:
        zf.writestr("notes.txt", "hello")
    ck.write_bytes(out.getvalue())
    assert main(args) == 2
    assert "not a mesofoam checkpoint (no header.json); delete it" in _one_line(capsys)


def test_a_compressed_member_is_refused(tmp_path):
    """Members are stored as written: a compressed one (a zip bomb, say) is never inflated."""
    data = _zip({"state.json": json.dumps({"types": [], "tree": {"x": "a" * 10000}}).encode()})
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(data)) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for i in src.infolist():
            dst.writestr(i.filename, src.read(i))
    ck = tmp_path / "run.ck"
    ck.write_bytes(out.getvalue())
    with pytest.raises(InputError, match="compressed or oversized members"):
        RunControl(ck, every=1, kind="lattice", fingerprint="f").load()
    ck.write_bytes(data)  # the same, stored: read
    assert RunControl(ck, every=1, kind="lattice", fingerprint="f").load() == {"x": "a" * 10000}


# ------------------------------------------------------------------------------------- round trips
class Thing:
    """A plain class allowed in a test's checkpoints."""


def _same(a, b, path="state", seen=None):
    """a and b equal, of the same types all the way down (arrays: dtype, shape, bits)."""
    assert type(a) is type(b), f"{path}: {type(a)} != {type(b)}"
    seen = set() if seen is None else seen
    if (id(a), id(b)) in seen:
        return
    seen.add((id(a), id(b)))
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), path
    elif isinstance(a, np.generic):
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), path
    elif sp.issparse(a):
        for k in ("data", "indices", "indptr"):
            _same(getattr(a, k), getattr(b, k), f"{path}.{k}", seen)
        assert a.shape == b.shape
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{path}[{i}]", seen)
    elif isinstance(a, dict):
        assert list(a) == list(b), path
        for k in a:
            _same(a[k], b[k], f"{path}[{k!r}]", seen)
    elif isinstance(a, (set, frozenset)):
        assert a == b, path
    elif isinstance(a, float) and np.isnan(a):
        assert np.isnan(b), path
    elif isinstance(a, (type(None), bool, int, float, str, bytes)):
        assert a == b, path
    else:
        _same(a.__getstate__(), b.__getstate__(), f"{path}<{type(a).__name__}>", seen)


def _round_trip(state, types=()):
    """The state read back from its checkpoint file (written by ``statefile.write``, as ``dumps`` makes it)."""
    import tempfile

    header = {"kind": "k", "fingerprint": "f", "count": 3}
    with tempfile.TemporaryDirectory() as d:
        path = f"{d}/run.ck"
        statefile.write(path, header, state, types)
        with open(path, "rb") as fh:
            assert fh.read() == statefile.dumps(header, state, types)
        return statefile.read(path, types)[1]


def test_every_kind_of_value_round_trips_exactly():
    t = Thing()
    t.shared = np.arange(5.0)
    t.me = t
    state = {
        "ints": [0, -1, 2 ** 128 + 1, True, False, None], "floats": [0.1, -0.0, float("inf"), float("-inf"), float("nan"), 1e-308],
        "str": "é$\x00", "bytes": b"\x00\xff", "tuple": (1, (2, "a")), "set": {1, 2}, "fz": frozenset({3}),
        "keys": {frozenset({1, 2, 3, 4}): 2, 5: "x", "$tag": 1, (1, 2): None},
        "np": [np.float64(0.1), np.float32(np.nan), np.int64(-3), np.uint8(7), np.bool_(True), np.complex128(1 - 2j)],
        "arrays": [np.zeros((0, 3)), np.array(2.5), np.arange(12, dtype=np.int32).reshape(3, 4)[:, ::2],
                   np.array([True, False]), np.float32([1.5, np.nan]), np.array(["ab", "c"])],
        "csc": sp.random(6, 5, density=0.4, random_state=1, format="csc"), "csr": sp.csr_array(np.eye(3)),
        "obj": t, "again": t, "its array": t.shared,
    }
    got = _round_trip(state, (Thing,))
    _same(state, got)
    assert got["obj"] is got["again"] and got["obj"].me is got["obj"] and got["its array"] is got["obj"].shared
    with pytest.raises(TypeError, match="may not hold a .*Thing"):
        statefile.dumps({}, {"x": Thing()})
    with pytest.raises(TypeError, match="object array"):
        statefile.dumps({}, {"x": np.array([None], dtype=object)})


def test_the_lattice_state_round_trips_exactly(tmp_path):
    from mesofoam.lattice.effects import build_effects
    from mesofoam.lattice.config import RunConfig
    from mesofoam.lattice.engine import Engine
    from mesofoam.lattice.params import LatticeParams

    eff = build_effects(["coarsening_events", "stress_bias", "elastic_interactions", "yielding", "field_snapshots"],
                        {"elastic_interactions": {"fft_backend": "numpy"}, "field_snapshots": {"every": 500}})
    e = Engine(RunConfig(L=16, n_events=2000, sigma=0.05, seed=3, series_points=50, event_table_every=7),
               LatticeParams(G=0.42, c=1.25, lambda_mean=0.3, chi=8.0, sigma_y=0.12), eff)
    got = {}

    class Keep:  # the state the engine hands over at its last block
        def load(self):
            return None

        def step(self, count, state_fn):
            got["state"] = state_fn()
            return False

    e.run(Keep())
    st = got["state"]
    assert st["effects"][-1] and st["effects"][-2]["n_yield"] > 0  # snapshots and yield events in it
    _same(st, _round_trip(st))


def test_the_creep_run_round_trips_exactly(tmp_path):
    """The whole Coarsening: foam and box, frozen parameters, RunState with its ping-pong dict keyed by
    frozensets, Records (T1s, T2s, series), the anchor factorisation's matrix, the effects; and frames."""
    from mesofoam.calibrate.creep import check_state, checkpoint_types, creep
    from mesofoam.calibrate.effects import DEFAULT, FramesOptions, build_effects
    from mesofoam.calibrate.foam.generate import voronoi_foam

    effects = build_effects([*DEFAULT, "frames"], (("frames", FramesOptions(0.2)),))
    run = creep(voronoi_foam(20, 1, areas="voronoi"), 0.02, 12, effects=effects)
    assert run.t1s and run.t2s and run.state.flips and run.lin.anchor is not None
    assert len(effects[-1].recorder) > 2  # the frames effect, inside the run, with its frames
    state = {"run": run, "sigma_y": None}
    got = _round_trip(state, checkpoint_types())
    _same(state, got)
    check_state(got)
    assert got["run"].observers[-1].recorder.info == effects[-1].recorder.info
    assert all(type(k) is frozenset for k in got["run"].state.flips)
    assert got["run"].lin.anchor.solve(np.ones(run.lin.anchor.A.shape[0])) is not None  # factorised again
    with pytest.raises(TypeError, match="may not hold a .*Coarsening"):  # no types: no objects
        statefile.dumps({}, state)


def test_a_checkpoint_opens_with_numpy_without_pickle(lattice_ck, tmp_path):
    """The documented promise: ``numpy.load(FILE, allow_pickle=False)`` reads every member."""
    _, data = lattice_ck
    ck = tmp_path / "run.ck"
    ck.write_bytes(data)
    with np.load(ck, allow_pickle=False) as z:
        head = json.loads(z["header.json"])
        assert head["format"] == "mesofoam-checkpoint" and head["version"] == 2 and head["kind"] == "lattice"
        arrays = [z[n] for n in z.files if n.startswith("arrays/")]
    assert len(arrays) == len(head["sha256"]) - 1 and any(a.shape == (2, 16, 16) for a in arrays)


# ------------------------------------------------------------- what ensembles and sweeps resume from
def test_an_ensemble_resumes_only_from_netcdf_and_a_pickle_there_never_runs(tmp_path):
    """A calibration's ensemble resumes from its finished runs, netCDF files read by netCDF4: a pickle
    put in their place is refused in one line, and never unpickled."""
    from mesofoam.calibrate.config import CalibrateConfig
    from mesofoam.calibrate.ensemble import run_ensemble
    from mesofoam.core.parallel import SerialClient

    def no_creep(spec):
        raise AssertionError("no creep run may start before the saved ones are read")

    cfg = CalibrateConfig(samples=2, bubbles=20, stress_fractions=(0.0,), until_bubbles=16, seed=4)
    ramps = lambda spec: {"G": 0.4, "sigma_y": 0.2, "sigma_y_err": 0.01}  # noqa: E731
    marker = tmp_path / "MARKER"
    data = pickle.dumps(Hostile(marker))
    for name in ("ramps.nc", "sample000_stress00.nc"):
        runs = tmp_path / name.split(".")[0]
        if name != "ramps.nc":  # the ramps done and saved, a creep run's file replaced
            with pytest.raises(AssertionError, match="no creep run"):
                run_ensemble(cfg, client=SerialClient(), runs_dir=runs, shear_fn=ramps, creep_fn=no_creep,
                             progress=lambda m: None)
        runs.mkdir(exist_ok=True)
        (runs / name).write_bytes(data)
        with pytest.raises(InputError, match=f"cannot read {runs / name} as a netCDF Dataset"):
            run_ensemble(cfg, client=SerialClient(), runs_dir=runs, shear_fn=ramps, creep_fn=no_creep,
                         progress=lambda m: None)
        assert not marker.exists()
    assert _unpickle_creates(data, marker)


def test_a_sweep_runs_a_task_again_whose_result_is_a_pickle_and_never_unpickles_it(tmp_path):
    from mesofoam.core.parallel import SerialClient
    from mesofoam.scene import load
    from mesofoam.sweep import run_sweep, tasks

    scene = tmp_path / "s.toml"
    scene.write_text(textwrap.dedent(LATTICE).replace("L = 16", "L = 8").replace("n_events = 3000", "n_events = 500")
                     + '[sweep]\nseeds = 1\n[sweep.grid]\n"lattice.sigma" = [0.02, 0.05]\n')
    sc = load(scene)
    out, marker = tmp_path / "out", tmp_path / "MARKER"
    first = out / "tasks" / f"{tasks(sc)[0].key}.nc"
    first.parent.mkdir(parents=True)
    data = pickle.dumps(Hostile(marker))
    first.write_bytes(data)
    ds, failures = run_sweep(sc, out, client=SerialClient(), progress=False, quiet=True)
    assert not failures and bool(ds.done.all())
    assert not marker.exists() and first.read_bytes()[:4] == b"\x89HDF"  # run again, written as netCDF
    assert _unpickle_creates(data, marker)
