"""The lattice models a prediction can use (``mesofoam.predict``, ``mesofoam study multiscale``): each name
is a set of lattice effects on top of the ones every prediction has (coarsening_events, stress_bias,
ageing_material). Light on purpose: the CLI and the scene schema read it before anything heavy is imported.

* ``mean_field``: the uniform stress; film lengths follow the stress resolved on them
  (``film_length_stress``, the bubble scale's λ–α coupling β of the calibration);
* ``mean_field_constant_length``: the same without that coupling (what it adds, docs/multiscale.md);
* ``elastic_interactions``: the exact elastic field of the dipoles, with the coupling, each event a point
  on its site and the field read at a point;
* ``elastic_interactions_footprint``: the same field with the footprints the bubble scale measures: an
  event acts over its T1's four bubbles, and the stress its orientation answers to is read over the ring of
  their neighbours (``[lattice.elastic_interactions] footprint = "measured"``, docs/multiscale.md);
* ``mean_field_recovery``: ``mean_field`` with the strain the coarsening takes back between events
  (``smooth_recovery``, the calibration's r);
* ``mean_field_age_recovery``: the same with r(t), the recovery per age bin of the calibration
  (``[lattice.smooth_recovery] law = "age"``: a fresh foam takes back more, docs/multiscale.md).
"""
from __future__ import annotations

#: revision of the models' physics, in the keys of cached predictions (a change makes them again). 2: the
#: box's elastic strain stays σ/G(0) (the calibrated steps carry the compliance growth); 3: ⟨A⟩(t) through
#: ⟨A⟩(0) = ⟨A⟩₀
REVISION = 3  # (a new model, as elastic_interactions_footprint, changes no other model's numbers)

#: the default (docs/multiscale.md): its creep strain agrees with the direct runs' (10 % or 2 s.e.) in 11 of
#: the 12 rows with |σ| ≤ 0.25 σ_y at 1, 4 and 16 times the calibration's size (mean_field: 8), in all 12
#: with the calibration's own error in the prediction's (calibrate.jackknife), its odd response within 8 %
#: at 4 and 16 times
DEFAULT_MODEL = "mean_field_recovery"

MODELS = {
    "mean_field": ("mean_field", "film_length_stress"),
    "mean_field_constant_length": ("mean_field",),
    "elastic_interactions": ("elastic_interactions", "film_length_stress"),
    "elastic_interactions_footprint": ("elastic_interactions", "film_length_stress"),
    "mean_field_recovery": ("mean_field", "film_length_stress", "smooth_recovery"),
    "mean_field_age_recovery": ("mean_field", "film_length_stress", "smooth_recovery"),
}
#: effect options of a model (``[lattice.EFFECT]`` tables), beyond the effects' defaults
MODEL_OPTIONS = {"elastic_interactions_footprint": {"elastic_interactions": {"footprint": "measured"}},
                 "mean_field_age_recovery": {"smooth_recovery": {"law": "age"}}}


def effect_names(model: str) -> list[str]:
    """The lattice effects of the prediction model ``model`` (a key of :data:`MODELS`)."""
    return ["coarsening_events", "stress_bias", *MODELS[model], "ageing_material"]


def effect_options(model: str) -> dict:
    """The effect option tables of ``model``: {effect name: {option: value}}."""
    return {name: dict(opts) for name, opts in MODEL_OPTIONS.get(model, {}).items()}
