"""Geodetic positions, local NED offsets and UTM, all through pyproj.

The local frame of a mission is a tangent plane at an origin (lat0, lon0): north_m and
east_m are metres along the local meridian and parallel, computed with pyproj's
topocentric conversion on the WGS84 ellipsoid (exact, not a flat-earth approximation).
UTM appears only at the map boundary, as (easting_m, northing_m).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pyproj import CRS, Transformer

from asvsim.errors import MappingError

WGS84 = CRS.from_epsg(4326)
TANGENT_ITERATIONS = 4


def utm_zone(lat_deg: float, lon_deg: float) -> tuple[int, bool]:
    """UTM zone number and hemisphere for a position (Norway/Svalbard exceptions included).

    Returns
    -------
    (zone, north) : (int, bool)
    """
    lat, lon = float(lat_deg), (float(lon_deg) + 180.0) % 360.0 - 180.0
    zone = int((lon + 180.0) // 6.0) + 1
    if 56.0 <= lat < 64.0 and 3.0 <= lon < 12.0:
        zone = 32
    if 72.0 <= lat < 84.0 and lon >= 0.0:
        for lo, hi, z in ((0, 9, 31), (9, 21, 33), (21, 33, 35), (33, 42, 37)):
            if lo <= lon < hi:
                zone = z
    return min(zone, 60), lat >= 0.0


def utm_crs(zone: int, north: bool = True) -> CRS:
    """The WGS84 / UTM CRS of a zone (EPSG 326zz north, 327zz south)."""
    if not 1 <= int(zone) <= 60:
        raise MappingError(f"UTM zone {zone} is outside 1..60")
    return CRS.from_epsg((32600 if north else 32700) + int(zone))


@lru_cache(maxsize=64)
def _transformer(src: str, dst: str) -> Transformer:
    return Transformer.from_crs(CRS.from_user_input(src), CRS.from_user_input(dst), always_xy=True)


@dataclass(frozen=True)
class UTMProjection:
    """Geodetic <-> UTM for one zone, with grid convergence.

    Attributes
    ----------
    zone : int
        UTM zone number 1..60.
    north : bool
        Northern hemisphere.
    """

    zone: int
    north: bool = True

    @classmethod
    def for_points(cls, lat_deg: ArrayLike, lon_deg: ArrayLike) -> UTMProjection:
        """Zone chosen from the centre of the points' bounding box."""
        lat, lon = np.asarray(lat_deg, float), np.asarray(lon_deg, float)
        if lat.size == 0 or not np.all(np.isfinite(lat)) or not np.all(np.isfinite(lon)):
            raise MappingError("positions for the UTM zone must be finite and non-empty")
        zone, north = utm_zone(0.5 * (lat.min() + lat.max()), 0.5 * (lon.min() + lon.max()))
        return cls(zone, north)

    @property
    def crs(self) -> CRS:
        """The pyproj CRS of this zone."""
        return utm_crs(self.zone, self.north)

    def forward(self, lat_deg: ArrayLike, lon_deg: ArrayLike) -> tuple[NDArray, NDArray]:
        """(easting_m, northing_m) of WGS84 positions."""
        t = _transformer("EPSG:4326", self.crs.to_string())
        e, n = t.transform(np.asarray(lon_deg, float), np.asarray(lat_deg, float))
        return np.asarray(e, float), np.asarray(n, float)

    def inverse(self, easting_m: ArrayLike, northing_m: ArrayLike) -> tuple[NDArray, NDArray]:
        """(lat_deg, lon_deg) of UTM coordinates."""
        t = _transformer(self.crs.to_string(), "EPSG:4326")
        lon, lat = t.transform(np.asarray(easting_m, float), np.asarray(northing_m, float))
        return np.asarray(lat, float), np.asarray(lon, float)

    def convergence_deg(self, lat_deg: ArrayLike, lon_deg: ArrayLike) -> NDArray:
        """Grid convergence in degrees: the angle from true north to grid north, clockwise
        positive (pyproj's meridian convergence). Grid declination = D - convergence."""
        from pyproj import Proj

        f = Proj(self.crs).get_factors(np.asarray(lon_deg, float), np.asarray(lat_deg, float))
        return np.asarray(f.meridian_convergence, float)


@dataclass(frozen=True)
class LocalFrame:
    """Local tangent-plane NED frame at an origin on the WGS84 ellipsoid.

    Attributes
    ----------
    lat0_deg, lon0_deg : float
        Origin latitude and longitude in degrees.
    h0_m : float
        Origin ellipsoidal height in metres.
    """

    lat0_deg: float
    lon0_deg: float
    h0_m: float = 0.0

    def _topo(self) -> str:
        return (
            f"+proj=pipeline +step +proj=cart +ellps=WGS84 +step +proj=topocentric "
            f"+ellps=WGS84 +lat_0={self.lat0_deg!r} +lon_0={self.lon0_deg!r} +h_0={self.h0_m!r}"
        )

    def to_ned(self, lat_deg: ArrayLike, lon_deg: ArrayLike, h_m: ArrayLike = 0.0) -> tuple[NDArray, NDArray]:
        """(north_m, east_m) of geodetic positions relative to the origin."""
        t = _transformer_pipeline(self._topo())
        lat, lon, h = np.broadcast_arrays(
            np.asarray(lat_deg, float), np.asarray(lon_deg, float), np.asarray(h_m, float)
        )
        e, n, _u = t.transform(lon, lat, h)
        return np.asarray(n, float), np.asarray(e, float)

    def to_geodetic(
        self, north_m: ArrayLike, east_m: ArrayLike, h_m: ArrayLike = 0.0
    ) -> tuple[NDArray, NDArray]:
        """(lat_deg, lon_deg) of the points at height ``h_m`` whose local offsets are
        (north_m, east_m): the exact inverse of :meth:`to_ned`.

        The up coordinate of such a point in the tangent plane is solved for by fixed-point
        iteration (the tangent plane departs from the ellipsoid by about d^2 / 2R).
        """
        t = _transformer_pipeline(self._topo())
        n, e, h = np.broadcast_arrays(
            np.asarray(north_m, float), np.asarray(east_m, float), np.asarray(h_m, float)
        )
        up = np.zeros(n.shape)
        for _ in range(TANGENT_ITERATIONS):
            lon, lat, hh = t.transform(e, n, up, direction="INVERSE")
            up = up - (np.asarray(hh) - h)
        return np.asarray(lat, float), np.asarray(lon, float)


@lru_cache(maxsize=64)
def _transformer_pipeline(pipeline: str) -> Transformer:
    return Transformer.from_pipeline(pipeline)


GRID_DIMS = ("northing_m", "easting_m")


def cf_grid_coords(easting_m: ArrayLike, northing_m: ArrayLike) -> dict:
    """CF coordinate variables of a UTM grid (``easting_m``, ``northing_m``) for xarray."""
    return {
        "easting_m": (
            "easting_m",
            np.asarray(easting_m, float),
            {
                "units": "m",
                "standard_name": "projection_x_coordinate",
                "long_name": "UTM easting",
                "axis": "X",
            },
        ),
        "northing_m": (
            "northing_m",
            np.asarray(northing_m, float),
            {
                "units": "m",
                "standard_name": "projection_y_coordinate",
                "long_name": "UTM northing",
                "axis": "Y",
            },
        ),
    }


def cf_crs_variable(utm: UTMProjection) -> tuple:
    """The scalar ``crs`` grid-mapping variable of a UTM grid (pyproj's ``to_cf()``
    attributes, keeping the scalar ones a netCDF3 file can store)."""
    attrs = {k: v for k, v in utm.crs.to_cf().items() if isinstance(v, (str, int, float))}
    return ((), np.int32(0), attrs)
