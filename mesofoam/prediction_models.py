"""The lattice models a prediction can use (``mesofoam.predict``, ``mesofoam study multiscale``): each name
is a set of lattice effects on top of the ones every prediction has (coarsening_events, stress_bias,
ageing_material). Light on purpose: the CLI and the scene schema read it before anything heavy is imported.

* ``mean_field``: the uniform stress; film lengths follow the stress resolved on them
  (``film_length_stress``, the bubble scale's λ–α coupling β of the calibration);
* ``mean_field_constant_length``: the same without that coupling (what it adds, docs/multiscale.md);
* ``elastic_interactions``: the exact elastic field of the dipoles, with the coupling.
"""
from __future__ import annotations

#: revision of the models' physics, in the keys of cached predictions (a change makes them again). 2: the
#: box's elastic strain stays σ/G(0) (the calibrated steps carry the compliance growth); 3: ⟨A⟩(t) through
#: ⟨A⟩(0) = ⟨A⟩₀
REVISION = 3

#: the default (docs/multiscale.md): 8 of 10 rows within 10 % or 2 s.e. of the direct creep, its odd
#: response within 10.3 % at 100, 400 and 1 600 bubbles (mean_field: 7 of 10, up to +24 %)
DEFAULT_MODEL = "elastic_interactions"

MODELS = {
    "mean_field": ("mean_field", "film_length_stress"),
    "mean_field_constant_length": ("mean_field",),
    "elastic_interactions": ("elastic_interactions", "film_length_stress"),
}


def effect_names(model: str) -> list[str]:
    """The lattice effects of the prediction model ``model`` (a key of :data:`MODELS`)."""
    return ["coarsening_events", "stress_bias", *MODELS[model], "ageing_material"]
