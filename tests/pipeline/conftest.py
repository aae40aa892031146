"""Fixtures for pipeline and sweep tests: tiny scenes, and a calibration file made by the calibration
module (calibrate.calibration) from synthetic creep runs with known parameters (fast, no bubble runs)."""
import textwrap

import numpy as np
import pytest
import xarray as xr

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


def synthetic_run(rng, sigma, k=0.004, chi=2.0, rate=0.02, lam=0.3, G=0.41, n0=100, duration=40.0):
    """A creep Dataset shaped like calibrate.creep.creep_dataset: T1s with δγ = k λ sin 2α (halves law)."""
    n = rng.poisson(rate * n0 * duration)
    t = np.sort(rng.random(n)) * duration
    lamv = rng.gamma(3.0, lam / 3.0, n)
    plus = rng.random(n) < 0.5 * (1 + chi * sigma)
    alpha = np.where(plus, 1, -1) * rng.random(n) * np.pi / 2
    dg = k * lamv * np.sin(2 * alpha) + 2e-4 * rng.standard_normal(n)
    ab = alpha + 0.05 * rng.standard_normal(n)
    ab = np.pi / 2 - np.mod(np.pi / 2 - ab, np.pi)
    sb = np.full((n, 4), 5, np.int32)
    sb[:, 0] = np.where(rng.random(n) < 0.85, 4, 5)
    sa = sb + np.array([-1, -1, 1, 1], np.int32)
    time = np.concatenate([[0.0], t, [duration]])
    strain = np.concatenate([[0.0], np.cumsum(dg), [dg.sum()]])
    bubbles = np.round(np.linspace(n0, n0 // 2, len(time))).astype(np.int32)

    def v(dim, x, units):
        return (dim, x, {"units": units, "long_name": "synthetic"})

    return xr.Dataset({
        "time": v("step", time, "1/(kappa T)"), "strain": v("step", strain, "1"),
        "bubbles": v("step", bubbles, "1"), "mean_area": v("step", n0 / bubbles, "<A>_0"),
        "stress": v("step", np.full(len(time), sigma), "T/sqrt(<A>_0)"),
        "t1_time": v("t1", t, "1/(kappa T)"), "t1_x": v("t1", rng.random(n) * 10, "sqrt(<A>_0)"),
        "t1_y": v("t1", rng.random(n) * 10, "sqrt(<A>_0)"), "lambda": v("t1", lamv, "sqrt(<A>_0)"),
        "alpha": v("t1", alpha, "rad"), "delta_gamma": v("t1", dg, "1"), "alpha_b": v("t1", ab, "rad"),
        "sides_before": (("t1", "t1_bubble"), sb, {"units": "1"}),
        "sides_after": (("t1", "t1_bubble"), sa, {"units": "1"}),
        "t1_stress": v("t1", np.full(n, sigma), "T/sqrt(<A>_0)"),
        "t1_group": v("t1", np.arange(n, dtype=np.int32), "1"),
        "t1_group_size": v("t1", np.ones(n, np.int32), "1"),
        "t1_after_t2": v("t1", np.zeros(n, np.int8), "1"),
        "imposed_stress": ((), float(sigma), {"units": "T/sqrt(<A>_0)"}),
        "shear_modulus": ((), float(G), {"units": "T/sqrt(<A>_0)"}),
    }, coords={"t1_bubble": ("t1_bubble", ["small", "other", "gain_a", "gain_b"])})


@pytest.fixture(scope="session")
def calibration_file(tmp_path_factory):
    """A calibration.nc written by calibrate.calibration from 4 synthetic samples at 3 stresses."""
    cal = pytest.importorskip("calibrate.calibration")
    rng = np.random.default_rng(11)
    dss, smp, frac = [], [], []
    for s in range(4):
        for sig in (-0.06, 0.0, 0.06):
            dss.append(synthetic_run(rng, sig))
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
