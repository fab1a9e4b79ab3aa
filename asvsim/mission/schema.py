"""The scenario schema: every key with its type, default, unit, allowed range and meaning.

One declarative table drives validation (:func:`validate`), defaults, dotted overrides for
sweeps and the generated reference docs/scenarios.md (:func:`schema_markdown`). Tables whose
keys belong to other modules (``world``, ``sensors``, ``navigation``) are validated by those
modules' own ``from_config``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from asvsim.config import Key, check_value
from asvsim.control.laws import CONTROL_KEYS
from asvsim.errors import ScenarioError
from asvsim.guidance.laws import GUIDANCE_KEYS
from asvsim.vessel.params import KNOT_MPS, KRISO, PRESETS, VesselParams

PATTERNS = ("file", "lawnmower", "racetrack", "cloverleaf")
TURN_SIDES = ("right", "left")


def _vessel_keys() -> dict[str, Key]:
    keys = {
        "preset": Key(str, "kriso", "vessel preset", choices=tuple(sorted(PRESETS))),
        "heel_deg": Key(float, 1.0, "static heel from payload imbalance (+ starboard down)", "deg", -10, 10),
        "trim_deg": Key(float, -1.0, "static trim (+ bow up)", "deg", -10, 10),
        "start_speed_kn": Key(float, 0.0, "initial surge speed", "kn", 0, 5),
    }
    for f in dataclasses.fields(VesselParams):
        if f.type in ("float", float) and f.name not in ("water_density_kgpm3",):
            keys[f.name] = Key(
                float,
                None,
                f"override of the preset's {f.name.replace('_', ' ')} (kriso: {getattr(KRISO, f.name):g})",
                _unit_of(f.name),
                0.0,
                None,
                lo_open=f.name
                not in (
                    "cg_height_above_waterline_m",
                    "idle_current_A",
                    "appendage_drag_area_m2",
                    "wind_cn",
                    "payload_mass_kg",
                ),
            )
    keys["water_density_kgpm3"] = Key(
        float, None, "water density (fresh 1000, sea 1025)", "kg/m^3", 990, 1050
    )
    return keys


def _unit_of(name: str) -> str:
    for suffix, unit in (
        ("_m2", "m^2"),
        ("_m", "m"),
        ("_kg", "kg"),
        ("_N", "N"),
        ("_s", "s"),
        ("_mps", "m/s"),
        ("_A", "A"),
        ("_V", "V"),
    ):
        if name.endswith(suffix):
            return unit
    return "-"


SCHEMA: dict[str, dict[str, Key]] = {
    "scenario": {
        "name": Key(str, "", "scenario name (default: the file name)"),
        "description": Key(str, "", "free text"),
        "seed": Key(int, 0, "random seed: fixes the whole run bit for bit", "", 0, 2**32 - 1),
        "dt_s": Key(float, 0.05, "integration and control step", "s", 0.001, 0.5),
        "record_rate_Hz": Key(
            float, 10.0, "rate of track.csv rows (and of the magnetometer log)", "Hz", 0.1, 1000
        ),
        "max_duration_s": Key(
            float, 14400.0, "stop the run at this time even if waypoints remain", "s", 1, 172800
        ),
    },
    "location": {
        "lat_deg": Key(
            float, 35.0 + 21 / 60 + 30.2 / 3600, "latitude of the local-frame origin", "deg", -89, 89
        ),
        "lon_deg": Key(
            float, 126.0 + 49 / 60 + 17.7 / 3600, "longitude of the local-frame origin", "deg", -180, 180
        ),
    },
    "mission": {
        "pattern": Key(str, "file", "how the waypoints are made", choices=PATTERNS),
        "plan": Key(
            str,
            "",
            "waypoint file (CSV lat_deg,lon_deg or north_m,east_m; GeoJSON; QGroundControl .plan; "
            "QGC WPL 110 .waypoints), "
            "relative to the scenario file; pattern = file",
        ),
        "speed_kn": Key(float, 1.5, "speed set-point", "kn", 0.1, 5),
        "start": Key(
            str,
            "first_waypoint",
            "start at the first waypoint heading to the second, or at start_m",
            choices=("first_waypoint", "start_m"),
        ),
        "start_m": Key("points", [[0.0, 0.0]], "start position [[north, east]] when start = start_m", "m"),
        "start_heading_deg": Key(float, 0.0, "initial heading when start = start_m", "deg", -360, 360),
        "polygon_m": Key("points", [], "survey area [[north, east], ...] (lawnmower)", "m"),
        "line_spacing_m": Key(float, 20.0, "lawnmower line spacing", "m", 0.5, 10000, lo_open=True),
        "line_direction_deg": Key(
            float, 0.0, "lawnmower line heading, clockwise from north", "deg", -360, 360
        ),
        "turn_side": Key(str, "right", "side of the first lawnmower turn", choices=TURN_SIDES),
        "tie_spacing_m": Key(
            float, 0.0, "lawnmower tie lines across the survey lines at this spacing (0: none)", "m", 0, 10000
        ),
        "center_m": Key("points", [[0.0, 0.0]], "racetrack or cloverleaf centre [[north, east]]", "m"),
        "length_m": Key(float, 200.0, "racetrack straight or cloverleaf leg length", "m", 1, 100000),
        "width_m": Key(float, 40.0, "racetrack width (turn diameter)", "m", 1, 10000),
        "direction_deg": Key(
            float, 0.0, "racetrack straight or first cloverleaf leg heading", "deg", -360, 360
        ),
        "laps": Key(int, 2, "racetrack laps", "", 1, 1000),
        "turn_points": Key(int, 6, "waypoints per racetrack half-circle", "", 2, 90),
        "legs": Key(int, 4, "cloverleaf legs (equally spaced headings through the centre)", "", 2, 36),
    },
    "vessel": _vessel_keys(),
    "guidance": GUIDANCE_KEYS,
    "control": CONTROL_KEYS,
    "environment": {
        "current_speed_mps": Key(float, 0.0, "mean current speed", "m/s", 0, 3),
        "current_direction_deg": Key(float, 0.0, "direction the current flows toward", "deg", -360, 360),
        "current_variation": Key(
            float, 0.0, "relative amplitude of slow current-speed variation", "-", 0, 0.5
        ),
        "current_direction_variation_deg": Key(
            float, 0.0, "amplitude of slow current-direction swing", "deg", 0, 90
        ),
        "current_period_s": Key(float, 1800.0, "period of the slowest current variation", "s", 10, 1e6),
        "wind_speed_mps": Key(float, 0.0, "mean wind speed", "m/s", 0, 30),
        "wind_direction_deg": Key(float, 0.0, "direction the wind comes from", "deg", -360, 360),
        "gust_intensity": Key(float, 0.0, "turbulence intensity sigma_u / U", "-", 0, 0.6),
        "gust_length_m": Key(float, 50.0, "gust integral length scale", "m", 1, 1000),
        "wave_height_m": Key(float, 0.0, "significant wave height H_s (0 = calm)", "m", 0, 2),
        "wave_period_s": Key(float, 2.0, "peak period T_p", "s", 0.5, 20),
        "wave_direction_deg": Key(float, 0.0, "direction the waves come from", "deg", -360, 360),
        "wave_spread_deg": Key(float, 30.0, "half-width of cos^2 directional spreading", "deg", 0, 90),
        "wave_components": Key(int, 24, "harmonic components of the wave spectrum", "", 1, 200),
        "gust_components": Key(int, 16, "harmonic components of the gust spectrum", "", 1, 200),
    },
}
# tables whose keys are validated by another module's from_config
EXTERNAL_TABLES = ("world", "sensors", "navigation")


def validate(raw: dict, where: str = "scenario") -> dict[str, dict[str, Any]]:
    """Check a parsed scenario against :data:`SCHEMA` and fill in the defaults.

    Parameters
    ----------
    raw : dict
        The parsed TOML document.
    where : str
        The file name, used in error messages.

    Returns
    -------
    dict
        ``{table: {key: value}}`` with every schema key present (defaults filled in) and the
        external tables passed through unchanged.

    Raises
    ------
    ScenarioError
        For an unknown table or key, a wrong type, or a value out of range.
    """
    out: dict[str, dict[str, Any]] = {}
    for table, body in raw.items():
        if table not in SCHEMA and table not in EXTERNAL_TABLES:
            allowed = ", ".join(list(SCHEMA) + list(EXTERNAL_TABLES))
            raise ScenarioError(f"{where}: unknown table [{table}]; allowed: {allowed}")
        if not isinstance(body, dict):
            raise ScenarioError(f"{where}: {table} must be a table")
    for table, keys in SCHEMA.items():
        body = raw.get(table, {})
        unknown = sorted(set(body) - set(keys))
        if unknown:
            raise ScenarioError(
                f"{where}: unknown key [{table}] {unknown[0]}; see docs/scenarios.md for the allowed keys"
            )
        out[table] = {
            name: (
                check_value(f"{where}: [{table}] {name}", key, body[name]) if name in body else key.default
            )
            for name, key in keys.items()
        }
    for table in EXTERNAL_TABLES:
        out[table] = dict(raw.get(table, {}))
    return out


def set_dotted(doc: dict, dotted: str, value: Any) -> dict:
    """A copy of a raw scenario ``doc`` with ``table.key[.sub...]`` set to ``value``."""
    import copy

    parts = dotted.split(".")
    if len(parts) < 2 or not all(parts):
        raise ScenarioError(f"parameter {dotted!r}: expected table.key")
    new = copy.deepcopy(doc)
    node = new
    for p in parts[:-1]:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise ScenarioError(f"parameter {dotted!r}: {p} is not a table")
    node[parts[-1]] = value
    return new


def schema_markdown() -> str:
    """The scenario reference (docs/scenarios.md) generated from :data:`SCHEMA`."""
    lines = [
        "# Scenario reference",
        "",
        "A scenario is a TOML file. Every key is optional; the default applies when it is left out.",
        "Unknown tables or keys, wrong types and values outside the allowed range stop the run with",
        "a one-line error that names the file, the key and what is allowed (exit status 2).",
        "Angles are degrees in the file (radians inside the code); directions are clockwise from",
        "true north. Any key can be overridden from the command line of `asvsim sweep` as",
        "`table.key=value`.",
        "",
        "This page is generated from `asvsim/mission/schema.py` (`python -m asvsim.mission.schema`);",
        "a test checks that it is up to date. The tables `[world]`, `[sensors.*]` and `[navigation]`",
        "are documented in docs/field.md and docs/sensors.md (which also covers `[navigation]`).",
        "",
    ]
    for table, keys in SCHEMA.items():
        lines += [
            f"## [{table}]",
            "",
            "| key | type | default | unit | allowed | meaning |",
            "|---|---|---|---|---|---|",
        ]
        for name, k in keys.items():
            kind = k.kind if isinstance(k.kind, str) else k.kind.__name__
            if k.choices:
                allowed = ", ".join(f"`{c}`" for c in k.choices)
            elif k.lo is not None or k.hi is not None:
                lo = "-inf" if k.lo is None else f"{k.lo:g}"
                hi = "inf" if k.hi is None else f"{k.hi:g}"
                allowed = f"{'(' if k.lo_open else '['}{lo}, {hi}]"
            else:
                allowed = ""
            default = (
                "preset"
                if k.default is None
                else (f"`{k.default!r}`" if not isinstance(k.default, float) else f"{k.default:g}")
            )
            lines.append(f"| `{name}` | {kind} | {default} | {k.unit} | {allowed} | {k.doc} |")
        lines.append("")
    lines.append(f"Speeds in knots convert with 1 kn = {KNOT_MPS} m/s.")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover
    print(schema_markdown(), end="")
