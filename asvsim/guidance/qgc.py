"""Ground-station mission files: QGroundControl ``.plan`` (JSON) and ``QGC WPL 110`` (text).

A :class:`WaypointMission` is a geographic waypoint list (WGS84 latitude and longitude in
degrees, flown in order) with the commanded speed, the home position and the acceptance
radius. :func:`read_mission` reads either format, :func:`write_plan` and :func:`write_wpl`
write them, so a pattern tuned in asvsim can be uploaded to a real boat (ArduPilot Rover,
PX4) through QGroundControl or Mission Planner.

What is read
------------
* ``.plan`` (QGroundControl's plan format: ``{"fileType": "Plan", "mission": {"items": [...],
  "plannedHomePosition": [lat, lon, alt]}, ...}``): each ``SimpleItem`` by its MAVLink command
  and ``params`` (param1..param7; param5/6 are latitude/longitude). A ``ComplexItem`` of
  ``complexItemType = "survey"`` becomes asvsim's own :func:`~asvsim.guidance.patterns.lawnmower`
  over its ``polygon`` (``[[lat, lon], ...]``) with the transect spacing
  ``TransectStyleComplexItem.CameraCalc.AdjustedFootprintSide`` (format v3: ``grid.spacing``)
  and the transect heading ``angle`` (format v3: ``grid.angle``), clockwise from true north as
  QGroundControl's Survey "Angle" (0 = north-south transects). The pattern is laid out in the
  tangent plane at the polygon's first vertex, as QGroundControl does. With
  ``survey="items"``, or when the polygon or spacing is missing, the survey's pre-computed
  ``TransectStyleComplexItem.Items`` are flown instead (so are those of other transect-style
  items such as a corridor scan). Other complex items are refused.
* ``QGC WPL 110`` (and 120, the same layout): first line ``QGC WPL 110``, then one item per line,
  tab-separated (runs of spaces are accepted): ``INDEX CURRENT_WP COORD_FRAME COMMAND PARAM1
  PARAM2 PARAM3 PARAM4 LAT LON ALT AUTOCONTINUE``; the row with index 0 is the home position.

Commands (MAVLink ``MAV_CMD``), the same rules for both formats:

* ``NAV_WAYPOINT`` (16) and ``NAV_SPLINE_WAYPOINT`` (82): a waypoint at param5/param6;
  param2 is the acceptance radius.
* ``NAV_LOITER_UNLIM`` / ``_TURNS`` / ``_TIME`` / ``_TO_ALT`` (17, 18, 19, 31): a waypoint at
  their position; the loiter itself is not simulated (a warning says so).
* ``NAV_RETURN_TO_LAUNCH`` (20): a waypoint at the home position.
* ``DO_CHANGE_SPEED`` (178): param2 is the speed in m/s (-1 or 0: no change). asvsim flies one
  speed: the first commanded one; later different speeds are ignored with a warning.
* Commands that do not move the craft (camera, gimbal, servo and relay commands, delays,
  ROI, ``NAV_TAKEOFF`` 22, whose climb a boat does not do): skipped with one
  :class:`~asvsim.errors.MissionFileWarning` that counts them.
* ``DO_JUMP`` (177): unrolled. param1 names the target (a .plan item's ``doJumpId``, a WPL
  INDEX), param2 is the number of jumps (MAVLink: "repeat this action only the specified number
  of times", so the section is flown param2 + 1 times); a jump forever (-1), to a missing item,
  or inside a complex item is refused.
* Any other command (``NAV_LAND`` 21, unknown numbers) and positions in a local frame:
  refused with one :class:`~asvsim.errors.MissionFileError` line naming the file, the item and
  the command.

``cruiseSpeed``/``hoverSpeed`` of a .plan are the ground station's estimate settings, not a
command, and are not read as the speed; altitudes are ignored (a surface craft).
"""

from __future__ import annotations

import json
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.data.table import COLUMN_RANGES, read_text
from asvsim.errors import MissionFileError, MissionFileWarning, ScenarioError, caller_stacklevel
from asvsim.geo import LocalFrame
from asvsim.guidance.patterns import lawnmower
from asvsim.io import atomic_open

# MAVLink common.xml enum values (mavlink.io/en/messages/common.html; pymavlink's dialect agrees)
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_UNLIM = 17
MAV_CMD_NAV_LOITER_TURNS = 18
MAV_CMD_NAV_LOITER_TIME = 19
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_NAV_LOITER_TO_ALT = 31
MAV_CMD_NAV_SPLINE_WAYPOINT = 82
MAV_CMD_DO_JUMP = 177
MAV_CMD_DO_CHANGE_SPEED = 178
#: Commands flown as a waypoint at their position (param5 latitude, param6 longitude).
WAYPOINT_COMMANDS = (MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_SPLINE_WAYPOINT)
LOITER_COMMANDS = (
    MAV_CMD_NAV_LOITER_UNLIM,
    MAV_CMD_NAV_LOITER_TURNS,
    MAV_CMD_NAV_LOITER_TIME,
    MAV_CMD_NAV_LOITER_TO_ALT,
)
#: Commands that do not move a surface craft, skipped with a warning: NAV_TAKEOFF 22, NAV_DELAY 93,
#: CONDITION_DELAY/DISTANCE/YAW 112/114/115, DO_SET_RELAY/REPEAT_RELAY/SET_SERVO/REPEAT_SERVO
#: 181-184, DO_SET_ROI_LOCATION/ROI_NONE 195/197, DO_CONTROL_VIDEO/SET_ROI/DIGICAM_CONFIGURE/
#: DIGICAM_CONTROL 200-203, DO_MOUNT_CONTROL 205, DO_SET_CAM_TRIGG_DIST 206,
#: DO_SET_CAM_TRIGG_INTERVAL 214, SET_CAMERA_MODE/ZOOM/FOCUS 530-532,
#: DO_GIMBAL_MANAGER_PITCHYAW 1000, IMAGE_START/STOP_CAPTURE 2000/2001, VIDEO_START/STOP 2500/2501.
PASSIVE_COMMANDS = (
    MAV_CMD_NAV_TAKEOFF, 93, 112, 114, 115, 181, 182, 183, 184, 195, 197, 200, 201, 202, 203, 205,
    206, 214, 530, 531, 532, 1000, 2000, 2001, 2500, 2501,
)  # fmt: skip
#: MAV_FRAME values whose param5/6 are WGS84 latitude/longitude: GLOBAL 0, GLOBAL_RELATIVE_ALT 3,
#: GLOBAL_INT 5, GLOBAL_RELATIVE_ALT_INT 6, GLOBAL_TERRAIN_ALT 10, GLOBAL_TERRAIN_ALT_INT 11.
GLOBAL_FRAMES = (0, 3, 5, 6, 10, 11)
MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2  # "not a coordinate frame": the frame of commands without a position
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
#: DO_CHANGE_SPEED param1 "speed type": 1 = ground speed.
SPEED_TYPE_GROUND = 1
#: MAV_AUTOPILOT_ARDUPILOTMEGA and MAV_TYPE_SURFACE_BOAT, written into .plan files.
FIRMWARE_ARDUPILOT = 3
VEHICLE_SURFACE_BOAT = 11
#: QGroundControl's file versions written (plan file 1, mission object 2, geofence and rally 2),
#: from docs.qgroundcontrol.com, "Plan File Format".
PLAN_FILE_VERSION = 1
PLAN_MISSION_VERSION = 2
PLAN_FENCE_RALLY_VERSION = 2
#: QGC WPL header versions read (120 has the layout of 110); 110 is written.
WPL_VERSIONS = ("110", "120")
WPL_FIELDS = (
    "INDEX", "CURRENT_WP", "COORD_FRAME", "COMMAND", "PARAM1", "PARAM2", "PARAM3", "PARAM4",
    "LAT", "LON", "ALT", "AUTOCONTINUE",
)  # fmt: skip
WPL_INTEGER_FIELDS = ("INDEX", "CURRENT_WP", "COORD_FRAME", "COMMAND", "AUTOCONTINUE")
SURVEY_SOURCES = ("pattern", "items")
#: Most waypoints a mission may unroll to (DO_JUMP loops): an autopilot's mission storage holds
#: thousands of items, not a hundred thousand, so more is a runaway loop.
MAX_WAYPOINTS = 100_000
#: Narrowest survey transect spacing read: the lower bound of a scenario's [mission]
#: line_spacing_m (asvsim/mission/schema.py); QGroundControl also refuses tiny spacings.
MIN_SPACING_M = 0.5


@dataclass(frozen=True)
class WaypointMission:
    """A geographic waypoint mission.

    Attributes
    ----------
    lat_deg, lon_deg : ndarray (K,)
        WGS84 latitude and longitude of the waypoints in flight order, degrees.
    speed_mps : float or None
        Commanded speed over ground (DO_CHANGE_SPEED), m/s; None when the file commands none.
    home_deg : tuple (lat_deg, lon_deg) or None
        Home (launch) position.
    acceptance_radius_m : float or None
        Waypoint acceptance radius (NAV_WAYPOINT param2) of the first waypoint that gives one.
    """

    lat_deg: NDArray
    lon_deg: NDArray
    speed_mps: float | None = None
    home_deg: tuple[float, float] | None = None
    acceptance_radius_m: float | None = None
    notes: tuple[str, ...] = field(default=(), compare=False)

    def to_ned(self, frame: LocalFrame) -> NDArray:
        """Waypoints (K, 2) as (north_m, east_m) in ``frame`` (NED tangent plane)."""
        n, e = frame.to_ned(self.lat_deg, self.lon_deg)
        return np.column_stack([n, e])

    @classmethod
    def from_ned(
        cls,
        waypoints_m: ArrayLike,
        frame: LocalFrame,
        speed_mps: float | None = None,
        home_m: ArrayLike | None = None,
        acceptance_radius_m: float | None = None,
    ) -> WaypointMission:
        """The mission of local (north_m, east_m) waypoints of ``frame``, made geographic."""
        wp = np.asarray(waypoints_m, float).reshape(-1, 2)
        lat, lon = frame.to_geodetic(wp[:, 0], wp[:, 1])
        home = None
        if home_m is not None:
            h = np.asarray(home_m, float).ravel()
            hl, ho = frame.to_geodetic(h[0], h[1])
            home = (float(hl), float(ho))
        return cls(np.atleast_1d(lat), np.atleast_1d(lon), speed_mps, home, acceptance_radius_m)


# -- reading ------------------------------------------------------------------------------------------
class _Builder:
    """Collects waypoints, speed and notes while a file's items are read in order."""

    def __init__(self, path: Path, home: tuple[float, float] | None) -> None:
        self.path, self.home = path, home
        self.lat: list[float] = []
        self.lon: list[float] = []
        self.speed: float | None = None
        self.accept: float | None = None
        self.skipped: dict[int, int] = {}
        self.ignored_speeds: list[str] = []
        self.loiters = 0
        self.ops: list[tuple] = []  # (kind, jump id, where, payload), run in order by run()

    def fail(self, where: str, message: str) -> MissionFileError:
        return MissionFileError(f"{self.path}: {where}: {message}")

    def position(self, where: str, lat: object, lon: object) -> tuple[float, float]:
        try:
            la, lo = float(lat), float(lon)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise self.fail(where, f"latitude/longitude {lat!r}, {lon!r} are not numbers") from None
        (la_lo, la_hi), (lo_lo, lo_hi) = COLUMN_RANGES["lat_deg"], COLUMN_RANGES["lon_deg"]
        if not (math.isfinite(la) and math.isfinite(lo) and la_lo <= la <= la_hi and lo_lo <= lo <= lo_hi):
            raise self.fail(where, f"position {la:g}, {lo:g} is not a latitude/longitude in degrees")
        if la == 0.0 and lo == 0.0:
            raise self.fail(
                where, "position 0, 0 (no position given); asvsim needs every waypoint's position"
            )
        return la, lo

    def add(self, jump_id: object, where: str, command: object, frame: object, params: list) -> None:
        """Queue one mission item; ``jump_id`` is what a DO_JUMP names it by (None: not a target)."""
        self.ops.append(("item", jump_id, where, (command, frame, params)))

    def add_points(self, where: str, lat: list[float], lon: list[float]) -> None:
        """Queue waypoints made here (a survey's pattern)."""
        self.ops.append(("points", None, where, (lat, lon)))

    def run(self) -> None:
        """Fly the queued items in order, unrolling DO_JUMP (param1 the target, param2 the
        number of jumps: the section is flown param2 + 1 times)."""
        ids = {op[1]: k for k, op in enumerate(self.ops) if op[1] is not None}
        jumps: dict[int, int] = {}
        pc = 0
        while pc < len(self.ops):
            kind, _, where, payload = self.ops[pc]
            if len(self.lat) > MAX_WAYPOINTS:
                raise self.fail(where, f"more than {MAX_WAYPOINTS} waypoints after unrolling DO_JUMP")
            if kind == "points":
                if len(self.lat) + len(payload[0]) > MAX_WAYPOINTS:
                    raise self.fail(where, f"more than {MAX_WAYPOINTS} waypoints")
                self.lat.extend(payload[0])
                self.lon.extend(payload[1])
                pc += 1
                continue
            cmd, frame, params = payload
            if isinstance(cmd, (int, float)) and not isinstance(cmd, bool) and cmd == MAV_CMD_DO_JUMP:
                target, repeat = (list(params) + [None, None])[:2]
                t, r = _finite(target), _finite(repeat)
                if t is None or t not in ids:
                    raise self.fail(where, f"DO_JUMP (177) to item {target!r}, which is not in the mission")
                if r is None or r < 0 or r != int(r):
                    raise self.fail(
                        where, f"DO_JUMP (177) repeat {repeat!r}: asvsim unrolls a count >= 0, not forever"
                    )
                if jumps.get(pc, 0) < r:
                    jumps[pc] = jumps.get(pc, 0) + 1
                    pc = ids[t]
                else:
                    pc += 1
                continue
            self.item(where, cmd, frame, params)
            pc += 1

    def item(self, where: str, command: object, frame: object, params: list) -> None:
        """One MAVLink mission item (params: param1..param7)."""
        if (
            isinstance(command, bool)
            or not isinstance(command, (int, float))
            or not math.isfinite(command)
            or command != int(command)
        ):
            raise self.fail(where, f"command {command!r} is not a MAVLink command number")
        cmd = int(command)
        p = [(float("nan") if v is None else v) for v in params] + [float("nan")] * (7 - len(params))
        if cmd in WAYPOINT_COMMANDS or cmd in LOITER_COMMANDS:
            if frame not in GLOBAL_FRAMES:
                raise self.fail(
                    where,
                    f"command {cmd} in MAV_FRAME {frame!r}; only global frames "
                    f"({', '.join(map(str, GLOBAL_FRAMES))}) give a latitude/longitude",
                )
            la, lo = self.position(where, p[4], p[5])
            self.lat.append(la)
            self.lon.append(lo)
            if cmd in WAYPOINT_COMMANDS and self.accept is None:
                r = _finite(p[1])
                if r is not None and r > 0:
                    self.accept = r
            self.loiters += cmd in LOITER_COMMANDS
        elif cmd == MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if self.home is None:
                raise self.fail(where, "RETURN_TO_LAUNCH (20) but the file gives no home position")
            self.lat.append(self.home[0])
            self.lon.append(self.home[1])
        elif cmd == MAV_CMD_DO_CHANGE_SPEED:
            v = _finite(p[1])
            if v is None or v <= 0:
                return  # -1 (and 0, -2) mean "no change" / "default"
            if self.speed is None:
                self.speed = v
            elif v != self.speed:
                self.ignored_speeds.append(f"{where} ({v:g} m/s)")
        elif cmd in PASSIVE_COMMANDS:
            self.skipped[cmd] = self.skipped.get(cmd, 0) + 1
        else:
            name = {MAV_CMD_DO_JUMP: " (DO_JUMP)", MAV_CMD_NAV_LAND: " (NAV_LAND)"}.get(cmd, "")
            raise self.fail(
                where,
                f"command {cmd}{name} is not supported; asvsim flies waypoints (16, 82), loiters (17, 18, "
                "19, 31, as waypoints), RETURN_TO_LAUNCH (20), DO_JUMP (177) and DO_CHANGE_SPEED (178): "
                "remove the item",
            )

    def mission(self) -> WaypointMission:
        notes = []
        if self.skipped:
            notes.append(
                "skipped commands that do not move the craft: "
                + ", ".join(f"{c} x{n}" for c, n in sorted(self.skipped.items()))
            )
        if self.loiters:
            notes.append(f"{self.loiters} loiter item(s) flown as plain waypoints")
        if self.ignored_speeds:
            notes.append(
                f"asvsim flies one speed ({self.speed:g} m/s, the first commanded); ignored later "
                f"speed change(s) at {', '.join(self.ignored_speeds)}"
            )
        if len(self.lat) < 2:
            raise MissionFileError(
                f"{self.path}: a mission needs at least two waypoints, found {len(self.lat)}"
            )
        for note in notes:
            warnings.warn(f"{self.path}: {note}", MissionFileWarning, stacklevel=caller_stacklevel())
        return WaypointMission(
            np.asarray(self.lat), np.asarray(self.lon), self.speed, self.home, self.accept, tuple(notes)
        )


def _finite(v: object) -> float | None:
    try:
        x = float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _get(obj: object, key: str, kind: type | tuple, where: str, b: _Builder, required: bool = True):
    if not isinstance(obj, dict) or key not in obj:
        if required:
            raise b.fail(where, f"missing key {key!r}")
        return None
    v = obj[key]
    if not isinstance(v, kind) or isinstance(v, bool) and kind is not bool:
        if required:
            want = "a number" if kind == (int, float) else f"a JSON {'object' if kind is dict else 'array'}"
            raise b.fail(f"{where}.{key}", f"expected {want}, found {v!r}")
        return None
    return v


def _survey(item: dict, where: str, b: _Builder, survey: str) -> None:
    tsc = item.get("TransectStyleComplexItem")
    items = tsc.get("Items") if isinstance(tsc, dict) else None
    polygon = item.get("polygon")
    grid = item.get("grid") if isinstance(item.get("grid"), dict) else {}
    cam = tsc.get("CameraCalc") if isinstance(tsc, dict) and isinstance(tsc.get("CameraCalc"), dict) else {}
    spacing = _finite(cam.get("AdjustedFootprintSide", grid.get("spacing")))
    angle = _finite(item.get("angle", grid.get("angle")))
    pattern_ok = isinstance(polygon, list) and len(polygon) >= 3 and spacing is not None and spacing > 0
    if survey == "pattern" and pattern_ok:
        if spacing < MIN_SPACING_M:
            raise b.fail(where, f"survey spacing {spacing:g} m is below {MIN_SPACING_M:g} m")
        pts = []
        for i, v in enumerate(polygon):
            vv = (list(v) + [None, None])[:2] if isinstance(v, list) else [v, None]
            pts.append(b.position(f"{where}.polygon[{i}]", *vv))
        lat = np.array([q[0] for q in pts])
        lon = np.array([q[1] for q in pts])
        frame = LocalFrame(float(lat[0]), float(lon[0]))
        n, e = frame.to_ned(lat, lon)
        if 2.0 * float(np.hypot(np.ptp(n), np.ptp(e))) / spacing > MAX_WAYPOINTS:
            raise b.fail(where, f"survey of more than {MAX_WAYPOINTS} waypoints (spacing {spacing:g} m)")
        try:
            wp = lawnmower(np.column_stack([n, e]).tolist(), float(spacing), math.radians(angle or 0.0))
        except ScenarioError:
            raise b.fail(where, f"no survey transect {spacing:g} m apart fits inside the polygon") from None
        wl, wo = frame.to_geodetic(wp[:, 0], wp[:, 1])
        b.add_points(where, np.asarray(wl, float).tolist(), np.asarray(wo, float).tolist())
        return
    if not isinstance(items, list) or not items:
        need = "polygon (3+ vertices) and TransectStyleComplexItem.CameraCalc.AdjustedFootprintSide"
        raise b.fail(where, f"survey has neither {need} nor pre-computed TransectStyleComplexItem.Items")
    _items(items, f"{where}.TransectStyleComplexItem.Items", b, survey)


def _items(items: list, where: str, b: _Builder, survey: str, top: bool = False) -> None:
    for i, item in enumerate(items):
        w = f"{where}[{i}]"
        if not isinstance(item, dict):
            raise b.fail(w, "an item must be a JSON object")
        kind = item.get("type")
        if kind == "SimpleItem":
            params = _get(item, "params", list, w, b)
            cmd = _get(item, "command", (int, float), w, b)
            if not top and cmd == MAV_CMD_DO_JUMP:
                raise b.fail(w, "DO_JUMP (177) inside a complex item is not supported")
            b.add(item.get("doJumpId") if top else None, w, cmd, item.get("frame", MAV_FRAME_GLOBAL), params)
        elif kind == "ComplexItem":
            ctype = item.get("complexItemType")
            if ctype == "survey":
                _survey(item, w, b, survey)
            elif isinstance(item.get("TransectStyleComplexItem"), dict) and isinstance(
                item["TransectStyleComplexItem"].get("Items"), list
            ):
                _items(
                    item["TransectStyleComplexItem"]["Items"],
                    f"{w}.TransectStyleComplexItem.Items",
                    b,
                    survey,
                )
            else:
                raise b.fail(
                    w, f"complex item {ctype!r} is not supported (only survey and transect-style items)"
                )
        else:
            raise b.fail(w, f"item type {kind!r}; expected SimpleItem or ComplexItem")


def read_plan(path: str | os.PathLike, survey: str = "pattern") -> WaypointMission:
    """Read a QGroundControl ``.plan`` file (see the module docstring for what is read).

    Parameters
    ----------
    path : path-like
        The .plan (JSON) file.
    survey : {"pattern", "items"}
        Survey items: asvsim's lawnmower over the polygon ("pattern"), or QGroundControl's
        pre-computed transect items ("items").

    Raises
    ------
    MissionFileError
        One line naming the file and the item (``mission.items[3]``).
    """
    if survey not in SURVEY_SOURCES:
        raise MissionFileError(f"survey={survey!r}: allowed {', '.join(SURVEY_SOURCES)}")
    path = Path(path)
    text = read_text(path, "QGroundControl .plan file", MissionFileError)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MissionFileError(f"{path}: line {exc.lineno}: not JSON ({exc.msg})") from None
    b = _Builder(path, None)
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        found = doc.get("fileType") if isinstance(doc, dict) else type(doc).__name__
        raise MissionFileError(f"{path}: fileType {found!r}; a QGroundControl plan has fileType 'Plan'")
    mission = _get(doc, "mission", dict, "plan", b)
    home = mission.get("plannedHomePosition")
    if (
        isinstance(home, list)
        and len(home) >= 2
        and _finite(home[0]) is not None
        and _finite(home[1]) is not None
    ):
        if not (home[0] == 0 and home[1] == 0):
            b.home = b.position("mission.plannedHomePosition", home[0], home[1])
    _items(_get(mission, "items", list, "mission", b), "mission.items", b, survey, top=True)
    b.run()
    return b.mission()


def read_wpl(path: str | os.PathLike) -> WaypointMission:
    """Read a ``QGC WPL 110`` waypoint file (row with INDEX 0 = home; see the module docstring).

    Raises
    ------
    MissionFileError
        One line naming the file, the line and the field.
    """
    path = Path(path)
    text = read_text(path, "QGC WPL waypoint file", MissionFileError)
    lines = text.splitlines()
    head = lines[0].split() if lines else []
    if len(head) != 3 or head[:2] != ["QGC", "WPL"] or head[2] not in WPL_VERSIONS:
        first = lines[0].strip()[:40] if lines else ""
        raise MissionFileError(f"{path}: line 1: {first!r}; a waypoint file starts with 'QGC WPL 110'")
    b = _Builder(path, None)
    rows = []
    for k, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = line.split()
        if len(cells) != len(WPL_FIELDS):
            raise MissionFileError(
                f"{path}: line {k}: {len(cells)} fields, expected {len(WPL_FIELDS)} (tab-separated)"
            )
        vals = []
        for name, c in zip(WPL_FIELDS, cells, strict=True):
            try:
                vals.append(float(c))
            except ValueError:
                raise MissionFileError(f"{path}: line {k}, {name}: {c!r} is not a number") from None
            if name in WPL_INTEGER_FIELDS and not (math.isfinite(vals[-1]) and vals[-1] == int(vals[-1])):
                raise MissionFileError(f"{path}: line {k}, {name}: {c!r} is not an integer")
        rows.append((k, vals))
    if rows and rows[0][1][0] == 0:
        k, v = rows.pop(0)
        if not (v[8] == 0 and v[9] == 0):
            b.home = b.position(f"line {k} (home, index 0)", v[8], v[9])
    for k, v in rows:
        b.add(v[0], f"line {k} (index {v[0]:g})", v[3], int(v[2]), v[4:11])
    b.run()
    return b.mission()


def is_wpl(path: str | os.PathLike) -> bool:
    """Whether ``path`` names a QGC WPL file: suffix .waypoints/.wpl, or text starting 'QGC WPL'."""
    p = Path(path)
    if p.suffix.lower() in (".waypoints", ".wpl"):
        return True
    try:
        with open(p, "rb") as f:
            return f.read(7) == b"QGC WPL"
    except OSError:
        return False


def read_mission(path: str | os.PathLike, survey: str = "pattern") -> WaypointMission:
    """Read a ``.plan`` or a QGC WPL file, chosen by suffix (.plan) or content ('QGC WPL')."""
    if Path(path).suffix.lower() == ".plan":
        return read_plan(path, survey)
    if is_wpl(path):
        return read_wpl(path)
    raise MissionFileError(f"{path}: neither a QGroundControl .plan nor a 'QGC WPL 110' waypoint file")


# -- writing ------------------------------------------------------------------------------------------
def _items_of(m: WaypointMission) -> list[tuple[int, int, list[float]]]:
    """(command, frame, [param1..param7]) of the mission: the speed, then the waypoints."""
    nan = float("nan")
    out = []
    if m.speed_mps is not None:
        out.append(
            (
                MAV_CMD_DO_CHANGE_SPEED,
                MAV_FRAME_MISSION,
                [SPEED_TYPE_GROUND, float(m.speed_mps), -1, 0, 0, 0, 0],
            )
        )
    r = 0.0 if m.acceptance_radius_m is None else float(m.acceptance_radius_m)
    for la, lo in zip(m.lat_deg, m.lon_deg, strict=True):
        out.append(
            (MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_RELATIVE_ALT, [0, r, 0, nan, float(la), float(lo), 0])
        )
    return out


def _home(m: WaypointMission) -> tuple[float, float]:
    return m.home_deg if m.home_deg is not None else (float(m.lat_deg[0]), float(m.lon_deg[0]))


def plan_document(m: WaypointMission) -> dict:
    """The QGroundControl plan (a JSON-ready dict) of a mission: a DO_CHANGE_SPEED item, then one
    NAV_WAYPOINT SimpleItem per waypoint (frame GLOBAL_RELATIVE_ALT, altitude 0), for ArduPilot
    (firmwareType 3) on a surface boat (vehicleType 11)."""
    items = []
    for k, (cmd, frame, params) in enumerate(_items_of(m), start=1):
        item = {"autoContinue": True, "command": cmd, "doJumpId": k, "frame": frame}
        item["params"] = [None if isinstance(v, float) and math.isnan(v) else v for v in params]
        item["type"] = "SimpleItem"
        if frame == MAV_FRAME_GLOBAL_RELATIVE_ALT:
            item.update({"AMSLAltAboveTerrain": None, "Altitude": 0, "AltitudeMode": 1})
        items.append(item)
    lat0, lon0 = _home(m)
    speed = 0.0 if m.speed_mps is None else float(m.speed_mps)
    return {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": PLAN_FENCE_RALLY_VERSION},
        "groundStation": "asvsim",
        "mission": {
            "cruiseSpeed": speed,
            "firmwareType": FIRMWARE_ARDUPILOT,
            "globalPlanAltitudeMode": 1,
            "hoverSpeed": speed,
            "items": items,
            "plannedHomePosition": [lat0, lon0, 0],
            "vehicleType": VEHICLE_SURFACE_BOAT,
            "version": PLAN_MISSION_VERSION,
        },
        "rallyPoints": {"points": [], "version": PLAN_FENCE_RALLY_VERSION},
        "version": PLAN_FILE_VERSION,
    }


def write_plan(path: str | os.PathLike, m: WaypointMission) -> Path:
    """Write a mission as a QGroundControl ``.plan`` file (:func:`plan_document`), atomically."""
    with atomic_open(path, "w") as f:
        json.dump(plan_document(m), f, indent=4, allow_nan=False)
        f.write("\n")
    return Path(path)


def _num(v: float) -> str:
    """Shortest exact text of a float (integers without a point), as WPL readers parse it."""
    v = float(v)
    return str(int(v)) if v.is_integer() and abs(v) < 1e15 else repr(v)


def wpl_text(m: WaypointMission) -> str:
    """The ``QGC WPL 110`` text of a mission: home (index 0), DO_CHANGE_SPEED, waypoints."""
    lat0, lon0 = _home(m)
    rows = [[0, 1, MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, lat0, lon0, 0, 1]]
    for k, (cmd, frame, p) in enumerate(_items_of(m), start=1):
        rows.append([k, 0, frame, cmd, *[0.0 if math.isnan(v) else v for v in p], 1])
    return "QGC WPL 110\n" + "".join("\t".join(_num(v) for v in r) + "\n" for r in rows)


def write_wpl(path: str | os.PathLike, m: WaypointMission) -> Path:
    """Write a mission as a ``QGC WPL 110`` file (:func:`wpl_text`), atomically."""
    with atomic_open(path, "w", newline="\n") as f:
        f.write(wpl_text(m))
    return Path(path)


#: Writers by format name (``asvsim plan export --format``).
WRITERS = {"plan": write_plan, "wpl": write_wpl}
