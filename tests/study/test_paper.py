"""A small version of the paper study (mesofoam study paper, docs/calibration.md "The seed paper's numbers"):
2 foams of 20 bubbles per point, on Dask; files written, the table's numbers those of the run files, each
point its own foams, a run the same in this process as on a worker, the film follow-up only observing,
and a re-run that only reads."""
import numpy as np
import pytest
import xarray as xr

from mesofoam.calibrate.effects import build_effects
from mesofoam.calibrate.ensemble import CreepTask
from mesofoam.calibrate.ensemble import spec_key
from mesofoam.cli import main
from mesofoam.core.errors import SceneError
from mesofoam.scene import load
from mesofoam.study.paper import extrapolate, paper_task, points, run_specs

SCENE = """
seed = 3
[paper]
bubbles = 20
samples = 2
until_bubbles = 14
stress_fractions = [-0.25, 0.0, 0.25]
lc = [0.1, 0.05]
areas = ["voronoi", "equal"]
small_bubbles = 0
intervals = [18]
workers = 2
n_boot = 50
[paper.protocol]
first_bubbles = 18
radius = "mean_radius"
count = "either"
"""


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    d = tmp_path_factory.mktemp("paper")
    scene = d / "paper.toml"
    scene.write_text(SCENE)
    assert main(["study", "paper", str(scene), "--out", str(d / "out")]) == 0
    return d, scene


def _runs(out, key):
    return [xr.open_dataset(f) for f in sorted((out / "runs" / key).glob("s*_f*.nc"))]


def test_files_and_the_table(study):
    d, scene = study
    out = d / "out"
    cfg = load(scene).paper
    pts = points(cfg)
    for f in ("paper.nc", "paper.md", "figures/lc_scan.png", "figures/protocol.png"):
        assert (out / f).is_file(), f
    default = pts["default"]
    assert pts["paper"].key == default.key == pts["lc=0.05"].key == pts["areas=voronoi"].key  # run once
    runs = _runs(out, default.key)
    assert len(runs) == 2 * 3 and len(_runs(out, pts["lc=0.1"].key)) == 2 and len(_runs(out, pts["areas=equal"].key)) == 2
    ds = xr.open_dataset(out / "paper.nc")
    # the default 4 -> 3 share is the fraction of the pooled T1s whose smaller losing bubble goes 4 -> 3
    sb = np.concatenate([r.sides_before.values for r in runs])
    sa = np.concatenate([r.sides_after.values for r in runs])
    share = np.mean((sb[:, 0] == 4) & (sa[:, 0] == 3))
    assert float(ds.ours_default.sel(quantity="share_4_to_3")) == pytest.approx(share, rel=1e-12)
    # the paper protocol counts either losing bubble, on the T1s while N >= 18 only
    either, n_kept = [], 0
    for r in runs:
        before = np.clip(np.searchsorted(r.time.values, r.t1_time.values, side="left") - 1, 0, None)
        keep = r.bubbles.values[before] >= 18
        hit = ((r.sides_before.values[:, :2] == 4) & (r.sides_after.values[:, :2] == 3)).any(axis=1)
        either.append(hit[keep])
        n_kept += keep.sum()
    assert 0 < n_kept < len(sb)
    assert float(ds.ours_paper_protocol.sel(quantity="share_4_to_3")) == pytest.approx(np.concatenate(either).mean(),
                                                                                        rel=1e-12)
    # k per R0 through the origin: single T1s, lambda over sqrt(<A>_0/pi) of the starting foam
    x, y = [], []
    for r in runs:
        s = (r.t1_group_size.values == 1) & (r.t1_after_t2.values == 0)
        x.append(r["lambda"].values[s] / r.attrs["start_sqrt_mean_area"] * np.sin(2 * r.alpha.values[s]))
        y.append(r.delta_gamma.values[s])
    x, y = np.concatenate(x), np.concatenate(y)
    assert float(ds.ours_default.sel(quantity="k_R0")) == pytest.approx(np.sum(x * y) / np.sum(x * x), rel=1e-10)
    assert np.isfinite(ds.ours_default_err.sel(quantity="k_R0")) and float(ds.ours_default_err.sel(quantity="k_R0")) > 0
    # the mean radius of a polydisperse start is below sqrt(<A>/pi)
    assert 0.8 < ds.attrs["radius_ratio"] < 1.0
    assert "| T1s turning a 4-sided bubble into a 3-sided one | 0.850 |" in (out / "paper.md").read_text()


def test_each_point_its_own_foams_and_a_run_is_the_same_anywhere(study):
    d, scene = study
    out = d / "out"
    cfg = load(scene).paper
    pts = points(cfg)
    starts = {}
    for role in ("default", "lc=0.1", "areas=equal"):
        r = _runs(out, pts[role].key)[0]
        starts[role] = r.attrs["start_mean_radius"]
    assert len(set(starts.values())) == 3  # different foams
    # one stressed run of the default point, again in this process: the same T1s as on the Dask worker
    f = out / "runs" / pts["default"].key / "s01_f+0.250.nc"
    ref = xr.open_dataset(f)
    sigma_y = float(xr.open_dataset(f.parent / "ramps.nc").sigma_y.mean())
    spec = next(s for s in run_specs(cfg, pts["default"], sigma_y) if spec_key(s) == ref.attrs["task_spec"])
    again = paper_task(spec)
    for v in ("lambda", "alpha", "delta_gamma", "t1_time", "lambda_next", "lambda_delayed"):
        np.testing.assert_array_equal(again[v].values, ref[v].values)


def test_film_followup_only_observes_and_reads_later():
    spec = {"bubbles": 30, "seed": np.random.SeedSequence(7), "areas": "voronoi", "polydispersity": 0.0, "lc": 0.05,
            "t2_area": 1e-3, "until_bubbles": 18, "sigma": 0.02, "sample": 0, "fraction": 0.1}
    plain = CreepTask()(spec)
    followed = CreepTask(("coarsening", "imposed_stress", "t1_records", "film_followup"))(spec)
    for v in ("lambda", "alpha", "delta_gamma", "t1_time", "strain"):
        np.testing.assert_array_equal(plain[v].values, followed[v].values)
    t = followed.t1_time.values
    ok = np.isfinite(followed.lambda_next_time.values)
    assert ok.sum() > 0.8 * len(t)
    assert np.all(followed.lambda_next_time.values[ok] >= t[ok])
    delays = followed.followup_delay.values
    late = followed.lambda_delayed_time.values - t[:, None]
    read = np.isfinite(late)
    assert read[:, 0].sum() > 0.5 * len(t)
    assert np.all(late[read] >= np.broadcast_to(delays, late.shape)[read] - 1e-12)
    lost = followed.lambda_delayed_lost.values.astype(bool)
    assert np.all(np.isnan(followed.lambda_delayed.values[lost]))
    assert np.all(followed.lambda_delayed.values[read & ~lost] > 0)


def test_a_rerun_only_reads(study, capsys):
    d, scene = study
    files = list((d / "out" / "runs").rglob("*.nc"))
    before = {f: f.stat().st_mtime_ns for f in files}
    capsys.readouterr()
    assert main(["study", "paper", str(scene), "--out", str(d / "out")]) == 0
    assert "paper: 10 runs: 10 found" in capsys.readouterr().err
    assert {f: f.stat().st_mtime_ns for f in files} == before


def test_extrapolation_and_bad_scenes(tmp_path):
    x = np.array([0.1, 0.05, 0.025, 0.0125])
    e = extrapolate(x, 0.002 + 0.01 * x, np.full(4, 1e-4))
    assert e["a"] == pytest.approx(0.002, abs=1e-12) and e["b"] == pytest.approx(0.01, rel=1e-9)
    assert e["a_err"] > 0 and e["chi2_dof"] == pytest.approx(0, abs=1e-12)
    bad = tmp_path / "bad.toml"
    bad.write_text("[paper]\nstress_fractions = [-0.25, 0.25]\n")
    with pytest.raises(SceneError, match="must include 0"):
        load(bad)
    bad.write_text("[paper.protocol]\nreading = \"delayed\"\ndelay = 0.03\n")
    with pytest.raises(SceneError, match="film_followup delays"):
        load(bad)
    with pytest.raises(SceneError, match="t1_records before it"):
        build_effects(["coarsening", "imposed_stress", "film_followup", "t1_records"])
