"""Sweeps over [calibrate] keys: each grid point's lattice reads the REAL bubble-scale calibration of its
[calibrate] table. 2 calibrate.bubbles x 2 stresses x 2 seeds give the same numbers one by one in this
process, on a LocalCluster of 2 workers, and resumed on 1 worker (one calibration and 5 tasks made again);
calibrations are shared by key, stored in OUT/calibrations/<key>/ and reused; a re-run runs nothing; a
failed calibration is one line and the tasks of the others are kept. (Tiny foams: 30 and 40 bubbles
coarsened to 10, 2 samples at 2 stresses: each calibration takes a few seconds.)"""
import os
import shutil

import numpy as np
import pytest
import xarray as xr

from mesofoam.cli import main
from mesofoam.scene import load
from mesofoam.sweep import calibrations, run_serial, run_sweep, tasks

pytest.importorskip("dask.distributed")
pytest.importorskip("mesofoam.calibrate.calibration")

CALIBRATE = """
name = "cal-sweep"
seed = 2
[calibrate]
samples = 2
bubbles = 30
stress_fractions = [-0.25, 0.25]
until_bubbles = 10
ramp_strain = 0.3
ramp_step = 0.05
n_boot = 50
figures = false
"""
LATTICE = """
[lattice]
L = 16
n_events = 3000
sigma = 0.02
series_points = 30
effects = ["coarsening_events", "stress_bias", "mean_field"]
[lattice.material]
site_area = 4.0
[analysis]
correlation_window = 0
figures = false
[sweep]
seeds = 2
[sweep.grid]
"""
GRID = '"calibrate.bubbles" = [30, 40]\n"lattice.sigma" = [0.01, 0.03]\n'
PARAMS = ("G", "sigma_y", "k", "c", "chi", "R", "lambda_mean", "A_cal")


def _numbers(ds):
    return ds.drop_vars("wall_time").drop_attrs()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The sweep one by one in this process; its calibrations kept in REF/calibrations/."""
    folder = tmp_path_factory.mktemp("cal-sweep")
    path = folder / "s.toml"
    path.write_text(CALIBRATE + LATTICE + GRID)
    ref_out = folder / "ref"
    return path, run_serial(load(path), out=ref_out), ref_out


def test_calibrate_sweep_same_numbers_on_2_workers_1_worker_and_serially(reference, tmp_path, capsys):
    path, ref, _ = reference
    assert ref.sizes["calibrate_bubbles"] == 2 and ref.sizes["stress"] == 2 and ref.sizes["seed"] == 2
    assert list(ref.calibrate_bubbles.values) == [30, 40] and int(ref.done.sum()) == 8
    # the calibrated parameters are variables; they differ between the two foams, not along stress or seed
    for p in PARAMS:
        v = ref[f"calibration_{p}"]
        assert np.isfinite(v).all() and (v > 0).all(), p
        assert (v == v.isel(stress=0, seed=0)).all(), p
        assert "units" in v.attrs and "long_name" in v.attrs
    k = ref.calibration_k.isel(stress=0, seed=0).values
    assert k[0] != k[1] and ref.calibration_chi.values[0, 0, 0] != ref.calibration_chi.values[1, 0, 0]
    assert float(ref.calibration_A_cal.sel(calibrate_bubbles=40)[0, 0]) == pytest.approx(40.0)
    # the lattice ran on them: Eq. 7's scaling form sigma R chi T <lambda> / G with the calibration's values
    expect = (ref.stress * ref.calibration_R * ref.calibration_chi * ref.calibration_T
              * ref.calibration_lambda_mean / ref.calibration_G)
    np.testing.assert_allclose(ref.eq7_scaling.values, expect.transpose(*ref.eq7_scaling.dims).values, rtol=1e-9)
    assert (np.sign(ref.creep_rate) == 1).all() and len(np.unique(ref.creep_rate.values)) == 8

    out = tmp_path / "out"
    assert main(["sweep", str(path), "--workers", "2", "--out", str(out), "--no-progress"]) == 0
    got = xr.open_dataset(out / "sweep.nc")
    assert list(got.calibrate_bubbles.values) == [30, 40] and list(got.stress.values) == [0.01, 0.03]
    xr.testing.assert_identical(_numbers(got), _numbers(ref))
    keys = list(calibrations(load(path)))
    assert sorted(c.parent.name for c in (out / "calibrations").glob("*/calibration.nc")) == sorted(keys)
    assert len(list((out / "tasks").glob("*.nc"))) == 8
    text = capsys.readouterr().out
    assert "8 to run" in text and "2 calibrations needed" in text and text.count("sweep: calibration ") == 2

    # a re-run runs nothing: no calibration, no task, no file rewritten
    files = sorted(out.rglob("*.nc"))
    stamps = {f: os.stat(f).st_mtime_ns for f in files if f.name != "sweep.nc"}
    assert main(["sweep", str(path), "--workers", "2", "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "8 already in" in text and "0 to run" in text and "sweep: calibration" not in text
    assert all(os.stat(f).st_mtime_ns == t for f, t in stamps.items())

    # resume on 1 worker: the calibrate.bubbles = 30 calibration and its 4 tasks gone, and one task of the
    # other: that calibration is made again, the other found, 5 tasks run; the same numbers again
    scene = load(path)
    shutil.rmtree(out / "calibrations" / keys[0])
    gone = [t for t in tasks(scene) if t.calibration == keys[0]] + [tasks(scene)[7]]
    for t in gone:
        (out / "tasks" / f"{t.key}.nc").unlink()
    kept = {f: s for f, s in stamps.items() if f.is_file()}
    assert len(kept) == 3 + 1 + 1 + 4  # 3 tasks; calibrate.bubbles = 40: its calibration, ramps, 4 creep runs
    assert main(["sweep", str(path), "--workers", "1", "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "3 already in" in text and "5 to run" in text and "2 calibrations needed" in text
    assert f"calibration {keys[1]} (calibrate.bubbles=40) found" in text
    assert f"calibration {keys[0]} (calibrate.bubbles=30): G = " in text
    assert all(os.stat(f).st_mtime_ns == t for f, t in kept.items())
    xr.testing.assert_identical(_numbers(xr.open_dataset(out / "sweep.nc")), _numbers(ref))


def test_seeds_and_calibration_keys_depend_on_the_scene_alone(reference):
    path, _, _ = reference
    scene = load(path)
    ts = tasks(scene)
    assert [t.seed for t in ts] == [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(2).spawn(8)]
    cals = calibrations(scene)
    assert len(cals) == 2 and len({t.calibration for t in ts}) == 2
    assert [cfg.bubbles for cfg, _ in cals.values()] == [30, 40]
    assert {cfg.seed for cfg, _ in cals.values()} == {2}  # calibrate.seed: the scene's seed, every point
    # the same [calibrate] table is the same calibration, whatever the grid and workers
    other = path.with_name("other.toml")
    other.write_text(CALIBRATE.replace("n_boot = 50", "n_boot = 50\nworkers = 1") + LATTICE
                     + '"lattice.sigma" = [0.01]\n')
    assert list(calibrations(load(other))) == [next(iter(cals))]


def test_lattice_only_sweep_reads_the_shared_calibration_and_failures_are_one_line(reference, tmp_path, capsys):
    """A scene with [calibrate] and a sweep over lattice keys only: one calibration, read by every task
    (here found in the output folder: the same table as calibrate.bubbles = 30 above). A calibration
    that fails is one line; the tasks of the other calibration run; a re-run retries only the failed."""
    from dask.distributed import Client, LocalCluster

    path, ref, ref_out = reference
    key30 = next(iter(calibrations(load(path))))
    out = tmp_path / "out"
    shutil.copytree(ref_out / "calibrations" / key30, out / "calibrations" / key30)
    one = path.with_name("one.toml")
    one.write_text(CALIBRATE + LATTICE + '"lattice.sigma" = [0.01, 0.03]\n')
    got = run_serial(load(one), out=out)
    # the same seeds and calibration as the bubbles = 30 half of the reference: the same numbers
    xr.testing.assert_identical(_numbers(got).drop_attrs(),
                                _numbers(ref.sel(calibrate_bubbles=30, drop=True)).drop_attrs())

    # 12 bubbles coarsened to 10: too few T1s to calibrate (fails in the fit, in one line)
    bad = path.with_name("bad.toml")
    bad.write_text(CALIBRATE + LATTICE + '"calibrate.bubbles" = [30, 12]\n"lattice.sigma" = [0.01]\n')
    scene = load(bad)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cl, \
            Client(cl, set_as_default=False) as client:
        ds, failures = run_sweep(scene, out, client=client, progress=False)
        err = capsys.readouterr().err.strip().splitlines()
        assert len(failures) == 1 and err == failures
        assert "calibrate.bubbles=12" in failures[0] and "InputError" in failures[0]
        assert "its 2 tasks are not run" in failures[0]
        assert ds.done.sel(calibrate_bubbles=30).all() and not ds.done.sel(calibrate_bubbles=12).any()
        assert np.isnan(ds.calibration_k.sel(calibrate_bubbles=12)).all()
        np.testing.assert_array_equal(ds.creep_rate.sel(calibrate_bubbles=30).values,
                                      ref.creep_rate.sel(calibrate_bubbles=30, stress=[0.01]).values)
        ds2, failures2 = run_sweep(scene, out, client=client, progress=False)
    text = capsys.readouterr().out
    assert "2 already in" in text and "2 to run" in text and len(failures2) == 1
    assert f"calibration {key30}" not in text.split("2 to run")[-1]  # the good one is not even looked at
