"""Waypoint plan files (missions/): CSV of lat/lon or local north/east, GeoJSON, or a ground
station's mission (QGroundControl ``.plan``, ``QGC WPL 110``).

CSV: a header row with either ``lat_deg, lon_deg`` (WGS84) or ``north_m, east_m`` (local
frame of the scenario's [location]). GeoJSON: a LineString, MultiPoint, or a
FeatureCollection of Points / one LineString, coordinates [lon, lat] as GeoJSON requires.
``.plan`` and WPL files (``.waypoints``, ``.wpl`` or any file starting ``QGC WPL``) are read by
:mod:`asvsim.guidance.qgc`, which also gives their commanded speed (:func:`read_plan_file`).
A geographic plan must lie within :data:`MAX_PLAN_DISTANCE_M` of the scenario's [location].

:func:`scenario_mission` is the way back: a scenario's waypoints, speed, start and acceptance
radius as a geographic :class:`~asvsim.guidance.qgc.WaypointMission` to write for a real boat.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from asvsim.data import read_table
from asvsim.errors import LogFormatError, ScenarioError
from asvsim.geo import LocalFrame
from asvsim.guidance.qgc import WaypointMission, is_wpl, read_mission

#: Farthest a geographic plan's waypoint may lie from the scenario's [location] origin. The
#: local frame is a tangent plane that departs from the ellipsoid by d^2 / 2R (about 200 m at
#: 50 km) and the simulated world (sources, random field) is laid out around the origin: a plan
#: farther away is a plan for another site (set [location] near it).
MAX_PLAN_DISTANCE_M = 50_000.0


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
        Missing file, unknown columns, fewer than two waypoints, non-finite values, a plan
        farther than :data:`MAX_PLAN_DISTANCE_M` from the frame's origin.
    """
    return read_plan_file(path, frame)[0]


def _check_near(path: Path, lat: np.ndarray, lon: np.ndarray, frame: LocalFrame) -> None:
    north, east = frame.to_ned(lat, lon)
    d = np.hypot(north, east)
    if d.size and float(d.max()) > MAX_PLAN_DISTANCE_M:
        k = int(np.argmax(d))
        raise ScenarioError(
            f"{path}: waypoint {k + 1} ({float(lat[k]):.6f}, {float(lon[k]):.6f}) is "
            f"{float(d[k]) / 1e3:.0f} km "
            f"from [location] ({frame.lat0_deg:g}, {frame.lon0_deg:g}); set [location] lat_deg/lon_deg near "
            f"the plan (within {MAX_PLAN_DISTANCE_M / 1e3:g} km)"
        )


def read_plan_file(path: str | Path, frame: LocalFrame) -> tuple[np.ndarray, float | None]:
    """Waypoints (K, 2) in local (north, east) metres and the commanded speed in m/s (None when
    the file commands none: CSV and GeoJSON never do) of a plan file of any supported format.

    Raises
    ------
    ScenarioError
        As :func:`load_plan`; :class:`~asvsim.errors.MissionFileError` (a ScenarioError) for a
        malformed .plan/WPL file or a command asvsim cannot fly.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"[mission] plan: file {path} not found")
    speed = None
    if path.suffix.lower() == ".plan" or is_wpl(path):
        mission = read_mission(path)
        _check_near(path, mission.lat_deg, mission.lon_deg, frame)
        north, east = mission.to_ned(frame).T
        speed = mission.speed_mps
    elif path.suffix.lower() in (".geojson", ".json"):
        try:
            lonlat = _geojson_lonlat(json.loads(path.read_text()), path)
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            raise ScenarioError(f"{path}: not a valid GeoJSON plan ({exc})") from None
        _check_near(path, lonlat[:, 1], lonlat[:, 0], frame)
        north, east = frame.to_ned(lonlat[:, 1], lonlat[:, 0])
    else:
        try:
            cols = read_table(path)
        except LogFormatError as exc:
            raise ScenarioError(str(exc)) from None
        if "lat_deg" in cols and "lon_deg" in cols:
            if np.all(np.isfinite(cols["lat_deg"])) and np.all(np.isfinite(cols["lon_deg"])):
                _check_near(path, cols["lat_deg"], cols["lon_deg"], frame)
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
    return wp, speed


def scenario_mission(scenario) -> WaypointMission:
    """A scenario's mission made geographic, to upload to a real boat.

    The waypoints (:meth:`Scenario.waypoints <asvsim.mission.scenario.Scenario.waypoints>`,
    local NED north/east metres) are converted to WGS84 through the scenario's local frame
    (:attr:`~asvsim.mission.scenario.Scenario.frame`, the exact inverse of the tangent-plane
    projection); the speed is the set-point :attr:`~asvsim.mission.scenario.Scenario.speed_mps`,
    the acceptance radius ``[guidance] acceptance_radius_m`` and home the start position
    (``start_m`` when ``[mission] start = "start_m"``, else the first waypoint).
    """
    m = scenario.cfg["mission"]
    wp = scenario.waypoints()
    home = m["start_m"][0] if m["start"] == "start_m" else wp[0]
    return WaypointMission.from_ned(
        wp,
        scenario.frame,
        speed_mps=scenario.speed_mps,
        home_m=home,
        acceptance_radius_m=scenario.cfg["guidance"]["acceptance_radius_m"],
    )
