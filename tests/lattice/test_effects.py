"""Effects: only what is named runs; determinism; validation errors that name the key."""
import tracemalloc

import numpy as np
import pytest

from mesofoam.core.errors import SceneError, YieldError
from mesofoam.lattice import models as models_mod
from mesofoam.lattice import fft as fftmod
from mesofoam.lattice import greens
from mesofoam.lattice.effects import build_effects
from mesofoam.lattice.params import LatticeParams

MF = ["coarsening_events", "stress_bias", "mean_field"]
EL = ["coarsening_events", "stress_bias", "elastic_interactions"]


def test_mean_field_makes_no_fft_plan_and_no_lattice_array(engine_factory, monkeypatch):
    """L = 4096: an L² float64 array would be 128 MiB. Anything that builds a kernel, a plan or a
    field fails the test; the traced peak of the whole run stays far below one L² array."""
    def boom(*a, **k):
        raise AssertionError("mean field built a lattice object")

    for mod, name in [(fftmod, "make_plan"), (models_mod, "fourier_kernel"),
                      (models_mod, "real_space_table"), (greens, "fourier_kernel")]:
        monkeypatch.setattr(mod, name, boom)
    plans, fields = fftmod.PLANS_MADE[0], models_mod.COUNTERS["field_allocations"]
    engine_factory(MF, L=8, n_events=10, event_table_every=1).run()  # numba compilation, not measured
    peaks = {}
    for L in (64, 4096):
        eng = engine_factory(MF, L=L, n_events=300_000, sigma=0.1, event_table_every=100)
        tracemalloc.start()
        ds = eng.run()
        peaks[L] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert eng.model.field is None and int(ds.events[-1]) == 300_000
    L = 4096
    assert peaks[L] < L * L * 8 / 8  # < 16 MiB: no L² array (one block of 65536 events is ~8 MiB)
    assert abs(peaks[L] - peaks[64]) < 100_000  # nothing grows with L at all
    assert fftmod.PLANS_MADE[0] == plans and models_mod.COUNTERS["field_allocations"] == fields


def test_mean_field_memory_flat_in_number_of_events(engine_factory):
    peaks = []
    for n in (200_000, 2_000_000):
        eng = engine_factory(MF, L=1024, n_events=n, sigma=0.1, event_table_every=0, series_points=100)
        tracemalloc.start()
        eng.run()
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert peaks[1] < peaks[0] * 1.2 + 200_000  # ten times the events, same peak


def test_interactions_build_plan_and_field(engine_factory):
    plans = fftmod.PLANS_MADE[0]
    eng = engine_factory(EL, L=16, n_events=100)
    assert fftmod.PLANS_MADE[0] == plans + 1 and eng.model.field.shape == (2, 16, 16)


def test_same_seed_same_result_and_outputs_do_not_change_dynamics(engine_factory):
    a = engine_factory(EL, L=16, n_events=2000, sigma=0.1, seed=7).run()
    b = engine_factory(EL, L=16, n_events=2000, sigma=0.1, seed=7).run()
    c = engine_factory(EL, L=16, n_events=2000, sigma=0.1, seed=8).run()
    for v in a.data_vars:
        np.testing.assert_array_equal(a[v].values, b[v].values)
    assert not np.array_equal(a.alpha.values, c.alpha.values)
    # mean field: the event table (which draws sites) does not change the strain history
    m1 = engine_factory(MF, L=16, n_events=5000, sigma=0.1, seed=3, event_table_every=0).run()
    m2 = engine_factory(MF, L=16, n_events=5000, sigma=0.1, seed=3, event_table_every=7).run()
    np.testing.assert_array_equal(m1.strain.values, m2.strain.values)
    # the flush interval is exact: it does not change the result beyond round-off
    f1 = engine_factory(EL, L=16, n_events=2000, sigma=0.1, seed=7,
                        options={"elastic_interactions": {"flush_every": 5}}).run()
    np.testing.assert_array_equal(a.alpha.values, f1.alpha.values)


def test_without_stress_bias_orientations_are_unbiased(engine_factory):
    ds = engine_factory(["coarsening_events", "mean_field"], L=16, n_events=200_000, sigma=0.3).run()
    s = np.sin(2 * ds.alpha.values)
    assert abs(s.mean()) < 4 * s.std() / np.sqrt(s.size)
    assert ds.alpha.min() >= -np.pi / 2 and ds.alpha.max() <= np.pi / 2


@pytest.mark.parametrize("names, tables, match", [
    (["coarsening_events", "mean_field", "wobble"], {}, "unknown lattice effect 'wobble'; allowed: coarsening_events"),
    (["coarsening_events"], {}, "exactly one stress model in effects: mean_field or an elastic_interactions"),
    (["coarsening_events", "mean_field", "elastic_interactions"], {}, "exactly one stress model"),
    (["stress_bias", "mean_field"], {}, "exactly one source in effects: coarsening_events"),
    (MF + ["field_snapshots"], {"field_snapshots": {"every": 3}}, "needs a stress field"),
    (EL, {"elastic_interactions": {"kernal": "fd"}}, "unknown key 'kernal'; allowed: kernel"),
    (EL, {"elastic_interactions": {"kernel": "sin"}}, "kernel = 'sin' is not allowed; expected fd | continuum"),
    (MF, {"yielding": {}}, "configures an effect that is not in effects"),
])
def test_bad_effects_are_named(names, tables, match):
    with pytest.raises(SceneError, match=match):
        build_effects(names, tables)


def test_bad_parameters_are_named():
    with pytest.raises(SceneError, match="G = -1.0 is not allowed; expected a number > 0"):
        LatticeParams(G=-1.0)
    with pytest.raises(SceneError, match="alpha_law = 'uniform' is not allowed; expected two_state | halves"):
        LatticeParams(alpha_law="uniform")


def test_creep_above_yield_stress_is_refused(engine_factory):
    p = LatticeParams(sigma_y=0.2)
    with pytest.raises(YieldError, match="creep needs"):
        engine_factory(MF, params=p, sigma=0.25)


def test_yielding_relaxes_overstressed_sites(engine_factory):
    """With strong dipoles and yielding, no site ends above σ_y after the last flush, and some
    yield events (kind 1) happened, each relaxing its site (α along the local stress)."""
    p = LatticeParams(G=1.0, c=1.0, lambda_mean=2.0, chi=1.0, sigma_y=0.5)
    eng = engine_factory(EL + ["yielding"], params=p, L=16, n_events=3000, sigma=0.1, seed=1)
    ds = eng.run()
    f = eng.model.field
    s = np.hypot(f[0] + eng.smean[0], f[1] + eng.smean[1])
    assert s.max() <= 0.5
    y = ds.kind.values == 1
    assert y.sum() > 10
    ang = 0.5 * np.arctan2(ds.local_s2.values[y], ds.local_s1.values[y])
    assert np.allclose(ang, ds.alpha.values[y], atol=1e-12)


def test_snapshots_are_the_field(engine_factory):
    eng = engine_factory(EL + ["field_snapshots"], L=16, n_events=1000, sigma=0.1,
                         options={"field_snapshots": {"every": 400}})
    ds = eng.run()
    assert ds.sizes["snapshot"] == 2 and list(ds.snapshot_events.values) == [400, 800]
    assert ds.field_s2.dims == ("snapshot", "y", "x")
    assert float(ds.field_s2[-1].mean()) == pytest.approx(0.1, abs=1e-6)


def test_yielding_is_exact_too(engine_factory):
    """Yield avalanches through the fast update equal those through per-event full-field updates."""
    p = LatticeParams(G=1.0, c=1.0, lambda_mean=2.0, chi=1.0, sigma_y=0.5)
    out = []
    for model in ("elastic_interactions", "elastic_interactions_per_event_add"):
        eng = engine_factory(["coarsening_events", "stress_bias", model, "yielding"], params=p, L=16,
                             n_events=1500, sigma=0.1, seed=1)
        out.append((eng.run(), eng))
    (a, ea), (b, eb) = out
    assert a.sizes["event"] == b.sizes["event"] and int((a.kind == 1).sum()) > 10
    assert np.array_equal(a.alpha.values, b.alpha.values) or np.abs(a.alpha - b.alpha).max() < 1e-10
    assert np.abs(ea.model.field - eb.model.field).max() < 1e-10


def test_fft_backend_auto_falls_back_to_numpy(engine_factory, monkeypatch):
    monkeypatch.setattr(fftmod, "available", lambda: ["numpy"])
    eng = engine_factory(EL, L=16, n_events=10)
    assert eng.model.plan.name == "numpy"
    monkeypatch.undo()
    assert engine_factory(EL, L=16, n_events=10).model.plan.name in fftmod.available()
