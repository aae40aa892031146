"""``mesofoam lattice SCENE --out OUT.nc``: the Dataset on disk, its attributes, and bad input."""
import textwrap
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from mesofoam.cli import main
from mesofoam.lattice.params import CALIBRATION_VARIABLES, LatticeParams

SCENE = """
[lattice]
L = 16
n_events = 3000
sigma = 0.05
seed = 4
series_points = 50
event_table_every = 2
effects = ["coarsening_events", "stress_bias", "elastic_interactions", "field_snapshots"]
{extra}
[lattice.material]
G = 0.42
c = 1.25
lambda_mean = 0.3
chi = 2.0
sigma_y = 0.15

[lattice.field_snapshots]
every = 1000
"""


def write(tmp_path, text, name="scene.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_cli_writes_a_self_describing_dataset(tmp_path, capsys):
    scene = write(tmp_path, SCENE.format(extra=""))
    out = tmp_path / "out.nc"
    assert main(["lattice", str(scene), "--out", str(out)]) == 0
    ds = xr.open_dataset(out)
    for v in list(ds.data_vars) + list(ds.coords):
        assert "units" in ds[v].attrs and "long_name" in ds[v].attrs, v
    for v in ("time", "strain", "events", "p_plus", "event_time", "event_x", "event_y", "alpha",
              "strength", "local_s1", "local_s2", "field_s1", "field_s2"):
        assert v in ds
    assert ds.sizes["event"] == 1500 and ds.sizes["snapshot"] == 3
    assert int(ds.events[-1]) == 3000 and np.all(np.diff(ds.time.values) > 0)
    assert ds.attrs["seed"] == 4 and "[lattice]" in ds.attrs["scene"]
    assert "mesofoam_version" in ds.attrs and ds.attrs["param_G"] == 0.42
    assert "events/s" in capsys.readouterr().out
    # same seed, same file contents
    out2 = tmp_path / "out2.nc"
    main(["lattice", str(scene), "--out", str(out2)])
    xr.testing.assert_identical(xr.open_dataset(out).drop_attrs(), xr.open_dataset(out2).drop_attrs())


@pytest.mark.parametrize("old, new, message", [
    ("{extra}", "wobble = 3", "[lattice] unknown key 'wobble'; allowed: L, n_events"),
    ("{extra}", 'control = "shear"', "control = 'shear' is not allowed; expected stress | strain"),
    ("L = 16", "L = 2", "L = 2 is not allowed; expected a whole number >= 4"),
    ("n_events = 3000", "n_events = 1.5", "n_events = 1.5 is not allowed; expected a whole number >= 1"),
    ("chi = 2.0", "chi = -2.0", "chi = -2.0 is not allowed; expected a number >= 0"),
    ("G = 0.42", "shear = 0.42", "[lattice.material] unknown key 'shear'; allowed: G, c"),
    ("every = 1000", "every = 1000\nevry = 3", "[lattice.field_snapshots] unknown key 'evry'"),
    ("sigma = 0.05", "sigma = 0.05 +", "not valid TOML"),
])
def test_cli_bad_scene_one_line_exit_2(tmp_path, capsys, old, new, message):
    scene = write(tmp_path, SCENE.replace(old, new).replace("{extra}", ""))
    assert main(["lattice", str(scene), "--out", str(tmp_path / "x.nc")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not (tmp_path / "x.nc").exists()


def test_cli_yield_and_missing_file(tmp_path, capsys):
    scene = write(tmp_path, SCENE.format(extra="").replace("sigma = 0.05", "sigma = 0.2"))
    assert main(["lattice", str(scene), "--out", str(tmp_path / "x.nc")]) == 2
    assert "creep needs |sigma| < sigma_y" in capsys.readouterr().err
    assert main(["lattice", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "x.nc")]) == 2
    assert "no such scene file" in capsys.readouterr().err


def test_calibration_file_is_read_with_units(tmp_path):
    values = {"G": 0.42, "sigma_y": 0.15, "k": 0.0037, "A_cal": 400.0, "chi": 8.0, "R": 2.0,
              "lambda_mean": 0.3}
    ds = xr.Dataset({k: ((), v, {"units": CALIBRATION_VARIABLES[k]}) for k, v in values.items()})
    ds.to_netcdf(tmp_path / "calibration.nc")
    p = LatticeParams.from_calibration(tmp_path / "calibration.nc", {"site_area": 2.0})
    assert p.c == pytest.approx(2 * 0.42 * 400 * 0.0037) and p.site_area == 2.0 and p.R == 2.0
    assert len(p.source["calibration_sha256"]) == 64
    # through a scene, relative to the scene file
    scene = write(tmp_path, SCENE.format(extra='calibration = "calibration.nc"'))
    out = tmp_path / "o.nc"
    assert main(["lattice", str(scene), "--out", str(out)]) == 0
    assert xr.open_dataset(out).attrs["calibration_sha256"] == p.source["calibration_sha256"]
    # wrong units are refused, naming the variable
    ds["G"].attrs["units"] = "Pa"
    ds.to_netcdf(tmp_path / "bad.nc")
    from mesofoam.core.errors import InputError
    with pytest.raises(InputError, match="variable G has units 'Pa', expected 'T/sqrt"):
        LatticeParams.from_calibration(tmp_path / "bad.nc")


@pytest.mark.parametrize("scene", sorted((Path(__file__).parents[2] / "runs").glob("lattice-*.toml")),
                         ids=lambda p: p.name)
def test_example_scenes_validate_and_run_short(scene):
    """Every runs/lattice-*.toml parses; a shortened copy (L ≤ 32, 2000 events) runs."""
    import dataclasses

    from mesofoam.scene import load

    sc = load(scene).lattice
    sc = sc.replace("L", min(sc.run.L, 32)).replace("n_events", 2000)
    if any(e.name == "field_snapshots" for e in sc.effects):
        sc = sc.replace("field_snapshots.every", 1000)
    ds = sc.engine().run()
    assert int(ds.events[-1]) >= 2000


def test_calibration_lambda_samples_and_alpha_law(tmp_path, engine_factory):
    """A measured λ distribution is resampled (Eq. 7 then uses its mean) and the calibration's α law
    is taken."""
    lam = np.array([0.1, 0.2, 0.5, 0.9])
    ds = xr.Dataset({"G": ((), 1.0, {"units": "T/sqrt(A)"}), "c": ((), 1.0, {"units": "1"}),
                     "chi": ((), 1.0, {"units": "sqrt(A)/T"}),
                     "lambda_samples": ("t1", lam, {"units": "sqrt(A)"})}, attrs={"alpha_law": "halves"})
    ds.to_netcdf(tmp_path / "cal.nc")
    p = LatticeParams.from_calibration(tmp_path / "cal.nc")
    assert p.lambda_law == "empirical" and p.alpha_law == "halves"
    assert p.lambda_mean == pytest.approx(lam.mean())
    out = engine_factory(["coarsening_events", "mean_field"], params=p, L=16, n_events=4000).run()
    assert set(np.round(out.strength.values, 12)) == set(np.round(lam, 12))
    assert out.strength.mean() == pytest.approx(lam.mean(), rel=4 * lam.std() / lam.mean() / np.sqrt(4000))
    with pytest.raises(Exception, match="needs lambda_samples"):
        LatticeParams(lambda_law="empirical")
