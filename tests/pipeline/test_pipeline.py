"""`mesofoam run`'s pipeline at a tiny size: calibrate (a precomputed calibration through the stage's
one function) → lattice → analysis, leaving netCDF files and figures, and printing Eq. 7 with numbers."""
import re
import shutil

import numpy as np
import pytest
import xarray as xr

from mesofoam import pipeline
from mesofoam.cli import main
from mesofoam.scene import load

from .conftest import TINY_LATTICE

CAL = """
name = "tiny"
seed = 5
[calibrate]
samples = 2
bubbles = 40
stress_fractions = [-0.25, 0.25]
until_bubbles = 20
"""


def test_pipeline_leaves_netcdf_and_figures(calibration_file, scene_file, tmp_path, capsys):
    scene = load(scene_file(CAL + TINY_LATTICE.format(model="elastic_interactions")))
    assert scene.stages == ["calibrate", "lattice", "analysis"]
    calls = []

    def calibrate(sc, out):  # the calibration stage, replaced by a precomputed calibration file
        calls.append(sc.calibrate)
        return shutil.copy(calibration_file, out / "calibration.nc")

    out = tmp_path / "out"
    written = pipeline.run(scene, out, progress=False, calibration_fn=calibrate)
    assert len(calls) == 1 and calls[0].bubbles == 40
    for name in ("calibration", "lattice", "analysis"):
        assert written[name].suffix == ".nc" and written[name].is_file()
    pngs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert pngs == ["compliance.png", "creep_strain.png", "events.png"]
    assert all((out / "figures" / p).read_bytes()[:4] == b"\x89PNG" for p in pngs)
    cal = xr.open_dataset(out / "calibration.nc")
    lat = xr.open_dataset(out / "lattice.nc")
    # the lattice read its parameters from the calibration file
    assert lat.attrs["param_G"] == float(cal.G) and lat.attrs["param_chi"] == float(cal.chi)
    assert lat.attrs["calibration_file"] == str((out / "calibration.nc").resolve())
    assert int(lat.events[-1]) == 4000 and lat.sizes["event"] == 4000
    ana = xr.open_dataset(out / "analysis.nc")
    for v in ("creep_rate", "creep_rate_err", "eq7_exact", "eq7_scaling", "compliance", "p_plus", "Q"):
        assert v in ana and "units" in ana[v].attrs, v
    assert float(ana.creep_rate) > 0 and np.isfinite(float(ana.creep_rate_err))
    assert ana.compliance.values[0] == lat.strain.values[0] / 0.03
    text = capsys.readouterr().out
    m = re.search(r"gamma_dot = ([0-9.e+-]+) ± ([0-9.e+-]+)", text)
    assert m and m.group(1) == f"{float(ana.creep_rate):.5g}"
    assert re.search(r"Eq. 7, first equality\s+([0-9.e+-]+)", text).group(1) == f"{float(ana.eq7_exact):.5g}"
    assert "bubble scale (calibration)" in text and f"results in {out.resolve()}" in text


def test_mean_field_run_command_reproduces_eq7(calibration_file, scene_file, tmp_path, capsys):
    """The CLI on a lattice-only scene that reads a calibration file; in mean field Eq. 7 is exact."""
    text = TINY_LATTICE.format(model="mean_field").replace("n_events = 4000", "n_events = 400000")
    text = text.replace("L = 16", f'L = 16\ncalibration = "{calibration_file}"')
    path = scene_file(f'output = "{tmp_path / "o"}"\n[analysis]\nfigures = false\ncorrelation_window = 0\n' + text)
    assert main(["run", str(path), "--no-progress"]) == 0
    out = capsys.readouterr().out
    ana = xr.open_dataset(tmp_path / "o" / "analysis.nc")
    ratio, err = float(ana.creep_rate) / float(ana.eq7_exact), float(ana.creep_rate_err) / float(ana.eq7_exact)
    assert 0 < err < 0.1 and abs(ratio - 1) < 4 * err, (ratio, err)
    assert "measured / Eq. 7 = " in out and not (tmp_path / "o" / "figures").exists()


def test_calibrate_stage_builds_runs_from_the_scene_effects(calibration_file, scene_file, tmp_path, monkeypatch):
    """run_calibration: the ensemble gets creep runs built from the scene's bubble-scale effects; the
    fitted calibration is written (atomically, checked) with the scene as provenance, and its figures."""
    from mesofoam.calibrate import ensemble
    from mesofoam.calibrate.ensemble import CreepTask

    cal = xr.open_dataset(calibration_file)
    pooled = cal[[v for v in cal.data_vars if set(cal[v].dims) & {"t1", "run", "step", "foam", "t1_bubble"}]]
    seen = {}

    def fake_ensemble(cfg, *, client=None, runs_dir=None, creep_fn=None, progress=print, **kw):
        seen.update(cfg=cfg, runs_dir=runs_dir, creep_fn=creep_fn)
        progress("creep 1/1: stand-in")
        return pooled.load(), {"ensemble_sigma_y": 0.24}

    monkeypatch.setattr(ensemble, "run_ensemble", fake_ensemble)
    scene = load(scene_file(CAL.replace("until_bubbles = 20", "until_bubbles = 20\nn_boot = 50\nfigures = false")
                            + TINY_LATTICE.format(model="mean_field")))
    path = pipeline.run_calibration(scene.calibrate, tmp_path, scene=scene, progress=False, quiet=True)
    assert isinstance(seen["creep_fn"], CreepTask)
    assert tuple(seen["creep_fn"].names) == ("coarsening", "imposed_stress", "t1_records")
    assert seen["cfg"].bubbles == 40 and seen["cfg"].seed == 5  # calibrate.seed from the top-level seed
    assert seen["runs_dir"].parent == tmp_path / "calibrate_runs"
    out = xr.open_dataset(path)
    assert out.attrs["scene"] == scene.text and out.attrs["stage"] == "calibrate"
    assert float(out.k) == pytest.approx(float(cal.k), rel=1e-12)
    assert not (tmp_path / "figures").exists()
