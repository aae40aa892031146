"""The event footprint: with a bubble spread over several sites, each event's eigenstrain and the stress
it reads are smeared over one bubble's area, and the creep rate converges as the lattice is refined
under the bubble (a point eigenstrain on one site does not converge)."""
import math

import numpy as np
import pytest
import xarray as xr

from mesofoam.lattice.effects import build_effects
from mesofoam.lattice.config import RunConfig
from mesofoam.lattice.engine import Engine
from mesofoam.lattice.greens import footprint_variance, real_space_table
from mesofoam.lattice.params import LatticeParams

MATERIAL = dict(G=0.42, sigma_y=0.15, c=1.25, lambda_mean=0.3, chi=8.3, R=1.0)


def test_footprint_variance_is_a_bubble_disc_less_the_site():
    assert footprint_variance(1.0) == 0.0 and footprint_variance(3 / math.pi) == 0.0
    for a in (0.5, 1 / 16, 1 / 144):
        assert footprint_variance(a) == pytest.approx(1 / (4 * math.pi * a) - 1 / 12, rel=1e-15)
    with pytest.raises(ValueError):
        footprint_variance(0.0)


def test_footprint_keeps_sum_rule_and_smears_the_far_field_exactly():
    """Smearing is a convolution with a normalised, even Gaussian: the zero-mean kernel keeps zero mean.
    Source and reading are both smeared, a Gaussian of variance 2s² per axis; on the quadrupole field
    f = cos 4θ / r² the Laplacian gives ∇²f = −12 f/r² and ∇⁴f = 0, so the smeared far field is exactly
    f (1 − 12 s²/r²). At 16 sites per bubble (s² = 1.19 sites²) and 12 ≤ r ≤ 16 that is a 6–10 %
    correction, reproduced to 0.5 % of the field (the lattice's own departure from the continuum)."""
    L = 256
    s2 = footprint_variance(1 / 16)
    t0 = real_space_table(L, variant="fd")
    t = real_space_table(L, variant="fd", footprint=s2)
    assert np.abs(t.sum(axis=(0, 1))).max() < 1e-10
    y, x = np.mgrid[-24:25, -24:25]
    r = np.hypot(x, y)
    ring = (r >= 12) & (r <= 16)
    y, x, r = y[ring], x[ring], r[ring]
    scale = 2 / (np.pi * r**2)  # |s| of the point far field
    for k in (0, 3):  # s1 <- e1 and s2 <- e2, each at its own position
        point, smeared = t0[y % L, x % L, k], t[y % L, x % L, k]
        assert (np.abs(smeared - point) / scale).max() > 0.05  # the correction is there ...
        assert (np.abs(smeared - point * (1 - 12 * s2 / r**2)) / scale).max() < 0.005  # ... and exact
    # near the source the smeared field is bounded by the bubble, not by the site
    assert abs(t[0, 0, 3]) < 0.5 * abs(t0[0, 0, 3])


def _rate(sites_per_bubble, footprint, seed, box=16, n=50_000, sigma=0.02):
    site_area = 1.0 / sites_per_bubble
    L = int(round(box / math.sqrt(site_area)))
    params = LatticeParams(**MATERIAL, site_area=site_area)
    eff = build_effects(["coarsening_events", "stress_bias", "elastic_interactions"],
                        {"elastic_interactions": {"footprint": footprint, "fft_threads": 1}})
    ds = Engine(RunConfig(L=L, n_events=n, sigma=sigma, seed=seed, series_points=50, event_table_every=0),
                params, eff).run()
    return float((ds.strain[-1] - ds.strain[0]) / ds.time[-1]), ds


def test_one_site_per_bubble_is_the_same_with_either_footprint():
    _, a = _rate(1.0, "bubble", 3, n=5000)
    _, b = _rate(1.0, "site", 3, n=5000)
    xr.testing.assert_identical(a.drop_attrs(), b.drop_attrs())


def test_creep_rate_converges_with_sites_per_bubble():
    """Same box of 256 bubbles at 36 and 144 sites per bubble (L = 96, 192), three seeds each: the rates
    agree within 5 % (measured 0.0426 ± 0.0009 and 0.0421 ± 0.0002); with point eigenstrains they fall
    to a tenth (0.0032, 0.0018): the near field of a point on a fine grid dominates the bias."""
    bub = {m: [_rate(m, "bubble", s)[0] for s in (1, 2, 3)] for m in (36, 144)}
    pt = [_rate(144, "site", s)[0] for s in (1, 2, 3)]
    a, b = np.mean(bub[36]), np.mean(bub[144])
    err = math.hypot(np.std(bub[36], ddof=1), np.std(bub[144], ddof=1)) / math.sqrt(3)
    assert abs(a - b) < 4 * err and abs(a - b) < 0.05 * b
    assert np.mean(pt) < 0.2 * b


def test_the_measured_footprint_is_the_calibrations_second_moments():
    """footprint = "measured": the source (w_s) and the reading (w_r) as Gaussians, exp(−(w_s + w_r) q²/2),
    less the site's own 1/12 per side; refused in one line without a measurement."""
    from mesofoam.core.errors import InputError
    from mesofoam.lattice.models import ElasticModel

    for site_area in (1.0, 0.25, 4.0):
        p = LatticeParams(**MATERIAL, site_area=site_area, footprint_source=0.41, footprint_reading=2.0)
        m = ElasticModel(16, p, fft_backend="numpy", fft_effort="estimate", footprint="measured")
        assert m.footprint == pytest.approx(max(0.0, (0.41 + 2.0) / (2 * site_area) - 1 / 12), rel=1e-15)
    with pytest.raises(InputError, match="footprint_source and footprint_reading > 0"):
        ElasticModel(16, LatticeParams(**MATERIAL), fft_backend="numpy", footprint="measured")


def test_reading_over_the_measured_ring_calms_the_local_stress():
    """Read at a point on its site, an event's stress carries the near field of the events before it at
    one site per bubble (sd of s − σ measured 0.56 σ_y here); read over the ring of a T1's neighbours that
    spread falls five-fold (0.11 σ_y), and the mean bias P+ − P− is the two-state rule's at the imposed
    stress, χσ (measured 0.314 against 0.311), where the point reading's clips (0.21)."""
    sd, pm = {}, {}
    for fp, opts in (("point", {"footprint": "bubble"}), ("measured", {"footprint": "measured"})):
        p = LatticeParams(**MATERIAL, footprint_source=0.41, footprint_reading=2.0)
        eff = build_effects(["coarsening_events", "stress_bias", "elastic_interactions"],
                            {"elastic_interactions": {**opts, "fft_backend": "numpy"}})
        d = []
        signs = []
        for seed in range(3):
            ds = Engine(RunConfig(L=24, n_events=20000, sigma=0.25 * MATERIAL["sigma_y"], seed=seed,
                                  event_table_every=1), p, eff).run()
            d.append(ds.local_s2.values[5000:] - 0.25 * MATERIAL["sigma_y"])
            signs.append(np.sign(np.sin(2 * ds.alpha.values[5000:])))
        sd[fp], pm[fp] = np.concatenate(d).std() / MATERIAL["sigma_y"], np.concatenate(signs).mean()
    assert sd["point"] > 3 * sd["measured"], sd
    chi_sigma = MATERIAL["chi"] * 0.25 * MATERIAL["sigma_y"]
    assert pm["measured"] == pytest.approx(chi_sigma, abs=0.02) and pm["point"] < chi_sigma - 0.05
