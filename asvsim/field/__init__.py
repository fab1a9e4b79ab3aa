"""The magnetic world: core field models, anomaly sources and the true field of a survey.

Public API
----------
reference_field(lat_deg, lon_deg, alt_m, date, model, allow_extrapolation) -> NED nT
MODELS, MODEL_CHOICES (MODELS and "auto"), resolve_model(model, date) -> name
Dipole, Prism, RandomField, SourceSet, dipole_field
Diurnal
MagneticWorld, write_truth_grid
decimal_year, model_validity

See docs/field.md for conventions and the scenario [world] keys.
"""

from asvsim.field.diurnal import Diurnal
from asvsim.field.reference import (
    MODEL_CHOICES,
    MODELS,
    decimal_year,
    model_validity,
    reference_field,
    resolve_model,
)
from asvsim.field.sources import (
    SOURCE_TYPES,
    Dipole,
    Prism,
    RandomField,
    Source,
    SourceSet,
    dipole_field,
    direction_ned,
)
from asvsim.field.world import WORLD_KEYS, MagneticWorld, write_truth_grid

__all__ = [
    "MODELS",
    "MODEL_CHOICES",
    "SOURCE_TYPES",
    "WORLD_KEYS",
    "Dipole",
    "Diurnal",
    "MagneticWorld",
    "Prism",
    "RandomField",
    "Source",
    "SourceSet",
    "decimal_year",
    "dipole_field",
    "direction_ned",
    "model_validity",
    "reference_field",
    "resolve_model",
    "write_truth_grid",
]
