"""Factories for lattice tests (small L: the whole set runs in well under a minute on 2 cores)."""
import pytest

from mesofoam.lattice.effects import build_effects
from mesofoam.lattice.config import RunConfig
from mesofoam.lattice.engine import Engine
from mesofoam.lattice.params import LatticeParams


@pytest.fixture
def engine_factory():
    """engine_factory(effects, params=..., **run) -> Engine (effect options as {name: {...}})."""

    def make(effects, params=None, options=None, **run):
        params = params or LatticeParams(G=1.0, c=1.0, lambda_mean=0.5, chi=0.5, R=1.0)
        return Engine(RunConfig(**run), params, build_effects(effects, options or {}))

    return make
