"""The calibration Dataset: round trip, what the lattice reads, clear refusals, scene, ensemble, CLI."""
from dataclasses import replace
from pathlib import Path

import functools

import numpy as np
import pytest
import xarray as xr

from mesofoam.calibrate import jackknife
from mesofoam.calibrate.config import CalibrateConfig
from mesofoam.core import schema
from mesofoam.scene import load as load_scene
from mesofoam.core.contract import CALIBRATION_VARIABLES
from mesofoam.calibrate.calibration import (build_calibration, convergence, pool_directory, pool_runs,
                                   read_calibration, write_calibration)
from mesofoam.calibrate.ensemble import run_ensemble, sample_seeds
from mesofoam.calibrate.figures import write_figures
from mesofoam.cli import main
from mesofoam.core.errors import InputError, SceneError
from mesofoam.core.io import provenance, write_dataset
from mesofoam.lattice.params import LatticeParams

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def calib(synth):
    pooled = pool_runs(*synth.ensemble(21, samples=6, R0=0.08))
    return build_calibration(pooled, n_boot=100, attrs=provenance(scene="[calibrate]\nsamples = 6\n", seed=21))


def test_round_trip_identical(calib, tmp_path):
    path = write_calibration(calib, tmp_path / "calibration.nc")
    back = read_calibration(path)
    xr.testing.assert_identical(calib, back)


def test_every_parameter_has_units_long_name_and_error(calib):
    for name, unit in CALIBRATION_VARIABLES.items():
        assert calib[name].attrs["units"] == unit and calib[name].attrs["long_name"]
        assert calib[f"{name}_err"].attrs["units"] == unit
    for v in calib.variables:
        assert "units" in calib[v].attrs or calib[v].dtype.kind in "OU", v
    assert calib.attrs["alpha_law"] in ("halves", "two_state")
    assert "numpy_version" in calib.attrs and "samples = 6" in calib.attrs["scene"]


def test_lattice_reads_the_file(calib, tmp_path):
    path = write_calibration(calib, tmp_path / "calibration.nc")
    p = LatticeParams.from_calibration(path)
    assert p.G == pytest.approx(float(calib.G))
    assert p.c == pytest.approx(float(calib.c))
    assert p.c == pytest.approx(2 * float(calib.G) * float(calib.A_cal) * float(calib.k))
    assert p.chi == pytest.approx(float(calib.chi)) and p.R == pytest.approx(float(calib.R))
    assert p.lambda_law == "empirical" and len(p.lambda_samples) == calib.sizes["t1"]
    assert p.alpha_law == calib.attrs["alpha_law"]
    assert p.source["calibration_sha256"]


def test_fitted_values_of_a_known_table(synth, calib):
    """The assembled file carries the recovered parameters (within 3 of its own sigmas)."""
    for name, true in (("k", synth.TRUE["k"]), ("chi", synth.TRUE["chi"]), ("lambda_mean", synth.TRUE["lam"]),
                       ("fraction_4_to_3", synth.TRUE["f43"])):
        assert abs(float(calib[name]) - true) < 3 * float(calib[f"{name}_err"]), name


def test_c_tangent_removes_the_softening_of_the_foam(synth):
    """Synthetic foams whose modulus halves over the run (G(t) = G (1 + t/10)^(-1/2) to t = 40) with a
    fixed dipole strength: δγ grows as G falls. c (the starting G) is biased high by the mean of G/G(t);
    c_tangent, with each T1's G, recovers 2 G A k within 3 of its sigmas. Without softening both agree."""
    soft = build_calibration(pool_runs(*synth.ensemble(23, samples=6, R0=0.08, g_decay=0.1)), n_boot=100)
    true_c = 2 * synth.TRUE["G"] * float(soft.A_cal) * synth.TRUE["k"]
    assert abs(float(soft.c_tangent) - true_c) < 3 * float(soft.c_tangent_err)
    assert float(soft.c) > true_c + 5 * float(soft.c_err)  # the bias c_tangent removes
    assert float(soft.G_t1_mean) < 0.8 * float(soft.G)
    stiff = build_calibration(pool_runs(*synth.ensemble(23, samples=6, R0=0.08)), n_boot=100)
    assert float(stiff.c_tangent) == pytest.approx(float(stiff.c), rel=0.02)


def test_runs_without_t1_modulus_pool_and_calibrate_without_c_tangent(synth):
    dss, *rest = synth.ensemble(24, samples=3, R0=0.08)
    dss = [ds.drop_vars("t1_shear_modulus") for ds in dss[:-1]] + dss[-1:]  # older runs lack it
    out = build_calibration(pool_runs(dss, *rest), n_boot=50)
    assert "t1_shear_modulus" not in out and np.isnan(float(out.c_tangent)) and np.isfinite(float(out.c))


def test_wrong_units_or_missing_variable_refused(calib, tmp_path):
    bad = calib.copy()
    bad["chi"] = bad.chi.assign_attrs(units="1/T")
    write_dataset(bad, tmp_path / "bad.nc")
    with pytest.raises(InputError, match=r"chi has units '1/T', expected 'sqrt\(A\)/T'"):
        read_calibration(tmp_path / "bad.nc")
    write_dataset(calib.drop_vars("R_err"), tmp_path / "missing.nc")
    with pytest.raises(InputError, match="R_err is missing"):
        read_calibration(tmp_path / "missing.nc")


def test_one_stress_or_no_t1s_fails_clearly(synth):
    one = pool_runs(*synth.ensemble(3, samples=3, stresses=(0.05,)))
    with pytest.raises(InputError, match="two or more stresses"):
        build_calibration(one)
    rng = np.random.default_rng(0)
    empty = [synth.creep_run(rng, s, R0=1e-9) for s in (-0.1, 0.1) for _ in range(2)]
    none = pool_runs(empty, [0, 0, 1, 1], [-0.4, 0.4, -0.4, 0.4], [0.4, 0.4], [0.24, 0.24], [0.0, 0.0])
    assert none.sizes["t1"] == 0
    with pytest.raises(InputError, match="produced no T1s"):
        build_calibration(none)


def test_figures_are_written(calib, tmp_path):
    paths = write_figures(calib, tmp_path / "fig")
    names = {p.name for p in paths}
    for fig in ("fig2a", "fig2b", "fig3a", "fig3b", "fig4a", "fig4b", "creep_curves"):
        assert any(n.startswith(fig) for n in names), fig
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000


# ------------------------------------------------------------------ scene


def _cal(table):
    return schema.parse(CalibrateConfig, table, "[calibrate]")


def test_scene_validation(tmp_path):
    assert _cal({}).samples == 10
    with pytest.raises(SceneError, match="unknown key 'sample'; allowed: effects, samples, bubbles"):
        _cal({"sample": 3})
    with pytest.raises(SceneError, match="stress_fractions = \\[0.1\\] is not allowed"):
        _cal({"stress_fractions": [0.1]})
    with pytest.raises(SceneError, match="until_bubbles = 100 must be below bubbles = 80"):
        _cal({"bubbles": 80, "until_bubbles": 100})
    with pytest.raises(SceneError, match="samples = True is not allowed"):
        _cal({"samples": True})
    f = tmp_path / "s.toml"
    f.write_text("[calibrate]\nsamples = 2\n[extra]\n")
    with pytest.raises(SceneError, match="unknown key 'extra'"):
        load_scene(f)
    for name in ("calibration-small.toml", "paper-calibration.toml", "default.toml"):
        cfg = load_scene(ROOT / "runs" / name).calibrate
        assert cfg.samples >= 3 and len(set(cfg.stress_fractions)) >= 3
    assert load_scene(ROOT / "runs" / "paper-calibration.toml").calibrate.bubbles == 400


def test_cli_scene_error_is_one_line(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text("[calibrate]\nsamples = 2\nworker = 3\n")
    assert main(["calibrate", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown key 'worker'" in err[0]


# ------------------------------------------------------------------ ensemble orchestration (stand-ins)


def fake_shear(spec):
    rng = np.random.default_rng(spec["seed"])
    return {"G": 0.41 + 0.01 * rng.standard_normal(), "sigma_y": 0.24 + 0.01 * rng.standard_normal(),
            "sigma_y_err": 0.003}


def fake_creep(spec, synth=None):
    """A synthetic run drawn from the sample's seed and the stress: deterministic per task."""
    ss = spec["seed"]
    rng = np.random.default_rng(np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, int(1e6 * (1 + spec["fraction"])))))
    ds = synth.creep_run(rng, spec["sigma"], n0=spec["bubbles"], R0=0.05)
    return ds.assign_attrs(sample=spec["sample"], stress_fraction=spec["fraction"])


@pytest.fixture(scope="module")
def local_client():
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0") as cl, \
            Client(cl) as client:
        yield client


def test_ensemble_independent_of_workers(local_client, tmp_path, synth):
    fake_creep_ = functools.partial(fake_creep, synth=synth)
    cfg = _cal({"samples": 4, "bubbles": 50, "until_bubbles": 25, "stress_fractions": [-0.2, 0.0, 0.2]})
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cl, \
            Client(cl) as one:
        a, info = run_ensemble(cfg, client=one, shear_fn=fake_shear, creep_fn=fake_creep_, progress=lambda s: None)
    b, _ = run_ensemble(cfg, client=local_client, shear_fn=fake_shear, creep_fn=fake_creep_,
                        runs_dir=tmp_path / "runs", progress=lambda s: None)
    xr.testing.assert_identical(a, b)
    assert a.sizes["run"] == 12 and sorted(set(a.run_sample.values)) == [0, 1, 2, 3]
    sy = float(a.foam_sigma_y.mean())
    np.testing.assert_allclose(a.run_stress.values, a.run_stress_fraction.values * sy)
    assert info["ensemble_sigma_y"] == pytest.approx(sy)
    # each sample its own spawned seed; a re-run resumes from the saved runs
    keys = [s.spawn_key for s in sample_seeds(cfg)]
    assert len(set(keys)) == 4
    assert len(list((tmp_path / "runs").glob("sample*.nc"))) == 12 and (tmp_path / "runs" / "ramps.nc").is_file()
    msgs = []
    c, _ = run_ensemble(cfg, client=local_client, shear_fn=fake_shear, creep_fn=None, runs_dir=tmp_path / "runs",
                        progress=msgs.append)
    assert any("resuming: 12 of 12" in m for m in msgs)
    xr.testing.assert_identical(b, c)
    # the saved runs pool again (what an unfinished ensemble is analysed with)
    saved = pool_directory(tmp_path / "runs")
    for v in ("run_stress", "run_strain", "delta_gamma", "sample", "foam_sigma_y"):
        np.testing.assert_array_equal(saved[v].values, b[v].values)
    rows = convergence(b, [2, 4], n_boot=200)
    assert rows[1]["t1s"] == b.sizes["t1"] and rows[0]["t1s"] < rows[1]["t1s"]
    # a different seed gives a different ensemble
    d, _ = run_ensemble(replace(cfg, seed=2), client=local_client, shear_fn=fake_shear, creep_fn=fake_creep_,
                        progress=lambda s: None)
    assert not np.array_equal(d.foam_G.values, a.foam_G.values)


@pytest.mark.slow
def test_small_scene_end_to_end(tmp_path, capsys):
    """runs/calibration-small.toml through the CLI: real foams, real creep (about a minute on 2 cores)."""
    out = tmp_path / "cal"
    assert main(["calibrate", str(ROOT / "runs" / "calibration-small.toml"), "--out", str(out)]) == 0
    ds = read_calibration(out / "calibration.nc")
    p = LatticeParams.from_calibration(out / "calibration.nc")
    assert ds.sizes["run"] == 9 and ds.sizes["t1"] > 200
    assert 0.3 < float(ds.G) < 0.4653 and 0 < float(ds.sigma_y) < float(ds.G)
    # Eq. 6 and the stress bias are there in real foams: positive k and chi, many sigmas from zero
    assert float(ds.k) > 5 * float(ds.k_err) and float(ds.chi) > 3 * float(ds.chi_err)
    assert abs(float(ds.alpha_b_slope) - 1) < 0.1
    assert p.c == pytest.approx(float(ds.c)) and p.c > 0
    assert len(list((out / "figures").glob("*.png"))) >= 7
    assert "wrote" in capsys.readouterr().out
    # --jackknife: the same calibration (its runs reused), and beside it one per foam left out
    capsys.readouterr()
    assert main(["calibrate", str(ROOT / "runs" / "calibration-small.toml"), "--out", str(out), "--jackknife",
                 "--no-progress"]) == 0
    assert "calibrations with one foam left out" in capsys.readouterr().out
    left = jackknife.beside(out / "calibration.nc")
    assert len(left) == ds.sizes["foam"] == 3
    assert all(read_calibration(f).sizes["foam"] == 2 for f in left)
    xr.testing.assert_identical(read_calibration(out / "calibration.nc").drop_attrs(), ds.drop_attrs())


def test_age_bins_are_a_fit_setting(synth):
    """age_bins changes the ageing laws' bins, not the runs: the runs' key stays, the calibration file's
    key (fitted_key) changes; the laws come on that many bins, over the same span, and a law measured on
    finer bins averages back to the coarse one (⟨A⟩ per bin, weighted by the bins' span)."""
    import dataclasses

    from mesofoam.calibrate.config import CalibrateConfig

    cfg = CalibrateConfig()
    fine = dataclasses.replace(cfg, age_bins=10)
    assert fine.key() == cfg.key() and fine.fitted_key() != cfg.fitted_key()
    pooled = pool_runs(*synth.ensemble(23, samples=6, R0=0.08, g_decay=0.1))
    five, ten = build_calibration(pooled, n_boot=50), build_calibration(pooled, n_boot=50, age_bins=10)
    assert five.sizes["age"] == 5 and ten.sizes["age"] == 10
    assert float(ten.age_edge[-1]) == float(five.age_edge[-1])
    np.testing.assert_allclose(ten.age_mean_area.values.reshape(5, 2).mean(axis=1), five.age_mean_area.values,
                               rtol=1e-12)
