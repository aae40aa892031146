"""Hard cases of the lattice: finite results and the invariants — Eq. 3 for the box strain
(γ = σ/G + 2/N Σ e2 at imposed stress), a zero-mean field (q = 0 is the control mode), P+ in [0, 1],
events counted — for tiny and huge lattices, float32, zero and negative stress, repeated sites and a
saturating bias."""
import dataclasses
import math

import numpy as np
import pytest
import xarray as xr

from mesofoam.lattice import effects
from mesofoam.lattice.effects import build_effects
from mesofoam.lattice.config import RunConfig
from mesofoam.lattice.engine import Engine
from mesofoam.lattice.params import CALIBRATION_VARIABLES, LatticeParams

pytestmark = pytest.mark.stability
ELASTIC = ["coarsening_events", "stress_bias", "elastic_interactions"]
P = dict(G=0.42, c=1.25, lambda_mean=0.3, chi=8.3, sigma_y=0.15)


def _engine(effects=ELASTIC, options=None, params=None, **run):
    run = {"series_points": 50, **run}
    return Engine(RunConfig(**run), LatticeParams(**(params or P)),
                  build_effects(effects, {"elastic_interactions": {"fft_backend": "numpy"}}
                                if options is None else options))


def _check(eng, ds):
    """The invariants of a finished run."""
    for v in ds.data_vars:
        assert np.all(np.isfinite(ds[v].values[~np.isnan(ds[v].values)] if ds[v].dtype.kind == "f" else ds[v].values)), v
    assert int(ds.events[-1]) == eng.cfg.n_events
    e2 = np.sum(np.where(ds.alpha.values > -9, 1, 0))  # table is complete (every event recorded)
    assert e2 == eng.cfg.n_events
    amp = eng.p.eigenstrain(ds.strength.values)
    de2 = np.sum(amp * np.sin(2 * ds.alpha.values))
    if eng.cfg.control == "stress":
        assert float(ds.strain[-1]) == pytest.approx(eng.cfg.sigma / eng.p.G + 2 * de2 / eng.N, rel=1e-9, abs=1e-12)
        np.testing.assert_array_equal(ds.stress.values, eng.cfg.sigma)
    pp = ds.p_plus.values[1:]
    assert np.all((pp >= 0) & (pp <= 1))
    if eng.model.field is not None:
        f = eng.model.field.astype(np.float64)
        assert np.all(np.isfinite(f))
        assert np.abs(f.mean(axis=(1, 2))).max() < 1e-5 * max(np.abs(f).max(), 1e-30)


@pytest.mark.parametrize("L, n, prec", [(4, 5000, "float64"), (5, 3000, "float64"), (2048, 300, "float32")])
def test_very_small_and_very_large_lattices(L, n, prec):
    eng = _engine(options={"elastic_interactions": {"fft_backend": "numpy", "precision": prec}},
                  L=L, n_events=n, sigma=0.02, seed=L)
    _check(eng, eng.run())


def test_float32_long_run_stays_finite_and_tracks_float64():
    ds = {}
    for prec in ("float32", "float64"):
        eng = _engine(options={"elastic_interactions": {"precision": prec, "fft_backend": "numpy"}},
                      L=8, n_events=50000, sigma=0.02, seed=2)
        ds[prec] = eng.run()
        _check(eng, ds[prec])
    same = np.mean(ds["float32"].alpha.values == ds["float64"].alpha.values)
    assert same > 0.99
    assert float(ds["float32"].strain[-1]) == pytest.approx(float(ds["float64"].strain[-1]), rel=0.05)


@pytest.mark.parametrize("sigma", [0.0, -0.05, 0.149])
@pytest.mark.parametrize("model", ["elastic", "mean_field"])
def test_zero_negative_and_near_yield_stress(sigma, model):
    eff = ELASTIC if model == "elastic" else ["coarsening_events", "stress_bias", "mean_field"]
    eng = _engine(eff, options={} if model == "mean_field" else None, L=16, n_events=20000, sigma=sigma, seed=5)
    ds = eng.run()
    _check(eng, ds)
    dp = np.mean(np.sign(ds.alpha.values))
    if sigma == 0:
        assert abs(dp) < 4 / math.sqrt(20000)
    else:
        assert np.sign(dp) == np.sign(sigma) and abs(dp) > 10 / math.sqrt(20000)


@dataclasses.dataclass(kw_only=True)
class _SameSite(effects.CoarseningEvents):
    """A source effect (one class, as any effect): the coarsening events, every one on site (3, 5)."""

    def next_block(self, engine, limit):
        draw = engine.draw

        def pinned(n, t=None):
            ev = draw(n, t)
            ev.ix[:], ev.iy[:] = 3, 5
            return ev

        engine.draw = pinned
        try:
            return super().next_block(engine, limit)
        finally:
            engine.draw = draw


@pytest.mark.parametrize("control", ["stress", "strain"])
def test_events_at_the_same_site_in_a_row(control):
    """All events on one site: the fast update still equals the per-event FFT reference, the site's
    stress is driven against each new event (it alternates) and stays finite."""
    out = {}
    for model in (effects.ElasticInteractions, effects.ElasticInteractionsPerEventFFT):
        eng = Engine(RunConfig(L=8, n_events=3000, sigma=0.02, control=control, seed=1, series_points=20),
                     LatticeParams(**P), [_SameSite(), effects.StressBias(), model(fft_backend="numpy")])
        out[model.name] = ds = eng.run()
        assert np.all(ds.event_x.values == 3) and np.all(ds.event_y.values == 5)
        assert np.all(np.isfinite(eng.model.field))
    out["fast"], out["per_event_fft"] = out["elastic_interactions"], out["elastic_interactions_per_event_fft"]
    np.testing.assert_array_equal(out["fast"].alpha.values, out["per_event_fft"].alpha.values)
    np.testing.assert_allclose(out["fast"].local_s2.values, out["per_event_fft"].local_s2.values, atol=1e-10)
    # the self stress opposes the event: the local stress stays bounded (no run-away)
    assert np.abs(out["fast"].local_s2.values).max() < 10 * P["G"]


@pytest.mark.parametrize("chi, expect", [(1e9, 1.0), (0.0, 0.0)])
@pytest.mark.parametrize("law", ["two_state", "halves"])
def test_calibration_with_extreme_chi(tmp_path, chi, expect, law):
    """χ so large that the bias saturates (P clipped to 1), or 0 (P = 1/2), read from a calibration
    file: P+ − P− and the creep rate take their saturated / unbiased values exactly (in mean field)."""
    values = {"G": 0.42, "sigma_y": 0.15, "c": 1.25, "chi": chi, "R": 1.0, "lambda_mean": 0.3}
    cal = xr.Dataset({k: ((), v, {"units": CALIBRATION_VARIABLES[k]}) for k, v in values.items()},
                     attrs={"alpha_law": law})
    cal.to_netcdf(tmp_path / "cal.nc")
    params = LatticeParams.from_calibration(tmp_path / "cal.nc")
    n = 40000
    eng = Engine(RunConfig(L=16, n_events=n, sigma=0.01, seed=3), params,
                 build_effects(["coarsening_events", "stress_bias", "mean_field"]))
    ds = eng.run()
    _check(eng, ds)
    dp = np.mean(np.sign(ds.alpha.values))
    if expect:
        assert dp == 1.0
        s2a = np.sin(2 * ds.alpha.values)
        mean_s2a = 2 / np.pi if law == "two_state" else 2 / np.pi  # |sin 2α| averaged over a uniform half
        assert s2a.min() >= 0 and s2a.mean() == pytest.approx(mean_s2a, abs=4 * 0.31 / math.sqrt(n))
    else:
        assert abs(dp) < 4 / math.sqrt(n)
