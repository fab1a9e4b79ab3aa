"""Turn a simulated track into a magnetometer survey: log.csv, truth.csv, truth.json, grid.

The magnetometer samples the true field of the :class:`~asvsim.field.MagneticWorld` at its
own position (the vessel position plus the mounting lever arm rotated by the true attitude,
at its mounting depth), through the distortion model of :mod:`asvsim.sensors.magnetometer`
with the thruster currents of the run. The log records what the vehicle's own sensors say:
attitude from the FOG model (noise and bias), position from the navigation solution (the EKF
estimate carried to the sensor) or, without the EKF, from single GNSS fixes (dropouts bridged by
interpolation, as a logger would). truth.csv holds the true field at the sensor for
the same rows and times; truth.json the true distortion, sensor and world parameters.

A survey is made when the scenario has a ``[world]`` table (its keys: docs/field.md; sensor
keys: docs/sensors.md).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from asvsim.data import SurveyLog, Truth, write_table
from asvsim.errors import ScenarioError
from asvsim.field import MagneticWorld
from asvsim.field.world import write_truth_grid
from asvsim.frames import euler_to_dcm, field_elements, wrap_angle
from asvsim.geo import UTMProjection
from asvsim.mission.equipment import pose_sensor_params, sensor_models
from asvsim.rng import stream
from asvsim.sensors import (
    calibration_truth,
    measure_attitude,
    measure_gnss,
    measure_magnetometer,
)  # fmt: skip
from asvsim.sensors.gnss import antenna_position

GRID_MARGIN_M = 20.0
GRID_RESOLUTION_M = 2.0
MAX_GRID_CELLS = 250_000


@dataclass
class Survey:
    """A simulated survey: the log and its truth, plus the world that made them.

    Attributes
    ----------
    log : SurveyLog
        What the vehicle's sensors recorded (log.csv).
    truth : Truth
        The true field at the sensor for the same rows (truth.csv) and the true parameters
        (``truth.params``: truth.json).
    world : MagneticWorld
        The magnetic world sampled (truth grids, base station).
    sensor_down_m : float
        Median depth of the sensor below the origin plane, m (the truth grid's depth).
    """

    log: SurveyLog
    truth: Truth
    world: MagneticWorld
    sensor_down_m: float

    @property
    def truth_params(self) -> dict:
        """truth.json (``truth.params``)."""
        return self.truth.params


def _resample(t_new: np.ndarray, t: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.interp(t_new, t, y)


def build_survey(scenario, table: dict[str, np.ndarray], seed: int, navigation=None) -> Survey:
    """Simulate the magnetometer, FOG and GNSS along a track table (see module doc).

    Parameters
    ----------
    scenario : Scenario
    table : dict
        The track.csv columns of the run (:func:`asvsim.mission.runner.track_table`).
    seed : int
        The run's seed (each sensor has its own stream).
    navigation : NavigationRecord, optional
        The EKF's estimates of the run. When given, the logged position is the navigation
        solution at the sensor (what a survey logger records); otherwise single GNSS fixes.
    """
    where = scenario.where
    world, mag, att, gnss = sensor_models(scenario, seed)
    t_track = table["time_s"]
    t = np.arange(t_track[0], t_track[-1] + 1e-9, 1.0 / mag.rate_Hz)
    yaw_unwrapped = np.unwrap(np.radians(table["yaw_deg"]))
    roll = np.radians(_resample(t, t_track, table["roll_deg"]))
    pitch = np.radians(_resample(t, t_track, table["pitch_deg"]))
    yaw = _resample(t, t_track, yaw_unwrapped)
    north = _resample(t, t_track, table["north_m"])
    east = _resample(t, t_track, table["east_m"])
    currents = np.column_stack(
        [_resample(t, t_track, table[c]) for c in ("current_port_A", "current_stbd_A")]
    )
    thrusts = [_resample(t, t_track, table[c]) for c in ("thrust_port_N", "thrust_stbd_N")]
    R_nb = euler_to_dcm(roll, pitch, yaw)
    sensor = np.column_stack([north, east, np.zeros_like(t)]) + R_nb @ mag.lever_arm_m
    B = world.field_ned(sensor, t)
    raw = measure_magnetometer(
        mag, R_nb, B, currents if mag.n_currents else None, t, stream(seed, 0, "magnetometer")
    )
    euler_meas = measure_attitude(att, np.column_stack([roll, pitch, yaw]), stream(seed, 0, "attitude"), t)
    at_sensor = dataclasses.replace(gnss, antenna_offset_m=np.zeros(3))  # position of the sensor itself
    gn, ge, valid = measure_gnss(at_sensor, sensor[:, 0], sensor[:, 1], yaw, t, stream(seed, 0, "gnss"))
    if navigation is not None and len(navigation.time_s) > 1:
        est = navigation.estimate
        en = np.interp(t, navigation.time_s, est[:, 0])
        ee = np.interp(t, navigation.time_s, est[:, 1])
        epsi = np.interp(t, navigation.time_s, np.unwrap(est[:, 2]))
        gn, ge = antenna_position(mag.lever_arm_m, en, ee, epsi)
        valid = np.ones_like(t, bool)
    if not np.any(valid):
        raise ScenarioError(
            f"{where}: [sensors.gnss] every GNSS sample dropped out; lower dropout_rate_per_s"
        )
    gn = np.interp(t, t[valid], gn[valid])
    ge = np.interp(t, t[valid], ge[valid])
    lat, lon = scenario.frame.to_geodetic(gn, ge)
    el = field_elements(B)
    log = {
        "time_s": t,
        "lat_deg": lat,
        "lon_deg": lon,
        "roll_deg": np.degrees(euler_meas[:, 0]),
        "pitch_deg": np.degrees(euler_meas[:, 1]),
        "yaw_deg": np.degrees(np.asarray(wrap_angle(euler_meas[:, 2]))) % 360.0,
        "mag_x_nT": raw[:, 0],
        "mag_y_nT": raw[:, 1],
        "mag_z_nT": raw[:, 2],
        "current_port_A": currents[:, 0],
        "current_stbd_A": currents[:, 1],
        "thrust_port_N": thrusts[0],
        "thrust_stbd_N": thrusts[1],
        "depth_m": sensor[:, 2],
        "gnss_valid": valid.astype(np.int64),
    }
    truth = {
        "time_s": t,
        "mag_n_nT": B[:, 0],
        "mag_e_nT": B[:, 1],
        "mag_d_nT": B[:, 2],
        "F_nT": el["F"],
        "D_deg": np.degrees(el["D"]),
        "I_deg": np.degrees(el["I"]),
        "north_m": sensor[:, 0],
        "east_m": sensor[:, 1],
        "down_m": sensor[:, 2],
        "roll_deg": np.degrees(roll),
        "pitch_deg": np.degrees(pitch),
        "yaw_deg": np.degrees(np.asarray(wrap_angle(yaw))) % 360.0,
    }
    params = {
        "magnetometer": mag.to_dict(),
        "attitude": att.to_dict(),
        "gnss": gnss.to_dict(),
        "world": world.to_dict(),
        "calibration_truth": calibration_truth(mag),
        "reference_ned_nT": world.core_ned,
        "seed": seed,
    }
    return Survey(
        SurveyLog(log, source=f"{scenario.name} (simulated)"),
        Truth(truth, source=f"{scenario.name} (simulated)", params=params),
        world,
        float(np.median(sensor[:, 2])),
    )


def truth_grid(
    world: MagneticWorld,
    lat_deg: np.ndarray,
    lon_deg: np.ndarray,
    down_m: float,
    resolution_m: float = GRID_RESOLUTION_M,
):
    """The truth grid of ``world`` over the samples' bounding box plus a margin, at depth
    ``down_m`` (cells doubled in size until the grid has at most MAX_GRID_CELLS)."""
    utm = UTMProjection.for_points(lat_deg, lon_deg)
    e, n = utm.forward(lat_deg, lon_deg)
    res = resolution_m
    while True:
        ge = np.arange(np.floor((e.min() - GRID_MARGIN_M) / res) * res, e.max() + GRID_MARGIN_M + res, res)
        gn = np.arange(np.floor((n.min() - GRID_MARGIN_M) / res) * res, n.max() + GRID_MARGIN_M + res, res)
        if ge.size * gn.size <= MAX_GRID_CELLS:
            break
        res *= 2.0
    return world.truth_grid(ge, gn, utm, down_m)


def survey_grid(survey: Survey, resolution_m: float = GRID_RESOLUTION_M):
    """The truth grid over the surveyed area (track bounding box plus a margin) at sensor depth."""
    return truth_grid(
        survey.world, survey.log["lat_deg"], survey.log["lon_deg"], survey.sensor_down_m, resolution_m
    )


def write_survey(survey: Survey, out_dir: str | Path, figures: bool = True) -> list[Path]:
    """Write log.csv, truth.csv, truth.json, truth_grid.nc (and base_station.csv when the
    world has a diurnal variation) and the magnetometer figures."""
    out = Path(out_dir)
    survey.log.to_csv(out / "log.csv")
    survey.truth.to_csv(out / "truth.csv")
    survey.truth.to_json(out / "truth.json")
    write_truth_grid(survey_grid(survey), out / "truth_grid.nc")
    paths = [out / f for f in ("log.csv", "truth.csv", "truth.json", "truth_grid.nc")]
    if survey.world.diurnal is not None:
        # a base-station magnetometer at the local origin, on the survey's clock (for the
        # diurnal correction a real survey would apply)
        write_table(out / "base_station.csv", survey.world.base_station_record(survey.log["time_s"]))
        paths.append(out / "base_station.csv")
    if figures:
        from asvsim.mission import figures as plots

        paths += plots.magnetometer_figures(survey.log, out / "figures")
        paths.append(
            plots.raw_ned_figure(survey.log, survey.truth_params["reference_ned_nT"], out / "figures")
        )
    return paths


__all__ = [
    "Survey",
    "build_survey",
    "pose_sensor_params",
    "sensor_models",
    "survey_grid",
    "truth_grid",
    "write_survey",
]
