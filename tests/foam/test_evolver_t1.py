"""The T1 strain steps against Surface Evolver (``mesofoam study evolver-t1``, issue #14): a small
version of docs/calibration.md's table, through the command line."""
import shutil

import numpy as np
import pytest
import xarray as xr

from mesofoam.cli import main

EVOLVER = shutil.which("evolver-nox-d")


@pytest.mark.evolver
@pytest.mark.skipif(EVOLVER is None, reason="evolver-nox-d (Debian package evolver-nox) not installed")
def test_t1_stress_jumps_agree_with_evolver(tmp_path):
    out = tmp_path / "o"
    assert main(["study", "evolver-t1", "--bubbles", "60", "--t1s", "5", "--seed", "2", "--out", str(out)]) == 0
    ds = xr.open_dataset(out / "evolver_t1.nc")
    assert ds.sizes["t1"] == 5
    # the two codes relaxed the same states: Evolver changed no topology, flipped no film, found minima
    assert ds.evolver_topology_kept.all() and ds.mesofoam_converged.all() and (ds.mesofoam_stable == 1).all()
    for s in ("before", "after"):
        assert (ds[f"evolver_reversed_films_{s}"] == 0).all()
        assert (ds[f"evolver_negative_eigenvalues_{s}"] == 0).all()
        assert (ds[f"evolver_lowest_eigenvalue_{s}"] > 0).all()
        assert float(ds[f"evolver_max_force_{s}"].max()) < 1e-9  # Evolver at its equilibrium (vertex 1 pinned)
    # every T1 moves the stress, and the jumps agree to 1e-4 relative (the target)
    assert (np.abs(ds.dsigma_mesofoam) > 1e-5).all()
    assert float(ds.rel_diff_dsigma.max()) < 1e-4
    assert float(ds.rel_diff_sigma_before.max()) < 1e-4 and float(ds.rel_diff_sigma_after.max()) < 1e-4
    # the first-order strain step -Δσ/G is the recorded nonlinear one up to its O(δγ) correction, which the
    # trapezoid rule (G at both ends of the jump) removes to second order
    assert float(ds.rel_diff_delta_gamma.max()) < 2e-2
    assert (ds.rel_diff_delta_gamma_trapezoid < ds.rel_diff_delta_gamma).all()
    assert float(ds.rel_diff_delta_gamma_trapezoid.max()) < 1e-3
    text = (out / "evolver_t1.md").read_text()
    assert text.startswith("`mesofoam study evolver-t1 --bubbles 60") and "| Δσ, Evolver vs mesofoam |" in text
    assert len(list((out / "evolver").glob("*.dmp"))) == 10


@pytest.mark.parametrize("argv, message", [
    (["--bubbles", "5"], "--bubbles must be a whole number from 20 to 2000, got 5"),
    (["--t1s", "x"], "expected a whole number, got 'x'"),
    (["--stress", "nan"], "expected a finite number"),
])
def test_bad_arguments_are_one_line_errors(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as exc:
        main(["study", "evolver-t1", *argv, "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_out_must_be_a_folder(tmp_path, capsys):
    (tmp_path / "f").write_text("")
    assert main(["study", "evolver-t1", "--out", str(tmp_path / "f")]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err
