"""Map products: grid F (as an anomaly), D and I from track samples into a CF dataset.

What is gridded
---------------
* ``anomaly = F - F_ref``. ``F_ref`` is the per-sample reference intensity (the calibrated
  CSV column ``F_ref_nT``) when given, else one constant, the median of F. The map's
  ``F_ref_nT`` is a least-squares plane through the per-sample reference (the core field is
  linear to well below 1 nT over a survey) or the constant; ``F_nT = anomaly_nT + F_ref_nT``
  and ``F_std_nT`` is the anomaly's posterior standard deviation.
* ``D_deg`` and ``I_deg`` are gridded directly, each with its own gridder and learned
  hyperparameters (D relative to its circular mean, so a declination near +-180 deg does
  not wrap inside the gridder). D stays from true north; ``grid_convergence_deg`` gives
  ``D_grid = D - convergence``.

The dataset has dims ("northing_m", "easting_m") with 1-D UTM coordinates in metres, a
scalar ``crs`` variable carrying pyproj's ``CRS.to_cf()`` attributes, ``grid_mapping =
"crs"`` on every data variable, and an int8 ``mask`` (1 = mapped area).
"""

from __future__ import annotations

import datetime as _dt
import json
import os

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray

from asvsim.data.grids import write_grid
from asvsim.errors import MappingError
from asvsim.geo import GRID_DIMS, UTMProjection, cf_crs_variable, cf_grid_coords
from asvsim.mapping.effects import heading_effects
from asvsim.mapping.grid import (
    auto_resolution_m,
    default_mask_distance_m,
    distance_to_track,
    grid_points,
    make_grid,
    mapped_mask,
    median_line_spacing_m,
    segment_lines,
)

#: Variables a map dataset carries (name: (units, long name)).
MAP_VARIABLES = {
    "F_nT": ("nT", "total magnetic intensity (posterior mean)"),
    "F_std_nT": ("nT", "posterior standard deviation of F and of the anomaly"),
    "anomaly_nT": ("nT", "F minus the reference intensity F_ref_nT"),
    "F_ref_nT": ("nT", "reference (core-field) intensity used for the anomaly"),
    "D_deg": ("degree", "magnetic declination from true north, clockwise positive"),
    "D_std_deg": ("degree", "posterior standard deviation of D"),
    "I_deg": ("degree", "magnetic inclination, positive down"),
    "I_std_deg": ("degree", "posterior standard deviation of I"),
    "distance_to_track_m": ("m", "distance from the cell centre to the nearest track sample"),
    "grid_convergence_deg": (
        "degree",
        "grid convergence: true north to grid north, clockwise positive",
    ),
    "lat_deg": ("degrees_north", "latitude of the cell centre"),
    "lon_deg": ("degrees_east", "longitude of the cell centre"),
}
#: The GP thins samples in cells of at least this fraction of the grid resolution.
MIN_THIN_CELL_RESOLUTION = 0.5
STANDARD_NAMES = {"lat_deg": "latitude", "lon_deg": "longitude"}


def _gridder(method: str, params: dict | None):
    from asvsim.mapping import GRIDDERS

    if method not in GRIDDERS:
        raise MappingError(f"unknown gridding method {method!r}; choose one of {', '.join(GRIDDERS)}")
    return GRIDDERS[method](**(params or {}))


def _plane_fit(xy: NDArray, v: NDArray) -> tuple[NDArray, float]:
    A = np.column_stack([np.ones(len(v)), xy - xy.mean(0)])
    coef, *_ = np.linalg.lstsq(A, v, rcond=None)
    resid = v - A @ coef
    return np.concatenate([coef, xy.mean(0)]), float(np.sqrt(np.mean(resid**2)))


def _grid_one(gridder, xy: NDArray, v: NDArray, q: NDArray, effects=None) -> tuple[NDArray, NDArray]:
    if effects is None:
        gridder.fit(xy, v)
    else:
        gridder.fit(xy, v, effects=effects)
    m, s = gridder.predict(q, return_std=True)
    return m, s


def build_map(
    easting_m: ArrayLike,
    northing_m: ArrayLike,
    F_nT: ArrayLike,
    D_deg: ArrayLike,
    I_deg: ArrayLike,
    *,
    utm: UTMProjection,
    F_ref_nT: ArrayLike | None = None,
    resolution_m: float | None = None,
    margin_m: float | None = None,
    mask_distance_m: float | None = None,
    method: str = "gp",
    gridder_params: dict | None = None,
    segments: ArrayLike | None = None,
    group: ArrayLike | None = None,
    heading_deg: ArrayLike | None = None,
    return_gridders: bool = False,
) -> xr.Dataset | tuple[xr.Dataset, dict]:
    """Grid F (as an anomaly), D and I from samples into a CF map dataset.

    Parameters
    ----------
    easting_m, northing_m : array_like (n,)
        Sample positions in the UTM zone ``utm`` (metres), in survey (time) order.
    F_nT, D_deg, I_deg : array_like (n,)
        Calibrated total intensity (nT), declination from true north and inclination
        (degrees). Must be finite (drop NaN rows first).
    utm : UTMProjection
        The zone of the positions (recorded as the CRS).
    F_ref_nT : array_like (n,) or None
        Per-sample reference intensity; None uses the median of F as one constant.
    resolution_m : float or None
        Cell size; None picks a nice value giving about 200 cells along the longer side.
    margin_m : float or None
        Border around the samples; None uses the mask distance.
    mask_distance_m : float or None
        Mapped-area radius around the track; None is 0.5 x the median line spacing (see
        :mod:`asvsim.mapping.grid`).
    method : str
        Key of ``asvsim.mapping.GRIDDERS``.
    gridder_params : dict or None
        Keyword arguments of the gridder.
    segments : array_like (n,) of int or None
        Survey-line segment of each sample (``segment_lines``); None segments by course.
    group : array_like (n,) or None
        Source file of each sample: line spacing is measured between lines of one file,
        and each file is one calibration in the heading-error model.
    heading_deg : array_like (n,) or None
        Heading of the craft per sample (degrees). With the GP, each file's calibration
        heading error (a constant and the first two heading harmonics, see
        :mod:`asvsim.mapping.effects`) is modelled as correlated sample error with learned
        variances, for F, D and I. None (or another method) models independent noise only.
    return_gridders : bool
        Also return the fitted gridders ``{"anomaly": ..., "D": ..., "I": ...}``.

    Returns
    -------
    xarray.Dataset
        The map (see the module docstring); and the gridders when asked.
    """
    e = np.asarray(easting_m, float)
    n = np.asarray(northing_m, float)
    F = np.asarray(F_nT, float)
    D = np.asarray(D_deg, float)
    Inc = np.asarray(I_deg, float)
    if not (e.shape == n.shape == F.shape == D.shape == Inc.shape) or e.ndim != 1:
        raise MappingError("easting_m, northing_m, F_nT, D_deg and I_deg must be 1-D of one length")
    for name, a in (("easting_m", e), ("northing_m", n), ("F_nT", F), ("D_deg", D), ("I_deg", Inc)):
        if not np.all(np.isfinite(a)):
            raise MappingError(
                f"{name} has {int((~np.isfinite(a)).sum())} non-finite value(s); drop those rows"
            )
    xy = np.column_stack([e, n])
    seg = segment_lines(xy) if segments is None else np.asarray(segments, int)
    spacing = median_line_spacing_m(xy, seg, group) if len(xy) > 1 else None
    extent = float(np.hypot(np.ptp(e), np.ptp(n)))
    res = auto_resolution_m(e, n) if resolution_m is None else float(resolution_m)
    if mask_distance_m is None:
        mask_d = default_mask_distance_m(spacing, extent, res)
    else:
        mask_d = float(mask_distance_m)
        if not (np.isfinite(mask_d) and mask_d > 0):
            raise MappingError(f"mask_distance_m must be > 0, got {mask_distance_m}")
    ge, gn = make_grid(e, n, res, mask_d if margin_m is None else float(margin_m))
    q = grid_points(ge, gn)
    shape = (gn.size, ge.size)

    if F_ref_nT is None:
        ref_const = float(np.median(F))
        ref = np.full_like(F, ref_const)
        ref_grid = np.full(q.shape[0], ref_const)
        ref_note = f"constant median of F_nT = {ref_const:.3f} nT (no F_ref_nT column)"
        ref_rms = 0.0
    else:
        ref = np.asarray(F_ref_nT, float)
        if ref.shape != F.shape or not np.all(np.isfinite(ref)):
            raise MappingError("F_ref_nT must be finite with one value per sample")
        coef, ref_rms = _plane_fit(xy, ref)
        ref_grid = coef[0] + (q - coef[3:]) @ coef[1:3]
        ref_note = "per-sample F_ref_nT column, least-squares plane on the grid"

    params = dict(gridder_params or {})
    if method == "gp":
        params.setdefault("min_thin_cell_m", MIN_THIN_CELL_RESOLUTION * res)
    gridders = {k: _gridder(method, params) for k in ("anomaly", "D", "I")}
    effects = None
    if method == "gp" and heading_deg is not None:
        hd = np.asarray(heading_deg, float)
        if hd.shape != F.shape:
            raise MappingError("heading_deg must have one value per sample")
        effects = heading_effects(hd, np.zeros(F.size) if group is None else np.asarray(group))
    a_m, a_s = _grid_one(gridders["anomaly"], xy, F - ref, q, effects)
    d0 = float(np.rad2deg(np.angle(np.exp(1j * np.deg2rad(D)).mean())))
    d_rel = (D - d0 + 180.0) % 360.0 - 180.0
    d_m, d_s = _grid_one(gridders["D"], xy, d_rel, q, effects)
    d_m = (d_m + d0 + 180.0) % 360.0 - 180.0
    i_m, i_s = _grid_one(gridders["I"], xy, Inc, q, effects)

    dist = distance_to_track(q, xy)
    lat, lon = utm.inverse(q[:, 0], q[:, 1])
    conv = np.asarray(utm.convergence_deg(lat, lon), float)
    centre = np.array([0.5 * (e.min() + e.max()), 0.5 * (n.min() + n.max())])
    clat, clon = utm.inverse(centre[0], centre[1])
    conv_c = float(np.asarray(utm.convergence_deg(clat, clon)).ravel()[0])

    fields = {
        "F_nT": a_m + ref_grid,
        "F_std_nT": a_s,
        "anomaly_nT": a_m,
        "F_ref_nT": ref_grid,
        "D_deg": d_m,
        "D_std_deg": d_s,
        "I_deg": i_m,
        "I_std_deg": i_s,
        "distance_to_track_m": dist,
        "grid_convergence_deg": conv,
        "lat_deg": lat,
        "lon_deg": lon,
    }
    dims = GRID_DIMS
    data_vars = {}
    for k, v in fields.items():
        units, long_name = MAP_VARIABLES[k]
        attrs = {"units": units, "long_name": long_name, "grid_mapping": "crs"}
        if k in STANDARD_NAMES:
            attrs["standard_name"] = STANDARD_NAMES[k]
        data_vars[k] = (dims, np.asarray(v, float).reshape(shape), attrs)
    data_vars["mask"] = (
        dims,
        mapped_mask(dist, mask_d).reshape(shape),
        {
            "long_name": f"mapped area: 1 within {mask_d:.3f} m of the track",
            "flag_values": np.array([0, 1], np.int8),
            "flag_meanings": "outside mapped",
            "grid_mapping": "crs",
            "units": "1",
        },
    )
    data_vars["crs"] = cf_crs_variable(utm)
    coords = cf_grid_coords(ge, gn)
    attrs = {
        "Conventions": "CF-1.8",
        "title": "asvsim magnetic map",
        "source": "asvsim map",
        "history": f"{_dt.datetime.now(_dt.UTC).isoformat(timespec='seconds')} asvsim map",
        "method": method,
        "utm_zone": int(utm.zone),
        "utm_hemisphere": "north" if utm.north else "south",
        "epsg": int(utm.crs.to_epsg() or 0),
        "convergence_deg": conv_c,
        "convergence_note": "D is from true north; D_grid = D - grid_convergence_deg",
        "resolution_m": res,
        "mask_distance_m": mask_d,
        "line_spacing_m": float(spacing) if spacing else float("nan"),
        "n_samples": int(len(F)),
        "anomaly_reference": ref_note,
        "F_ref_plane_rms_nT": ref_rms,
        "D_mean_deg": d0,
        "gridders": json.dumps({k: g.to_dict() for k, g in gridders.items()}, default=float),
    }
    ds = xr.Dataset(data_vars, coords=coords, attrs=attrs)
    return (ds, gridders) if return_gridders else ds


def write_map(ds: xr.Dataset, path: str | os.PathLike) -> None:
    """Write a map dataset as netCDF3 (scipy engine), atomically."""
    write_grid(ds, path)
