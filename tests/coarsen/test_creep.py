"""Creep at imposed stress: σ12 held, strain steps at T1s, T1 statistics, the Dataset and the CLI."""
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from mesofoam.calibrate.creep import creep, creep_dataset, t1_statistics, t1_table
from mesofoam.calibrate.foam.evolver_io import write_datafile
from mesofoam.calibrate.shear import shear_dataset, strain_ramp
from mesofoam.cli import main
from mesofoam.core.io import provenance, read_dataset, write_dataset


@pytest.fixture(scope="module")
def foam100(foams):
    f = foams.relaxed(100, 1)
    r = strain_ramp(f.copy(), 1.0, 0.02)
    return f, r


def test_strain_ramp_gives_G_and_sigma_y(foam100):
    f, r = foam100
    # G: the exact linear response equals the initial slope of the solved stress-strain curve
    assert (r.stress[1] - r.stress[0]) / (r.strain[1] - r.strain[0]) == pytest.approx(r.G, rel=0.05)
    # disordered foams: ~0.9 of the honeycomb's 0.4653 (reference README: 0.420 for 100 bubbles)
    assert 0.36 < r.G < 0.4653
    plateau = r.stress[r.strain >= r.plateau_from]
    assert r.sigma_y == pytest.approx(plateau.mean(), rel=1e-12)
    assert 0 < r.sigma_y < r.stress.max()
    assert r.t1s[r.strain >= r.plateau_from].sum() > 0  # the plateau is plastic flow, with T1s
    ds = shear_dataset(r)
    assert all("units" in ds[v].attrs and "long_name" in ds[v].attrs for v in ds.variables)


@pytest.fixture(scope="module")
def creep_runs(foam100):
    f, r = foam100
    out = {}
    for frac in (0.25, -0.25):
        out[frac] = creep(f.copy(), frac * r.sigma_y, 40, check=True)
    return out, r.sigma_y


def test_stress_is_held_at_every_step(creep_runs):
    runs, sy = creep_runs
    for frac, run in runs.items():
        s = np.array([p.stress for p in run.series])
        np.testing.assert_allclose(s, frac * sy, atol=1e-9)
        assert run.foam.n_bubbles == 40 and len(run.t2s) == 60


def test_strain_steps_coincide_with_t1s(creep_runs):
    """At imposed stress the strain moves by steps at T1s; between them coarsening adds a little."""
    runs, _ = creep_runs
    for run in runs.values():
        ds = creep_dataset(run)
        kind = ds.point_kind.values[1:]
        dg = np.abs(np.diff(ds.strain.values))
        smooth, at_t1, at_t2 = dg[kind == 1].sum(), dg[kind == 2].sum(), dg[kind == 3].sum()
        assert smooth < 0.25 * at_t1
        assert at_t2 < 0.1 * at_t1  # a T2 of a tiny bubble barely moves the box
        # the per-T1 jump in the table is the jump of the series at that event
        ev = np.flatnonzero(kind == 2) + 1
        jumps = np.diff(ds.strain.values)[ev - 1]
        single = ds.t1_group_size.values == 1
        recorded = ds.delta_gamma.values[single]
        assert np.isin(np.round(recorded, 14), np.round(jumps, 14)).all()


def test_t1_statistics_follow_eq6(creep_runs):
    runs, _ = creep_runs
    ds = t1_table([creep_dataset(r) for r in runs.values()])
    st = t1_statistics(ds)
    assert st["n_single"] > 80
    assert st["sign_agreement"] > 0.8  # δγ has the sign of sin 2α for most T1s
    assert st["r"] > 0.8 and st["slope"] > 0  # δγ linear in λ sin 2α
    assert abs(st["alpha_vs_alpha_b_slope"] - 1) < 0.15  # α follows the small bubble's elongation
    assert st["cos2_alpha_minus_alpha_b"] > 0.8
    assert 0.4 < st["frac_small_4_to_3"] <= 1


def test_t1s_record_the_modulus_that_softens_as_bubbles_grow(creep_runs, foam100):
    """Each T1 records the tangent G of the foam just before its event (exact linear response). While the
    mean area grows 2.5× (100 → 40 bubbles) G falls, and G sqrt<A> stays constant — the dry-foam scaling
    G ∝ T / sqrt<A> of a self-similar foam — within 15 % (measured: 0.94–1.08, sd 0.03–0.04)."""
    from mesofoam.calibrate.foam.equilibrium import shear_modulus

    runs, _ = creep_runs
    G0 = shear_modulus(foam100[0])
    for run in runs.values():
        ds = creep_dataset(run)
        G = ds.t1_shear_modulus.values
        assert ds.t1_shear_modulus.attrs["units"] == "T/sqrt(<A>_0)" and np.all(np.isfinite(G))
        idx = np.searchsorted(ds.time.values, ds.t1_time.values, side="right") - 1
        x = G * np.sqrt(ds.mean_area.values[idx]) / G0
        assert G[-5:].mean() < 0.8 * G[:5].mean()
        assert np.all(np.abs(x - 1) < 0.15), (x.min(), x.max())


def test_t1s_record_the_shear_stress_their_neighbourhood_carries(creep_runs, foam100):
    """Each bubble carries a share of σ12 (half of each of its films' ∫ t1 t2 dl): the shares of all
    bubbles over the box area are Eq. 5's σ12, exactly; a T1 records the σ12 of its four bubbles and of
    the ring of their neighbours just before its event — local stresses that fluctuate about the imposed
    one by several times σ_y/10."""
    from mesofoam.calibrate.foam.geometry import bubble_areas, bubble_shear_shares, stress_tensor
    from mesofoam.calibrate.foam.records import neighbourhood

    f = foam100[0]
    share = bubble_shear_shares(f)
    assert share.sum() / f.box.area == pytest.approx(stress_tensor(f)[0, 1], abs=1e-14)
    every = neighbourhood(np.arange(f.n_bubbles), f.edge_bubbles(), f)[0]
    assert every["stress_core"] == pytest.approx(stress_tensor(f)[0, 1], abs=1e-14)  # the whole foam
    assert np.isnan(every["stress_ring"]) and every["area_ring"] == 0  # no neighbour is left out
    assert every["area_core"] == pytest.approx(f.box.area, rel=1e-12)
    one = neighbourhood([0], f.edge_bubbles(), f)[0]
    assert one["stress_core"] == pytest.approx(share[0] / bubble_areas(f)[0], rel=1e-13)
    runs, sy = creep_runs
    for frac, run in runs.items():
        ds = creep_dataset(run)
        core, ring = ds.t1_stress_core.values, ds.t1_stress_ring.values
        assert np.all(np.isfinite(core)) and np.all(np.isfinite(ring))
        assert ds.t1_stress_ring.attrs["units"] == "T/sqrt(<A>_0)"
        assert core.std() > 0.1 * sy and ring.std() > 0.05 * sy
        assert abs(ring.mean() - frac * sy) < 4 * ring.std() / np.sqrt(len(ring)) + 0.1 * sy
        # the four bubbles and their ring of 8-14 neighbours, as the foam coarsens (<A> grows to 2.5)
        assert np.all((ds.t1_area_core > 0.5) & (ds.t1_area_core < 4 * 2.5 * 2))
        assert np.all(ds.t1_area_ring > ds.t1_area_core)

def test_stress_biases_the_outcome(creep_runs):
    runs, _ = creep_runs
    assert runs[0.25].strain - runs[0.25].series[0].strain > runs[-0.25].strain - runs[-0.25].series[0].strain
    p = {k: t1_statistics(creep_dataset(v))["p_plus"] for k, v in runs.items()}
    assert p[0.25] > p[-0.25]


def test_creep_dataset_round_trip(creep_runs, tmp_path):
    runs, _ = creep_runs
    ds = creep_dataset(runs[0.25], **provenance(seed=1))
    for v in ds.variables:
        if v != "t1_bubble":
            assert "units" in ds[v].attrs and "long_name" in ds[v].attrs, v
    assert ds.sides_before.dims == ("t1", "t1_bubble") and ds.sizes["t1_bubble"] == 4
    for name in ("time", "strain", "bubbles", "mean_area", "stress", "t1_time", "t1_x", "t1_y", "lambda",
                 "alpha", "delta_gamma", "alpha_b", "sides_before", "sides_after"):
        assert name in ds
    assert np.all(np.abs(ds.alpha) <= np.pi / 2) and np.all(np.abs(ds.alpha_b) <= np.pi / 2)
    H = runs[0.25].foam.box.H
    assert np.all(ds.t1_x >= -1e-9) and np.all(ds.t1_x <= H[0, 0] + 1e-9)
    path = write_dataset(ds, tmp_path / "creep.nc")
    back = read_dataset(path)
    xr.testing.assert_identical(back, ds)


def test_cli_creep_and_shear(foams, tmp_path):
    fe = tmp_path / "f.fe"
    write_datafile(foams.relaxed(30, 4), fe)
    out = tmp_path / "c.nc"
    assert main(["foam", "creep", str(fe), "--stress-fraction", "0.2", "--yield-stress", "0.25",
                 "--until-bubbles", "24", "--out", str(out)]) == 0
    ds = xr.open_dataset(out)
    assert ds.bubbles.values[-1] == 24 and float(ds.imposed_stress) == pytest.approx(0.05)
    assert "mesofoam_version" in ds.attrs
    sh = tmp_path / "s.nc"
    assert main(["foam", "shear", str(fe), "--max-strain", "0.3", "--step", "0.05", "--out", str(sh)]) == 0
    assert xr.open_dataset(sh).sizes["point"] == 7


@pytest.mark.parametrize("args,msg", [
    (["--stress", "5", "--until-bubbles", "20"], "above the yield stress"),
    (["--stress-fraction", "1.5", "--until-bubbles", "20"], "between -1 and 1"),
    (["--stress", "0.01", "--until-bubbles", "50"], "--until-bubbles"),
])
def test_cli_creep_errors_are_one_line(foams, tmp_path, args, msg):
    fe = tmp_path / "f.fe"
    write_datafile(foams.relaxed(30, 4), fe)
    p = subprocess.run([sys.executable, "-m", "mesofoam", "foam", "creep", str(fe), *args, "--out",
                        str(tmp_path / "o.nc")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert msg in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "o.nc").exists()
