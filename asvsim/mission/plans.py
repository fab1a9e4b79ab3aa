"""Waypoint plan files (missions/): CSV of lat/lon or local north/east, or GeoJSON.

CSV: a header row with either ``lat_deg, lon_deg`` (WGS84) or ``north_m, east_m`` (local
frame of the scenario's [location]). GeoJSON: a LineString, MultiPoint, or a
FeatureCollection of Points / one LineString, coordinates [lon, lat] as GeoJSON requires.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from asvsim.data import read_table
from asvsim.errors import LogFormatError, ScenarioError
from asvsim.geo import LocalFrame


def _geojson_lonlat(doc: dict, path: Path) -> np.ndarray:
    kind = doc.get("type")
    if kind == "FeatureCollection":
        geoms = [f.get("geometry", {}) for f in doc.get("features", [])]
        if len(geoms) == 1 and geoms[0].get("type") == "LineString":
            return np.asarray(geoms[0]["coordinates"], float)[:, :2]
        if geoms and all(g.get("type") == "Point" for g in geoms):
            return np.asarray([g["coordinates"][:2] for g in geoms], float)
    if kind == "Feature":
        return _geojson_lonlat(doc.get("geometry", {}), path)
    if kind in ("LineString", "MultiPoint"):
        return np.asarray(doc["coordinates"], float)[:, :2]
    raise ScenarioError(f"{path}: GeoJSON must be a LineString, MultiPoint or Points collection")


def load_plan(path: str | Path, frame: LocalFrame) -> np.ndarray:
    """Waypoints (K, 2) in local (north, east) metres from a plan file.

    Raises
    ------
    ScenarioError
        Missing file, unknown columns, fewer than two waypoints, non-finite values.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"[mission] plan: file {path} not found")
    if path.suffix.lower() in (".geojson", ".json"):
        try:
            lonlat = _geojson_lonlat(json.loads(path.read_text()), path)
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            raise ScenarioError(f"{path}: not a valid GeoJSON plan ({exc})") from None
        north, east = frame.to_ned(lonlat[:, 1], lonlat[:, 0])
    else:
        try:
            cols = read_table(path)
        except LogFormatError as exc:
            raise ScenarioError(str(exc)) from None
        if "lat_deg" in cols and "lon_deg" in cols:
            north, east = frame.to_ned(cols["lat_deg"], cols["lon_deg"])
        elif "north_m" in cols and "east_m" in cols:
            north, east = cols["north_m"], cols["east_m"]
        else:
            raise ScenarioError(f"{path}: a plan needs columns lat_deg,lon_deg or north_m,east_m")
    wp = np.column_stack([north, east]).astype(float)
    if len(wp) < 2:
        raise ScenarioError(f"{path}: a plan needs at least two waypoints")
    if not np.all(np.isfinite(wp)):
        raise ScenarioError(
            f"{path}: waypoint {int(np.flatnonzero(~np.isfinite(wp).all(1))[0]) + 1} is not finite"
        )
    return wp
