"""Hypothesis property: the flush is linear and exact for any lattice size (odd or even), kernel
variant, bulk modulus and set of events, and leaves the uniform (q = 0) mode alone."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mesofoam.lattice import kernels as K
from mesofoam.lattice.models import ElasticModel
from mesofoam.lattice.params import LatticeParams


@settings(max_examples=25, deadline=None)
@given(L=st.integers(4, 21), n=st.integers(1, 40), variant=st.sampled_from(["fd", "continuum"]),
       K_bulk=st.sampled_from([np.inf, 0.7, 5.0]), seed=st.integers(0, 2**32 - 1))
def test_flush_equals_sum_of_single_event_fields(L, n, variant, K_bulk, seed):
    rng = np.random.default_rng(seed)
    p = LatticeParams(G=0.9, bulk_modulus=K_bulk)
    m = ElasticModel(L, p, kernel=variant, fft_backend="numpy")
    ix, iy = rng.integers(0, L, n), rng.integers(0, L, n)
    e = rng.normal(size=(n, 2))
    m.flush(ix, iy, e)
    ref = np.zeros((2, L, L))
    for i in range(n):
        K.add_shifted_ref(ref, m.table, int(ix[i]), int(iy[i]), e[i, 0], e[i, 1])
    assert np.abs(m.field - ref).max() < 1e-12 * max(1.0, np.abs(ref).max())
    # the fluctuating field has zero mean: the q = 0 mode is the engine's
    assert np.abs(m.field.mean(axis=(1, 2))).max() < 1e-13 * max(1.0, np.abs(e).sum())
