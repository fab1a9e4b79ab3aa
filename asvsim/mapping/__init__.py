"""Mapping: georeferencing, gridding (GP and baselines), map products, evaluation.

``GRIDDERS`` maps a method name to a gridder class. Every gridder is a scikit-learn
estimator with verde's interface (:mod:`asvsim.mapping.base`):
``fit(coordinates, data, weights=None, effects=None) -> self``,
``predict(coordinates, return_std=False)``, ``grid(region, spacing, shape)`` (an
xarray Dataset) and ``score(coordinates, data)`` (R^2); ``coordinates`` is a tuple
``(easting_m, northing_m)`` or an (n, 2) array in metres; the baselines return a NaN std.
"""

from __future__ import annotations

from asvsim.data.grids import read_grid
from asvsim.mapping.base import BaseGridder
from asvsim.mapping.baselines import LinearGridder, SplineGridder
from asvsim.mapping.evaluate import cross_validate, evaluate_map
from asvsim.mapping.georef import fdi_from_ned, georeference, grid_convergence_deg
from asvsim.mapping.gp import GPGridder
from asvsim.mapping.grid import (
    distance_to_track,
    make_grid,
    mapped_mask,
    median_line_spacing_m,
    segment_lines,
)
from asvsim.mapping.product import build_map, write_map

GRIDDERS = {"gp": GPGridder, "linear": LinearGridder, "spline": SplineGridder}

__all__ = [
    "GRIDDERS",
    "BaseGridder",
    "GPGridder",
    "LinearGridder",
    "SplineGridder",
    "build_map",
    "cross_validate",
    "distance_to_track",
    "evaluate_map",
    "fdi_from_ned",
    "georeference",
    "grid_convergence_deg",
    "make_grid",
    "mapped_mask",
    "median_line_spacing_m",
    "read_grid",
    "segment_lines",
    "write_map",
]
