"""The calibration's own error (calibrate.jackknife): the delete-one jackknife on a known answer, its
noise-free cross product, and the left-out calibrations made from saved runs (cached by key)."""
import numpy as np
import pytest
import xarray as xr

from mesofoam.calibrate import jackknife
from mesofoam.calibrate.calibration import build_calibration, pool_directory, pool_runs
from mesofoam.core.errors import InputError
from mesofoam.core.io import read_dataset, write_dataset


def test_jackknife_of_a_mean_is_its_standard_error():
    """For θ = the mean, θ_j (the mean without x_j) gives s_J = sd(x)/√m exactly (Efron 1982, Eq. 3.3)."""
    x = np.random.default_rng(3).normal(2.0, 0.7, 25)
    left = (x.sum() - x) / (x.size - 1)
    assert jackknife.standard_error(left) == pytest.approx(x.std(ddof=1) / np.sqrt(x.size), rel=1e-12)
    # a repetition without noise gives the same; a constant has no error
    assert jackknife.standard_error(left, left) == pytest.approx(jackknife.standard_error(left), rel=1e-12)
    assert jackknife.standard_error(np.full(5, 3.0)) == 0.0
    assert np.isnan(jackknife.standard_error([1.0]))
    with pytest.raises(ValueError, match="repeat has 3 values for 4"):
        jackknife.standard_error([1.0, 2, 3, 4], [1.0, 2, 3])


def test_the_cross_product_takes_the_noise_out():
    """θ_j + independent noise of sd s inflates s_J² by about (m−1)²/m s²; two repetitions' cross product
    does not: over many draws its mean is the noise-free s_J², the single one's is that plus the noise."""
    rng = np.random.default_rng(8)
    m, s = 10, 0.01
    x = rng.normal(0, 0.1, m)
    true = jackknife.standard_error((x.sum() - x) / (m - 1)) ** 2
    clean = (x.sum() - x) / (m - 1)
    single, cross = [], []
    for _ in range(4000):
        a, b = clean + rng.normal(0, s, m), clean + rng.normal(0, s, m)
        single.append(jackknife.standard_error(a) ** 2)
        w = (m - 1) / m * np.sum((a - a.mean()) * (b - b.mean()))  # unclipped, to test the mean
        cross.append(w)
    assert np.mean(single) == pytest.approx(true + (m - 1) ** 2 / m * s**2, rel=0.05)
    assert np.mean(cross) == pytest.approx(true, rel=0.05)


def _save_runs(folder, synth, samples=4):
    """The synthetic ensemble as the files a calibration's runs folder holds."""
    datasets, smp, frac, G, sy, sye = synth.ensemble(31, samples=samples, R0=0.08)
    folder.mkdir()
    count = {}
    for ds, s, f in zip(datasets, smp, frac):
        j = count.setdefault(s, 0)
        count[s] += 1
        write_dataset(ds.assign_attrs(stress_fraction=float(f)), folder / f"sample{s:03d}_stress{j:02d}.nc")
    write_dataset(xr.Dataset({"G": ("foam", np.asarray(G)), "sigma_y": ("foam", np.asarray(sy)),
                              "sigma_y_err": ("foam", np.asarray(sye))}), folder / "ramps.nc")
    return datasets, smp, frac, G, sy, sye


def test_left_out_calibrations(tmp_path, synth):
    datasets, smp, frac, G, sy, sye = _save_runs(tmp_path / "runs", synth)
    m = len(G)
    # one foam left out: the others' runs, labelled 0..m-2, the same as pooling them directly
    keep = [i for i, s in enumerate(smp) if s != 2]
    direct = pool_runs([datasets[i] for i in keep], [smp[i] - (smp[i] > 2) for i in keep], [frac[i] for i in keep],
                       np.delete(G, 2), np.delete(sy, 2), np.delete(sye, 2))
    got = pool_directory(tmp_path / "runs", leave_out=2)
    assert got.sizes["foam"] == m - 1
    for v in ("run_stress", "run_strain", "delta_gamma", "sample", "foam_G", "alpha"):
        np.testing.assert_array_equal(got[v].values, direct[v].values)
    with pytest.raises(InputError, match=f"leave_out must be 0..{m - 1}"):
        pool_directory(tmp_path / "runs", leave_out=m)
    # the left-out calibrations: one per foam, fitted as the calibration is, cached by the key
    paths = jackknife.left_out_calibrations(tmp_path / "runs", tmp_path / "jk", key="k1", n_boot=50, seed=4)
    assert [p.name for p in paths] == [f"without-{j:03d}.nc" for j in range(m)]
    chi = [float(read_dataset(p).chi) for p in paths]
    ref = build_calibration(pool_directory(tmp_path / "runs", leave_out=1), n_boot=50, seed=4)
    assert chi[1] == pytest.approx(float(ref.chi), rel=1e-12) and len(set(chi)) == m
    full = build_calibration(pool_directory(tmp_path / "runs"), n_boot=50, seed=4)
    # leaving a foam out moves chi around the full calibration's value, by about its bootstrap error
    s_j = jackknife.standard_error(chi)
    assert min(chi) < float(full.chi) < max(chi) and 0.3 < s_j / float(full.chi_err) < 3
    stamps = [p.stat().st_mtime_ns for p in paths]
    jackknife.left_out_calibrations(tmp_path / "runs", tmp_path / "jk", key="k1", n_boot=50, seed=4)
    assert [p.stat().st_mtime_ns for p in paths] == stamps  # read, not made again
    jackknife.left_out_calibrations(tmp_path / "runs", tmp_path / "jk", key="k2", n_boot=50, seed=4)
    assert all(p.stat().st_mtime_ns != t for p, t in zip(paths, stamps))  # another calibration: again
