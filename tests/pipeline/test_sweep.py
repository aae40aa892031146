"""Sweeps on Dask: 3 sizes × 2 stresses × 3 seeds give the same numbers on a LocalCluster of 2 workers,
of 1 worker, and one by one in this process; a re-run does only what is missing; failed tasks are
reported in one line each and the finished ones kept."""
import os

import numpy as np
import pytest
import xarray as xr

from mesofoam.cli import main
from mesofoam.scene import load
from mesofoam.sweep import run_serial, run_sweep, tasks

pytest.importorskip("dask.distributed")

SWEEP = """
name = "tiny-sweep"
seed = 7
[lattice]
n_events = 1500
sigma = 0.05
series_points = 30
effects = ["coarsening_events", "stress_bias", "elastic_interactions"]
[lattice.material]
G = 1.0
c = 1.0
lambda_mean = 0.5
chi = 2.0
R = 1.0
sigma_y = 0.5
site_area = 4.0
[lattice.elastic_interactions]
fft_backend = "numpy"
[analysis]
correlation_window = 10
figures = false
[sweep]
seeds = 3
[sweep.grid]
"lattice.L" = [8, 12, 16]
"lattice.sigma" = [{s1}, {s2}]
"""


def _numbers(ds):
    return ds.drop_vars("wall_time").drop_attrs()


def test_same_numbers_on_2_workers_1_worker_and_one_by_one(scene_file, tmp_path, capsys):
    path = scene_file(SWEEP.format(s1=0.02, s2=0.05))
    scene = load(path)
    ref = run_serial(scene)
    assert ref.sizes["size"] == 3 and ref.sizes["stress"] == 2 and ref.sizes["seed"] == 3
    assert int(ref.done.sum()) == 18
    # different seeds differ, the same seed in two processes does not
    assert len(np.unique(ref.creep_rate.values)) == 18
    for workers in (2, 1):
        out = tmp_path / f"w{workers}"
        status = main(["sweep", str(path), "--workers", str(workers), "--out", str(out), "--no-progress"])
        assert status == 0
        got = xr.open_dataset(out / "sweep.nc")
        assert list(got.size.values) == [8, 12, 16] and list(got.stress.values) == [0.02, 0.05]
        xr.testing.assert_identical(_numbers(got), _numbers(ref))
        assert len(list((out / "tasks").glob("*.nc"))) == 18
    assert "18 to run" in capsys.readouterr().out


def test_seeds_do_not_depend_on_the_grid_order_of_finishing(scene_file):
    scene = load(scene_file(SWEEP.format(s1=0.02, s2=0.05)))
    ts = tasks(scene)
    ss = np.random.SeedSequence(7).spawn(18)
    assert [t.seed for t in ts] == [int(s.generate_state(1)[0]) for s in ss]
    assert [(t.point["lattice.L"], t.point["lattice.sigma"], t.replica) for t in ts][:4] == [
        (8, 0.02, 0), (8, 0.02, 1), (8, 0.02, 2), (8, 0.05, 0)]


def test_failures_reported_finished_kept_and_rerun_does_only_what_is_missing(scene_file, tmp_path, capsys):
    from dask.distributed import Client, LocalCluster

    # ageing with beta = 3 allows only R A tau / (beta - 1) < 1500 events: those tasks fail in the worker
    text = SWEEP.format(s1=0.05, s2=0.7).replace('"lattice.sigma" = [0.05, 0.7]',
                                                 '"lattice.material.R_age_exponent" = [0.5, 3.0]')
    text = text.replace('"stress_bias", "elastic_interactions"]', '"stress_bias", "elastic_interactions", "ageing"]')
    scene = load(scene_file(text))
    out = tmp_path / "out"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0") as cl, \
            Client(cl) as client:
        ds, failures = run_sweep(scene, out, client=client, progress=False)
        assert len(failures) == 9
        err = capsys.readouterr().err.strip().splitlines()
        assert sorted(err) == sorted(failures)
        assert all("material_R_age_exponent=3.0" in f and "InputError" in f and "allows about" in f
                   and "\n" not in f for f in failures)
        ok, bad = ds.sel(material_R_age_exponent=0.5), ds.sel(material_R_age_exponent=3.0)
        assert ok.done.all() and not bad.done.any()
        assert np.isnan(bad.creep_rate).all() and np.isfinite(ok.creep_rate).all()
        files = sorted((out / "tasks").glob("*.nc"))
        assert len(files) == 9
        stamps = {f: os.stat(f).st_mtime_ns for f in files}
        files[0].unlink()
        ds2, failures2 = run_sweep(scene, out, client=client, progress=False)
    text = capsys.readouterr().out
    assert "8 already in" in text and "10 to run" in text  # 1 missing + the 9 that failed
    assert len(failures2) == 9 and files[0].is_file()
    assert all(os.stat(f).st_mtime_ns == stamps[f] for f in files[1:])
    xr.testing.assert_identical(_numbers(ds2), _numbers(ds))


def test_scaling_tables_and_figures_from_a_sweep(scene_file, tmp_path):
    """mesofoam.scaling (docs/scaling.md) on a tiny size x model x seed sweep."""
    from mesofoam import scaling

    text = SWEEP.format(s1=0.02, s2=0.05).replace('"lattice.sigma" = [0.02, 0.05]',
                                                  '"lattice.stress_model" = ["mean_field", "elastic_interactions"]')
    text = text.replace('"lattice.L" = [8, 12, 16]', '"lattice.L" = [8, 16]').replace("seeds = 3", "seeds = 2")
    ds = run_serial(load(scene_file(text)))
    ds.attrs["sigma"] = 0.05
    rows = scaling.table(ds).splitlines()
    assert len(rows) == 2 + 4 and rows[2].startswith("| mean_field | 8 | 1,500 |")
    assert set(scaling.spread_exponents(ds)) == {"mean_field", "elastic_interactions"}
    assert [p.name for p in scaling.figures(ds, tmp_path)] == ["scaling_rate.png", "scaling_correlations.png"]


def test_sweep_on_a_scheduler_address(scene_file, tmp_path):
    """--scheduler: the same tasks on an existing cluster reached by its address."""
    from dask.distributed import LocalCluster

    text = SWEEP.format(s1=0.02, s2=0.05).replace('"lattice.L" = [8, 12, 16]', '"lattice.L" = [8]')
    path = scene_file(text.replace("seeds = 3", "seeds = 2"))
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=":0") as cl:
        assert main(["sweep", str(path), "--scheduler", cl.scheduler_address, "--out", str(tmp_path / "o"),
                     "--no-progress"]) == 0
    got = xr.open_dataset(tmp_path / "o" / "sweep.nc")
    xr.testing.assert_identical(_numbers(got), _numbers(run_serial(load(path))))


def test_unreachable_scheduler_is_one_line(scene_file, tmp_path, capsys, monkeypatch):
    import mesofoam.core.parallel

    monkeypatch.setattr(mesofoam.core.parallel, "CONNECT_TIMEOUT", "1s")
    path = scene_file(SWEEP.format(s1=0.02, s2=0.05))
    assert main(["sweep", str(path), "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in err[-1]
