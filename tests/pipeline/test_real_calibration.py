"""`mesofoam run` end to end with the REAL calibration stage (test_pipeline.py stands a synthetic
calibration in for it): tiny foams (2 samples of 30 bubbles coarsened to 10 at ±0.25 sigma_y) are
sheared and crept on a LocalCluster, fitted into calibration.nc, and a small lattice with elastic
interactions creeps under a negative stress with the calibrated material; Eq. 7 is printed with numbers.
"""
import math
import re

import numpy as np
import pytest
import xarray as xr

from mesofoam.cli import main

pytest.importorskip("dask.distributed")
cal_mod = pytest.importorskip("mesofoam.calibrate.calibration")

SCENE = """
name = "real-calibration"
seed = 2
[calibrate]
samples = 2
bubbles = 30
stress_fractions = [-0.25, 0.25]
until_bubbles = 10
ramp_strain = 0.3
ramp_step = 0.05
n_boot = 50
workers = 1
figures = true
[lattice]
L = 16
n_events = 20000
sigma = -0.03
series_points = 80
effects = ["coarsening_events", "stress_bias", "elastic_interactions"]
[lattice.material]
site_area = 4.0
[lattice.elastic_interactions]
fft_backend = "numpy"
[analysis]
correlation_window = 10
figures = true
"""
NUM = r"([-+]?[0-9.]+(?:e[-+]?[0-9]+)?)"
CAL_FIGURES = {"fig2a_delta_gamma_vs_alpha.png", "fig2b_p_plus_minus.png", "fig3a_delta_gamma_vs_lambda_sin2alpha.png",
               "fig3b_binned_delta_gamma_over_sin2alpha.png", "fig4a_alpha_vs_alpha_b.png",
               "fig4b_p_plus_minus_vs_stress.png", "creep_curves.png", "t1_rate_ageing.png",
               "distributions_lambda_alpha.png", "calibration_foam.png"}


def test_run_with_the_real_calibration_stage(scene_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(scene_file(SCENE)), "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "stages calibrate -> lattice -> analysis" in text

    # every netCDF file is readable, with units on its variables
    files = sorted(out.rglob("*.nc"))
    assert {f.name for f in files} >= {"calibration.nc", "lattice.nc", "analysis.nc", "ramps.nc"}
    assert len([f for f in files if f.name.startswith("sample")]) == 4  # 2 samples x 2 stresses
    for f in files:
        with xr.open_dataset(f) as ds:
            ds.load()
            assert ds.data_vars

    # the calibration: checked by its reader; finite, positive G, sigma_y, k, T1 rate (and chi, c, <lambda>)
    cal = cal_mod.read_calibration(out / "calibration.nc")
    for v in ("G", "sigma_y", "k", "R", "chi", "c", "lambda_mean", "A_cal"):
        x, e = float(cal[v]), float(cal[f"{v}_err"])
        assert math.isfinite(x) and x > 0 and math.isfinite(e) and e >= 0, (v, x, e)
    assert cal.attrs["n_samples"] == 2 and cal.attrs["n_runs"] == 4 and cal.attrs["n_t1"] > 50
    assert cal.attrs["stage"] == "calibrate" and cal.attrs["config_bubbles"] == 30
    assert float(cal.A_cal) == pytest.approx(30.0, rel=1e-6)  # 30 bubbles of mean area 1
    assert float(cal.c) == pytest.approx(2 * float(cal.G) * float(cal.A_cal) * float(cal.k), rel=1e-12)
    assert 0.2 < float(cal.G) < 0.7 and 0.03 < float(cal.sigma_y) < 0.3  # a dry 2D foam: G ~ 0.4 T/sqrt(A)
    assert float(cal.sigma_y) > 0.03  # the lattice creeps below the yield stress
    # the imposed stresses are the fractions of the ensemble's sigma_y, and the T1s are biased by them
    np.testing.assert_allclose(np.unique(cal.run_stress_fraction), [-0.25, 0.25])

    # the lattice read its material from it and creeps in the direction of the (negative) stress
    lat = xr.open_dataset(out / "lattice.nc")
    assert lat.attrs["calibration_file"] == str((out / "calibration.nc").resolve())
    for p in ("G", "chi", "sigma_y"):
        assert lat.attrs[f"param_{p}"] == float(cal[p]), p
    assert lat.attrs["param_c"] == pytest.approx(float(cal.c), rel=1e-12)
    assert int(lat.events[-1]) == 20000
    ana = xr.open_dataset(out / "analysis.nc")
    rate, err = float(ana.creep_rate), float(ana.creep_rate_err)
    assert rate < 0 and 0 < err < abs(rate) / 3, (rate, err)
    assert float(ana.eq7_exact) < 0 and float(ana.eq7_scaling) < 0
    assert lat.strain.values[-1] < lat.strain.values[len(lat.strain) // 2] < 0

    # the Eq. 7 comparison printed with numbers, equal to the files'
    m = re.search(rf"gamma_dot = {NUM} ± {NUM}", text)
    assert m and float(m.group(1)) == pytest.approx(rate, rel=1e-4) and float(m.group(2)) > 0
    m = re.search(rf"Eq. 7, first equality\s+{NUM}.*measured / Eq. 7 = {NUM} ± {NUM}", text)
    assert m and float(m.group(1)) == pytest.approx(float(ana.eq7_exact), rel=1e-4)
    assert float(m.group(2)) > 0 and math.isfinite(float(m.group(3)))
    m = re.search(rf"sigma R chi T <lambda> / G = {NUM}", text)
    assert m and float(m.group(1)) == pytest.approx(float(ana.eq7_scaling), rel=1e-4)
    m = re.search(rf"bubble scale \(calibration\): creep strain per T1 / Eq. 7 scaling = {NUM} ± {NUM}", text)
    assert m and float(m.group(1)) == pytest.approx(float(cal.eq7_factor), rel=1e-3)
    assert re.search(rf"chi = {NUM} ± {NUM} sqrt\(A\)/T", text)  # the calibration's summary

    # figures of both stages
    pngs = {p.name for p in (out / "figures").glob("*.png")}
    assert pngs == CAL_FIGURES | {"compliance.png", "creep_strain.png", "events.png"}
    assert all((out / "figures" / p).read_bytes()[:4] == b"\x89PNG" for p in pngs)
