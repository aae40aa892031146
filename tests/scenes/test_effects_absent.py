"""Only the named effects are built and run. For each effect: absent, it allocates and computes
nothing (instrumented counters, or stand-ins that fail if called); present, the same instrument
fires (so each test can fail). Effects come from the scene, through ``mesofoam.scene.parse``."""
import copy

import numpy as np
import pytest

import mesofoam.lattice.effects as effects_mod
import mesofoam.lattice.models as models_mod
import mesofoam.lattice.kernels as kernels
from mesofoam.core.errors import SceneError
from mesofoam.lattice import fft as fftmod
from mesofoam.lattice import greens
from mesofoam.scene import parse

BASE = {"L": 16, "n_events": 3000, "sigma": 0.05, "series_points": 20,
        "material": {"G": 1.0, "c": 1.0, "lambda_mean": 0.5, "chi": 2.0, "R": 1.0, "sigma_y": 0.5},
        "elastic_interactions": {"fft_backend": "numpy"}}


def lattice(effects, **extra):
    t = copy.deepcopy(BASE)
    t["effects"] = effects
    if "elastic_interactions" not in effects:
        del t["elastic_interactions"]
    t.update(extra)
    return parse({"lattice": t}).lattice


def _boom(*a, **k):
    raise AssertionError("an absent effect was built or run")


def run(ls):
    return ls.engine().run()


def test_mean_field_builds_no_field_no_plan_no_kernel(monkeypatch):
    plans, fields = fftmod.PLANS_MADE[0], models_mod.COUNTERS["field_allocations"]
    monkeypatch.setattr(models_mod, "fourier_kernel", _boom)
    monkeypatch.setattr(models_mod, "real_space_table", _boom)
    monkeypatch.setattr(models_mod, "ElasticModel", _boom)
    ds = run(lattice(["coarsening_events", "stress_bias", "mean_field"]))
    assert fftmod.PLANS_MADE[0] == plans and models_mod.COUNTERS["field_allocations"] == fields
    assert int(ds.events[-1]) == 3000 and "field_s1" not in ds


def test_interactions_build_field_and_plan_and_no_mean_field_model(monkeypatch):
    plans, fields = fftmod.PLANS_MADE[0], models_mod.COUNTERS["field_allocations"]
    monkeypatch.setattr(models_mod, "MeanFieldModel", _boom)
    run(lattice(["coarsening_events", "stress_bias", "elastic_interactions"]))
    assert fftmod.PLANS_MADE[0] == plans + 1 and models_mod.COUNTERS["field_allocations"] == fields + 1


def test_mean_field_model_is_built_only_when_named(monkeypatch):
    monkeypatch.setattr(models_mod, "MeanFieldModel", _boom)
    with pytest.raises(AssertionError, match="absent effect"):
        lattice(["coarsening_events", "mean_field"]).engine()


@pytest.mark.parametrize("present", [False, True])
def test_ageing_rate_only_with_ageing(monkeypatch, present):
    calls = []
    real = effects_mod.AgeingRate
    monkeypatch.setattr(effects_mod, "AgeingRate", lambda *a: calls.append(a) or real(*a))
    names = ["coarsening_events", "mean_field"] + (["ageing"] if present else [])
    ds = run(lattice(names))
    assert len(calls) == int(present)
    # with ageing the same events take longer (R decays)
    ref = run(lattice(["coarsening_events", "mean_field"]))
    assert (float(ds.time[-1]) > float(ref.time[-1])) == present


@pytest.mark.parametrize("present", [False, True])
def test_yielding_scans_the_field_only_when_named(monkeypatch, present):
    calls = []
    real = kernels.find_unstable
    monkeypatch.setattr(kernels, "find_unstable", lambda *a: calls.append(1) or real(*a))
    names = ["coarsening_events", "elastic_interactions"] + (["yielding"] if present else [])
    run(lattice(names))
    assert (len(calls) > 0) == present


@pytest.mark.parametrize("present", [False, True])
def test_snapshots_only_when_named(present):
    names = ["coarsening_events", "elastic_interactions"] + (["field_snapshots"] if present else [])
    extra = {"field_snapshots": {"every": 1000}} if present else {}
    ls = lattice(names, **extra)
    eng = ls.engine()
    ds = eng.run()
    snaps = [e.snapshots for e in eng.effects if e.name == "field_snapshots"]
    assert ("field_s1" in ds) == present and sum(map(len, snaps)) == (3 if present else 0)


@pytest.mark.parametrize("present", [False, True])
def test_stress_bias_only_when_named(present):
    names = ["coarsening_events", "mean_field"] + (["stress_bias"] if present else [])
    ls = lattice(names, sigma=0.2, n_events=20000)
    eng = ls.engine()
    ds = eng.run()
    assert (eng.rule[1] != 0) == present and eng.rule[2] == 0  # the chi of the kernels' rule; no film-length coupling
    pplus = float(np.mean(ds.alpha.values > 0))
    # chi_tilde sigma = pi/2 * 2 * 0.2 = 0.63: P+ = 0.5 + 0.2 with the bias; 0.5 +- 0.0035 without
    assert (abs(pplus - 0.5) > 0.05) == present, pplus


def test_event_table_off_records_no_events():
    ds = run(lattice(["coarsening_events", "mean_field"], event_table_every=0))
    assert "alpha" not in ds and "event" not in ds.dims


def test_coarsening_events_is_required():
    with pytest.raises(SceneError, match="coarsening_events"):
        lattice(["mean_field"])
    with pytest.raises(SceneError, match="one source"):
        lattice(["coarsening_events", "coarsening_events_fixed_step", "mean_field"],
                coarsening_events_fixed_step={"dt": 0.1})


def test_greens_function_is_only_built_with_interactions(monkeypatch):
    monkeypatch.setattr(greens, "fourier_kernel", _boom)
    monkeypatch.setattr(models_mod, "fourier_kernel", _boom)
    lattice(["coarsening_events", "mean_field"]).engine()
    with pytest.raises(AssertionError, match="absent effect"):
        lattice(["coarsening_events", "elastic_interactions"]).engine()


@pytest.mark.parametrize("present", [False, True])
def test_film_length_stress_only_when_named(present):
    """Without film_length_stress the strengths are c T <lambda> exactly, whatever lambda_alpha_coupling."""
    names = ["coarsening_events", "stress_bias", "mean_field"] + (["film_length_stress"] if present else [])
    ls = lattice(names, sigma=0.2, n_events=2000).replace("material.lambda_alpha_coupling", 0.5)
    eng = ls.engine()
    ds = eng.run()
    assert (eng.rule[2] != 0) == present
    assert (np.ptp(ds.strength.values) > 0) == present
