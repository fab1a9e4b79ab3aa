"""Scenario files: load TOML, validate against the schema, build the pieces of a run."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from asvsim.config import check_value
from asvsim.errors import ScenarioError
from asvsim.geo import LocalFrame
from asvsim.guidance.patterns import cloverleaf, lawnmower, racetrack
from asvsim.mission.equipment import navigation_params, sensor_models
from asvsim.mission.plans import read_plan_file
from asvsim.mission.schema import SCHEMA, set_dotted, validate
from asvsim.vessel.disturbances import Environment
from asvsim.vessel.params import KNOT_MPS, VesselParams, get_preset


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    raw : dict
        The document as written (before defaults), for overrides and re-serialisation.
    cfg : dict
        ``{table: {key: value}}`` with every default filled in.
    base_dir : Path
        Folder that relative paths (the plan) are resolved against.
    where : str
        Name used in error messages (the file path).
    """

    raw: dict
    cfg: dict
    base_dir: Path
    where: str = "scenario"
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def from_dict(cls, raw: dict, base_dir: str | Path = ".", where: str = "scenario") -> Scenario:
        """Validate a parsed document; also builds the plan and vessel so that every error
        surfaces here, before anything runs or is written."""
        s = cls(raw=raw, cfg=validate(raw, where), base_dir=Path(base_dir), where=where)
        s.waypoints()
        s.vessel_params()
        s.check_sensor_tables()
        return s

    def check_sensor_tables(self) -> None:
        """Build the world, sensor and navigation settings once so that a bad key or value in
        [world], [sensors.*] or [navigation] stops here, before anything runs or is written."""
        if self.cfg["world"]:
            sensor_models(self, self.seed)
        if self.cfg["world"] or self.cfg["navigation"]:
            navigation_params(self, self.seed)

    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        """Read and validate a scenario file (ScenarioError on any problem)."""
        path = Path(path)
        if not path.is_file():
            raise ScenarioError(f"{path}: scenario file not found")
        try:
            raw = tomllib.loads(path.read_text())
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"{path}: malformed TOML: {exc}") from None
        raw.setdefault("scenario", {}).setdefault("name", path.stem)
        return cls.from_dict(raw, path.parent, str(path))

    def with_overrides(self, overrides: dict[str, Any]) -> Scenario:
        """A new scenario with dotted keys (``control.heading_kp``) set; validated."""
        raw = self.raw
        for k, v in overrides.items():
            raw = set_dotted(raw, k, v)
        return Scenario.from_dict(raw, self.base_dir, self.where)

    # convenience views -------------------------------------------------------------------
    @property
    def name(self) -> str:
        """Scenario name."""
        return self.cfg["scenario"]["name"] or "scenario"

    @property
    def seed(self) -> int:
        """Scenario seed."""
        return int(self.cfg["scenario"]["seed"])

    @property
    def frame(self) -> LocalFrame:
        """The local NED frame at [location]."""
        loc = self.cfg["location"]
        return LocalFrame(loc["lat_deg"], loc["lon_deg"])

    def vessel_params(self) -> VesselParams:
        """The preset with the scenario's overrides applied."""
        v = self.cfg["vessel"]
        base = get_preset(v["preset"])
        overrides = {k: val for k, val in v.items() if k in base.__dataclass_fields__ and val is not None}
        return base.replace(**overrides) if overrides else base

    def environment(self) -> Environment:
        """Disturbance settings in SI / radians."""
        e = self.cfg["environment"]
        r = math.radians
        return Environment(
            current_speed_mps=e["current_speed_mps"],
            current_direction_rad=r(e["current_direction_deg"]),
            current_variation=e["current_variation"],
            current_direction_variation_rad=r(e["current_direction_variation_deg"]),
            current_period_s=e["current_period_s"],
            wind_speed_mps=e["wind_speed_mps"],
            wind_direction_rad=r(e["wind_direction_deg"]),
            gust_intensity=e["gust_intensity"],
            gust_length_m=e["gust_length_m"],
            wave_height_m=e["wave_height_m"],
            wave_period_s=e["wave_period_s"],
            wave_direction_rad=r(e["wave_direction_deg"]),
            wave_spread_rad=r(e["wave_spread_deg"]),
            wave_components=e["wave_components"],
            gust_components=e["gust_components"],
        )

    def waypoints(self) -> np.ndarray:
        """Waypoints (K, 2) in local north/east metres."""
        if "wp" not in self._cache:
            self._cache["wp"] = self._make_waypoints()
        return self._cache["wp"]

    def _make_waypoints(self) -> np.ndarray:
        m = self.cfg["mission"]
        pattern = m["pattern"]
        if pattern == "file":
            if not m["plan"]:
                raise ScenarioError(f"{self.where}: [mission] plan: a file is required when pattern = 'file'")
            plan = Path(m["plan"])
            if not plan.is_absolute():
                plan = self.base_dir / plan
            try:
                wp, speed = read_plan_file(plan, self.frame)
            except ScenarioError as exc:
                raise ScenarioError(f"{self.where}: {exc}") from None
            if speed is not None and "speed_kn" not in self.raw.get("mission", {}):
                # the plan's DO_CHANGE_SPEED (.plan, WPL) is the set-point: checked as speed_kn is
                key = SCHEMA["mission"]["speed_kn"]
                label = (
                    f"{self.where}: [mission] plan {plan.name} DO_CHANGE_SPEED ({speed:g} m/s) as speed_kn"
                )
                self._cache["plan_speed_kn"] = check_value(label, key, speed / KNOT_MPS)
            return wp
        if pattern == "lawnmower":
            return lawnmower(
                m["polygon_m"],
                m["line_spacing_m"],
                math.radians(m["line_direction_deg"]),
                m["turn_side"],
                m["tie_spacing_m"],
            )
        if pattern == "cloverleaf":
            return cloverleaf(m["center_m"][0], m["length_m"], math.radians(m["direction_deg"]), m["legs"])
        return racetrack(
            m["center_m"][0],
            m["length_m"],
            m["width_m"],
            math.radians(m["direction_deg"]),
            m["laps"],
            m["turn_points"],
        )

    @property
    def speed_mps(self) -> float:
        """Speed set-point in m/s: ``[mission] speed_kn``; when that key is not set and the plan
        file (.plan, WPL) commands a speed (DO_CHANGE_SPEED), the plan's speed."""
        self.waypoints()
        if "plan_speed_kn" in self._cache:
            return self._cache["plan_speed_kn"] * KNOT_MPS
        return self.cfg["mission"]["speed_kn"] * KNOT_MPS

    def to_toml(self) -> str:
        """The scenario as TOML text (the raw document, so defaults stay implicit)."""
        from asvsim.mission.toml_io import dumps

        return dumps(self.raw)


def known_keys() -> list[str]:
    """Every dotted key the schema knows (for sweeps and tuning)."""
    return [f"{t}.{k}" for t, keys in SCHEMA.items() for k in keys]
