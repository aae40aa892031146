"""One file, one seed, in every command: a scene shaped like runs/default.toml (top-level name, output and
seed; [calibrate], [lattice], [analysis]) gives `mesofoam calibrate` the calibration `mesofoam run` makes,
and `mesofoam lattice` the lattice run `mesofoam run` makes; a calibration re-run with other workers
resumes (the key of a calibration leaves out workers, scheduler and figures)."""
import dataclasses

import numpy as np
import pytest
import xarray as xr

from mesofoam.cli import main
from mesofoam.pipeline import calibration_runs_dir
from mesofoam.scene import load

SCENE = """
name = "tiny-default"
output = "{out}"
seed = 5

[calibrate]
effects = ["coarsening", "imposed_stress", "t1_records"]
samples = 2
bubbles = 30
stress_fractions = [-0.25, 0.25]
until_bubbles = 22
n_boot = 50
workers = 2
figures = false

[lattice]
L = 16
n_events = 3000
sigma = 0.05
series_points = 40
effects = ["coarsening_events", "stress_bias", "mean_field"]

[lattice.material]
site_area = 4.0

[analysis]
figures = false
correlation_window = 0
"""


def _data(path):
    with xr.open_dataset(path) as ds:
        return ds.load().drop_attrs()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("seed")
    scene = d / "scene.toml"
    scene.write_text(SCENE.format(out=d / "run"))
    assert main(["run", str(scene), "--no-progress"]) == 0
    assert main(["calibrate", str(scene), "--out", str(d / "cal"), "--no-progress"]) == 0
    return d, scene


def test_calibrate_and_run_make_the_same_calibration(runs):
    d, _ = runs
    a, b = d / "run" / "calibration.nc", d / "cal" / "calibration.nc"
    xr.testing.assert_identical(_data(a), _data(b))
    with xr.open_dataset(a) as ds:
        assert ds.attrs["config_seed"] == 5 and ds.attrs["seed_entropy"] == "5"


def test_lattice_and_run_make_the_same_lattice_run(runs, capsys):
    d, scene = runs
    out = d / "lattice.nc"
    assert main(["lattice", str(scene), "--out", str(out), "--calibration", str(d / "run" / "calibration.nc"),
                 "--no-progress"]) == 0
    ref = xr.open_dataset(d / "run" / "lattice.nc")
    assert ref.attrs["seed"] == 5 == xr.open_dataset(out).attrs["seed"]
    xr.testing.assert_identical(_data(d / "run" / "lattice.nc"), _data(out))
    # without the calibration file the command says what it needs, in one line
    capsys.readouterr()
    assert main(["lattice", str(scene), "--out", str(d / "x.nc")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "give --calibration FILE" in err[0] and not (d / "x.nc").exists()


def test_other_workers_resume_the_same_calibration(runs, capsys):
    d, scene = runs
    cfg = load(scene).calibrate
    assert cfg.seed == 5
    for change in ({"workers": 1}, {"scheduler": "tcp://elsewhere:8786"}, {"figures": True}):
        assert dataclasses.replace(cfg, **change).key() == cfg.key()
    for change in ({"seed": 6}, {"bubbles": 31}, {"effects": ("coarsening", "t1_records", "imposed_stress")}):
        assert dataclasses.replace(cfg, **change).key() != cfg.key()
    runs_dir = calibration_runs_dir(d / "cal", cfg)
    saved = {p.name: p.stat().st_mtime_ns for p in runs_dir.glob("sample*.nc")}
    assert len(saved) == 4
    capsys.readouterr()
    assert main(["calibrate", str(scene), "--out", str(d / "cal"), "--workers", "1"]) == 0
    cap = capsys.readouterr()
    assert "resuming: 4 of 4 creep runs" in cap.err + cap.out
    assert {p.name: p.stat().st_mtime_ns for p in runs_dir.glob("sample*.nc")} == saved  # nothing re-run
    np.testing.assert_array_equal(_data(d / "cal" / "calibration.nc").k.values, _data(d / "run" / "calibration.nc").k.values)
