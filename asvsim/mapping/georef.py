"""Georeferencing of calibrated samples: F, D, I from NED vectors and positions to UTM.

Conventions (docs/architecture.md): NED field vectors in nT; D = atan2(Y, X) from **true** north,
clockwise positive; I = atan2(Z, H), positive down; F = |B|. Positions go to WGS84 / UTM
(pyproj) in the zone of the survey centre unless the caller fixes one.

Grid convergence gamma is the angle from true north to grid north, clockwise positive
(pyproj's ``meridian_convergence``; about ``(lon - lon0) * sin(lat)``: negative west of the
central meridian in the northern hemisphere). Maps keep D from true north; a user who needs
the declination relative to grid north computes ``D_grid = D - gamma``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.errors import MappingError
from asvsim.frames import field_elements
from asvsim.geo import UTMProjection, utm_zone

#: How far (degrees of longitude) a position may lie outside its zone's 6-degree band before
#: the mapping refuses it (the transverse Mercator distortion grows fast beyond that).
MAX_OUTSIDE_ZONE_DEG = 3.0
#: Half width of a UTM zone in degrees of longitude.
ZONE_HALF_WIDTH_DEG = 3.0
#: UTM is defined between these latitudes (polar areas use UPS).
UTM_LAT_RANGE_DEG = (-80.0, 84.0)


def fdi_from_ned(b_ned_nT: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
    """Total intensity, declination and inclination of NED field vectors.

    Parameters
    ----------
    b_ned_nT : array_like, shape (..., 3)
        Field vectors (north, east, down) in nT.

    Returns
    -------
    F_nT, D_deg, I_deg : ndarray, shape (...)
        F in nT; D from true north, clockwise positive, degrees in (-180, 180];
        I positive down, degrees in [-90, 90].
    """
    el = field_elements(b_ned_nT)
    return el["F"], np.rad2deg(el["D"]), np.rad2deg(el["I"])


def central_meridian_deg(zone: int) -> float:
    """Central meridian of a UTM zone in degrees east."""
    return 6.0 * int(zone) - 183.0


def _as_projection(utm: UTMProjection | int | tuple[int, bool] | None, lat, lon) -> UTMProjection:
    if utm is None:
        return UTMProjection.for_points(lat, lon)
    if isinstance(utm, UTMProjection):
        return utm
    if isinstance(utm, tuple):
        return UTMProjection(int(utm[0]), bool(utm[1]))
    if isinstance(utm, (int, np.integer)):
        _z, north = utm_zone(0.5 * (lat.min() + lat.max()), 0.5 * (lon.min() + lon.max()))
        return UTMProjection(int(utm), north)
    raise MappingError(f"utm must be a UTMProjection, a zone number or (zone, north), got {utm!r}")


def georeference(
    lat_deg: ArrayLike,
    lon_deg: ArrayLike,
    utm: UTMProjection | int | tuple[int, bool] | None = None,
) -> tuple[NDArray, NDArray, UTMProjection]:
    """WGS84 positions to UTM easting/northing in one zone.

    Parameters
    ----------
    lat_deg, lon_deg : array_like, shape (n,)
        WGS84 latitude and longitude in degrees.
    utm : UTMProjection, int, (int, bool) or None
        The zone to use. None picks the zone of the centre of the positions' bounding box
        (``UTMProjection.for_points``); an int fixes the zone number (hemisphere from the
        centre); a tuple gives (zone, north).

    Returns
    -------
    easting_m, northing_m : ndarray, shape (n,)
        UTM coordinates in metres (ENU axes, grid north).
    utm : UTMProjection
        The projection used.

    Raises
    ------
    MappingError
        Empty, non-finite or out-of-range positions; latitudes outside the UTM range; a
        position more than ``MAX_OUTSIDE_ZONE_DEG`` degrees of longitude outside the zone.

    Notes
    -----
    A survey that straddles a zone boundary is mapped entirely in the zone of its centre
    (one continuous grid); points up to ``MAX_OUTSIDE_ZONE_DEG`` beyond the zone's band are
    accepted, farther ones are refused.
    """
    lat = np.atleast_1d(np.asarray(lat_deg, float))
    lon = np.atleast_1d(np.asarray(lon_deg, float))
    if lat.shape != lon.shape or lat.ndim != 1:
        raise MappingError(f"lat_deg and lon_deg must be 1-D of one length, got {lat.shape}, {lon.shape}")
    if lat.size == 0:
        raise MappingError("no positions to georeference")
    bad = ~(np.isfinite(lat) & np.isfinite(lon))
    if bad.any():
        raise MappingError(f"position {int(np.flatnonzero(bad)[0])} is not finite")
    lo, hi = UTM_LAT_RANGE_DEG
    if lat.min() < lo or lat.max() > hi:
        raise MappingError(f"lat_deg {lat.min():.6g}..{lat.max():.6g} is outside the UTM range {lo}..{hi}")
    if np.abs(lon).max() > 360.0:
        raise MappingError(f"lon_deg {np.abs(lon).max():.6g} is outside -360..360")
    lon = (lon + 180.0) % 360.0 - 180.0
    proj = _as_projection(utm, lat, lon)
    dlon = (lon - central_meridian_deg(proj.zone) + 180.0) % 360.0 - 180.0
    limit = ZONE_HALF_WIDTH_DEG + MAX_OUTSIDE_ZONE_DEG
    if np.abs(dlon).max() > limit:
        j = int(np.argmax(np.abs(dlon)))
        raise MappingError(
            f"position {j} (lon_deg {lon[j]:.6f}) is {abs(dlon[j]) - ZONE_HALF_WIDTH_DEG:.2f} deg "
            f"outside UTM zone {proj.zone}; at most {MAX_OUTSIDE_ZONE_DEG} deg is allowed"
        )
    e, n = proj.forward(lat, lon)
    return e, n, proj


def grid_convergence_deg(utm: UTMProjection, lat_deg: ArrayLike, lon_deg: ArrayLike) -> NDArray:
    """Grid convergence (true north to grid north, clockwise positive) in degrees.

    ``D_grid_deg = D_deg - grid_convergence_deg`` gives the declination from grid north.
    """
    return np.asarray(utm.convergence_deg(lat_deg, lon_deg), float)
