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

#: the default (docs/multiscale.md): for foams 4 and 16 times the calibration's, its odd creep response is
#: within 9 % of the direct one at ±0.125 and ±0.25 σ_y (elastic_interactions: 8–13 % low)
DEFAULT_MODEL = "mean_field"

MODELS = {
    "mean_field": ("mean_field", "film_length_stress"),
    "mean_field_constant_length": ("mean_field",),
    "elastic_interactions": ("elastic_interactions", "film_length_stress"),
}


def effect_names(model: str) -> list[str]:
    """The lattice effects of the prediction model ``model`` (a key of :data:`MODELS`)."""
    return ["coarsening_events", "stress_bias", *MODELS[model], "ageing_material"]
