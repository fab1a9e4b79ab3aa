"""Mapping: georeferencing, gridding (GP and baselines), map products, evaluation.

``GRIDDERS`` maps a method name to a gridder class; every gridder has
``fit(xy, values) -> self`` and ``predict(xy, return_std=False)`` (positions in metres,
shape (n, 2)); the baselines return a NaN std.
"""

from __future__ import annotations

from asvsim.data.grids import read_grid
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
