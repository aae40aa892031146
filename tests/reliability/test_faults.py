"""Faults a trusted simulation survives (docs/reliability.md): a full disk or a read-only folder during a
write, two processes on one output, a lock left by a dead process, an impossible size (a lattice, a creep
run, a calibration or a sweep whose workers would not fit together), a calibration file
that is not one, a Dask worker killed during a calibration or a sweep. Each: one line, exit status 2 (or the same
result), nothing already written damaged."""
import dataclasses
import errno
import hashlib
import os
import resource
import signal
import subprocess
import sys
import tempfile
import textwrap
import threading
import tracemalloc

import numpy as np
import pytest
import xarray as xr

from mesofoam.calibrate.config import run_bytes
from mesofoam.cli import main
from mesofoam.core import lock as lockmod
from mesofoam.core import resources
from mesofoam.core.checkpoint import RunControl
from mesofoam.lattice.memory import estimate_bytes
from mesofoam.pipeline import run_lattice
from mesofoam.scene import load
from mesofoam.sweep import run_serial, run_sweep, tasks

SCENE = """
[lattice]
L = 16
n_events = 2000
sigma = 0.05
series_points = 60
effects = ["coarsening_events", "stress_bias", "mean_field"]
[lattice.material]
G = 0.42
chi = 5.0
sigma_y = 0.2
"""


@pytest.fixture
def scene(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(textwrap.dedent(SCENE))
    return p


def _one_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    errs = [ln for ln in err if ln.startswith("mesofoam:")]
    assert len(errs) == 1 and "Traceback" not in "\n".join(err), err
    return errs[0]


@pytest.mark.parametrize("fault, where", [(errno.ENOSPC, "fsync"), (errno.EROFS, "mkstemp"),
                                          (errno.EACCES, "replace")])
def test_a_failing_write_is_one_line_and_keeps_the_old_file(scene, tmp_path, capsys, monkeypatch, fault, where):
    out = tmp_path / "o.nc"
    assert main(["lattice", str(scene), "--out", str(out), "--no-progress"]) == 0
    before = out.read_bytes()

    def boom(*a, **k):
        raise OSError(fault, os.strerror(fault))

    target = {"fsync": (os, "fsync"), "mkstemp": (tempfile, "mkstemp"), "replace": (os, "replace")}[where]
    monkeypatch.setattr(*target, boom)
    capsys.readouterr()
    assert main(["lattice", str(scene), "--out", str(out), "--seed", "9", "--no-progress"]) == 2
    line = _one_line(capsys)
    assert f"cannot write {out}: {os.strerror(fault)}" in line and "unchanged" in line
    monkeypatch.undo()
    assert out.read_bytes() == before  # the earlier result, intact
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".o.nc.")]  # no temporary left


def _limited(nbytes):
    """For ``subprocess.run(preexec_fn=…)``: files of the process may not grow past ``nbytes`` (a write past
    it fails with EFBIG inside whatever library makes it, as on a disk that fills up)."""
    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails instead of killing the process
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))
    return limit


def _cli(scene, *args, limit):
    """``mesofoam lattice SCENE --no-progress ARGS`` in a process whose files are limited (``_limited``)."""
    return subprocess.run([sys.executable, "-m", "mesofoam", "lattice", str(scene), "--no-progress", *args],
                          capture_output=True, text=True, preexec_fn=limit)


def test_a_write_that_fails_inside_the_netcdf_library_is_one_line_and_keeps_the_old_file(scene, tmp_path):
    """A real failed write(2) in the middle of the netCDF file (the library says only ``HDF error``)."""
    scene.write_text(scene.read_text().replace("n_events = 2000", "n_events = 20000"))
    out = tmp_path / "o.nc"
    assert main(["lattice", str(scene), "--out", str(out), "--no-progress"]) == 0
    before = out.read_bytes()
    assert len(before) > 200_000
    r = _cli(scene, "--out", str(out), "--seed", "9", limit=_limited(50_000))
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.strip() == f"mesofoam: error: cannot write {out}: NetCDF: HDF error (is the disk full?); " \
                               "the earlier file there is unchanged"
    assert out.read_bytes() == before and not [p for p in tmp_path.iterdir() if p.name.startswith(".o.nc.")]


def test_a_checkpoint_write_that_fails_keeps_the_previous_checkpoint(scene, tmp_path):
    """Checkpoints grow with the records: the first ones fit, a later write fails (EFBIG, as ENOSPC): one
    line, exit 2, the previous checkpoint intact; resumed from it, the run is the plain run bit for bit."""
    scene.write_text(scene.read_text().replace("n_events = 2000", "n_events = 20000")
                     .replace('"mean_field"', '"elastic_interactions"'))
    ck, every = tmp_path / "run.ck", ["--checkpoint-every", "2000"]
    assert main(["lattice", str(scene), "--out", str(tmp_path / "plain.nc"), "--no-progress"]) == 0
    r = _cli(scene, "--out", str(tmp_path / "o.nc"), "--checkpoint", str(ck), *every, limit=_limited(300_000))
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.strip() == f"mesofoam: error: cannot write {ck}: File too large; the earlier file there is unchanged"
    assert not (tmp_path / "o.nc").exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".run.ck.")]
    assert main(["lattice", str(scene), "--out", str(tmp_path / "o.nc"), "--checkpoint", str(ck), *every,
                 "--no-progress"]) == 0
    a, b = (xr.open_dataset(tmp_path / f).load() for f in ("plain.nc", "o.nc"))
    assert 2000 <= b.attrs["resumed_from_events"] < 20000
    xr.testing.assert_identical(a.drop_attrs(), b.drop_attrs())


def test_two_processes_on_one_output_folder(scene, tmp_path, capsys):
    out = tmp_path / "run"
    with lockmod.lock(out):  # another process holds it: this one, alive
        capsys.readouterr()
        assert main(["run", str(scene), "--out", str(out), "--no-progress"]) == 2
        line = _one_line(capsys)
        assert f"{out} is in use by process {os.getpid()}" in line
    assert main(["run", str(scene), "--out", str(out), "--no-progress"]) == 0  # free again
    assert not (out / lockmod.NAME).exists()


def test_a_dead_processs_lock_is_taken_over(scene, tmp_path, capsys):
    out = tmp_path / "run"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out.mkdir()
    (out / lockmod.NAME).write_text('{"pid": %d, "host": "%s", "started": "then"}'
                                    % (dead.pid, __import__("socket").gethostname()))
    assert main(["run", str(scene), "--out", str(out), "--no-progress"]) == 0
    assert f"taking over the lock of process {dead.pid}, which no longer runs" in capsys.readouterr().err


def test_a_killed_process_not_yet_reaped_does_not_hold_its_lock(tmp_path):
    """A process killed with SIGKILL stays a zombie until its parent reaps it; it runs no more, so its
    lock is taken over (found when a killed `mesofoam calibrate` blocked the next one)."""
    zombie = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        zombie.send_signal(signal.SIGKILL)
        os.waitid(os.P_PID, zombie.pid, os.WEXITED | os.WNOWAIT)  # dead, and still not reaped
        assert open(f"/proc/{zombie.pid}/stat").read().rsplit(")", 1)[1].split()[0] == "Z"
        out = tmp_path / "run"
        out.mkdir()
        (out / lockmod.NAME).write_text('{"pid": %d, "host": "%s", "started": "then"}'
                                        % (zombie.pid, __import__("socket").gethostname()))
        said = []
        with lockmod.lock(out, say=said.append):
            assert said == [f"mesofoam: {out}: taking over the lock of process {zombie.pid}, which no longer runs"]
    finally:
        zombie.wait()


def test_a_checkpoint_is_locked_too(scene, tmp_path, capsys):
    ck = tmp_path / "run.ck"
    with lockmod.lock(ck):
        capsys.readouterr()
        assert main(["lattice", str(scene), "--out", str(tmp_path / "o.nc"), "--checkpoint", str(ck),
                     "--checkpoint-every", "500", "--no-progress"]) == 2
        assert "is in use by process" in _one_line(capsys)
    assert not (tmp_path / "o.nc").exists()


def test_impossible_sizes_are_refused_before_work(tmp_path, capsys):
    big = tmp_path / "big.toml"
    big.write_text(SCENE.replace("L = 16", "L = 200000").replace('"mean_field"', '"elastic_interactions"'))
    assert main(["lattice", str(big), "--out", str(tmp_path / "x.nc")]) == 2
    line = _one_line(capsys)
    assert "needs about" in line and "GiB of memory" in line and "available" in line
    assert not (tmp_path / "x.nc").exists()


def test_the_memory_estimate_covers_a_run_whose_records_dominate(tmp_path):
    """Snapshots and an event table of every event, with checkpoints: the memory the run allocates (numpy
    arrays included, traced after a warm-up) stays below the estimate less its fixed 50 MB for the
    interpreter, and the estimate is not far above it (records held twice: as recorded and as the Dataset
    or checkpoint state made from them)."""

    scene = tmp_path / "s.toml"
    scene.write_text(SCENE.replace("L = 16", "L = 128").replace("n_events = 2000", "n_events = 40000")
                     .replace('"mean_field"]', '"elastic_interactions", "field_snapshots"]\nevent_table_every = 1\n'
                              '[lattice.field_snapshots]\nevery = 400'))
    lat = load(scene).lattice
    need = estimate_bytes(lat.run, lat.effects) - 50e6
    run_lattice(dataclasses.replace(lat, run=dataclasses.replace(lat.run, n_events=1000)), None)  # compiled
    tracemalloc.start()
    try:
        ds, _ = run_lattice(lat, None, control=RunControl(tmp_path / "run.ck", 4000, kind="lattice"))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert ds.sizes["snapshot"] == 100 and ds.sizes["event"] == 40000
    assert peak < need < 1.5 * peak, (peak, need)


def _memory(monkeypatch, nbytes):
    """The memory available made small (``core.resources.available_memory``)."""
    monkeypatch.setattr(resources, "available_memory", lambda: float(nbytes))


def test_a_creep_run_larger_than_memory_is_refused(tmp_path, capsys, monkeypatch):
    fe, out = tmp_path / "f.fe", tmp_path / "o.nc"
    assert main(["foam", "generate", "--bubbles", "30", "--seed", "3", "--out", str(fe)]) == 0
    _memory(monkeypatch, 0.9 * run_bytes(30))
    capsys.readouterr()
    assert main(["foam", "creep", str(fe), "--stress", "0.02", "--until-bubbles", "12", "--out", str(out)]) == 2
    assert "a creep run of 30 bubbles needs about" in _one_line(capsys) and not out.exists()


def test_a_calibration_whose_workers_would_not_fit_together_is_refused(tmp_path, capsys, monkeypatch):
    scene = tmp_path / "s.toml"
    scene.write_text("[calibrate]\nbubbles = 30\nuntil_bubbles = 10\nfigures = false\n")
    _memory(monkeypatch, 1.5 * run_bytes(30))  # one run fits, two at once do not
    assert main(["calibrate", str(scene), "--out", str(tmp_path / "cal"), "--workers", "2", "--no-progress"]) == 2
    line = _one_line(capsys)
    assert "a calibration of 30-bubble foams needs about" in line and "(2 at once" in line
    assert not list(tmp_path.glob("cal/**/*.nc"))


def test_a_sweep_whose_workers_would_not_fit_together_is_refused(scene, tmp_path, capsys, monkeypatch):
    pytest.importorskip("dask.distributed")

    scene.write_text(scene.read_text() + '[sweep]\nseeds = 2\n[sweep.grid]\n"lattice.L" = [8, 16]\n')
    sc = load(scene)
    biggest = max(estimate_bytes(sc.at(t.point).lattice.run, sc.at(t.point).lattice.effects) for t in tasks(sc))
    _memory(monkeypatch, 1.5 * biggest)
    assert main(["sweep", str(scene), "--out", str(tmp_path / "sw"), "--workers", "2", "--no-progress"]) == 2
    line = _one_line(capsys)
    assert "the sweep's largest task" in line and "(2 at once" in line
    assert not list(tmp_path.glob("sw/**/*.nc"))


CAL_SCENE = (SCENE.replace("[lattice]\n", '[lattice]\ncalibration = "x.nc"\n')  # every value given in the scene too
             .replace("chi = 5.0", "chi = 5.0\nc = 1.5\nR = 1.0\nlambda_mean = 0.5"))


@pytest.mark.parametrize("command", [["lattice"], ["run"], ["sweep", "--workers", "1"]])
def test_a_calibration_file_that_is_not_one_is_refused_and_never_recorded(tmp_path, capsys, command):
    bad = tmp_path / "x.nc"
    bad.write_bytes(b"not a netCDF file at all\n" * 10)
    scene = tmp_path / "s.toml"
    scene.write_text(CAL_SCENE + ('[sweep]\n[sweep.grid]\n"lattice.L" = [8]\n' if command[0] == "sweep" else ""))
    out = tmp_path / "o"
    assert main([command[0], str(scene), "--out", str(out), "--no-progress", *command[1:]]) == 2
    line = _one_line(capsys)
    assert "lattice.calibration" in line and "cannot read" in line and str(bad) in line
    assert not list(tmp_path.glob("o*")) and not list(tmp_path.glob("o/**/*.nc"))


def test_provenance_names_the_calibration_file_read_with_the_sha256_of_its_bytes(tmp_path):
    cal = tmp_path / "x.nc"
    xr.Dataset({"G": ((), 0.5, {"units": "T/sqrt(A)"}), "c": ((), 1.25, {"units": "1"}),
                "chi": ((), 6.0, {"units": "sqrt(A)/T"})}).to_netcdf(cal)
    scene = tmp_path / "s.toml"
    scene.write_text(CAL_SCENE)
    assert main(["lattice", str(scene), "--out", str(tmp_path / "o.nc"), "--no-progress"]) == 0
    attrs = xr.open_dataset(tmp_path / "o.nc").attrs
    assert attrs["calibration_file"] == str(cal) and attrs["param_G"] == 0.42  # the scene's value wins
    assert attrs["calibration_sha256"] == hashlib.sha256(cal.read_bytes()).hexdigest()
    scene.write_text(SCENE)  # no calibration named: none recorded
    assert main(["lattice", str(scene), "--out", str(tmp_path / "p.nc"), "--no-progress"]) == 0
    assert not [k for k in xr.open_dataset(tmp_path / "p.nc").attrs if k.startswith("calibration")]


def test_a_calibration_with_bad_values_is_refused(tmp_path, capsys):
    ds = xr.Dataset({"G": ((), np.nan, {"units": "T/sqrt(A)"}), "c": ((), 1.0, {"units": "1"}),
                     "chi": ((), 1.0, {"units": "sqrt(A)/T"})})
    ds.to_netcdf(tmp_path / "cal.nc")
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE.replace("[lattice]\n", '[lattice]\ncalibration = "cal.nc"\n'))
    assert main(["lattice", str(scene), "--out", str(tmp_path / "o.nc")]) == 2
    assert "calibration variable G = nan is not finite" in _one_line(capsys)


class KillOnce:
    """A creep task that kills its own Dask worker process the first time it runs one task (a marker file
    says it did), then behaves as the real task."""

    def __init__(self, marker, victim=(1, 0.25)):
        self.marker, self.victim = str(marker), victim

    def __call__(self, spec):
        from mesofoam.calibrate.ensemble import CreepTask

        if (spec["sample"], spec["fraction"]) == self.victim and not os.path.exists(self.marker):
            open(self.marker, "w").close()
            os.kill(os.getpid(), 9)  # the worker dies in the middle of the calibration
        return CreepTask()(spec)


def test_a_worker_killed_during_a_calibration_changes_nothing(tmp_path):
    """Dask gives the dead worker's task to another worker: the ensemble finishes with the numbers of
    an undisturbed run (here: the same ensemble run in this process, without Dask)."""
    import cloudpickle
    from dask.distributed import Client, LocalCluster

    from mesofoam.calibrate.config import CalibrateConfig
    from mesofoam.calibrate.ensemble import CreepTask
    from mesofoam.calibrate.ensemble import run_ensemble
    from mesofoam.core.parallel import SerialClient

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    cfg = CalibrateConfig(samples=2, bubbles=20, stress_fractions=(0.0, 0.25), until_bubbles=16, seed=4,
                          ramp_strain=0.2, ramp_step=0.05)
    ref, _ = run_ensemble(cfg, client=SerialClient(), creep_fn=CreepTask(), progress=lambda m: None)
    marker = tmp_path / "killed"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cl, \
            Client(cl, set_as_default=False) as client:
        got, _ = run_ensemble(cfg, client=client, creep_fn=KillOnce(marker), progress=lambda m: None)
    assert marker.exists()  # a worker did die
    xr.testing.assert_identical(ref.drop_attrs(), got.drop_attrs())


class KillMidway:
    """A sweep task (``fn``) that, the first time it runs the task of lattice seed ``seed``, kills its own
    Dask worker process ``after`` seconds into the run if the run is still going (and only then leaves the
    marker file saying so); otherwise it behaves as ``fn``."""

    def __init__(self, fn, marker, seed, after=0.1):
        self.fn, self.marker, self.seed, self.after = fn, str(marker), seed, after

    def __call__(self, scene, point, seed, calibration=None):
        first = seed == self.seed and not os.path.exists(self.marker + ".tried")
        if not first:
            return self.fn(scene, point, seed, calibration)
        open(self.marker + ".tried", "w").close()
        timer = threading.Timer(self.after, self._die)
        timer.start()
        try:
            return self.fn(scene, point, seed, calibration)
        finally:
            timer.cancel()

    def _die(self):
        open(self.marker, "w").close()
        os.kill(os.getpid(), 9)  # the worker dies in the middle of the task


class KillingClient:
    """A Dask client whose sweep tasks are :class:`KillMidway` (one of them kills its worker once)."""
    def __init__(self, client, marker, seed):
        self.client, self.marker, self.seed = client, marker, seed

    def submit(self, fn, *args, **kw):
        return self.client.submit(KillMidway(fn, self.marker, self.seed), *args, **kw)

    def __getattr__(self, name):
        return getattr(self.client, name)


def _sweep_with_a_killed_worker(scene, tmp_path, allowed_failures=None):
    """A two-task sweep on a 2-worker LocalCluster whose second task kills its worker mid-task once
    (``allowed_failures``: Dask's retries of a task whose worker died; None: its default).
    Returns (scene, combined Dataset, failure lines)."""
    import cloudpickle
    import dask
    from dask.distributed import Client, LocalCluster

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    scene.write_text(scene.read_text().replace("n_events = 2000", "n_events = 20000")
                     + '[sweep]\n[sweep.grid]\n"lattice.sigma" = [0.03, 0.05]\n')
    sc = load(scene)
    marker = tmp_path / "killed"
    retries = {} if allowed_failures is None else {"distributed.scheduler.allowed-failures": allowed_failures}
    with dask.config.set(retries), \
            LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cl, \
            Client(cl, set_as_default=False) as client:
        got, failures = run_sweep(sc, tmp_path / "sw", client=KillingClient(client, marker, tasks(sc)[1].seed),
                                  progress=False, quiet=True)
    assert marker.exists()  # a worker died in the middle of a task
    return sc, got, failures


def _numbers(ds):
    return ds.drop_vars("wall_time").drop_attrs()


def test_a_worker_killed_during_a_sweep_changes_nothing(scene, tmp_path):
    """A worker dies in the middle of a sweep task: Dask runs the task again on a live worker and the sweep
    ends with every task done and the numbers of the sweep run one by one without Dask."""
    sc, got, failures = _sweep_with_a_killed_worker(scene, tmp_path)
    assert not failures and int(got.done.sum()) == 2  # no task lost
    xr.testing.assert_identical(_numbers(got), _numbers(run_serial(sc)))


def test_a_worker_killed_during_a_sweep_with_no_retry_left_is_one_line_and_a_rerun_does_the_task(scene, tmp_path,
                                                                                                 capsys):
    """No retry allowed: the task is one line (Dask's KilledWorker), the other task kept; a re-run runs only
    the missing task and ends with the numbers of the serial sweep."""
    sc, got, failures = _sweep_with_a_killed_worker(scene, tmp_path, allowed_failures=0)
    assert len(failures) == 1 and "task 1 (" in failures[0] and "KilledWorker" in failures[0], failures
    assert "\n" not in failures[0] and got.done.values.ravel().tolist() == [1, 0]
    assert failures[0] in capsys.readouterr().err
    kept = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "sw" / "tasks").iterdir()}
    again, failures = run_sweep(sc, tmp_path / "sw", workers=0, progress=False, quiet=True)
    assert not failures and int(again.done.sum()) == 2 and len(kept) == 1
    assert all((tmp_path / "sw" / "tasks" / name).stat().st_mtime_ns == t for name, t in kept.items())
    xr.testing.assert_identical(_numbers(again), _numbers(run_serial(sc)))


def test_a_checkpointed_run_is_the_plain_run_bit_for_bit(tmp_path):
    """Interactions through pyFFTW (its default, deterministic planning), each run in its own process: a
    run that writes checkpoints, and one resumed from the last of them (in a third process), equal the
    plain run to the last bit, local stresses included."""
    pytest.importorskip("pyfftw")
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE.replace('"mean_field"', '"elastic_interactions"').replace("L = 16", "L = 64")
                     .replace("n_events = 2000", "n_events = 20000").replace("chi = 5.0", "chi = 8.0\nc = 1.25\nlambda_mean = 0.3"))
    cli = [sys.executable, "-m", "mesofoam", "lattice", str(scene), "--no-progress"]
    subprocess.run(cli + ["--out", str(tmp_path / "plain.nc")], check=True, capture_output=True)
    ck = tmp_path / "run.ck"
    subprocess.run(cli + ["--out", str(tmp_path / "ck.nc"), "--checkpoint", str(ck), "--checkpoint-every", "3000"],
                   check=True, capture_output=True)
    done = subprocess.run(cli + ["--out", str(tmp_path / "resumed.nc"), "--checkpoint", str(ck),
                                 "--checkpoint-every", "3000"], check=True, capture_output=True)
    a, b, c = (xr.open_dataset(tmp_path / f).load() for f in ("plain.nc", "ck.nc", "resumed.nc"))
    assert 15000 < c.attrs["resumed_from_events"] < 20000, done.stderr  # the last checkpoint of the 2nd run
    a, b, c = (ds.drop_attrs() for ds in (a, b, c))
    assert a.local_s2.std() > 0.05  # interactions that matter
    xr.testing.assert_identical(a, b)
    xr.testing.assert_identical(a, c)
