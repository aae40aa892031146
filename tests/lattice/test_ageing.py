"""The ageing material on the lattice (lattice.ageing, effect ageing_material): in mean field the creep
follows the calibrated laws exactly — events at the rate r(t)/<A>(t) per area, each event's strain
c T lambda(t) <sin 2alpha>(t) / (2 G(t) A_box), the elastic strain sigma/G(0) (the steps carry the
foam's compliance growth: no sigma (1/G(t) - 1/G(0)) on top, docs/multiscale.md); the field of
interacting events follows G(t); a calibration without the laws is refused in one line."""
import math

import numpy as np
import pytest
from scipy import integrate

from mesofoam.core.contract import chi_coefficient, mean_sin2alpha
from mesofoam.core.errors import SceneError
from mesofoam.lattice.ageing import AgeingLaw
from mesofoam.lattice.config import RunConfig
from mesofoam.lattice.effects import build_effects
from mesofoam.lattice.engine import Engine
from mesofoam.lattice.params import LatticeParams

T = np.array([0.1, 0.5, 1.0, 1.5, 2.0])
AREA = 1.0 + 0.5 * T
LAW = AgeingLaw(time=tuple(T), mean_area=tuple(AREA), t1_rate_per_bubble=tuple(1.4 * 0.5 / AREA),
                G=tuple(0.42 / np.sqrt(AREA)), lambda_mean=tuple(0.5 * np.sqrt(AREA)), chi=tuple(5.0 + 0 * T),
                c_plastic=1.5)
P = dict(G=0.42, c=1.5, lambda_mean=0.5, chi=5.0, R=1.0, sigma_y=0.25)
SIGMA = 0.05


def _run(effects, L=64, n=3000, seed=3, **kw):
    params = LatticeParams(**P, ageing=LAW)
    return Engine(RunConfig(L=L, n_events=n, sigma=SIGMA, seed=seed, series_points=200, **kw), params,
                  build_effects(effects)).run()


def _expected_strain(t):
    """The integral of the mean strain rate of the events, for the box of L^2 sites."""
    def rate(s):  # events per unit time in the box times the mean plastic strain per event
        st = LAW.state(s)
        per_event = st.c * st.lambda_mean * mean_sin2alpha("two_state", chi_coefficient("two_state", st.chi), 0.0,
                                                           SIGMA) / (2 * st.G)
        return float(LAW.rate_per_area(s)) * per_event  # the box area cancels
    return integrate.quad(rate, 0, t, limit=200)[0]


def test_mean_field_creep_follows_the_laws():
    ds = _run(["coarsening_events", "stress_bias", "mean_field", "ageing_material"])
    t, g = ds.time.values, ds.strain.values - ds.strain.values[0]
    # the events come at the law's rate: the time of the last event is where Lambda reaches n
    N = 64 * 64
    lam = N * integrate.quad(lambda s: float(LAW.rate_per_area(s)), 0, t[-1], limit=200)[0]
    assert lam == pytest.approx(3000, rel=4 / math.sqrt(3000))
    # the strain at 4 times: within 4 standard deviations of the event noise (each event's plastic strain
    # is +-c lambda / (2 G A) with probability near 1/2: sd of the sum ~ that times sqrt(events))
    for k in (50, 100, 150, len(t) - 1):
        expect = _expected_strain(t[k])
        st = LAW.state(t[k])
        sd = st.c * st.lambda_mean / (2 * st.G * N) * math.sqrt(ds.events.values[k])
        assert abs(g[k] - expect) < 4 * sd, (t[k], g[k], expect, sd)
    # the outputs of the effect: <A>(t), expected bubbles, G(t)
    np.testing.assert_allclose(ds.mean_area.values, LAW.mean_area_at(t))
    np.testing.assert_allclose(ds.bubbles.values, N * 1.0 / LAW.mean_area_at(t))
    assert ds.modulus.values[-1] < ds.modulus.values[0]


def test_no_creep_without_events_bias_while_the_modulus_falls():
    """Without stress_bias the events' strains average to zero and nothing else moves the box, though G
    falls: the mean creep is zero within its standard error, far from the softening sigma Delta(1/G)."""
    out = [_run(["coarsening_events", "mean_field", "ageing_material"], seed=s) for s in range(8)]
    g = np.array([ds.strain.values[-1] - ds.strain.values[0] for ds in out])
    t_end = np.array([ds.time.values[-1] for ds in out])
    soft = SIGMA * (1 / LAW.state(t_end.mean()).G - 1 / LAW.state(0).G)
    err = g.std(ddof=1) / math.sqrt(len(g))
    assert abs(g.mean()) < 4 * err and soft > 8 * err, (g.mean(), err, soft)
    assert out[0].modulus.values[-1] < 0.8 * out[0].modulus.values[0]


def test_interacting_field_follows_the_modulus():
    """With interactions the field is rescaled to G(t) between blocks; the fast update still equals the
    per-event reference event by event (orientations, local stresses, the final field)."""
    runs = {}
    for model in ("elastic_interactions", "elastic_interactions_per_event_add"):
        eng = Engine(RunConfig(L=24, n_events=400, sigma=SIGMA, seed=5, series_points=20),
                     LatticeParams(**P, ageing=LAW), build_effects(["coarsening_events", "stress_bias", model,
                                                                    "ageing_material"], {"ageing_material": {"updates": 40}}))
        runs[model] = (eng.run(), eng)
    (a, ea), (b, eb) = runs.values()
    np.testing.assert_array_equal(a.alpha.values, b.alpha.values)
    assert np.abs(a.local_s2.values - b.local_s2.values).max() < 1e-10
    assert np.abs(ea.model.field - eb.model.field).max() < 1e-10
    assert ea.state.G < 0.85 * LAW.state(0).G  # the modulus did fall over the run


def test_a_box_makes_only_so_many_events():
    """The bubbles of a box coarsen away: ~ nu N events in all (here r/(d<A>/dt) = 1.4 per bubble)."""
    total = LAW.total_events(4096.0)
    assert 1.2 * 4096 < total < 1.6 * 4096
    with pytest.raises(Exception, match="makes about .* coarsening events in all"):
        _run(["coarsening_events", "mean_field", "ageing_material"], n=int(total) + 1)


def test_a_calibration_without_the_laws_is_refused():
    params = LatticeParams(**P)
    with pytest.raises(SceneError, match="ageing_material: no calibration file read"):
        Engine(RunConfig(L=8, n_events=10, sigma=SIGMA), params,
               build_effects(["coarsening_events", "mean_field", "ageing_material"]))
    with pytest.raises(SceneError, match="creep only"):
        Engine(RunConfig(L=8, n_events=10, sigma=SIGMA, control="strain"), LatticeParams(**P, ageing=LAW),
               build_effects(["coarsening_events", "mean_field", "ageing_material"]))


def test_smooth_recovery_takes_back_its_part_of_every_events_strain():
    """With smooth_recovery r the same events (same seed) make (1 − r) of the box strain beyond σ/G(0),
    at every point of the series; the orientation and the events are unchanged. Without a measured r the
    effect is refused in one line."""
    from mesofoam.core.errors import SceneError

    names = ["coarsening_events", "stress_bias", "mean_field", "ageing_material"]
    base = _run(names)
    params = LatticeParams(**P, ageing=LAW, smooth_recovery=0.064)
    kept = Engine(RunConfig(L=64, n_events=3000, sigma=SIGMA, seed=3, series_points=200), params,
                  build_effects(names + ["smooth_recovery"])).run()
    g0 = SIGMA / LAW.state(0.0).G
    np.testing.assert_array_equal(kept.time.values, base.time.values)
    np.testing.assert_allclose(kept.strain.values - g0, (1 - 0.064) * (base.strain.values - g0), rtol=1e-12,
                               atol=1e-15)
    with pytest.raises(SceneError, match="smooth_recovery needs the calibration's smooth_recovery"):
        _run(names + ["smooth_recovery"])


def test_smooth_recovery_by_age_takes_back_r_of_t():
    """law = "age": an age law with the same r in every bin is law = "constant" exactly; a falling r(t)
    takes back r at the events' time: between two series points the strain grows by (1 − r(t)) of the
    same events' strain without recovery (r read between blocks, 1e-3 of the run apart). Without r(t) in
    the laws the effect is refused in one line."""
    import dataclasses

    names = ["coarsening_events", "stress_bias", "mean_field", "ageing_material"]
    base = _run(names)
    g0 = SIGMA / LAW.state(0.0).G

    def run(law, effect_law, r=0.0):
        params = LatticeParams(**P, ageing=law, smooth_recovery=r)
        effects = build_effects(names + ["smooth_recovery"], {"smooth_recovery": {"law": effect_law}})
        return Engine(RunConfig(L=64, n_events=3000, sigma=SIGMA, seed=3, series_points=200), params, effects).run()

    flat = run(dataclasses.replace(LAW, smooth_recovery=tuple(0.064 + 0 * T)), "age")
    const = run(LAW, "constant", 0.064)
    np.testing.assert_array_equal(flat.strain.values, const.strain.values)
    r_k = np.array([0.3, 0.2, 0.1, 0.05, 0.02])
    aged = run(dataclasses.replace(LAW, smooth_recovery=tuple(r_k)), "age")
    np.testing.assert_array_equal(aged.time.values, base.time.values)
    t = aged.time.values
    d_aged, d_base = np.diff(aged.strain.values - g0), np.diff(base.strain.values - g0)
    ok = np.abs(d_base) > 1e-4  # intervals with a strain to compare
    r_mid = np.interp(0.5 * (t[1:] + t[:-1]), T, r_k)
    assert ok.sum() > 50
    np.testing.assert_allclose(d_aged[ok] / d_base[ok], 1 - r_mid[ok], atol=0.01)
    with pytest.raises(SceneError, match='law = "age" needs ageing_material and a calibration with age_smooth_recovery'):
        run(LAW, "age")
