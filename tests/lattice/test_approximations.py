"""The approximate options of the accuracy study: the truncated kernel against its numpy reference
(and its sum rule), fixed time steps as a Poisson process of the right rate."""
import numpy as np
import pytest

from mesofoam.lattice import kernels as K
from mesofoam.lattice.greens import real_space_table


@pytest.mark.parametrize("rc", [1, 3, 8])
def test_truncated_block_matches_reference_and_keeps_zero_sum(rc):
    rng = np.random.default_rng(rc)
    L, n = 16, 300
    table = real_space_table(L, 0.42)
    ct = K.compact_table(table, rc)
    np.testing.assert_allclose(ct.sum(axis=(0, 1)), 0, atol=1e-12)
    ix, iy = rng.integers(0, L, n), rng.integers(0, L, n)
    a0, u, amp = rng.random(n) * np.pi / 2, rng.random(n), np.full(n, 0.3)
    field = rng.normal(0, 0.01, (2, L, L))
    outs = []
    for fn in (K.truncated_block, K.truncated_block_ref):
        e, s, sg, sm = np.empty((n, 2)), np.empty((n, 2)), np.empty(n), np.array([0.0, 0.02])
        fn(ix, iy, a0, u, amp, field, ct, L, K.make_rule(0, 5.0, 3.0), sm, 0.01, e, s, sg)
        outs.append((e, s, sg, sm))
    for a, b in zip(*outs):
        np.testing.assert_allclose(a, b, atol=1e-12)


def test_fixed_steps_draw_poisson_counts_at_rate(tmp_path):
    from mesofoam.lattice.effects import build_effects
    from mesofoam.lattice.config import RunConfig
    from mesofoam.lattice.engine import Engine
    from mesofoam.lattice.params import LatticeParams

    eng = Engine(RunConfig(L=8, n_events=20000, sigma=0.01, seed=2, series_points=10),
                 LatticeParams(G=0.42, chi=8.0), build_effects(["coarsening_events_fixed_step", "stress_bias", "mean_field"],
                                                                  {"coarsening_events_fixed_step": {"dt": 0.25}}))
    ds = eng.run()
    t = ds.event_time.values
    steps, counts = np.unique(t, return_counts=True)
    np.testing.assert_allclose(steps / 0.25, np.round(steps / 0.25), atol=1e-9)  # all at step ends
    # 64 sites at R = 1: 16 events per step on average, Poisson variance
    assert counts[:-1].mean() == pytest.approx(16, rel=4 / np.sqrt(16 * len(counts)))
    assert counts[:-1].var() == pytest.approx(16, rel=0.15)
