"""Factories for scene tests: write a scene file from TOML text into tmp_path."""
import textwrap

import pytest

LATTICE = """
[lattice]
L = 16
n_events = 2000
sigma = 0.05
series_points = 40
effects = ["coarsening_events", "stress_bias", "mean_field"]
[lattice.material]
G = 1.0
c = 1.0
lambda_mean = 0.5
chi = 2.0
R = 1.0
sigma_y = 0.5
"""


@pytest.fixture
def scene_file(tmp_path):
    """scene_file(text, name="s.toml") -> path of a scene file with that (dedented) text."""

    def make(text, name="s.toml"):
        p = tmp_path / name
        p.write_text(textwrap.dedent(text))
        return p

    return make
