"""The foam command line: Datasets written, one-line errors with exit status 2, nothing overwritten."""
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from mesofoam.cli import main


def test_generate_then_relax_writes_dataset(tmp_path, capsys):
    fe = tmp_path / "f.fe"
    assert main(["foam", "generate", "--bubbles", "30", "--seed", "2", "--out", str(fe)]) == 0
    out = tmp_path / "r.nc"
    assert main(["foam", "relax", str(fe), "--stress", "0.01", "--out", str(out)]) == 0
    ds = xr.open_dataset(out)
    assert ds.sizes["bubble"] == 30
    for v in ("energy", "pressure", "area", "sides", "stress"):
        assert "units" in ds[v].attrs
    assert ds.stress.dims == ("i", "j")
    assert abs(float(ds.stress.sel(i=1, j=2)) - 0.01) <= 1e-10
    np.testing.assert_allclose(ds.area, ds.target_area, rtol=0, atol=1e-12)
    assert int(ds.sides.sum()) == 2 * ds.attrs["n_films"]


def _run(args):
    return subprocess.run([sys.executable, "-m", "mesofoam", *args], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(
    "args,message",
    [
        (["foam", "relax", "missing.fe", "--out", "x.nc"], "no such foam file"),
        (["foam", "generate", "--bubbles", "3", "--out", "x.fe"], "--bubbles must be a whole number from 10 to 1000000"),
        (["foam", "relax", "bad.fe", "--out", "x.nc"], "bad.fe"),
        (["foam", "relax", "good.fe", "--stress", "5", "--out", "x.nc"], "what the foam can hold"),
        (["foam", "relax", "good.fe", "--lc", "3", "--out", "x.nc"], "--lc must be between"),
        (["run", "bad.toml"], "[calibrate] unknown key 'bubble'"),
    ],
)
def test_bad_input_one_line_exit_2(tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.fe").write_text("STRING\nVERTICES\n1 0 0\n")
    main(["foam", "generate", "--bubbles", "20", "--seed", "1", "--out", str(tmp_path / "good.fe")])
    (tmp_path / "bad.toml").write_text("[calibrate]\nbubble = 10\n")
    (tmp_path / "x.nc").write_bytes(b"keep me")
    r = _run(args)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert message in lines[0]
    assert (tmp_path / "x.nc").read_bytes() == b"keep me"  # nothing already written is damaged


def test_relax_writes_the_file_xarrays_writer_would(tmp_path):
    """`foam relax` writes its file without xarray (core.io.write_variables); it is the file
    write_dataset makes of the same foam: same variables, dimensions, types, attributes (the floats'
    _FillValue NaN among them) and values, and xarray reads both as identical Datasets."""
    import netCDF4

    from mesofoam.calibrate.foam.dataset import foam_attrs, foam_dataset, foam_variables
    from mesofoam.calibrate.foam.generate import voronoi_foam
    from mesofoam.calibrate.foam.relax import relax
    from mesofoam.core.io import write_dataset, write_variables

    foam = voronoi_foam(40, seed=5)
    relax(foam)
    attrs = {"source": "x.fe", "imposed_stress": 0.0, "t1_count": 3, "tol": 1e-10}
    a = write_dataset(foam_dataset(foam, **attrs), tmp_path / "xarray.nc")
    b = write_variables(tmp_path / "plain.nc", foam_variables(foam), foam_attrs(foam, **attrs))
    with xr.open_dataset(a) as da, xr.open_dataset(b) as db:
        xr.testing.assert_identical(da.load(), db.load())
    with netCDF4.Dataset(a) as na, netCDF4.Dataset(b) as nb:
        assert {k: len(d) for k, d in na.dimensions.items()} == {k: len(d) for k, d in nb.dimensions.items()}
        assert na.__dict__ == nb.__dict__
        assert set(na.variables) == set(nb.variables)
        for name, va in na.variables.items():
            vb = nb.variables[name]
            assert (va.dtype, va.dimensions) == (vb.dtype, vb.dimensions), name
            assert set(va.ncattrs()) == set(vb.ncattrs()), name
            assert "_FillValue" in va.ncattrs() if va.dtype.kind == "f" else "_FillValue" not in va.ncattrs()
            np.testing.assert_array_equal(va[...], vb[...])


def test_write_variables_refuses_a_dimension_of_two_sizes(tmp_path):
    from mesofoam.core.io import write_variables

    with pytest.raises(ValueError, match="dimension bubble has 3, not 4"):
        write_variables(tmp_path / "x.nc", {"a": ("bubble", np.zeros(3), {}), "b": ("bubble", np.zeros(4), {})})
    assert not list(tmp_path.iterdir())
    with pytest.raises(ValueError, match="bool data; write_variables takes floats and integers"):
        write_variables(tmp_path / "x.nc", {"a": ("bubble", np.zeros(3, bool), {})})
    assert not list(tmp_path.iterdir())
