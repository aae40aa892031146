"""Fixtures for pipeline and sweep tests: tiny scenes, and a calibration file made by the calibration
module (mesofoam.calibrate.calibration) from synthetic creep runs with known parameters (fast, no bubble runs)."""
import textwrap

import numpy as np
import pytest

TINY_LATTICE = """
[lattice]
L = 16
n_events = 4000
sigma = 0.03
series_points = 60
effects = ["coarsening_events", "stress_bias", "{model}"]
[lattice.material]
site_area = 4.0
"""


@pytest.fixture(scope="session")
def calibration_file(synth, tmp_path_factory):
    """A calibration.nc written by mesofoam.calibrate.calibration from 4 synthetic samples at 3 stresses."""
    cal = pytest.importorskip("mesofoam.calibrate.calibration")
    rng = np.random.default_rng(11)
    dss, smp, frac = [], [], []
    for s in range(4):
        for sig in (-0.06, 0.0, 0.06):
            # a constant T1 rate (beta = 0), no T1s after T2s, the 'halves' law
            dss.append(synth.creep_run(rng, sig, R0=0.02, beta=0.0, corrupt=0.0))
            smp.append(s)
            frac.append(sig / 0.24)
    pooled = cal.pool_runs(dss, smp, frac, np.full(4, 0.41), np.full(4, 0.24), np.full(4, 0.005))
    ds = cal.build_calibration(pooled, n_boot=20, seed=0, attrs={"note": "synthetic, for tests"})
    path = tmp_path_factory.mktemp("cal") / "calibration.nc"
    cal.write_calibration(ds, path)
    return path


@pytest.fixture
def scene_file(tmp_path):
    def make(text, name="s.toml"):
        p = tmp_path / name
        p.write_text(textwrap.dedent(text))
        return p

    return make
