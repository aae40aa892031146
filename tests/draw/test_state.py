"""The foam-state layout: a Foam written to netCDF and read back is the same Foam, array for array, for
one state (the relaxed-foam Dataset) and for every frame of a trajectory whose topology changes."""
import numpy as np
import pytest
import xarray as xr

from mesofoam.calibrate.foam.dataset import foam_dataset
from mesofoam.calibrate.foam.geometry import energy
from mesofoam.calibrate.foam.state import LAYOUT, foam_from_dataset, n_frames, read_foam, state_arrays
from mesofoam.core.errors import InputError
from mesofoam.core.io import read_dataset, write_dataset

FIELDS = ("pos", "edges", "shift", "ptr", "loops", "target_area", "pressure", "bubble_id")


def assert_same_foam(a, b):
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y), name
    assert np.array_equal(a.box.H0, b.box.H0) and a.box.gamma == b.box.gamma
    assert energy(a) == energy(b)


def test_relaxed_dataset_round_trip_is_exact(sheared_foam, tmp_path):
    path = write_dataset(foam_dataset(sheared_foam), tmp_path / "relaxed.nc")
    ds = read_dataset(path)
    for name, (dims, units, _) in LAYOUT.items():
        assert ds[name].dims == dims and ds[name].attrs["units"] == units, name
    back = foam_from_dataset(ds)
    assert_same_foam(sheared_foam, back)
    assert_same_foam(sheared_foam, read_foam(path))
    # the stored curvatures are Laplace's law of the stored pressures
    eb = back.edge_bubbles()
    np.testing.assert_array_equal(ds.film_curvature.values, back.pressure[eb[:, 0]] - back.pressure[eb[:, 1]])


def test_every_frame_of_a_trajectory_round_trips(creep_frames):
    path, run, rec = creep_frames
    ds = read_dataset(path)
    assert n_frames(ds) == len(rec) >= 5
    assert len(set(ds.frame_bubbles.values.tolist())) > 1, "the topology must change between frames"
    for k, state in enumerate(rec.states):
        foam = foam_from_dataset(ds, k)
        assert np.array_equal(foam.pos, state["vertex_position"])
        assert np.array_equal(foam.loops, state["loop_film"]) and foam.box.gamma == state["box_gamma"]
        assert_same_foam(foam, foam_from_dataset(rec.dataset(), k))
    assert_same_foam(run.foam, foam_from_dataset(ds))  # the last frame is the final state
    # the frame table follows the run: times increase, T1/T2 counts never fall, steps index the series
    assert np.all(np.diff(ds.frame_time.values) > 0)
    assert np.all(np.diff(ds.frame_t1.values) >= 0) and int(ds.frame_t1[-1]) == ds.sizes["t1"]
    assert np.array_equal(ds.time.values[ds.frame_step.values], ds.frame_time.values)
    assert np.array_equal(ds.bubbles.values[ds.frame_step.values], ds.frame_bubbles.values)


def test_frames_come_every_dt(creep_frames):
    _, run, rec = creep_frames
    t = np.array([i[0] for i in rec.info])
    # one frame per interval [k dt, (k + 1) dt) that the run's series visits, the first and last extra
    series_t = np.array([p.time for p in run.series[1:]])
    visited = np.unique(np.floor(series_t / rec.every))
    assert len(t) in (len(visited), len(visited) + 1)
    assert np.all(np.diff(np.floor(t[:-1] / rec.every)) >= 1)


def test_bad_frames_and_datasets_are_one_line_input_errors(creep_frames, sheared_foam):
    ds = read_dataset(creep_frames[0])
    with pytest.raises(InputError, match="out of range"):
        foam_from_dataset(ds, n_frames(ds))
    with pytest.raises(InputError, match="one foam state"):
        foam_from_dataset(foam_dataset(sheared_foam), 3)
    with pytest.raises(InputError, match="no foam state"):
        foam_from_dataset(xr.Dataset({"x": ("a", [1.0])}))


def test_state_arrays_are_copies(sheared_foam):
    f = sheared_foam.copy()
    s = state_arrays(f)
    f.pos[0] += 1.0
    assert not np.array_equal(s["vertex_position"], f.pos)
