"""A scenario's instruments: the magnetic world, the sensors and the navigation filter's
parameters, drawn from the run's seed (each from a stream of its own).

These are what a scenario's ``[world]``, ``[sensors.*]`` and ``[navigation]`` tables describe
(docs/field.md, docs/sensors.md). :class:`~asvsim.mission.scenario.Scenario` builds them once
on load so that a bad key stops there; the survey simulation (:mod:`asvsim.mission.survey`) and
the navigated closed loop (:mod:`asvsim.mission.navigation_loop`) draw them the same way.
The functions take any object with the scenario's ``cfg``, ``where`` and ``frame``.
"""

from __future__ import annotations

from asvsim.errors import ScenarioError
from asvsim.field import MagneticWorld
from asvsim.navigation.params import NavigationParams
from asvsim.rng import stream
from asvsim.sensors import AttitudeSensorParams, GNSSParams, MagnetometerParams

SENSOR_TABLES = ("magnetometer", "attitude", "gnss")


def sensor_table(scenario, name: str) -> dict:
    """The ``[sensors.<name>]`` table of a scenario (empty when absent)."""
    sensors = scenario.cfg["sensors"]
    unknown = sorted(set(sensors) - set(SENSOR_TABLES))
    if unknown:
        raise ScenarioError(
            f"{scenario.where}: unknown table [sensors.{unknown[0]}]; allowed: {', '.join(SENSOR_TABLES)}"
        )
    table = sensors.get(name, {})
    if not isinstance(table, dict):
        raise ScenarioError(f"{scenario.where}: [sensors.{name}] must be a table")
    return table


def pose_sensor_params(scenario, seed: int) -> tuple[AttitudeSensorParams, GNSSParams]:
    """The attitude sensor's and the GNSS's parameters, drawn from the run's seed (the same
    draws the navigation filter and the survey log use)."""
    where = scenario.where
    att = AttitudeSensorParams.from_config(
        sensor_table(scenario, "attitude"), stream(seed, 0, "attitude"), section=f"{where}: sensors.attitude"
    )
    gnss = GNSSParams.from_config(
        sensor_table(scenario, "gnss"), stream(seed, 0, "gnss"), section=f"{where}: sensors.gnss"
    )
    return att, gnss


def sensor_models(
    scenario, seed: int
) -> tuple[MagneticWorld, MagnetometerParams, AttitudeSensorParams, GNSSParams]:
    """The world and sensor parameters of a scenario, drawn from the run's seed.

    Raises
    ------
    ScenarioError
        For any bad key or value in [world] or [sensors.*] (naming the file and the key).
    """
    where = scenario.where
    world = MagneticWorld.from_config(
        scenario.cfg["world"], scenario.frame, stream(seed, 0, "world"), where=f"{where}: world"
    )
    mag = MagnetometerParams.from_config(
        sensor_table(scenario, "magnetometer"),
        stream(seed, 0, "magnetometer"),
        section=f"{where}: sensors.magnetometer",
    )
    att, gnss = pose_sensor_params(scenario, seed)
    return world, mag, att, gnss


def navigation_params(scenario, seed: int) -> tuple[NavigationParams, AttitudeSensorParams, GNSSParams]:
    """The EKF, FOG and GNSS parameters of a scenario (the FOG and GNSS drawn exactly as the
    survey draws them: :func:`pose_sensor_params`)."""
    att, gnss = pose_sensor_params(scenario, seed)
    nav = NavigationParams.from_config(
        scenario.cfg["navigation"], gnss, att, section=f"{scenario.where}: navigation"
    )
    return nav, att, gnss


def uses_navigation(scenario) -> bool:
    """True when guidance runs on the EKF: a sensor-equipped scenario (a [world] or a
    [navigation] table) whose [navigation] enabled is not false."""
    nav = scenario.cfg["navigation"]
    return bool(scenario.cfg["world"] or nav) and nav.get("enabled", True) is not False
