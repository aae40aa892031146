"""A small version of the multiscale study (mesofoam study multiscale, docs/multiscale.md): calibration on
3 x 20 bubbles, predictions and direct runs of 20 and 40 bubbles at +0.25 sigma_y; files written, the
comparison's numbers consistent with the files they come from, the strain budget adding up, and a re-run
that only reads what is there."""
import numpy as np
import pytest
import xarray as xr

from mesofoam import estimators as est
from mesofoam.calibrate import jackknife
from mesofoam.calibrate.budget import budget
from mesofoam.cli import main

SCENE = """
seed = 5
[multiscale]
bubbles = 20
samples = 3
calibration_stresses = [-0.25, 0.0, 0.25]
sizes = [1, 2]
direct_samples = [3, 2]
stresses = [0.25]
lattice_samples = 6
workers = 2
n_boot = 50
jackknife_models = ["mean_field"]
replicate_seeds = [6]
"""


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    d = tmp_path_factory.mktemp("ms")
    scene = d / "ms.toml"
    scene.write_text(SCENE)
    assert main(["study", "multiscale", str(scene), "--out", str(d / "out")]) == 0
    return d, scene


def test_files_and_the_comparison(study):
    d, _ = study
    out = d / "out"
    for f in ("multiscale.nc", "multiscale.md", "figures/compliance.png", "calibration/calibration.nc"):
        assert (out / f).is_file(), f
    ds = xr.open_dataset(out / "multiscale.nc")
    assert list(ds["size"].values) == [20, 40] and list(ds.model.values) == ["mean_field", "mean_field_constant_length",
                                                                           "elastic_interactions"]
    # the direct creep strain is the mean over its runs of gamma(t_c) - gamma(0)
    runs = sorted((out / "direct").glob("N40_*.nc"))
    assert len(runs) == 2
    t_c = float(ds.t_c.sel(size=40, stress=0.25, model="mean_field"))
    c_plastic = float(xr.open_dataset(out / "calibration" / "calibration.nc").c_plastic)
    strains = []
    for f in runs:
        r = xr.open_dataset(f)
        strains.append(np.interp(t_c, r.time.values, r.strain.values) - float(r.strain[0]))
        b = budget(r)  # the budget adds up to the run's strain
        parts = b["single_t1"] + b["cascade"] + b["t2"] + b["smooth"]
        assert parts == pytest.approx(b["total"], abs=1e-12)
        assert b["plastic"] + b["softening"] == pytest.approx(b["total"], abs=1e-12)
        d = budget(r, c_plastic)  # the dipole law's strain of the T1s, forward under forward stress
        assert d["dipoles"] + d["rest"] == pytest.approx(d["total"], abs=1e-12) and d["dipoles"] > 0
    assert float(ds.direct.sel(size=40, stress=0.25, model="mean_field")) == pytest.approx(np.mean(strains), rel=1e-12)
    # the lattice number is the prediction file's, at the same time
    p = xr.open_dataset(next((out / "predict").glob("N40_*mean_field.nc")))
    lat = np.mean([np.interp(t_c, p.time.values, s) - s[0] for s in p.sample_strain.values])
    assert float(ds.lattice.sel(size=40, stress=0.25, model="mean_field")) == pytest.approx(lat, rel=1e-12)
    assert p.attrs["calibration_sha256"] and p.attrs["model"] == "mean_field"
    # the calibration's own error (mean_field only): the jackknife of the left-out calibrations' predictions
    m = int(xr.open_dataset(out / "calibration" / "calibration.nc").sizes["foam"])
    jk = sorted((out / "calibration" / "jackknife").glob("without-*.nc"))
    assert len(jk) == m == 3
    reps = [[np.mean([np.interp(t_c, q.time.values, s) - s[0] for s in q.sample_strain.values])
             for q in (xr.open_dataset(f) for f in sorted(seed.glob("without-*/N40_*mean_field.nc")))]
            for seed in sorted((out / "predict" / "jackknife").iterdir())]
    assert len(reps) == 2 and len(reps[0]) == len(reps[1]) == m
    row = ds.sel(size=40, stress=0.25, model="mean_field")
    assert float(row.calibration_err) == pytest.approx(jackknife.standard_error(*reps), rel=1e-12)
    assert reps[0] != reps[1] and len(set(reps[0])) == m  # other seeds, other calibrations: other numbers
    comb = np.sqrt(float(row.direct_err) ** 2 + float(row.lattice_err) ** 2 + float(row.calibration_err) ** 2)
    assert float(row.sigmas_total) == pytest.approx((float(row.lattice) - float(row.direct)) / comb, rel=1e-12)
    assert abs(float(row.sigmas_total)) <= abs(float(row.sigmas))
    other = ds.sel(size=40, stress=0.25, model="elastic_interactions")
    assert np.isnan(float(other.calibration_err)) and int(other.agrees_total) == -1
    # the lattice against its own calibration foams: their creep at the earliest end of their runs
    cal_runs = [xr.open_dataset(f) for f in sorted((out / "calibration" / "calibrate_runs").glob("*/sample*_stress*.nc"))]
    at_025 = [r for r in cal_runs if r.attrs["stress_fraction"] == 0.25]
    assert len(at_025) == 3
    t_own = min(float(r.time[-1]) for r in at_025)
    own = np.mean([np.interp(t_own, r.time.values, r.strain.values) - float(r.strain[0]) for r in at_025])
    md = (out / "multiscale.md").read_text()
    line = next(x for x in md.splitlines() if x.startswith("| +0.25 | mean_field |"))
    assert f"| {own:+.4f} ± " in line and f"| {t_own:.3g} |" in line
    cal_ds = xr.load_dataset(out / "calibration" / "calibration.nc")
    # the memory's standard error: over the runs (direct) and the lattice samples
    loaded = [xr.load_dataset(f) for f in runs]  # (read once, closed: HDF5 dislikes a file opened many times)
    mem = [est.memory(est.from_bubble(r).select(est.from_bubble(r).time <= t_c), 0.5)[0] for r in loaded]
    mem = np.array([m for m in mem if np.isfinite(m)])
    row = ds.sel(size=40, stress=0.25, model="mean_field")
    assert float(row.memory_direct) == pytest.approx(mem.mean(), rel=1e-12)
    if mem.size >= 2:
        assert float(row.memory_direct_err) == pytest.approx(mem.std(ddof=1) / np.sqrt(mem.size), rel=1e-12)
    lm = p.memory.values[np.isfinite(p.memory.values)]
    assert float(row.memory_lattice_err) == pytest.approx(lm.std(ddof=1) / np.sqrt(lm.size), rel=1e-12)
    # early times: the direct T1s per bubble by the end of the first age window, and the lattice's expected
    from mesofoam.lattice.ageing import AgeingLaw
    law = AgeingLaw.from_calibration(cal_ds, "cal")
    by = np.mean([(r.t1_time.values < 0.2).sum() for r in loaded]) / 40
    assert f"| 40 | +0.25 | 0–0.2 | {by:.3f} | {law.events_by(40, 0.2) / 40:.3f} | " in (out / "multiscale.md").read_text()
    # a creep under positive stress: both scales strain forward
    assert float(ds.direct.sel(size=40, stress=0.25, model="mean_field")) > 0
    assert float(ds.lattice.sel(size=40, stress=0.25, model="mean_field")) > 0
    assert "| 40 | +0.25 | mean_field |" in (out / "multiscale.md").read_text()
    # the T1 footprints: second moments of the four bubbles (a disk) and of their ring (an annulus)
    cal = xr.open_dataset(out / "calibration" / "calibration.nc")
    core, ring = cal.t1_area_core.values, cal.t1_area_ring.values
    assert float(cal.footprint_source) == pytest.approx(np.mean(core) / (4 * np.pi), rel=1e-12)
    assert float(cal.footprint_reading) == pytest.approx(np.mean(2 * core + ring) / (4 * np.pi), rel=1e-12)
    assert 0 < float(cal.footprint_source_err) < float(cal.footprint_source) < float(cal.footprint_reading)
    # the local stress at the events, one estimator for the calibration's runs and the lattice's
    md = (out / "multiscale.md").read_text()
    assert "| bubble (calibration runs) | 20 | 9 |" in md and "| lattice `elastic_interactions` | 40 | 6 |" in md
    # the shape of the rule: both shapes fitted to the calibration's T1s against their run's imposed stress
    fits = est.bias_shape(cal.alpha.values, cal.run_stress.values[cal.t1_run.values.astype(int)])
    line = next(x for x in md.splitlines() if x.startswith("| imposed σ | tanh |"))
    assert f"| {fits['tanh']['chi']:.2f} ± " in line
    assert f"| {fits['tanh']['loglik'] - fits['linear']['loglik']:+.2f} |" in line
    # the film-length coupling moves the mean-field creep the way the calibrated beta says
    beta = float(xr.open_dataset(out / "calibration" / "calibration.nc").lambda_alpha_coupling)
    fixed = float(ds.lattice.sel(size=40, stress=0.25, model="mean_field_constant_length"))
    assert (float(ds.lattice.sel(size=40, stress=0.25, model="mean_field")) - fixed) * beta > 0


def test_an_independent_calibration_predicts_the_same_rows(study):
    """replicate_seeds: the calibration made again on other foams (seed 6), its predictions held against
    the same direct runs at the same t_c, and its departure from the study's own prediction in units of
    the jackknife's sqrt(2) s_J."""
    d, _ = study
    out = d / "out"
    ds, rep = xr.open_dataset(out / "multiscale.nc"), xr.open_dataset(out / "replication.nc")
    assert list(rep.seed.values) == [6] and list(rep.model.values) == ["mean_field"]
    main_cal = xr.open_dataset(out / "calibration" / "calibration.nc")
    other = xr.open_dataset(out / "calibration-seed6" / "calibration.nc")
    assert other.attrs["calibration_key"] != main_cal.attrs["calibration_key"]
    assert other.sizes["foam"] == main_cal.sizes["foam"] == 3
    assert float(other.sigma_y) != float(main_cal.sigma_y)  # other foams, other numbers
    assert float(rep.sigma_y.sel(seed=6)) == pytest.approx(float(other.sigma_y), rel=1e-12)
    row, r = ds.sel(size=40, stress=0.25, model="mean_field"), rep.sel(seed=6, size=40, stress=0.25, model="mean_field")
    p = xr.open_dataset(next((out / "predict" / "replica" / "seed6").glob("N40_*mean_field.nc")))
    assert p.attrs["calibration_sha256"] != xr.open_dataset(next((out / "predict").glob("N40_*mean_field.nc"))).attrs[
        "calibration_sha256"]
    t_c = float(row.t_c)
    lat = np.array([np.interp(t_c, p.time.values, s) - s[0] for s in p.sample_strain.values])
    assert float(r.lattice) == pytest.approx(lat.mean(), rel=1e-12)
    lse = lat.std(ddof=1) / np.sqrt(lat.size)
    assert float(r.lattice_err) == pytest.approx(lse, rel=1e-12)
    dm, dse, cal_err = float(row.direct), float(row.direct_err), float(row.calibration_err)
    assert float(r.sigmas) == pytest.approx((lat.mean() - dm) / np.hypot(dse, lse), rel=1e-12)
    assert float(r.sigmas_total) == pytest.approx((lat.mean() - dm) / np.sqrt(dse**2 + lse**2 + cal_err**2), rel=1e-12)
    spread = np.sqrt(2 * cal_err**2 + lse**2 + float(row.lattice_err) ** 2)
    assert float(r.departure) == pytest.approx((lat.mean() - float(row.lattice)) / spread, rel=1e-12)
    ok = abs(lat.mean() - dm) <= max(0.1 * abs(dm), 2 * np.hypot(dse, lse))
    assert int(r.agrees) == int(ok)
    # two calibrations: the sd of their two predictions, less the mean lattice variance, over s_J
    sd = np.sqrt(max(0.0, np.var([float(row.lattice), lat.mean()], ddof=1) - (float(row.lattice_err) ** 2 + lse**2) / 2))
    assert float(rep.calibration_sd.sel(size=40, stress=0.25, model="mean_field")) == pytest.approx(sd, rel=1e-12, abs=1e-15)
    assert float(rep.calibration_sd_ratio.sel(size=40, stress=0.25, model="mean_field")) == pytest.approx(
        sd / cal_err, rel=1e-12, abs=1e-15)
    two = [float(row.lattice), lat.mean()]
    assert float(rep.mean_prediction.sel(size=40, stress=0.25, model="mean_field")) == pytest.approx(np.mean(two), rel=1e-12)
    assert float(rep.mean_prediction_err.sel(size=40, stress=0.25, model="mean_field")) == pytest.approx(
        np.std(two, ddof=1) / np.sqrt(2), rel=1e-12)
    md = (out / "multiscale.md").read_text()
    assert "## Independent calibrations" in md
    assert f"| 6 | 40 | +0.25 | mean_field | {dm:+.4f} ± {dse:.4f} | {float(row.lattice):+.4f} | {lat.mean():+.4f} ± " in md


def test_replicate_seeds_need_jackknife_models_and_other_seeds(tmp_path):
    from mesofoam.core.errors import SceneError
    from mesofoam.study.settings import MultiscaleConfig

    with pytest.raises(SceneError, match="replicate_seeds needs jackknife_models"):
        MultiscaleConfig(replicate_seeds=(6,))
    with pytest.raises(SceneError, match="must differ from the study's seed 13"):
        MultiscaleConfig(replicate_seeds=(13,), models=("mean_field",), jackknife_models=("mean_field",))


def test_a_rerun_only_reads(study, capsys):
    d, scene = study
    before = {f: f.stat().st_mtime_ns for f in (d / "out" / "direct").glob("*.nc")}
    before.update({f: f.stat().st_mtime_ns for f in (d / "out" / "predict").glob("*.nc")})
    ref = xr.open_dataset(d / "out" / "multiscale.nc").drop_attrs()
    capsys.readouterr()
    assert main(["study", "multiscale", str(scene), "--out", str(d / "out")]) == 0
    err = capsys.readouterr().err
    assert "direct bubble-scale runs to do" not in err
    after = {f: f.stat().st_mtime_ns for f in before}
    assert after == before
    xr.testing.assert_identical(ref, xr.open_dataset(d / "out" / "multiscale.nc").drop_attrs())


def test_predict_command(study, tmp_path, capsys):
    """mesofoam predict on the study's calibration: the variables the issue names, consistent with each
    other (J = gamma/sigma, s.e. = sd/sqrt(K), N(t_end) = M from the coarsening law), the default model,
    seeded (same seed same file); bad arguments one line, exit 2, nothing written."""
    from mesofoam.prediction_models import DEFAULT_MODEL

    d, _ = study
    cal = str(d / "out" / "calibration" / "calibration.nc")
    sy = float(xr.open_dataset(cal).sigma_y)
    args = ["predict", cal, "--bubbles", "40", "--stress", f"{0.25 * sy}", "--until-bubbles", "20",
            "--samples", "4", "--no-progress", "--out"]
    assert main(args + [str(tmp_path / "a.nc")]) == 0
    assert main(args + [str(tmp_path / "b.nc"), "--seed", "0"]) == 0
    a, b = xr.open_dataset(tmp_path / "a.nc"), xr.open_dataset(tmp_path / "b.nc")
    xr.testing.assert_identical(a.drop_attrs(), b.drop_attrs())
    assert a.attrs["model"] == DEFAULT_MODEL and a.attrs["calibration_sha256"]
    np.testing.assert_allclose(a.compliance.values, a.strain.values / (0.25 * sy), rtol=1e-12)
    np.testing.assert_allclose(a.strain_err.values, a.strain_sd.values / 2.0, rtol=1e-12)
    np.testing.assert_allclose(a.strain.values, a.sample_strain.mean("sample").values, rtol=1e-12)
    assert a.bubbles.values[0] == pytest.approx(40) and a.bubbles.values[-1] == pytest.approx(20, rel=1e-6)
    assert float(a.creep_strain[-1]) > 0
    capsys.readouterr()
    for bad, match in ((["--until-bubbles", "40"], "--until-bubbles"), (["--stress", f"{2 * sy}"], "--stress = "),
                       (["--model", "nope"], "invalid choice")):
        out = tmp_path / "bad.nc"
        try:
            code = main(args[:-1] + bad + ["--out", str(out)])
        except SystemExit as e:  # argparse's own refusals
            code = e.code
        assert code == 2 and not out.exists()
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) <= 2 and match in err[-1], err
    # a calibration made before the smooth recovery was measured: the default model refuses it in one line
    old = tmp_path / "old.nc"
    xr.open_dataset(cal).drop_vars(["smooth_recovery", "smooth_recovery_err"]).to_netcdf(old)
    out = tmp_path / "old_pred.nc"
    assert main(["predict", str(old)] + args[2:-1] + ["--out", str(out)]) == 2 and not out.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert "has no smooth_recovery" in err[-1] and "--model mean_field" in err[-1], err
    assert main(["predict", str(old)] + args[2:-1] + ["--model", "mean_field", "--out", str(out)]) == 0


def test_predict_with_the_calibration_error(study, tmp_path, capsys):
    """predict --calibration-error: the left-out calibrations beside the file each predict again (the
    study's seeds and the repetition's), and the jackknife per time is the study's own numbers — the
    study's cached left-out predictions of the same point give the same s_J at every time; without the
    left-out calibrations, one line that says how to make them, exit 2, nothing written."""
    d, _ = study
    out = d / "out"
    cal = out / "calibration" / "calibration.nc"
    sy = float(xr.open_dataset(cal).sigma_y)
    f = 0.25
    path = tmp_path / "p.nc"
    assert main(["predict", str(cal), "--bubbles", "40", "--stress", f"{f * sy}", "--until-bubbles", "20",
                 "--samples", "6", "--model", "mean_field", "--seed", "5", "--calibration-error", "--no-progress",
                 "--out", str(path)]) == 0
    assert "from the calibration" in capsys.readouterr().out
    p = xr.open_dataset(path)
    np.testing.assert_allclose(p.strain_total_err.values, np.hypot(p.strain_err.values, p.strain_calibration_err.values),
                               rtol=1e-12)
    seeds = (5, jackknife.repeat_seed(5))
    assert sorted(x.name for x in (out / "predict" / "jackknife").iterdir()) == sorted(f"seed{s}" for s in seeds)
    a, b = (np.array([xr.open_dataset(g).strain.values
                      for g in sorted((out / "predict" / "jackknife" / f"seed{s}").glob("without-*/N40_*mean_field.nc"))])
            for s in seeds)
    assert a.shape == b.shape == (3, p.sizes["time"])
    for s in seeds:  # the same times as the full calibration's prediction
        for g in (out / "predict" / "jackknife" / f"seed{s}").glob("without-*/N40_*mean_field.nc"):
            np.testing.assert_array_equal(xr.open_dataset(g).time.values, p.time.values)
    for i in (50, 120, 199):
        assert float(p.strain_calibration_err[i]) == pytest.approx(jackknife.standard_error(a[:, i], b[:, i]), rel=1e-12)
        assert float(p.creep_strain_calibration_err[i]) == pytest.approx(
            jackknife.standard_error(a[:, i] - a[:, 0], b[:, i] - b[:, 0]), rel=1e-12)
    # a calibration without its left-out calibrations
    lone = tmp_path / "lone" / "calibration.nc"
    lone.parent.mkdir()
    lone.write_bytes(cal.read_bytes())
    bad = tmp_path / "bad.nc"
    assert main(["predict", str(lone), "--bubbles", "40", "--stress", f"{f * sy}", "--until-bubbles", "20",
                 "--calibration-error", "--no-progress", "--out", str(bad)]) == 2 and not bad.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--jackknife" in err[0] and "jackknife" in err[0], err


def test_the_odd_response_pairs_each_foam_with_itself():
    """(γ(+σ) − γ(−σ))/2 per foam, at any time, from the runs of the same foams: a drift every foam makes
    at both stresses cancels, and t is the earliest end of all the runs."""
    from mesofoam.study.multiscale import _odd_direct, _pairs

    def run(sample, f, end, rate, drift):
        t = np.linspace(0.0, end, 11)
        return (f"N40_f{f:+.3f}_s{sample:02d}.nc",
                xr.Dataset({"time": ("step", t), "strain": ("step", 0.1 + rate * np.sign(f) * t + drift * t)},
                           attrs={"sample": sample}))

    direct = dict([run(0, 0.25, 1.0, 0.02, 0.005), run(0, -0.25, 1.2, 0.02, 0.005),
                   run(1, 0.25, 1.1, 0.04, -0.01), run(1, -0.25, 0.9, 0.04, -0.01), run(0, 0.125, 0.5, 1.0, 0.0)])
    pairs, t_c = _pairs(direct, 40, 0.25)
    assert len(pairs) == 2 and t_c == 0.9
    np.testing.assert_allclose(_odd_direct(pairs, 0.5), [0.02 * 0.5, 0.04 * 0.5], rtol=1e-12)
