"""Run a scenario end to end and write its outputs (track.csv, metrics.json, figures)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from asvsim.data import write_table
from asvsim.frames import wrap_angle
from asvsim.io import write_json
from asvsim.mission.metrics import tracking_metrics, true_tracking_errors
from asvsim.mission.scenario import Scenario
from asvsim.mission.simulate import Track, simulate
from asvsim.vessel.attitude import roll_pitch

TRACK_COLUMNS = (
    "time_s", "north_m", "east_m", "lat_deg", "lon_deg", "roll_deg", "pitch_deg", "yaw_deg",
    "u_mps", "v_mps", "r_dps", "thrust_port_N", "thrust_stbd_N", "current_port_A",
    "current_stbd_A", "heading_error_deg", "cross_track_m", "waypoint_index",
)  # fmt: skip


@dataclass
class MissionResult:
    """A finished run: the track table, its metrics, and the raw track for later stages."""

    scenario: Scenario
    track: Track
    table: dict[str, np.ndarray]
    metrics: dict
    extras: dict = field(default_factory=dict)


def heading_deg(psi_rad: np.ndarray) -> np.ndarray:
    """Heading in degrees in [0, 360) from yaw in radians."""
    return np.degrees(np.asarray(wrap_angle(psi_rad))) % 360.0


def track_table(scenario: Scenario, track: Track) -> dict[str, np.ndarray]:
    """The track.csv columns (documented ones first, then extras) of a recorded track.

    heading_error_deg and cross_track_m are those of the true pose against the active leg;
    the controller's own (estimate-based) errors follow as extra columns.
    """
    c = track.columns
    psi_e, cross = true_tracking_errors(
        c["north"],
        c["east"],
        c["psi"],
        c["psi_d"],
        c["waypoint_index"],
        track.waypoints,
        track.extras["start"],
    )
    lat, lon = scenario.frame.to_geodetic(c["north"], c["east"])
    v = scenario.cfg["vessel"]
    roll, pitch = roll_pitch(
        c["t"],
        c["north"],
        c["east"],
        c["psi"],
        c["u_r"],
        c["r"],
        track.vessel,
        track.coeffs,
        track.waves,
        math.radians(v["heel_deg"]),
        math.radians(v["trim_deg"]),
    )
    return {
        "time_s": c["t"],
        "north_m": c["north"],
        "east_m": c["east"],
        "lat_deg": lat,
        "lon_deg": lon,
        "roll_deg": np.degrees(roll),
        "pitch_deg": np.degrees(pitch),
        "yaw_deg": heading_deg(c["psi"]),
        "u_mps": c["u_g"],
        "v_mps": c["v_g"],
        "r_dps": np.degrees(c["r"]),
        "thrust_port_N": c["thrust_p"],
        "thrust_stbd_N": c["thrust_s"],
        "current_port_A": c["current_p"],
        "current_stbd_A": c["current_s"],
        "heading_error_deg": np.degrees(psi_e),
        "cross_track_m": cross,
        "waypoint_index": c["waypoint_index"].astype(np.int64),
        "desired_heading_deg": heading_deg(c["psi_d"]),
        "command_port": c["cmd_p"],
        "command_stbd": c["cmd_s"],
        "u_water_mps": c["u_r"],
        "v_water_mps": c["v_r"],
        "water_current_n_mps": c["current_n"],
        "water_current_e_mps": c["current_e"],
        "energy_Wh": c["energy_J"] / 3600.0,
        "controller_heading_error_deg": np.degrees(c["psi_e"]),
        "controller_cross_track_m": c["cross_track"],
    }


def uses_navigation(scenario: Scenario) -> bool:
    """True when guidance runs on the EKF: a sensor-equipped scenario (a [world] or a
    [navigation] table) whose [navigation] enabled is not false."""
    nav = scenario.cfg["navigation"]
    return bool(scenario.cfg["world"] or nav) and nav.get("enabled", True) is not False


def run_mission(scenario: Scenario, seed: int | None = None, progress=None) -> MissionResult:
    """Simulate ``scenario`` and compute its track table and metrics (nothing is written).

    Sensor-equipped scenarios run guidance and control on the EKF estimate
    (:mod:`asvsim.mission.navigation_loop`); others on the true state.
    """
    seed = scenario.seed if seed is None else seed
    nav_record = None
    if uses_navigation(scenario):
        from asvsim.mission.navigation_loop import run_navigated

        track, nav_record = run_navigated(scenario, seed, progress)
    else:
        track = simulate(scenario, seed, progress)
    table = track_table(scenario, track)
    errors = {
        "t": table["time_s"],
        "north": table["north_m"],
        "east": table["east_m"],
        "psi_e": np.radians(table["heading_error_deg"]),
        "cross_track": table["cross_track_m"],
        "energy_J": track.columns["energy_J"],
    }
    metrics = tracking_metrics(errors, track.waypoints_reached, len(track.waypoints))
    metrics["navigation"] = "ekf" if nav_record is not None else "perfect"
    if nav_record is not None:
        from asvsim.mission.navigation_loop import navigation_metrics

        metrics.update(navigation_metrics(nav_record))
    metrics["completed"] = track.completed
    metrics["seed"] = track.seed
    metrics["scenario"] = scenario.name
    result = MissionResult(scenario, track, table, metrics)
    if scenario.cfg["world"]:
        from asvsim.mission.survey import build_survey

        result.extras["survey"] = build_survey(scenario, table, track.seed, nav_record)
        metrics["magnetometer_samples"] = len(result.extras["survey"].log["time_s"])
    return result


def write_outputs(result: MissionResult, out_dir: str | Path, figures: bool = True) -> list[Path]:
    """Write track.csv, metrics.json and the figures into ``out_dir`` (each file atomically)."""
    out = Path(out_dir)
    written = [out / "track.csv", out / "metrics.json"]
    write_table(out / "track.csv", result.table)
    write_json(out / "metrics.json", result.metrics)
    if figures:
        from asvsim import plots

        written += plots.mission_figures(result, out / "figures")
    if "survey" in result.extras:
        from asvsim.mission.survey import write_survey

        written += write_survey(result.extras["survey"], out, figures)
    return written
