"""Same seed, same Dataset: across runs and across worker processes (lattice and creep runs; sweeps
have their own tests). Bit for bit at one FFTW thread; with two FFTW threads the same events and
orientations, stresses to round-off (FFTW's threaded transforms sum in another order)."""
from concurrent.futures import ProcessPoolExecutor

import pytest
import xarray as xr

from mesofoam.lattice.effects import build_effects
from mesofoam.lattice.config import RunConfig
from mesofoam.lattice.engine import Engine
from mesofoam.lattice.params import LatticeParams

P = dict(G=0.42, c=1.25, lambda_mean=0.3, chi=8.3, sigma_y=0.15)


def lattice(seed, threads=1, backend="pyfftw"):
    eff = build_effects(["coarsening_events", "stress_bias", "elastic_interactions", "field_snapshots"],
                        {"elastic_interactions": {"fft_threads": threads, "fft_backend": backend},
                         "field_snapshots": {"every": 3000}})
    return Engine(RunConfig(L=32, n_events=6000, sigma=0.03, seed=seed, series_points=40), LatticeParams(**P),
                  eff).run()


def creep_run(seed):
    from mesofoam.calibrate.creep import creep, creep_dataset
    from mesofoam.calibrate.foam.generate import voronoi_foam

    return creep_dataset(creep(voronoi_foam(20, seed, areas="voronoi"), 0.02, 12))


@pytest.mark.parametrize("threads", [1, 2])
def test_lattice_same_seed_same_dataset_any_fft_threads(threads):
    pytest.importorskip("pyfftw")
    ref, got = lattice(3), lattice(3, threads=threads)
    assert ("fft_threads=2" in got.attrs["effects"]) == (threads == 2)  # the one recorded difference
    for ds in (ref, got):
        ds.attrs.pop("effects")
    if threads == 1:
        xr.testing.assert_identical(ref, got)
    else:  # a multi-threaded FFTW sums in another order: the same events, round-off in the stresses
        for v in ("alpha", "event_x", "event_y", "event_time", "time", "events"):
            xr.testing.assert_identical(ref[v], got[v])
        xr.testing.assert_allclose(ref, got, rtol=0, atol=1e-12)
    assert not lattice(4).equals(ref)


def test_same_seed_same_datasets_with_one_or_two_workers():
    with ProcessPoolExecutor(1) as one, ProcessPoolExecutor(2) as two:
        jobs = [(one, two)[w].submit(f, s) for w in (0, 1) for f, s in
                [(lattice, 1), (lattice, 2), (creep_run, 1), (creep_run, 2)]]
        a, b = [j.result() for j in jobs[:4]], [j.result() for j in jobs[4:]]
    for x, y in zip(a, b):
        xr.testing.assert_identical(x, y)
    xr.testing.assert_identical(a[0], lattice(1))  # and in this process
    assert not a[2].equals(a[3])
