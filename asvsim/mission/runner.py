"""Run a scenario end to end (:func:`simulate`) and write its outputs (track.csv,
metrics.json, figures, and for a survey log.csv, truth.csv, truth.json, truth_grid.nc)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from asvsim.data import SurveyLog, Table, Truth
from asvsim.frames import wrap_angle
from asvsim.io import write_json
from asvsim.mission.equipment import uses_navigation
from asvsim.mission.metrics import tracking_metrics, true_tracking_errors
from asvsim.mission.scenario import Scenario
from asvsim.mission.simulate import Track, simulate_track
from asvsim.vessel.attitude import roll_pitch

if TYPE_CHECKING:  # type names only: no import at run time
    from asvsim.field import MagneticWorld
    from asvsim.mission.navigation_loop import NavigationRecord

TRACK_COLUMNS = (
    "time_s", "north_m", "east_m", "lat_deg", "lon_deg", "roll_deg", "pitch_deg", "yaw_deg",
    "u_mps", "v_mps", "r_dps", "thrust_port_N", "thrust_stbd_N", "current_port_A",
    "current_stbd_A", "heading_error_deg", "cross_track_m", "waypoint_index",
)  # fmt: skip


@dataclass
class MissionResult:
    """A finished run: what :func:`asvsim.simulate` returns.

    Attributes
    ----------
    scenario : Scenario
        The scenario that was run.
    track : Table
        The track.csv columns (time_s, north_m, east_m, lat_deg, lon_deg, roll_deg, pitch_deg,
        yaw_deg, u_mps, ..., waypoint_index, then the extras; docs/scenarios.md).
    metrics : dict
        metrics.json: tracking errors, distance, energy, waypoints, navigation errors.
    log : SurveyLog or None
        The magnetometer survey log (log.csv) of a scenario with a ``[world]``.
    truth : Truth or None
        The true field at each log sample (truth.csv) and the true parameters
        (``truth.params``, truth.json; ``truth.reference_ned_nT`` is the site's core field).
    world : MagneticWorld or None
        The simulated magnetic world (for truth grids and the base-station record).
    run : Track
        The kernel's record of the vessel (waypoints, craft, raw columns in SI units).
    navigation : NavigationRecord or None
        The navigation filter's estimates against the truth, when the EKF was in the loop.
    sensor_down_m : float or None
        Median depth of the magnetometer below the origin plane, m.
    """

    scenario: Scenario
    track: Table
    metrics: dict
    run: Track
    log: SurveyLog | None = None
    truth: Truth | None = None
    world: MagneticWorld | None = None
    navigation: NavigationRecord | None = None
    sensor_down_m: float | None = None

    def truth_grid(self, resolution_m: float | None = None):
        """The true field on a grid over the surveyed area at the sensor's depth
        (an xarray.Dataset on dims (northing_m, easting_m); None without a ``[world]``)."""
        if self.world is None:
            return None
        from asvsim.mission.survey import GRID_RESOLUTION_M, truth_grid

        res = GRID_RESOLUTION_M if resolution_m is None else float(resolution_m)
        return truth_grid(self.world, self.log["lat_deg"], self.log["lon_deg"], self.sensor_down_m, res)

    def base_station(self) -> Table | None:
        """The record of a base-station magnetometer on the survey's clock, when the world has
        a diurnal variation (else None)."""
        if self.world is None or self.world.diurnal is None:
            return None
        return Table(self.world.base_station_record(self.log["time_s"]), source="base station")

    def write(self, out_dir: str | Path, figures: bool = True) -> list[Path]:
        """Write the run's files into ``out_dir`` (see :func:`write_outputs`)."""
        return write_outputs(self, out_dir, figures)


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
        track.start_m,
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


def run_mission(scenario: Scenario, seed: int | None = None, progress=None) -> MissionResult:
    """Simulate ``scenario`` and compute its track table and metrics (nothing is written).

    Sensor-equipped scenarios run guidance and control on the EKF estimate
    (:mod:`asvsim.mission.navigation_loop`); others on the true state. A scenario with a
    ``[world]`` also simulates the magnetometer survey (:mod:`asvsim.mission.survey`).
    """
    seed = scenario.seed if seed is None else seed
    nav_record = None
    if uses_navigation(scenario):
        from asvsim.mission.navigation_loop import run_navigated

        run, nav_record = run_navigated(scenario, seed, progress)
    else:
        run = simulate_track(scenario, seed, progress)
    table = track_table(scenario, run)
    errors = {
        "t": table["time_s"],
        "north": table["north_m"],
        "east": table["east_m"],
        "psi_e": np.radians(table["heading_error_deg"]),
        "cross_track": table["cross_track_m"],
        "energy_J": run.columns["energy_J"],
    }
    metrics = tracking_metrics(errors, run.waypoints_reached, len(run.waypoints))
    metrics["navigation"] = "ekf" if nav_record is not None else "perfect"
    if nav_record is not None:
        from asvsim.mission.navigation_loop import navigation_metrics

        metrics.update(navigation_metrics(nav_record))
    metrics["completed"] = run.completed
    metrics["seed"] = run.seed
    metrics["scenario"] = scenario.name
    result = MissionResult(scenario, Table(table, source=f"{scenario.name} track"), metrics, run)
    result.navigation = nav_record
    if scenario.cfg["world"]:
        from asvsim.mission.survey import build_survey

        survey = build_survey(scenario, table, run.seed, nav_record)
        result.log, result.truth = survey.log, survey.truth
        result.world, result.sensor_down_m = survey.world, survey.sensor_down_m
        metrics["magnetometer_samples"] = len(survey.log)
    return result


def simulate(scenario: Scenario | str | Path, seed: int | None = None, progress=None) -> MissionResult:
    """Run a mission scenario: the closed loop, and the survey when it has a ``[world]``.

    Parameters
    ----------
    scenario : Scenario or path
        A :class:`Scenario`, or the path of a scenario TOML file (docs/scenarios.md).
    seed : int, optional
        Overrides the scenario's seed (the same scenario and seed give the same run bit for bit).
    progress : callable(steps_done, steps_total), optional
        Called as the run advances (e.g. a tqdm update).

    Returns
    -------
    MissionResult
        ``track``, ``metrics``, and for a survey ``log``, ``truth`` and ``world``;
        ``write(out_dir)`` writes what ``asvsim run`` writes.
    """
    if not isinstance(scenario, Scenario):
        scenario = Scenario.load(scenario)
    return run_mission(scenario, seed, progress)


def write_outputs(result: MissionResult, out_dir: str | Path, figures: bool = True) -> list[Path]:
    """Write track.csv, metrics.json and the figures into ``out_dir`` (each file atomically);
    for a survey also log.csv, truth.csv, truth.json, truth_grid.nc (and base_station.csv)."""
    out = Path(out_dir)
    written = [result.track.to_csv(out / "track.csv"), out / "metrics.json"]
    write_json(out / "metrics.json", result.metrics)
    if figures:
        from asvsim.mission import figures as plots

        written += plots.mission_figures(result, out / "figures")
    if result.log is not None:
        from asvsim.mission.survey import Survey, write_survey

        survey = Survey(result.log, result.truth, result.world, result.sensor_down_m)
        written += write_survey(survey, out, figures)
    return written


__all__ = [
    "TRACK_COLUMNS",
    "MissionResult",
    "run_mission",
    "simulate",
    "track_table",
    "uses_navigation",
    "write_outputs",
]
