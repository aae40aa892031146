"""Shared inputs of the drawing tests: a relaxed sheared foam, a short creep run stored with frames, and
a small lattice run with stress-field snapshots (each made once per session, a few seconds in all)."""
import pytest

from mesofoam.calibrate.creep import creep, creep_dataset
from mesofoam.calibrate.effects import DEFAULT, FramesOptions, build_effects
from mesofoam.calibrate.foam.generate import voronoi_foam
from mesofoam.calibrate.foam.relax import relax
from mesofoam.core.io import write_dataset



@pytest.fixture(scope="session")
def sheared_foam():
    """A relaxed 24-bubble Voronoi-area foam at imposed stress 0.05 (sheared cell, curved films)."""
    foam = voronoi_foam(24, 5, areas="voronoi")
    relax(foam, tol=1e-11)
    relax(foam, "stress", 0.05, tol=1e-11)
    assert abs(foam.box.gamma) > 0.01
    return foam


@pytest.fixture(scope="session")
def creep_frames(tmp_path_factory):
    """A creep run 40 -> 28 bubbles at sigma = 0.03 with the frames effect every 0.1: (path, run, its
    FrameRecorder)."""
    foam = voronoi_foam(40, 2, areas="voronoi")
    effects = build_effects([*DEFAULT, "frames"], (("frames", FramesOptions(0.1)),))
    run = creep(foam, 0.03, 28, effects=effects)
    path = tmp_path_factory.mktemp("creep") / "creep.nc"
    write_dataset(creep_dataset(run), path)  # the final state is added to the frames here
    return path, run, effects[-1].recorder


@pytest.fixture(scope="session")
def lattice_run(tmp_path_factory):
    """A 24 x 24 lattice run of 6000 events with 4 field snapshots (path of its Dataset)."""
    from mesofoam.lattice.effects import build_effects
    from mesofoam.lattice.engine import Engine, RunConfig
    from mesofoam.lattice.params import LatticeParams

    effects = build_effects(["coarsening_events", "stress_bias", "elastic_interactions", "field_snapshots"],
                            {"field_snapshots": {"every": 1500}})
    ds = Engine(RunConfig(L=24, n_events=6000, sigma=0.05, seed=3, series_points=40),
                LatticeParams(G=0.42, c=1.25, lambda_mean=0.3, chi=2.0, sigma_y=0.15), effects).run()
    return write_dataset(ds, tmp_path_factory.mktemp("lattice") / "lattice.nc")
