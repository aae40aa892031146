"""Bubble-scale effects (mesofoam.calibrate.effects): absent, nothing of theirs is built or run."""
import numpy as np
import pytest

pytest.importorskip("mesofoam.calibrate.ensemble")

import mesofoam.calibrate.foam.relax as relax_mod  # noqa: E402
import mesofoam.calibrate.foam.coarsen as coarsen  # noqa: E402
import mesofoam.calibrate.foam.records as records  # noqa: E402
from mesofoam.calibrate.effects import build_effects  # noqa: E402
from mesofoam.calibrate.ensemble import CreepTask  # noqa: E402
from mesofoam.core.errors import SceneError  # noqa: E402

SPEC = dict(bubbles=24, seed=np.random.SeedSequence(3), areas="voronoi", polydispersity=0.0, lc=0.05,
            t2_area=1e-3, until_bubbles=20, sigma=0.02, sample=0, fraction=0.1)


def _boom(*a, **k):
    raise AssertionError("an absent effect was built or run")


def test_without_t1_records_no_record_is_built(monkeypatch):
    monkeypatch.setattr(records, "T1Record", _boom)
    monkeypatch.setattr(records, "local_geometry", _boom)  # the per-T1 geometry (alpha_B, the neighbourhood)
    monkeypatch.setattr(coarsen.Coarsening, "modulus", _boom)  # the per-T1 tangent shear modulus
    ds = CreepTask(["coarsening", "imposed_stress"])(SPEC)
    assert ds.attrs["t1_count"] > 0  # T1s happened: they were counted, not recorded
    assert ds.sizes.get("t1", 0) == 0
    assert float(ds.time[-1]) > 0 and int(ds.bubbles[-1]) <= 20


def test_with_t1_records_is_the_calibration_creep_run(monkeypatch):
    built = []
    real = records.T1Record
    monkeypatch.setattr(records, "T1Record", lambda **k: built.append(1) or real(**k))
    ds = CreepTask()(SPEC)
    assert len(built) == ds.sizes["t1"] == ds.attrs["t1_count"] > 0
    from mesofoam.calibrate.creep import creep, creep_dataset
    from mesofoam.calibrate.ensemble import make_foam

    run = creep(make_foam(SPEC), SPEC["sigma"], SPEC["until_bubbles"], lc=SPEC["lc"], a_min=SPEC["t2_area"])
    ref = creep_dataset(run)
    np.testing.assert_array_equal(ds.strain.values, ref.strain.values)
    np.testing.assert_array_equal(ds["lambda"].values, ref["lambda"].values)


def test_without_coarsening_no_step_is_taken(monkeypatch):
    monkeypatch.setattr(coarsen.Coarsening, "advance", _boom)
    ds = CreepTask(["imposed_stress", "t1_records"])(SPEC)
    assert ds.sizes["step"] == 1 and float(ds.time[-1]) == 0.0


def test_imposed_strain_does_not_load_to_a_stress(monkeypatch):
    monkeypatch.setattr(relax_mod, "load_to_stress", _boom)
    ds = CreepTask(["imposed_strain", "t1_records"])(SPEC)
    assert float(ds.imposed_stress) == 0.0 and ds.sizes["step"] == 1


@pytest.mark.parametrize("names, match", [
    (["coarsening"], "exactly one of imposed_stress, imposed_strain"),
    (["coarsening", "imposed_stress", "imposed_stress"], "named twice"),
    (["coarsening", "imposd_stress"], "unknown bubble-scale effect 'imposd_stress'"),
    ("coarsening", "must be a list"),
])
def test_bad_bubble_effects(names, match):
    with pytest.raises(SceneError, match=match):
        build_effects(names)


def test_effect_options_are_typed_scene_parameters(monkeypatch):
    """imposed_stress has one typed option (schema.param): parsed and checked like any scene key, and
    the loading takes that many stress increments."""
    from mesofoam.calibrate.effects import ImposedStress
    from mesofoam.core import schema

    assert list(schema.params(ImposedStress.Options)) == ["increments"]
    opts = schema.parse(ImposedStress.Options, {"increments": 3}, "[calibrate.imposed_stress]")
    with pytest.raises(SceneError, match="increments = 0 is not allowed"):
        schema.parse(ImposedStress.Options, {"increments": 0}, "[calibrate.imposed_stress]")
    seen = []
    monkeypatch.setattr(relax_mod, "load_to_stress", lambda foam, sigma, increments, **k: seen.append(increments))
    ImposedStress(opts).prepare(None, 0.02, 0.05, 1e-11)
    ImposedStress().prepare(None, 0.02, 0.05, 1e-11)
    assert seen == [3, 8]


def test_imposed_strain_holds_the_box_while_the_stress_moves():
    """Coarsening at fixed box strain: every step has the starting strain, and the T1s move the stress
    instead (the same driver as creep, another control effect)."""
    ds = CreepTask(["coarsening", "imposed_strain", "t1_records"])(SPEC)
    assert ds.sizes["t1"] > 0
    np.testing.assert_array_equal(ds.strain.values, ds.strain.values[0])
    assert np.ptp(ds.stress.values) > 1e-3
